//! `robocook run dumpling`: the paper's nine tool stages ([`STAGES`]) with the precoded planners ([`plan`]), from
//! the real initial block, the mold and a ball of filling beside it, then the success check ([`success`]) from what
//! the cameras see. Its settings are [`DumplingConfig`] (`configs/dumpling.toml`); `robocook subgoals dumpling`
//! records the dough after each stage of scripted runs ([`subgoals`]).
pub mod plan;
pub mod success;

pub use plan::{Dumpling, DumplingParams, STAGES};
pub use success::{Success, SuccessCriteria};

use super::SimScene;
use crate::drive::{Driven, Outputs, PerceivedStep, drive};
use crate::state::State;
use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use robocook_cell::Cell;
use robocook_core::ToolKind;
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::Material;
use robocook_sim::scene::DOUGH_CENTRE;
use std::path::Path;

/// The dumpling's settings: `--config FILE` reads them from TOML, every table and field optional; the defaults are
/// `configs/dumpling.toml`.
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct DumplingConfig {
    /// The cell's dumpling scene (the simulated cell's; a served cell has its own).
    pub scene: DumplingScene,
    /// The precoded planners' settings.
    pub planner: DumplingParams,
    /// The success check's thresholds.
    pub success: SuccessCriteria,
}

/// What the simulated cell lays out for a dumpling besides the real initial block and the mold.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct DumplingScene {
    /// The MPM grid spacing of the dumpling's cell, m (`--dx` overrides it). 3 mm: at 4 mm the sheet stops
    /// thinning at about 5.5 mm (its particles' 95th percentile), too thick to reach the circle cutter's 8 cm from
    /// the skin's 27 cm^3, and the folded half, a cell or so thick, tears over the filling (1.2% of it seen).
    pub dx_m: f32,
    /// The ball of filling's diameter, m. 1.2 cm: the closed mold's cavity is 12 mm, the two halves of the skin
    /// take 8 to 10 mm of it, and a 1.5 cm ball squeezed in tore the lid's half or came out beyond the skin's edge.
    pub filling_diameter_m: f32,
    /// Its material: a shipped name (filling) or a TOML file.
    pub filling_material: String,
}

impl Default for DumplingScene {
    fn default() -> Self {
        Self { dx_m: 0.003, filling_diameter_m: 0.012, filling_material: "filling".into() }
    }
}

impl DumplingScene {
    /// The grid spacing: `--dx`, else [`DumplingScene::dx_m`].
    pub fn dx(&self, sim: &SimScene) -> f32 {
        sim.dx.unwrap_or(self.dx_m)
    }
}

impl DumplingConfig {
    /// The settings of a TOML file, or the defaults.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let Some(path) = path else { return Ok(Self::default()) };
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("{}: not a dumpling configuration", path.display()))
    }
}

/// The simulated cell for a dumpling: the real initial block, the mold placed open, and the ball of filling at the
/// planner's pick-up spot, at rest.
pub fn cell(sim: &SimScene, config: &DumplingConfig, camera_size: (u32, u32)) -> Result<robocook_sim::cell::SimCell> {
    let material = Material::named_or_file(&sim.material)?;
    let mut cell = robocook_sim::cell::SimCell::new(material, config.scene.dx(sim), sim.seed, camera_size)?
        .with_config(sim.cell_config()?)?;
    cell.place_mold()?;
    let filling = Material::named_or_file(&config.scene.filling_material)?;
    cell.add_filling(config.planner.filling_xy, config.scene.filling_diameter_m, filling)
        .context("laying the filling beside the mold")?;
    Ok(cell)
}

/// The perception's settings for the dumpling: the reference's throughout (`PerceptionParams::reference`; the
/// precoded planners' heights were set against it), the crop box reaching over the mold (the skin is perceived on it
/// after the small spatula).
pub fn perception() -> PerceptionParams {
    let mut p = PerceptionParams::reference();
    let mold = robocook_core::tool::mold_spec();
    p.crop_max[1] = p.crop_max[1].max(mold.world_from_mold.translation.y + mold.radius_m + 0.01);
    p
}

/// Where the dumpling's camera summary centres: between the dough and the mold.
pub fn focus() -> Point3<f32> {
    let mold_y = robocook_core::tool::mold_spec().world_from_mold.translation.y;
    Point3::new(DOUGH_CENTRE[0], 0.5 * (DOUGH_CENTRE[1] + mold_y), 0.0)
}

/// A dumpling's run: the loop's outcome and the success check.
pub struct DumplingRun {
    /// The loop's outcome.
    pub driven: Driven,
    /// The success check's figures.
    pub success: Success,
}

/// Drives `cell` through the nine stages with the precoded planners and checks the result: the skin after the
/// circle cutter thin and wide enough, the filling covered in the last frame.
pub fn run(config: &DumplingConfig, cell: &mut dyn Cell, outputs: Outputs<'_>) -> Result<DumplingRun> {
    let mut planner = Dumpling::new(config.planner.clone());
    let driven = drive(cell, &mut planner, &options(outputs))?;
    refuse_failed(&driven, || format!("in stage {}", planner.stage().0 + 1))?;
    checked(config, driven)
}

/// Drives `cell` with the learned planner through the dumpling's subgoals ([`read_subgoals`]; the planner's
/// precoded tools the dumpling's, [`Dumpling`] as a [`robocook_planner::learned::PrecodedTools`]) and checks the
/// result as [`run`] does.
pub fn run_learned(
    config: &DumplingConfig,
    cell: &mut dyn Cell,
    planner: &mut robocook_planner::learned::LearnedPlanner,
    outputs: Outputs<'_>,
) -> Result<DumplingRun> {
    let driven = drive(cell, planner, &options(outputs))?;
    refuse_failed(&driven, || format!("at subgoal {} of {}", planner.goal().0 + 1, planner.goal().1))?;
    checked(config, driven)
}

/// An error if the run failed, saying where (`at`: the stage or subgoal), after how many actions, why and what the
/// arm held.
fn refuse_failed(driven: &Driven, at: impl FnOnce() -> String) -> Result<()> {
    if let State::Failed { failure, .. } = &driven.report.end {
        bail!(
            "the dumpling failed {} after {} actions: {failure} ({})",
            at(),
            driven.report.actions,
            driven.report.tools()
        );
    }
    Ok(())
}

/// The loop's settings for a dumpling: its stages, perception and camera summary, a close-up after the small
/// spatula.
fn options(outputs: Outputs<'_>) -> crate::drive::DriveOptions<'_> {
    outputs.options(&[], &STAGES, perception(), focus()).with_close_ups(&[ToolKind::SpatulaSmall])
}

/// The success check of a finished run.
fn checked(config: &DumplingConfig, driven: Driven) -> Result<DumplingRun> {
    // the skin: the first perception after the circle cutter's scraps were cleared
    let skin = driven
        .perceived
        .iter()
        .find(|(event, tool, _)| *event == "scraps_cleared" && *tool == Some(ToolKind::CutterCircular))
        .map(|(_, _, p)| p.as_slice())
        .context("the run never perceived the skin after the circle cutter")?;
    let skin_frame = driven
        .cleared_frames
        .iter()
        .find(|(tool, _)| *tool == Some(ToolKind::CutterCircular))
        .map(|(_, f)| f)
        .context("the run kept no frame of the skin after the circle cutter")?;
    let skin_seen = Perception::new(perception())?
        .dough_points(&skin_frame.as_frame_ref())
        .context("the cameras' points of the skin after the circle cutter")?;
    let last = driven.last_frame.as_ref().context("the run perceived nothing")?;
    let success = Success::check(skin, &skin_seen, &last.as_frame_ref(), &config.success)
        .context("no skin perceived, or none of the cameras' points over its middle")?;
    Ok(DumplingRun { driven, success })
}

/// The subgoals of a dumpling as `robocook subgoals dumpling` writes them (one run's folder): the dough after each
/// stage, `NNN_*/surface_300.npy` for NNN from 001, in order of NNN (`000`, the start, is not a goal). What follows
/// the number in a folder's name (the tool a scripted run used) is not read: the learned planner's classifier
/// chooses the tools. Refused: no subgoal, a cloud not (300, 3) or not finite.
pub fn read_subgoals(dir: &Path) -> Result<Vec<Vec<Point3<f32>>>> {
    let mut stages: Vec<(u32, std::path::PathBuf)> = std::fs::read_dir(dir)
        .with_context(|| format!("--subgoals {}: not a folder of subgoals", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let number = name.split('_').next()?.parse::<u32>().ok()?;
            (number > 0).then(|| (number, e.path()))
        })
        .collect();
    stages.sort();
    if stages.is_empty() {
        bail!("--subgoals {}: no stage folders NNN_* (001 on) with surface_300.npy", dir.display());
    }
    stages.iter().map(|(_, path)| super::letter::read_target_cloud(&path.join("surface_300.npy"), "subgoal")).collect()
}

/// One scripted run's subgoals, as [`record_subgoals`] wrote them.
pub struct SubgoalRun {
    /// How it ended: `done`, or the stage it failed in and why.
    pub end: String,
    /// Whether it failed.
    pub failed: bool,
    /// The stages whose subgoal was written (`000`, `001_cutter_planar`, ...).
    pub stages: Vec<String>,
    /// Actions run.
    pub actions: usize,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Runs the scripted dumpling once in `cell` (quietly) and writes the dough as perceived after each stage into
/// `dir`, laid out as the real data's (`dir/NNN_tool/surface_300.npy`, `000` the start). A failed run writes the
/// subgoals up to its failure.
pub fn record_subgoals(config: &DumplingConfig, cell: &mut dyn Cell, dir: &Path) -> Result<SubgoalRun> {
    let mut planner = Dumpling::new(config.planner.clone());
    let quiet = Outputs { record: None, png: None, json: true };
    let driven = drive(cell, &mut planner, &quiet.options(&[], &STAGES, perception(), focus()))?;
    let (end, failed) = match &driven.report.end {
        State::Failed { failure, .. } => (format!("failed in stage {}: {failure}", planner.stage().0 + 1), true),
        s => (s.name().to_string(), false),
    };
    let mut stages = Vec::new();
    for (name, points) in subgoals(&driven.perceived) {
        let Some(points) = points else { continue };
        let path = dir.join(&name).join("surface_300.npy");
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        }
        robocook_core::io::write_npy_points(&path, points).with_context(|| format!("writing {}", path.display()))?;
        stages.push(name);
    }
    Ok(SubgoalRun { end, failed, stages, actions: driven.report.actions, wall_s: driven.wall_s })
}

/// The subgoal after each stage: the last perception after that stage's tool acted (after its scraps were
/// cleared, for the cutters), the start first. A stage the run never reached has none.
pub fn subgoals(perceived: &[PerceivedStep]) -> Vec<(String, Option<&[Point3<f32>]>)> {
    let start = perceived.iter().find(|(e, _, _)| *e == "start").map(|(_, _, p)| p.as_slice());
    let mut out = vec![("000".to_string(), start)];
    for (k, tool) in STAGES.iter().enumerate() {
        let last = perceived.iter().rev().find(|(_, t, _)| *t == Some(*tool)).map(|(_, _, p)| p.as_slice());
        out.push((format!("{:03}_{}", k + 1, tool.name()), last));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_dumpling_configuration_is_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/dumpling.toml");
        let shipped = DumplingConfig::load(Some(&path)).unwrap();
        let default = DumplingConfig::default();
        assert_eq!(shipped.planner, default.planner);
        assert_eq!(shipped.scene, DumplingConfig::default().scene);
        assert_eq!(shipped.success, DumplingConfig::default().success);
        let bad = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(bad.path(), "[planner]\nmax_roll = 3\n").unwrap();
        let err = DumplingConfig::load(Some(bad.path())).unwrap_err();
        assert!(format!("{err:#}").contains("max_roll"), "{err:#}");
        // the plane-held cell's settings: the defaults but for the roll's height and a filling that slumps
        let held = DumplingConfig::load(Some(&path.with_file_name("dumpling_plane_held.toml"))).unwrap();
        assert_eq!(held.planner, DumplingParams { roll_height_m: 0.0045, ..default.planner });
        assert_eq!(held.scene.filling_material, "filling_paste");
        assert!(robocook_sim::Material::named_or_file(&held.scene.filling_material).is_ok());
        assert_eq!(held.success, default.success);
    }

    #[test]
    fn subgoals_are_read_in_stage_order_and_bad_ones_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, n: usize, x: f32| {
            let d = dir.path().join(name);
            std::fs::create_dir_all(&d).unwrap();
            let pts: Vec<Point3<f32>> = (0..n).map(|i| Point3::new(x, i as f32 * 1e-4, 0.01)).collect();
            robocook_core::io::write_npy_points(&d.join("surface_300.npy"), &pts).unwrap();
        };
        let e = format!("{:#}", read_subgoals(dir.path()).unwrap_err());
        assert!(e.contains("no stage folders"), "{e}");
        write("000", 300, 0.0);
        write("010_anything", 300, 10.0);
        write("002_hook", 300, 2.0);
        write("001_cutter_planar", 300, 1.0);
        let goals = read_subgoals(dir.path()).unwrap();
        let xs: Vec<f32> = goals.iter().map(|g| g[0].x).collect();
        assert_eq!(xs, [1.0, 2.0, 10.0], "by number, the start left out");
        write("003_pusher", 299, 3.0);
        let e = format!("{:#}", read_subgoals(dir.path()).unwrap_err());
        assert!(e.contains("299 points, a subgoal has 300"), "{e}");
        let e = format!("{:#}", read_subgoals(&dir.path().join("missing")).unwrap_err());
        assert!(e.contains("not a folder of subgoals"), "{e}");
    }

    #[test]
    fn each_stage_takes_its_last_perception_and_an_unreached_stage_has_none() {
        let p = |x: f32| vec![Point3::new(x, 0.0, 0.0)];
        let perceived = vec![
            ("start", None, p(0.0)),
            ("action_done", Some(ToolKind::CutterPlanar), p(1.0)),
            ("scraps_cleared", Some(ToolKind::CutterPlanar), p(2.0)),
            ("action_done", Some(ToolKind::GripperSymPlane), p(3.0)),
        ];
        let goals = subgoals(&perceived);
        assert_eq!(goals.len(), 10);
        assert_eq!(goals[0].0, "000");
        assert_eq!(goals[0].1.unwrap()[0].x, 0.0);
        assert_eq!(goals[1].0, "001_cutter_planar");
        assert_eq!(goals[1].1.unwrap()[0].x, 2.0, "after the scraps were cleared");
        assert_eq!(goals[2].1.unwrap()[0].x, 3.0);
        assert!(goals[3..].iter().all(|(_, p)| p.is_none()));
        assert_eq!(goals[9].0, "009_hook");
    }
}
