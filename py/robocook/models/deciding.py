"""The deciding models from Python: a tool's policy (:func:`load_policy`) and the tool classifier
(:func:`load_classifier`), each loaded from its model card and TorchScript weights (SHA-256 and shape checked), run
on numpy clouds as the Rust planner runs them (normals from :func:`robocook.graph.normals`)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from robocook.models.card import ModelError, load_scripted, models_dir, read_card

MIN_PROBABILITY = 0.1
TOP_K = 3
"""The classifier's candidates: its likeliest ``TOP_K`` tools and any other at least ``MIN_PROBABILITY`` likely
(the reference's; ``robocook_planner::learned``'s)."""


def _inputs(current, target, n: int):
    import torch

    from robocook import graph

    cur, tgt = np.asarray(current, np.float32), np.asarray(target, np.float32)
    single = cur.ndim == 2
    if single:
        cur, tgt = cur[None], tgt[None]
    for name, x in (("current", cur), ("target", tgt)):
        if x.ndim != 3 or x.shape[1:] != (n, 3):
            raise ValueError(f"{name}: ({n}, 3) or (B, {n}, 3) expected, got {np.asarray(x).shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"{name}: has a non-finite point")
    if cur.shape[0] != tgt.shape[0]:
        raise ValueError(f"{cur.shape[0]} current and {tgt.shape[0]} target clouds")
    normals = lambda x: torch.from_numpy(np.stack([graph.normals(c) for c in x]))  # noqa: E731
    return single, (torch.from_numpy(np.ascontiguousarray(cur)), normals(cur), torch.from_numpy(np.ascontiguousarray(tgt)),
                    normals(tgt))


class Policy:
    """A loaded policy: :meth:`act` gives the tool's action from the dough and a target."""

    def __init__(self, module, card: dict):
        self.module, self.card = module, card

    @property
    def tool(self) -> str:
        return self.card["tool"]

    @property
    def params(self) -> list[str]:
        return list(self.card["config"]["params"])

    def act(self, current, target) -> np.ndarray:
        """current, target (300, 3) or (B, 300, 3) float32, world frame, m: the action(s) (P,) or (B, P) in the
        tool's action space (``params``), relative to the current dough's centre."""
        import torch

        single, inputs = _inputs(current, target, self.card["config"]["n_points"])
        with torch.no_grad():
            out = self.module(*inputs).numpy()
        return out[0] if single else out


class Classifier:
    """The loaded tool classifier: :meth:`probabilities` and :meth:`candidates`."""

    def __init__(self, module, card: dict):
        self.module, self.card = module, card

    @property
    def classes(self) -> list[str]:
        return list(self.card["config"]["classes"])

    def probabilities(self, current, target) -> np.ndarray:
        """current, target (300, 3) or (B, 300, 3): the 15 tools' probabilities (15,) or (B, 15), in
        :attr:`classes`' order."""
        import torch

        single, inputs = _inputs(current, target, self.card["config"]["n_points"])
        with torch.no_grad():
            out = self.module(*inputs).numpy()
        return out[0] if single else out

    def candidates(self, current, target) -> list[tuple[str, float]]:
        """One pair's candidate tools as the planner weighs them, likeliest first: the top three and any other
        with p >= 0.1."""
        p = self.probabilities(current, target)
        order = np.argsort(-p)
        return [(self.classes[i], float(p[i])) for k, i in enumerate(order) if k < TOP_K or p[i] >= MIN_PROBABILITY]


def load_policy(tool: str, directory: str | os.PathLike | None = None) -> Policy:
    """``tool``'s policy from ``directory`` (default ``models/policy``): ``<tool>.json`` and its weights. Raises
    :class:`ModelError` for a missing or corrupt file, another tool's or another model's card, or weights that are
    not the card's."""
    from robocook.train.policy import CARD_FORMAT

    path = (Path(directory) if directory is not None else models_dir() / "policy") / f"{tool}.json"
    card = read_card(path, CARD_FORMAT)
    if card["tool"] != tool:
        raise ModelError(f"{path}: the card is for {card['tool']!r}, not {tool!r}")
    return Policy(load_scripted(path, card, [card["config"]["n_points"], len(card["config"]["params"])], "policy",
                                       "n_points, n_params"), card)


def load_classifier(directory: str | os.PathLike | None = None) -> Classifier:
    """The tool classifier from ``directory`` (default ``models/classifier``): ``tool_classifier.json`` and its
    weights. Raises :class:`ModelError` as :func:`load_policy` does, and for a class list not the catalogue's."""
    from robocook.models.classifier import TOOLS
    from robocook.train.classifier import CARD_FORMAT

    path = (Path(directory) if directory is not None else models_dir() / "classifier") / "tool_classifier.json"
    card = read_card(path, CARD_FORMAT)
    if card["config"].get("classes") != TOOLS:
        raise ModelError(f"{path}: the card's classes are not the catalogue's 15 tools in order")
    return Classifier(load_scripted(path, card, [card["config"]["n_points"], len(TOOLS)], "tool classifier",
                                           "n_points, n_classes"), card)
