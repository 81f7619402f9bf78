"""Argument checks shared by the public wrappers: clear ValueErrors before any work."""
from __future__ import annotations

import numpy as np


def points3(name: str, a: object) -> np.ndarray:
    """Returns ``a`` as a C-contiguous (N, 3) float32 array, or raises ValueError saying what was wrong."""
    if not isinstance(a, np.ndarray):
        raise ValueError(f"{name}: expected a numpy array of shape (N, 3) and dtype float32, got {type(a).__name__}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {a.shape}")
    if a.dtype != np.float32:
        raise ValueError(f"{name}: expected dtype float32, got {a.dtype} (use a.astype(np.float32))")
    return np.ascontiguousarray(a)


def points_batch(name: str, a: object) -> np.ndarray:
    """Returns ``a`` as a C-contiguous (B, N, 3) float32 array, or raises ValueError saying what was wrong."""
    if not isinstance(a, np.ndarray) or a.ndim != 3 or a.shape[2] != 3:
        shape = getattr(a, "shape", type(a).__name__)
        raise ValueError(f"{name}: expected a numpy array of shape (B, N, 3), got {shape}")
    if a.dtype != np.float32:
        raise ValueError(f"{name}: expected dtype float32, got {a.dtype} (use a.astype(np.float32))")
    return np.ascontiguousarray(a)
