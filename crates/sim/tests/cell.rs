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
