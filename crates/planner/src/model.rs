//! The learned models as the planners and the executive use them, without saying how they run: a
//! [`DynamicsModel`] rolls candidate actions out, and a [`ModelRuntime`] loads the models from their cards. The one
//! runtime is libtorch's (`robocook-models`, through `tch`); keeping it behind these traits keeps libtorch out of
//! every crate and binary that does not run a model, so `robocook --help` does not pay for loading it.
use nalgebra::Point3;
use robocook_core::ToolKind;
use std::path::{Path, PathBuf};

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The card or the weights file is missing or unreadable.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The card and the weights do not belong together, or the card does not describe the tool asked for.
    #[error("{path}: {reason}")]
    Mismatch {
        /// The weights or card.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// Inputs of the wrong size or with non-finite values.
    #[error("bad input: {0}")]
    Input(String),
    /// The graph or normals of a step could not be built.
    #[error("graph: {0}")]
    Graph(#[from] robocook_graph::GraphError),
    /// libtorch failed while running the network.
    #[error("torch: {0}")]
    Torch(String),
    /// This program cannot run learned models: it was built without libtorch (`robocook` runs them through its
    /// sibling binary `robocook-torch`).
    #[error("no model runtime in this program: {0}")]
    NoRuntime(String),
}

/// Per candidate, the predicted dough after each step.
pub type Rollouts = Vec<Vec<Vec<Point3<f32>>>>;

/// A learned dynamics model of one tool.
pub trait DynamicsModel {
    /// The tool it models.
    fn tool(&self) -> ToolKind;

    /// Rolls B candidates out together. `dough[b]`: the dough at the first keyframe (the card's `n_dough`
    /// particles); `tool[b]`: the tool's particles at that keyframe and each later one, `S t + 1` keyframes (16 for a
    /// whole action). Returns per candidate the S predicted doughs, one per step of `t` keyframes.
    fn rollout_batch(&self, dough: &[Vec<Point3<f32>>], tool: &[Vec<Vec<Point3<f32>>>])
    -> Result<Rollouts, ModelError>;

    /// One candidate's rollout (see [`DynamicsModel::rollout_batch`]).
    fn rollout(&self, dough: &[Point3<f32>], tool: &[Vec<Point3<f32>>]) -> Result<Vec<Vec<Point3<f32>>>, ModelError> {
        let mut out = self.rollout_batch(&[dough.to_vec()], &[tool.to_vec()])?;
        Ok(out.swap_remove(0))
    }

    /// One candidate's rollout (as [`DynamicsModel::rollout`]) and the gradient of its end's [`crate::cem::cost`]
    /// to `target` with respect to every tool particle at every keyframe, through the network (each step's graph
    /// and normals held fixed, as the reference's gradient planner does). A model without gradients says so.
    fn rollout_gradient(
        &self,
        _dough: &[Point3<f32>],
        _tool: &[Vec<Point3<f32>>],
        _target: &[Point3<f32>],
    ) -> Result<RolloutGradient, ModelError> {
        Err(ModelError::Input(format!("the dynamics model of {} has no gradients", self.tool().name())))
    }
}

/// [`DynamicsModel::rollout_gradient`]'s result.
#[derive(Clone, Debug)]
pub struct RolloutGradient {
    /// The dough predicted at the rollout's end.
    pub predicted: Vec<Point3<f32>>,
    /// Its [`crate::cem::cost`] to the target, m.
    pub cost: f64,
    /// d cost / d (each keyframe's tool particles), per keyframe per particle.
    pub tool_gradient: Vec<Vec<nalgebra::Vector3<f32>>>,
}

/// The gradient of [`crate::cem::cost`] (Chamfer + exact EMD of `a` to `b`) with respect to `a`'s points, each
/// nearest neighbour and the EMD's matching held fixed (a subgradient where a distance is zero). The two clouds
/// are checked as the cost checks them.
pub fn cost_gradient(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<(f64, Vec<nalgebra::Vector3<f32>>), ModelError> {
    use nalgebra::Vector3;
    let emd = robocook_graph::metrics::emd(a, b)?;
    let chamfer = robocook_graph::metrics::chamfer(a, b)?;
    let unit = |d: Vector3<f32>| {
        let n = d.norm();
        if n > 0.0 { d / n } else { Vector3::zeros() }
    };
    let nearest = |p: &Point3<f32>, cloud: &[Point3<f32>]| -> usize {
        let mut best = (f32::INFINITY, 0);
        for (j, q) in cloud.iter().enumerate() {
            let d = (p - q).norm_squared();
            if d < best.0 {
                best = (d, j);
            }
        }
        best.1
    };
    let (na, nb) = (a.len() as f32, b.len() as f32);
    let mut grad = vec![Vector3::zeros(); a.len()];
    for (i, p) in a.iter().enumerate() {
        // a's mean distance to its nearest in b, and the EMD's matched distance
        grad[i] += unit(p - b[nearest(p, b)]) / na + unit(p - b[emd.assignment[i]]) / na;
    }
    for q in b {
        // b's mean distance to its nearest in a moves that point of a
        let i = nearest(q, a);
        grad[i] += unit(a[i] - q) / nb;
    }
    Ok((chamfer + emd.mean_distance_m, grad))
}

/// How a tool moves for an action on a dough as the planner sees it: what a dynamics model takes besides the dough.
/// The executive's is the simulated cell's motion in kinematic mode (the arm and tool as in the action, the dough not
/// simulated).
pub trait ToolMotion {
    /// The tool's particles at the action's 16 keyframes, for the action `params` of `tool` on `dough` (the
    /// perceived particles, from which the cell places the action).
    fn keyframes(
        &mut self,
        dough: &[Point3<f32>],
        tool: ToolKind,
        params: &[f32],
    ) -> Result<Vec<Vec<Point3<f32>>>, ModelError>;

    /// `tool`'s action space for `dough`: [lo, hi] per parameter.
    fn bounds(&mut self, dough: &[Point3<f32>], tool: ToolKind) -> Result<Vec<[f32; 2]>, ModelError>;
}

/// A learned policy of one tool: from the dough as it is and a target, the tool's action in one forward pass.
pub trait PolicyModel {
    /// The tool it acts with.
    fn tool(&self) -> ToolKind;

    /// The action parameters' names, in the tool's action space's order.
    fn params(&self) -> &[String];

    /// One action per (current, target) pair, B pairs together: each cloud the card's `n_points` particles (300),
    /// world frame, m. The actions are in the tool's action space, relative to the current dough's centre.
    fn act_batch(&self, current: &[Vec<Point3<f32>>], target: &[Vec<Point3<f32>>])
    -> Result<Vec<Vec<f32>>, ModelError>;

    /// One pair's action (see [`PolicyModel::act_batch`]).
    fn act(&self, current: &[Point3<f32>], target: &[Point3<f32>]) -> Result<Vec<f32>, ModelError> {
        let mut out = self.act_batch(&[current.to_vec()], &[target.to_vec()])?;
        Ok(out.swap_remove(0))
    }

    /// Up to `k` actions per pair from the policy's output distribution, likeliest first, the first its own action
    /// ([`PolicyModel::act_batch`]'s). This default proposes that one alone.
    fn propose_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
        _k: usize,
    ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
        Ok(self.act_batch(current, target)?.into_iter().map(|a| vec![a]).collect())
    }
}

/// The tool classifier: from the dough as it is and a target, how likely each of the 15 tools is the one to use next.
pub trait ClassifierModel {
    /// Per (current, target) pair, B pairs together (each cloud 300 particles, world frame, m): the 15 tools'
    /// probabilities in [`ToolKind::ALL`]'s order.
    fn probabilities_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError>;

    /// One pair's probabilities (see [`ClassifierModel::probabilities_batch`]).
    fn probabilities(&self, current: &[Point3<f32>], target: &[Point3<f32>]) -> Result<Vec<f32>, ModelError> {
        let mut out = self.probabilities_batch(&[current.to_vec()], &[target.to_vec()])?;
        Ok(out.swap_remove(0))
    }
}

/// Loads learned models from their model cards.
pub trait ModelRuntime {
    /// The dynamics model of `tool` in `dir` (`<tool>.json` and the weights it names), checked against its card.
    fn dynamics(&self, dir: &Path, tool: ToolKind) -> Result<Box<dyn DynamicsModel>, ModelError>;

    /// The policy of `tool` in `dir` (`<tool>.json` and the weights it names), checked against its card.
    fn policy(&self, dir: &Path, tool: ToolKind) -> Result<Box<dyn PolicyModel>, ModelError>;

    /// The tool classifier in `dir` (`tool_classifier.json` and the weights it names), checked against its card.
    fn classifier(&self, dir: &Path) -> Result<Box<dyn ClassifierModel>, ModelError>;
}
