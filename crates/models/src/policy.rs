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
    /// Per parameter, its bins' centres (the decoded action is a bin's centre plus the network's offset for it).
    pub bin_centres: Vec<Vec<f32>>,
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
        let centres_fit = c.bin_centres.iter().zip(&c.bins).all(|(centres, &n)| centres.len() == n);
        if c.params != names
            || [c.rotation.len(), c.lo.len(), c.hi.len(), c.bins.len(), c.bin_centres.len()] != [p; 5]
            || !centres_fit
        {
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

    /// Up to `k` actions per (current, target) pair, likeliest first (see [`PolicyModel::propose_batch`]): the
    /// network's `heads` (each parameter's bin logits and offsets); each parameter's [`PROPOSAL_BINS`] likeliest
    /// bins combined, ranked by the product of the bins' probabilities, each action a bin's centre plus its offset.
    /// The first is the network's own action (`forward`'s).
    pub fn propose_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
        k: usize,
    ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
        let c = &self.card.config;
        let [a, an, t, tn] = pair_tensors(current, target, c.n_points)?;
        let _guard = tch::no_grad_guard();
        let heads = self.module.method_is("heads", &[a, an, t, tn].map(tch::IValue::Tensor)).map_err(torch)?;
        let (logits, offsets) = match heads {
            tch::IValue::Tuple(mut v) if v.len() == 2 => {
                let offsets = tensor_list(v.pop().expect("two"))?;
                (tensor_list(v.pop().expect("two"))?, offsets)
            }
            other => return Err(ModelError::Torch(format!("heads returned a {}, not two lists", ivalue_kind(&other)))),
        };
        let p = c.params.len();
        if logits.len() != p || offsets.len() != p {
            return Err(ModelError::Torch(format!(
                "heads gave {} logits and {} offsets for {p} parameters",
                logits.len(),
                offsets.len()
            )));
        }
        let b = current.len();
        // per parameter: (B, n) log-probabilities and offsets, as rows
        let rows = |x: &Tensor, n: usize| -> Result<Vec<Vec<f32>>, ModelError> {
            let x = x.to_kind(Kind::Float).contiguous();
            let mut v = vec![0f32; b * n];
            x.f_copy_data(&mut v, b * n).map_err(torch)?;
            Ok(v.chunks_exact(n).map(<[f32]>::to_vec).collect())
        };
        let mut logp = Vec::with_capacity(p);
        let mut off = Vec::with_capacity(p);
        for i in 0..p {
            logp.push(rows(&logits[i].log_softmax(-1, Kind::Float), c.bins[i])?);
            off.push(rows(&offsets[i], c.bins[i])?);
        }
        Ok((0..b)
            .map(|j| {
                let per: Vec<Vec<(usize, f32)>> = (0..p)
                    .map(|i| {
                        let mut bins: Vec<(usize, f32)> = logp[i][j].iter().copied().enumerate().collect();
                        bins.sort_by(|x, y| y.1.total_cmp(&x.1));
                        bins.truncate(PROPOSAL_BINS);
                        bins
                    })
                    .collect();
                let mut combos: Vec<(f32, Vec<usize>)> = vec![(0.0, Vec::new())];
                for bins in &per {
                    combos = combos
                        .iter()
                        .flat_map(|(lp, chosen)| {
                            bins.iter().map(move |&(bin, l)| {
                                let mut next = chosen.clone();
                                next.push(bin);
                                (lp + l, next)
                            })
                        })
                        .collect();
                }
                // stable: equal products keep the bins' order, so the first is each parameter's likeliest
                combos.sort_by(|x, y| y.0.total_cmp(&x.0));
                combos
                    .iter()
                    .take(k.max(1))
                    .map(|(_, chosen)| {
                        chosen.iter().enumerate().map(|(i, &bin)| c.bin_centres[i][bin] + off[i][j][bin]).collect()
                    })
                    .collect()
            })
            .collect())
    }
}

/// How many of each parameter's likeliest bins [`Policy::propose_batch`] combines.
pub const PROPOSAL_BINS: usize = 3;

/// An IValue's variant, for the errors (tch's own name for it is private).
fn ivalue_kind(v: &tch::IValue) -> String {
    format!("{v:?}").split(['(', ' ']).next().unwrap_or("value").to_string()
}

fn tensor_list(v: tch::IValue) -> Result<Vec<Tensor>, ModelError> {
    match v {
        tch::IValue::TensorList(t) => Ok(t),
        tch::IValue::GenericList(items) => items
            .into_iter()
            .map(|i| match i {
                tch::IValue::Tensor(t) => Ok(t),
                other => Err(ModelError::Torch(format!("a list of tensors holds a {}", ivalue_kind(&other)))),
            })
            .collect(),
        other => Err(ModelError::Torch(format!("expected a list of tensors, got a {}", ivalue_kind(&other)))),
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

    fn propose_batch(
        &self,
        current: &[Vec<Point3<f32>>],
        target: &[Vec<Point3<f32>>],
        k: usize,
    ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
        Policy::propose_batch(self, current, target, k)
    }
}
