//! `robocook._native`: the Rust core seen from Python. Conversion, validation and GIL release only; no algorithms.
//!
//! Arrays come in as C-contiguous `(N, 3) float32` (wrong shape or dtype: `ValueError` before any work) and go out
//! as new numpy arrays. Errors map to one `robocook.RobocookError` subclass per kind ([`errors`]); IO errors to the
//! built-in `OSError`s.
use nalgebra::Point3;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocook_core::{PointCloud, ToolKind};
use robocook_perception::{Perceived, Perception, PerceptionParams, ToolState};

mod data;
mod errors;
mod graph;
mod plan;
mod sim;

pub(crate) use errors::{core_err, metric_err, perception_err};

/// The module's own Rust allocations (scratch buffers, the arrays handed to numpy) come from mimalloc, which keeps
/// freed memory for reuse: under glibc's allocator, each call's ~0.2 MB of buffers went back to the system when freed
/// and were faulted in again by the next call (16 page faults per radius graph, a third of a 300-particle graph's
/// time from Python; measured with `perf stat -e page-faults`). Python's and numpy's own allocations are unaffected.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Reads an `(N, 3)` float32 array into points, with a clear `ValueError` otherwise.
fn points_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Point3<f32>>> {
    let arr: PyReadonlyArray2<'_, f32> = obj.extract().map_err(|_| {
        let desc = match (obj.getattr("dtype"), obj.getattr("shape")) {
            (Ok(d), Ok(s)) => format!("an array of dtype {d} and shape {s}"),
            _ => format!("a {}", obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "value".into())),
        };
        PyValueError::new_err(format!("{name}: expected a numpy array of shape (N, 3) and dtype float32, got {desc}"))
    })?;
    let shape = arr.shape();
    if shape[1] != 3 {
        return Err(PyValueError::new_err(format!("{name}: expected shape (N, 3), got ({}, {})", shape[0], shape[1])));
    }
    let view = arr.as_array();
    Ok(view.rows().into_iter().map(|r| Point3::new(r[0], r[1], r[2])).collect())
}

fn to_numpy<'py>(py: Python<'py>, pts: &[Point3<f32>]) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let flat: Vec<f32> = pts.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    PyArray1::from_vec(py, flat).reshape([pts.len(), 3])
}

fn params_arg(params_json: Option<&str>) -> PyResult<PerceptionParams> {
    match params_json {
        None => Ok(PerceptionParams::default()),
        Some(s) => serde_json::from_str(s).map_err(|e| PyValueError::new_err(format!("perception parameters: {e}"))),
    }
}

/// Perception parameters for the data the learned models train on: the reference's settings
/// (`PerceptionParams::reference`, those the tasks perceive with), each field of the JSON object `params_json`
/// replacing the one of its name.
pub(crate) fn reference_params_with(params_json: Option<&str>) -> PyResult<PerceptionParams> {
    let bad = |e: String| PyValueError::new_err(format!("perception parameters: {e}"));
    let mut v = serde_json::to_value(PerceptionParams::reference()).expect("parameters serialise");
    if let Some(s) = params_json {
        let patch: serde_json::Value = serde_json::from_str(s).map_err(|e| bad(e.to_string()))?;
        let fields = patch.as_object().ok_or_else(|| bad("expected a JSON object".into()))?;
        for (k, x) in fields {
            v[k] = x.clone();
        }
    }
    serde_json::from_value(v).map_err(|e| bad(e.to_string()))
}

/// The posed tool, and the tool kind that selects the per-tool variants (a tool named without a pose).
fn tool_arg(
    tool: Option<&str>,
    ee_pose: Option<Vec<f32>>,
    gripper_width: f32,
) -> PyResult<(Option<ToolState>, Option<ToolKind>)> {
    let kind = tool.map(ToolKind::from_name).transpose().map_err(core_err)?;
    match (kind, ee_pose) {
        (None, None) => Ok((None, None)),
        (Some(t), Some(p)) => Ok((
            Some(ToolState {
                tool: t,
                world_from_ee: robocook_core::pose::pose_from_xyz_quat(&p).map_err(core_err)?,
                gripper_width_m: gripper_width,
            }),
            Some(t),
        )),
        (Some(t), None) => Ok((None, Some(t))),
        (None, Some(_)) => Err(PyValueError::new_err("ee_pose needs tool")),
    }
}

fn result_dict<'py>(py: Python<'py>, r: Perceived) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("particles", to_numpy(py, &r.particles)?)?;
    let n: Vec<Point3<f32>> = r.normals.iter().map(|v| Point3::from(*v)).collect();
    d.set_item("normals", to_numpy(py, &n)?)?;
    d.set_item("tool_particles", to_numpy(py, &r.tool_particles)?)?;
    let t = PyDict::new(py);
    for s in &r.timings {
        t.set_item(s.stage, s.seconds)?;
    }
    d.set_item("timings_s", t)?;
    d.set_item("reused_previous", r.reused_previous)?;
    d.set_item("reconstruction", format!("{:?}", r.reconstruction).to_lowercase())?;
    Ok(d)
}

/// Runs `perceive` on a fresh pipeline with `params` and the held tool's `hint`, the GIL released: what every
/// `perceive_*` entry point does once its input is read; the result as a dict.
fn perceive_off_gil<'py>(
    py: Python<'py>,
    params: PerceptionParams,
    hint: Option<ToolKind>,
    perceive: impl FnOnce(&mut Perception) -> Result<Perceived, robocook_perception::PerceptionError> + Send,
) -> PyResult<Bound<'py, PyDict>> {
    let r = py.detach(|| {
        let mut p = Perception::new(params)?;
        p.set_tool_hint(hint);
        perceive(&mut p)
    });
    result_dict(py, r.map_err(perception_err)?)
}

/// Perceives one coloured world-frame cloud. Returns a dict of particles, normals, tool_particles, timings_s.
#[pyfunction]
#[pyo3(signature = (points, colors, *, tool=None, ee_pose=None, gripper_width=0.04, params_json=None))]
fn perceive_cloud<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    colors: &Bound<'py, PyAny>,
    tool: Option<&str>,
    ee_pose: Option<Vec<f32>>,
    gripper_width: f32,
    params_json: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let pts = points_arg("points", points)?;
    let cols = points_arg("colors", colors)?;
    if cols.len() != pts.len() {
        return Err(PyValueError::new_err(format!("colors: {} rows for {} points", cols.len(), pts.len())));
    }
    let params = params_arg(params_json)?;
    let (tool, hint) = tool_arg(tool, ee_pose, gripper_width)?;
    let cloud = PointCloud::with_colors(pts, cols.iter().map(|c| [c.x, c.y, c.z]).collect());
    perceive_off_gil(py, params, hint, |p| p.perceive_cloud(&cloud, tool.as_ref()))
}

/// Perceives a camera frame directory (see the frame format in docs/frame-format.md).
#[pyfunction]
#[pyo3(signature = (frame_dir, *, tool=None, ee_pose=None, gripper_width=0.04, params_json=None))]
fn perceive_frame_dir<'py>(
    py: Python<'py>,
    frame_dir: std::path::PathBuf,
    tool: Option<&str>,
    ee_pose: Option<Vec<f32>>,
    gripper_width: f32,
    params_json: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = params_arg(params_json)?;
    let (tool, hint) = tool_arg(tool, ee_pose, gripper_width)?;
    let frame = py.detach(|| robocook_core::frame::read_frame(&frame_dir)).map_err(core_err)?;
    perceive_off_gil(py, params, hint, |p| match tool {
        Some(t) => p.perceive_views(&frame.views, Some(&t)),
        None => p.perceive_frame(&frame),
    })
}

/// One camera view as `robocook.sim.Cell.observe()` gives it: a dict of `name`, `depth_mm` (H, W) uint16, `color`
/// (H, W, 3) uint8, `intrinsics` (fx, fy, cx, cy) and `world_from_camera` (4, 4) float32.
fn view_arg(i: usize, d: &Bound<'_, PyDict>) -> PyResult<robocook_core::frame::CameraView> {
    use numpy::{PyReadonlyArray2, PyReadonlyArray3};
    let bad = |what: &str| PyValueError::new_err(format!("views[{i}]: {what}"));
    let item = |k: &str| d.get_item(k)?.ok_or_else(|| bad(&format!("no '{k}'")));
    let name: String = item("name")?.extract().map_err(|_| bad("'name' must be a string"))?;
    let depth: PyReadonlyArray2<'_, u16> =
        item("depth_mm")?.extract().map_err(|_| bad("'depth_mm' must be an (H, W) uint16 array"))?;
    let color: PyReadonlyArray3<'_, u8> =
        item("color")?.extract().map_err(|_| bad("'color' must be an (H, W, 3) uint8 array"))?;
    let (fx, fy, cx, cy): (f32, f32, f32, f32) =
        item("intrinsics")?.extract().map_err(|_| bad("'intrinsics' must be (fx, fy, cx, cy)"))?;
    let pose: PyReadonlyArray2<'_, f32> =
        item("world_from_camera")?.extract().map_err(|_| bad("'world_from_camera' must be a (4, 4) float32 array"))?;
    let (h, w) = (depth.shape()[0], depth.shape()[1]);
    if color.shape() != [h, w, 3] || pose.shape() != [4, 4] {
        return Err(bad(&format!(
            "depth {:?}, colour {:?} and pose {:?}: expected (H, W), (H, W, 3) and (4, 4)",
            depth.shape(),
            color.shape(),
            pose.shape()
        )));
    }
    let m = pose.as_array();
    let rows: [[f32; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| m[[r, c]]));
    let world_from_camera = robocook_core::pose::pose_from_matrix(&rows)
        .map_err(|e| bad(&format!("'world_from_camera' is not a rigid transform: {e}")))?;
    Ok(robocook_core::frame::CameraView {
        name,
        intrinsics: robocook_core::frame::CameraIntrinsics { width: w as u32, height: h as u32, fx, fy, cx, cy },
        world_from_camera,
        depth_mm: depth.as_array().iter().copied().collect(),
        color: color
            .as_array()
            .as_standard_layout()
            .as_slice()
            .expect("standard layout")
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
    })
}

/// Perceives camera views given as Python dicts (those `robocook.sim.Cell.observe()` returns).
#[pyfunction]
#[pyo3(signature = (views, *, tool=None, ee_pose=None, gripper_width=0.04, params_json=None))]
fn perceive_views<'py>(
    py: Python<'py>,
    views: Vec<Bound<'py, PyDict>>,
    tool: Option<&str>,
    ee_pose: Option<Vec<f32>>,
    gripper_width: f32,
    params_json: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = params_arg(params_json)?;
    let (tool, hint) = tool_arg(tool, ee_pose, gripper_width)?;
    if views.is_empty() {
        return Err(PyValueError::new_err("views: at least one camera view"));
    }
    let views = views.iter().enumerate().map(|(i, d)| view_arg(i, d)).collect::<PyResult<Vec<_>>>()?;
    perceive_off_gil(py, params, hint, |p| p.perceive_views(&views, tool.as_ref()))
}

/// Reads a `.ply` cloud: (points (N, 3) float32, colours (N, 3) float32 in [0, 1] or None).
/// (points, colours or None) as numpy arrays.
type PlyArrays<'py> = (Bound<'py, PyArray2<f32>>, Option<Bound<'py, PyArray2<f32>>>);

#[pyfunction]
fn read_ply<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<PlyArrays<'py>> {
    let c = py.detach(|| robocook_core::io::read_ply(&path)).map_err(core_err)?;
    let cols = match &c.colors {
        Some(cs) => Some(to_numpy(py, &cs.iter().map(|c| Point3::new(c[0], c[1], c[2])).collect::<Vec<_>>())?),
        None => None,
    };
    Ok((to_numpy(py, &c.points)?, cols))
}

/// Chamfer distance (mean nearest distance both ways, summed), m.
#[pyfunction]
fn chamfer(py: Python<'_>, a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<f64> {
    let (a, b) = (points_arg("a", a)?, points_arg("b", b)?);
    py.detach(|| robocook_graph::metrics::chamfer(&a, &b)).map_err(metric_err)
}

/// Exact EMD: (mean matched distance in m, assignment (N,) int64 with a[i] matched to b[assignment[i]]).
#[pyfunction]
fn emd<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
) -> PyResult<(f64, Bound<'py, PyArray1<i64>>)> {
    let (a, b) = (points_arg("a", a)?, points_arg("b", b)?);
    let e = py.detach(|| robocook_graph::metrics::emd(&a, &b)).map_err(metric_err)?;
    let idx: Vec<i64> = e.assignment.iter().map(|&j| j as i64).collect();
    Ok((e.mean_distance_m, PyArray1::from_vec(py, idx)))
}

/// The 15 tool names in catalogue order.
#[pyfunction]
fn tool_names() -> Vec<&'static str> {
    ToolKind::ALL.iter().map(|t| t.name()).collect()
}

/// What a dynamics model needs to know of a tool: `category` ("gripper", "press", "punch", "roller", ...), the
/// particle count of each part in the order perception and the dataset list them (`part_sizes`, two fingers for a
/// gripper), `dough_radius_m` (the tool-to-dough edge radius of the GNN's graph, 0 for tools without a model) and
/// `params` (the action parameters' names).
#[pyfunction]
fn tool_info<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let kind = ToolKind::from_name(name).map_err(core_err)?;
    let spec = robocook_core::tool::tool_spec(kind);
    let d = PyDict::new(py);
    d.set_item("name", kind.name())?;
    d.set_item("category", format!("{:?}", kind.category()).to_lowercase())?;
    d.set_item("part_sizes", spec.parts.iter().map(|p| p.particles.len()).collect::<Vec<_>>())?;
    d.set_item("dough_radius_m", spec.dough_radius_m)?;
    d.set_item("params", spec.action_space.params.iter().map(|p| p.name).collect::<Vec<_>>())?;
    Ok(d)
}

/// The default perception parameters as JSON.
#[pyfunction]
fn default_perception_params_json() -> String {
    serde_json::to_string(&PerceptionParams::default()).expect("parameters serialise")
}

/// The reference's values where the defaults depart from them (`PerceptionParams::reference`), as JSON.
#[pyfunction]
fn reference_perception_params_json() -> String {
    serde_json::to_string(&PerceptionParams::reference()).expect("parameters serialise")
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_function(wrap_pyfunction!(errors::_error_example, m)?)?;
    m.add_function(wrap_pyfunction!(perceive_cloud, m)?)?;
    m.add_function(wrap_pyfunction!(perceive_frame_dir, m)?)?;
    m.add_function(wrap_pyfunction!(perceive_views, m)?)?;
    m.add_function(wrap_pyfunction!(read_ply, m)?)?;
    m.add_function(wrap_pyfunction!(chamfer, m)?)?;
    m.add_function(wrap_pyfunction!(emd, m)?)?;
    m.add_function(wrap_pyfunction!(tool_names, m)?)?;
    m.add_function(wrap_pyfunction!(tool_info, m)?)?;
    m.add_function(wrap_pyfunction!(default_perception_params_json, m)?)?;
    m.add_function(wrap_pyfunction!(reference_perception_params_json, m)?)?;
    graph::register(m)?;
    sim::register(m)?;
    plan::register(m)?;
    data::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
