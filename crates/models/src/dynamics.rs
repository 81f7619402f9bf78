//! The learned dynamics models at run time: a TorchScript GNN exported by `python -m robocook.train.dynamics`
//! (`models/dynamics/<tool>.pt`) and its model card (`<tool>.json`), loaded through `tch` and rolled out from Rust.
//!
//! The network itself only maps one step's tensors to the dough after the step; everything around it is here and
//! mirrors `py/robocook/models/dynamics.py` line for line: the dough's normals ([`robocook_graph::normals`]) and the
//! step's graph ([`robocook_graph::edge_index`], the tool at its end-of-step pose) are rebuilt from each prediction,
//! and one step jumps `t` keyframes with the tool's `t` displacements as input. The input contract is written in
//! every card (`input_contract`). Several candidate actions roll out as one batch: one graph over all scenes, one
//! forward call per step.
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_graph::{GraphParams, Scene};
use robocook_planner::model::{DynamicsModel, ModelError, RolloutGradient, Rollouts};
use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::path::Path;
use std::time::Instant;
use tch::{CModule, IValue, Kind, Tensor};

/// The card format this code reads.
pub const CARD_FORMAT: &str = "robocook-dynamics/1";

/// The network's configuration as the card states it (`py/robocook/models/dynamics.py`, `DynamicsConfig`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct DynamicsConfig {
    /// The tool's name.
    pub tool: String,
    /// Particles of each tool part, in perception's order.
    pub part_sizes: Vec<usize>,
    /// Tool-to-dough edge radius, m.
    pub tool_radius_m: f32,
    /// Keyframes per step.
    pub t: usize,
    /// With the rigid head (grippers).
    pub rigid: bool,
    /// Hidden width.
    pub width: usize,
    /// Propagation steps.
    pub psteps: usize,
    /// Dough particles.
    pub n_dough: usize,
    /// Dough-dough edge radius, m.
    pub dough_radius_m: f32,
    /// Tool receivers per tool particle, at most.
    pub max_tool_neighbors: usize,
    /// Normal estimation radius, m.
    pub normal_radius_m: f32,
    /// Normal estimation neighbours.
    pub normal_k: usize,
}

impl DynamicsConfig {
    /// Tool particles in all.
    pub fn n_tool(&self) -> usize {
        self.part_sizes.iter().sum()
    }
}

/// The parts of a model card this code needs (the card holds more: data, training, metrics).
#[derive(Clone, Debug, Deserialize)]
pub struct ModelCard {
    /// `robocook-dynamics/1`.
    pub format: String,
    /// The tool.
    pub tool: String,
    /// The TorchScript file, beside the card.
    pub weights: String,
    /// Its SHA-256 (hex).
    pub sha256: String,
    /// The network.
    pub config: DynamicsConfig,
    /// The whole card as JSON, for display.
    #[serde(skip)]
    pub json: serde_json::Value,
}

/// Where a rollout's time went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RolloutProfile {
    /// Building each step's graph, normals and input tensors (Rust), s.
    pub graph_s: f64,
    /// The network's forward passes and reading their output (libtorch), s.
    pub network_s: f64,
    /// GNN steps.
    pub steps: usize,
    /// Edges over all steps and scenes.
    pub edges: usize,
}

/// A loaded dynamics model.
pub struct Dynamics {
    module: CModule,
    card: ModelCard,
    kind: ToolKind,
}

impl std::fmt::Debug for Dynamics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dynamics").field("tool", &self.card.tool).field("config", &self.card.config).finish()
    }
}

/// libtorch takes each intermediate tensor from glibc's malloc, which serves a request above its mmap threshold
/// (128 KiB, raised only as freed mmaps come back) with fresh pages from the kernel: an edge-wise activation is
/// 0.8 MB per candidate, so nearly every operator of a rollout paid page faults (half the CPU time was the
/// kernel's). Holding such blocks in the heap instead, and not trimming it, removes that: on the width-64 bench
/// (2 cores) a 3-candidate gripper batch went from about 120 to 60 ms, one rollout from 37 to 29 ms. The setting is
/// process-wide and only changes where memory comes from; the heap keeps up to the trim threshold after a rollout.
fn keep_tensor_memory() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only adjusts glibc's allocator parameters (it takes the allocator's own locks, so it may
        // run while other threads allocate); the values are within glibc's documented ranges.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        }
    });
}

pub(crate) fn torch(e: tch::TchError) -> ModelError {
    ModelError::Torch(e.to_string())
}

pub(crate) fn file_err(path: &Path, reason: impl std::fmt::Display) -> ModelError {
    ModelError::File { path: path.to_path_buf(), reason: reason.to_string() }
}

pub(crate) fn mismatch(path: &Path, reason: impl Into<String>) -> ModelError {
    ModelError::Mismatch { path: path.to_path_buf(), reason: reason.into() }
}

/// Reads and checks a model card.
pub fn read_card(path: &Path) -> Result<ModelCard, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, format!("no model card: {e}")))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| file_err(path, format!("not a model card: {e}")))?;
    let mut card: ModelCard =
        serde_json::from_value(json.clone()).map_err(|e| file_err(path, format!("not a model card: {e}")))?;
    if card.format != CARD_FORMAT {
        return Err(file_err(path, format!("format {:?}, expected {CARD_FORMAT:?}", card.format)));
    }
    card.json = json;
    Ok(card)
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The TorchScript file `weights`, checked against the SHA-256 its card names, loaded on the CPU.
pub(crate) fn load_weights(weights: &Path, sha256: &str) -> Result<CModule, ModelError> {
    let bytes = std::fs::read(weights).map_err(|e| file_err(weights, format!("no weights file: {e}")))?;
    if sha256_hex(&bytes) != sha256 {
        return Err(mismatch(weights, "does not match its card (SHA-256 differs): retrain or re-export the pair"));
    }
    // TorchScript's profiling executor re-specialises the graph for each new edge count (every step has its own):
    // measured on the width-64 rod-gripper bench, a 5-step rollout took 44.5 ms with it and 34.7 ms without (the
    // rollers' 15 steps 96 and 73 ms). The setting is process-wide; the interpreter runs the same operators, so
    // results do not change (the parity tests hold).
    tch::jit::set_graph_executor_optimize(false);
    keep_tensor_memory();
    CModule::load_data(&mut std::io::Cursor::new(&bytes))
        .map_err(|e| file_err(weights, format!("not a TorchScript model: {e}")))
}

/// The network's `shape()` (what its card is checked against), or why the file is not a RoboCook `what` network.
pub(crate) fn network_shape(module: &CModule, weights: &Path, what: &str) -> Result<Vec<i64>, ModelError> {
    match module.method_is::<IValue>("shape", &[]) {
        Ok(IValue::IntList(v)) => Ok(v),
        Ok(other) => Err(mismatch(weights, format!("the network's shape() gave {other:?}"))),
        Err(e) => {
            let e = e.to_string();
            let first = e.lines().next().unwrap_or_default();
            Err(mismatch(weights, format!("not a RoboCook {what} network (no shape()): {first}")))
        }
    }
}

impl Dynamics {
    /// The model of `tool` in `dir` (`<tool>.json` and the weights it names): the card read and checked, the
    /// weights' SHA-256 compared with the card's, the TorchScript loaded on the CPU and its shape (dough and tool
    /// particle counts, `t`) compared with the card's.
    pub fn load(dir: &Path, tool: ToolKind) -> Result<Self, ModelError> {
        let card_path = dir.join(format!("{}.json", tool.name()));
        let card = read_card(&card_path)?;
        if card.tool != tool.name() || card.config.tool != tool.name() {
            return Err(mismatch(&card_path, format!("the card is for {:?}, not {:?}", card.tool, tool.name())));
        }
        let spec = robocook_core::tool::tool_spec(tool);
        let sizes: Vec<usize> = spec.parts.iter().map(|p| p.particles.len()).collect();
        if sizes != card.config.part_sizes {
            return Err(mismatch(
                &card_path,
                format!("the card's tool parts {:?} are not the catalogue's {sizes:?}", card.config.part_sizes),
            ));
        }
        let weights = dir.join(&card.weights);
        let module = load_weights(&weights, &card.sha256)?;
        let shape = network_shape(&module, &weights, "dynamics")?;
        let c = &card.config;
        if shape != [c.n_dough as i64, c.n_tool() as i64, c.t as i64] {
            return Err(mismatch(
                &weights,
                format!(
                    "the network's shape (n_dough, n_tool, t) {shape:?} does not match its card ({}, {}, {})",
                    c.n_dough,
                    c.n_tool(),
                    c.t
                ),
            ));
        }
        Ok(Self { module, card, kind: tool })
    }

    /// The card.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The tool.
    pub fn tool(&self) -> ToolKind {
        self.kind
    }

    /// Rolls B candidates out together. `dough[b]`: the dough at the first keyframe (`n_dough` particles);
    /// `tool[b]`: the tool's particles (`n_tool`) at that keyframe and each later one, `S t + 1` keyframes (16 for a
    /// whole action). Returns per candidate the S predicted doughs, one per step of `t` keyframes.
    pub fn rollout_batch(
        &self,
        dough: &[Vec<Point3<f32>>],
        tool: &[Vec<Vec<Point3<f32>>>],
    ) -> Result<Rollouts, ModelError> {
        Ok(self.rollout_batch_profiled(dough, tool)?.0)
    }

    /// [`Dynamics::rollout_batch`], also saying where its time went.
    pub fn rollout_batch_profiled(
        &self,
        dough: &[Vec<Point3<f32>>],
        tool: &[Vec<Vec<Point3<f32>>>],
    ) -> Result<(Rollouts, RolloutProfile), ModelError> {
        let mut profile = RolloutProfile::default();
        let steps = self.check_inputs(dough, tool)?;
        let c = &self.card.config;
        let (n, m, t) = (c.n_dough, c.n_tool(), c.t);
        let b = dough.len();
        let mut cur: Vec<Vec<Point3<f32>>> = dough.to_vec();
        let mut out: Rollouts = vec![Vec::with_capacity(steps); b];
        let _guard = tch::no_grad_guard();
        for s in 0..steps {
            let started = Instant::now();
            let end = s * t + t;
            let (ei, normals) = self.step_graph(&cur, tool, end)?;
            let mut disp = Vec::with_capacity(b * m * 3 * t);
            // per tool particle its t displacements, oldest first (B, M, 3 t)
            for seq in tool {
                let window = &seq[s * t..=end];
                for j in 0..m {
                    for w in window.windows(2) {
                        let d = w[1][j] - w[0][j];
                        disp.extend_from_slice(&[d.x, d.y, d.z]);
                    }
                }
            }
            let tool_end: Vec<Vec<Point3<f32>>> = tool.iter().map(|seq| seq[end].clone()).collect();
            let dough_t = Tensor::from_slice(&flat(&cur)).view([b as i64, n as i64, 3]);
            let normals_t = Tensor::from_slice(&normals).view([b as i64, n as i64, 3]);
            let tool_t = Tensor::from_slice(&flat(&tool_end)).view([b as i64, m as i64, 3]);
            let disp_t = Tensor::from_slice(&disp).view([b as i64, m as i64, 3 * t as i64]);
            let ei_t = Tensor::from_slice(&ei.data).view([2, ei.len() as i64]);
            let built = Instant::now();
            profile.graph_s += (built - started).as_secs_f64();
            let pred = self.module.forward_ts(&[dough_t, normals_t, tool_t, disp_t, ei_t]).map_err(torch)?;
            let values = read_points(&pred, b * n)?;
            for (bi, (c, o)) in cur.iter_mut().zip(&mut out).enumerate() {
                *c = values[bi * n..(bi + 1) * n].to_vec();
                o.push(c.clone());
            }
            profile.network_s += built.elapsed().as_secs_f64();
            profile.edges += ei.len();
        }
        profile.steps = steps;
        Ok((out, profile))
    }

    /// One candidate's rollout and the gradient of its end's cost to `target` (Chamfer + EMD,
    /// [`robocook_planner::cem::cost`]) with respect to every tool particle at every keyframe, by autograd through
    /// the network: the steps chained as the rollout chains them (each prediction the next step's input), each step's
    /// graph and normals built from the values and held fixed, the cost's gradient at the end
    /// ([`robocook_planner::model::cost_gradient`]) pulled back in one backward pass.
    pub fn rollout_gradient(
        &self,
        dough: &[Point3<f32>],
        tool: &[Vec<Point3<f32>>],
        target: &[Point3<f32>],
    ) -> Result<RolloutGradient, ModelError> {
        let (doughs, tools) = (vec![dough.to_vec()], vec![tool.to_vec()]);
        let steps = self.check_inputs(&doughs, &tools)?;
        let c = &self.card.config;
        let (n, m, t) = (c.n_dough as i64, c.n_tool() as i64, c.t as i64);
        let k = tool.len() as i64;
        tch::with_grad(|| {
            let keyframes = Tensor::from_slice(&flat(tool)).view([k, m, 3]).set_requires_grad(true);
            let mut cur = doughs;
            let mut cur_t = Tensor::from_slice(&flat(&cur)).view([1, n, 3]);
            for s in 0..steps as i64 {
                let end = s * t + t;
                let (ei, normals) = self.step_graph(&cur, &tools, end as usize)?;
                let normals_t = Tensor::from_slice(&normals).view([1, n, 3]);
                let tool_t = keyframes.get(end).unsqueeze(0);
                // (t, M, 3) displacements to the rollout's (1, M, 3 t), each particle's oldest first
                let disp = keyframes.narrow(0, s * t + 1, t) - keyframes.narrow(0, s * t, t);
                let disp_t = disp.permute([1, 0, 2]).reshape([1, m, 3 * t]);
                let ei_t = Tensor::from_slice(&ei.data).view([2, ei.len() as i64]);
                cur_t = self.module.forward_ts(&[cur_t, normals_t, tool_t, disp_t, ei_t]).map_err(torch)?;
                cur = vec![read_points(&cur_t, n as usize)?];
            }
            let predicted = cur.swap_remove(0);
            let (cost, grad) = robocook_planner::model::cost_gradient(&predicted, target)?;
            let g: Vec<f32> = grad.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            let pull = (&cur_t * Tensor::from_slice(&g).view([1, n, 3])).sum(Kind::Float);
            let grads = Tensor::f_run_backward(&[pull], &[&keyframes], false, false).map_err(torch)?;
            let values = read_points(&grads[0], (k * m) as usize)?;
            let tool_gradient = values.chunks_exact(m as usize).map(|f| f.iter().map(|p| p.coords).collect()).collect();
            Ok(RolloutGradient { predicted, cost, tool_gradient })
        })
    }

    /// Checks a batch's inputs against the card; the steps of `t` keyframes they make.
    fn check_inputs(&self, dough: &[Vec<Point3<f32>>], tool: &[Vec<Vec<Point3<f32>>>]) -> Result<usize, ModelError> {
        let c = &self.card.config;
        let (n, m, t) = (c.n_dough, c.n_tool(), c.t);
        let b = dough.len();
        if b == 0 || tool.len() != b {
            return Err(ModelError::Input(format!(
                "{} doughs and {} tool sequences (one each, at least one)",
                b,
                tool.len()
            )));
        }
        let k = tool[0].len();
        if k < t + 1 || !(k - 1).is_multiple_of(t) {
            return Err(ModelError::Input(format!("{k} tool keyframes; S * {t} + 1 expected")));
        }
        for (d, seq) in dough.iter().zip(tool) {
            if d.len() != n {
                return Err(ModelError::Input(format!("{} dough particles; the model takes {n}", d.len())));
            }
            if seq.len() != k || seq.iter().any(|f| f.len() != m) {
                return Err(ModelError::Input(format!(
                    "each tool keyframe must have {m} particles, all {k} keyframes"
                )));
            }
            let finite = |p: &Point3<f32>| p.iter().all(|v| v.is_finite());
            if !d.iter().all(finite) || !seq.iter().flatten().all(finite) {
                return Err(ModelError::Input("non-finite particle".into()));
            }
        }
        Ok((k - 1) / t)
    }

    /// A step's graph over the scenes (each dough as it is, the tool at keyframe `end`) and the doughs' normals,
    /// flat (B n 3).
    fn step_graph(
        &self,
        cur: &[Vec<Point3<f32>>],
        tool: &[Vec<Vec<Point3<f32>>>],
        end: usize,
    ) -> Result<(robocook_graph::EdgeIndex, Vec<f32>), ModelError> {
        let c = &self.card.config;
        let (n, m) = (c.n_dough, c.n_tool());
        let params = GraphParams {
            dough_radius_m: c.dough_radius_m,
            tool_radius_m: c.tool_radius_m,
            max_tool_neighbors: c.max_tool_neighbors,
            self_loops: true,
        };
        let scenes: Vec<Scene<'_>> =
            cur.iter().zip(tool).map(|(d, seq)| Scene { dough: d, tool: &seq[end], floor: &[] }).collect();
        // on this thread, the candidates one after another: libtorch's OpenMP threads spin on the other cores
        // after each forward pass, and the rayon pool's threads lost to them (twice the time for 3 candidates)
        let ei = robocook_graph::edge_index_serial(&scenes, &params)?;
        // the normals' neighbourhoods are the graph's dough edges when its radius reaches theirs (the reference's
        // 1 cm both)
        let mut normals = Vec::with_capacity(cur.len() * n * 3);
        for (bi, d) in cur.iter().enumerate() {
            let (radius, k) = (c.normal_radius_m, c.normal_k);
            let nr = if radius > c.dough_radius_m {
                robocook_graph::normals::particle_normals(d, radius, k)?
            } else {
                let edges = ei.ptr[bi]..ei.ptr[bi] + ei.n_dough_edges[bi];
                let (snd, rcv) = (&ei.senders()[edges.clone()], &ei.receivers()[edges]);
                robocook_graph::normals::particle_normals_on_edges(d, radius, k, snd, rcv, (bi * (n + m)) as i64)?
            };
            normals.extend(nr.iter().flat_map(|v| [v.x, v.y, v.z]));
        }
        Ok((ei, normals))
    }
}

/// Clouds as flat xyz values.
fn flat(v: &[Vec<Point3<f32>>]) -> Vec<f32> {
    v.iter().flatten().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// The first `count` points of a float tensor of xyz triples.
fn read_points(t: &Tensor, count: usize) -> Result<Vec<Point3<f32>>, ModelError> {
    let t = t.detach().to_kind(Kind::Float).contiguous();
    let mut values = vec![0f32; count * 3];
    t.f_copy_data(&mut values, count * 3).map_err(torch)?;
    Ok(values.chunks_exact(3).map(|v| Point3::new(v[0], v[1], v[2])).collect())
}

impl DynamicsModel for Dynamics {
    fn tool(&self) -> ToolKind {
        self.kind
    }

    fn rollout_batch(
        &self,
        dough: &[Vec<Point3<f32>>],
        tool: &[Vec<Vec<Point3<f32>>>],
    ) -> Result<Rollouts, ModelError> {
        Dynamics::rollout_batch(self, dough, tool)
    }

    fn rollout_gradient(
        &self,
        dough: &[Point3<f32>],
        tool: &[Vec<Point3<f32>>],
        target: &[Point3<f32>],
    ) -> Result<RolloutGradient, ModelError> {
        Dynamics::rollout_gradient(self, dough, tool, target)
    }
}
