"""Distances between particle sets, computed by the same Rust code that training and planning use."""
from __future__ import annotations

import numpy as np

from robocook import _native
from robocook._checks import points3


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Chamfer distance: mean nearest-neighbour distance from a to b plus from b to a, metres.
    a, b: (N, 3) and (M, 3) float32."""
    return _native.chamfer(points3("a", a), points3("b", b))


def emd(a: np.ndarray, b: np.ndarray) -> float:
    """Exact earth mover's distance (optimal one-to-one matching, mean matched distance), metres. Equal sizes."""
    return emd_assignment(a, b)[0]


def emd_assignment(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """Exact EMD and its matching: (mean distance, assignment (N,) int64 with a[i] matched to b[assignment[i]]).
    Use the assignment to build a differentiable loss: ((a - b[assignment]) ** 2).sum(-1).sqrt().mean()."""
    a, b = points3("a", a), points3("b", b)
    if len(a) != len(b):
        raise ValueError(f"exact EMD needs equal sizes, got {len(a)} and {len(b)}")
    return _native.emd(a, b)
