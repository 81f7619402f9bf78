//! `robocook eval letters`: the letters with each planner over seeds, resumable, and the paper's table made from the
//! runs ([`crate::eval`]).
use super::args::{SimScene, Units, parse_size};
use super::run::{Actions, PlanModels, ToolSource, learned_planner};
use crate::drive::Outputs;
use crate::eval::{
    EvalDir, EvalSettings, FORMAT, RunRow, parse_letters, parse_planners, parse_seeds, recognise,
    recognise_by_silhouette, write_outputs,
};
use crate::tasks::letter::{self, Letter};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// `robocook eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(subcommand)]
    what: EvalTask,
}

#[derive(Subcommand, Debug)]
enum EvalTask {
    /// The letters table: each planner on each letter over seeds, in the simulated cell from the letter's real initial
    /// dough; written as table.md, table.csv, runs.json and letters.svg in --out, each run kept as it finishes so
    /// that a stopped evaluation resumes without redoing them.
    Letters(LettersArgs),
}

#[derive(Args, Debug)]
struct LettersArgs {
    /// The planners, comma-separated: learned (the tool classifier and the policies), cem-gnn (the classifier and
    /// CEM through each tool's GNN), lbfgs-gnn (the classifier and L-BFGS through each tool's GNN, RoboCraft's),
    /// replay (the real robot's recorded actions; R and O).
    #[arg(long, default_value = "learned,cem-gnn")]
    planners: String,
    /// The letters, comma-separated.
    #[arg(long, default_value = "R,O,B,C,K")]
    letters: String,
    /// Seeds per (planner, letter), one count for all (`3`) or per planner (`learned=3,cem-gnn=1`, one for a
    /// planner left out): the runs take --seed, --seed + 1, ...
    #[arg(long, default_value = "1")]
    seeds: String,
    /// The evaluation's folder (made if need be; one holding another evaluation's settings is refused).
    #[arg(long)]
    out: PathBuf,
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else the shipped assets/robocook-real).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Size of the camera images, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    camera_size: (u32, u32),
    #[command(flatten)]
    models: PlanModels,
    #[command(flatten)]
    sim: SimScene,
    /// The runs, numbered in the order the table lists them (planner, then letter, then seed), as units: `--plan`
    /// lists those not finished, `--only N,...` runs just those (without writing the table), `--ray` runs each as a
    /// Ray task.
    #[command(flatten)]
    units: Units,
}

/// Runs the subcommand.
pub fn run(a: EvalArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    match a.what {
        EvalTask::Letters(l) => letters(l, runtime),
    }
}

fn letters(a: LettersArgs, runtime: Option<&dyn robocook_planner::model::ModelRuntime>) -> Result<()> {
    if let Some(code) = a.units.on_ray()? {
        std::process::exit(code);
    }
    let planners = parse_planners(&a.planners)?;
    let names = parse_letters(&a.letters)?;
    let seeds = parse_seeds(&a.seeds, &planners)?;
    // every letter's target, read first: a run is recognised by the nearest of them
    let all: Vec<Letter> = letter::LETTERS.iter().map(|l| Letter::new(l, a.data.as_deref())).collect::<Result<_>>()?;
    let letters: Vec<&Letter> = names.iter().filter_map(|n| all.iter().find(|l| &l.name == n)).collect();
    let targets: Vec<(String, Vec<_>)> =
        all.iter().map(|l| Ok((l.name.clone(), l.target()?))).collect::<Result<_>>()?;
    let mut run_settings = a.models.settings();
    run_settings.extend([
        format!("data={}", a.data.as_ref().map_or("default".into(), |d| d.display().to_string())),
        format!("material={}", a.sim.material),
        format!("dx={}", a.sim.dx()),
        format!("first_seed={}", a.sim.seed),
        format!("cell_config={}", a.sim.cell_config.as_ref().map_or("default".into(), |c| c.display().to_string())),
        format!("camera_size={}x{}", a.camera_size.0, a.camera_size.1),
    ]);
    let settings = EvalSettings {
        format: FORMAT.into(),
        planners: planners.clone(),
        letters: names,
        seeds: seeds.clone(),
        run_settings,
    };
    let dir = EvalDir::open(&a.out, &settings)?;
    let total = letters.len() * seeds.iter().map(|&n| n as usize).sum::<usize>();
    // the runs in the table's order: planner, letter, seed
    let runs: Vec<(&String, &Letter, u32)> = planners
        .iter()
        .zip(&seeds)
        .flat_map(|(p, &n)| letters.iter().flat_map(move |l| (0..n).map(move |s| (p, *l, s))))
        .collect();
    if a.units.plan {
        let mut todo = Vec::new();
        for (k, (p, l, s)) in runs.iter().enumerate() {
            if dir.finished(p, &l.name, *s)?.is_none() {
                todo.push(k);
            }
        }
        println!("{}", serde_json::json!({ "units": todo }));
        return Ok(());
    }
    let only = a.units.only();
    if let Some(k) = only.as_ref().and_then(|o| o.iter().find(|&&k| k >= total)) {
        bail!("--only {k}: the evaluation has runs 0 to {}", total - 1);
    }
    let runtime = if planners.iter().any(|p| p != "replay") {
        Some(super::args::model_runtime(runtime, "eval letters with a planner through the GNNs")?)
    } else {
        None
    };
    let (mut rows, mut failed) = (Vec::new(), Vec::new());
    for (k, &(planner, l, s)) in runs.iter().enumerate() {
        if only.as_ref().is_some_and(|o| !o.contains(&k)) {
            continue;
        }
        let what = format!("[{}/{total}] {planner} {} seed {s}", k + 1, l.name);
        if let Some(mut row) = dir.finished(planner, &l.name, s)? {
            eprintln!("{what}: done before, kept");
            if row.recognised_by_silhouette.is_empty() {
                // kept before the second measure: measured on its final dough
                let last = dir.final_dough(planner, &l.name, s)?;
                row.recognised_by_silhouette = recognise_by_silhouette(&last, &targets)?;
            }
            rows.push(row);
            continue;
        }
        match one_run(&a, planner, l, s, runtime, &targets) {
            Ok((row, last)) => {
                eprintln!(
                    "{what}: Chamfer {:.4} -> {:.4} m, EMD {:.4} -> {:.4} m, {} actions, {:.2} s planning, \
                     {:.0} s wall, recognised as {}",
                    row.initial.chamfer_m,
                    row.last.chamfer_m,
                    row.initial.emd_m,
                    row.last.emd_m,
                    row.actions,
                    row.planning_s,
                    row.wall_s,
                    row.recognised_as
                );
                dir.save(&row, &last)?;
                rows.push(row);
            }
            Err(e) => {
                eprintln!("{what}: FAILED: {e:#}");
                failed.push(format!("{planner} {} seed {s}", l.name));
            }
        }
    }
    if only.is_none() {
        write_outputs(&dir, &settings, &rows, &targets)?;
        print!("{}", crate::eval::markdown(&rows, &settings));
        eprintln!("wrote {}/table.md, table.csv, runs.json and letters.svg", a.out.display());
    }
    if !failed.is_empty() {
        bail!(
            "{} of {total} runs failed and were not kept (run again to retry them): {}",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}

/// One run: its row and its final dough.
fn one_run(
    a: &LettersArgs,
    planner: &str,
    l: &Letter,
    seed: u32,
    runtime: Option<&dyn robocook_planner::model::ModelRuntime>,
    targets: &[(String, Vec<nalgebra::Point3<f32>>)],
) -> Result<(RunRow, Vec<nalgebra::Point3<f32>>)> {
    let sim = SimScene { seed: a.sim.seed + u64::from(seed), ..a.sim.clone() };
    let mut cell = l.cell(&sim, a.camera_size)?;
    let outputs = Outputs { record: None, png: None, json: true };
    let (run, decisions, planning_s) = match planner {
        "replay" => (letter::run(l, &mut cell, outputs)?, Vec::new(), 0.0),
        p => {
            let actions = match p {
                "learned" => Actions::Policies,
                "cem-gnn" => Actions::Cem,
                "lbfgs-gnn" => Actions::Lbfgs,
                other => bail!("no planner {other}"),
            };
            let mut learned = learned_planner(&a.models, actions, ToolSource::Classifier, l, &sim, runtime)?;
            let run = letter::run_with(l, &mut cell, &mut learned, 0, outputs)?;
            (run, learned.decisions().to_vec(), learned.planning_s())
        }
    };
    let mut tools: Vec<String> = Vec::new();
    for (_, tool, _) in run.driven.perceived.iter().filter(|(why, _, _)| *why == "action_done") {
        if let Some(t) = tool
            && !tools.iter().any(|x| x == t.name())
        {
            tools.push(t.name().into());
        }
    }
    let last = run.driven.report.last_particles.clone();
    let row = RunRow {
        planner: planner.into(),
        letter: l.name.clone(),
        seed,
        initial: run.initial,
        last: run.last,
        actions: run.driven.report.actions,
        tools,
        planning_s,
        wall_s: run.driven.wall_s,
        recognised_as: recognise(&last, targets).context("recognising the final dough")?,
        recognised_by_silhouette: recognise_by_silhouette(&last, targets).context("recognising the final dough")?,
        decisions: serde_json::to_value(&decisions)?,
    };
    Ok((row, last))
}
