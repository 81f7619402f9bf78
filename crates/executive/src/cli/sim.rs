//! `robocook sim press|pinch|roll`: the simulated dough under a tool, with pictures of before and after.
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use nalgebra::Point3;
use robocook_sim::{Material, scene};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `robocook sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(subcommand)]
    pub action: SimAction,
}

/// The simulated actions.
#[derive(Subcommand, Debug)]
pub enum SimAction {
    /// Press the real initial block (6 x 5.5 x 2.4 cm) with a flat 10 x 10 cm plate.
    Press(ActionArgs),
    /// Pinch the real initial block between two rods (radius 8 mm) closing along x, then open them.
    Pinch(ActionArgs),
    /// Roll the real initial block: a rolling pin (radius 1.5 cm) presses down at its -x end, then rolls 5 cm along x.
    Roll(ActionArgs),
}

/// Arguments of `robocook sim press` and `robocook sim pinch`.
#[derive(Args, Debug)]
pub struct ActionArgs {
    /// A shipped material (dough, play_doh, air_dry_clay, model_foam).
    #[arg(long, default_value = "dough")]
    pub material: String,
    /// A material file (TOML, the keys of crates/sim/materials/dough.toml), instead of --material.
    #[arg(long)]
    pub material_file: Option<PathBuf>,
    /// How far: a press or a roll goes down this fraction of the block's height, a pinch closes the rods to leave
    /// this fraction of its width between them (0 to 0.9).
    #[arg(long, default_value_t = 0.5)]
    pub depth: f32,
    /// Tool speed, m/s.
    #[arg(long, default_value_t = 0.05)]
    pub speed: f32,
    /// Grid spacing, m (two particles per cell along each axis).
    #[arg(long, default_value_t = 0.004)]
    pub dx: f32,
    /// Seed of the particle sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Picture of before (grey) and after (orange), top and side views, as PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// The final particles, (N, 3) float32 .npy.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: SimArgs) -> Result<()> {
    match a.action {
        SimAction::Press(p) => act(p, Kind::Press),
        SimAction::Pinch(p) => act(p, Kind::Pinch),
        SimAction::Roll(p) => act(p, Kind::Roll),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Press,
    Pinch,
    Roll,
}

fn act(a: ActionArgs, kind: Kind) -> Result<()> {
    if !(0.0..=0.9).contains(&a.depth) {
        bail!("--depth must be between 0 and 0.9, got {}", a.depth);
    }
    if !(a.speed > 0.0 && a.speed <= 1.0) {
        bail!("--speed must be in (0, 1] m/s, got {}", a.speed);
    }
    if !(a.dx >= 0.001 && a.dx <= 0.01) {
        bail!("--dx must be between 0.001 and 0.01 m, got {}", a.dx);
    }
    let material = match &a.material_file {
        Some(f) => Material::load(f)?,
        None => Material::builtin(&a.material)?,
    };
    let mut sim = scene::dough_block(material, a.dx, a.seed)?;
    let gap = 0.002;
    match kind {
        Kind::Press => sim.bodies.push(scene::press_plate(gap, a.speed)),
        Kind::Pinch => sim.bodies.extend(scene::rod_fingers(gap, a.speed)),
        Kind::Roll => {
            let mut pin = scene::roller(gap);
            pin.linear_velocity.z = -a.speed;
            sim.bodies.push(pin);
        }
    }
    let before: Vec<Point3<f32>> = sim.positions().iter().map(|p| Point3::from(*p)).collect();
    let (v0, h0) = (sim.volume(), top(&before));
    // how far the tool travels: down to the target height, or in to the target gap (each rod half the way)
    let (press_to, pinch_to) = (scene::BLOCK_SIZE[2] * (1.0 - a.depth), scene::BLOCK_SIZE[0] * a.depth);
    const ROLL: f32 = 0.05; // how far the pin rolls, m
    let travel = match kind {
        Kind::Press => gap + scene::BLOCK_SIZE[2] - press_to,
        Kind::Pinch => gap + (scene::BLOCK_SIZE[0] - pinch_to) / 2.0,
        Kind::Roll => gap + scene::BLOCK_SIZE[2] - press_to + ROLL,
    };
    const RELEASE: u64 = 100; // substeps opening the rods after a pinch
    let steps = (travel / (a.speed * sim.params.dt)).ceil() as u64 + if kind == Kind::Pinch { RELEASE } else { 0 };
    let bar = (!a.json).then(|| {
        let b = indicatif::ProgressBar::new(steps);
        b.set_style(
            indicatif::ProgressStyle::with_template("simulating {bar:40} {pos}/{len} substeps, {elapsed} ({eta} left)")
                .expect("template"),
        );
        b
    });
    let t = Instant::now();
    let mut n = 0u64;
    let each = |_: &robocook_sim::Mpm| {
        n += 1;
        if n.is_multiple_of(50)
            && let Some(b) = &bar
        {
            b.set_position(n);
        }
    };
    match kind {
        Kind::Press => scene::lower_to(&mut sim, press_to, each)?,
        Kind::Roll => {
            let mut each = each;
            scene::lower_to(&mut sim, press_to, &mut each)?;
            scene::roll_along(&mut sim, a.speed, ROLL, &mut each)?;
        }
        Kind::Pinch => scene::pinch(&mut sim, pinch_to, RELEASE as usize, each)?,
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let wall = t.elapsed().as_secs_f64();
    let after: Vec<Point3<f32>> = sim.positions().iter().map(|p| Point3::from(*p)).collect();
    let ext = |v: &[Point3<f32>], a: usize| {
        v.iter().map(|p| p[a]).fold(f32::MIN, f32::max) - v.iter().map(|p| p[a]).fold(f32::MAX, f32::min)
    };
    if let Some(png) = &a.png {
        let layers = [
            super::render::Layer { points: &before, color: [170, 170, 170] },
            super::render::Layer { points: &after, color: [214, 140, 40] },
        ];
        super::render::write_views(png, &layers)?;
    }
    if let Some(out) = &a.out {
        robocook_core::io::write_npy_points(out, &after).with_context(|| format!("writing {}", out.display()))?;
    }
    let (h1, vol) = (top(&after), sim.volume() / v0);
    let (w0, w1, d0, d1) = (ext(&before, 0), ext(&after, 0), ext(&before, 1), ext(&after, 1));
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "material": sim.material().name, "particles": after.len(), "substeps": n, "dt_s": sim.params.dt,
                "simulated_s": sim.time(), "wall_s": wall, "height_m": [h0, h1], "extent_x_m": [w0, w1],
                "extent_y_m": [d0, d1], "volume_ratio": vol,
            })
        );
    } else {
        println!(
            "{}: {} particles, {n} substeps of {:.2e} s ({:.2} s simulated) in {wall:.2} s\n\
             height {h0:.4} -> {h1:.4} m, extent {w0:.4} x {d0:.4} -> {w1:.4} x {d1:.4} m, volume x{vol:.4}",
            sim.material().name,
            after.len(),
            sim.params.dt,
            sim.time()
        );
    }
    Ok(())
}

fn top(p: &[Point3<f32>]) -> f32 {
    p.iter().map(|p| p.z).fold(f32::MIN, f32::max)
}
