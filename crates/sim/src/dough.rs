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

/// Particles filling the volume that a dense cloud samples (the original's `dense.npy`: points inside the
/// reconstructed dough): the cells of a lattice of spacing `spacing` that hold at least one cloud point, one jittered
/// particle per cell. Returns the positions and the volume each stands for (one cell), so the dough's volume is the
/// occupied cells' volume. With `table: Some(z)`, the lattice's layers start at the table's height `z` and each
/// column of occupied cells is filled down to it: the cameras never see the dough's bottom, so a perceived dense cloud
/// (the real `dense.npy` among them) stops a few millimetres above the table the dough rests on, and dropping it
/// there instead would lower its top by as much. `None` for an empty cloud or one with a non-finite point.
pub fn from_dense(
    cloud: &[Vector3<f32>],
    spacing: f32,
    seed: u64,
    table: Option<f32>,
) -> Option<(Vec<Vector3<f32>>, f32)> {
    if cloud.is_empty() || !(spacing > 0.0) || cloud.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return None;
    }
    // the lattice's layers start at the table, so the lowest particles rest on it rather than up to a cell above
    let lo = on_table_layers(cloud.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p)), spacing, table);
    let cell = |p: &Vector3<f32>| [0, 1, 2].map(|a| ((p[a] - lo[a]) / spacing).floor() as i64);
    let cells: Vec<[i64; 3]> = cloud.iter().map(cell).collect();
    Some((jittered(cells, lo, spacing, seed, table), spacing.powi(3)))
}

/// One particle jittered within each of `cells` (indices of a lattice of `spacing` from `lo`, repeats allowed), each
/// column filled down to the table first (`lo` must then put a layer boundary on it).
fn jittered(
    mut cells: Vec<[i64; 3]>,
    lo: Vector3<f32>,
    spacing: f32,
    seed: u64,
    table: Option<f32>,
) -> Vec<Vector3<f32>> {
    cells.sort_unstable();
    cells.dedup();
    if let Some(z) = table {
        // sorted by (i, j, k): the first cell of each column is its lowest
        let floor = ((z - lo.z) / spacing).round() as i64;
        let mut below = Vec::new();
        for (n, c) in cells.iter().enumerate() {
            if n == 0 || cells[n - 1][..2] != c[..2] {
                below.extend((floor..c[2]).map(|k| [c[0], c[1], k]));
            }
        }
        cells.extend(below);
        cells.sort_unstable();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    cells
        .iter()
        .map(|c| {
            let u = Vector3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>());
            lo + (Vector3::new(c[0] as f32, c[1] as f32, c[2] as f32) + u) * spacing
        })
        .collect()
}

/// Particles filling the volume that a surface cloud encloses (e.g. 300 perceived surface particles, points some
/// millimetres apart): on a lattice of `spacing`, the cells within `radius` of a point form a shell (without holes
/// when neighbouring points are less than `2 radius` apart), the cells the lattice's border reaches around the shell
/// are outside, and the rest less the shell's outer part (the cells nearer than `radius` and half a cell to an outside
/// one) is the
/// dough, so its surface stays where the points are. One jittered particle per cell, columns filled down to the table
/// as in [`from_dense`]. `None` for an empty cloud, a point that is not finite, or a cloud that encloses nothing.
pub fn from_surface(
    cloud: &[Vector3<f32>],
    spacing: f32,
    radius: f32,
    seed: u64,
    table: Option<f32>,
) -> Option<(Vec<Vector3<f32>>, f32)> {
    if cloud.is_empty() || !(spacing > 0.0 && radius > 0.0) || cloud.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return None;
    }
    let pad = radius + 2.0 * spacing;
    let lo = cloud.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p)).add_scalar(-pad);
    let hi = cloud.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p)).add_scalar(pad);
    let lo = on_table_layers(lo, spacing, table);
    let n: [i64; 3] = std::array::from_fn(|a| ((hi[a] - lo[a]) / spacing).ceil() as i64 + 1);
    let cells = (n[0] * n[1] * n[2]) as usize;
    // the cell (i, j, k) as an index into the masks, if it is on the lattice
    let at = |[i, j, k]: [i64; 3]| {
        ((0..n[0]).contains(&i) && (0..n[1]).contains(&j) && (0..n[2]).contains(&k))
            .then(|| ((i * n[1] + j) * n[2] + k) as usize)
    };
    let centre = |c: [i64; 3]| lo + Vector3::new(c[0] as f32 + 0.5, c[1] as f32 + 0.5, c[2] as f32 + 0.5) * spacing;
    let reach = (radius / spacing).ceil() as i64 + 1;
    let around = move |c: [i64; 3]| {
        (-reach..=reach).flat_map(move |di| {
            (-reach..=reach).flat_map(move |dj| (-reach..=reach).map(move |dk| [c[0] + di, c[1] + dj, c[2] + dk]))
        })
    };
    let all = || (0..n[0]).flat_map(move |i| (0..n[1]).flat_map(move |j| (0..n[2]).map(move |k| [i, j, k])));
    // the shell
    let mut shell = vec![false; cells];
    for p in cloud {
        let c = [0, 1, 2].map(|a| ((p[a] - lo[a]) / spacing).floor() as i64);
        for q in around(c) {
            if let Some(m) = at(q)
                && (centre(q) - p).norm() <= radius
            {
                shell[m] = true;
            }
        }
    }
    // outside: flood from the border through the cells off the shell (6-connected)
    let mut outside = vec![false; cells];
    let border = |c: [i64; 3]| (0..3).any(|a| c[a] == 0 || c[a] == n[a] - 1);
    let mut stack: Vec<[i64; 3]> = all().filter(|&c| border(c) && !shell[at(c).expect("on the lattice")]).collect();
    for &c in &stack {
        outside[at(c).expect("on the lattice")] = true;
    }
    while let Some(c) = stack.pop() {
        for (a, d) in [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)] {
            let mut q = c;
            q[a] += d;
            if let Some(m) = at(q)
                && !shell[m]
                && !outside[m]
            {
                outside[m] = true;
                stack.push(q);
            }
        }
    }
    // the dough: not outside, and no outside cell nearer than the radius (the shell's outer part peeled off; the first
    // outside cells' centres lie half a cell beyond the radius on average)
    let peel = radius + 0.5 * spacing;
    let near_outside =
        |c: [i64; 3]| around(c).any(|q| at(q).is_some_and(|m| outside[m]) && (centre(q) - centre(c)).norm() < peel);
    let dough: Vec<[i64; 3]> = all()
        .filter(|&c| {
            let m = at(c).expect("on the lattice");
            !(outside[m] || (shell[m] && near_outside(c)))
        })
        .collect();
    if dough.is_empty() {
        return None;
    }
    Some((jittered(dough, lo, spacing, seed, table), spacing.powi(3)))
}

/// `lo` moved down (z) so that a layer of a lattice of `spacing` starts at the table's height, if there is a table.
fn on_table_layers(mut lo: Vector3<f32>, spacing: f32, table: Option<f32>) -> Vector3<f32> {
    if let Some(z) = table {
        lo.z = z + ((lo.z - z) / spacing).floor() * spacing;
    }
    lo
}

/// A random blob: a lumpy ellipsoid of roughly the given half extents on the table around `centre` (x, y; its bottom
/// at z = 0), its radius modulated by a few random low-order bumps, filled with one jittered particle per lattice
/// cell of `spacing`. The same seed gives the same blob.
pub fn blob(centre: [f32; 2], half: Vector3<f32>, spacing: f32, seed: u64) -> (Vec<Vector3<f32>>, f32) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // three bumps: direction, strength
    let bumps: Vec<(Vector3<f32>, f32)> = (0..3)
        .map(|_| {
            let d = Vector3::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5);
            (d.try_normalize(1e-6).unwrap_or(Vector3::x()), 0.1 + 0.15 * rng.random::<f32>())
        })
        .collect();
    let c = Vector3::new(centre[0], centre[1], half.z);
    let inside = |p: &Vector3<f32>| {
        let q = (p - c).component_div(&half);
        let r = q.norm();
        let dir = if r > 1e-9 { q / r } else { Vector3::z() };
        let scale: f32 = 1.0 + bumps.iter().map(|(d, s)| s * (dir.dot(d).max(0.0).powi(2) - 0.25)).sum::<f32>();
        r <= scale && p.z >= 0.0
    };
    let ext = half * 1.5;
    let (grid, _) = block(c - ext, c + ext, spacing, rng.random());
    let pts: Vec<Vector3<f32>> = grid.into_iter().filter(|p| inside(p)).collect();
    (pts, spacing.powi(3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_cloud_fills_its_volume() {
        // a dense sample of a 4 x 3 x 2 cm box, 1 mm apart
        let mut cloud = vec![];
        for i in 0..40 {
            for j in 0..30 {
                for k in 0..20 {
                    cloud.push(Vector3::new(i as f32, j as f32, k as f32) * 0.001 + Vector3::repeat(0.0005));
                }
            }
        }
        let (pts, vol) = from_dense(&cloud, 0.002, 1, None).unwrap();
        let total = pts.len() as f32 * vol;
        assert!((total / 2.4e-5 - 1.0).abs() < 0.01, "volume {total}");
        // the same box seen from above only down to 4.5 mm, on a table at 0.5 mm: filled down to the table
        let seen: Vec<_> = cloud.iter().copied().filter(|p| p.z > 0.0045).collect();
        let (on_table, vol) = from_dense(&seen, 0.002, 1, Some(0.0005)).unwrap();
        let total = on_table.len() as f32 * vol;
        assert!((total / 2.4e-5 - 1.0).abs() < 0.01, "volume on the table {total}");
        let bottom = on_table.iter().map(|p| p.z).fold(f32::MAX, f32::min);
        assert!((0.0005..0.001).contains(&bottom), "lowest particle {bottom}");
        // the lattice starts at the cloud's lowest corner (0.5 mm): particles stay within its cells
        let hi = [0.0405, 0.0305, 0.0205];
        assert!(pts.iter().all(|p| (0..3).all(|a| p[a] >= 0.0005 - 1e-6 && p[a] <= hi[a] + 1e-6)));
        assert!(from_dense(&[], 0.002, 1, None).is_none());
        assert!(from_dense(&[Vector3::new(f32::NAN, 0.0, 0.0)], 0.002, 1, None).is_none());
    }

    #[test]
    fn a_surface_cloud_is_filled_to_the_volume_it_encloses() {
        // points 4 mm apart on the faces of a 4 x 3 x 2 cm box from (0, 0, 0)
        let size = [0.04f32, 0.03, 0.02];
        let mut cloud = Vec::new();
        let steps = size.map(|s| (s / 0.004).round() as usize);
        for i in 0..=steps[0] {
            for j in 0..=steps[1] {
                for k in 0..=steps[2] {
                    let on_face = i == 0 || j == 0 || k == 0 || i == steps[0] || j == steps[1] || k == steps[2];
                    if on_face {
                        cloud.push(Vector3::new(i as f32, j as f32, k as f32) * 0.004);
                    }
                }
            }
        }
        let (pts, vol) = from_surface(&cloud, 0.002, 0.004, 1, None).unwrap();
        let total = pts.len() as f32 * vol;
        assert!((total / 2.4e-5 - 1.0).abs() < 0.1, "volume {total} against 2.4e-5");
        let inside = |p: &Vector3<f32>| (0..3).all(|a| p[a] > -0.003 && p[a] < size[a] + 0.003);
        assert!(pts.iter().all(inside), "every particle within 3 mm of the box");
        // the middle is filled, not only the shell
        assert!(pts.iter().any(|p| (p - Vector3::new(0.02, 0.015, 0.01)).norm() < 0.003));
        assert!(from_surface(&[], 0.002, 0.004, 1, None).is_none());
        assert!(from_surface(&[Vector3::new(f32::NAN, 0.0, 0.0)], 0.002, 0.004, 1, None).is_none());
    }

    #[test]
    fn blobs_are_lumpy_seeded_and_on_the_table() {
        let half = Vector3::new(0.03, 0.028, 0.012);
        let (a, va) = blob([0.39, -0.06], half, 0.002, 1);
        let (b, _) = blob([0.39, -0.06], half, 0.002, 2);
        assert_eq!(a, blob([0.39, -0.06], half, 0.002, 1).0);
        assert_ne!(a.len(), b.len());
        let ellipsoid = 4.0 / 3.0 * std::f32::consts::PI * half.x * half.y * half.z;
        let v = a.len() as f32 * va;
        assert!(v > 0.6 * ellipsoid && v < 1.6 * ellipsoid, "{v} against {ellipsoid}");
        assert!(a.iter().all(|p| p.z >= 0.0));
    }
}
