//! `robocook-planner`: given the dough as perceived and the goal, the next tool and its action. The executive calls a
//! [`Planner`] each time it has perceived the dough; [`Replay`] plays back a recorded action sequence (the real
//! letters' stages, `assets/robocook-real/letters/X/stages`), and a task's scripted planner (the dumpling's,
//! `robocook_executive::tasks::dumpling`) implements the same trait. The learned models are seen through [`model`]'s
//! traits, so that nothing here links libtorch; the tools' motion for a planned action is the simulated cell's in
//! kinematic mode ([`motion`]).
#![warn(missing_docs)]
pub mod cem;
pub mod lbfgs;
pub mod learned;
pub mod model;
pub mod motion;

use nalgebra::Point3;
use robocook_core::{Action, ToolKind};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Why a planner could not plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A recorded sequence could not be read: the folder, the file or its contents are not what [`Replay`] reads.
    #[error("{path}: {reason}")]
    Recording {
        /// The file or folder.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A precoded planner found no action for the dough as it is.
    #[error("planning {tool}: {reason}")]
    Plan {
        /// The tool planned for.
        tool: &'static str,
        /// Why not.
        reason: String,
    },
}

/// What a planner wants next.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// An action with its tool.
    Act(Action),
    /// The scraps of the last cut cleared off the table (the knife's excess, the ring around the circle cutter's
    /// skin): a person's job in the real cell, between the robot's stages.
    ClearScraps,
    /// The goal is reached.
    Done,
}

impl Step {
    /// The action, if this is one.
    pub fn action(&self) -> Option<&Action> {
        match self {
            Step::Act(a) => Some(a),
            _ => None,
        }
    }
}

/// Chooses the next step.
pub trait Planner {
    /// The next step for the dough's `particles` (the 300 perceived surface particles) with `held` in the gripper.
    fn plan(&mut self, particles: &[Point3<f32>], held: Option<ToolKind>) -> Result<Step, PlanError>;
}

/// Plays back a fixed action sequence, whatever the dough looks like.
#[derive(Clone, Debug)]
pub struct Replay {
    actions: VecDeque<Action>,
}

impl Replay {
    /// A replay of `actions`, first to last.
    pub fn new(actions: Vec<Action>) -> Self {
        Self { actions: actions.into() }
    }

    /// The actions of a recorded run's stages: `dir` holds one folder per stage, `NNN_tool` (stage `000`, the initial
    /// state, has none), each with `actions.npy`, a float32 `(k, n)` array of the k actions that tool ran, in the
    /// tool's action-space order. Stages play in the order of their numbers.
    pub fn from_stages(dir: &Path) -> Result<Self, PlanError> {
        let err = |path: &Path, reason: String| PlanError::Recording { path: path.to_path_buf(), reason };
        let mut stages: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
            .map_err(|e| err(dir, e.to_string()))?
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_dir())
            .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
            .filter(|(name, _)| name.contains('_'))
            .collect();
        stages.sort();
        if stages.is_empty() {
            return Err(err(dir, "no stage folders (NNN_tool) with actions".into()));
        }
        let mut actions = Vec::new();
        for (_, path) in stages {
            actions.extend(stage_actions(&path)?);
        }
        Ok(Self::new(actions))
    }

    /// The actions still to play.
    pub fn remaining(&self) -> impl Iterator<Item = &Action> {
        self.actions.iter()
    }
}

/// The actions of one recorded stage: the folder `NNN_tool` names the tool, its `actions.npy` holds one row of the
/// tool's parameters per action, in order.
pub fn stage_actions(path: &Path) -> Result<Vec<Action>, PlanError> {
    let err = |path: &Path, reason: String| PlanError::Recording { path: path.to_path_buf(), reason };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tool_name = name.split_once('_').map(|(_, t)| t).unwrap_or_default();
    let tool = ToolKind::from_name(tool_name).map_err(|e| err(path, e.to_string()))?;
    let file = path.join("actions.npy");
    let bytes = std::fs::read(&file).map_err(|e| err(&file, e.to_string()))?;
    let (shape, values) = robocook_core::io::npy_f32_from_bytes(&bytes).map_err(|e| err(&file, e))?;
    let n = robocook_core::tool::tool_spec(tool).action_space.params.len();
    if shape.len() != 2 || shape[1] != n {
        return Err(err(&file, format!("expected (k, {n}) parameters of {}, got {shape:?}", tool.name())));
    }
    if let Some(v) = values.iter().find(|v| !v.is_finite()) {
        return Err(err(&file, format!("a parameter is {v}")));
    }
    Ok(values.chunks(n).map(|p| Action { tool, params: p.to_vec() }).collect())
}

impl Planner for Replay {
    fn plan(&mut self, _particles: &[Point3<f32>], _held: Option<ToolKind>) -> Result<Step, PlanError> {
        Ok(self.actions.pop_front().map_or(Step::Done, Step::Act))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_actions(dir: &Path, stage: &str, shape: [usize; 2], values: &[f32]) {
        let d = dir.join(stage);
        std::fs::create_dir_all(&d).unwrap();
        robocook_core::io::write_npy_f32(&d.join("actions.npy"), &shape, values).unwrap();
    }

    #[test]
    fn replays_the_stages_in_order() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("000")).unwrap();
        write_actions(dir.path(), "002_punch_circle", [1, 3], &[0.0, 0.0, 0.005]);
        write_actions(dir.path(), "001_gripper_sym_plane", [2, 3], &[0.0, 0.0, 0.036, 0.0, 1.57, 0.036]);
        let mut r = Replay::from_stages(dir.path()).unwrap();
        let tools: Vec<ToolKind> = r.remaining().map(|a| a.tool).collect();
        assert_eq!(tools, [ToolKind::GripperSymPlane, ToolKind::GripperSymPlane, ToolKind::PunchCircle]);
        let mut next = || r.plan(&[], None).unwrap().action().cloned().unwrap();
        assert_eq!(next().params, [0.0, 0.0, 0.036]);
        assert_eq!(next().params, [0.0, 1.57, 0.036]);
        assert_eq!(next().tool, ToolKind::PunchCircle);
        assert_eq!(r.plan(&[], None).unwrap(), Step::Done, "then the goal is reached");
    }

    #[test]
    fn bad_recordings_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(Replay::from_stages(dir.path()), Err(PlanError::Recording { .. })), "no stages");
        assert!(matches!(Replay::from_stages(&dir.path().join("missing")), Err(PlanError::Recording { .. })));
        write_actions(dir.path(), "001_press_square", [1, 2], &[0.0, 0.0]);
        let e = Replay::from_stages(dir.path()).unwrap_err().to_string();
        assert!(e.contains("expected (k, 3)"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        write_actions(dir.path(), "001_spoon", [1, 2], &[0.0, 0.0]);
        assert!(matches!(Replay::from_stages(dir.path()), Err(PlanError::Recording { .. })), "unknown tool");
    }

    #[test]
    fn replays_the_real_letter_r() {
        let dir = robocook_core::data::real_data_dir().join("letters/R/stages");
        let r = Replay::from_stages(&dir).unwrap();
        let got: Vec<(ToolKind, usize)> = r.remaining().map(|a| (a.tool, a.params.len())).collect();
        assert_eq!(got, [(ToolKind::GripperSymRod, 3), (ToolKind::PunchCircle, 3)]);
    }
}
