"""RoboCook's learned models (PyTorch; ``pip install torch`` to use them). :func:`load_dynamics` loads a shipped
dynamics model from ``models/`` for prediction, :func:`load_policy` a tool's policy and :func:`load_classifier` the
tool classifier; :mod:`robocook.models.dynamics`, :mod:`~robocook.models.policy` and
:mod:`~robocook.models.classifier` hold the networks, and ``python -m robocook.train.dynamics`` (``.policy``,
``.classifier``) trains them."""
from __future__ import annotations

from robocook.models.card import Dynamics, ModelError, load_dynamics, models_dir, share  # noqa: F401
from robocook.models.deciding import Classifier, Policy, load_classifier, load_policy  # noqa: F401

__all__ = ["Classifier", "Dynamics", "ModelError", "Policy", "load_classifier", "load_dynamics", "load_policy",
           "models_dir"]
