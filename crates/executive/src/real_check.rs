//! The real-data check (`docs/real-check.md`): how well a predictor (the simulated cell, a learned model) foresees
//! real dough. The transitions are discovered in the real data's layout ([`transitions`]): each stage of a letter
//! after its `000` is one (`R1` = R 000 -> 001_gripper_sym_rod, `R2` = R 001 -> 002_punch_circle, ...; the shipped
//! data has R and O): the predictor starts from the real dough, applies the actions the real robot executed, and its 300 surface
//! particles are held against the real camera capture taken after them (the mean distance from each real dough point
//! to its nearest predicted particle; the cameras never see the bottom, so one direction only).
//!
//! Each transition is scored next to the no-change guess (the start's particles), the original GNN's prediction
//! shipped beside the capture, and the floor (our perception's own particles of the capture: what an exact predictor
//! scores at best, since 300 particles sample a surface only so finely).
use nalgebra::{Point3, Vector3};
use robocook_core::io::{read_npy_points, read_ply};
use robocook_core::mesh::voxel_downsample;
use robocook_core::{Action, ToolKind};
use robocook_graph::metrics::{chamfer, one_way_mean_nearest};
use robocook_perception::outlier::remove_outliers_repeated;
use robocook_perception::rgbd::{crop, segment_by_color};
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::cell::SimCell;
use robocook_sim::{Material, SimError};
use std::path::{Path, PathBuf};

/// One transition of the real data: a letter's stage before and the stage after it, whose actions lead there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TransitionSpec {
    /// The letter and the after stage's number: `R1`, `B3`, ...
    pub name: String,
    /// The letter (its folder under `letters/`).
    pub letter: String,
    /// The stage before (`000`, or the previous `NNN_tool`).
    pub before: String,
    /// The stage after (`NNN_tool`, holding `actions.npy` and `raw_4096_rgb.ply`).
    pub after: String,
}

/// The transitions of `letters` (all the data has when `None`, in letter order) in the real data's layout under
/// `root`: `letters/X/stages/000` (with `surface_300.npy` and `dense.npy`) and after it each `NNN_tool` stage holding
/// `actions.npy` and `raw_4096_rgb.ply`, in order. Refused: a letter that is not there (the error lists those that
/// are; a letter without a `stages` folder, as the shipped B, C and K with a target only, is not there), a letter
/// without a `000` stage or without a stage after it.
pub fn transitions(root: &Path, letters: Option<&[String]>) -> Result<Vec<TransitionSpec>, RealCheckError> {
    let dir = root.join("letters");
    let names = |path: &Path| -> Result<Vec<String>, RealCheckError> {
        let read = std::fs::read_dir(path)
            .map_err(|e| RealCheckError::Data { path: path.to_path_buf(), reason: e.to_string() })?;
        let mut names: Vec<String> = read
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_dir())
            .filter_map(|e| e.file_name().into_string().ok())
            .collect();
        names.sort();
        Ok(names)
    };
    // the letters with captured stages (the shipped B, C and K have a target only)
    let there: Vec<String> = names(&dir)?.into_iter().filter(|l| dir.join(l).join("stages").is_dir()).collect();
    let wanted: Vec<String> = match letters {
        Some(l) => l.to_vec(),
        None => there.clone(),
    };
    let mut out = Vec::new();
    for letter in wanted {
        if !there.contains(&letter) {
            return Err(RealCheckError::NoLetter { letter, root: dir.clone(), there: there.join(", ") });
        }
        let stages_dir = dir.join(&letter).join("stages");
        let stages = names(&stages_dir)?;
        if stages.first().map(String::as_str) != Some("000") {
            return Err(RealCheckError::Data { path: stages_dir.join("000"), reason: "no stage 000".into() });
        }
        let after: Vec<&String> = stages[1..]
            .iter()
            .filter(|s| ["actions.npy", "raw_4096_rgb.ply"].iter().all(|f| stages_dir.join(s).join(f).is_file()))
            .collect();
        if after.is_empty() {
            let reason = "no stage after 000 with actions.npy and raw_4096_rgb.ply".into();
            return Err(RealCheckError::Data { path: stages_dir, reason });
        }
        let mut before = "000".to_string();
        for (k, stage) in after.into_iter().enumerate() {
            let name = format!("{letter}{}", k + 1);
            out.push(TransitionSpec { name, letter: letter.clone(), before, after: stage.clone() });
            before = stage.clone();
        }
    }
    Ok(out)
}

/// The real preprocessing of a capture (protocol step 4): 1 mm voxels, then statistical outlier removal with 50
/// neighbours and a std ratio of 1.5, repeated until a pass removes nothing.
pub const REAL_VOXEL_M: f32 = 0.001;
/// Neighbours of the real points' outlier removal.
pub const REAL_OUTLIER_NEIGHBORS: usize = 50;
/// Std ratio of the real points' first outlier pass.
pub const REAL_OUTLIER_STD_RATIO: f32 = 1.5;
/// How much the ratio grows with each further pass, as in the original's loop. With the ratio fixed at 1.5 the
/// passes never stop removing on these sparse captures: they eat the dough down to nothing in ~40 passes (measured:
/// 1,592 points of R/000 to 0); growing, they stop after 4-6 passes with 1,350-1,650 points, the protocol's "about
/// 1,500-1,700".
pub const REAL_OUTLIER_STD_STEP: f32 = 0.5;

/// What went wrong in the check.
#[derive(Debug, thiserror::Error)]
pub enum RealCheckError {
    /// A file of the real data could not be read.
    #[error("reading {path}: {reason} (is the real data there? set --data or ROBOCOOK_REAL_DATA)")]
    Data {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Perception failed on a real capture.
    #[error("perceiving {path}: {source}")]
    Perception {
        /// The capture.
        path: PathBuf,
        /// Why.
        source: robocook_perception::PerceptionError,
    },
    /// A letter asked for that the real data has no captured stages of.
    #[error("no letter '{letter}' with captured stages in {root} (there: {there})")]
    NoLetter {
        /// The letter.
        letter: String,
        /// Where the letters are.
        root: PathBuf,
        /// The letters there are.
        there: String,
    },
    /// The predictor failed.
    #[error("{transition}: the prediction failed: {reason}")]
    Predictor {
        /// Which transition.
        transition: String,
        /// Why.
        reason: String,
    },
}

/// One transition, loaded and preprocessed: everything a predictor needs and everything its score is set beside.
#[derive(Clone, Debug)]
pub struct Transition {
    /// The letter and the after stage's number (R1, R2, O1, O2, ...).
    pub name: String,
    /// Whether it starts from a letter's stage 000 (the original perception's clean start).
    pub first: bool,
    /// The tool of the actions.
    pub tool: ToolKind,
    /// The actions the real robot executed, in order.
    pub actions: Vec<Action>,
    /// The start's 300 surface particles: the original perception's for a first transition, ours of the previous
    /// capture for a second.
    pub start_surface: Vec<Point3<f32>>,
    /// Points inside the start's dough (the original's `dense.npy`, or our perception's inside samples).
    pub start_dense: Vec<Point3<f32>>,
    /// The real dough points of the capture after the actions (protocol step 4).
    pub real: Vec<Point3<f32>>,
    /// The original GNN's prediction shipped beside the capture (`gnn_predicted_300.npy`), where there is one. For a
    /// later transition it started from its own predicted stage, not the capture, so it has no clean reference there.
    pub gnn: Option<Vec<Point3<f32>>>,
    /// Our perception's 300 particles of the capture after the actions.
    pub floor: Vec<Point3<f32>>,
    /// The real dough points of the capture before the actions (for the change between the two captures).
    pub real_before: Vec<Point3<f32>>,
}

/// One transition's figures, m.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    /// The transition (R1, R2, O1, O2, ...).
    pub transition: String,
    /// Whether it starts from a letter's stage 000.
    pub first: bool,
    /// The predictor.
    pub predictor_m: f64,
    /// The no-change guess.
    pub no_change_m: f64,
    /// The original GNN's shipped prediction, where the data has one.
    pub original_gnn_m: Option<f64>,
    /// Our perception's particles of the capture itself.
    pub floor_m: f64,
    /// Chamfer distance between the real points of the two captures: how much the dough changed.
    pub capture_change_chamfer_m: f64,
    /// Real dough points held against the predictions.
    pub real_points: usize,
}

/// The real dough points of a capture: hue <= 80 degrees, inside the crop box, 1 mm voxels, repeated statistical
/// outlier removal (50 neighbours, ratio 1.5, then 2.0, ...) until none is removed (protocol step 4).
pub fn real_dough_points(
    cloud: &robocook_core::PointCloud,
    params: &PerceptionParams,
) -> Result<Vec<Point3<f32>>, robocook_perception::PerceptionError> {
    let roi = crop(cloud, Point3::from(params.crop_min), Point3::from(params.crop_max));
    let dough = segment_by_color(&roi, &params.color)?;
    let (vox, _) = voxel_downsample(&dough.points, REAL_VOXEL_M);
    Ok(remove_outliers_repeated(&vox, REAL_OUTLIER_NEIGHBORS, REAL_OUTLIER_STD_RATIO, REAL_OUTLIER_STD_STEP, 100))
}

/// Loads `specs` ([`transitions`]) from the real data's root (`assets/robocook-real`), perceiving the captures with
/// `params` (the default perception: see the floor).
pub fn load(
    root: &Path,
    specs: &[TransitionSpec],
    params: &PerceptionParams,
) -> Result<Vec<Transition>, RealCheckError> {
    let points = |path: PathBuf| {
        read_npy_points(&path).map_err(|e| RealCheckError::Data { path: path.clone(), reason: e.to_string() })
    };
    // each capture read and preprocessed once: a letter's middle capture ends its first transition and starts its
    // second (with the same tool acting before it), so its real points and its perception serve both
    let mut captures: Vec<Capture> = Vec::new();
    let capture = |captures: &mut Vec<Capture>, stage: &Path| -> Result<usize, RealCheckError> {
        let path = stage.join("raw_4096_rgb.ply");
        if let Some(i) = captures.iter().position(|c| c.path == path) {
            return Ok(i);
        }
        let cloud = read_ply(&path).map_err(|e| RealCheckError::Data { path: path.clone(), reason: e.to_string() })?;
        let real = real_dough_points(&cloud, params)
            .map_err(|source| RealCheckError::Perception { path: path.clone(), source })?;
        captures.push(Capture { path, cloud, real, perceived: None });
        Ok(captures.len() - 1)
    };
    // our perception of a capture, with the variants for the tool that acted before it (once)
    let perceive =
        |c: &mut Capture, tool: Option<ToolKind>| -> Result<robocook_perception::Perceived, RealCheckError> {
            if c.perceived.is_none() {
                let fail = |source| RealCheckError::Perception { path: c.path.clone(), source };
                let mut perception = Perception::new(params.clone()).map_err(fail)?;
                perception.set_tool_hint(tool);
                c.perceived = Some(perception.perceive_cloud(&c.cloud, None).map_err(fail)?);
            }
            Ok(c.perceived.clone().expect("perceived above"))
        };
    let mut out = Vec::with_capacity(specs.len());
    for TransitionSpec { name, letter, before, after } in specs {
        let stages = root.join("letters").join(letter).join("stages");
        let (from, to) = (stages.join(before), stages.join(after));
        let actions = robocook_planner::stage_actions(&to)
            .map_err(|e| RealCheckError::Data { path: to.clone(), reason: e.to_string() })?;
        let tool = actions
            .first()
            .map(|a| a.tool)
            .ok_or_else(|| RealCheckError::Data { path: to.join("actions.npy"), reason: "no action".into() })?;
        let (start, next) = (capture(&mut captures, &from)?, capture(&mut captures, &to)?);
        let (start_surface, start_dense) = if before == "000" {
            (points(from.join("surface_300.npy"))?, points(from.join("dense.npy"))?)
        } else {
            // the real state after the first action is known only through its capture: our perception of it, with
            // the variants for the tool that acted before it
            let prev_tool = robocook_planner::stage_actions(&from).ok().and_then(|a| a.first().map(|a| a.tool));
            let p = perceive(&mut captures[start], prev_tool)?;
            (p.particles, p.dense)
        };
        let floor = perceive(&mut captures[next], Some(tool))?.particles;
        let gnn_path = to.join("gnn_predicted_300.npy");
        let gnn = if gnn_path.is_file() { Some(points(gnn_path)?) } else { None };
        out.push(Transition {
            name: name.clone(),
            first: before == "000",
            tool,
            actions,
            start_surface,
            start_dense,
            real: captures[next].real.clone(),
            gnn,
            floor,
            real_before: captures[start].real.clone(),
        });
    }
    Ok(out)
}

/// A real capture, read once for [`load`]: its cloud, its real dough points, and our perception of it when needed.
struct Capture {
    path: PathBuf,
    cloud: robocook_core::PointCloud,
    real: Vec<Point3<f32>>,
    perceived: Option<robocook_perception::Perceived>,
}

/// The figure: the mean distance from each real dough point to its nearest predicted particle, m.
pub fn score(real: &[Point3<f32>], predicted: &[Point3<f32>]) -> f64 {
    one_way_mean_nearest(real, predicted)
}

/// Scores `predict` on every transition beside the no-change guess, the original GNN and the floor.
pub fn evaluate(
    transitions: &[Transition],
    mut predict: impl FnMut(&Transition) -> Result<Vec<Point3<f32>>, RealCheckError>,
) -> Result<Vec<Row>, RealCheckError> {
    transitions
        .iter()
        .map(|t| {
            let predicted = predict(t)?;
            Ok(Row {
                transition: t.name.clone(),
                first: t.first,
                predictor_m: score(&t.real, &predicted),
                no_change_m: score(&t.real, &t.start_surface),
                original_gnn_m: t.gnn.as_ref().map(|g| score(&t.real, g)),
                floor_m: score(&t.real, &t.floor),
                capture_change_chamfer_m: chamfer(&t.real_before, &t.real).unwrap_or(f64::NAN),
                real_points: t.real.len(),
            })
        })
        .collect()
}

/// The simulated cell as the predictor: the dough filled from the start's dense points (resting on the table), the
/// real robot's action bounds, the tool fetched from the rack, every action run, and 300 particles on the surface of
/// the MPM particles as perception makes them ([`surface_particles`]).
pub struct SimPredictor {
    /// The dough's material.
    pub material: Material,
    /// MPM grid spacing, m.
    pub dx: f32,
    /// Seed of the particles and the surface sampling.
    pub seed: u64,
    /// How the cell carries the actions out (`--cell-config`).
    pub cell: robocook_sim::cell::CellConfig,
}

impl SimPredictor {
    /// The final MPM particles of `t` in the simulated cell, and the volume each stands for.
    pub fn simulate(&self, t: &Transition) -> Result<(Vec<Vector3<f32>>, f32), SimError> {
        let mut cell = self.start_cell(t)?;
        for a in &t.actions {
            cell.act(&a.params, |_, _| ())?;
        }
        Ok((cell.dough().positions().to_vec(), cell.dough().particle_volume()))
    }

    /// The cell at `t`'s start: the dough filled from the start's dense points, the tool fetched.
    pub fn start_cell(&self, t: &Transition) -> Result<SimCell, SimError> {
        let cloud: Vec<Vector3<f32>> = t.start_dense.iter().map(|p| p.coords).collect();
        let dough = robocook_sim::scene::dough_from_cloud(self.material.clone(), self.dx, self.seed, &cloud)?;
        replay_cell(dough, t.tool, self.seed, self.cell)
    }

    /// The prediction of `t`: 300 particles on the simulated dough's true surface.
    pub fn predict(&self, t: &Transition) -> Result<Vec<Point3<f32>>, RealCheckError> {
        let fail = |reason: String| RealCheckError::Predictor { transition: t.name.clone(), reason };
        let (particles, _) = self.simulate(t).map_err(|e| fail(e.to_string()))?;
        surface_particles(&particles, 300, self.seed).map_err(fail)
    }
}

/// A cell to replay recorded actions in: `dough` on the table, the actions bounded by what the real robot can do
/// (not re-checked against the tool's bounds for this dough: recorded actions replay as recorded), `tool` fetched
/// from the rack, the cell carrying actions out as `config` says. Small cameras: the predictors read the dough's
/// particles, not its pictures.
pub fn replay_cell(
    dough: robocook_sim::Mpm,
    tool: ToolKind,
    seed: u64,
    config: robocook_sim::cell::CellConfig,
) -> Result<SimCell, SimError> {
    let mut cell = SimCell::with_dough(dough, seed, (64, 36))?.with_config(config)?;
    cell.set_limits(robocook_sim::cell::ActionLimits::Robot);
    cell.fetch(tool)?;
    Ok(cell)
}

/// A learned dynamics model as the predictor: from the start's 300 surface particles, each action rolled out by the
/// tool's GNN (`models/dynamics/<tool>`, loaded by `runtime`), its tool motion (16 keyframes) taken from the same
/// action run in the simulated cell on the start's dense points (the cell places an action from the dough as it is).
pub struct GnnPredictor<'a> {
    /// What loads the models (libtorch's, in `robocook-torch`).
    pub runtime: &'a dyn robocook_planner::model::ModelRuntime,
    /// Where the models are (`<tool>.json` and its weights).
    pub models: PathBuf,
    /// The simulated cell that gives the tool's motion.
    pub sim: SimPredictor,
}

impl GnnPredictor<'_> {
    /// The prediction of `t`: the last rollout step of its last action.
    pub fn predict(&self, t: &Transition) -> Result<Vec<Point3<f32>>, RealCheckError> {
        let fail = |reason: String| RealCheckError::Predictor { transition: t.name.clone(), reason };
        let model = self.runtime.dynamics(&self.models, t.tool).map_err(|e| fail(e.to_string()))?;
        let run = || -> Result<Vec<Point3<f32>>, String> {
            let mut cell = self.sim.start_cell(t).map_err(|e| e.to_string())?;
            let mut dough = t.start_surface.clone();
            for a in &t.actions {
                let tool = robocook_planner::motion::act_with_tool_keyframes(&mut cell, &a.params, 16)
                    .map_err(|e| e.to_string())?;
                let steps = model.rollout(&dough, &tool).map_err(|e| e.to_string())?;
                dough = steps.last().cloned().ok_or("an empty rollout")?;
            }
            Ok(dough)
        };
        run().map_err(fail)
    }
}

/// `n` surface particles of MPM particles, made as perception makes its own from the points it samples inside the
/// dough (the original's surface step): the alpha shape at [`PerceptionParams::surface_alpha_m`] (5 mm) of the
/// particles, Poisson-disk sampled. Measured on the four starts before any action (`examples/real_check_diag.rs`):
/// this costs nothing against the start's own particles (3.22 against 3.23 mm on R1), where sampling the dough's
/// rendering surface (`robocook_sim::surface`, a smoothed level set) cost 0.7-0.9 mm.
pub fn surface_particles(particles: &[Vector3<f32>], n: usize, seed: u64) -> Result<Vec<Point3<f32>>, String> {
    let p = PerceptionParams::default();
    let pts: Vec<Point3<f32>> = particles.iter().map(|q| Point3::from(*q)).collect();
    let (mesh, _) = robocook_perception::alpha_shape::alpha_shape(&pts, p.surface_alpha_m, p.surface_cells_per_alpha)
        .map_err(|e| e.to_string())?;
    let s = robocook_perception::surface::poisson_disk_on_mesh(&mesh, n, p.poisson_disk_init_factor, seed);
    if s.len() < n {
        return Err(format!("the dough's surface gave {} of {n} particles", s.len()));
    }
    Ok(s.into_iter().map(|(q, _)| q).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_score_is_the_mean_nearest_distance_from_the_real_points() {
        let real = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
        let pred = [Point3::new(0.0, 0.0, 0.5), Point3::new(5.0, 0.0, 0.0)];
        // 0.5 from the first, sqrt(1 + 0.25) from the second; the far predicted point does not count
        assert!((score(&real, &pred) - (0.5 + 1.25f64.sqrt()) / 2.0).abs() < 1e-6);
    }
}
