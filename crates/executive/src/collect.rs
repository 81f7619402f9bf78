//! The data collection (`robocook collect --tool T --episodes N --out DIR`): interaction data for a tool's dynamics model, as the
//! reference collects it: in each episode a fresh bulky piece of dough (the real initial block, turned and shifted at
//! random) takes a few random actions of the tool, each drawn uniformly from the tool's bounded action space for the
//! dough as it then is. Every episode is one MCAP file, `DIR/episode_NNNN.mcap`:
//! - `/planner/actions`: each action, in order;
//! - camera frames (`/camera/NAME/color|depth`, calibration, `/tf`) with the robot's state (`/robot/state`): one
//!   before the first action, one each time the held tool has moved `--frame-step-m` since the last during an
//!   action (while the dough is simulated: the tool within reach of it), one at each action's end, and the end
//!   once more with other camera noise (two independent observations of one result: the floor of the accuracy
//!   table). Each frame follows a `/collect/marks` message saying what it is (sequence, phase `start`, `during`,
//!   `end` or `end_repeat`, frame number, the tool's travel so far); the end of one action is the start of the
//!   next, unless a `start` frame of the next comes first (an action the arm could not finish, which is not
//!   recorded, left the dough changed).
//! - `/sim/particles`: the simulator's particles before the first action and after each (ground truth: a real cell
//!   has none; the dataset is built from the frames through perception).
//!
//! An episode is written to `episode_NNNN.mcap.partial` and renamed when complete, so an interrupted collection
//! resumes where it stopped: complete episodes are kept, partial ones are done again. `DIR/collect.json` holds the
//! settings; a resumed collection must use the same ones (more episodes extend it). Episodes run `--jobs` at a time, each on its share of the
//! cores; episode `e`'s dough, actions and camera noise come from the seed `seed * 1_000_003 + e` whatever the order.
//!
//! Where the held tool's particles are, how far they moved, and an action's tool keyframes: `robocook_planner::motion`.
use anyhow::{Context, Result, bail};
use nalgebra::{Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use robocook_core::tool::tool_spec;
use robocook_core::{ToolCategory, ToolKind};
use robocook_planner::motion::{held_tool_particles, mean_travel};
use robocook_record::Recorder;
use robocook_sim::Material;
use robocook_sim::cell::{CellConfig, SimCell, frame_of};
use robocook_sim::mpm::Mpm;
use robocook_sim::rigid::RigidCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The settings a collection is made with, as `collect.json` holds them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The tool's name.
    pub tool: String,
    /// Episodes.
    pub episodes: usize,
    /// Actions per episode.
    pub sequences: usize,
    /// The dough's material: a shipped name or a TOML file.
    pub material: String,
    /// The MPM grid spacing, m.
    pub dx_m: f32,
    /// The collection's seed.
    pub seed: u64,
    /// The camera images' width and height, px.
    pub camera_size: [u32; 2],
    /// How far the held tool moves between the frames recorded during an action, m.
    pub frame_step_m: f32,
    /// How the cell carries its actions out (written out only where it is not the default).
    #[serde(default, skip_serializing_if = "is_default")]
    pub cell: CellConfig,
}

fn is_default(c: &CellConfig) -> bool {
    *c == CellConfig::default()
}

/// What one episode wrote.
#[derive(Clone, Copy, Debug, Default)]
pub struct Written {
    /// Actions recorded.
    pub actions: usize,
    /// Frames recorded.
    pub frames: usize,
    /// Actions drawn and refused by the cell (out of the arm's reach) before one was taken.
    pub redrawn: usize,
}

/// The default frame step of a tool's category, m (see `--frame-step-m`).
pub fn default_frame_step(tool: ToolKind) -> f32 {
    match tool.category() {
        ToolCategory::Gripper => 0.0035,
        ToolCategory::Roller => 0.0045,
        _ => 0.0015,
    }
}

/// The reference's episode count and actions per episode for a tool with a dynamics model; `None` for the others.
pub fn reference_counts(tool: ToolKind) -> Option<(usize, usize)> {
    match tool.category() {
        ToolCategory::Gripper => Some((60, 5)),
        ToolCategory::Press | ToolCategory::Punch => Some((90, 3)),
        ToolCategory::Roller => Some((80, 3)),
        _ => None,
    }
}

/// Checks `settings` and `out/collect.json` (writing it for a new collection); the episodes `out` does not hold yet.
pub fn plan(out: &Path, settings: &Settings) -> Result<Vec<usize>> {
    prepare(out, settings).map(|(_, _, todo)| todo)
}

fn prepare(out: &Path, settings: &Settings) -> Result<(ToolKind, Material, Vec<usize>)> {
    let tool = ToolKind::from_name(&settings.tool)?;
    if reference_counts(tool).is_none() {
        bail!(
            "{}: collection is for the nine tools with a dynamics model (grippers, presses, punches, rollers)",
            tool.name()
        );
    }
    if settings.episodes == 0 || settings.sequences == 0 {
        bail!("--episodes and --sequences: at least one each");
    }
    if !(settings.frame_step_m > 0.0 && settings.frame_step_m.is_finite()) {
        bail!("--frame-step-m {}: must be > 0", settings.frame_step_m);
    }
    robocook_sim::cell::check_dx(settings.dx_m)?;
    settings.cell.validate()?;
    let material = Material::named_or_file(&settings.material)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    check_settings(&out.join("collect.json"), settings)?;
    let todo: Vec<usize> = (0..settings.episodes).filter(|&e| !episode_path(out, e).exists()).collect();
    Ok((tool, material, todo))
}

/// Collects the episodes of `settings` that `out` does not hold yet (of them, with `only`, those it names), `jobs` at
/// a time (each on its share of the cores), after checking (or writing) `out/collect.json`; `bar` counts the
/// actions. Returns what was written and how many complete episodes were already there (of those asked for). The
/// first episode to fail stops the others.
pub fn collect(
    out: &Path,
    settings: &Settings,
    jobs: usize,
    only: Option<&[usize]>,
    bar: &indicatif::ProgressBar,
) -> Result<(Written, usize, usize)> {
    if jobs == 0 {
        bail!("--jobs: at least one");
    }
    if let Some(e) = only.and_then(|o| o.iter().find(|&&e| e >= settings.episodes)) {
        bail!("--only {e}: the collection has episodes 0 to {}", settings.episodes - 1);
    }
    let (tool, material, mut todo) = prepare(out, settings)?;
    let asked = only.map_or(settings.episodes, |o| o.len());
    if let Some(only) = only {
        todo.retain(|e| only.contains(e));
    }
    let kept = asked - todo.len();
    bar.set_length((todo.len() * settings.sequences) as u64);
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let threads = (rayon::current_num_threads() / jobs).max(1);
    let results: Vec<Result<Vec<Written>>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs.min(todo.len().max(1)))
            .map(|_| {
                scope.spawn(|| -> Result<Vec<Written>> {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
                    let mut done = Vec::new();
                    while !stop.load(Ordering::Relaxed) {
                        let Some(&e) = todo.get(next.fetch_add(1, Ordering::Relaxed)) else { break };
                        let written = pool.install(|| episode(out, settings, tool, &material, e, bar));
                        match written {
                            Ok(w) => done.push(w),
                            Err(err) => {
                                stop.store(true, Ordering::Relaxed);
                                return Err(err.context(format!("episode {e}")));
                            }
                        }
                    }
                    Ok(done)
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().expect("a collection worker panicked")).collect()
    });
    let mut total = Written::default();
    let mut episodes = 0;
    for r in results {
        for w in r? {
            episodes += 1;
            total.actions += w.actions;
            total.frames += w.frames;
            total.redrawn += w.redrawn;
        }
    }
    Ok((total, episodes, kept))
}

/// The bytes the complete episodes of a collection of `episodes` in `out` take.
pub fn collection_bytes(out: &Path, episodes: usize) -> u64 {
    (0..episodes).filter_map(|e| std::fs::metadata(episode_path(out, e)).ok()).map(|m| m.len()).sum()
}

/// Where episode `e` of the collection in `dir` is written.
pub fn episode_path(dir: &Path, e: usize) -> PathBuf {
    dir.join(format!("episode_{e:04}.mcap"))
}

/// Writes `collect.json` for a new collection; for one being resumed or extended, checks that its settings are these
/// (but for the number of episodes, which it raises to this run's).
fn check_settings(path: &Path, settings: &Settings) -> Result<()> {
    check_settings_file(path, settings, |s| s.episodes, |s, n| Settings { episodes: n, ..s.clone() })
}

/// A resumable output's settings file at `path`: written when absent; when present, it must hold the same settings
/// but for their count (`count`; `with_count` gives settings with another), which may grow (the file is then
/// rewritten) or shrink (a part of the output is resumed). Else an error saying so.
pub(crate) fn check_settings_file<S>(
    path: &Path,
    settings: &S,
    count: impl Fn(&S) -> usize,
    with_count: impl Fn(&S, usize) -> S,
) -> Result<()>
where
    S: serde::Serialize + serde::de::DeserializeOwned + PartialEq,
{
    if path.exists() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let before: S = serde_json::from_str(&text)
            .with_context(|| format!("{} is not this output's settings file", path.display()))?;
        // more (or fewer) extend (or resume part of) the same output
        if with_count(&before, count(settings)) != *settings {
            bail!(
                "{} was made with other settings ({}); resume with those, or write into another folder",
                path.parent().unwrap_or(path).display(),
                text.trim()
            );
        }
        if count(&before) >= count(settings) {
            return Ok(());
        }
    }
    let text = serde_json::to_string_pretty(settings).expect("settings serialise");
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// The episode's seed: the collection's and the episode's number, whatever order episodes run in.
pub(crate) fn episode_seed(seed: u64, e: usize) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(e as u64)
}

/// One episode into `episode_NNNN.mcap` (through its `.partial`).
fn episode(
    out: &Path,
    settings: &Settings,
    tool: ToolKind,
    material: &Material,
    e: usize,
    bar: &indicatif::ProgressBar,
) -> Result<Written> {
    let seed = episode_seed(settings.seed, e);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let [w, h] = settings.camera_size;
    let mut cell = SimCell::new(material.clone(), settings.dx_m, seed, (w, h))?.with_config(settings.cell)?;
    // a fresh bulky piece: the real initial block turned about its centre and shifted by up to a cm
    let x = cell.dough().positions();
    let centre = x.iter().sum::<Vector3<f32>>() / x.len() as f32;
    let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(0.0..std::f32::consts::TAU));
    let shift = Vector3::new(rng.random_range(-0.01..=0.01), rng.random_range(-0.01..=0.01), 0.0);
    let moved: Vec<Vector3<f32>> = x.iter().map(|p| centre + shift + turn * (p - centre)).collect();
    cell.reshape_dough(moved)?;
    cell.fetch(tool)?;

    let path = episode_path(out, e);
    let partial = path.with_extension("mcap.partial");
    let mut rec = Recorder::create(&partial)?;
    let rig = cell.rig().clone();
    let mut written = Written::default();
    let mut frame_id = 0u64;
    // a frame as it is taken: what it is, when, the robot's state and the cameras' images
    let shot = |rigid: &RigidCell, dough: &Mpm, s: usize, phase: &'static str, id: u64, travel: f32, noise: u64| Shot {
        sequence: s,
        phase,
        id,
        travel,
        t_s: rigid.time(),
        robot: rigid.snapshot(),
        frame: frame_of(&rig, rigid, dough, noise, id),
    };
    let mut start = Some(shot(cell.rigid(), cell.dough(), 0, "start", frame_id, 0.0, seed));
    let mut start_particles = points(cell.dough().positions());
    frame_id += 1;
    let mut s = 0;
    let mut failures = 0;
    while s < settings.sequences {
        bar.set_message(format!("episode {e}, action {}/{}", s + 1, settings.sequences));
        let params = draw_action(&cell, tool, &mut rng, &mut written.redrawn)?;
        // frames along the action, each time the tool has moved a frame step since the last; kept until the action
        // is done (an action the arm cannot finish is not recorded)
        // from the first step in reach of the dough (the arm travels to it first, the dough not simulated)
        let mut last: Option<Vec<Point3<f32>>> = None;
        let (mut travel, mut since) = (0.0f32, 0.0f32);
        let mut during = Vec::new();
        let mut id = frame_id;
        let done = cell.act(&params, |rigid, dough| {
            let now = held_tool_particles(rigid, tool);
            let moved = last.as_ref().map_or(0.0, |last| mean_travel(last, &now));
            last = Some(now);
            travel += moved;
            since += moved;
            if since >= settings.frame_step_m {
                since = 0.0;
                during.push(shot(rigid, dough, s, "during", id, travel, seed));
                id += 1;
            }
        });
        if let Err(err) = done {
            // part of the way, the arm could not go on (e.g. a roll out of its reach): drawn again from the dough as
            // the attempt left it, seen afresh
            failures += 1;
            written.redrawn += 1;
            if failures > 20 {
                bail!("{} actions in a row the arm could not finish; the last: {err}", failures);
            }
            start = Some(shot(cell.rigid(), cell.dough(), s, "start", frame_id, 0.0, seed));
            start_particles = points(cell.dough().positions());
            frame_id += 1;
            continue;
        }
        failures = 0;
        frame_id = id;
        if let Some(first) = start.take() {
            write_shot(&mut rec, &first)?;
            rec.true_particles(&start_particles, first.t_s)?;
            written.frames += 1;
        }
        rec.action(&robocook_core::Action { tool, params }, during.first().map_or(cell.rigid().time(), |f| f.t_s))?;
        for f in &during {
            write_shot(&mut rec, f)?;
        }
        written.frames += during.len();
        for (phase, noise) in [("end", seed), ("end_repeat", seed ^ 0x9e37_79b9_7f4a_7c15)] {
            write_shot(&mut rec, &shot(cell.rigid(), cell.dough(), s, phase, frame_id, travel, noise))?;
            frame_id += 1;
            written.frames += 1;
        }
        rec.true_particles(&points(cell.dough().positions()), cell.rigid().time())?;
        rec.flush()?;
        written.actions += 1;
        bar.inc(1);
        s += 1;
    }
    rec.finish()?;
    std::fs::rename(&partial, &path)
        .with_context(|| format!("renaming {} to {}", partial.display(), path.display()))?;
    Ok(written)
}

/// One recorded frame of an episode.
struct Shot {
    sequence: usize,
    phase: &'static str,
    id: u64,
    travel: f32,
    t_s: f64,
    robot: robocook_core::frame::RobotSnapshot,
    frame: robocook_core::frame::CameraFrame,
}

/// A frame's mark, the robot's state and the cameras' images.
fn write_shot(rec: &mut Recorder, f: &Shot) -> Result<()> {
    rec.mark(f.sequence, f.phase, f.id, f.travel, f.t_s)?;
    rec.robot(&f.robot, f.t_s)?;
    rec.frame(&f.frame.as_frame_ref(), f.t_s)?;
    Ok(())
}

fn points(x: &[Vector3<f32>]) -> Vec<Point3<f32>> {
    x.iter().map(|p| Point3::from(*p)).collect()
}

/// Draws an action uniformly from the tool's bounds for the dough as it is, again while the cell refuses it (e.g. a
/// pose out of the arm's reach), at most 100 times; counts the draws refused.
fn draw_action(cell: &SimCell, tool: ToolKind, rng: &mut impl Rng, redrawn: &mut usize) -> Result<Vec<f32>> {
    let (extent, _, _) = cell.dough_extent();
    let bounds = tool_spec(tool).action_space.bounds(extent);
    let mut last = None;
    for _ in 0..100 {
        let params: Vec<f32> =
            bounds.iter().map(|&[lo, hi]| if hi > lo { rng.random_range(lo..=hi) } else { lo }).collect();
        match cell.can_act(tool, &params) {
            Ok(()) => return Ok(params),
            Err(e) => {
                *redrawn += 1;
                last = Some(e);
            }
        }
    }
    bail!("no action of {} the cell accepts in 100 draws (the last refused: {})", tool.name(), last.expect("drawn"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nine_tools_with_a_dynamics_model_have_the_reference_counts() {
        let with: Vec<ToolKind> = ToolKind::ALL.into_iter().filter(|t| reference_counts(*t).is_some()).collect();
        assert_eq!(with.len(), 9, "{with:?}");
        assert_eq!(reference_counts(ToolKind::GripperSymRod), Some((60, 5)));
        assert_eq!(reference_counts(ToolKind::PunchCircle), Some((90, 3)));
        assert_eq!(reference_counts(ToolKind::RollerSmall), Some((80, 3)));
        assert_eq!(reference_counts(ToolKind::CutterPlanar), None);
    }

    #[test]
    fn episode_seeds_differ_and_do_not_depend_on_order() {
        let seeds: std::collections::BTreeSet<u64> = (0..200).map(|e| episode_seed(7, e)).collect();
        assert_eq!(seeds.len(), 200);
        assert_ne!(episode_seed(0, 1), episode_seed(1, 0));
    }
}
