"""Training commands: ``python -m robocook.train.dynamics`` (the dynamics GNN)."""
