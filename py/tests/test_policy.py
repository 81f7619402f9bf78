"""The policy network and its training: TorchScript equals the eager module, the loss is the reference's (it learns
a fixed pair), the augmentation turns the action with the scene, and a small training from synth-format shards ends
in TorchScript weights and a card."""
import dataclasses
import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from robocook.models.policy import PolicyConfig, PolicyNet, loss  # noqa: E402
from robocook.train import policy as tp  # noqa: E402


def gripper_config(**kw) -> PolicyConfig:
    return PolicyConfig(tool="gripper_sym_rod", params=["r", "theta", "d"], rotation=[False, True, False],
                        lo=[-0.03, -math.pi / 2, 0.001], hi=[0.03, math.pi / 2, 0.03], period=[0.0, math.pi, 0.0],
                        **kw)


def clouds(rng, b=4):
    x = rng.normal(size=(b, 300, 3)).astype(np.float32) * np.float32(0.02) + np.float32([0.39, -0.06, 0.01])
    n = rng.normal(size=(b, 300, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    return torch.from_numpy(x), torch.from_numpy(n)


def test_torchscript_equals_the_eager_network_and_actions_lie_within_the_bins():
    torch.manual_seed(0)
    cfg = gripper_config()
    net = PolicyNet(cfg).eval()
    scripted = torch.jit.script(net)
    x, n = clouds(np.random.default_rng(0))
    y, m = clouds(np.random.default_rng(1))
    with torch.no_grad():
        a, b = net(x, n, y, m), scripted(x, n, y, m)
    assert a.shape == (4, 3)
    assert (a - b).abs().max() <= 1e-6
    # each parameter within its range widened by one bin's offset
    for i in range(3):
        w = cfg.bin_width(i)
        assert ((a[:, i] >= cfg.lo[i] - w - 1e-6) & (a[:, i] <= cfg.hi[i] + w + 1e-6)).all()
    assert cfg.to_dict()["bins"] == [9, 32, 9]


def test_the_loss_teaches_a_fixed_pair_its_action():
    torch.manual_seed(0)
    cfg = gripper_config()
    net = PolicyNet(cfg)
    x, n = clouds(np.random.default_rng(0), 2)
    y, m = clouds(np.random.default_rng(1), 2)
    want = torch.tensor([[0.011, 0.7, 0.013], [-0.02, -1.2, 0.004]])
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    first = None
    for _ in range(150):
        logits, offsets = net.heads(x, n, y, m)
        value, parts = loss(cfg, logits, offsets, want)
        first = float(value.detach()) if first is None else first
        opt.zero_grad()
        value.backward()
        opt.step()
    assert float(value) < 0.2 * first, (first, float(value))
    net.eval()
    with torch.no_grad():
        got = net(x, n, y, m)
    assert (got - want).abs().max() < 0.5 * cfg.bin_width(1), got


def grip_centre(r, theta):
    # the cell's: the gripper's centre at the dough's centre + r (-sin(theta - pi/4), cos(theta - pi/4))
    return np.array([-r * math.sin(theta - math.pi / 4), r * math.cos(theta - math.pi / 4)])


@pytest.mark.parametrize("theta,angle", [(0.3, 0.5), (1.4, 0.6), (-1.5, -0.4)])
def test_a_turned_scene_turns_the_grip_with_it(theta, angle):
    cfg = gripper_config()
    a = np.array([0.012, theta, 0.01], np.float32)
    t = tp._turn_action(cfg, a, angle)
    assert t is not None and cfg.lo[1] <= t[1] <= cfg.hi[1]
    c, s = math.cos(angle), math.sin(angle)
    want = np.array([[c, -s], [s, c]]) @ grip_centre(a[0], a[1])
    assert np.allclose(grip_centre(t[0], t[1]), want, atol=1e-6), (t, a)
    # the fingers' closing axis turned too (up to its sign: a symmetric gripper)
    axis = lambda th: np.array([-math.sin(th + math.pi / 4), math.cos(th + math.pi / 4)])  # noqa: E731
    assert abs(abs(axis(t[1]) @ (np.array([[c, -s], [s, c]]) @ axis(a[1]))) - 1) < 1e-6


def test_a_press_offset_turns_and_an_asymmetric_angle_out_of_range_is_not_turned():
    press = PolicyConfig(tool="press_square", params=["x", "y", "z"], rotation=[False] * 3, lo=[-0.03, -0.03, 0],
                         hi=[0.03, 0.03, 0.02])
    t = tp._turn_action(press, np.array([0.01, 0.0, 0.005], np.float32), math.pi / 2)
    assert np.allclose(t, [0.0, 0.01, 0.005], atol=1e-6)
    asym = PolicyConfig(tool="gripper_asym", params=["r", "theta", "d"], rotation=[False, True, False],
                        lo=[-0.03, -2.79, 0.001], hi=[0.03, 2.79, 0.03])
    assert tp._turn_action(asym, np.array([0.0, 2.7, 0.01], np.float32), 0.5) is None


def write_shard(d, first, rng, b=10):
    d.mkdir(parents=True)
    start = rng.normal(size=(b, 300, 3)).astype(np.float32) * np.float32(0.02) + np.float32([0.39, -0.06, 0.01])
    states = np.stack([start + np.float32(0.001), start + np.float32(0.002)], axis=1)
    states[0, 0] = start[0]  # an action that missed the dough: its pairs are left out
    actions = np.stack([rng.uniform([-0.03, -1.5, 0.001], [0.03, 1.5, 0.03], size=(b, 3)),
                        rng.uniform([-0.03, -1.5, 0.001], [0.03, 1.5, 0.03], size=(b, 3))], axis=1)
    np.save(d / "start.npy", start)
    np.save(d / "states.npy", states)
    np.save(d / "actions.npy", actions.astype(np.float32))
    (d / "shard.json").write_text(json.dumps({"tool": "gripper_sym_rod", "first_sequence": first, "sequences": b,
                                              "actions": 2, "params": 3}))


def tiny_synth(data):
    """Two shards of ten rod-gripper sequences and their synth.json at ``data``; the generator that drew them."""
    rng = np.random.default_rng(0)
    write_shard(data / "shard_00000", 0, rng)
    write_shard(data / "shard_00001", 10, rng)
    (data / "synth.json").write_text(json.dumps({"tool": "gripper_sym_rod", "sequences": 20}))
    return rng


def test_a_small_training_from_shards_exports_weights_and_a_card(tmp_path):
    data = tmp_path / "synth"
    rng = tiny_synth(data)
    pairs = tp.load_pairs(data, "gripper_sym_rod")
    # 3 pairs a sequence; sequences 8 and 18 validate, 9 and 19 test; the first actions of sequences 0 and 10 missed:
    # their two pairs each are left out
    assert (len(pairs["train"]["actions"]), len(pairs["valid"]["actions"]), len(pairs["test"]["actions"])) == (44, 6, 6)
    assert pairs["skipped"] == 4
    assert pairs["train"]["current_normals"].shape == (44, 300, 3)
    cfg = tp.PolicyTrainConfig(data=str(data), tool="gripper_sym_rod", out=str(tmp_path / "out"), epochs=1,
                               minutes=1.0)
    card_path = tp.train(cfg)
    card = json.loads(card_path.read_text())
    assert card["format"] == "robocook-policy/1" and card["tool"] == "gripper_sym_rod"
    assert len(card["config"]["bin_centres"][1]) == 32 and card["data"]["pairs"]["train"] == 44
    scripted = torch.jit.load(str(card_path.parent / card["weights"]))
    x, n = clouds(rng, 1)
    assert scripted(x, n, x, n).shape == (1, 3)
    # a second run resumes from the checkpoint: no more epochs
    assert tp.train(cfg) == card_path
    # a training may start from a card's weights: the network then holds the card's, and the new card says so
    net = PolicyNet(PolicyConfig.from_dict(card["config"]))
    tp.initialise(net, PolicyConfig.from_dict(card["config"]), str(card_path))
    for name, value in scripted.state_dict().items():
        assert torch.equal(net.state_dict()[name], value), name
    warm = tp.PolicyTrainConfig(data=str(data), tool="gripper_sym_rod", out=str(tmp_path / "warm"), epochs=1,
                                minutes=1.0, init=str(card_path))
    warm_card = json.loads(tp.train(warm).read_text())
    assert warm_card["training"]["initialised_from"]["sha256"] == card["sha256"]
    assert warm_card["training"]["initialised_from"]["epochs_run"] == 1
    # resumed from its checkpoint for more epochs, with or without --init (whose card may have changed), it goes on
    for again in (dataclasses.replace(warm, epochs=2), dataclasses.replace(warm, epochs=3, init=None)):
        more = json.loads(tp.train(again).read_text())["training"]
        assert more["epochs_run"] == again.epochs and more["initialised_from"]["sha256"] == card["sha256"]
    # another tool's card of the same parameters and network starts it too, its bins' places aside (transfer)
    other = json.loads(card_path.read_text())
    other["tool"] = other["config"]["tool"] = "gripper_asym"
    other["config"]["bin_centres"][0] = [c + 0.001 for c in other["config"]["bin_centres"][0]]
    (card_path.parent / "other.json").write_text(json.dumps(other))  # beside the weights it names
    moved = json.loads(tp.train(dataclasses.replace(warm, init=str(card_path.parent / "other.json"),
                                                    checkpoint=str(tmp_path / "o.ckpt"),
                                                    out=str(tmp_path / "moved"))).read_text())
    assert moved["training"]["initialised_from"]["tool"] == "gripper_asym" and moved["tool"] == "gripper_sym_rod"
    # ...but not one whose network is another shape, nor a card of no learned tool
    other["config"]["bins"] = [9, 16, 9]
    (tmp_path / "shape.json").write_text(json.dumps(other))
    with pytest.raises(tp.TrainingError, match="not the shape of gripper_sym_rod's .they differ in bins"):
        tp.train(dataclasses.replace(warm, init=str(tmp_path / "shape.json"), checkpoint=str(tmp_path / "s.ckpt")))
    other["tool"] = "hook"
    (tmp_path / "hook.json").write_text(json.dumps(other))
    with pytest.raises(tp.TrainingError, match="not a robocook-policy/1 card of a learned tool"):
        tp.train(dataclasses.replace(warm, init=str(tmp_path / "hook.json"), checkpoint=str(tmp_path / "h.ckpt")))
    other = json.loads(card_path.read_text())
    other["config"]["bin_centres"][0][0] += 1.0
    (tmp_path / "bins.json").write_text(json.dumps(other))
    with pytest.raises(tp.TrainingError, match="not this data's"):
        tp.train(dataclasses.replace(warm, init=str(tmp_path / "bins.json"), checkpoint=str(tmp_path / "b.ckpt")))
    with pytest.raises(tp.TrainingError, match="gripper_sym_rod, not roller_large"):
        tp.load_pairs(data, "roller_large")
    with pytest.raises(tp.TrainingError, match="no shard"):
        tp.load_pairs(tmp_path, "gripper_sym_rod")
    with pytest.raises(ValueError, match="nine learned tools"):
        tp.PolicyTrainConfig(data=str(data), tool="hook")


def test_the_parity_fixture_holds_in_python():
    from pathlib import Path

    from robocook import graph

    d = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/policy"
    card = json.loads((d / "gripper_sym_rod.json").read_text())
    scripted = torch.jit.load(str(d / card["weights"]))
    cur, tgt = np.load(d / "current.npy"), np.load(d / "target.npy")
    normals = lambda x: torch.from_numpy(np.stack([graph.normals(c) for c in x]))  # noqa: E731
    with torch.no_grad():
        got = scripted(torch.from_numpy(cur), normals(cur), torch.from_numpy(tgt), normals(tgt)).numpy()
    assert np.abs(got - np.load(d / "expected.npy")).max() <= 1e-5
    assert scripted.shape() == [300, 3]
    assert PolicyConfig.from_dict(card["config"]).bins() == [9, 32, 9]


def test_at_initialisation_the_global_feature_tells_pairs_apart():
    # the letters' initial doughs against their targets: with PyTorch's default initialisation the global feature's
    # spread across these four pairs was 4% of its size (the biases dominate after nine ReLU layers) and the training
    # sat on the marginals; He-initialised it is 8%
    from pathlib import Path

    from robocook import graph

    d = Path(__file__).resolve().parents[2] / "crates/models/tests/fixtures/policy"
    cur, tgt = np.load(d / "current.npy"), np.load(d / "target.npy")
    normals = lambda x: torch.from_numpy(np.stack([graph.normals(c) for c in x]))  # noqa: E731
    torch.manual_seed(0)
    net = PolicyNet(gripper_config()).eval()
    with torch.no_grad():
        g = net.encode(torch.from_numpy(cur), normals(cur), torch.from_numpy(tgt), normals(tgt))
    assert float(g.std(0).mean() / g.abs().mean()) > 0.06
