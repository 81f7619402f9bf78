//! `robocook`: the RoboCook-rs command-line program. Parses and dispatches; each subcommand lives in `cli/`.
use clap::{Parser, Subcommand};

mod cli;

/// mimalloc keeps freed memory for reuse: a camera frame's ~5-18 MB of images, allocated anew for each frame the
/// IPC cell delivers, otherwise comes from fresh pages each time (glibc maps and unmaps blocks that large), and the
/// page faults were a third of a frame's transfer.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(name = "robocook", version, about = "RoboCook in Rust: perceive, model and shape dough with 15 tools")]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Perceive the dough: a camera frame directory or a coloured .ply cloud to 300 surface particles.
    Perceive(cli::perceive::PerceiveArgs),
    /// Summarise a recording of a run (`robocook run ... --record FILE`).
    Inspect(cli::inspect::InspectArgs),
    /// Run a task: `robocook run dumpling` (the scripted nine stages) or `robocook run letter R` (replays the real
    /// robot's actions for the letter) in the simulated cell, or with `--cell ipc` in a cell served by another
    /// process.
    Run(cli::run::RunArgs),
    /// Simulate the dough in the cell: `robocook sim press` (pictures of before and after with --png).
    Sim(cli::sim::SimArgs),
    /// Hold the simulated cell against real dough: the real robot's actions on the real letters R and O from the
    /// real start, against the real captures after them (shared/reference/real-data-check.md).
    RealCheck(cli::real_check::RealCheckArgs),
    /// Serve the simulated cell to other processes over iceoryx2: `robocook cell serve` (see docs/ipc.md).
    Cell(cli::cell::CellArgs),
    /// Record the subgoal clouds of scripted runs: `robocook subgoals dumpling --runs N --out DIR`.
    Subgoals(cli::subgoals::SubgoalsArgs),
    /// Collect interaction data for a tool's dynamics model: random actions on fresh dough, one MCAP file per
    /// episode (`robocook collect --tool T --episodes N --out DIR`; resumes an interrupted collection).
    Collect(cli::collect::CollectArgs),
    /// Predict collected actions with the simulator from their perceived start, its material's stiffness and yield
    /// stress scaled (the mis-identified simulator of the dynamics accuracy table).
    MpmPredict(cli::mpm_predict::MpmPredictArgs),
}

fn main() -> std::process::ExitCode {
    quiet_on_closed_stdout();
    let args = Args::parse();
    let result = match args.command {
        Command::Perceive(a) => cli::perceive::run(a),
        Command::Sim(a) => cli::sim::run(a),
        Command::Run(a) => cli::run::run_cmd(a),
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Cell(a) => cli::cell::run(a),
        Command::RealCheck(a) => cli::real_check::run(a),
        Command::Subgoals(a) => cli::subgoals::run(a),
        Command::Collect(a) => cli::collect::run(a),
        Command::MpmPredict(a) => cli::mpm_predict::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<cli::run::TaskCheckFailed>().is_some() {
                std::process::ExitCode::from(cli::run::TaskCheckFailed::EXIT_CODE)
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
