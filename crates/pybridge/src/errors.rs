//! The exceptions Python sees: one class for each kind of error that can cross, all under `RobocookError`, grouped
//! by subsystem (`PerceptionFailed`, `MetricError`, `DataError`, `SimFailed`); a bad argument or a value out of its
//! range is also a `ValueError`. Files that cannot be opened raise the built-in `OSError`s. The classes are made
//! at import time (Python's `type`, since several have two bases) and exported by `robocook` under the same names.
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use robocook_core::CoreError;
use robocook_graph::GraphError;
use robocook_perception::PerceptionError;
use robocook_record::{DatasetError, RecordError};
use robocook_sim::SimError;
use std::collections::HashMap;

/// Each class: its name, its bases (ours by name, and `ValueError`), its doc.
pub const CLASSES: &[(&str, &[&str], &str)] = &[
    ("RobocookError", &["Exception"], "Base class of every RoboCook-rs error."),
    ("PerceptionFailed", &["RobocookError"], "Perception could not produce the dough's particles."),
    ("MetricError", &["RobocookError"], "A metric's or a graph's inputs are unusable."),
    ("DataError", &["RobocookError"], "A file, a frame or a recording is malformed."),
    ("SimFailed", &["RobocookError"], "The simulated cell refused or failed a step."),
    ("UnknownTool", &["RobocookError", "ValueError"], "A tool name that is not one of the 15."),
    ("BadPose", &["RobocookError", "ValueError"], "A pose that is not 7 finite numbers with a unit quaternion."),
    // perception
    ("EmptyCloud", &["PerceptionFailed"], "No points were left after a stage (crop box, extrinsics, colours)."),
    ("NonFinitePoint", &["PerceptionFailed", "ValueError"], "A point of the input is NaN or infinite."),
    ("TooFewDoughPoints", &["PerceptionFailed"], "Too few dough-coloured points to reconstruct the dough."),
    ("MissingColors", &["PerceptionFailed", "ValueError"], "The cloud has no colours, and segmentation needs them."),
    ("PerceptionLengthMismatch", &["PerceptionFailed", "ValueError"], "Per-point data of the wrong length."),
    ("BadPerceptionParameter", &["PerceptionFailed", "ValueError"], "A perception parameter out of its range."),
    ("ReconstructionFailed", &["PerceptionFailed"], "The surface reconstruction failed."),
    ("BadCamera", &["PerceptionFailed", "ValueError"], "A camera's images or intrinsics are unusable."),
    // metrics and graphs
    ("EmptyInput", &["MetricError", "ValueError"], "A cloud that must not be empty is."),
    ("NonFiniteInput", &["MetricError", "ValueError"], "A point of a metric's or graph's input is not finite."),
    ("SizeMismatch", &["MetricError", "ValueError"], "Two clouds of different sizes where equal sizes are needed."),
    ("MetricLengthMismatch", &["MetricError", "ValueError"], "Per-point data of the wrong length."),
    ("MetricOutOfRange", &["MetricError", "ValueError"], "A setting of a metric or graph out of its range."),
    ("NotPositive", &["MetricError", "ValueError"], "A radius or count that must be positive is not."),
    // files and recordings
    ("NpyError", &["DataError"], "A .npy file that is not a usable float array."),
    ("PlyError", &["DataError"], "A .ply file that is not a usable point cloud."),
    ("StlError", &["DataError"], "An STL mesh that cannot be parsed."),
    ("FrameError", &["DataError"], "A camera frame folder that is missing a file or is inconsistent."),
    ("BadShape", &["DataError", "ValueError"], "An array of the wrong shape."),
    ("RecordingError", &["DataError"], "A recording that cannot be written or read."),
    ("EpisodeMalformed", &["DataError"], "A collection episode whose marks, frames and actions do not fit together."),
    // the simulated cell
    ("NoToolHeld", &["SimFailed"], "The step needs a tool in the gripper and none is held."),
    ("WrongTool", &["SimFailed"], "The tool held is not one the step takes."),
    ("AlreadyHolding", &["SimFailed"], "A tool is held where the gripper must be empty."),
    ("NotSimulated", &["SimFailed"], "The cell does not simulate this tool's action."),
    ("NothingCut", &["SimFailed"], "Clearing scraps with nothing cut since the last clearing."),
    ("NoMold", &["SimFailed"], "The hook's action with no mold on the table."),
    ("MoldNotOpen", &["SimFailed"], "The hook's action with the mold not open."),
    ("Unreachable", &["SimFailed"], "A pose out of the arm's reach within its joint limits."),
    ("AssetError", &["SimFailed"], "A shipped asset (the arm, a tool's or the mold's mesh) cannot be used: a bug."),
    ("ParameterCountError", &["SimFailed", "ValueError"], "An action with the wrong number of parameters."),
    ("ParameterOutOfBounds", &["SimFailed", "ValueError"], "An action's parameter outside its bounds."),
    ("PushTooShort", &["SimFailed", "ValueError"], "A push too short to move anything."),
    ("SettingOutOfRange", &["SimFailed", "ValueError"], "A cell setting (grid spacing, camera size) out of range."),
    ("MaterialError", &["SimFailed", "ValueError"], "A material that is not shipped, unreadable or non-physical."),
    (
        "CellConfigError",
        &["SimFailed", "ValueError"],
        "A cell configuration file that is unreadable, has an unknown key or a value out of range.",
    ),
    ("SimInputError", &["SimFailed", "ValueError"], "Unusable input to the simulation (particles, a dough cloud)."),
    // the planner
    (
        "PlanFailed",
        &["RobocookError"],
        "The planner could not plan: a model failed, or no action of the tool could be carried out.",
    ),
];

static TYPES: PyOnceLock<HashMap<&'static str, Py<PyType>>> = PyOnceLock::new();

/// Makes the classes and adds them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let builtins = PyModule::import(py, "builtins")?;
    let make = builtins.getattr("type")?;
    let mut types: HashMap<&'static str, Py<PyType>> = HashMap::new();
    for (name, bases, doc) in CLASSES {
        let bases = bases
            .iter()
            .map(|b| match types.get(b) {
                Some(t) => Ok(t.bind(py).clone().into_any()),
                None => builtins.getattr(*b),
            })
            .collect::<PyResult<Vec<_>>>()?;
        let dict = PyDict::new(py);
        dict.set_item("__doc__", *doc)?;
        dict.set_item("__module__", "robocook")?;
        let class = make.call1((*name, PyTuple::new(py, bases)?, dict))?.cast_into::<PyType>()?;
        m.add(*name, &class)?;
        types.insert(name, class.unbind());
    }
    let _ = TYPES.set(py, types);
    Ok(())
}

/// An exception of the class `kind` (one of [`CLASSES`]) saying `message`.
pub fn raise(kind: &str, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| match TYPES.get(py).and_then(|t| t.get(kind)) {
        Some(t) => PyErr::from_type(t.bind(py).clone(), message),
        None => pyo3::exceptions::PyRuntimeError::new_err(format!("(no exception class {kind}) {message}")),
    })
}

/// A core error: files that cannot be opened are `OSError`s.
pub fn core_err(e: CoreError) -> PyErr {
    let kind = match &e {
        CoreError::Io { path, source } => {
            return pyo3::exceptions::PyOSError::new_err(format!("{}: {source}", path.display()));
        }
        CoreError::Npy { .. } => "NpyError",
        CoreError::Ply { .. } => "PlyError",
        CoreError::Stl { .. } => "StlError",
        CoreError::Frame { .. } => "FrameError",
        CoreError::Shape { .. } => "BadShape",
        CoreError::UnknownTool { .. } => "UnknownTool",
        CoreError::Pose { .. } => "BadPose",
    };
    raise(kind, e.to_string())
}

/// A perception error.
pub fn perception_err(e: PerceptionError) -> PyErr {
    let kind = match &e {
        PerceptionError::EmptyCloud { .. } => "EmptyCloud",
        PerceptionError::NonFinitePoint { .. } => "NonFinitePoint",
        PerceptionError::TooFewDoughPoints { .. } => "TooFewDoughPoints",
        PerceptionError::MissingColors => "MissingColors",
        PerceptionError::LengthMismatch { .. } => "PerceptionLengthMismatch",
        PerceptionError::BadParameter { .. } => "BadPerceptionParameter",
        PerceptionError::Reconstruction { .. } => "ReconstructionFailed",
        PerceptionError::BadCamera { .. } => "BadCamera",
    };
    raise(kind, e.to_string())
}

/// A metric's or graph's error.
pub fn metric_err(e: GraphError) -> PyErr {
    let kind = match &e {
        GraphError::Empty { .. } => "EmptyInput",
        GraphError::NonFinite { .. } => "NonFiniteInput",
        GraphError::SizeMismatch { .. } => "SizeMismatch",
        GraphError::LengthMismatch { .. } => "MetricLengthMismatch",
        GraphError::OutOfRange { .. } => "MetricOutOfRange",
        GraphError::NotPositive { .. } => "NotPositive",
    };
    raise(kind, e.to_string())
}

/// A recording's error.
pub fn record_err(e: RecordError) -> PyErr {
    raise("RecordingError", e.to_string())
}

/// A collection episode's error.
pub fn dataset_err(e: DatasetError) -> PyErr {
    match e {
        DatasetError::Record(e) => record_err(e),
        DatasetError::Perception { source, .. } => perception_err(source),
        other @ DatasetError::Malformed { .. } => raise("EpisodeMalformed", other.to_string()),
    }
}

/// A simulation error.
pub fn sim_err(e: SimError) -> PyErr {
    let kind = match &e {
        SimError::MaterialFile { .. } | SimError::BadMaterial { .. } | SimError::UnknownMaterial(_) => "MaterialError",
        SimError::CellConfigFile { .. } | SimError::BadCellConfig { .. } => "CellConfigError",
        SimError::Unreachable { .. } => "Unreachable",
        SimError::NoToolHeld { .. } => "NoToolHeld",
        SimError::WrongTool { .. } => "WrongTool",
        SimError::AlreadyHolding { .. } => "AlreadyHolding",
        SimError::NotSimulated { .. } => "NotSimulated",
        SimError::ParamCount { .. } => "ParameterCountError",
        SimError::ParamOutOfBounds { .. } => "ParameterOutOfBounds",
        SimError::PushTooShort { .. } => "PushTooShort",
        SimError::NothingCut => "NothingCut",
        SimError::NoMold { .. } => "NoMold",
        SimError::MoldNotOpen { .. } => "MoldNotOpen",
        SimError::SettingOutOfRange { .. } => "SettingOutOfRange",
        SimError::Asset { .. } => "AssetError",
        SimError::BadInput { .. } => "SimInputError",
    };
    raise(kind, e.to_string())
}

/// `_native._error_example(kind)`: raises an example of the class `kind` (any of [`CLASSES`] but the five bases)
/// through the same conversion as the module's calls: the tests hold every class to its name and bases, including
/// those no call can provoke on a working install (a broken shipped asset, a tool the cell does not simulate).
#[pyfunction]
pub fn _error_example(kind: &str) -> PyResult<()> {
    use robocook_core::ToolKind;
    let p = || std::path::PathBuf::from("example");
    let reason = || "an example".to_string();
    let tool = ToolKind::PressSquare;
    Err(match kind {
        "UnknownTool" => core_err(CoreError::UnknownTool { name: "knife".into(), known: "the 15".into() }),
        "BadPose" => core_err(CoreError::Pose { reason: reason() }),
        "EmptyCloud" => perception_err(PerceptionError::EmptyCloud { stage: "crop" }),
        "NonFinitePoint" => perception_err(PerceptionError::NonFinitePoint { index: 3 }),
        "TooFewDoughPoints" => {
            perception_err(PerceptionError::TooFewDoughPoints { stage: "color_seg", found: 3, needed: 50 })
        }
        "MissingColors" => perception_err(PerceptionError::MissingColors),
        "PerceptionLengthMismatch" => {
            perception_err(PerceptionError::LengthMismatch { what: "colors", got: 2, points: 3 })
        }
        "BadPerceptionParameter" => {
            perception_err(PerceptionError::BadParameter { name: "voxel_m", value: -1.0, why: "must be > 0" })
        }
        "ReconstructionFailed" => {
            perception_err(PerceptionError::Reconstruction { method: "poisson", reason: reason() })
        }
        "BadCamera" => perception_err(PerceptionError::BadCamera { camera: "cam0".into(), reason: reason() }),
        "EmptyInput" => metric_err(GraphError::Empty { what: "a" }),
        "NonFiniteInput" => metric_err(GraphError::NonFinite { what: "a", index: 0 }),
        "SizeMismatch" => metric_err(GraphError::SizeMismatch { a: 2, b: 3 }),
        "MetricLengthMismatch" => metric_err(GraphError::LengthMismatch { what: "normals", got: 2, expected: 3 }),
        "MetricOutOfRange" => metric_err(GraphError::OutOfRange { what: "k", value: 0.0, range: ">= 1" }),
        "NotPositive" => metric_err(GraphError::NotPositive { what: "radius", value: 0.0 }),
        "NpyError" => core_err(CoreError::Npy { path: p(), reason: reason() }),
        "PlyError" => core_err(CoreError::Ply { path: p(), reason: reason() }),
        "StlError" => core_err(CoreError::Stl { name: "example".into(), reason: reason() }),
        "FrameError" => core_err(CoreError::Frame { path: p(), reason: reason() }),
        "BadShape" => core_err(CoreError::Shape { what: "points".into(), expected: "(N, 3)".into(), got: vec![4] }),
        "RecordingError" => record_err(RecordError::Io { path: p(), reason: reason() }),
        "EpisodeMalformed" => dataset_err(DatasetError::Malformed { episode: "example".into(), reason: reason() }),
        "NoToolHeld" => sim_err(SimError::NoToolHeld { doing: "act", wants: "one" }),
        "WrongTool" => sim_err(SimError::WrongTool { doing: "push", held: tool, wants: "the pusher" }),
        "AlreadyHolding" => sim_err(SimError::AlreadyHolding { doing: "fetch", held: tool }),
        "NotSimulated" => sim_err(SimError::NotSimulated { tool }),
        "NothingCut" => sim_err(SimError::NothingCut),
        "NoMold" => sim_err(SimError::NoMold { doing: "hook" }),
        "MoldNotOpen" => sim_err(SimError::MoldNotOpen { angle_rad: 1.0 }),
        "Unreachable" => sim_err(SimError::Unreachable {
            target: "(0.9, 0, 0.1)".into(),
            position_error_m: 0.2,
            rotation_error_rad: 0.0,
        }),
        "AssetError" => sim_err(SimError::Asset { what: "tool mesh", reason: reason() }),
        "ParameterCountError" => sim_err(SimError::ParamCount { tool, names: vec!["x", "y", "z"], got: 1 }),
        "ParameterOutOfBounds" => sim_err(SimError::ParamOutOfBounds {
            tool,
            name: "z",
            value: 0.5,
            lo: 0.0,
            hi: 0.02,
            bounds: robocook_sim::Bounds::Planner,
        }),
        "PushTooShort" => sim_err(SimError::PushTooShort { length_m: 0.0001, min_m: 0.001 }),
        "SettingOutOfRange" => sim_err(SimError::SettingOutOfRange { what: "dx (m)", value: 0.5, lo: 0.002, hi: 0.01 }),
        "MaterialError" => sim_err(SimError::UnknownMaterial("cheese".into())),
        "CellConfigError" => sim_err(SimError::BadCellConfig { what: "grip.speed", value: -1.0, range: "> 0" }),
        "SimInputError" => sim_err(SimError::BadInput { what: "particles", reason: reason() }),
        "PlanFailed" => raise("PlanFailed", "planning press_square: an example"),
        other => return Err(pyo3::exceptions::PyValueError::new_err(format!("no example of {other:?}"))),
    })
}
