//! The simulated cell: the rigid world (arm, tools, table; [`crate::rigid`]), the dough (MPM; [`crate::mpm`]) and the
//! four cameras ([`crate::camera`]) together. The arm moves through the inverse kinematics; while the arm or its tool
//! is over the dough's grid, every MPM substep takes the rapier colliders there as its moving boundaries, so the
//! dough feels the real tool meshes at the speed the arm moves them.
//!
//! Actions so far, as the reference parameterises them, each with 15 keyframes of the dough: presses and punches
//! `{x, y, z(, theta)}` (an offset from the dough's centre; the tip ends `z` above the dough's lowest point; a punch
//! turned by `theta`), and grippers `{r, theta, d}` (the fingers come down open beside the dough, close until the
//! finger frames are `d` apart, open), and rollers `{x, y, z, theta}` (press down over the centre offset by (x, y),
//! roll 0.12 m along `theta`, turning freely), the knife and the circle cutter `{x, y}` (straight down through the
//! dough and up), the pusher `{x, y}` (the dough pushed along the table by (x, y)). The tool is fetched from the rack
//! first and put back after ([`Cell::fetch`], [`Cell::put_back`]). Between actions the dough can be perturbed
//! ([`Cell::perturb`]).
use crate::arm::DOF;
use crate::camera::{DepthSensor, Painted, Rig, View, colors};
use crate::rigid::RigidCell;
use crate::surface::dough_surface;
use crate::{Blade, BladeShape, Material, Mpm, SimError, scene};
use nalgebra::{Isometry3, Translation3, Vector3};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, RobotSnapshot};
use robocook_core::tool::{DoughExtent, ToolCategory, ee_from_tool, spatula_blade, tool_spec};

/// How high the tool's tip travels over the table between the rack and the dough, m.
pub const SAFE_HEIGHT_M: f32 = 0.12;
/// Arm speed in free space, m/s.
pub const TRAVEL_SPEED: f32 = 0.25;
/// Tool speed in and near the dough, m/s.
pub const PRESS_SPEED: f32 = 0.05;
/// How far above the dough's top the press starts and ends, m.
pub const APPROACH_M: f32 = 0.01;
/// Step of the arm in free space, s.
const TRAVEL_DT: f32 = 0.01;
/// How far above the dough's lowest point a gripper's finger tips come down, m.
pub const GRIP_TIP_M: f32 = 0.002;
/// How fast a gripper closes and opens (the rate of the finger frames' distance), m/s: the Franka Hand's fastest
/// (0.1 m/s). Closing at half of it took twice the substeps for the same dough: a rod pinch ended 0.25 mm per
/// particle (mean) from the slower one's, a Chamfer distance of 0.5 mm, and the real-data check's R1 / O1 moved
/// from 4.77 / 6.77 mm to 4.73 / 6.65 mm.
pub const GRIP_SPEED: f32 = 0.1;
/// How near the dough a collider must come for the dough to be simulated, m.
pub const CONTACT_MARGIN_M: f32 = 0.005;
/// The MPM cell sizes a [`Cell`] accepts, m.
pub const DX_RANGE_M: std::ops::RangeInclusive<f32> = 0.002..=0.01;
/// The camera image sides a [`Cell`] accepts, px.
pub const CAMERA_SIDE_RANGE: std::ops::RangeInclusive<u32> = 16..=4096;
/// How far a roller rolls after pressing (the reference's 0.12 m), m.
pub const ROLL_DISTANCE_M: f32 = 0.12;
/// How high over the table the edge of the knife or the circle cutter stops, m: through the dough, not into the table.
pub const KNIFE_EDGE_CLEARANCE_M: f32 = 0.0005;
/// The gap the knife and the circle cutter leave in the dough, m: the 2 mm blade and a little more, so that the two
/// pieces stand apart by more than the particles' spacing at 4 mm cells (2 mm) plus its jitter.
pub const KNIFE_KERF_M: f32 = 0.004;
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

/// The simulated cell.
pub struct Cell {
    /// Arm, tools, table.
    pub rigid: RigidCell,
    /// The dough.
    pub dough: Mpm,
    /// The cameras.
    pub rig: Rig,
    frames: u64,
    /// Seed of the particles and the camera noise.
    pub seed: u64,
    /// Which parameters the actions accept.
    pub limits: ActionLimits,
    /// Where the last cut went, until its scraps are cleared ([`Cell::clear_scraps`]).
    last_cut: Option<CutMark>,
}

/// Where a cut went, and so which of the dough is the piece and which the scraps ([`Cell::clear_scraps`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CutMark {
    /// The knife's plane across world x at `x`: the piece is beyond it (x larger, away from the robot's base: the
    /// side the knife's planner measures, [`robocook_core`]'s world frame has the base at the origin).
    Knife {
        /// The blade's plane, world x, m.
        x: f32,
    },
    /// The circle cutter's ring: the piece is inside it.
    Ring {
        /// The ring's centre, world x and y, m.
        centre: [f32; 2],
        /// Its inner radius, m.
        radius: f32,
    },
}

impl CutMark {
    /// Whether `p` is a scrap of this cut (not the piece).
    pub fn is_scrap(&self, p: &Vector3<f32>) -> bool {
        match *self {
            CutMark::Knife { x } => p.x < x,
            CutMark::Ring { centre, radius } => (p.x - centre[0]).hypot(p.y - centre[1]) > radius,
        }
    }
}

/// A change to the dough between actions ([`Cell::perturb`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Perturbation {
    /// Fold the dough in two.
    Fold,
    /// Drop a piece of dough onto it.
    AddPiece,
    /// Replace it by a random blob.
    Blob,
}

impl Perturbation {
    /// Every kind, by name.
    pub const ALL: [(&'static str, Perturbation); 3] =
        [("fold", Perturbation::Fold), ("add_piece", Perturbation::AddPiece), ("blob", Perturbation::Blob)];

    /// The kind named `name` (`fold`, `add_piece`, `blob`).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|(_, k)| *k).ok_or_else(|| SimError::BadInput {
            what: "perturbation",
            reason: format!("unknown kind '{name}' (the kinds are fold, add_piece, blob)"),
        })
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, k)| *k == self).map(|(n, _)| *n).unwrap_or("?")
    }
}

/// How far behind the dough the pusher's plate comes down, m (more than [`CONTACT_MARGIN_M`]: it comes down
/// beside the dough, not on it).
pub const PUSH_START_GAP_M: f32 = 0.008;
/// Half the pusher plate's thickness, m.
const PUSHER_HALF_THICKNESS_M: f32 = robocook_core::tool::PUSHER_PLATE.half_extents[1];

/// How far over the table a spatula's blade slides under the dough, m.
pub const SPATULA_CLEARANCE_M: f32 = 0.0005;
/// How high a spatula lifts the dough (its blade's underside over the table), m.
pub const SPATULA_LIFT_M: f32 = 0.03;
/// How far past the dough's far side a spatula's leading edge slides, m.
pub const SCOOP_BEYOND_M: f32 = 0.005;
/// How near the stem the dough may come on the blade, m.
pub const STEM_CLEARANCE_M: f32 = 0.005;
/// How fast a spatula carries the dough, m/s: slowly enough that the dough, held only by the blade's friction,
/// keeps up (it slips by about v^2 / (2 mu g') at the start and the end, g' the gravity on the quasi-static inertia).
pub const CARRY_SPEED: f32 = 0.03;
/// How high over the table a spatula's leading edge comes down to set the piece down, m.
pub const SET_DOWN_EDGE_M: f32 = 0.004;
/// How far a spatula tilts to let the dough slide off, rad (30 degrees: its tangent, 0.58, is over the blade's
/// friction, 0.5, so the dough slides slowly and comes to rest across the edge, its centre within a few mm of it;
/// at 35 degrees it slid on up to 4.5 cm past the edge; the arm reaches about 38 degrees over the dough's place).
pub const SET_DOWN_TILT_RAD: f32 = 30.0 * std::f32::consts::PI / 180.0;
/// The diameters of filling ball [`Cell::add_filling`] takes, m.
pub const FILLING_DIAMETER_M: std::ops::RangeInclusive<f32> = 0.01..=0.04;
/// How high over what is under it the filling is dropped from, m.
pub const FILLING_DROP_M: f32 = 0.002;
/// How long the hook holds the mold closed, s.
pub const MOLD_PRESS_S: f32 = 0.5;
/// How far the dough comes back with a spatula pulling out from under it, m (measured; [`Cell::carry`]).
const PULL_OUT_DRAG_M: f32 = 0.01;
/// How far a tilted spatula pulls back out along its blade after the dough has slid off, m.
const PULL_OUT_M: f32 = 0.04;
/// How far the dough comes back with a level spatula pulled out from under it at [`TRAVEL_SPEED`], m: between what
/// was measured, a 7.4 cm skin, 3 mm thick, carried onto the mold's hinge at 4 mm cells (5.9 cm; 4.7 cm at 0.5 m/s)
/// and the 6 x 5.5 x 2.4 cm block carried on the table at 6 mm cells (7.1 cm). The dough keeps its place as the
/// blade leaves by its inertia, which the cell's quasi-static mass scaling makes 16 times the dough's own: a real
/// peel is jerked out faster than the blade's friction can drag the dough (about 5 m/s^2 at friction 0.5).
const PEEL_DRAG_M: f32 = 0.065;
/// How long the dough a level spatula has left falls onto what is under it at least, s (a few mm under the
/// quasi-static inertia's gravity, g / [`crate::mpm::QUASI_STATIC_MASS_SCALE`], takes about 0.15 s).
const PEEL_FALL_S: f32 = 0.3;
/// How far past the blade's length a peeling spatula pulls back, m.
const PEEL_BEYOND_M: f32 = 0.02;
/// Below this speed of all but a hundredth of its particles the dough has stopped sliding off a tilted spatula, m/s
/// (it creeps on at [`REST_SPEED`] for seconds).
const SLID_OFF_SPEED: f32 = 0.005;
/// How long a tilted spatula waits at most for the dough to slide off and come to rest, s.
const SLIDE_OFF_S: f32 = 3.0;

/// The piece [`Perturbation::AddPiece`] drops, m.
pub const PIECE_SIZE_M: [f32; 3] = [0.024, 0.024, 0.012];
/// Substeps at most for the dough to come to rest after a perturbation (measured at 4 mm cells: a fold 3,984, a blob
/// 6,469: an undeformed blob rings long, the solver having no damping but the grid's).
const SETTLE_AFTER_PERTURBATION: usize = 8000;

/// Which action parameters a [`Cell`] accepts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ActionLimits {
    /// The tool's action space for the dough as it is ([`check_params`]): what a planner may propose. The default.
    #[default]
    Planner,
    /// What the arm and the tool can do ([`check_robot_limits`]): e.g. recorded actions of the real robot, which
    /// closed grippers fully (d = 0) and opened them wider than the planner's bound.
    Robot,
}

impl Cell {
    /// A cell with the real initial block of `material` on a grid of `dx` (particles sampled from `seed`), the arm
    /// ready, every tool on the rack, and the four corner cameras at `camera_size`. Refused: `dx` outside
    /// [`DX_RANGE_M`] (finer runs out of memory and time, coarser has under 3 cells across the tools), a camera side
    /// outside [`CAMERA_SIDE_RANGE`].
    pub fn new(material: Material, dx: f32, seed: u64, camera_size: (u32, u32)) -> Result<Self, SimError> {
        check_dx(dx)?;
        Self::with_dough(scene::dough_block(material, dx, seed)?, seed, camera_size)
    }

    /// A cell around the given dough (e.g. [`scene::dough_from_cloud`] of a real initial state), otherwise as
    /// [`Cell::new`], with the same checks of the grid spacing and the camera size.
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
        })
    }

    /// The robot's state as a frame records it.
    pub fn robot(&self) -> RobotSnapshot {
        self.rigid.snapshot()
    }

    /// What the cameras see now: the dough, the arm, the tools, with the D415 sensor model (a fresh seed each frame).
    pub fn observe(&mut self) -> CameraFrame {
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
    /// [`CONTACT_MARGIN_M`] of the dough the dough is simulated with the colliders there as its boundaries. In free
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
        let flange = Self::flange_for(target);
        let start = self.rigid.flange();
        let dist = (flange.translation.vector - start.translation.vector).norm();
        let turn = 0.1 * start.rotation.angle_to(&flange.rotation);
        let dt = if in_dough { self.dough.params.dt } else { TRAVEL_DT };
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
        for q in qs {
            self.rigid.move_to_paced(q, dt, min_steps, |rigid| {
                if in_dough && ContactWatch::step(rigid, dough) {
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

    /// [`Cell::settle`] after `min` substeps run whatever the dough's speed: a piece a level blade has just left
    /// hangs still in the air for an instant, where a settle alone would find it at rest (and leave it there).
    fn settle_after(&mut self, min: usize, max: usize) -> usize {
        let (lo, hi) = contact_box(&self.dough);
        let mut bodies = self.rigid.boundaries(lo, hi);
        for b in &mut bodies {
            (b.linear_velocity, b.angular_velocity) = (Vector3::zeros(), Vector3::zeros());
        }
        self.dough.bodies = bodies;
        let mut k = 0;
        while k < max && (k < min || !self.dough.velocities().iter().all(|v| v.norm() < REST_SPEED)) {
            self.dough.substep();
            k += 1;
        }
        self.dough.bodies.clear();
        k
    }

    /// Fetches `tool` from its rack slot: over the slot, down onto the connector, grasp, back up. Refused when
    /// another tool is held (return it first); holding `tool` already is a no-op.
    pub fn fetch(&mut self, tool: ToolKind) -> Result<(), SimError> {
        match self.rigid.held() {
            Some(t) if t == tool => return Ok(()),
            Some(t) => {
                return Err(SimError::AlreadyHolding { doing: "fetch", held: t });
            }
            None => {}
        }
        let slot = tool_spec(tool).rack_pose;
        let over = lift(&slot, SAFE_HEIGHT_M);
        self.travel(&self.rigid.fingertip().with_z(over.translation.z), TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&slot, TRAVEL_SPEED, false, |_, _| ())?;
        self.rigid.grasp()?;
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        Ok(())
    }

    /// Moves the held tool out of the cameras' way: over its rack slot at the travel height (an action ends with the
    /// tool over the dough, where a spatula's blade or a roller hides part of it from the cameras). A no-op when
    /// nothing is held.
    pub fn park(&mut self) -> Result<(), SimError> {
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        let over = lift(&tool_spec(tool).rack_pose, SAFE_HEIGHT_M);
        let here = self.rigid.fingertip();
        self.travel(&here.with_z(over.translation.z.max(here.translation.z)), TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        Ok(())
    }

    /// Returns the held tool to its rack slot and lets go of it; a no-op when nothing is held.
    pub fn put_back(&mut self) -> Result<(), SimError> {
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        let slot = tool_spec(tool).rack_pose;
        let over = lift(&slot, SAFE_HEIGHT_M);
        let here = self.rigid.fingertip();
        self.travel(&here.with_z(over.translation.z.max(here.translation.z)), TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&slot, TRAVEL_SPEED, false, |_, _| ())?;
        self.rigid.release()?;
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        Ok(())
    }

    /// A press or punch action `{x, y, z(, theta)}` with the held tool (fetch it first): over the dough's centre
    /// offset by (x, y), down until the tip is `z` above the dough's lowest point, back up. Parameters out of the
    /// tool's bounds (for the dough as it is now), of the wrong count or not finite are refused before anything
    /// moves.
    pub fn press(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, bottom) =
            self.ready_for("press", &[ToolCategory::Press, ToolCategory::Punch], "a press or a punch", params)?;
        let (x, y, z) = (params[0], params[1], params[2]);
        let theta = params.get(3).copied().unwrap_or(0.0);
        // the rack holds each tool at a yaw of its own; the press keeps the reference's: the tool's x along world x
        let (cx, cy) = (centre.x + x, centre.y + y);
        self.plunge(tool, params, [cx, cy], bottom + z, theta, each)
    }

    /// The held knife's or circle cutter's action `{x, y}` (fetch it first). The knife: its blade across world x at
    /// the dough's centre + x, its middle at the centre's y + y. The circle cutter: centred on the dough's centre +
    /// (x, y). Either comes straight down through the dough until its edge is [`KNIFE_EDGE_CLEARANCE_M`] over the
    /// table, and lifts. The dough feels the tool's mesh as every tool's, and the blade itself as a [`Blade`]: the
    /// dough on its two sides no longer moves as one (a 2 mm blade would slip between the nodes of a 4 mm grid), and
    /// it leaves a kerf of [`KNIFE_KERF_M`]. 15 keyframes: 8 down, 7 up.
    pub fn cut(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, _) =
            self.ready_for("cut", &[ToolCategory::Planar], "the knife or the circle cutter", params)?;
        // the knife's blade (tool x) along world y, its thin side (tool y) along world x; the ring looks the same
        // turned
        let yaw = match tool {
            ToolKind::CutterPlanar => std::f32::consts::FRAC_PI_2,
            ToolKind::CutterCircular => 0.0,
            _ => return Err(SimError::NotSimulated { tool }),
        };
        let at = [centre.x + params[0], centre.y + params[1]];
        let record = self.plunge(tool, params, at, KNIFE_EDGE_CLEARANCE_M, yaw, each)?;
        self.last_cut = Some(match tool {
            ToolKind::CutterPlanar => CutMark::Knife { x: at[0] },
            _ => CutMark::Ring { centre: at, radius: robocook_core::tool::CIRCLE_CUTTER_WALL.inner_radius },
        });
        Ok(record)
    }

    /// Where the last cut went, if its scraps are still on the table.
    pub fn last_cut(&self) -> Option<CutMark> {
        self.last_cut
    }

    /// Clears away the scraps of the last cut ([`CutMark`]): the dough on the knife's near side, or outside the
    /// circle cutter's ring, and any crumb not joined to the piece. In the real cell a person does this between the
    /// robot's stages (the real dumpling's cloud after the knife holds the cut piece alone:
    /// `assets/robocook-real/dumpling/001_cutter_planar`).
    /// The piece is left as it lies. Refused: no cut since the last clearing, or nothing left of the dough. Returns
    /// how many particles went.
    pub fn clear_scraps(&mut self) -> Result<usize, SimError> {
        let Some(cut) = self.last_cut else {
            return Err(SimError::NothingCut);
        };
        // the scraps beyond the cut, and the crumbs the blade threw about (what is not joined to the piece)
        let link = 1.5 * self.dough.particle_volume().cbrt();
        let dough = self.dough.dough_positions();
        let kept: Vec<usize> = (0..dough.len()).filter(|&i| !cut.is_scrap(&dough[i])).collect();
        let points: Vec<Vector3<f32>> = kept.iter().map(|&i| dough[i]).collect();
        let mut gone = vec![true; dough.len()];
        for (&i, on_piece) in kept.iter().zip(largest_piece(&points, link)) {
            gone[i] = !on_piece;
        }
        let mut gone = gone.into_iter();
        let removed = self.dough.remove_dough(|_| gone.next().unwrap_or(false))?;
        self.last_cut = None;
        Ok(removed)
    }

    /// Straight down over (x, y) until the tool's tip is at `tip_z`, and back up, the tool turned by `yaw`: presses,
    /// punches, the knife and the circle cutter.
    fn plunge(
        &mut self,
        tool: ToolKind,
        params: &[f32],
        [cx, cy]: [f32; 2],
        tip_z: f32,
        yaw: f32,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<ActionRecord, SimError> {
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let at = |tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(cx, cy, tip_z), yaw);
        self.travel(&at(SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&at(top + APPROACH_M), TRAVEL_SPEED, false, |_, _| ())?;
        // down and up in the dough: keyframes evenly over the way
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let mut substeps = 0;
        let legs = [at(tip_z), at(top + APPROACH_M)];
        let per_leg = [KEYFRAMES.div_ceil(2), KEYFRAMES / 2];
        for (goal, &frames) in legs.iter().zip(&per_leg) {
            let from = self.rigid.fingertip();
            for k in 1..=frames {
                let s = k as f32 / frames as f32;
                let p = from.translation.vector.lerp(&goal.translation.vector, s);
                let waypoint = Isometry3::from_parts(Translation3::from(p), goal.rotation);
                substeps += self.travel(&waypoint, PRESS_SPEED, true, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        substeps += self.settle(2000);
        self.travel(&at(SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }

    /// The held pusher's action `{x, y}` (fetch it first): the dough pushed along the table by (x, y). The pusher's
    /// plate (6 cm wide, its face across the way) comes down behind the dough, [`PUSH_START_GAP_M`] short of its
    /// rearmost particle, until its edge is [`PUSH_TIP_M`] above the dough's lowest point, moves (x, y) plus that gap
    /// at the press speed, backs off, and lifts. (The reference's planar tools take {x, y} at the dough's centre; a
    /// push by (x, y) is our reading of the pusher's.) 15 keyframes evenly over the push.
    pub fn push(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, bottom) = self.ready_for("push", &[ToolCategory::Planar], "the pusher", params)?;
        if tool != ToolKind::Pusher {
            return Err(SimError::WrongTool { doing: "push", held: tool, wants: "the pusher" });
        }
        let way = Vector3::new(params[0], params[1], 0.0);
        let Some(dir) = way.try_normalize(0.5 * MIN_PUSH_M) else {
            return Err(SimError::PushTooShort { length_m: way.norm(), min_m: MIN_PUSH_M });
        };
        // the plate's normal (tool y, world (sin yaw, -cos yaw) once the tool points down) along the way; the plate
        // is the same either side, so the turn nearer the arm's comfortable wrist angle
        let yaw = half_turn_wrapped(dir.x.atan2(-dir.y));
        let back = self.dough.dough_positions().iter().map(|p| (p - centre).dot(&dir)).fold(f32::MAX, f32::min);
        let start = centre + dir * (back - PUSH_START_GAP_M - PUSHER_HALF_THICKNESS_M);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let at = |p: Vector3<f32>, tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(p.x, p.y, tip_z), yaw);
        let low = bottom + PUSH_TIP_M;
        // over the start as high as the arm reaches there (the stem stands a blade's length behind the dough, for a
        // carry away from the robot near its base, where the arm cannot reach high)
        let over = [SAFE_HEIGHT_M, 0.09, 0.06].into_iter().map(|z| at(start, z.max(top + APPROACH_M)));
        let over = over.into_iter().find(|p| self.reachable(p)).unwrap_or_else(|| at(start, top + APPROACH_M));
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&at(start, top + APPROACH_M), TRAVEL_SPEED, false, |_, _| ())?;
        let mut substeps = self.travel(&at(start, low), PRESS_SPEED, true, &mut each)?;
        let end = start + dir * (PUSH_START_GAP_M + way.norm());
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        for k in 1..=KEYFRAMES {
            let p = start.lerp(&end, k as f32 / KEYFRAMES as f32);
            substeps += self.travel(&at(p, low), PRESS_SPEED, true, &mut each)?;
            keyframes.push(self.keyframe());
        }
        let off = end - dir * PUSH_START_GAP_M;
        substeps += self.travel(&at(off, low), PRESS_SPEED, true, &mut each)?;
        substeps += self.travel(&at(off, top + APPROACH_M), PRESS_SPEED, true, &mut each)?;
        substeps += self.settle(2000);
        self.travel(&at(off, SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }

    /// The held spatula's action `{x, y}` (fetch it first): the dough lifted off the table, carried by (x, y) and
    /// set down; the large spatula, as the reference's, carries the filling instead when there is one (its blade
    /// lifts whatever it reaches on the way, as a real one). The blade, level, comes down on the dough's far side from the robot ([`PUSH_START_GAP_M`] short of
    /// it) to [`SPATULA_CLEARANCE_M`] over the table and slides under it towards the robot's base until its leading
    /// edge is
    /// [`SCOOP_BEYOND_M`] past the far side (or, for a dough longer than the blade, until the stem is
    /// [`STEM_CLEARANCE_M`] from the near side); lifts [`SPATULA_LIFT_M`]; carries the dough by (x, y) at
    /// [`CARRY_SPEED`]; comes down until its leading edge is [`SET_DOWN_EDGE_M`] over the table (over the open mold:
    /// its rims) and sets the piece down. The dough it sets down a peel's way: the level blade pulls back out from
    /// under it along its plane at [`TRAVEL_SPEED`], and the dough comes down flat, [`PEEL_DRAG_M`] back (the carry
    /// goes that much further). The filling it lets roll off a turner's way: the blade tilts its leading edge down by
    /// [`SET_DOWN_TILT_RAD`] about that edge (its friction, [`crate::rigid::SPATULA_FRICTION`], is below the tilt's
    /// tangent), then pulls out along its plane. It then backs off and lifts. Refused for a dough the blade would hold
    /// less than three quarters of. (The reference's spatulas take {x, y} at the dough's centre and carry to the mold;
    /// a carry by (x, y) is our reading for the cell.)
    /// 15 keyframes: 5 sliding under, 2 lifting, 3 carrying, 1 coming down, 3 pulling out (or tilting), 1 when the
    /// piece has come off.
    pub fn carry(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, _, _) = self.ready_for("carry", &[ToolCategory::Planar], "a spatula", params)?;
        let Some(blade) = spatula_blade(tool) else {
            return Err(SimError::WrongTool { doing: "carry", held: tool, wants: "a spatula" });
        };
        // what it carries: the reference's large spatula the filling, when there is one; else the dough
        let start = self.dough.filling_start();
        let x = self.dough.positions();
        let carries_filling = tool == ToolKind::SpatulaLarge && start < x.len();
        let piece = if carries_filling { &x[start..] } else { &x[..start] };
        let centre = piece.iter().sum::<Vector3<f32>>() / piece.len().max(1) as f32;
        let piece_top = piece.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let way = Vector3::new(params[0], params[1], 0.0);
        // the blade slides under towards the robot's base, its stem on the far side: from the near side the stem
        // would stand a blade's length behind the dough, near the base, where the arm cannot reach down
        let dir = Vector3::new(-centre.x, -centre.y, 0.0).try_normalize(1e-6).unwrap_or(-Vector3::x());
        // the blade's forward (tool x, world (cos yaw, sin yaw) once the tool points down) along `dir`
        let yaw = dir.y.atan2(dir.x);
        let along = |p: &Vector3<f32>| (p - centre).dot(&dir);
        let back = piece.iter().map(along).fold(f32::MAX, f32::min);
        let front = piece.iter().map(along).fold(f32::MIN, f32::max);
        let length = front - back;
        let lead = blade.leading_x_m();
        // how far the leading edge slides from PUSH_START_GAP_M short of the near side
        let room = lead - robocook_core::tool::SPATULA_STEM_RADIUS_M - STEM_CLEARANCE_M;
        let slide = (length + SCOOP_BEYOND_M).min(room) + PUSH_START_GAP_M;
        if room < 0.75 * length {
            let reason = format!(
                "the dough is {:.1} cm long along the carry: {}'s {:.0} cm blade would hold under three quarters of it",
                100.0 * length,
                tool.name(),
                100.0 * blade.side_m
            );
            return Err(SimError::BadInput { what: "carry", reason });
        }
        // the dough has lain at rest on the table: its stress relaxes before the blade lifts it (Mpm::relax)
        self.dough.relax();
        let table = self.dough.table.map_or(0.0, |t| t.height);
        let top = piece_top;
        // the tool frame with the leading edge's middle over `edge` (x, y) and the blade's underside at `tip_z`
        let at = |edge: Vector3<f32>, tip_z: f32| {
            let tip = edge - dir * lead;
            Self::tool_with_tip_at(tool, Vector3::new(tip.x, tip.y, tip_z), yaw)
        };
        let start = centre + dir * (back - PUSH_START_GAP_M);
        let low = table + SPATULA_CLEARANCE_M;
        // over the start as high as the arm reaches there (the stem stands a blade's length behind the dough, for a
        // carry away from the robot near its base, where the arm cannot reach high)
        let over = [SAFE_HEIGHT_M, 0.09, 0.06].into_iter().map(|z| at(start, z.max(top + APPROACH_M)));
        let over = over.into_iter().find(|p| self.reachable(p)).unwrap_or_else(|| at(start, top + APPROACH_M));
        self.travel(&over, TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&at(start, top + APPROACH_M), TRAVEL_SPEED, false, |_, _| ())?;
        let mut substeps = self.travel(&at(start, low), PRESS_SPEED, true, &mut each)?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        // straight legs of the leading edge: (to, tip z, speed, keyframes)
        let under = start + dir * slide;
        // the edge is carried beyond where the piece's centre goes by how far setting it down drags it back: off the
        // tilted blade the filling slides down until it rests across the edge, its centre within a few mm of it, and
        // pulling out drags the part still on the blade back by about a cm (measured at 6 mm cells, carries of 4 cm
        // three ways); peeled, the dough comes back [`PEEL_DRAG_M`]
        let end = centre + way + dir * if carries_filling { PULL_OUT_DRAG_M } else { PEEL_DRAG_M };
        let lifted = low + SPATULA_LIFT_M;
        // over the open mold the edge comes down onto its rims, not the table
        let perp = Vector3::z().cross(&dir);
        let over_mold = self.rigid.mold_angle().is_some_and(|_| {
            let mold = robocook_core::tool::mold_spec();
            let c = mold.world_from_mold.translation.vector;
            (-5..=5).any(|k| {
                let q = end + perp * (0.1 * k as f32 * blade.side_m);
                (q.x - c.x).hypot(q.y - c.y) < mold.radius_m
            })
        });
        let floor = if over_mold { table.max(robocook_core::tool::MOLD_RIM_M) } else { table };
        let set = floor + SET_DOWN_EDGE_M - blade.half_thickness_m;
        let legs = [
            (start, under, low, low, PRESS_SPEED, 5),
            (under, under, low, lifted, PRESS_SPEED, 2),
            (under, end, lifted, lifted, CARRY_SPEED, 3),
            (end, end, lifted, set, PRESS_SPEED, 1),
        ];
        for (from, to, z0, z1, speed, frames) in legs {
            for k in 1..=frames {
                let s = k as f32 / frames as f32;
                substeps += self.travel(&at(from.lerp(&to, s), z0 + (z1 - z0) * s), speed, true, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        let level = self.rigid.tool_pose(tool);
        if carries_filling {
            // the tilt, about the leading edge, in steps of at most 3 degrees (straight legs between them stay near
            // the arc), the edge kept where it is
            let edge = (level * nalgebra::Point3::new(lead, 0.0, blade.z_top_m + 2.0 * blade.half_thickness_m)).coords;
            let tilt_axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&dir));
            let tilted = |a: f32| {
                let r = nalgebra::UnitQuaternion::from_axis_angle(&tilt_axis, a);
                let t = edge + r * (level.translation.vector - edge);
                Isometry3::from_parts(Translation3::from(t), r * level.rotation)
            };
            let (tilt_frames, steps) = (3, (SET_DOWN_TILT_RAD / 3f32.to_radians()).ceil() as usize);
            for k in 1..=steps {
                substeps +=
                    self.travel(&tilted(SET_DOWN_TILT_RAD * k as f32 / steps as f32), PRESS_SPEED, true, &mut each)?;
                if (k * tilt_frames).is_multiple_of(steps)
                    || (k * tilt_frames) / steps > ((k - 1) * tilt_frames) / steps
                {
                    keyframes.push(self.keyframe());
                }
            }
            // held tilted while the dough slides off and comes to rest
            substeps += self.hold(SLIDE_OFF_S, SLID_OFF_SPEED, &mut each)?;
            keyframes.push(self.keyframe());
            // out from under what still lies on it, quickly along its own plane (slowly, or straight up, it dragged
            // that part along by about a cm), then up, and level in the air
            let off = tilted(SET_DOWN_TILT_RAD);
            let forward = off.rotation * Vector3::x();
            let out =
                Isometry3::from_parts(Translation3::from(off.translation.vector - forward * PULL_OUT_M), off.rotation);
            substeps += self.travel(&out, TRAVEL_SPEED, true, &mut each)?;
            let back_off = lift(&out, APPROACH_M);
            substeps += self.travel(&back_off, PRESS_SPEED, true, &mut each)?;
        } else {
            // a peel's way: the level blade pulls out from under the dough along its own plane, backwards, at
            // [`TRAVEL_SPEED`], and the dough comes down onto what is under it as it was on the blade (slid off a
            // tilted blade, a rolled skin crumpled into three layers as its front met the mold)
            let pull = blade.side_m + PEEL_BEYOND_M;
            for k in 1..=3 {
                let t = level.translation.vector - dir * (pull * k as f32 / 3.0);
                substeps += self.travel(
                    &Isometry3::from_parts(Translation3::from(t), level.rotation),
                    TRAVEL_SPEED,
                    true,
                    &mut each,
                )?;
                keyframes.push(self.keyframe());
            }
            let fall = (PEEL_FALL_S / self.dough.params.dt).ceil() as usize;
            substeps += self.settle_after(fall, 2 * fall + 2000);
            keyframes.push(self.keyframe());
            let out = self.rigid.tool_pose(tool);
            substeps += self.travel(&lift(&out, APPROACH_M), PRESS_SPEED, true, &mut each)?;
        }
        substeps += self.settle(2000);
        let up = [SAFE_HEIGHT_M, 0.09, 0.06].map(|z| at(end - dir * PUSH_START_GAP_M, z.max(top + APPROACH_M)));
        // levelled on the way up (raised tilted, the wrist ran out of reach over the mold's side of the dough)
        if let Some(up) = up.iter().find(|p| self.reachable(p)) {
            self.travel(up, TRAVEL_SPEED, false, |_, _| ())?;
        }
        debug_assert_eq!(keyframes.len(), KEYFRAMES);
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }

    /// The held hook's precoded action (fetch it first; no parameters): the reference's "hook the mold handle, close
    /// the mold, press the handle, open the mold". The mold must be on the table ([`RigidCell::place_mold`]) and
    /// open. The hook comes down onto the handle, catches it ([`RigidCell::hook_mold`]), turns the lid half a turn
    /// about the hinge onto the base (the handle along its arc at [`PRESS_SPEED`]), holds it closed for
    /// [`MOLD_PRESS_S`] (the rims press the skin's edge), opens it again twice as fast, lets go and lifts. The dough
    /// feels both halves throughout. 15 keyframes: 8 closing, 1 pressed, 6 opening.
    pub fn close_mold(&mut self, mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        match self.rigid.held() {
            Some(ToolKind::Hook) => {}
            Some(held) => return Err(SimError::WrongTool { doing: "hook", held, wants: "the hook" }),
            None => return Err(SimError::NoToolHeld { doing: "hook", wants: "the hook" }),
        }
        self.can_act(ToolKind::Hook, &[])?;
        // the tool frame, pointing down, its hooked end along world x, with its grip point at `grip`
        let down = Self::tool_with_tip_at(ToolKind::Hook, Vector3::zeros(), 0.0).rotation;
        let at = |grip: nalgebra::Point3<f32>| {
            let g = down * Vector3::from(crate::rigid::HOOK_GRIP_IN_TOOL);
            Isometry3::from_parts(Translation3::from(grip.coords - g), down)
        };
        let handle = RigidCell::handle_at(0.0);
        let above = |p: nalgebra::Point3<f32>, dz: f32| p + Vector3::new(0.0, 0.0, dz);
        self.travel(&at(above(handle, SAFE_HEIGHT_M)), TRAVEL_SPEED, false, |_, _| ())?;
        let mut substeps = self.travel(&at(handle), PRESS_SPEED, true, &mut each)?;
        self.rigid.hook_mold()?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let pi = std::f32::consts::PI;
        // along the handle's arc in steps of 3 degrees, keyframes evenly among them
        let mut turn =
            |cell: &mut Self, from: f32, to: f32, speed: f32, frames: usize, keyframes: &mut Vec<Keyframe>| {
                let steps = ((to - from).abs() / 3f32.to_radians()).ceil() as usize;
                let mut n = 0;
                for k in 1..=steps {
                    let a = from + (to - from) * k as f32 / steps as f32;
                    n += cell.travel(&at(RigidCell::handle_at(a)), speed, true, &mut each)?;
                    if k * frames / steps > (k - 1) * frames / steps {
                        keyframes.push(cell.keyframe());
                    }
                }
                Ok::<usize, SimError>(n)
            };
        substeps += turn(self, 0.0, pi, PRESS_SPEED, KEYFRAMES.div_ceil(2), &mut keyframes)?;
        substeps += self.hold(MOLD_PRESS_S, REST_SPEED, |_, _| ())?;
        keyframes.push(self.keyframe());
        substeps += turn(self, pi, 0.0, 2.0 * PRESS_SPEED, KEYFRAMES / 2 - 1, &mut keyframes)?;
        self.rigid.unhook_mold();
        substeps += self.settle(2000);
        self.travel(&at(above(handle, SAFE_HEIGHT_M)), TRAVEL_SPEED, false, |_, _| ())?;
        debug_assert_eq!(keyframes.len(), KEYFRAMES);
        Ok(ActionRecord { tool: ToolKind::Hook, params: Vec::new(), keyframes, substeps })
    }

    /// Whether `tool` can act with `params` in the cell as it is, checked before anything moves (before fetching
    /// the tool): the parameters against the tool's bounds for the dough as it is ([`Cell::limits`]), the tool
    /// simulated, and for the hook the mold on the table and open.
    pub fn can_act(&self, tool: ToolKind, params: &[f32]) -> Result<(), SimError> {
        let (extent, _, _) = self.dough_extent();
        self.check(tool, params, extent)?;
        if !is_simulated(tool) {
            return Err(SimError::NotSimulated { tool });
        }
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

    /// The arm held still for `seconds` with its tool, the dough simulated while a collider is near it, and after the
    /// first third of the time until it is at rest (all but a hundredth of its particles slower than `rest_speed`).
    /// Returns the MPM substeps run.
    fn hold(
        &mut self,
        seconds: f32,
        rest_speed: f32,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<usize, SimError> {
        let dt = self.dough.params.dt;
        let n = (seconds / dt).ceil() as usize;
        let (q, w) = (self.rigid.configuration(), self.rigid.gripper_width());
        let mut substeps = 0;
        for k in 0..n {
            // at rest: all but a hundredth of the particles (a few stray ones ring on) slower than `rest_speed`
            let v = self.dough.velocities();
            if 3 * k > n && v.iter().filter(|v| v.norm() >= rest_speed).count() * 100 < v.len() {
                break;
            }
            self.rigid.move_arm(q, w, dt)?;
            if ContactWatch::step(&self.rigid, &mut self.dough) {
                substeps += 1;
            }
            each(&self.rigid, &self.dough);
        }
        self.dough.bodies.clear();
        Ok(substeps)
    }

    /// Opens or closes the held gripper to `width` at `speed` (m/s of width), the arm still, the dough simulated
    /// along whenever a collider is within [`CONTACT_MARGIN_M`] of it. Returns the MPM substeps run.
    fn squeeze(&mut self, width: f32, speed: f32, mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<usize, SimError> {
        let dt = self.dough.params.dt;
        let w0 = self.rigid.gripper_width();
        let n = (((width - w0).abs() / (speed * dt)).ceil() as usize).max(1);
        let q = self.rigid.configuration();
        let mut substeps = 0;
        for k in 1..=n {
            let w = w0 + (width - w0) * k as f32 / n as f32;
            self.rigid.move_arm(q, w, dt)?;
            if ContactWatch::step(&self.rigid, &mut self.dough) {
                substeps += 1;
            }
            each(&self.rigid, &self.dough);
        }
        self.dough.bodies.clear();
        Ok(substeps)
    }

    /// A gripper action `{r, theta, d}` with the held gripper (fetch it first), as the reference's planner places it:
    /// the gripper's centre at the dough's centre + r (-sin(theta - pi/4), cos(theta - pi/4)), the fingers closing
    /// along (-sin(theta + pi/4), cos(theta + pi/4)) until the two finger frames are `d` apart, then opening. The
    /// fingers come down open beside the dough until their tips are [`GRIP_TIP_M`] above its lowest point, close,
    /// open to where they started, and lift. 15 keyframes: 8 while closing, 7 while opening.
    pub fn grip(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, bottom) = self.ready_for("grip", &[ToolCategory::Gripper], "a gripper", params)?;
        let (r, theta, d) = (params[0], params[1], params[2]);
        let quarter = std::f32::consts::FRAC_PI_4;
        let c = Vector3::new(centre.x - r * (theta - quarter).sin(), centre.y + r * (theta - quarter).cos(), 0.0);
        // the tool's x axis (its fingers' axis) along the closing direction; a symmetric gripper turned by half a
        // turn is the same gripper, so it takes the turn nearer the arm's comfortable wrist angle
        let yaw = theta + 3.0 * quarter;
        let yaw = if tool == ToolKind::GripperAsym { yaw } else { half_turn_wrapped(yaw) };
        let at = |tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(c.x, c.y, tip_z), yaw);
        // open wide enough to clear the dough along the closing direction (the inner gap is about width + 2.1 cm)
        let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let reach = self.dough.dough_positions().iter().map(|p| ((p - c).dot(&axis)).abs()).fold(0.0f32, f32::max);
        let open = (2.0 * (reach + APPROACH_M) - robocook_core::tool::FINGER_INNER_OFFSET_M)
            .clamp(d, crate::rigid::OPEN_WIDTH_M);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        self.travel(&at(SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        self.squeeze(open, TRAVEL_SPEED, |_, _| ())?;
        self.travel(&at(top + APPROACH_M), TRAVEL_SPEED, false, |_, _| ())?;
        // beside the dough, not on it: down and back up at the travel speed's half, the dough simulated along
        let beside = 0.5 * TRAVEL_SPEED;
        let mut substeps = self.travel(&at(bottom + GRIP_TIP_M), beside, true, &mut each)?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        // closing and opening at GRIP_SPEED
        for (goal, frames) in [(d, KEYFRAMES.div_ceil(2)), (open, KEYFRAMES / 2)] {
            let from = self.rigid.gripper_width();
            for k in 1..=frames {
                let w = from + (goal - from) * k as f32 / frames as f32;
                substeps += self.squeeze(w, GRIP_SPEED, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        substeps += self.travel(&at(top + APPROACH_M), beside, true, &mut each)?;
        substeps += self.settle(2000);
        self.travel(&at(SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }

    /// A roller action `{x, y, z, theta}` with the held roller (fetch it first), as the reference parameterises
    /// it: the roller comes down over the dough's centre offset by (x, y) until its lowest point is `z` above the
    /// dough's lowest point (the first part presses), then rolls [`ROLL_DISTANCE_M`] along the direction `theta`
    /// (from world x towards y) at that height, its axis across the way, turning freely on its handle (the surface
    /// under it does not slide: it spins at speed / radius), and lifts. 15 keyframes, shared between the press and
    /// the roll in proportion to their lengths (at least one each).
    pub fn roll(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, bottom) = self.ready_for("roll", &[ToolCategory::Roller], "a roller", params)?;
        let (x, y, z, theta) = (params[0], params[1], params[2], params[3]);
        let way = Vector3::new(theta.cos(), theta.sin(), 0.0);
        // the roller's axis is the tool's x: across the way (either way round: the spin follows the way)
        let yaw = half_turn_wrapped(theta + std::f32::consts::FRAC_PI_2);
        let (radius, axis_point) = roller_axis(tool);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let start = Vector3::new(centre.x + x, centre.y + y, 0.0);
        let at = |p: Vector3<f32>, tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(p.x, p.y, tip_z), yaw);
        self.travel(&at(start, SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        self.travel(&at(start, top + APPROACH_M), TRAVEL_SPEED, false, |_, _| ())?;
        let target = bottom + z;
        let press = (top + APPROACH_M - target).max(0.0);
        let press_frames =
            ((KEYFRAMES as f32 * press / (press + ROLL_DISTANCE_M)).round() as usize).clamp(1, KEYFRAMES - 1);
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let mut substeps = 0;
        for k in 1..=press_frames {
            let tip = top + APPROACH_M - press * k as f32 / press_frames as f32;
            substeps += self.travel(&at(start, tip), PRESS_SPEED, true, &mut each)?;
            keyframes.push(self.keyframe());
        }
        // rolling without slipping along `way`: the spin about the axis is speed / radius about z x way
        let spin = Vector3::z().cross(&way) * (PRESS_SPEED / radius);
        self.rigid.spin_held(Some((axis_point, spin)));
        let roll_frames = KEYFRAMES - press_frames;
        let mut rolled = Ok(());
        for k in 1..=roll_frames {
            let p = start + way * (ROLL_DISTANCE_M * k as f32 / roll_frames as f32);
            match self.travel(&at(p, target), PRESS_SPEED, true, &mut each) {
                Ok(n) => substeps += n,
                Err(e) => {
                    rolled = Err(e);
                    break;
                }
            }
            keyframes.push(self.keyframe());
        }
        self.rigid.spin_held(None);
        rolled?;
        let end = start + way * ROLL_DISTANCE_M;
        substeps += self.travel(&at(end, top + APPROACH_M), PRESS_SPEED, true, &mut each)?;
        substeps += self.settle(2000);
        self.travel(&at(end, SAFE_HEIGHT_M), TRAVEL_SPEED, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }

    /// The held tool's action with `params`: [`Cell::press`] for presses and punches, [`Cell::grip`] for grippers,
    /// [`Cell::roll`] for rollers, [`Cell::cut`] for the knife and the circle cutter, [`Cell::push`] for the pusher.
    /// Other tools are refused
    /// ([`is_simulated`]).
    pub fn act(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let tool = self.rigid.held().ok_or(SimError::NoToolHeld { doing: "act", wants: "one" })?;
        match tool.category() {
            ToolCategory::Press | ToolCategory::Punch => self.press(params, each),
            ToolCategory::Gripper => self.grip(params, each),
            ToolCategory::Roller => self.roll(params, each),
            _ if cuts(tool) => self.cut(params, each),
            _ if tool == ToolKind::Pusher => self.push(params, each),
            _ if spatula_blade(tool).is_some() => self.carry(params, each),
            ToolCategory::Precoded => {
                check_count(tool, params)?;
                self.close_mold(each)
            }
            _ => Err(SimError::NotSimulated { tool }),
        }
    }

    /// Before an action: the held tool, which must be of one of `categories` (`kind` names them), and `params`
    /// checked against the dough as it is ([`Cell::limits`]). Returns the tool, the dough's centre and lowest point.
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

    fn check(&self, tool: ToolKind, params: &[f32], extent: DoughExtent) -> Result<(), SimError> {
        match self.limits {
            ActionLimits::Planner => check_params(tool, params, extent),
            ActionLimits::Robot => check_robot_limits(tool, params, extent),
        }
    }

    /// Perturbs the dough between actions, as RoboCook's robustness experiments do behind the planner's back, and
    /// lets it come to rest: [`Perturbation::Fold`] folds the half beyond a seeded line through the dough's centre
    /// over onto the other half (a turn of half a circle about the line at the top), [`Perturbation::AddPiece`] drops a
    /// 2.4 x 2.4 x 1.2 cm piece onto a seeded spot of the top, [`Perturbation::Blob`] replaces the dough by a random
    /// lumpy blob of about the same volume where the dough was. The dough comes out undeformed (it is plastic: it
    /// keeps no memory of the shape it had); the arm stays where it is (at its travel height between actions).
    /// Returns the substeps of the settling.
    pub fn perturb(&mut self, kind: Perturbation, seed: u64) -> Result<usize, SimError> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let spacing = self.dough.particle_volume().cbrt();
        let (_, centre, _) = self.dough_extent();
        let x = self.dough.positions();
        let top = x.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let new: Vec<Vector3<f32>> = match kind {
            Perturbation::Fold => {
                let angle = std::f32::consts::TAU * rng.random::<f32>();
                let u = Vector3::new(angle.cos(), angle.sin(), 0.0);
                x.iter()
                    .map(|p| {
                        let s = (p - centre).dot(&u);
                        if s > 0.0 {
                            Vector3::new(p.x - 2.0 * s * u.x, p.y - 2.0 * s * u.y, 2.0 * top - p.z)
                        } else {
                            *p
                        }
                    })
                    .collect()
            }
            Perturbation::AddPiece => {
                let lo = x.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
                let hi = x.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
                let counts = PIECE_SIZE_M.map(|s| (s / spacing).round().max(1.0));
                let size = Vector3::from_fn(|a, _| counts[a] * spacing);
                // the piece's centre over the dough's footprint, at least half the piece inside it
                let mut at = |a: usize| {
                    let (l, h) = (lo[a] + 0.5 * size[a].min(hi[a] - lo[a]), hi[a] - 0.5 * size[a].min(hi[a] - lo[a]));
                    l + (h - l).max(0.0) * rng.random::<f32>()
                };
                let c = Vector3::new(at(0), at(1), top + spacing + 0.5 * size.z);
                let (piece, _) = crate::dough::block(c - size / 2.0, c + size / 2.0, spacing, seed);
                x.iter().copied().chain(piece).collect()
            }
            Perturbation::Blob => {
                let volume = x.len() as f64 * self.dough.particle_volume() as f64;
                let half = Vector3::from(scene::BLOCK_SIZE) / 2.0;
                let ellipsoid = 4.0 / 3.0 * std::f64::consts::PI * half.product() as f64;
                let half = half * (volume / ellipsoid).cbrt() as f32;
                crate::dough::blob([centre.x, centre.y], half, spacing, seed).0
            }
        };
        self.dough.bodies.clear();
        self.dough.blade = None;
        self.dough.reshape(new)?;
        // the reshaped dough has no scraps of its own to clear
        self.last_cut = None;
        // at least a tenth of a second, so that what fell has started to fall before the rest check
        let first = (0.1 / self.dough.params.dt).ceil() as usize;
        for _ in 0..first {
            self.dough.substep();
        }
        Ok(first + self.settle(SETTLE_AFTER_PERTURBATION))
    }

    /// Drops a ball of the dumpling's filling (`material`, e.g. the shipped `filling`) of `diameter` (m) with its
    /// centre over (x, y), its bottom [`FILLING_DROP_M`] over whatever is there (the table, the mold, the dough:
    /// the highest particle or mold point within its radius), and lets it come to rest ([`Mpm::add_filling`]).
    /// Refused (nothing changes): a diameter outside [`FILLING_DIAMETER_M`], a ball outside the grid, another
    /// filling material there already. Returns the substeps of the settling.
    pub fn add_filling(&mut self, xy: [f32; 2], diameter: f32, material: Material) -> Result<usize, SimError> {
        if !FILLING_DIAMETER_M.contains(&diameter) {
            return Err(SimError::BadInput {
                what: "filling",
                reason: format!(
                    "a diameter of {diameter} m: {} to {} m",
                    FILLING_DIAMETER_M.start(),
                    FILLING_DIAMETER_M.end()
                ),
            });
        }
        let r = diameter / 2.0;
        let under = |p: &Vector3<f32>| (p.x - xy[0]).hypot(p.y - xy[1]) < r;
        let mut floor = self.dough.table.map_or(0.0, |t| t.height);
        floor = self.dough.positions().iter().filter(|p| under(p)).map(|p| p.z).fold(floor, f32::max);
        if let Some(mold) = self.rigid.mold_angle().map(|_| robocook_core::tool::mold_spec()) {
            let c = mold.world_from_mold.translation.vector;
            if (xy[0] - c.x).hypot(xy[1] - c.y) < mold.radius_m + r {
                floor = floor.max(robocook_core::tool::MOLD_FLOOR_M);
            }
        }
        let spacing = self.dough.particle_volume().cbrt();
        let centre = Vector3::new(xy[0], xy[1], floor + FILLING_DROP_M + r);
        let ball = crate::dough::block(centre.add_scalar(-r), centre.add_scalar(r), spacing, self.seed ^ 0xF111)
            .0
            .into_iter()
            .filter(|p| (p - centre).norm() <= r)
            .collect::<Vec<_>>();
        self.dough.add_filling(ball, material)?;
        // at least a tenth of a second for it to start falling, then until all is at rest, the colliders near it
        // (the mold) as boundaries
        let mut substeps = 0;
        let (q, w) = (self.rigid.configuration(), self.rigid.gripper_width());
        for k in 0..SETTLE_AFTER_PERTURBATION {
            if k as f32 * self.dough.params.dt > 0.1 && self.dough.velocities().iter().all(|v| v.norm() < REST_SPEED) {
                break;
            }
            self.rigid.move_arm(q, w, self.dough.params.dt)?;
            if !ContactWatch::step(&self.rigid, &mut self.dough) {
                self.dough.substep();
            }
            substeps += 1;
        }
        Ok(substeps)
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
/// (its sensor noise drawn from `seed` and the number): [`Cell::observe`], also usable in the middle of an action.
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

/// How far off the simulated dough's size a planner's view of it may be, m: a planner plans from the cameras, and the
/// perceived surface stands about half a particle spacing outside the particles the cell measures (the volume they
/// stand for), plus the depth noise (measured on a rolled sheet: the perceived top 1.5-2 mm over the particles'; on
/// the pressed 1.8 cm piece, 1.2 mm under). [`check_params`] widens the bounds that depend on the dough's size by it.
pub const PERCEPTION_TOLERANCE_M: f32 = 0.002;

/// Checks an action's parameters against the tool's bounds for the dough as it is, those that depend on the dough's
/// size widened by [`PERCEPTION_TOLERANCE_M`] (fixed bounds are held exactly).
pub fn check_params(tool: ToolKind, params: &[f32], dough: DoughExtent) -> Result<(), SimError> {
    use robocook_core::tool::ParamBound;
    let space = &tool_spec(tool).action_space;
    check_count(tool, params)?;
    let t = PERCEPTION_TOLERANCE_M;
    let bounds = space.bounds(dough).into_iter().zip(&space.params).map(|([lo, hi], spec)| match spec.bound {
        ParamBound::Fixed(..) => [lo, hi],
        ParamBound::DoughHalfExtent => [lo - t, hi + t],
        // never into the table
        ParamBound::DoughHeight(..) => [(lo - t).max(0.0).min(lo), hi + t],
        // the gripper's widest stays exact
        ParamBound::FingerGap(_, widest) => [lo, (hi + t).min(widest).max(lo)],
    });
    for ((v, spec), [lo, hi]) in params.iter().zip(&space.params).zip(bounds) {
        if !v.is_finite() || *v < lo - 1e-6 || *v > hi + 1e-6 {
            return Err(SimError::ParamOutOfBounds {
                tool,
                name: spec.name,
                value: *v,
                lo,
                hi,
                bounds: crate::Bounds::Planner,
            });
        }
    }
    if tool == ToolKind::Pusher && params[0].hypot(params[1]) < MIN_PUSH_M {
        return Err(SimError::PushTooShort { length_m: params[0].hypot(params[1]), min_m: MIN_PUSH_M });
    }
    Ok(())
}

/// How far over the dough's lowest point the pusher's edge moves, m: low enough to take a 3 mm skin along whole.
pub const PUSH_TIP_M: f32 = 0.0005;

/// The shortest push the pusher makes, m.
pub const MIN_PUSH_M: f32 = 0.001;

/// Whether `tool` cuts the dough with a blade ([`Cell::cut`]): the knife and the circle cutter.
pub fn cuts(tool: ToolKind) -> bool {
    matches!(tool, ToolKind::CutterPlanar | ToolKind::CutterCircular)
}

/// Whether the cell simulates `tool`'s action ([`Cell::act`]): grippers, presses, punches, rollers, the cutters and
/// the pusher so far.
pub fn is_simulated(tool: ToolKind) -> bool {
    cuts(tool)
        || tool == ToolKind::Pusher
        || spatula_blade(tool).is_some()
        || tool == ToolKind::Hook
        || matches!(
            tool.category(),
            ToolCategory::Gripper | ToolCategory::Press | ToolCategory::Punch | ToolCategory::Roller
        )
}

/// Why `tool`'s action cannot run in the cell.
pub fn not_simulated(tool: ToolKind) -> String {
    SimError::NotSimulated { tool }.to_string()
}

/// The parameter count of `tool`'s action.
fn check_count(tool: ToolKind, params: &[f32]) -> Result<(), SimError> {
    let space = &tool_spec(tool).action_space;
    if params.len() == space.params.len() {
        return Ok(());
    }
    let names = space.params.iter().map(|p| p.name).collect();
    Err(SimError::ParamCount { tool, names, got: params.len() })
}

/// `yaw` plus a whole number of half turns, in [-pi/2, pi/2): for tools that look the same turned by half a turn,
/// the wrist angle nearest the middle of the Panda's last joint's range.
fn half_turn_wrapped(yaw: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    (yaw + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2
}

/// Each of `points`' connected component, two points joined when closer than `r`, as the index of one point of it
/// (a union-find over a hash grid of cell `r`): what a cut leaves in how many pieces, which is the largest.
pub fn component_labels(points: &[Vector3<f32>], r: f32) -> Vec<usize> {
    use std::collections::HashMap;
    let mut parent: Vec<usize> = (0..points.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let cell = |p: &Vector3<f32>| [0, 1, 2].map(|a| (p[a] / r).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in points.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    for (i, p) in points.iter().enumerate() {
        let c = cell(p);
        for d in 0..27i64 {
            let n = [c[0] + d % 3 - 1, c[1] + d / 3 % 3 - 1, c[2] + d / 9 - 1];
            for &j in grid.get(&n).map_or(&[][..], |v| &v[..]) {
                if j > i && (points[j] - p).norm() < r {
                    let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                    parent[a] = b;
                }
            }
        }
    }
    (0..points.len()).map(|i| root(&mut parent, i)).collect()
}

/// Which of `points` belong to their largest piece ([`component_labels`], joined when closer than `link`).
fn largest_piece(points: &[Vector3<f32>], link: f32) -> Vec<bool> {
    let labels = component_labels(points, link);
    let mut sizes = std::collections::HashMap::new();
    for &l in &labels {
        *sizes.entry(l).or_insert(0usize) += 1;
    }
    let biggest = sizes.into_iter().max_by_key(|&(l, n)| (n, std::cmp::Reverse(l))).map(|(l, _)| l);
    labels.iter().map(|&l| Some(l) == biggest).collect()
}

/// Refuses a grid spacing outside [`DX_RANGE_M`].
pub fn check_dx(dx: f32) -> Result<(), SimError> {
    if DX_RANGE_M.contains(&dx) {
        return Ok(());
    }
    Err(SimError::SettingOutOfRange { what: "dx (m)", value: dx, lo: *DX_RANGE_M.start(), hi: *DX_RANGE_M.end() })
}

/// A roller's radius and a point of its axis in the tool frame: its mesh is a cylinder along the tool's x, its lowest
/// point (the tip, along the tool's z) one radius from the axis.
fn roller_axis(tool: ToolKind) -> (f32, nalgebra::Point3<f32>) {
    let spec = tool_spec(tool);
    let ys = spec.parts.iter().flat_map(|p| p.mesh.vertices.iter().map(|v| v.y));
    let (lo, hi) = ys.fold((f32::MAX, f32::MIN), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let radius = 0.5 * (hi - lo);
    (radius, nalgebra::Point3::new(0.0, 0.5 * (lo + hi), spec.tip_z_m - radius))
}

/// Checks an action's parameters against what the arm and the tool can do, looser than the planner's bounds: the
/// count and finiteness as [`check_params`]; offsets from the dough's centre within 5 cm; a gripper's final finger
/// distance from 0 (closed) to fully open; a press's, punch's or roller's tip from the dough's lowest point up to
/// its top.
pub fn check_robot_limits(tool: ToolKind, params: &[f32], dough: DoughExtent) -> Result<(), SimError> {
    check_count(tool, params)?;
    let space = &tool_spec(tool).action_space;
    let out = |name: &'static str, value: f32, lo: f32, hi: f32| SimError::ParamOutOfBounds {
        tool,
        name,
        value,
        lo,
        hi,
        bounds: crate::Bounds::Robot,
    };
    if let Some((v, spec)) = params.iter().zip(&space.params).find(|(v, _)| !v.is_finite()) {
        return Err(out(spec.name, *v, f32::NEG_INFINITY, f32::INFINITY));
    }
    let within = |name: &'static str, v: f32, lo: f32, hi: f32| {
        if v < lo - 1e-6 || v > hi + 1e-6 { Err(out(name, v, lo, hi)) } else { Ok(()) }
    };
    let reach = 0.05;
    match tool.category() {
        ToolCategory::Gripper => {
            within("r", params[0], -reach, reach)?;
            within("d", params[2], 0.0, crate::rigid::OPEN_WIDTH_M)
        }
        ToolCategory::Press | ToolCategory::Punch | ToolCategory::Roller => {
            within("x", params[0], -reach, reach)?;
            within("y", params[1], -reach, reach)?;
            within("z", params[2], 0.0, dough.height_m)
        }
        _ => Ok(()),
    }
}

/// Whether the dough needs simulating, step by step of the arm: when a collider comes within [`CONTACT_MARGIN_M`]
/// of it. The colliders in the dough's box grown by the margin are the candidates; while the dough is at rest (no
/// particle faster than [`REST_SPEED`]) only those within the margin of the box itself count (a finer test than the
/// colliders' own boxes, which for a turned finger reach far beyond it), so a gripper coming down open beside the
/// dough costs no substeps. (The dough does not change while it is not simulated.) A convex hull of the particles
/// would be finer still, but parry's distances of the finger meshes to the hull of 10k particles on a lattice came
/// out wrong both ways (0 for a finger 6 mm away; 6.3 mm for one 6.2 mm away); to a box they are right (tested).
struct ContactWatch;

/// Below this speed of every particle the dough is at rest, m/s.
const REST_SPEED: f32 = 0.002;

impl ContactWatch {
    /// One MPM substep with the colliders near the dough as its boundaries, if any is near; whether it ran.
    fn step(rigid: &RigidCell, dough: &mut Mpm) -> bool {
        let (lo, hi) = contact_box(dough);
        let bodies = rigid.boundaries(lo, hi);
        if bodies.is_empty() {
            return false;
        }
        if dough.velocities().iter().all(|v| v.norm_squared() < REST_SPEED * REST_SPEED) {
            // the dough's own box: the contact box less its margin
            let own = (lo.add_scalar(CONTACT_MARGIN_M), hi.add_scalar(-CONTACT_MARGIN_M));
            if bodies.iter().all(|b| farther_than(b, own, CONTACT_MARGIN_M)) {
                return false;
            }
        }
        dough.bodies = bodies;
        let dx = dough.grid().dx;
        dough.blade = rigid.held().and_then(|t| {
            let mut b = blade_of(t, &rigid.tool_pose(t), dx)?;
            (b.velocity, b.angular_velocity) = rigid.tool_velocity_at(t, b.edge);
            Some(b)
        });
        dough.substep();
        dough.bodies.clear();
        dough.blade = None;
        true
    }
}

/// The blade of a cutting tool (the knife, the circle cutter) or of the pusher's plate (`None` for others) as the
/// dough sees it, the tool at
/// `world_from_tool` ([`robocook_core::tool::KNIFE_BLADE`], [`robocook_core::tool::CIRCLE_CUTTER_WALL`]), on a grid
/// of spacing `dx`: it parts the dough half a cell under its edge.
fn blade_of(tool: ToolKind, world_from_tool: &Isometry3<f32>, dx: f32) -> Option<Blade> {
    let axis = |v: Vector3<f32>| world_from_tool.rotation * v;
    let at = |z: f32| (world_from_tool * nalgebra::Point3::new(0.0, 0.0, z)).coords;
    // a flat blade of the box `b`: its plane across tool y, its edge the box's bottom (the tip)
    let flat = |b: robocook_core::tool::BladeBox| {
        let [half_length, _, half_height] = b.half_extents;
        let shape = BladeShape::Flat { normal: axis(Vector3::y()), along: axis(Vector3::x()), half_length };
        (b.centre_z + half_height, 2.0 * half_height, shape)
    };
    let blade = |edge, up, height, shape, half_kerf| Blade {
        edge,
        up,
        height,
        shape,
        half_kerf,
        below: 0.5 * dx,
        one_sided: false,
        velocity: Vector3::zeros(),
        angular_velocity: Vector3::zeros(),
        friction: 0.0,
    };
    if let Some(s) = spatula_blade(tool) {
        // flat across tool z, its edge the leading edge, reaching back to the stem; what it reaches goes on top
        let middle = s.z_top_m + s.half_thickness_m;
        let edge = (world_from_tool * nalgebra::Point3::new(s.leading_x_m(), 0.0, middle)).coords;
        let shape =
            BladeShape::Flat { normal: axis(-Vector3::z()), along: axis(Vector3::y()), half_length: 0.5 * s.side_m };
        let half_kerf = s.half_thickness_m + 0.25 * dx;
        return Some(Blade {
            one_sided: true,
            friction: crate::rigid::SPATULA_FRICTION,
            ..blade(edge, axis(-Vector3::x()), s.side_m, shape, half_kerf)
        });
    }
    let ((edge_z, height, shape), half_kerf) = match tool {
        ToolKind::CutterPlanar => (flat(robocook_core::tool::KNIFE_BLADE), 0.5 * KNIFE_KERF_M),
        ToolKind::CutterCircular => {
            let w = robocook_core::tool::CIRCLE_CUTTER_WALL;
            let ring = BladeShape::Ring { radius: 0.5 * (w.inner_radius + w.outer_radius) };
            ((w.z1, w.z1 - w.z0, ring), 0.5 * KNIFE_KERF_M)
        }
        // not to cut: its plate is thinner than a cell, and a plate the grid alone holds lets the dough it pushes
        // through (measured: at 4 mm cells the dough ended behind it); as a blade, no particle crosses, and none
        // comes nearer its plane than the plate's own half thickness
        ToolKind::Pusher => (flat(robocook_core::tool::PUSHER_PLATE), PUSHER_HALF_THICKNESS_M),
        _ => return None,
    };
    Some(blade(at(edge_z), axis(-Vector3::z()), height, shape, half_kerf))
}

/// Whether body `b` is more than `margin` from the box `lo..hi` (world frame).
fn farther_than(b: &crate::RigidBoundary, (lo, hi): (Vector3<f32>, Vector3<f32>), margin: f32) -> bool {
    use parry3d::math::{Pose, Vector};
    let (half, centre) = ((hi - lo) / 2.0, (lo + hi) / 2.0);
    let cuboid = parry3d::shape::Cuboid::new(Vector::new(half.x, half.y, half.z));
    let world_box = Pose::from_translation(Vector::new(centre.x, centre.y, centre.z));
    parry3d::query::distance(&b.pose, b.shape.as_ref(), &world_box, &cuboid).is_ok_and(|d| d.distance > margin)
}

/// The dough's bounding box grown by [`CONTACT_MARGIN_M`].
fn contact_box(dough: &Mpm) -> (Vector3<f32>, Vector3<f32>) {
    let x = dough.positions();
    let lo = x.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
    let hi = x.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
    (lo.add_scalar(-CONTACT_MARGIN_M), hi.add_scalar(CONTACT_MARGIN_M))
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
        let mut cell = Cell::new(Material::builtin("dough").unwrap(), 0.008, 0, (64, 36)).unwrap();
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
        let (lo, hi) = contact_box(&dough);
        let (lo, hi) = (lo.add_scalar(CONTACT_MARGIN_M), hi.add_scalar(-CONTACT_MARGIN_M));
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
