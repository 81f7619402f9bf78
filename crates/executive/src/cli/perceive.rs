//! `robocook perceive`: one frame (or cloud) to dough particles.
use anyhow::{Context, Result, bail};
use clap::Args;
use robocook_core::ToolKind;
use robocook_core::io::{read_npy_points, read_ply, write_npy_f32, write_npy_points};
use robocook_core::pose::pose_from_xyz_quat;
use robocook_perception::{Perception, PerceptionParams, ToolState};
use std::path::PathBuf;

/// Arguments of `robocook perceive`.
#[derive(Args, Debug)]
pub struct PerceiveArgs {
    /// A camera frame directory (with frame.json) or a coloured point cloud (.ply) in the world frame.
    pub input: PathBuf,
    /// Where to write the particles, (N, 3) float32 .npy; the normals go beside it as `<stem>_normals.npy`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The tool in hand (overrides the frame's metadata), e.g. press_square. Without --ee-pose it only selects the
    /// original's per-tool variants (reconstruction, concavity filter).
    #[arg(long)]
    pub tool: Option<String>,
    /// End-effector (Panda flange) pose: x,y,z,qx,qy,qz,qw in the world frame.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub ee_pose: Option<Vec<f32>>,
    /// Gripper opening, m.
    #[arg(long)]
    pub gripper_width: Option<f32>,
    /// Perception parameters (TOML; every key optional, defaults are the reference's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Watertight reconstruction: auto (per tool, as the original), poisson or alpha.
    #[arg(long)]
    pub reconstruction: Option<String>,
    /// A reference particle set (.npy) to report the Chamfer distance and exact EMD against.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Write a picture of the particles (top and side views; the reference in grey when given) as PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print one JSON object (particles count, per-stage timings, metrics) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Reads the TOML perception parameters.
pub fn load_params(path: Option<&PathBuf>) -> Result<PerceptionParams> {
    match path {
        None => Ok(PerceptionParams::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("parsing {}", p.display()))
        }
    }
}

/// Runs the subcommand.
pub fn run(a: PerceiveArgs) -> Result<()> {
    let mut params = load_params(a.config.as_ref())?;
    if let Some(r) = &a.reconstruction {
        params.reconstruction = match r.as_str() {
            "auto" => robocook_perception::Reconstruction::Auto,
            "poisson" => robocook_perception::Reconstruction::Poisson,
            "alpha" => robocook_perception::Reconstruction::Alpha,
            other => bail!("--reconstruction {other}: expected auto, poisson or alpha"),
        };
    }
    let mut perception = Perception::new(params).context("perception parameters")?;
    let tool = match (&a.tool, &a.ee_pose) {
        (Some(name), Some(pose)) => Some(ToolState {
            tool: ToolKind::from_name(name)?,
            world_from_ee: pose_from_xyz_quat(pose)?,
            gripper_width_m: a.gripper_width.unwrap_or(0.04),
        }),
        (Some(name), None) => {
            // the tool's pose is unknown: it selects the per-tool variants, but no tool volume is removed
            perception.set_tool_hint(Some(ToolKind::from_name(name)?));
            if !a.json {
                eprintln!("note: --tool without --ee-pose: {name}'s variants are used, its volume is not removed");
            }
            None
        }
        (None, Some(_)) => bail!("--ee-pose needs --tool"),
        (None, None) => None,
    };
    let is_frame = a.input.is_dir();
    let result = if is_frame {
        let mut frame = robocook_core::frame::read_frame(&a.input)?;
        if let Some(t) = &tool {
            frame.robot = Some(robocook_core::frame::RobotSnapshot {
                ee_pose: t.world_from_ee,
                gripper_width_m: t.gripper_width_m,
                tool: Some(t.tool),
            });
        }
        perception.perceive_frame(&frame)
    } else {
        let ext = a.input.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext != "ply" {
            bail!("{}: expected a frame directory or a .ply cloud", a.input.display());
        }
        let cloud = read_ply(&a.input)?;
        perception.perceive_cloud(&cloud, tool.as_ref())
    }
    .with_context(|| format!("perceiving {}", a.input.display()))?;

    if let Some(out) = &a.out {
        write_npy_points(out, &result.particles)?;
        let nrm: Vec<f32> = result.normals.iter().flat_map(|n| [n.x, n.y, n.z]).collect();
        let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("particles");
        write_npy_f32(&out.with_file_name(format!("{stem}_normals.npy")), &[result.normals.len(), 3], &nrm)?;
    }
    let reference = a.reference.as_ref().map(|r| read_npy_points(r)).transpose()?;
    if let Some(png) = &a.png {
        let mut layers = Vec::new();
        if let Some(r) = &reference {
            layers.push(crate::render::Layer { points: r, color: [170, 170, 170], label: "reference" });
        }
        layers.push(crate::render::Layer {
            points: &result.particles,
            color: [214, 140, 40],
            label: "dough particles",
        });
        if !result.tool_particles.is_empty() {
            let tool = &result.tool_particles;
            layers.push(crate::render::Layer { points: tool, color: [40, 120, 70], label: "held tool" });
        }
        crate::render::write_views(png, &layers)?;
    }
    let metrics = match &reference {
        None => None,
        Some(reference) => {
            let cd = robocook_graph::metrics::chamfer(&result.particles, reference)?;
            let emd = if reference.len() == result.particles.len() {
                Some(robocook_graph::metrics::emd(&result.particles, reference)?.mean_distance_m)
            } else {
                None
            };
            Some((cd, emd))
        }
    };
    if a.json {
        let j = serde_json::json!({
            "input": a.input,
            "particles": result.particles.len(),
            "reused_previous": result.reused_previous,
            "reconstruction": result.reconstruction,
            "total_s": result.total_seconds(),
            "stages": result.timings,
            "chamfer_m": metrics.map(|m| m.0),
            "emd_m": metrics.and_then(|m| m.1),
            "out": a.out,
        });
        println!("{j}");
    } else {
        println!(
            "{}: {} particles ({:?} reconstruction) in {:.1} ms",
            a.input.display(),
            result.particles.len(),
            result.reconstruction,
            1e3 * result.total_seconds()
        );
        for t in &result.timings {
            println!("  {:<16} {:>8.2} ms  {:>7} points", t.stage, 1e3 * t.seconds, t.points_out);
        }
        if let Some((cd, emd)) = metrics {
            print!("  vs reference: Chamfer {cd:.4} m");
            if let Some(e) = emd {
                print!(", EMD {e:.4} m");
            }
            println!();
        }
        for path in [&a.out, &a.png].into_iter().flatten() {
            println!("  wrote {}", path.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_reference_config_is_the_reference() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/perception_reference.toml");
        let params = load_params(Some(&path)).unwrap();
        assert_eq!(params, PerceptionParams::reference());
        assert_ne!(params, PerceptionParams::default());
    }
}
