"""robocook.sim.Cell: the arm fetches a tool, acts on the dough, the cameras see it."""
import numpy as np
import pytest

import robocook
from robocook import sim


@pytest.fixture(scope="module")
def pressed():
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(64, 36))
    before = cell.particles()
    keyframes = cell.apply("press_square", [0.0, 0.0, 0.012])
    return cell, before, keyframes


def top_under_centre(x: np.ndarray) -> float:
    c = x.mean(axis=0)
    near = (np.abs(x[:, 0] - c[0]) < 0.01) & (np.abs(x[:, 1] - c[1]) < 0.01)
    return float(x[near, 2].max())


def test_a_press_lowers_the_dough_and_records_15_keyframes(pressed):
    cell, before, keyframes = pressed
    assert keyframes.shape == (15, before.shape[0], 3) and keyframes.dtype == np.float32
    after = cell.particles()
    assert top_under_centre(after) < top_under_centre(before) - 0.005
    # the deepest keyframe is deeper than the last one (the dough springs back a little after the press)
    assert min(top_under_centre(k) for k in keyframes) <= top_under_centre(keyframes[-1]) + 1e-6
    assert cell.held == "press_square" and cell.time > 0


def test_the_cameras_see_four_views(pressed):
    cell, _, _ = pressed
    views = cell.observe()
    assert [v["name"] for v in views] == ["cam0", "cam1", "cam2", "cam3"]
    for v in views:
        assert v["depth_mm"].shape == (36, 64) and v["depth_mm"].dtype == np.uint16
        assert v["color"].shape == (36, 64, 3) and v["color"].dtype == np.uint8
        assert v["world_from_camera"].shape == (4, 4)
        assert (v["depth_mm"] > 0).mean() > 0.5
    cell.put_back()
    assert cell.held is None


def test_bad_input_is_a_clear_error():
    cell = sim.Cell(seed=1, dx=0.008, camera_size=(32, 18))
    with pytest.raises(robocook.UnknownTool):
        cell.apply("knife", [0.0])
    with pytest.raises(robocook.ParameterCountError, match="takes 3 parameters"):
        cell.apply("press_square", [0.0])
    with pytest.raises(robocook.ParameterOutOfBounds):
        cell.apply("press_square", [0.0, 0.0, 0.5])
    with pytest.raises(robocook.ParameterOutOfBounds):
        cell.apply("press_square", [0.0, float("nan"), 0.01])
    with pytest.raises(robocook.NoMold, match="no mold"):
        cell.apply("hook", [])
    with pytest.raises(ValueError):
        sim.Cell(material="cheese")
    with pytest.raises(ValueError):
        sim.Cell(dx=0.5)
    with pytest.raises(ValueError):
        cell.reset(dough="brick")
    with pytest.raises(ValueError):
        cell.perturb("squash")
    assert cell.held is None


def test_a_roller_rolls_the_dough_longer_along_its_way():
    cell = sim.Cell(seed=2, dx=0.008, camera_size=(32, 18))
    before = cell.particles()
    height = float(before[:, 2].max() - before[:, 2].min())
    # press to 60% of the height over the centre, roll 12 cm along +y (theta = pi/2); the press is put back first
    keyframes = cell.apply("roller_small", [0.0, 0.0, 0.6 * height, float(np.pi / 2)])
    assert keyframes.shape == (15, before.shape[0], 3)
    after = cell.particles()
    span = lambda x: float(x[:, 1].max() - x[:, 1].min())  # noqa: E731
    assert span(after) > span(before) + 0.005
    assert cell.held == "roller_small"


def test_the_knife_leaves_a_gap_through_the_dough():
    cell = sim.Cell(seed=3, dx=0.008, camera_size=(32, 18))
    before = cell.particles()
    cut = float(before[:, 0].mean()) + 0.01
    keyframes = cell.apply("cutter_planar", [0.01, 0.0])
    assert keyframes.shape[0] == 15
    after = cell.particles()
    left, right = after[after[:, 0] < cut, 0], after[after[:, 0] >= cut, 0]
    assert len(left) > len(right) > 0
    # nothing in the kerf: the last particle left of the cut and the first right of it stand apart
    assert right.min() - left.max() > 0.003


def test_perturbations_and_the_other_starting_doughs():
    cell = sim.Cell(seed=4, dx=0.008, camera_size=(32, 18))
    before = cell.particles()
    assert cell.perturb("fold", seed=1) > 0
    folded = cell.particles()
    assert folded.shape == before.shape
    assert folded[:, 2].max() > 1.6 * before[:, 2].max()
    cell.perturb("add_piece", seed=1)
    assert cell.particles().shape[0] > before.shape[0]
    cell.reset(seed=5, dough="blob")
    assert cell.particles().shape[0] != before.shape[0]
    # points inside a dough seen from above down to 5 mm: the dough fills down to the table, its top where it was
    dense = np.mgrid[0.37:0.41:0.002, -0.08:-0.04:0.002, 0.005:0.02:0.002].reshape(3, -1).T
    cell.reset(seed=0, dough=dense)
    p = cell.particles()
    assert p[:, 2].min() < 0.005
    assert abs(float(p[:, 2].max()) - 0.02) < 0.005


def test_a_dough_filled_from_the_real_surface_particles(real_data):
    stage = real_data / "letters" / "R" / "stages" / "000"
    surface = np.load(stage / "surface_300.npy").astype(np.float32)
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(32, 18))
    cell.reset(seed=0, dough=surface, surface=True)
    p = cell.particles()
    # it rests on the table and reaches the surface's top
    assert p[:, 2].min() < 0.004
    assert abs(float(p[:, 2].max()) - float(surface[:, 2].max())) < 0.006
    # its footprint is the surface's, within a cell
    for a in (0, 1):
        assert abs(float(p[:, a].mean()) - float(surface[:, a].mean())) < 0.004
    with pytest.raises(ValueError):
        cell.reset(dough=surface[:3], surface=True)


def test_the_hook_closes_and_opens_the_mold():
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(32, 18))
    assert cell.mold_angle is None
    cell.place_mold()
    assert cell.mold_angle == 0.0
    before = cell.particles()
    frames = cell.apply("hook", [])
    assert frames.shape == (15, len(before), 3)
    assert cell.mold_angle < 1e-3, "open again"
    # the mold is away from the block, which the hook leaves where it was
    assert np.abs(cell.particles() - before).max() < 0.002


def test_a_filling_is_a_second_material_after_the_dough():
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(32, 18))
    n = len(cell.particles())
    assert cell.filling_start == n
    with pytest.raises(ValueError):
        cell.add_filling(0.39, 0.03, diameter=0.5)
    cell.add_filling(0.39, 0.03, diameter=0.02)
    x = cell.particles()
    assert cell.filling_start == n and len(x) > n
    # a ball on the table beside the block: its particles rest near (0.39, 0.03), off the table by less than 2.4 cm
    fill = x[n:]
    assert np.abs(fill[:, :2].mean(axis=0) - [0.39, 0.03]).max() < 0.005
    assert fill[:, 2].min() > -0.002 and fill[:, 2].max() < 0.024


def test_the_large_spatula_carries_the_filling_and_leaves_the_dough():
    cell = sim.Cell(seed=0, dx=0.008, camera_size=(32, 18))
    cell.add_filling(0.39, 0.03, diameter=0.02)
    n = cell.filling_start
    dough0, fill0 = cell.particles()[:n], cell.particles()[n:]
    cell.apply("spatula_large", [0.0, 0.04])
    dough1, fill1 = cell.particles()[:n], cell.particles()[n:]
    moved = fill1[:, :2].mean(axis=0) - fill0[:, :2].mean(axis=0)
    # within two of these 8 mm cells (the ball slides off the tilted blade along the pull-out: 12.8 mm in x, 2026-12-17)
    assert np.abs(moved - [0.0, 0.04]).max() < 0.016, moved
    assert fill1[:, 2].min() > -0.002, "set down on the table"
    assert np.abs(dough1.mean(axis=0) - dough0.mean(axis=0)).max() < 0.002, "the block stays"
