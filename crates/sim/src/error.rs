//! What can go wrong in the simulated cell: [`SimError`], a variant for each kind with the data that says what.
use robocook_core::ToolKind;

/// Which bounds an action's parameters were held against (the cell's [`crate::cell::ActionLimits`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounds {
    /// The tool's action space for the dough as it is, widened by the perception's error where it depends on it.
    Planner,
    /// What the arm and the tool can do (recorded actions replay within these).
    Robot,
}

impl Bounds {
    fn describe(self) -> &'static str {
        match self {
            Bounds::Planner => "its bounds for the dough as it is",
            Bounds::Robot => "what the arm and the tool can do",
        }
    }
}

/// What can go wrong in the simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A material file that cannot be read or parsed (an unknown key included).
    #[error("material file {path}: {reason}")]
    MaterialFile {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A cell configuration file that cannot be read or parsed (an unknown section or key included).
    #[error("cell configuration {path}: {reason}")]
    CellConfigFile {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A cell configuration value out of range.
    #[error("cell configuration: {what} = {value} is out of range ({range})")]
    BadCellConfig {
        /// The key, as `section.key`.
        what: &'static str,
        /// Its value.
        value: f32,
        /// The allowed range.
        range: &'static str,
    },
    /// A material value out of range.
    #[error("material {name}: {what} = {value} is out of range ({range})")]
    BadMaterial {
        /// The material.
        name: String,
        /// The key.
        what: &'static str,
        /// Its value.
        value: f32,
        /// The allowed range.
        range: &'static str,
    },
    /// A material name that is not shipped.
    #[error("unknown material {0:?} (shipped: dough, play_doh, air_dry_clay, model_foam; or the path of a TOML file)")]
    UnknownMaterial(String),
    /// A pose the arm cannot reach within its joint limits.
    #[error(
        "unreachable pose: the flange at {target} is out of the arm's reach within its joint limits (best try off by {position_error_m} m, {rotation_error_rad} rad)"
    )]
    Unreachable {
        /// The target's position.
        target: String,
        /// The best attempt's position error, m.
        position_error_m: f32,
        /// The best attempt's rotation error, rad.
        rotation_error_rad: f32,
    },
    /// The step needs a tool in the gripper and none is held.
    #[error("{doing}: no tool is held: fetch {wants} first")]
    NoToolHeld {
        /// The step.
        doing: &'static str,
        /// What it takes ("one", "a press or punch", ...).
        wants: &'static str,
    },
    /// The tool held is not one the step takes.
    #[error("{doing}: {} is not {wants}", held.name())]
    WrongTool {
        /// The step.
        doing: &'static str,
        /// The tool held.
        held: ToolKind,
        /// What it takes.
        wants: &'static str,
    },
    /// A tool is held already where the gripper must be empty.
    #[error("{doing}: already holding {}", held.name())]
    AlreadyHolding {
        /// The step.
        doing: &'static str,
        /// The tool held.
        held: ToolKind,
    },
    /// The cell does not simulate this tool's action.
    #[error(
        "{} is not simulated in the cell yet (so far: grippers, presses, punches, rollers, the knife, the circle cutter, the pusher, the spatulas, the hook)",
        tool.name()
    )]
    NotSimulated {
        /// The tool.
        tool: ToolKind,
    },
    /// An action with the wrong number of parameters.
    #[error("action parameters: {} takes {} parameters {names:?}, got {got}", tool.name(), names.len())]
    ParamCount {
        /// The tool.
        tool: ToolKind,
        /// The parameters it takes, by name.
        names: Vec<&'static str>,
        /// How many were given.
        got: usize,
    },
    /// An action's parameter outside its bounds (a non-finite one included).
    #[error("action parameters: {name} = {value} is outside [{lo:.4}, {hi:.4}] for {}: {}", tool.name(), bounds.describe())]
    ParamOutOfBounds {
        /// The tool.
        tool: ToolKind,
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f32,
        /// The lowest it may be.
        lo: f32,
        /// The highest it may be.
        hi: f32,
        /// Which bounds.
        bounds: Bounds,
    },
    /// A push too short to move anything.
    #[error("action parameters: a push of {length_m} m moves nothing: at least {min_m} m")]
    PushTooShort {
        /// The push's length, m.
        length_m: f32,
        /// The shortest push, m.
        min_m: f32,
    },
    /// Clearing scraps when nothing was cut since the last clearing.
    #[error("clear scraps: nothing was cut since the last clearing")]
    NothingCut,
    /// The hook's action with no mold on the table.
    #[error("{doing}: there is no mold on the table (place it first)")]
    NoMold {
        /// The step.
        doing: &'static str,
    },
    /// The hook's action with the mold not open.
    #[error("hook: the mold is not open (its lid is turned {angle_rad:.3} rad)")]
    MoldNotOpen {
        /// The lid's angle, rad.
        angle_rad: f32,
    },
    /// A setting of the cell outside its range (the grid spacing, the camera size).
    #[error("{what} = {value} is outside {lo} ..= {hi}")]
    SettingOutOfRange {
        /// The setting.
        what: &'static str,
        /// Its value.
        value: f32,
        /// The lowest.
        lo: f32,
        /// The highest.
        hi: f32,
    },
    /// A shipped asset (the arm's description, a tool's or the mold's mesh) that cannot be used: a bug of the
    /// project, not of the caller.
    #[error("{what}: {reason} (a shipped asset: please report it)")]
    Asset {
        /// The asset.
        what: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Other bad input: empty or non-finite particles, a dough cloud that encloses nothing, a motion or a grasp the
    /// arm cannot make.
    #[error("{what}: {reason}")]
    BadInput {
        /// What was wrong.
        what: &'static str,
        /// Why.
        reason: String,
    },
}
