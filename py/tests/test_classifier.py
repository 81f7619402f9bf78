"""The tool classifier and its training: TorchScript equals the eager module and the parity fixture, it learns to
tell two tools' pairs apart, the pairs are every (earlier, later) pair labelled with the next action's tool, and a
small training ends in TorchScript weights, a card and the confusion matrix's picture."""
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from robocook import graph  # noqa: E402
from robocook.models.classifier import TOOLS, ClassifierConfig, ClassifierNet  # noqa: E402
from robocook.train import classifier as tc  # noqa: E402

FIXTURE = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/classifier"


def normals(x):
    return torch.from_numpy(np.stack([graph.normals(c) for c in x]))


def test_the_parity_fixture_holds_and_torchscript_equals_the_eager_network():
    card = json.loads((FIXTURE / "tool_classifier.json").read_text())
    assert card["format"] == tc.CARD_FORMAT and card["config"]["classes"] == TOOLS
    scripted = torch.jit.load(str(FIXTURE / card["weights"]))
    cur, tgt = np.load(FIXTURE / "current.npy"), np.load(FIXTURE / "target.npy")
    inputs = (torch.from_numpy(cur), normals(cur), torch.from_numpy(tgt), normals(tgt))
    with torch.no_grad():
        got = scripted(*inputs).numpy()
    assert np.abs(got - np.load(FIXTURE / "expected.npy")).max() <= 1e-5
    assert scripted.shape() == [300, 15]
    torch.manual_seed(1)
    net = ClassifierNet(ClassifierConfig(width_scale=0.1)).eval()
    with torch.no_grad():
        assert (net(*inputs) - torch.jit.script(net)(*inputs)).abs().max() <= 1e-6


def blob(rng, b, squash=1.0):
    x = rng.normal(size=(b, 300, 3)).astype(np.float32) * np.float32([0.02, 0.02, 0.01 * squash])
    return x + np.float32([0.39, -0.06, 0.02])


def write_synth(folder, tool, rng, sequences=20):
    """Two-action sequences: a press flattens the blob (z halves), a roller stretches it along x (x doubles)."""
    d = folder / "shard_00000"
    d.mkdir(parents=True)
    start = blob(rng, sequences)
    centre = start.mean(axis=1, keepdims=True)
    if tool == "press_square":
        step = lambda s: centre + (s - centre) * np.float32([1.1, 1.1, 0.5])  # noqa: E731
    else:
        step = lambda s: centre + (s - centre) * np.float32([2.0, 0.9, 0.9])  # noqa: E731
    s1 = step(start)
    states = np.stack([s1, step(s1)], axis=1)
    states[0, 0] = start[0]  # an action that missed the dough: the pairs it starts are left out
    np.save(d / "start.npy", start)
    np.save(d / "states.npy", states)
    np.save(d / "actions.npy", np.zeros((sequences, 2, 3), np.float32))
    (d / "shard.json").write_text(json.dumps({"tool": tool, "first_sequence": 0, "sequences": sequences,
                                              "actions": 2, "params": 3}))
    (folder / "synth.json").write_text(json.dumps({"tool": tool}))


def write_run(run, rng, tools):
    for k, tool in enumerate(["start"] + tools):
        d = run / (f"{k:03d}" if k == 0 else f"{k:03d}_{tool}")
        d.mkdir(parents=True)
        np.save(d / "surface_300.npy", blob(rng, 1, squash=1.0 - 0.2 * k)[0])


def test_pairs_are_every_earlier_later_pair_labelled_with_the_next_tool(tmp_path):
    rng = np.random.default_rng(0)
    write_run(tmp_path / "runs/run_000", rng, ["cutter_planar", "spatula_small", "hook"])
    pairs = tc.subgoal_pairs(tmp_path / "runs/run_000")
    # 4 states: (0,1) (0,2) (0,3) cutter; (1,2) (1,3) spatula; (2,3) hook
    assert [TOOLS[i] for i in pairs["label"]] == ["cutter_planar"] * 3 + ["spatula_small"] * 2 + ["hook"]
    write_synth(tmp_path / "synth/press_square", "press_square", rng)
    s = tc.synth_pairs(tmp_path / "synth", per_tool=1000)
    # 3 pairs a sequence, sequences 8 and 18 validate, 9 and 19 test; sequence 0's first action missed: its 2 pairs
    # are left out
    assert [len(s[k]["label"]) for k in tc.SPLITS] == [3 * 16 - 2, 6, 6]
    assert len(tc.synth_pairs(tmp_path / "synth", per_tool=5)["train"]["label"]) <= 5 + 2
    with pytest.raises(tc.TrainingError, match="no robocook synth"):
        tc.synth_pairs(tmp_path / "runs", per_tool=10)
    write_run(tmp_path / "bad/run_000", rng, ["whisk"])
    with pytest.raises(tc.TrainingError, match="whisk"):
        tc.subgoal_pairs(tmp_path / "bad/run_000")


def test_a_small_training_tells_two_tools_apart_and_exports_weights_a_card_and_a_picture(tmp_path):
    rng = np.random.default_rng(0)
    write_synth(tmp_path / "synth/press_square", "press_square", rng, 40)
    write_synth(tmp_path / "synth/roller_large", "roller_large", rng, 40)
    for k in range(2):
        write_run(tmp_path / f"runs/run_{k:03d}", rng, ["cutter_planar", "hook"])
    cfg = tc.ClassifierTrainConfig(synth=str(tmp_path / "synth"), subgoals=[str(tmp_path / "runs")],
                                   out=str(tmp_path / "out"), epochs=15, patience=15, minutes=3.0,
                                   width_scale=0.1, lr=3e-3)
    card_path = tc.train(cfg)
    card = json.loads(card_path.read_text())
    assert card["format"] == "robocook-classifier/1" and card["config"]["classes"] == TOOLS
    held = card["metrics"]["held_out"]
    # test: sequences 9 and 19 and 29 and 39 of each tool (12 pairs each) and run_001's 3 pairs (odd runs test)
    assert held["pairs"] == 2 * 12 + 3
    assert card["metrics"]["held_out_by_source"]["synthetic"]["accuracy"] >= 0.9, held
    assert card["data"]["train_pairs_per_tool"]["cutter_planar"] == 2
    svg = (card_path.parent / card["metrics"]["confusion_picture"]).read_text()
    assert svg.startswith("<svg") and "press_square" in svg and "share of row" in svg
    scripted = torch.jit.load(str(card_path.parent / card["weights"]))
    x = torch.from_numpy(blob(rng, 2))
    p = scripted(x, normals(x.numpy()), x, normals(x.numpy()))
    assert p.shape == (2, 15) and torch.allclose(p.sum(dim=1), torch.ones(2))
    with pytest.raises(ValueError, match="--synth, --subgoals"):
        tc.ClassifierTrainConfig()


def test_python_loads_the_classifier_and_a_policy_and_refuses_mismatches(tmp_path):
    import shutil

    from robocook.models import ModelError, load_classifier, load_policy

    cls = load_classifier(FIXTURE)
    cur, tgt = np.load(FIXTURE / "current.npy"), np.load(FIXTURE / "target.npy")
    assert np.abs(cls.probabilities(cur, tgt) - np.load(FIXTURE / "expected.npy")).max() <= 1e-5
    cands = cls.candidates(cur[0], tgt[0])
    assert cands[0][0] == "gripper_sym_rod" and len(cands) >= 3
    policy_dir = FIXTURE.parent / "policy"
    pol = load_policy("gripper_sym_rod", policy_dir)
    assert np.abs(pol.act(cur, tgt) - np.load(policy_dir / "expected.npy")).max() <= 1e-5
    assert pol.params == ["r", "theta", "d"] and pol.act(cur[1], tgt[1]).shape == (3,)
    with pytest.raises(ValueError, match="non-finite"):
        cur_nan = cur[0].copy()
        cur_nan[0, 0] = np.nan
        cls.probabilities(cur_nan, tgt[0])
    with pytest.raises(ValueError, match=r"\(300, 3\)"):
        pol.act(cur[0][:200], tgt[0])
    with pytest.raises(ModelError, match="robocook-classifier/1"):
        shutil.copy(policy_dir / "gripper_sym_rod.json", tmp_path / "tool_classifier.json")
        load_classifier(tmp_path)
    shutil.copy(FIXTURE / "tool_classifier.json", tmp_path / "tool_classifier.json")
    shutil.copy(policy_dir / "gripper_sym_rod.pt", tmp_path / "tool_classifier.pt")
    with pytest.raises(ModelError, match="SHA-256"):
        load_classifier(tmp_path)
    with pytest.raises(ModelError, match="no model card"):
        load_policy("roller_large", policy_dir)


def test_the_shipped_classifier_and_policies_load_from_python():
    from robocook.models import load_classifier, load_policy, models_dir

    cls = load_classifier()
    cur, tgt = np.load(FIXTURE / "current.npy"), np.load(FIXTURE / "target.npy")
    p = cls.probabilities(cur, tgt)
    assert p.shape == (4, 15) and np.allclose(p.sum(axis=1), 1.0, atol=1e-4)
    for card in sorted((models_dir() / "policy").glob("*.json")):
        policy = load_policy(card.stem)
        assert policy.act(cur[0], tgt[0]).shape == (len(policy.params),)
