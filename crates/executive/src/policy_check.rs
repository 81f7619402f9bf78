//! `robocook policy-check`: a tool's policy against CEM through its GNN on held-out synthetic pairs, the measure
//! of issue #29 ("rolling out the policy's action with the GNN lands within 10% of the Chamfer distance that
//! CEM+GNN reaches, with at least 100 times less planning time").
//!
//! The pairs are the synthesis' test split as `python -m robocook.train.policy` makes it (sequences whose number
//! ends in 9): (s0, s1), (s0, s2) and (s1, s2) of each, a pair whose first action left the dough as it was left
//! out. For each pair both planners give one action from the current dough towards the target; its result is the
//! tool's GNN rollout of the action (the tool's motion from the kinematic cell), scored by the Chamfer distance to
//! the target, beside the no-change guess's.
use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_planner::cem::{CemSettings, plan_action};
use robocook_planner::learned::policy_proposal;
use robocook_planner::model::{DynamicsModel, PolicyModel};
use robocook_planner::motion::KinematicMotion;
use std::path::Path;
use std::time::Instant;

/// One held-out pair.
#[derive(Clone, Debug)]
pub struct Pair {
    /// The synthetic sequence it is from.
    pub sequence: usize,
    /// The dough before.
    pub current: Vec<Point3<f32>>,
    /// The target.
    pub target: Vec<Point3<f32>>,
}

/// A pair's outcome.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PairRow {
    /// The synthetic sequence.
    pub sequence: usize,
    /// The no-change guess's Chamfer distance to the target, m.
    pub no_change_m: f64,
    /// The policy's action's, m (its `proposals[0]` likeliest weighed by the GNN).
    pub policy_m: f64,
    /// The same for each of `proposals`: (K, Chamfer distance m, decision time s).
    pub by_proposals: Vec<(usize, f64, f64)>,
    /// CEM's, m.
    pub cem_m: f64,
    /// The policy's decision time, s: its forward pass and the GNN's rollout of its action (of its `--proposals`
    /// likeliest, batched, and the choice among them).
    pub policy_s: f64,
    /// CEM's, s.
    pub cem_s: f64,
    /// Actions CEM rolled out.
    pub cem_evaluations: usize,
}

/// Pairs whose first action moved the dough's particles less than this on average are left out (the training's
/// threshold).
pub const MIN_MOTION_M: f32 = 2e-4;

fn read(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    robocook_core::io::npy_f32_from_bytes(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn cloud(v: &[f32]) -> Vec<Point3<f32>> {
    v.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect()
}

/// The held-out pairs of the synthesis in `dir` for `tool`, at most `limit`, in sequence order.
pub fn held_out_pairs(dir: &Path, tool: ToolKind, limit: usize) -> Result<Vec<Pair>> {
    let mut shards: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("shard_")))
        .filter(|p| p.extension().is_none())
        .collect();
    shards.sort();
    if shards.is_empty() {
        bail!("{}: no shard_* folders (run robocook synth first)", dir.display());
    }
    let mut pairs = Vec::new();
    for s in shards {
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(s.join("shard.json")).with_context(|| format!("reading {}", s.display()))?,
        )
        .with_context(|| format!("{}: shard.json", s.display()))?;
        if meta["tool"].as_str() != Some(tool.name()) {
            bail!("{}: a shard of {}, not {}", s.display(), meta["tool"], tool.name());
        }
        let first = meta["first_sequence"].as_u64().context("shard.json: no first_sequence")? as usize;
        let (shape, start) = read(&s.join("start.npy"))?;
        let (sshape, states) = read(&s.join("states.npy"))?;
        let (b, n) = (shape[0], shape[1]);
        let a = sshape[1];
        for i in 0..b {
            if (first + i) % 10 != 9 {
                continue;
            }
            let mut chain = vec![cloud(&start[i * n * 3..(i + 1) * n * 3])];
            for k in 0..a {
                let o = (i * a + k) * n * 3;
                chain.push(cloud(&states[o..o + n * 3]));
            }
            for x in 0..chain.len() - 1 {
                let moved = robocook_planner::motion::mean_travel(&chain[x], &chain[x + 1]);
                if moved < MIN_MOTION_M {
                    continue;
                }
                for y in x + 1..(x + 3).min(chain.len()) {
                    pairs.push(Pair { sequence: first + i, current: chain[x].clone(), target: chain[y].clone() });
                    if pairs.len() >= limit {
                        return Ok(pairs);
                    }
                }
            }
        }
    }
    Ok(pairs)
}

/// The policy (for each of `proposals`, its K likeliest actions weighed by the GNN; at least one) and CEM on each
/// pair; `each` after each pair.
pub fn check(
    policy: &dyn PolicyModel,
    model: &dyn DynamicsModel,
    motion: &mut KinematicMotion,
    pairs: &[Pair],
    cem: &CemSettings,
    proposals: &[usize],
    mut each: impl FnMut(&PairRow),
) -> Result<Vec<PairRow>> {
    let mut rows = Vec::with_capacity(pairs.len());
    for (k, p) in pairs.iter().enumerate() {
        let chamfer = |a: &[Point3<f32>]| robocook_graph::metrics::chamfer(a, &p.target);
        let mut by_proposals = Vec::with_capacity(proposals.len());
        for &k in proposals {
            let t0 = Instant::now();
            let picked = policy_proposal(policy, model, motion, &p.current, &p.target, k);
            let s = t0.elapsed().as_secs_f64();
            let m = match picked {
                Ok(best) => chamfer(&best.predicted)?,
                // no action the arm can carry out leaves the dough as it is
                Err(_) => chamfer(&p.current)?,
            };
            by_proposals.push((k, m, s));
        }
        let (_, policy_m, policy_s) = by_proposals[0];
        let t0 = Instant::now();
        let found = plan_action(model, motion, &p.current, &p.target, &CemSettings { seed: k as u64, ..cem.clone() })?;
        let cem_s = t0.elapsed().as_secs_f64();
        let row = PairRow {
            sequence: p.sequence,
            no_change_m: chamfer(&p.current)?,
            policy_m,
            by_proposals,
            cem_m: chamfer(&found.predicted)?,
            policy_s,
            cem_s,
            cem_evaluations: found.evaluations,
        };
        each(&row);
        rows.push(row);
    }
    Ok(rows)
}
