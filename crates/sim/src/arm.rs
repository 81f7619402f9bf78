//! The Franka Panda: its URDF (`urdf/panda.urdf`, Franka's published kinematics and limits, primitive collision
//! shapes), read with urdf-rs; forward kinematics; the Jacobian; and an inverse kinematics that respects the joint
//! limits.
//!
//! The inverse kinematics is damped least squares on the full 6-D error of the flange (rapier's multibody solver
//! ignores joint limits and stalls on position-only targets, see `shared/reference/crates.md`), with the joints
//! clamped inside their limits after every step and a null-space pull towards the middle of their ranges, so that it
//! does not park a joint on a limit when another way exists. It restarts from a few fixed configurations when the
//! first attempt stalls; a target that none reaches within tolerance is an [`SimError::Unreachable`], and the caller's
//! state is untouched (the solver only returns a configuration).
use crate::SimError;
use nalgebra::{Isometry3, Matrix6, Matrix6xX, Point3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use parry3d::shape::SharedShape;

/// The shipped URDF of the Panda with its hand.
pub const PANDA_URDF: &str = include_str!("../urdf/panda.urdf");

/// Number of arm joints.
pub const DOF: usize = 7;

/// Position tolerance of the inverse kinematics, m.
pub const IK_TOLERANCE_M: f64 = 1e-4;
/// Orientation tolerance of the inverse kinematics, rad.
pub const IK_TOLERANCE_RAD: f64 = 1e-3;

/// Franka's "ready" configuration (the arm upright, the hand pointing down over the table), rad.
pub const READY: [f32; DOF] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

/// A revolute joint of the arm.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// The joint frame in its parent link's frame (the URDF origin).
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit, rad.
    pub lower: f64,
    /// Upper limit, rad.
    pub upper: f64,
    /// Velocity limit, rad/s.
    pub velocity: f64,
}

/// One collision primitive of a link: its pose in the link frame and its shape (parry's cylinders along y, as
/// rapier's; the URDF's along z are turned).
#[derive(Clone)]
pub struct Collision {
    /// The primitive's pose in its link's frame.
    pub link_from_shape: Isometry3<f32>,
    /// The shape.
    pub shape: SharedShape,
}

impl std::fmt::Debug for Collision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Collision")
            .field("link_from_shape", &self.link_from_shape)
            .field("shape", &self.shape.shape_type())
            .finish()
    }
}

/// A link and its collision primitives.
#[derive(Clone, Debug)]
pub struct Link {
    /// URDF name.
    pub name: String,
    /// Collision primitives.
    pub collisions: Vec<Collision>,
}

/// The Panda: base `panda_link0` at `world_from_base`, seven revolute joints, the flange (`panda_link8`), the hand
/// and its two fingers.
#[derive(Clone, Debug)]
pub struct Panda {
    /// Where the base stands in the world.
    pub world_from_base: Isometry3<f64>,
    /// The seven arm joints, base to wrist.
    pub joints: Vec<Joint>,
    /// Links `panda_link0` .. `panda_link7`, then the flange, the hand, the left and the right finger.
    pub links: Vec<Link>,
    /// The flange in `panda_link7`.
    flange_in_link7: Isometry3<f64>,
    /// The hand in the flange.
    hand_in_flange: Isometry3<f64>,
    /// The fingers' joint frame in the hand, and their opening axes (left, right).
    finger_origin: [Isometry3<f64>; 2],
    finger_axis: [Vector3<f64>; 2],
    /// Opening of each finger at most, m.
    pub finger_max_m: f64,
}

fn urdf_err(reason: impl Into<String>) -> SimError {
    SimError::Asset { what: "robot description", reason: reason.into() }
}

fn pose_of(o: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = o.xyz.0;
    let [r, p, yaw] = o.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yaw))
}

fn collisions_of(link: &urdf_rs::Link) -> Result<Vec<Collision>, SimError> {
    let mut out = Vec::new();
    for c in &link.collision {
        let pose = pose_of(&c.origin).cast::<f32>();
        // parry's cylinders run along y; the URDF's along z: turn y onto z
        let y_to_z = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2);
        let (shape, turn) = match &c.geometry {
            urdf_rs::Geometry::Box { size } => {
                let [x, y, z] = size.0;
                (SharedShape::cuboid(x as f32 / 2.0, y as f32 / 2.0, z as f32 / 2.0), UnitQuaternion::identity())
            }
            urdf_rs::Geometry::Cylinder { radius, length } => {
                (SharedShape::cylinder(*length as f32 / 2.0, *radius as f32), y_to_z)
            }
            urdf_rs::Geometry::Sphere { radius } => (SharedShape::ball(*radius as f32), UnitQuaternion::identity()),
            other => return Err(urdf_err(format!("link {}: collision {other:?} is not a primitive", link.name))),
        };
        out.push(Collision { link_from_shape: pose * Isometry3::from_parts(Translation3::identity(), turn), shape });
    }
    Ok(out)
}

impl Panda {
    /// The Panda of the shipped URDF, its base at the world origin (the real cell's frame).
    pub fn new() -> Self {
        Self::from_urdf(PANDA_URDF).expect("the shipped URDF is valid")
    }

    /// The Panda from URDF text: the chain `panda_link0` .. `panda_link7`, `panda_link8`, `panda_hand` and the
    /// two fingers, named as Franka's description names them.
    pub fn from_urdf(text: &str) -> Result<Self, SimError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| urdf_err(e.to_string()))?;
        let link = |name: &str| -> Result<Link, SimError> {
            let l = robot.links.iter().find(|l| l.name == name).ok_or_else(|| urdf_err(format!("no link {name}")))?;
            Ok(Link { name: name.into(), collisions: collisions_of(l)? })
        };
        let joint = |name: &str| {
            robot.joints.iter().find(|j| j.name == name).ok_or_else(|| urdf_err(format!("no joint {name}")))
        };
        let mut joints = Vec::with_capacity(DOF);
        for i in 1..=DOF {
            let j = joint(&format!("panda_joint{i}"))?;
            if !matches!(j.joint_type, urdf_rs::JointType::Revolute) {
                return Err(urdf_err(format!("{} is not revolute", j.name)));
            }
            let [ax, ay, az] = j.axis.xyz.0;
            let axis = Unit::try_new(Vector3::new(ax, ay, az), 1e-9)
                .ok_or_else(|| urdf_err(format!("{}: zero axis", j.name)))?;
            if !(j.limit.lower < j.limit.upper && j.limit.velocity > 0.0) {
                return Err(urdf_err(format!("{}: bad limits {:?}", j.name, j.limit)));
            }
            joints.push(Joint {
                name: j.name.clone(),
                origin: pose_of(&j.origin),
                axis,
                lower: j.limit.lower,
                upper: j.limit.upper,
                velocity: j.limit.velocity,
            });
        }
        let mut links = Vec::new();
        for name in (0..=8)
            .map(|i| format!("panda_link{i}"))
            .chain(["panda_hand", "panda_leftfinger", "panda_rightfinger"].map(String::from))
        {
            links.push(link(&name)?);
        }
        let f1 = joint("panda_finger_joint1")?;
        let f2 = joint("panda_finger_joint2")?;
        let axis = |j: &urdf_rs::Joint| Vector3::from(j.axis.xyz.0);
        Ok(Self {
            world_from_base: Isometry3::identity(),
            joints,
            links,
            flange_in_link7: pose_of(&joint("panda_joint8")?.origin),
            hand_in_flange: pose_of(&joint("panda_hand_joint")?.origin),
            finger_origin: [pose_of(&f1.origin), pose_of(&f2.origin)],
            finger_axis: [axis(f1), axis(f2)],
            finger_max_m: f1.limit.upper,
        })
    }

    /// Whether `q` is within the joint limits, to f32's rounding of them (the inverse kinematics clamps in f64, and
    /// joint 6's upper limit 3.7525 rounds up in f32: a solution at the limit was refused).
    pub fn within_limits(&self, q: &[f32; DOF]) -> bool {
        const ROUNDING: f64 = 1e-6;
        q.iter().zip(&self.joints).all(|(&q, j)| (j.lower - ROUNDING..=j.upper + ROUNDING).contains(&(q as f64)))
    }

    /// World poses of `panda_link1` .. `panda_link7` and the flange (8 poses), in f64.
    fn chain(&self, q: &[f64; DOF]) -> [Isometry3<f64>; DOF + 1] {
        let mut out = [Isometry3::identity(); DOF + 1];
        let mut t = self.world_from_base;
        for (i, j) in self.joints.iter().enumerate() {
            t = t * j.origin * UnitQuaternion::from_axis_angle(&j.axis, q[i]);
            out[i] = t;
        }
        out[DOF] = t * self.flange_in_link7;
        out
    }

    /// The flange (`panda_link8`, the end-effector pose the system speaks of) in the world at configuration `q`.
    pub fn flange(&self, q: &[f32; DOF]) -> Isometry3<f32> {
        self.chain(&q.map(|v| v as f64))[DOF].cast()
    }

    /// World poses of every link of [`Panda::links`] at configuration `q` with the fingers `width` apart (each
    /// finger opens half of it, clamped to its range).
    pub fn link_poses(&self, q: &[f32; DOF], width_m: f32) -> Vec<Isometry3<f32>> {
        let c = self.chain(&q.map(|v| v as f64));
        let hand = c[DOF] * self.hand_in_flange;
        let open = (width_m as f64 / 2.0).clamp(0.0, self.finger_max_m);
        let finger = |i: usize| hand * self.finger_origin[i] * Translation3::from(self.finger_axis[i] * open);
        std::iter::once(self.world_from_base)
            .chain(c.iter().copied())
            .chain([hand, finger(0), finger(1)])
            .map(|p| p.cast())
            .collect()
    }

    /// Every collision primitive in the world at configuration `q` with the fingers `width` apart: (link index into
    /// [`Panda::links`], world pose, shape).
    pub fn collision_poses(&self, q: &[f32; DOF], width_m: f32) -> Vec<(usize, Isometry3<f32>, SharedShape)> {
        let poses = self.link_poses(q, width_m);
        let mut out = Vec::new();
        for (i, (l, p)) in self.links.iter().zip(&poses).enumerate() {
            for c in &l.collisions {
                out.push((i, p * c.link_from_shape, c.shape.clone()));
            }
        }
        out
    }

    /// The geometric Jacobian of the flange (rows: linear velocity, then angular velocity, world frame).
    fn jacobian(&self, c: &[Isometry3<f64>; DOF + 1]) -> Matrix6xX<f64> {
        let pe = c[DOF].translation.vector;
        let mut jac = Matrix6xX::zeros(DOF);
        for (i, j) in self.joints.iter().enumerate() {
            let z = c[i].rotation * j.axis.into_inner();
            let v = z.cross(&(pe - c[i].translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        jac
    }

    /// A configuration within the limits that puts the flange at `target` (to 0.1 mm and 1 mrad), starting from
    /// `seed` (the current configuration: the nearest solution is usually wanted). [`SimError::Unreachable`] when
    /// neither the seed nor the fixed restarts reach it.
    pub fn inverse_kinematics(&self, target: &Isometry3<f32>, seed: &[f32; DOF]) -> Result<[f32; DOF], SimError> {
        let t = target.cast::<f64>();
        if !target.translation.vector.iter().all(|v| v.is_finite())
            || !target.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(SimError::BadInput { what: "target pose", reason: "not finite".into() });
        }
        let starts = [
            *seed,
            READY,
            [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.785],
            [1.0, -0.5, -1.0, -2.0, 0.5, 2.0, 0.0],
            [-1.0, -0.5, 1.0, -2.0, -0.5, 2.0, 1.5],
        ];
        let mut best = (f64::INFINITY, f64::INFINITY);
        for s in &starts {
            let (q, pos, rot) = self.solve(&t, &s.map(|v| v as f64));
            if pos < IK_TOLERANCE_M && rot < IK_TOLERANCE_RAD {
                return Ok(q.map(|v| v as f32));
            }
            if pos + 0.1 * rot < best.0 + 0.1 * best.1 {
                best = (pos, rot);
            }
        }
        let p = target.translation.vector;
        Err(SimError::Unreachable {
            target: format!("({:.4}, {:.4}, {:.4}) m", p.x, p.y, p.z),
            position_error_m: best.0 as f32,
            rotation_error_rad: best.1 as f32,
        })
    }

    /// Damped least squares from `q0`; returns the last configuration and its position and rotation errors.
    fn solve(&self, target: &Isometry3<f64>, q0: &[f64; DOF]) -> ([f64; DOF], f64, f64) {
        const ITERATIONS: usize = 300;
        const NULL_GAIN: f64 = 0.05;
        let mut q = *q0;
        for (v, j) in q.iter_mut().zip(&self.joints) {
            *v = v.clamp(j.lower, j.upper);
        }
        let mut lambda = 0.05;
        let error = |q: &[f64; DOF]| {
            let c = self.chain(q);
            let e = c[DOF];
            let dp = target.translation.vector - e.translation.vector;
            let dr = (target.rotation * e.rotation.inverse()).scaled_axis();
            (c, Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z))
        };
        let (mut c, mut e) = error(&q);
        // the pull to mid-range is for solves from afar; from a seed a step away along a path it would move the
        // arm along its redundancy at every step
        let null_gain =
            if e.fixed_rows::<3>(0).norm() < 0.005 && e.fixed_rows::<3>(3).norm() < 0.05 { 0.0 } else { NULL_GAIN };
        for _ in 0..ITERATIONS {
            let (pos, rot) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            // converge well past the tolerance: consecutive targets along a path are micrometres apart, and a
            // solution that stopped anywhere inside the tolerance would make the arm tremble between them
            if pos < 1e-7 && rot < 1e-6 {
                break;
            }
            let jac = self.jacobian(&c);
            let jjt: Matrix6<f64> = &jac * jac.transpose() + Matrix6::identity() * (lambda * lambda);
            let Some(inv) = jjt.try_inverse() else { break };
            let pinv = jac.transpose() * inv; // 7 x 6
            let mut dq = &pinv * e;
            // the null space pulls each joint towards the middle of its range
            let mid: nalgebra::DVector<f64> = nalgebra::DVector::from_iterator(
                DOF,
                self.joints
                    .iter()
                    .zip(&q)
                    .map(|(j, &v)| null_gain * ((j.lower + j.upper) / 2.0 - v) / (j.upper - j.lower)),
            );
            let null = nalgebra::DMatrix::<f64>::identity(DOF, DOF) - &pinv * &jac;
            dq += null * mid;
            // at most 0.2 rad per joint per step
            let m = dq.amax();
            if m > 0.2 {
                dq *= 0.2 / m;
            }
            let mut next = q;
            for (i, j) in self.joints.iter().enumerate() {
                next[i] = (q[i] + dq[i]).clamp(j.lower, j.upper);
            }
            let (nc, ne) = error(&next);
            if ne.norm() < e.norm() {
                (q, c, e) = (next, nc, ne);
                lambda = (lambda * 0.7).max(1e-3);
            } else {
                lambda = (lambda * 2.0).min(1.0);
                if lambda >= 1.0 {
                    // stalled on a limit or a singularity: take the step anyway to move on
                    (q, c, e) = (next, nc, ne);
                }
            }
        }
        let (pos, rot) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        (q, pos, rot)
    }

    /// The fingertip (tool) frame at configuration `q`: the flange times `robocook_core::tool::ee_from_tool()`.
    pub fn fingertip(&self, q: &[f32; DOF]) -> Isometry3<f32> {
        self.flange(q) * robocook_core::tool::ee_from_tool()
    }

    /// Where the base stands, as a point.
    pub fn base_position(&self) -> Point3<f32> {
        Point3::from(self.world_from_base.translation.vector.cast())
    }
}

impl Default for Panda {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zero_configuration_matches_franka_s_kinematics() {
        let p = Panda::new();
        // all joints at zero: the flange straight up at 0.333 + 0.316 + 0.384 - 0.107 ... along Franka's DH chain:
        // x = a4 + a5 + a7 = 0.0825 - 0.0825 + 0.088, z = d1 + d3 + d5 - d_flange = 0.333 + 0.316 + 0.384 - 0.107
        let f = p.flange(&[0.0; DOF]);
        let want = Vector3::new(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107);
        assert!((f.translation.vector - want).norm() < 1e-5, "{}", f.translation.vector);
        // the flange's z points down there
        assert!(((f.rotation * Vector3::z()) + Vector3::z()).norm() < 1e-5);
        assert_eq!(p.links.len(), 12);
        assert!(p.links.iter().filter(|l| l.name != "panda_link8").all(|l| !l.collisions.is_empty()));
    }

    #[test]
    fn inverse_kinematics_reaches_poses_over_the_table_within_the_limits() {
        let p = Panda::new();
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::PI);
        for (x, y, z, yaw) in
            [(0.39, -0.06, 0.2, 0.0), (0.5, 0.1, 0.12, 0.7), (0.3, -0.25, 0.3, -1.2), (0.45, 0.3, 0.05, 2.0)]
        {
            let target = Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * down,
            );
            let q = p.inverse_kinematics(&target, &READY).unwrap_or_else(|e| panic!("({x}, {y}, {z}): {e}"));
            assert!(p.within_limits(&q), "{q:?}");
            let f = p.flange(&q);
            assert!((f.translation.vector - target.translation.vector).norm() < 2e-4);
            assert!(f.rotation.angle_to(&target.rotation) < 2e-3);
        }
    }

    #[test]
    fn an_unreachable_pose_is_an_error() {
        let p = Panda::new();
        let far = Isometry3::translation(1.5, 0.0, 0.3);
        assert!(matches!(p.inverse_kinematics(&far, &READY), Err(SimError::Unreachable { .. })));
        let nan = Isometry3::translation(f32::NAN, 0.0, 0.3);
        assert!(matches!(p.inverse_kinematics(&nan, &READY), Err(SimError::BadInput { what: "target pose", .. })));
    }

    #[test]
    fn a_bad_description_is_an_error() {
        assert!(matches!(
            Panda::from_urdf("<robot name='x'></robot>"),
            Err(SimError::Asset { what: "robot description", .. })
        ));
        assert!(matches!(Panda::from_urdf("not xml"), Err(SimError::Asset { what: "robot description", .. })));
        let no_limits = PANDA_URDF.replace("lower=\"-3.0718\" upper=\"-0.0698\"", "lower=\"1\" upper=\"-1\"");
        assert!(matches!(Panda::from_urdf(&no_limits), Err(SimError::Asset { what: "robot description", .. })));
    }
}
