"""Perception: four RGB-D views (a frame directory) or one coloured cloud to 300 dough surface particles.

Every function releases the GIL while the Rust pipeline runs. Parameters default to the reference RoboCook values
except three that measured closer to the true dough without them (``reference_params()`` restores the reference's;
see ``robocook_perception::PerceptionParams``); override any of them with ``params={...}`` using the field names of
``default_params()``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from robocook import _native
from robocook._checks import points3


@dataclass(frozen=True)
class Perceived:
    """What perception found."""

    particles: np.ndarray
    """(300, 3) float32: the dough's surface particles, world frame, metres."""
    normals: np.ndarray
    """(300, 3) float32: their outward unit normals."""
    tool_particles: np.ndarray
    """(M, 3) float32: the held tool's particles in the world (empty without a tool)."""
    timings_s: dict[str, float]
    """Wall time of each stage, in order, seconds."""
    reused_previous: bool
    """True when the frame-consistency rule reused the previous particles."""
    reconstruction: str
    """'poisson' or 'alpha'."""


def default_params() -> dict[str, Any]:
    """The default parameters of the pipeline, as a dict (see ``robocook_perception::PerceptionParams``)."""
    return json.loads(_native.default_perception_params_json())


def reference_params() -> dict[str, Any]:
    """The original RoboCook's values throughout: the defaults, with two passes of outlier removal replaced by
    repeating until none is removed, the second outlier pass over the inside samples, and the particles left on the
    samples' alpha shape. Pass as ``params=reference_params()``."""
    return json.loads(_native.reference_perception_params_json())


def _params_json(params: Mapping[str, Any] | None) -> str | None:
    if params is None:
        return None
    if not isinstance(params, Mapping):
        raise ValueError(f"params: expected a mapping, got {type(params).__name__}")
    merged = default_params()
    for k, v in params.items():
        if k not in merged:
            raise ValueError(f"params: unknown parameter {k!r}; known: {', '.join(sorted(merged))}")
        if isinstance(merged[k], dict) and isinstance(v, Mapping):
            merged[k] = {**merged[k], **v}
        else:
            merged[k] = v
    return json.dumps(merged)


def _pose(ee_pose: Sequence[float] | np.ndarray | None) -> list[float] | None:
    if ee_pose is None:
        return None
    p = np.asarray(ee_pose, dtype=np.float64).ravel()
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise ValueError(f"ee_pose: expected 7 finite numbers x, y, z, qx, qy, qz, qw, got {np.asarray(ee_pose).shape}")
    return [float(x) for x in p]


def _wrap(d: dict) -> Perceived:
    return Perceived(**d)


def perceive_cloud(
    points: np.ndarray,
    colors: np.ndarray,
    *,
    tool: str | None = None,
    ee_pose: Sequence[float] | None = None,
    gripper_width: float = 0.04,
    params: Mapping[str, Any] | None = None,
) -> Perceived:
    """Perceives a coloured cloud in the world frame.

    points: (N, 3) float32, metres. colors: (N, 3) float32 RGB in [0, 1]. ``tool`` and ``ee_pose`` (the Panda
    flange, x, y, z, qx, qy, qz, qw) name the held tool, whose volume is cut from the dough; ``tool`` alone only
    selects the original's per-tool variants (reconstruction, concavity filter).
    Raises ValueError for bad arguments and robocook.PerceptionFailed when no dough can be found.
    """
    pts = points3("points", points)
    cols = points3("colors", colors)
    if len(cols) != len(pts):
        raise ValueError(f"colors: {len(cols)} rows for {len(pts)} points")
    d = _native.perceive_cloud(pts, cols, tool=tool, ee_pose=_pose(ee_pose), gripper_width=float(gripper_width),
                               params_json=_params_json(params))
    return _wrap(d)


def perceive_frames(
    frame_dir: str | os.PathLike,
    *,
    tool: str | None = None,
    ee_pose: Sequence[float] | None = None,
    gripper_width: float = 0.04,
    params: Mapping[str, Any] | None = None,
) -> Perceived:
    """Perceives a camera frame directory: four 16-bit depth PNGs (mm), four colour PNGs and frame.json (see
    docs/frame-format.md). The held tool comes from frame.json unless ``tool`` and ``ee_pose`` are given."""
    d = _native.perceive_frame_dir(os.fspath(frame_dir), tool=tool, ee_pose=_pose(ee_pose),
                                   gripper_width=float(gripper_width), params_json=_params_json(params))
    return _wrap(d)


def perceive_views(
    views: Sequence[Mapping[str, Any]],
    *,
    tool: str | None = None,
    ee_pose: Sequence[float] | None = None,
    gripper_width: float = 0.04,
    params: Mapping[str, Any] | None = None,
) -> Perceived:
    """Perceives camera views as :meth:`robocook.sim.Cell.observe` returns them: dicts of ``name``, ``depth_mm``
    (H, W) uint16, ``color`` (H, W, 3) uint8, ``intrinsics`` (fx, fy, cx, cy) and ``world_from_camera`` (4, 4)
    float32. ``tool`` and ``ee_pose`` as for :func:`perceive_cloud`."""
    views = [dict(v) for v in views]
    d = _native.perceive_views(views, tool=tool, ee_pose=_pose(ee_pose), gripper_width=float(gripper_width),
                               params_json=_params_json(params))
    return _wrap(d)


def read_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """Reads a .ply cloud: (points (N, 3) float32, colours (N, 3) float32 in [0, 1] or None)."""
    return _native.read_ply(os.fspath(path))
