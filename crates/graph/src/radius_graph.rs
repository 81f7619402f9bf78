//! The RoboCook interaction graph: which particles send messages to which dough particles.
//!
//! Nodes are numbered dough `[0, N)`, floor `[N, N + F)`, tool `[N + F, N + F + M)`. Receivers are dough particles
//! only. Dough->dough edges join every pair within `dough_radius_m` (self-loops included, as the reference does);
//! each tool particle sends to its (at most) `max_tool_neighbors` nearest dough particles within `tool_radius_m`:
//! the true nearest, where the original's selection was buggy. Floor particles are nodes without edges. Edges are
//! `(sender, receiver)`, the PyTorch Geometric `(2, E)` layout (`edge_index[0]` = source): dough edges first, by
//! receiver, each receiver's senders in x order (ties by index; itself among them); then tool edges, by tool particle,
//! each tool particle's receivers by distance (ties by index). The same input always gives the same edges in the same
//! order on every CPU.
//!
//! The search: the dough sorted along x (structure of arrays), each query (dough or tool particle, in x order) against
//! the window of dough whose x gap could be within the radius, sliding as the queries advance; the window's blocks are
//! tested 16 or 8 lanes at a time and the hits compressed out without branches (`crate::simd`; AVX-512, AVX2, or
//! plain arrays elsewhere, one kernel body for all three). Measured on the peer's scenes (300 dough + 200 tool
//! particles): ~55-85 us per graph against ~135 us for the scalar sweep it replaced, which was itself ~3x faster than
//! a uniform grid.
use crate::error::{GraphError, check_points};
use crate::simd::{Columns, Isa};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::mem::MaybeUninit;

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
    check_scene(scene, params)?;
    Ok(build(scene, params, crate::simd::best()))
}

fn check_scene(scene: &Scene<'_>, params: &GraphParams) -> Result<(), GraphError> {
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
    Ok(())
}

/// Graphs of one or more scenes in PyTorch Geometric's layout, written straight as the `(2, E)` int64 edge index
/// that training feeds the GNN: the same edges in the same order as [`radius_graph`], without the `u32` graph and its
/// conversion in between (from Python the output's memory is cold, and one pass over it instead of two counts).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EdgeIndex {
    /// Row-major `(2, E)`: the senders of all edges, then their receivers. Scene `b`'s node ids are offset by the
    /// node counts (dough + floor + tool) of the scenes before it, as a PyTorch Geometric batch numbers them.
    pub data: Vec<i64>,
    /// Scene `b`'s edges are `ptr[b]..ptr[b + 1]` (`B + 1` entries).
    pub ptr: Vec<usize>,
    /// Per scene, how many of its edges (its first ones) are dough->dough.
    pub n_dough_edges: Vec<usize>,
}

impl EdgeIndex {
    /// Number of edges, all scenes together.
    pub fn len(&self) -> usize {
        self.ptr.last().copied().unwrap_or(0)
    }

    /// True when there is no edge.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sender of each edge.
    pub fn senders(&self) -> &[i64] {
        &self.data[..self.len()]
    }

    /// The receiver of each edge.
    pub fn receivers(&self) -> &[i64] {
        &self.data[self.len()..]
    }
}

/// Builds the graphs of `scenes` as one [`EdgeIndex`]; more than one scene are searched and written in parallel.
pub fn edge_index(scenes: &[Scene<'_>], params: &GraphParams) -> Result<EdgeIndex, GraphError> {
    edge_index_on(scenes, params, true)
}

/// [`edge_index`] on the calling thread only. For callers whose other cores are busy anyway: between the forward
/// passes of a tch rollout libtorch's OpenMP threads still spin on them, and the rayon pool's threads lose to them
/// (measured on a batch of 3 gripper candidates: 6.2-7.0 ms of graphs and normals per rollout in parallel, 3.1-3.7 ms
/// on one thread).
pub fn edge_index_serial(scenes: &[Scene<'_>], params: &GraphParams) -> Result<EdgeIndex, GraphError> {
    edge_index_on(scenes, params, false)
}

fn edge_index_on(scenes: &[Scene<'_>], params: &GraphParams, parallel: bool) -> Result<EdgeIndex, GraphError> {
    for s in scenes {
        check_scene(s, params)?;
    }
    let isa = crate::simd::best();
    let found: Vec<Found> = if parallel && scenes.len() > 1 {
        scenes.par_iter().map(|s| search(s, params, isa)).collect()
    } else {
        scenes.iter().map(|s| search(s, params, isa)).collect()
    };
    let mut ptr = vec![0];
    ptr.extend(found.iter().scan(0, |e, f| {
        *e += f.len();
        Some(*e)
    }));
    let e = *ptr.last().unwrap_or(&0);
    let mut data = Vec::with_capacity(2 * e);
    let (senders, receivers) = data.spare_capacity_mut()[..2 * e].split_at_mut(e);
    // each scene's share of the two rows, and its first node id
    let mut parts = Vec::with_capacity(found.len());
    let (mut s_rest, mut r_rest, mut first_node) = (senders, receivers, 0i64);
    for f in &found {
        let (s, sr) = s_rest.split_at_mut(f.len());
        let (r, rr) = r_rest.split_at_mut(f.len());
        parts.push((f, s, r, first_node));
        (s_rest, r_rest) = (sr, rr);
        first_node += (f.n_dough + f.n_floor + f.n_tool()) as i64;
    }
    type Part<'a> = (&'a Found, &'a mut [MaybeUninit<i64>], &'a mut [MaybeUninit<i64>], i64);
    let write = |(f, s, r, o): Part<'_>| f.write(s, r, |id| id as i64 + o);
    if parallel && parts.len() > 1 {
        parts.into_par_iter().for_each(write);
    } else {
        parts.into_iter().for_each(write);
    }
    // SAFETY: the scenes' parts cover both rows, and `write` initialised every slot of each.
    unsafe { data.set_len(2 * e) };
    let n_dough_edges = found.iter().map(|f| f.n_dough_edges).collect();
    Ok(EdgeIndex { data, ptr, n_dough_edges })
}

/// The graph of a checked scene, searched with the kernels of `isa` (the portable ones for `None`).
fn build(scene: &Scene<'_>, params: &GraphParams, isa: Option<Isa>) -> RadiusGraph {
    search(scene, params, isa).into_graph()
}

/// Searches a checked scene with the kernels of `isa`. The two edge sets are independent; searching them on two
/// threads (rayon::join) was tried: from a thread outside the pool (the main thread, Python) waking a worker cost as
/// much as it saved, so batches run in parallel instead.
fn search(scene: &Scene<'_>, params: &GraphParams, isa: Option<Isa>) -> Found {
    let (n, m) = (scene.dough.len(), scene.tool.len());
    let cols = Columns::sorted_by_x(scene.dough);
    let (rd2, rt2, k) = (params.dough_radius_m.powi(2), params.tool_radius_m.powi(2), params.max_tool_neighbors);
    let dough = DoughQuery { cols: &cols, r2: rd2, self_loops: params.self_loops };
    let mut found = Found {
        ids: Vec::with_capacity(32 * n + k * m),
        start: vec![0; n + m],
        base: 0,
        n_dough: n,
        n_floor: scene.floor.len(),
        n_dough_edges: 0,
    };
    match isa {
        // SAFETY: `simd::best` checked the CPU for the features these kernels are compiled with.
        #[cfg(target_arch = "x86_64")]
        Some(Isa::Avx512) => unsafe { avx512::dough_edges(&dough, &mut found) },
        #[cfg(target_arch = "x86_64")]
        Some(Isa::Avx2) => unsafe { avx2::dough_edges(&dough, &mut found) },
        _ => portable::dough_edges(&dough, &mut found),
    }
    found.n_dough_edges = found.ids.len();
    found.base = n;
    if k > 0 && m > 0 {
        let tool_order = crate::simd::x_order(scene.tool);
        let tool = ToolQuery { cols: &cols, tool: scene.tool, order: &tool_order, r2: rt2, k };
        match isa {
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Some(Isa::Avx512) => unsafe { avx512::tool_edges(&tool, &mut found) },
            #[cfg(target_arch = "x86_64")]
            Some(Isa::Avx2) => unsafe { avx2::tool_edges(&tool, &mut found) },
            _ => portable::tool_edges(&tool, &mut found),
        }
    }
    found
}

/// Every pair of `points` within `radius_m` (the dough->dough search of [`radius_graph`], self included): calls
/// `each(i, found)` for each point `i` in index order with the indices found within reach of it, in no set order.
/// [`crate::normals::particle_normals`] takes its neighbourhoods from here.
pub(crate) fn for_each_neighbourhood(points: &[Point3<f32>], radius_m: f32, mut each: impl FnMut(usize, &[u32])) {
    let params =
        GraphParams { dough_radius_m: radius_m, tool_radius_m: radius_m, max_tool_neighbors: 0, self_loops: true };
    let found = search(&Scene { dough: points, tool: &[], floor: &[] }, &params, crate::simd::best());
    for i in 0..points.len() {
        each(i, found.finds(i));
    }
}

/// What the searches found, by query: the queries run in x order (so that their windows slide instead of being
/// searched for), and each one's finds go to `ids` at `offset..offset + len`, where `start[base + query]` holds
/// `(offset, len)` packed (the dough queries at base 0, the tool queries after them). `ids` holds the edges in
/// search order; [`Found::write`] puts them in the documented order, in whichever integer type the caller wants.
struct Found {
    ids: Vec<u32>,
    start: Vec<u64>,
    base: usize,
    n_dough: usize,
    n_floor: usize,
    n_dough_edges: usize,
}

impl Found {
    fn record(&mut self, query: u32, offset: usize, len: usize) {
        self.start[self.base + query as usize] = ((offset as u64) << 32) | len as u64;
    }

    /// Number of edges.
    fn len(&self) -> usize {
        self.ids.len()
    }

    /// What query `q` found (dough queries first, then tool queries), in search order.
    fn finds(&self, q: usize) -> &[u32] {
        let packed = self.start[q];
        let (off, len) = ((packed >> 32) as usize, (packed & 0xffff_ffff) as usize);
        &self.ids[off..off + len]
    }

    /// Tool particles.
    fn n_tool(&self) -> usize {
        self.start.len() - self.n_dough
    }

    /// Writes the edges, in the documented order, as `node(id)`: for each dough receiver in index order its senders
    /// (found, receiver), then for each tool particle in index order (first tool node + query, found). Writes every
    /// one of the `len()` slots of both (into uninitialised memory: zeroing it first would be a second pass).
    fn write<T: Copy>(
        &self,
        senders: &mut [MaybeUninit<T>],
        receivers: &mut [MaybeUninit<T>],
        node: impl Fn(u32) -> T,
    ) {
        assert!(senders.len() == self.len() && receivers.len() == self.len());
        let (n, first_tool) = (self.n_dough, (self.n_dough + self.n_floor) as u32);
        let mut at = 0;
        for q in 0..self.start.len() {
            let ids = self.finds(q);
            let len = ids.len();
            let (s, r) = (&mut senders[at..at + len], &mut receivers[at..at + len]);
            let (found, query) = if q < n { (s, r) } else { (r, s) };
            let query_node = node(if q < n { q as u32 } else { first_tool + (q - n) as u32 });
            for (f, &id) in found.iter_mut().zip(ids) {
                f.write(node(id));
            }
            query.fill(MaybeUninit::new(query_node));
            at += len;
        }
        // every query's finds are in `ids` once, so the slots written are all of them
        assert_eq!(at, self.len());
    }

    fn into_graph(self) -> RadiusGraph {
        let e = self.len();
        let (mut senders, mut receivers) = (Vec::with_capacity(e), Vec::with_capacity(e));
        self.write(&mut senders.spare_capacity_mut()[..e], &mut receivers.spare_capacity_mut()[..e], |id| id);
        // SAFETY: `write` initialised the first e slots of both.
        unsafe {
            senders.set_len(e);
            receivers.set_len(e);
        }
        let (n_dough, n_floor, n_tool) = (self.n_dough, self.n_floor, self.n_tool());
        RadiusGraph { senders, receivers, n_dough_edges: self.n_dough_edges, n_dough, n_floor, n_tool }
    }
}

/// The dough->dough search: each dough particle, in x order, against the dough sorted along x.
struct DoughQuery<'a> {
    cols: &'a Columns,
    r2: f32,
    self_loops: bool,
}

/// The tool->dough search: each tool particle, in x order (`order`), against the dough sorted along x.
struct ToolQuery<'a> {
    cols: &'a Columns,
    tool: &'a [Point3<f32>],
    order: &'a [u32],
    r2: f32,
    k: usize,
}

/// A window `[lo, hi)` of x-sorted positions sliding along with queries of growing x: after `advance(x)` it holds
/// every position whose squared x gap to `x` (the same subtraction the distance tests make) is at most `r2`, so
/// nothing the distance test `<= r2` accepts is outside (a squared distance is at least its first term).
struct Window {
    lo: usize,
    hi: usize,
}

impl Window {
    #[inline(always)]
    fn advance(&mut self, xs: &[f32], x: f32, r2: f32) {
        while self.lo < xs.len() && xs[self.lo] < x && (xs[self.lo] - x) * (xs[self.lo] - x) > r2 {
            self.lo += 1;
        }
        self.hi = self.hi.max(self.lo);
        while self.hi < xs.len() && (xs[self.hi] <= x || (xs[self.hi] - x) * (xs[self.hi] - x) <= r2) {
            self.hi += 1;
        }
    }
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

/// The search, one body for every vector width ([`crate::simd`]: AVX-512, AVX2, and plain arrays). Each query point
/// tests, `W` lanes at a time, the blocks of the x-sorted dough that overlap its x window, and the lanes that pass are
/// compressed out without branches.
macro_rules! kernels {
    ($isa:ident $(, $features:literal)?) => {
        mod $isa {
            use super::{DoughQuery, Found, ToolQuery, Window, key, nearest_k};
            use crate::simd::$isa::*;
            use std::mem::MaybeUninit;

            /// Each dough particle's senders: the particles within the radius (itself too with self-loops), in x
            /// order (ties by index). Each pair is tested twice, once per receiver, so that each receiver's senders
            /// come out in their final order: cheaper, measured, than visiting each pair once and grouping.
            $(#[target_feature(enable = $features)])?
            pub(super) fn dough_edges(q: &DoughQuery<'_>, out: &mut Found) {
                let cols = q.cols;
                let (n, xs) = (cols.len, &cols.c[0][..cols.len]);
                let r = splat(q.r2);
                let unused = splat(0.0);
                let mut w = Window { lo: 0, hi: 0 };
                for own in 0..n {
                    let p = [cols.c[0][own], cols.c[1][own], cols.c[2][own]];
                    w.advance(xs, p[0], q.r2);
                    let start = out.ids.len();
                    out.ids.reserve(w.hi - w.lo + 2 * W);
                    let spare = out.ids.spare_capacity_mut();
                    let ps = splat3(p);
                    // without self-loops, the receiver's own lane is cleared in its block
                    let own_block = own / W * W;
                    let own_bit = if q.self_loops { 0 } else { 1u32 << (own - own_block) };
                    let (mut k, mut j) = (0, w.lo / W * W);
                    while j < w.hi {
                        let mask = le_mask(dist2_at(cols, j, &ps), r) & !(own_bit * (j == own_block) as u32);
                        k += compress(mask, cols, j, unused, &mut spare[k..], None);
                        j += W;
                    }
                    // SAFETY: the compresses wrote the first k spare slots.
                    unsafe { out.ids.set_len(start + k) };
                    out.record(cols.ids[own], start, k);
                }
            }

            /// Each tool particle's (at most) `k` nearest dough particles within the radius, nearest first, ties by
            /// index: the candidates compressed out of the window's blocks, then [`nearest_k`].
            $(#[target_feature(enable = $features)])?
            pub(super) fn tool_edges(q: &ToolQuery<'_>, out: &mut Found) {
                let cols = q.cols;
                let xs = &cols.c[0][..cols.len];
                let slots = cols.padded_len() + W;
                let mut ids = vec![MaybeUninit::<u32>::uninit(); slots];
                let mut d2 = vec![MaybeUninit::<f32>::uninit(); slots];
                let mut keys: Vec<u64> = Vec::with_capacity(cols.len);
                let r = splat(q.r2);
                let mut w = Window { lo: 0, hi: 0 };
                for &t in q.order {
                    let p = q.tool[t as usize];
                    w.advance(xs, p.x, q.r2);
                    let ps = splat3([p.x, p.y, p.z]);
                    let (mut c, mut j) = (0, w.lo / W * W);
                    while j < w.hi {
                        let d = dist2_at(cols, j, &ps);
                        c += compress(le_mask(d, r), cols, j, d, &mut ids[c..], Some(&mut d2[c..]));
                        j += W;
                    }
                    keys.clear();
                    // SAFETY: the compresses wrote the first c ids and distances.
                    keys.extend((0..c).map(|i| unsafe { key(d2[i].assume_init(), ids[i].assume_init()) }));
                    let best = nearest_k(&mut keys, q.k);
                    let start = out.ids.len();
                    out.ids.extend(best.iter().map(|&b| b as u32));
                    out.record(t, start, best.len());
                }
            }
        }
    };
}
#[cfg(target_arch = "x86_64")]
kernels!(avx512, "avx512f,avx2,fma,popcnt,bmi1");
#[cfg(target_arch = "x86_64")]
kernels!(avx2, "avx2,fma,popcnt,bmi1");
kernels!(portable);

/// Builds the graphs of many scenes in parallel.
pub fn radius_graph_batch(scenes: &[Scene<'_>], params: &GraphParams) -> Result<Vec<RadiusGraph>, GraphError> {
    scenes.par_iter().map(|s| radius_graph(s, params)).collect()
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
        // dough: 0<->1 and three self-loops (senders in x order); tool 0 (node 4) reaches dough 0 and 1; the floor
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

    /// The vector units this CPU can run, and the portable kernels.
    fn isas() -> Vec<Option<Isa>> {
        let mut v = vec![None];
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            if avx2 {
                v.push(Some(Isa::Avx2));
            }
            if avx2 && is_x86_feature_detected!("avx512f") {
                v.push(Some(Isa::Avx512));
            }
        }
        v
    }

    /// Edges by brute force, in the documented order: by receiver, senders in x order (ties by index); tool
    /// particles in order, each one's nearest first (ties by index). Distances as the kernels compute them.
    fn brute_force(dough: &[Point3<f32>], tool: &[Point3<f32>], p: &GraphParams) -> Vec<(u32, u32)> {
        let d2 = |a: &Point3<f32>, b: &Point3<f32>| {
            let (dx, dy, dz) = (b.x - a.x, b.y - a.y, b.z - a.z);
            dx * dx + dy * dy + dz * dz
        };
        let order = crate::simd::x_order(dough);
        let mut want = vec![];
        for (r, a) in dough.iter().enumerate() {
            for &s in &order {
                let ok = d2(a, &dough[s as usize]) <= p.dough_radius_m.powi(2);
                if ok && (p.self_loops || s as usize != r) {
                    want.push((s, r as u32));
                }
            }
        }
        for (t, q) in tool.iter().enumerate() {
            let mut c: Vec<(u32, u32)> = (0..dough.len() as u32)
                .map(|j| (d2(q, &dough[j as usize]).to_bits(), j))
                .filter(|x| f32::from_bits(x.0) <= p.tool_radius_m.powi(2))
                .collect();
            c.sort_unstable();
            want.extend(c.iter().take(p.max_tool_neighbors).map(|x| ((dough.len() + t) as u32, x.1)));
        }
        want
    }

    #[test]
    fn every_path_matches_brute_force() {
        // random blobs, and points on a millimetre lattice (pairs exactly on the radius, equal distances)
        let lattice = |n: usize, seed: u32| -> Vec<Point3<f32>> {
            blob(n, seed, 0.03).iter().map(|p| p.map(|c| (c * 1000.0).round() / 1000.0)).collect()
        };
        let cases = [
            (blob(300, 1, 0.03), blob(200, 2, 0.035), 4),
            (lattice(301, 3), lattice(77, 4), 4),
            (lattice(1000, 5), lattice(50, 6), 40),
            (blob(17, 7, 0.01), blob(5, 8, 0.01), 1),
            (blob(1, 9, 0.01), vec![], 4),
            (blob(40, 10, 0.02), blob(30, 11, 0.02), 0),
        ];
        for (dough, tool, k) in &cases {
            for self_loops in [true, false] {
                let p = GraphParams { dough_radius_m: 0.01, tool_radius_m: 0.012, max_tool_neighbors: *k, self_loops };
                let want = brute_force(dough, tool, &p);
                let scene = Scene { dough, tool, floor: &[] };
                for isa in isas() {
                    let g = build(&scene, &p, isa);
                    let got: Vec<(u32, u32)> = g.senders.iter().copied().zip(g.receivers.iter().copied()).collect();
                    let at = (0..got.len().max(want.len())).find(|&e| got.get(e) != want.get(e));
                    assert!(
                        at.is_none(),
                        "{isa:?}, {} dough, k={k}, self-loops {self_loops}: edge {at:?} of {}/{} differs",
                        dough.len(),
                        got.len(),
                        want.len()
                    );
                    let n_dd = want.iter().filter(|e| (e.0 as usize) < dough.len()).count();
                    assert_eq!(g.n_dough_edges, n_dd);
                }
            }
        }
    }

    #[test]
    fn edge_index_is_the_graphs_in_a_batch() {
        let (d, t, fl) =
            ([blob(300, 1, 0.03), blob(120, 3, 0.02)], [blob(200, 2, 0.035), blob(0, 4, 0.01)], blob(7, 5, 0.04));
        let scenes: Vec<Scene<'_>> = d.iter().zip(&t).map(|(d, t)| Scene { dough: d, tool: t, floor: &fl }).collect();
        let p = GraphParams { dough_radius_m: 0.01, tool_radius_m: 0.012, max_tool_neighbors: 4, self_loops: false };
        for batch in [&scenes[..1], &scenes[1..], &scenes[..]] {
            let ei = edge_index(batch, &p).unwrap();
            let graphs = radius_graph_batch(batch, &p).unwrap();
            let (mut want_s, mut want_r, mut first) = (vec![], vec![], 0i64);
            for g in &graphs {
                want_s.extend(g.senders.iter().map(|&x| x as i64 + first));
                want_r.extend(g.receivers.iter().map(|&x| x as i64 + first));
                first += g.n_nodes() as i64;
            }
            assert!(!want_s.is_empty());
            assert_eq!((ei.senders(), ei.receivers()), (&want_s[..], &want_r[..]));
            assert_eq!(ei.n_dough_edges, graphs.iter().map(|g| g.n_dough_edges).collect::<Vec<_>>());
            let mut ptr = vec![0];
            for g in &graphs {
                ptr.push(ptr.last().unwrap() + g.len());
            }
            assert_eq!(ei.ptr, ptr);
            assert_eq!(edge_index_serial(batch, &p).unwrap(), ei);
        }
        assert!(edge_index(&[], &p).unwrap().is_empty());
        let bad = [scenes[0], Scene { dough: &[], tool: &t[0], floor: &[] }];
        assert!(matches!(edge_index(&bad, &p), Err(GraphError::Empty { .. })));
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
