"""What every training here shares: its error, the checks of its settings, and its epochs' bookkeeping
(:class:`Checkpointed`): the best weights by validation loss, early stopping, a wall-time budget, and a checkpoint
each epoch that resumes a stopped run of the same settings; and data-parallel training over ``torchrun``'s processes
(:class:`Processes`: PyTorch's DDP on the CPU's gloo backend)."""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from robocook import RobocookError


class TrainingError(RobocookError):
    """A training that cannot start or go on: no data, data of another tool, a checkpoint that does not fit. The
    command line prints it as one line and exits 1."""


def check_whole(config, names) -> None:
    """Each of ``config``'s fields ``names`` a whole number >= 1, else ``ValueError``."""
    for name in names:
        v = getattr(config, name)
        if not (isinstance(v, int) and v >= 1):
            raise ValueError(f"{name}: a whole number >= 1, got {v!r}")


def check_positive(config, names) -> None:
    """Each of ``config``'s fields ``names`` a finite number > 0, else ``ValueError``."""
    for name in names:
        v = getattr(config, name)
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{name}: a finite number > 0, got {v!r}")


class Processes:
    """The processes a training runs in: ``torchrun --nproc_per_node N`` starts N with ``WORLD_SIZE`` and ``RANK`` in
    their environment, and they train data-parallel (PyTorch's DistributedDataParallel on the gloo backend, which
    runs on CPUs); without them, one. Every process draws the same batches and augmentations (the same seed) and
    trains on its part of each batch, each part's loss weighted by its share, so that DDP's mean of the gradients is
    the whole batch's: N processes take the steps one would, to the float rounding of the sum. Every process
    evaluates the whole validation split (their weights are the same) so that all take the same decisions; the first
    (:attr:`main`) alone writes the checkpoint, the weights and the card, and prints."""

    def __init__(self):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        if self.world > 1:
            import torch.distributed as dist

            if not dist.is_initialized():
                dist.init_process_group("gloo")

    @property
    def main(self) -> bool:
        return self.rank == 0

    def part(self, n: int) -> tuple[slice, float]:
        """This process's part of a batch of ``n`` (contiguous, the sizes as even as can be) and the weight of its
        loss (its share of the batch times the processes: DDP divides the gradients' sum by them). An empty part for
        a batch smaller than the processes."""
        lo, hi = self.rank * n // self.world, (self.rank + 1) * n // self.world
        return slice(lo, hi), (hi - lo) / n * self.world if n else 0.0

    def wrap(self, module):
        """``module`` as DDP wraps it, with more than one process (its ``forward`` then syncs the gradients)."""
        if self.world == 1:
            return module
        from torch.nn.parallel import DistributedDataParallel

        return DistributedDataParallel(module)

    def all(self, flag: bool) -> bool:
        """Whether ``flag`` holds in every process (each must ask at the same point)."""
        if self.world == 1:
            return flag
        import torch
        import torch.distributed as dist

        t = torch.tensor([0 if flag else 1])
        dist.all_reduce(t, op=dist.ReduceOp.MAX)
        return int(t) == 0

    def any(self, flag: bool) -> bool:
        """Whether ``flag`` holds in any process."""
        return not self.all(not flag)

    def same_weights(self, module) -> bool:
        """Whether ``module``'s parameters are bit for bit the same in every process (DDP keeps them so)."""
        if self.world == 1:
            return True
        import torch
        import torch.distributed as dist

        flat = torch.cat([p.detach().reshape(-1) for p in module.parameters()])
        mine, lowest = flat.clone(), flat.clone()
        dist.all_reduce(lowest, op=dist.ReduceOp.MIN)
        return self.all(bool(torch.equal(mine, lowest)))

    def close(self) -> None:
        if self.world > 1:
            import torch.distributed as dist

            dist.destroy_process_group()


class Checkpointed:
    """A training's epochs. ``state`` holds the epoch count, the best validation loss, its epoch and weights, the
    epochs since a gain, the history and the seconds spent; :meth:`resume` takes a checkpoint of the same
    ``settings`` up where it stopped, :meth:`end_epoch` records an epoch and writes the checkpoint (``.partial``,
    then renamed). The checkpoint holds ``settings``, ``state`` and each saved module's ``state_dict`` under its
    name."""

    def __init__(self, path: str | os.PathLike, settings: dict, seed: int, epochs: int, patience: int,
                 minutes: float):
        self.path = Path(path)
        self.settings = settings
        self.seed = seed
        self.epochs, self.patience, self.budget_s = epochs, patience, minutes * 60
        self.state = {"epoch": 0, "best": float("inf"), "best_epoch": -1, "stale": 0, "history": [], "seconds": 0.0,
                      "best_state": None}
        self.rng = np.random.default_rng(seed)
        self._t0 = time.perf_counter()

    def resume(self, modules: dict) -> bool:
        """Loads the checkpoint, if there is one, into ``modules`` (name -> a module, optimiser or schedule) and
        the bookkeeping; refuses one of other settings. Whether it resumed."""
        import torch

        if not self.path.exists():
            return False
        ck = torch.load(self.path, weights_only=False)
        if ck["settings"] != self.settings:
            raise TrainingError(f"{self.path}: a checkpoint of other settings {ck['settings']}; remove it or match them")
        for name, m in modules.items():
            m.load_state_dict(ck[name])
        self.state = ck["state"]
        self.rng = np.random.default_rng([self.seed, self.state["epoch"]])
        print(f"resumed from {self.path} at epoch {self.state['epoch']}", flush=True)
        return True

    def going(self) -> bool:
        """Whether another epoch is due (epochs, patience and the budget left); starts its clock."""
        s = self.state
        self._t0 = time.perf_counter()
        return s["epoch"] < self.epochs and s["stale"] < self.patience and s["seconds"] < self.budget_s

    def out_of_time(self) -> bool:
        """Whether the budget ran out during this epoch."""
        return self.state["seconds"] + time.perf_counter() - self._t0 > self.budget_s

    def end_epoch(self, valid: float, model, saved: dict, record: dict, extra: dict | None = None,
                  write: bool = True) -> None:
        """Records an epoch of validation loss ``valid`` (``model``'s weights kept if it is the best), its history
        entry (``record`` between the epoch and the seconds), and writes the checkpoint (unless ``write`` is false:
        a process other than the main one): ``saved`` (name -> a module, optimiser or schedule) by their
        ``state_dict`` and ``extra`` as they are."""
        import torch

        s = self.state
        s["epoch"] += 1
        s["seconds"] += time.perf_counter() - self._t0
        if valid < s["best"]:
            s.update(best=valid, best_epoch=s["epoch"], stale=0,
                     best_state={k: v.clone() for k, v in model.state_dict().items()})
        else:
            s["stale"] += 1
        s["history"].append({"epoch": s["epoch"], **record, "seconds": s["seconds"]})
        if not write:
            return
        tmp = self.path.with_suffix(".partial")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"settings": self.settings, **(extra or {}), **{k: m.state_dict() for k, m in saved.items()},
                    "state": s}, tmp)
        os.replace(tmp, self.path)

    def stop_reason(self) -> str:
        s = self.state
        return "epochs" if s["epoch"] >= self.epochs else "early stop" if s["stale"] >= self.patience else "time budget"
