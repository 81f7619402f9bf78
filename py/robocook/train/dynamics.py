"""Train a tool's dynamics GNN on a dataset built by :func:`robocook.data.build_dataset`, evaluate it on the held-out
episodes, and export it with its model card.

    python -m robocook.train.dynamics --data DATA_DIR --tool gripper_sym_rod --out models/dynamics \\
        [--width 64] [--minutes 45] [--epochs 200] [--windows 4] [--steps 2] [--checkpoint CKPT] [--init CKPT]

Loss: 0.5 Chamfer + 0.5 exact EMD (the assignment from ``robocook.metrics``), summed over a 2-step rollout from a
random window of each sequence. Adam with ReduceLROnPlateau (0.8, patience 3) on the validation loss, early stop
after 10 epochs without a gain, and a wall-time budget. The checkpoint (written each epoch) resumes an interrupted
run with the same settings.

Whole actions (the rollers): ``--steps 15 --windows 1 --init CKPT`` fine-tunes a 2-step training's best weights on
the rollout of each whole action (the loss summed over its 15 steps). A roller's observations in the middle of an
action show the dough lower than it is once the roller has left (most likely hidden in part by the roller and cut
back by the tool-penetration removal); trained on 2-step windows the model learns that dip as motion that lasts
(the tool gone, nothing moves any more) and predicted whole actions worse than no change (Chamfer 6.94 mm against
6.65 on the large roller's held-out actions). Trained on whole actions it learns where the dough ends. ``--init``
may name another tool's checkpoint of the same network shape (the small roller starts from the large one's).
"""
from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import pickle
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from robocook import metrics
from robocook.models.card import export, portable
from robocook.models.dynamics import DynamicsConfig, DynamicsGNN, rollout
from robocook.train.loop import Checkpointed, Processes, TrainingError, check_positive, check_whole

KEYFRAMES = 16


@dataclasses.dataclass
class TrainConfig:
    """Everything a training run is made with; saved in its checkpoint and in the model card (``training.config``).
    Checked when made: a bad value raises ``ValueError`` before any data is read."""

    data: str
    """A dataset of :func:`robocook.data.build_dataset`."""
    tool: str
    out: str = "models/dynamics"
    """Where the TorchScript weights and the card go."""
    checkpoint: str | None = None
    """The checkpoint written each epoch (default ``OUT/TOOL.ckpt``); an existing one of the same settings resumes."""
    width: int = 64
    """Hidden width (the reference's: 150)."""
    lr: float = 1e-3
    batch: int = 4
    windows: int = 4
    """Random rollout windows per sequence per epoch."""
    steps: int = 2
    """Rollout steps per window (15 with one window: whole actions)."""
    init: str | None = None
    """Start from the best weights of this checkpoint (fine-tuning; this tool's or another's of the same shape)."""
    epochs: int = 200
    patience: int = 10
    """Early stop after this many epochs without a validation gain."""
    minutes: float = 45.0
    """Wall-time budget of the training."""
    threads: int = 2
    seed: int = 0

    def __post_init__(self):
        from robocook import TOOLS
        if self.tool not in TOOLS:
            raise ValueError(f"tool: {self.tool!r} is not one of the 15 ({', '.join(TOOLS)})")
        check_whole(self, ("width", "batch", "windows", "steps", "epochs", "patience", "threads"))
        check_positive(self, ("lr",))
        if not (self.minutes > 0):
            raise ValueError(f"minutes: > 0, got {self.minutes!r}")
        if self.seed < 0:
            raise ValueError(f"seed: >= 0, got {self.seed!r}")
        if self.steps * DynamicsConfig.for_tool(self.tool).t > KEYFRAMES - 1:
            raise ValueError(f"steps: {self.steps} steps of {self.tool}'s model span more than the "
                             f"{KEYFRAMES} keyframes of an action")


def load_part(data_dir: str | os.PathLike, part: str, tool: str) -> dict:
    """One split of a dataset: ``particles`` (S, K, N, 3), ``tool`` (S, K, M, 3), ``end_again`` (S, N, 3) and the
    sample ``names``, for the samples of ``tool``."""
    files = sorted(glob.glob(os.path.join(os.fspath(data_dir), part, "*.npz")))
    files = [f for f in files if not f.endswith(".partial.npz")]
    parts, tools, ends, names = [], [], [], []
    for f in files:
        with np.load(f) as z:
            if str(z["tool"]) != tool:
                continue
            parts.append(z["particles"])
            tools.append(z["tool_particles"])
            ends.append(z["end_again"])
            names.append(os.path.basename(f))
    if not names:
        return {"particles": np.zeros((0, KEYFRAMES, 0, 3), np.float32), "tool": np.zeros((0, KEYFRAMES, 0, 3),
                np.float32), "end_again": np.zeros((0, 0, 3), np.float32), "names": []}
    return {"particles": np.stack(parts).astype(np.float32), "tool": np.stack(tools).astype(np.float32),
            "end_again": np.stack(ends).astype(np.float32), "names": names}


def chamfer_t(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Differentiable Chamfer distance per scene (the metric of ``robocook.metrics.chamfer``): (B,)."""
    d = torch.cdist(a, b)
    return d.min(dim=2).values.mean(dim=1) + d.min(dim=1).values.mean(dim=1)


def emd_t(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Exact EMD per scene with the optimal matching found in Rust and the distance differentiable in ``a``: (B,)."""
    _, assign = metrics.emd_batch(a.detach().numpy(), b.detach().numpy())
    idx = torch.from_numpy(assign).unsqueeze(-1).expand(-1, -1, 3)
    return (a - torch.gather(b, 1, idx)).norm(dim=2).mean(dim=1)


def loss_fn(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return 0.5 * chamfer_t(pred, target) + 0.5 * emd_t(pred, target)


def windows(n_seq: int, t: int, rollout_steps: int) -> list[tuple[int, int]]:
    """Every (sequence, first keyframe) of a ``rollout_steps``-step window."""
    last = KEYFRAMES - 1 - rollout_steps * t
    return [(s, i) for s in range(n_seq) for i in range(last + 1)]


def window_loss(model, config, data: dict, batch: list[tuple[int, int]], steps: int) -> torch.Tensor:
    t = config.t
    seq = np.array([s for s, _ in batch])
    start = np.array([i for _, i in batch])
    span = steps * t + 1
    kf = start[:, None] + np.arange(span)[None]  # (B, span)
    dough = torch.from_numpy(data["particles"][seq, start])
    tool = torch.from_numpy(data["tool"][seq[:, None], kf])
    preds = rollout(model, config, dough, tool)
    target = data["particles"]
    total = torch.zeros(len(batch))
    for k, p in enumerate(preds):
        total = total + loss_fn(p, torch.from_numpy(target[seq, start + (k + 1) * t]))
    return total.mean()


def evaluate(model, config, data: dict, per_sample: bool = False) -> dict:
    """Accuracy on whole actions: the prediction of the action's 15 keyframe intervals from its first keyframe
    against the observed end, next to the no-change guess (the start) and the floor (the end observed a second time,
    other camera noise and sampling seed). Means over the samples, m; with ``per_sample`` also each sample's figures
    (``per_sample[row][metric]``, in the samples' order)."""
    rows = {k: {"chamfer": [], "emd": []} for k in ("gnn", "no_change", "floor")}
    n = len(data["names"])
    with torch.no_grad():
        for lo in range(0, n, 8):
            sl = slice(lo, min(n, lo + 8))
            preds = rollout(model, config, torch.from_numpy(data["particles"][sl, 0]),
                            torch.from_numpy(data["tool"][sl]))
            end = data["particles"][sl, -1]
            for name, guess in (("gnn", preds[-1].numpy()), ("no_change", data["particles"][sl, 0]),
                                ("floor", data["end_again"][sl])):
                rows[name]["chamfer"] += list(metrics.chamfer_batch(np.ascontiguousarray(guess), end))
                rows[name]["emd"] += list(metrics.emd_batch(np.ascontiguousarray(guess), end)[0])
    out = {k: {m: float(np.mean(v)) if v else float("nan") for m, v in r.items()} for k, r in rows.items()}
    out["samples"] = n
    gap = out["no_change"]["chamfer"] - out["floor"]["chamfer"]
    out["gap_closed_chamfer"] = float((out["no_change"]["chamfer"] - out["gnn"]["chamfer"]) / gap) if gap > 0 else None
    if per_sample:
        out["per_sample"] = {k: {m: [float(x) for x in v] for m, v in r.items()} for k, r in rows.items()}
    return out


def read_init(path: str) -> dict:
    """The checkpoint ``--init`` names; :class:`TrainingError` where it is missing or not a training checkpoint."""
    try:
        init = torch.load(path, weights_only=False)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as e:
        raise TrainingError(f"--init {path}: not a readable training checkpoint ({type(e).__name__}: {e})") from None
    if not (isinstance(init, dict) and isinstance(init.get("settings"), dict) and isinstance(init.get("state"), dict)
            and init["state"].get("best_state")):
        raise TrainingError(f"--init {path}: not a readable training checkpoint (no settings and best weights of "
                            "robocook.train.dynamics in it)")
    return init


def started_from(path: str, init: dict) -> dict:
    """What a fine-tuning started from (``init``, the checkpoint read from ``path``), for its model card: the earlier
    training's settings, cost and history."""
    st = init["state"]
    return {"checkpoint": portable(os.fspath(path)), **init["settings"], "epochs_run": st["epoch"],
            "best_epoch": st["best_epoch"], "best_valid_loss": st["best"], "minutes": st["seconds"] / 60,
            "history": st["history"]}


class _WindowLoss(nn.Module):
    """The rollout loss of a batch of windows as a module's forward, for DDP, which syncs the gradients through its
    module's forward (the model itself is called once per rollout step)."""

    def __init__(self, model, config, data: dict, steps: int):
        super().__init__()
        self.model, self.config, self.data, self.steps = model, config, data, steps

    def forward(self, batch: list[tuple[int, int]]) -> torch.Tensor:
        return window_loss(self.model, self.config, self.data, batch, self.steps)


def train(args: TrainConfig) -> Path | None:
    """Trains, evaluates and exports ``args.tool``'s model as ``args`` says; the card's path (``None`` in a process of
    ``torchrun``'s other than the main one: :class:`~robocook.train.loop.Processes`). Raises
    :class:`TrainingError` where the data or a checkpoint does not fit."""
    procs = Processes()
    say = print if procs.main else (lambda *a, **k: None)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    config = DynamicsConfig.for_tool(args.tool, width=args.width)
    train_d = load_part(args.data, "train", args.tool)
    valid_d = load_part(args.data, "valid", args.tool)
    test_d = load_part(args.data, "test", args.tool)
    if not train_d["names"] or not valid_d["names"]:
        raise TrainingError(f"{args.data}: no {args.tool} samples in train/ or valid/ (build_dataset first)")
    if train_d["tool"].shape[2] != config.n_tool or train_d["particles"].shape[2] != config.n_dough:
        raise TrainingError(f"{args.data}: samples have {train_d['tool'].shape[2]} tool and "
                            f"{train_d['particles'].shape[2]} dough particles; {args.tool}'s model takes "
                            f"{config.n_tool} and {config.n_dough}")
    model = DynamicsGNN(config)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.8, patience=3)
    settings = {k: getattr(args, k) for k in ("tool", "width", "lr", "batch", "windows", "seed", "steps")}
    run = Checkpointed(args.checkpoint or f"{args.out}/{args.tool}.ckpt", settings, args.seed, args.epochs,
                       args.patience, args.minutes)
    # the checkpoint a fine-tuning starts from: its weights when this run is not resumed, its record for the card
    init = read_init(args.init) if args.init else None
    saved = {"model": model, "opt": opt, "sched": sched}
    if not run.resume(saved) and init is not None:
        # fine-tuning: the best weights of another training's checkpoint (this tool's, or another tool's of the same
        # network shape: the two rollers differ only in their particle counts), a fresh optimiser and schedule
        weights = {k: v for k, v in init["state"]["best_state"].items() if k != "groups"}  # groups: this tool's
        try:
            missing = model.load_state_dict(weights, strict=False).missing_keys
        except RuntimeError as e:
            raise TrainingError(f"{args.init}: its weights do not fit {args.tool}'s network at width {args.width}: {e}") from None
        if set(missing) - {"groups"}:
            raise TrainingError(f"{args.init}: lacks {sorted(set(missing) - {'groups'})} of {args.tool}'s network")
        print(f"started from {args.init}'s best weights ({init['settings']['tool']}, epoch "
              f"{init['state']['best_epoch']})", flush=True)
    n_params = sum(p.numel() for p in model.parameters())
    say(f"{args.tool}: {len(train_d['names'])} train, {len(valid_d['names'])} valid, {len(test_d['names'])} test "
        f"sequences; width {config.width}, t {config.t}, {n_params} parameters"
        + (f"; {procs.world} processes (DDP, gloo)" if procs.world > 1 else ""), flush=True)
    valid_w = windows(len(valid_d["names"]), config.t, args.steps)
    state, rng = run.state, run.rng
    train_loss = procs.wrap(_WindowLoss(model, config, train_d, args.steps))
    while procs.all(run.going()):
        model.train()
        # each epoch: `windows` random windows of every training sequence
        all_w = windows(len(train_d["names"]), config.t, args.steps)
        per_seq = len(all_w) // len(train_d["names"])
        picks = [s * per_seq + j for s in range(len(train_d["names"]))
                 for j in rng.choice(per_seq, size=min(args.windows, per_seq), replace=False)]
        rng.shuffle(picks)
        losses = []
        for lo in range(0, len(picks), args.batch):
            batch = [all_w[i] for i in picks[lo: lo + args.batch]]
            # every process draws the whole batch, as one would, and trains its part
            part, weight = procs.part(len(batch))
            if part.stop == part.start:
                continue  # a last batch smaller than the processes (every process skips it)
            loss = train_loss(batch[part])
            opt.zero_grad()
            (loss * weight).backward()
            opt.step()
            losses.append(float(loss.detach()))
        model.eval()
        with torch.no_grad():
            vl = [float(window_loss(model, config, valid_d, valid_w[lo: lo + 16], args.steps)) * len(valid_w[lo: lo + 16])
                  for lo in range(0, len(valid_w), 16)]
        valid = sum(vl) / len(valid_w)
        sched.step(valid)
        run.end_epoch(valid, model, saved, {"train": float(np.mean(losses)), "valid": valid,
                                            "lr": opt.param_groups[0]["lr"]}, extra={"config": dataclasses.asdict(args)},
                      write=procs.main)
        say(f"epoch {state['epoch']:3d}  train {np.mean(losses):.5f}  valid {valid:.5f}  "
            f"lr {opt.param_groups[0]['lr']:.2e}  {state['seconds'] / 60:.1f} min", flush=True)
    stop = run.stop_reason()
    if not procs.same_weights(model):
        raise TrainingError(f"the {procs.world} processes' weights differ: DDP did not keep them in step")
    if procs.world > 1:
        say(f"the weights are the same in all {procs.world} processes", flush=True)
    if not procs.main:
        procs.close()
        return None
    model.load_state_dict(state["best_state"])
    model.eval()
    acc = evaluate(model, config, test_d if test_d["names"] else valid_d)
    acc["split"] = "test" if test_d["names"] else "valid"
    print(json.dumps(acc, indent=1), flush=True)
    with open(os.path.join(args.data, "dataset.json")) as f:
        ds = json.load(f)
    card = export(model, config, args.out,
                  data={"dataset": portable(os.fspath(args.data)), "collect_dir": portable(ds.get("collect_dir")),
                        "episodes": {k: len(v) for k, v in ds["episodes"].items()},
                        "sequences": {"train": len(train_d["names"]), "valid": len(valid_d["names"]),
                                      "test": len(test_d["names"])}, "keyframes": KEYFRAMES,
                        "observations": "perceived particles (robocook perception on the simulated cameras)"},
                  training={**settings, "epochs_run": state["epoch"], "best_epoch": state["best_epoch"],
                            "best_valid_loss": state["best"], "stopped_by": stop, "minutes": state["seconds"] / 60,
                            "threads": args.threads, "processes": procs.world, "parameters": n_params,
                            "loss": "0.5 chamfer + 0.5 emd",
                            "command": portable(" ".join(["python -m robocook.train.dynamics"] + sys.argv[1:])),
                            "config": {k: portable(v) if isinstance(v, str) else v
                                       for k, v in dataclasses.asdict(args).items()},
                            "torch": torch.__version__, "history": state["history"],
                            **({"started_from": started_from(args.init, init)} if init is not None else {})},
                  metrics={"whole_action": acc})
    print(f"wrote {card}", flush=True)
    procs.close()
    return card


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m robocook.train.dynamics", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="a dataset of robocook.data.build_dataset")
    ap.add_argument("--tool", required=True)
    ap.add_argument("--out", default="models/dynamics", help="where the TorchScript weights and card go")
    ap.add_argument("--checkpoint", default=None, help="default OUT/TOOL.ckpt")
    ap.add_argument("--width", type=int, default=64, help="hidden width (the reference: 150)")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--windows", type=int, default=4, help="random rollout windows per sequence per epoch")
    ap.add_argument("--steps", type=int, default=2, help="rollout steps per window")
    ap.add_argument("--init", default=None, metavar="CKPT",
                    help="start from the best weights of another checkpoint of the same width, this tool's or "
                         "another's of the same network shape (fine-tuning)")
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--patience", type=int, default=10, help="early stop after this many epochs without gain")
    ap.add_argument("--minutes", type=float, default=45.0, help="wall-time budget of training")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    try:
        config = TrainConfig(**vars(ap.parse_args(argv)))
        train(config)
    except (TrainingError, ValueError) as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
