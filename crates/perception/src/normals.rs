//! Normals by principal component analysis of each point's neighbourhood, oriented away from a centre.
use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rayon::prelude::*;
use robocook_graph::grid_index::knn_batch_unordered;

/// Unit normal of each point from the covariance of its `k` nearest neighbours (the eigenvector of the smallest
/// eigenvalue), flipped to point away from `center` (the reference orients outward from the hull centre).
pub fn pca_normals(points: &[Point3<f32>], k: usize, center: &Point3<f32>) -> Vec<Vector3<f32>> {
    let lists = knn_batch_unordered(points, points, k.max(3));
    points
        .par_iter()
        .zip(lists.par_iter())
        .map(|(p, nn)| {
            let mean = nn.iter().fold(Vector3::zeros(), |a, (i, _)| a + points[*i].coords) / nn.len() as f32;
            let mut cov = Matrix3::zeros();
            for (i, _) in nn {
                let d = points[*i].coords - mean;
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
        })
        .collect()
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
    }
}
