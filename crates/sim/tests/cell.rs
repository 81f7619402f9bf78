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

#[test]
fn the_arm_fetches_a_roller_presses_and_rolls_the_dough_flatter_and_longer() {
    let mut cell = Cell::new(Material::builtin("dough").unwrap(), 0.008, 2, (64, 36)).unwrap();
    let m0 = cell.dough.total_mass();
    let (ext0, c0, _) = cell.dough_extent();
    let span = |c: &Cell| {
        let xs = c.dough.positions().iter().map(|p| p.x);
        let (lo, hi) = xs.fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
        hi - lo
    };
    let x0 = span(&cell);
    cell.fetch(ToolKind::RollerLarge).unwrap();
    assert!(cell.press(&[0.0, 0.0, 0.01], |_, _| ()).is_err(), "a roller does not press");
    assert!(cell.roll(&[0.0, 0.0, 0.1 * ext0.height_m, 0.0], |_, _| ()).is_err(), "z under half the height");
    // press to 60% of the height over the centre, then roll 12 cm along +x (theta = 0)
    let z = 0.6 * ext0.height_m;
    let mut lowest_tip = f32::MAX;
    let mut furthest = f32::MIN;
    // while rolling, the roller's surface at its lowest point stands still (it rolls, it does not drag the dough)
    let mut fastest_contact = 0.0f32;
    let mut rolling_steps = 0;
    let record = cell
        .roll(&[0.0, 0.0, z, 0.0], |rigid, _| {
            let tip = rigid.fingertip() * nalgebra::Point3::new(0.0, 0.0, tool_spec(ToolKind::RollerLarge).tip_z_m);
            lowest_tip = lowest_tip.min(tip.z);
            furthest = furthest.max(tip.x);
            if (tip.z - z).abs() < 1e-4 && tip.x > c0.x + 0.01 && tip.x < c0.x + 0.11 {
                // the colliders at the tip: the roller's alone (the fingers hold it 4 cm higher)
                for b in rigid.boundaries(tip.coords.add_scalar(-0.002), tip.coords.add_scalar(0.002)) {
                    fastest_contact = fastest_contact.max(b.velocity_at(tip.coords).norm());
                }
                rolling_steps += 1;
            }
        })
        .unwrap();
    assert!(rolling_steps > 0);
    assert!(fastest_contact < 0.005, "the contact point moves at {fastest_contact} m/s while rolling at 0.05");
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert!(record.substeps > 0);
    assert!((lowest_tip - z).abs() < 1e-3, "the roller went down to {lowest_tip}, asked {z}");
    assert!((furthest - (c0.x + 0.12)).abs() < 2e-3, "rolled to x = {furthest}");
    // the half it rolled over is lower, the dough is longer along the roll; mass kept
    let (ext1, _, _) = cell.dough_extent();
    let ahead_top = cell.dough.positions().iter().filter(|p| p.x > c0.x + 0.005).map(|p| p.z).fold(f32::MIN, f32::max);
    assert!(ahead_top < ext0.height_m - 0.004, "top of the rolled half {ahead_top} (height was {})", ext0.height_m);
    assert!(span(&cell) > x0 + 0.005, "length along the roll {x0} -> {}", span(&cell));
    assert!(ext1.height_m <= ext0.height_m + 1e-3);
    assert_eq!(cell.dough.total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid.held(), None);
}
