"""The accuracy table of a dynamics model on its held-out episodes, with the mis-identified simulator beside it.

    python -m robocook.train.evaluate --data DATA_DIR --tool TOOL [--models models/dynamics] \\
        [--mpm LABEL=PRED_DIR ...] [--write]

Rows, each the mean over the test split's actions of the Chamfer distance and the EMD (m) to the observed end of the
action: ``gnn`` (the model's rollout of the whole action from its first keyframe), ``no_change`` (the first
keyframe), ``floor`` (the end observed a second time: other camera noise and sampling seed), and per ``--mpm`` the
predictions ``robocook mpm-predict`` wrote into PRED_DIR (the simulator from the same perceived start with its
material's stiffness and yield stress off). An action the simulator could not replay from the perceived start (the
cell refused it: its parameters out of the tool's reach there, or a perceived dough the cell cannot lay out) is left
out of its row, and the row then also gives the GNN's figures on the same actions (``gnn_same_actions``), so the two
compare on one set. ``--write`` stores the table in the model card (``metrics.whole_action``).
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import torch

from robocook import metrics
from robocook.models.card import load_dynamics, models_dir
from robocook.train.dynamics import evaluate, load_part

_NAME = re.compile(r"(episode_\d+)_action_(\d+)\.npz$")


def mpm_rows(data: dict, pred_dir: Path, gnn: dict | None = None) -> dict:
    """The Chamfer distance and EMD of ``robocook mpm-predict``'s predictions to the observed ends: means over the
    actions it predicted (an action it could not replay is NaN there and counted as ``missing``). With ``gnn`` (the
    GNN's per-sample figures, ``{"chamfer": [...], "emd": [...]}`` in the samples' order) and actions missing, also
    the GNN's means over the same actions as ``gnn_same_actions``."""
    cds, emds, missing, predicted = [], [], 0, []
    cache: dict[str, np.ndarray] = {}
    for k, name in enumerate(data["names"]):
        m = _NAME.search(name)
        if m is None:
            raise ValueError(f"{name}: not a dataset sample name (episode_NNNN_action_K.npz)")
        episode, action = m.group(1), int(m.group(2))
        path = pred_dir / f"{episode}.npy"
        if episode not in cache:
            cache[episode] = np.load(path) if path.exists() else np.zeros((0, 300, 3), np.float32)
        preds = cache[episode]
        if action >= len(preds) or not np.isfinite(preds[action]).all():
            missing += 1
            continue
        end = data["particles"][k, -1]
        predicted.append(k)
        cds.append(metrics.chamfer(np.ascontiguousarray(preds[action], np.float32), end))
        emds.append(metrics.emd(np.ascontiguousarray(preds[action], np.float32), end))
    row = {"chamfer": float(np.mean(cds)) if cds else float("nan"),
           "emd": float(np.mean(emds)) if emds else float("nan"), "samples": len(cds), "missing": missing}
    if gnn is not None and missing:
        row["gnn_same_actions"] = {m: float(np.mean([gnn[m][k] for k in predicted])) if predicted else float("nan")
                                   for m in ("chamfer", "emd")}
    return row


def table(acc: dict) -> str:
    lines = [f"{'predictor':28s} {'Chamfer (mm)':>13s} {'EMD (mm)':>10s}"]
    for k, v in acc.items():
        if isinstance(v, dict) and "chamfer" in v:
            lines.append(f"{k:28s} {1e3 * v['chamfer']:13.3f} {1e3 * v['emd']:10.3f}")
            same = v.get("gnn_same_actions")
            if same is not None:
                label = f"  gnn on the same {v['samples']}"
                lines.append(f"{label:28s} {1e3 * same['chamfer']:13.3f} {1e3 * same['emd']:10.3f}")
    gap = acc.get("gap_closed_chamfer")
    if gap is not None:
        lines.append(f"gap closed (no_change - gnn) / (no_change - floor), Chamfer: {gap:.2f} (the issue asks >= 0.5)")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m robocook.train.evaluate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--tool", required=True)
    ap.add_argument("--models", default=None, help="default: models/dynamics")
    ap.add_argument("--mpm", action="append", default=[], metavar="LABEL=PRED_DIR")
    ap.add_argument("--split", default="test")
    ap.add_argument("--write", action="store_true", help="store the table in the model card")
    args = ap.parse_args(argv)
    torch.set_num_threads(2)
    directory = Path(args.models) if args.models else models_dir() / "dynamics"
    model = load_dynamics(args.tool, directory)
    data = load_part(args.data, args.split, args.tool)
    if not data["names"]:
        raise SystemExit(f"{args.data}/{args.split}: no {args.tool} samples")
    acc = evaluate(model.module, model.config, data, per_sample=True)
    per_sample = acc.pop("per_sample")
    acc["split"] = args.split
    acc["dataset"] = str(args.data)
    for spec in args.mpm:
        label, sep, pred_dir = spec.partition("=")
        if not sep:
            raise SystemExit(f"--mpm {spec!r}: LABEL=PRED_DIR expected")
        acc[f"mpm_{label}"] = mpm_rows(data, Path(pred_dir), gnn=per_sample["gnn"])
    print(table(acc))
    if args.write:
        card_path = directory / f"{args.tool}.json"
        card = json.loads(card_path.read_text())
        card.setdefault("metrics", {})["whole_action"] = acc
        card_path.write_text(json.dumps(card, indent=1) + "\n")
        print(f"wrote the table into {card_path}")
    return acc


if __name__ == "__main__":
    main()
