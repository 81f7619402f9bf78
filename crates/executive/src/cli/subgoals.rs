//! `robocook subgoals dumpling --runs N --out DIR`: the subgoal clouds of N scripted dumpling runs in the simulated
//! cell, the dough as perceived after each of the nine stages, laid out as the real data's
//! (`shared/data/robocook-real/dumpling/NNN_tool/surface_300.npy`). The learned planners' tool classifier trains
//! on them.
use super::run::{
    DriveOptions, DumplingConfig, Perceived, SimScene, drive, dumpling_cell, dumpling_focus, dumpling_perception,
};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use robocook_executive::state::State;
use robocook_planner::dumpling::{Dumpling, STAGES};
use std::path::{Path, PathBuf};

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
    #[arg(long, default_value = "640x360", value_parser = super::sim::parse_size)]
    camera_size: (u32, u32),
}

/// Runs the subcommand.
pub fn run(a: SubgoalsArgs) -> Result<()> {
    match a.task {
        SubgoalTask::Dumpling(d) => dumpling(d),
    }
}

/// The subgoal after each stage: the last perception after that stage's tool acted (after its scraps were
/// cleared, for the cutters), the start first. A stage the run never reached has none.
fn subgoals(perceived: &[Perceived]) -> Vec<(String, Option<&[nalgebra::Point3<f32>]>)> {
    let start = perceived.iter().find(|(e, _, _)| *e == "start").map(|(_, _, p)| p.as_slice());
    let mut out = vec![("000".to_string(), start)];
    for (k, tool) in STAGES.iter().enumerate() {
        let last = perceived.iter().rev().find(|(_, t, _)| *t == Some(*tool)).map(|(_, _, p)| p.as_slice());
        out.push((format!("{:03}_{}", k + 1, tool.name()), last));
    }
    out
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
        let mut cell = dumpling_cell(&sim, &config, a.camera_size)?;
        let mut planner = Dumpling::new(config.planner.clone());
        let options = DriveOptions {
            record: None,
            png: None,
            backdrop: &[],
            stages: &STAGES,
            json: true,
            perception: dumpling_perception(),
            focus: dumpling_focus(),
        };
        let driven = drive(&mut cell, &mut planner, &options)?;
        let end = match &driven.report.end {
            State::Failed { failure, .. } => {
                failed += 1;
                format!("failed in stage {}: {failure}", planner.stage().0 + 1)
            }
            s => s.name().to_string(),
        };
        let mut stages = Vec::new();
        for (name, points) in subgoals(&driven.perceived) {
            let Some(points) = points else { continue };
            let stage_dir = dir.join(&name);
            write_points(&stage_dir.join("surface_300.npy"), points)?;
            stages.push(name);
        }
        eprintln!("subgoals: run {} {end} after {:.0} s, {} subgoals", k + 1, driven.wall_s, stages.len());
        index.push(serde_json::json!({
            "run": format!("run_{k:03}"), "seed": seed, "end": end, "actions": driven.report.actions,
            "wall_s": driven.wall_s, "stages": stages,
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

fn write_points(path: &Path, points: &[nalgebra::Point3<f32>]) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    robocook_core::io::write_npy_points(path, points).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use robocook_core::ToolKind;

    #[test]
    fn each_stage_takes_its_last_perception_and_an_unreached_stage_has_none() {
        let p = |x: f32| vec![Point3::new(x, 0.0, 0.0)];
        let perceived = vec![
            ("start", None, p(0.0)),
            ("action_done", Some(ToolKind::CutterPlanar), p(1.0)),
            ("scraps_cleared", Some(ToolKind::CutterPlanar), p(2.0)),
            ("action_done", Some(ToolKind::GripperSymPlane), p(3.0)),
        ];
        let goals = subgoals(&perceived);
        assert_eq!(goals.len(), 10);
        assert_eq!(goals[0].0, "000");
        assert_eq!(goals[0].1.unwrap()[0].x, 0.0);
        assert_eq!(goals[1].0, "001_cutter_planar");
        assert_eq!(goals[1].1.unwrap()[0].x, 2.0, "after the scraps were cleared");
        assert_eq!(goals[2].1.unwrap()[0].x, 3.0);
        assert!(goals[3..].iter().all(|(_, p)| p.is_none()));
        assert_eq!(goals[9].0, "009_hook");
    }
}
