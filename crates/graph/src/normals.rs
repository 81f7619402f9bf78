//! Normals by principal component analysis of each point's neighbourhood, oriented away from a centre: for
//! perception's dense clouds ([`pca_normals`], the k nearest) and for the GNN's particles ([`particle_normals`],
//! the reference's hybrid search: at most k neighbours within a radius), one implementation for both.
use crate::error::{GraphError, check_points};
use crate::grid_index::knn_map;
use crate::knn::PointIndex;
use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

/// Unit normal of each point from the covariance of its `k` nearest neighbours (the eigenvector of the smallest
/// eigenvalue), flipped to point away from `center` (the reference orients outward from the hull centre).
pub fn pca_normals(points: &[Point3<f32>], k: usize, center: &Point3<f32>) -> Vec<Vector3<f32>> {
    knn_map(points, points, k.max(3), |i, nn| normal_of(points, nn.iter().map(|&j| j as usize), &points[i], center))
}

/// Normals of a particle set as the GNN recomputes them each step (the reference: at most `k` = 8 neighbours within
/// `radius_m` = 1 cm), oriented away from the particles' centroid. A particle with fewer than 3 neighbours in reach
/// takes the direction from the centroid.
pub fn particle_normals(points: &[Point3<f32>], radius_m: f32, k: usize) -> Result<Vec<Vector3<f32>>, GraphError> {
    check_points("points", points)?;
    if !(radius_m > 0.0) || !radius_m.is_finite() {
        return Err(GraphError::NotPositive { what: "normal radius", value: radius_m as f64 });
    }
    if k < 3 {
        return Err(GraphError::OutOfRange { what: "normal neighbours", value: k as f64, range: ">= 3" });
    }
    let center = Point3::from(points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f32);
    let r2 = radius_m * radius_m;
    let normal = |p: &Point3<f32>, nn: &[usize]| {
        if nn.len() < 3 {
            return (p - center).try_normalize(1e-9).unwrap_or_else(Vector3::z);
        }
        normal_of(points, nn.iter().copied(), p, &center)
    };
    if let Some(nns) = grid_knn_within(points, k, radius_m) {
        return Ok(nns.iter().zip(points).map(|(nn, p)| normal(p, nn)).collect());
    }
    let idx = PointIndex::new(points);
    Ok(points
        .iter()
        .map(|p| {
            let nn: Vec<usize> = idx.knn(p, k).into_iter().filter(|x| x.1 <= r2).map(|x| x.0).collect();
            normal(p, &nn)
        })
        .collect())
}

/// Each point's `k` nearest points (itself included), closest first and ties to the lower index, keeping those
/// within `radius_m`: the k-d tree's answer, filtered as [`particle_normals`] does. The points are binned once into
/// cubes of side `radius_m` (counting sort), so each query compares only the 27 cubes around it. `None` when the
/// cloud spans too many cubes for a dense grid (then the k-d tree answers).
fn grid_knn_within(points: &[Point3<f32>], k: usize, radius_m: f32) -> Option<Vec<Vec<usize>>> {
    let r2 = radius_m * radius_m;
    let (lo, hi) =
        points.iter().fold((Vector3::repeat(f32::INFINITY), Vector3::repeat(f32::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(&p.coords), hi.sup(&p.coords))
        });
    let dims = (hi - lo).map(|e| (e / radius_m).floor() as usize + 1);
    if dims.iter().product::<usize>() > 1 << 18 {
        return None;
    }
    let cell = |p: &Point3<f32>| {
        let c = (p.coords - lo).map(|e| (e / radius_m) as usize).zip_map(&dims, |c, d| c.min(d - 1));
        (c.z * dims.y + c.y) * dims.x + c.x
    };
    let cells: Vec<usize> = points.iter().map(cell).collect();
    let mut start = vec![0usize; dims.iter().product::<usize>() + 1];
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 1..start.len() {
        start[c] += start[c - 1];
    }
    let mut fill = start.clone();
    let mut order = vec![0usize; points.len()];
    for (i, &c) in cells.iter().enumerate() {
        order[fill[c]] = i;
        fill[c] += 1;
    }
    let binned: Vec<Point3<f32>> = order.iter().map(|&i| points[i]).collect();
    let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
    Some(
        points
            .iter()
            .zip(&cells)
            .map(|(p, &c)| {
                let (cx, cy, cz) = (c % dims.x, (c / dims.x) % dims.y, c / (dims.x * dims.y));
                best.clear();
                for z in cz.saturating_sub(1)..=(cz + 1).min(dims.z - 1) {
                    for y in cy.saturating_sub(1)..=(cy + 1).min(dims.y - 1) {
                        let row = (z * dims.y + y) * dims.x;
                        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(dims.x - 1));
                        for s in start[row + x0]..start[row + x1 + 1] {
                            let d = (binned[s] - p).norm_squared();
                            if d > r2 {
                                continue;
                            }
                            let key = (d, order[s]);
                            if best.len() == k && key >= best[k - 1] {
                                continue;
                            }
                            let at = best.partition_point(|b| *b < key);
                            best.insert(at, key);
                            best.truncate(k);
                        }
                    }
                }
                best.iter().map(|b| b.1).collect()
            })
            .collect(),
    )
}

/// The PCA normal at `p` from the neighbours `nn`, flipped away from `center`.
fn normal_of(
    points: &[Point3<f32>],
    nn: impl Iterator<Item = usize> + Clone,
    p: &Point3<f32>,
    center: &Point3<f32>,
) -> Vector3<f32> {
    let count = nn.clone().count().max(1) as f32;
    let mean = nn.clone().fold(Vector3::zeros(), |a, i| a + points[i].coords) / count;
    let mut cov = Matrix3::zeros();
    for i in nn {
        let d = points[i].coords - mean;
        cov += d * d.transpose();
    }
    let mut n: Vector3<f32> = smallest_eigenvector(&cov.cast::<f64>()).cast::<f32>();
    if n.norm() < 1e-6 || !n.iter().all(|c| c.is_finite()) {
        n = (p - center).try_normalize(1e-9).unwrap_or_else(Vector3::z);
    }
    if n.dot(&(p - center)) < 0.0 {
        n = -n;
    }
    n.normalize()
}

/// The unit eigenvector of a symmetric 3x3 matrix's smallest eigenvalue. In closed form where that eigenvalue is
/// well apart from the others (a surface's neighbourhood: one small eigenvalue, two large): the eigenvalues by the
/// trigonometric method, the vector as the largest cross product of two rows of `A - lambda I`. Iterative
/// (nalgebra's `SymmetricEigen`) otherwise. Measured: the iterative solve was as costly as the neighbour search of
/// perception's 30-neighbour normals.
fn smallest_eigenvector(a: &Matrix3<f64>) -> Vector3<f64> {
    let iterative = || {
        let eig = SymmetricEigen::new(*a);
        let imin = (0..3).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap_or(0);
        eig.eigenvectors.column(imin).into_owned()
    };
    let q = a.trace() / 3.0;
    let b = a - Matrix3::from_diagonal_element(q);
    let p = ((b * b).trace() / 6.0).sqrt();
    if !(p > 1e-300) {
        return iterative(); // a multiple of the identity: every direction is an eigenvector
    }
    let r = ((b / p).determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    // eigenvalues q + 2p cos(phi + 2k pi / 3); k = 1 gives the smallest
    let lambda = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let largest = q + 2.0 * p * phi.cos();
    let middle = 3.0 * q - lambda - largest;
    if middle - lambda < 1e-3 * (largest - lambda) {
        return iterative(); // the two smallest nearly equal: the cross products lose their precision
    }
    let m = a - Matrix3::from_diagonal_element(lambda);
    let (r0, r1, r2) = (m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose());
    let c = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = c.iter().max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared())).expect("three");
    best.try_normalize(1e-300).unwrap_or_else(iterative)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigenvector_matches_the_iterative_one() {
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for round in 0..500 {
            // flat neighbourhoods (one small axis), near-isotropic ones, and a repeated smallest eigenvalue
            let scales = match round % 3 {
                0 => [1.0, 0.7, 0.01],
                1 => [1.0, 0.9, 0.8],
                _ => [1.0, 0.02, 0.02],
            };
            let mut cov = Matrix3::zeros();
            for _ in 0..30 {
                let d = Vector3::new(rnd() * scales[0], rnd() * scales[1], rnd() * scales[2]);
                let rot = nalgebra::Rotation3::from_euler_angles(round as f64 * 0.37, round as f64 * 0.11, 0.5);
                let d = rot * d;
                cov += d * d.transpose();
            }
            let eig = SymmetricEigen::new(cov);
            let imin = (0..3).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap();
            let want = eig.eigenvectors.column(imin).into_owned();
            let got = smallest_eigenvector(&cov);
            assert!((got.norm() - 1.0).abs() < 1e-9);
            // the same line, unless the smallest eigenvalue is (nearly) repeated, when any vector of its plane is
            let mut sorted = eig.eigenvalues.as_slice().to_vec();
            sorted.sort_by(f64::total_cmp);
            if sorted[1] - sorted[0] > 1e-2 * (sorted[2] - sorted[0]) {
                assert!(got.dot(&want).abs() > 1.0 - 1e-7, "round {round}: {got} vs {want}");
            }
            assert!((cov * got - got * sorted[0]).norm() <= 1e-6 * sorted[2].max(1e-12) + (sorted[1] - sorted[0]));
        }
    }

    #[test]
    fn the_grids_neighbours_are_the_k_d_trees() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 * 0.05
        };
        let pts: Vec<Point3<f32>> = (0..300).map(|_| Point3::new(rnd(), rnd(), rnd() * 0.4)).collect();
        let r2 = 0.01f32 * 0.01;
        let got = grid_knn_within(&pts, 8, 0.01).expect("a small cloud takes the grid");
        let idx = PointIndex::new(&pts);
        let mut partial = 0;
        for (p, nn) in pts.iter().zip(&got) {
            let want: Vec<usize> = idx.knn(p, 8).into_iter().filter(|x| x.1 <= r2).map(|x| x.0).collect();
            assert_eq!(nn, &want);
            partial += usize::from(nn.len() < 8);
        }
        assert!(partial > 0 && partial < 300, "both full and radius-cut neighbourhoods are exercised");
    }

    #[test]
    fn sphere_normals_point_out() {
        let pts: Vec<Point3<f32>> = (0..2000)
            .map(|i| {
                let t = i as f32 * 2.399_963;
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / 2000.0;
                let r = (1.0 - z * z).sqrt();
                Point3::new(r * t.cos(), r * t.sin(), z)
            })
            .collect();
        let n = pca_normals(&pts, 20, &Point3::origin());
        for (p, n) in pts.iter().zip(&n) {
            assert!(n.dot(&p.coords) > 0.98);
        }
        // 300 particles on a 3 cm sphere, the GNN's setting
        let small: Vec<Point3<f32>> = pts.iter().step_by(6).map(|p| Point3::from(p.coords * 0.03)).collect();
        let n = particle_normals(&small, 0.01, 8).unwrap();
        let good = small.iter().zip(&n).filter(|(p, n)| n.dot(&p.coords.normalize()) > 0.95).count();
        assert!(good as f32 >= 0.97 * small.len() as f32, "{good} of {}", small.len());
        assert!(particle_normals(&small, 0.0, 8).is_err());
        assert!(particle_normals(&small, 0.01, 2).is_err());
        assert!(particle_normals(&[], 0.01, 8).is_err());
    }
}
