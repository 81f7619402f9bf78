//! Normals by principal component analysis of each point's neighbourhood, oriented away from a centre: for
//! perception's dense clouds ([`pca_normals`], the k nearest) and for the GNN's particles ([`particle_normals`],
//! the reference's hybrid search: at most k neighbours within a radius), one implementation for both.
use crate::error::{GraphError, check_points};
use crate::grid_index::knn_batch_unordered;
use crate::knn::PointIndex;
use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rayon::prelude::*;

/// Unit normal of each point from the covariance of its `k` nearest neighbours (the eigenvector of the smallest
/// eigenvalue), flipped to point away from `center` (the reference orients outward from the hull centre).
pub fn pca_normals(points: &[Point3<f32>], k: usize, center: &Point3<f32>) -> Vec<Vector3<f32>> {
    let lists = knn_batch_unordered(points, points, k.max(3));
    points
        .par_iter()
        .zip(lists.par_iter())
        .map(|(p, nn)| normal_of(points, nn.iter().map(|x| x.0), p, center))
        .collect()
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
    let idx = PointIndex::new(points);
    let r2 = radius_m * radius_m;
    Ok(points
        .iter()
        .map(|p| {
            let nn: Vec<usize> = idx.knn(p, k).into_iter().filter(|x| x.1 <= r2).map(|x| x.0).collect();
            if nn.len() < 3 {
                return (p - center).try_normalize(1e-9).unwrap_or_else(Vector3::z);
            }
            normal_of(points, nn.into_iter(), p, &center)
        })
        .collect())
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
    let eig = SymmetricEigen::new(cov.cast::<f64>());
    let (mut imin, mut vmin) = (0, f64::MAX);
    for a in 0..3 {
        if eig.eigenvalues[a] < vmin {
            vmin = eig.eigenvalues[a];
            imin = a;
        }
    }
    let mut n: Vector3<f32> = eig.eigenvectors.column(imin).into_owned().cast::<f32>();
    if n.norm() < 1e-6 || !n.iter().all(|c| c.is_finite()) {
        n = (p - center).try_normalize(1e-9).unwrap_or_else(Vector3::z);
    }
    if n.dot(&(p - center)) < 0.0 {
        n = -n;
    }
    n.normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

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
