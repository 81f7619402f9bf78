"""The simulated RoboCook cell: the Panda with the tool rack, the dough (MLS-MPM) and four RGB-D cameras.

The same cell that ``robocook sim act`` drives, from Python::

    cell = robocook.sim.Cell()
    keyframes = cell.apply("press_square", [0.0, 0.0, 0.012])   # fetch the press, press, (15, N, 3) particles
    views = cell.observe()                                      # four dicts: depth_mm, color, intrinsics, pose
    cell.put_back()

The GIL is released while the cell steps.
"""
from __future__ import annotations

import numpy as np

from robocook import _native

SimFailed = _native.SimFailed


class Cell:
    """A simulated cell. ``dx`` is the MPM grid spacing (m), ``camera_size`` the cameras' (width, height)."""

    def __init__(self, seed: int = 0, material: str = "dough", *, dx: float = 0.004,
                 camera_size: tuple[int, int] = (640, 360)) -> None:
        self._dx = float(dx)
        self._camera_size = (int(camera_size[0]), int(camera_size[1]))
        self.reset(seed, material)

    def reset(self, seed: int = 0, material: str = "dough", dough: str = "block") -> None:
        """A fresh cell: the real initial block of ``material`` (dough, play_doh, air_dry_clay, model_foam), the arm
        ready, every tool on its rack. Only ``dough="block"`` so far."""
        if dough != "block":
            raise ValueError(f"dough: only 'block' (the real initial block) so far, got {dough!r}")
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self._cell = _native.SimCell(material, self._dx, int(seed), self._camera_size)

    def apply(self, tool: str, params) -> np.ndarray:
        """Fetches ``tool`` (returning the held one first) and acts with ``params`` as the reference parameterises
        it: grippers ``[r, theta, d]``, presses and punches ``[x, y, z(, theta)]``, rollers ``[x, y, z, theta]``
        (press down, then roll 0.12 m along theta). Returns the 15 keyframes'
        particles, (15, N, 3) float32. Out-of-bounds or NaN parameters and unknown tools raise ValueError before
        anything moves; tools not simulated yet raise SimFailed."""
        return self._cell.apply(str(tool), [float(p) for p in params])

    def put_back(self) -> None:
        """Returns the held tool to its rack slot."""
        self._cell.put_back()

    def observe(self) -> list[dict]:
        """The four cameras' images now: dicts with ``name``, ``depth_mm`` (H, W) uint16, ``color`` (H, W, 3)
        uint8, ``intrinsics`` (fx, fy, cx, cy) and ``world_from_camera`` (4, 4) float32."""
        return self._cell.observe()

    def particles(self) -> np.ndarray:
        """The dough's MPM particles, (N, 3) float32, m."""
        return self._cell.particles()

    @property
    def held(self) -> str | None:
        """The held tool's name, or None."""
        return self._cell.held()

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._cell.time()
