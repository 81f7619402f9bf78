//! Bindings of the learned planner (`robocook_planner::learned::LearnedPlanner`): its decisions are the Rust code's
//! that `robocook run letter|shape` runs; its models are Python objects (`robocook.models`' loaded classifier,
//! policies and dynamics models, run by PyTorch), called back for each decision; the tool's motion for an action is
//! the simulated cell's in kinematic mode, as the executive's. `robocook.plan.LearnedPlanner` wraps it.
use crate::errors::raise;
use nalgebra::Point3;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocook_core::ToolKind;
use robocook_planner::learned::{ActionSource, LearnedPlanner, ToolChoice};
use robocook_planner::model::{ClassifierModel, DynamicsModel, ModelError, PolicyModel, Rollouts};
use robocook_planner::{Planner, Step};
use std::collections::BTreeMap;

/// A Python model's failure, as the planner reports it.
fn py_model_err(what: &str, e: PyErr) -> ModelError {
    ModelError::Input(format!("the Python {what} raised: {e}"))
}

/// `clouds` as one (B, N, 3) float32 array.
fn batch<'py>(py: Python<'py>, clouds: &[Vec<Point3<f32>>]) -> PyResult<Bound<'py, PyAny>> {
    let n = clouds.first().map_or(0, Vec::len);
    if clouds.iter().any(|c| c.len() != n) {
        return Err(PyValueError::new_err("clouds of different sizes in one batch"));
    }
    let flat: Vec<f32> = clouds.iter().flat_map(|c| c.iter().flat_map(|p| [p.x, p.y, p.z])).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([clouds.len(), n, 3])?.into_any())
}

/// A float array's values and shape, whatever its float dtype (numpy converts).
fn floats(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<f32>)> {
    let np = PyModule::import(py, "numpy")?;
    let arr = np.call_method1("ascontiguousarray", (obj, "float32"))?;
    let arr: PyReadonlyArrayDyn<'_, f32> =
        arr.extract().map_err(|_| PyValueError::new_err(format!("{what}: not an array of floats")))?;
    let values = arr.as_slice().map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?.to_vec();
    Ok((arr.shape().to_vec(), values))
}

/// `robocook.models.load_classifier()`'s object: `probabilities(current, target)` on (B, 300, 3) arrays.
struct PyClassifier(Py<PyAny>);

impl ClassifierModel for PyClassifier {
    fn probabilities_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        Python::attach(|py| -> PyResult<Vec<Vec<f32>>> {
            let out = self.0.call_method1(py, "probabilities", (batch(py, current)?, batch(py, target)?))?;
            let (shape, v) = floats(py, out.bind(py), "the classifier's probabilities")?;
            if shape != [current.len(), ToolKind::ALL.len()] {
                return Err(PyValueError::new_err(format!("probabilities of shape {shape:?}, not (B, 15)")));
            }
            Ok(v.chunks_exact(ToolKind::ALL.len()).map(<[f32]>::to_vec).collect())
        })
        .map_err(|e| py_model_err("classifier", e))
    }
}

/// `robocook.models.load_policy(tool)`'s object: `act(current, target)` on (B, 300, 3) arrays.
struct PyPolicy {
    obj: Py<PyAny>,
    tool: ToolKind,
    params: Vec<String>,
}

impl PolicyModel for PyPolicy {
    fn tool(&self) -> ToolKind {
        self.tool
    }

    fn params(&self) -> &[String] {
        &self.params
    }

    fn act_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let p = self.params.len();
        Python::attach(|py| -> PyResult<Vec<Vec<f32>>> {
            let out = self.obj.call_method1(py, "act", (batch(py, current)?, batch(py, target)?))?;
            let (shape, v) = floats(py, out.bind(py), "the policy's actions")?;
            if shape != [current.len(), p] {
                return Err(PyValueError::new_err(format!("actions of shape {shape:?}, not (B, {p})")));
            }
            Ok(v.chunks_exact(p).map(<[f32]>::to_vec).collect())
        })
        .map_err(|e| py_model_err(&format!("{} policy", self.tool.name()), e))
    }
}

/// `robocook.models.load_dynamics(tool)`'s object: `rollout(dough (B, N, 3), tool (B, K, M, 3))` -> (B, S, N, 3).
struct PyDynamics {
    obj: Py<PyAny>,
    tool: ToolKind,
}

impl DynamicsModel for PyDynamics {
    fn tool(&self) -> ToolKind {
        self.tool
    }

    fn rollout_batch(
        &self,
        dough: &[Vec<Point3<f32>>],
        tool: &[Vec<Vec<Point3<f32>>>],
    ) -> Result<Rollouts, ModelError> {
        Python::attach(|py| -> PyResult<Rollouts> {
            let (b, n) = (dough.len(), dough.first().map_or(0, Vec::len));
            let (k, m) = (tool.first().map_or(0, Vec::len), tool.first().and_then(|t| t.first()).map_or(0, Vec::len));
            if tool.len() != b || tool.iter().any(|t| t.len() != k || t.iter().any(|f| f.len() != m)) {
                return Err(PyValueError::new_err("tool keyframes of different sizes in one batch"));
            }
            let flat: Vec<f32> =
                tool.iter().flat_map(|t| t.iter().flat_map(|f| f.iter().flat_map(|p| [p.x, p.y, p.z]))).collect();
            let tools = PyArray1::from_vec(py, flat).reshape([b, k, m, 3])?;
            let out = self.obj.call_method1(py, "rollout", (batch(py, dough)?, tools))?;
            let (shape, v) = floats(py, out.bind(py), "the dynamics model's rollout")?;
            if shape.len() != 4 || shape[0] != b || shape[2] != n || shape[3] != 3 {
                return Err(PyValueError::new_err(format!("a rollout of shape {shape:?}, not (B, S, {n}, 3)")));
            }
            let s = shape[1];
            let cloud = |c: &[f32]| c.chunks_exact(3).map(|p| Point3::new(p[0], p[1], p[2])).collect::<Vec<_>>();
            Ok(v.chunks_exact(s * n * 3).map(|per| per.chunks_exact(n * 3).map(cloud).collect()).collect())
        })
        .map_err(|e| py_model_err(&format!("{} dynamics model", self.tool.name()), e))
    }
}

/// The learned planner towards a target, its models Python objects (see the module's docstring).
#[pyclass(module = "robocook._native", unsendable)]
pub struct LearnedPlannerCore {
    inner: LearnedPlanner,
}

fn tool_of(name: &str) -> PyResult<ToolKind> {
    ToolKind::from_name(name).map_err(crate::core_err)
}

#[pymethods]
impl LearnedPlannerCore {
    /// A planner towards `target` ((300, 3) float32, world frame, m). `dynamics` and `policies` map tool names to
    /// loaded models; `classifier` (a loaded classifier) chooses the tools, or `tools` (names, in order) gives
    /// them. `cem_fallback` lets CEM plan a tool without a policy; `max_actions` is the classifier's plan's budget;
    /// `cell_config` a cell configuration file (how the tool's motion is placed); `seed` CEM's.
    #[new]
    #[pyo3(signature = (target, dynamics, policies, classifier=None, tools=None, max_actions=12, cem_fallback=false, seed=0, cell_config=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        target: &Bound<'_, PyAny>,
        dynamics: &Bound<'_, PyDict>,
        policies: &Bound<'_, PyDict>,
        classifier: Option<Py<PyAny>>,
        tools: Option<Vec<String>>,
        max_actions: usize,
        cem_fallback: bool,
        seed: u64,
        cell_config: Option<std::path::PathBuf>,
    ) -> PyResult<Self> {
        let target = crate::points_arg("target", target)?;
        let mut dyn_models: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        for (name, obj) in dynamics.iter() {
            let tool = tool_of(&name.extract::<String>()?)?;
            dyn_models.insert(tool, Box::new(PyDynamics { obj: obj.unbind(), tool }));
        }
        let mut pol: BTreeMap<ToolKind, Box<dyn PolicyModel>> = BTreeMap::new();
        for (name, obj) in policies.iter() {
            let tool = tool_of(&name.extract::<String>()?)?;
            let params: Vec<String> = obj.getattr("params")?.extract()?;
            let expected = robocook_core::tool::tool_spec(tool).action_space.params.len();
            if params.len() != expected {
                return Err(PyValueError::new_err(format!(
                    "the policy given for {} has {} parameters, the tool {expected}",
                    tool.name(),
                    params.len()
                )));
            }
            pol.insert(tool, Box::new(PyPolicy { obj: obj.unbind(), tool, params }));
        }
        let choice = match (classifier, tools) {
            (Some(c), None) => {
                if max_actions == 0 {
                    return Err(PyValueError::new_err("max_actions: at least one"));
                }
                ToolChoice::Classifier { model: Box::new(PyClassifier(c)), max_actions }
            }
            (None, Some(t)) => ToolChoice::Sequence(t.iter().map(|n| tool_of(n)).collect::<PyResult<_>>()?),
            _ => return Err(PyValueError::new_err("give a classifier or a list of tools, one of the two")),
        };
        let cem = robocook_planner::cem::CemSettings { seed, ..Default::default() };
        let source = ActionSource::Policies { policies: pol, fallback: cem_fallback.then_some(cem) };
        let config =
            robocook_sim::cell::CellConfig::load_or_default(cell_config.as_deref()).map_err(crate::errors::sim_err)?;
        let motion = Box::new(robocook_planner::motion::KinematicMotion::new(config));
        let inner = LearnedPlanner::new(target, choice, dyn_models, source, motion)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { inner })
    }

    /// The next step for the dough's perceived `particles` ((300, 3) float32): `("act", tool, params)`,
    /// `("clear_scraps", None, [])` or `("done", None, [])`. A model that fails, or a tool that cannot be planned,
    /// raises `PlanFailed`.
    fn plan(&mut self, particles: &Bound<'_, PyAny>) -> PyResult<(&'static str, Option<&'static str>, Vec<f32>)> {
        let particles = crate::points_arg("particles", particles)?;
        let step = self.inner.plan(&particles, None).map_err(|e| raise("PlanFailed", e.to_string()))?;
        Ok(match step {
            Step::Act(a) => ("act", Some(a.tool.name()), a.params),
            Step::ClearScraps => ("clear_scraps", None, Vec::new()),
            Step::Done => ("done", None, Vec::new()),
        })
    }

    /// The decisions so far as JSON (a list of objects, as `robocook run letter --json` reports them).
    fn decisions_json(&self) -> PyResult<String> {
        serde_json::to_string(self.inner.decisions()).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LearnedPlannerCore>()
}
