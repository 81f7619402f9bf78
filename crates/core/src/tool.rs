//! The catalogue of RoboCook's 15 tools and the dumpling mold.
//!
//! Frames. Every tool has its own frame whose z axis points from the gripper towards the tool's working end (down at
//! the table when held); the working tip is at `tip_z_m` along z. The nine tools with real meshes (grippers, presses,
//! punches, rollers) use the real RoboCook meshes and particle sets (`assets/tools`, MIT, Copyright (c) 2023 Haochen
//! Shi), whose frame is this one. The end-effector pose the system speaks of is the Panda flange (`panda_link8`); the
//! tool frame is the fingertip frame: `world_from_tool = world_from_ee * ee_from_tool()`, a 45 degree turn about z and
//! 0.1034 m along z, as the reference.
//!
//! The six tools without a published mesh (knife, circle cutter, pusher, two spatulas, hook) and the mold are built
//! here from primitive solids, with dimensions chosen for the real dough (an initial block about 6 x 5.5 x 2.4 cm; a
//! rolled skin about 11 x 10 cm): see each `design_*` function. Tool particles are uniform surface samples of each
//! mesh voxel-down-sampled at 6 mm, as the reference; for the real tools the original particle files are used.
use crate::CoreError;
use crate::io::npy_points_from_bytes;
use crate::mesh::{TriMeshData, voxel_downsample};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::sync::OnceLock;

/// Offset of the fingertip (tool) frame from the Panda flange along z, m (Franka's hand TCP).
pub const FINGERTIP_OFFSET_M: f32 = 0.1034;
/// Turn of the hand about the flange's z axis, rad (Franka's hand is mounted at -45 degrees).
pub const HAND_YAW_RAD: f32 = -std::f32::consts::FRAC_PI_4;
/// How much the inner gap between the original gripper fingers' meshes exceeds the distance of the finger frames, m
/// (the reference's `d`; 2 x 10.8 mm on the fingers' particles, taken as 2.1 cm where the cell opens the gripper).
pub const FINGER_INNER_OFFSET_M: f32 = 0.021;
/// Voxel size of the tool particle sampling, m.
pub const TOOL_PARTICLE_VOXEL_M: f32 = 0.006;

/// `ee_from_tool`: the fingertip frame in the flange frame.
pub fn ee_from_tool() -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, FINGERTIP_OFFSET_M),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), HAND_YAW_RAD),
    )
}

/// The 15 tools, named as in the reference.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ToolKind {
    GripperAsym,
    GripperSymRod,
    GripperSymPlane,
    PressSquare,
    PressCircle,
    PunchSquare,
    PunchCircle,
    RollerLarge,
    RollerSmall,
    CutterPlanar,
    CutterCircular,
    Pusher,
    SpatulaSmall,
    SpatulaLarge,
    Hook,
}

/// Tool categories, which decide the action parameterisation and the perception variant.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ToolCategory {
    Gripper,
    Press,
    Punch,
    Roller,
    Planar,
    Precoded,
}

impl ToolKind {
    /// All 15 tools in catalogue order (also the classifier's class order).
    pub const ALL: [ToolKind; 15] = [
        ToolKind::GripperAsym,
        ToolKind::GripperSymRod,
        ToolKind::GripperSymPlane,
        ToolKind::PressSquare,
        ToolKind::PressCircle,
        ToolKind::PunchSquare,
        ToolKind::PunchCircle,
        ToolKind::RollerLarge,
        ToolKind::RollerSmall,
        ToolKind::CutterPlanar,
        ToolKind::CutterCircular,
        ToolKind::Pusher,
        ToolKind::SpatulaSmall,
        ToolKind::SpatulaLarge,
        ToolKind::Hook,
    ];

    /// The reference's name, e.g. `gripper_sym_rod`.
    pub fn name(self) -> &'static str {
        match self {
            ToolKind::GripperAsym => "gripper_asym",
            ToolKind::GripperSymRod => "gripper_sym_rod",
            ToolKind::GripperSymPlane => "gripper_sym_plane",
            ToolKind::PressSquare => "press_square",
            ToolKind::PressCircle => "press_circle",
            ToolKind::PunchSquare => "punch_square",
            ToolKind::PunchCircle => "punch_circle",
            ToolKind::RollerLarge => "roller_large",
            ToolKind::RollerSmall => "roller_small",
            ToolKind::CutterPlanar => "cutter_planar",
            ToolKind::CutterCircular => "cutter_circular",
            ToolKind::Pusher => "pusher",
            ToolKind::SpatulaSmall => "spatula_small",
            ToolKind::SpatulaLarge => "spatula_large",
            ToolKind::Hook => "hook",
        }
    }

    /// The tool of a reference name.
    pub fn from_name(name: &str) -> Result<ToolKind, CoreError> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| CoreError::UnknownTool { name: name.into(), known: Self::ALL.map(|t| t.name()).join(", ") })
    }

    /// Index in [`ToolKind::ALL`].
    pub fn index(self) -> usize {
        Self::ALL.iter().position(|&t| t == self).expect("every kind is in ALL")
    }

    /// Its category.
    pub fn category(self) -> ToolCategory {
        use ToolKind::*;
        match self {
            GripperAsym | GripperSymRod | GripperSymPlane => ToolCategory::Gripper,
            PressSquare | PressCircle => ToolCategory::Press,
            PunchSquare | PunchCircle => ToolCategory::Punch,
            RollerLarge | RollerSmall => ToolCategory::Roller,
            CutterPlanar | CutterCircular | Pusher | SpatulaSmall | SpatulaLarge => ToolCategory::Planar,
            Hook => ToolCategory::Precoded,
        }
    }

    /// True for the 9 tools that have a published mesh and a learned dynamics model in the reference.
    pub fn has_real_mesh(self) -> bool {
        matches!(
            self.category(),
            ToolCategory::Gripper | ToolCategory::Press | ToolCategory::Punch | ToolCategory::Roller
        )
    }
}

impl std::fmt::Display for ToolKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ToolKind {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ToolKind::from_name(s)
    }
}

/// How a part of a tool is placed in the tool frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartMount {
    /// Rigid in the tool frame.
    Fixed,
    /// A gripper finger moved by `+width / 2` along the tool's x axis.
    FingerLeft,
    /// A gripper finger moved by `-width / 2` along the tool's x axis.
    FingerRight,
}

/// One rigid part of a tool: a closed mesh and its particles, in the part's frame.
#[derive(Clone, Debug)]
pub struct ToolPart {
    /// Part name, e.g. `gripper_l`.
    pub name: &'static str,
    /// Closed, outward-oriented mesh, m.
    pub mesh: TriMeshData,
    /// Particles on the surface, m.
    pub particles: Vec<Point3<f32>>,
    /// How the part sits in the tool frame.
    pub mount: PartMount,
}

impl ToolPart {
    /// `tool_from_part` for a gripper opening `width_m` (the distance between the two finger frames).
    pub fn tool_from_part(&self, width_m: f32) -> Isometry3<f32> {
        let dx = match self.mount {
            PartMount::Fixed => 0.0,
            PartMount::FingerLeft => 0.5 * width_m,
            PartMount::FingerRight => -0.5 * width_m,
        };
        Isometry3::translation(dx, 0.0, 0.0)
    }
}

/// The bound of one action parameter, possibly relative to the dough.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamBound {
    /// A fixed range [lo, hi].
    Fixed(f32, f32),
    /// [-R, R] with R half the smaller xy extent of the dough.
    DoughHalfExtent,
    /// [lo, min(R, hi)] with R as above (the gripper's final finger gap).
    FingerGap(f32, f32),
    /// [lo_frac * h, hi_frac * h] with h the dough height.
    DoughHeight(f32, f32),
}

/// One action parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// Name: `r`, `theta`, `d`, `x`, `y`, `z`.
    pub name: &'static str,
    /// Unit: "m" or "rad".
    pub unit: &'static str,
    /// Its range.
    pub bound: ParamBound,
}

/// The extent of the dough that relative bounds refer to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoughExtent {
    /// Half the smaller of the x and y extents, m.
    pub half_min_xy_m: f32,
    /// Height above its lowest point, m.
    pub height_m: f32,
}

/// One action: a tool and its parameters in the tool's action space (see [`ActionSpace`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Action {
    /// The tool.
    pub tool: ToolKind,
    /// Its parameters, in the order of the tool's [`ActionSpace::params`].
    pub params: Vec<f32>,
}

/// A tool's action space: the parameters of one action, each with its bound.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionSpace {
    /// The parameters in order.
    pub params: Vec<ParamSpec>,
    /// Frames per action (15 in the reference).
    pub frames_per_action: u32,
    /// At most this many actions before the next tool decision (4; 5 for rollers).
    pub max_actions: u32,
}

impl ActionSpace {
    /// Concrete [lo, hi] per parameter for a dough of the given extent.
    pub fn bounds(&self, dough: DoughExtent) -> Vec<[f32; 2]> {
        let r = dough.half_min_xy_m;
        self.params
            .iter()
            .map(|p| match p.bound {
                ParamBound::Fixed(lo, hi) => [lo, hi],
                ParamBound::DoughHalfExtent => [-r, r],
                ParamBound::FingerGap(lo, hi) => [lo, r.min(hi).max(lo)],
                ParamBound::DoughHeight(a, b) => [a * dough.height_m, b * dough.height_m],
            })
            .collect()
    }
}

/// Everything the system knows about one tool.
#[derive(Clone, Debug)]
pub struct ToolSpec {
    /// Which tool.
    pub kind: ToolKind,
    /// Its parts (one, or two fingers for grippers).
    pub parts: Vec<ToolPart>,
    /// The working tip along the tool frame's z axis, m.
    pub tip_z_m: f32,
    /// Tool-to-dough edge radius of the dynamics graph, m (0 for tools without a learned model).
    pub dough_radius_m: f32,
    /// The action parameters and their bounds.
    pub action_space: ActionSpace,
    /// `world_from_tool` where the tool stands in the rack, working end down.
    pub rack_pose: Isometry3<f32>,
    /// Gripper opening the tool is used with when it is not a gripper (the fingers hold the tool's connector), m.
    pub hold_width_m: f32,
}

impl ToolSpec {
    /// All particles of the tool in the tool frame, fingers placed for `width_m`, with the index of their part.
    pub fn particles_in_tool(&self, width_m: f32) -> Vec<(Point3<f32>, usize)> {
        self.parts
            .iter()
            .enumerate()
            .flat_map(|(k, part)| {
                let t = part.tool_from_part(width_m);
                part.particles.iter().map(move |p| (t * p, k))
            })
            .collect()
    }

    /// Every part's mesh posed in the world for a tool pose and gripper width.
    pub fn meshes_in_world(&self, world_from_tool: &Isometry3<f32>, width_m: f32) -> Vec<TriMeshData> {
        self.parts.iter().map(|p| p.mesh.transformed(&(world_from_tool * p.tool_from_part(width_m)))).collect()
    }
}

/// The dumpling mold: two hinged half discs that fold the skin over the filling.
#[derive(Clone, Debug)]
pub struct MoldSpec {
    /// The fixed half, in the mold frame (the hinge along the mold's x axis at y = 0, z = `hinge_z_m`), m.
    pub base_half: TriMeshData,
    /// The moving half with its handle, in the mold frame, open (flat on the table at y > 0).
    pub lid_half: TriMeshData,
    /// Radius of the half discs, m.
    pub radius_m: f32,
    /// Height of the hinge (the line y = 0 at this z, along the mold's x), m.
    pub hinge_z_m: f32,
    /// Where the handle's grip point is on the lid, mold frame, m.
    pub handle_in_mold: Point3<f32>,
    /// `world_from_mold` on the table.
    pub world_from_mold: Isometry3<f32>,
}

macro_rules! asset {
    ($f:expr) => {
        ($f, include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/tools/", $f)) as &'static [u8])
    };
}

fn real_part(stl: (&str, &[u8]), npy: (&str, &[u8]), name: &'static str, mount: PartMount) -> ToolPart {
    // The assets are compiled in and tested, so failing to parse them is a bug, not a user error.
    let mesh = TriMeshData::from_stl_bytes(stl.0, stl.1).expect("embedded STL parses");
    let particles = npy_points_from_bytes(npy.1).expect("embedded particles parse");
    ToolPart { name, mesh, particles, mount }
}

fn designed_part(name: &'static str, mesh: TriMeshData) -> ToolPart {
    let particles = sample_particles(&mesh, TOOL_PARTICLE_VOXEL_M);
    ToolPart { name, mesh, particles, mount: PartMount::Fixed }
}

/// The reference's tool particle sampling: dense uniform surface samples, voxel-down-sampled.
pub fn sample_particles(mesh: &TriMeshData, voxel_m: f32) -> Vec<Point3<f32>> {
    let n = ((mesh.area() / (0.25 * voxel_m * voxel_m)) as usize).clamp(2000, 200_000);
    let pts: Vec<Point3<f32>> = mesh.sample_surface(n, 7).into_iter().map(|(p, _, _)| p).collect();
    voxel_downsample(&pts, voxel_m).0
}

/// A connector (the block the gripper fingers close on) from the tool frame's origin to `z1`.
fn connector(z1: f32) -> TriMeshData {
    TriMeshData::cuboid(Point3::new(0.0, 0.0, 0.5 * z1), Vector3::new(0.008, 0.012, 0.5 * z1))
}

/// Knife (`cutter_planar`): a 10 cm x 2 mm blade, 6 cm tall below the connector, edge at z = 0.09.
fn design_knife() -> TriMeshData {
    let mut m = connector(0.03);
    let [hx, hy, hz] = KNIFE_BLADE.half_extents;
    m.append(&TriMeshData::cuboid(Point3::new(0.0, 0.0, KNIFE_BLADE.centre_z), Vector3::new(hx, hy, hz)));
    m
}

/// The knife's blade in the tool frame: a cuboid centred on the tool's z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BladeBox {
    /// Half its length (tool x), thickness (tool y) and height (tool z), m.
    pub half_extents: [f32; 3],
    /// Its centre's z, m (the edge is at `centre_z + half_extents[2]`, the tool's tip).
    pub centre_z: f32,
}

/// The circle cutter's wall in the tool frame: a tube about the tool's z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeWall {
    /// Inner radius, m.
    pub inner_radius: f32,
    /// Outer radius, m.
    pub outer_radius: f32,
    /// Its top's z, m.
    pub z0: f32,
    /// Its cutting edge's z, m (the tool's tip).
    pub z1: f32,
}

/// The circle cutter's wall: 8 cm across, 1.5 mm thick, 4 cm tall.
pub const CIRCLE_CUTTER_WALL: TubeWall = TubeWall { inner_radius: 0.0385, outer_radius: 0.04, z0: 0.05, z1: 0.09 };

/// The knife's blade: 10 cm long, 2 mm thick, 6 cm tall under the connector.
pub const KNIFE_BLADE: BladeBox = BladeBox { half_extents: [0.05, 0.001, 0.03], centre_z: 0.06 };

/// Circle cutter: an 8 cm ring (1.5 mm wall, 4 cm tall) on a stem; the skin it cuts is about 8 cm across.
fn design_circle_cutter() -> TriMeshData {
    let mut m = connector(0.03);
    m.append(&TriMeshData::cylinder_z([0.0, 0.0], 0.006, 0.03, 0.05, 24));
    let w = CIRCLE_CUTTER_WALL;
    m.append(&TriMeshData::tube_z([0.0, 0.0], w.inner_radius, w.outer_radius, w.z0, w.z1, 64));
    m
}

/// The pusher's plate, tool frame: 6 cm wide (x), 4 mm thick (y), 5 cm tall; it pushes along its normal (tool y).
pub const PUSHER_PLATE: BladeBox = BladeBox { centre_z: 0.055, half_extents: [0.03, 0.002, 0.025] };

/// Pusher: [`PUSHER_PLATE`] on the connector.
fn design_pusher() -> TriMeshData {
    let mut m = connector(0.03);
    let b = PUSHER_PLATE;
    m.append(&TriMeshData::cuboid(Point3::new(0.0, 0.0, b.centre_z), Vector3::from(b.half_extents)));
    m
}

/// How far a spatula carries, each of x and y, m: across the work area (the mold's hinge is 13 cm from the dough).
pub const SPATULA_CARRY_M: f32 = 0.2;

/// A spatula's blade in the tool frame: a square plate, 2 mm thick, its underside the tool's tip, reaching forward
/// (tool +x) from just behind the stem, so that what it scoops rests in front of the stem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatulaBlade {
    /// The plate's side (its depth along tool x and its width along tool y), m.
    pub side_m: f32,
    /// Tool x of its rear edge, m (its leading edge is at `rear_x_m + side_m`).
    pub rear_x_m: f32,
    /// Tool z of its top face, m (its underside, the tip, is at `z_top_m + 2 * half_thickness_m`).
    pub z_top_m: f32,
    /// Half its thickness, m.
    pub half_thickness_m: f32,
}

impl SpatulaBlade {
    /// Tool x of its leading edge, m.
    pub fn leading_x_m(&self) -> f32 {
        self.rear_x_m + self.side_m
    }
}

/// The small spatula's blade (it lifts the dumpling skin, 8 cm across): 10 cm square.
pub const SPATULA_SMALL_BLADE: SpatulaBlade =
    SpatulaBlade { side_m: 0.10, rear_x_m: -0.006, z_top_m: 0.088, half_thickness_m: 0.001 };
/// The large spatula's blade (it lifts the filling): 12 cm square.
pub const SPATULA_LARGE_BLADE: SpatulaBlade =
    SpatulaBlade { side_m: 0.12, rear_x_m: -0.006, z_top_m: 0.088, half_thickness_m: 0.001 };

/// The radius of the spatulas' stem, m (it stands on the blade's rear, about tool x = 0).
pub const SPATULA_STEM_RADIUS_M: f32 = 0.005;

/// The blade of a spatula; `None` for every other tool.
pub fn spatula_blade(kind: ToolKind) -> Option<SpatulaBlade> {
    match kind {
        ToolKind::SpatulaSmall => Some(SPATULA_SMALL_BLADE),
        ToolKind::SpatulaLarge => Some(SPATULA_LARGE_BLADE),
        _ => None,
    }
}

/// Spatula: the blade `b` flat at the tip, at the foot of a 5.8 cm stem at its rear (a turner's shape: the stem out
/// of the way of what the blade carries).
fn design_spatula(b: SpatulaBlade) -> TriMeshData {
    let mut m = connector(0.03);
    m.append(&TriMeshData::cylinder_z([0.0, 0.0], SPATULA_STEM_RADIUS_M, 0.03, b.z_top_m, 24));
    let h = b.half_thickness_m;
    let centre = Point3::new(b.rear_x_m + 0.5 * b.side_m, 0.0, b.z_top_m + h);
    m.append(&TriMeshData::cuboid(centre, Vector3::new(0.5 * b.side_m, 0.5 * b.side_m, h)));
    m
}

/// Hook: a 6 cm rod (4 mm radius) ending in a 3 cm hook along tool x, to catch the mold's handle.
fn design_hook() -> TriMeshData {
    let mut m = connector(0.03);
    m.append(&TriMeshData::cylinder_z([0.0, 0.0], 0.004, 0.03, 0.09, 16));
    m.append(&TriMeshData::cuboid(Point3::new(0.015, 0.0, 0.086), Vector3::new(0.015, 0.004, 0.004)));
    m
}

fn rack_pose(slot: usize, tip_z_m: f32) -> Isometry3<f32> {
    // Two arcs about the robot base, left of the workspace: 8 slots at 0.45 m and 7 at 0.65 m, 40..140 degrees.
    let (radius, k, n) = if slot < 8 { (0.45f32, slot, 8) } else { (0.65, slot - 8, 7) };
    let ang = (40.0f32 + 100.0 * k as f32 / (n - 1) as f32).to_radians();
    let tip = Vector3::new(radius * ang.cos(), radius * ang.sin(), 0.002);
    crate::pose::tool_pose_with_tip_at(tip, tip_z_m, ang)
}

fn space(params: Vec<ParamSpec>, max_actions: u32) -> ActionSpace {
    ActionSpace { params, frames_per_action: 15, max_actions }
}

fn p(name: &'static str, unit: &'static str, bound: ParamBound) -> ParamSpec {
    ParamSpec { name, unit, bound }
}

fn build(kind: ToolKind) -> ToolSpec {
    use ParamBound::*;
    use ToolKind::*;
    let deg = |d: f32| d.to_radians();
    // a real part: `assets/tools/NAME.stl` and `assets/tools/particles/NAME_points.npy`
    macro_rules! real {
        ($name:literal, $mount:expr) => {
            real_part(
                asset!(concat!($name, ".stl")),
                asset!(concat!("particles/", $name, "_points.npy")),
                $name,
                $mount,
            )
        };
        ($name:literal) => {
            real!($name, PartMount::Fixed)
        };
    }
    let (l, r) = (|| real!("gripper_l", PartMount::FingerLeft), || real!("gripper_r", PartMount::FingerRight));
    let (lw, rw) =
        (|| real!("gripper_l_wall", PartMount::FingerLeft), || real!("gripper_r_wall", PartMount::FingerRight));
    let (parts, radius) = match kind {
        GripperAsym => (vec![l(), rw()], 0.007),
        GripperSymRod => (vec![l(), r()], 0.005),
        GripperSymPlane => (vec![lw(), rw()], 0.007),
        PressSquare => (vec![real!("press_square")], 0.006),
        PressCircle => (vec![real!("press_circle")], 0.006),
        PunchSquare => (vec![real!("punch_square")], 0.004),
        PunchCircle => (vec![real!("punch_circle")], 0.004),
        RollerLarge => (vec![real!("roller_large")], 0.005),
        RollerSmall => (vec![real!("roller_small")], 0.005),
        CutterPlanar => (vec![designed_part("cutter_planar", design_knife())], 0.0),
        CutterCircular => (vec![designed_part("cutter_circular", design_circle_cutter())], 0.0),
        Pusher => (vec![designed_part("pusher", design_pusher())], 0.0),
        SpatulaSmall => (vec![designed_part("spatula_small", design_spatula(SPATULA_SMALL_BLADE))], 0.0),
        SpatulaLarge => (vec![designed_part("spatula_large", design_spatula(SPATULA_LARGE_BLADE))], 0.0),
        Hook => (vec![designed_part("hook", design_hook())], 0.0),
    };
    let action_space = match kind {
        GripperAsym => space(
            vec![
                p("r", "m", DoughHalfExtent),
                p("theta", "rad", Fixed(-deg(160.0), deg(160.0))),
                p("d", "m", FingerGap(0.001, 0.04)),
            ],
            4,
        ),
        GripperSymRod => space(
            vec![
                p("r", "m", DoughHalfExtent),
                p("theta", "rad", Fixed(-deg(90.0), deg(90.0))),
                p("d", "m", FingerGap(0.001, 0.04)),
            ],
            4,
        ),
        GripperSymPlane => space(
            vec![
                p("r", "m", DoughHalfExtent),
                p("theta", "rad", Fixed(-deg(90.0), deg(90.0))),
                p("d", "m", FingerGap(0.005, 0.04)),
            ],
            4,
        ),
        PressSquare | PressCircle => space(
            vec![p("x", "m", Fixed(-0.03, 0.03)), p("y", "m", Fixed(-0.03, 0.03)), p("z", "m", DoughHeight(0.0, 1.0))],
            4,
        ),
        PunchSquare => space(
            vec![
                p("x", "m", Fixed(-0.02, 0.02)),
                p("y", "m", Fixed(-0.02, 0.02)),
                p("z", "m", DoughHeight(0.0, 1.0)),
                p("theta", "rad", Fixed(-deg(45.0), deg(45.0))),
            ],
            4,
        ),
        PunchCircle => space(
            vec![p("x", "m", Fixed(-0.02, 0.02)), p("y", "m", Fixed(-0.02, 0.02)), p("z", "m", DoughHeight(0.0, 1.0))],
            4,
        ),
        RollerLarge | RollerSmall => space(
            vec![
                p("x", "m", Fixed(-0.01, 0.01)),
                p("y", "m", Fixed(-0.01, 0.01)),
                p("z", "m", DoughHeight(0.5, 1.0)),
                p("theta", "rad", Fixed(-deg(180.0), deg(180.0))),
            ],
            5,
        ),
        CutterPlanar | CutterCircular | Pusher => {
            space(vec![p("x", "m", Fixed(-0.05, 0.05)), p("y", "m", Fixed(-0.05, 0.05))], 1)
        }
        // a spatula's carry reaches across the work area: from the dough to the mold, 13 cm away
        SpatulaSmall | SpatulaLarge => space(
            vec![
                p("x", "m", Fixed(-SPATULA_CARRY_M, SPATULA_CARRY_M)),
                p("y", "m", Fixed(-SPATULA_CARRY_M, SPATULA_CARRY_M)),
            ],
            1,
        ),
        Hook => space(vec![], 1),
    };
    let tip_z_m = parts.iter().flat_map(|p| p.mesh.vertices.iter().map(|v| v.z)).fold(f32::MIN, f32::max);
    let hold_width_m = if kind.category() == ToolCategory::Gripper { 0.04 } else { 0.016 };
    ToolSpec {
        kind,
        parts,
        tip_z_m,
        dough_radius_m: radius,
        action_space,
        rack_pose: rack_pose(kind.index(), tip_z_m),
        hold_width_m,
    }
}

/// The catalogue entry of a tool (built once, then shared).
pub fn tool_spec(kind: ToolKind) -> &'static ToolSpec {
    static CATALOGUE: OnceLock<Vec<ToolSpec>> = OnceLock::new();
    &CATALOGUE.get_or_init(|| ToolKind::ALL.iter().map(|&k| build(k)).collect())[kind.index()]
}

/// The dumpling mold (a folding dumpling press): two half discs of 6 cm radius hinged along the mold's x axis, each
/// a 6 mm floor inside a raised rim 6 mm taller ([`MOLD_FLOOR_M`], [`MOLD_RIM_M`], [`MOLD_RIM_INNER_M`]), so that the
/// closed halves leave a 12 mm cavity for the filling and press the skin's edge between their rims; a handle on the
/// lid for the hook. Open, the lid lies flat on the table at y > 0; closing turns it half a turn about the hinge, the
/// line y = 0 at the rims' top, onto the base.
pub fn mold_spec() -> MoldSpec {
    let radius_m = 0.06;
    let base_half = half_mold(-1.0, radius_m);
    let mut lid_half = half_mold(1.0, radius_m);
    let handle_in_mold = Point3::new(0.0, radius_m + 0.02, 0.01);
    lid_half.append(&TriMeshData::cuboid(handle_in_mold, Vector3::new(0.006, 0.02, 0.006)));
    MoldSpec {
        base_half,
        lid_half,
        radius_m,
        hinge_z_m: MOLD_RIM_M,
        handle_in_mold,
        world_from_mold: Isometry3::translation(0.39, 0.07, 0.0),
    }
}

/// The mold's floor thickness, m (a plastic press's; and at least a grid cell of the cell's MPM at 6 mm, so that the
/// lid's floor lifts what lies on it).
pub const MOLD_FLOOR_M: f32 = 0.006;
/// The height of the mold's rim (and of its hinge), m.
pub const MOLD_RIM_M: f32 = 0.012;
/// The inner radius of the mold's rim, m: the 8 cm skin lies 5 mm onto it.
pub const MOLD_RIM_INNER_M: f32 = 0.035;

/// One half of the mold on the side `sign` of y: its (r, z) profile (the floor and the rim) turned through half a
/// turn about z, closed by the profile itself on the hinge plane y = 0. Outward.
fn half_mold(sign: f32, radius_m: f32) -> TriMeshData {
    let (hf, hr, ri) = (MOLD_FLOOR_M, MOLD_RIM_M, MOLD_RIM_INNER_M);
    // counter-clockwise in (r, z); the two points on the axis are shared by every angle
    let profile = [(0.0, 0.0), (radius_m, 0.0), (radius_m, hr), (ri, hr), (ri, hf), (0.0, hf)];
    let n = 32usize;
    let mut m = TriMeshData::default();
    let mut index = vec![[0u32; 33]; profile.len()];
    for (i, &(r, z)) in profile.iter().enumerate() {
        for k in 0..=n {
            if r == 0.0 && k > 0 {
                index[i][k] = index[i][0];
                continue;
            }
            let a = std::f32::consts::PI * k as f32 / n as f32;
            index[i][k] = m.vertices.len() as u32;
            m.vertices.push(Point3::new(r * a.cos(), sign * r * a.sin(), z));
        }
    }
    let mut tri = |t: [u32; 3]| {
        if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
            m.indices.push(t);
        }
    };
    for i in 0..profile.len() {
        let j = (i + 1) % profile.len();
        for k in 0..n {
            tri([index[i][k], index[j][k], index[j][k + 1]]);
            tri([index[i][k], index[j][k + 1], index[i][k + 1]]);
        }
    }
    // the two ends on the hinge plane, the L-shaped profile in four triangles, wound against the sides
    for (k, flip) in [(0, true), (n, false)] {
        for [a, b, c] in [[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4]] {
            let t = [index[a][k], index[b][k], index[c][k]];
            tri(if flip { [t[0], t[2], t[1]] } else { t });
        }
    }
    if m.signed_volume() < 0.0 {
        for t in &mut m.indices {
            t.swap(1, 2);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifteen_tools_with_reference_particle_counts() {
        assert_eq!(ToolKind::ALL.len(), 15);
        let count = |k| tool_spec(k).parts.iter().map(|p| p.particles.len()).collect::<Vec<_>>();
        assert_eq!(count(ToolKind::GripperSymRod), vec![92, 92]);
        assert_eq!(count(ToolKind::GripperAsym), vec![92, 234]);
        assert_eq!(count(ToolKind::GripperSymPlane), vec![234, 234]);
        assert_eq!(count(ToolKind::PressSquare), vec![184]);
        assert_eq!(count(ToolKind::PunchCircle), vec![56]);
        assert_eq!(count(ToolKind::RollerLarge), vec![408]);
        assert_eq!(count(ToolKind::RollerSmall), vec![218]);
        for k in ToolKind::ALL {
            let s = tool_spec(k);
            assert_eq!(ToolKind::from_name(k.name()).unwrap(), k);
            assert!(s.parts.iter().all(|p| !p.particles.is_empty()), "{k} has particles");
            assert!(s.tip_z_m > 0.05 && s.tip_z_m < 0.12, "{k} tip at {}", s.tip_z_m);
            for part in &s.parts {
                assert!(part.mesh.signed_volume() > 0.0, "{k}/{} is outward", part.name);
            }
        }
        assert!(matches!(ToolKind::from_name("spoon"), Err(crate::CoreError::UnknownTool { .. })));
    }

    #[test]
    fn the_mold_halves_are_closed_outward_and_close_onto_each_other() {
        let m = mold_spec();
        for (name, half) in [("base", &m.base_half), ("lid", &m.lid_half)] {
            // closed and consistently wound: every directed edge's reverse is in the mesh exactly once
            let mut edges = std::collections::HashMap::new();
            for t in &half.indices {
                for e in 0..3 {
                    *edges.entry((t[e], t[(e + 1) % 3])).or_insert(0) += 1;
                }
            }
            for (&(a, b), &n) in &edges {
                assert_eq!(n, 1, "{name}: edge {a}-{b} used {n} times the same way");
                let back = edges.get(&(b, a)).copied().unwrap_or(0);
                // the handle is a separate closed box
                assert_eq!(back, 1, "{name}: edge {a}-{b} has no opposite");
            }
            assert!(half.signed_volume() > 0.0, "{name} is outward");
        }
        // the base's volume: the floor's half disc plus the rim's half annulus
        let pi = std::f32::consts::PI;
        let expect = 0.5
            * pi
            * (m.radius_m.powi(2) * MOLD_FLOOR_M
                + (m.radius_m.powi(2) - MOLD_RIM_INNER_M.powi(2)) * (MOLD_RIM_M - MOLD_FLOOR_M));
        let v = m.base_half.signed_volume();
        assert!((v / expect - 1.0).abs() < 0.01, "base volume {v} against {expect}");
        // the base at y < 0, the open lid at y > 0
        assert!(m.base_half.vertices.iter().all(|p| p.y <= 1e-6));
        assert!(m.lid_half.vertices.iter().all(|p| p.y >= -1e-6));
    }

    #[test]
    fn gripper_fingers_follow_width() {
        let s = tool_spec(ToolKind::GripperSymRod);
        let x = |w| {
            let pts = s.particles_in_tool(w);
            let l = pts.iter().filter(|(_, k)| *k == 0).map(|(p, _)| p.x).fold(f32::MAX, f32::min);
            let r = pts.iter().filter(|(_, k)| *k == 1).map(|(p, _)| p.x).fold(f32::MIN, f32::max);
            l - r
        };
        // inner gap = width + FINGER_INNER_OFFSET_M with the real finger particles (2 x 10.8 mm)
        assert!((x(0.02) - (0.02 + FINGER_INNER_OFFSET_M)).abs() < 1e-3);
        assert!((x(0.04) - x(0.02) - 0.02).abs() < 1e-5);
    }

    #[test]
    fn bounds_follow_the_dough() {
        let s = tool_spec(ToolKind::GripperSymPlane);
        let b = s.action_space.bounds(DoughExtent { half_min_xy_m: 0.025, height_m: 0.02 });
        assert_eq!(b[0], [-0.025, 0.025]);
        assert_eq!(b[2], [0.005, 0.025]);
        let b =
            tool_spec(ToolKind::RollerLarge).action_space.bounds(DoughExtent { half_min_xy_m: 0.025, height_m: 0.02 });
        assert_eq!(b[2], [0.01, 0.02]);
    }

    #[test]
    fn rack_slots_are_apart_and_upright() {
        let tips: Vec<_> = ToolKind::ALL
            .iter()
            .map(|&k| {
                let s = tool_spec(k);
                s.rack_pose * Point3::new(0.0, 0.0, s.tip_z_m)
            })
            .collect();
        for (i, a) in tips.iter().enumerate() {
            assert!((a.z - 0.002).abs() < 1e-5);
            for b in &tips[i + 1..] {
                assert!((a - b).norm() > 0.1);
            }
        }
        let m = mold_spec();
        assert!(m.base_half.signed_volume() > 0.0 && m.lid_half.signed_volume() > 0.0);
    }
}
