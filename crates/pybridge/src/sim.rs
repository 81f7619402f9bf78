//! Bindings of `robocook-sim`: the simulated cell as a Python object (`robocook.sim.Cell` wraps it).
#![allow(clippy::type_complexity)]
use crate::to_numpy;
use nalgebra::Point3;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocook_core::ToolKind;
use robocook_sim::{Material, SimError};

use crate::errors::sim_err;

/// The simulated cell: the Panda, the tool rack, the dough (MPM) and the four cameras.
#[pyclass(module = "robocook._native")]
pub struct SimCell {
    cell: robocook_sim::cell::SimCell,
}

#[pymethods]
impl SimCell {
    /// A cell with the real initial block of `material` on a grid of `dx` m, sampled from `seed`, the arm ready,
    /// every tool on its rack, and cameras of `camera_size` (width, height); `config`, a cell configuration file
    /// (`crates/sim/cells/default.toml` lists its keys), changes how the actions are carried out.
    #[new]
    #[pyo3(signature = (material, dx, seed, camera_size, config=None))]
    fn new(
        py: Python<'_>,
        material: &str,
        dx: f32,
        seed: u64,
        camera_size: (u32, u32),
        config: Option<std::path::PathBuf>,
    ) -> PyResult<Self> {
        let m = Material::named_or_file(material).map_err(sim_err)?;
        let config = robocook_sim::cell::CellConfig::load_or_default(config.as_deref()).map_err(sim_err)?;
        let cell = py
            .detach(|| robocook_sim::cell::SimCell::new(m, dx, seed, camera_size)?.with_config(config))
            .map_err(sim_err)?;
        Ok(Self { cell })
    }

    /// A cell whose dough fills the volume that the (N, 3) cloud `points` samples (`surface` false: points inside,
    /// e.g. the real `dense.npy`) or encloses (`surface` true: points on its surface, e.g. 300 perceived particles),
    /// resting on the table, otherwise as `SimCell(...)`.
    #[staticmethod]
    #[pyo3(signature = (material, dx, seed, camera_size, points, surface, config=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_cloud(
        py: Python<'_>,
        material: &str,
        dx: f32,
        seed: u64,
        camera_size: (u32, u32),
        points: &Bound<'_, PyAny>,
        surface: bool,
        config: Option<std::path::PathBuf>,
    ) -> PyResult<Self> {
        let m = Material::named_or_file(material).map_err(sim_err)?;
        let config = robocook_sim::cell::CellConfig::load_or_default(config.as_deref()).map_err(sim_err)?;
        let cloud: Vec<nalgebra::Vector3<f32>> = crate::points_arg("dough", points)?.iter().map(|p| p.coords).collect();
        let cell = py
            .detach(|| -> Result<_, SimError> {
                robocook_sim::cell::check_dx(dx)?;
                let dough = if surface {
                    robocook_sim::scene::dough_from_surface(m, dx, seed, &cloud)?
                } else {
                    robocook_sim::scene::dough_from_cloud(m, dx, seed, &cloud)?
                };
                robocook_sim::cell::SimCell::with_dough(dough, seed, camera_size)?.with_config(config)
            })
            .map_err(sim_err)?;
        Ok(Self { cell })
    }

    /// Perturbs the dough (`fold`, `add_piece`, `blob`) with `seed` and lets it come to rest; returns the substeps.
    /// The GIL is released while the cell steps.
    fn perturb(&mut self, py: Python<'_>, kind: &str, seed: u64) -> PyResult<usize> {
        let kind = robocook_sim::cell::Perturbation::from_name(kind).map_err(sim_err)?;
        let cell = &mut self.cell;
        py.detach(|| cell.perturb(kind, seed)).map_err(sim_err)
    }

    /// Puts the dumpling mold on the table, open (a no-op when it is there): the hook's action closes it.
    fn place_mold(&mut self) -> PyResult<()> {
        self.cell.place_mold().map_err(sim_err)
    }

    /// Drops a ball of the dumpling's filling (`material`: a shipped name or a TOML file) of `diameter` (m) over
    /// (x, y) and lets it come to rest; returns the substeps. The GIL is released while the cell steps.
    fn add_filling(&mut self, py: Python<'_>, x: f32, y: f32, diameter: f32, material: &str) -> PyResult<usize> {
        let m = Material::named_or_file(material).map_err(sim_err)?;
        let cell = &mut self.cell;
        py.detach(|| cell.add_filling([x, y], diameter, m)).map_err(sim_err)
    }

    /// Where the filling's particles start in `particles()` (the dough's come first): their count without one.
    fn filling_start(&self) -> usize {
        self.cell.dough().filling_start()
    }

    /// The mold's lid's turn from open (0) towards closed (pi), rad; None without a mold.
    fn mold_angle(&self) -> Option<f32> {
        self.cell.rigid().mold_angle()
    }

    /// The held tool's name, or None.
    fn held(&self) -> Option<&'static str> {
        self.cell.rigid().held().map(|t| t.name())
    }

    /// The MPM particles, (N, 3) float32, m.
    fn particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let pts: Vec<Point3<f32>> = self.cell.dough().positions().iter().map(|p| Point3::from(*p)).collect();
        to_numpy(py, &pts)
    }

    /// Simulated time, s.
    fn time(&self) -> f64 {
        self.cell.rigid().time()
    }

    /// The arm's joint angles (7,), rad, and the gripper's opening, m.
    fn robot_state<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, f32) {
        (PyArray1::from_vec(py, self.cell.configuration().to_vec()), self.cell.rigid().gripper_width())
    }

    /// Fetches the tool from its rack slot (returning the held one first), acts with `params` as the reference
    /// parameterises the tool's action, and keeps holding it. Returns the 15 keyframes' particles, (15, N, 3)
    /// float32. The GIL is released while the cell steps.
    fn apply<'py>(&mut self, py: Python<'py>, tool: &str, params: Vec<f32>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let kind = ToolKind::from_name(tool).map_err(crate::core_err)?;
        // everything checkable before the arm moves: nothing is fetched for an action that cannot run
        self.cell.can_act(kind, &params).map_err(sim_err)?;
        let cell = &mut self.cell;
        let record = py
            .detach(|| -> Result<_, SimError> {
                if cell.rigid().held() != Some(kind) {
                    cell.put_back()?;
                    cell.fetch(kind)?;
                }
                cell.act(&params, |_, _| ())
            })
            .map_err(sim_err)?;
        let n = self.cell.dough().positions().len();
        let flat: Vec<f32> =
            record.keyframes.iter().flat_map(|k| k.particles.iter().flat_map(|p| [p.x, p.y, p.z])).collect();
        PyArray1::from_vec(py, flat).reshape([record.keyframes.len(), n, 3])
    }

    /// Returns the held tool to its rack slot; nothing held is a no-op.
    fn put_back(&mut self, py: Python<'_>) -> PyResult<()> {
        let cell = &mut self.cell;
        py.detach(|| cell.put_back()).map_err(sim_err)
    }

    /// What the four cameras see now: a list of dicts with `name`, `depth_mm` (H, W) uint16 (0: no reading),
    /// `color` (H, W, 3) uint8, `intrinsics` (fx, fy, cx, cy) and `world_from_camera` (4, 4) float32.
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let cell = &mut self.cell;
        let frame = py.detach(|| cell.observe());
        let mut out = Vec::new();
        for v in &frame.views {
            let (w, h) = (v.intrinsics.width as usize, v.intrinsics.height as usize);
            let d = PyDict::new(py);
            d.set_item("name", &v.name)?;
            d.set_item("depth_mm", PyArray1::from_vec(py, v.depth_mm.clone()).reshape([h, w])?)?;
            let rgb: Vec<u8> = v.color.iter().flat_map(|c| *c).collect();
            d.set_item("color", PyArray1::from_vec(py, rgb).reshape([h, w, 3])?)?;
            let k = v.intrinsics;
            d.set_item("intrinsics", (k.fx, k.fy, k.cx, k.cy))?;
            let m = v.world_from_camera.to_homogeneous();
            let rows: Vec<f32> = (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect();
            d.set_item("world_from_camera", PyArray1::from_vec(py, rows).reshape([4, 4])?)?;
            out.push(d);
        }
        Ok(out)
    }
}

/// `identify(observations, prior, dx, seed, evaluations, budget_s, population)`: the material whose cell best
/// reproduces `observations`, a list of `(tool, params, seen)` (`seen` an (N, 3) float32 array of what the cameras
/// saw of the dough after the action on a fresh real initial block), searched by CMA-ES from the material `prior`
/// (`robocook_sim::identify`). Returns a dict: the material's keys, `score_m`, `prior_score_m`, `evaluations`,
/// `seconds`. The GIL is released while the candidates are simulated.
#[pyfunction]
#[pyo3(signature = (observations, prior, dx, seed, evaluations, budget_s, population))]
#[allow(clippy::too_many_arguments)]
fn identify<'py>(
    py: Python<'py>,
    observations: Vec<(String, Vec<f32>, Bound<'py, PyAny>)>,
    prior: &str,
    dx: f32,
    seed: u64,
    evaluations: usize,
    budget_s: f64,
    population: usize,
) -> PyResult<Bound<'py, PyDict>> {
    use robocook_sim::identify::{IdentifyOptions, Observation, SearchSpace};
    let prior = Material::named_or_file(prior).map_err(sim_err)?;
    if !(budget_s > 0.0 && budget_s.is_finite()) {
        return Err(sim_err(SimError::SettingOutOfRange {
            what: "budget_s",
            value: budget_s as f32,
            lo: 0.0,
            hi: f32::INFINITY,
        }));
    }
    let mut obs = Vec::with_capacity(observations.len());
    for (i, (tool, params, seen)) in observations.iter().enumerate() {
        let tool = ToolKind::from_name(tool).map_err(crate::errors::core_err)?;
        let seen = crate::points_arg(&format!("observations[{i}] seen"), seen)?;
        obs.push(Observation { tool, params: params.clone(), seen });
    }
    let options = IdentifyOptions {
        dx,
        seed,
        max_evaluations: evaluations,
        budget: std::time::Duration::from_secs_f64(budget_s),
        population,
    };
    let found = py
        .detach(|| robocook_sim::identify::identify(&prior, &obs, &SearchSpace::default(), &options, |_, _| ()))
        .map_err(sim_err)?;
    let d = PyDict::new(py);
    let m = &found.material;
    d.set_item("name", &m.name)?;
    d.set_item("youngs_modulus", m.youngs_modulus)?;
    d.set_item("poisson_ratio", m.poisson_ratio)?;
    d.set_item("yield_stress", m.yield_stress)?;
    d.set_item("density", m.density)?;
    d.set_item("table_friction", m.table_friction)?;
    d.set_item("tool_friction", m.tool_friction)?;
    d.set_item("description", &m.description)?;
    d.set_item("score_m", found.score_m)?;
    d.set_item("prior_score_m", found.prior_score_m)?;
    d.set_item("evaluations", found.evaluations)?;
    d.set_item("seconds", found.seconds)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SimCell>()?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    Ok(())
}
