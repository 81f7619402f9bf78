//! `robocook identify`: the dough's material estimated from the cell's observations of a few probe actions
//! ([`crate::identify`], [`robocook_sim::identify`]), written as a material TOML; `--check` holds it against the true
//! material on five held-out actions.
use crate::identify::{CheckRow, HELD_OUT, PROBES, check, material_toml, observe};
use anyhow::{Context, Result, bail};
use clap::Args;
use robocook_sim::Material;
use robocook_sim::identify::{IdentifyOptions, SearchSpace, identify};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `robocook identify`.
#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// The cell's material, unknown to the search (a shipped name: dough, play_doh, air_dry_clay, model_foam; or a
    /// TOML file): the simulated cell stands in for a real one.
    #[arg(long, default_value = "dough")]
    material: String,
    /// Where the search starts, and the density and table friction it keeps.
    #[arg(long, default_value = "dough")]
    prior: String,
    /// Probe actions made, 1 to 5 (a square press to half height, a rod pinch, a circle punch, a large roll, a plane
    /// grip, in that order).
    #[arg(long, default_value_t = 5)]
    probes: usize,
    /// The observed cell's grid spacing, m.
    #[arg(long, default_value_t = 0.004)]
    dx: f32,
    /// The candidates' grid spacing, m (coarser than the cell's: the search simulates every probe for each).
    #[arg(long, default_value_t = 0.006)]
    fit_dx: f32,
    /// Seed of the observed cell's particles and camera noise (the candidates take another).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Candidates simulated at most.
    #[arg(long, default_value_t = 120)]
    evaluations: usize,
    /// Wall time the search may take at most, s (the observations and the check come on top).
    #[arg(long, default_value_t = 480.0)]
    budget_s: f64,
    /// Write the identified material here (TOML, the keys of crates/sim/materials/*.toml).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also check the identified material on five held-out actions against the true material's predictions.
    #[arg(long)]
    check: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: IdentifyArgs) -> Result<()> {
    if !(1..=PROBES.len()).contains(&a.probes) {
        bail!("--probes {}: 1 to {}", a.probes, PROBES.len());
    }
    if !(a.budget_s > 0.0 && a.budget_s.is_finite()) {
        bail!("--budget-s {}: must be > 0", a.budget_s);
    }
    robocook_sim::cell::check_dx(a.dx)?;
    let options = IdentifyOptions {
        dx: a.fit_dx,
        seed: a.seed.wrapping_add(1),
        max_evaluations: a.evaluations,
        budget: Duration::from_secs_f64(a.budget_s),
        ..IdentifyOptions::default()
    };
    // refused before the probes are made and the search runs, not after
    options.validate()?;
    if let Some(dir) = a.out.as_deref().and_then(|o| o.parent()).filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        bail!("--out: the folder {} does not exist", dir.display());
    }
    let truth = Material::named_or_file(&a.material)?;
    let prior = Material::named_or_file(&a.prior)?;
    let t0 = Instant::now();
    let say = |line: String| {
        if !a.json {
            eprintln!("{line}");
        }
    };
    let mut observations = Vec::new();
    for &(tool, params) in &PROBES[..a.probes] {
        let o = observe(&truth, a.dx, a.seed, tool, params).with_context(|| format!("the probe {}", tool.name()))?;
        say(format!("probe {}: {} particles seen ({:.0} s)", tool.name(), o.seen.len(), t0.elapsed().as_secs_f64()));
        observations.push(o);
    }
    let bar = (!a.json).then(|| {
        let b = indicatif::ProgressBar::new(a.evaluations as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("identifying {bar:40} {pos}/{len} candidates, {elapsed} {msg}")
                .expect("valid template"),
        );
        b
    });
    let found = identify(&prior, &observations, &SearchSpace::default(), &options, |n, best| {
        if let Some(b) = &bar {
            b.set_position(n as u64);
            b.set_message(format!("best {:.2} mm", best * 1e3));
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let found = found?;
    if let Some(out) = &a.out {
        std::fs::write(out, material_toml(&found.material)).with_context(|| format!("writing {}", out.display()))?;
    }
    let rows: Vec<CheckRow> = if a.check {
        check(&found.material, &truth, &HELD_OUT, (a.dx, a.seed), (a.fit_dx, a.seed.wrapping_add(1)))
            .context("the held-out check")?
    } else {
        Vec::new()
    };
    let mean = |f: fn(&CheckRow) -> f64| rows.iter().map(f).sum::<f64>() / rows.len().max(1) as f64;
    let m = &found.material;
    if a.json {
        let v = serde_json::json!({
            "truth": truth.name, "prior": prior.name, "probes": a.probes,
            "identified": {
                "youngs_modulus": m.youngs_modulus, "yield_stress": m.yield_stress,
                "poisson_ratio": m.poisson_ratio, "tool_friction": m.tool_friction,
            },
            "truth_parameters": {
                "youngs_modulus": truth.youngs_modulus, "yield_stress": truth.yield_stress,
                "poisson_ratio": truth.poisson_ratio, "tool_friction": truth.tool_friction,
            },
            "score_m": found.score_m, "prior_score_m": found.prior_score_m, "evaluations": found.evaluations,
            "search_s": found.seconds, "seconds": t0.elapsed().as_secs_f64(),
            "check": rows,
            "check_mean": (!rows.is_empty()).then(|| serde_json::json!({
                "identified_m": mean(|r| r.identified_m), "truth_m": mean(|r| r.truth_m),
            })),
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "identified from {} probes of '{}' ({} candidates, {:.0} s): E {:.0} Pa, yield {:.0} Pa, Poisson {:.3}, tool \
         friction {:.2} (the truth: {:.0}, {:.0}, {:.3}, {:.2}); the probes seen {:.2} mm from it ({:.2} from the prior)",
        a.probes,
        truth.name,
        found.evaluations,
        found.seconds,
        m.youngs_modulus,
        m.yield_stress,
        m.poisson_ratio,
        m.tool_friction,
        truth.youngs_modulus,
        truth.yield_stress,
        truth.poisson_ratio,
        truth.tool_friction,
        found.score_m * 1e3,
        found.prior_score_m * 1e3
    );
    if !rows.is_empty() {
        println!("held-out actions: mean distance from what the cell saw to each material's prediction, mm");
        println!("| action | identified | true material | ratio |");
        println!("|---|---|---|---|");
        for r in &rows {
            let p: Vec<String> = r.params.iter().map(|v| format!("{v}")).collect();
            println!(
                "| {} [{}] | {:.2} | {:.2} | {:.3} |",
                r.tool,
                p.join(", "),
                r.identified_m * 1e3,
                r.truth_m * 1e3,
                r.identified_m / r.truth_m
            );
        }
        let (i, t) = (mean(|r| r.identified_m), mean(|r| r.truth_m));
        println!("| mean | {:.2} | {:.2} | {:.3} |", i * 1e3, t * 1e3, i / t);
    }
    if let Some(out) = &a.out {
        println!("written to {}", out.display());
    }
    println!("({:.0} s in all)", t0.elapsed().as_secs_f64());
    Ok(())
}
