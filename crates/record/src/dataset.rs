//! The training samples of a dynamics model from a data-collection episode (`robocook collect`): for each action, 16
//! keyframes spaced by equal cumulative tool displacement, each perceived from its camera frame as a real cell would
//! be (the observed particles, not the simulator's), with the tool's particles; the same action's end seen a second
//! time (other camera noise and sampling), and the simulator's particles at the end for evaluation.
use crate::recording::{RecordError, read_frames, read_run};
use nalgebra::Point3;
use robocook_core::{Action, ToolKind};
use robocook_perception::{Perception, PerceptionError, PerceptionParams};
use std::path::Path;

/// Why an episode gave no samples.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The recording could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A keyframe could not be perceived.
    #[error("{episode}, action {sequence}, frame {frame}: {source}")]
    Perception {
        /// The episode file.
        episode: String,
        /// Which action.
        sequence: usize,
        /// Which frame.
        frame: u64,
        /// What perception said.
        source: PerceptionError,
    },
    /// The episode's marks, frames and actions do not fit together.
    #[error("{episode}: {reason}")]
    Malformed {
        /// The episode file.
        episode: String,
        /// What does not fit.
        reason: String,
    },
}

/// One action of an episode as a training sample.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Which action of the episode (0-based).
    pub sequence: usize,
    /// The action.
    pub action: Action,
    /// The tool's travel at each keyframe since the action began, m (0 first, the whole action's last).
    pub travel_m: Vec<f32>,
    /// The recorded frame numbers the keyframes are.
    pub frames: Vec<u64>,
    /// The perceived dough at each keyframe (`n_particles` each, 300 by default), world, m.
    pub particles: Vec<Vec<Point3<f32>>>,
    /// The held tool's particles at each keyframe, world, m. The first and last keyframes' are the tool where its
    /// motion near the dough begins and ends (the first and last frames during the action), not where the start
    /// and end frames saw it (on its way, lifted clear).
    pub tool_particles: Vec<Vec<Point3<f32>>>,
    /// The action's end perceived again from the second frame of it (other camera noise and sampling seed): with
    /// the last keyframe, two independent observations of one result.
    pub end_again: Vec<Point3<f32>>,
    /// The simulator's particles at the end (ground truth, for evaluation only), if recorded.
    pub true_end: Option<Vec<Point3<f32>>>,
}

/// `k` indices into frames whose tool travel is `travel` (non-decreasing, the first 0): the frame nearest each of `k`
/// travels equally spaced from the first frame's to the last's, the first and the last frames included. With fewer
/// frames than `k` some repeat.
pub fn keyframe_indices(travel: &[f32], k: usize) -> Vec<usize> {
    let (Some(&first), Some(&last)) = (travel.first(), travel.last()) else { return Vec::new() };
    if k == 0 {
        return Vec::new();
    }
    if k == 1 {
        return vec![travel.len() - 1];
    }
    (0..k)
        .map(|j| {
            let want = first + (last - first) * j as f32 / (k - 1) as f32;
            // the nearest frame: the first at or past `want`, or the one before it if nearer
            let after = travel.partition_point(|&t| t < want).min(travel.len() - 1);
            if after > 0 && (want - travel[after - 1]).abs() <= (travel[after] - want).abs() {
                after - 1
            } else {
                after
            }
        })
        .collect()
}

/// The samples of one episode: each action's `keyframes` frames (the action's start, which is the previous action's
/// end unless the episode marks a new start, its frames along the way, its end) perceived with `params`: a fresh
/// pipeline per action, perceiving each of the action's frames in order.
pub fn episode_samples(path: &Path, keyframes: usize, params: &PerceptionParams) -> Result<Vec<Sample>, DatasetError> {
    let episode = path.display().to_string();
    let malformed = |reason: String| DatasetError::Malformed { episode: episode.clone(), reason };
    let run = read_run(path)?;
    let frames = read_frames(path)?;
    if frames.is_empty() {
        return Err(malformed("no camera frames: not a collection episode (robocook collect)".into()));
    }
    let mut samples = Vec::new();
    let mut start: Option<usize> = None;
    let mut during: Vec<usize> = Vec::new();
    let mut end: Option<usize> = None;
    for (i, f) in frames.iter().enumerate() {
        let Some(mark) = &f.mark else { return Err(malformed(format!("frame {i} has no mark"))) };
        let phase = mark["phase"].as_str().unwrap_or_default();
        let sequence = mark["sequence"].as_u64().unwrap_or(u64::MAX) as usize;
        match phase {
            "start" => {
                start = Some(i);
                during.clear();
            }
            "during" => during.push(i),
            "end" => end = Some(i),
            "end_repeat" => {
                let (Some(s), Some(e)) = (start, end) else {
                    return Err(malformed(format!("action {sequence} ends without a start")));
                };
                if sequence != samples.len() {
                    return Err(malformed(format!("action {sequence} where {} was due", samples.len())));
                }
                let action = run
                    .actions
                    .get(sequence)
                    .and_then(|a| {
                        let tool = ToolKind::from_name(a["tool"].as_str()?).ok()?;
                        let params: Option<Vec<f32>> =
                            a["params"].as_array()?.iter().map(|v| v.as_f64().map(|x| x as f32)).collect();
                        Some(Action { tool, params: params? })
                    })
                    .ok_or_else(|| malformed(format!("no action recorded for action {sequence}")))?;
                let chain: Vec<usize> = std::iter::once(s).chain(during.iter().copied()).chain([e]).collect();
                let travel_of = |j: usize| {
                    if j == s {
                        0.0
                    } else {
                        frames[j].mark.as_ref().and_then(|m| m["tool_travel_m"].as_f64()).unwrap_or(0.0) as f32
                    }
                };
                let travel: Vec<f32> = chain.iter().map(|&j| travel_of(j)).collect();
                let picked: Vec<usize> = keyframe_indices(&travel, keyframes).into_iter().map(|j| chain[j]).collect();
                let mut perception = Perception::new(params.clone()).map_err(|source| DatasetError::Perception {
                    episode: episode.clone(),
                    sequence,
                    frame: 0,
                    source,
                })?;
                let perceive = |j: usize, perception: &mut Perception| {
                    perception.perceive_frame(&frames[j].frame).map_err(|source| DatasetError::Perception {
                        episode: episode.clone(),
                        sequence,
                        frame: frames[j].frame.frame_id,
                        source,
                    })
                };
                // every frame of the action in order, so that the frame-consistency rule (the previous particles
                // kept while the tool does not touch the dough) compares with the frame before, not the keyframe
                let mut seen = std::collections::BTreeMap::new();
                let (mut first_tool, mut last_tool) = (None, None);
                for (c, &j) in chain.iter().enumerate() {
                    let p = perceive(j, &mut perception)?;
                    if c == 1 {
                        first_tool = Some(p.tool_particles.clone());
                    }
                    if c >= 1 && c + 2 == chain.len() {
                        last_tool = Some(p.tool_particles.clone());
                    }
                    if picked.contains(&j) {
                        seen.insert(j, p);
                    }
                }
                let (particles, mut tool_particles): (Vec<_>, Vec<_>) =
                    picked.iter().map(|j| (seen[j].particles.clone(), seen[j].tool_particles.clone())).unzip();
                // The start frame shows the dough before the action with the tool wherever it was then (lifted
                // off the last action, or still on its way), and the end frame the dough after it with the tool
                // lifted clear: the first and last keyframes take the tool where its motion near the dough begins
                // and ends, the first and last frames during the action (frames are taken while the dough is in
                // the tool's reach), so that the keyframes' tool motion is the motion that shaped the dough.
                if let (Some(tool), Some(k0)) = (first_tool, tool_particles.first_mut()) {
                    *k0 = tool;
                }
                if let (Some(tool), Some(k1)) = (last_tool, tool_particles.last_mut()) {
                    *k1 = tool;
                }
                let mut fresh = Perception::new(params.clone()).expect("checked above");
                let end_again = perceive(i, &mut fresh)?.particles;
                let t_end = frames[e].frame.timestamp_s;
                let true_end =
                    run.true_particles.iter().find(|(t, _)| (t - t_end).abs() < 1e-6).map(|(_, p)| p.clone());
                samples.push(Sample {
                    sequence,
                    action,
                    travel_m: picked.iter().map(|&j| travel_of(j)).collect(),
                    frames: picked.iter().map(|&j| frames[j].frame.frame_id).collect(),
                    particles,
                    tool_particles,
                    end_again,
                    true_end,
                });
                // the next action starts where this one ended, unless the episode marks a new start
                start = Some(e);
                during.clear();
                end = None;
            }
            other => return Err(malformed(format!("frame {i}: unknown phase '{other}'"))),
        }
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyframes_are_spaced_by_equal_travel_and_keep_both_ends() {
        // a slow start, then fast: equal travel, not equal frame counts
        let travel: Vec<f32> =
            (0..=40).map(|i| if i < 20 { i as f32 * 0.0005 } else { 0.01 + (i - 20) as f32 * 0.005 }).collect();
        let k = keyframe_indices(&travel, 16);
        assert_eq!(k.len(), 16);
        assert_eq!((k[0], k[15]), (0, 40));
        assert!(k.windows(2).all(|w| w[0] <= w[1]), "{k:?}");
        // most keyframes fall where the tool moves most
        assert!(k.iter().filter(|&&i| i >= 20).count() >= 12, "{k:?}");
        let total = travel[40];
        for (j, &i) in k.iter().enumerate() {
            let want = total * j as f32 / 15.0;
            assert!((travel[i] - want).abs() <= 0.0026, "keyframe {j}: {} for {want}", travel[i]);
        }
        // fewer frames than keyframes: they repeat, in order
        let k = keyframe_indices(&[0.0, 0.01, 0.02], 16);
        assert_eq!((k.len(), k[0], k[15]), (16, 0, 2));
        assert!(keyframe_indices(&[], 16).is_empty());
        assert_eq!(keyframe_indices(&[0.0, 0.3], 1), vec![1]);
    }
}
