//! Poses: `Isometry3<f32>` in the world frame (metres, z up, table at z = 0), named `b_from_a`.
use crate::CoreError;
use nalgebra::{Isometry3, Matrix3, Matrix4, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A pose from position and quaternion `[x, y, z, qx, qy, qz, qw]` (ROS order). The quaternion is normalised.
pub fn pose_from_xyz_quat(v: &[f32]) -> Result<Isometry3<f32>, CoreError> {
    if v.len() != 7 {
        return Err(CoreError::Pose { reason: format!("expected 7 numbers x,y,z,qx,qy,qz,qw, got {}", v.len()) });
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(CoreError::Pose { reason: "non-finite number".into() });
    }
    let q = Quaternion::new(v[6], v[3], v[4], v[5]);
    if q.norm() < 1e-6 {
        return Err(CoreError::Pose { reason: "zero quaternion".into() });
    }
    Ok(Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), UnitQuaternion::from_quaternion(q)))
}

/// `[x, y, z, qx, qy, qz, qw]` of a pose.
pub fn pose_to_xyz_quat(p: &Isometry3<f32>) -> [f32; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

/// A pose from a row-major 4x4 homogeneous matrix. The rotation block is re-orthonormalised; a block far from a
/// rotation (or a bad last row) is an error.
pub fn pose_from_matrix(m: &[[f32; 4]; 4]) -> Result<Isometry3<f32>, CoreError> {
    let mat = Matrix4::from_fn(|r, c| m[r][c]);
    if !mat.iter().all(|x| x.is_finite()) {
        return Err(CoreError::Pose { reason: "non-finite entry in 4x4 matrix".into() });
    }
    let r: Matrix3<f32> = mat.fixed_view::<3, 3>(0, 0).into();
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > 1e-3 || (r.determinant() - 1.0).abs() > 1e-3 {
        return Err(CoreError::Pose {
            reason: format!("rotation block is not a rotation (orthonormality error {err:.2e})"),
        });
    }
    let bottom = [m[3][0], m[3][1], m[3][2], m[3][3]];
    if bottom != [0.0, 0.0, 0.0, 1.0] {
        return Err(CoreError::Pose { reason: format!("last row must be 0 0 0 1, got {bottom:?}") });
    }
    let rot = Rotation3::from_matrix(&r);
    Ok(Isometry3::from_parts(Translation3::new(m[0][3], m[1][3], m[2][3]), UnitQuaternion::from_rotation_matrix(&rot)))
}

/// Row-major 4x4 homogeneous matrix of a pose.
pub fn pose_to_matrix(p: &Isometry3<f32>) -> [[f32; 4]; 4] {
    let h = p.to_homogeneous();
    let mut m = [[0.0; 4]; 4];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = h[(r, c)];
        }
    }
    m
}

/// The end-effector pose RoboCook's tools are held in: tool frame z pointing down at the table, positioned so that
/// a tool whose tip is `tip_from_origin_m` along its z sits with that tip at `tip_in_world`, rotated `yaw_rad` about
/// the world z axis.
pub fn tool_pose_with_tip_at(tip_in_world: Vector3<f32>, tip_from_origin_m: f32, yaw_rad: f32) -> Isometry3<f32> {
    // Tool z points down: a rotation of pi about x, then yaw about world z.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::PI);
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad);
    let rot = yaw * down;
    let origin = tip_in_world - rot * Vector3::new(0.0, 0.0, tip_from_origin_m);
    Isometry3::from_parts(Translation3::from(origin), rot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quat_round_trip() {
        let p = pose_from_xyz_quat(&[
            0.1,
            0.2,
            0.3,
            0.0,
            0.0,
            std::f32::consts::FRAC_1_SQRT_2,
            std::f32::consts::FRAC_1_SQRT_2,
        ])
        .unwrap();
        let v = pose_to_xyz_quat(&p);
        assert!((v[0] - 0.1).abs() < 1e-6 && (v[5] - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5);
        assert!(matches!(pose_from_xyz_quat(&[0.0; 6]), Err(CoreError::Pose { .. })));
        assert!(
            matches!(pose_from_xyz_quat(&[0.0; 7]), Err(CoreError::Pose { reason }) if reason.contains("zero quaternion"))
        );
    }

    #[test]
    fn matrix_round_trip_and_rejects_non_rotation() {
        let p = tool_pose_with_tip_at(Vector3::new(0.4, -0.1, 0.01), 0.079, 0.3);
        let q = pose_from_matrix(&pose_to_matrix(&p)).unwrap();
        assert!((p.translation.vector - q.translation.vector).norm() < 1e-6);
        let mut bad = pose_to_matrix(&p);
        bad[0][0] = 3.0;
        assert!(matches!(pose_from_matrix(&bad), Err(CoreError::Pose { .. })));
    }

    #[test]
    fn tool_tip_lands_where_asked() {
        let tip = Vector3::new(0.4, -0.06, 0.02);
        let p = tool_pose_with_tip_at(tip, 0.079, 1.0);
        let tip_world = p * nalgebra::Point3::new(0.0, 0.0, 0.079);
        assert!((tip_world.coords - tip).norm() < 1e-6);
        // the tool body (smaller z in the tool frame) is above the tip
        assert!((p * nalgebra::Point3::new(0.0, 0.0, 0.0)).z > tip.z);
    }
}
