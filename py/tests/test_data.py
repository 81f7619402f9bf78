"""robocook.data: recordings written from Python read back whole, a cut file reads to its cut, bad files are errors."""
import numpy as np
import pytest

import robocook
from robocook import data


def _cloud(n, shift):
    t = np.linspace(0, 2 * np.pi, n, dtype=np.float32)
    return np.stack([0.4 + 0.03 * np.cos(t) + shift, 0.03 * np.sin(t), np.full(n, 0.02, np.float32)], 1)


def test_a_recording_reads_back_whole(tmp_path):
    path = tmp_path / "run.mcap"
    clouds = [_cloud(300, 0.0), _cloud(300, 0.001)]
    with data.Recorder(path) as rec:
        rec.robot([0.4, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0], 0.05, "press_square", 0.5)
        rec.particles(clouds[0], 1.0)
        rec.action("press_square", [0.0, 0.0, 0.012], 1.5)
        rec.particles(clouds[1], 2.25)
    run = data.read_run(path)
    assert run.cut_short is None
    assert len(run.particles) == 2
    for got, want in zip(run.particles, clouds):
        assert got.shape == (300, 3) and got.dtype == np.float32
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(run.particle_times_s, [1.0, 2.25])
    assert run.actions == [{"tool": "press_square", "params": pytest.approx([0.0, 0.0, 0.012])}]
    assert run.robot[0]["tool"] == "press_square"
    np.testing.assert_allclose(run.robot[0]["ee_position"], [0.4, 0.0, 0.3], atol=1e-6)
    assert run.counts == {"/perception/particles": 2, "/planner/actions": 1, "/robot/state": 1}
    assert run.end is None  # no state machine ran


def test_a_collection_episode_keeps_its_marks_and_the_simulators_particles_apart(tmp_path):
    path = tmp_path / "episode_0000.mcap"
    truth = [_cloud(500, 0.0), _cloud(500, 0.002)]
    with data.Recorder(path) as rec:
        rec.true_particles(truth[0], 0.0)
        rec.mark(0, "start", 0, 0.0, 0.0)
        rec.action("roller_large", [0.0, 0.0, 0.01, 0.5], 0.1)
        rec.mark(0, "during", 1, 0.004, 0.2)
        rec.mark(0, "end", 2, 0.13, 0.9)
        rec.true_particles(truth[1], 0.9)
    run = data.read_run(path)
    assert run.particles == []  # nothing perceived
    assert len(run.true_particles) == 2
    for got, want in zip(run.true_particles, truth):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(run.true_particle_times_s, [0.0, 0.9])
    assert [m["phase"] for m in run.marks] == ["start", "during", "end"]
    assert run.marks[1] == {"sequence": 0, "phase": "during", "frame": 1, "tool_travel_m": pytest.approx(0.004)}
    assert run.images == []
    assert run.counts["/sim/particles"] == 2 and run.counts["/collect/marks"] == 3


def test_a_file_cut_midway_reads_up_to_its_cut(tmp_path):
    path = tmp_path / "run.mcap"
    with data.Recorder(path) as rec:
        for k in range(6):
            rec.particles(_cloud(300, 0.001 * k), float(k))
    whole = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) * 2 // 3])
    run = data.read_run(cut)
    assert run.cut_short is not None
    assert 1 <= len(run.particles) < 6
    for k, p in enumerate(run.particles):
        np.testing.assert_array_equal(p, _cloud(300, 0.001 * k))


def test_bad_files_and_arguments_are_clear_errors(tmp_path):
    with pytest.raises(OSError):
        data.read_run(tmp_path / "missing.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording")
    with pytest.raises(robocook.DataError, match="not an MCAP"):
        data.read_run(text)
    rec = data.Recorder(tmp_path / "r.mcap")
    with pytest.raises(ValueError):
        rec.particles(np.zeros((10, 2), np.float32), 0.0)
    with pytest.raises(ValueError):
        rec.particles(_cloud(10, 0.0), -1.0)
    with pytest.raises(ValueError):
        rec.robot([0, 0, float("nan")], [0, 0, 0, 1], 0.0, None, 0.0)
    with pytest.raises(ValueError):
        rec.action("spoon", [0.0], 0.0)
    rec.close()
    with pytest.raises(ValueError, match="closed"):
        rec.particles(_cloud(10, 0.0), 0.0)


def _robocook_binary():
    """The ``robocook`` program: $ROBOCOOK_BIN, or the one ``cargo test`` / ``cargo build`` left in target/."""
    import os
    from pathlib import Path
    if os.environ.get("ROBOCOOK_BIN"):
        return Path(os.environ["ROBOCOOK_BIN"])
    root = Path(__file__).resolve().parents[2]
    built = [p for p in (root / "target" / profile / "robocook" for profile in ("debug", "release")) if p.is_file()]
    return max(built, key=lambda p: p.stat().st_mtime) if built else None  # the newer, not a stale one


def _collect_presses(out, episodes, sequences):
    """Collects press_square episodes into ``out`` with the robocook program (6 mm cells, 160x90 cameras: enough
    for perception); skips the test without the program."""
    import subprocess
    binary = _robocook_binary()
    if binary is None:
        pytest.skip("no robocook binary (run cargo build first, or set ROBOCOOK_BIN)")
    subprocess.run([str(binary), "collect", "--tool", "press_square", "--episodes", str(episodes), "--sequences",
                    str(sequences), "--dx", "0.006", "--camera-size", "160x90", "--out", str(out)], check=True,
                   capture_output=True)


def test_a_collected_episode_becomes_samples_of_sixteen_perceived_keyframes(tmp_path):
    out = tmp_path / "press_square"
    _collect_presses(out, episodes=1, sequences=2)
    episode = out / "episode_0000.mcap"
    samples = data.episode_samples(episode)
    run = data.read_run(episode)
    assert len(samples) == 2
    for k, s in enumerate(samples):
        assert s["sequence"] == k and s["tool"] == "press_square"
        np.testing.assert_allclose(s["params"], run.actions[k]["params"], rtol=1e-6)
        assert s["particles"].shape == (16, 300, 3) and s["particles"].dtype == np.float32
        assert len(s["tool_particles"]) == 16 and all(t.shape[1] == 3 and len(t) > 0 for t in s["tool_particles"])
        assert s["travel_m"][0] == 0.0 and np.all(np.diff(s["travel_m"]) >= 0) and s["travel_m"][-1] > 0.01
        assert s["end_again"].shape == (300, 3)
        assert s["true_end"].shape == run.true_particles[0].shape
    # the marks name every frame; the images are there, four cameras' colour and depth each
    assert len(run.images) == 8 * len(run.marks)
    # bad arguments and files
    with pytest.raises(ValueError):
        data.episode_samples(episode, keyframes=1)
    with pytest.raises(OSError):
        data.episode_samples(tmp_path / "missing.mcap")
    with pytest.raises(ValueError, match="perception parameters"):
        data.episode_samples(episode, params={"no_such_parameter": 1})
    not_episode = tmp_path / "run.mcap"
    with data.Recorder(not_episode) as rec:
        rec.particles(_cloud(300, 0.0), 0.0)
    with pytest.raises(robocook.DataError, match="not a collection episode"):
        data.episode_samples(not_episode)


def test_a_collection_becomes_a_dataset_split_by_episode_and_resumes(tmp_path):
    import json
    collect = tmp_path / "press_square"
    _collect_presses(collect, episodes=3, sequences=1)
    out = tmp_path / "dataset"
    index = data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=1)
    parts = index["episodes"]
    assert sorted(sum(parts.values(), [])) == [f"episode_{e:04d}.mcap" for e in range(3)]
    assert all(len(v) == 1 for v in parts.values())  # whole episodes, one to each part
    assert index["samples"] == {"train": 1, "valid": 1, "test": 1}
    assert json.loads((out / "dataset.json").read_text()) == index
    for part, (episode,) in parts.items():
        sample = np.load(out / part / episode.replace(".mcap", "_action_0.npz"))
        assert sample["particles"].shape == (16, 300, 3)
        assert sample["tool_particles"].shape[0] == 16 and sample["travel_m"][0] == 0.0
        assert str(sample["tool"]) == "press_square" and sample["params"].shape == (3,)
    # built again: every episode is marked done and kept as it was
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.npz")}
    assert data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=1) == index
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.npz")} == before
    # the split is kept once the train episode's recording is deleted (a split drawn again would move the others)
    (collect / parts["train"][0]).unlink()
    assert data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=1) == index
    with pytest.raises(ValueError, match="seed"):
        data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=2)
    with pytest.raises(ValueError, match="split"):
        data.build_dataset(collect, out, split=(0.5, 0.6, 0.1))
    (collect / parts["valid"][0]).rename(collect / "episode_0099.mcap")
    with pytest.raises(robocook.DataError, match="split without episode_0099"):
        data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=1)
    (collect / "episode_0099.mcap").rename(collect / parts["valid"][0])
    (out / "valid" / parts["valid"][0].replace(".mcap", ".done")).unlink()
    (collect / parts["valid"][0]).unlink()
    with pytest.raises(robocook.DataError, match="missing and not built"):
        data.build_dataset(collect, out, split=(0.34, 0.33, 0.33), seed=1)
    with pytest.raises(robocook.DataError, match="no episode"):
        data.build_dataset(tmp_path / "dataset", tmp_path / "x")


def test_a_collection_episode_in_the_first_encoding_still_gives_its_samples():
    # the committed episode of the first recording encoding (JSON messages, base64 PNG images;
    # crates/record/tests/legacy.rs says how it was made): its one action's sample of 16 perceived keyframes
    from pathlib import Path
    episode = Path(__file__).resolve().parents[2] / "crates/record/tests/fixtures/json_v1/press_square_episode.mcap"
    samples = data.episode_samples(episode)
    assert len(samples) == 1
    s = samples[0]
    assert s["tool"] == "press_square" and s["sequence"] == 0
    assert np.allclose(s["params"], [-0.00204470194876194, 0.00044187717139720917, 0.016582857817411423])
    assert s["particles"].shape == (16, 300, 3) and np.isfinite(s["particles"]).all()
    assert s["frames"].tolist() == [0, 2, 3, 5, 6, 8, 9, 11, 12, 14, 15, 17, 18, 20, 21, 23]
    assert np.all(np.diff(s["travel_m"]) > 0)
    # the dough where the real block lies (x 0.36 to 0.42, y -0.09 to -0.03 m), on the table
    centre = s["particles"].mean(axis=1)
    assert np.all(np.abs(centre[:, 0] - 0.39) < 0.02) and np.all(np.abs(centre[:, 1] + 0.06) < 0.02)
