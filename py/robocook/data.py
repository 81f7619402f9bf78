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


def real_data_dir() -> str:
    """The real RoboCook data's folder: ``$ROBOCOOK_REAL_DATA``, else the repository's ``assets/robocook-real``
    (the same helper the Rust side uses)."""
    return _native.real_data_dir()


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
    None). The dough is perceived with the reference's settings, as the tasks perceive it
    (``robocook.perception.reference_params()``); ``params`` overrides any of them by name. Raises ``OSError`` for a missing file,
    :class:`robocook.DataError` for one that is not an episode and :class:`robocook.PerceptionFailed` for a frame
    perception cannot read."""
    return _native.episode_samples(os.fspath(path), int(keyframes),
                                   None if params is None else json.dumps(params))


def build_dataset(collect_dir: str | os.PathLike, out_dir: str | os.PathLike, *, keyframes: int = 16,
                  split: tuple[float, float, float] = (0.8, 0.1, 0.1), seed: int = 0,
                  params: dict | None = None) -> dict:
    """A dynamics model's dataset from a collection (the episodes ``robocook collect --out COLLECT_DIR`` wrote):
    each episode's samples (:func:`episode_samples`) as ``OUT_DIR/{train,valid,test}/episode_NNNN_action_K.npz``
    (``particles``, ``tool_particles`` (K, M, 3), ``travel_m``, ``frames``, ``params``, ``end_again``, ``true_end``),
    the episodes split at random (``seed``) in the proportions ``split``, whole episodes to one part, and
    ``OUT_DIR/dataset.json`` listing which episodes went where. Returns that index. An episode whose samples are all
    written is marked done (``episode_NNNN.done``) and kept, so an interrupted build resumes; the split is written
    first (``split.json``) and a later build of the same folder keeps it, so test episodes never move into training
    (also once the train and valid recordings have been deleted to save space)."""
    collect_dir, out_dir = os.fspath(collect_dir), os.fspath(out_dir)
    if len(split) != 3 or min(split) < 0 or not np.isclose(sum(split), 1.0):
        raise ValueError(f"split: three shares summing to 1, got {split}")
    from robocook import DataError
    names = sorted(f for f in os.listdir(collect_dir) if f.startswith("episode_") and f.endswith(".mcap"))
    parts = _planned_split(out_dir, keyframes, split, seed)
    if parts is None:
        if not names:
            raise DataError(f"{collect_dir}: no episode_NNNN.mcap (collect with robocook collect first)")
        order = np.random.default_rng(seed).permutation(len(names))
        n_train = int(round(split[0] * len(names)))
        n_valid = int(round(split[1] * len(names)))
        parts = {"train": [], "valid": [], "test": []}
        for rank, i in enumerate(order):
            part = "train" if rank < n_train else "valid" if rank < n_train + n_valid else "test"
            parts[part].append(names[i])
        parts = {k: sorted(v) for k, v in parts.items()}
        os.makedirs(out_dir, exist_ok=True)
        plan = {"keyframes": int(keyframes), "seed": int(seed), "split": list(split), "episodes": parts}
        tmp = os.path.join(out_dir, "split.json.partial")
        with open(tmp, "w") as f:
            json.dump(plan, f, indent=1)
        os.replace(tmp, os.path.join(out_dir, "split.json"))
    else:  # the split an earlier build chose, kept even where its train episodes have since been pruned
        planned = {e for v in parts.values() for e in v}
        new = sorted(set(names) - planned)
        if new:
            raise DataError(f"{out_dir} was split without {', '.join(new[:3])}{' ...' if len(new) > 3 else ''}: "
                            "build the grown collection into a new folder")
        gone = [e for p, v in parts.items() for e in v if e not in names and not
                os.path.exists(os.path.join(out_dir, p, e[: -len(".mcap")] + ".done"))]
        if gone:
            raise DataError(f"{collect_dir}: {', '.join(gone[:3])} of {out_dir}'s split missing and not built")
    index = {"collect_dir": collect_dir, "keyframes": int(keyframes), "seed": int(seed), "split": list(split),
             "episodes": {k: sorted(v) for k, v in parts.items()}, "samples": {k: 0 for k in parts}}
    for part, episodes in parts.items():
        os.makedirs(os.path.join(out_dir, part), exist_ok=True)
        for name in sorted(episodes):
            stem = name[: -len(".mcap")]
            marker = os.path.join(out_dir, part, stem + ".done")
            if os.path.exists(marker):
                with open(marker) as f:
                    index["samples"][part] += int(f.read())
                continue
            samples = episode_samples(os.path.join(collect_dir, name), keyframes, params)
            for s in samples:
                path = os.path.join(out_dir, part, f"{stem}_action_{s['sequence']}.npz")
                tmp = path + ".partial.npz"
                np.savez(tmp, particles=s["particles"], tool_particles=np.stack(s["tool_particles"]),
                         travel_m=s["travel_m"], frames=s["frames"], params=np.asarray(s["params"], np.float32),
                         tool=s["tool"], end_again=s["end_again"],
                         true_end=s["true_end"] if s["true_end"] is not None else np.zeros((0, 3), np.float32))
                os.replace(tmp, path)
            with open(marker, "w") as f:
                f.write(str(len(samples)))
            index["samples"][part] += len(samples)
    with open(os.path.join(out_dir, "dataset.json"), "w") as f:
        json.dump(index, f, indent=1)
    return index


def _planned_split(out_dir: str, keyframes: int, split, seed: int) -> dict | None:
    """The episodes' split of an earlier build of ``out_dir`` (its ``split.json``, or the ``dataset.json`` of a build
    made before the split was written first), or None. Refuses one made with other settings."""
    for name in ("split.json", "dataset.json"):
        path = os.path.join(out_dir, name)
        if os.path.exists(path):
            with open(path) as f:
                plan = json.load(f)
            were = (plan.get("keyframes"), plan.get("seed"), [float(x) for x in plan.get("split", [])])
            if were != (int(keyframes), int(seed), [float(x) for x in split]):
                raise ValueError(f"{out_dir} was built with keyframes, seed, split {were}, not "
                                 f"{(int(keyframes), int(seed), list(split))}: use another folder, or delete it")
            return {k: list(plan["episodes"][k]) for k in ("train", "valid", "test")}
    return None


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
