"""Train a tool's policy network on its synthetic data (``robocook synth``), evaluate it on the held-out pairs, and
export it with its model card.

    python -m robocook.train.policy --data data/synth/gripper_sym_rod --tool gripper_sym_rod --out models/policy \\
        [--width-scale 0.25] [--minutes 30] [--epochs 50] [--batch 8] [--checkpoint CKPT]

The pairs: a synthetic sequence of two actions from a start s0 through s1 to s2 gives three, each (current, target,
the action that starts the way there): (s0, s1, a1), (s0, s2, a1) and (s1, s2, a2), the reference's "one and two
action" targets; a pair whose (first) action left the dough as it was (its particles moved under 0.2 mm on average:
a pinch beside it) is left out, as nothing in it says where the action was. Sequences whose number ends in 8 are the validation split and in 9 the test split (the held-out
pairs the card's figures and ``robocook-torch policy-check`` use); the rest train.

Loss and optimiser: the reference's (:func:`robocook.models.policy.loss`; Adam 1e-4, weight decay 1e-4, batch 8).
Augmentation, as the reference: both clouds turned about z through the current dough's centre by up to +-0.25 pi
(the action turned with them: its (x, y) offset and its angle, the angle wrapped into its range by its period; a
turn that would take it out of its range is not made), shifted together up to 5 mm in x and y, and a tenth of each
cloud's points replaced by copies of others (dropout that keeps the 300). The checkpoint (each epoch) resumes an
interrupted run with the same settings.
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
from robocook.models.policy import PolicyConfig, PolicyNet, loss
from robocook.train.loop import Checkpointed, Processes, TrainingError, check_positive, check_whole

CARD_FORMAT = "robocook-policy/1"

INPUT_CONTRACT = {
    "forward": "forward(current, current_normals, target, target_normals) -> actions (B, P) float32",
    "current": "(B, 300, 3) float32: the dough as perceived, world frame, m",
    "current_normals": "(B, 300, 3) float32: its outward unit normals (robocook-graph normals, radius 0.01 m, k 8)",
    "target": "(B, 300, 3) float32: the target cloud, world frame, m",
    "target_normals": "(B, 300, 3) float32: its outward unit normals, as the current's",
    "actions": "the tool's action parameters in its action space's order (config.params), relative to the current "
               "dough's centre as the cell places them",
}

PERIODS = {
    # the angle after which the tool's action repeats: a symmetric gripper turned half a turn is the same grip, a
    # square punch a quarter turn the same punch
    "gripper_sym_rod": math.pi,
    "gripper_sym_plane": math.pi,
    "gripper_asym": 2 * math.pi,
    "punch_square": math.pi / 2,
    "roller_large": 2 * math.pi,
    "roller_small": 2 * math.pi,
}

MIRRORED = {"gripper_sym_rod": "r", "gripper_sym_plane": "r"}
"""A symmetric gripper's grip (r, theta) is the grip (-r, theta + pi): the parameter that changes sign when its
angle is wrapped by the period."""

PARAMS = {
    "gripper_asym": (["r", "theta", "d"], [False, True, False]),
    "gripper_sym_rod": (["r", "theta", "d"], [False, True, False]),
    "gripper_sym_plane": (["r", "theta", "d"], [False, True, False]),
    "press_square": (["x", "y", "z"], [False, False, False]),
    "press_circle": (["x", "y", "z"], [False, False, False]),
    "punch_square": (["x", "y", "z", "theta"], [False, False, False, True]),
    "punch_circle": (["x", "y", "z"], [False, False, False]),
    "roller_large": (["x", "y", "z", "theta"], [False, False, False, True]),
    "roller_small": (["x", "y", "z", "theta"], [False, False, False, True]),
}
"""The action spaces of the nine learned tools (``robocook_core::tool``'s, in the same order)."""


MIN_MOTION_M = 2e-4
"""Pairs whose action moved the dough's particles less than this on average are left out."""


@dataclasses.dataclass
class PolicyTrainConfig:
    """Everything a policy training is made with; saved in its checkpoint and in the model card."""

    data: str
    """A folder of ``robocook synth`` shards."""
    tool: str
    out: str = "models/policy"
    checkpoint: str | None = None
    """Default ``OUT/TOOL.ckpt``; an existing one of the same settings resumes."""
    width_scale: float = 0.25
    lr: float = 1e-4
    weight_decay: float = 1e-4
    batch: int = 8
    epochs: int = 50
    patience: int = 5
    minutes: float = 30.0
    threads: int = 2
    seed: int = 0
    init: str | None = None
    """A shipped card of this tool (``models/policy/TOOL.json``) whose weights the training starts from: a longer
    training resumed where a lost checkpoint had it, on the same synthetic data (its bins must be the card's)."""

    def __post_init__(self):
        if self.tool not in PARAMS:
            raise ValueError(f"tool: {self.tool!r} is not one of the nine learned tools ({', '.join(PARAMS)})")
        check_whole(self, ("batch", "epochs", "patience", "threads"))
        check_positive(self, ("lr", "minutes", "width_scale"))
        if self.weight_decay < 0 or self.seed < 0:
            raise ValueError("weight_decay and seed: >= 0")


def load_pairs(data_dir: str | os.PathLike, tool: str) -> dict:
    """The (current, target, action) pairs of a synthesis, with each cloud's normals, per split. Raises
    :class:`TrainingError` for a folder without shards or with another tool's."""
    from robocook import graph

    shards = sorted(d for d in glob.glob(os.path.join(os.fspath(data_dir), "shard_*")) if not d.endswith(".partial"))
    if not shards:
        raise TrainingError(f"{data_dir}: no shard_* folders (run robocook synth first)")
    names, _ = PARAMS[tool]
    out = {s: {"current": [], "target": [], "actions": [], "sequence": []} for s in ("train", "valid", "test")}
    skipped = 0
    for d in shards:
        with open(os.path.join(d, "shard.json")) as f:
            meta = json.load(f)
        if meta["tool"] != tool:
            raise TrainingError(f"{d}: a shard of {meta['tool']}, not {tool}")
        if meta["params"] != len(names):
            raise TrainingError(f"{d}: {meta['params']} action parameters, {tool} has {len(names)}")
        start = np.load(os.path.join(d, "start.npy"))
        states = np.load(os.path.join(d, "states.npy"))
        actions = np.load(os.path.join(d, "actions.npy"))
        for b in range(start.shape[0]):
            seq = meta["first_sequence"] + b
            split = "valid" if seq % 10 == 8 else "test" if seq % 10 == 9 else "train"
            chain = [start[b]] + [states[b, a] for a in range(states.shape[1])]
            for i in range(len(chain) - 1):
                for j in range(i + 1, min(i + 3, len(chain))):
                    # an action that left the dough as it was says nothing of where it was (a pinch beside it)
                    if np.linalg.norm(chain[i + 1] - chain[i], axis=1).mean() < MIN_MOTION_M:
                        skipped += 1
                        continue
                    o = out[split]
                    o["current"].append(chain[i])
                    o["target"].append(chain[j])
                    o["actions"].append(actions[b, i])
                    o["sequence"].append(seq)
    for s, o in out.items():
        if not o["current"]:
            o.update(current=np.zeros((0, 300, 3), np.float32), target=np.zeros((0, 300, 3), np.float32),
                     actions=np.zeros((0, len(names)), np.float32), sequence=np.zeros(0, np.int64))
        else:
            for k in ("current", "target", "actions"):
                o[k] = np.stack(o[k]).astype(np.float32)
            o["sequence"] = np.array(o["sequence"])
        o["current_normals"] = np.stack([graph.normals(c) for c in o["current"]]) if len(o["current"]) else \
            np.zeros_like(o["current"])
        o["target_normals"] = np.stack([graph.normals(c) for c in o["target"]]) if len(o["target"]) else \
            np.zeros_like(o["target"])
    out["skipped"] = skipped
    return out


def config_for(tool: str, actions: np.ndarray, width_scale: float) -> PolicyConfig:
    """The network's configuration for ``tool``: its bins over ``actions``' range (the training data's)."""
    names, rot = PARAMS[tool]
    period = [PERIODS.get(tool, 2 * math.pi) if r else 0.0 for r in rot]
    return PolicyConfig(tool=tool, params=names, rotation=rot, lo=[float(v) for v in actions.min(axis=0)],
                        hi=[float(v) for v in actions.max(axis=0)], period=period, width_scale=width_scale)


def _turn_action(cfg: PolicyConfig, a: np.ndarray, angle: float) -> np.ndarray | None:
    """The action ``a`` for the scene turned by ``angle`` about the dough's centre, or None when its angle would
    leave the data's range (after wrapping by its period, which mirrors a symmetric gripper's offset)."""
    a = a.copy()
    names = cfg.params
    mirrored = names.index(MIRRORED[cfg.tool]) if cfg.tool in MIRRORED else None
    if "x" in names:
        i, j = names.index("x"), names.index("y")
        c, s = math.cos(angle), math.sin(angle)
        a[i], a[j] = c * a[i] - s * a[j], s * a[i] + c * a[j]
    for k, r in enumerate(cfg.rotation):
        if r:
            p = cfg.period[k]
            v = a[k] + angle
            lo, hi = cfg.lo[k], cfg.hi[k]
            while v > hi and v - p >= lo:
                v -= p
                if mirrored is not None:
                    a[mirrored] = -a[mirrored]
            while v < lo and v + p <= hi:
                v += p
                if mirrored is not None:
                    a[mirrored] = -a[mirrored]
            if not (lo <= v <= hi):
                return None
            a[k] = v
    return a


def move_pair(cur: np.ndarray, tgt: np.ndarray, cn: np.ndarray, tn: np.ndarray, b: int, angle: float | None,
              rng: np.random.Generator) -> None:
    """In place, pair ``b`` of a batch of clouds (current, target) and their normals: both turned about z by
    ``angle`` (None: not turned) through the current dough's centre, shifted together up to 5 mm in x and y, and a
    tenth of each cloud's points replaced by copies of others (dropout that keeps the count)."""
    if angle is not None:
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)
        centre = cur[b].mean(axis=0) * np.array([1, 1, 0], np.float32)
        cur[b] = (cur[b] - centre) @ rot.T + centre
        tgt[b] = (tgt[b] - centre) @ rot.T + centre
        cn[b], tn[b] = cn[b] @ rot.T, tn[b] @ rot.T
    shift = np.array([*rng.uniform(-0.005, 0.005, 2), 0.0], np.float32)
    cur[b] += shift
    tgt[b] += shift
    for x, n in ((cur, cn), (tgt, tn)):
        drop = rng.choice(x.shape[1], x.shape[1] // 10, replace=False)
        keep = rng.choice(np.setdiff1d(np.arange(x.shape[1]), drop), len(drop))
        x[b, drop], n[b, drop] = x[b, keep], n[b, keep]


def augment(cfg: PolicyConfig, batch: dict, rng: np.random.Generator) -> dict:
    """The reference's augmentation of one batch (see the module's docstring); numpy in, numpy out."""
    cur, tgt = batch["current"].copy(), batch["target"].copy()
    cn, tn = batch["current_normals"].copy(), batch["target_normals"].copy()
    act = batch["actions"].copy()
    for b in range(cur.shape[0]):
        angle = float(rng.uniform(-0.25 * math.pi, 0.25 * math.pi))
        turned = _turn_action(cfg, act[b], angle)
        if turned is not None:
            act[b] = turned
        move_pair(cur, tgt, cn, tn, b, angle if turned is not None else None, rng)
    return {"current": cur, "target": tgt, "current_normals": cn, "target_normals": tn, "actions": act}


def _tensors(d: dict, idx) -> tuple:
    t = lambda k: torch.from_numpy(np.ascontiguousarray(d[k][idx]))  # noqa: E731
    return t("current"), t("current_normals"), t("target"), t("target_normals"), t("actions")


def evaluate(net: PolicyNet, cfg: PolicyConfig, d: dict) -> dict:
    """On a split: the mean loss, and per parameter the nearest bin's accuracy and the mean absolute error of the
    decoded action (angles by their period)."""
    net.eval()
    n = len(d["actions"])
    if n == 0:
        return {"pairs": 0}
    losses, preds = [], []
    with torch.no_grad():
        for lo in range(0, n, 32):
            c, cn, t, tn, a = _tensors(d, slice(lo, lo + 32))
            logits, offsets = net.heads(c, cn, t, tn)
            losses.append(float(loss(cfg, logits, offsets, a)[0]) * len(a))
            preds.append(net(c, cn, t, tn).numpy())
    pred = np.concatenate(preds)
    act = d["actions"]
    out = {"pairs": n, "loss": sum(losses) / n, "params": {}}
    for i, name in enumerate(cfg.params):
        centres = np.array(cfg.centres_of(i))
        err = pred[:, i] - act[:, i]
        if cfg.rotation[i]:
            p = cfg.period[i]
            err = (err + p / 2) % p - p / 2
        near_true = np.abs(act[:, i, None] - centres[None]).argmin(axis=1)
        near_pred = np.abs(pred[:, i, None] - centres[None]).argmin(axis=1)
        out["params"][name] = {"bin_accuracy": float((near_true == near_pred).mean()),
                               "mean_abs_error": float(np.abs(err).mean()),
                               "range": [cfg.lo[i], cfg.hi[i]]}
    return out


# What a card of another tool may differ in and still start a training: its name and where its bins lie (the
# network's shape is the same, and the offsets are learned relative to the bins, so the weights carry over)
TRANSFERABLE = ("tool", "lo", "hi", "bin_centres")


def initialise(net: PolicyNet, cfg: PolicyConfig, card_path: str) -> dict:
    """Loads the weights of the policy card ``card_path`` into ``net``; what the card says of its training, for the
    new card. A card of ``cfg``'s tool must have its bins and network exactly (a longer training of the same data);
    a card of another tool, the same action parameters, bin counts and network (a press's policy starting the
    other press's, say), its bins' places aside."""
    try:
        with open(card_path) as f:
            card = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise TrainingError(f"--init {card_path}: {e}") from None
    if card.get("format") != CARD_FORMAT or card.get("tool") not in PARAMS:
        raise TrainingError(f"--init {card_path}: not a {CARD_FORMAT} card of a learned tool "
                            f"(format {card.get('format')!r}, tool {card.get('tool')!r})")
    mine, theirs = json.loads(json.dumps(cfg.to_dict())), card.get("config") or {}
    if card["tool"] == cfg.tool and theirs != mine:
        raise TrainingError(f"--init {card_path}: its configuration (bins, widths) is not this data's: synthesise "
                            "with the card's settings (data.synth_settings)")
    differ = sorted(k for k in set(mine) | set(theirs) if k not in TRANSFERABLE and mine.get(k) != theirs.get(k))
    if differ:
        raise TrainingError(f"--init {card_path}: {card['tool']}'s network is not the shape of {cfg.tool}'s "
                            f"(they differ in {', '.join(differ)})")
    weights = Path(card_path).parent / card["weights"]
    try:
        state = torch.jit.load(str(weights)).state_dict()
        net.load_state_dict(state)
    except (RuntimeError, OSError, ValueError) as e:
        raise TrainingError(f"--init {card_path}: {weights}: {e}") from None
    t = card.get("training", {})
    return {"card": portable(os.fspath(card_path)), "tool": card["tool"], "sha256": card.get("sha256"),
            "epochs_run": t.get("epochs_run"), "minutes": t.get("minutes"), "lr": t.get("lr"),
            "history": t.get("history", [])}


class _Heads(torch.nn.Module):
    """The network's training outputs (the bins' logits, the offsets) as its forward, for DDP, which syncs the
    gradients through a module's forward."""

    def __init__(self, net: PolicyNet):
        super().__init__()
        self.net = net

    def forward(self, c, cn, t, tn):
        return self.net.heads(c, cn, t, tn)


def train(args: PolicyTrainConfig) -> Path | None:
    """Trains, evaluates and exports ``args.tool``'s policy as ``args`` says; the card's path (``None`` in a
    process of ``torchrun``'s other than the main one: :class:`~robocook.train.loop.Processes`)."""
    procs = Processes()
    say = print if procs.main else (lambda *a, **k: None)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    data = load_pairs(args.data, args.tool)
    tr, va, te = data["train"], data["valid"], data["test"]
    if len(tr["actions"]) == 0 or len(va["actions"]) == 0:
        raise TrainingError(f"{args.data}: no training or validation pairs (synthesise more sequences)")
    cfg = config_for(args.tool, tr["actions"], args.width_scale)
    net = PolicyNet(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    settings = {k: getattr(args, k) for k in ("tool", "width_scale", "lr", "weight_decay", "batch", "seed")}
    ckpt = Path(args.checkpoint or f"{args.out}/{args.tool}.ckpt")
    if ckpt.exists():
        # a training that began from a card resumes as it began, whether --init is given again or not (the card may
        # be this training's own export by now)
        begun = torch.load(ckpt, weights_only=False)["settings"].get("initialised_from")
        if begun is not None:
            settings["initialised_from"] = begun
    elif args.init is not None:
        settings["initialised_from"] = initialise(net, cfg, args.init)
    settings["pairs"] = int(len(tr["actions"]))
    run = Checkpointed(ckpt, settings, args.seed, args.epochs,
                       args.patience, args.minutes)
    run.resume({"model": net, "opt": opt})
    state, rng = run.state, run.rng
    n_params = sum(p.numel() for p in net.parameters())
    say(f"{args.tool}: {len(tr['actions'])} train, {len(va['actions'])} valid, {len(te['actions'])} test pairs; "
        f"width scale {args.width_scale}, {n_params} parameters"
        + (f"; {procs.world} processes (DDP, gloo)" if procs.world > 1 else ""), flush=True)
    heads = procs.wrap(_Heads(net))
    while procs.all(run.going()):
        net.train()
        order = rng.permutation(len(tr["actions"]))
        losses = []
        for lo in range(0, len(order), args.batch):
            idx = order[lo: lo + args.batch]
            # the whole batch drawn and augmented in every process, as one process would, each training its part
            b = augment(cfg, {k: tr[k][idx] for k in ("current", "target", "current_normals", "target_normals",
                                                      "actions")}, rng)
            part, weight = procs.part(len(idx))
            if part.stop == part.start:
                continue  # a last batch smaller than the processes (every process skips it)
            c, cn, t, tn, a = _tensors(b, part)
            logits, offsets = heads(c, cn, t, tn)
            value, _ = loss(cfg, logits, offsets, a)
            opt.zero_grad()
            (value * weight).backward()
            opt.step()
            losses.append(float(value.detach()))
            if procs.any(run.out_of_time()):
                break
        valid = evaluate(net, cfg, va)
        acc = {k: round(v["bin_accuracy"], 3) for k, v in valid["params"].items()}
        run.end_epoch(valid["loss"], net, {"model": net, "opt": opt},
                      {"train": float(np.mean(losses)), "valid": valid["loss"], "valid_bin_accuracy": acc},
                      write=procs.main)
        say(f"epoch {state['epoch']:3d}  train {np.mean(losses):.4f}  valid {valid['loss']:.4f}  bins {acc}  "
            f"{state['seconds'] / 60:.1f} min", flush=True)
    stop = run.stop_reason()
    if not procs.same_weights(net):
        raise TrainingError(f"the {procs.world} processes' weights differ: DDP did not keep them in step")
    net.load_state_dict(state["best_state"])
    if procs.world > 1:
        say(f"the weights are the same in all {procs.world} processes", flush=True)
    if not procs.main:
        procs.close()
        return None
    test = evaluate(net, cfg, te if len(te["actions"]) else va)
    test["split"] = "test" if len(te["actions"]) else "valid"
    print(json.dumps(test, indent=1), flush=True)
    with open(os.path.join(args.data, "synth.json")) as f:
        synth = json.load(f)
    card = export(net, cfg, args.out, card_format=CARD_FORMAT, input_contract=INPUT_CONTRACT,
                  data={"synth": portable(os.fspath(args.data)), "synth_settings": synth,
                        "pairs": {"train": int(len(tr["actions"])), "valid": int(len(va["actions"])),
                                  "test": int(len(te["actions"]))},
                        "pairs_from": "(s0, s1, a1), (s0, s2, a1), (s1, s2, a2) of each two-action sequence",
                        "pairs_left_out": int(data["skipped"])},
                  training={**settings, "epochs_run": state["epoch"], "best_epoch": state["best_epoch"],
                            "best_valid_loss": state["best"], "stopped_by": stop, "minutes": state["seconds"] / 60,
                            "threads": args.threads, "processes": procs.world, "parameters": n_params,
                            "size": f"{args.width_scale} of the reference's widths, single-scale grouping, set "
                                    "abstraction centres every k-th point (no FPS)",
                            "command": portable(" ".join(["python -m robocook.train.policy"] + sys.argv[1:])),
                            "torch": torch.__version__, "history": state["history"]},
                  metrics={"held_out": test})
    print(f"wrote {card}", flush=True)
    procs.close()
    return card


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m robocook.train.policy", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="a folder of robocook synth shards")
    ap.add_argument("--tool", required=True)
    ap.add_argument("--out", default="models/policy")
    ap.add_argument("--checkpoint", default=None, help="default OUT/TOOL.ckpt")
    ap.add_argument("--width-scale", type=float, default=0.25, help="of the reference's widths")
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--weight-decay", type=float, default=1e-4)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--epochs", type=int, default=50)
    ap.add_argument("--patience", type=int, default=5)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--init", default=None, metavar="CARD",
                    help="start from the weights of a policy card: this tool's (models/policy/TOOL.json), or another "
                         "tool's of the same parameters and network (the other press's, say)")
    try:
        train(PolicyTrainConfig(**vars(ap.parse_args(argv))))
    except (TrainingError, ValueError) as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
