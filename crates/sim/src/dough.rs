//! Initial dough shapes as particles.
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Particles filling the box `lo..hi`: one per cell of a lattice of spacing `spacing`, jittered within its cell by a
/// seeded generator (so that the sampling has no grid artefacts and the same seed gives the same dough). Returns the
/// positions and the volume each particle stands for (the box's volume over the count).
pub fn block(lo: Vector3<f32>, hi: Vector3<f32>, spacing: f32, seed: u64) -> (Vec<Vector3<f32>>, f32) {
    let counts: [usize; 3] = std::array::from_fn(|a| (((hi[a] - lo[a]) / spacing).round() as usize).max(1));
    let step = Vector3::from_fn(|a, _| (hi[a] - lo[a]) / counts[a] as f32);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(counts.iter().product());
    for i in 0..counts[0] {
        for j in 0..counts[1] {
            for k in 0..counts[2] {
                let u = Vector3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>());
                let cell = Vector3::new(i as f32, j as f32, k as f32);
                pts.push(lo + (cell + u).component_mul(&step));
            }
        }
    }
    let volume = (hi - lo).product() / pts.len() as f32;
    (pts, volume)
}
