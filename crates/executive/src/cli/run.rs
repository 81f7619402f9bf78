//! `robocook run letter X`: the closed loop in the simulated cell, replaying the real letter's recorded actions from
//! the real initial dough, and the final shape's distance to the letter's target.
use super::render::{Layer, write_views};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use robocook_executive::cell::{Cell, Perturbed};
use robocook_executive::driver::{Transition, perceive_with, run_until};
use robocook_executive::ipc::{IpcCell, Names};
use robocook_executive::record::Recorder;
use robocook_executive::state::State;
use robocook_graph::metrics::{chamfer, emd};
use robocook_perception::{Perception, PerceptionParams};
use robocook_planner::Replay;
use robocook_sim::Material;
use std::path::PathBuf;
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
    /// MPM grid spacing, m.
    #[arg(long, default_value_t = 0.004)]
    pub dx: f32,
    /// Seed of everything drawn at random: the particles, the camera noise, a perturbation, the surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The simulated cell with the letter's real initial dough, its actions bounded by what the real robot can do
/// (the recorded actions replay as recorded).
pub fn letter_cell(scene: &LetterScene, sim: &SimScene, camera_size: (u32, u32)) -> Result<robocook_sim::cell::Cell> {
    robocook_sim::cell::check_dx(sim.dx)?;
    let initial = scene.dir()?.join("initial/dense.npy");
    let cloud = robocook_core::io::read_npy_points(&initial)
        .with_context(|| format!("reading the initial dough {} (set --data)", initial.display()))?;
    let material = Material::named_or_file(&sim.material)?;
    let cloud: Vec<_> = cloud.iter().map(|p| p.coords).collect();
    let dough = robocook_sim::scene::dough_from_cloud(material, sim.dx, sim.seed, &cloud)?;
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
    sim: SimScene,
    /// The cell to drive: the simulated one in this process, or one served by another process (start it with
    /// `robocook cell serve --letter X` first: it holds the dough).
    #[arg(long, value_enum, default_value = "sim")]
    cell: CellKind,
    /// Prefix of the IPC services (with `--cell ipc`; the cell's `--ipc-prefix`).
    #[arg(long, default_value = "robocook")]
    ipc_prefix: String,
    /// Record the run into this MCAP file (transitions, plans, perceived particles, robot state;
    /// `robocook inspect FILE` summarises it).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write a picture of the perceived dough after each stage into this folder (`stage_00.png` is the start): top
    /// and side views over the letter's target (grey).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Perturb the dough after the Nth action, before the cameras look again (N:KIND, KIND one of fold, add_piece,
    /// blob; repeatable; the simulated cell only): RoboCook's robustness test. The replay does not adapt to it.
    #[arg(long, value_name = "N:KIND", value_parser = parse_perturbation)]
    perturb: Vec<(usize, robocook_sim::cell::Perturbation)>,
    #[command(flatten)]
    report: super::sim::Report,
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

/// Runs the subcommand.
pub fn run_cmd(a: RunArgs) -> Result<()> {
    match a.task {
        Task::Letter(l) => letter(l),
    }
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
    let mut sim_cell;
    let mut perturbed: Option<Perturbed> = None;
    let mut ipc_cell;
    let cell: &mut dyn Cell = match a.cell {
        CellKind::Sim => {
            sim_cell = letter_cell(&a.scene, &a.sim, a.report.camera_size)?;
            perturbed.insert(Perturbed::new(&mut sim_cell, a.perturb.clone(), a.sim.seed))
        }
        CellKind::Ipc if !a.perturb.is_empty() => {
            bail!("--perturb: only the simulated cell in this process (--cell sim) can perturb its dough so far")
        }
        CellKind::Ipc => {
            let names = Names::with_prefix(&a.ipc_prefix)?;
            ipc_cell = IpcCell::connect(&names, Duration::from_secs(10))?;
            &mut ipc_cell
        }
    };
    let mut perception = Perception::new(PerceptionParams::default())?;
    let t0 = Instant::now();
    let json = a.report.json;
    let mut transitions = Vec::new();
    let recorder = match &a.record {
        Some(p) => Some(Recorder::create(p)?),
        None => None,
    };
    let recorder = std::cell::RefCell::new(recorder);
    let record_error: std::cell::RefCell<Option<anyhow::Error>> = Default::default();
    let keep = |r: Result<(), robocook_executive::record::RecordError>| {
        if let Err(e) = r {
            record_error.borrow_mut().get_or_insert(e.into());
        }
    };
    if let Some(dir) = &a.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let png_error: std::cell::RefCell<Option<anyhow::Error>> = Default::default();
    let mut stage = 0;
    let mut perceive_frame = perceive_with(&mut perception);
    let mut perceive = |frame: &robocook_core::frame::FrameRef<'_>| {
        let p = perceive_frame(frame);
        if let Some(r) = recorder.borrow_mut().as_mut() {
            keep(r.frame(frame, t0.elapsed().as_secs_f64()));
        }
        if let (Some(r), Ok(points)) = (recorder.borrow_mut().as_mut(), &p) {
            keep(r.particles(points, t0.elapsed().as_secs_f64()));
            if let Some(robot) = &frame.robot {
                keep(r.robot(robot, t0.elapsed().as_secs_f64()));
            }
        }
        if let (Some(dir), Ok(points)) = (&a.png, &p) {
            // the dough after each stage (orange) over the letter's target (grey), top and side views
            let path = dir.join(format!("stage_{stage:02}.png"));
            let layers = [Layer { points: &target, color: [170, 170, 170] }, Layer { points, color: [230, 120, 30] }];
            if let Err(e) = write_views(&path, &layers) {
                png_error.borrow_mut().get_or_insert(e);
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
    let report = run_until(
        cell,
        &mut planner,
        &mut perceive,
        |t: &Transition| {
            if let Some(r) = recorder.borrow_mut().as_mut() {
                keep(r.transition(t, t0.elapsed().as_secs_f64()));
            }
            if !json {
                let what = match &t.to {
                    State::FetchingTool { action } | State::Acting { action } => format!(" {}", action.tool.name()),
                    State::Failed { failure, .. } => format!(": {failure}"),
                    _ => String::new(),
                };
                eprintln!("[{:7.1} s] {:>17} -> {}{what}", t0.elapsed().as_secs_f64(), t.event.name(), t.to.name());
            }
            transitions.push(serde_json::json!({
                "t_s": t0.elapsed().as_secs_f64(), "from": t.from.name(), "event": t.event.name(), "to": t.to.name(),
            }));
        },
        &stop,
    )?;
    let wall = t0.elapsed().as_secs_f64();
    let on_rack = cell.robot().tool.is_none();
    let applied: Vec<_> = perturbed.map(|p| p.applied).unwrap_or_default();
    if !json {
        for (n, kind, substeps) in &applied {
            eprintln!("perturbed the dough after action {n}: {} (at rest after {substeps} MPM substeps)", kind.name());
        }
    }
    if let Some(e) = record_error.into_inner() {
        bail!("recording failed: {e:#}");
    }
    if let Some(r) = recorder.into_inner() {
        r.finish()?;
    }
    if let Some(e) = png_error.into_inner() {
        bail!("writing the pictures failed: {e:#}");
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
                "cell": format!("{:?}", a.cell).to_lowercase(), "tools_on_rack": on_rack,
                "perturbations": applied.iter().map(|(n, k, _)| serde_json::json!({"after_action": n, "kind": k.name()})).collect::<Vec<_>>(),
                "initial_to_target": {"chamfer_m": cd0, "emd_m": emd0},
                "final_to_target": {"chamfer_m": cd, "emd_m": emd1},
                "transitions": transitions,
            })
        );
    } else {
        println!(
            "letter {letter}: {} of {n_actions} recorded actions replayed in the {} cell in {wall:.1} s wall; \
             every tool back on the rack. To the target: Chamfer {cd0:.4} -> {cd:.4} m, EMD {emd0:.4} -> {emd1:.4} m \
             (the perceived dough before and after)",
            report.actions,
            if a.cell == CellKind::Sim { "simulated" } else { "served" },
        );
    }
    Ok(())
}
