"""Every error that can cross from Rust has its own exception class under ``robocook.RobocookError``, grouped by
subsystem; bad arguments and values out of range are ``ValueError`` too. Each class is raised here from Python: by the
call that provokes it where a working install can (``test_a_call_raises_its_class``), and for every class through the
module's own conversion (``test_each_class_is_raised_as_itself``, with ``_native._error_example``)."""
import numpy as np
import pytest

import robocook
from robocook import _native, data, graph, metrics, perception, sim

BASES = {"RobocookError", "PerceptionFailed", "MetricError", "DataError", "SimFailed"}
GROUP = {
    "PerceptionFailed": {"EmptyCloud", "NonFinitePoint", "TooFewDoughPoints", "MissingColors",
                         "PerceptionLengthMismatch", "BadPerceptionParameter", "ReconstructionFailed", "BadCamera"},
    "MetricError": {"EmptyInput", "NonFiniteInput", "SizeMismatch", "MetricLengthMismatch", "MetricOutOfRange",
                    "NotPositive"},
    "DataError": {"NpyError", "PlyError", "StlError", "FrameError", "BadShape", "RecordingError", "EpisodeMalformed"},
    "SimFailed": {"NoToolHeld", "WrongTool", "AlreadyHolding", "NotSimulated", "NothingCut", "NoMold", "MoldNotOpen",
                  "Unreachable", "AssetError", "ParameterCountError", "ParameterOutOfBounds", "PushTooShort",
                  "SettingOutOfRange", "MaterialError", "CellConfigError", "SimInputError"},
}
VALUE_ERRORS = {"UnknownTool", "BadPose", "NonFinitePoint", "MissingColors", "PerceptionLengthMismatch",
                "BadPerceptionParameter", "BadCamera", "EmptyInput", "NonFiniteInput", "SizeMismatch",
                "MetricLengthMismatch", "MetricOutOfRange", "NotPositive", "BadShape", "ParameterCountError",
                "ParameterOutOfBounds", "PushTooShort", "SettingOutOfRange", "MaterialError", "CellConfigError",
                "SimInputError"}
LEAVES = sorted(set(robocook.ERRORS) - BASES)


def test_the_classes_are_the_package_s_and_grouped():
    assert set(robocook.ERRORS) == BASES | {"UnknownTool", "BadPose", "PlanFailed"} | set().union(*GROUP.values())
    for name in robocook.ERRORS:
        cls = getattr(robocook, name)
        assert issubclass(cls, robocook.RobocookError) and cls.__module__ == "robocook" and cls.__doc__
    for base, members in GROUP.items():
        assert all(issubclass(getattr(robocook, m), getattr(robocook, base)) for m in members), base


@pytest.mark.parametrize("name", LEAVES)
def test_each_class_is_raised_as_itself(name):
    cls = getattr(robocook, name)
    with pytest.raises(cls) as caught:
        _native._error_example(name)
    assert type(caught.value) is cls
    assert isinstance(caught.value, ValueError) == (name in VALUE_ERRORS), name
    assert isinstance(caught.value, robocook.RobocookError)


@pytest.fixture(scope="module")
def cloud(real_data):
    return perception.read_ply(real_data / "dumpling/000/raw_4096_rgb.ply")


@pytest.fixture(scope="module")
def cell():
    return sim.Cell(seed=1, dx=0.008, camera_size=(32, 18))


def _points(n, seed):
    return np.random.default_rng(seed).random((n, 3), dtype=np.float32) * 0.05


def _nan(points):
    bad = points.copy()
    bad[2, 1] = np.nan
    return bad


def _text_file(tmp_path, name, text="not what it claims to be"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _not_an_episode(tmp_path):
    path = tmp_path / "run.mcap"
    with data.Recorder(path) as rec:
        rec.particles(_points(300, 0), 0.0)
    return path


CALLS = {
    "UnknownTool": lambda c, s, t: _native.tool_info("knife"),
    "BadPose": lambda c, s, t: perception.perceive_cloud(*c, tool="press_square", ee_pose=[0.4, -0.1, 0.3, 0, 0, 0, 0]),
    "EmptyCloud": lambda c, s, t: perception.perceive_cloud(c[0], c[1], params={"crop_min": [5.0, 5.0, 5.0],
                                                                                  "crop_max": [6.0, 6.0, 6.0]}),
    "NonFinitePoint": lambda c, s, t: perception.perceive_cloud(_nan(c[0]), c[1]),
    "TooFewDoughPoints": lambda c, s, t: perception.perceive_cloud(
        c[0], np.tile(np.array([[0.1, 0.2, 0.9]], np.float32), (len(c[0]), 1))),
    "BadPerceptionParameter": lambda c, s, t: perception.perceive_cloud(*c, params={"voxel_m": -1.0}),
    "EmptyInput": lambda c, s, t: metrics.chamfer(np.zeros((0, 3), np.float32), _points(10, 1)),
    "NonFiniteInput": lambda c, s, t: metrics.emd(_points(10, 1), _nan(_points(10, 1))),
    "SizeMismatch": lambda c, s, t: metrics.emd(_points(10, 1), _points(9, 2)),
    "NotPositive": lambda c, s, t: graph.radius_graph(_points(20, 0), _points(5, 1), tool_radius=0.0),
    "PlyError": lambda c, s, t: perception.read_ply(_text_file(t, "cloud.ply")),
    "RecordingError": lambda c, s, t: data.read_run(_text_file(t, "notes.mcap")),
    "EpisodeMalformed": lambda c, s, t: data.episode_samples(_not_an_episode(t)),
    "ParameterCountError": lambda c, s, t: s.apply("press_square", [0.0]),
    "ParameterOutOfBounds": lambda c, s, t: s.apply("press_square", [0.0, 0.0, 0.5]),
    "PushTooShort": lambda c, s, t: s.apply("pusher", [0.0001, 0.0]),
    "NoMold": lambda c, s, t: s.apply("hook", []),
    "SettingOutOfRange": lambda c, s, t: sim.Cell(dx=0.5),
    "MaterialError": lambda c, s, t: sim.Cell(material="cheese"),
    "CellConfigError": lambda c, s, t: sim.Cell(config=_text_file(t, "cell.toml", "[grip]\nsped = 0.1\n")),
    "SimInputError": lambda c, s, t: s.perturb("squash"),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_a_call_raises_its_class(name, cloud, cell, tmp_path):
    cls = getattr(robocook, name)
    with pytest.raises(cls) as caught:
        CALLS[name](cloud, cell, tmp_path)
    assert type(caught.value) is cls, f"{type(caught.value).__name__}: {caught.value}"
    assert cell.held is None, "a refused action fetched nothing"
