"""The dynamics GNN in PyTorch: parity with the shipped-format fixtures the Rust side also checks, the model card's
checks, and a small training run end to end (dataset files -> training -> TorchScript + card -> load_dynamics)."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from robocook import RobocookError  # noqa: E402
from robocook.models import ModelError, load_dynamics  # noqa: E402
from robocook.models.dynamics import DynamicsConfig, DynamicsGNN, rollout  # noqa: E402

FIXTURES = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/dynamics"
CASES = ["t3_rigid", "t1"]


@pytest.mark.parametrize("case", CASES)
def test_torchscript_and_eager_rollouts_match_the_fixture_to_1e_5(case):
    d = FIXTURES / case
    model = load_dynamics("gripper_sym_rod", d)
    dough, tool = np.load(d / "dough.npy"), np.load(d / "tool.npy")
    expected = np.load(d / "expected.npy")
    scripted = model.rollout(dough, tool)
    assert scripted.shape == expected.shape == (15 // model.config.t, 300, 3)
    assert np.abs(scripted - expected).max() <= 1e-5
    # the same weights in an eager module
    eager = DynamicsGNN(model.config).eval()
    eager.load_state_dict(model.module.state_dict())
    with torch.no_grad():
        preds = rollout(eager, model.config, torch.from_numpy(dough[None]), torch.from_numpy(tool[None]))
    assert np.abs(torch.cat(preds).numpy() - expected).max() <= 1e-5
    assert np.abs(expected[-1] - dough).max() > 1e-4, "the fixture should move the dough"


def test_a_batch_rolls_out_each_candidate_as_alone():
    d = FIXTURES / "t3_rigid"
    model = load_dynamics("gripper_sym_rod", d)
    dough, tool = np.load(d / "dough.npy"), np.load(d / "tool.npy")
    still = np.repeat(tool[:1], len(tool), axis=0)
    out = model.rollout(np.stack([dough, dough]), np.stack([tool, still]))
    assert out.shape == (2, 5, 300, 3)
    assert np.abs(out[0] - np.load(d / "expected.npy")).max() <= 1e-5
    assert np.abs(out[1] - out[0]).max() > 1e-4


def _copy(tmp_path, name="m"):
    d = tmp_path / name
    shutil.copytree(FIXTURES / "t3_rigid", d)
    return d


def test_bad_models_and_inputs_are_clear_errors(tmp_path):
    assert issubclass(ModelError, RobocookError)
    with pytest.raises(ModelError, match="no model card"):
        load_dynamics("gripper_sym_rod", tmp_path)
    d = _copy(tmp_path, "corrupt")
    w = bytearray((d / "gripper_sym_rod.pt").read_bytes())
    w[len(w) // 2] ^= 0xFF
    (d / "gripper_sym_rod.pt").write_bytes(bytes(w))
    with pytest.raises(ModelError, match="SHA-256"):
        load_dynamics("gripper_sym_rod", d)
    (d / "gripper_sym_rod.pt").unlink()
    with pytest.raises(ModelError, match="no weights file"):
        load_dynamics("gripper_sym_rod", d)
    d = _copy(tmp_path, "card")
    card = json.loads((d / "gripper_sym_rod.json").read_text())
    card["config"]["t"] = 1
    (d / "gripper_sym_rod.json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match="does not match its card"):
        load_dynamics("gripper_sym_rod", d)
    (d / "gripper_sym_rod.json").write_text("{ not json")
    with pytest.raises(ModelError, match="not a model card"):
        load_dynamics("gripper_sym_rod", d)
    d = _copy(tmp_path, "other")
    (d / "gripper_sym_rod.json").rename(d / "gripper_sym_plane.json")
    with pytest.raises(ModelError, match="card is for"):
        load_dynamics("gripper_sym_plane", d)
    model = load_dynamics("gripper_sym_rod", FIXTURES / "t3_rigid")
    dough, tool = np.load(FIXTURES / "t3_rigid/dough.npy"), np.load(FIXTURES / "t3_rigid/tool.npy")
    with pytest.raises(ValueError, match="dough"):
        model.rollout(dough[:299], tool)
    with pytest.raises(ValueError, match="tool"):
        model.rollout(dough, tool[:, :10])
    with pytest.raises(ValueError, match="S \\* 3 \\+ 1"):
        model.rollout(dough, tool[:15])
    bad = dough.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        model.rollout(bad, tool)
    with pytest.raises(ValueError, match="no dynamics model"):
        DynamicsConfig.for_tool("cutter_planar")


def tiny_dataset(data, train=3):
    """A tiny dataset in build_dataset's layout at ``data``: the fixture's action, its dough shifted by the tool's
    pull; ``train`` training sequences, one validation and one test."""
    dough, tool = np.load(FIXTURES / "t3_rigid/dough.npy"), np.load(FIXTURES / "t3_rigid/tool.npy")
    rng = np.random.default_rng(0)
    for part, n in (("train", train), ("valid", 1), ("test", 1)):
        (data / part).mkdir(parents=True)
        for i in range(n):
            frames = np.stack([dough + np.float32(0.0004 * k) * np.float32([1, 0, 0]) for k in range(16)])
            frames = frames + rng.normal(0, 1e-4, frames.shape).astype(np.float32)
            np.savez(data / part / f"episode_{i:04d}_action_0.npz", particles=frames.astype(np.float32),
                     tool_particles=tool, end_again=frames[-1] + np.float32(1e-4), tool="gripper_sym_rod",
                     travel_m=np.linspace(0, 0.05, 16, dtype=np.float32))
    (data / "dataset.json").write_text(json.dumps({"collect_dir": "synthetic", "episodes": {"train": [1], "valid": [1],
                                                                                            "test": [1]}}))
    return dough, tool


def test_a_small_training_run_exports_a_loadable_model_with_its_accuracy_table(tmp_path):
    from robocook.train import dynamics as train

    data = tmp_path / "data"
    dough, tool = tiny_dataset(data)
    out = tmp_path / "models"
    train.main(["--data", str(data), "--tool", "gripper_sym_rod", "--out", str(out), "--width", "8",
                "--epochs", "2", "--windows", "2"])
    model = load_dynamics("gripper_sym_rod", out)
    card = model.card
    acc = card["metrics"]["whole_action"]
    assert {"gnn", "no_change", "floor"} <= set(acc)
    assert all(np.isfinite(acc[k]["chamfer"]) and np.isfinite(acc[k]["emd"]) for k in ("gnn", "no_change", "floor"))
    assert acc["no_change"]["chamfer"] > acc["floor"]["chamfer"]
    assert card["training"]["epochs_run"] == 2 and len(card["training"]["history"]) == 2
    assert card["config"]["width"] == 8 and card["config"]["t"] == 3
    assert model.rollout(dough, tool).shape == (5, 300, 3)
    # a finished run resumes from its checkpoint: more epochs continue at epoch 2
    train.main(["--data", str(data), "--tool", "gripper_sym_rod", "--out", str(out), "--width", "8",
                "--epochs", "3", "--windows", "2"])
    assert load_dynamics("gripper_sym_rod", out).card["training"]["epochs_run"] == 3
    # whole actions (5 steps of t = 3) fine-tuned from that checkpoint's best weights: the card says what it started
    # from; weights of another width are refused
    ckpt = out / "gripper_sym_rod.ckpt"
    before = load_dynamics("gripper_sym_rod", out).rollout(dough, tool)
    train.main(["--data", str(data), "--tool", "gripper_sym_rod", "--out", str(out), "--width", "8", "--epochs", "1",
                "--steps", "5", "--windows", "1", "--lr", "1e-9", "--init", str(ckpt),
                "--checkpoint", str(tmp_path / "whole.ckpt")])
    whole = load_dynamics("gripper_sym_rod", out)
    assert whole.card["training"]["steps"] == 5 and whole.card["training"]["epochs_run"] == 1
    assert whole.card["training"]["started_from"]["epochs_run"] == 3
    assert whole.card["training"]["started_from"]["steps"] == 2
    # at a vanishing learning rate the fine-tuned model predicts what it started from
    assert np.abs(whole.rollout(dough, tool) - before).max() < 1e-5
    for bad in (tmp_path / "none.ckpt", data / "dataset.json"):
        with pytest.raises(SystemExit, match="not a readable training checkpoint"):
            train.main(["--data", str(data), "--tool", "gripper_sym_rod", "--out", str(out), "--width", "8",
                        "--epochs", "1", "--init", str(bad), "--checkpoint", str(tmp_path / "other.ckpt")])
    with pytest.raises(SystemExit, match="do not fit"):
        train.main(["--data", str(data), "--tool", "gripper_sym_rod", "--out", str(out), "--width", "16",
                    "--epochs", "1", "--init", str(ckpt), "--checkpoint", str(tmp_path / "other.ckpt")])
    # the library raises what the command line prints; the settings are checked when made, and kept
    with pytest.raises(train.TrainingError, match="do not fit"):
        train.train(train.TrainConfig(data=str(data), tool="gripper_sym_rod", out=str(out), width=16, epochs=1,
                                      init=str(ckpt), checkpoint=str(tmp_path / "other.ckpt")))
    with pytest.raises(train.TrainingError, match="no gripper_asym samples"):
        train.train(train.TrainConfig(data=str(data), tool="gripper_asym", out=str(out), width=8, epochs=1))
    with pytest.raises(ValueError, match="width"):
        train.TrainConfig(data=str(data), tool="gripper_sym_rod", width=0)
    with pytest.raises(ValueError, match="not one of the 15"):
        train.TrainConfig(data=str(data), tool="knife")
    with pytest.raises(ValueError, match="span more than"):
        train.TrainConfig(data=str(data), tool="gripper_sym_rod", steps=6)
    import torch
    assert torch.load(ckpt, weights_only=False)["config"]["width"] == 8
    assert whole.card["training"]["config"]["steps"] == 5


def test_the_small_training_example_runs_the_whole_loop(tmp_path, monkeypatch):
    import importlib.util

    from test_data import _robocook_binary

    binary = _robocook_binary()
    if binary is None:
        pytest.skip("no robocook binary (run cargo build first, or set ROBOCOOK_BIN)")
    path = Path(__file__).resolve().parents[1] / "examples" / "train_small_dynamics.py"
    spec = importlib.util.spec_from_file_location("train_small_dynamics", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    monkeypatch.setenv("ROBOCOOK_BIN", str(binary))
    res = example.main(["--episodes", "4", "--sequences", "1", "--epochs", "1", "--width", "8",
                        "--work", str(tmp_path / "w")])
    assert res["card"]["tool"] == "press_square" and res["card"]["training"]["epochs_run"] == 1
    assert all(np.isfinite(res[k]) for k in ("gnn_chamfer", "no_change_chamfer", "floor_chamfer"))
    assert (tmp_path / "w/models/press_square.pt").is_file()


def test_the_accuracy_table_scores_the_simulators_predictions_and_counts_the_missing(tmp_path):
    from robocook.train.evaluate import mpm_rows

    dough = np.load(FIXTURES / "t3_rigid/dough.npy")
    frames = np.stack([dough] * 16)
    data = {"names": ["episode_0003_action_0.npz", "episode_0003_action_1.npz", "episode_0004_action_0.npz"],
            "particles": np.stack([frames, frames, frames])}
    preds = np.stack([dough, np.full_like(dough, np.nan)])  # the second action could not be replayed
    np.save(tmp_path / "episode_0003.npy", preds)               # and episode 4 has no predictions at all
    row = mpm_rows(data, tmp_path)
    assert row["samples"] == 1 and row["missing"] == 2
    assert row["chamfer"] == 0.0 and row["emd"] == 0.0
    assert "gnn_same_actions" not in row
    # the GNN's figures on the one action the simulator replayed, beside it
    row = mpm_rows(data, tmp_path, gnn={"chamfer": [0.004, 0.006, 0.008], "emd": [0.002, 0.003, 0.005]})
    assert row["gnn_same_actions"] == {"chamfer": 0.004, "emd": 0.002}
    full = {"names": data["names"][:1], "particles": data["particles"][:1]}
    assert "gnn_same_actions" not in mpm_rows(full, tmp_path, gnn={"chamfer": [0.004], "emd": [0.002]})
    with pytest.raises(ValueError, match="not a dataset sample"):
        mpm_rows({"names": ["x.npz"], "particles": frames[None]}, tmp_path)


def test_every_shipped_model_loads_and_its_card_holds_the_accuracy_table():
    from robocook.models import models_dir

    cards = sorted((models_dir() / "dynamics").glob("*.json"))
    assert cards, "no shipped dynamics model in models/dynamics"
    dough = np.load(FIXTURES / "t3_rigid/dough.npy")
    for card in cards:
        model = load_dynamics(card.stem)
        acc = model.card["metrics"]["whole_action"]
        assert {"gnn", "no_change", "floor"} <= set(acc) and acc["samples"] > 0, card
        assert "command" in model.card["training"] and model.card["training"]["history"], card
        tool = np.repeat(np.load(FIXTURES / "t3_rigid/tool.npy")[:1], 16, axis=0)
        if model.config.n_tool == tool.shape[1]:
            assert model.rollout(dough, tool).shape == (15 // model.config.t, 300, 3)


def test_reexport_keeps_a_shipped_models_card_and_predictions(tmp_path):
    from robocook.models import models_dir
    from robocook.models.card import reexport

    src = models_dir() / "dynamics"
    shutil.copy(src / "gripper_sym_rod.json", tmp_path)
    shutil.copy(src / "gripper_sym_rod.pt", tmp_path)
    before = load_dynamics("gripper_sym_rod", tmp_path)
    dough = np.load(FIXTURES / "t3_rigid/dough.npy")
    tool = np.load(FIXTURES / "t3_rigid/tool.npy")
    expected = before.rollout(dough, tool)
    reexport("gripper_sym_rod", tmp_path)
    after = load_dynamics("gripper_sym_rod", tmp_path)
    for key in ("data", "training", "metrics", "config"):
        assert after.card[key] == before.card[key], key
    np.testing.assert_allclose(after.rollout(dough, tool), expected, atol=1e-5)
    (tmp_path / "gripper_sym_rod.pt").write_bytes(b"not torchscript")
    with pytest.raises(ModelError, match="SHA-256"):
        reexport("gripper_sym_rod", tmp_path)


def test_the_reexport_command_reports_a_missing_model_without_a_traceback(tmp_path):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "robocook.models.reexport", "gripper_sym_rod", "--dir", str(tmp_path)],
                         capture_output=True, text=True)
    assert run.returncode == 1
    assert "no model card" in run.stderr and "Traceback" not in run.stderr


def test_a_shared_model_runs_its_sources_weights_for_another_tool(tmp_path):
    import subprocess
    import sys

    from robocook.models.card import export, reexport, share

    # an untrained punch_circle network is enough for the cards' mechanics
    config = DynamicsConfig.for_tool("punch_circle", width=8)
    torch.manual_seed(0)
    export(DynamicsGNN(config), config, tmp_path, data={"dataset": "punch_circle data"},
           metrics={"whole_action": {"gnn": {"chamfer": 0.005}}})
    path = share("punch_circle", "punch_square", tmp_path)
    card = json.loads(path.read_text())
    assert card["tool"] == card["config"]["tool"] == "punch_square"
    assert card["shared_from"] == "punch_circle" and card["weights"] == "punch_circle.pt"
    assert "metrics" not in card and card["data"] == {"dataset": "punch_circle data"}
    assert not (tmp_path / "punch_square.pt").exists()
    src, shared = load_dynamics("punch_circle", tmp_path), load_dynamics("punch_square", tmp_path)
    assert shared.tool == "punch_square"
    g = np.random.default_rng(0)
    dough = (g.random((300, 3)) * 0.05).astype(np.float32)
    tool = np.repeat((g.random((1, 56, 3)) * 0.05 + [0, 0, 0.03]).astype(np.float32), 16, axis=0)
    tool -= np.linspace(0, 0.02, 16, dtype=np.float32)[:, None, None] * np.array([0, 0, 1], np.float32)
    np.testing.assert_array_equal(shared.rollout(dough, tool), src.rollout(dough, tool))
    # other particles, a shared card as a source, re-exporting the sharer: refused
    with pytest.raises(ModelError, match="part_sizes"):
        share("punch_circle", "press_circle", tmp_path)
    with pytest.raises(ModelError, match="share from that model"):
        share("punch_square", "punch_circle", tmp_path)
    with pytest.raises(ModelError, match="re-export punch_circle"):
        reexport("punch_square", tmp_path)
    # re-exporting the source keeps the sharer loadable (its card names the new hash)
    reexport("punch_circle", tmp_path)
    new = load_dynamics("punch_circle", tmp_path).card["sha256"]
    assert load_dynamics("punch_square", tmp_path).card["sha256"] == new
    run = subprocess.run([sys.executable, "-m", "robocook.models.share", "punch_circle", "gripper_asym", "--dir",
                          str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 1 and "cannot run" in run.stderr and "Traceback" not in run.stderr
