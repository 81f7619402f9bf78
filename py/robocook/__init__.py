"""RoboCook in Rust: perceive, model and shape elasto-plastic dough with 15 tools.

The heavy geometry runs in Rust (``robocook._native``); this package gives it a Python face:
``robocook.perception`` (RGB-D or clouds to 300 dough particles), ``robocook.graph`` (the GNN's graphs, sampling,
normals), ``robocook.metrics`` (Chamfer, exact EMD, CD of normals), ``robocook.sim`` (the simulated cell) and
``robocook.data`` (run recordings).
Errors derive from :class:`RobocookError`; bad arguments raise :class:`ValueError`.
"""
from robocook._native import (  # noqa: F401
    DataError,
    MetricError,
    PerceptionFailed,
    RobocookError,
    __version__,
    tool_names,
)
from robocook import data, graph, metrics, perception, sim  # noqa: F401

TOOLS = tuple(tool_names())
"""The 15 tool names, in catalogue order."""

__all__ = ["RobocookError", "PerceptionFailed", "MetricError", "DataError", "TOOLS", "perception", "graph", "metrics", "sim", "data",
           "__version__"]
