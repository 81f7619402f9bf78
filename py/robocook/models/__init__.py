"""RoboCook's learned models (PyTorch; ``pip install torch`` to use them). :func:`load_dynamics` loads a shipped
dynamics model from ``models/`` for prediction; :mod:`robocook.models.dynamics` holds the network itself, and
``python -m robocook.train.dynamics`` trains one."""
from __future__ import annotations

from robocook.models.card import Dynamics, ModelError, load_dynamics, models_dir, share  # noqa: F401

__all__ = ["Dynamics", "ModelError", "load_dynamics", "models_dir"]
