//! `robocook run letter X` and `robocook run dumpling`: a task ([`crate::tasks`]) in the simulated cell or a served
//! one, its progress and its figures printed.
use super::args::{LetterScene, Report, SimScene};
use crate::drive::Outputs;
use crate::tasks::{dumpling, letter};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use robocook_cell::Perturbed;
use robocook_cell::ipc::{IpcCell, Names};
use std::path::PathBuf;
use std::time::Duration;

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
    /// Shape the dough towards any target cloud from any initial dough (a dense cloud or the real block), planned
    /// by the learned planner: the tool classifier picks each stage's tool, the policies (or CEM) its actions;
    /// the final Chamfer distance, EMD and CD of normals to the target are reported.
    Shape(ShapeArgs),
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

#[derive(Args, Debug)]
struct LetterArgs {
    #[command(flatten)]
    scene: LetterScene,
    /// What chooses the actions: `replay` (the real robot's recorded ones), `cem` (CEM through each tool's GNN, the
    /// reference's CEM+GNN), `lbfgs` (L-BFGS through each tool's GNN, RoboCraft's) or `learned` (each tool's
    /// policy, its result predicted by the GNN); all but the replay stop a tool as the reference does.
    #[arg(long, value_enum, default_value = "replay")]
    planner: LetterPlanner,
    /// How `--planner cem|lbfgs|learned` chooses its tools: `recorded` (the letter's `tools.txt`, in order) or
    /// `classifier` (the tool classifier's candidates at each decision, every tool with a learned model there).
    #[arg(long, value_enum, default_value = "recorded")]
    tools: ToolSource,
    #[command(flatten)]
    models: PlanModels,
    #[command(flatten)]
    drive: DriveArgs,
}

/// `robocook run shape`.
#[derive(Args, Debug)]
struct ShapeArgs {
    /// The initial dough: a dense cloud (N, 3) float32, m, world frame, on the table at the cell's dough place (as a
    /// letter's `initial/dense.npy`), or `block` for the real initial block.
    #[arg(long, default_value = "block")]
    initial: String,
    /// The target: (300, 3) float32, m, world frame (as a letter's `target/target_300.npy`).
    #[arg(long)]
    target: PathBuf,
    /// What chooses the actions: `learned` (each tool's policy), `cem` (CEM through each tool's GNN) or `lbfgs`
    /// (L-BFGS through each tool's GNN); the tools come from the tool classifier.
    #[arg(long, value_enum, default_value = "learned")]
    planner: ShapePlanner,
    #[command(flatten)]
    models: PlanModels,
    #[command(flatten)]
    drive: DriveArgs,
}

/// What chooses a shape's actions.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum ShapePlanner {
    /// CEM through each tool's GNN.
    Cem,
    /// L-BFGS through each tool's GNN (RoboCraft's planner).
    Lbfgs,
    /// Each tool's policy.
    Learned,
}

/// The learned models a planner through the GNNs loads.
#[derive(Args, Debug)]
pub(super) struct PlanModels {
    /// The dynamics models (`--planner cem|learned`).
    #[arg(long, default_value = "models/dynamics")]
    models: PathBuf,
    /// The policies (`--planner learned`).
    #[arg(long, default_value = "models/policy")]
    policies: PathBuf,
    /// The tool classifier (`--tools classifier`; `run shape`).
    #[arg(long, default_value = "models/classifier")]
    classifier: PathBuf,
    /// The plan's action budget when the classifier chooses the tools.
    #[arg(long, default_value_t = 12)]
    max_actions: usize,
    /// With `--planner learned`: a tool without a policy is planned by CEM through its GNN (else it is not
    /// planned: the classifier's candidate is skipped, a recorded tool refused).
    #[arg(long)]
    cem_fallback: bool,
    /// With `--planner learned`: how many of a policy's likeliest actions the GNN weighs, the one predicted nearest
    /// the target taken (1: the policy's own action).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    proposals: u16,
    /// With `--planner learned`: when no candidate is predicted nearer with `--proposals`, weigh each one's this
    /// many likeliest actions again before the plan (or the stage) ends, while the decisions so far and the
    /// escalation's expected cost stay within `--planning-budget` (at most `--proposals`, the default: never; 4
    /// brings the letters nearer, see docs/policy.md).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    escalate: u16,
    /// The planning time, all decisions together, within which `--escalate` may weigh more, s.
    #[arg(long, default_value_t = 1.0, value_parser = parse_seconds)]
    planning_budget: f64,
}

impl PlanModels {
    /// Everything here that changes a plan, as `key=value` lines (an evaluation's settings).
    pub(super) fn settings(&self) -> Vec<String> {
        vec![
            format!("models={}", self.models.display()),
            format!("policies={}", self.policies.display()),
            format!("classifier={}", self.classifier.display()),
            format!("max_actions={}", self.max_actions),
            format!("cem_fallback={}", self.cem_fallback),
            format!("proposals={}", self.proposals),
            format!("escalate={}", self.escalate),
            format!("planning_budget={}", self.planning_budget),
        ]
    }
}

/// How a learned planner chooses its tools.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ToolSource {
    /// The letter's recorded tools, in order.
    Recorded,
    /// The tool classifier.
    Classifier,
}

/// What chooses a letter's actions.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum LetterPlanner {
    /// The real robot's recorded actions.
    Replay,
    /// CEM through each tool's GNN.
    Cem,
    /// L-BFGS through each tool's GNN (RoboCraft's planner).
    Lbfgs,
    /// Each tool's policy.
    Learned,
}

impl LetterPlanner {
    /// How it chooses each tool's action through the GNNs (none: a replay).
    fn actions(self) -> Option<Actions> {
        match self {
            LetterPlanner::Replay => None,
            LetterPlanner::Cem => Some(Actions::Cem),
            LetterPlanner::Lbfgs => Some(Actions::Lbfgs),
            LetterPlanner::Learned => Some(Actions::Policies),
        }
    }
}

/// How a planner through the GNNs chooses each tool's action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Actions {
    /// The tool's policy (CEM for a tool without one under `--cem-fallback`).
    Policies,
    /// CEM through the tool's GNN (the reference's CEM+GNN).
    Cem,
    /// L-BFGS through the tool's GNN (RoboCraft's).
    Lbfgs,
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
    /// Write the final perceived dough here: (300, 3) float32, m, world frame.
    #[arg(long, value_name = "FINAL.npy")]
    out: Option<PathBuf>,
    #[command(flatten)]
    report: Report,
}

/// The cell a run drives, opened: the simulated one (its dough perturbed as `--perturb` asks) or a served one.
enum RunCell {
    Sim(Box<robocook_sim::cell::SimCell>),
    Ipc(Box<IpcCell>),
}

impl DriveArgs {
    /// Opens the cell `--cell` names: `sim` makes the simulated one, `ipc` connects to a served one (refused with
    /// `--perturb`).
    fn open(&self, sim: impl FnOnce() -> Result<robocook_sim::cell::SimCell>) -> Result<RunCell> {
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

    /// What the run keeps: `--record`, `--png`, `--json`.
    fn outputs(&self) -> Outputs<'_> {
        Outputs { record: self.record.as_deref(), png: self.png.as_deref(), json: self.report.json }
    }

    /// The cell's name in the report.
    fn cell_name(&self) -> &'static str {
        if self.cell == CellKind::Sim { "simulated" } else { "served" }
    }
}

impl RunCell {
    /// The cell to drive: the simulated one behind `perturbed` (the perturbations `--perturb` asks for), or the
    /// served one.
    fn as_cell<'p, 'c: 'p>(
        &'c mut self,
        a: &DriveArgs,
        perturbed: &'p mut Option<Perturbed<'c>>,
    ) -> &'p mut dyn robocook_cell::Cell {
        match self {
            RunCell::Sim(c) => perturbed.insert(Perturbed::new(c, a.perturb.clone(), a.sim.seed)),
            RunCell::Ipc(c) => c.as_mut(),
        }
    }
}

/// A time in seconds, finite and not negative.
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("expected seconds, a number 0 or more, got '{s}'")),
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

/// Runs the subcommand.
pub fn run(a: RunArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    match a.task {
        Task::Letter(l) => run_letter(l, runtime),
        Task::Shape(sh) => run_shape(sh, runtime),
        Task::Dumpling(d) => run_dumpling(d, runtime),
    }
}

#[derive(Args, Debug)]
struct DumplingArgs {
    /// The settings (TOML: [scene], [planner], [success]; the defaults are configs/dumpling.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// What decides: `precoded` (the nine stages in the paper's order, each tool's precoded planner) or `learned`
    /// (the tool classifier picks each stage's tool against the stage's subgoal, `--subgoals`; the policies act for
    /// the learned tools that have one, the precoded planners for the rest).
    #[arg(long, value_enum, default_value = "precoded")]
    planner: DumplingPlanner,
    /// With `--planner learned`: the subgoals, one `robocook subgoals dumpling` run's folder (`NNN_*/surface_300.npy`,
    /// the dough after each stage; the tools in the names are not read).
    #[arg(long, default_value = "assets/dumpling/subgoals")]
    subgoals: PathBuf,
    #[command(flatten)]
    models: PlanModels,
    #[command(flatten)]
    drive: DriveArgs,
}

/// What decides a dumpling's stages.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum DumplingPlanner {
    /// The paper's nine stages in order, with the precoded planners.
    Precoded,
    /// The tool classifier against each stage's subgoal, the policies and the precoded planners.
    Learned,
}

/// Every tool with a dynamics model in `--models`: the classifier's planner weighs them.
fn tools_with_models(m: &PlanModels) -> Vec<robocook_core::ToolKind> {
    robocook_core::ToolKind::ALL.into_iter().filter(|t| m.models.join(format!("{}.json", t.name())).is_file()).collect()
}

/// What every learned planner is made of: the dynamics models of `tools`, their action source (`actions`: the
/// policies in `--policies`, CEM for the tools without one under `--cem-fallback`; CEM alone; L-BFGS alone) and the
/// tools' motion from the kinematic cell. `require_policies`: each tool's policy is loaded whether or not its card is
/// there, so that a missing one is refused by name.
fn planner_parts(
    m: &PlanModels,
    runtime: &dyn robocook_planner::model::ModelRuntime,
    tools: &[robocook_core::ToolKind],
    actions: Actions,
    require_policies: bool,
    sim: &SimScene,
) -> Result<PlannerParts> {
    use robocook_planner::learned::ActionSource;
    let mut dynamics = std::collections::BTreeMap::new();
    let mut policies = std::collections::BTreeMap::new();
    for &t in tools {
        dynamics.insert(t, runtime.dynamics(&m.models, t)?);
        let has_policy = m.policies.join(format!("{}.json", t.name())).is_file();
        if actions == Actions::Policies && (has_policy || require_policies) {
            policies.insert(t, runtime.policy(&m.policies, t)?);
        }
    }
    let cem = robocook_planner::cem::CemSettings { seed: sim.seed, ..Default::default() };
    let source = match actions {
        Actions::Policies => ActionSource::Policies { policies, fallback: m.cem_fallback.then(|| cem.clone()) },
        Actions::Cem => ActionSource::Cem(cem),
        Actions::Lbfgs => {
            ActionSource::Lbfgs(robocook_planner::lbfgs::LbfgsSettings { seed: sim.seed, ..Default::default() })
        }
    };
    let motion = Box::new(robocook_planner::motion::KinematicMotion::new(sim.cell_config()?));
    Ok(PlannerParts { dynamics, source, motion })
}

/// [`planner_parts`]' result.
struct PlannerParts {
    dynamics: std::collections::BTreeMap<robocook_core::ToolKind, Box<dyn robocook_planner::model::DynamicsModel>>,
    source: robocook_planner::learned::ActionSource,
    motion: Box<dyn robocook_planner::model::ToolMotion>,
}

/// The learned planner towards `letter`'s target: its actions from the policies (`policies`) or CEM, its tools
/// the recorded ones or the classifier's, its models loaded by the runtime.
pub(super) fn learned_planner(
    m: &PlanModels,
    actions: Actions,
    tools: ToolSource,
    letter: &letter::Letter,
    sim: &SimScene,
    runtime: Option<&dyn robocook_planner::model::ModelRuntime>,
) -> Result<robocook_planner::learned::LearnedPlanner> {
    use robocook_planner::learned::{LearnedPlanner, ToolChoice};
    let target = letter.target()?;
    let runtime = super::args::model_runtime(runtime, "run letter|shape --planner cem|learned")?;
    let (tools_used, choice) = match tools {
        ToolSource::Recorded => {
            let tools = letter::tools(letter)?;
            (tools.clone(), ToolChoice::Sequence(tools))
        }
        ToolSource::Classifier => {
            if m.max_actions == 0 {
                bail!("--max-actions: at least one");
            }
            let model = runtime.classifier(&m.classifier)?;
            (tools_with_models(m), ToolChoice::Classifier { model, max_actions: m.max_actions })
        }
    };
    let require = tools == ToolSource::Recorded && !m.cem_fallback;
    let PlannerParts { dynamics, source, motion } = planner_parts(m, runtime, &tools_used, actions, require, sim)?;
    let mut planner = LearnedPlanner::new(target, choice, dynamics, source, motion)?
        .with_proposals(m.proposals.into())
        .with_escalation(m.escalate.into(), m.planning_budget);
    planner.warm_up();
    Ok(planner)
}

fn run_shape(a: ShapeArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    let initial = (a.initial != "block").then(|| PathBuf::from(&a.initial));
    if let Some(i) = &initial
        && !i.is_file()
    {
        bail!("--initial {}: no such file (a dense cloud .npy, or `block`)", i.display());
    }
    // the target is read and checked first thing in learned_planner, before any model is loaded
    let shape = letter::Letter::shape(initial.as_deref(), &a.target);
    let planner = match a.planner {
        ShapePlanner::Cem => LetterPlanner::Cem,
        ShapePlanner::Lbfgs => LetterPlanner::Lbfgs,
        ShapePlanner::Learned => LetterPlanner::Learned,
    };
    let learned = learned_planner(
        &a.models,
        planner.actions().expect("a shape is planned, not replayed"),
        ToolSource::Classifier,
        &shape,
        &a.drive.sim,
        runtime,
    )?;
    drive_shaping(&shape, Some(learned), planner, &a.drive)
}

fn run_letter(a: LetterArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    let letter = a.scene.letter().context("robocook run letter")?;
    let learned = match a.planner.actions() {
        None => None,
        Some(actions) => Some(learned_planner(&a.models, actions, a.tools, &letter, &a.drive.sim, runtime)?),
    };
    drive_shaping(&letter, learned, a.planner, &a.drive)
}

/// Drives a letter or a shape with `learned` (or, when None, the letter's replay) and prints the run.
fn drive_shaping(
    letter: &letter::Letter,
    mut learned: Option<robocook_planner::learned::LearnedPlanner>,
    planner: LetterPlanner,
    d: &DriveArgs,
) -> Result<()> {
    let mut opened = d.open(|| letter.cell(&d.sim, d.report.camera_size))?;
    let mut perturbed = None;
    let cell = opened.as_cell(d, &mut perturbed);
    let run = match &mut learned {
        None => letter::run(letter, cell, d.outputs())?,
        Some(p) => {
            let recorded = letter.replay().map(|r| r.remaining().count()).unwrap_or(0);
            letter::run_with(letter, cell, p, recorded, d.outputs())?
        }
    };
    if let Some(out) = &d.out {
        robocook_core::io::write_npy_points(out, &run.driven.report.last_particles)
            .with_context(|| format!("writing --out {}", out.display()))?;
    }
    let decisions = learned.as_ref().map(|p| p.decisions().to_vec()).unwrap_or_default();
    let planning_s = learned.as_ref().map_or(0.0, |p| p.planning_s());
    let warm_up_s = learned.as_ref().map_or(0.0, |p| p.warm_up_s());
    let (report, wall) = (&run.driven.report, run.driven.wall_s);
    let on_rack = cell.robot().tool.is_none();
    let applied: Vec<_> = perturbed.map(|p| p.applied).unwrap_or_default();
    let (cd0, emd0, cd, emd1) = (run.initial.chamfer_m, run.initial.emd_m, run.last.chamfer_m, run.last.emd_m);
    if d.report.json {
        println!(
            "{}",
            serde_json::json!({
                "letter": letter.name, "actions": report.actions, "end": report.end.name(), "wall_s": wall,
                "cell": format!("{:?}", d.cell).to_lowercase(), "tools_on_rack": on_rack,
                "perturbations": applied.iter().map(|(n, k, _)| serde_json::json!({"after_action": n, "kind": k.name()})).collect::<Vec<_>>(),
                "initial_to_target": run.initial,
                "final_to_target": run.last,
                "planner": format!("{planner:?}").to_lowercase(),
                "decisions": decisions, "planning_s": planning_s, "warm_up_s": warm_up_s,
                "transitions": run.driven.transitions,
            })
        );
    } else {
        for (n, kind, substeps) in &applied {
            eprintln!("perturbed the dough after action {n}: {} (at rest after {substeps} MPM substeps)", kind.name());
        }
        print_decisions(&decisions);
        let what = match planner {
            LetterPlanner::Replay => {
                format!("{} of {} recorded actions replayed", report.actions, run.recorded_actions)
            }
            p => {
                format!("{} actions planned by {p:?} in {planning_s:.2} s of decisions", report.actions).to_lowercase()
                    + &format!(" (the models warmed up in {warm_up_s:.2} s before the first)")
            }
        };
        println!(
            "{}: {what} in the {} cell in {wall:.1} s wall; every tool back on the rack. To the target: \
             Chamfer {cd0:.4} -> {cd:.4} m, EMD {emd0:.4} -> {emd1:.4} m, CD of normals {:.3} -> {:.3} (the perceived \
             dough before and after)",
            if letter.name != "shape" { format!("letter {}", letter.name) } else { "shape".into() },
            d.cell_name(),
            run.initial.normal_chamfer,
            run.last.normal_chamfer,
        );
    }
    Ok(())
}

/// The learned planner through the dumpling's subgoals: the classifier over every tool with a dynamics model in
/// `--models`, the policies in `--policies` (CEM for the rest with `--cem-fallback`), the dumpling's precoded
/// planners for the tools without either.
fn dumpling_planner(
    a: &DumplingArgs,
    config: &dumpling::DumplingConfig,
    runtime: Option<&dyn robocook_planner::model::ModelRuntime>,
) -> Result<robocook_planner::learned::LearnedPlanner> {
    use robocook_planner::learned::{LearnedPlanner, ToolChoice};
    let m = &a.models;
    // the subgoals are read and checked before any model is loaded
    let goals = dumpling::read_subgoals(&a.subgoals)?;
    if m.max_actions == 0 {
        bail!("--max-actions: at least one");
    }
    let runtime = super::args::model_runtime(runtime, "run dumpling --planner learned")?;
    let model = runtime.classifier(&m.classifier)?;
    let PlannerParts { dynamics, source, motion } =
        planner_parts(m, runtime, &tools_with_models(m), Actions::Policies, false, &a.drive.sim)?;
    let precoded = Box::new(dumpling::Dumpling::new(config.planner.clone()));
    let choice = ToolChoice::Classifier { model, max_actions: m.max_actions };
    let mut planner = LearnedPlanner::with_goals(goals, choice, dynamics, source, motion, Some(precoded))?
        .with_proposals(m.proposals.into())
        .with_escalation(m.escalate.into(), m.planning_budget);
    planner.warm_up();
    Ok(planner)
}

fn run_dumpling(a: DumplingArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    let config = dumpling::DumplingConfig::load(a.config.as_deref())?;
    let mut learned = match a.planner {
        DumplingPlanner::Precoded => None,
        DumplingPlanner::Learned => Some(dumpling_planner(&a, &config, runtime)?),
    };
    let d = &a.drive;
    let mut opened = d.open(|| dumpling::cell(&d.sim, &config, d.report.camera_size))?;
    let mut perturbed = None;
    let cell = opened.as_cell(d, &mut perturbed);
    let json = d.report.json;
    let run = match &mut learned {
        None => dumpling::run(&config, cell, d.outputs())?,
        Some(p) => match dumpling::run_learned(&config, cell, p, d.outputs()) {
            Ok(run) => run,
            Err(e) => {
                // what the planner decided is the first thing to read when its run went wrong
                print_decisions(p.decisions());
                return Err(e.context("the dumpling with the learned planner (its decisions above)"));
            }
        },
    };
    let decisions = learned.as_ref().map(|p| p.decisions().to_vec()).unwrap_or_default();
    let planning_s = learned.as_ref().map_or(0.0, |p| p.planning_s());
    if !json {
        print_decisions(&decisions);
    }
    if let Some(out) = &d.out {
        robocook_core::io::write_npy_points(out, &run.driven.report.last_particles)
            .with_context(|| format!("writing --out {}", out.display()))?;
    }
    let (driven, success) = (&run.driven, &run.success);
    let report = &driven.report;
    let on_rack = cell.robot().tool.is_none();
    if json {
        println!(
            "{}",
            serde_json::json!({
                "task": "dumpling", "actions": report.actions, "end": report.end.name(), "wall_s": driven.wall_s,
                "cell": format!("{:?}", d.cell).to_lowercase(), "tools_on_rack": on_rack,
                "success": success, "passed": success.passed(),
                "planner": format!("{:?}", a.planner).to_lowercase(), "decisions": decisions, "planning_s": planning_s,
                "warm_up_s": learned.as_ref().map_or(0.0, |p| p.warm_up_s()),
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
        return Err(crate::tasks::TaskCheckFailed("the dumpling's success check failed").into());
    }
    Ok(())
}

/// The learned planner's decisions as progress lines: the classifier's candidates, each action or stage end.
fn print_decisions(decisions: &[robocook_planner::learned::Decision]) {
    for x in decisions {
        if !x.candidates.is_empty() {
            let weighed: Vec<String> = x
                .candidates
                .iter()
                .map(|c| match c.predicted_cost_m {
                    Some(v) => format!("{} p {:.2} -> {v:.4} m", c.tool, c.probability),
                    None => {
                        format!("{} p {:.2} ({})", c.tool, c.probability, c.note.as_deref().unwrap_or("not planned"))
                    }
                })
                .collect();
            eprintln!("  classifier: {}", weighed.join("; "));
        }
        match &x.stage_end {
            Some(why) if x.tool.is_empty() => eprintln!("  plan ends ({why}; {:.2} s)", x.seconds),
            Some(why) => eprintln!("  {}: stage ends ({why}; {:.2} s)", x.tool, x.seconds),
            None => match x.predicted_cost_m {
                Some(p) => eprintln!(
                    "  {} {:?} ({}): predicted {:.4} -> {p:.4} m (Chamfer + EMD), {:.2} s",
                    x.tool, x.params, x.planned_by, x.current_cost_m, x.seconds
                ),
                None => eprintln!(
                    "  {} {:?} ({}): at {:.4} m (Chamfer + EMD) from the subgoal, {:.2} s",
                    x.tool, x.params, x.planned_by, x.current_cost_m, x.seconds
                ),
            },
        }
    }
}
