//! The rigid cell in rapier: the table, the Panda (inserted by rapier3d-urdf from the shipped URDF, each link a
//! kinematic body that follows our kinematics), and the 15 tools standing on their rack, each part of a tool a body
//! of its own. The dough sees the arm and the tools through [`RigidCell::boundaries`] (the rapier colliders as moving
//! signed-distance boundaries, with the bodies' velocities), the cameras through [`RigidCell::meshes`].
//!
//! Tool changes: [`RigidCell::grasp`] attaches the tool whose connector the open fingers are on (the fingertip frame
//! within 5 mm and 3 degrees of the tool's frame), closing the fingers to the tool's holding width; from then on the
//! tool's parts follow the fingertip (a gripper tool's fingers follow the gripper's width).
//! [`RigidCell::release`] puts the held tool down, only where it belongs: in its rack slot. Every refused request
//! (no tool there, a tool already held, an arm configuration out of its limits or too fast) leaves the cell as it was.
use crate::arm::{DOF, Panda, READY};
use crate::boundary::RigidBoundary;
use crate::camera::{Painted, body_mesh, colors};
use crate::{SimError, arm};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rot3, Vector};
use rapier3d::prelude::*;
use robocook_core::ToolKind;
use robocook_core::tool::{ToolCategory, tool_spec};

/// nalgebra pose to parry/rapier pose.
pub fn to_pose(p: &Isometry3<f32>) -> Pose {
    let (t, q) = (p.translation.vector, p.rotation.quaternion().coords);
    Pose::from_parts(Vector::new(t.x, t.y, t.z), Rot3::from_xyzw(q.x, q.y, q.z, q.w))
}

/// parry/rapier pose to nalgebra pose.
pub fn from_pose(p: &Pose) -> Isometry3<f32> {
    let (t, q) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// How close the fingertip frame must be to a tool's frame to grasp it, and the held tool to its slot to release it.
pub const GRASP_TOLERANCE_M: f32 = 0.005;
/// The same in angle, rad (3 degrees).
pub const GRASP_TOLERANCE_RAD: f32 = 0.0524;
/// The gripper's opening when it holds nothing, m.
pub const OPEN_WIDTH_M: f32 = 0.08;
/// Coulomb friction of the dough on a spatula's blade (smooth steel, dusted as a cook's is: the dough slides on it
/// when it is tilted past 27 degrees), in place of the material's tool friction (0.9).
pub const SPATULA_FRICTION: f32 = 0.5;

/// One tool's bodies, one per part.
struct ToolBodies {
    kind: ToolKind,
    parts: Vec<RigidBodyHandle>,
    /// Where the tool frame is now (on the rack, or at the fingertip when held).
    world_from_tool: Isometry3<f32>,
}

/// The rigid world of the cell.
pub struct RigidCell {
    /// The rapier world (gravity along -z; every body is kinematic or fixed).
    pub world: PhysicsWorld,
    /// The arm's kinematics.
    pub panda: Panda,
    /// Body of each of `panda.links`.
    links: Vec<RigidBodyHandle>,
    tools: Vec<ToolBodies>,
    q: [f32; DOF],
    width: f32,
    held: Option<usize>,
    /// A spin of the held tool's surface about an axis of its own ([`RigidCell::spin_held`]).
    spin: Option<Spin>,
    /// The dumpling mold, once placed ([`RigidCell::place_mold`]).
    mold: Option<Mold>,
    /// Simulated time, s.
    time: f64,
    /// Whether arm motions leave the rapier world behind ([`RigidCell::defer_world`]).
    defer_world: bool,
    /// Whether the rapier world's poses lag the arm's configuration.
    world_stale: bool,
}

/// The dumpling mold's two bodies and the lid's state.
#[derive(Clone, Copy, Debug)]
struct Mold {
    base: RigidBodyHandle,
    lid: RigidBodyHandle,
    /// The lid's turn about the hinge from open (0) towards closed (pi), rad.
    angle: f32,
    /// Whether the held hook has the lid's handle: the lid then turns with the hook.
    hooked: bool,
}

/// How near the hook's grip point must be to the mold's handle to catch it, m.
pub const HOOK_TOLERANCE_M: f32 = 0.005;
/// The hook's grip point in its tool frame: the middle of its hooked end.
pub const HOOK_GRIP_IN_TOOL: [f32; 3] = [0.015, 0.0, 0.086];

/// The held tool's surface turning about an axis fixed in the tool (a rolling pin on its handle).
#[derive(Clone, Copy, Debug)]
struct Spin {
    /// A point of the axis, in the tool frame.
    axis_point: Point3<f32>,
    /// The angular velocity, in the world, rad/s.
    angular_velocity: Vector3<f32>,
}

impl std::fmt::Debug for RigidCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RigidCell")
            .field("q", &self.q)
            .field("width", &self.width)
            .field("held", &self.held())
            .finish_non_exhaustive()
    }
}

fn kinematic_at(p: &Isometry3<f32>) -> RigidBodyBuilder {
    RigidBodyBuilder::kinematic_position_based().pose(to_pose(p))
}

impl RigidCell {
    /// The cell: a 1.2 m table top at z = 0, the Panda at the origin in its ready pose with the gripper open, every
    /// tool in its rack slot.
    pub fn new() -> Result<Self, SimError> {
        let panda = Panda::new();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.colliders.insert(ColliderBuilder::cuboid(0.6, 0.6, 0.02).translation(Vector::new(
            crate::scene::DOUGH_CENTRE[0],
            crate::scene::DOUGH_CENTRE[1],
            -0.02,
        )));
        let robot = urdf_rs::read_from_string(arm::PANDA_URDF)
            .map_err(|e| SimError::Asset { what: "robot description", reason: e.to_string() })?;
        let options = rapier3d_urdf::UrdfLoaderOptions {
            rigid_body_blueprint: RigidBodyBuilder::kinematic_position_based(),
            squeeze_empty_fixed_links: false,
            ..Default::default()
        };
        let loaded = rapier3d_urdf::UrdfRobot::from_robot(&robot, options, std::path::Path::new("."));
        // the links as bodies of their own, without rapier joints: our kinematics places them
        let mut by_name = Vec::new();
        for (link, urdf_link) in loaded.links.into_iter().zip(&robot.links) {
            let mut body = link.body;
            body.set_body_type(RigidBodyType::KinematicPositionBased, false);
            let handle = world.bodies.insert(body);
            for c in link.colliders {
                world.colliders.insert_with_parent(c.collider, handle, &mut world.bodies);
            }
            by_name.push((urdf_link.name.clone(), handle));
        }
        let links = panda
            .links
            .iter()
            .map(|l| {
                by_name.iter().find(|(n, _)| *n == l.name).map(|(_, h)| *h).ok_or_else(|| SimError::Asset {
                    what: "robot description",
                    reason: format!("rapier has no body for {}", l.name),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut tools = Vec::new();
        for kind in ToolKind::ALL {
            let spec = tool_spec(kind);
            let mut parts = Vec::new();
            for part in &spec.parts {
                let pose = spec.rack_pose * part.tool_from_part(spec.hold_width_m);
                let body = world.bodies.insert(kinematic_at(&pose));
                let vertices: Vec<Vector> = part.mesh.vertices.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
                // closed, outward meshes: oriented, so that the dough can tell inside from outside
                let collider = ColliderBuilder::trimesh_with_flags(
                    vertices.clone(),
                    part.mesh.indices.clone(),
                    TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
                )
                .ok()
                .or_else(|| ColliderBuilder::convex_hull(&vertices))
                .ok_or_else(|| SimError::Asset {
                    what: "tool mesh",
                    reason: format!("{}: part {} has no usable mesh", kind.name(), part.name),
                })?;
                world.colliders.insert_with_parent(collider.density(0.0), body, &mut world.bodies);
                parts.push(body);
            }
            tools.push(ToolBodies { kind, parts, world_from_tool: spec.rack_pose });
        }
        let mut cell = Self {
            world,
            panda,
            links,
            tools,
            q: READY,
            width: OPEN_WIDTH_M,
            held: None,
            spin: None,
            mold: None,
            time: 0.0,
            defer_world: false,
            world_stale: false,
        };
        cell.place(0.0);
        Ok(cell)
    }

    /// The arm's configuration, rad.
    pub fn configuration(&self) -> [f32; DOF] {
        self.q
    }

    /// The gripper's opening, m.
    pub fn gripper_width(&self) -> f32 {
        self.width
    }

    /// The held tool.
    pub fn held(&self) -> Option<ToolKind> {
        self.held.map(|i| self.tools[i].kind)
    }

    /// The flange in the world.
    pub fn flange(&self) -> Isometry3<f32> {
        self.panda.flange(&self.q)
    }

    /// The fingertip (tool) frame in the world.
    pub fn fingertip(&self) -> Isometry3<f32> {
        self.panda.fingertip(&self.q)
    }

    /// The robot's state as a camera frame records it: the flange, the gripper's opening, the held tool.
    pub fn snapshot(&self) -> robocook_core::frame::RobotSnapshot {
        robocook_core::frame::RobotSnapshot { ee_pose: self.flange(), gripper_width_m: self.width, tool: self.held() }
    }

    /// Where a tool's frame is now.
    pub fn tool_pose(&self, kind: ToolKind) -> Isometry3<f32> {
        self.tools[kind.index()].world_from_tool
    }

    /// A tool's velocity at the world point `p` and its angular velocity (the motion of the last arm step).
    pub fn tool_velocity_at(&self, kind: ToolKind, p: Vector3<f32>) -> (Vector3<f32>, Vector3<f32>) {
        let Some(body) = self.tools[kind.index()].parts.first().and_then(|&h| self.world.bodies.get(h)) else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        let (v, w) = (body.velocity_at_point(Vector::new(p.x, p.y, p.z)), body.angvel());
        (Vector3::new(v.x, v.y, v.z), Vector3::new(w.x, w.y, w.z))
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Moves the arm to configuration `q` with the gripper `width` apart over `dt` seconds: the links and the held
    /// tool become kinematic targets, and the world steps, so the bodies carry the velocity of the motion. Refused,
    /// with the cell unchanged, for a configuration out of the joint limits, a joint faster than its velocity limit,
    /// a width out of the gripper's range (a held tool sets it), or a `dt` that is not positive.
    pub fn move_arm(&mut self, q: [f32; DOF], width: f32, dt: f32) -> Result<(), SimError> {
        let bad = |reason: String| SimError::BadInput { what: "arm motion", reason };
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(bad(format!("dt must be positive, got {dt}")));
        }
        if !q.iter().all(|v| v.is_finite()) || !self.panda.within_limits(&q) {
            return Err(bad(format!("configuration {q:?} is outside the joint limits")));
        }
        for (i, j) in self.panda.joints.iter().enumerate() {
            let speed = ((q[i] - self.q[i]) / dt).abs() as f64;
            if speed > j.velocity * 1.0001 {
                return Err(bad(format!("{} would turn at {speed:.3} rad/s, over its limit {}", j.name, j.velocity)));
            }
        }
        if !(0.0..=OPEN_WIDTH_M).contains(&width) {
            return Err(bad(format!("gripper width {width} m is outside 0..{OPEN_WIDTH_M}")));
        }
        if let Some(i) = self.held
            && self.tools[i].kind.category() != ToolCategory::Gripper
            && (width - self.width).abs() > 1e-6
        {
            return Err(bad(format!(
                "the gripper holds {}: its width stays {}",
                self.tools[i].kind.name(),
                self.width
            )));
        }
        self.q = q;
        self.width = width;
        self.place(dt);
        Ok(())
    }

    /// Moves the flange to `target` (through the inverse kinematics, from the current configuration) over `dt`
    /// seconds, the gripper unchanged. Unreachable targets and too fast motions are refused with the cell unchanged.
    pub fn move_flange(&mut self, target: &Isometry3<f32>, dt: f32) -> Result<(), SimError> {
        let q = self.panda.inverse_kinematics(target, &self.q)?;
        self.move_arm(q, self.width, dt)
    }

    /// Moves the arm to configuration `q` in at least `min_steps` steps of `dt`, and in as many more as the joints'
    /// velocity limits need, interpolating in joint space; `each` sees the cell after every step. Returns the steps
    /// taken. A configuration out of the limits is refused with the cell unchanged.
    pub fn move_to_paced(
        &mut self,
        q: [f32; DOF],
        dt: f32,
        min_steps: usize,
        mut each: impl FnMut(&RigidCell),
    ) -> Result<usize, SimError> {
        if !self.panda.within_limits(&q) || !(dt > 0.0) {
            return Err(SimError::BadInput {
                what: "arm motion",
                reason: format!("configuration {q:?} out of the joint limits, or dt {dt} not positive"),
            });
        }
        let q0 = self.q;
        let ratio = self
            .panda
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| ((q[i] - q0[i]).abs() as f64 / (0.95 * j.velocity * dt as f64)) as f32)
            .fold(0.0, f32::max);
        let n = (ratio.ceil() as usize).max(min_steps).max(1);
        for k in 1..=n {
            let s = k as f32 / n as f32;
            let qk: [f32; DOF] = std::array::from_fn(|i| q0[i] + (q[i] - q0[i]) * s);
            self.move_arm(qk, self.width, dt)?;
            each(self);
        }
        Ok(n)
    }

    /// [`RigidCell::move_to_paced`] to the configuration that puts the flange at `target` (inverse kinematics from
    /// the current configuration). An unreachable target is refused with the cell unchanged.
    pub fn move_flange_paced(
        &mut self,
        target: &Isometry3<f32>,
        dt: f32,
        each: impl FnMut(&RigidCell),
    ) -> Result<usize, SimError> {
        let q = self.panda.inverse_kinematics(target, &self.q)?;
        self.move_to_paced(q, dt, 1, each)
    }

    /// Moves the flange in a straight line to `target` at `speed` m/s (the rotation turning evenly on the way), in
    /// steps of `dt` seconds, each through the inverse kinematics from the last configuration; `each` sees the cell
    /// after every step. On an unreachable waypoint or a joint too fast the motion stops there with an error: the
    /// cell is left at the last reachable step.
    pub fn move_flange_along(
        &mut self,
        target: &Isometry3<f32>,
        speed: f32,
        dt: f32,
        mut each: impl FnMut(&RigidCell),
    ) -> Result<(), SimError> {
        if !(speed > 0.0 && speed.is_finite() && dt > 0.0 && dt.is_finite()) {
            return Err(SimError::BadInput {
                what: "arm motion",
                reason: format!("speed {speed} m/s and dt {dt} s must be positive"),
            });
        }
        let start = self.flange();
        let dist = (target.translation.vector - start.translation.vector).norm();
        // rotation paced at 1 rad per 0.1 m of travel at most
        let turn = start.rotation.angle_to(&target.rotation) * 0.1;
        let n = ((dist.max(turn) / (speed * dt)).ceil() as usize).max(1);
        for k in 1..=n {
            let s = k as f32 / n as f32;
            let p = start.translation.vector.lerp(&target.translation.vector, s);
            let r = start.rotation.slerp(&target.rotation, s);
            self.move_flange_paced(&Isometry3::from_parts(Translation3::from(p), r), dt, &mut each)?;
        }
        Ok(())
    }

    /// Whether arm motions only move the arm's configuration and the held tool's frame (on), the rapier world's
    /// bodies placed once when the motion is over ([`RigidCell::sync_world`]) rather than stepped at every step:
    /// the kinematic cell's mode, where no dough feels the bodies and the world's stepping was most of a motion's
    /// cost. While on, the world's bodies (what [`RigidCell::boundaries`], [`RigidCell::meshes`] and
    /// [`RigidCell::tool_velocity_at`] read) stand where the last sync left them. Turning it off syncs them.
    pub fn defer_world(&mut self, on: bool) {
        self.defer_world = on;
        if !on {
            self.sync_world();
        }
    }

    /// Places the rapier world's bodies at the arm's configuration at once, at rest, if a deferred motion
    /// ([`RigidCell::defer_world`]) left them behind.
    pub fn sync_world(&mut self) {
        if self.world_stale {
            self.place(0.0);
        }
    }

    /// Sets every body's next pose from the arm's configuration and steps the world by `dt` (0: place at once).
    fn place(&mut self, dt: f32) {
        if let Some(i) = self.held {
            self.tools[i].world_from_tool = self.panda.fingertip(&self.q);
        }
        self.turn_hooked_lid();
        if self.defer_world && dt > 0.0 {
            self.time += dt as f64;
            self.world_stale = true;
            return;
        }
        self.world_stale = false;
        let poses = self.panda.link_poses(&self.q, self.width);
        let mut targets: Vec<(RigidBodyHandle, Isometry3<f32>)> = self.links.iter().copied().zip(poses).collect();
        for t in &self.tools {
            let spec = tool_spec(t.kind);
            let width = if Some(t.kind) == self.held() && t.kind.category() == ToolCategory::Gripper {
                self.width
            } else {
                spec.hold_width_m
            };
            for (part, &h) in spec.parts.iter().zip(&t.parts) {
                targets.push((h, t.world_from_tool * part.tool_from_part(width)));
            }
        }
        if let Some(mold) = &self.mold {
            let spec = robocook_core::tool::mold_spec();
            targets.push((mold.base, spec.world_from_mold));
            targets.push((mold.lid, Self::world_from_lid(mold.angle)));
        }
        for (h, p) in targets {
            if let Some(b) = self.world.bodies.get_mut(h) {
                if dt > 0.0 {
                    b.set_next_kinematic_position(to_pose(&p));
                } else {
                    b.set_position(to_pose(&p), true);
                }
            }
        }
        if dt > 0.0 {
            self.world.integration_parameters.dt = dt;
            self.world.step();
            self.time += dt as f64;
        } else {
            self.world.step(); // propagate the poses to the colliders, at rest
            for (_, b) in self.world.bodies.iter_mut() {
                b.set_linvel(Vector::ZERO, false);
                b.set_angvel(Vector::ZERO, false);
            }
        }
    }

    /// The hooked lid follows the held hook's grip point about its hinge.
    fn turn_hooked_lid(&mut self) {
        if let Some(mold) = &mut self.mold
            && mold.hooked
            && let Some(i) = self.held
        {
            let grip = self.tools[i].world_from_tool * Point3::from(Vector3::from(HOOK_GRIP_IN_TOOL));
            // unwrapped onto [0, 2 pi) from open, then within the hinge's half turn
            let a = Self::lid_angle_for(&grip).rem_euclid(std::f32::consts::TAU);
            mold.angle = if a > 1.5 * std::f32::consts::PI { 0.0 } else { a.min(std::f32::consts::PI) };
        }
    }

    /// Puts the dumpling mold on the table at [`robocook_core::tool::mold_spec`]'s pose, open; a no-op when it is
    /// there already. The dough feels its halves as it feels the tools, and the cameras see them.
    pub fn place_mold(&mut self) -> Result<(), SimError> {
        if self.mold.is_some() {
            return Ok(());
        }
        let spec = robocook_core::tool::mold_spec();
        let mut body = |mesh: &robocook_core::mesh::TriMeshData, name: &str| -> Result<RigidBodyHandle, SimError> {
            let handle = self.world.bodies.insert(kinematic_at(&spec.world_from_mold));
            let vertices: Vec<Vector> = mesh.vertices.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
            let collider = ColliderBuilder::trimesh_with_flags(
                vertices,
                mesh.indices.clone(),
                TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
            )
            .map_err(|e| SimError::Asset { what: "mold mesh", reason: format!("{name}: {e}") })?;
            self.world.colliders.insert_with_parent(collider.density(0.0), handle, &mut self.world.bodies);
            Ok(handle)
        };
        let base = body(&spec.base_half, "base")?;
        let lid = body(&spec.lid_half, "lid")?;
        self.mold = Some(Mold { base, lid, angle: 0.0, hooked: false });
        self.place(0.0);
        Ok(())
    }

    /// The mold's lid's turn from open (0) towards closed (pi), rad; `None` without a mold.
    pub fn mold_angle(&self) -> Option<f32> {
        self.mold.map(|m| m.angle)
    }

    /// Whether the held hook has the mold's handle.
    pub fn mold_hooked(&self) -> bool {
        self.mold.is_some_and(|m| m.hooked)
    }

    /// The mold's lid in the world turned by `angle` from open: about the hinge, the mold's x axis at the rims' top.
    pub fn world_from_lid(angle: f32) -> Isometry3<f32> {
        let spec = robocook_core::tool::mold_spec();
        let hinge = Translation3::new(0.0, 0.0, spec.hinge_z_m);
        let turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle);
        spec.world_from_mold * hinge * Isometry3::from_parts(Translation3::identity(), turn) * hinge.inverse()
    }

    /// Where the mold's handle's grip point is in the world, the lid turned by `angle`.
    pub fn handle_at(angle: f32) -> Point3<f32> {
        Self::world_from_lid(angle) * robocook_core::tool::mold_spec().handle_in_mold
    }

    /// The held hook's grip point ([`HOOK_GRIP_IN_TOOL`]) in the world; `None` unless the hook is held.
    pub fn hook_grip(&self) -> Option<Point3<f32>> {
        (self.held() == Some(ToolKind::Hook)).then(|| self.fingertip() * Point3::from(Vector3::from(HOOK_GRIP_IN_TOOL)))
    }

    /// Catches the mold's handle with the held hook: from now on the lid turns about its hinge with the hook, to
    /// the angle that keeps the handle on the hook's grip point. Refused, with the cell unchanged, without a mold,
    /// without the hook held, or with the hook's grip point more than [`HOOK_TOLERANCE_M`] from the handle.
    pub fn hook_mold(&mut self) -> Result<(), SimError> {
        let bad = |reason: String| SimError::BadInput { what: "hook", reason };
        let Some(mold) = self.mold else { return Err(SimError::NoMold { doing: "hook" }) };
        let Some(grip) = self.hook_grip() else {
            return Err(match self.held() {
                Some(held) => SimError::WrongTool { doing: "hook", held, wants: "the hook" },
                None => SimError::NoToolHeld { doing: "hook", wants: "the hook" },
            });
        };
        let handle = Self::handle_at(mold.angle);
        let off = (grip - handle).norm();
        if off > HOOK_TOLERANCE_M {
            return Err(bad(format!("the hook is {off:.4} m from the mold's handle (at most {HOOK_TOLERANCE_M})")));
        }
        self.mold = Some(Mold { hooked: true, ..mold });
        Ok(())
    }

    /// Lets go of the mold's handle; the lid stays as it is.
    pub fn unhook_mold(&mut self) {
        if let Some(m) = &mut self.mold {
            m.hooked = false;
        }
    }

    /// The lid's angle that puts its handle nearest the hook's grip point `grip`: the grip's angle about the hinge
    /// in the mold's (y, z) plane less the handle's own when open.
    fn lid_angle_for(grip: &Point3<f32>) -> f32 {
        let spec = robocook_core::tool::mold_spec();
        let local = spec.world_from_mold.inverse() * grip;
        let (y, z) = (local.y, local.z - spec.hinge_z_m);
        let h = spec.handle_in_mold;
        let open = (h.z - spec.hinge_z_m).atan2(h.y);
        z.atan2(y) - open
    }

    /// The tool whose connector the fingertip frame is on, if any.
    fn tool_at_fingertip(&self) -> Option<usize> {
        let tip = self.fingertip();
        self.tools.iter().position(|t| {
            (t.world_from_tool.translation.vector - tip.translation.vector).norm() < GRASP_TOLERANCE_M
                && t.world_from_tool.rotation.angle_to(&tip.rotation) < GRASP_TOLERANCE_RAD
        })
    }

    /// Closes the fingers on the connector of the tool they are at: the tool is held from now on. Refused, with
    /// the cell unchanged, when a tool is already held, the gripper is not open wider than the tool's connector, or
    /// no tool's connector is at the fingertip.
    pub fn grasp(&mut self) -> Result<ToolKind, SimError> {
        let bad = |reason: String| SimError::BadInput { what: "grasp", reason };
        if let Some(held) = self.held() {
            return Err(SimError::AlreadyHolding { doing: "grasp", held });
        }
        let Some(i) = self.tool_at_fingertip() else {
            let p = self.fingertip().translation.vector;
            return Err(bad(format!("no tool's connector at the fingertip ({:.3}, {:.3}, {:.3})", p.x, p.y, p.z)));
        };
        let spec = tool_spec(self.tools[i].kind);
        if self.width < spec.hold_width_m {
            return Err(bad(format!(
                "the gripper is open {} m, narrower than {}'s connector",
                self.width,
                spec.kind.name()
            )));
        }
        self.held = Some(i);
        self.width = spec.hold_width_m;
        self.place(0.0);
        Ok(spec.kind)
    }

    /// Opens the fingers and leaves the held tool in its rack slot. Refused, with the cell unchanged, when nothing
    /// is held or the tool is not at its slot (it would fall).
    pub fn release(&mut self) -> Result<ToolKind, SimError> {
        let bad = |reason: String| SimError::BadInput { what: "release", reason };
        let Some(i) = self.held else {
            return Err(SimError::NoToolHeld { doing: "release", wants: "the tool to release" });
        };
        if self.mold_hooked() {
            return Err(bad("the hook still has the mold's handle".into()));
        }
        let spec = tool_spec(self.tools[i].kind);
        let tip = self.fingertip();
        let off = (tip.translation.vector - spec.rack_pose.translation.vector).norm();
        if off > GRASP_TOLERANCE_M || tip.rotation.angle_to(&spec.rack_pose.rotation) > GRASP_TOLERANCE_RAD {
            return Err(bad(format!("{} is {off:.3} m from its rack slot: it would fall", spec.kind.name())));
        }
        self.tools[i].world_from_tool = spec.rack_pose;
        self.held = None;
        self.spin = None;
        self.width = OPEN_WIDTH_M;
        self.place(0.0);
        Ok(spec.kind)
    }

    /// Lets the held tool's surface turn, on top of the tool's own motion, at `angular_velocity` (world, rad/s) about
    /// the axis through `axis_point` (tool frame): a rolling pin turning freely on its handle. `None` stops it. The
    /// tool's pose does not change (its mesh is round about the axis); only the velocity its boundaries carry does.
    /// Dropped when the tool is released.
    pub fn spin_held(&mut self, spin: Option<(Point3<f32>, Vector3<f32>)>) {
        self.spin = spin.map(|(axis_point, angular_velocity)| Spin { axis_point, angular_velocity });
    }

    /// Every collider of the arm and the tools whose bounding box meets the box `lo..hi` (the dough's grid), as a
    /// moving boundary: its shape, its pose, its body's velocity (with the held tool's spin, if any).
    pub fn boundaries(&self, lo: Vector3<f32>, hi: Vector3<f32>) -> Vec<RigidBoundary> {
        let held_parts: &[RigidBodyHandle] = self.held.map_or(&[], |i| &self.tools[i].parts);
        let spin = self.held.zip(self.spin).map(|(i, s)| (self.tools[i].world_from_tool * s.axis_point, s));
        let mut out = Vec::new();
        for (_, c) in self.world.colliders.iter() {
            let Some(handle) = c.parent() else { continue };
            let Some(body) = self.world.bodies.get(handle) else { continue };
            let a = c.compute_aabb();
            if (0..3).any(|k| a.maxs[k] < lo[k] || a.mins[k] > hi[k]) {
                continue;
            }
            let pose = *c.position();
            let v = body.velocity_at_point(pose.translation);
            let w = body.angvel();
            let mut b = RigidBoundary::new(c.shared_shape().clone(), pose);
            b.linear_velocity = Vector3::new(v.x, v.y, v.z);
            b.angular_velocity = Vector3::new(w.x, w.y, w.z);
            if self.mold.is_some_and(|m| m.base == handle || m.lid == handle) {
                b.top = Some(Vector3::z());
            }
            let held_part = held_parts.contains(&handle);
            if held_part && self.held().and_then(robocook_core::tool::spatula_blade).is_some() {
                b.friction = Some(SPATULA_FRICTION);
            }
            if let Some((axis, s)) = spin.filter(|_| held_part) {
                // the axis moves with the body; the surface turns about it at the body's rate plus the spin
                let va = body.velocity_at_point(Vector::new(axis.x, axis.y, axis.z));
                let total = b.angular_velocity + s.angular_velocity;
                let o = Point3::new(pose.translation.x, pose.translation.y, pose.translation.z);
                b.linear_velocity = Vector3::new(va.x, va.y, va.z) + total.cross(&(o - axis));
                b.angular_velocity = total;
            }
            out.push(b);
        }
        out
    }

    /// The arm (light grey-blue) and the tools (green) as meshes for the cameras.
    pub fn meshes(&self) -> Vec<Painted> {
        let arm: Vec<RigidBodyHandle> = self.links.clone();
        let mut out = Vec::new();
        for (_, c) in self.world.colliders.iter() {
            let Some(parent) = c.parent() else { continue };
            let color = if arm.contains(&parent) { colors::ARM } else { colors::TOOL };
            if let Some(mesh) = body_mesh(&RigidBoundary::new(c.shared_shape().clone(), *c.position())) {
                out.push(Painted { mesh, color });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_links_stand_where_the_kinematics_puts_them() {
        let cell = RigidCell::new().unwrap();
        let want = cell.panda.collision_poses(&READY, OPEN_WIDTH_M);
        let hand = cell.links[9];
        let got: Vec<Isometry3<f32>> = cell
            .world
            .colliders
            .iter()
            .filter(|(_, c)| c.parent() == Some(hand))
            .map(|(_, c)| from_pose(c.position()))
            .collect();
        let hand_want: Vec<&Isometry3<f32>> = want.iter().filter(|(i, _, _)| *i == 9).map(|(_, p, _)| p).collect();
        assert_eq!(got.len(), hand_want.len());
        for (g, w) in got.iter().zip(hand_want) {
            assert!((g.translation.vector - w.translation.vector).norm() < 1e-4, "{g} vs {w}");
        }
        assert_eq!(cell.held(), None);
        assert_eq!(cell.tools.len(), 15);
    }

    /// The flange pose that puts the fingertip frame at `world_from_tool`.
    fn flange_for(tool: &Isometry3<f32>) -> Isometry3<f32> {
        tool * robocook_core::tool::ee_from_tool().inverse()
    }

    fn above(p: &Isometry3<f32>, dz: f32) -> Isometry3<f32> {
        Isometry3::from_parts(Translation3::from(p.translation.vector + Vector3::new(0.0, 0.0, dz)), p.rotation)
    }

    #[test]
    fn a_tool_is_fetched_from_its_slot_carried_and_put_back() {
        let mut cell = RigidCell::new().unwrap();
        let kind = ToolKind::PressSquare;
        let slot = tool_spec(kind).rack_pose;
        let (speed, dt) = (0.2, 0.01);
        cell.move_flange_along(&above(&flange_for(&slot), 0.1), speed, dt, |_| ()).unwrap();
        cell.move_flange_along(&flange_for(&slot), speed, dt, |_| ()).unwrap();
        assert_eq!(cell.grasp().unwrap(), kind);
        assert_eq!(cell.held(), Some(kind));
        assert!((cell.gripper_width() - tool_spec(kind).hold_width_m).abs() < 1e-6);
        // carried over the dough: the tool follows the fingertip
        let over = Isometry3::from_parts(Translation3::new(0.39, -0.06, 0.25), slot.rotation);
        cell.move_flange_along(&above(&flange_for(&slot), 0.1), speed, dt, |_| ()).unwrap();
        cell.move_flange_along(&flange_for(&over), speed, dt, |_| ()).unwrap();
        let t = cell.tool_pose(kind);
        assert!((t.translation.vector - over.translation.vector).norm() < 2e-4, "{}", t.translation.vector);
        // another tool cannot be taken, and this one cannot be left here
        assert!(matches!(cell.grasp(), Err(SimError::AlreadyHolding { held, .. }) if held == kind));
        assert!(matches!(cell.release(), Err(SimError::BadInput { what: "release", .. })), "not at its slot");
        assert_eq!(cell.held(), Some(kind));
        // back to its slot and released there
        cell.move_flange_along(&above(&flange_for(&slot), 0.1), speed, dt, |_| ()).unwrap();
        cell.move_flange_along(&flange_for(&slot), speed, dt, |_| ()).unwrap();
        assert_eq!(cell.release().unwrap(), kind);
        assert_eq!(cell.held(), None);
        assert_eq!(cell.tool_pose(kind), slot);
        assert!(matches!(cell.release(), Err(SimError::NoToolHeld { .. })));
    }

    #[test]
    fn refused_motions_leave_the_cell_as_it_was() {
        let mut cell = RigidCell::new().unwrap();
        let q0 = cell.configuration();
        let mut fast = q0;
        fast[0] += 0.5;
        let motion = |r: Result<(), SimError>| matches!(r, Err(SimError::BadInput { what: "arm motion", .. }));
        assert!(motion(cell.move_arm(fast, OPEN_WIDTH_M, 0.01)), "50 rad/s");
        let mut out = q0;
        out[3] = 0.5; // joint 4 must stay negative
        assert!(motion(cell.move_arm(out, OPEN_WIDTH_M, 10.0)));
        assert!(motion(cell.move_arm(q0, 0.2, 0.01)), "wider than the gripper");
        assert!(matches!(
            cell.move_flange(&Isometry3::translation(2.0, 0.0, 0.5), 1.0),
            Err(SimError::Unreachable { .. })
        ));
        assert!(
            matches!(cell.grasp(), Err(SimError::BadInput { what: "grasp", .. })),
            "no tool at the fingertip in the ready pose"
        );
        assert_eq!(cell.configuration(), q0);
        assert_eq!(cell.held(), None);
    }

    #[test]
    fn the_dough_sees_a_held_tool_moving_down_and_the_cameras_see_the_arm() {
        let mut cell = RigidCell::new().unwrap();
        let kind = ToolKind::PressSquare;
        let slot = tool_spec(kind).rack_pose;
        cell.move_flange_along(&flange_for(&slot), 0.3, 0.01, |_| ()).unwrap();
        cell.grasp().unwrap();
        let over = Isometry3::from_parts(Translation3::new(0.39, -0.06, 0.12), slot.rotation);
        cell.move_flange_along(&flange_for(&over), 0.3, 0.01, |_| ()).unwrap();
        cell.move_flange_along(&above(&flange_for(&over), -0.01), 0.05, 0.01, |_| ()).unwrap();
        let (lo, hi) = (Vector3::new(0.29, -0.16, -0.01), Vector3::new(0.49, 0.04, 0.09));
        let near = cell.boundaries(lo, hi);
        assert!(!near.is_empty(), "the press is over the dough");
        assert!(near.iter().all(|b| b.linear_velocity.z < -0.04 && b.linear_velocity.z > -0.06), "{near:?}");
        let meshes = cell.meshes();
        assert!(meshes.iter().any(|m| m.color == colors::ARM) && meshes.iter().any(|m| m.color == colors::TOOL));
    }

    #[test]
    fn a_deferred_world_ends_where_a_stepped_one_does() {
        let kind = ToolKind::GripperSymRod;
        let slot = tool_spec(kind).rack_pose;
        let over = Isometry3::from_parts(Translation3::new(0.39, -0.06, 0.12), slot.rotation);
        let run = |defer: bool| {
            let mut cell = RigidCell::new().unwrap();
            cell.defer_world(defer);
            cell.move_flange_along(&flange_for(&slot), 0.3, 0.01, |_| ()).unwrap();
            cell.grasp().unwrap();
            let mut seen = Vec::new();
            cell.move_flange_along(&flange_for(&over), 0.3, 0.01, |c| seen.push(c.snapshot())).unwrap();
            cell.move_arm(cell.configuration(), 0.03, 0.01).unwrap();
            (cell, seen)
        };
        let (stepped, seen_stepped) = run(false);
        let (mut deferred, seen_deferred) = run(true);
        assert_eq!(seen_stepped, seen_deferred, "the arm and tool pass the same poses");
        assert_eq!(stepped.configuration(), deferred.configuration());
        assert_eq!(stepped.tool_pose(kind), deferred.tool_pose(kind));
        assert_eq!(stepped.time(), deferred.time());
        let poses = |c: &RigidCell| c.world.colliders.iter().map(|(_, c)| *c.position()).collect::<Vec<_>>();
        assert!(poses(&stepped) != poses(&deferred), "the deferred world lags until it is synced");
        deferred.sync_world();
        for (a, b) in poses(&stepped).iter().zip(poses(&deferred)) {
            assert!((a.translation - b.translation).length() < 1e-6, "{a:?} vs {b:?}");
        }
        let (lo, hi) = (Vector3::new(0.29, -0.16, -0.01), Vector3::new(0.49, 0.04, 0.2));
        let near = deferred.boundaries(lo, hi);
        assert!(!near.is_empty(), "the gripper is over the dough");
        // rapier leaves a few micrometres a second on a kinematic body placed at once
        assert!(near.iter().all(|b| b.linear_velocity.norm() < 1e-4), "a synced world is at rest");
    }
}
