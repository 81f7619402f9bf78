//! `robocook collect --tool T --episodes N --out DIR`: interaction data for a tool's dynamics model
//! ([`crate::collect`] says what an episode holds and how a collection resumes).
use super::args::{SimScene, Units, parse_size};
use crate::collect::{Settings, collect, collection_bytes, default_frame_step, plan, reference_counts};
use anyhow::{Result, bail};
use clap::Args;
use robocook_core::ToolKind;
use std::path::PathBuf;

/// `robocook collect`.
#[derive(Args, Debug)]
pub struct CollectArgs {
    /// The tool: one of the nine with a dynamics model (gripper_asym, gripper_sym_rod, gripper_sym_plane,
    /// press_square, press_circle, punch_square, punch_circle, roller_large, roller_small).
    #[arg(long)]
    tool: String,
    /// Episodes. Default: the reference's, 60 for grippers, 90 for presses and punches, 80 for rollers.
    #[arg(long)]
    episodes: Option<usize>,
    /// Actions per episode. Default: the reference's, 5 for grippers, 3 for the others.
    #[arg(long)]
    sequences: Option<usize>,
    /// The folder of the episodes (created; an existing one is resumed).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    sim: SimScene,
    /// Size of the camera images, WIDTHxHEIGHT.
    #[arg(long, default_value = "320x180", value_parser = parse_size)]
    camera_size: (u32, u32),
    /// During an action a frame is recorded each time the held tool (the mean of its particles) has moved this far
    /// since the last one, m. Default: 0.0035 for grippers, 0.0015 for presses and punches, 0.0045 for rollers
    /// (about 30 frames an action at the real dough's scale; 20 for punches; the dataset takes 16 of them).
    #[arg(long)]
    frame_step_m: Option<f32>,
    /// Episodes simulated at once, each on its share of the cores.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    #[command(flatten)]
    units: Units,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: CollectArgs) -> Result<()> {
    if let Some(code) = a.units.on_ray()? {
        std::process::exit(code);
    }
    let tool = ToolKind::from_name(&a.tool)?;
    let Some((ref_episodes, ref_sequences)) = reference_counts(tool) else {
        bail!(
            "--tool {}: collection is for the nine tools with a dynamics model (grippers, presses, punches, rollers); \
             the {} is planned without one",
            tool.name(),
            tool.name()
        );
    };
    let settings = Settings {
        tool: tool.name().to_string(),
        episodes: a.episodes.unwrap_or(ref_episodes),
        sequences: a.sequences.unwrap_or(ref_sequences),
        material: a.sim.material.clone(),
        dx_m: a.sim.dx(),
        seed: a.sim.seed,
        camera_size: [a.camera_size.0, a.camera_size.1],
        frame_step_m: a.frame_step_m.unwrap_or(default_frame_step(tool)),
        cell: a.sim.cell_config()?,
    };
    if a.units.plan {
        println!("{}", serde_json::json!({ "units": plan(&a.out, &settings)? }));
        return Ok(());
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "collecting {} {{bar:40}} {{pos}}/{{len}} actions, {{elapsed}} ({{eta}} left) {{msg}}",
            tool.name()
        ))
        .expect("valid template"),
    );
    let started = std::time::Instant::now();
    let collected = collect(&a.out, &settings, a.jobs, a.units.only().as_deref(), &bar);
    bar.finish_and_clear();
    let (total, episodes, kept) = collected?;
    let bytes = collection_bytes(&a.out, settings.episodes);
    let seconds = started.elapsed().as_secs_f64();
    if a.json {
        let v = serde_json::json!({
            "tool": tool.name(), "out": a.out, "episodes_written": episodes, "episodes_kept": kept,
            "actions": total.actions, "frames": total.frames, "actions_redrawn": total.redrawn,
            "bytes": bytes, "seconds": seconds,
        });
        println!("{v}");
    } else {
        println!(
            "collect {}: {episodes} episodes written ({kept} already there), {} actions, {} frames ({} actions redrawn \
             out of the arm's reach), {:.1} MB in {}, {seconds:.1} s",
            tool.name(),
            total.actions,
            total.frames,
            total.redrawn,
            bytes as f64 / 1e6,
            a.out.display()
        );
    }
    Ok(())
}
