import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

import robocook
from robocook import metrics


def cloud(n, seed):
    return np.random.default_rng(seed).normal(scale=0.02, size=(n, 3)).astype(np.float32)


@pytest.mark.parametrize("n", [10, 100, 300])
def test_emd_equals_scipy_assignment(n):
    a, b = cloud(n, 1), cloud(n, 2)
    d = np.linalg.norm(a.astype(np.float64)[:, None] - b.astype(np.float64)[None], axis=-1)
    r, c = linear_sum_assignment(d)
    want = d[r, c].mean()
    got, assignment = metrics.emd_assignment(a, b)
    assert got == pytest.approx(want, rel=1e-6)
    assert assignment.dtype == np.int64 and sorted(assignment) == list(range(n))
    assert d[np.arange(n), assignment].mean() == pytest.approx(want, rel=1e-6)


def test_chamfer_equals_kdtree():
    a, b = cloud(300, 3), cloud(200, 4)
    want = cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean()
    assert metrics.chamfer(a, b) == pytest.approx(want, rel=1e-5)
    assert metrics.chamfer(a, a) == 0.0


def test_bad_inputs():
    a = cloud(10, 1)
    with pytest.raises(ValueError, match="float32"):
        metrics.chamfer(a.astype(np.float64), a)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        metrics.chamfer(a[:, :2].copy(), a)
    with pytest.raises(ValueError, match="equal sizes"):
        metrics.emd(a, cloud(9, 2))
    with pytest.raises(ValueError):
        metrics.chamfer([[0.0, 0.0, 0.0]], a)
    with pytest.raises(robocook.MetricError):
        metrics.chamfer(np.zeros((0, 3), np.float32), a)
    bad = a.copy()
    bad[2, 1] = np.nan
    with pytest.raises(robocook.RobocookError, match="not finite"):
        metrics.emd(a, bad)
