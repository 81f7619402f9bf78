//! Alpha shapes: the solid that balls of radius alpha cannot enter without touching a point.
//!
//! Two regimes, both exact in what they compute:
//! - `alpha` at least the diameter of the point set (the reference's alpha = 0.2 m for a dough of ~6 cm): every
//!   facet of the convex hull has an empty circumscribing ball of radius alpha, so the alpha shape is the convex
//!   hull. We compute the hull with parry.
//! - smaller `alpha` (the reference's 0.005 m surface of the sampled interior): the alpha hull, i.e. the morphological
//!   closing of the points by a ball of radius alpha (dilate, then erode), on a grid of `alpha / cells_per_alpha`
//!   cells with Euclidean distance transforms (exact up to two cells beyond alpha, all the closing needs). Its
//!   boundary is the iso-surface at distance alpha from the dilation's complement, extracted by surface nets: closed
//!   by construction. This is the curved (alpha hull) form of the alpha shape, which differs from the straight-faced
//!   one by at most `alpha - sqrt(alpha^2 - s^2 / 4)` for a point spacing `s` (0.07 mm at the reference's sampling),
//!   and needs no 3D Delaunay triangulation, for which no well-kept pure-Rust crate exists that is fast enough here.
use crate::PerceptionError;
use crate::grid::{ScalarGrid, squared_edt_bounded};
use nalgebra::{Point3, Vector3};
use robocook_core::TriMeshData;

/// A closed solid with an inside test.
pub enum Solid {
    /// A convex polytope: inside where every `n . p <= d`.
    Convex {
        /// Outward unit normals and offsets of the facets.
        planes: Vec<(Vector3<f32>, f32)>,
    },
    /// A grid field, negative inside.
    Field(ScalarGrid),
}

impl Solid {
    /// True when `p` is inside.
    pub fn contains(&self, p: &Point3<f32>) -> bool {
        match self {
            Solid::Convex { planes } => planes.iter().all(|(n, d)| n.dot(&p.coords) <= *d),
            Solid::Field(g) => g.sample(p) < 0.0,
        }
    }
}

/// The convex hull as a closed mesh and a plane set.
pub fn convex_hull(points: &[Point3<f32>]) -> Result<(TriMeshData, Solid), PerceptionError> {
    let pts: Vec<parry3d::math::Vector> = points.iter().map(|p| parry3d::math::Vector::new(p.x, p.y, p.z)).collect();
    let (v, idx) = parry3d::transformation::try_convex_hull(&pts)
        .map_err(|e| PerceptionError::Reconstruction { method: "alpha (convex hull)", reason: format!("{e:?}") })?;
    let mesh = TriMeshData { vertices: v.iter().map(|q| Point3::new(q.x, q.y, q.z)).collect(), indices: idx };
    let mut mesh = mesh;
    if mesh.signed_volume() < 0.0 {
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
    }
    let planes = (0..mesh.indices.len())
        .filter_map(|t| {
            let tri = mesh.triangle(t);
            let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0])).try_normalize(1e-12)?;
            Some((n, n.dot(&tri[0].coords)))
        })
        .collect::<Vec<_>>();
    if planes.len() < 4 {
        return Err(PerceptionError::Reconstruction {
            method: "alpha (convex hull)",
            reason: "degenerate (flat) point set".into(),
        });
    }
    Ok((mesh, Solid::Convex { planes }))
}

/// The alpha shape of `points` for ball radius `alpha_m` (see the module docs for the two regimes).
/// `cells_per_alpha` sets the grid resolution of the small-alpha regime (4 gives alpha / 4 cells).
pub fn alpha_shape(
    points: &[Point3<f32>],
    alpha_m: f32,
    cells_per_alpha: f32,
) -> Result<(TriMeshData, Solid), PerceptionError> {
    if !(alpha_m > 0.0) {
        return Err(PerceptionError::BadParameter { name: "alpha", value: alpha_m as f64, why: "must be > 0" });
    }
    if points.len() < 4 {
        return Err(PerceptionError::Reconstruction {
            method: "alpha",
            reason: format!("{} points; at least 4 needed", points.len()),
        });
    }
    let (lo, hi) = robocook_core::point_cloud::bounds(points).expect("non-empty");
    if alpha_m >= (hi - lo).norm() {
        return convex_hull(points);
    }
    let cell = alpha_m / cells_per_alpha.max(1.0);
    let margin = (alpha_m / cell).ceil() as usize + 2;
    let mut g = ScalarGrid::covering(lo, hi, cell, margin, 0.0);
    let n = g.values.len();
    if n > 40_000_000 {
        return Err(PerceptionError::BadParameter {
            name: "alpha",
            value: alpha_m as f64,
            why: "grid would exceed 40M cells",
        });
    }
    let mut seed = vec![false; n];
    for p in points {
        let q = g.to_grid(p);
        let [i, j, k] = [0, 1, 2].map(|a| (q[a].round() as usize).min(g.dims[a] - 1));
        seed[g.idx(i, j, k)] = true;
    }
    let a_cells = alpha_m / cell;
    // Distances matter only up to a little beyond alpha: the dilation is where the first is within alpha, and the
    // closing's boundary where the second is alpha, so both transforms stop two cells beyond it.
    let bound = a_cells.ceil() as usize + 2;
    let d1 = squared_edt_bounded(g.dims, &seed, bound);
    // complement of the dilation seeds the second transform
    let outside: Vec<bool> = d1.iter().map(|&d| d > a_cells * a_cells).collect();
    let d2 = squared_edt_bounded(g.dims, &outside, bound);
    for (v, d) in g.values.iter_mut().zip(&d2) {
        *v = (a_cells - d.sqrt()) * cell; // negative where farther than alpha from outside
    }
    let mesh = g.zero_surface();
    if mesh.indices.is_empty() {
        return Err(PerceptionError::Reconstruction { method: "alpha", reason: "no closed surface".into() });
    }
    Ok((mesh, Solid::Field(g)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(n: usize) -> Vec<Point3<f32>> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        (0..n)
            .map(|_| Point3::new(0.03 * rng.random::<f32>(), 0.02 * rng.random::<f32>(), 0.01 * rng.random::<f32>()))
            .collect()
    }

    #[test]
    fn large_alpha_is_the_convex_hull() {
        let pts = block(3000);
        let (mesh, solid) = alpha_shape(&pts, 0.2, 4.0).unwrap();
        assert!(matches!(solid, Solid::Convex { .. }));
        assert!((mesh.signed_volume() - 6e-6).abs() / 6e-6 < 0.05);
        assert!(solid.contains(&Point3::new(0.015, 0.01, 0.005)));
        assert!(!solid.contains(&Point3::new(0.015, 0.01, 0.02)));
    }

    #[test]
    fn small_alpha_closes_a_dense_block() {
        let pts = block(20000);
        let (mesh, solid) = alpha_shape(&pts, 0.003, 4.0).unwrap();
        assert!(matches!(solid, Solid::Field(_)));
        let v = mesh.signed_volume();
        assert!((v - 6e-6).abs() / 6e-6 < 0.15, "volume {v}");
        assert!(solid.contains(&Point3::new(0.015, 0.01, 0.005)));
        assert!(!solid.contains(&Point3::new(0.015, 0.01, 0.015)));
        assert!(matches!(alpha_shape(&pts, 0.0, 4.0), Err(PerceptionError::BadParameter { name: "alpha", .. })));
        assert!(matches!(alpha_shape(&pts[..3], 0.01, 4.0), Err(PerceptionError::Reconstruction { .. })));
    }
}
