import numpy as np
import pytest

import robocook
from robocook import metrics, perception

STAGES = [("dumpling/000", None), ("dumpling/001_cutter_planar", "cutter_planar"),
          ("dumpling/002_gripper_sym_plane", "gripper_sym_plane"), ("letters/R/stages/000", None)]


@pytest.mark.parametrize("stage,tool", STAGES)
def test_real_capture_matches_the_original(real_data, stage, tool):
    pts, cols = perception.read_ply(real_data / stage / "raw_4096_rgb.ply")
    out = perception.perceive_cloud(pts, cols, tool=tool)
    ref = np.load(real_data / stage / "surface_300.npy").astype(np.float32)
    assert out.particles.shape == (300, 3) and out.particles.dtype == np.float32
    assert out.normals.shape == (300, 3)
    assert np.allclose(np.linalg.norm(out.normals, axis=1), 1.0, atol=1e-4)
    assert metrics.chamfer(out.particles, ref) <= 0.008
    assert metrics.emd(out.particles, ref) <= 0.0055
    assert "poisson" in out.timings_s and sum(out.timings_s.values()) > 0


def test_press_stage_with_alpha_shape(real_data):
    stage = real_data / "dumpling/003_press_square"
    pts, cols = perception.read_ply(stage / "raw_4096_rgb.ply")
    out = perception.perceive_cloud(pts, cols, tool="press_square")  # presses use the alpha shape
    assert out.reconstruction == "alpha"
    assert metrics.emd(out.particles, np.load(stage / "surface_300.npy").astype(np.float32)) <= 0.0055


def test_the_reference_settings_stay_as_close(real_data):
    ref_params = perception.reference_params()
    assert ref_params["outlier_max_passes"] == 20 and ref_params["second_outlier_pass"]
    assert ref_params["surface_projection_m"] == 0.0 and perception.default_params()["surface_projection_m"] > 0.0
    stage = real_data / "dumpling/002_gripper_sym_plane"
    pts, cols = perception.read_ply(stage / "raw_4096_rgb.ply")
    ref = np.load(stage / "surface_300.npy").astype(np.float32)
    ours = perception.perceive_cloud(pts, cols, tool="gripper_sym_plane")
    orig = perception.perceive_cloud(pts, cols, tool="gripper_sym_plane", params=ref_params)
    assert "outlier2" in orig.timings_s and "outlier2" not in ours.timings_s
    assert not np.array_equal(ours.particles, orig.particles)
    assert metrics.emd(orig.particles, ref) <= 0.0055


def test_seeded_and_deterministic(real_data):
    pts, cols = perception.read_ply(real_data / "dumpling/000/raw_4096_rgb.ply")
    a = perception.perceive_cloud(pts, cols)
    b = perception.perceive_cloud(pts, cols)
    assert np.array_equal(a.particles, b.particles)


def test_bad_arguments_raise_value_error(real_data):
    pts, cols = perception.read_ply(real_data / "dumpling/000/raw_4096_rgb.ply")
    with pytest.raises(ValueError, match="float32"):
        perception.perceive_cloud(pts.astype(np.float64), cols)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        perception.perceive_cloud(pts[:, :2].copy(), cols)
    with pytest.raises(ValueError, match="rows"):
        perception.perceive_cloud(pts, cols[:10])
    with pytest.raises(ValueError, match="unknown parameter"):
        perception.perceive_cloud(pts, cols, params={"voxel": 0.001})
    with pytest.raises(ValueError, match="voxel_m"):
        perception.perceive_cloud(pts, cols, params={"voxel_m": -1.0})
    with pytest.raises(ValueError, match="ee_pose"):
        perception.perceive_cloud(pts, cols, ee_pose=[0.4, -0.1, 0.3, 1, 0, 0, 0])
    with pytest.raises(ValueError, match="unknown tool"):
        perception.perceive_cloud(pts, cols, tool="spoon", ee_pose=[0, 0, 0.3, 1, 0, 0, 0])


def test_no_dough_is_a_robocook_error(real_data):
    pts, cols = perception.read_ply(real_data / "dumpling/000/raw_4096_rgb.ply")
    blue = np.tile(np.array([[0.1, 0.2, 0.9]], np.float32), (len(pts), 1))
    with pytest.raises(robocook.PerceptionFailed, match="dough points"):
        perception.perceive_cloud(pts, blue)
    with pytest.raises(robocook.PerceptionFailed, match="empty|no points"):
        perception.perceive_cloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32))
    nan = pts.copy()
    nan[5] = np.nan
    with pytest.raises(robocook.PerceptionFailed, match="not finite"):
        perception.perceive_cloud(nan, cols)


def test_missing_and_malformed_frames(tmp_path):
    with pytest.raises(OSError):
        perception.perceive_frames(tmp_path / "nothing")
    (tmp_path / "frame.json").write_text("{ not json")
    with pytest.raises(robocook.DataError):
        perception.perceive_frames(tmp_path)


def test_tools_catalogue():
    assert len(robocook.TOOLS) == 15 and "gripper_sym_rod" in robocook.TOOLS and "hook" in robocook.TOOLS


def test_the_views_a_simulated_cell_observes_are_perceived_directly():
    from robocook import metrics, sim
    cell = sim.Cell(seed=0, dx=0.006, camera_size=(320, 180))
    out = perception.perceive_views(cell.observe())
    assert out.particles.shape == (300, 3) and out.particles.dtype == np.float32
    # the particles lie on the dough the cameras saw: near the simulator's own particles
    truth = cell.particles()
    near = metrics.chamfer(out.particles, truth[np.random.default_rng(0).choice(len(truth), 300, replace=False)])
    assert near < 0.012, near
    views = cell.observe()
    views[0] = {**views[0], "depth_mm": views[0]["depth_mm"].astype(np.float32)}
    with pytest.raises(ValueError, match="uint16"):
        perception.perceive_views(views)
    with pytest.raises(ValueError, match="at least one"):
        perception.perceive_views([])
