//! The whole cell: the arm fetches a press from the rack, presses the dough through the inverse kinematics while
//! the MPM feels the real tool mesh, puts the press back; the cameras see the arm and the tool.
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
use robocook_sim::Material;
use robocook_sim::camera::colors;
use robocook_sim::cell::{Cell, KEYFRAMES};

#[test]
fn the_arm_fetches_a_press_presses_the_dough_and_puts_the_press_back() {
    let mut cell = Cell::new(Material::builtin("dough").unwrap(), 0.008, 0, (160, 90)).unwrap();
    let (m0, v0) = (cell.dough.total_mass(), cell.dough.volume());
    let centre = |c: &Cell| {
        let (_, ctr, _) = c.dough_extent();
        c.dough
            .positions()
            .iter()
            .filter(|p| (p.x - ctr.x).abs() < 0.01 && (p.y - ctr.y).abs() < 0.01)
            .map(|p| p.z)
            .fold(f32::MIN, f32::max)
    };
    let top0 = centre(&cell);
    assert!(cell.press(&[0.0, 0.0, 0.01], |_, _| ()).is_err(), "no press held yet");
    cell.fetch(ToolKind::PressSquare).unwrap();
    assert_eq!(cell.rigid.held(), Some(ToolKind::PressSquare));
    assert!(cell.fetch(ToolKind::RollerLarge).is_err(), "one tool at a time");
    assert!(cell.press(&[0.0, 0.0, 0.5], |_, _| ()).is_err(), "z above the dough's height");
    let mut lowest_tip = f32::MAX;
    let record = cell
        .press(&[0.0, 0.0, 0.012], |rigid, _| {
            let tip = rigid.fingertip() * nalgebra::Point3::new(0.0, 0.0, tool_spec(ToolKind::PressSquare).tip_z_m);
            lowest_tip = lowest_tip.min(tip.z);
        })
        .unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert!(record.substeps > 0);
    assert!((lowest_tip - 0.012).abs() < 5e-4, "the tip went down to {lowest_tip}");
    // the dough under the press came down and stays lower (some elastic spring-back), mass and volume kept
    let top1 = centre(&cell);
    assert!(top1 < top0 - 0.005, "top under the press {top0} -> {top1}");
    assert_eq!(cell.dough.total_mass(), m0);
    assert!((cell.dough.volume() / v0 - 1.0).abs() < 0.05);
    // the cameras see the dough, the arm and the tool
    let frame = cell.observe();
    let seen = |c: [u8; 3]| {
        frame
            .views
            .iter()
            .flat_map(|v| &v.color)
            .filter(|p| p.iter().zip(&c).all(|(a, b)| (*a as i32 - *b as i32).abs() < 60))
            .count()
    };
    assert!(seen(colors::ARM) > 0 && seen(colors::TOOL) > 0);
    assert_eq!(frame.robot.as_ref().unwrap().tool, Some(ToolKind::PressSquare));
    cell.put_back().unwrap();
    assert_eq!(cell.rigid.held(), None);
    assert_eq!(cell.rigid.tool_pose(ToolKind::PressSquare), tool_spec(ToolKind::PressSquare).rack_pose);
}

/// The dough's width along x on the rods' line (|y - centre| < 3 mm, above 6 mm: the rods are round, the dough
/// wraps around them off the line).
fn width_across(cell: &Cell) -> f32 {
    let (_, c, _) = cell.dough_extent();
    let xs: Vec<f32> =
        cell.dough.positions().iter().filter(|p| p.z > 0.006 && (p.y - c.y).abs() < 0.003).map(|p| p.x).collect();
    xs.iter().cloned().fold(f32::MIN, f32::max) - xs.iter().cloned().fold(f32::MAX, f32::min)
}

#[test]
fn the_arm_fetches_a_gripper_pinches_the_dough_and_puts_the_gripper_back() {
    // 6 mm cells: the rod fingers are 2.2 cm thick across their motion, under 3 cells of 8 mm (dough leaks through
    // bodies that thin)
    let mut cell = Cell::new(Material::builtin("dough").unwrap(), 0.006, 1, (64, 36)).unwrap();
    let m0 = cell.dough.total_mass();
    let w0 = width_across(&cell);
    cell.fetch(ToolKind::GripperSymRod).unwrap();
    assert!(cell.grip(&[0.0, 0.0, 0.5], |_, _| ()).is_err(), "d beyond the fingers' range");
    // theta = pi/4 closes the fingers along (-sin(theta + pi/4), cos(theta + pi/4)) = (-1, 0): along x; the finger
    // frames end 1 cm apart (an inner gap of about 3 cm)
    let mut narrowest = f32::MAX;
    let record = cell
        .grip(&[0.0, std::f32::consts::FRAC_PI_4, 0.01], |rigid, _| narrowest = narrowest.min(rigid.gripper_width()))
        .unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert!((narrowest - 0.01).abs() < 1e-4, "the fingers closed to {narrowest}");
    let w1 = width_across(&cell);
    assert!(w1 < w0 - 0.01, "width across the fingers' line {w0} -> {w1}");
    assert_eq!(cell.dough.total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid.tool_pose(ToolKind::GripperSymRod), tool_spec(ToolKind::GripperSymRod).rack_pose);
}
