//! `robocook real-check`: the real-data check (`docs/real-check.md`, `crate::real_check`) with the simulated cell
//! or a dynamics model as the predictor.
use crate::real_check::{GnnPredictor, Row, SimPredictor, load, transitions};
use crate::render::{Layer, write_views};
use anyhow::{Context, Result};
use clap::Args;
use robocook_perception::PerceptionParams;
use robocook_planner::model::ModelRuntime;
use robocook_sim::Material;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `robocook real-check`.
#[derive(Args, Debug)]
pub struct RealCheckArgs {
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else the shipped assets/robocook-real).
    #[arg(long)]
    data: Option<PathBuf>,
    #[command(flatten)]
    sim: crate::tasks::SimScene,
    /// The letters to check (comma-separated, e.g. `R,O` or `B,K`): every transition of each, discovered from
    /// `letters/X/stages/` (the stage after `000`, then each next one). Default: every letter the data has.
    #[arg(long, value_delimiter = ',')]
    letters: Vec<String>,
    /// Only these transitions (comma-separated, e.g. `R1,O2`).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Write a picture per transition into this folder (`R1.png`, ...): the real dough points after the actions
    /// (grey), the simulated cell's prediction (orange), top and side views.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// What predicts the dough after the actions: `sim` (the simulated cell) or `gnn` (the tools' dynamics models in
    /// --models, the tool's motion from the simulated cell; transitions whose tool has no model are left out).
    #[arg(long, default_value = "sim", value_parser = ["sim", "gnn"])]
    predictor: String,
    /// The dynamics models for `--predictor gnn`.
    #[arg(long, default_value = "models/dynamics")]
    models: PathBuf,
}

/// Runs the subcommand.
pub fn run(a: RealCheckArgs, runtime: Option<&dyn ModelRuntime>) -> Result<()> {
    robocook_sim::cell::check_dx(a.sim.dx())?;
    let material = Material::named_or_file(&a.sim.material)?;
    let cell = a.sim.cell_config()?;
    let root = a.data.clone().unwrap_or_else(robocook_core::data::real_data_dir);
    let letters = (!a.letters.is_empty()).then_some(&a.letters[..]);
    let mut specs = transitions(&root, letters).context("--letters")?;
    let known: Vec<String> = specs.iter().map(|t| t.name.clone()).collect();
    if let Some(bad) = a.only.iter().find(|n| !known.contains(n)) {
        anyhow::bail!("--only: no transition '{bad}' (the transitions are {})", known.join(", "));
    }
    if !a.only.is_empty() {
        specs.retain(|t| a.only.contains(&t.name));
    }
    let t0 = Instant::now();
    // the reference's perception settings: the check reproduces the reference's figures on its captures
    let mut transitions = load(&root, &specs, &PerceptionParams::reference()).context("the real-data check")?;
    if let Some(dir) = &a.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let sim = SimPredictor { material: material.clone(), dx: a.sim.dx(), seed: a.sim.seed, cell };
    let gnn = a.predictor == "gnn";
    // `robocook` re-runs itself as `robocook-torch` here: no return unless it is that program
    let runtime = if gnn { Some(super::args::model_runtime(runtime, "real-check --predictor gnn")?) } else { None };
    if gnn {
        let before = transitions.len();
        transitions.retain(|t| a.models.join(format!("{}.json", t.tool.name())).is_file());
        if transitions.is_empty() {
            anyhow::bail!("--predictor gnn: no model card in {} for the transitions' tools", a.models.display());
        }
        if transitions.len() < before && !a.json {
            eprintln!(
                "{} of {before} transitions have a model for their tool in {}",
                transitions.len(),
                a.models.display()
            );
        }
    }
    let gnn_predictor = runtime.map(|runtime| GnnPredictor {
        runtime,
        models: a.models.clone(),
        sim: SimPredictor { material: material.clone(), dx: a.sim.dx(), seed: a.sim.seed, cell },
    });
    let mut png_error = None;
    let rows = crate::real_check::evaluate(&transitions, |t| {
        let t1 = Instant::now();
        let predicted = match &gnn_predictor {
            Some(model) => model.predict(t)?,
            None => sim.predict(t)?,
        };
        if !a.json {
            eprintln!(
                "{}: {} x {} simulated in {:.1} s",
                t.name,
                t.actions.len(),
                t.tool.name(),
                t1.elapsed().as_secs_f64()
            );
        }
        if let Some(dir) = &a.png {
            let layers = [
                Layer { points: &t.real, color: [150, 150, 150], label: "real dough points" },
                Layer { points: &predicted, color: [230, 120, 30], label: "predicted particles" },
            ];
            if let Err(e) = write_views(&dir.join(format!("{}.png", t.name)), &layers) {
                png_error.get_or_insert(e);
            }
        }
        Ok(predicted)
    })?;
    if let Some(e) = png_error {
        return Err(e.context("writing the pictures"));
    }
    let mean = |f: fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / rows.len().max(1) as f64;
    // the original GNN's mean over the transitions that have its prediction
    let gnn_mean = {
        let v: Vec<f64> = rows.iter().filter_map(|r| r.original_gnn_m).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    if a.json {
        let out = serde_json::json!({
            "predictor": a.predictor,
            "material": material.name,
            "dx_m": a.sim.dx(),
            "seed": a.sim.seed,
            "rows": rows,
            "mean": {
                "predictor_m": mean(|r| r.predictor_m),
                "no_change_m": mean(|r| r.no_change_m),
                "original_gnn_m": gnn_mean,
                "floor_m": mean(|r| r.floor_m),
            },
            "seconds": t0.elapsed().as_secs_f64(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "real-data check, material {} at {} mm cells (mean distance from the real dough points to the nearest \
         predicted particle, mm; lower is better)",
        material.name,
        a.sim.dx() * 1e3
    );
    let label = if gnn { "our GNN" } else { "simulated cell" };
    println!("| transition | {label} | no-change guess | original GNN | floor | change between captures (CD) |");
    println!("|---|---|---|---|---|---|");
    let mm = |v: f64| format!("{:.2}", v * 1e3);
    for r in &rows {
        // the original GNN of a later transition started from its own predicted stage, not the capture
        let gnn = match r.original_gnn_m {
            Some(v) if r.first => mm(v),
            Some(v) => format!("({})", mm(v)),
            None => "-".into(),
        };
        println!(
            "| {} | {} | {} | {} | {} | {} |",
            r.transition,
            mm(r.predictor_m),
            mm(r.no_change_m),
            gnn,
            mm(r.floor_m),
            mm(r.capture_change_chamfer_m)
        );
    }
    println!(
        "| mean | {} | {} | {} | {} | |",
        mm(mean(|r| r.predictor_m)),
        mm(mean(|r| r.no_change_m)),
        gnn_mean.map_or("-".into(), mm),
        mm(mean(|r| r.floor_m))
    );
    println!(
        "(in brackets: the original GNN started a later transition from its own prediction; -: none shipped; {:.0} s)",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
