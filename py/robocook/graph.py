"""The GNN's graphs, sampling and particle normals, computed by the same Rust code that planning uses at run time.

Node order in every graph: dough ``[0, N)``, floor ``[N, N + F)``, tool ``[N + F, N + F + M)``. Edges are in
PyTorch Geometric layout: ``edge_index[0]`` the senders, ``edge_index[1]`` the receivers (always dough particles).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from robocook import _native
from robocook._checks import points3, points_batch

DOUGH_RADIUS = 0.01
"""The reference's dough-dough neighbour radius, metres."""


class Graph(NamedTuple):
    """One scene's graph."""

    edge_index: np.ndarray
    """(2, E) int64: senders, receivers."""
    n_dough_edges: int
    """The first ``n_dough_edges`` edges are dough->dough; the rest tool->dough."""
    edge_attr: np.ndarray | None
    """(E, D) float32 when ``features=True``: ``state_r - state_s`` (position, then normal when given), then
    ``onehot(group_r) - onehot(group_s)`` over the groups dough, floor, tool part 0, tool part 1, ..."""


_NO_FLOOR = np.zeros((0, 3), np.float32)
_NO_FLOOR.flags.writeable = False


def _floor(floor: np.ndarray | None) -> np.ndarray:
    return _NO_FLOOR if floor is None else points3("floor", floor)


def _graph_kwargs(tool_radius: float, dough_radius: float, max_tool_neighbors: int, self_loops: bool) -> dict:
    """The graph parameters both builders take, checked and converted once."""
    if max_tool_neighbors < 0:
        raise ValueError(f"max_tool_neighbors must be >= 0, got {max_tool_neighbors}")
    return dict(dough_radius=float(dough_radius), tool_radius=float(tool_radius),
                max_tool_neighbors=int(max_tool_neighbors), self_loops=bool(self_loops))


def radius_graph(
    dough: np.ndarray,
    tool: np.ndarray,
    floor: np.ndarray | None = None,
    *,
    tool_radius: float,
    dough_radius: float = DOUGH_RADIUS,
    max_tool_neighbors: int = 4,
    self_loops: bool = True,
    features: bool = False,
    tool_groups: np.ndarray | None = None,
    normals: np.ndarray | None = None,
) -> Graph:
    """The RoboCook interaction graph of one scene.

    dough (N, 3), tool (M, 3), floor (F, 3) float32, metres. Dough->dough edges join pairs within ``dough_radius``
    (self-loops included by default); each tool particle sends to its ``max_tool_neighbors`` nearest dough particles
    within ``tool_radius``; floor particles have no edges. With ``features=True`` also the edge features;
    ``tool_groups`` (M,) int gives each tool particle's part (a gripper's finger), ``normals`` (N + F + M, 3) float32
    adds the normal difference."""
    if max_tool_neighbors < 0:
        raise ValueError(f"max_tool_neighbors must be >= 0, got {max_tool_neighbors}")
    groups = None if tool_groups is None else np.ascontiguousarray(tool_groups, dtype=np.int64)
    nrm = None if normals is None else points3("normals", normals)
    # positional, and the point arrays checked by the native side (which reads any strides): this is called once
    # per graph in training loops, where keyword parsing and Python-side checks cost a few percent each
    ei, nd, attr = _native.radius_graph(
        dough, tool, _NO_FLOOR if floor is None else floor, float(dough_radius), float(tool_radius),
        int(max_tool_neighbors), bool(self_loops), groups, nrm, bool(features),
    )
    return Graph(ei, nd, attr)


def radius_graph_batch(
    dough: np.ndarray,
    tool: np.ndarray,
    floor: np.ndarray | None = None,
    *,
    tool_radius: float,
    dough_radius: float = DOUGH_RADIUS,
    max_tool_neighbors: int = 4,
    self_loops: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Graphs of B scenes at once, built in parallel: dough (B, N, 3), tool (B, M, 3), floor (F, 3) shared.
    Returns (edge_index (2, E) int64 with scene b's nodes offset by b * (N + F + M), edge_ptr (B + 1,) int64):
    a PyTorch Geometric batch."""
    kw = _graph_kwargs(tool_radius, dough_radius, max_tool_neighbors, self_loops)
    return _native.radius_graph_batch(points_batch("dough", dough), points_batch("tool", tool), _floor(floor), **kw)


def fps(points: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """Farthest-point sampling: k indices (int64), starting from an index drawn from ``seed``."""
    if k < 0 or seed < 0:
        raise ValueError("k and seed must be >= 0")
    return _native.fps(points3("points", points), int(k), int(seed))


def poisson_disk(points: np.ndarray, n: int, area: float | None = None) -> np.ndarray:
    """n well-spread indices (int64) of a point set sampling a surface (weighted sample elimination). ``area``: the
    surface's area in m^2 if known; estimated from the spacing otherwise. Deterministic."""
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    return _native.poisson_disk(points3("points", points), int(n), None if area is None else float(area))


def ball_query(points: np.ndarray, centers: np.ndarray, radius: float, k: int) -> np.ndarray:
    """(C, k) int64: for each centre the first k indices within ``radius`` in index order, the first repeated
    when fewer (PointNet++); the nearest point when none."""
    if k <= 0:
        raise ValueError(f"k must be positive, got {k}")
    return _native.ball_query(points3("points", points), points3("centers", centers), float(radius), int(k))


def normals(points: np.ndarray, radius: float = 0.01, k: int = 8) -> np.ndarray:
    """Outward unit normals (N, 3) float32 of a particle set, by PCA over at most k neighbours within radius
    (the reference recomputes them so on the GNN's prediction every step)."""
    if k < 3:
        raise ValueError(f"k must be >= 3, got {k}")
    return _native.normals(points3("points", points), float(radius), int(k))
