//! Distances between particle sets: Chamfer distance and the exact earth mover's distance.
use crate::error::{GraphError, check_points};
use crate::knn::PointIndex;
use nalgebra::Point3;
use rayon::prelude::*;

/// Chamfer distance: the mean nearest-neighbour distance from `a` to `b` plus that from `b` to `a`, m.
pub fn chamfer(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<f64, GraphError> {
    check_points("first cloud", a)?;
    check_points("second cloud", b)?;
    Ok(one_way_mean_nearest(a, b) + one_way_mean_nearest(b, a))
}

/// Mean distance from each point of `from` to its nearest point of `to` (no input checks).
pub fn one_way_mean_nearest(from: &[Point3<f32>], to: &[Point3<f32>]) -> f64 {
    let idx = PointIndex::new(to);
    let sum: f64 = if from.len() > 2048 {
        from.par_iter().map(|p| idx.nearest(p).map_or(0.0, |(_, d2)| (d2 as f64).sqrt())).sum()
    } else {
        from.iter().map(|p| idx.nearest(p).map_or(0.0, |(_, d2)| (d2 as f64).sqrt())).sum()
    };
    sum / from.len() as f64
}

/// The exact earth mover's distance and its matching.
#[derive(Clone, Debug, PartialEq)]
pub struct Emd {
    /// Mean Euclidean distance between matched points, m.
    pub mean_distance_m: f64,
    /// `a[i]` is matched to `b[assignment[i]]`.
    pub assignment: Vec<usize>,
}

/// Exact EMD between equal-sized sets: the one-to-one matching minimising the summed Euclidean distance, solved
/// exactly (no approximation), and the mean matched distance.
pub fn emd(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<Emd, GraphError> {
    check_points("first cloud", a)?;
    check_points("second cloud", b)?;
    if a.len() != b.len() {
        return Err(GraphError::SizeMismatch { a: a.len(), b: b.len() });
    }
    let cost = crate::lap::CostMatrix::euclidean(a, b).ok_or(GraphError::SizeMismatch { a: a.len(), b: b.len() })?;
    let assignment = crate::lap::solve(&cost);
    let total: f64 = assignment.iter().enumerate().map(|(i, &j)| cost.at(i, j)).sum();
    Ok(Emd { mean_distance_m: total / a.len() as f64, assignment })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u32) -> Vec<Point3<f32>> {
        (0..n)
            .map(|i| {
                let f = (i as u32 * 7 + seed * 131) as f32;
                Point3::new((f * 0.37).sin() * 0.03, (f * 0.71).cos() * 0.03, (f * 1.13).sin() * 0.01)
            })
            .collect()
    }

    #[test]
    fn chamfer_matches_brute_force() {
        let (a, b) = (cloud(200, 1), cloud(150, 2));
        let brute = |x: &[Point3<f32>], y: &[Point3<f32>]| {
            x.iter().map(|p| y.iter().map(|q| (p - q).norm() as f64).fold(f64::MAX, f64::min)).sum::<f64>()
                / x.len() as f64
        };
        let want = brute(&a, &b) + brute(&b, &a);
        assert!((chamfer(&a, &b).unwrap() - want).abs() < 1e-7);
        assert!(chamfer(&a, &a).unwrap().abs() < 1e-9);
    }

    #[test]
    fn emd_properties() {
        let (a, b) = (cloud(100, 1), cloud(100, 5));
        let e = emd(&a, &b).unwrap();
        assert!(e.mean_distance_m > 0.0);
        assert!((emd(&b, &a).unwrap().mean_distance_m - e.mean_distance_m).abs() < 1e-12);
        assert!(emd(&a, &a).unwrap().mean_distance_m.abs() < 1e-12);
        // a shifted copy matches point to point at the shift distance
        let s: Vec<_> = a.iter().map(|p| p + nalgebra::Vector3::new(0.0, 0.0, 1e-4)).collect();
        assert!((emd(&a, &s).unwrap().mean_distance_m - 1e-4).abs() < 1e-7);
        // EMD is never below the one-way nearest distance
        assert!(e.mean_distance_m >= one_way_mean_nearest(&a, &b) - 1e-12);
    }

    #[test]
    fn bad_input_is_an_error() {
        let a = cloud(10, 1);
        assert!(matches!(chamfer(&a, &[]), Err(GraphError::Empty { .. })));
        assert!(matches!(emd(&a, &cloud(9, 1)), Err(GraphError::SizeMismatch { a: 10, b: 9 })));
        let mut n = a.clone();
        n[3].y = f32::NAN;
        assert!(matches!(emd(&a, &n), Err(GraphError::NonFinite { index: 3, .. })));
    }
}
