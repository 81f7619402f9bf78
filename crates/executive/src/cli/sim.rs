//! `robocook sim press|pinch|roll`: the simulated dough under a tool, with pictures of before and after.
use super::args::{Report, SimScene};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use nalgebra::Point3;
use robocook_sim::camera::{DepthSensor, Rig, View};
use robocook_sim::{Material, scene};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `robocook sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(subcommand)]
    pub(crate) action: SimAction,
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
    /// The whole cell: the Panda fetches TOOL from the rack, acts on the real initial block with it through the
    /// inverse kinematics (so far the grippers {r, theta, d}, presses and punches {x, y, z(, theta)}, rollers
    /// {x, y, z, theta}, the knife, the circle cutter and the pusher {x, y}), and puts it back.
    Act(ActArgs),
    /// Perturb the real initial block as RoboCook's robustness experiments do (fold it in two, drop a piece on it,
    /// replace it by a random blob) and let it come to rest.
    Perturb(PerturbArgs),
}

/// Arguments of `robocook sim perturb`.
#[derive(Args, Debug)]
pub struct PerturbArgs {
    /// fold, add_piece or blob.
    pub kind: String,
    #[command(flatten)]
    pub(crate) sim: crate::tasks::SimScene,
    /// Picture of the dough before (grey) and after (orange), top and side views, as PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// The particles after, (N, 3) float32 .npy.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `robocook sim act`.
#[derive(Args, Debug)]
pub struct ActArgs {
    /// The tool (a gripper, press, punch, roller, the knife, the circle cutter, the pusher, a spatula or the hook:
    /// gripper_asym, gripper_sym_rod, gripper_sym_plane, press_square, press_circle, punch_square, punch_circle,
    /// roller_large, roller_small, cutter_planar, cutter_circular, pusher, spatula_small, spatula_large, hook).
    pub tool: String,
    /// The action's parameters, comma-separated: r,theta,d for grippers (m, rad, m: the reference's placement of the
    /// gripper's centre and closing direction, d the final distance of the finger frames); x,y,z for presses and the
    /// circle punch, x,y,z,theta for the square punch (m, m, m, rad; x, y from the dough's centre, z the tip's final
    /// height over the dough's lowest point); x,y,z,theta for rollers; x,y for the knife (the cut across world x at
    /// the dough's centre + x) and the circle cutter (centred on the dough's centre + (x, y)); x,y for the pusher (the
    /// dough pushed along the table by (x, y)); x,y for a spatula (the dough lifted, carried by (x, y) and set down); none for the hook (it
    /// closes the dumpling mold, presses and opens it: the mold is put on the table open, with a 5.4 cm skin, 3 mm
    /// thick, on it in place of the block, and a 1.2 cm ball of filling on the skin's half over the base).
    #[arg(long, allow_hyphen_values = true, default_value = "")]
    pub params: String,
    #[command(flatten)]
    pub(crate) sim: SimScene,
    /// Camera frames DIR/before, DIR/during (the tool at its lowest; a spatula's: the dough lifted), DIR/after (the tool back on the rack), each
    /// with cameras.png, and keyframes.npy: the 15 keyframes' particles, (15, N, 3) float32.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// Picture of the dough before (grey) and after (orange), top and side views, as PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) report: Report,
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
    /// Write what the four corner cameras see before and after, with the tool lifted clear, as camera frames
    /// DIR/before and DIR/after (the format `robocook perceive` reads), each with the ground truth beside it:
    /// truth_particles.npy (the MPM particles) and truth_surface.npy (vertices of the dough's true surface), and a
    /// picture of the four cameras' images, cameras.png.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) report: Report,
}

/// The cameras' frame of the dough alone (the tool lifted clear) into `dir`, with the ground truth beside it.
fn write_frames(dir: &std::path::Path, rig: &Rig, sim: &robocook_sim::Mpm, frame_id: u64, seed: u64) -> Result<f64> {
    let t = Instant::now();
    let spacing = sim.particle_volume().cbrt();
    let view = View::of_dough(sim.positions(), spacing);
    let frame = rig.render(&view, &DepthSensor::d415(seed.wrapping_add(frame_id)), sim.time(), frame_id, None);
    let render_s = t.elapsed().as_secs_f64();
    robocook_core::frame::write_frame(dir, &frame).with_context(|| format!("writing the frame {}", dir.display()))?;
    crate::render::write_contact_sheet(&dir.join("cameras.png"), &frame)?;
    let particles: Vec<Point3<f32>> = sim.positions().iter().map(|p| Point3::from(*p)).collect();
    let surface = &view.meshes[0].mesh.vertices;
    for (name, pts) in [("truth_particles.npy", &particles), ("truth_surface.npy", surface)] {
        let p = dir.join(name);
        robocook_core::io::write_npy_points(&p, pts).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(render_s)
}

/// Runs the subcommand.
pub fn run(a: SimArgs) -> Result<()> {
    match a.action {
        SimAction::Press(p) => act(p, scene::Probe::Press),
        SimAction::Pinch(p) => act(p, scene::Probe::Pinch),
        SimAction::Roll(p) => act(p, scene::Probe::Roll),
        SimAction::Act(a) => act_in_cell(a),
        SimAction::Perturb(a) => perturb(a),
    }
}

fn perturb(a: PerturbArgs) -> Result<()> {
    let kind = robocook_sim::cell::Perturbation::from_name(&a.kind)?;
    let material = Material::named_or_file(&a.sim.material)?;
    let mut cell = robocook_sim::cell::SimCell::new(material, a.sim.dx(), a.sim.seed, (64, 36))?
        .with_config(a.sim.cell_config()?)?;
    let points = |c: &robocook_sim::cell::SimCell| -> Vec<Point3<f32>> {
        c.dough().positions().iter().map(|p| Point3::from(*p)).collect()
    };
    let before = points(&cell);
    let t = Instant::now();
    let substeps = cell.perturb(kind, a.sim.seed)?;
    let wall = t.elapsed().as_secs_f64();
    let after = points(&cell);
    if let Some(png) = &a.png {
        let layers = [
            crate::render::Layer { points: &before, color: [170, 170, 170], label: "before" },
            crate::render::Layer { points: &after, color: [214, 140, 40], label: "after" },
        ];
        crate::render::write_views(png, &layers)?;
    }
    if let Some(out) = &a.out {
        robocook_core::io::write_npy_points(out, &after).with_context(|| format!("writing {}", out.display()))?;
    }
    let (v0, v1) = (before.len() as f64, after.len() as f64);
    let volume = cell.dough().volume();
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "kind": kind.name(), "seed": a.sim.seed, "particles": [before.len(), after.len()],
                "top_m": [top(&before), top(&after)], "volume_m3": volume, "substeps": substeps, "wall_s": wall,
            })
        );
    } else {
        println!(
            "{}: {} -> {} particles ({:+.0}%), top {:.4} -> {:.4} m, at rest after {substeps} MPM substeps, {wall:.1} s",
            kind.name(),
            before.len(),
            after.len(),
            100.0 * (v1 / v0 - 1.0),
            top(&before),
            top(&after)
        );
    }
    Ok(())
}

fn act(a: ActionArgs, probe: scene::Probe) -> Result<()> {
    if !(a.dx >= 0.001 && a.dx <= 0.01) {
        bail!("--dx must be between 0.001 and 0.01 m, got {}", a.dx);
    }
    let material = match &a.material_file {
        Some(f) => Material::load(f)?,
        None => Material::builtin(&a.material)?,
    };
    let mut sim = scene::dough_block(material, a.dx, a.seed)?;
    let rig = a.frames.as_ref().map(|_| Rig::corners(a.report.camera_size.0, a.report.camera_size.1));
    let mut render_s = Vec::new();
    if let (Some(dir), Some(rig)) = (&a.frames, &rig) {
        render_s.push(write_frames(&dir.join("before"), rig, &sim, 0, a.seed)?);
    }
    let before: Vec<Point3<f32>> = sim.positions().iter().map(|p| Point3::from(*p)).collect();
    let (v0, h0) = (sim.volume(), top(&before));
    let bar = (!a.report.json).then(|| {
        let b = indicatif::ProgressBar::new(probe.substeps(sim.params.dt, a.depth, a.speed));
        b.set_style(
            indicatif::ProgressStyle::with_template("simulating {bar:40} {pos}/{len} substeps, {elapsed} ({eta} left)")
                .expect("template"),
        );
        b
    });
    let t = Instant::now();
    let mut n = 0u64;
    let probed = scene::probe(&mut sim, probe, a.depth, a.speed, |_| {
        n += 1;
        if n.is_multiple_of(50)
            && let Some(b) = &bar
        {
            b.set_position(n);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    probed?;
    let wall = t.elapsed().as_secs_f64();
    let after: Vec<Point3<f32>> = sim.positions().iter().map(|p| Point3::from(*p)).collect();
    let ext = |v: &[Point3<f32>], a: usize| {
        v.iter().map(|p| p[a]).fold(f32::MIN, f32::max) - v.iter().map(|p| p[a]).fold(f32::MAX, f32::min)
    };
    if let Some(png) = &a.png {
        let layers = [
            crate::render::Layer { points: &before, color: [170, 170, 170], label: "before" },
            crate::render::Layer { points: &after, color: [214, 140, 40], label: "after" },
        ];
        crate::render::write_views(png, &layers)?;
    }
    if let (Some(dir), Some(rig)) = (&a.frames, &rig) {
        render_s.push(write_frames(&dir.join("after"), rig, &sim, 1, a.seed)?);
    }
    if let Some(out) = &a.out {
        robocook_core::io::write_npy_points(out, &after).with_context(|| format!("writing {}", out.display()))?;
    }
    let (h1, vol) = (top(&after), sim.volume() / v0);
    let (w0, w1, d0, d1) = (ext(&before, 0), ext(&after, 0), ext(&before, 1), ext(&after, 1));
    if a.report.json {
        println!(
            "{}",
            serde_json::json!({
                "material": sim.material().name, "particles": after.len(), "substeps": n, "dt_s": sim.params.dt,
                "simulated_s": sim.time(), "wall_s": wall, "height_m": [h0, h1], "extent_x_m": [w0, w1],
                "extent_y_m": [d0, d1], "volume_ratio": vol,
                "render_s": render_s,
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
        if let Some(dir) = &a.frames {
            println!(
                "camera frames in {} (before, after), rendered in {} s",
                dir.display(),
                render_s.iter().map(|s| format!("{s:.3}")).collect::<Vec<_>>().join(", ")
            );
        }
    }
    Ok(())
}

fn top(p: &[Point3<f32>]) -> f32 {
    p.iter().map(|p| p.z).fold(f32::MIN, f32::max)
}

fn act_in_cell(a: ActArgs) -> Result<()> {
    let tool = robocook_core::ToolKind::from_name(&a.tool)?;
    let params: Vec<f32> = a
        .params
        .split(',')
        .filter(|v| !v.trim().is_empty())
        .map(|v| v.trim().parse::<f32>().with_context(|| format!("--params: '{v}' is not a number")))
        .collect::<Result<_>>()?;
    let material = Material::named_or_file(&a.sim.material)?;
    let mut cell = robocook_sim::cell::SimCell::new(material, a.sim.dx(), a.sim.seed, a.report.camera_size)?
        .with_config(a.sim.cell_config()?)?;
    crate::act::prepare(&mut cell, tool)?;
    // refuse bad parameters before the arm moves
    let (extent, _, _) = cell.dough_extent();
    robocook_sim::cell::check_params(tool, &params, extent)?;
    if !robocook_sim::cell::is_simulated(tool) {
        bail!("robocook sim act: {}", robocook_sim::cell::not_simulated(tool));
    }
    let write = |cell: &mut robocook_sim::cell::SimCell, name: &str| -> Result<()> {
        if let Some(dir) = &a.frames {
            let frame = cell.observe();
            let d = dir.join(name);
            robocook_core::frame::write_frame(&d, &frame).with_context(|| format!("writing {}", d.display()))?;
            crate::render::write_contact_sheet(&d.join("cameras.png"), &frame)?;
        }
        Ok(())
    };
    let t = Instant::now();
    write(&mut cell, "before")?;
    let before: Vec<Point3<f32>> = cell.dough().positions().iter().map(|p| Point3::from(*p)).collect();
    cell.fetch(tool)?;
    let fetched = t.elapsed().as_secs_f64();
    let effect = crate::act::Effect::new(&cell, tool, &params);
    let h0 = effect.measure(&cell);
    let bar = (!a.report.json).then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_message(format!("{} acting on the dough", tool.name()));
        b
    });
    // the frame 'during': the cameras' view when the action is at its deepest
    let rig = cell.rig().clone();
    let seed = cell.seed();
    let mut during = None;
    let mut n = 0u64;
    let each = |rigid: &robocook_sim::rigid::RigidCell, dough: &robocook_sim::Mpm| {
        n += 1;
        if let Some(b) = &bar
            && n.is_multiple_of(200)
        {
            b.tick();
        }
        let deepest = effect.deepest(rigid, dough);
        if a.frames.is_some() && during.is_none() && deepest {
            during = Some(robocook_sim::cell::frame_of(&rig, rigid, dough, seed, 1_000));
        }
    };
    let record = cell.act(&params, each)?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let pressed = t.elapsed().as_secs_f64() - fetched;
    if let Some(dir) = &a.frames {
        if let Some(frame) = &during {
            let d = dir.join("during");
            robocook_core::frame::write_frame(&d, frame).with_context(|| format!("writing {}", d.display()))?;
            crate::render::write_contact_sheet(&d.join("cameras.png"), frame)?;
        }
        let flat: Vec<f32> =
            record.keyframes.iter().flat_map(|k| k.particles.iter().flat_map(|p| [p.x, p.y, p.z])).collect();
        let shape = [record.keyframes.len(), cell.dough().positions().len(), 3];
        let p = dir.join("keyframes.npy");
        robocook_core::io::write_npy_f32(&p, &shape, &flat).with_context(|| format!("writing {}", p.display()))?;
    }
    cell.put_back()?;
    write(&mut cell, "after")?;
    if let Some(png) = &a.png {
        let after: Vec<Point3<f32>> = cell.dough().positions().iter().map(|p| Point3::from(*p)).collect();
        let layers = [
            crate::render::Layer { points: &before, color: [170, 170, 170], label: "before" },
            crate::render::Layer {
                points: &after[..cell.dough().filling_start()],
                color: [214, 140, 40],
                label: "dough after",
            },
            crate::render::Layer {
                points: &after[cell.dough().filling_start()..],
                color: robocook_sim::camera::colors::FILLING,
                label: "filling after",
            },
        ];
        crate::render::write_views(png, &layers)?;
    }
    let wall = t.elapsed().as_secs_f64();
    let h1 = effect.measure(&cell);
    let (what, unit) = effect.measure.describe();
    if a.report.json {
        println!(
            "{}",
            serde_json::json!({
                "tool": tool.name(), "params": params, "keyframes": record.keyframes.len(),
                "substeps": record.substeps, "simulated_s": cell.rigid().time(), "wall_s": wall,
                "fetch_wall_s": fetched, "act_wall_s": pressed,
                (effect.measure.key()): [h0, h1],
                "tool_back_on_rack": cell.rigid().held().is_none(),
            })
        );
    } else {
        println!(
            "{}: fetched, acted ({} MPM substeps, {} keyframes) and put back in {wall:.1} s wall, {:.1} s simulated; \
             {} {h0:.4} -> {h1:.4}{}",
            tool.name(),
            record.substeps,
            record.keyframes.len(),
            cell.rigid().time(),
            what,
            unit
        );
    }
    Ok(())
}
