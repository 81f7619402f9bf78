"""The long jobs on a local Ray cluster (``ray start --head`` on 127.0.0.1, two CPUs: two workers at a time): the
same bytes as without Ray, and a worker killed mid-task costs nothing."""
import os
import secrets
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from test_data import _robocook_binary  # noqa: E402

# a collection small enough for a debug build: 8 mm cells, tiny cameras
COLLECT = ["collect", "--tool", "gripper_sym_rod", "--dx", "0.008", "--camera-size", "64x36"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    binary = _robocook_binary()
    if binary is None:
        pytest.skip("no robocook binary (run cargo build first, or set ROBOCOOK_BIN)")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Ray 2.61 authenticates every client by a token: the cluster's own, shared through the environment
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16), "ROBOCOOK_BIN": str(binary),
           "ROBOCOOK_PYTHON": sys.executable}
    temp = tmp_path_factory.mktemp("ray")
    subprocess.run(["ray", "start", "--head", "--num-cpus", "2", "--port", str(port), "--node-ip-address",
                    "127.0.0.1", "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", str(temp),
                    "--object-store-memory", str(100 << 20)],
                   env=env, check=True, capture_output=True)
    try:
        yield {"address": f"127.0.0.1:{port}", "env": env, "binary": str(binary)}
    finally:
        subprocess.run(["ray", "stop", "--force"], env=env, capture_output=True)


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _plain(binary, command, out, read=None):
    """``command`` run into ``out`` without Ray; what it wrote (``read``: :func:`_files` by default)."""
    subprocess.run([binary, *command, "--out", str(out)], check=True, capture_output=True)
    return (read or _files)(out)


def test_a_collection_and_a_synthesis_on_ray_are_the_same_bytes_as_without(cluster, tmp_path):
    binary, env = cluster["binary"], cluster["env"]
    collect = [*COLLECT, "--episodes", "3", "--sequences", "1"]
    want = _plain(binary, collect, tmp_path / "plain")
    # `--ray ADDRESS` on the command line runs the driver (python -m robocook.cluster)
    done = subprocess.run([binary, *collect, "--out", str(tmp_path / "ray"), "--ray", cluster["address"]],
                          env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "3 units of 'collect' on the cluster (2 CPUs)" in done.stderr and "3/3 units done" in done.stderr
    assert _files(tmp_path / "ray") == want
    assert sorted(want) == ["collect.json", "episode_0000.mcap", "episode_0001.mcap", "episode_0002.mcap"]

    # a synthesis, a shard a task (the shipped rod gripper's model), from Python
    from robocook import cluster as rc

    models = Path(__file__).resolve().parents[2] / "models" / "dynamics"
    synth = ["synth", "--tool", "gripper_sym_rod", "--sequences", "6", "--shard", "2", "--models", str(models)]
    want = _plain(binary, synth, tmp_path / "synth_plain", read=_tree)
    os.environ["RAY_AUTH_TOKEN"] = env["RAY_AUTH_TOKEN"]
    try:
        rc.run([*synth, "--out", str(tmp_path / "synth_ray")], address=cluster["address"], binary=binary,
               progress=lambda m: None)
    finally:
        ray.shutdown()
        del os.environ["RAY_AUTH_TOKEN"]
    assert _tree(tmp_path / "synth_ray") == want
    assert sorted(k.split("/")[0] for k in want if k.endswith("shard.json")) == ["shard_00000", "shard_00001",
                                                                              "shard_00002"]


def _tree(d: Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _unit_processes(out: Path):
    """The pids and parents of the robocook processes writing a unit into ``out``."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
            stat = (proc / "stat").read_text()
        except OSError:
            continue
        if str(out).encode() in cmd and b"--only" in cmd:
            found.append((int(proc.name), int(stat.rsplit(")", 1)[1].split()[1])))
    return found


def test_a_worker_killed_mid_task_is_run_again_and_nothing_is_missing_or_twice(cluster, tmp_path):
    binary, env = cluster["binary"], cluster["env"]
    collect = [*COLLECT, "--episodes", "4", "--sequences", "2"]
    want = _plain(binary, collect, tmp_path / "plain")
    out = tmp_path / "ray"
    job = subprocess.Popen([sys.executable, "-m", "robocook.cluster", "--address", cluster["address"], "--bin",
                            binary, "--", *collect, "--out", str(out)], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    killed = []

    def kill_a_worker():
        # the first unit's robocook process once its episode is under way: its parent, the Ray worker, killed
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and not killed:
            for pid, worker in _unit_processes(out):
                if list(out.glob("*.partial")):
                    os.kill(worker, 9)
                    killed.append((worker, pid))
                    return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    stdout, stderr = job.communicate(timeout=600)
    killer.join()
    assert killed, "no worker was seen running a unit"
    assert job.returncode == 0, stderr
    assert "4/4 units done" in stderr
    # the killed worker's unit was written again, whole: every episode once, each the bytes of the run without Ray
    assert _files(out) == want
    assert not list(out.glob("*.partial"))
    worker, unit = killed[0]
    # the unit's process died with its worker (gone, or a zombie not yet reaped)
    stat = Path(f"/proc/{unit}/stat")
    assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"


def _without_wall(d: Path) -> dict:
    """An evaluation's files, the runs' measured wall-clock seconds (``wall_s``, a timing no two runs share) taken
    out of the JSON and the CSV; every other byte as written."""
    import csv
    import io
    import json

    files = _tree(d)
    for name, data in files.items():
        if name.endswith(".json"):
            v = json.loads(data)
            for row in v if isinstance(v, list) else [v]:
                if isinstance(row, dict):
                    row.pop("wall_s", None)
            files[name] = json.dumps(v, sort_keys=True).encode()
        elif name.endswith(".csv"):
            rows = list(csv.DictReader(io.StringIO(data.decode())))
            files[name] = json.dumps([{k: v for k, v in r.items() if k != "wall_s"} for r in rows]).encode()
    return files


def test_an_evaluation_sweep_on_ray_is_the_same_as_without(cluster, tmp_path):
    binary, env = cluster["binary"], cluster["env"]
    sweep = ["eval", "letters", "--planners", "replay", "--letters", "R,O", "--dx", "0.008", "--camera-size", "160x90"]
    plain = _plain(binary, sweep, tmp_path / "plain", read=_tree)
    done = subprocess.run([binary, *sweep, "--out", str(tmp_path / "ray"), "--ray", cluster["address"]], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "2 units of 'eval' on the cluster" in done.stderr
    on_ray = _tree(tmp_path / "ray")
    # the final doughs, the table and the figure byte for byte; the runs' records but for their wall-clock seconds
    for name in ("runs/replay_R_seed0_final.npy", "runs/replay_O_seed0_final.npy", "table.md", "letters.svg",
                 "eval.json"):
        assert on_ray[name] == plain[name], name
    assert _without_wall(tmp_path / "ray") == _without_wall(tmp_path / "plain")
