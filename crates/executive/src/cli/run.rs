//! `robocook run letter X`: the closed loop in the simulated cell, replaying the real letter's recorded actions from
//! the real initial dough, and the final shape's distance to the letter's target.
use super::render::{Layer, summary_tile, write_close_up, write_summary, write_views};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_executive::cell::{Cell, Perturbed};
use robocook_executive::driver::{RunReport, Transition, perceive_with, run_until};
use robocook_executive::dumpling::{Success, SuccessCriteria};
use robocook_executive::ipc::{IpcCell, Names};
use robocook_executive::record::Recorder;
use robocook_executive::state::{Event, State};
use robocook_graph::metrics::{chamfer, emd};
use robocook_perception::{Perception, PerceptionParams};
use robocook_planner::dumpling::{Dumpling, DumplingParams, STAGES};
use robocook_planner::{Planner, Replay};
use robocook_sim::Material;
use robocook_sim::scene::DOUGH_CENTRE;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// `robocook run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand, Debug)]
enum Task {
    /// Shape a letter: replay the real robot's actions for it (letters R, O, B, C, K as recorded; so far R and O run,
    /// their tools simulated) from the real initial dough, and report the final Chamfer distance and EMD to the
    /// letter's target.
    Letter(LetterArgs),
    /// Make a dumpling: the paper's nine tool stages (knife, planar gripper, square press, large roller, circle
    /// cutter, pusher, small spatula, large spatula, hook) with the precoded planners, from the real initial block,
    /// the mold and a ball of filling beside it; then the success check (the skin thin enough, the filling covered).
    /// Exits 0 when the check passes, 2 when the run finished but the check failed, 1 on an error.
    Dumpling(DumplingArgs),
}

/// Which cell a run drives.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellKind {
    /// The simulated cell, in this process.
    Sim,
    /// A cell in another process over iceoryx2 shared memory (`robocook cell serve`, or a real robot's bridge).
    Ipc,
}

/// The letter's real data: where it lies and which letter.
#[derive(Args, Debug, Clone)]
pub struct LetterScene {
    /// The letter: R, O, B, C or K.
    pub letter: String,
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else ../shared/data/robocook-real).
    #[arg(long)]
    pub data: Option<PathBuf>,
}

impl LetterScene {
    /// The letter, upper case, checked.
    pub fn letter(&self) -> Result<String> {
        let letter = self.letter.to_uppercase();
        if !["R", "O", "B", "C", "K"].contains(&letter.as_str()) {
            bail!("the letters are R, O, B, C and K, got '{}'", self.letter);
        }
        Ok(letter)
    }

    /// The letter's folder of the real data.
    pub fn dir(&self) -> Result<PathBuf> {
        let data = self.data.clone().or_else(|| std::env::var_os("ROBOCOOK_REAL_DATA").map(PathBuf::from));
        let data = data.unwrap_or_else(|| PathBuf::from("../shared/data/robocook-real"));
        Ok(data.join("letters").join(self.letter()?))
    }
}

/// The simulated dough and cell (shared by `run`, `sim perturb` and `real-check`).
#[derive(Args, Debug, Clone)]
pub struct SimScene {
    /// The dough's material: a shipped name (dough, play_doh, air_dry_clay, model_foam) or a TOML file.
    #[arg(long, default_value = "dough")]
    pub material: String,
    /// MPM grid spacing, m [default: 0.004; the dumpling's is its settings' `[scene] dx_m`, 0.003].
    #[arg(long)]
    pub dx: Option<f32>,
    /// Seed of everything drawn at random: the particles, the camera noise, a perturbation, the surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The MPM grid spacing of a cell when `--dx` does not say (the dumpling's settings have their own), m.
pub const DEFAULT_DX_M: f32 = 0.004;

impl SimScene {
    /// The grid spacing: `--dx`, else [`DEFAULT_DX_M`].
    pub fn dx(&self) -> f32 {
        self.dx.unwrap_or(DEFAULT_DX_M)
    }
}

/// The simulated cell with the letter's real initial dough, its actions bounded by what the real robot can do
/// (the recorded actions replay as recorded).
pub fn letter_cell(scene: &LetterScene, sim: &SimScene, camera_size: (u32, u32)) -> Result<robocook_sim::cell::Cell> {
    robocook_sim::cell::check_dx(sim.dx())?;
    let initial = scene.dir()?.join("initial/dense.npy");
    let cloud = robocook_core::io::read_npy_points(&initial)
        .with_context(|| format!("reading the initial dough {} (set --data)", initial.display()))?;
    let material = Material::named_or_file(&sim.material)?;
    let cloud: Vec<_> = cloud.iter().map(|p| p.coords).collect();
    let dough = robocook_sim::scene::dough_from_cloud(material, sim.dx(), sim.seed, &cloud)?;
    let mut cell = robocook_sim::cell::Cell::with_dough(dough, sim.seed, camera_size)?;
    // the real robot's recorded actions: what the robot can do, not the planner's narrower bounds
    cell.limits = robocook_sim::cell::ActionLimits::Robot;
    Ok(cell)
}

#[derive(Args, Debug)]
struct LetterArgs {
    #[command(flatten)]
    scene: LetterScene,
    #[command(flatten)]
    drive: DriveArgs,
}

/// How `robocook run` drives a cell and what it keeps of the run, the same for every task.
#[derive(Args, Debug)]
struct DriveArgs {
    #[command(flatten)]
    sim: SimScene,
    /// The cell to drive: the simulated one in this process, or one served by another process (start it with
    /// `robocook cell serve --letter X` or `robocook cell serve --dumpling` first: it holds the dough).
    #[arg(long, value_enum, default_value = "sim")]
    cell: CellKind,
    /// Prefix of the IPC services (with `--cell ipc`; the cell's `--ipc-prefix`).
    #[arg(long, default_value = "robocook")]
    ipc_prefix: String,
    /// Record the run into this MCAP file (camera frames, transitions, plans, perceived particles, robot state;
    /// `robocook inspect FILE` summarises it).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write a picture of the perceived dough after each step into this folder (`stage_00.png` is the start; a
    /// letter's over its target, grey), and `summary.png`: the first camera's view after each step, four to a row.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Perturb the dough after the Nth action, before the cameras look again (N:KIND, KIND one of fold, add_piece,
    /// blob; repeatable; the simulated cell only): RoboCook's robustness test. A letter's replay does not adapt to
    /// it; the dumpling's precoded planners plan from what they then see.
    #[arg(long, value_name = "N:KIND", value_parser = parse_perturbation)]
    perturb: Vec<(usize, robocook_sim::cell::Perturbation)>,
    #[command(flatten)]
    report: super::sim::Report,
}

/// The cell a run drives, opened: the simulated one (its dough perturbed as `--perturb` asks) or a served one.
enum RunCell {
    Sim(Box<robocook_sim::cell::Cell>),
    Ipc(Box<IpcCell>),
}

impl DriveArgs {
    /// Opens the cell `--cell` names: `sim` makes the simulated one, `ipc` connects to a served one (refused with
    /// `--perturb`).
    fn open(&self, sim: impl FnOnce() -> Result<robocook_sim::cell::Cell>) -> Result<RunCell> {
        match self.cell {
            CellKind::Sim => Ok(RunCell::Sim(Box::new(sim()?))),
            CellKind::Ipc if !self.perturb.is_empty() => {
                bail!("--perturb: only the simulated cell in this process (--cell sim) can perturb its dough so far")
            }
            CellKind::Ipc => {
                let names = Names::with_prefix(&self.ipc_prefix)?;
                Ok(RunCell::Ipc(Box::new(IpcCell::connect(&names, Duration::from_secs(10))?)))
            }
        }
    }

    /// The options of [`drive`] these arguments give, the task's own beside them.
    fn options<'a>(
        &'a self,
        backdrop: &'a [Point3<f32>],
        stages: &'a [ToolKind],
        perception: PerceptionParams,
        focus: Point3<f32>,
    ) -> DriveOptions<'a> {
        DriveOptions {
            record: self.record.as_deref(),
            png: self.png.as_deref(),
            backdrop,
            stages,
            json: self.report.json,
            perception,
            focus,
        }
    }

    /// The cell's name in the report.
    fn cell_name(&self) -> &'static str {
        if self.cell == CellKind::Sim { "simulated" } else { "served" }
    }
}

impl RunCell {
    /// The cell to drive: the simulated one behind `perturbed` (the perturbations `--perturb` asks for), or the
    /// served one.
    fn as_cell<'p, 'c: 'p>(&'c mut self, a: &DriveArgs, perturbed: &'p mut Option<Perturbed<'c>>) -> &'p mut dyn Cell {
        match self {
            RunCell::Sim(c) => perturbed.insert(Perturbed::new(c, a.perturb.clone(), a.sim.seed)),
            RunCell::Ipc(c) => c.as_mut(),
        }
    }
}

fn parse_perturbation(s: &str) -> Result<(usize, robocook_sim::cell::Perturbation), String> {
    let bad = || format!("expected N:KIND (after the Nth action, KIND fold, add_piece or blob), got '{s}'");
    let (n, kind) = s.split_once(':').ok_or_else(bad)?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 {
        return Err(format!("--perturb {s}: N counts actions from 1 (the dough before any action is the start)"));
    }
    let kind = robocook_sim::cell::Perturbation::from_name(kind.trim()).map_err(|e| e.to_string())?;
    Ok((n, kind))
}

/// A run that went to its end but whose task check failed (the dumpling's success check): `robocook` exits with
/// [`TaskCheckFailed::EXIT_CODE`], apart from an error's 1, so that a script can tell a finished run from a broken one.
#[derive(Debug)]
pub struct TaskCheckFailed(pub &'static str);

impl TaskCheckFailed {
    /// The exit status of a finished run whose check failed.
    pub const EXIT_CODE: u8 = 2;
}

impl std::fmt::Display for TaskCheckFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::error::Error for TaskCheckFailed {}

/// Runs the subcommand.
pub fn run_cmd(a: RunArgs) -> Result<()> {
    match a.task {
        Task::Letter(l) => letter(l),
        Task::Dumpling(d) => dumpling(d),
    }
}

/// How [`drive`] reports and records a run.
pub(super) struct DriveOptions<'a> {
    /// The MCAP file to record into.
    pub(super) record: Option<&'a Path>,
    /// The folder for a picture of the perceived dough after each action (`stage_NN.png`) and the camera summary
    /// (`summary.png`).
    pub(super) png: Option<&'a Path>,
    /// Drawn grey under each stage's picture (a letter's target).
    pub(super) backdrop: &'a [Point3<f32>],
    /// The task's stages (the dumpling's nine tools), for the progress lines: "stage k/n".
    pub(super) stages: &'a [ToolKind],
    /// One JSON object at the end instead of progress lines.
    pub(super) json: bool,
    /// The perception's settings (the dumpling's crop box takes in the mold).
    pub(super) perception: PerceptionParams,
    /// What the summary's camera windows centre on, world, m.
    pub(super) focus: Point3<f32>,
}

/// One perception of a run: the transition that led to it ("start", "action_done", "scraps_cleared"), the tool
/// last used, and the particles.
pub(super) type Perceived = (&'static str, Option<ToolKind>, Vec<Point3<f32>>);

/// A run's outcome as [`drive`] saw it.
pub(super) struct Driven {
    pub(super) report: RunReport,
    pub(super) wall_s: f64,
    pub(super) transitions: Vec<serde_json::Value>,
    /// Every perception: the transition that led to it ("start", "action_done", "scraps_cleared"), the tool last
    /// used, and the particles.
    pub(super) perceived: Vec<Perceived>,
    /// The last frame's camera images (the success checks look at them).
    pub(super) last_frame: Option<robocook_core::frame::CameraFrame>,
    /// The frame perceived after each clearing of scraps, with the tool whose cut it was (the dumpling's skin check
    /// looks at the one after the circle cutter).
    pub(super) cleared_frames: Vec<(Option<ToolKind>, robocook_core::frame::CameraFrame)>,
}

/// Runs the closed loop on `cell` with `planner`: progress lines (or none with `json`), the recording, the pictures,
/// Ctrl-C handling. A recording or picture that fails to write fails the run after it ends (the recording then
/// holds what came before).
pub(super) fn drive(cell: &mut dyn Cell, planner: &mut dyn Planner, o: &DriveOptions<'_>) -> Result<Driven> {
    let mut perception = Perception::new(o.perception.clone())?;
    let t0 = Instant::now();
    let mut transitions = Vec::new();
    let recorder = match o.record {
        Some(p) => Some(Recorder::create(p)?),
        None => None,
    };
    let recorder = RefCell::new(recorder);
    let record_error: RefCell<Option<anyhow::Error>> = Default::default();
    let keep = |r: Result<(), robocook_executive::record::RecordError>| {
        if let Err(e) = r {
            record_error.borrow_mut().get_or_insert(e.into());
        }
    };
    if let Some(dir) = o.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let png_error: RefCell<Option<anyhow::Error>> = Default::default();
    let tiles: RefCell<Vec<image::RgbImage>> = Default::default();
    let last_event: RefCell<(&'static str, Option<ToolKind>)> = RefCell::new(("start", None));
    let perceived: RefCell<Vec<Perceived>> = Default::default();
    let last_frame: RefCell<Option<robocook_core::frame::CameraFrame>> = Default::default();
    let cleared_frames: RefCell<Vec<(Option<ToolKind>, robocook_core::frame::CameraFrame)>> = Default::default();
    let mut stage = 0;
    let mut perceive_frame = perceive_with(&mut perception);
    let mut perceive = |frame: &robocook_core::frame::FrameRef<'_>| {
        let p = perceive_frame(frame);
        let t = t0.elapsed().as_secs_f64();
        if let Some(r) = recorder.borrow_mut().as_mut() {
            keep(r.frame(frame, t));
            if let Ok(points) = &p {
                keep(r.particles(points, t));
            }
            if let Some(robot) = &frame.robot {
                keep(r.robot(robot, t));
            }
        }
        if let (Ok(points), false) = (&p, o.json)
            && let Some((lo, hi)) = robocook_core::point_cloud::bounds(points)
        {
            let e = hi - lo;
            eprintln!(
                "            the dough as perceived: {:.1} x {:.1} cm, {:.1} cm high, around ({:.3}, {:.3}) m",
                1e2 * e.x,
                1e2 * e.y,
                1e2 * hi.z,
                0.5 * (lo.x + hi.x),
                0.5 * (lo.y + hi.y)
            );
        }
        let (event, tool) = *last_event.borrow();
        if let Ok(points) = &p {
            perceived.borrow_mut().push((event, tool, points.clone()));
        }
        if event == "scraps_cleared" {
            cleared_frames.borrow_mut().push((tool, frame.to_frame()));
        }
        *last_frame.borrow_mut() = Some(frame.to_frame());
        if let Some(dir) = o.png {
            if let Ok(points) = &p {
                // the dough after each action (orange) over the backdrop (grey), top and side views
                let path = dir.join(format!("stage_{stage:02}.png"));
                let layers =
                    [Layer { points: o.backdrop, color: [170, 170, 170] }, Layer { points, color: [230, 120, 30] }];
                if let Err(e) = write_views(&path, &layers) {
                    png_error.borrow_mut().get_or_insert(e);
                }
            }
            if let Some(tile) = summary_tile(frame, &o.focus) {
                tiles.borrow_mut().push(tile);
            }
            stage += 1;
        }
        p
    };
    // Ctrl-C: the run stops at the next state (the command the cell is running finishes), the recording is
    // finished; a second Ctrl-C quits at once. (With --cell ipc, iceoryx2 catches the signal while the executive
    // waits on the cell: the wait ends as "stopped on request".)
    let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("stopping after the current step (Ctrl-C again to quit at once)");
    });
    let stop = || interrupted.load(std::sync::atomic::Ordering::SeqCst);
    let mut acting_since = t0.elapsed();
    let report = run_until(
        cell,
        planner,
        &mut perceive,
        |t: &Transition| {
            let now = t0.elapsed();
            if let Some(r) = recorder.borrow_mut().as_mut() {
                keep(r.transition(t, now.as_secs_f64()));
            }
            match (&t.event, &t.from) {
                (Event::ActionDone, State::Acting { action }) => {
                    *last_event.borrow_mut() = ("action_done", Some(action.tool))
                }
                (Event::ScrapsCleared, _) => last_event.borrow_mut().0 = "scraps_cleared",
                _ => {}
            }
            if !o.json {
                let stage_of = |tool: ToolKind| match o.stages.iter().position(|s| *s == tool) {
                    Some(k) => format!(" (stage {}/{})", k + 1, o.stages.len()),
                    None => String::new(),
                };
                let what = match &t.to {
                    State::FetchingTool { action } => format!(" {}{}", action.tool.name(), stage_of(action.tool)),
                    State::Acting { action } => {
                        acting_since = now;
                        let p: Vec<String> = action.params.iter().map(|v| format!("{v:.4}")).collect();
                        format!(" {}{} [{}]", action.tool.name(), stage_of(action.tool), p.join(", "))
                    }
                    State::Lifting { .. } => format!(" (the action took {:.1} s)", (now - acting_since).as_secs_f64()),
                    State::Failed { failure, .. } => format!(": {failure}"),
                    _ => String::new(),
                };
                eprintln!("[{:7.1} s] {:>17} -> {}{what}", now.as_secs_f64(), t.event.name(), t.to.name());
            }
            transitions.push(serde_json::json!({
                "t_s": now.as_secs_f64(), "from": t.from.name(), "event": t.event.name(), "to": t.to.name(),
            }));
        },
        &stop,
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some(e) = record_error.into_inner() {
        bail!("recording failed: {e:#}");
    }
    if let Some(r) = recorder.into_inner() {
        r.finish()?;
    }
    if let Some(e) = png_error.into_inner() {
        bail!("writing the pictures failed: {e:#}");
    }
    if let Some(dir) = o.png {
        write_summary(&dir.join("summary.png"), &tiles.into_inner())?;
        // the end close up, around the last perceived dough
        let last = perceived.borrow().last().and_then(|(_, _, p)| robocook_core::point_cloud::centroid(p));
        if let (Some(frame), Some(centre)) = (last_frame.borrow().as_ref(), last) {
            write_close_up(&dir.join("final.png"), &frame.as_frame_ref(), &centre)?;
        }
    }
    Ok(Driven {
        report,
        wall_s,
        transitions,
        perceived: perceived.into_inner(),
        last_frame: last_frame.into_inner(),
        cleared_frames: cleared_frames.into_inner(),
    })
}

fn letter(a: LetterArgs) -> Result<()> {
    let letter = a.scene.letter().context("robocook run letter")?;
    let dir = a.scene.dir()?;
    let target_file = dir.join("target/target_300.npy");
    let target = robocook_core::io::read_npy_points(&target_file)
        .with_context(|| format!("reading the target {}", target_file.display()))?;
    let mut planner = Replay::from_stages(&dir.join("stages"))
        .with_context(|| format!("letter {letter}: no recorded action sequence to replay"))?;
    let n_actions = planner.remaining().count();
    let d = &a.drive;
    let mut opened = d.open(|| letter_cell(&a.scene, &d.sim, d.report.camera_size))?;
    let mut perturbed = None;
    let cell = opened.as_cell(d, &mut perturbed);
    let json = d.report.json;
    let options = d.options(&target, &[], letter_perception(), Point3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], 0.0));
    let driven = drive(cell, &mut planner, &options)?;
    let (report, wall) = (&driven.report, driven.wall_s);
    let on_rack = cell.robot().tool.is_none();
    let applied: Vec<_> = perturbed.map(|p| p.applied).unwrap_or_default();
    if !json {
        for (n, kind, substeps) in &applied {
            eprintln!("perturbed the dough after action {n}: {} (at rest after {substeps} MPM substeps)", kind.name());
        }
    }
    if let State::Failed { failure, held } = &report.end {
        bail!(
            "letter {letter} failed after {} actions: {failure} (holding {:?})",
            report.actions,
            held.map(|t| t.name())
        );
    }
    let score = |p: &[nalgebra::Point3<f32>]| -> Result<(f64, f64)> {
        Ok((chamfer(p, &target)?, emd(p, &target)?.mean_distance_m))
    };
    let (cd0, emd0) = score(&report.first_particles)?;
    let (cd, emd1) = score(&report.last_particles)?;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "letter": letter, "actions": report.actions, "end": report.end.name(), "wall_s": wall,
                "cell": format!("{:?}", d.cell).to_lowercase(), "tools_on_rack": on_rack,
                "perturbations": applied.iter().map(|(n, k, _)| serde_json::json!({"after_action": n, "kind": k.name()})).collect::<Vec<_>>(),
                "initial_to_target": {"chamfer_m": cd0, "emd_m": emd0},
                "final_to_target": {"chamfer_m": cd, "emd_m": emd1},
                "transitions": driven.transitions,
            })
        );
    } else {
        println!(
            "letter {letter}: {} of {n_actions} recorded actions replayed in the {} cell in {wall:.1} s wall; \
             every tool back on the rack. To the target: Chamfer {cd0:.4} -> {cd:.4} m, EMD {emd0:.4} -> {emd1:.4} m \
             (the perceived dough before and after)",
            report.actions,
            d.cell_name(),
        );
    }
    Ok(())
}

/// `robocook run dumpling`'s settings: `--config FILE` reads them from TOML, every table and field optional; the
/// defaults are `configs/dumpling.toml`.
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct DumplingConfig {
    /// The cell's dumpling scene (the simulated cell's; a served cell has its own).
    pub scene: DumplingScene,
    /// The precoded planners' settings.
    pub planner: DumplingParams,
    /// The success check's thresholds.
    pub success: SuccessCriteria,
}

/// What the simulated cell lays out for a dumpling besides the real initial block and the mold.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct DumplingScene {
    /// The MPM grid spacing of the dumpling's cell, m (`--dx` overrides it). 3 mm: at 4 mm the sheet stops
    /// thinning at about 5.5 mm (its particles' 95th percentile), too thick to reach the circle cutter's 8 cm from
    /// the skin's 27 cm^3, and the folded half, a cell or so thick, tears over the filling (1.2% of it seen).
    pub dx_m: f32,
    /// The ball of filling's diameter, m. 1.2 cm: the closed mold's cavity is 12 mm, the two halves of the skin
    /// take 8 to 10 mm of it, and a 1.5 cm ball squeezed in tore the lid's half or came out beyond the skin's edge.
    pub filling_diameter_m: f32,
    /// Its material: a shipped name (filling) or a TOML file.
    pub filling_material: String,
}

impl Default for DumplingScene {
    fn default() -> Self {
        Self { dx_m: 0.003, filling_diameter_m: 0.012, filling_material: "filling".into() }
    }
}

impl DumplingScene {
    /// The grid spacing: `--dx`, else [`DumplingScene::dx_m`].
    pub fn dx(&self, sim: &SimScene) -> f32 {
        sim.dx.unwrap_or(self.dx_m)
    }
}

impl DumplingConfig {
    /// The settings of a TOML file, or the defaults.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let Some(path) = path else { return Ok(Self::default()) };
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("{}: not a dumpling configuration", path.display()))
    }
}

/// The simulated cell for a dumpling: the real initial block, the mold placed open, and the ball of filling at the
/// planner's pick-up spot, at rest.
pub fn dumpling_cell(
    sim: &SimScene,
    config: &DumplingConfig,
    camera_size: (u32, u32),
) -> Result<robocook_sim::cell::Cell> {
    let material = Material::named_or_file(&sim.material)?;
    let mut cell = robocook_sim::cell::Cell::new(material, config.scene.dx(sim), sim.seed, camera_size)?;
    cell.rigid.place_mold()?;
    let filling = Material::named_or_file(&config.scene.filling_material)?;
    cell.add_filling(config.planner.filling_xy, config.scene.filling_diameter_m, filling)
        .context("laying the filling beside the mold")?;
    Ok(cell)
}

#[derive(Args, Debug)]
struct DumplingArgs {
    /// The settings (TOML: [scene], [planner], [success]; the defaults are configs/dumpling.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    drive: DriveArgs,
}

/// The perception's settings for the letters: the reference's throughout (`PerceptionParams::reference`), as the
/// original's perception made the targets the dough is scored against. With our defaults (which move the particles
/// onto the true surface and keep the dough's lower rim) the distance to a target carrying the original's shrinkage
/// and eroded rim measures those: R's replay went 0.0080 -> 0.0081 m of Chamfer with them, 0.0083 -> 0.0077 m with
/// the reference's settings (4 mm cells).
pub fn letter_perception() -> PerceptionParams {
    PerceptionParams::reference()
}

/// The perception's settings for the dumpling: the reference's throughout (`PerceptionParams::reference`; the
/// precoded planners' heights were set against it), the crop box reaching over the mold (the skin is perceived on it
/// after the small spatula).
pub fn dumpling_perception() -> PerceptionParams {
    let mut p = PerceptionParams::reference();
    let mold = robocook_core::tool::mold_spec();
    p.crop_max[1] = p.crop_max[1].max(mold.world_from_mold.translation.y + mold.radius_m + 0.01);
    p
}

/// Where the dumpling's camera summary centres: between the dough and the mold.
pub(super) fn dumpling_focus() -> Point3<f32> {
    let mold_y = robocook_core::tool::mold_spec().world_from_mold.translation.y;
    Point3::new(DOUGH_CENTRE[0], 0.5 * (DOUGH_CENTRE[1] + mold_y), 0.0)
}

fn dumpling(a: DumplingArgs) -> Result<()> {
    let config = DumplingConfig::load(a.config.as_deref())?;
    let mut planner = Dumpling::new(config.planner.clone());
    let d = &a.drive;
    let mut opened = d.open(|| dumpling_cell(&d.sim, &config, d.report.camera_size))?;
    let mut perturbed = None;
    let cell = opened.as_cell(d, &mut perturbed);
    let json = d.report.json;
    let options = d.options(&[], &STAGES, dumpling_perception(), dumpling_focus());
    let driven = drive(cell, &mut planner, &options)?;
    let report = &driven.report;
    let on_rack = cell.robot().tool.is_none();
    if let State::Failed { failure, held } = &report.end {
        bail!(
            "the dumpling failed in stage {} after {} actions: {failure} (holding {:?})",
            planner.stage().0 + 1,
            report.actions,
            held.map(|t| t.name())
        );
    }
    // the skin: the first perception after the circle cutter's scraps were cleared
    let skin = driven
        .perceived
        .iter()
        .find(|(event, tool, _)| *event == "scraps_cleared" && *tool == Some(ToolKind::CutterCircular))
        .map(|(_, _, p)| p.as_slice())
        .context("the run never perceived the skin after the circle cutter")?;
    let skin_frame = driven
        .cleared_frames
        .iter()
        .find(|(tool, _)| *tool == Some(ToolKind::CutterCircular))
        .map(|(_, f)| f)
        .context("the run kept no frame of the skin after the circle cutter")?;
    let skin_seen = Perception::new(dumpling_perception())?
        .dough_points(&skin_frame.as_frame_ref())
        .context("the cameras' points of the skin after the circle cutter")?;
    let last = driven.last_frame.as_ref().context("the run perceived nothing")?;
    let success = Success::check(skin, &skin_seen, &last.as_frame_ref(), &config.success)
        .context("no skin perceived, or none of the cameras' points over its middle")?;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "task": "dumpling", "actions": report.actions, "end": report.end.name(), "wall_s": driven.wall_s,
                "cell": format!("{:?}", d.cell).to_lowercase(), "tools_on_rack": on_rack,
                "success": success, "passed": success.passed(),
                "transitions": driven.transitions,
            })
        );
    } else {
        let c = &config.success;
        println!(
            "dumpling: {} actions over the nine stages in the {} cell in {:.1} s wall; every tool back on the rack.\n\
             skin after the circle cutter: its top {:.1} mm high over its middle as the cameras see it (at most {:.1}; \
             the perceived particles' 95th percentile {:.1} mm), {:.1} x {:.1} cm (at least {:.1}): {}\n\
             filling seen in the last frame: {:.2}% of the dough's and filling's pixels (at most {:.2}%): {}\n\
             success check: {}",
            report.actions,
            d.cell_name(),
            driven.wall_s,
            1e3 * success.skin_height_m,
            1e3 * c.skin_max_height_m,
            1e3 * success.skin_particles_top_95_m,
            1e2 * success.skin_width_m[0],
            1e2 * success.skin_width_m[1],
            1e2 * c.skin_min_width_m,
            if success.thin { "thin enough" } else { "NOT thin enough" },
            1e2 * success.filling_visible,
            1e2 * c.filling_visible_max,
            if success.covered { "covered" } else { "NOT covered" },
            if success.passed() { "passed" } else { "FAILED" },
        );
    }
    if !success.passed() {
        return Err(TaskCheckFailed("the dumpling's success check failed").into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_dumpling_configuration_is_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/dumpling.toml");
        let shipped = DumplingConfig::load(Some(&path)).unwrap();
        let default = DumplingConfig::default();
        assert_eq!(shipped.planner, default.planner);
        assert_eq!(shipped.scene, DumplingConfig::default().scene);
        assert_eq!(shipped.success, DumplingConfig::default().success);
        let bad = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(bad.path(), "[planner]\nmax_roll = 3\n").unwrap();
        let err = DumplingConfig::load(Some(bad.path())).unwrap_err();
        assert!(format!("{err:#}").contains("max_roll"), "{err:#}");
    }
}
