#!/usr/bin/env python3
"""robocook-graph called from Python (robocook.graph / robocook.metrics) on the peers' dumped inputs.

Usage: python bench/graph_python.py DIR [REPEATS]. Prints one JSON line of medians, in the peers' units: radius graph
per graph in microseconds (the 64 scenes one call each, and one radius_graph_batch call), metrics per pair in ms.
"""
import json
import sys
import time

import numpy as np

from robocook import graph, metrics


def median_time(fn, reps):
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main():
    d = sys.argv[1]
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 15
    dough = np.load(f"{d}/graph_dough_64x300x3.npy").astype(np.float32)
    tool = np.load(f"{d}/graph_tool_64x200x3.npy").astype(np.float32)
    kw = dict(tool_radius=0.0155, dough_radius=0.0155, max_tool_neighbors=4, self_loops=False)
    one = median_time(lambda: [graph.radius_graph(dough[b], tool[b], **kw) for b in range(64)], reps)
    bat = median_time(lambda: graph.radius_graph_batch(dough, tool, **kw), reps)
    g = graph.radius_graph(dough[0], tool[0], **kw)
    res = {"bench": "robocook-python", "repeats": reps,
           "radius_graph": {"per_graph_us": round(one / 64 * 1e6, 2), "batch_per_graph_us": round(bat / 64 * 1e6, 2),
                            "graph0_dd_edges": int(g.n_dough_edges),
                            "graph0_tool_edges": int(g.edge_index.shape[1] - g.n_dough_edges)}}
    for n in (300, 2048):
        x = np.load(f"{d}/metrics_n{n}_x.npy").astype(np.float32)
        y = np.load(f"{d}/metrics_n{n}_y.npy").astype(np.float32)
        r = reps if n < 1000 else min(reps, 7)
        res[f"n{n}"] = {
            "chamfer_ms": round(median_time(lambda: metrics.chamfer(x, y), r) * 1e3, 4),
            "chamfer_m": round(metrics.chamfer(x, y), 7),
            "emd_ms": round(median_time(lambda: metrics.emd(x, y), r) * 1e3, 3),
            "emd_m": round(metrics.emd(x, y), 7),
        }
    print(json.dumps(res))


if __name__ == "__main__":
    main()
