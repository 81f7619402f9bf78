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

/// Moves each point along its normal onto the field's zero level (negative inside) where it crosses within `reach_m`
/// (outward from a point inside, inward from one outside; the nearer crossing by bisection to 1e-6 of the reach).
/// Points with no crossing in reach stay where they are.
pub fn project_onto_zero_level(
    points: &[Point3<f32>],
    normals: &[Vector3<f32>],
    field: &crate::grid::ScalarGrid,
    reach_m: f32,
) -> Vec<Point3<f32>> {
    points
        .iter()
        .zip(normals)
        .map(|(q, n)| {
            let at = |t: f32| field.sample(&(q + n * t));
            let v0 = at(0.0);
            if v0 == 0.0 || !(reach_m > 0.0) {
                return *q;
            }
            // from the inside outward, from the outside inward
            let end = if v0 < 0.0 { reach_m } else { -reach_m };
            if (at(end) < 0.0) == (v0 < 0.0) {
                return *q;
            }
            let (mut a, mut b) = (0.0f32, end); // sign of a as v0, of b opposite
            for _ in 0..20 {
                let m = 0.5 * (a + b);
                if (at(m) < 0.0) == (v0 < 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            q + n * (0.5 * (a + b))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_graph::PointIndex;

    #[test]
    fn projection_lands_points_on_a_spheres_surface() {
        // the signed distance of a 2 cm sphere on a 1 mm grid
        let mut g = crate::grid::ScalarGrid::covering(
            Point3::new(-0.03, -0.03, -0.03),
            Point3::new(0.03, 0.03, 0.03),
            0.001,
            1,
            0.0,
        );
        for k in 0..g.dims[2] {
            for j in 0..g.dims[1] {
                for i in 0..g.dims[0] {
                    let id = g.idx(i, j, k);
                    g.values[id] = g.node(i, j, k).coords.norm() - 0.02;
                }
            }
        }
        let dirs: Vec<Vector3<f32>> = (0..50)
            .map(|i| Vector3::new((i as f32 * 0.7).cos(), (i as f32 * 1.3).sin(), 0.4 - i as f32 * 0.016).normalize())
            .collect();
        // 3 mm inside, 2 mm outside, and one 9 mm inside, beyond a 6 mm reach
        let pts: Vec<Point3<f32>> =
            dirs.iter().enumerate().map(|(i, d)| Point3::from(d * if i % 2 == 0 { 0.017 } else { 0.022 })).collect();
        let out = project_onto_zero_level(&pts, &dirs, &g, 0.006);
        for (p, q) in pts.iter().zip(&out) {
            assert!((q.coords.norm() - 0.02).abs() < 1e-4, "{} -> {}", p.coords.norm(), q.coords.norm());
        }
        let deep = Point3::from(dirs[0] * 0.011);
        assert_eq!(project_onto_zero_level(&[deep], &dirs[..1], &g, 0.006), vec![deep]);
    }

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
