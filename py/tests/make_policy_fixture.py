"""Writes the policy parity fixture (crates/models/tests/fixtures/policy/): a small randomly initialised rod-gripper
policy (a tenth of the reference's widths, seed 0, 60 steps towards a different action per input) exported as TorchScript with its card, inputs (current.npy and
target.npy (4, 300, 3): the real letters' initial doughs and targets) and expected.npy (4, 3), the actions PyTorch
eager computes. The Rust test (crates/models/tests/policy.rs) and the Python test (test_policy.py) both hold their
actions against it.

    python py/tests/make_policy_fixture.py
"""
import math
from pathlib import Path

import numpy as np
import torch

from robocook import graph
from robocook.data import real_data_dir
from robocook.models.card import export
from robocook.models.policy import PolicyConfig, PolicyNet, loss
from robocook.train.policy import CARD_FORMAT, INPUT_CONTRACT

OUT = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/policy"


def main() -> None:
    letters = Path(real_data_dir()) / "letters"
    current = np.stack([np.load(letters / x / "initial/surface_300.npy") for x in "RBCK"]).astype(np.float32)
    target = np.stack([np.load(letters / x / "target/target_300.npy") for x in "RBCK"]).astype(np.float32)
    torch.manual_seed(0)
    cfg = PolicyConfig(tool="gripper_sym_rod", params=["r", "theta", "d"], rotation=[False, True, False],
                       lo=[-0.03, -math.pi / 2, 0.001], hi=[0.03, math.pi / 2, 0.03], period=[0.0, math.pi, 0.0],
                       width_scale=0.1)
    net = PolicyNet(cfg)
    normals = lambda x: torch.from_numpy(np.stack([graph.normals(c) for c in x]))  # noqa: E731
    inputs = (torch.from_numpy(current), normals(current), torch.from_numpy(target), normals(target))
    # a random network gives nearly one action for every input: a few steps towards a different action for each
    # input make the fixture tell an input ignored from one used
    wanted = torch.tensor([[0.02, 1.0, 0.02], [-0.02, -1.0, 0.005], [0.0, 0.3, 0.012], [0.01, -0.5, 0.025]])
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(60):
        value, _ = loss(cfg, *net.heads(*inputs), wanted)
        opt.zero_grad()
        value.backward()
        opt.step()
    net.eval()
    with torch.no_grad():
        expected = net(torch.from_numpy(current), normals(current), torch.from_numpy(target), normals(target))
    OUT.mkdir(parents=True, exist_ok=True)
    export(net, cfg, OUT, card_format=CARD_FORMAT, input_contract=INPUT_CONTRACT,
           training={"note": "a parity fixture: 60 steps on its own four inputs (seed 0), not a policy"})
    np.save(OUT / "current.npy", current)
    np.save(OUT / "target.npy", target)
    np.save(OUT / "expected.npy", expected.numpy().astype(np.float32))
    print(expected)


if __name__ == "__main__":
    main()
