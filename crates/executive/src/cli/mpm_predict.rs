//! `robocook mpm-predict EPISODE.mcap... --out DIR [--youngs-scale 2] [--yield-scale 2]`: the simulator as a
//! predictor of collected actions, for the dynamics models' accuracy table (the "MPM with a mis-identified material"
//! row). For each action of each episode it starts from the dough as perceived at the action's first keyframe (what
//! the GNN starts from: `dataset::episode_samples`), fills that surface with MPM particles of the material with its
//! Young's modulus and yield stress scaled, runs the recorded action, and takes 300 particles on the result's surface
//! as the real-data check does (`real_check::surface_particles`). Writes `DIR/episode_NNNN.npy` (through a `.partial`
//! file, renamed once whole), (A, 300, 3) float32, one prediction an action in order; an action the simulated arm
//! cannot replay is NaN, and said so.
use crate::real_check::{replay_cell, surface_particles};
use anyhow::{Context, Result};
use clap::Args;
use robocook_perception::PerceptionParams;
use robocook_record::episode_samples;
use robocook_sim::Material;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `robocook mpm-predict`.
#[derive(Args, Debug)]
pub struct MpmPredictArgs {
    /// Episodes of `robocook collect`.
    #[arg(required = true)]
    episodes: Vec<PathBuf>,
    /// Where the predictions go (`episode_NNNN.npy`, named as the episode).
    #[arg(long)]
    out: PathBuf,
    /// Young's modulus of the simulated material times this.
    #[arg(long, default_value_t = 1.0)]
    youngs_scale: f32,
    /// Yield stress of the simulated material times this.
    #[arg(long, default_value_t = 1.0)]
    yield_scale: f32,
    #[command(flatten)]
    sim: super::args::SimScene,
    /// Print one JSON line per episode instead of progress lines.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: MpmPredictArgs) -> Result<()> {
    robocook_sim::cell::check_dx(a.sim.dx())?;
    for (what, v) in [("--youngs-scale", a.youngs_scale), ("--yield-scale", a.yield_scale)] {
        if !(v > 0.0 && v.is_finite()) {
            anyhow::bail!("{what} must be a positive number, got {v}");
        }
    }
    let mut material = Material::named_or_file(&a.sim.material)?;
    let cell = a.sim.cell_config()?;
    material.youngs_modulus *= a.youngs_scale;
    material.yield_stress *= a.yield_scale;
    material.name = format!("{} (E x{}, yield x{})", material.name, a.youngs_scale, a.yield_scale);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let params = PerceptionParams::reference(); // as the reference perceived its episodes
    for path in &a.episodes {
        let t0 = Instant::now();
        let samples = episode_samples(path, 16, &params).with_context(|| format!("reading {}", path.display()))?;
        let mut values = Vec::with_capacity(samples.len() * 900);
        let mut failed = Vec::new();
        for s in &samples {
            let predicted = (|| -> Result<Vec<nalgebra::Point3<f32>>> {
                let cloud: Vec<_> = s.particles[0].iter().map(|p| p.coords).collect();
                let dough = robocook_sim::scene::dough_from_surface(material.clone(), a.sim.dx(), a.sim.seed, &cloud)?;
                let mut cell = replay_cell(dough, s.action.tool, a.sim.seed, cell)?;
                cell.act(&s.action.params, |_, _| ())?;
                surface_particles(cell.dough().positions(), 300, a.sim.seed).map_err(anyhow::Error::msg)
            })();
            match predicted {
                Ok(p) => values.extend(p.iter().flat_map(|q| [q.x, q.y, q.z])),
                Err(e) => {
                    failed.push((s.sequence, format!("{e:#}")));
                    values.extend(std::iter::repeat_n(f32::NAN, 900));
                }
            }
        }
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "episode".into());
        let out = a.out.join(format!("{name}.npy"));
        // through a .partial, so that a file under its own name is whole (scripts/train_dynamics.sh skips those)
        let partial = out.with_extension("npy.partial");
        robocook_core::io::write_npy_f32(&partial, &[samples.len(), 300, 3], &values)?;
        std::fs::rename(&partial, &out)
            .with_context(|| format!("moving {} to {}", partial.display(), out.display()))?;
        if a.json {
            let failed: Vec<_> = failed.iter().map(|(k, e)| serde_json::json!({"action": k, "error": e})).collect();
            println!(
                "{}",
                serde_json::json!({"episode": path, "out": out, "actions": samples.len(), "failed": failed,
                                   "seconds": t0.elapsed().as_secs_f64(), "material": material.name})
            );
        } else {
            eprintln!(
                "{}: {} actions with {} in {:.1} s -> {}",
                path.display(),
                samples.len(),
                material.name,
                t0.elapsed().as_secs_f64(),
                out.display()
            );
            for (k, e) in &failed {
                eprintln!("  action {k}: not replayed ({e}); its prediction is NaN");
            }
        }
    }
    Ok(())
}
