//! The tool's motion without the dough simulated (the cell's kinematic mode), which the policies' synthetic data and
//! the learned planner take their tool keyframes from: the same keyframes as a simulated action's.
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_planner::motion::{act_with_tool_keyframes, mean_travel};
use robocook_sim::cell::SimCell;
use robocook_sim::{Material, scene};

fn cell(tool: ToolKind) -> SimCell {
    let dough = scene::dough_block(Material::builtin("dough").unwrap(), 0.008, 0).unwrap();
    let mut cell = SimCell::with_dough(dough, 0, (64, 36)).unwrap();
    cell.fetch(tool).unwrap();
    cell
}

/// The largest mean distance between two keyframe sequences' tool particles, m.
fn apart(a: &[Vec<Point3<f32>>], b: &[Vec<Point3<f32>>]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| mean_travel(x, y)).fold(0.0, f32::max)
}

#[test]
fn a_kinematic_action_moves_the_tool_as_a_simulated_one_and_leaves_the_dough() {
    // a pinch across the block, a press into it, a roll over it
    for (tool, params) in [
        (ToolKind::GripperSymRod, vec![0.005, 0.3, 0.01]),
        (ToolKind::PressSquare, vec![0.005, -0.004, 0.012]),
        (ToolKind::RollerLarge, vec![0.002, 0.0, 0.016, 0.7]),
    ] {
        let mut simulated = cell(tool);
        let before = simulated.dough().dough_positions().to_vec();
        let t0 = std::time::Instant::now();
        let want = act_with_tool_keyframes(&mut simulated, &params, 16).unwrap();
        let sim_s = t0.elapsed().as_secs_f64();
        assert!(simulated.dough().dough_positions().iter().zip(&before).any(|(a, b)| (a - b).norm() > 1e-3));
        let mut dry = cell(tool);
        dry.set_kinematic(true);
        let t0 = std::time::Instant::now();
        let got = act_with_tool_keyframes(&mut dry, &params, 16).unwrap();
        let dry_s = t0.elapsed().as_secs_f64();
        assert_eq!(dry.dough().dough_positions(), &before[..], "{}: the dough moved", tool.name());
        let total: f32 = want.windows(2).map(|w| mean_travel(&w[0], &w[1])).sum();
        let d = apart(&want, &got);
        eprintln!(
            "{}: keyframes {:.2} mm apart over {:.1} mm of travel; {sim_s:.1} s simulated, {dry_s:.2} s kinematic",
            tool.name(),
            d * 1e3,
            total * 1e3
        );
        assert!(total > 0.01, "{}: the tool hardly moved", tool.name());
        // keyframes are picked from the steps nearest equal travel: the kinematic steps are 0.5 mm apart
        assert!(d < 5e-4, "{}: the kinematic keyframes are {:.2} mm from the simulated ones", tool.name(), d * 1e3);
    }
}

#[test]
fn a_kinematic_cell_refuses_the_tools_whose_motion_follows_the_dough() {
    let mut c = cell(ToolKind::CutterPlanar);
    c.set_kinematic(true);
    let e = c.act(&[0.0, 0.0], |_, _| ()).unwrap_err().to_string();
    assert!(e.contains("cutter_planar") && e.contains("simulate"), "{e}");
}
