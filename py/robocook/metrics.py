"""Distances between particle sets, computed by the same Rust code that training and planning use."""
from __future__ import annotations

import numpy as np

from robocook import _native
from robocook._checks import points3, points_batch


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
    return _native.emd(a, b)  # of unequal sizes: robocook.SizeMismatch, a ValueError


def normal_chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """"CD of normals": the Chamfer distance between the clouds' top-surface normals. Each cloud's outward normals
    (1 cm, 8 neighbours); top surface = normals facing up; each top point paired with the other cloud's nearest top
    point; ``|n_a - n_b|`` averaged each way and summed (0 to 4)."""
    return _native.normal_chamfer(points3("a", a), points3("b", b))


def chamfer_batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Chamfer distance of B pairs at once, in parallel: a (B, N, 3), b (B, M, 3) float32 -> (B,) float64."""
    return _native.metric_batch("chamfer", points_batch("a", a), points_batch("b", b))


def normal_chamfer_batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CD of normals of B pairs at once: (B,) float64."""
    return _native.metric_batch("normal_chamfer", points_batch("a", a), points_batch("b", b))


def emd_batch(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact EMD of B pairs at once, in parallel: (values (B,) float64, assignments (B, N) int64)."""
    a, b = points_batch("a", a), points_batch("b", b)
    if a.shape[:2] != b.shape[:2]:
        raise ValueError(f"exact EMD needs equal shapes, got {a.shape} and {b.shape}")
    return _native.emd_batch(a, b)
