//! Argument groups several subcommands share: the simulated scene ([`SimScene`]), the camera size and output format
//! ([`Report`]), a letter of the real data ([`LetterScene`]); and [`model_runtime`], which hands a command the
//! learned models' runtime or re-runs it as `robocook-torch`.
use anyhow::{Result, bail};
use clap::Args;
use robocook_planner::model::ModelRuntime;
use std::path::PathBuf;

pub use crate::tasks::SimScene;

/// The camera size and the output format (`sim`, `run`).
#[derive(Args, Debug)]
pub struct Report {
    /// Size of the camera images, WIDTHxHEIGHT (the real cell's D415s: 1280x720).
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    pub camera_size: (u32, u32),
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `WIDTHxHEIGHT` as a camera size, each side in `robocook_sim::cell::CAMERA_SIDE_RANGE`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("expected WIDTHxHEIGHT, e.g. 640x360, got '{s}'");
    let (w, h) = s.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    let sides = robocook_sim::cell::CAMERA_SIDE_RANGE;
    if !sides.contains(&w) || !sides.contains(&h) {
        return Err(format!("camera size {w}x{h}: each side must be {} to {} pixels", sides.start(), sides.end()));
    }
    Ok((w, h))
}

/// A letter of the real data (`run letter X`, `cell serve --letter X`).
#[derive(Args, Debug, Clone)]
pub struct LetterScene {
    /// The letter: R, O, B, C or K.
    pub letter: String,
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else the shipped assets/robocook-real).
    #[arg(long)]
    pub data: Option<PathBuf>,
}

impl LetterScene {
    /// The letter, checked.
    pub fn letter(&self) -> Result<crate::tasks::letter::Letter> {
        crate::tasks::letter::Letter::new(&self.letter, self.data.as_deref())
    }
}

/// The program that runs learned models: `robocook-torch`, the same command line with libtorch's runtime.
pub const TORCH_PROGRAM: &str = "robocook-torch";

/// The learned models' runtime for a command that needs one (`what`, for the error): the one this program was given
/// (`robocook-torch`), or, in `robocook`, which links no libtorch so that every other command starts at once, the
/// same command re-run as [`TORCH_PROGRAM`] from beside this program's file. On Unix that replaces this process and
/// does not return; elsewhere it waits for the other program and exits with its status.
pub fn model_runtime<'a>(runtime: Option<&'a dyn ModelRuntime>, what: &str) -> Result<&'a dyn ModelRuntime> {
    if let Some(runtime) = runtime {
        return Ok(runtime);
    }
    let exe = std::env::current_exe()?;
    let torch = exe.with_file_name(format!("{TORCH_PROGRAM}{}", std::env::consts::EXE_SUFFIX));
    if !torch.is_file() {
        bail!(
            "{what} runs a learned model through libtorch, in the program {TORCH_PROGRAM}, which is not beside {} \
             (build it: cargo build --release -p robocook-models)",
            exe.display()
        );
    }
    let mut command = std::process::Command::new(&torch);
    command.args(std::env::args_os().skip(1));
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let error = command.exec();
        bail!("running {}: {error}", torch.display())
    }
    #[cfg(not(unix))]
    {
        let status = command.status().map_err(|e| anyhow::anyhow!("running {}: {e}", torch.display()))?;
        std::process::exit(status.code().unwrap_or(1))
    }
}

/// A long job run a unit at a time (an episode, a shard, an evaluation's run): what the Ray driver (`python -m robocook.cluster`, which
/// `--ray` starts) asks of each task.
#[derive(Args, Debug, Clone)]
pub struct Units {
    /// Check the settings (writing the output's settings file for a new one), print the units still to do as one
    /// JSON object (`{"units": [...]}`) and exit.
    #[arg(long, conflicts_with = "only")]
    pub plan: bool,
    /// Run only these units (comma-separated numbers: episodes of a collection, shards of a synthesis, runs of an
    /// evaluation), each one written whole or not at all, as the whole job would write it.
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub only: Option<Vec<usize>>,
    /// Run the units as Ray tasks on the cluster at ADDRESS (`auto`: the one this machine has joined; e.g.
    /// 127.0.0.1:6379), through `python -m robocook.cluster` (the Python package with its `ray` extra, in the
    /// `python3` on the PATH or $ROBOCOOK_PYTHON); the outputs are the same as without it (docs/cluster.md).
    #[arg(long, value_name = "ADDRESS", conflicts_with_all = ["plan", "only"])]
    pub ray: Option<String>,
}

impl Units {
    /// The units asked for, sorted and each once.
    pub fn only(&self) -> Option<Vec<usize>> {
        self.only.clone().map(|mut o| {
            o.sort_unstable();
            o.dedup();
            o
        })
    }

    /// With `--ray`: runs this command line's job on the cluster through the Python driver and returns its exit
    /// status (this command line without `--ray ADDRESS` is what each task runs a unit of); `None` without `--ray`.
    pub fn on_ray(&self) -> Result<Option<i32>> {
        let Some(address) = &self.ray else { return Ok(None) };
        let exe = std::env::current_exe()?;
        // this command line, `--ray ADDRESS` or `--ray=ADDRESS` taken out
        let mut rest = Vec::new();
        let mut args = std::env::args_os().skip(1);
        while let Some(a) = args.next() {
            if a == "--ray" {
                args.next();
            } else if !a.to_string_lossy().starts_with("--ray=") {
                rest.push(a);
            }
        }
        let python = std::env::var_os("ROBOCOOK_PYTHON").unwrap_or_else(|| "python3".into());
        let status = std::process::Command::new(&python)
            .args(["-m", "robocook.cluster", "--address", address, "--bin"])
            .arg(&exe)
            .arg("--")
            .args(rest)
            .status()
            .map_err(|e| anyhow::anyhow!("--ray: running {} -m robocook.cluster: {e}", python.to_string_lossy()))?;
        Ok(Some(status.code().unwrap_or(1)))
    }
}
