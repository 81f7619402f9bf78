"""Train the tool classifier on the recorded sequences, evaluate it on held-out pairs, and export it with its card.

    python -m robocook.train.classifier --synth data/synth --subgoals data/subgoals --out models/classifier \\
        [--minutes 30] [--per-tool 4000] [--checkpoint CKPT]

The pairs, as the reference's: every (earlier, later) pair of clouds within a sequence, labelled with the tool of
the action that follows the earlier one.

- ``--synth``: a folder of ``robocook synth`` folders (one per learned tool). Each two-action sequence s0 -> s1 -> s2
  gives (s0, s1), (s0, s2) and (s1, s2), its tool's; pairs whose (first) action moved the dough under 0.2 mm on
  average are left out (nothing in them says which tool). Sequences whose number ends in 8 are validation, in 9
  test, as the policies' split. At most ``--per-tool`` training pairs of each tool are kept (the first ones), so
  that an epoch stays short.
- ``--subgoals``: folders of ``robocook subgoals`` runs (``run_KKK/NNN_tool/surface_300.npy``, 000 the start): every
  (i, j) pair of a run's states, labelled with stage i + 1's tool; these bring the precoded tools (cutter, pusher,
  spatulas, hook) and the dumpling's learned stages. Runs of odd number (``run_001``, ``run_003``...) are test,
  the others train, so that a run recorded after the training began joins the test split alone.
- The real dumpling's stages (``assets/robocook-real/dumpling``) are never trained on: the card reports the
  classifier on their pairs as a check on real clouds.

Training: cross-entropy; each epoch draws as many pairs as the training split holds, every class equally often
(the precoded stages have a few dozen pairs against thousands of the learned tools'); augmentation turns both clouds
together about z through the current dough's centre (any angle: which tool to use does not depend on the scene's
heading), shifts them up to 5 mm and replaces a tenth of each cloud's points by copies of others. Adam, lr 1e-3
(the reference's 1e-4 is for its GPU's hours; on two cores in half an hour 1e-3 is what converges), weight decay
1e-4, batch 32. The checkpoint (each epoch) resumes an interrupted run with the same settings; run again after
its training ended, it evaluates and exports again (on test pairs recorded since, say).
"""
from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import torch

from robocook.models.card import export, portable
from robocook.models.classifier import TOOLS, ClassifierConfig, ClassifierNet
from robocook.train.loop import Checkpointed, TrainingError, check_positive, check_whole
from robocook.train.policy import MIN_MOTION_M, move_pair

CARD_FORMAT = "robocook-classifier/1"

INPUT_CONTRACT = {
    "forward": "forward(current, current_normals, target, target_normals) -> probabilities (B, 15) float32",
    "current": "(B, 300, 3) float32: the dough as perceived, world frame, m",
    "current_normals": "(B, 300, 3) float32: its outward unit normals (robocook-graph normals, radius 0.01 m, k 8)",
    "target": "(B, 300, 3) float32: the target cloud, world frame, m",
    "target_normals": "(B, 300, 3) float32: its outward unit normals, as the current's",
    "probabilities": "per class, in config.classes' order (robocook_core::ToolKind::ALL)",
}

SPLITS = ("train", "valid", "test")


@dataclasses.dataclass
class ClassifierTrainConfig:
    """Everything a classifier training is made with; saved in its checkpoint and in the model card."""

    synth: str | None = None
    subgoals: list[str] = dataclasses.field(default_factory=list)
    out: str = "models/classifier"
    checkpoint: str | None = None
    per_tool: int = 4000
    width_scale: float = 0.25
    lr: float = 1e-3
    weight_decay: float = 1e-4
    batch: int = 32
    epochs: int = 40
    patience: int = 6
    minutes: float = 30.0
    threads: int = 2
    seed: int = 0

    def __post_init__(self):
        if self.synth is None and not self.subgoals:
            raise ValueError("give --synth, --subgoals or both")
        check_whole(self, ("batch", "epochs", "patience", "threads", "per_tool"))
        check_positive(self, ("lr", "minutes", "width_scale"))
        if self.weight_decay < 0 or self.seed < 0:
            raise ValueError("weight_decay and seed: >= 0")


def _empty() -> dict:
    return {"current": [], "target": [], "label": [], "source": []}


def synth_pairs(root: str | os.PathLike, per_tool: int) -> dict:
    """The labelled pairs of every ``robocook synth`` folder under ``root``, per split."""
    out = {s: _empty() for s in SPLITS}
    folders = sorted(os.path.dirname(p) for p in glob.glob(os.path.join(os.fspath(root), "*", "synth.json")))
    if not folders:
        raise TrainingError(f"{root}: no robocook synth folders (*/synth.json)")
    for folder in folders:
        shards = sorted(d for d in glob.glob(os.path.join(folder, "shard_*")) if not d.endswith(".partial"))
        kept = 0
        for d in shards:
            with open(os.path.join(d, "shard.json")) as f:
                meta = json.load(f)
            tool = meta["tool"]
            if tool not in TOOLS:
                raise TrainingError(f"{d}: unknown tool {tool!r}")
            start = np.load(os.path.join(d, "start.npy"))
            states = np.load(os.path.join(d, "states.npy"))
            for b in range(start.shape[0]):
                seq = meta["first_sequence"] + b
                split = "valid" if seq % 10 == 8 else "test" if seq % 10 == 9 else "train"
                if split == "train" and kept >= per_tool:
                    continue
                chain = [start[b]] + [states[b, a] for a in range(states.shape[1])]
                for i in range(len(chain) - 1):
                    if np.linalg.norm(chain[i + 1] - chain[i], axis=1).mean() < MIN_MOTION_M:
                        continue
                    for j in range(i + 1, len(chain)):
                        o = out[split]
                        o["current"].append(chain[i])
                        o["target"].append(chain[j])
                        o["label"].append(TOOLS.index(tool))
                        o["source"].append("synth")
                        kept += split == "train"
    return out


def run_states(run: Path) -> tuple[list[np.ndarray], list[str]]:
    """A subgoal run's states (000 the start) and the tool of each later one."""
    stages = sorted(p for p in run.iterdir() if p.is_dir() and (p / "surface_300.npy").is_file())
    states = [np.load(p / "surface_300.npy").astype(np.float32) for p in stages]
    tools = [p.name.split("_", 1)[1] if "_" in p.name else "" for p in stages]
    return states, tools


def subgoal_pairs(run: Path) -> dict:
    """Every (i, j) pair of one run's states, labelled with stage i + 1's tool."""
    states, tools = run_states(run)
    o = _empty()
    for i in range(len(states) - 1):
        tool = tools[i + 1]
        if tool not in TOOLS:
            raise TrainingError(f"{run}: stage {i + 1}'s tool {tool!r} is not one of the 15")
        for j in range(i + 1, len(states)):
            o["current"].append(states[i])
            o["target"].append(states[j])
            o["label"].append(TOOLS.index(tool))
            o["source"].append(os.fspath(run))
    return o


def _extend(dst: dict, src: dict) -> None:
    for k in dst:
        dst[k].extend(src[k])


def _finish(o: dict) -> dict:
    from robocook import graph

    if not o["current"]:
        z = np.zeros((0, 300, 3), np.float32)
        return {"current": z, "target": z, "label": np.zeros(0, np.int64), "source": [], "current_normals": z,
                "target_normals": z}
    o = {**o, "current": np.stack(o["current"]).astype(np.float32), "target": np.stack(o["target"]).astype(np.float32),
         "label": np.array(o["label"], np.int64)}
    o["current_normals"] = np.stack([graph.normals(c) for c in o["current"]])
    o["target_normals"] = np.stack([graph.normals(c) for c in o["target"]])
    return o


def load_pairs(synth: str | None, subgoals: list[str], per_tool: int) -> dict:
    """Every labelled pair, per split (see the module's docstring), with each cloud's normals."""
    out = synth_pairs(synth, per_tool) if synth else {s: _empty() for s in SPLITS}
    for folder in subgoals:
        runs = sorted(Path(p) for p in glob.glob(os.path.join(folder, "**", "run_*"), recursive=True)
                      if os.path.isdir(p))
        if not runs:
            raise TrainingError(f"{folder}: no robocook subgoals runs (run_*)")
        for run in runs:
            number = run.name.split("_", 1)[1]
            split = "test" if number.isdigit() and int(number) % 2 == 1 else "train"
            _extend(out[split], subgoal_pairs(run))
    return {s: _finish(out[s]) for s in SPLITS}


def real_pairs() -> dict:
    """The real dumpling's (i, j) pairs (``assets/robocook-real/dumpling``), never trained on."""
    from robocook.data import real_data_dir

    return _finish(subgoal_pairs(Path(real_data_dir()) / "dumpling"))


def augment(batch: dict, rng: np.random.Generator) -> dict:
    """Both clouds turned together about z through the current dough's centre, shifted, a tenth of each cloud's
    points replaced by copies of others; numpy in, numpy out."""
    cur, tgt = batch["current"].copy(), batch["target"].copy()
    cn, tn = batch["current_normals"].copy(), batch["target_normals"].copy()
    for b in range(cur.shape[0]):
        move_pair(cur, tgt, cn, tn, b, float(rng.uniform(-math.pi, math.pi)), rng)
    return {"current": cur, "target": tgt, "current_normals": cn, "target_normals": tn, "label": batch["label"]}


def _tensors(d: dict, idx) -> tuple:
    t = lambda k: torch.from_numpy(np.ascontiguousarray(d[k][idx]))  # noqa: E731
    return t("current"), t("current_normals"), t("target"), t("target_normals"), t("label")


def evaluate(net: ClassifierNet, d: dict) -> dict:
    """On a split: mean cross-entropy, accuracy, top-3 accuracy and the confusion matrix (rows the true class)."""
    net.eval()
    n = len(d["label"])
    k = len(TOOLS)
    if n == 0:
        return {"pairs": 0}
    probs = []
    with torch.no_grad():
        for lo in range(0, n, 64):
            c, cn, t, tn, _ = _tensors(d, slice(lo, lo + 64))
            probs.append(net(c, cn, t, tn).numpy())
    p = np.concatenate(probs)
    y = d["label"]
    pred = p.argmax(axis=1)
    confusion = np.zeros((k, k), np.int64)
    np.add.at(confusion, (y, pred), 1)
    top3 = np.argsort(-p, axis=1)[:, :3]
    return {"pairs": int(n), "loss": float(-np.log(np.clip(p[np.arange(n), y], 1e-12, None)).mean()),
            "accuracy": float((pred == y).mean()), "top3_accuracy": float((top3 == y[:, None]).any(axis=1).mean()),
            "confusion": confusion.tolist()}


def confusion_svg(confusion: list[list[int]], classes: list[str], title: str) -> str:
    """The confusion matrix as an SVG picture: rows the true tool, columns the predicted, each cell shaded by the
    share of its row (the colour scale beside it) and labelled with its count."""
    m = np.asarray(confusion, float)
    k = len(classes)
    cell, left, top = 34, 130, 160
    width, height = left + k * cell + 120, top + k * cell + 40
    rows = m.sum(axis=1, keepdims=True)
    share = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)

    def colour(v: float) -> str:  # white -> dark blue
        r, g, b = (int(255 + (c - 255) * v) for c in (8, 48, 107))
        return f"rgb({r},{g},{b})"

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" '
           f'font-size="11"><rect width="100%" height="100%" fill="white"/>',
           f'<text x="{left}" y="18" font-size="14">{title}</text>',
           f'<text x="{left + k * cell / 2}" y="{top - 128}" text-anchor="middle">predicted tool</text>',
           f'<text transform="translate(14,{top + k * cell / 2}) rotate(-90)" text-anchor="middle">true tool</text>']
    for i, name in enumerate(classes):
        out.append(f'<text x="{left - 6}" y="{top + i * cell + cell * 0.65}" text-anchor="end">{name}</text>')
        x = left + i * cell + cell * 0.65
        out.append(f'<text transform="translate({x},{top - 6}) rotate(-90)">{name}</text>')
        for j in range(k):
            v = share[i, j]
            out.append(f'<rect x="{left + j * cell}" y="{top + i * cell}" width="{cell}" height="{cell}" '
                       f'fill="{colour(v)}" stroke="#ccc" stroke-width="0.5"/>')
            if m[i, j] > 0:
                fill = "white" if v > 0.5 else "black"
                out.append(f'<text x="{left + j * cell + cell / 2}" y="{top + i * cell + cell * 0.62}" '
                           f'text-anchor="middle" font-size="9" fill="{fill}">{int(m[i, j])}</text>')
    sx = left + k * cell + 30
    for s in range(11):
        v = 1 - s / 10
        out.append(f'<rect x="{sx}" y="{top + s * 20}" width="18" height="20" fill="{colour(v)}"/>')
        out.append(f'<text x="{sx + 24}" y="{top + s * 20 + 14}">{v:.1f}</text>')
    out.append(f'<text x="{sx}" y="{top - 10}">share of row</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def train(args: ClassifierTrainConfig) -> Path:
    """Trains, evaluates and exports the classifier as ``args`` says; the card's path."""
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    data = load_pairs(args.synth, args.subgoals, args.per_tool)
    tr, va, te = data["train"], data["valid"], data["test"]
    if len(tr["label"]) == 0:
        raise TrainingError("no training pairs (synthesise sequences or record subgoal runs first)")
    present = sorted(set(tr["label"].tolist()))
    counts = np.bincount(tr["label"], minlength=len(TOOLS))
    print("training pairs per tool: " + ", ".join(f"{TOOLS[c]} {counts[c]}" for c in present), flush=True)
    cfg = ClassifierConfig(width_scale=args.width_scale)
    net = ClassifierNet(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    settings = {k: getattr(args, k) for k in ("width_scale", "lr", "weight_decay", "batch", "seed", "per_tool")}
    settings["pairs"] = int(len(tr["label"]))
    run = Checkpointed(args.checkpoint or f"{args.out}/{cfg.tool}.ckpt", settings, args.seed, args.epochs,
                       args.patience, args.minutes)
    run.resume({"model": net, "opt": opt})
    state, rng = run.state, run.rng
    # every class equally often: each pair drawn with probability 1 / (classes x its class's pairs)
    weight = 1.0 / counts[tr["label"]]
    weight /= weight.sum()
    check = va if len(va["label"]) else te
    while run.going():
        net.train()
        order = rng.choice(len(tr["label"]), len(tr["label"]), p=weight)
        losses = []
        for lo in range(0, len(order), args.batch):
            idx = order[lo: lo + args.batch]
            if len(idx) < 2:  # batch norm needs two
                continue
            b = augment({k: tr[k][idx] for k in ("current", "target", "current_normals", "target_normals", "label")},
                        rng)
            c, cn, t, tn, y = _tensors(b, slice(None))
            value = torch.nn.functional.cross_entropy(net.logits(c, cn, t, tn), y)
            opt.zero_grad()
            value.backward()
            opt.step()
            losses.append(float(value.detach()))
            if run.out_of_time():
                break
        valid = evaluate(net, check)
        run.end_epoch(valid["loss"], net, {"model": net, "opt": opt},
                      {"train": float(np.mean(losses)), "valid": valid["loss"], "valid_accuracy": valid["accuracy"]})
        print(f"epoch {state['epoch']:3d}  train {np.mean(losses):.4f}  valid {valid['loss']:.4f}  "
              f"accuracy {valid['accuracy']:.4f}  {state['seconds'] / 60:.1f} min", flush=True)
    stop = run.stop_reason()
    net.load_state_dict(state["best_state"])
    test = evaluate(net, te) if len(te["label"]) else {"pairs": 0}
    per_source = {}
    if len(te["label"]):
        src = np.array(te["source"])
        for name, mask in (("synthetic", src == "synth"), ("subgoal runs", src != "synth")):
            if mask.any():
                sub = {k: (v[mask] if isinstance(v, np.ndarray) else [x for x, m in zip(v, mask) if m])
                       for k, v in te.items()}
                per_source[name] = {k: v for k, v in evaluate(net, sub).items() if k != "confusion"}
    real = evaluate(net, real_pairs())
    print(json.dumps({"test": {k: v for k, v in test.items() if k != "confusion"}, "per_source": per_source,
                      "real_dumpling": {k: v for k, v in real.items() if k != "confusion"}}, indent=1), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if test["pairs"]:
        picture = out / f"{cfg.tool}_confusion.svg"
        picture.write_text(confusion_svg(test["confusion"], cfg.classes,
                                         f"tool classifier, {test['pairs']} held-out pairs: accuracy "
                                         f"{test['accuracy']:.4f}"))
    n_params = sum(p.numel() for p in net.parameters())
    card = export(net, cfg, out, card_format=CARD_FORMAT, input_contract=INPUT_CONTRACT,
                  data={"synth": portable(args.synth), "subgoals": [portable(s) for s in args.subgoals],
                        "pairs": {s: int(len(data[s]["label"])) for s in SPLITS},
                        "train_pairs_per_tool": {TOOLS[c]: int(counts[c]) for c in present},
                        "pairs_from": "every (earlier, later) pair within a sequence, the tool of the action after "
                                      "the earlier"},
                  training={**settings, "epochs_run": state["epoch"], "best_epoch": state["best_epoch"],
                            "best_valid_loss": state["best"], "stopped_by": stop, "minutes": state["seconds"] / 60,
                            "threads": args.threads, "parameters": n_params,
                            "size": f"{args.width_scale} of the reference's widths, single-scale grouping, 300 "
                                    "particles with normals per cloud (the reference: 4,096 points with RGB)",
                            "command": portable(" ".join(["python -m robocook.train.classifier"] + sys.argv[1:])),
                            "torch": torch.__version__, "history": state["history"]},
                  metrics={"held_out": test, "held_out_by_source": per_source, "real_dumpling": real,
                           "confusion_picture": f"{cfg.tool}_confusion.svg" if test["pairs"] else None})
    print(f"wrote {card}", flush=True)
    return card


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m robocook.train.classifier", description=__doc__.split("\n\n")[0])
    ap.add_argument("--synth", default=None, help="a folder of robocook synth folders (one per tool)")
    ap.add_argument("--subgoals", action="append", default=[], help="a folder of robocook subgoals runs "
                                                                     "(repeatable)")
    ap.add_argument("--out", default="models/classifier")
    ap.add_argument("--checkpoint", default=None, help="default OUT/tool_classifier.ckpt")
    ap.add_argument("--per-tool", type=int, default=4000, help="training pairs kept per synthesised tool")
    ap.add_argument("--width-scale", type=float, default=0.25, help="of the reference's widths")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--weight-decay", type=float, default=1e-4)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--patience", type=int, default=6)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    try:
        train(ClassifierTrainConfig(**vars(ap.parse_args(argv))))
    except (TrainingError, ValueError) as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
