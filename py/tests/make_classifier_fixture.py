"""Writes the tool classifier's parity fixture (crates/models/tests/fixtures/classifier/): a small randomly
initialised classifier (a tenth of the reference's widths, seed 0, 60 steps towards a different class per input, so
that its outputs tell the inputs apart) exported as TorchScript with its card, inputs (current.npy and target.npy
(4, 300, 3): the real letters' initial doughs and targets) and expected.npy (4, 15), the probabilities PyTorch eager
computes. The Rust test (crates/models/tests/classifier.rs) and the Python test (test_classifier.py) both hold their
outputs against it.

    python py/tests/make_classifier_fixture.py
"""
from pathlib import Path

import numpy as np
import torch

from robocook import graph
from robocook.data import real_data_dir
from robocook.models.card import export
from robocook.models.classifier import ClassifierConfig, ClassifierNet
from robocook.train.classifier import CARD_FORMAT, INPUT_CONTRACT

OUT = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/classifier"


def main() -> None:
    letters = Path(real_data_dir()) / "letters"
    current = np.stack([np.load(letters / x / "initial/surface_300.npy") for x in "RBCK"]).astype(np.float32)
    target = np.stack([np.load(letters / x / "target/target_300.npy") for x in "RBCK"]).astype(np.float32)
    torch.manual_seed(0)
    cfg = ClassifierConfig(width_scale=0.1)
    net = ClassifierNet(cfg)
    normals = lambda x: torch.from_numpy(np.stack([graph.normals(c) for c in x]))  # noqa: E731
    inputs = (torch.from_numpy(current), normals(current), torch.from_numpy(target), normals(target))
    wanted = torch.tensor([1, 6, 0, 9])
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(60):
        value = torch.nn.functional.cross_entropy(net.logits(*inputs), wanted)
        opt.zero_grad()
        value.backward()
        opt.step()
    net.eval()
    with torch.no_grad():
        expected = net(*inputs)
    OUT.mkdir(parents=True, exist_ok=True)
    export(net, cfg, OUT, card_format=CARD_FORMAT, input_contract=INPUT_CONTRACT,
           training={"note": "a parity fixture: 60 steps on its own four inputs (seed 0), not a classifier"})
    np.save(OUT / "current.npy", current)
    np.save(OUT / "target.npy", target)
    np.save(OUT / "expected.npy", expected.numpy().astype(np.float32))
    print(expected.argmax(dim=1), expected.max(dim=1).values)


if __name__ == "__main__":
    main()
