//! `robocook cell serve`: the simulated cell as a process of its own, serving the IPC contract (`docs/ipc.md`) that
//! `robocook run ... --cell ipc` (or any client of the contract) drives.
use super::args::{SimScene, parse_size};
use crate::tasks::dumpling::{self, DumplingConfig};
use crate::tasks::letter::Letter;
use anyhow::Result;
use clap::{Args, Subcommand};
use robocook_cell::ipc::{Names, ServeOptions, serve};

/// `robocook cell`.
#[derive(Args, Debug)]
pub struct CellArgs {
    #[command(subcommand)]
    command: CellCommand,
}

#[derive(Subcommand, Debug)]
enum CellCommand {
    /// Serve the simulated cell over iceoryx2 shared memory until Ctrl-C or a stop request.
    Serve(ServeArgs),
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// Start from this letter's real initial dough (R, O, B, C or K), for `robocook run letter X --cell ipc`;
    /// without it, the default block of dough.
    #[arg(long, conflicts_with = "dumpling")]
    letter: Option<String>,
    /// Lay out the dumpling scene (the real initial block, the mold, the filling), for `robocook run dumpling --cell
    /// ipc`.
    #[arg(long)]
    dumpling: bool,
    /// The dumpling's settings (TOML, as `robocook run dumpling --config`; the scene's table is used here).
    #[arg(long, requires = "dumpling")]
    config: Option<std::path::PathBuf>,
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else the shipped assets/robocook-real).
    #[arg(long)]
    data: Option<std::path::PathBuf>,
    #[command(flatten)]
    sim: SimScene,
    /// Size of the camera images, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    camera_size: (u32, u32),
    /// Prefix of the IPC service names (another prefix runs a second cell beside the first).
    #[arg(long, default_value = "robocook")]
    ipc_prefix: String,
    /// Print each command as it is answered.
    #[arg(long)]
    verbose: bool,
    /// Inject a fault, for testing how a client handles it: WHAT:KIND:N[:MS], e.g. `kill:act:1` (the process
    /// SIGKILLs itself on the first act request), `kill-after:observe:1`, `drop:observe:2` (a frame announced, never
    /// published), `delay:observe:1:300`, `grasp:fetch:1` (the grasp fails, the tool stays in its slot); KIND one
    /// of observe, fetch, put-back, act, lift, clear-scraps (docs/ipc.md, "Faults"). Repeatable.
    #[arg(long = "fault", value_name = "FAULT")]
    faults: Vec<robocook_cell::ipc::Fault>,
}

/// Runs the subcommand.
pub fn run(a: CellArgs) -> Result<()> {
    match a.command {
        CellCommand::Serve(s) => serve_cmd(s),
    }
}

fn serve_cmd(a: ServeArgs) -> Result<()> {
    let names = Names::with_prefix(&a.ipc_prefix)?;
    let mut cell = match &a.letter {
        Some(letter) => Letter::new(letter, a.data.as_deref())?.cell(&a.sim, a.camera_size)?,
        None if a.dumpling => dumpling::cell(&a.sim, &DumplingConfig::load(a.config.as_deref())?, a.camera_size)?,
        None => {
            let material = robocook_sim::Material::builtin(&a.sim.material)?;
            robocook_sim::cell::SimCell::new(material, a.sim.dx(), a.sim.seed, a.camera_size)?
                .with_config(a.sim.cell_config()?)?
        }
    };
    let (w, h) = a.camera_size;
    let opts = ServeOptions { initial_frame_bytes: 4 * (w * h) as usize * 5, verbose: a.verbose, faults: a.faults };
    eprintln!(
        "cell: serving {} ({}x{} cameras{}); Ctrl-C to stop",
        names.command(),
        w,
        h,
        match &a.letter {
            Some(l) => format!(", letter {} dough", l.to_uppercase()),
            None if a.dumpling => ", the dumpling scene".into(),
            None => String::new(),
        }
    );
    let report = serve(&mut cell, &names, &opts)?;
    eprintln!(
        "cell: {} requests answered, {} frames published; {}",
        report.requests,
        report.frames,
        if report.stopped_by_request { "stopped on request" } else { "stopped by a signal" }
    );
    Ok(())
}
