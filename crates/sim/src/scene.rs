//! Ready-made scenes at the real cell's scale (world frame, metres, table at z = 0): the real dough's initial block
//! and a flat plate to press it with. The tests, the benches and `robocook sim press` use them.
use crate::{Grid, Material, Mpm, MpmParams, RigidBoundary, SimError, Table, dough};
use nalgebra::Vector3;

/// Centre of the real dough on the table (see `shared/data/robocook-real/README.md`).
pub const DOUGH_CENTRE: [f32; 2] = [0.39, -0.06];
/// The real initial block, m: about 6 x 5.5 x 2.4 cm.
pub const BLOCK_SIZE: [f32; 3] = [0.06, 0.055, 0.024];

/// The real initial block of dough on the table, sampled at two particles per grid cell along each axis (8 per
/// cell), on a grid of spacing `dx` over the work area around it, with the substep [`MpmParams::for_grid`] gives.
pub fn dough_block(material: Material, dx: f32, seed: u64) -> Result<Mpm, SimError> {
    let c = Vector3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], BLOCK_SIZE[2] / 2.0);
    let half = Vector3::from(BLOCK_SIZE) / 2.0;
    let (pts, vol) = dough::block(c - half, c + half, dx / 2.0, seed);
    let area = Vector3::new(0.1, 0.09, 0.0);
    let grid =
        Grid::covering(c - area - Vector3::new(0.0, 0.0, 0.012 + dx), c + area + Vector3::new(0.0, 0.0, 0.06), dx)?;
    let params = MpmParams::for_grid(&material, dx);
    let mut sim = Mpm::new(grid, params, material, pts, vol)?;
    sim.table = Some(Table { height: 0.0, friction: None });
    Ok(sim)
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
