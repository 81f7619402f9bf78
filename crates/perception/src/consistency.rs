//! The frame-consistency rule: when the tool does not touch the dough, the dough has not changed, so the previous
//! frame's particles are reused (they are less noisy than a fresh perception of an unchanged dough).
use nalgebra::Point3;
use robocook_core::mesh::voxel_downsample;

/// Parameters of the rule (reference values).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsistencyParams {
    /// Voxel size the tool's particles are reduced to before the test, m (0.01).
    pub tool_voxel_m: f32,
    /// The tool touches the dough when a tool point's signed distance to the dough's convex hull (positive outside)
    /// is at most this, m (0.01: inside the hull or less than 1 cm outside it; the reference's `check_if_close`,
    /// whose SDF is positive inside, tests `sdf > -0.01`).
    pub touch_sdf_m: f32,
    /// A gripper whose fingers opened by more than this since the previous frame is releasing: reuse, m (0.001).
    pub opening_m: f32,
}

impl Default for ConsistencyParams {
    fn default() -> Self {
        Self { tool_voxel_m: 0.01, touch_sdf_m: 0.01, opening_m: 0.001 }
    }
}

/// True when any of the (voxelised) tool points is inside the dough's convex hull or within `touch_sdf_m` of it.
/// Outside the hull the distance used is the largest facet-plane distance, a lower bound of the true one (equal to it
/// over a facet, smaller off an edge or corner): a point near an edge may count as touching a little early, never
/// late, so the rule errs towards perceiving afresh.
pub fn tool_touches_dough(tool_points: &[Point3<f32>], dough_points: &[Point3<f32>], p: &ConsistencyParams) -> bool {
    let Ok((_, crate::alpha_shape::Solid::Convex { planes })) = crate::alpha_shape::convex_hull(dough_points) else {
        return true; // no hull to test against: do not reuse a stale state
    };
    let (tool, _) = voxel_downsample(tool_points, p.tool_voxel_m);
    // For a convex polytope, max over facets of the plane distance is the exact signed distance inside, and
    // positive outside (see above)
    tool.iter().any(|q| planes.iter().map(|(n, d)| n.dot(&q.coords) - d).fold(f32::MIN, f32::max) <= p.touch_sdf_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_means_inside_the_hull_or_within_a_centimetre_of_it() {
        // a 6 x 6 x 2.4 cm block, top at z = 0.024
        let mut dough = Vec::new();
        for i in 0..=10 {
            for j in 0..=10 {
                for k in 0..=4 {
                    dough.push(Point3::new(i as f32 * 0.006, j as f32 * 0.006, k as f32 * 0.006));
                }
            }
        }
        let p = ConsistencyParams::default();
        assert!(!tool_touches_dough(&[Point3::new(0.03, 0.03, 0.04)], &dough, &p)); // 16 mm above
        assert!(!tool_touches_dough(&[Point3::new(0.075, 0.03, 0.012)], &dough, &p)); // 15 mm beside
        assert!(tool_touches_dough(&[Point3::new(0.03, 0.03, 0.03)], &dough, &p)); // 6 mm above
        assert!(tool_touches_dough(&[Point3::new(0.03, 0.03, 0.012)], &dough, &p)); // inside
        // the test runs on the tool voxelised to 1 cm: one point in reach among far ones is enough
        let far: Vec<_> = (0..20).map(|i| Point3::new(0.2 + i as f32 * 0.01, 0.2, 0.2)).collect();
        assert!(!tool_touches_dough(&far, &dough, &p));
        let mixed: Vec<_> = far.iter().copied().chain([Point3::new(0.03, 0.03, 0.03)]).collect();
        assert!(tool_touches_dough(&mixed, &dough, &p));
    }
}
