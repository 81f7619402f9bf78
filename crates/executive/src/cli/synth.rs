//! `robocook synth --tool T --out DIR`: a policy's synthetic data, rolled out with the tools' dynamics models
//! ([`crate::synth`] says what a shard holds and how a run resumes).
use super::args::Units;
use crate::synth::{SynthSettings, plan, synthesize};
use anyhow::{Result, bail};
use clap::Args;
use robocook_core::ToolKind;
use robocook_planner::model::ModelRuntime;
use std::path::PathBuf;

/// `robocook synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The tool: one of the nine with a dynamics model.
    #[arg(long)]
    tool: String,
    /// The folder of the shards (created; an existing one is resumed).
    #[arg(long)]
    out: PathBuf,
    /// Sequences in all (the reference: 128 per start).
    #[arg(long, default_value_t = 640)]
    sequences: usize,
    /// The tool's actions per sequence.
    #[arg(long, default_value_t = 2)]
    actions: usize,
    /// At most this many random actions of the other learned tools before the tool's (0: from the starts as they
    /// are).
    #[arg(long, default_value_t = 0)]
    prefix_max: usize,
    /// Start clouds: `.npy` files of (300, 3) or (N, 300, 3) float32, world frame, m (comma-separated). Default: the
    /// real letters' initial doughs.
    #[arg(long, value_delimiter = ',')]
    starts: Vec<PathBuf>,
    /// Sequences per shard (the unit a run resumes by).
    #[arg(long, default_value_t = 64)]
    shard: usize,
    /// The dynamics models.
    #[arg(long, default_value = "models/dynamics")]
    models: PathBuf,
    /// Seed of every draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How the cell places the actions (a TOML file of `crates/sim/cells/default.toml`'s keys).
    #[arg(long)]
    cell_config: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    units: Units,
}

/// Runs the subcommand.
pub fn run(a: SynthArgs, runtime: Option<&dyn ModelRuntime>) -> Result<()> {
    if let Some(code) = a.units.on_ray()? {
        std::process::exit(code);
    }
    let tool = ToolKind::from_name(&a.tool)?;
    if crate::collect::reference_counts(tool).is_none() {
        bail!("--tool {}: synthetic data is for the nine tools with a dynamics model", tool.name());
    }
    let settings = SynthSettings {
        sequences: a.sequences,
        shard: a.shard,
        actions: a.actions,
        prefix_max: a.prefix_max,
        starts: a.starts.clone(),
        seed: a.seed,
        cell: robocook_sim::cell::CellConfig::load_or_default(a.cell_config.as_deref())?,
        ..SynthSettings::new(tool)
    };
    // every check that needs no model before libtorch is loaded
    crate::synth::load_starts(&settings.starts)?;
    if crate::synth::card_sha256(&a.models, tool)?.is_none() {
        bail!("no dynamics model of {} in {} ({}.json)", tool.name(), a.models.display(), tool.name());
    }
    if a.units.plan {
        println!("{}", serde_json::json!({ "units": plan(&a.out, &settings, &a.models)? }));
        return Ok(());
    }
    let runtime = super::args::model_runtime(runtime, "synth")?;
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "synthesising {} {{bar:40}} {{pos}}/{{len}} sequences, {{elapsed}} ({{eta}} left)",
            tool.name()
        ))
        .expect("valid template"),
    );
    let started = std::time::Instant::now();
    let done = synthesize(&a.out, &settings, runtime, &a.models, a.units.only().as_deref(), &bar);
    bar.finish_and_clear();
    let done = done?;
    let seconds = started.elapsed().as_secs_f64();
    if a.json {
        let mut v = serde_json::to_value(&done)?;
        v["tool"] = tool.name().into();
        v["out"] = serde_json::to_value(&a.out)?;
        v["seconds"] = seconds.into();
        println!("{v}");
    } else {
        println!(
            "synth {}: {} shards written ({} already there), {} sequences of {} actions, {} actions redrawn; tool \
             motions {:.1} s, rollouts {:.1} s, {seconds:.1} s in all, in {}",
            tool.name(),
            done.shards_written,
            done.shards_kept,
            done.sequences,
            settings.actions,
            done.redrawn,
            done.motion_s,
            done.rollout_s,
            a.out.display()
        );
    }
    Ok(())
}
