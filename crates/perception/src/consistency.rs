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
    /// The tool touches the dough when a tool point's signed distance to the dough's convex hull is at most this, m
    /// (-0.01: deeper than 1 cm inside).
    pub touch_sdf_m: f32,
    /// A gripper whose fingers opened by more than this since the previous frame is releasing: reuse, m (0.001).
    pub opening_m: f32,
}

impl Default for ConsistencyParams {
    fn default() -> Self {
        Self { tool_voxel_m: 0.01, touch_sdf_m: -0.01, opening_m: 0.001 }
    }
}

/// True when any of the (voxelised) tool points lies at least `-touch_sdf_m` inside the dough's convex hull.
pub fn tool_touches_dough(tool_points: &[Point3<f32>], dough_points: &[Point3<f32>], p: &ConsistencyParams) -> bool {
    let Ok((_, crate::alpha_shape::Solid::Convex { planes })) = crate::alpha_shape::convex_hull(dough_points) else {
        return true; // no hull to test against: do not reuse a stale state
    };
    let (tool, _) = voxel_downsample(tool_points, p.tool_voxel_m);
    // For a convex polytope, max over facets of the plane distance is the exact signed distance inside, and
    // positive outside: exact for this threshold test.
    tool.iter().any(|q| planes.iter().map(|(n, d)| n.dot(&q.coords) - d).fold(f32::MIN, f32::max) <= p.touch_sdf_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_needs_a_centimetre_of_depth() {
        let mut dough = Vec::new();
        for i in 0..=10 {
            for j in 0..=10 {
                for k in 0..=4 {
                    dough.push(Point3::new(i as f32 * 0.006, j as f32 * 0.006, k as f32 * 0.006));
                }
            }
        }
        let p = ConsistencyParams::default();
        assert!(!tool_touches_dough(&[Point3::new(0.03, 0.03, 0.03)], &dough, &p));
        assert!(!tool_touches_dough(&[Point3::new(0.03, 0.03, 0.018)], &dough, &p)); // 6 mm deep
        assert!(tool_touches_dough(&[Point3::new(0.03, 0.03, 0.012)], &dough, &p)); // 12 mm deep
    }
}
