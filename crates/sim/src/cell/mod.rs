//! The simulated cell: the rigid world (arm, tools, table; [`crate::rigid`]), the dough (MPM; [`crate::mpm`]) and the
//! four cameras ([`crate::camera`]) together. The arm moves through the inverse kinematics; while the arm or its tool
//! is over the dough's grid, every MPM substep takes the rapier colliders there as its moving boundaries, so the
//! dough feels the real tool meshes at the speed the arm moves them.
//!
//! The actions, as the reference parameterises them, each with 15 keyframes of the dough, one file per family:
//! `press.rs` (presses and punches `{x, y, z(, theta)}`: an offset from the dough's centre, the tip ending `z` above
//! the dough's lowest point), `grip.rs` (grippers `{r, theta, d}`), `roll.rs` (rollers `{x, y, z, theta}`), `cut.rs`
//! (the
//! knife and the circle cutter `{x, y}`, and clearing the scraps), `push.rs` (the pusher `{x, y}`), `carry.rs` (the
//! spatulas `{x, y}`), `mold.rs` (the hook closing the dumpling mold, and the filling); `perturb.rs` changes the dough
//! between actions, and `limits.rs` says what an action may be. The tool is fetched from the rack first and put back
//! after ([`SimCell::fetch`], [`SimCell::put_back`]).
use crate::arm::DOF;
use crate::camera::{DepthSensor, Painted, Rig, View, colors};
use crate::rigid::RigidCell;
use crate::surface::dough_surface;
use crate::{Blade, BladeShape, Material, Mpm, SimError, scene};
use nalgebra::{Isometry3, Translation3, Vector3};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, RobotSnapshot};
use robocook_core::tool::{DoughExtent, ToolCategory, ee_from_tool, spatula_blade, tool_spec};

mod carry;
mod config;
mod cut;
mod grip;
mod limits;
mod mold;
mod perturb;
mod press;
mod push;
mod roll;

pub use config::*;
pub use cut::*;
pub use limits::*;
pub use mold::*;
pub use perturb::*;
pub use push::*;

/// Keyframes recorded per action (the reference's 15).
pub const KEYFRAMES: usize = 15;

/// The dough at one instant of an action.
#[derive(Clone, Debug)]
pub struct Keyframe {
    /// Simulated time, s.
    pub time_s: f64,
    /// The flange in the world.
    pub ee_pose: Isometry3<f32>,
    /// Gripper opening, m.
    pub gripper_width_m: f32,
    /// The MPM particles.
    pub particles: Vec<Vector3<f32>>,
}

/// What an action did.
#[derive(Clone, Debug)]
pub struct ActionRecord {
    /// The tool.
    pub tool: ToolKind,
    /// Its parameters, as given.
    pub params: Vec<f32>,
    /// [`KEYFRAMES`] keyframes from the start of the press to its end.
    pub keyframes: Vec<Keyframe>,
    /// MPM substeps run.
    pub substeps: usize,
}

/// The simulated cell. Its parts are read through [`SimCell::rigid`], [`SimCell::dough`] and [`SimCell::rig`] and
/// changed only through its own methods, so that what it remembers (the last cut, the frame count) stays true.
pub struct SimCell {
    /// Arm, tools, table.
    rigid: RigidCell,
    /// The dough.
    dough: Mpm,
    /// The cameras.
    rig: Rig,
    frames: u64,
    /// Seed of the particles and the camera noise.
    seed: u64,
    /// Which parameters the actions accept.
    limits: ActionLimits,
    /// Where the last cut went, until its scraps are cleared ([`SimCell::clear_scraps`]).
    last_cut: Option<CutMark>,
    /// How the actions are carried out.
    config: CellConfig,
    /// Whether actions only move the arm and its tool, the dough left as it is ([`SimCell::set_kinematic`]).
    kinematic: bool,
}

/// The step of a motion in or near the dough in kinematic mode ([`SimCell::set_kinematic`]), s: 0.1 mm at the press
/// speed, 0.2 mm of finger gap at the gripper's, fine enough that keyframes picked by equal travel fall where a
/// simulated action's do.
pub const KINEMATIC_DT_S: f32 = 0.002;

/// Which action parameters a [`SimCell`] accepts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ActionLimits {
    /// The tool's action space for the dough as it is ([`check_params`]): what a planner may propose. The default.
    #[default]
    Planner,
    /// What the arm and the tool can do ([`check_robot_limits`]): e.g. recorded actions of the real robot, which
    /// closed grippers fully (d = 0) and opened them wider than the planner's bound.
    Robot,
}

impl SimCell {
    /// A cell with the real initial block of `material` on a grid of `dx` (particles sampled from `seed`), the arm
    /// ready, every tool on the rack, and the four corner cameras at `camera_size`. Refused: `dx` outside
    /// [`DX_RANGE_M`] (finer runs out of memory and time, coarser has under 3 cells across the tools), a camera side
    /// outside [`CAMERA_SIDE_RANGE`].
    pub fn new(material: Material, dx: f32, seed: u64, camera_size: (u32, u32)) -> Result<Self, SimError> {
        check_dx(dx)?;
        Self::with_dough(scene::dough_block(material, dx, seed)?, seed, camera_size)
    }

    /// A cell around the given dough (e.g. [`scene::dough_from_cloud`] of a real initial state), otherwise as
    /// [`SimCell::new`], with the same checks of the grid spacing and the camera size.
    pub fn with_dough(mut dough: Mpm, seed: u64, camera_size: (u32, u32)) -> Result<Self, SimError> {
        check_dx(dough.grid().dx)?;
        let (w, h) = camera_size;
        if !CAMERA_SIDE_RANGE.contains(&w) || !CAMERA_SIDE_RANGE.contains(&h) {
            let side = if CAMERA_SIDE_RANGE.contains(&w) { h } else { w };
            return Err(SimError::SettingOutOfRange {
                what: "camera side (px)",
                value: side as f32,
                lo: *CAMERA_SIDE_RANGE.start() as f32,
                hi: *CAMERA_SIDE_RANGE.end() as f32,
            });
        }
        dough.bodies.clear();
        Ok(Self {
            rigid: RigidCell::new()?,
            dough,
            rig: Rig::corners(w, h),
            frames: 0,
            seed,
            limits: ActionLimits::Planner,
            last_cut: None,
            config: CellConfig::default(),
            kinematic: false,
        })
    }

    /// The cell carrying its actions out as `config` says (validated: [`CellConfig::validate`]).
    pub fn with_config(mut self, config: CellConfig) -> Result<Self, SimError> {
        config.validate()?;
        self.config = config;
        self.hold_table_plane(config.table.holds_plane);
        Ok(self)
    }

    /// How the cell carries its actions out.
    pub fn config(&self) -> &CellConfig {
        &self.config
    }

    /// The arm, the tools and the table.
    pub fn rigid(&self) -> &RigidCell {
        &self.rigid
    }

    /// The dough (and the filling).
    pub fn dough(&self) -> &Mpm {
        &self.dough
    }

    /// The cameras.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The seed of the particles and the camera noise.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Which parameters the actions accept.
    pub fn limits(&self) -> ActionLimits {
        self.limits
    }

    /// Sets which parameters the actions accept.
    pub fn set_limits(&mut self, limits: ActionLimits) {
        self.limits = limits;
    }

    /// Puts the dumpling mold on the table, open ([`RigidCell::place_mold`]; a no-op when it is there).
    pub fn place_mold(&mut self) -> Result<(), SimError> {
        self.rigid.place_mold()
    }

    /// The dough replaced by particles at `positions` ([`Mpm::reshape`]: undeformed, at rest; a filling goes). A cut's
    /// scraps are no longer known ([`SimCell::clear_scraps`] is refused until the next cut).
    pub fn reshape_dough(&mut self, positions: Vec<Vector3<f32>>) -> Result<(), SimError> {
        self.dough.reshape(positions)?;
        self.last_cut = None;
        Ok(())
    }

    /// Whether actions only move the arm and its tool (on), the dough never simulated and left where it is, at the
    /// step [`KINEMATIC_DT_S`] rather than the MPM substep: the tool's motion a learned model takes
    /// for an action it has not seen done, at a small part of a simulated action's cost. The motion is the same as
    /// in a simulated action (it is placed from the dough as it stands); only the learned tools' families (presses,
    /// punches, grippers, rollers) are allowed: the others' motions depend on how the dough moves.
    pub fn set_kinematic(&mut self, on: bool) {
        self.kinematic = on;
        self.rigid.defer_world(on);
    }

    /// In kinematic mode, the arm put straight at configuration `q` (its gripper width kept), the tool it holds
    /// with it: the same start for every action planned from one cell, so that its motions do not depend on the
    /// ones before. Refused outside kinematic mode (the dough would see the arm jump) and for a configuration out
    /// of the joint limits.
    pub fn put_arm(&mut self, q: [f32; DOF]) -> Result<(), SimError> {
        if !self.kinematic {
            return Err(SimError::BadInput {
                what: "arm placement",
                reason: "only in kinematic mode: a simulated arm moves at its joints' speeds".into(),
            });
        }
        // a step long enough for any jump to stay within the joints' speed limits
        self.rigid.move_arm(q, self.rigid.gripper_width(), 1e4)
    }

    /// Whether actions only move the arm and its tool ([`SimCell::set_kinematic`]).
    pub fn is_kinematic(&self) -> bool {
        self.kinematic
    }

    /// The step of a motion in or near the dough: the MPM substep, or in kinematic mode [`KINEMATIC_DT_S`].
    fn motion_dt(&self) -> f32 {
        if self.kinematic { KINEMATIC_DT_S } else { self.dough.params.dt }
    }

    /// Whether the table holds the grid nodes on its plane ([`crate::Table::holds_plane`]: the fix of the dough's
    /// packing under the tools, off by default until the shipped material and plans are made with it).
    pub fn hold_table_plane(&mut self, on: bool) {
        if let Some(t) = &mut self.dough.table {
            t.holds_plane = on;
        }
    }

    /// Removes the dough's particles for which `gone` holds ([`Mpm::remove_dough`]); returns how many went.
    pub fn remove_dough(&mut self, gone: impl FnMut(&Vector3<f32>) -> bool) -> Result<usize, SimError> {
        self.dough.remove_dough(gone)
    }

    /// The robot's state as a frame records it.
    pub fn robot(&self) -> RobotSnapshot {
        self.rigid.snapshot()
    }

    /// What the cameras see now: the dough, the arm, the tools, with the D415 sensor model (a fresh seed each frame).
    pub fn observe(&mut self) -> CameraFrame {
        self.rigid.sync_world();
        let frame = frame_of(&self.rig, &self.rigid, &self.dough, self.seed, self.frames);
        self.frames += 1;
        frame
    }

    /// The dough's extent that the action bounds refer to (between the 0.5th and 99.5th percentiles of its particles
    /// along each axis), its centre (mean of the particles) and lowest point: the dough's particles alone, the
    /// filling left out. The lowest point is no lower than the table: pressed, particles sink up to a grid cell into
    /// it (the table is a boundary of the grid's nodes), and the tools' heights over the dough's bottom would follow
    /// them down (ten rolls took a sheet's middle down to the table, tearing it).
    pub fn dough_extent(&self) -> (DoughExtent, Vector3<f32>, f32) {
        let x = self.dough.dough_positions();
        let n = x.len().max(1) as f32;
        let centre = x.iter().sum::<Vector3<f32>>() / n;
        let lo = x.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
        // the extent between the 0.5th and the 99.5th percentiles along each axis: a crumb or a spike of a few
        // particles does not move the bounds (the cameras do not see it either)
        let table = self.dough.table.map_or(f32::MIN, |t| t.height);
        let span = |a: usize, floor: f32| {
            let mut v: Vec<f32> = x.iter().map(|p| p[a]).collect();
            v.sort_by(f32::total_cmp);
            let at = |q: f32| robocook_core::point_cloud::quantile_sorted(&v, q).unwrap_or(0.0);
            at(0.995) - at(0.005).max(floor)
        };
        let ext =
            DoughExtent { half_min_xy_m: 0.5 * span(0, f32::MIN).min(span(1, f32::MIN)), height_m: span(2, table) };
        (ext, centre, lo.z.max(table))
    }

    /// The flange pose that puts the tool (fingertip) frame at `world_from_tool`.
    fn flange_for(world_from_tool: &Isometry3<f32>) -> Isometry3<f32> {
        world_from_tool * ee_from_tool().inverse()
    }

    /// The tool frame with its tip at `tip` (world), pointing down, turned by `yaw` about z.
    fn tool_with_tip_at(kind: ToolKind, tip: Vector3<f32>, yaw: f32) -> Isometry3<f32> {
        robocook_core::pose::tool_pose_with_tip_at(tip, tool_spec(kind).tip_z_m, yaw)
    }

    /// Moves the tool frame to `target` at `speed`. In the dough (`in_dough`) the tool goes in a straight line,
    /// the arm stepping with the MPM substep, and at every step where the arm or its tool is within
    /// `motion.contact_margin_m` of the dough the dough is simulated with the colliders there as its boundaries. In free
    /// space the arm takes steps of 10 ms through Cartesian waypoints 5 cm apart, or, where a waypoint is out of
    /// reach, straight through joint space to the target; the dough is left alone. The joints never exceed their
    /// velocity limits (a step that would is split). `each` sees the arm and the dough after every step. Returns
    /// the MPM substeps run.
    fn travel(
        &mut self,
        target: &Isometry3<f32>,
        speed: f32,
        in_dough: bool,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<usize, SimError> {
        let cfg = self.config;
        let flange = Self::flange_for(target);
        let start = self.rigid.flange();
        let dist = (flange.translation.vector - start.translation.vector).norm();
        let turn = 0.1 * start.rotation.angle_to(&flange.rotation);
        let dt = if in_dough { self.motion_dt() } else { cfg.motion.travel_dt_s };
        let spacing = if in_dough { speed * dt } else { 0.05 };
        let n = ((dist.max(turn) / spacing).ceil() as usize).max(1);
        let steps_per_leg = ((dist.max(turn) / n as f32 / (speed * dt)).ceil() as usize).max(1);
        let waypoint = |k: usize| {
            let s = k as f32 / n as f32;
            let p = start.translation.vector.lerp(&flange.translation.vector, s);
            Isometry3::from_parts(Translation3::from(p), start.rotation.slerp(&flange.rotation, s))
        };
        // every waypoint's configuration first, each seeded by the last: nothing moves unless all are reachable
        let mut qs = Vec::with_capacity(n);
        let mut seed = self.rigid.configuration();
        for k in 1..=n {
            match self.rigid.panda.inverse_kinematics(&waypoint(k), &seed) {
                Ok(q) => {
                    qs.push(q);
                    seed = q;
                }
                Err(e) if in_dough => return Err(e),
                Err(_) => {
                    qs = vec![self.rigid.panda.inverse_kinematics(&flange, &self.rigid.configuration())?];
                    break;
                }
            }
        }
        let legs = qs.len();
        let min_steps = if legs == n { steps_per_leg } else { ((dist / (speed * dt)).ceil() as usize).max(1) };
        let mut substeps = 0;
        let dough = &mut self.dough;
        let simulated = in_dough && !self.kinematic;
        for q in qs {
            self.rigid.move_to_paced(q, dt, min_steps, |rigid| {
                if simulated && ContactWatch::step(&cfg, rigid, dough) {
                    substeps += 1;
                }
                each(rigid, dough);
            })?;
        }
        self.dough.bodies.clear();
        Ok(substeps)
    }

    /// Substeps with the still arm, tools and mold near the dough as its boundaries until the dough is at rest (no
    /// particle faster than 2 mm/s) or `max` substeps. (Without them a skin set down on the mold fell through its
    /// floor onto the table, under the mold's mesh, where the cameras could not see it.)
    fn settle(&mut self, max: usize) -> usize {
        self.settle_after(0, max)
    }

    /// [`SimCell::settle`] after `min` substeps run whatever the dough's speed: a piece a level blade has just left
    /// hangs still in the air for an instant, where a settle alone would find it at rest (and leave it there).
    fn settle_after(&mut self, min: usize, max: usize) -> usize {
        if self.kinematic {
            return 0;
        }
        let cfg = self.config;
        let (lo, hi) = contact_box(&self.dough, cfg.motion.contact_margin_m);
        let mut bodies = self.rigid.boundaries(lo, hi);
        for b in &mut bodies {
            (b.linear_velocity, b.angular_velocity) = (Vector3::zeros(), Vector3::zeros());
        }
        self.dough.bodies = bodies;
        let mut k = 0;
        while k < max && (k < min || !self.dough.velocities().iter().all(|v| v.norm() < cfg.motion.rest_speed)) {
            self.dough.substep();
            k += 1;
        }
        self.dough.bodies.clear();
        k
    }

    /// Fetches `tool` from its rack slot: over the slot, down onto the connector, grasp, back up. Refused when
    /// another tool is held (return it first); holding `tool` already is a no-op.
    pub fn fetch(&mut self, tool: ToolKind) -> Result<(), SimError> {
        let cfg = self.config;
        match self.rigid.held() {
            Some(t) if t == tool => return Ok(()),
            Some(t) => {
                return Err(SimError::AlreadyHolding { doing: "fetch", held: t });
            }
            None => {}
        }
        let slot = tool_spec(tool).rack_pose;
        let over = lift(&slot, cfg.motion.safe_height_m);
        self.travel(&self.rigid.fingertip().with_z(over.translation.z), cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&over, cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&slot, cfg.motion.travel_speed, false, |_, _| ())?;
        self.rigid.grasp()?;
        self.travel(&over, cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(())
    }

    /// Moves the held tool out of the cameras' way: over its rack slot at the travel height (an action ends with the
    /// tool over the dough, where a spatula's blade or a roller hides part of it from the cameras). A no-op when
    /// nothing is held.
    pub fn park(&mut self) -> Result<(), SimError> {
        let cfg = self.config;
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        let over = lift(&tool_spec(tool).rack_pose, cfg.motion.safe_height_m);
        let here = self.rigid.fingertip();
        self.travel(
            &here.with_z(over.translation.z.max(here.translation.z)),
            cfg.motion.travel_speed,
            false,
            |_, _| (),
        )?;
        self.travel(&over, cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(())
    }

    /// Returns the held tool to its rack slot and lets go of it; a no-op when nothing is held.
    pub fn put_back(&mut self) -> Result<(), SimError> {
        let cfg = self.config;
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        let slot = tool_spec(tool).rack_pose;
        let over = lift(&slot, cfg.motion.safe_height_m);
        // over the slot as parking goes, then down onto it
        self.park()?;
        self.travel(&slot, cfg.motion.travel_speed, false, |_, _| ())?;
        self.rigid.release()?;
        self.travel(&over, cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(())
    }

    /// Whether `tool` can act with `params` in the cell as it is, checked before anything moves (before fetching
    /// the tool): the parameters against the tool's bounds for the dough as it is ([`SimCell::limits`]), the tool
    /// simulated, and for the hook the mold on the table and open.
    pub fn can_act(&self, tool: ToolKind, params: &[f32]) -> Result<(), SimError> {
        if !is_simulated(tool) {
            return Err(SimError::NotSimulated { tool });
        }
        let (extent, _, _) = self.dough_extent();
        self.check(tool, params, extent)?;
        if tool == ToolKind::Hook {
            match self.rigid.mold_angle() {
                None => return Err(SimError::NoMold { doing: "hook" }),
                Some(a) if a > 1e-3 => return Err(SimError::MoldNotOpen { angle_rad: a }),
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether the arm reaches the tool frame `world_from_tool`.
    fn reachable(&self, world_from_tool: &Isometry3<f32>) -> bool {
        let flange = Self::flange_for(world_from_tool);
        self.rigid.panda.inverse_kinematics(&flange, &self.rigid.configuration()).is_ok()
    }

    /// The held tool's action with `params`: [`SimCell::press`] for presses and punches, [`SimCell::grip`] for grippers,
    /// [`SimCell::roll`] for rollers, [`SimCell::cut`] for the knife and the circle cutter, [`SimCell::push`] for the pusher.
    /// Other tools are refused
    /// ([`is_simulated`]).
    pub fn act(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let tool = self.rigid.held().ok_or(SimError::NoToolHeld { doing: "act", wants: "one" })?;
        let learned_family = matches!(
            tool.category(),
            ToolCategory::Press | ToolCategory::Punch | ToolCategory::Gripper | ToolCategory::Roller
        );
        if self.kinematic && !learned_family {
            return Err(SimError::BadInput {
                what: "kinematic action",
                reason: format!("{}'s motion depends on how the dough moves: simulate it", tool.name()),
            });
        }
        let done = match tool.category() {
            ToolCategory::Press | ToolCategory::Punch => self.press(params, each),
            ToolCategory::Gripper => self.grip(params, each),
            ToolCategory::Roller => self.roll(params, each),
            _ if cuts(tool) => self.cut(params, each),
            _ if tool == ToolKind::Pusher => self.push(params, each),
            _ if spatula_blade(tool).is_some() => self.carry(params, each),
            ToolCategory::Precoded => check_count(tool, params).and_then(|()| self.close_mold(each)),
            _ => Err(SimError::NotSimulated { tool }),
        };
        // a kinematic motion leaves the rigid world's bodies behind until it is over
        self.rigid.sync_world();
        done
    }

    /// Before an action: the held tool, which must be of one of `categories` (`kind` names them), and `params`
    /// checked against the dough as it is ([`SimCell::limits`]). Returns the tool, the dough's centre and lowest point.
    fn ready_for(
        &self,
        what: &'static str,
        categories: &[ToolCategory],
        kind: &'static str,
        params: &[f32],
    ) -> Result<(ToolKind, Vector3<f32>, f32), SimError> {
        let tool = self.rigid.held().ok_or(SimError::NoToolHeld { doing: what, wants: kind })?;
        if !categories.contains(&tool.category()) {
            return Err(SimError::WrongTool { doing: what, held: tool, wants: kind });
        }
        let (extent, centre, bottom) = self.dough_extent();
        self.check(tool, params, extent)?;
        Ok((tool, centre, bottom))
    }

    /// Down beside the dough to an action's start: over `start` as high as the arm reaches there (the travel height,
    /// else 9 or 6 cm, never under `top` plus the approach; a spatula's stem stands a blade's length behind the dough,
    /// where near the robot's base the arm cannot reach high), down to the approach height over `top` in free space,
    /// and in to `low` at the press speed, the dough simulated. `at` is the tool frame for a point and a tip height.
    /// Returns the MPM substeps run.
    fn come_down_beside(
        &mut self,
        at: impl Fn(Vector3<f32>, f32) -> Isometry3<f32>,
        start: Vector3<f32>,
        (top, low): (f32, f32),
        each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<usize, SimError> {
        let cfg = self.config;
        let approach = top + cfg.motion.approach_m;
        let over = [cfg.motion.safe_height_m, 0.09, 0.06].into_iter().map(|z| at(start, z.max(approach)));
        let over = over.into_iter().find(|p| self.reachable(p)).unwrap_or_else(|| at(start, approach));
        self.travel(&over, cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&at(start, approach), cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&at(start, low), cfg.motion.press_speed, true, each)
    }

    fn check(&self, tool: ToolKind, params: &[f32], extent: DoughExtent) -> Result<(), SimError> {
        match self.limits {
            ActionLimits::Planner => check_params(tool, params, extent),
            ActionLimits::Robot => check_robot_limits(tool, params, extent),
        }
    }

    fn keyframe(&self) -> Keyframe {
        Keyframe {
            time_s: self.rigid.time(),
            ee_pose: self.rigid.flange(),
            gripper_width_m: self.rigid.gripper_width(),
            particles: self.dough.positions().to_vec(),
        }
    }

    /// The arm's configuration.
    pub fn configuration(&self) -> [f32; DOF] {
        self.rigid.configuration()
    }
}

/// What the cameras of `rig` see of the arm and tools of `rigid` and the dough `dough`, as frame number `frame_id`
/// (its sensor noise drawn from `seed` and the number): [`SimCell::observe`], also usable in the middle of an action.
pub fn frame_of(rig: &Rig, rigid: &RigidCell, dough: &Mpm, seed: u64, frame_id: u64) -> CameraFrame {
    let spacing = dough.particle_volume().cbrt();
    let (skin, filling) = dough.positions().split_at(dough.filling_start());
    let mut view = View { meshes: vec![Painted { mesh: dough_surface(skin, spacing), color: colors::DOUGH }] };
    if !filling.is_empty() {
        view.meshes.push(Painted { mesh: dough_surface(filling, spacing), color: colors::FILLING });
    }
    view.meshes.extend(rigid.meshes());
    let sensor = DepthSensor::d415(seed.wrapping_mul(1_000_003).wrapping_add(frame_id));
    rig.render(&view, &sensor, rigid.time(), frame_id, Some(rigid.snapshot()))
}

/// Whether the dough needs simulating, step by step of the arm: when a collider comes within `motion.contact_margin_m`
/// of it. The colliders in the dough's box grown by the margin are the candidates; while the dough is at rest (no
/// particle faster than `motion.rest_speed`) only those within the margin of the box itself count (a finer test than the
/// colliders' own boxes, which for a turned finger reach far beyond it), so a gripper coming down open beside the
/// dough costs no substeps. (The dough does not change while it is not simulated.) A convex hull of the particles
/// would be finer still, but parry's distances of the finger meshes to the hull of 10k particles on a lattice came
/// out wrong both ways (0 for a finger 6 mm away; 6.3 mm for one 6.2 mm away); to a box they are right (tested).
struct ContactWatch;

impl ContactWatch {
    /// One MPM substep with the colliders near the dough as its boundaries, if any is near; whether it ran.
    fn step(cfg: &CellConfig, rigid: &RigidCell, dough: &mut Mpm) -> bool {
        let (lo, hi) = contact_box(dough, cfg.motion.contact_margin_m);
        let bodies = rigid.boundaries(lo, hi);
        if bodies.is_empty() {
            return false;
        }
        if dough.velocities().iter().all(|v| v.norm_squared() < cfg.motion.rest_speed * cfg.motion.rest_speed) {
            // the dough's own box: the contact box less its margin
            let own = (lo.add_scalar(cfg.motion.contact_margin_m), hi.add_scalar(-cfg.motion.contact_margin_m));
            if bodies.iter().all(|b| farther_than(b, own, cfg.motion.contact_margin_m)) {
                return false;
            }
        }
        dough.bodies = bodies;
        let dx = dough.grid().dx;
        dough.blade = rigid.held().and_then(|t| {
            let mut b = blade_of(t, &rigid.tool_pose(t), dx, cfg.cut.kerf_m)?;
            (b.velocity, b.angular_velocity) = rigid.tool_velocity_at(t, b.edge);
            Some(b)
        });
        dough.substep();
        dough.bodies.clear();
        dough.blade = None;
        true
    }
}

/// Whether body `b` is more than `margin` from the box `lo..hi` (world frame).
fn farther_than(b: &crate::RigidBoundary, (lo, hi): (Vector3<f32>, Vector3<f32>), margin: f32) -> bool {
    use parry3d::math::{Pose, Vector};
    let (half, centre) = ((hi - lo) / 2.0, (lo + hi) / 2.0);
    let cuboid = parry3d::shape::Cuboid::new(Vector::new(half.x, half.y, half.z));
    let world_box = Pose::from_translation(Vector::new(centre.x, centre.y, centre.z));
    parry3d::query::distance(&b.pose, b.shape.as_ref(), &world_box, &cuboid).is_ok_and(|d| d.distance > margin)
}

/// The dough's bounding box grown by `margin` (`motion.contact_margin_m`).
fn contact_box(dough: &Mpm, margin: f32) -> (Vector3<f32>, Vector3<f32>) {
    let x = dough.positions();
    let lo = x.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
    let hi = x.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
    (lo.add_scalar(-margin), hi.add_scalar(margin))
}

/// `p` raised by `dz` along world z.
fn lift(p: &Isometry3<f32>, dz: f32) -> Isometry3<f32> {
    Isometry3::from_parts(Translation3::from(p.translation.vector + Vector3::new(0.0, 0.0, dz)), p.rotation)
}

trait WithZ {
    fn with_z(&self, z: f32) -> Self;
}

impl WithZ for Isometry3<f32> {
    fn with_z(&self, z: f32) -> Self {
        let mut t = self.translation.vector;
        t.z = z;
        Isometry3::from_parts(Translation3::from(t), self.rotation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The refusal of the parameter `$name` by the planner's bounds, or by the robot's.
    macro_rules! out_of_bounds {
        ($name:literal) => {
            SimError::ParamOutOfBounds { name: $name, bounds: crate::Bounds::Planner, .. }
        };
    }
    macro_rules! robot_bound {
        ($name:literal) => {
            SimError::ParamOutOfBounds { name: $name, bounds: crate::Bounds::Robot, .. }
        };
    }

    #[test]
    fn bad_actions_are_refused_before_anything_moves() {
        let mut cell = SimCell::new(Material::builtin("dough").unwrap(), 0.008, 0, (64, 36)).unwrap();
        let q0 = cell.configuration();
        assert!(matches!(cell.press(&[0.0, 0.0, 0.01], |_, _| ()), Err(SimError::NoToolHeld { .. })), "no tool held");
        cell.rigid = RigidCell::new().unwrap();
        let (ext, _, _) = cell.dough_extent();
        assert!(
            matches!(check_params(ToolKind::PressSquare, &[0.0, 0.0], ext), Err(SimError::ParamCount { got: 2, .. })),
            "too few"
        );
        assert!(matches!(check_params(ToolKind::PressSquare, &[0.5, 0.0, 0.01], ext), Err(out_of_bounds!("x"))));
        assert!(matches!(check_params(ToolKind::PressSquare, &[0.0, f32::NAN, 0.01], ext), Err(out_of_bounds!("y"))));
        assert!(check_params(ToolKind::PressSquare, &[0.0, 0.0, 0.01], ext).is_ok());
        assert!(matches!(check_params(ToolKind::PressSquare, &[0.0, 0.0, -0.001], ext), Err(out_of_bounds!("z"))));
        // the bounds that depend on the dough's size take what a planner may perceive off it, no more
        let t = PERCEPTION_TOLERANCE_M;
        let roll = |z: f32| check_params(ToolKind::RollerLarge, &[0.0, 0.0, z, 0.0], ext);
        assert!(
            roll(0.5 * ext.height_m - 0.5 * t).is_ok()
                && matches!(roll(0.5 * ext.height_m - 1.5 * t), Err(out_of_bounds!("z")))
        );
        assert!(
            roll(ext.height_m + 0.5 * t).is_ok() && matches!(roll(ext.height_m + 1.5 * t), Err(out_of_bounds!("z")))
        );
        let r = |r: f32| check_params(ToolKind::GripperSymPlane, &[r, 0.0, 0.01], ext);
        assert!(
            r(ext.half_min_xy_m + 0.5 * t).is_ok()
                && matches!(r(ext.half_min_xy_m + 1.5 * t), Err(out_of_bounds!("r")))
        );
        // a fixed bound is held exactly: the press's x, the gripper's widest
        assert!(matches!(check_params(ToolKind::PressSquare, &[0.0301, 0.0, 0.01], ext), Err(out_of_bounds!("x"))));
        assert!(matches!(check_params(ToolKind::GripperSymPlane, &[0.0, 0.0, 0.0401], ext), Err(out_of_bounds!("d"))));
        assert_eq!(cell.configuration(), q0);
    }

    #[test]
    fn the_distance_of_each_rod_finger_to_the_doughs_box_is_right() {
        use parry3d::math::{Pose, Vector};
        use parry3d::shape::{SharedShape, TriMeshFlags};
        use std::f32::consts::PI;
        // the real initial block's particles and their box
        let dough = scene::dough_block(Material::builtin("dough").unwrap(), 0.004, 0).unwrap();
        let pts: Vec<Vector> = dough.positions().iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
        let margin = CellConfig::default().motion.contact_margin_m;
        let (lo, hi) = contact_box(&dough, margin);
        let (lo, hi) = (lo.add_scalar(margin), hi.add_scalar(-margin));
        let spacing = dough.particle_volume().cbrt();
        for part in &tool_spec(ToolKind::GripperSymRod).parts {
            let vertices: Vec<Vector> = part.mesh.vertices.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
            let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
            let shape = SharedShape::trimesh_with_flags(vertices.clone(), part.mesh.indices.clone(), flags).unwrap();
            // turned about z, upright and upside down (as the arm holds it), beside the dough's +x and -x sides, the
            // lowest point 2 mm over the table, 6 mm out
            for (yaw, flip) in [0.0f32, 0.7, 2.356, 3.0, -1.2].into_iter().flat_map(|y| [(y, 0.0), (y, PI)]) {
                let turn = Pose::rotation(Vector::new(0.0, 0.0, yaw)) * Pose::rotation(Vector::new(flip, 0.0, 0.0));
                let turned: Vec<Vector> = vertices.iter().map(|v| turn * *v).collect();
                let (min_x, max_x) = turned.iter().fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v.x), b.max(v.x)));
                let min_z = turned.iter().map(|v| v.z).fold(f32::MAX, f32::min);
                for x in [hi.x + 0.006 - min_x, lo.x - 0.006 - max_x] {
                    let pose = Pose::from_translation(Vector::new(x, 0.5 * (lo.y + hi.y), 0.002 - min_z)) * turn;
                    // the nearest particle is at least as far as the box, and the box's surface is within a particle
                    // spacing of a particle
                    let gap = pts
                        .iter()
                        .map(|p| (*p - shape.project_point(&pose, *p, false).point).length())
                        .fold(f32::MAX, f32::min);
                    let b = crate::RigidBoundary::new(shape.clone(), pose);
                    let at = format!("{} turned {yaw}, {flip} at x {x}", part.name);
                    assert!(farther_than(&b, (lo, hi), gap - spacing), "{at}: within {gap} - {spacing}");
                    assert!(!farther_than(&b, (lo, hi), gap + 1e-4), "{at}: beyond {gap}");
                }
            }
        }
    }

    #[test]
    fn the_robot_limits_take_the_real_robots_recorded_actions_and_still_refuse_the_impossible() {
        let ext = DoughExtent { half_min_xy_m: 0.0275, height_m: 0.024 };
        // letter R: the rod gripper closed fully; letter O: the plane gripper's fingers 3.6 cm apart
        for (tool, p) in
            [(ToolKind::GripperSymRod, [0.017, -0.15, 0.0]), (ToolKind::GripperSymPlane, [0.0, 0.0, 0.036])]
        {
            assert!(
                matches!(
                    check_params(tool, &p, ext),
                    Err(SimError::ParamOutOfBounds { bounds: crate::Bounds::Planner, .. })
                ),
                "outside the planner's bounds"
            );
            assert!(check_robot_limits(tool, &p, ext).is_ok());
        }
        assert!(matches!(check_robot_limits(ToolKind::GripperSymRod, &[0.0, 0.0, 0.2], ext), Err(robot_bound!("d"))));
        assert!(matches!(check_robot_limits(ToolKind::GripperSymRod, &[0.0, 0.0, -0.01], ext), Err(robot_bound!("d"))));
        assert!(matches!(check_robot_limits(ToolKind::PunchCircle, &[0.0, 0.0, -0.001], ext), Err(robot_bound!("z"))));
        assert!(matches!(check_robot_limits(ToolKind::PunchCircle, &[0.3, 0.0, 0.005], ext), Err(robot_bound!("x"))));
        assert!(matches!(
            check_robot_limits(ToolKind::PunchCircle, &[0.0, f32::INFINITY, 0.005], ext),
            Err(robot_bound!("y"))
        ));
        assert!(matches!(
            check_robot_limits(ToolKind::PunchCircle, &[0.0, 0.0], ext),
            Err(SimError::ParamCount { .. })
        ));
    }
}
