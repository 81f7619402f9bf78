//! Inside sampling: uniform candidates in the dough's box, kept where the watertight solid contains them.
use crate::alpha_shape::Solid;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use robocook_core::TriMeshData;

/// `n` uniform candidates in `[lo, hi]` (seeded); returns those inside `solid`.
pub fn sample_inside(solid: &Solid, lo: Point3<f32>, hi: Point3<f32>, n: usize, seed: u64) -> Vec<Point3<f32>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let cand: Vec<Point3<f32>> = (0..n)
        .map(|_| {
            let r: [f32; 3] = [rng.random(), rng.random(), rng.random()];
            Point3::new(lo.x + r[0] * (hi.x - lo.x), lo.y + r[1] * (hi.y - lo.y), lo.z + r[2] * (hi.z - lo.z))
        })
        .collect();
    cand.into_par_iter().filter(|p| solid.contains(p)).collect()
}

/// Signed distance from `p` to a closed, outward-oriented mesh (negative inside), by parry's point projection.
/// Slower than [`Solid::contains`]; used to check that the two agree.
pub struct MeshSdf {
    mesh: parry3d::shape::TriMesh,
}

impl MeshSdf {
    /// Builds the query structure. `None` if the mesh has no triangle.
    pub fn new(mesh: &TriMeshData) -> Option<Self> {
        use parry3d::shape::{TriMesh, TriMeshFlags};
        let v: Vec<parry3d::math::Vector> =
            mesh.vertices.iter().map(|p| parry3d::math::Vector::new(p.x, p.y, p.z)).collect();
        let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
        TriMesh::with_flags(v, mesh.indices.clone(), flags).ok().map(|mesh| Self { mesh })
    }

    /// Signed distance, m.
    pub fn signed_distance(&self, p: &Point3<f32>) -> f32 {
        use parry3d::query::PointQuery;
        let q = parry3d::math::Vector::new(p.x, p.y, p.z);
        let proj = self.mesh.project_local_point(q, false);
        let d = (q - proj.point).length();
        if proj.is_inside { -d } else { d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn samples_lie_inside_a_box_and_sdf_agrees() {
        let mesh = TriMeshData::cuboid(Point3::new(0.0, 0.0, 0.01), Vector3::new(0.02, 0.02, 0.01));
        let (_, solid) = crate::alpha_shape::convex_hull(&mesh.vertices).unwrap();
        let s = sample_inside(&solid, Point3::new(-0.04, -0.04, 0.0), Point3::new(0.04, 0.04, 0.02), 4000, 1);
        // the box is a quarter of the candidate region
        assert!((s.len() as f32 / 4000.0 - 0.25).abs() < 0.03, "{}", s.len());
        let sdf = MeshSdf::new(&mesh).unwrap();
        for p in &s {
            assert!(sdf.signed_distance(p) <= 1e-6);
        }
        assert!(sdf.signed_distance(&Point3::new(0.03, 0.0, 0.01)) > 0.0099);
        assert!((sdf.signed_distance(&Point3::new(0.0, 0.0, 0.01)) + 0.01).abs() < 1e-6);
    }
}
