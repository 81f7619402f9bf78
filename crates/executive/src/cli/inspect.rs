//! `robocook inspect RUN.mcap`: what a recording holds.
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// `robocook inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The recording (`robocook run ... --record FILE`).
    file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: InspectArgs) -> Result<()> {
    let run = robocook_record::read_run(&a.file).with_context(|| format!("reading {}", a.file.display()))?;
    let end = run.transitions.last().and_then(|t| t["to"].as_str()).unwrap_or("(no transitions)").to_string();
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "file": a.file, "messages": run.counts, "transitions": run.transitions, "actions": run.actions,
                "end": end, "last_particles": run.last_particles().len(), "particle_clouds": run.particles.len(), "cut_short": run.cut_short,
                "true_particle_clouds": run.true_particles.len(), "collect_frames": phases(&run),
            })
        );
        return Ok(());
    }
    println!("{}", a.file.display());
    for (topic, n) in &run.counts {
        println!("  {topic:<24} {n:>6} messages");
    }
    if !run.marks.is_empty() {
        let p = phases(&run);
        let list: Vec<String> = p.iter().map(|(k, n)| format!("{n} {k}")).collect();
        println!(
            "  a collection episode ({} actions): frames {}; {} clouds of the simulator's particles",
            run.actions.len(),
            list.join(", "),
            run.true_particles.len()
        );
    }
    println!("  transitions:");
    for t in &run.transitions {
        let failure = t["failure"].as_str().map(|f| format!(": {f}")).unwrap_or_default();
        println!(
            "    [{:7.1} s] {:>17} -> {}{failure}",
            t["t_s"].as_f64().unwrap_or(0.0),
            t["event"].as_str().unwrap_or("?"),
            t["to"].as_str().unwrap_or("?")
        );
    }
    for a in &run.actions {
        println!("  action: {} {}", a["tool"].as_str().unwrap_or("?"), a["params"]);
    }
    println!(
        "  ended: {end}; {} particle clouds, the last of {} particles",
        run.particles.len(),
        run.last_particles().len()
    );
    if let Some(why) = &run.cut_short {
        println!("  the file was cut short (the run did not close it): {why}; everything before is above");
    }
    Ok(())
}

/// A collection episode's frames by phase (`robocook collect`).
fn phases(run: &robocook_record::Run) -> std::collections::BTreeMap<String, usize> {
    let mut out = std::collections::BTreeMap::new();
    for m in &run.marks {
        *out.entry(m["phase"].as_str().unwrap_or("?").to_string()).or_default() += 1;
    }
    out
}
