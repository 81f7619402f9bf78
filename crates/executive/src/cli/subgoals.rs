//! `robocook subgoals dumpling --runs N --out DIR`: the subgoal clouds of N scripted dumpling runs in the simulated
//! cell, the dough as perceived after each of the nine stages, laid out as the real data's
//! (`assets/robocook-real/dumpling/NNN_tool/surface_300.npy`). The learned planners' tool classifier trains
//! on them.
use super::args::{SimScene, parse_size};
use crate::tasks::dumpling::{self, DumplingConfig};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// `robocook subgoals`.
#[derive(Args, Debug)]
pub struct SubgoalsArgs {
    #[command(subcommand)]
    task: SubgoalTask,
}

#[derive(Subcommand, Debug)]
enum SubgoalTask {
    /// The dumpling's nine stages, scripted (`robocook run dumpling`), once per seed.
    Dumpling(DumplingSubgoals),
}

#[derive(Args, Debug)]
struct DumplingSubgoals {
    /// How many runs: seeds --seed, --seed + 1, ...
    #[arg(long, default_value_t = 1)]
    runs: u64,
    /// The folder to write into: `run_KKK/NNN_tool/surface_300.npy` (000 the start) and `subgoals.json`.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    sim: SimScene,
    /// The settings (TOML, as `robocook run dumpling --config`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Size of the camera images, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    camera_size: (u32, u32),
}

/// Runs the subcommand.
pub fn run(a: SubgoalsArgs) -> Result<()> {
    match a.task {
        SubgoalTask::Dumpling(d) => dumpling(d),
    }
}

fn dumpling(a: DumplingSubgoals) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs: at least one run");
    }
    let config = DumplingConfig::load(a.config.as_deref())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut index = Vec::new();
    let mut failed = 0;
    for k in 0..a.runs {
        let seed = a.sim.seed + k;
        let sim = SimScene { seed, ..a.sim.clone() };
        let dir = a.out.join(format!("run_{k:03}"));
        eprintln!("subgoals: run {}/{} (seed {seed}) into {}", k + 1, a.runs, dir.display());
        let mut cell = dumpling::cell(&sim, &config, a.camera_size)?;
        let run = dumpling::record_subgoals(&config, &mut cell, &dir)?;
        failed += run.failed as usize;
        let (end, stages) = (&run.end, &run.stages);
        eprintln!("subgoals: run {} {end} after {:.0} s, {} subgoals", k + 1, run.wall_s, stages.len());
        index.push(serde_json::json!({
            "run": format!("run_{k:03}"), "seed": seed, "end": end, "actions": run.actions,
            "wall_s": run.wall_s, "stages": stages,
        }));
    }
    let path = a.out.join("subgoals.json");
    let json = serde_json::json!({"task": "dumpling", "dx": config.scene.dx(&a.sim), "material": a.sim.material, "runs": index});
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("{} runs, {} failed; the subgoals in {}", a.runs, failed, a.out.display());
    if failed > 0 {
        bail!("{failed} of {} runs failed (their subgoals up to the failure are written)", a.runs);
    }
    Ok(())
}
