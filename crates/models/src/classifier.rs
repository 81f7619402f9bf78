//! The tool classifier at run time: a TorchScript network exported by `python -m robocook.train.classifier`
//! (`models/classifier/tool_classifier.pt`) and its model card (`tool_classifier.json`), loaded through `tch`.
//!
//! The network takes the current and target clouds with their outward normals (computed here as in training, as the
//! policies' are) and returns the 15 tools' probabilities in the catalogue's order, which the card's class list
//! must follow.
use crate::dynamics::{load_weights, mismatch, network_shape};
use crate::policy::{forward_pairs, read_typed_card};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_planner::model::{ClassifierModel, ModelError};
use serde::Deserialize;
use std::path::Path;
use tch::CModule;

/// The card format this code reads.
pub const CLASSIFIER_CARD_FORMAT: &str = "robocook-classifier/1";

/// The card's and the weights' file stem in a classifier's folder.
pub const CLASSIFIER_NAME: &str = "tool_classifier";

/// The network's configuration as the card states it (`py/robocook/models/classifier.py`, `ClassifierConfig`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct ClassifierConfig {
    /// The classes, in the network's output order: the 15 tools' names in [`ToolKind::ALL`]'s order.
    pub classes: Vec<String>,
    /// Particles per cloud.
    pub n_points: usize,
}

/// The parts of the classifier's card this code needs.
#[derive(Clone, Debug, Deserialize)]
pub struct ClassifierCard {
    /// `robocook-classifier/1`.
    pub format: String,
    /// The TorchScript file, beside the card.
    pub weights: String,
    /// Its SHA-256 (hex).
    pub sha256: String,
    /// The network.
    pub config: ClassifierConfig,
}

/// A loaded tool classifier.
pub struct ToolClassifier {
    module: CModule,
    card: ClassifierCard,
}

impl std::fmt::Debug for ToolClassifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ToolClassifier").field("config", &self.card.config).finish()
    }
}

impl ToolClassifier {
    /// The classifier in `dir` (`tool_classifier.json` and the weights it names): the card read and checked (its
    /// format, its classes against the catalogue's), the weights' SHA-256 compared with the card's, and the
    /// network's shape (points per cloud, classes) with the card's.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let path = dir.join(format!("{CLASSIFIER_NAME}.json"));
        let card: ClassifierCard = read_typed_card(&path, CLASSIFIER_CARD_FORMAT, "the tool classifier's card")?;
        let names: Vec<&str> = ToolKind::ALL.iter().map(|t| t.name()).collect();
        if card.config.classes != names {
            return Err(mismatch(
                &path,
                format!(
                    "the card's classes {:?} are not the catalogue's 15 tools in order {names:?}",
                    card.config.classes
                ),
            ));
        }
        let weights = dir.join(&card.weights);
        let module = load_weights(&weights, &card.sha256)?;
        let shape = network_shape(&module, &weights, "tool classifier")?;
        let want = [card.config.n_points as i64, names.len() as i64];
        if shape != want {
            return Err(mismatch(
                &weights,
                format!("the network's shape (n_points, n_classes) {shape:?} does not match its card {want:?}"),
            ));
        }
        Ok(Self { module, card })
    }

    /// The card.
    pub fn card(&self) -> &ClassifierCard {
        &self.card
    }

    /// Per (current, target) pair, the 15 tools' probabilities (see [`ClassifierModel::probabilities_batch`]).
    pub fn probabilities_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        forward_pairs(&self.module, current, target, self.card.config.n_points, self.card.config.classes.len())
    }
}

impl ClassifierModel for ToolClassifier {
    fn probabilities_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        ToolClassifier::probabilities_batch(self, current, target)
    }
}
