//! `robocook-models`: the learned models at run time, through `tch` and the libtorch of the PyPI torch wheel
//! (`LIBTORCH_USE_PYTORCH=1`, `scripts/env.sh`). [`dynamics::Dynamics`] is a dynamics GNN exported by
//! `python -m robocook.train.dynamics`, [`policy::Policy`] a policy network exported by `python -m robocook.train.policy`,
//! [`classifier::ToolClassifier`] the tool classifier exported by `python -m robocook.train.classifier`;
//! [`TorchRuntime`] is the [`ModelRuntime`] the `robocook-torch` binary hands
//! the CLI. Nothing else in the workspace links libtorch: the planners and the executive see the models through
//! `robocook_planner::model`'s traits.
#![warn(missing_docs)]

pub mod classifier;
pub mod dynamics;
pub mod policy;

pub use classifier::{ClassifierCard, ToolClassifier};
pub use dynamics::{Dynamics, ModelCard, RolloutProfile, read_card};
pub use policy::{Policy, PolicyCard};

use robocook_core::ToolKind;
use robocook_planner::model::{ClassifierModel, DynamicsModel, ModelError, ModelRuntime, PolicyModel};
use std::path::Path;

/// libtorch's model runtime: loads each model with [`Dynamics::load`] (card checked, weights' SHA-256 and network
/// shape compared with it).
#[derive(Clone, Copy, Debug, Default)]
pub struct TorchRuntime;

impl ModelRuntime for TorchRuntime {
    fn dynamics(&self, dir: &Path, tool: ToolKind) -> Result<Box<dyn DynamicsModel>, ModelError> {
        Ok(Box::new(Dynamics::load(dir, tool)?))
    }

    fn policy(&self, dir: &Path, tool: ToolKind) -> Result<Box<dyn PolicyModel>, ModelError> {
        Ok(Box::new(Policy::load(dir, tool)?))
    }

    fn classifier(&self, dir: &Path) -> Result<Box<dyn ClassifierModel>, ModelError> {
        Ok(Box::new(ToolClassifier::load(dir)?))
    }
}
