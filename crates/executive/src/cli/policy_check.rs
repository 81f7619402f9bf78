//! `robocook policy-check --tool T --data SYNTH_DIR`: the tool's policy against CEM through its GNN on the held-out
//! synthetic pairs ([`crate::policy_check`]).
use crate::policy_check::{check, held_out_pairs};
use anyhow::{Result, bail};
use clap::Args;
use robocook_core::ToolKind;
use robocook_planner::cem::CemSettings;
use robocook_planner::model::ModelRuntime;
use robocook_planner::motion::KinematicMotion;
use std::path::PathBuf;

/// `robocook policy-check`.
#[derive(Args, Debug)]
pub struct PolicyCheckArgs {
    /// The tool: one of the nine with a dynamics model.
    #[arg(long)]
    tool: String,
    /// The synthetic data (`robocook synth`'s folder) whose held-out pairs are checked.
    #[arg(long)]
    data: PathBuf,
    /// Pairs at most.
    #[arg(long, default_value_t = 20)]
    pairs: usize,
    /// The policies.
    #[arg(long, default_value = "models/policy")]
    policies: PathBuf,
    /// The dynamics models.
    #[arg(long, default_value = "models/dynamics")]
    models: PathBuf,
    /// How the cell places the actions (a TOML file of `crates/sim/cells/default.toml`'s keys).
    #[arg(long)]
    cell_config: Option<PathBuf>,
    /// How many of the policy's likeliest actions the GNN weighs (the learned planner's `--proposals`), one or more
    /// comma-separated: each is checked, the first is the one the JSON's top-level figures are of.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    proposals: Vec<usize>,
    /// Print one JSON object (every pair's row and the means).
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: PolicyCheckArgs, runtime: Option<&dyn ModelRuntime>) -> Result<()> {
    let tool = ToolKind::from_name(&a.tool)?;
    if crate::collect::reference_counts(tool).is_none() {
        bail!("--tool {}: policies are for the nine tools with a dynamics model", tool.name());
    }
    if a.pairs == 0 {
        bail!("--pairs: at least one");
    }
    if a.proposals.is_empty() || a.proposals.contains(&0) {
        bail!("--proposals: one or more counts, each at least 1");
    }
    let config = robocook_sim::cell::CellConfig::load_or_default(a.cell_config.as_deref())?;
    let pairs = held_out_pairs(&a.data, tool, a.pairs)?;
    if pairs.is_empty() {
        bail!("{}: no held-out pairs (sequences ending in 9 whose action moved the dough)", a.data.display());
    }
    let runtime = super::args::model_runtime(runtime, "policy-check")?;
    let policy = runtime.policy(&a.policies, tool)?;
    let model = runtime.dynamics(&a.models, tool)?;
    let mut motion = KinematicMotion::new(config);
    let bar = indicatif::ProgressBar::new(pairs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "policy-check {} {{bar:40}} {{pos}}/{{len}} pairs, {{elapsed}} ({{eta}} left)",
            tool.name()
        ))
        .expect("valid template"),
    );
    let rows =
        check(policy.as_ref(), model.as_ref(), &mut motion, &pairs, &CemSettings::default(), &a.proposals, |_| {
            bar.inc(1)
        });
    bar.finish_and_clear();
    let rows = rows?;
    let n = rows.len() as f64;
    let mean = |f: &dyn Fn(&crate::policy_check::PairRow) -> f64| rows.iter().map(f).sum::<f64>() / n;
    let (no_change, pol, cem) = (mean(&|r| r.no_change_m), mean(&|r| r.policy_m), mean(&|r| r.cem_m));
    let (pol_s, cem_s) = (mean(&|r| r.policy_s), mean(&|r| r.cem_s));
    let by: Vec<serde_json::Value> = a
        .proposals
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let (m, s) = (mean(&|r| r.by_proposals[i].1), mean(&|r| r.by_proposals[i].2));
            serde_json::json!({"proposals": k, "policy_m": m, "policy_s": s, "policy_over_cem": m / cem, "speed_up": cem_s / s})
        })
        .collect();
    if a.json {
        let v = serde_json::json!({
            "tool": tool.name(), "pairs": rows.len(), "no_change_m": no_change, "policy_m": pol, "cem_m": cem,
            "proposals": a.proposals[0], "policy_over_cem": pol / cem, "policy_s": pol_s, "cem_s": cem_s,
            "speed_up": cem_s / pol_s, "by_proposals": by, "rows": rows,
        });
        println!("{v}");
    } else {
        println!("{} on {} held-out pairs of {}:", tool.name(), rows.len(), a.data.display());
        println!("| planner | Chamfer to the target, mm | decision time, ms |");
        println!("|---|---|---|");
        println!("| no change | {:.2} | |", no_change * 1e3);
        for b in &by {
            let (m, s) = (b["policy_m"].as_f64().unwrap_or(f64::NAN), b["policy_s"].as_f64().unwrap_or(f64::NAN));
            println!(
                "| policy, best of {} by the GNN | {:.2} ({:.2} x CEM's) | {:.1} |",
                b["proposals"],
                m * 1e3,
                m / cem,
                s * 1e3
            );
        }
        println!("| CEM+GNN | {:.2} | {:.0} (x{:.0} the policy's) |", cem * 1e3, cem_s * 1e3, cem_s / pol_s);
    }
    Ok(())
}
