//! Ready-made scenes at the real cell's scale (world frame, metres, table at z = 0): the real dough's initial block
//! and a flat plate to press it with. The tests, the benches and `robocook sim press` use them.
use crate::{Grid, Material, Mpm, MpmParams, RigidBoundary, SimError, Table, dough};
use nalgebra::Vector3;

/// Centre of the real dough on the table (see `assets/robocook-real/README.md`).
pub const DOUGH_CENTRE: [f32; 2] = [0.39, -0.06];
/// The real initial block, m: about 6 x 5.5 x 2.4 cm.
pub const BLOCK_SIZE: [f32; 3] = [0.06, 0.055, 0.024];

/// The real initial block of dough on the table, sampled at two particles per grid cell along each axis (8 per
/// cell), on a grid of spacing `dx` over the work area around it, with the substep [`MpmParams::for_grid`] gives.
pub fn dough_block(material: Material, dx: f32, seed: u64) -> Result<Mpm, SimError> {
    let c = Vector3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], BLOCK_SIZE[2] / 2.0);
    let half = Vector3::from(BLOCK_SIZE) / 2.0;
    let (pts, vol) = dough::block(c - half, c + half, dx / 2.0, seed);
    on_the_table(material, dx, [c.x, c.y], pts, vol)
}

/// How high the grid reaches, m: over the mold's lid standing upright with the dough on it.
const MOLD_CLEARANCE_Z_M: f32 = 0.1;

/// Half the work area's extent around the dough's centre, x and y, m.
const WORK_AREA_HALF_M: [f32; 2] = [0.1, 0.09];

/// Dough particles on the table, on a grid of spacing `dx` over the work area around `centre` (x, y), with the
/// substep [`MpmParams::for_grid`] gives.
fn on_the_table(
    material: Material,
    dx: f32,
    centre: [f32; 2],
    pts: Vec<Vector3<f32>>,
    vol: f32,
) -> Result<Mpm, SimError> {
    let c = Vector3::new(centre[0], centre[1], BLOCK_SIZE[2] / 2.0);
    let area = Vector3::new(WORK_AREA_HALF_M[0], WORK_AREA_HALF_M[1], 0.0);
    // up to the far side of the dumpling mold's open lid and its handle, and high enough for the dough on the lid
    // while it turns (the grid's low corner, and so its nodes, are the work area's alone)
    let mold = robocook_core::tool::mold_spec();
    let mold_far = mold.world_from_mold.translation.y + mold.radius_m + 0.05;
    let hi = c + area + Vector3::new(0.0, 0.0, 0.06);
    let hi = Vector3::new(hi.x, hi.y.max(mold_far), hi.z.max(MOLD_CLEARANCE_Z_M));
    let grid = Grid::covering(c - area - Vector3::new(0.0, 0.0, 0.012 + dx), hi, dx)?;
    let params = MpmParams::for_grid(&material, dx);
    let mut sim = Mpm::new(grid, params, material, pts, vol)?;
    sim.table = Some(Table { height: 0.0, friction: None, holds_plane: false });
    Ok(sim)
}

/// Dough filling the volume a dense cloud samples (the original's `dense.npy`, world frame; see
/// [`dough::from_dense`]) at two particles per grid cell along each axis, on a grid of spacing `dx` over the work area
/// around the cloud's centre (as [`dough_block`]'s), resting on the table: the unseen bottom is filled down to it, the
/// top stays where the cloud has it. Refused: an empty cloud, a non-finite point, a cloud wider than the work area.
pub fn dough_from_cloud(material: Material, dx: f32, seed: u64, cloud: &[Vector3<f32>]) -> Result<Mpm, SimError> {
    let centre = cloud_on_table(cloud, dx, "dough cloud")?;
    let (pts, vol) = dough::from_dense(cloud, dx / 2.0, seed, Some(0.0))
        .ok_or_else(|| SimError::BadInput { what: "dough cloud", reason: "empty, or a point is not finite".into() })?;
    on_the_table(material, dx, centre, pts, vol)
}

/// Dough filling the volume a surface cloud encloses (e.g. 300 perceived surface particles; see
/// [`dough::from_surface`]), resting on the table, as [`dough_from_cloud`] otherwise. The shell's radius is 1.5 times
/// the points' median distance to their nearest neighbour (within 2 to 10 mm), so that neighbours' spheres overlap.
pub fn dough_from_surface(material: Material, dx: f32, seed: u64, cloud: &[Vector3<f32>]) -> Result<Mpm, SimError> {
    let what = "dough surface cloud";
    if cloud.len() < 4 {
        return Err(SimError::BadInput { what, reason: format!("{} points enclose nothing", cloud.len()) });
    }
    // before the lattice over the cloud is allocated: a cloud metres wide would ask for billions of cells
    let centre = cloud_on_table(cloud, dx, what)?;
    // the median nearest-neighbour distance of up to 500 of the points, against all
    let step = cloud.len().div_ceil(500);
    let mut nn: Vec<f32> = (0..cloud.len())
        .step_by(step)
        .map(|i| {
            let p = cloud[i];
            let d = cloud.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, q)| (q - p).norm_squared());
            d.fold(f32::MAX, f32::min).sqrt()
        })
        .collect();
    nn.sort_by(f32::total_cmp);
    let radius = (1.5 * nn[nn.len() / 2]).clamp(0.002, 0.01);
    let (pts, vol) = dough::from_surface(cloud, dx / 2.0, radius, seed, Some(0.0))
        .ok_or_else(|| SimError::BadInput { what, reason: "the points enclose nothing".into() })?;
    on_the_table(material, dx, centre, pts, vol)
}

/// The centre (x, y) of a cloud that can be a dough on the table: not empty, every point finite, no wider than the
/// work area, not below the table by more than a cell nor higher than 6 cm. Else why not (`what` names the cloud).
fn cloud_on_table(cloud: &[Vector3<f32>], dx: f32, what: &'static str) -> Result<[f32; 2], SimError> {
    let bad = |reason: String| SimError::BadInput { what, reason };
    if cloud.is_empty() || cloud.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(bad("empty, or a point is not finite".into()));
    }
    let lo = cloud.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
    let hi = cloud.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
    let [ax, ay] = WORK_AREA_HALF_M;
    if (hi - lo).x > ax || (hi - lo).y > ay || lo.z < -dx || hi.z > 0.06 {
        return Err(bad(format!("the cloud spans {lo:?} to {hi:?}: not a dough on the table")));
    }
    let c = (lo + hi) / 2.0;
    Ok([c.x, c.y])
}

/// A square skin of side `side` and thickness `thickness` (m) lying on the open dumpling mold's floors across its
/// hinge, 0.5 mm over them, sampled at `spacing` ([`crate::dough::block`]): what the hook's action folds.
pub fn skin_on_mold(side: f32, thickness: f32, spacing: f32, seed: u64) -> Vec<Vector3<f32>> {
    let mold = robocook_core::tool::mold_spec();
    let c = mold.world_from_mold.translation.vector;
    let floor = robocook_core::tool::MOLD_FLOOR_M + 0.0005;
    let lo = c + Vector3::new(-side / 2.0, -side / 2.0, floor);
    let hi = c + Vector3::new(side / 2.0, side / 2.0, floor + thickness);
    dough::block(lo, hi, spacing, seed).0
}

/// A 10 x 10 x 2 cm plate centred over the dough, its bottom `gap` above the block, moving down at `speed` m/s.
pub fn press_plate(gap: f32, speed: f32) -> RigidBoundary {
    let mut plate = RigidBoundary::cuboid(
        Vector3::new(0.05, 0.05, 0.01),
        Vector3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], BLOCK_SIZE[2] + gap + 0.01),
    );
    plate.linear_velocity = Vector3::new(0.0, 0.0, -speed);
    plate
}

/// The bottom of body `b` (its lowest point), m.
pub fn bottom(b: &RigidBoundary) -> f32 {
    b.bounds(0.0).0.z
}

/// The Taichi MPM peer's scene (`shared/bench/peers/mpm_taichi.py`) around the given particles (its block of
/// 0.2 x 0.2 x 0.12 on the floor of the unit cube): a 64^3 grid, E = 5e3, nu = 0.2, yield stress 50, density 1,
/// gravity 30, dt = 1e-4, contact softness 666, floor friction 1.5 at z = 3 dx, and its 0.12 x 0.12 x 0.1 box tool 4 mm
/// above the block, coming down at 0.3 units/s. Normalised units, as the peer's.
pub fn taichi_peer(positions: Vec<Vector3<f32>>) -> Result<Mpm, SimError> {
    let material = Material {
        name: "taichi-peer".into(),
        youngs_modulus: 5e3,
        poisson_ratio: 0.2,
        yield_stress: 50.0,
        density: 1.0,
        table_friction: 1.5,
        tool_friction: 0.9,
        description: "the Taichi peer's normalised material".into(),
    };
    let dx = 1.0 / 64.0;
    let grid = Grid { origin: Vector3::zeros(), dx, size: [64; 3] };
    let params =
        MpmParams { dt: 1e-4, gravity: Vector3::new(0.0, 0.0, -30.0), contact_softness: 666.0, mass_scale: 1.0 };
    let n = positions.len().max(1);
    let mut sim = Mpm::new(grid, params, material, positions, 0.2 * 0.2 * 0.12 / n as f32)?;
    sim.table = Some(Table { height: 3.0 * dx, friction: None, holds_plane: false });
    let mut tool = RigidBoundary::cuboid(Vector3::from(TAICHI_TOOL_HALF), Vector3::new(0.5, 0.5, TAICHI_TOOL_START_Z));
    tool.linear_velocity = Vector3::new(0.0, 0.0, -0.3);
    sim.bodies.push(tool);
    Ok(sim)
}

/// Height of the peer's tool centre at the start: block top (3 dx + 0.12) + half height 0.05 + 4 mm.
const TAICHI_TOOL_START_Z: f32 = 3.0 / 64.0 + 0.12 + 0.05 + 0.004;

/// Half extents of the peer's tool.
pub const TAICHI_TOOL_HALF: [f32; 3] = [0.06, 0.06, 0.05];

/// Radius of the rod fingers of [`rod_fingers`], m (thick enough to span three cells of a 5 mm grid: a rod thinner
/// than the grid lets the dough through between its nodes).
pub const ROD_RADIUS: f32 = 0.008;

/// Two vertical rods (radius 8 mm, 5 cm tall, their bottoms 2 mm above the table) on either side of the block along
/// x, `gap` outside its faces, closing towards its centre at `speed` m/s each: a pinch by a rod gripper.
pub fn rod_fingers(gap: f32, speed: f32) -> [RigidBoundary; 2] {
    let upright =
        parry3d::math::Rot3::from_scaled_axis(parry3d::math::Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0));
    [-1.0f32, 1.0].map(|side| {
        let x = DOUGH_CENTRE[0] + side * (BLOCK_SIZE[0] / 2.0 + gap + ROD_RADIUS);
        let mut rod = RigidBoundary::new(
            parry3d::shape::SharedShape::cylinder(0.025, ROD_RADIUS),
            parry3d::math::Pose::from_parts(parry3d::math::Vector::new(x, DOUGH_CENTRE[1], 0.027), upright),
        );
        rod.linear_velocity = Vector3::new(-side * speed, 0.0, 0.0);
        rod
    })
}

/// The inner gap between the two rods of [`rod_fingers`] (surface to surface along x), m.
pub fn rod_gap(rods: &[RigidBoundary]) -> f32 {
    let x: Vec<f32> = rods.iter().map(|r| r.pose.translation.x).collect();
    (x[1] - x[0]).abs() - 2.0 * ROD_RADIUS
}

/// Radius of the roller of [`roller`], m.
pub const ROLLER_RADIUS: f32 = 0.015;

/// A rolling pin: a horizontal cylinder (radius 1.5 cm, 12 cm long, its axis along y) over the block's -x end, its
/// bottom `gap` above the block, at rest; [`roll`] drives it.
pub fn roller(gap: f32) -> RigidBoundary {
    // parry's cylinder axis is y already
    let centre = Vector3::new(
        DOUGH_CENTRE[0] - BLOCK_SIZE[0] / 2.0 + ROLLER_RADIUS,
        DOUGH_CENTRE[1],
        BLOCK_SIZE[2] + gap + ROLLER_RADIUS,
    );
    RigidBoundary::cuboid(Vector3::zeros(), centre)
        .with_shape(parry3d::shape::SharedShape::cylinder(0.06, ROLLER_RADIUS))
}

/// Sets body `b` rolling along +x at `speed` m/s without slipping on a surface below it (angular velocity
/// `speed / radius` about +y).
pub fn roll(b: &mut RigidBoundary, speed: f32, radius: f32) {
    b.linear_velocity = Vector3::new(speed, 0.0, 0.0);
    b.angular_velocity = Vector3::new(0.0, speed / radius, 0.0);
}

/// Substeps until the bottom of body 0 (the plate, the pin) has come down to `z`; `each` sees the scene after every
/// substep (a progress bar, a check). An error, before any substep, when there is no body 0 or it is not moving down.
pub fn lower_to(sim: &mut Mpm, z: f32, mut each: impl FnMut(&Mpm)) -> Result<(), SimError> {
    match sim.bodies.first() {
        Some(b) if b.linear_velocity.z < 0.0 && z.is_finite() => {}
        _ => return Err(bad_action("lowering needs body 0 moving down and a finite target height")),
    }
    while bottom(&sim.bodies[0]) > z {
        sim.substep();
        each(sim);
    }
    Ok(())
}

/// A pinch by the rods of [`rod_fingers`] (bodies 0 and 1): substeps until their inner gap is down to `gap`, then
/// they open at the same speed for `release` substeps. An error, before any substep, unless bodies 0 and 1 close on
/// each other along x.
pub fn pinch(sim: &mut Mpm, gap: f32, release: usize, mut each: impl FnMut(&Mpm)) -> Result<(), SimError> {
    let closing = sim.bodies.len() >= 2 && {
        let (a, b) = (&sim.bodies[0], &sim.bodies[1]);
        let (dx, dv) = (b.pose.translation.x - a.pose.translation.x, b.linear_velocity.x - a.linear_velocity.x);
        dx * dv < 0.0
    };
    if !closing || !gap.is_finite() {
        return Err(bad_action("a pinch needs bodies 0 and 1 closing on each other along x and a finite gap"));
    }
    while rod_gap(&sim.bodies) > gap {
        sim.substep();
        each(sim);
    }
    for b in &mut sim.bodies {
        b.linear_velocity = -b.linear_velocity;
    }
    for _ in 0..release {
        sim.substep();
        each(sim);
    }
    Ok(())
}

/// Rolls the pin of [`roller`] (body 0) `distance` along +x at `speed`, without slipping. An error, before any
/// substep, without a body 0 or for a speed or distance that is not positive and finite.
pub fn roll_along(sim: &mut Mpm, speed: f32, distance: f32, mut each: impl FnMut(&Mpm)) -> Result<(), SimError> {
    let positive = |v: f32| v > 0.0 && v.is_finite();
    if sim.bodies.is_empty() || !positive(speed) || !positive(distance) {
        return Err(bad_action("rolling needs body 0 and a positive, finite speed and distance"));
    }
    roll(&mut sim.bodies[0], speed, ROLLER_RADIUS);
    let start = sim.bodies[0].pose.translation.x;
    while sim.bodies[0].pose.translation.x < start + distance {
        sim.substep();
        each(sim);
    }
    Ok(())
}

/// One of the bare scene's probes of the dough ([`probe`]): no arm, the tool a boundary of the grid moving at a set
/// speed from 2 mm off the real initial block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Probe {
    /// The plate of [`press_plate`] down to the block's height times (1 - depth).
    Press,
    /// The rods of [`rod_fingers`] in to an inner gap of the block's length times depth, and open again.
    Pinch,
    /// The pin of [`roller`] down as the press goes, then [`PROBE_ROLL_M`] along +x.
    Roll,
}

/// How far [`Probe::Roll`] rolls, m.
pub const PROBE_ROLL_M: f32 = 0.05;
/// Substeps [`Probe::Pinch`]'s rods open for after closing.
pub const PROBE_RELEASE: usize = 100;
/// How far a probe's tool starts off the block, m.
const PROBE_GAP_M: f32 = 0.002;

impl Probe {
    /// About how many substeps of `dt` the probe takes to `depth` at `speed` (for a progress bar).
    pub fn substeps(self, dt: f32, depth: f32, speed: f32) -> u64 {
        // how far the tool travels: down to the target height, or in to the target gap (each rod half the way)
        let travel = match self {
            Probe::Press => PROBE_GAP_M + BLOCK_SIZE[2] * depth,
            Probe::Pinch => PROBE_GAP_M + BLOCK_SIZE[0] * (1.0 - depth) / 2.0,
            Probe::Roll => PROBE_GAP_M + BLOCK_SIZE[2] * depth + PROBE_ROLL_M,
        };
        let release = if self == Probe::Pinch { PROBE_RELEASE as u64 } else { 0 };
        (travel / (speed * dt)).ceil() as u64 + release
    }
}

/// Runs `probe` to `depth` at `speed` on the dough of `sim` (the real initial block, [`dough_block`]); `each` sees the
/// scene after every substep. Refused: a depth outside 0 ..= 0.9, a speed outside (0, 1] m/s.
pub fn probe(sim: &mut Mpm, probe: Probe, depth: f32, speed: f32, mut each: impl FnMut(&Mpm)) -> Result<(), SimError> {
    if !(0.0..=0.9).contains(&depth) {
        return Err(SimError::SettingOutOfRange { what: "probe depth", value: depth, lo: 0.0, hi: 0.9 });
    }
    if !(speed > 0.0 && speed <= 1.0) {
        return Err(SimError::SettingOutOfRange { what: "probe speed (m/s)", value: speed, lo: 0.0, hi: 1.0 });
    }
    match probe {
        Probe::Press => sim.bodies.push(press_plate(PROBE_GAP_M, speed)),
        Probe::Pinch => sim.bodies.extend(rod_fingers(PROBE_GAP_M, speed)),
        Probe::Roll => {
            let mut pin = roller(PROBE_GAP_M);
            pin.linear_velocity.z = -speed;
            sim.bodies.push(pin);
        }
    }
    let (press_to, pinch_to) = (BLOCK_SIZE[2] * (1.0 - depth), BLOCK_SIZE[0] * depth);
    match probe {
        Probe::Press => lower_to(sim, press_to, each),
        Probe::Roll => {
            lower_to(sim, press_to, &mut each)?;
            roll_along(sim, speed, PROBE_ROLL_M, &mut each)
        }
        Probe::Pinch => self::pinch(sim, pinch_to, PROBE_RELEASE, each),
    }
}

fn bad_action(reason: &str) -> SimError {
    SimError::BadInput { what: "action", reason: reason.into() }
}
