//! Tool-penetration removal: drop dough samples inside the posed tool meshes (parry signed distances).
use nalgebra::{Isometry3, Point3};
use parry3d::query::PointQuery;
use parry3d::shape::{TriMesh, TriMeshFlags};
use rayon::prelude::*;
use robocook_core::ToolSpec;

/// The tool's parts posed in the world, ready for inside queries.
pub struct PosedTool {
    parts: Vec<(TriMesh, Point3<f32>, Point3<f32>)>,
}

impl PosedTool {
    /// Poses every part of `spec` at `world_from_tool` with the fingers `width_m` apart.
    pub fn new(spec: &ToolSpec, world_from_tool: &Isometry3<f32>, width_m: f32) -> Self {
        Self::from_world_meshes(spec.meshes_in_world(world_from_tool, width_m))
    }

    /// A tool given directly as closed, outward-oriented meshes in the world frame (e.g. a tool not in the
    /// catalogue).
    pub fn from_world_meshes(meshes: Vec<robocook_core::TriMeshData>) -> Self {
        let parts = meshes
            .into_iter()
            .filter_map(|m| {
                let (lo, hi) = robocook_core::point_cloud::bounds(&m.vertices)?;
                let v = m.vertices.iter().map(|p| parry3d::math::Vector::new(p.x, p.y, p.z)).collect();
                let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
                TriMesh::with_flags(v, m.indices, flags).ok().map(|t| (t, lo, hi))
            })
            .collect();
        Self { parts }
    }

    /// Signed distance from `p` to the nearest part, m (negative inside a part).
    pub fn signed_distance(&self, p: &Point3<f32>) -> f32 {
        let q = parry3d::math::Vector::new(p.x, p.y, p.z);
        self.parts
            .iter()
            .map(|(m, _, _)| {
                let proj = m.project_local_point(q, false);
                let d = (q - proj.point).length();
                if proj.is_inside { -d } else { d }
            })
            .fold(f32::INFINITY, f32::min)
    }

    /// The nearest point on the surface of the part that contains `p`; `None` when `p` is outside every part.
    pub fn push_out(&self, p: &Point3<f32>) -> Option<Point3<f32>> {
        let q = parry3d::math::Vector::new(p.x, p.y, p.z);
        self.parts.iter().find_map(|(m, lo, hi)| {
            if !(0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]) {
                return None;
            }
            let proj = m.project_local_point(q, false);
            proj.is_inside.then(|| Point3::new(proj.point.x, proj.point.y, proj.point.z))
        })
    }

    /// True when `p` lies inside a part.
    pub fn contains(&self, p: &Point3<f32>) -> bool {
        let q = parry3d::math::Vector::new(p.x, p.y, p.z);
        self.parts.iter().any(|(m, lo, hi)| {
            (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]) && m.project_local_point(q, true).is_inside
        })
    }
}

/// Keeps the points outside the tool.
pub fn remove_tool_penetration(points: &[Point3<f32>], tool: &PosedTool) -> Vec<Point3<f32>> {
    points.par_iter().filter(|p| !tool.contains(p)).copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_core::ToolKind;
    use robocook_core::tool::tool_spec;

    #[test]
    fn press_removes_points_under_its_tip() {
        let spec = tool_spec(ToolKind::PressSquare);
        let tip = nalgebra::Vector3::new(0.4, -0.1, 0.01);
        let pose = robocook_core::pose::tool_pose_with_tip_at(tip, spec.tip_z_m, 0.0);
        let tool = PosedTool::new(spec, &pose, spec.hold_width_m);
        let inside = Point3::new(0.4, -0.1, 0.02); // 1 cm above the tip, within the 4 x 4 cm press
        let outside = Point3::new(0.4, -0.1, 0.005); // below the tip
        let beside = Point3::new(0.43, -0.1, 0.02); // beside the 2 cm half width
        assert!(tool.contains(&inside) && !tool.contains(&outside) && !tool.contains(&beside));
        let (si, so) = (tool.signed_distance(&inside), tool.signed_distance(&outside));
        // the press face is at z = 0.079 in its frame; one mesh feature reaches 0.0795 (the tip used here)
        assert!(si < 0.0 && (so - 0.005).abs() < 1e-3, "sd inside {si}, below {so}");
        let kept = remove_tool_penetration(&[inside, outside, beside], &tool);
        assert_eq!(kept, vec![outside, beside]);
    }
}
