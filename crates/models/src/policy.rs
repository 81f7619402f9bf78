//! The learned policies at run time: a TorchScript policy network exported by `python -m robocook.train.policy`
//! (`models/policy/<tool>.pt`) and its model card (`<tool>.json`), loaded through `tch`.
//!
//! The network takes the current and target clouds with their outward normals and returns the action; the normals
//! are computed here as in training ([`robocook_graph::normals::particle_normals`], 1 cm, 8 neighbours: what
//! `robocook.graph.normals` runs in Python). The card's `input_contract` says the same.
use crate::dynamics::{file_err, load_weights, mismatch, network_shape, torch};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_planner::model::{ModelError, PolicyModel};
use serde::Deserialize;
use std::path::Path;
use tch::{CModule, Kind, Tensor};

/// The card format this code reads.
pub const POLICY_CARD_FORMAT: &str = "robocook-policy/1";

/// The normals' neighbourhood radius, m, and neighbour count (the policy's training data's).
pub const NORMAL_RADIUS_M: f32 = 0.01;
/// See [`NORMAL_RADIUS_M`].
pub const NORMAL_K: usize = 8;

/// The network's configuration as the card states it (`py/robocook/models/policy.py`, `PolicyConfig`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct PolicyConfig {
    /// The tool's name.
    pub tool: String,
    /// The action's parameter names, in order.
    pub params: Vec<String>,
    /// Per parameter: an angle.
    pub rotation: Vec<bool>,
    /// Per parameter: the training data's lowest and highest value (the bins span them).
    pub lo: Vec<f32>,
    /// See `lo`.
    pub hi: Vec<f32>,
    /// Particles per cloud.
    pub n_points: usize,
    /// Bins per parameter.
    pub bins: Vec<usize>,
}

/// The parts of a policy's card this code needs.
#[derive(Clone, Debug, Deserialize)]
pub struct PolicyCard {
    /// `robocook-policy/1`.
    pub format: String,
    /// The tool.
    pub tool: String,
    /// The TorchScript file, beside the card.
    pub weights: String,
    /// Its SHA-256 (hex).
    pub sha256: String,
    /// The network.
    pub config: PolicyConfig,
}

/// A loaded policy.
pub struct Policy {
    module: CModule,
    card: PolicyCard,
    kind: ToolKind,
}

impl std::fmt::Debug for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Policy").field("tool", &self.card.tool).field("config", &self.card.config).finish()
    }
}

impl Policy {
    /// The policy of `tool` in `dir` (`<tool>.json` and the weights it names): the card read and checked (its
    /// format, tool and action space against the catalogue's), the weights' SHA-256 compared with the card's, and
    /// the network's shape (points per cloud, parameters) with the card's.
    pub fn load(dir: &Path, tool: ToolKind) -> Result<Self, ModelError> {
        let path = dir.join(format!("{}.json", tool.name()));
        let card: PolicyCard = read_typed_card(&path, POLICY_CARD_FORMAT, "a policy's card")?;
        if card.tool != tool.name() || card.config.tool != tool.name() {
            return Err(mismatch(&path, format!("the card is for {:?}, not {:?}", card.tool, tool.name())));
        }
        let names: Vec<&str> =
            robocook_core::tool::tool_spec(tool).action_space.params.iter().map(|p| p.name).collect();
        let c = &card.config;
        let p = names.len();
        if c.params != names || [c.rotation.len(), c.lo.len(), c.hi.len(), c.bins.len()] != [p; 4] {
            return Err(mismatch(
                &path,
                format!("the card's action parameters {:?} are not {}'s {names:?}", c.params, tool.name()),
            ));
        }
        let weights = dir.join(&card.weights);
        let module = load_weights(&weights, &card.sha256)?;
        let shape = network_shape(&module, &weights, "policy")?;
        if shape != [c.n_points as i64, p as i64] {
            return Err(mismatch(
                &weights,
                format!(
                    "the network's shape (n_points, n_params) {shape:?} does not match its card ({}, {p})",
                    c.n_points
                ),
            ));
        }
        Ok(Self { module, card, kind: tool })
    }

    /// The card.
    pub fn card(&self) -> &PolicyCard {
        &self.card
    }

    /// One action per (current, target) pair (see [`PolicyModel::act_batch`]).
    pub fn act_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        forward_pairs(&self.module, current, target, self.card.config.n_points, self.card.config.params.len())
    }
}

/// The card at `path` of format `format` (`what` names it in the errors), read into its type: a missing or
/// unreadable file, one not JSON, one of another format or without the type's fields are refused.
pub(crate) fn read_typed_card<T: serde::de::DeserializeOwned>(
    path: &Path,
    format: &str,
    what: &str,
) -> Result<T, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, format!("no model card: {e}")))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| file_err(path, format!("not a model card: {e}")))?;
    if json["format"].as_str() != Some(format) {
        return Err(mismatch(path, format!("format {}, expected {format:?} ({what})", json["format"])));
    }
    serde_json::from_value(json).map_err(|e| file_err(path, format!("not {what}: {e}")))
}

/// `module`'s output over (current, target) pairs of `n`-point clouds ([`pair_tensors`]): one row of `width` values
/// per pair.
pub(crate) fn forward_pairs(
    module: &CModule,
    current: &[Vec<Point3<f32>>],
    target: &[Vec<Point3<f32>>],
    n: usize,
    width: usize,
) -> Result<Vec<Vec<f32>>, ModelError> {
    let [c, cn, t, tn] = pair_tensors(current, target, n)?;
    let b = current.len();
    let _guard = tch::no_grad_guard();
    let out = module.forward_ts(&[c, cn, t, tn]).map_err(torch)?.to_kind(Kind::Float).contiguous();
    let mut values = vec![0f32; b * width];
    out.f_copy_data(&mut values, b * width).map_err(torch)?;
    Ok(values.chunks_exact(width).map(<[f32]>::to_vec).collect())
}

/// The four inputs of a network over (current, target) pairs, as the policy and the tool classifier take them:
/// each side's clouds (B, n, 3) and their outward normals (B, n, 3), computed as in training. Refused: no pairs,
/// unequal counts, a cloud of another size or with a non-finite point.
pub(crate) fn pair_tensors(
    current: &[Vec<Point3<f32>>],
    target: &[Vec<Point3<f32>>],
    n: usize,
) -> Result<[Tensor; 4], ModelError> {
    let b = current.len();
    if b == 0 || target.len() != b {
        return Err(ModelError::Input(format!(
            "{b} current and {} target clouds (one each, at least one)",
            target.len()
        )));
    }
    for (what, clouds) in [("current", current), ("target", target)] {
        for c in clouds {
            if c.len() != n {
                return Err(ModelError::Input(format!("a {what} cloud of {} points; the network takes {n}", c.len())));
            }
            if !c.iter().all(|p| p.iter().all(|v| v.is_finite())) {
                return Err(ModelError::Input(format!("a {what} cloud has a non-finite point")));
            }
        }
    }
    let tensors = |clouds: &[Vec<Point3<f32>>]| -> Result<(Tensor, Tensor), ModelError> {
        let mut xyz = Vec::with_capacity(b * n * 3);
        let mut nrm = Vec::with_capacity(b * n * 3);
        for c in clouds {
            xyz.extend(c.iter().flat_map(|p| [p.x, p.y, p.z]));
            let normals = robocook_graph::normals::particle_normals(c, NORMAL_RADIUS_M, NORMAL_K)?;
            nrm.extend(normals.iter().flat_map(|v| [v.x, v.y, v.z]));
        }
        let shape = [b as i64, n as i64, 3];
        Ok((Tensor::from_slice(&xyz).view(shape), Tensor::from_slice(&nrm).view(shape)))
    };
    let (c, cn) = tensors(current)?;
    let (t, tn) = tensors(target)?;
    Ok([c, cn, t, tn])
}

impl PolicyModel for Policy {
    fn tool(&self) -> ToolKind {
        self.kind
    }

    fn params(&self) -> &[String] {
        &self.card.config.params
    }

    fn act_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        Policy::act_batch(self, current, target)
    }
}
