//! `robocook sim press|pinch|roll`: the simulated dough under a tool, with pictures of before and after.
use super::args::Report;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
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
    /// The dough's material: a shipped name (dough, play_doh, air_dry_clay, model_foam) or a TOML file.
    #[arg(long, default_value = "dough")]
    pub material: String,
    /// Grid spacing, m.
    #[arg(long, default_value_t = 0.004)]
    pub dx: f32,
    /// Seed of the particle sampling and the camera noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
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
        SimAction::Press(p) => act(p, Kind::Press),
        SimAction::Pinch(p) => act(p, Kind::Pinch),
        SimAction::Roll(p) => act(p, Kind::Roll),
        SimAction::Act(a) => act_in_cell(a),
        SimAction::Perturb(a) => perturb(a),
    }
}

fn perturb(a: PerturbArgs) -> Result<()> {
    let kind = robocook_sim::cell::Perturbation::from_name(&a.kind)?;
    let material = Material::named_or_file(&a.sim.material)?;
    let mut cell = robocook_sim::cell::SimCell::new(material, a.sim.dx(), a.sim.seed, (64, 36))?;
    let points = |c: &robocook_sim::cell::SimCell| -> Vec<Point3<f32>> {
        c.dough.positions().iter().map(|p| Point3::from(*p)).collect()
    };
    let before = points(&cell);
    let t = Instant::now();
    let substeps = cell.perturb(kind, a.sim.seed)?;
    let wall = t.elapsed().as_secs_f64();
    let after = points(&cell);
    if let Some(png) = &a.png {
        let layers = [
            crate::render::Layer { points: &before, color: [170, 170, 170] },
            crate::render::Layer { points: &after, color: [214, 140, 40] },
        ];
        crate::render::write_views(png, &layers)?;
    }
    if let Some(out) = &a.out {
        robocook_core::io::write_npy_points(out, &after).with_context(|| format!("writing {}", out.display()))?;
    }
    let (v0, v1) = (before.len() as f64, after.len() as f64);
    let volume = cell.dough.volume();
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
    let rig = a.frames.as_ref().map(|_| Rig::corners(a.report.camera_size.0, a.report.camera_size.1));
    let mut render_s = Vec::new();
    if let (Some(dir), Some(rig)) = (&a.frames, &rig) {
        render_s.push(write_frames(&dir.join("before"), rig, &sim, 0, a.seed)?);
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
    let bar = (!a.report.json).then(|| {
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
            crate::render::Layer { points: &before, color: [170, 170, 170] },
            crate::render::Layer { points: &after, color: [214, 140, 40] },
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

/// The skin `sim act hook` lays on the open mold for the hook to fold: side and thickness, m.
const HOOK_SKIN_M: [f32; 2] = [0.054, 0.003];
/// The ball of filling `sim act hook` drops on the skin's half over the mold's base: its diameter, and its centre's
/// offset from the hinge, m.
const HOOK_FILLING_M: [f32; 2] = [0.012, -0.015];

fn act_in_cell(a: ActArgs) -> Result<()> {
    let tool = robocook_core::ToolKind::from_name(&a.tool)?;
    let params: Vec<f32> = a
        .params
        .split(',')
        .filter(|v| !v.trim().is_empty())
        .map(|v| v.trim().parse::<f32>().with_context(|| format!("--params: '{v}' is not a number")))
        .collect::<Result<_>>()?;
    let material = Material::named_or_file(&a.material)?;
    let mut cell = robocook_sim::cell::SimCell::new(material, a.dx, a.seed, a.report.camera_size)?;
    if tool == ToolKind::Hook {
        // the hook closes the dumpling mold: the mold on the table, open, and on it a skin for it to fold
        cell.rigid.place_mold()?;
        cell.dough.reshape(robocook_sim::scene::skin_on_mold(HOOK_SKIN_M[0], HOOK_SKIN_M[1], a.dx / 2.0, a.seed))?;
        let c = robocook_core::tool::mold_spec().world_from_mold.translation.vector;
        cell.add_filling([c.x, c.y + HOOK_FILLING_M[1]], HOOK_FILLING_M[0], Material::builtin("filling")?)?;
    }
    // refuse bad parameters before the arm moves
    let (extent, _, _) = cell.dough_extent();
    robocook_sim::cell::check_params(tool, &params, extent)?;
    use robocook_core::ToolCategory as C;
    let gripper = tool.category() == C::Gripper;
    let cutter = robocook_sim::cell::cuts(tool);
    let pusher = tool == ToolKind::Pusher;
    let spatula = robocook_core::tool::spatula_blade(tool).is_some();
    let hook = tool == ToolKind::Hook;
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
    let before: Vec<Point3<f32>> = cell.dough.positions().iter().map(|p| Point3::from(*p)).collect();
    cell.fetch(tool)?;
    let fetched = t.elapsed().as_secs_f64();
    // what the action changes: the dough's top under a press's centre (within 1 cm of it); for a gripper its width
    // along the closing direction on the fingers' line (within 3 mm of it, above 6 mm)
    let (_, c0, _) = cell.dough_extent();
    let quarter = std::f32::consts::FRAC_PI_4;
    let (centre, axis) = if gripper {
        let (r, theta) = (params[0], params[1]);
        let c = nalgebra::Vector2::new(c0.x - r * (theta - quarter).sin(), c0.y + r * (theta - quarter).cos());
        (c, nalgebra::Vector2::new(-(theta + quarter).sin(), (theta + quarter).cos()))
    } else if let [x, y, ..] = params[..] {
        (nalgebra::Vector2::new(c0.x + x, c0.y + y), nalgebra::Vector2::x())
    } else {
        (c0.xy(), nalgebra::Vector2::x())
    };
    let measure = |cell: &robocook_sim::cell::SimCell| {
        let x = cell.dough.positions();
        if gripper {
            let normal = nalgebra::Vector2::new(-axis.y, axis.x);
            let along: Vec<f32> = x
                .iter()
                .filter(|p| p.z > 0.006 && (p.xy() - centre).dot(&normal).abs() < 0.003)
                .map(|p| (p.xy() - centre).dot(&axis))
                .collect();
            along.iter().cloned().fold(f32::MIN, f32::max) - along.iter().cloned().fold(f32::MAX, f32::min)
        } else if pusher {
            // how far the dough's centre moved along the push
            let way = nalgebra::Vector2::new(params[0], params[1]).normalize();
            let n = x.len().max(1) as f32;
            let c = x.iter().map(|p| p.xy()).sum::<nalgebra::Vector2<f32>>() / n;
            (c - c0.xy()).dot(&way)
        } else if hook {
            // the share of the skin on the base's half (mold y < 0): a half before, all of it folded
            let c = robocook_core::tool::mold_spec().world_from_mold.translation.y;
            let skin = &x[..cell.dough.filling_start()];
            skin.iter().filter(|p| p.y < c).count() as f32 / skin.len().max(1) as f32
        } else if spatula {
            // how far the dough's centre moved
            let n = x.len().max(1) as f32;
            (x.iter().map(|p| p.xy()).sum::<nalgebra::Vector2<f32>>() / n - c0.xy()).norm()
        } else if tool == ToolKind::CutterPlanar {
            // the gap across the cut: from the last particle left of the blade's plane to the first right of it
            let left = x.iter().filter(|p| p.x < centre.x).map(|p| p.x).fold(f32::MIN, f32::max);
            let right = x.iter().filter(|p| p.x >= centre.x).map(|p| p.x).fold(f32::MAX, f32::min);
            right - left
        } else {
            let under = x.iter().filter(|p| (p.x - centre.x).abs() < 0.01 && (p.y - centre.y).abs() < 0.01);
            under.map(|p| p.z).fold(f32::MIN, f32::max)
        }
    };
    let h0 = measure(&cell);
    let bar = (!a.report.json).then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_message(format!("{} acting on the dough", tool.name()));
        b
    });
    // the frame 'during': the cameras' view when the tip first reaches its lowest point, or the gripper its width
    let (_, _, bottom) = cell.dough_extent();
    let tip_z = tool_spec(tool).tip_z_m;
    let target = if cutter {
        robocook_sim::cell::KNIFE_EDGE_CLEARANCE_M
    } else if pusher {
        bottom + robocook_sim::cell::GRIP_TIP_M
    } else if spatula {
        0.5 * robocook_sim::cell::SPATULA_LIFT_M
    } else if hook {
        std::f32::consts::PI - 1e-3
    } else {
        bottom + params[2]
    };
    let rig = cell.rig.clone();
    let seed = cell.seed;
    let mut during = None;
    let mut n = 0u64;
    let each = |rigid: &robocook_sim::rigid::RigidCell, dough: &robocook_sim::Mpm| {
        n += 1;
        if let Some(b) = &bar
            && n.is_multiple_of(200)
        {
            b.tick();
        }
        let tip = rigid.fingertip() * Point3::new(0.0, 0.0, tip_z);
        let deepest = if gripper {
            rigid.gripper_width() < params[2] + 1e-4
        } else if spatula {
            // a spatula's 'during' is the dough lifted: its lowest point over half the lift
            dough.positions().iter().all(|p| p.z > target)
        } else if hook {
            // the hook's: the mold closed
            rigid.mold_angle().is_some_and(|a| a > target)
        } else {
            tip.z < target + 1e-4
        };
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
        let shape = [record.keyframes.len(), cell.dough.positions().len(), 3];
        let p = dir.join("keyframes.npy");
        robocook_core::io::write_npy_f32(&p, &shape, &flat).with_context(|| format!("writing {}", p.display()))?;
    }
    cell.put_back()?;
    write(&mut cell, "after")?;
    if let Some(png) = &a.png {
        let after: Vec<Point3<f32>> = cell.dough.positions().iter().map(|p| Point3::from(*p)).collect();
        let layers = [
            crate::render::Layer { points: &before, color: [170, 170, 170] },
            crate::render::Layer { points: &after[..cell.dough.filling_start()], color: [214, 140, 40] },
            crate::render::Layer {
                points: &after[cell.dough.filling_start()..],
                color: robocook_sim::camera::colors::FILLING,
            },
        ];
        crate::render::write_views(png, &layers)?;
    }
    let wall = t.elapsed().as_secs_f64();
    let h1 = measure(&cell);
    if a.report.json {
        println!(
            "{}",
            serde_json::json!({
                "tool": tool.name(), "params": params, "keyframes": record.keyframes.len(),
                "substeps": record.substeps, "simulated_s": cell.rigid.time(), "wall_s": wall,
                "fetch_wall_s": fetched, "act_wall_s": pressed,
                (if gripper { "width_between_fingers_m" } else if cutter { "gap_across_cut_m" } else if pusher { "centre_moved_along_push_m" } else if spatula { "centre_moved_m" } else if hook { "share_on_base_half" } else { "top_under_tool_m" }): [h0, h1],
                "tool_back_on_rack": cell.rigid.held().is_none(),
            })
        );
    } else {
        println!(
            "{}: fetched, acted ({} MPM substeps, {} keyframes) and put back in {wall:.1} s wall, {:.1} s simulated; \
             {} {h0:.4} -> {h1:.4}{}",
            tool.name(),
            record.substeps,
            record.keyframes.len(),
            cell.rigid.time(),
            if gripper {
                "the dough's width between the fingers"
            } else if cutter {
                "the gap across the cut"
            } else if pusher {
                "how far the dough's centre moved along the push"
            } else if spatula {
                "how far the dough's centre moved"
            } else if hook {
                "the share of the skin on the mold's base half"
            } else {
                "the dough's top under the tool"
            },
            if hook { "" } else { " m" }
        );
    }
    Ok(())
}
