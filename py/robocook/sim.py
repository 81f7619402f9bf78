"""The simulated RoboCook cell: the Panda with the tool rack, the dough (MLS-MPM) and four RGB-D cameras.

The same cell that ``robocook sim act`` drives, from Python::

    cell = robocook.sim.Cell()
    keyframes = cell.apply("press_square", [0.0, 0.0, 0.012])   # fetch the press, press, (15, N, 3) particles
    views = cell.observe()                                      # four dicts: depth_mm, color, intrinsics, pose
    cell.put_back()

The GIL is released while the cell steps.
"""
from __future__ import annotations

import os

import numpy as np

from robocook import _native

SimFailed = _native.SimFailed


class Cell:
    """A simulated cell. ``dx`` is the MPM grid spacing (m), ``camera_size`` the cameras' (width, height), ``config``
    a cell configuration file (TOML; ``crates/sim/cells/default.toml`` lists its keys and defaults) that changes how
    the actions are carried out (speeds, clearances, the spatulas' set-down)."""

    def __init__(self, seed: int = 0, material: str = "dough", *, dx: float = 0.004,
                 camera_size: tuple[int, int] = (640, 360), config=None) -> None:
        self._dx = float(dx)
        self._config = None if config is None else os.fspath(config)
        self._camera_size = (int(camera_size[0]), int(camera_size[1]))
        self.reset(seed, material)

    def reset(self, seed: int = 0, material: str = "dough", dough="block", *, surface: bool = False) -> None:
        """A fresh cell, the arm ready, every tool on its rack, and the dough of ``material`` (a shipped name:
        dough, play_doh, air_dry_clay, model_foam; or a TOML file's path) as ``dough`` says: ``"block"``, the real
        initial block (6 x 5.5 x 2.4 cm); ``"blob"``, a random lumpy blob of its volume drawn from ``seed``; or an
        (N, 3) array of points inside the dough (a dense cloud such as the real ``dense.npy``) or, with
        ``surface=True``, on its surface (such as 300 perceived particles), its volume filled and resting on the
        table."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        if isinstance(dough, str):
            if dough not in ("block", "blob"):
                raise ValueError(f"dough: 'block', 'blob' or an (N, 3) array of points, got {dough!r}")
            self._cell = _native.SimCell(material, self._dx, int(seed), self._camera_size, self._config)
            if dough == "blob":
                self._cell.perturb("blob", int(seed))
        else:
            dense = np.ascontiguousarray(dough, dtype=np.float32)
            self._cell = _native.SimCell.from_cloud(material, self._dx, int(seed), self._camera_size, dense,
                                                    bool(surface), self._config)

    def perturb(self, kind: str, seed: int = 0) -> int:
        """Changes the dough behind the planner's back and lets it come to rest: ``"fold"`` (the half beyond a
        seeded line through its centre folded over onto the other), ``"add_piece"`` (a 2.4 x 2.4 x 1.2 cm piece
        dropped on a seeded spot of the top) or ``"blob"`` (replaced by a random blob of about its volume).
        Returns the MPM substeps the settling took. Unknown kinds raise ValueError."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        return self._cell.perturb(str(kind), int(seed))

    def apply(self, tool: str, params) -> np.ndarray:
        """Fetches ``tool`` (returning the held one first) and acts with ``params`` as the reference parameterises
        it: grippers ``[r, theta, d]``, presses and punches ``[x, y, z(, theta)]``, rollers ``[x, y, z, theta]``
        (press down, then roll 0.12 m along theta), the knife and the circle cutter ``[x, y]``, the pusher ``[x, y]``
        (the dough pushed along the table by (x, y)), the spatulas ``[x, y]`` (the dough lifted, carried by (x, y)
        and set down), the hook ``[]`` (it closes the mold, presses and opens it: :meth:`place_mold` first).
        Returns the 15 keyframes'
        particles, (15, N, 3) float32. Out-of-bounds or NaN parameters and unknown tools raise ValueError before
        anything moves; tools not simulated yet raise SimFailed."""
        return self._cell.apply(str(tool), [float(p) for p in params])

    def place_mold(self) -> None:
        """Puts the dumpling mold on the table, open, for the hook's action (a no-op when it is there)."""
        self._cell.place_mold()

    def add_filling(self, x: float, y: float, diameter: float = 0.012, material: str = "filling") -> int:
        """Drops a ball of the dumpling's filling, a second material (the shipped ``filling`` or a TOML file), of
        ``diameter`` m over (x, y) onto whatever is there, and lets it come to rest; returns the substeps. Its
        particles follow the dough's in :meth:`particles` (from :attr:`filling_start` on)."""
        return self._cell.add_filling(float(x), float(y), float(diameter), str(material))

    @property
    def filling_start(self) -> int:
        """Where the filling's particles start in :meth:`particles`: the dough's count."""
        return self._cell.filling_start()

    @property
    def mold_angle(self) -> float | None:
        """The mold lid's turn from open (0) towards closed (pi), rad; None without a mold."""
        return self._cell.mold_angle()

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


def identify(observations, prior: str = "dough", *, dx: float = 0.006, seed: int = 1, evaluations: int = 120,
             budget_s: float = 480.0, population: int = 8) -> dict:
    """The dough's material estimated from what a cell saw of a few probe actions (``robocook identify`` from Python).

    ``observations`` is a list of ``(tool, params, seen)``: an action made on a fresh real initial block (a ``Cell()``
    with its default dough) and the (N, 3) points the cameras saw of the dough after it, e.g.::

        cell = robocook.sim.Cell(material="play_doh")
        cell.apply("press_square", [0.0, 0.0, 0.012])
        cell.put_back()
        seen = robocook.perception.perceive_views(cell.observe()).particles
        found = robocook.sim.identify([("press_square", [0.0, 0.0, 0.012], seen)])

    CMA-ES searches Young's modulus, the yield stress, Poisson's ratio and the tools' friction from ``prior`` (which
    also gives the density and the table's friction), each candidate simulating every probe at grid ``dx`` with
    particles from ``seed``, for at most ``evaluations`` candidates or ``budget_s`` seconds. Returns a dict of the
    material's keys (write them to a TOML file for ``Cell(material=...)``), ``score_m`` (the mean distance from the
    seen points to the identified cell's particles), ``prior_score_m``, ``evaluations`` and ``seconds``."""
    obs = [(str(t), [float(v) for v in p], np.ascontiguousarray(s, dtype=np.float32)) for t, p, s in observations]
    return _native.identify(obs, str(prior), float(dx), int(seed), int(evaluations), float(budget_s),
                            int(population))
