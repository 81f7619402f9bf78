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
