//! Physics checks of the dough solver at the real dough's scale (a 6 x 5.5 x 2.4 cm block on the table at z = 0),
//! coarse enough to run in seconds in a debug build.
use nalgebra::Vector3;
use robocook_sim::{Grid, Material, Mpm, MpmParams, SimError, scene};

const DX: f32 = 0.005;
const TOP: f32 = scene::BLOCK_SIZE[2];

/// The real dough's block on the table and a plate 2 mm above it, coming down at 5 cm/s.
fn press_scene(seed: u64) -> Mpm {
    let mut sim = scene::dough_block(Material::builtin("dough").unwrap(), DX, seed).unwrap();
    sim.bodies.push(scene::press_plate(0.002, 0.05));
    sim
}

fn extent(sim: &Mpm, axis: usize) -> f32 {
    let v = sim.positions().iter().map(|p| p[axis]);
    v.clone().fold(f32::MIN, f32::max) - v.fold(f32::MAX, f32::min)
}

fn top(sim: &Mpm) -> f32 {
    sim.positions().iter().map(|p| p.z).fold(f32::MIN, f32::max)
}

/// Presses until the plate's bottom has come down to `z`; the deepest any particle went into the plate meanwhile.
fn press_to(sim: &mut Mpm, z: f32) -> f32 {
    let mut worst = 0.0f32;
    scene::lower_to(sim, z, |sim| {
        let b = &sim.bodies[0];
        worst = sim.positions().iter().map(|p| -b.signed_distance(*p).0).fold(worst, f32::max);
    })
    .unwrap();
    worst
}

#[test]
fn a_press_flattens_and_widens_keeps_volume_and_mass_and_does_not_pass_through() {
    let mut sim = press_scene(1);
    let (n0, m0, v0) = (sim.positions().len(), sim.total_mass(), sim.volume());
    let (w0, d0) = (extent(&sim, 0), extent(&sim, 1));
    let penetration = press_to(&mut sim, TOP / 2.0);
    assert!(sim.positions().iter().all(|p| p.iter().all(|c| c.is_finite())), "NaN");
    // mass: the same particles, and the grid received all of it
    assert_eq!(sim.positions().len(), n0);
    assert_eq!(sim.total_mass(), m0);
    assert!((sim.grid_mass() - m0).abs() < 1e-4 * m0, "grid mass {} against {m0}", sim.grid_mass());
    // flattened to the plate, widened both ways
    let h = top(&sim);
    assert!(h < TOP / 2.0 + DX, "top at {h}, plate at {}", TOP / 2.0);
    let (w1, d1) = (extent(&sim, 0), extent(&sim, 1));
    assert!(w1 > w0 * 1.15 && d1 > d0 * 1.15, "extents {w0} x {d0} -> {w1} x {d1}");
    // volume within 5 %
    let v1 = sim.volume();
    assert!((v1 / v0 - 1.0).abs() < 0.05, "volume {v0} -> {v1}");
    // nothing deeper in the plate than one cell
    assert!(penetration < DX, "penetration {penetration} m, dx {DX}");
    // nothing under the table by more than one cell
    let low = sim.positions().iter().map(|p| p.z).fold(f32::MAX, f32::min);
    eprintln!(
        "press to half height: {n0} particles, top {h:.4} m, extents {w0:.4} x {d0:.4} -> {w1:.4} x {d1:.4} m, \
         volume x{:.4}, deepest in the plate {:.2} dx, lowest {low:.4} m",
        v1 / v0,
        penetration / DX
    );
    assert!(low > -DX, "lowest particle at {low}");
}

#[test]
fn resting_dough_stays_put() {
    let mut sim = press_scene(2);
    sim.bodies[0].linear_velocity = Vector3::zeros();
    let before = sim.positions().to_vec();
    sim.run(200);
    let moved = sim.positions().iter().zip(&before).map(|(a, b)| (a - b).norm()).fold(0.0f32, f32::max);
    assert!(moved < 0.2 * DX, "a block at rest moved {moved} m under gravity alone");
}

#[test]
fn the_same_on_any_number_of_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut sim = press_scene(3);
            sim.run(60);
            sim.positions().to_vec()
        })
    };
    let one = run(1);
    assert_eq!(one, run(2), "1 and 2 threads differ");
    assert_eq!(one, run(3), "1 and 3 threads differ");
    assert_ne!(one, press_scene(4).positions().to_vec(), "another seed gives another dough");
}

#[test]
fn bad_input_is_an_error() {
    let m = Material::builtin("dough").unwrap();
    let grid = Grid::covering(Vector3::zeros(), Vector3::repeat(0.1), DX).unwrap();
    let p = MpmParams::for_grid(&m, DX);
    let ok = vec![Vector3::repeat(0.05)];
    assert!(matches!(Mpm::new(grid, p, m.clone(), vec![], 1e-9), Err(SimError::BadInput { .. })));
    assert!(matches!(
        Mpm::new(grid, p, m.clone(), vec![Vector3::new(f32::NAN, 0.05, 0.05)], 1e-9),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    assert!(matches!(
        Mpm::new(grid, p, m.clone(), vec![Vector3::repeat(5.0)], 1e-9),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    assert!(matches!(Mpm::new(grid, p, m.clone(), ok.clone(), 0.0), Err(robocook_sim::SimError::BadInput { .. })));
    assert!(matches!(
        Mpm::new(grid, MpmParams { dt: f32::NAN, ..p }, m.clone(), ok.clone(), 1e-9),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    let mut bad = m.clone();
    bad.density = -1.0;
    assert!(matches!(Mpm::new(grid, p, bad, ok.clone(), 1e-9), Err(SimError::BadMaterial { .. })));
    assert!(matches!(
        Grid::covering(Vector3::zeros(), Vector3::zeros(), DX),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    // actions that could never end, or lack their bodies: errors before any substep, the scene as it was
    let mut sim = press_scene(1);
    sim.bodies[0].linear_velocity = Vector3::zeros();
    let before = sim.positions().to_vec();
    assert!(matches!(scene::lower_to(&mut sim, 0.0, |_| {}), Err(robocook_sim::SimError::BadInput { .. })));
    assert!(matches!(scene::pinch(&mut sim, 0.03, 10, |_| {}), Err(robocook_sim::SimError::BadInput { .. })));
    assert!(matches!(
        scene::roll_along(&mut sim, f32::NAN, 0.05, |_| {}),
        Err(robocook_sim::SimError::BadInput { .. })
    ));
    sim.bodies.clear();
    assert!(matches!(scene::roll_along(&mut sim, 0.1, 0.05, |_| {}), Err(robocook_sim::SimError::BadInput { .. })));
    assert_eq!(sim.positions(), &before[..]);
    assert_eq!(sim.time(), 0.0);
    assert!(Mpm::new(grid, p, m, ok, 1e-9).is_ok());
}

/// The dough's extent along x within the slice `|y - y0| < half`, above z = 6 mm (the rods end 2 mm over the
/// table: the thin layer under them is not pinched).
fn width_at(sim: &Mpm, y0: f32, half: f32) -> f32 {
    let xs: Vec<f32> = sim.positions().iter().filter(|p| (p.y - y0).abs() < half && p.z > 0.006).map(|p| p.x).collect();
    xs.iter().cloned().fold(f32::MIN, f32::max) - xs.iter().cloned().fold(f32::MAX, f32::min)
}

#[test]
fn a_rod_pinch_leaves_two_dents_where_the_rods_were() {
    let mut sim = scene::dough_block(Material::builtin("dough").unwrap(), DX, 5).unwrap();
    sim.bodies.extend(scene::rod_fingers(0.002, 0.05));
    let yc = scene::DOUGH_CENTRE[1];
    let (mid0, end0) = (width_at(&sim, yc, 0.004), width_at(&sim, yc + 0.02, 0.004));
    // close to a 3 cm gap (each rod 1.5 cm into the 6 cm block), then open again
    scene::pinch(&mut sim, 0.03, 100, |_| {}).unwrap();
    let (mid1, end1) = (width_at(&sim, yc, 0.004), width_at(&sim, yc + 0.02, 0.004));
    eprintln!("rod pinch: width at the rods {mid0:.4} -> {mid1:.4} m, 2 cm away {end0:.4} -> {end1:.4} m");
    // dents at the rods: the slice between them kept most of the 3 cm the rods pushed in after they let go (6.0 ->
    // 3.8 cm; 3.6 cm when every node inside the rods moved with them, which dragged the dough along as they opened)
    assert!(mid1 < mid0 - 0.018, "width at the rods {mid0} -> {mid1}");
    // away from the rods the dough did not narrow (it bulges a little, if anything)
    assert!(end1 > end0 - 0.005, "width 2 cm away {end0} -> {end1}");
    // the narrowest slice is where the rods were
    let (narrow, _) = (-20..=20)
        .map(|i| {
            let y = yc + i as f32 * 0.001;
            (y, width_at(&sim, y, 0.002))
        })
        .fold((0.0, f32::MAX), |best, (y, w)| if w < best.1 { (y, w) } else { best });
    assert!((narrow - yc).abs() < 0.006, "narrowest slice at y = {narrow}, the rods at {yc}");
}

/// The dough's top within the slice `|x - x0| < half` across the block's middle (|y - centre| < 1 cm).
fn height_at(sim: &Mpm, x0: f32, half: f32) -> f32 {
    let yc = scene::DOUGH_CENTRE[1];
    sim.positions()
        .iter()
        .filter(|p| (p.x - x0).abs() < half && (p.y - yc).abs() < 0.01)
        .map(|p| p.z)
        .fold(f32::MIN, f32::max)
}

#[test]
fn the_roller_lowers_the_height_along_its_path() {
    let mut sim = scene::dough_block(Material::builtin("dough").unwrap(), DX, 6).unwrap();
    sim.bodies.push(scene::roller(0.002));
    let xc = scene::DOUGH_CENTRE[0];
    let stations = [xc - 0.015, xc, xc + 0.015];
    let before: Vec<f32> = stations.iter().map(|&x| height_at(&sim, x, 0.004)).collect();
    let (len0, target) = (extent(&sim, 0), 0.7 * TOP);
    // press down to 70 % of the height, then roll 5 cm along +x
    sim.bodies[0].linear_velocity = Vector3::new(0.0, 0.0, -0.05);
    scene::lower_to(&mut sim, target, |_| {}).unwrap();
    scene::roll_along(&mut sim, 0.1, 0.05, |_| {}).unwrap();
    let after: Vec<f32> = stations.iter().map(|&x| height_at(&sim, x, 0.004)).collect();
    eprintln!(
        "roller: heights at x - 1.5 cm, x, x + 1.5 cm {before:?} -> {after:?} (rolled at {target} m), length {len0:.4} -> {:.4} m",
        extent(&sim, 0)
    );
    for (b, a) in before.iter().zip(&after) {
        assert!(*a < b - 0.003 && *a < target + DX, "height {b} -> {a} on the roller's path (rolled at {target})");
    }
    assert!(extent(&sim, 0) > len0 + 0.005, "rolling did not lengthen the dough");
    assert!(sim.positions().iter().all(|p| p.iter().all(|c| c.is_finite())));
}

#[test]
fn relaxing_a_pressed_dough_forgets_its_stress_and_keeps_its_particles() {
    let mut sim = press_scene(3);
    press_to(&mut sim, TOP * 0.75);
    let det: Vec<f32> = sim.deformation().iter().map(|f| f.determinant()).collect();
    assert!(det.iter().any(|j| (j - 1.0).abs() > 0.01), "the press left no volumetric strain to relax");
    let (x0, m0) = (sim.positions().to_vec(), sim.total_mass());
    sim.relax();
    assert_eq!(sim.positions(), &x0[..], "the particles stay where they are");
    assert_eq!(sim.total_mass(), m0);
    assert!(sim.deformation().iter().all(|f| *f == nalgebra::Matrix3::identity()));
    assert!(sim.velocities().iter().all(|v| *v == nalgebra::Vector3::zeros()));
    let rest = sim.positions().len() as f64 * sim.particle_volume() as f64;
    assert!((sim.volume() / rest - 1.0).abs() < 1e-6, "volume {} against the rest volume {rest}", sim.volume());
}
