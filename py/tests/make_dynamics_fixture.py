"""Writes the dynamics parity fixtures (crates/models/tests/fixtures/dynamics/{t3_rigid,t1}/): a small randomly
initialised network (width 16, seed 0) exported as TorchScript with its card, an input (dough.npy (300, 3), tool.npy
(16, M, 3): a perceived rod-gripper action) and expected.npy, the rollout computed by PyTorch eager. The Rust test
(crates/planner/tests/gnn.rs) and the Python test (test_models.py) both hold their rollouts against it.

    python py/tests/make_dynamics_fixture.py SAMPLE.npz    # a dataset sample of gripper_sym_rod with contact
"""
import sys
from pathlib import Path

import numpy as np
import torch

from robocook.models.card import export
from robocook.models.dynamics import DynamicsConfig, DynamicsGNN, rollout

OUT = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/dynamics"


def main(sample: str) -> None:
    z = np.load(sample)
    dough = np.ascontiguousarray(z["particles"][0], np.float32)
    tool = np.ascontiguousarray(z["tool_particles"], np.float32)
    for case, kw in (("t3_rigid", {}), ("t1", dict(t=1, rigid=False))):
        torch.manual_seed(0)
        config = DynamicsConfig.for_tool("gripper_sym_rod", width=16, **kw)
        model = DynamicsGNN(config).eval()
        # a random network barely moves the dough: scale the output layers so that the fixture moves it by mm
        with torch.no_grad():
            model.non_rigid[-1].weight.mul_(40.0)
            model.rigid_head[-1].weight.mul_(40.0)
        with torch.no_grad():
            preds = rollout(model, config, torch.from_numpy(dough[None]), torch.from_numpy(tool[None]))
        d = OUT / case
        export(model, config, d, data={"fixture": "random weights, width 16, seed 0"})
        np.save(d / "dough.npy", dough)
        np.save(d / "tool.npy", tool)
        np.save(d / "expected.npy", torch.cat(preds).numpy())
        print(case, "moved", float(np.abs(preds[-1][0].numpy() - dough).max()))


if __name__ == "__main__":
    main(sys.argv[1])
