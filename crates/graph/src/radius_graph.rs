//! The RoboCook interaction graph: which particles send messages to which dough particles.
//!
//! Nodes are numbered dough `[0, N)`, floor `[N, N + F)`, tool `[N + F, N + F + M)`. Receivers are dough particles
//! only. Dough->dough edges join every pair within `dough_radius_m` (self-loops included, as the reference does);
//! each tool particle sends to its (at most) `max_tool_neighbors` nearest dough particles within `tool_radius_m`:
//! the true nearest, where the original's selection was buggy. Floor particles are nodes without edges. Edges are
//! `(sender, receiver)`, the PyTorch Geometric `(2, E)` layout (`edge_index[0]` = source): dough edges first, by
//! receiver, each receiver's senders in ascending order (itself among them); then tool edges, by tool particle, each
//! tool particle's receivers by distance (ties by index). The same input always gives the same edges in the same
//! order, whichever search below ran.
//!
//! Two searches, one result. Up to [`TILE_MAX_DOUGH`] dough particles on x86-64 CPUs with AVX2 or AVX-512, every
//! pair is tested in explicit vectors (`tile`): for the few hundred particles of a GNN step, testing all of them 16
//! at a time costs less than any structure that would skip some (measured on the peer's scenes, 300 dough + 200 tool
//! particles, this machine: ~30 against ~135 us for the sweep). Elsewhere, and for bigger clouds, the dough particles
//! are swept sorted along x (see `SweepIndex`), which was ~3x faster than a uniform grid.
use crate::error::{GraphError, check_points};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// Radii and caps of the graph (the reference: 1 cm dough radius, per-tool radius, 4 dough neighbours per tool
/// particle, self-loops).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraphParams {
    /// Dough->dough edges join particles at most this far apart, m.
    pub dough_radius_m: f32,
    /// Tool->dough edges join particles at most this far apart, m (the tool's `dough_radius_m` in the catalogue).
    pub tool_radius_m: f32,
    /// At most this many dough receivers per tool particle (the nearest), at most 255.
    pub max_tool_neighbors: usize,
    /// Include each dough particle's edge to itself.
    pub self_loops: bool,
}

impl GraphParams {
    /// The reference's graph for a tool whose tool->dough radius is `tool_radius_m`.
    pub fn reference(tool_radius_m: f32) -> Self {
        Self { dough_radius_m: 0.01, tool_radius_m, max_tool_neighbors: 4, self_loops: true }
    }

    fn check(&self) -> Result<(), GraphError> {
        if self.max_tool_neighbors > 255 {
            let value = self.max_tool_neighbors as f64;
            return Err(GraphError::OutOfRange { what: "max tool neighbours", value, range: "0 ..= 255" });
        }
        for (what, v) in [("dough radius", self.dough_radius_m), ("tool radius", self.tool_radius_m)] {
            if !(v > 0.0) || !v.is_finite() {
                return Err(GraphError::NotPositive { what, value: v as f64 });
            }
        }
        Ok(())
    }
}

/// One scene: the particles of a GNN step.
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    /// Dough particles (the receivers), m.
    pub dough: &'a [Point3<f32>],
    /// Tool particles, m (posed at the step's end).
    pub tool: &'a [Point3<f32>],
    /// Floor particles, m (nodes without edges).
    pub floor: &'a [Point3<f32>],
}

/// The edges of one scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RadiusGraph {
    /// Sender node of each edge.
    pub senders: Vec<u32>,
    /// Receiver node of each edge (always a dough particle).
    pub receivers: Vec<u32>,
    /// How many of the edges (the first ones) are dough->dough.
    pub n_dough_edges: usize,
    /// Node counts: dough, floor, tool.
    pub n_dough: usize,
    /// Floor particles.
    pub n_floor: usize,
    /// Tool particles.
    pub n_tool: usize,
}

impl RadiusGraph {
    /// Number of edges.
    pub fn len(&self) -> usize {
        self.senders.len()
    }

    /// True when there is no edge.
    pub fn is_empty(&self) -> bool {
        self.senders.is_empty()
    }

    /// Number of nodes (dough + floor + tool).
    pub fn n_nodes(&self) -> usize {
        self.n_dough + self.n_floor + self.n_tool
    }

    /// True when some tool particle touches the dough (the GNN predicts zero motion otherwise).
    pub fn has_tool_contact(&self) -> bool {
        self.len() > self.n_dough_edges
    }

    /// Edge features in the reference's layout, row-major `(E, D)`: `state_r - state_s` (the position difference,
    /// then the normal difference when `normals` is given), then `onehot(group_r) - onehot(group_s)` over
    /// `n_groups` groups. `positions`, `normals` and `groups` are per node, in node order.
    pub fn edge_features(
        &self,
        positions: &[Point3<f32>],
        normals: Option<&[Vector3<f32>]>,
        groups: &[u32],
        n_groups: usize,
    ) -> Result<(Vec<f32>, usize), GraphError> {
        let n = self.n_nodes();
        let lens =
            [("positions", positions.len()), ("groups", groups.len()), ("normals", normals.map_or(n, |x| x.len()))];
        for (what, got) in lens {
            if got != n {
                return Err(GraphError::LengthMismatch { what, got, expected: n });
            }
        }
        if let Some(&g) = groups.iter().find(|&&g| g as usize >= n_groups) {
            return Err(GraphError::OutOfRange { what: "group", value: g as f64, range: "0 ..< n_groups" });
        }
        let dim = 3 + if normals.is_some() { 3 } else { 0 } + n_groups;
        let mut out = vec![0.0f32; self.len() * dim];
        for (e, row) in out.chunks_mut(dim).enumerate() {
            let (s, r) = (self.senders[e] as usize, self.receivers[e] as usize);
            let dp = positions[r] - positions[s];
            row[..3].copy_from_slice(dp.as_slice());
            let mut k = 3;
            if let Some(nr) = normals {
                row[3..6].copy_from_slice((nr[r] - nr[s]).as_slice());
                k = 6;
            }
            row[k + groups[r] as usize] += 1.0;
            row[k + groups[s] as usize] -= 1.0;
        }
        Ok((out, dim))
    }
}

/// Builds the graph of one scene.
pub fn radius_graph(scene: &Scene<'_>, params: &GraphParams) -> Result<RadiusGraph, GraphError> {
    params.check()?;
    check_points("dough", scene.dough)?;
    for (what, pts) in [("tool", scene.tool), ("floor", scene.floor)] {
        if let Some(index) = pts.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
            return Err(GraphError::NonFinite { what, index });
        }
    }
    let (n, f, m) = (scene.dough.len(), scene.floor.len(), scene.tool.len());
    if n + f + m > u32::MAX as usize {
        return Err(GraphError::OutOfRange { what: "node count", value: (n + f + m) as f64, range: "< 2^32" });
    }
    // The two edge sets are independent. Building them on two threads (rayon::join) was tried: from a thread outside
    // the pool (the main thread, Python) waking a worker cost as much as it saved; batches run in parallel instead.
    #[cfg(target_arch = "x86_64")]
    if n <= TILE_MAX_DOUGH
        && let Some(g) = tile::radius_graph(scene, params)
    {
        return Ok(g);
    }
    let sweep = SweepIndex::new(scene.dough);
    let (mut senders, mut receivers) = dough_edges(&sweep, params);
    let (ts, tr) = tool_edges(&sweep, scene, params);
    Ok(assemble(scene, &mut senders, &mut receivers, ts, tr))
}

/// Up to this many dough particles the vector kernels (where the CPU has them) test every pair: quadratic, but at
/// 2048 particles still under a millisecond.
pub const TILE_MAX_DOUGH: usize = 2048;

/// The graph from its dough edges and tool edges.
fn assemble(
    scene: &Scene<'_>,
    senders: &mut Vec<u32>,
    receivers: &mut Vec<u32>,
    tool_senders: Vec<u32>,
    tool_receivers: Vec<u32>,
) -> RadiusGraph {
    let n_dough_edges = senders.len();
    senders.extend(tool_senders);
    receivers.extend(tool_receivers);
    let (n_dough, n_floor, n_tool) = (scene.dough.len(), scene.floor.len(), scene.tool.len());
    RadiusGraph {
        senders: std::mem::take(senders),
        receivers: std::mem::take(receivers),
        n_dough_edges,
        n_dough,
        n_floor,
        n_tool,
    }
}

/// Dough->dough edges, grouped by receiver.
fn dough_edges(sweep: &SweepIndex, params: &GraphParams) -> (Vec<u32>, Vec<u32>) {
    let n = sweep.ids.len();
    let mut hits = Hits::new(n);
    // Dough pairs, each tested once: particle s (in x order) against those after it within r along x.
    let r2 = params.dough_radius_m.powi(2);
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(8 * n);
    let mut end = 0;
    for s in 0..n {
        // The window ends where the x gap alone, squared as the distance test squares it, exceeds r^2: then no pair
        // the test would accept is left out (`x + r` rounds differently and missed pairs exactly on the radius).
        while end < n && (sweep.xs[end] - sweep.xs[s]) * (sweep.xs[end] - sweep.xs[s]) <= r2 {
            end += 1;
        }
        let p = Point3::new(sweep.xs[s], sweep.ys[s], sweep.zs[s]);
        sweep.within(&p, r2, s + 1, end, &mut hits);
        let a = sweep.ids[s];
        pairs.extend(hits.ids[..hits.len].iter().map(|&b| (a.min(b), a.max(b))));
    }
    UpperPairs::from_pairs(&pairs, n, params.self_loops).edges()
}

/// The dough pairs as lists: for each particle `a`, `list[start[a]..start[a + 1]]` holds itself (with self-loops)
/// and then, ascending, the particles `b > a` it pairs with. Both searches produce this; [`UpperPairs::edges`]
/// turns it into edges grouped by receiver.
struct UpperPairs {
    list: Vec<u32>,
    start: Vec<u32>,
    self_loops: bool,
}

impl UpperPairs {
    /// From pairs `(a, b)`, `a < b`, in any order (a counting sort by `a`, then each list sorted).
    fn from_pairs(pairs: &[(u32, u32)], n: usize, self_loops: bool) -> Self {
        let mut start = vec![0u32; n + 1];
        for &(a, _) in pairs {
            start[a as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i] + self_loops as u32;
        }
        let mut fill = start.clone();
        let mut list = vec![0u32; start[n] as usize];
        if self_loops {
            for a in 0..n {
                list[fill[a] as usize] = a as u32;
                fill[a] += 1;
            }
        }
        for &(a, b) in pairs {
            list[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
        }
        for w in start.windows(2) {
            list[w[0] as usize + self_loops as usize..w[1] as usize].sort_unstable();
        }
        Self { list, start, self_loops }
    }

    /// Edges both ways of each pair (one for a self-loop), grouped by receiver, each receiver's senders ascending:
    /// first the `a < r` that listed it (a counting sort by receiver, filled in order of `a`), then its own list.
    fn edges(&self) -> (Vec<u32>, Vec<u32>) {
        let n = self.start.len() - 1;
        let skip = self.self_loops as usize;
        let upper = |a: usize| &self.list[self.start[a] as usize + skip..self.start[a + 1] as usize];
        let mut below = vec![0u32; n]; // how many a < r listed each receiver r
        for a in 0..n {
            for &b in upper(a) {
                below[b as usize] += 1;
            }
        }
        let mut at = vec![0u32; n + 1]; // where each receiver's edges start
        for r in 0..n {
            at[r + 1] = at[r] + below[r] + (self.start[r + 1] - self.start[r]);
        }
        let mut senders = vec![0u32; at[n] as usize];
        let mut fill = at.clone();
        for a in 0..n {
            for &b in upper(a) {
                senders[fill[b as usize] as usize] = a as u32;
                fill[b as usize] += 1;
            }
        }
        let mut receivers = Vec::with_capacity(senders.len());
        for r in 0..n {
            let own = &self.list[self.start[r] as usize..self.start[r + 1] as usize];
            senders[fill[r] as usize..at[r + 1] as usize].copy_from_slice(own);
            receivers.extend(std::iter::repeat_n(r as u32, (at[r + 1] - at[r]) as usize));
        }
        (senders, receivers)
    }
}

/// Tool->dough edges, by tool particle (node ids after the dough and floor particles).
fn tool_edges(sweep: &SweepIndex, scene: &Scene<'_>, params: &GraphParams) -> (Vec<u32>, Vec<u32>) {
    let (n, f, m) = (scene.dough.len(), scene.floor.len(), scene.tool.len());
    // Tool particles: the k nearest dough particles within the tool radius.
    let (k, rt) = (params.max_tool_neighbors, params.tool_radius_m);
    let (mut senders, mut receivers) = (Vec::new(), Vec::new());
    if k > 0 && m > 0 {
        // Tool particles in x order, so that the dough window only moves forward; results kept per particle.
        let mut hits = Hits::new(n);
        let tools = SweepIndex::new(scene.tool);
        let mut found = vec![0u32; m * k];
        let mut count = vec![0u8; m];
        let mut keys: Vec<u64> = Vec::with_capacity(n);
        let (mut lo, mut hi) = (0, 0);
        for u in 0..m {
            let p = Point3::new(tools.xs[u], tools.ys[u], tools.zs[u]);
            // the window by the squared x gap, as for the dough pairs
            let rt2 = rt * rt;
            while lo < n && sweep.xs[lo] < p.x && (sweep.xs[lo] - p.x) * (sweep.xs[lo] - p.x) > rt2 {
                lo += 1;
            }
            hi = hi.max(lo);
            while hi < n && (sweep.xs[hi] <= p.x || (sweep.xs[hi] - p.x) * (sweep.xs[hi] - p.x) <= rt2) {
                hi += 1;
            }
            sweep.within(&p, rt2, lo, hi, &mut hits);
            keys.clear();
            keys.extend(hits.ids[..hits.len].iter().zip(&hits.d2[..hits.len]).map(|(&j, &d2)| key(d2, j)));
            let best = nearest_k(&mut keys, k);
            let t = tools.ids[u] as usize;
            count[t] = best.len() as u8;
            for (slot, &b) in found[t * k..].iter_mut().zip(best.iter()) {
                *slot = b as u32;
            }
        }
        for t in 0..m {
            let sender = (n + f + t) as u32;
            for &j in &found[t * k..t * k + count[t] as usize] {
                senders.push(sender);
                receivers.push(j);
            }
        }
    }
    (senders, receivers)
}

/// A candidate as one integer that orders like `(d2, index)`: a non-negative float's bits order like its value.
#[inline]
fn key(d2: f32, index: u32) -> u64 {
    ((d2.to_bits() as u64) << 32) | index as u64
}

/// The `k` smallest keys (all of them if fewer), ascending, at the front of `keys`. For small `k` a branch-free
/// insertion (each candidate bubbles through the `k` best by min/max): the tool particles' candidates come in no
/// useful order, and the branchy insertion it replaced mispredicted on most of them.
fn nearest_k(keys: &mut [u64], k: usize) -> &[u64] {
    const SMALL: usize = 8;
    let k = k.min(keys.len());
    if k < keys.len() {
        if k <= SMALL {
            let mut best = [u64::MAX; SMALL];
            for &c in keys.iter() {
                let mut c = c;
                for b in &mut best[..k] {
                    let lo = (*b).min(c);
                    c = (*b).max(c);
                    *b = lo;
                }
            }
            keys[..k].copy_from_slice(&best[..k]);
        } else {
            keys.select_nth_unstable(k - 1);
        }
    }
    keys[..k].sort_unstable();
    &keys[..k]
}

/// Every pair tested, in explicit vectors ([`crate::simd`]), distances bit for bit as the sweep computes them.
#[cfg(target_arch = "x86_64")]
mod tile {
    use super::{GraphParams, RadiusGraph, Scene, UpperPairs, assemble};
    use crate::simd::{Columns, Isa};

    /// The graph, or `None` when the kernels have no build for this CPU.
    pub(super) fn radius_graph(scene: &Scene<'_>, params: &GraphParams) -> Option<RadiusGraph> {
        let isa = crate::simd::best()?;
        let cols = Columns::new(scene.dough);
        let n = scene.dough.len();
        let (rd2, rt2, k) = (params.dough_radius_m.powi(2), params.tool_radius_m.powi(2), params.max_tool_neighbors);
        let first_tool = (n + scene.floor.len()) as u32;
        let (mut list, mut start) = (Vec::with_capacity(16 * n), Vec::with_capacity(n + 1));
        let (mut ts, mut tr) = (Vec::new(), Vec::new());
        // SAFETY: `simd::best` checked the CPU for the features each kernel is compiled with.
        unsafe {
            match isa {
                Isa::Avx512 => {
                    avx512::dough_pairs(&cols, rd2, params.self_loops, &mut list, &mut start);
                    avx512::tool_edges(&cols, scene.tool, rt2, k, first_tool, &mut ts, &mut tr);
                }
                Isa::Avx2 => {
                    avx2::dough_pairs(&cols, rd2, params.self_loops, &mut list, &mut start);
                    avx2::tool_edges(&cols, scene.tool, rt2, k, first_tool, &mut ts, &mut tr);
                }
            }
        }
        let (mut senders, mut receivers) = UpperPairs { list, start, self_loops: params.self_loops }.edges();
        Some(assemble(scene, &mut senders, &mut receivers, ts, tr))
    }

    /// One module of kernels per vector width, from one body.
    macro_rules! kernels {
        ($isa:ident, $features:literal) => {
            pub(super) mod $isa {
                use crate::radius_graph::{key, nearest_k};
                use crate::simd::Columns;
                use crate::simd::$isa::*;
                use nalgebra::Point3;
                use std::mem::MaybeUninit;

                /// For each dough particle `a`, in `list[start[a]..start[a + 1]]`: itself when `self_loops`, then
                /// the particles `b > a` at most `sqrt(r2)` away, ascending. Branch-free: each block's hits are
                /// compressed into the list.
                #[target_feature(enable = $features)]
                pub(in super::super) fn dough_pairs(
                    cols: &Columns,
                    r2: f32,
                    self_loops: bool,
                    list: &mut Vec<u32>,
                    start: &mut Vec<u32>,
                ) {
                    let n = cols.len;
                    let (r, unused) = (splat(r2), splat(0.0));
                    start.clear();
                    start.push(0);
                    for a in 0..n {
                        list.reserve(n - a + W);
                        let spare = list.spare_capacity_mut();
                        let mut k = 0;
                        if self_loops {
                            spare[0].write(a as u32);
                            k = 1;
                        }
                        let p = splat3([cols.c[0][a], cols.c[1][a], cols.c[2][a]]);
                        let first = (a + 1) / W * W;
                        let mut j = first;
                        while j < n {
                            let mut mask = le_mask(dist2_at(cols, j, &p), r);
                            if j == first {
                                mask &= !0u32 << (a + 1 - first); // only b > a
                            }
                            k += compress(mask, j as u32, unused, &mut spare[k..], None);
                            j += W;
                        }
                        // SAFETY: the first k spare slots were written (the self-loop, then each compress's hits).
                        unsafe { list.set_len(list.len() + k) };
                        start.push(list.len() as u32);
                    }
                }

                /// Each tool particle's (at most) `k` nearest dough particles within `sqrt(r2)`, nearest first,
                /// ties by index, as edges from node `first_sender + t`: the candidates compressed out of the
                /// blocks, then [`nearest_k`].
                #[target_feature(enable = $features)]
                pub(in super::super) fn tool_edges(
                    cols: &Columns,
                    tool: &[Point3<f32>],
                    r2: f32,
                    k: usize,
                    first_sender: u32,
                    senders: &mut Vec<u32>,
                    receivers: &mut Vec<u32>,
                ) {
                    if k == 0 {
                        return;
                    }
                    let mut ids = vec![MaybeUninit::<u32>::uninit(); cols.len + W];
                    let mut d2 = vec![MaybeUninit::<f32>::uninit(); cols.len + W];
                    let mut keys: Vec<u64> = Vec::with_capacity(cols.len);
                    let r = splat(r2);
                    for (t, q) in tool.iter().enumerate() {
                        let p = splat3([q.x, q.y, q.z]);
                        let (mut c, mut j) = (0, 0);
                        while j < cols.len {
                            let d = dist2_at(cols, j, &p);
                            c += compress(le_mask(d, r), j as u32, d, &mut ids[c..], Some(&mut d2[c..]));
                            j += W;
                        }
                        keys.clear();
                        // SAFETY: the compresses wrote the first c ids and distances.
                        keys.extend((0..c).map(|i| unsafe { key(d2[i].assume_init(), ids[i].assume_init()) }));
                        let sender = first_sender + t as u32;
                        for &b in nearest_k(&mut keys, k) {
                            senders.push(sender);
                            receivers.push(b as u32);
                        }
                    }
                }
            }
        };
    }
    kernels!(avx512, "avx512f,avx2,fma,popcnt,bmi1");
    kernels!(avx2, "avx2,fma,popcnt,bmi1");

    #[cfg(test)]
    mod tests {
        use super::*;
        use crate::radius_graph::{SweepIndex, dough_edges, tool_edges};
        use nalgebra::Point3;

        /// Both widths, where this CPU has them, give exactly the sweep's edges, in the same order: uneven sizes
        /// (padding lanes), k of 0, 1, 4 and 40, points exactly on the radius, duplicates.
        #[test]
        fn kernels_match_the_sweep() {
            let blob = |n: usize, s: f32, scale: f32| -> Vec<Point3<f32>> {
                (0..n)
                    .map(|i| {
                        let f = i as f32 * 0.731 + s;
                        let q = |v: f32| (v * scale * 1000.0).round() / 1000.0; // a mm lattice: exact ties
                        Point3::new(q(f.sin()), q((f * 1.7).cos()), q((f * 0.37).sin() * 0.5))
                    })
                    .collect()
            };
            for (n, m, k) in [(1, 1, 4), (3, 0, 4), (17, 5, 1), (300, 200, 4), (301, 77, 40), (1000, 50, 0)] {
                let (dough, tool) = (blob(n, 0.0, 0.03), blob(m, 3.0, 0.035));
                let scene = Scene { dough: &dough, tool: &tool, floor: &[] };
                for self_loops in [true, false] {
                    let p =
                        GraphParams { dough_radius_m: 0.01, tool_radius_m: 0.012, max_tool_neighbors: k, self_loops };
                    let sweep = SweepIndex::new(&dough);
                    let (mut s, mut r) = dough_edges(&sweep, &p);
                    let (ts, tr) = tool_edges(&sweep, &scene, &p);
                    let want = assemble(&scene, &mut s, &mut r, ts, tr);
                    let cols = Columns::new(&dough);
                    let rd2 = p.dough_radius_m.powi(2);
                    let rt2 = p.tool_radius_m.powi(2);
                    let run = |isa: Isa| {
                        let (mut list, mut start, mut ts, mut tr) = (vec![], vec![], vec![], vec![]);
                        unsafe {
                            match isa {
                                Isa::Avx512 => {
                                    avx512::dough_pairs(&cols, rd2, self_loops, &mut list, &mut start);
                                    avx512::tool_edges(&cols, &tool, rt2, k, n as u32, &mut ts, &mut tr);
                                }
                                Isa::Avx2 => {
                                    avx2::dough_pairs(&cols, rd2, self_loops, &mut list, &mut start);
                                    avx2::tool_edges(&cols, &tool, rt2, k, n as u32, &mut ts, &mut tr);
                                }
                            }
                        }
                        let (mut s, mut r) = UpperPairs { list, start, self_loops }.edges();
                        assemble(&scene, &mut s, &mut r, ts, tr)
                    };
                    let check = |got: RadiusGraph, isa: &str| {
                        let edges = |g: &RadiusGraph| {
                            g.senders.iter().zip(&g.receivers).map(|(&s, &r)| (s, r)).collect::<Vec<_>>()
                        };
                        let (g, w) = (edges(&got), edges(&want));
                        if let Some(e) = (0..g.len().max(w.len())).find(|&e| g.get(e) != w.get(e)) {
                            panic!(
                                "{isa} n={n} m={m} k={k} self={self_loops}: edge {e} of {}/{}: {:?} vs the sweep's {:?}",
                                g.len(),
                                w.len(),
                                g.get(e),
                                w.get(e)
                            );
                        }
                        assert_eq!(got, want, "{isa} n={n} m={m} k={k}");
                    };
                    if is_x86_feature_detected!("avx512f") {
                        check(run(Isa::Avx512), "avx512");
                    }
                    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                        check(run(Isa::Avx2), "avx2");
                    }
                }
            }
        }
    }
}

/// Builds the graphs of many scenes in parallel.
pub fn radius_graph_batch(scenes: &[Scene<'_>], params: &GraphParams) -> Result<Vec<RadiusGraph>, GraphError> {
    scenes.par_iter().map(|s| radius_graph(s, params)).collect()
}

/// Dough particles sorted along x, coordinates apart (structure of arrays). A query reads a contiguous window of
/// particles and tests them eight at a time without branches (hits are written, and kept or overwritten, by a
/// running count), so the compiler vectorises the distances and nothing mispredicts. For the few hundred particles
/// of a GNN step this was ~3x faster than a uniform grid, whose bookkeeping cost more than the tests it saved.
struct SweepIndex {
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    ids: Vec<u32>,
}

const LANES: usize = 8;

/// Scratch for one query's hits: original indices and squared distances.
struct Hits {
    ids: Vec<u32>,
    d2: Vec<f32>,
    len: usize,
}

impl Hits {
    fn new(n: usize) -> Self {
        Self { ids: vec![0; n + LANES], d2: vec![0.0; n + LANES], len: 0 }
    }
}

/// The indices of `pts` in order of x (ties by index), sorted through integer keys that order like the floats: cheaper
/// than comparing floats. The points must be finite (callers check).
pub(crate) fn x_order(pts: &[Point3<f32>]) -> Vec<u32> {
    let key = |x: f32| {
        let b = x.to_bits() as i32;
        b ^ ((((b >> 31) as u32) >> 1) as i32)
    };
    let mut keyed: Vec<(i32, u32)> = pts.iter().enumerate().map(|(i, p)| (key(p.x), i as u32)).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|k| k.1).collect()
}

impl SweepIndex {
    fn new(pts: &[Point3<f32>]) -> Self {
        let ids = x_order(pts);
        let pick = |a: usize| ids.iter().map(|&i| pts[i as usize][a]).collect::<Vec<f32>>();
        let (xs, ys, zs) = (pick(0), pick(1), pick(2));
        Self { xs, ys, zs, ids }
    }

    /// The points of sorted positions `a..b` within `sqrt(r2)` of `p`, into `hits` (in x order).
    #[allow(clippy::needless_range_loop)] // lane loops: the index form is what vectorises
    fn within(&self, p: &Point3<f32>, r2: f32, a: usize, b: usize, hits: &mut Hits) {
        let mut cnt = 0;
        let mut k = a;
        while k < b {
            let len = LANES.min(b - k);
            let mut d2 = [f32::INFINITY; LANES];
            if len == LANES {
                let (xs, ys, zs) = (&self.xs[k..k + LANES], &self.ys[k..k + LANES], &self.zs[k..k + LANES]);
                for l in 0..LANES {
                    let (dx, dy, dz) = (xs[l] - p.x, ys[l] - p.y, zs[l] - p.z);
                    d2[l] = dx * dx + dy * dy + dz * dz;
                }
            } else {
                for l in 0..len {
                    let (dx, dy, dz) = (self.xs[k + l] - p.x, self.ys[k + l] - p.y, self.zs[k + l] - p.z);
                    d2[l] = dx * dx + dy * dy + dz * dz;
                }
            }
            for l in 0..len {
                hits.ids[cnt] = self.ids[k + l];
                hits.d2[cnt] = d2[l];
                cnt += (d2[l] <= r2) as usize;
            }
            k += LANES;
        }
        hits.len = cnt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob(n: usize, seed: u32, scale: f32) -> Vec<Point3<f32>> {
        (0..n)
            .map(|i| {
                let f = (i as u32 * 7 + seed * 131) as f32;
                Point3::new((f * 0.37).sin() * scale, (f * 0.71).cos() * scale, (f * 1.13).sin() * scale * 0.5)
            })
            .collect()
    }

    #[test]
    fn small_scene_by_hand() {
        let dough = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.005, 0.0, 0.0), Point3::new(0.05, 0.0, 0.0)];
        let tool = [Point3::new(0.0, 0.0, 0.004), Point3::new(1.0, 1.0, 1.0)];
        let floor = [Point3::new(0.0, 0.0, -0.001)];
        let g =
            radius_graph(&Scene { dough: &dough, tool: &tool, floor: &floor }, &GraphParams::reference(0.007)).unwrap();
        // dough: 0<->1 and three self-loops (senders ascending); tool 0 (node 4) reaches dough 0 and 1; the floor
        // (node 3) none
        assert_eq!(g.senders, vec![0, 1, 0, 1, 2, 4, 4]);
        assert_eq!(g.receivers, vec![0, 0, 1, 1, 2, 0, 1]);
        assert_eq!(g.n_dough_edges, 5);
        assert!(g.has_tool_contact());
        let pos: Vec<_> = dough.iter().chain(&floor).chain(&tool).cloned().collect();
        let (feat, dim) = g.edge_features(&pos, None, &[0, 0, 0, 1, 2, 2], 3).unwrap();
        assert_eq!(dim, 6);
        let last = &feat[6 * dim..];
        assert!((last[0] - 0.005).abs() < 1e-7 && (last[2] + 0.004).abs() < 1e-7);
        assert_eq!(&last[3..], &[1.0, 0.0, -1.0]);
    }

    #[test]
    fn matches_brute_force() {
        let dough = blob(300, 1, 0.03);
        let tool = blob(200, 2, 0.035);
        let p = GraphParams::reference(0.007);
        let g = radius_graph(&Scene { dough: &dough, tool: &tool, floor: &[] }, &p).unwrap();
        let mut want = vec![];
        for (i, a) in dough.iter().enumerate() {
            for (j, b) in dough.iter().enumerate() {
                if (a - b).norm_squared() <= p.dough_radius_m.powi(2) {
                    want.push((j as u32, i as u32));
                }
            }
        }
        let mut got: Vec<_> = g.senders.iter().zip(&g.receivers).take(g.n_dough_edges).map(|(s, r)| (*r, *s)).collect();
        assert!(got.windows(2).all(|w| w[0].0 <= w[1].0), "grouped by receiver");
        got.sort_unstable();
        let mut want: Vec<_> = want.into_iter().map(|(s, r)| (r, s)).collect();
        want.sort_unstable();
        assert_eq!(got, want);
        for (t, q) in tool.iter().enumerate() {
            let mut d: Vec<(f32, u32)> = dough
                .iter()
                .enumerate()
                .map(|(j, b)| ((b - q).norm_squared(), j as u32))
                .filter(|x| x.0 <= p.tool_radius_m.powi(2))
                .collect();
            d.sort_by(|a, b| a.partial_cmp(b).unwrap());
            d.truncate(4);
            let mine: Vec<u32> = (g.n_dough_edges..g.len())
                .filter(|&e| g.senders[e] == (300 + t) as u32)
                .map(|e| g.receivers[e])
                .collect();
            assert_eq!(mine, d.iter().map(|x| x.1).collect::<Vec<_>>());
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let d = blob(10, 1, 0.03);
        let s = Scene { dough: &d, tool: &[], floor: &[] };
        for r in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let mut p = GraphParams::reference(0.005);
            p.dough_radius_m = r;
            assert!(matches!(radius_graph(&s, &p), Err(GraphError::NotPositive { .. })));
        }
        let empty = Scene { dough: &[], tool: &d, floor: &[] };
        assert!(matches!(radius_graph(&empty, &GraphParams::reference(0.005)), Err(GraphError::Empty { .. })));
        let mut t = d.clone();
        t[2].x = f32::NAN;
        let bad = Scene { dough: &d, tool: &t, floor: &[] };
        assert!(matches!(radius_graph(&bad, &GraphParams::reference(0.005)), Err(GraphError::NonFinite { .. })));
    }
}
