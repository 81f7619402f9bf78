//! Bad input gives typed errors, never a panic.
use nalgebra::Point3;
use proptest::prelude::*;
use robocook_core::PointCloud;
use robocook_perception::{Perception, PerceptionError, PerceptionParams};

fn dough_block(n: usize) -> PointCloud {
    dough_block_of_height(n, 0.024)
}

fn dough_block_of_height(n: usize, top_m: f32) -> PointCloud {
    // a beige block on the reference workspace centre, points on its top and one side
    let mut pts = Vec::new();
    for i in 0..n {
        let f = i as f32;
        let (u, v) = ((f * 0.754_877_7).fract(), (f * 0.569_840_3).fract());
        pts.push(Point3::new(0.37 + 0.06 * u, -0.13 + 0.055 * v, top_m));
        pts.push(Point3::new(0.37 + 0.06 * u, -0.13, 0.003 + (top_m - 0.003) * v));
    }
    let colors = vec![[0.9, 0.76, 0.48]; pts.len()];
    PointCloud::with_colors(pts, colors)
}

fn perceive(c: &PointCloud) -> Result<robocook_perception::Perceived, PerceptionError> {
    Perception::new(PerceptionParams::default()).unwrap().perceive_cloud(c, None)
}

#[test]
fn a_clean_block_gives_300_particles() {
    let out = perceive(&dough_block(3000)).unwrap();
    assert_eq!(out.particles.len(), 300);
    assert!(out.particles.iter().all(|p| p.z > 0.0 && p.z < 0.03));
}

#[test]
fn empty_cloud() {
    assert!(matches!(perceive(&PointCloud::with_colors(vec![], vec![])), Err(PerceptionError::EmptyCloud { .. })));
}

#[test]
fn non_finite_point() {
    let mut c = dough_block(1000);
    c.points[17].x = f32::NAN;
    assert!(matches!(perceive(&c), Err(PerceptionError::NonFinitePoint { index: 17 })));
    c.points[17].x = f32::INFINITY;
    assert!(matches!(perceive(&c), Err(PerceptionError::NonFinitePoint { index: 17 })));
}

#[test]
fn no_dough_coloured_points() {
    let mut c = dough_block(1000);
    c.colors = Some(vec![[0.2, 0.3, 0.9]; c.len()]); // blue
    assert!(matches!(perceive(&c), Err(PerceptionError::TooFewDoughPoints { stage: "color_seg", .. })));
}

#[test]
fn missing_colours() {
    let mut c = dough_block(1000);
    c.colors = None;
    assert!(matches!(perceive(&c), Err(PerceptionError::MissingColors)));
}

#[test]
fn dough_outside_the_crop_box() {
    let c = dough_block(1000).transformed(&nalgebra::Isometry3::translation(1.0, 0.0, 0.0));
    assert!(matches!(perceive(&c), Err(PerceptionError::EmptyCloud { stage: "crop" })));
}

#[test]
fn dough_hidden_behind_the_tool() {
    // only a handful of dough points visible: the rest is occluded
    let mut c = dough_block(10);
    c.points.truncate(12);
    c.colors.as_mut().unwrap().truncate(12);
    assert!(matches!(perceive(&c), Err(PerceptionError::TooFewDoughPoints { .. })));
}

#[test]
fn bad_parameters() {
    let p = PerceptionParams { voxel_m: 0.0, ..PerceptionParams::default() };
    assert!(matches!(Perception::new(p), Err(PerceptionError::BadParameter { name: "voxel_m", .. })));
    let p = PerceptionParams { crop_min: [1.0, 0.0, 0.0], ..PerceptionParams::default() };
    assert!(matches!(Perception::new(p), Err(PerceptionError::BadParameter { name: "crop_min/crop_max", .. })));
}

/// Uniform f32 in `lo..hi`, drawn as an integer: proptest's own f32 range sampler (1.10-1.12) trips a debug
/// assertion (`self.low - result < initial.step`, float_samplers.rs) on some seeds, which failed CI once.
fn uniform(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    (0u32..1 << 20).prop_map(move |u| lo + (hi - lo) * u as f32 / (1u32 << 20) as f32)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]
    /// Random clouds in and around the workspace, with random colours and the odd bad value: never a panic.
    #[test]
    fn random_clouds_never_panic(
        pts in prop::collection::vec((uniform(0.28, 0.52), uniform(-0.22, 0.02), uniform(-0.01, 0.08)), 0..600),
        hue_dough in prop::collection::vec(any::<bool>(), 600),
        bad in prop::option::of(0usize..600),
    ) {
        let mut points: Vec<Point3<f32>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
        if let Some(b) = bad && b < points.len() { points[b].z = f32::NAN; }
        let colors = (0..points.len()).map(|i| if hue_dough[i] { [0.9, 0.7, 0.5] } else { [0.3, 0.4, 0.8] }).collect();
        let c = PointCloud::with_colors(points, colors);
        let r = perceive(&c);
        if let Ok(out) = r { prop_assert_eq!(out.particles.len(), 300); }
    }
}

#[test]
fn previous_particles_are_reused_while_the_tool_is_away() {
    use robocook_core::ToolKind;
    use robocook_core::pose::tool_pose_with_tip_at;
    use robocook_core::tool::{ee_from_tool, tool_spec};
    use robocook_perception::ToolState;
    let spec = tool_spec(ToolKind::PressSquare);
    let state_with_tip_at = |z: f32| {
        let world_from_tool = tool_pose_with_tip_at(nalgebra::Vector3::new(0.40, -0.10, z), spec.tip_z_m, 0.0);
        ToolState {
            tool: ToolKind::PressSquare,
            world_from_ee: world_from_tool * ee_from_tool().inverse(),
            gripper_width_m: 0.016,
        }
    };
    let cloud = dough_block_of_height(3000, 0.04);
    let mut p = Perception::new(PerceptionParams::default()).unwrap();
    let first = p.perceive_cloud(&cloud, Some(&state_with_tip_at(0.2))).unwrap();
    assert!(!first.reused_previous);
    assert!(!first.tool_particles.is_empty());
    // the press hovers 16 cm above the dough: nothing can have changed
    let second = p.perceive_cloud(&cloud, Some(&state_with_tip_at(0.2))).unwrap();
    assert!(second.reused_previous);
    assert_eq!(second.particles, first.particles);
    // pressed 2.5 cm into the 4 cm block (deeper than the rule's 1 cm): perceive again, nothing inside the press
    let third = p.perceive_cloud(&cloud, Some(&state_with_tip_at(0.015))).unwrap();
    assert!(!third.reused_previous);
    let t = state_with_tip_at(0.015);
    let press = robocook_perception::tool_removal::PosedTool::new(spec, &t.world_from_tool(), t.gripper_width_m);
    let inside = third.particles.iter().filter(|q| press.signed_distance(q) < -0.001).count();
    assert_eq!(inside, 0, "particles more than 1 mm inside the press");
    assert!(third.particles.iter().any(|q| press.signed_distance(q) < 0.004), "the dough wraps the press");
}
