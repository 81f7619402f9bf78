"""Recordings of runs: the MCAP files ``robocook run ... --record FILE`` writes, read back in Python, and written
from Python (particles, robot states, actions) on the same topics, so that Foxglove and ``robocook inspect`` show
either alike.

Topics: ``/executive/transitions`` (the state machine's transitions), ``/planner/actions`` (tool and parameters),
``/perception/particles`` (Foxglove ``PointCloud``), ``/robot/state`` (flange pose, gripper width, tool), the
cameras' images (``/camera/NAME/color|depth``, PNG), and in the episodes ``robocook collect`` writes the simulator's
particles (``/sim/particles``) and what each frame is (``/collect/marks``).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from robocook import _native


@dataclass
class Run:
    """A recording read back."""

    transitions: list[dict]
    """The state machine's transitions in order: ``{"t_s", "from", "event", "to", "failure"}``."""
    actions: list[dict]
    """The planned actions in order: ``{"tool", "params"}``."""
    robot: list[dict]
    """The robot states in order: ``{"ee_position", "ee_orientation_xyzw", "gripper_width_m", "tool"}``."""
    particles: list[np.ndarray]
    """Every perceived particle cloud, (N, 3) float32, world frame, in order."""
    particle_times_s: np.ndarray
    """(K,) float64: when each cloud was recorded, s since the run began."""
    counts: dict[str, int] = field(default_factory=dict)
    """Messages per topic."""
    true_particles: list[np.ndarray] = field(default_factory=list)
    """The simulator's particles recorded (ground truth, ``/sim/particles``), (N, 3) float32 each, in order."""
    true_particle_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(K,) float64: when each of them was recorded."""
    marks: list[dict] = field(default_factory=list)
    """A collection episode's marks in order: ``{"sequence", "phase", "frame", "tool_travel_m"}``, each naming the
    camera frame after it (phase ``start``, ``during``, ``end`` or ``end_repeat``)."""
    images: list[tuple[float, str, str, bytes]] = field(default_factory=list)
    """Every camera image in order: (time s, camera, ``"color"`` or ``"depth"``, the PNG file's bytes; depth as
    16-bit millimetres)."""
    cut_short: str | None = None
    """Why the file ends before its summary (a run that was killed), or None: everything before is read."""

    @property
    def end(self) -> str | None:
        """The state the run ended in (``done``, ``failed``, ...), or None without transitions."""
        return self.transitions[-1]["to"] if self.transitions else None


def read_run(path: str | os.PathLike) -> Run:
    """Reads a recording, to its end or to where it was cut short. Raises ``OSError`` for a missing file and
    :class:`robocook.DataError` for one that is not a readable MCAP recording."""
    meta, times, clouds, true_times, true_clouds, images = _native.read_run(os.fspath(path))
    m = json.loads(meta)
    return Run(transitions=m["transitions"], actions=m["actions"], robot=m["robot"], particles=list(clouds),
               particle_times_s=times, counts=m["counts"], cut_short=m["cut_short"],
               true_particles=list(true_clouds), true_particle_times_s=true_times, marks=m["marks"],
               images=list(images))


def episode_samples(path: str | os.PathLike, keyframes: int = 16,
                    params: dict | None = None) -> list[dict]:
    """A collection episode's training samples for a dynamics model (an episode of ``robocook collect``), one dict
    an action: ``sequence``, ``tool``, ``params`` (the action), ``travel_m`` (K,) the tool's travel at each keyframe,
    ``frames`` (K,) the recorded frame numbers, ``particles`` (K, 300, 3) float32 the dough perceived at each of the
    ``keyframes`` keyframes (spaced by equal tool travel, the action's start and end included), ``tool_particles`` (a
    list of K (M, 3) arrays), ``end_again`` (300, 3) the end perceived from its second frame (other camera noise:
    the floor of the accuracy table) and ``true_end`` (the simulator's particles at the end, for evaluation only, or
    None). ``params`` overrides perception parameters by name. Raises ``OSError`` for a missing file,
    :class:`robocook.DataError` for one that is not an episode and :class:`robocook.PerceptionFailed` for a frame
    perception cannot read."""
    return _native.episode_samples(os.fspath(path), int(keyframes),
                                   None if params is None else json.dumps(params))


class Recorder:
    """Writes a recording at ``path`` (replaced if it exists). Use as a context manager, or call :meth:`close`.
    Each record is flushed to disk as it is written, so a recorder never closed (the process killed) leaves a file
    that :func:`read_run` reads up to its last record. Times are seconds since the run began."""

    def __init__(self, path: str | os.PathLike):
        self._r = _native.Recorder(os.fspath(path))

    def particles(self, points: np.ndarray, t_s: float) -> None:
        """Records a particle cloud, (N, 3) float32, world frame."""
        from robocook._checks import points3
        self._r.particles(points3("points", points), float(t_s))

    def robot(self, ee_position, ee_orientation_xyzw, gripper_width_m: float, tool: str | None, t_s: float) -> None:
        """Records the robot's state: the flange's position (3,) and orientation quaternion (x, y, z, w), the gripper
        opening in metres and the tool held (a name of :data:`robocook.TOOLS`, or None)."""
        self._r.robot([float(v) for v in ee_position], [float(v) for v in ee_orientation_xyzw],
                      float(gripper_width_m), tool, float(t_s))

    def action(self, tool: str, params, t_s: float) -> None:
        """Records a planned action: the tool and its parameters."""
        self._r.action(tool, [float(v) for v in params], float(t_s))

    def true_particles(self, points: np.ndarray, t_s: float) -> None:
        """Records the simulator's particles (ground truth), (N, 3) float32, world frame."""
        from robocook._checks import points3
        self._r.true_particles(points3("points", points), float(t_s))

    def mark(self, sequence: int, phase: str, frame: int, tool_travel_m: float, t_s: float) -> None:
        """Records what the next camera frame of a collection episode is (see :attr:`Run.marks`)."""
        self._r.mark(int(sequence), str(phase), int(frame), float(tool_travel_m), float(t_s))

    def close(self) -> None:
        """Writes the file's summary and closes it (later records raise ``ValueError``)."""
        self._r.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
