//! Bindings of the recordings (`robocook-record`): read a run's MCAP file, or write one from
//! Python (particles, robot states and actions on the same topics and schemas, so Foxglove and `robocook inspect`
//! show it alike).
use crate::errors::{dataset_err, record_err};
use crate::{points_arg, to_numpy};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use robocook_core::frame::RobotSnapshot;
use robocook_core::{Action, ToolKind};
use robocook_record::{RecordError, Recorder, read_run as read};

/// What `read_run` hands Python: metadata JSON, perceived cloud times and clouds, the simulator's cloud times and
/// clouds, the camera images.
type ReadRun<'py> = (
    String,
    Bound<'py, PyArray1<f64>>,
    Vec<Bound<'py, PyArray2<f32>>>,
    Bound<'py, PyArray1<f64>>,
    Vec<Bound<'py, PyArray2<f32>>>,
    Vec<Image<'py>>,
);

/// A camera image: time s, camera, `color` or `depth`, the PNG file's bytes.
type Image<'py> = (f64, String, String, Bound<'py, pyo3::types::PyBytes>);

/// A recording read back: (JSON of {counts, transitions, actions, robot, marks, cut_short}, perceived particle
/// cloud times (K,) float64 s, the K clouds (N, 3) float32, the same two for the simulator's particles
/// (`/sim/particles`), and the camera images as (time s, camera, kind, PNG bytes)). A file that ends early (a killed
/// run) reads to where it was cut.
#[pyfunction]
pub fn read_run<'py>(py: Python<'py>, path: &str) -> PyResult<ReadRun<'py>> {
    if !std::path::Path::new(path).is_file() {
        return Err(PyOSError::new_err(format!("{path}: no such file")));
    }
    let run = py.detach(|| read(std::path::Path::new(path))).map_err(record_err)?;
    let meta = serde_json::json!({
        "counts": run.counts, "transitions": run.transitions, "actions": run.actions, "robot": run.robot,
        "marks": run.marks, "cut_short": run.cut_short,
    });
    let split = |c: &[(f64, Vec<nalgebra::Point3<f32>>)]| -> PyResult<_> {
        let times = PyArray1::from_vec(py, c.iter().map(|(t, _)| *t).collect());
        Ok((times, c.iter().map(|(_, p)| to_numpy(py, p)).collect::<PyResult<Vec<_>>>()?))
    };
    let (times, clouds) = split(&run.particles)?;
    let (true_times, true_clouds) = split(&run.true_particles)?;
    let images = run
        .images
        .iter()
        .map(|(t, cam, kind, png)| (*t, cam.clone(), kind.clone(), pyo3::types::PyBytes::new(py, png)))
        .collect();
    Ok((meta.to_string(), times, clouds, true_times, true_clouds, images))
}

/// A collection episode's training samples (`robocook_record::episode_samples`), one dict an action:
/// `sequence`, `tool`, `params`, `travel_m` (K,), `frames` (K,), `particles` (K, N, 3), `tool_particles` (a list of K
/// (M, 3) arrays), `end_again` (N, 3) and `true_end` ((P, 3) or None). The GIL is released while it perceives.
#[pyfunction]
#[pyo3(signature = (path, keyframes=16, params_json=None))]
pub fn episode_samples<'py>(
    py: Python<'py>,
    path: &str,
    keyframes: usize,
    params_json: Option<&str>,
) -> PyResult<Vec<Bound<'py, pyo3::types::PyDict>>> {
    use pyo3::types::PyDictMethods;
    use robocook_record::episode_samples as samples;
    if !std::path::Path::new(path).is_file() {
        return Err(PyOSError::new_err(format!("{path}: no such file")));
    }
    if keyframes < 2 {
        return Err(PyValueError::new_err(format!("keyframes: at least 2 (the start and the end), got {keyframes}")));
    }
    let params = crate::reference_params_with(params_json)?;
    let got = py.detach(|| samples(std::path::Path::new(path), keyframes, &params)).map_err(dataset_err)?;
    got.iter()
        .map(|s| {
            let d = pyo3::types::PyDict::new(py);
            d.set_item("sequence", s.sequence)?;
            d.set_item("tool", s.action.tool.name())?;
            d.set_item("params", s.action.params.clone())?;
            d.set_item("travel_m", PyArray1::from_vec(py, s.travel_m.clone()))?;
            d.set_item("frames", PyArray1::from_vec(py, s.frames.clone()))?;
            let n = s.particles.first().map_or(0, Vec::len);
            let flat: Vec<f32> = s.particles.iter().flatten().flat_map(|p| [p.x, p.y, p.z]).collect();
            d.set_item("particles", PyArray1::from_vec(py, flat).reshape([s.particles.len(), n, 3])?)?;
            let tools = s.tool_particles.iter().map(|t| to_numpy(py, t)).collect::<PyResult<Vec<_>>>()?;
            d.set_item("tool_particles", tools)?;
            d.set_item("end_again", to_numpy(py, &s.end_again)?)?;
            d.set_item("true_end", s.true_end.as_ref().map(|t| to_numpy(py, t)).transpose()?)?;
            Ok(d)
        })
        .collect()
}

/// Writes a recording (`robocook.data.Recorder`). Each record is flushed to disk as it is written, so a recorder
/// never closed (the process killed) leaves a file that reads up to its last record.
#[pyclass(module = "robocook._native", unsendable)]
pub struct PyRecorder {
    inner: Option<Recorder>,
}

impl PyRecorder {
    /// Writes one record with `write`, then flushes it to disk.
    fn record(&mut self, write: impl FnOnce(&mut Recorder) -> Result<(), RecordError>) -> PyResult<()> {
        let r = self.inner.as_mut().ok_or_else(|| PyValueError::new_err("the recorder is closed"))?;
        write(r).and_then(|()| r.flush()).map_err(record_err)
    }
}

fn time_arg(t_s: f64) -> PyResult<f64> {
    if t_s.is_finite() && t_s >= 0.0 {
        Ok(t_s)
    } else {
        Err(PyValueError::new_err(format!("t_s: expected a time >= 0 s since the run began, got {t_s}")))
    }
}

#[pymethods]
impl PyRecorder {
    #[new]
    fn new(path: &str) -> PyResult<Self> {
        Ok(Self { inner: Some(Recorder::create(std::path::Path::new(path)).map_err(record_err)?) })
    }

    /// Records particles (N, 3) float32, world frame, at `t_s`.
    fn particles(&mut self, points: &Bound<'_, PyAny>, t_s: f64) -> PyResult<()> {
        let p = points_arg("points", points)?;
        let t = time_arg(t_s)?;
        self.record(|r| r.particles(&p, t))
    }

    /// Records the robot's state: flange position (3), orientation quaternion (x, y, z, w), gripper width, tool.
    #[pyo3(signature = (ee_position, ee_orientation_xyzw, gripper_width_m, tool, t_s))]
    fn robot(
        &mut self,
        ee_position: [f32; 3],
        ee_orientation_xyzw: [f32; 4],
        gripper_width_m: f32,
        tool: Option<&str>,
        t_s: f64,
    ) -> PyResult<()> {
        let [x, y, z, w] = ee_orientation_xyzw;
        let q = Quaternion::new(w, x, y, z);
        let qn = q.norm();
        if !qn.is_finite() || qn <= 1e-6 || !ee_position.iter().all(|v| v.is_finite()) || !gripper_width_m.is_finite() {
            return Err(PyValueError::new_err(
                "robot: the position, quaternion and width must be finite, the quaternion non-zero",
            ));
        }
        let tool = tool.map(ToolKind::from_name).transpose().map_err(crate::core_err)?;
        let pose = Isometry3::from_parts(Translation3::from(ee_position), UnitQuaternion::from_quaternion(q));
        let r = RobotSnapshot { ee_pose: pose, gripper_width_m, tool };
        let t = time_arg(t_s)?;
        self.record(|rec| rec.robot(&r, t))
    }

    /// Records a planned action: the tool and its parameters.
    fn action(&mut self, tool: &str, params: Vec<f32>, t_s: f64) -> PyResult<()> {
        let tool = ToolKind::from_name(tool).map_err(crate::core_err)?;
        let t = time_arg(t_s)?;
        self.record(|r| r.action(&Action { tool, params }, t))
    }

    /// Records the simulator's particles (N, 3) float32, world frame, at `t_s` (`/sim/particles`).
    fn true_particles(&mut self, points: &Bound<'_, PyAny>, t_s: f64) -> PyResult<()> {
        let p = points_arg("points", points)?;
        let t = time_arg(t_s)?;
        self.record(|r| r.true_particles(&p, t))
    }

    /// Records a data-collection mark: what the next frame is (`/collect/marks`).
    fn mark(&mut self, sequence: usize, phase: &str, frame: u64, tool_travel_m: f32, t_s: f64) -> PyResult<()> {
        let t = time_arg(t_s)?;
        self.record(|r| r.mark(sequence, phase, frame, tool_travel_m, t))
    }

    /// Writes the file's summary and closes it; later calls raise `ValueError`.
    fn close(&mut self) -> PyResult<()> {
        match self.inner.take() {
            Some(r) => r.finish().map_err(record_err),
            None => Ok(()),
        }
    }
}

/// The real RoboCook data's folder: `$ROBOCOOK_REAL_DATA`, else the repository's `assets/robocook-real`
/// (`robocook_core::data::real_data_dir`).
#[pyfunction]
pub fn real_data_dir() -> String {
    robocook_core::data::real_data_dir().to_string_lossy().into_owned()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(real_data_dir, m)?)?;
    m.add_function(wrap_pyfunction!(read_run, m)?)?;
    m.add_function(wrap_pyfunction!(episode_samples, m)?)?;
    m.add("Recorder", m.py().get_type::<PyRecorder>())?;
    Ok(())
}
