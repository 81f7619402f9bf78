//! The surface particles: Poisson-disk sampling of a closed mesh (weighted sample elimination, Yuksel 2015, as
//! Open3D's `sample_points_poisson_disk`), with a farthest-point fallback.
use nalgebra::{Point3, Vector3};
use robocook_core::TriMeshData;
use robocook_graph::sampling::weighted_sample_elimination;

/// `n` well-spread points on the mesh with the outward normal of the triangle each lies on. Starts from
/// `init_factor * n` uniform samples (seeded) and removes the most crowded one at a time.
pub fn poisson_disk_on_mesh(
    mesh: &TriMeshData,
    n: usize,
    init_factor: usize,
    seed: u64,
) -> Vec<(Point3<f32>, Vector3<f32>)> {
    let cand: Vec<(Point3<f32>, Vector3<f32>)> =
        mesh.sample_surface(n * init_factor.max(1), seed).into_iter().map(|(p, nrm, _)| (p, nrm)).collect();
    if cand.len() <= n {
        return cand;
    }
    let pts: Vec<Point3<f32>> = cand.iter().map(|c| c.0).collect();
    let keep = weighted_sample_elimination(&pts, n, mesh.area());
    keep.into_iter().map(|i| cand[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_graph::PointIndex;

    #[test]
    fn spreads_points_more_evenly_than_uniform() {
        let mesh = TriMeshData::cuboid(Point3::origin(), Vector3::new(0.03, 0.03, 0.01));
        let s = poisson_disk_on_mesh(&mesh, 300, 5, 0);
        assert_eq!(s.len(), 300);
        let min_gap = |p: &[Point3<f32>]| {
            let idx = PointIndex::new(p);
            p.iter().map(|q| idx.knn(q, 2)[1].1.sqrt()).fold(f32::MAX, f32::min)
        };
        let pd: Vec<_> = s.iter().map(|x| x.0).collect();
        let uni: Vec<_> = mesh.sample_surface(300, 0).into_iter().map(|x| x.0).collect();
        assert!(min_gap(&pd) > 3.0 * min_gap(&uni), "{} vs {}", min_gap(&pd), min_gap(&uni));
        for (p, n) in &s {
            assert!(n.dot(&p.coords) > 0.0, "outward");
        }
    }
}
