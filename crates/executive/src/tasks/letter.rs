//! `robocook run letter X`: a letter from the real initial dough, the real robot's recorded actions replayed in the
//! cell (`letters/X/stages/NNN_tool/actions.npy`), the final shape scored against the letter's target
//! (`letters/X/target/target_300.npy`). `robocook run shape` is the same task towards any target from any initial
//! dough ([`Letter::shape`]), planned by the learned planner.
use super::SimScene;
use crate::drive::{Driven, Outputs, drive};
use crate::state::State;
use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use robocook_cell::Cell;
use robocook_graph::metrics::{chamfer, emd, normal_chamfer};
use robocook_perception::PerceptionParams;
use robocook_planner::Replay;
use robocook_sim::Material;
use robocook_sim::scene::DOUGH_CENTRE;
use std::path::{Path, PathBuf};

/// The letters of the real data.
pub const LETTERS: [&str; 5] = ["R", "O", "B", "C", "K"];

/// A shaping task: a letter of the real data (its folder `letters/X`, its initial dough and target there), or any
/// target from any initial dough ([`Letter::shape`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Letter {
    /// The letter, upper case (`shape` for [`Letter::shape`]'s).
    pub name: String,
    /// Its folder of the real data (the recorded actions and tools; the target's folder for a shape).
    pub dir: PathBuf,
    /// The initial dough, a dense cloud (N, 3) the cell fills as it fills a perceived one; None: the real initial
    /// block.
    pub initial: Option<PathBuf>,
    /// The target, (300, 3) float32.
    pub target_file: PathBuf,
}

/// The particles of a target cloud.
pub const TARGET_POINTS: usize = 300;

/// A target cloud of [`TARGET_POINTS`] particles from `file` (a letter's target, a dumpling's subgoal: `what` names
/// it in the errors); refused: another count, a non-finite point.
pub fn read_target_cloud(file: &Path, what: &str) -> Result<Vec<Point3<f32>>> {
    let points =
        robocook_core::io::read_npy_points(file).with_context(|| format!("reading the {what} {}", file.display()))?;
    if points.len() != TARGET_POINTS {
        bail!("the {what} {}: {} points, a {what} has {TARGET_POINTS} (300, 3)", file.display(), points.len());
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        bail!("the {what} {}: point {i} is not finite", file.display());
    }
    Ok(points)
}

impl Letter {
    /// `letter` (any case) in the real data at `data` (default: `robocook_core::data::real_data_dir`).
    pub fn new(letter: &str, data: Option<&Path>) -> Result<Self> {
        let name = letter.to_uppercase();
        if !LETTERS.contains(&name.as_str()) {
            bail!("the letters are R, O, B, C and K, got '{letter}'");
        }
        let data = data.map(Path::to_path_buf).unwrap_or_else(robocook_core::data::real_data_dir);
        let dir = data.join("letters").join(&name);
        Ok(Self {
            initial: Some(dir.join("initial/dense.npy")),
            target_file: dir.join("target/target_300.npy"),
            dir,
            name,
        })
    }

    /// Any shape: towards `target` ((300, 3) float32) from `initial` (a dense cloud, or None: the real initial
    /// block). It has no recorded actions or tools.
    pub fn shape(initial: Option<&Path>, target: &Path) -> Self {
        Self {
            name: "shape".into(),
            dir: target.parent().map(Path::to_path_buf).unwrap_or_default(),
            initial: initial.map(Path::to_path_buf),
            target_file: target.to_path_buf(),
        }
    }

    /// The target shape, 300 particles; refused: another count, a non-finite point.
    pub fn target(&self) -> Result<Vec<Point3<f32>>> {
        read_target_cloud(&self.target_file, "target")
    }

    /// The planner that replays the letter's recorded actions.
    pub fn replay(&self) -> Result<Replay> {
        Replay::from_stages(&self.dir.join("stages"))
            .with_context(|| format!("letter {}: no recorded action sequence to replay", self.name))
    }

    /// The simulated cell with the letter's real initial dough, its actions bounded by what the real robot can do
    /// (the recorded actions replay as recorded).
    pub fn cell(&self, sim: &SimScene, camera_size: (u32, u32)) -> Result<robocook_sim::cell::SimCell> {
        robocook_sim::cell::check_dx(sim.dx())?;
        let material = Material::named_or_file(&sim.material)?;
        let dough = match &self.initial {
            None => robocook_sim::scene::dough_block(material, sim.dx(), sim.seed)?,
            Some(initial) => {
                let cloud = robocook_core::io::read_npy_points(initial)
                    .with_context(|| format!("reading the initial dough {} (set --data)", initial.display()))?;
                if let Some(i) = cloud.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                    bail!("the initial dough {}: point {i} is not finite", initial.display());
                }
                let cloud: Vec<_> = cloud.iter().map(|p| p.coords).collect();
                robocook_sim::scene::dough_from_cloud(material, sim.dx(), sim.seed, &cloud)?
            }
        };
        let mut cell =
            robocook_sim::cell::SimCell::with_dough(dough, sim.seed, camera_size)?.with_config(sim.cell_config()?)?;
        // the real robot's recorded actions: what the robot can do, not the planner's narrower bounds
        cell.set_limits(robocook_sim::cell::ActionLimits::Robot);
        Ok(cell)
    }
}

/// The perception's settings for the letters: the reference's throughout (`PerceptionParams::reference`), as the
/// original's perception made the targets the dough is scored against (with our defaults the distance to a target
/// carrying the original's shrinkage and eroded rim would measure those).
pub fn perception() -> PerceptionParams {
    PerceptionParams::reference()
}

/// Chamfer distance, exact EMD (mean matched distance), m, and the Chamfer distance of normals to the target (the
/// paper's three measures).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Score {
    /// Chamfer distance, m.
    pub chamfer_m: f64,
    /// Exact EMD, m.
    pub emd_m: f64,
    /// Chamfer distance of the outward normals (`robocook_graph::metrics::normal_chamfer`).
    pub normal_chamfer: f64,
}

/// A letter's run.
pub struct LetterRun {
    /// The loop's outcome.
    pub driven: Driven,
    /// The recorded actions there were to replay.
    pub recorded_actions: usize,
    /// The perceived dough before any action, to the target.
    pub initial: Score,
    /// The perceived dough at the end, to the target.
    pub last: Score,
}

/// Drives `cell` through the letter's replay and scores the perceived dough before and after against the target.
pub fn run(letter: &Letter, cell: &mut dyn Cell, outputs: Outputs<'_>) -> Result<LetterRun> {
    let mut planner = letter.replay()?;
    let recorded_actions = planner.remaining().count();
    run_with(letter, cell, &mut planner, recorded_actions, outputs)
}

/// The tools of the letter's recorded run, in order (`tools.txt`, one name a line).
pub fn tools(letter: &Letter) -> Result<Vec<robocook_core::ToolKind>> {
    let file = letter.dir.join("tools.txt");
    let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| robocook_core::ToolKind::from_name(l).with_context(|| format!("{}", file.display())))
        .collect()
}

/// Drives `cell` with `planner` towards the letter's target and scores the perceived dough before and after
/// (`recorded_actions`: how many the letter's recording holds, for the report).
pub fn run_with(
    letter: &Letter,
    cell: &mut dyn Cell,
    planner: &mut dyn robocook_planner::Planner,
    recorded_actions: usize,
    outputs: Outputs<'_>,
) -> Result<LetterRun> {
    let target = letter.target()?;
    let focus = Point3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], 0.0);
    let driven = drive(cell, planner, &outputs.options(&target, &[], perception(), focus))?;
    let report = &driven.report;
    if let State::Failed { failure, .. } = &report.end {
        bail!("letter {} failed after {} actions: {failure} ({})", letter.name, report.actions, report.tools());
    }
    let score = |p: &[Point3<f32>]| -> Result<Score> {
        Ok(Score {
            chamfer_m: chamfer(p, &target)?,
            emd_m: emd(p, &target)?.mean_distance_m,
            normal_chamfer: normal_chamfer(p, &target)?,
        })
    };
    let (initial, last) = (score(&report.first_particles)?, score(&report.last_particles)?);
    Ok(LetterRun { driven, recorded_actions, initial, last })
}
