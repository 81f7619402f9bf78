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
