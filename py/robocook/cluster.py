"""The long jobs on a Ray cluster: a collection an episode a task, a synthesis a shard a task, an evaluation a
(planner, letter, seed) a task.

    python -m robocook.cluster --address 127.0.0.1:6379 -- collect --tool gripper_sym_rod --out collect/rod
    robocook collect --tool gripper_sym_rod --out collect/rod --ray 127.0.0.1:6379      (the same)

or from Python, with :func:`run` (``ray.init`` done by the caller, or ``address=``). The command is a ``robocook``
command line; the driver asks it for its units (``--plan``: it checks the settings and writes the output's settings
file), runs each unit as a Ray task (``--only N``: each writes its episode or shard whole, through a ``.partial``
renamed at the end, or not at all), and then runs the whole command once more, which finds every unit done and
prints the summary. The outputs are therefore the ones the command writes without Ray, byte for byte, whatever the
number of workers: each unit is seeded by its number, not by where or when it runs. A task whose worker dies (its
``robocook`` process dies with it) is run again by Ray, up to ``retries`` times; a unit written twice would be
written the same, and none is, since a unit done is not run again. The workers need the same ``robocook`` binary and
a shared file system for the output folder (one machine's cluster has both).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys

from robocook import RobocookError


class ClusterError(RobocookError):
    """A job that cannot run on the cluster: no Ray, a command with no units, a unit that failed for good."""


def _die_with_parent() -> None:
    # the unit's robocook process dies with the worker that runs it, so that a killed worker leaves no writer behind
    # (Linux's PR_SET_PDEATHSIG; elsewhere the unit runs on)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def _run_unit(binary: str, command: list[str], unit: int) -> int:
    """Runs one unit of ``command``; its number (or raises with what the command said)."""
    done = subprocess.run([binary, *command, "--only", str(unit)], capture_output=True, text=True,
                          preexec_fn=_die_with_parent)
    if done.returncode != 0:
        raise RuntimeError(f"unit {unit}: {' '.join(command)} exited {done.returncode}: {done.stderr.strip()}")
    return unit


def binary_path(binary: str | None = None) -> str:
    """The ``robocook`` program: ``binary``, else $ROBOCOOK_BIN, else the one on the PATH."""
    found = binary or os.environ.get("ROBOCOOK_BIN") or shutil.which("robocook")
    if not found:
        raise ClusterError("no robocook program: pass binary=, set ROBOCOOK_BIN or put it on the PATH")
    return found


def units(command: list[str], binary: str | None = None) -> list[int]:
    """The units of ``command`` still to do (the command's ``--plan``)."""
    binary = binary_path(binary)
    done = subprocess.run([binary, *command, "--plan"], capture_output=True, text=True)
    if done.returncode != 0:
        raise ClusterError(f"{' '.join(command)} --plan: {done.stderr.strip() or done.stdout.strip()}")
    try:
        return [int(u) for u in json.loads(done.stdout)["units"]]
    except (ValueError, KeyError, TypeError) as e:
        raise ClusterError(f"{' '.join(command)} --plan printed no units ({e}): {done.stdout.strip()}") from None


def run(command: list[str], address: str | None = None, binary: str | None = None, retries: int = 3,
        progress=print) -> str:
    """Runs the ``robocook`` command line ``command`` (``["collect", "--tool", ...]``) as Ray tasks, one a unit, on
    the cluster at ``address`` (``None``: the one ``ray.init`` joined already, or a local one), then once more whole;
    what that last run printed."""
    try:
        import ray
    except ImportError:
        raise ClusterError("Ray is not installed: pip install 'robocook[ray]'") from None
    binary = binary_path(binary)
    todo = units(command, binary)
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=retries)(_run_unit)
    pending = [task.remote(binary, command, u) for u in todo]
    progress(f"{len(todo)} units of '{' '.join(command[:1])}' on the cluster "
             f"({int(ray.cluster_resources().get('CPU', 0))} CPUs)")
    done = 0
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        try:
            ray.get(ready[0])
        except ray.exceptions.RayError as e:
            raise ClusterError(f"a unit failed for good: {e}") from None
        done += 1
        progress(f"  {done}/{len(todo)} units done")
    # every unit is there now: the whole command finds them done and says what the output holds
    whole = subprocess.run([binary, *command], capture_output=True, text=True)
    if whole.returncode != 0:
        raise ClusterError(f"{' '.join(command)}: {whole.stderr.strip()}")
    return whole.stdout


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m robocook.cluster", description=__doc__.split("\n\n")[0])
    ap.add_argument("--address", default=None, help="the Ray cluster (auto: the one this machine joined)")
    ap.add_argument("--bin", default=None, help="the robocook program (default: $ROBOCOOK_BIN, the PATH's)")
    ap.add_argument("--retries", type=int, default=3, help="runs of a task after its worker dies")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- then a robocook command line")
    a = ap.parse_args(argv)
    command = a.command[1:] if a.command[:1] == ["--"] else a.command
    if not command:
        ap.error("no robocook command line after --")
    try:
        sys.stdout.write(run(command, a.address, a.bin, a.retries, progress=lambda m: print(m, file=sys.stderr)))
    except ClusterError as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
