"""The PyTorch side of bench/dynamics.sh: writes width-W random networks for the two schedules (t3_rigid: a gripper
action, 5 steps of t = 3; t1: the rollers' 15 steps of t = 1) on the parity fixture's input into DIR, then times
their rollouts in PyTorch eager and TorchScript from Python (median of REPEATS), and prints JSON.

    python bench/dynamics_python.py DIR WIDTH [REPEATS]
"""
import json
import shutil
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from robocook.models.card import export
from robocook.models.dynamics import DynamicsConfig, DynamicsGNN, rollout

FIXTURES = Path(__file__).resolve().parents[1] / "crates/models/tests/fixtures/dynamics"


def timed(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(out: str, width: int, repeats: int) -> None:
    torch.set_num_threads(2)
    out = Path(out)
    res = {"width": width, "torch": torch.__version__, "threads": torch.get_num_threads()}
    for case, kw in (("t3_rigid", {}), ("t1", dict(t=1, rigid=False))):
        torch.manual_seed(0)
        config = DynamicsConfig.for_tool("gripper_sym_rod", width=width, **kw)
        model = DynamicsGNN(config).eval()
        d = out / case
        export(model, config, d)
        for f in ("dough.npy", "tool.npy"):
            shutil.copy(FIXTURES / "t3_rigid" / f, d / f)
        dough = torch.from_numpy(np.load(d / "dough.npy"))[None]
        tool = torch.from_numpy(np.load(d / "tool.npy"))[None]
        scripted = torch.jit.load(str(d / "gripper_sym_rod.pt"))
        with torch.no_grad():
            res[case] = {
                "eager_ms": 1e3 * timed(lambda: rollout(model, config, dough, tool), repeats),
                "torchscript_python_ms": 1e3 * timed(lambda: rollout(scripted, config, dough, tool), repeats),
                "eager_batch3_ms": 1e3 * timed(lambda: rollout(model, config, dough.expand(3, -1, -1).contiguous(),
                                                                tool.expand(3, -1, -1, -1).contiguous()), repeats),
            }
    print(json.dumps(res))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 30)
