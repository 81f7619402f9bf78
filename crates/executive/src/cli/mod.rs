//! The `robocook` program: [`main`] parses and dispatches; each subcommand is one file here that parses its
//! arguments and prints, the work itself in the library's modules. Argument groups several subcommands share are in
//! [`args`].
use clap::{Parser, Subcommand};
use robocook_planner::model::ModelRuntime;

pub mod args;
pub mod cell;
pub mod collect;
pub mod eval;
pub mod identify;
pub mod inspect;
pub mod mpm_predict;
pub mod perceive;
pub mod policy_check;
pub mod real_check;
pub mod run;
pub mod sim;
pub mod soak;
pub mod subgoals;
pub mod synth;

#[derive(Parser)]
#[command(name = "robocook", version, about = "RoboCook in Rust: perceive, model and shape dough with 15 tools")]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Perceive the dough: a camera frame directory or a coloured .ply cloud to 300 surface particles.
    Perceive(perceive::PerceiveArgs),
    /// Summarise a recording of a run (`robocook run ... --record FILE`).
    Inspect(inspect::InspectArgs),
    /// Run a task: `robocook run dumpling` (the scripted nine stages) or `robocook run letter R` (replays the real
    /// robot's actions for the letter) in the simulated cell, or with `--cell ipc` in a cell served by another
    /// process.
    Run(run::RunArgs),
    /// Simulate the dough in the cell: `robocook sim press` (pictures of before and after with --png).
    Sim(sim::SimArgs),
    /// Hold the simulated cell (or a dynamics model, `--predictor gnn`) against real dough: the real robot's actions
    /// on the real letters R and O from the real start, against the real captures after them (docs/real-check.md).
    RealCheck(real_check::RealCheckArgs),
    /// Serve the simulated cell to other processes over iceoryx2: `robocook cell serve` (see docs/ipc.md).
    Cell(cell::CellArgs),
    /// Record the subgoal clouds of scripted runs: `robocook subgoals dumpling --runs N --out DIR`.
    Subgoals(subgoals::SubgoalsArgs),
    /// Collect interaction data for a tool's dynamics model: random actions on fresh dough, one MCAP file per
    /// episode (`robocook collect --tool T --episodes N --out DIR`; resumes an interrupted collection).
    Collect(collect::CollectArgs),
    /// Predict collected actions with the simulator from their perceived start, its material's stiffness and yield
    /// stress scaled (the mis-identified simulator of the dynamics accuracy table).
    MpmPredict(mpm_predict::MpmPredictArgs),
    /// Identify the dough's material from the cell's observations of a few probe actions (CMA-ES over the simulator),
    /// written as a material TOML; `--check` holds it against the true material on five held-out actions.
    Identify(identify::IdentifyArgs),
    /// A tool's policy data: random sequences of its actions from start doughs, rolled out with the dynamics models
    /// (the tool's motion from the cell in kinematic mode), written in resumable shards.
    Synth(synth::SynthArgs),
    /// A tool's policy against CEM through its GNN on held-out synthetic pairs: the Chamfer distance each reaches
    /// and the decision time.
    PolicyCheck(policy_check::PolicyCheckArgs),
    /// The paper's evaluation: `robocook eval letters --out DIR` runs each planner on each letter over seeds
    /// (resumable) and writes the table (Markdown, CSV), every run's JSON and a figure.
    Eval(eval::EvalArgs),
    /// Many consecutive letter replays over IPC, each against a cell of its own: the executive's memory, open
    /// descriptors and shared memory after each, every run of a seed the same (`robocook soak --runs 100`).
    Soak(soak::SoakArgs),
}

/// The program: `runtime` runs the learned models (`None` in `robocook`, which links no libtorch: a command that
/// needs a model re-runs as `robocook-torch`, see [`args::model_runtime`]). The exit status is 0 on success, 2 for a
/// finished run whose task check failed ([`crate::tasks::TaskCheckFailed`]), 1 on an error.
pub fn main(runtime: Option<&dyn ModelRuntime>) -> std::process::ExitCode {
    quiet_on_closed_stdout();
    let args = Args::parse();
    let result = match args.command {
        Command::Perceive(a) => perceive::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Run(a) => run::run(a, runtime),
        Command::Inspect(a) => inspect::run(a),
        Command::Cell(a) => cell::run(a),
        Command::RealCheck(a) => real_check::run(a, runtime),
        Command::Subgoals(a) => subgoals::run(a),
        Command::Collect(a) => collect::run(a),
        Command::MpmPredict(a) => mpm_predict::run(a),
        Command::Identify(a) => identify::run(a),
        Command::Synth(a) => synth::run(a, runtime),
        Command::PolicyCheck(a) => policy_check::run(a, runtime),
        Command::Eval(a) => eval::run(a, runtime),
        Command::Soak(a) => soak::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<crate::tasks::TaskCheckFailed>().is_some() {
                std::process::ExitCode::from(crate::tasks::TaskCheckFailed::EXIT_CODE)
            } else {
                std::process::ExitCode::FAILURE
            }
        }
    }
}

/// `robocook inspect RUN.mcap | head`: once the reader has gone, printing fails, and Rust's `println!` panics on it.
/// A command-line tool ends quietly there instead, with the shell's status for a broken pipe (128 + SIGPIPE). (The
/// signal itself is left ignored, as Rust sets it: iceoryx2's sockets must not kill the process.)
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message =
            payload.downcast_ref::<String>().map(String::as_str).or_else(|| payload.downcast_ref::<&str>().copied());
        if message.is_some_and(|m| m.starts_with("failed printing to stdout") && m.contains("Broken pipe")) {
            std::process::exit(141);
        }
        default(info)
    }));
}
