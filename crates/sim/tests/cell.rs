//! The whole cell: the arm fetches a press from the rack, presses the dough through the inverse kinematics while
//! the MPM feels the real tool mesh, puts the press back; the cameras see the arm and the tool.
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
use robocook_graph::components::component_labels;
use robocook_sim::Material;
use robocook_sim::camera::colors;
use robocook_sim::cell::{KEYFRAMES, SimCell};

#[test]
fn the_arm_fetches_a_press_presses_the_dough_and_puts_the_press_back() {
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), 0.008, 0, (160, 90)).unwrap();
    let (m0, v0) = (cell.dough().total_mass(), cell.dough().volume());
    let centre = |c: &SimCell| {
        let (_, ctr, _) = c.dough_extent();
        c.dough()
            .positions()
            .iter()
            .filter(|p| (p.x - ctr.x).abs() < 0.01 && (p.y - ctr.y).abs() < 0.01)
            .map(|p| p.z)
            .fold(f32::MIN, f32::max)
    };
    let top0 = centre(&cell);
    assert!(
        matches!(cell.press(&[0.0, 0.0, 0.01], |_, _| ()), Err(robocook_sim::SimError::NoToolHeld { .. })),
        "no press held yet"
    );
    cell.fetch(ToolKind::PressSquare).unwrap();
    assert_eq!(cell.rigid().held(), Some(ToolKind::PressSquare));
    assert!(
        matches!(
            cell.fetch(ToolKind::RollerLarge),
            Err(robocook_sim::SimError::AlreadyHolding { held: ToolKind::PressSquare, .. })
        ),
        "one tool at a time"
    );
    assert!(
        matches!(
            cell.press(&[0.0, 0.0, 0.5], |_, _| ()),
            Err(robocook_sim::SimError::ParamOutOfBounds { name: "z", .. })
        ),
        "z above the dough's height"
    );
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
    assert_eq!(cell.dough().total_mass(), m0);
    assert!((cell.dough().volume() / v0 - 1.0).abs() < 0.05);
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
    // parked out of the cameras' way: over its rack slot, still held
    cell.park().unwrap();
    assert_eq!(cell.rigid().held(), Some(ToolKind::PressSquare));
    let (slot, tip) = (tool_spec(ToolKind::PressSquare).rack_pose.translation, cell.rigid().fingertip().translation);
    assert!((tip.x - slot.x).hypot(tip.y - slot.y) < 0.005, "parked at {tip:?}, the slot at {slot:?}");
    assert!(tip.z > slot.z + 0.05, "parked at {} m, the slot at {} m", tip.z, slot.z);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().held(), None);
    assert_eq!(cell.rigid().tool_pose(ToolKind::PressSquare), tool_spec(ToolKind::PressSquare).rack_pose);
}

/// The dough's width along x on the rods' line (|y - centre| < 3 mm, above 6 mm: the rods are round, the dough
/// wraps around them off the line).
fn width_across(cell: &SimCell) -> f32 {
    let (_, c, _) = cell.dough_extent();
    let xs: Vec<f32> =
        cell.dough().positions().iter().filter(|p| p.z > 0.006 && (p.y - c.y).abs() < 0.003).map(|p| p.x).collect();
    xs.iter().cloned().fold(f32::MIN, f32::max) - xs.iter().cloned().fold(f32::MAX, f32::min)
}

#[test]
fn the_arm_fetches_a_gripper_pinches_the_dough_and_puts_the_gripper_back() {
    // 6 mm cells: the rod fingers are 2.2 cm thick across their motion, under 3 cells of 8 mm (dough leaks through
    // bodies that thin)
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), 0.006, 1, (64, 36)).unwrap();
    let m0 = cell.dough().total_mass();
    let w0 = width_across(&cell);
    cell.fetch(ToolKind::GripperSymRod).unwrap();
    assert!(
        matches!(
            cell.grip(&[0.0, 0.0, 0.5], |_, _| ()),
            Err(robocook_sim::SimError::ParamOutOfBounds { name: "d", .. })
        ),
        "d beyond the fingers' range"
    );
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
    assert_eq!(cell.dough().total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().tool_pose(ToolKind::GripperSymRod), tool_spec(ToolKind::GripperSymRod).rack_pose);
}

#[test]
fn the_arm_fetches_a_roller_presses_and_rolls_the_dough_flatter_and_longer() {
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), 0.008, 2, (64, 36)).unwrap();
    let m0 = cell.dough().total_mass();
    let (ext0, c0, _) = cell.dough_extent();
    let span = |c: &SimCell| {
        let xs = c.dough().positions().iter().map(|p| p.x);
        let (lo, hi) = xs.fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
        hi - lo
    };
    let x0 = span(&cell);
    cell.fetch(ToolKind::RollerLarge).unwrap();
    assert!(
        matches!(
            cell.press(&[0.0, 0.0, 0.01], |_, _| ()),
            Err(robocook_sim::SimError::WrongTool { held: ToolKind::RollerLarge, .. })
        ),
        "a roller does not press"
    );
    assert!(
        matches!(
            cell.roll(&[0.0, 0.0, 0.1 * ext0.height_m, 0.0], |_, _| ()),
            Err(robocook_sim::SimError::ParamOutOfBounds { name: "z", .. })
        ),
        "z under half the height"
    );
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
    let ahead_top =
        cell.dough().positions().iter().filter(|p| p.x > c0.x + 0.005).map(|p| p.z).fold(f32::MIN, f32::max);
    assert!(ahead_top < ext0.height_m - 0.004, "top of the rolled half {ahead_top} (height was {})", ext0.height_m);
    assert!(span(&cell) > x0 + 0.005, "length along the roll {x0} -> {}", span(&cell));
    assert!(ext1.height_m <= ext0.height_m + 1e-3);
    assert_eq!(cell.dough().total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().held(), None);
}

/// The connected components of the particles, two particles joined when closer than `r`: each component's size,
/// largest first.
fn components(points: &[nalgebra::Vector3<f32>], r: f32) -> Vec<usize> {
    let labels = component_labels(points, r);
    let mut sizes = std::collections::HashMap::new();
    for l in labels {
        *sizes.entry(l).or_insert(0usize) += 1;
    }
    let mut sizes: Vec<usize> = sizes.into_values().collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    sizes
}

#[test]
fn the_knife_cuts_the_dough_in_two_where_it_went_down() {
    knife_cut(0.004);
}

#[test]
fn the_knife_cuts_on_a_coarse_grid_too() {
    knife_cut(0.008);
}

/// Cuts the real block a third of the way from its +x end on a grid of `dx`, and checks the two pieces.
fn knife_cut(dx: f32) {
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 3, (64, 36)).unwrap();
    let m0 = cell.dough().total_mass();
    let spacing = cell.dough().particle_volume().cbrt();
    let xs =
        || cell.dough().positions().iter().map(|p| p.x).fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
    let (x0, x1) = xs();
    assert_eq!(components(cell.dough().positions(), 1.5 * spacing).len(), 1, "one piece to begin with");
    cell.fetch(ToolKind::CutterPlanar).unwrap();
    let (_, centre, _) = cell.dough_extent();
    // a third of the way from the +x end
    let cut_x = x1 - (x1 - x0) / 3.0;
    let record = cell.cut(&[cut_x - centre.x, 0.0], |_, _| ()).unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert_eq!(cell.dough().total_mass(), m0);
    // the gap between the last particle left of the cut and the first right of it
    let gap = |ps: &[nalgebra::Vector3<f32>]| {
        let left = ps.iter().filter(|p| p.x < cut_x).map(|p| p.x).fold(f32::MIN, f32::max);
        let right = ps.iter().filter(|p| p.x >= cut_x).map(|p| p.x).fold(f32::MAX, f32::min);
        right - left
    };
    let at_the_table = &record.keyframes[KEYFRAMES.div_ceil(2) - 1].particles;
    assert!(
        gap(at_the_table) > 0.9 * cell.config().cut.kerf_m,
        "the blade at the table leaves a gap of {}",
        gap(at_the_table)
    );
    let parts = components(cell.dough().positions(), 1.5 * spacing);
    let n = cell.dough().positions().len();
    eprintln!(
        "knife at x {cut_x:.4} ({x0:.4} .. {x1:.4}): pieces {:?} of {n}, the gap {:.4} m after it lifted",
        &parts[..parts.len().min(5)],
        gap(cell.dough().positions())
    );
    let after = gap(cell.dough().positions());
    assert!(after > 0.75 * cell.config().cut.kerf_m, "the gap closed to {after} once the blade lifted");
    // the share right of the cut, a third
    let right = cell.dough().positions().iter().filter(|p| p.x >= cut_x).count() as f32 / n as f32;
    assert!((right / (1.0 / 3.0) - 1.0).abs() < 0.1, "{right} of the dough lies right of the cut, a third of the way");
    // two pieces, where the kerf is wider than the particles' spacing and jitter (not on a coarse grid, whose
    // particles stand as far apart as the kerf is wide)
    if 1.5 * spacing < 0.9 * cell.config().cut.kerf_m {
        assert!(parts.len() >= 2, "still one piece");
        // the two largest pieces hold nearly all the dough, in the proportion of the cut
        assert!(parts[0] + parts[1] > n * 98 / 100, "pieces {parts:?}");
        let small = parts[1] as f32 / (parts[0] + parts[1]) as f32;
        assert!((small / (1.0 / 3.0) - 1.0).abs() < 0.1, "the smaller piece holds {small}, the cut a third");
    }
    // the scraps cleared: the piece beyond the cut is left, in one piece, and a second clearing has nothing to clear
    assert!(cell.clear_scraps().is_ok());
    let left = cell.dough().positions();
    assert!(left.iter().all(|p| p.x >= cut_x), "dough left on the knife's near side");
    assert_eq!(components(left, 1.5 * spacing).len(), 1, "crumbs left");
    let share = left.len() as f32 / n as f32;
    assert!((share / right - 1.0).abs() < 0.05, "{share} of the dough left, {right} lay beyond the cut");
    assert!(matches!(cell.clear_scraps(), Err(robocook_sim::SimError::NothingCut)), "nothing was cut since");
    assert!(
        matches!(cell.cut(&[0.2, 0.0], |_, _| ()), Err(robocook_sim::SimError::ParamOutOfBounds { name: "x", .. })),
        "off the dough"
    );
    cell.put_back().unwrap();
}

#[test]
fn the_circle_cutter_cuts_a_disc_out_of_a_rolled_sheet() {
    // a rolled-out sheet, 9.6 x 8.8 x 0.6 cm, as a dense cloud on a 1 mm lattice
    let (cx, cy) = (robocook_sim::scene::DOUGH_CENTRE[0], robocook_sim::scene::DOUGH_CENTRE[1]);
    let cloud: Vec<nalgebra::Vector3<f32>> = (0..96)
        .flat_map(|i| (0..88).flat_map(move |j| (0..6).map(move |k| (i, j, k))))
        .map(|(i, j, k)| {
            nalgebra::Vector3::new(
                cx - 0.048 + 0.001 * (i as f32 + 0.5),
                cy - 0.044 + 0.001 * (j as f32 + 0.5),
                0.001 * (k as f32 + 0.5),
            )
        })
        .collect();
    let material = Material::builtin("dough").unwrap();
    let dough = robocook_sim::scene::dough_from_cloud(material, 0.004, 4, &cloud).unwrap();
    let mut cell = SimCell::with_dough(dough, 4, (64, 36)).unwrap();
    let spacing = cell.dough().particle_volume().cbrt();
    assert_eq!(components(cell.dough().positions(), 1.5 * spacing).len(), 1, "one sheet to begin with");
    cell.fetch(ToolKind::CutterCircular).unwrap();
    let (_, centre, _) = cell.dough_extent();
    cell.cut(&[0.0, 0.0], |_, _| ()).unwrap();
    let ps = cell.dough().positions();
    let labels = component_labels(ps, 1.5 * spacing);
    let middle = (0..ps.len())
        .min_by(|&a, &b| {
            let d = |i: usize| (ps[i].xy() - centre.xy()).norm();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let disc: Vec<usize> = (0..ps.len()).filter(|&i| labels[i] == labels[middle]).collect();
    let wall = robocook_core::tool::CIRCLE_CUTTER_WALL;
    let radius = 0.5 * (wall.inner_radius + wall.outer_radius);
    let farthest = disc.iter().map(|&i| (ps[i].xy() - centre.xy()).norm()).fold(0.0f32, f32::max);
    let share = disc.len() as f32 / ps.len() as f32;
    let expected = std::f32::consts::PI * radius * radius / (0.096 * 0.088);
    eprintln!(
        "circle cutter: the disc holds {} of {} particles ({share:.3}; the ring's share of the sheet {expected:.3}), reaching {farthest:.4} m out (the ring {radius:.4} m)",
        disc.len(),
        ps.len()
    );
    // the disc's rim stood half the kerf inside the ring's middle while the wall was there; it may relax outward by no
    // more than that once the wall is gone
    assert!(
        farthest < radius + 0.5 * cell.config().cut.kerf_m,
        "the disc reaches {farthest} m out, past the ring at {radius}"
    );
    assert!((share / expected - 1.0).abs() < 0.1, "the disc holds {share} of the sheet, the ring encloses {expected}");
    // the ring's scraps cleared: the disc is left
    let removed = cell.clear_scraps().unwrap();
    let ps = cell.dough().positions();
    assert_eq!(removed + ps.len(), labels.len());
    assert!(ps.iter().all(|p| (p.xy() - centre.xy()).norm() < wall.inner_radius), "scraps left outside the ring");
    assert!((ps.len() as f32 / disc.len() as f32 - 1.0).abs() < 0.02, "{} left of the disc's {}", ps.len(), disc.len());
    cell.put_back().unwrap();
}

#[test]
fn perturbations_fold_the_dough_add_a_piece_or_replace_it_by_a_blob() {
    use robocook_sim::cell::Perturbation;
    let fresh = || SimCell::new(Material::builtin("dough").unwrap(), 0.006, 2, (64, 36)).unwrap();
    let top = |c: &SimCell| c.dough().positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
    let at_rest = |c: &SimCell| c.dough().velocities().iter().all(|v| v.norm() < 0.002);
    let on_table = |c: &SimCell| c.dough().positions().iter().all(|p| p.z > -0.003);
    assert!(matches!(
        Perturbation::from_name("squash"),
        Err(robocook_sim::SimError::BadInput { what: "perturbation", .. })
    ));
    for (name, kind) in Perturbation::ALL {
        assert_eq!(Perturbation::from_name(name).unwrap(), kind);
        assert_eq!(kind.name(), name);
    }

    // folded: as many particles, about half of them over the old top, on a smaller footprint (its 6 mm columns)
    let footprint = |c: &SimCell| {
        let mut cols: Vec<(i32, i32)> = c
            .dough()
            .positions()
            .iter()
            .map(|p| ((p.x / 0.006).floor() as i32, (p.y / 0.006).floor() as i32))
            .collect();
        cols.sort_unstable();
        cols.dedup();
        cols.len()
    };
    let mut cell = fresh();
    let (n0, top0, area0) = (cell.dough().positions().len(), top(&cell), footprint(&cell));
    cell.perturb(Perturbation::Fold, 7).unwrap();
    assert_eq!(cell.dough().positions().len(), n0);
    assert!(top(&cell) > 1.7 * top0, "folded top {} from {top0}", top(&cell));
    let area1 = footprint(&cell);
    // a fold along a line that is no axis of the block's symmetry leaves the flap overhanging: not quite half
    assert!(area1 < 85 * area0 / 100, "footprint {area0} -> {area1} columns");
    let over = cell.dough().positions().iter().filter(|p| p.z > top0).count();
    assert!((0.35..0.6).contains(&(over as f32 / n0 as f32)), "{over} of {n0} particles over the old top");
    assert!(at_rest(&cell) && on_table(&cell));

    // a piece dropped on top: its particles more, lying on the dough (not floating, not sunk through)
    let mut cell = fresh();
    cell.perturb(Perturbation::AddPiece, 7).unwrap();
    let spacing = cell.dough().particle_volume().cbrt();
    let added = cell.dough().positions().len() - n0;
    let expected = robocook_sim::cell::CellConfig::default()
        .perturb
        .piece_size_m
        .iter()
        .map(|s| (s / spacing).round())
        .product::<f32>() as usize;
    assert_eq!(added, expected);
    let piece_top = top(&cell);
    assert!(
        (piece_top - (top0 + robocook_sim::cell::CellConfig::default().perturb.piece_size_m[2])).abs() < 0.005,
        "piece top {piece_top}, dough top {top0}"
    );
    assert!(at_rest(&cell) && on_table(&cell));

    // a blob: another shape of about the same volume, different for another seed
    let mut a = fresh();
    let v0 = a.dough().volume();
    a.perturb(Perturbation::Blob, 1).unwrap();
    let mut b = fresh();
    b.perturb(Perturbation::Blob, 2).unwrap();
    assert!((a.dough().volume() / v0 - 1.0).abs() < 0.25, "blob volume {} from {v0}", a.dough().volume());
    assert_ne!(a.dough().positions().len(), b.dough().positions().len());
    assert!(at_rest(&a) && on_table(&a));
}

#[test]
fn the_pusher_pushes_the_dough_along_the_table_and_none_passes_through_it() {
    let dx = 0.006;
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 5, (64, 36)).unwrap();
    let m0 = cell.dough().total_mass();
    let (_, c0, _) = cell.dough_extent();
    let rear0 = cell.dough().positions().iter().map(|p| p.x).fold(f32::MAX, f32::min);
    assert!(
        matches!(cell.push(&[0.03, 0.0], |_, _| ()), Err(robocook_sim::SimError::NoToolHeld { .. })),
        "no pusher held yet"
    );
    cell.fetch(ToolKind::Pusher).unwrap();
    assert!(
        matches!(cell.act(&[0.0, 0.0], |_, _| ()), Err(robocook_sim::SimError::PushTooShort { .. })),
        "a push of nothing is refused"
    );
    let record = cell.act(&[0.03, 0.0], |_, _| ()).unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    let (_, c1, _) = cell.dough_extent();
    assert!(c1.x - c0.x > 0.015, "the centre moved {:.4} m along the push", c1.x - c0.x);
    assert!((c1.y - c0.y).abs() < 0.003, "and {:.4} m across it", c1.y - c0.y);
    assert_eq!(cell.dough().total_mass(), m0);
    // the plate's face went 3 cm past the dough's rear: nothing is left behind it by more than a cell
    let rear1 = cell.dough().positions().iter().map(|p| p.x).fold(f32::MAX, f32::min);
    assert!(rear1 > rear0 + 0.03 - dx, "rear {rear0:.4} -> {rear1:.4} m");
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().held(), None);
}

#[test]
fn the_real_doughs_300_surface_particles_fill_about_the_volume_of_its_dense_cloud() {
    let dir = robocook_core::data::real_data_dir().join("letters/R/stages/000");
    let read = |name: &str| -> Vec<nalgebra::Vector3<f32>> {
        let path = dir.join(name);
        let pts = robocook_core::io::read_npy_points(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        pts.iter().map(|p| p.coords).collect()
    };
    let material = Material::builtin("dough").unwrap();
    let from_dense = robocook_sim::scene::dough_from_cloud(material.clone(), 0.004, 0, &read("dense.npy")).unwrap();
    let surface = read("surface_300.npy");
    let from_surface = robocook_sim::scene::dough_from_surface(material, 0.004, 0, &surface).unwrap();
    let (v_dense, v_surface) = (from_dense.volume(), from_surface.volume());
    println!("real R/000: volume {v_surface:.3e} m^3 from the 300 surface particles, {v_dense:.3e} from dense.npy");
    assert!(
        (v_surface / v_dense - 1.0).abs() < 0.15,
        "volume from the surface {v_surface:.3e}, from the dense {v_dense:.3e}"
    );
    // and it lies where the surface is: its top within a few mm of the surface particles' top
    let top = |p: &[nalgebra::Vector3<f32>]| p.iter().map(|p| p.z).fold(f32::MIN, f32::max);
    assert!((top(from_surface.positions()) - top(&surface)).abs() < 0.004);
    assert!(matches!(
        robocook_sim::scene::dough_from_surface(Material::builtin("dough").unwrap(), 0.004, 0, &surface[..3]),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    // a cloud ten times as large is refused before a lattice over it is made (it would take gigabytes)
    let wide: Vec<_> = surface.iter().map(|p| p * 10.0).collect();
    assert!(matches!(
        robocook_sim::scene::dough_from_surface(Material::builtin("dough").unwrap(), 0.004, 0, &wide),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
}

#[test]
fn a_spatula_lifts_the_dough_off_the_table_carries_it_and_sets_it_down_elsewhere() {
    let dx = 0.006;
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 0, (64, 36)).unwrap();
    let m0 = cell.dough().total_mass();
    let (e0, c0, _) = cell.dough_extent();
    cell.fetch(ToolKind::SpatulaLarge).unwrap();
    assert!(
        matches!(cell.act(&[0.25, 0.0], |_, _| ()), Err(robocook_sim::SimError::ParamOutOfBounds { .. })),
        "a carry beyond the bounds is refused"
    );
    // the blade's underside at its lowest, over the whole action, and the dough's lowest point while it is highest
    let blade = robocook_core::tool::SPATULA_LARGE_BLADE;
    let (mut lowest_blade, mut dough_high) = (f32::MAX, f32::MIN);
    let mut through = 0usize;
    let record = cell
        .act(&[0.0, -0.04], |rigid, mpm| {
            let pose = rigid.tool_pose(ToolKind::SpatulaLarge);
            let face = |x: f32| (pose * nalgebra::Point3::new(x, 0.0, blade.z_top_m)).z;
            let top = face(blade.rear_x_m).max(face(blade.leading_x_m()));
            lowest_blade = lowest_blade.min(top);
            let low = mpm.positions().iter().map(|p| p.z).fold(f32::MAX, f32::min);
            dough_high = dough_high.max(low);
            // while the blade is up and level, nothing lies under its top by more than a cell within its square
            if top > 0.02 && (face(blade.rear_x_m) - face(blade.leading_x_m())).abs() < 1e-3 {
                let inv = pose.inverse();
                through += mpm
                    .positions()
                    .iter()
                    .map(|p| inv * nalgebra::Point3::from(*p))
                    .filter(|q| q.x > blade.rear_x_m && q.x < blade.leading_x_m() && q.y.abs() < 0.5 * blade.side_m)
                    .filter(|q| q.z > blade.z_top_m + dx && q.z < blade.z_top_m + 0.03)
                    .count();
            }
        })
        .unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert!(lowest_blade < 0.004, "the blade came down to {lowest_blade} m over the table");
    // lifted: at its highest the whole dough was well off the table
    assert!(dough_high > 0.5 * cell.config().carry.lift_m, "the dough's lowest point rose to {dough_high} m at most");
    assert_eq!(through, 0, "particles under the lifted blade (tool z beyond its top by more than a cell)");
    // set down: on the table again, where it was carried to, about as tall as before
    let (e1, c1, lo1) = cell.dough_extent();
    assert!(lo1.abs() < dx, "the dough's lowest point is {lo1} m from the table");
    let moved = (c1 - c0).xy();
    println!(
        "spatula: blade down to {lowest_blade:.4} m, dough lifted to {dough_high:.4} m, moved ({:.4}, {:.4}) m, \
         height {:.4} -> {:.4} m, {} substeps",
        moved.x, moved.y, e0.height_m, e1.height_m, record.substeps
    );
    // across the blade's pull within a cm; along it (towards the robot's base) within 2.5 cm, what a peel's set-down
    // varies by with what the piece lands on (this block on the table comes back 2 cm further than a skin on the mold,
    // for which CarryConfig::peel_drag_m is set)
    let pull = (-c0.xy()).normalize();
    let off = moved - nalgebra::Vector2::new(0.0, -0.04);
    let (along, across) = (off.dot(&pull), off.perp(&pull));
    assert!(along.abs() < 0.025 && across.abs() < 0.01, "carried by (0, -0.04) m, moved {moved:?}");
    assert!(e1.height_m > 0.7 * e0.height_m, "height {} -> {} m", e0.height_m, e1.height_m);
    assert_eq!(cell.dough().total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().held(), None);
}

#[test]
fn the_hook_closes_the_mold_folding_the_skin_on_it_and_opens_it_again() {
    let dx = 0.006;
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 0, (64, 36)).unwrap();
    cell.fetch(ToolKind::Hook).unwrap();
    assert!(matches!(cell.act(&[], |_, _| ()), Err(robocook_sim::SimError::NoMold { .. })), "no mold on the table yet");
    cell.put_back().unwrap();
    cell.place_mold().unwrap();
    // a 4.8 x 4.8 cm skin, 4 mm thick, on the open mold's floors across the hinge
    let c = robocook_core::tool::mold_spec().world_from_mold.translation.vector;
    let skin = robocook_sim::scene::skin_on_mold(0.048, 0.004, dx / 2.0, 0);
    cell.reshape_dough(skin.clone()).unwrap();
    let m0 = cell.dough().total_mass();
    cell.fetch(ToolKind::Hook).unwrap();
    let mut widest = 0.0f32;
    let record = cell.act(&[], |rigid, _| widest = widest.max(rigid.mold_angle().unwrap_or(0.0))).unwrap();
    assert_eq!(record.keyframes.len(), KEYFRAMES);
    assert!((widest - std::f32::consts::PI).abs() < 1e-3, "the lid turned {widest} rad at most");
    assert!(cell.rigid().mold_angle().unwrap() < 1e-3, "and is open again");
    // the half that lay on the lid (mold y > 0) now lies over the base's half, on top of it
    let pressed = &record.keyframes[KEYFRAMES.div_ceil(2)].particles;
    let end = cell.dough().positions();
    let (mut folded, mut lid_half, mut z_lid, mut z_base, mut n_base) = (0usize, 0usize, 0.0f32, 0.0f32, 0usize);
    for ((p0, p1), p) in skin.iter().zip(pressed).zip(end) {
        if p0.y > c.y + 0.004 {
            lid_half += 1;
            if p.y < c.y {
                folded += 1;
                z_lid += p.z;
            }
        } else if p0.y < c.y - 0.004 {
            n_base += 1;
            z_base += p.z;
        }
        // while pressed, none is beyond the closed halves' cavity
        assert!(p1.z < 2.0 * robocook_core::tool::MOLD_RIM_M + dx, "a particle at {p1:?} over the closed lid");
    }
    let (z_lid, z_base) = (z_lid / folded.max(1) as f32, z_base / n_base.max(1) as f32);
    println!("mold: {folded} of the lid half's {lid_half} particles folded over, at {z_lid:.4} m over {z_base:.4} m");
    assert!(folded as f32 > 0.9 * lid_half as f32, "{folded} of {lid_half} folded over");
    assert!(z_lid > z_base + 0.002, "the folded half at {z_lid} m, the base half at {z_base} m");
    assert_eq!(cell.dough().total_mass(), m0);
    cell.put_back().unwrap();
    assert_eq!(cell.rigid().held(), None);
}

#[test]
fn the_mold_closes_the_skin_over_a_filling_a_second_material() {
    let dx = 0.006;
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 0, (64, 36)).unwrap();
    cell.place_mold().unwrap();
    let c = robocook_core::tool::mold_spec().world_from_mold.translation.vector;
    cell.reshape_dough(robocook_sim::scene::skin_on_mold(0.054, 0.003, dx / 2.0, 0)).unwrap();
    let m_skin = cell.dough().total_mass();
    let filling = Material::builtin("filling").unwrap();
    assert!(
        matches!(
            cell.add_filling([c.x, c.y - 0.013], 0.05, filling.clone()),
            Err(robocook_sim::SimError::BadInput { what: "filling", .. })
        ),
        "too big a ball"
    );
    assert!(cell.add_filling([c.x, c.y - 0.013], 0.02, Material::builtin("play_doh").unwrap()).is_ok());
    assert!(
        matches!(
            cell.add_filling([c.x, c.y - 0.013], 0.02, filling.clone()),
            Err(robocook_sim::SimError::BadInput { what: "filling", .. })
        ),
        "a second filling material"
    );
    // start again with the filling alone
    cell.reshape_dough(robocook_sim::scene::skin_on_mold(0.054, 0.003, dx / 2.0, 0)).unwrap();
    cell.add_filling([c.x, c.y - 0.015], 0.012, filling.clone()).unwrap();
    let start = cell.dough().filling_start();
    let n_fill = cell.dough().positions().len() - start;
    assert!(n_fill > 20, "{n_fill} filling particles");
    assert_eq!(cell.dough().filling_material().map(|m| m.name.as_str()), Some("filling"));
    let m0 = cell.dough().total_mass();
    let expect = m_skin + n_fill as f64 * (filling.density * cell.dough().particle_volume()) as f64;
    assert!((m0 / expect - 1.0).abs() < 1e-9, "mass {m0} against {expect}");
    // the filling rests on the skin, on the base's half
    let skin0: Vec<_> = cell.dough().positions()[..start].to_vec();
    let fill_z0 = cell.dough().positions()[start..].iter().map(|p| p.z).fold(f32::MAX, f32::min);
    assert!(fill_z0 > robocook_core::tool::MOLD_FLOOR_M + 0.002, "the filling's bottom at {fill_z0} m");
    cell.fetch(ToolKind::Hook).unwrap();
    cell.act(&[], |_, _| ()).unwrap();
    assert_eq!(cell.dough().total_mass(), m0);
    // in the filling's footprint: the base half's skin under it, the folded half over it
    let x = cell.dough().positions();
    let fill = &x[start..];
    let fc = fill.iter().sum::<nalgebra::Vector3<f32>>() / n_fill as f32;
    let near = |p: &nalgebra::Vector3<f32>| (p.xy() - fc.xy()).norm() < 0.01;
    let (mut below, mut above) = (Vec::new(), Vec::new());
    for (p0, p) in skin0.iter().zip(&x[..start]) {
        if near(p) {
            if p0.y > c.y + 0.004 {
                above.push(p.z)
            } else if p0.y < c.y - 0.004 {
                below.push(p.z)
            }
        }
    }
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
    println!(
        "dumpling: filling centre {:.4} m high between the skin's {:.4} ({} particles) and its folded half's {:.4} ({})",
        fc.z,
        mean(&below),
        below.len(),
        mean(&above),
        above.len()
    );
    assert!(!below.is_empty() && !above.is_empty(), "skin under and over the filling");
    assert!(mean(&below) < fc.z && fc.z < mean(&above), "the filling between the skin's two halves");
    assert!(fc.y < c.y, "the filling stays on the base's half");
    // taking dough away keeps the filling, and refuses to take all of the dough
    let fill_before = cell.dough().positions()[start..].to_vec();
    assert!(
        matches!(cell.remove_dough(|_| true), Err(robocook_sim::SimError::BadInput { what: "particles", .. })),
        "all of the dough"
    );
    assert_eq!(cell.dough().positions().len(), start + n_fill, "a refused removal changed nothing");
    let beyond = cell.dough().dough_positions().iter().filter(|p| p.y > c.y).count();
    assert!(beyond > 0);
    let removed = cell.remove_dough(|p| p.y > c.y).unwrap();
    assert_eq!(removed, beyond);
    assert_eq!(cell.dough().filling_start(), start - removed);
    assert_eq!(cell.dough().dough_positions().len(), start - removed);
    assert!(cell.dough().dough_positions().iter().all(|p| p.y <= c.y));
    assert_eq!(cell.dough().positions()[start - removed..], fill_before[..], "the filling as it was");
}

#[test]
fn a_skin_carried_onto_the_mold_by_the_small_spatula_lies_flat_on_it() {
    // an ideal 7 cm, 4 mm disc on the table 1 cm short of the open mold, where the dumpling's pusher leaves the skin
    let mold = robocook_core::tool::mold_spec();
    let hinge = mold.world_from_mold.translation.vector;
    let (radius, thickness, step) = (0.035f32, 0.004f32, 0.001f32);
    let centre = nalgebra::Vector3::new(hinge.x, hinge.y - mold.radius_m - 0.01 - radius, 0.0);
    let n = (radius / step) as i32;
    let cloud: Vec<nalgebra::Vector3<f32>> = (-n..=n)
        .flat_map(|i| (-n..=n).map(move |j| (i as f32 * step, j as f32 * step)))
        .filter(|(x, y)| x.hypot(*y) <= radius)
        .flat_map(|(x, y)| {
            (0..=(thickness / step) as i32).map(move |k| centre + nalgebra::Vector3::new(x, y, k as f32 * step))
        })
        .collect();
    let dough = robocook_sim::scene::dough_from_cloud(Material::builtin("dough").unwrap(), 0.004, 0, &cloud).unwrap();
    let mut cell = SimCell::with_dough(dough, 0, (64, 36)).unwrap();
    cell.place_mold().unwrap();
    // the extent between the 0.5th and 99.5th percentiles along x and y, and the 95th percentile of the heights
    let shape = |c: &SimCell| {
        let x = c.dough().dough_positions();
        let q = |a: usize, f: f32| {
            let mut v: Vec<f32> = x.iter().map(|p| p[a]).collect();
            v.sort_by(f32::total_cmp);
            v[((v.len() - 1) as f32 * f) as usize]
        };
        (q(0, 0.995) - q(0, 0.005), q(1, 0.995) - q(1, 0.005), q(2, 0.95))
    };
    let (w0, d0, z0) = shape(&cell);
    cell.fetch(ToolKind::SpatulaSmall).unwrap();
    let c = cell.dough_extent().1;
    cell.act(&[hinge.x - c.x, hinge.y - c.y], |_, _| ()).unwrap();
    let (w1, d1, z1) = shape(&cell);
    eprintln!(
        "the skin: {:.1} x {:.1} cm, z95 {:.1} mm on the table; {:.1} x {:.1} cm, z95 {:.1} mm on the mold",
        100.0 * w0,
        100.0 * d0,
        1e3 * z0,
        100.0 * w1,
        100.0 * d1,
        1e3 * z1
    );
    // as wide both ways as it was (a skin crumpled by its set-down came out 5 cm one way), no thicker over the mold's
    // floor than twice its height on the table (three layers are three times), and over the mold
    assert!(w1 > 0.9 * w0 && d1 > 0.9 * d0, "{w0} x {d0} -> {w1} x {d1} m");
    assert!(z1 - robocook_core::tool::MOLD_FLOOR_M < 2.0 * z0, "z95 {z0} -> {z1} m");
    // on the hinge across it (y); along the blade's pull (x) within 2.5 cm (it lands 1 cm past the hinge at these
    // 4 mm cells, CarryConfig::peel_drag_m)
    let c1 = cell.dough_extent().1;
    assert!(
        (c1.y - hinge.y).abs() < 0.01 && (c1.x - hinge.x).abs() < 0.025,
        "the skin's centre {c1:?}, the hinge {hinge:?}"
    );
}
