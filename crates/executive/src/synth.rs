//! Synthetic data for a tool's policy (`robocook synth --tool T --out DIR`), as the reference makes it: from start
//! states, random sequences of the tool's actions rolled out with the tool's dynamics GNN rather than simulated, so
//! that tens of thousands of (current, target, action) pairs cost minutes.
//!
//! A sequence starts from one of the start clouds (300 surface particles each: the real letters' initial doughs by
//! default, or `--starts FILE.npy`), turned about z at random and shifted up to 1 cm as the collection turns its
//! blocks; it then takes up to `prefix_max` random actions of the other learned tools (so that the starts include
//! doughs other tools have shaped, as the tool meets them in a letter) and `actions` random actions of the tool,
//! each drawn uniformly from the tool's action space for the dough as predicted then. An action's tool motion (its 16
//! keyframes) is the simulated cell's for that dough, in its kinematic mode
//! ([`robocook_sim::cell::SimCell::set_kinematic`]: the arm moves, the dough is not simulated); the dough after it is
//! the GNN's rollout, the candidates of a step batched.
//!
//! The output, `DIR/shard_NNNNN/` of `shard` sequences each (the last may be shorter):
//! - `start.npy` (B, 300, 3) float32: the dough before the tool's first action, world, m;
//! - `states.npy` (B, A, 300, 3): the dough after each of the tool's A actions;
//! - `actions.npy` (B, A, P): the actions' parameters (the tool's action space, `docs/models.md`);
//! - `shard.json`: the shard's sequences, and each one's start and prefix tools.
//!
//! Each shard is written to `shard_NNNNN.partial/` and renamed when complete, so an interrupted run resumes where it
//! stopped. `DIR/synth.json` holds the settings (a resumed run must use the same ones; more sequences extend it).
//! Sequence `i`'s draws come from the seed `seed * 1_000_003 + i`, whatever the shards' order or the number of
//! threads: the same settings give the same bytes.
use crate::collect::{check_settings_file, episode_seed};
use anyhow::{Context, Result, bail};
use nalgebra::{Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
use robocook_planner::model::{DynamicsModel, ModelRuntime};
use robocook_planner::motion::DryCell;
use robocook_sim::cell::CellConfig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The settings a synthesis is made with, as `synth.json` holds them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SynthSettings {
    /// The tool whose policy the data is for.
    pub tool: String,
    /// The SHA-256 of each model used, by tool (the tool's and the prefixes').
    pub models: BTreeMap<String, String>,
    /// The start clouds' files (empty: the real letters' initial doughs).
    pub starts: Vec<PathBuf>,
    /// Sequences in all.
    pub sequences: usize,
    /// Sequences per shard.
    pub shard: usize,
    /// The tool's actions per sequence.
    pub actions: usize,
    /// At most this many random actions of other learned tools before the tool's.
    pub prefix_max: usize,
    /// The seed of every draw.
    pub seed: u64,
    /// How the cell places the actions (the tool's motion).
    pub cell: CellConfig,
}

impl SynthSettings {
    /// The reference's counts for `tool`: 128 sequences per start, two actions each, no prefix (an empty `starts`
    /// means the five letters' initial doughs).
    pub fn new(tool: ToolKind) -> Self {
        Self {
            tool: tool.name().into(),
            models: BTreeMap::new(),
            starts: Vec::new(),
            sequences: 640,
            shard: 64,
            actions: 2,
            prefix_max: 0,
            seed: 0,
            cell: CellConfig::default(),
        }
    }
}

/// What a synthesis wrote.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Synthesized {
    /// Shards written now, and kept from before.
    pub shards_written: usize,
    /// Shards that were complete already.
    pub shards_kept: usize,
    /// Sequences written now.
    pub sequences: usize,
    /// Actions drawn again because the cell refused them (out of the arm's reach, or of the bounds).
    pub redrawn: usize,
    /// Seconds spent on the tool's motions and on the rollouts.
    pub motion_s: f64,
    /// Seconds spent in the GNN's rollouts.
    pub rollout_s: f64,
}

/// Particles per start cloud (the dynamics models' `n_dough`).
pub const START_PARTICLES: usize = 300;

/// The start clouds: each file a (300, 3) or (N, 300, 3) float32 `.npy`; none given: the initial doughs of the real
/// letters (`letters/*/initial/surface_300.npy`).
pub fn load_starts(files: &[PathBuf]) -> Result<Vec<Vec<Point3<f32>>>> {
    let files: Vec<PathBuf> = if files.is_empty() {
        let dir = robocook_core::data::real_data_dir().join("letters");
        let mut found: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path().join("initial/surface_300.npy")))
            .filter(|p| p.is_file())
            .collect();
        found.sort();
        if found.is_empty() {
            bail!("no letters/*/initial/surface_300.npy in {}: give --starts", dir.display());
        }
        found
    } else {
        files.to_vec()
    };
    let mut starts = Vec::new();
    for f in &files {
        let bytes = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
        let (shape, values) =
            robocook_core::io::npy_f32_from_bytes(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
        let clouds = match shape.as_slice() {
            [n, 3] if *n == START_PARTICLES => 1,
            [b, n, 3] if *n == START_PARTICLES && *b > 0 => *b,
            _ => {
                bail!("{}: shape {shape:?}, expected ({START_PARTICLES}, 3) or (N, {START_PARTICLES}, 3)", f.display())
            }
        };
        if values.iter().any(|v| !v.is_finite()) {
            bail!("{}: a coordinate is not finite", f.display());
        }
        for c in values.chunks(START_PARTICLES * 3).take(clouds) {
            starts.push(c.chunks(3).map(|p| Point3::new(p[0], p[1], p[2])).collect());
        }
    }
    Ok(starts)
}

/// The SHA-256 a model card in `dir` names for `tool`'s weights, or None when there is no card.
pub fn card_sha256(dir: &Path, tool: ToolKind) -> Result<Option<String>> {
    let path = dir.join(format!("{}.json", tool.name()));
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let card: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not a model card", path.display()))?;
    match card["sha256"].as_str() {
        Some(s) => Ok(Some(s.to_string())),
        None => bail!("{}: the card names no sha256", path.display()),
    }
}

/// One sequence as it is built: where it is, what it did.
#[derive(Clone, Debug)]
struct Sequence {
    /// Which start cloud.
    start: usize,
    /// The tools of its steps: the prefix's, then the tool's `actions` times.
    tools: Vec<ToolKind>,
    /// The dough now.
    dough: Vec<Point3<f32>>,
    /// The dough before the tool's first action.
    before: Vec<Point3<f32>>,
    /// The dough after each of the tool's actions, and the actions.
    after: Vec<Vec<Point3<f32>>>,
    actions: Vec<Vec<f32>>,
    rng: ChaCha8Rng,
}

/// Checks `settings` and `out/synth.json` (writing it for a new synthesis) with the models of `models_dir`; the
/// shards `out` does not hold yet.
pub fn plan(out: &Path, settings: &SynthSettings, models_dir: &Path) -> Result<Vec<usize>> {
    prepare(out, settings, models_dir).map(|(_, _, todo)| todo)
}

/// The tool, the settings with the models' digests, and the shards to do.
fn prepare(out: &Path, settings: &SynthSettings, models_dir: &Path) -> Result<(ToolKind, SynthSettings, Vec<usize>)> {
    let tool = ToolKind::from_name(&settings.tool)?;
    if settings.sequences == 0 || settings.shard == 0 || settings.actions == 0 {
        bail!("--sequences, --shard and --actions: at least one each");
    }
    settings.cell.validate()?;
    // the tool's model and the prefixes' (every learned tool with a card, the tool itself left out)
    let mut shas = BTreeMap::new();
    for t in ToolKind::ALL {
        let wanted = t == tool || (settings.prefix_max > 0 && crate::collect::reference_counts(t).is_some());
        if !wanted {
            continue;
        }
        match card_sha256(models_dir, t)? {
            Some(sha) => {
                shas.insert(t.name().to_string(), sha);
            }
            None if t == tool => {
                bail!("no dynamics model of {} in {} ({}.json)", t.name(), models_dir.display(), t.name())
            }
            None => {}
        }
    }
    let settings = SynthSettings { models: shas, ..settings.clone() };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    check_settings_file(
        &out.join("synth.json"),
        &settings,
        |s| s.sequences,
        |s, n| SynthSettings { sequences: n, ..s.clone() },
    )?;
    let shards = settings.sequences.div_ceil(settings.shard);
    let todo: Vec<usize> = (0..shards).filter(|&s| !shard_path(out, s).is_dir()).collect();
    Ok((tool, settings, todo))
}

/// Writes the synthetic data of `settings` into `out` (of the shards still to do, with `only`, those it names) with
/// the models of `models_dir` (loaded by `runtime`), resuming a run that stopped; `bar` counts sequences.
pub fn synthesize(
    out: &Path,
    settings: &SynthSettings,
    runtime: &dyn ModelRuntime,
    models_dir: &Path,
    only: Option<&[usize]>,
    bar: &indicatif::ProgressBar,
) -> Result<Synthesized> {
    let shards = settings.sequences.div_ceil(settings.shard.max(1));
    if let Some(s) = only.and_then(|o| o.iter().find(|&&s| s >= shards)) {
        bail!("--only {s}: the synthesis has shards 0 to {}", shards.saturating_sub(1));
    }
    let (tool, settings, mut todo) = prepare(out, settings, models_dir)?;
    let starts = load_starts(&settings.starts)?;
    let mut models: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
    for name in settings.models.keys() {
        let t = ToolKind::from_name(name)?;
        models.insert(t, runtime.dynamics(models_dir, t)?);
    }
    let prefix_tools: Vec<ToolKind> = models.keys().copied().filter(|t| *t != tool).collect();
    let asked = only.map_or(shards, |o| o.len());
    if let Some(only) = only {
        todo.retain(|s| only.contains(s));
    }
    let mut done = Synthesized { shards_kept: asked - todo.len(), ..Default::default() };
    bar.set_length(todo.iter().map(|&s| shard_range(&settings, s).len() as u64).sum());
    // one kinematic cell per worker thread and tool, the tool in hand
    let threads = rayon::current_num_threads().max(1);
    let mut cells: BTreeMap<ToolKind, Vec<DryCell>> = BTreeMap::new();
    for &t in models.keys() {
        let mut v = Vec::with_capacity(threads);
        for _ in 0..threads {
            v.push(DryCell::new(t, &settings.cell)?);
        }
        cells.insert(t, v);
    }
    for s in todo {
        let range = shard_range(&settings, s);
        let mut seqs: Vec<Sequence> = range
            .clone()
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(episode_seed(settings.seed, i));
                let start = rng.random_range(0..starts.len());
                let dough = turned(&starts[start], &mut rng);
                let prefix = if prefix_tools.is_empty() { 0 } else { rng.random_range(0..=settings.prefix_max) };
                let mut tools: Vec<ToolKind> =
                    (0..prefix).map(|_| prefix_tools[rng.random_range(0..prefix_tools.len())]).collect();
                tools.extend(std::iter::repeat_n(tool, settings.actions));
                Sequence { start, tools, before: dough.clone(), dough, after: vec![], actions: vec![], rng }
            })
            .collect();
        let steps = seqs.iter().map(|q| q.tools.len()).max().unwrap_or(0);
        for k in 0..steps {
            for (&t, model) in &models {
                let mine: Vec<usize> = (0..seqs.len()).filter(|&i| seqs[i].tools.get(k) == Some(&t)).collect();
                if mine.is_empty() {
                    continue;
                }
                let is_tool = t == tool;
                if is_tool {
                    for &i in &mine {
                        if seqs[i].actions.is_empty() {
                            seqs[i].before = seqs[i].dough.clone();
                        }
                    }
                }
                let t0 = std::time::Instant::now();
                let cells = cells.get_mut(&t).expect("a cell per model");
                let motions = draw_motions(cells, t, &mut seqs, &mine, &mut done.redrawn)?;
                done.motion_s += t0.elapsed().as_secs_f64();
                let t1 = std::time::Instant::now();
                let doughs: Vec<Vec<Point3<f32>>> = mine.iter().map(|&i| seqs[i].dough.clone()).collect();
                let keys: Vec<Vec<Vec<Point3<f32>>>> = motions.iter().map(|(_, k)| k.clone()).collect();
                let mut predicted = Vec::with_capacity(mine.len());
                for (d, kf) in doughs.chunks(ROLLOUT_BATCH).zip(keys.chunks(ROLLOUT_BATCH)) {
                    for mut r in model.rollout_batch(d, kf)? {
                        predicted.push(r.pop().context("an empty rollout")?);
                    }
                }
                done.rollout_s += t1.elapsed().as_secs_f64();
                for ((&i, (params, _)), p) in mine.iter().zip(motions).zip(predicted) {
                    if p.iter().any(|q| !q.iter().all(|c| c.is_finite())) {
                        bail!("{}'s rollout of sequence {} gave a non-finite particle", t.name(), range.start + i);
                    }
                    let q = &mut seqs[i];
                    if is_tool {
                        q.after.push(p.clone());
                        q.actions.push(params);
                    }
                    q.dough = p;
                }
            }
        }
        write_shard(out, s, range.start, tool, &seqs)?;
        done.shards_written += 1;
        done.sequences += seqs.len();
        bar.inc(seqs.len() as u64);
    }
    Ok(done)
}

/// An action's parameters and its tool's 16 keyframes.
type Motion = (Vec<f32>, Vec<Vec<Point3<f32>>>);

/// Candidates of one step rolled out in one call of the GNN.
const ROLLOUT_BATCH: usize = 16;

/// The shard `s`'s sequences.
fn shard_range(settings: &SynthSettings, s: usize) -> std::ops::Range<usize> {
    let lo = s * settings.shard;
    lo..(lo + settings.shard).min(settings.sequences)
}

/// The folder of shard `s` in `dir`.
pub fn shard_path(dir: &Path, s: usize) -> PathBuf {
    dir.join(format!("shard_{s:05}"))
}

/// `cloud` turned about z through its centre by an angle drawn from `rng` and shifted up to 1 cm in x and y, as the
/// collection places its blocks.
fn turned(cloud: &[Point3<f32>], rng: &mut impl Rng) -> Vec<Point3<f32>> {
    let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(0.0..std::f32::consts::TAU));
    let shift = Vector3::new(rng.random_range(-0.01..=0.01), rng.random_range(-0.01..=0.01), 0.0);
    let n = cloud.len().max(1) as f32;
    let c = cloud.iter().map(|p| p.coords).sum::<Vector3<f32>>() / n;
    let c = Vector3::new(c.x, c.y, 0.0);
    cloud.iter().map(|p| Point3::from(turn * (p.coords - c) + c + shift)).collect()
}

/// For the sequences `mine` (indices into `seqs`), each one's next action of `tool` drawn for its dough as it is, and
/// the tool's 16 keyframes of it: the work split over `cells` (one per thread), each sequence's draws its own.
fn draw_motions(
    cells: &mut [DryCell],
    tool: ToolKind,
    seqs: &mut [Sequence],
    mine: &[usize],
    redrawn: &mut usize,
) -> Result<Vec<Motion>> {
    // take the sequences' states out so that the threads own their share
    let mut work: Vec<(Vec<Point3<f32>>, ChaCha8Rng)> =
        mine.iter().map(|&i| (seqs[i].dough.clone(), seqs[i].rng.clone())).collect();
    let per = work.len().div_ceil(cells.len()).max(1);
    let results: Vec<Result<Vec<(Motion, usize)>>> = work
        .par_chunks_mut(per)
        .zip(cells.par_iter_mut())
        .map(|(chunk, cell)| {
            chunk
                .iter_mut()
                .map(|(dough, rng)| {
                    let mut again = 0;
                    let m = motion(cell, tool, dough, rng, &mut again)?;
                    Ok((m, again))
                })
                .collect()
        })
        .collect();
    let mut out = Vec::with_capacity(mine.len());
    for r in results {
        for (m, again) in r? {
            *redrawn += again;
            out.push(m);
        }
    }
    for (&i, (_, rng)) in mine.iter().zip(work) {
        seqs[i].rng = rng;
    }
    Ok(out)
}

/// One action of `tool` for `dough` (drawn as the collection draws, again while the cell refuses it or the arm
/// cannot carry it out, at most 100 times) and its 16 keyframes of the tool.
fn motion(
    cell: &mut DryCell,
    tool: ToolKind,
    dough: &[Point3<f32>],
    rng: &mut ChaCha8Rng,
    redrawn: &mut usize,
) -> Result<Motion> {
    let bounds = cell.bounds(dough)?;
    let mut last = String::new();
    for _ in 0..100 {
        let params: Vec<f32> =
            bounds.iter().map(|&[lo, hi]| if hi > lo { rng.random_range(lo..=hi) } else { lo }).collect();
        match cell.keyframes(dough, &params) {
            Ok(keys) => return Ok((params, keys)),
            Err(e) => {
                *redrawn += 1;
                last = e.to_string();
            }
        }
    }
    bail!("no action of {} the cell can carry out in 100 draws (the last refused: {last})", tool.name())
}

/// Writes one shard: to `shard_NNNNN.partial/`, renamed when whole.
fn write_shard(out: &Path, s: usize, first: usize, tool: ToolKind, seqs: &[Sequence]) -> Result<()> {
    let dir = shard_path(out, s);
    let partial = dir.with_extension("partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial).with_context(|| format!("removing {}", partial.display()))?;
    }
    std::fs::create_dir_all(&partial).with_context(|| format!("creating {}", partial.display()))?;
    let b = seqs.len();
    let a = seqs.first().map_or(0, |q| q.actions.len());
    let p = tool_spec(tool).action_space.params.len();
    let flat = |clouds: &mut dyn Iterator<Item = &Vec<Point3<f32>>>| -> Vec<f32> {
        clouds.flat_map(|c| c.iter().flat_map(|q| [q.x, q.y, q.z])).collect()
    };
    let n = START_PARTICLES;
    let start = flat(&mut seqs.iter().map(|q| &q.before));
    robocook_core::io::write_npy_f32(&partial.join("start.npy"), &[b, n, 3], &start)?;
    let states = flat(&mut seqs.iter().flat_map(|q| q.after.iter()));
    robocook_core::io::write_npy_f32(&partial.join("states.npy"), &[b, a, n, 3], &states)?;
    let actions: Vec<f32> = seqs.iter().flat_map(|q| q.actions.iter().flatten().copied()).collect();
    robocook_core::io::write_npy_f32(&partial.join("actions.npy"), &[b, a, p], &actions)?;
    let meta = serde_json::json!({
        "tool": tool.name(),
        "first_sequence": first,
        "sequences": b,
        "actions": a,
        "params": p,
        "param_names": tool_spec(tool).action_space.params.iter().map(|q| q.name).collect::<Vec<_>>(),
        "param_units": tool_spec(tool).action_space.params.iter().map(|q| q.unit).collect::<Vec<_>>(),
        "starts": seqs.iter().map(|q| q.start).collect::<Vec<_>>(),
        "prefix_tools": seqs.iter().map(|q| {
            q.tools[..q.tools.len() - a].iter().map(|t| t.name()).collect::<Vec<_>>()
        }).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&meta).expect("json") + "\n";
    std::fs::write(partial.join("shard.json"), text).with_context(|| format!("writing {}", partial.display()))?;
    std::fs::rename(&partial, &dir).with_context(|| format!("renaming {} to {}", partial.display(), dir.display()))
}
