//! The RoboCook interaction graph: which particles send messages to which dough particles.
//!
//! Nodes are numbered dough `[0, N)`, floor `[N, N + F)`, tool `[N + F, N + F + M)`. Receivers are dough particles
//! only. Dough->dough edges join every pair within `dough_radius_m` (self-loops included, as the reference does);
//! each tool particle sends to its (at most) `max_tool_neighbors` nearest dough particles within `tool_radius_m`:
//! the true nearest, where the original's selection was buggy. Floor particles are nodes without edges. Edges are
//! `(sender, receiver)`, the PyTorch Geometric `(2, E)` layout (`edge_index[0]` = source): dough edges first, by
//! receiver then sender; then tool edges, by tool particle then distance. The build is deterministic.
//!
//! The search is a uniform grid of cell edge = the larger radius over the dough particles (27 cells per query):
//! for the few hundred particles of a GNN step it beats a k-d tree, whose build alone costs more.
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
    /// At most this many dough receivers per tool particle (the nearest).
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
    let grid = CellGrid::new(scene.dough, params.dough_radius_m.max(params.tool_radius_m));
    let mut g = RadiusGraph { n_dough: n, n_floor: f, n_tool: m, ..Default::default() };
    let rd2 = params.dough_radius_m * params.dough_radius_m;
    let mut found: Vec<u32> = Vec::with_capacity(64);
    for (i, p) in scene.dough.iter().enumerate() {
        found.clear();
        grid.for_each_near(p, |j, d2| {
            if d2 <= rd2 && (params.self_loops || j != i) {
                found.push(j as u32);
            }
        });
        found.sort_unstable();
        g.senders.extend_from_slice(&found);
        g.receivers.extend(std::iter::repeat_n(i as u32, found.len()));
    }
    g.n_dough_edges = g.senders.len();
    let k = params.max_tool_neighbors;
    if k > 0 {
        let rt2 = params.tool_radius_m * params.tool_radius_m;
        let mut best: Vec<(f32, u32)> = Vec::with_capacity(k + 1);
        for (t, p) in scene.tool.iter().enumerate() {
            if !grid.may_reach(p, params.tool_radius_m) {
                continue;
            }
            best.clear();
            grid.for_each_near(p, |j, d2| {
                if d2 <= rt2 && (best.len() < k || (d2, j as u32) < best[k - 1]) {
                    let at = best.partition_point(|b| *b < (d2, j as u32));
                    best.insert(at, (d2, j as u32));
                    best.truncate(k);
                }
            });
            let sender = (n + f + t) as u32;
            for &(_, j) in &best {
                g.senders.push(sender);
                g.receivers.push(j);
            }
        }
    }
    Ok(g)
}

/// Builds the graphs of many scenes in parallel.
pub fn radius_graph_batch(scenes: &[Scene<'_>], params: &GraphParams) -> Result<Vec<RadiusGraph>, GraphError> {
    scenes.par_iter().map(|s| radius_graph(s, params)).collect()
}

/// Dough particles bucketed into cubic cells (a counting sort by cell).
struct CellGrid<'a> {
    pts: &'a [Point3<f32>],
    lo: Point3<f32>,
    hi: Point3<f32>,
    inv: f32,
    dims: [i32; 3],
    starts: Vec<u32>,
    order: Vec<u32>,
}

impl<'a> CellGrid<'a> {
    fn new(pts: &'a [Point3<f32>], cell: f32) -> Self {
        let (lo, hi) = robocook_core::point_cloud::bounds(pts).expect("non-empty");
        // Cap the cell count for clouds much larger than the radius (the cells then hold more points each).
        let extent = hi - lo;
        let mut cell = cell;
        while (0..3).map(|a| (extent[a] / cell) as f64 + 1.0).product::<f64>() > 4.0 * pts.len() as f64 + 64.0 {
            cell *= 2.0;
        }
        let inv = 1.0 / cell;
        let dims = [0, 1, 2].map(|a| (extent[a] * inv) as i32 + 1);
        let ncell = (dims[0] * dims[1] * dims[2]) as usize;
        let mut starts = vec![0u32; ncell + 1];
        let ids: Vec<u32> = pts.iter().map(|p| Self::cell_of(lo, inv, dims, p)).collect();
        for &c in &ids {
            starts[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; pts.len()];
        for (i, &c) in ids.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        Self { pts, lo, hi, inv, dims, starts, order }
    }

    fn cell_of(lo: Point3<f32>, inv: f32, dims: [i32; 3], p: &Point3<f32>) -> u32 {
        let c = [0, 1, 2].map(|a| (((p[a] - lo[a]) * inv) as i32).clamp(0, dims[a] - 1));
        (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as u32
    }

    /// False when `p` is farther than `r` from the dough's bounding box (no dough particle within `r`).
    fn may_reach(&self, p: &Point3<f32>, r: f32) -> bool {
        (0..3).all(|a| p[a] >= self.lo[a] - r && p[a] <= self.hi[a] + r)
    }

    /// Calls `f(index, squared distance)` for every point in the 27 cells around `p` (a superset of the points
    /// within one cell edge), in a fixed order.
    fn for_each_near(&self, p: &Point3<f32>, mut f: impl FnMut(usize, f32)) {
        let c = [0, 1, 2].map(|a| ((p[a] - self.lo[a]) * self.inv).floor() as i32);
        for z in (c[2] - 1).max(0)..=(c[2] + 1).min(self.dims[2] - 1) {
            for y in (c[1] - 1).max(0)..=(c[1] + 1).min(self.dims[1] - 1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (x0, x1) = ((c[0] - 1).max(0), (c[0] + 1).min(self.dims[0] - 1));
                if x0 > x1 {
                    continue;
                }
                // the three cells of a row are contiguous in the sorted order
                let (a, b) = (self.starts[(row + x0) as usize], self.starts[(row + x1) as usize + 1]);
                for &j in &self.order[a as usize..b as usize] {
                    let j = j as usize;
                    f(j, (self.pts[j] - p).norm_squared());
                }
            }
        }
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
        // dough: 0<->1 and three self-loops; tool 0 (node 4) reaches dough 0 and 1; the floor (node 3) has none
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
        let got: Vec<_> = g.senders.iter().zip(&g.receivers).take(g.n_dough_edges).map(|(s, r)| (*s, *r)).collect();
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
