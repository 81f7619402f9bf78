import numpy as np
import pytest
from scipy.spatial import cKDTree

import robocook
from robocook import graph, metrics


def scene(seed, n=300, m=200):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    dough = (u / np.linalg.norm(u, axis=1, keepdims=True) * [0.04, 0.035, 0.03]).astype(np.float32)
    tool = rng.uniform(-0.045, 0.045, size=(m, 3)).astype(np.float32)
    return dough, tool


def test_radius_graph_matches_kdtree():
    dough, tool = scene(0)
    floor = np.array([[x, y, -0.03] for x in (-0.05, 0, 0.05) for y in (-0.05, 0, 0.05)], np.float32)
    r, rt = 0.0155, 0.007
    g = graph.radius_graph(dough, tool, floor, tool_radius=rt, dough_radius=r)
    ei = g.edge_index
    assert ei.dtype == np.int64 and ei.shape[0] == 2
    # dough edges equal cKDTree's ball query (self-loops included)
    tree = cKDTree(dough.astype(np.float64))
    want = {(j, i) for i, nb in enumerate(tree.query_ball_point(dough, r)) for j in nb}
    got = set(map(tuple, ei[:, : g.n_dough_edges].T.tolist()))
    assert got == want
    # tool edges: the 4 nearest dough particles within rt, per tool particle (node ids after dough and floor)
    d, idx = tree.query(tool, k=4, distance_upper_bound=rt)
    want_t = {(300 + 9 + t, int(j)) for t in range(len(tool)) for k, j in enumerate(idx[t]) if np.isfinite(d[t, k])}
    got_t = set(map(tuple, ei[:, g.n_dough_edges:].T.tolist()))
    assert got_t == want_t
    assert not np.isin(np.arange(300, 309), ei).any(), "floor particles have no edges"
    assert (ei[1] < 300).all(), "receivers are dough"


def test_edge_features_and_groups():
    dough, tool = scene(1, n=50, m=20)
    groups = np.array([0] * 10 + [1] * 10)
    nrm = np.tile(np.array([[0, 0, 1]], np.float32), (70, 1))
    g = graph.radius_graph(dough, tool, None, tool_radius=0.01, features=True, tool_groups=groups, normals=nrm)
    assert g.edge_attr.shape == (g.edge_index.shape[1], 3 + 3 + 4)
    pos = np.concatenate([dough, tool])
    s, r = g.edge_index
    np.testing.assert_allclose(g.edge_attr[:, :3], pos[r] - pos[s], atol=1e-7)
    np.testing.assert_allclose(g.edge_attr[:, 3:6], 0.0)
    tool_edges = g.edge_attr[g.n_dough_edges:, 6:]
    assert (tool_edges[:, 0] == 1).all() and (tool_edges[:, 2:].sum(1) == -1).all()


def test_batch_is_the_concatenation_of_single_graphs():
    scenes = [scene(s) for s in range(4)]
    dough = np.stack([d for d, _ in scenes])
    tool = np.stack([t for _, t in scenes])
    ei, ptr = graph.radius_graph_batch(dough, tool, tool_radius=0.007, self_loops=False)
    assert ptr.shape == (5,) and ptr[-1] == ei.shape[1]
    for b, (d, t) in enumerate(scenes):
        single = graph.radius_graph(d, t, tool_radius=0.007, self_loops=False).edge_index
        np.testing.assert_array_equal(ei[:, ptr[b]:ptr[b + 1]] - b * 500, single)


def test_sampling_and_normals():
    dough, _ = scene(2, n=3000)
    f = graph.fps(dough, 300, seed=3)
    assert f.dtype == np.int64 and len(set(f.tolist())) == 300
    np.testing.assert_array_equal(f, graph.fps(dough, 300, seed=3))
    p = graph.poisson_disk(dough, 300)
    assert len(set(p.tolist())) == 300
    kept = dough[p]
    gap_pd = cKDTree(kept).query(kept, k=2)[0][:, 1].min()
    rnd = dough[:300]
    gap_rnd = cKDTree(rnd).query(rnd, k=2)[0][:, 1].min()
    assert gap_pd > 3 * gap_rnd
    bq = graph.ball_query(dough, dough[:5], 0.005, 16)
    assert bq.shape == (5, 16) and (bq[:, 0] <= 4).all()
    assert (np.linalg.norm(dough[bq] - dough[:5, None], axis=-1) <= 0.005 + 1e-7).all()
    n = graph.normals(dough[p])
    radial = kept / np.linalg.norm(kept, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", n, radial) > 0).mean() > 0.97, "outward"


def test_batched_metrics_equal_single():
    a = np.stack([scene(s)[0] for s in range(3)])
    b = np.stack([scene(s + 10)[0] + 0.003 for s in range(3)]).astype(np.float32)
    cd = metrics.chamfer_batch(a, b)
    ev, ea = metrics.emd_batch(a, b)
    nc = metrics.normal_chamfer_batch(a, b)
    for i in range(3):
        assert cd[i] == pytest.approx(metrics.chamfer(a[i], b[i]), rel=1e-12)
        assert ev[i] == pytest.approx(metrics.emd(a[i], b[i]), rel=1e-12)
        assert nc[i] == pytest.approx(metrics.normal_chamfer(a[i], b[i]), rel=1e-12)
        assert sorted(ea[i].tolist()) == list(range(300))
    assert 0 < nc.min() and nc.max() < 4


def test_bad_graph_inputs():
    d, t = scene(0, n=20, m=5)
    with pytest.raises(ValueError, match="positive"):
        graph.radius_graph(d, t, tool_radius=0.0)
    with pytest.raises(ValueError, match="positive"):
        graph.radius_graph(d, t, tool_radius=0.01, dough_radius=-1.0)
    with pytest.raises(robocook.MetricError, match="empty"):
        graph.radius_graph(np.zeros((0, 3), np.float32), t, tool_radius=0.01)
    bad = d.copy()
    bad[3, 0] = np.inf
    with pytest.raises(robocook.MetricError, match="not finite"):
        graph.radius_graph(bad, t, tool_radius=0.01)
    with pytest.raises(ValueError, match="float32"):
        graph.radius_graph(d.astype(np.float64), t, tool_radius=0.01)
    with pytest.raises(ValueError, match="tool_groups"):
        graph.radius_graph(d, t, tool_radius=0.01, features=True, tool_groups=np.zeros(4))
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        graph.radius_graph_batch(d, t, tool_radius=0.01)
    with pytest.raises(ValueError, match="equal shapes"):
        metrics.emd_batch(d[None], d[None, :10])
    with pytest.raises(ValueError):
        graph.ball_query(d, d, 0.0, 4)
    with pytest.raises(ValueError):
        graph.normals(d, k=2)
