"""Data-parallel training over torchrun's processes (PyTorch's DDP on the gloo backend): two processes take the
steps one does, for the policies and the dynamics models."""
import json
import os
import subprocess
import sys

import torch

from test_models import tiny_dataset
from test_policy import tiny_synth


def _train(data, out, ckpt, processes, trainer="policy", extra=()):
    cmd = [sys.executable, "-m", f"robocook.train.{trainer}", "--data", str(data), "--tool", "gripper_sym_rod",
           "--out", str(out), "--checkpoint", str(ckpt), "--epochs", "2", "--minutes", "5", "--threads", "1",
           *extra]
    if processes > 1:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={processes}",
               *cmd[1:]]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout, json.loads((out / "gripper_sym_rod.json").read_text())


def _one_and_two(tmp_path, data, trainer, extra=()):
    """The cards and exported weights of a training in one process and in two, after checking the two-process run
    said so and wrote its card from the main process."""
    one_log, one = _train(data, tmp_path / "one", tmp_path / "one.ckpt", 1, trainer, extra)
    two_log, two = _train(data, tmp_path / "two", tmp_path / "two.ckpt", 2, trainer, extra)
    assert "2 processes (DDP, gloo)" in two_log and "the weights are the same in all 2 processes" in two_log
    assert one["training"]["processes"] == 1 and two["training"]["processes"] == 2
    assert two["training"]["epochs_run"] == one["training"]["epochs_run"] == 2
    w1 = torch.jit.load(str(tmp_path / "one" / "gripper_sym_rod.pt")).state_dict()
    w2 = torch.jit.load(str(tmp_path / "two" / "gripper_sym_rod.pt")).state_dict()
    return one, two, w1, w2


def test_two_processes_train_as_one_does(tmp_path):
    data = tmp_path / "synth"
    tiny_synth(data)
    one, two, w1, w2 = _one_and_two(tmp_path, data, "policy")
    assert two["data"]["pairs"] == one["data"]["pairs"]
    # the same weights to the float rounding of the gradients' sum, against how far training moved them
    torch.manual_seed(0)
    from robocook.models.policy import PolicyConfig, PolicyNet

    start = PolicyNet(PolicyConfig.from_dict(one["config"])).state_dict()
    _same_steps(w1, w2, start, one, two, 1e-4)


def _same_steps(w1, w2, start, one, two, least_moved):
    """The two runs' weights apart by under a hundredth of how far training moved them from ``start``, their
    validation losses the same to 1e-4 of themselves."""
    weights = [k for k in w1 if w1[k].is_floating_point()]
    moved = max(float((w1[k] - start[k]).abs().max()) for k in weights)
    apart = max(float((w1[k] - w2[k]).abs().max()) for k in weights)
    print(f"moved {moved:.3g}, apart {apart:.3g}")
    assert moved > least_moved, moved
    assert apart < 0.01 * moved, (apart, moved)
    for h1, h2 in zip(one["training"]["history"], two["training"]["history"], strict=True):
        assert abs(h1["valid"] - h2["valid"]) < 1e-4 * abs(h1["valid"]), (h1, h2)


def test_two_processes_train_a_dynamics_model_as_one_does(tmp_path):
    data = tmp_path / "data"
    tiny_dataset(data, train=4)
    one, two, w1, w2 = _one_and_two(tmp_path, data, "dynamics", ("--width", "8", "--windows", "2"))
    torch.manual_seed(0)
    from robocook.models.dynamics import DynamicsConfig, DynamicsGNN

    start = DynamicsGNN(DynamicsConfig.for_tool("gripper_sym_rod", width=8)).state_dict()
    _same_steps(w1, w2, start, one, two, 1e-4)
