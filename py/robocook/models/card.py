"""Shipped dynamics models: a TorchScript file and its model card (JSON) in ``models/dynamics/``.

The card says which tool the weights are for, the network's configuration, the input contract that ``robocook-planner``
(Rust, through ``tch``) and :class:`Dynamics` (Python) both follow, how the weights were trained (data, settings,
cost) and their accuracy. It also holds the weights' SHA-256, so that a card and a weights file that do not belong
together are refused rather than run.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np

from robocook._memory import keep_tensor_memory
from robocook._native import RobocookError

CARD_FORMAT = "robocook-dynamics/1"

INPUT_CONTRACT = {
    "forward": "forward(dough, dough_normals, tool, tool_disp, edge_index) -> dough after the step",
    "dough": "(B, n_dough, 3) float32, world frame, m",
    "dough_normals": "(B, n_dough, 3) float32, outward unit normals of dough (robocook-graph normals, "
                     "normal_radius_m, normal_k)",
    "tool": "(B, n_tool, 3) float32: the tool's particles at the step's END, parts in part_sizes order",
    "tool_disp": "(B, n_tool, 3 t) float32: the tool's t per-keyframe displacements over the step, oldest first",
    "edge_index": "(2, E) int64: senders, receivers over nodes b * (n_dough + n_tool) + i (dough first, then tool); "
                  "robocook-graph radius_graph_batch with dough_radius_m, tool_radius_m, max_tool_neighbors, "
                  "self-loops, built with the tool at its end-of-step pose",
    "rollout": "one step jumps t keyframes; an action is 15 keyframe intervals (15 / t steps); normals and graph "
               "are rebuilt from each prediction",
}


class ModelError(RobocookError):
    """A model file or its card is missing, corrupt, or they do not belong together."""


def models_dir() -> Path:
    """Where shipped models live: ``$ROBOCOOK_MODELS`` if set, else the repository's ``models/``."""
    env = os.environ.get("ROBOCOOK_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "models"


def sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


REPOSITORY = Path(__file__).resolve().parents[3]
"""The repository's root, which the paths a card records are written relative to."""


def portable(text: str | None) -> str | None:
    """A path (or a command naming paths) as a model card records it: relative to the repository when inside it,
    under ``$WORK`` when inside the training data's root (the ``WORK`` folder ``scripts/train_dynamics.sh`` uses,
    from the environment), so that no card holds one machine's absolute paths."""
    if text is None:
        return None
    roots = []
    work = os.environ.get("WORK")
    if work:
        roots.append((Path(work).resolve(), "$WORK"))
    roots.append((REPOSITORY, "."))
    out = text
    for root, name in roots:
        out = out.replace(os.fspath(root) + os.sep, "" if name == "." else name + "/")
        out = out.replace(os.fspath(root), name)
    return out


def export(model, config, out_dir: str | os.PathLike, card_format: str = CARD_FORMAT,
           input_contract: dict | None = None, **card_fields) -> Path:
    """Write ``model`` (a :class:`~robocook.models.dynamics.DynamicsGNN`, or another network with its
    ``card_format`` and ``input_contract``) as TorchScript ``OUT_DIR/<tool>.pt`` and its card ``OUT_DIR/<tool>.json``
    (``card_fields`` added: data, training, metrics...). Returns the card's path."""
    import torch

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    weights = out_dir / f"{config.tool}.pt"
    with warnings.catch_warnings():
        # torch 2.13 marks TorchScript deprecated; it is still what libtorch (tch, the Rust side) loads
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(model.eval())
    tmp = weights.with_suffix(".pt.partial")
    scripted.save(str(tmp))
    os.replace(tmp, weights)
    card = {"format": card_format, "tool": config.tool, "weights": weights.name, "sha256": sha256(weights),
            "config": config.to_dict(), "input_contract": INPUT_CONTRACT if input_contract is None else input_contract}
    card.update(card_fields)
    path = out_dir / f"{config.tool}.json"
    path.write_text(json.dumps(card, indent=1) + "\n")
    return path


class Dynamics:
    """A loaded dynamics model: :meth:`rollout` predicts the dough over an action."""

    def __init__(self, module, config, card: dict):
        self.module = module
        self.config = config
        self.card = card

    @property
    def tool(self) -> str:
        return self.config.tool

    def rollout(self, dough: np.ndarray, tool: np.ndarray) -> np.ndarray:
        """dough (N, 3) or (B, N, 3) float32 at the first keyframe; tool (K, M, 3) or (B, K, M, 3), the tool's
        particles at that keyframe and each later one (K = S t + 1; 16 for a whole action). Returns the S predicted
        doughs (S, N, 3) or (B, S, N, 3), numpy."""
        import torch

        from robocook.models.dynamics import rollout

        dough = np.asarray(dough)
        tool = np.asarray(tool)
        single = dough.ndim == 2
        if single:
            dough, tool = dough[None], tool[None]
        c = self.config
        if dough.ndim != 3 or dough.shape[1:] != (c.n_dough, 3):
            raise ValueError(f"dough: ({c.n_dough}, 3) or (B, {c.n_dough}, 3) expected, got {dough.shape}")
        if tool.ndim != 4 or tool.shape[0] != dough.shape[0] or tool.shape[2:] != (c.n_tool, 3):
            raise ValueError(f"tool: (K, {c.n_tool}, 3) or (B, K, {c.n_tool}, 3) expected, got {tool.shape}")
        if not (np.isfinite(dough).all() and np.isfinite(tool).all()):
            raise ValueError("dough and tool must be finite")
        with torch.no_grad():
            preds = rollout(self.module, c, torch.from_numpy(np.ascontiguousarray(dough, np.float32)),
                            torch.from_numpy(np.ascontiguousarray(tool, np.float32)))
        out = torch.stack(preds, dim=1).numpy()
        return out[0] if single else out


def read_card(path: str | os.PathLike, card_format: str = CARD_FORMAT) -> dict:
    """A model card, checked for the fields every card has and for its format (a dynamics model's by default)."""
    path = Path(path)
    try:
        card = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelError(f"{path}: no model card") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelError(f"{path}: not a model card: {e}") from None
    missing = [k for k in ("format", "tool", "weights", "sha256", "config") if k not in card]
    if not isinstance(card, dict) or missing:
        raise ModelError(f"{path}: not a model card (missing {missing})")
    if card["format"] != card_format:
        raise ModelError(f"{path}: format {card['format']!r}, expected {card_format!r}")
    return card


def load_scripted(card_path: Path, card: dict, shape: list[int], what: str, shape_names: str):
    """The TorchScript network that ``card`` (read from ``card_path`` by :func:`read_card`) names, checked: the
    weights' SHA-256 against the card's and the network's ``shape()`` (its ``shape_names``) against ``shape``;
    ``what`` names the network in the errors."""
    import torch

    keep_tensor_memory()
    weights = card_path.parent / card["weights"]
    if not weights.is_file():
        raise ModelError(f"{weights}: no weights file (the card {card_path.name} names it)")
    if sha256(weights) != card["sha256"]:
        raise ModelError(f"{weights}: does not match its card (SHA-256 differs): retrain or re-export the pair")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # see export()
            module = torch.jit.load(str(weights), map_location="cpu")
    except Exception as e:  # torch raises RuntimeError and others for corrupt files
        raise ModelError(f"{weights}: not a TorchScript model: {e}") from None
    try:
        got = list(module.shape())
    except Exception as e:
        raise ModelError(f"{weights}: not a RoboCook {what} network (no shape()): {e}") from None
    if got != shape:
        raise ModelError(f"{weights}: the network's shape ({shape_names}) {got} does not match its card "
                         f"({', '.join(map(str, shape))})")
    return module.eval()


def load_dynamics(tool: str, directory: str | os.PathLike | None = None) -> Dynamics:
    """The dynamics model of ``tool`` from ``directory`` (default :func:`models_dir` ``/ "dynamics"``): its card
    ``<tool>.json`` and TorchScript weights. Raises :class:`ModelError` if either is missing or corrupt, or if the
    card does not describe those weights."""
    from robocook.models.dynamics import DynamicsConfig

    directory = Path(directory) if directory is not None else models_dir() / "dynamics"
    card_path = directory / f"{tool}.json"
    card = read_card(card_path)
    if card["tool"] != tool:
        raise ModelError(f"{card_path}: the card is for {card['tool']!r}, not {tool!r}")
    try:
        config = DynamicsConfig(**{k: v for k, v in card["config"].items() if k != "extra"})
    except TypeError as e:
        raise ModelError(f"{card_path}: bad config: {e}") from None
    module = load_scripted(card_path, card, [config.n_dough, config.n_tool, config.t], "dynamics", "n_dough, n_tool, t")
    return Dynamics(module, config, card)


def reexport(tool: str, directory: str | os.PathLike | None = None) -> Path:
    """Write a shipped model's weights again with the current :class:`~robocook.models.dynamics.DynamicsGNN` code,
    keeping its card's data, training and metrics: the TorchScript file carries the forward pass's code, so a faster
    (numerically equal) forward reaches a trained model only this way. Checks, before replacing anything, that the
    new export predicts what the old one did (to 1e-5 m on a random scene). The cards that share the weights
    (:func:`share`) are updated with them. Returns the card's path."""
    import torch

    from robocook.models.dynamics import DynamicsGNN, rollout

    old = load_dynamics(tool, directory)
    if "shared_from" in old.card:
        raise ModelError(f"{tool} runs {old.card['shared_from']}'s weights: re-export {old.card['shared_from']}")
    directory = Path(directory) if directory is not None else models_dir() / "dynamics"
    model = DynamicsGNN(old.config).eval()
    model.load_state_dict(old.module.state_dict())
    c = old.config
    g = torch.Generator().manual_seed(0)
    dough = (torch.rand(1, c.n_dough, 3, generator=g) * 0.06 + torch.tensor([0.4, -0.1, 0.0])).float()
    start = dough.mean(dim=1, keepdim=True) + torch.tensor([0.0, 0.0, 0.02])
    keyframes = (start + torch.rand(1, 1, c.n_tool, 3, generator=g) * 0.03).repeat(1, 16, 1, 1)
    keyframes = keyframes - torch.linspace(0.0, 0.02, 16).view(1, 16, 1, 1) * torch.tensor([0.0, 0.0, 1.0])
    with torch.no_grad():
        before = torch.stack(rollout(old.module, c, dough, keyframes))
        after = torch.stack(rollout(model, c, dough, keyframes))
    diff = float((before - after).abs().max())
    if diff > 1e-5:
        raise ModelError(f"{tool}: the re-exported network predicts {diff:.2e} m away from the shipped one")
    fields = {k: v for k, v in old.card.items() if k not in ("format", "tool", "weights", "sha256", "config",
                                                             "input_contract")}
    path = export(model, c, directory, **fields)
    # the cards that share these weights (see share()) name the new file's hash
    new_sha = json.loads(path.read_text())["sha256"]
    for other in sorted(directory.glob("*.json")):
        card = json.loads(other.read_text())
        if isinstance(card, dict) and card.get("shared_from") == tool:
            card["sha256"] = new_sha
            other.write_text(json.dumps(card, indent=1) + "\n")
    return path


def share(source: str, tool: str, directory: str | os.PathLike | None = None) -> Path:
    """Let ``tool`` run ``source``'s trained weights, as the reference lets the two shapes of press and of punch
    share a model: writes the card ``<tool>.json`` naming ``source``'s weights file (not a copy), with
    ``shared_from`` set and ``source``'s data and training kept, and without its metrics, which describe
    ``source``'s held-out episodes (``robocook.train.evaluate --tool TOOL --write`` measures ``tool``'s own). Refuses
    tools whose particle parts, tool radius, temporal abstraction or rigid head differ from ``source``'s. Returns
    the card's path."""
    from robocook.models.dynamics import DynamicsConfig

    directory = Path(directory) if directory is not None else models_dir() / "dynamics"
    src = load_dynamics(source, directory)
    if "shared_from" in src.card:
        raise ModelError(f"{source} itself runs {src.card['shared_from']}'s weights: share from that model")
    if tool == source:
        raise ModelError(f"{tool}: a model cannot be shared with its own tool")
    try:
        want = DynamicsConfig.for_tool(tool)
    except (ValueError, RobocookError) as e:
        raise ModelError(f"{tool}: {e}") from None
    c = src.config
    for key in ("part_sizes", "tool_radius_m", "t", "rigid"):
        mine, theirs = getattr(want, key), getattr(c, key)
        same = np.isclose(mine, theirs) if isinstance(mine, float) else mine == theirs
        if not same:
            raise ModelError(f"{tool} cannot run {source}'s weights: its {key} is {mine}, the model's {theirs}")
    card = {k: v for k, v in src.card.items() if k != "metrics"}
    card["tool"] = tool
    card["config"] = dict(c.to_dict(), tool=tool)
    card["shared_from"] = source
    path = directory / f"{tool}.json"
    path.write_text(json.dumps(card, indent=1) + "\n")
    return path
