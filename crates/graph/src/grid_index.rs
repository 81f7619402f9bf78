//! Exact k-nearest neighbours on a uniform grid, for the dense, bounded-density clouds of perception.
//!
//! Points are bucketed into cubic cells sized to the typical k-th neighbour distance; a query gathers the cells
//! around its own and accepts the k nearest candidates only when the k-th is closer than the searched block's
//! faces, which makes the answer exact. Otherwise it widens the block, and after three rings falls back to the k-d
//! tree. On perception's clouds (15-40k points, k = 30-50) this is several times faster than the tree.
use crate::knn::PointIndex;
use crate::normals::unoriented_normal;
use crate::simd::{Columns, Isa};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// A uniform grid over points.
pub struct GridIndex {
    origin: [f32; 3],
    cell: f32,
    dims: [i64; 3],
    starts: Vec<u32>,
    /// The points in cell order, coordinates apart, with their indices.
    cols: Columns,
    isa: Option<Isa>,
}

/// Reusable buffers of one thread's queries.
#[derive(Default)]
pub struct Scratch {
    ids: Vec<MaybeUninit<u32>>,
    d2: Vec<MaybeUninit<f32>>,
    keys: Vec<u64>,
    bits: Vec<u32>,
    runs: Vec<(u32, u32)>,
}

const MAX_RING: i64 = 3;

impl GridIndex {
    /// Buckets `points` into cells of edge `cell_m`. `None` when empty or `cell_m` is not positive, or when the grid
    /// would be huge (sparse clouds belong in the k-d tree).
    pub fn new(points: &[Point3<f32>], cell_m: f32) -> Option<Self> {
        let (lo, hi) = robocook_core::point_cloud::bounds(points)?;
        if !(cell_m > 0.0) {
            return None;
        }
        let dims = [0, 1, 2].map(|a| ((hi[a] - lo[a]) / cell_m).floor() as i64 + 1);
        let ncells = dims.iter().product::<i64>();
        if ncells > 8 * points.len() as i64 + 1024 {
            return None;
        }
        let origin = [lo.x, lo.y, lo.z];
        let cell_of = |p: &Point3<f32>| {
            let c = [0, 1, 2].map(|a| (((p[a] - origin[a]) / cell_m) as i64).clamp(0, dims[a] - 1));
            (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as usize
        };
        let ids: Vec<usize> = points.iter().map(cell_of).collect();
        let mut starts = vec![0u32; ncells as usize + 1];
        for &c in &ids {
            starts[c + 1] += 1;
        }
        for c in 0..ncells as usize {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; points.len()];
        for (i, &c) in ids.iter().enumerate() {
            order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let cols = Columns::in_order(points, order);
        Some(Self { origin, cell: cell_m, dims, starts, cols, isa: crate::simd::best() })
    }

    /// The `k` nearest points to `q`, closest first, as (index, squared distance); `None` when the grid cannot
    /// certify the answer within three rings of cells (the caller then asks the k-d tree).
    pub fn knn(&self, q: &Point3<f32>, k: usize, cand: &mut Scratch) -> Option<Vec<(usize, f32)>> {
        self.knn_impl(q, k, cand, true)
    }

    /// As [`Self::knn`], in no particular order (saves the sort).
    pub fn knn_unordered(&self, q: &Point3<f32>, k: usize, cand: &mut Scratch) -> Option<Vec<(usize, f32)>> {
        self.knn_impl(q, k, cand, false)
    }

    fn knn_impl(&self, q: &Point3<f32>, k: usize, sc: &mut Scratch, sorted: bool) -> Option<Vec<(usize, f32)>> {
        if k == 0 {
            return Some(Vec::new());
        }
        self.knn_keys(q, k, None, sc)?;
        let top = &mut sc.keys[..k];
        if sorted {
            top.sort_unstable();
        }
        Some(top.iter().map(|&key| ((key & 0xffff_ffff) as usize, f32::from_bits((key >> 32) as u32))).collect())
    }

    /// The `k` nearest of `q` not flagged in `gone` at the front of `sc.keys`, in no order, as
    /// `(squared distance bits << 32) | index`; `None` as [`Self::knn`].
    fn knn_keys(&self, q: &Point3<f32>, k: usize, gone: Option<&[bool]>, sc: &mut Scratch) -> Option<()> {
        let found = self.gather_certified(q, k, gone, sc)?;
        // (squared distance, index) as one integer: a non-negative float's bits order like its value
        sc.keys.clear();
        // SAFETY: `gather` wrote the first `found` ids and distances.
        sc.keys
            .extend((0..found).map(|i| unsafe {
                ((sc.d2[i].assume_init().to_bits() as u64) << 32) | sc.ids[i].assume_init() as u64
            }));
        if k < found {
            sc.keys.select_nth_unstable(k - 1);
        }
        Some(())
    }

    /// The sum of the distances to the `k` nearest points of `q` and the `k`-th squared distance; `None` as
    /// [`Self::knn`]. Only the distances are selected (their bits, without indices), and nothing is allocated.
    fn knn_sum(&self, q: &Point3<f32>, k: usize, gone: Option<&[bool]>, sc: &mut Scratch) -> Option<(f64, f32)> {
        let found = self.gather_certified(q, k, gone, sc)?;
        let bits = &mut sc.bits;
        bits.clear();
        // SAFETY: `gather` wrote the first `found` distances.
        bits.extend((0..found).map(|i| unsafe { sc.d2[i].assume_init().to_bits() }));
        Some(sum_of_smallest(bits, k))
    }

    /// Every point within `r` of `q` (inclusive) into `sc.ids` / `sc.d2`; how many.
    fn within(&self, q: &Point3<f32>, r: f32, sc: &mut Scratch) -> usize {
        let cell_of = |x: f32, a: usize| (((x - self.origin[a]) / self.cell).floor() as i64).clamp(0, self.dims[a] - 1);
        let lo = [0, 1, 2].map(|a| cell_of(q[a] - r, a));
        let hi = [0, 1, 2].map(|a| cell_of(q[a] + r, a));
        self.block_runs(lo, hi, sc);
        self.gather_within([q.x, q.y, q.z], r * r, None, sc)
    }

    /// The points of the block of cells `lo..=hi` (clipped to the grid) as runs in `sc.runs`: each row of cells
    /// along x is a contiguous run of the cell-ordered points. Sizes the candidate buffers for them; how many points.
    fn block_runs(&self, lo: [i64; 3], hi: [i64; 3], sc: &mut Scratch) -> usize {
        sc.runs.clear();
        let mut total = 0usize;
        let (x0, x1) = (lo[0].max(0), hi[0].min(self.dims[0] - 1));
        for z in lo[2].max(0)..=hi[2].min(self.dims[2] - 1) {
            for y in lo[1].max(0)..=hi[1].min(self.dims[1] - 1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (s, e) = (self.starts[(row + x0) as usize], self.starts[(row + x1) as usize + 1]);
                if e > s {
                    sc.runs.push((s, e));
                    total += (e - s) as usize;
                }
            }
        }
        let slots = total + 2 * sc.runs.len() * 16 + 16;
        if sc.ids.len() < slots {
            sc.ids.resize(slots, MaybeUninit::uninit());
            sc.d2.resize(slots, MaybeUninit::uninit());
        }
        total
    }

    /// Gathers into `sc.ids` / `sc.d2` every point within the searched block's margin of `q`, widening the block
    /// until they are at least `k` (so they include the `k` nearest); how many. `None` after three rings.
    /// Points flagged in `gone` (by index) are not candidates.
    fn gather_certified(&self, q: &Point3<f32>, k: usize, gone: Option<&[bool]>, sc: &mut Scratch) -> Option<usize> {
        let c = [0, 1, 2].map(|a| (((q[a] - self.origin[a]) / self.cell).floor() as i64).clamp(0, self.dims[a] - 1));
        for r in 1..=MAX_RING {
            let lo = c.map(|x| x - r);
            let hi = c.map(|x| x + r);
            // distance from q to the nearest face of the searched block (faces on the grid's edge count as far):
            // only candidates within it can be certified as the k nearest
            let mut margin = f32::INFINITY;
            for a in 0..3 {
                if lo[a] > 0 {
                    margin = margin.min(q[a] - (self.origin[a] + lo[a] as f32 * self.cell));
                }
                if hi[a] < self.dims[a] - 1 {
                    margin = margin.min(self.origin[a] + (hi[a] + 1) as f32 * self.cell - q[a]);
                }
            }
            if self.block_runs(lo, hi, sc) < k {
                continue;
            }
            let p = [q.x, q.y, q.z];
            let m2 = margin * margin;
            let found = self.gather_within(p, m2, gone, sc);
            if found < k {
                continue;
            }
            return Some(found);
        }
        None
    }

    /// The points of `sc.runs` within `sqrt(m2)` of `p` and not `gone`, into `sc.ids` / `sc.d2`; how many.
    fn gather_within(&self, p: [f32; 3], m2: f32, gone: Option<&[bool]>, sc: &mut Scratch) -> usize {
        let found = match self.isa {
            // SAFETY: `simd::best` checked the CPU for the features these kernels are compiled with.
            #[cfg(target_arch = "x86_64")]
            Some(Isa::Avx512) => unsafe { avx512::gather(&self.cols, &sc.runs, p, m2, &mut sc.ids, &mut sc.d2) },
            #[cfg(target_arch = "x86_64")]
            Some(Isa::Avx2) => unsafe { avx2::gather(&self.cols, &sc.runs, p, m2, &mut sc.ids, &mut sc.d2) },
            _ => portable::gather(&self.cols, &sc.runs, p, m2, &mut sc.ids, &mut sc.d2),
        };
        match gone {
            None => found,
            Some(gone) => {
                // keep the candidates that are not gone, in place
                let mut kept = 0;
                for i in 0..found {
                    // SAFETY: `gather` wrote the first `found` ids and distances.
                    let id = unsafe { sc.ids[i].assume_init() };
                    if !gone[id as usize] {
                        sc.ids[kept] = sc.ids[i];
                        sc.d2[kept] = sc.d2[i];
                        kept += 1;
                    }
                }
                kept
            }
        }
    }
}

/// The sum of the square roots of the `k` smallest squared distances given as bits (a non-negative float's bits
/// order like its value), and the `k`-th of them. Each root in f32, summed in f64: exact whatever the order for
/// distances from a micrometre to metres, so that the sum does not depend on the order candidates were found in.
/// (A bisection on the value with vectorised counting, instead of the selection, was tried: no faster.)
fn sum_of_smallest(bits: &mut [u32], k: usize) -> (f64, f32) {
    let k = k.min(bits.len());
    if k == 0 {
        return (0.0, 0.0);
    }
    if k < bits.len() {
        bits.select_nth_unstable(k - 1);
    }
    let top = &bits[..k];
    let sum = top.iter().map(|&b| f32::from_bits(b).sqrt() as f64).sum();
    let kth = top.iter().copied().max().map_or(0.0, f32::from_bits);
    (sum, kth)
}

/// The candidate gathering, one body per vector width ([`crate::simd`]): each run's points tested `W` at a time,
/// those within the margin compressed out without branches.
macro_rules! gather_kernels {
    ($isa:ident $(, $features:literal)?) => {
        mod $isa {
            use crate::simd::$isa::*;
            use crate::simd::Columns;
            use std::mem::MaybeUninit;

            /// The points of the runs `[s, e)` within `sqrt(m2)` of `p`: their indices and squared distances, to the
            /// front of `ids` and `d2`; how many.
            $(#[target_feature(enable = $features)])?
            pub(super) fn gather(
                cols: &Columns,
                runs: &[(u32, u32)],
                p: [f32; 3],
                m2: f32,
                ids: &mut [MaybeUninit<u32>],
                d2: &mut [MaybeUninit<f32>],
            ) -> usize {
                let (ps, r) = (splat3(p), splat(m2));
                let mut c = 0;
                for &(s, e) in runs {
                    let (s, e) = (s as usize, e as usize);
                    let mut j = s / W * W;
                    while j < e {
                        // the lanes of this block that lie in [s, e)
                        let from = s.saturating_sub(j);
                        let to = (e - j).min(W);
                        let live = ((1u64 << to) - 1) as u32 & !(((1u64 << from) - 1) as u32);
                        let d = dist2_at(cols, j, &ps);
                        c += compress(le_mask(d, r) & live, cols, j, d, &mut ids[c..], Some(&mut d2[c..]));
                        j += W;
                    }
                }
                c
            }
        }
    };
}
#[cfg(target_arch = "x86_64")]
gather_kernels!(avx512, "avx512f,avx2,fma,popcnt,bmi1");
#[cfg(target_arch = "x86_64")]
gather_kernels!(avx2, "avx2,fma,popcnt,bmi1");
gather_kernels!(portable);

/// The `k` nearest points of `points` to each query, closest first: (index, squared distance). Exact; uses a grid
/// sized from a sample of the cloud and the k-d tree where the grid cannot answer. Parallel over queries.
pub fn knn_batch(points: &[Point3<f32>], queries: &[Point3<f32>], k: usize) -> Vec<Vec<(usize, f32)>> {
    knn_batch_impl(points, queries, k, true)
}

/// As [`knn_batch`], each query's neighbours in no particular order (when only the set matters: normals, means).
pub fn knn_batch_unordered(points: &[Point3<f32>], queries: &[Point3<f32>], k: usize) -> Vec<Vec<(usize, f32)>> {
    knn_batch_impl(points, queries, k, false)
}

fn knn_batch_impl(points: &[Point3<f32>], queries: &[Point3<f32>], k: usize, sorted: bool) -> Vec<Vec<(usize, f32)>> {
    let k = k.min(points.len());
    if k == 0 {
        return vec![Vec::new(); queries.len()];
    }
    let (tree, grid) = index_for(points, k, queries.len());
    queries
        .par_iter()
        .map_init(Scratch::default, |sc, q| match grid.as_ref().and_then(|g| g.knn_impl(q, k, sc, sorted)) {
            Some(v) => v,
            None => tree.knn(q, k),
        })
        .collect()
}

/// `f(i, neighbours)` for each query `i`, its `k` nearest points of `points` given as indices in no particular order
/// (the same order [`knn_batch_unordered`] gives): exact and parallel, as that function, without a list per query
/// kept (normals over a 15k-point cloud made 15k lists of 30 before).
pub fn knn_map<T: Send>(
    points: &[Point3<f32>],
    queries: &[Point3<f32>],
    k: usize,
    f: impl Fn(usize, &[u32]) -> T + Sync,
) -> Vec<T> {
    let k = k.min(points.len());
    if k == 0 {
        return (0..queries.len()).map(|i| f(i, &[])).collect();
    }
    let (tree, grid) = index_for(points, k, queries.len());
    queries
        .par_iter()
        .enumerate()
        .map_init(
            || (Scratch::default(), Vec::with_capacity(k)),
            |(sc, ids), (i, q)| {
                ids.clear();
                match grid.as_ref().and_then(|g| g.knn_keys(q, k, None, sc)) {
                    Some(()) => ids.extend(sc.keys[..k].iter().map(|&key| key as u32)),
                    None => ids.extend(tree.knn(q, k).into_iter().map(|x| x.0 as u32)),
                }
                f(i, ids)
            },
        )
        .collect()
}

/// A point's `k` nearest other points, in summary: what statistical outlier removal needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeighborStats {
    /// Mean distance to them, m.
    pub mean_m: f64,
    /// Squared distance to the farthest of them, m^2.
    pub kth_d2: f32,
}

/// For each point `points[i]` with `i` in `members`: the mean distance to its `k` nearest other points of `points`
/// (fewer when the cloud is smaller) and the `k`-th squared distance. Exact, as [`knn_batch`], and parallel; no
/// neighbour list is kept (outlier removal over a 17k-point camera cloud made 17k lists of 74 neighbours before).
/// A point's own copy, at distance 0, is the one left out; other copies of it count, at distance 0.
pub fn neighbor_stats(points: &[Point3<f32>], members: &[usize], k: usize) -> Vec<NeighborStats> {
    StatsIndex::new(points, k, members.len()).stats(members, None)
}

/// The indices behind [`neighbor_stats`], built once for a cloud and queried many times, also with points taken
/// out (repeated outlier removal queries the same cloud pass after pass, each time with fewer points).
pub struct StatsIndex<'a> {
    points: &'a [Point3<f32>],
    tree: PointIndex,
    grid: Option<GridIndex>,
    /// Neighbours searched: `k` others and the point itself.
    kk: usize,
}

impl<'a> StatsIndex<'a> {
    /// Indices over `points` for the statistics of `k` neighbours, for about `queries` queries at a time (a grid
    /// is built when there are enough to pay for it).
    pub fn new(points: &'a [Point3<f32>], k: usize, queries: usize) -> Self {
        let kk = (k + 1).min(points.len());
        let (tree, grid) = index_for(points, kk.max(1), queries);
        Self { points, tree, grid, kk }
    }

    /// [`neighbor_stats`] of the `members`, counting only the points not flagged in `gone` (by index; the members
    /// themselves must not be gone). With points gone, fewer than `k` may be left: the mean is then over those.
    pub fn stats(&self, members: &[usize], gone: Option<&[bool]>) -> Vec<NeighborStats> {
        let left = gone.map_or(self.points.len(), |g| g.iter().filter(|x| !**x).count());
        let kk = self.kk.min(left);
        if kk <= 1 {
            return vec![NeighborStats { mean_m: 0.0, kth_d2: 0.0 }; members.len()];
        }
        let others = (kk - 1) as f64;
        members
            .par_iter()
            .map_init(Scratch::default, |sc, &i| {
                let q = &self.points[i];
                let (sum, kth_d2) = self
                    .grid
                    .as_ref()
                    .and_then(|g| g.knn_sum(q, kk, gone, sc))
                    .unwrap_or_else(|| self.tree_sum(q, kk, gone));
                NeighborStats { mean_m: sum / others, kth_d2 }
            })
            .collect()
    }

    /// [`Self::stats`] of the `members` (nothing gone), and with them each one's unoriented PCA normal over its `kn`
    /// nearest points, itself among them (the neighbourhoods of [`knn_map`]; `crate::normals::orient_normal` orients
    /// them): both from one gathering of candidates, which holds the `k + 1` nearest. The statistics are those of
    /// `stats` exactly, the normals `pca_normals`' up to the order of the moments' sums. `None` for a normal where
    /// `kn` exceeds `k + 1` or the grid could not answer ([`Self::normals`] then).
    pub fn stats_and_normals(&self, members: &[usize], kn: usize) -> Vec<(NeighborStats, Option<Vector3<f32>>)> {
        let kk = self.kk;
        if kk <= 1 {
            return vec![(NeighborStats { mean_m: 0.0, kth_d2: 0.0 }, None); members.len()];
        }
        let others = (kk - 1) as f64;
        members
            .par_iter()
            .map_init(Scratch::default, |sc, &i| {
                let q = &self.points[i];
                let found =
                    self.grid.as_ref().filter(|_| (1..=kk).contains(&kn)).and_then(|g| g.knn_keys(q, kk, None, sc));
                if found.is_none() {
                    let (sum, kth_d2) = self.tree_sum(q, kk, None);
                    return (NeighborStats { mean_m: sum / others, kth_d2 }, None);
                }
                let top = &mut sc.keys[..kk];
                // the sum as `sum_of_smallest`'s: each root in f32, summed in f64, exact in any order
                let sum: f64 = top.iter().map(|&key| f32::from_bits((key >> 32) as u32).sqrt() as f64).sum();
                let kth_d2 = top.iter().map(|&key| (key >> 32) as u32).max().map_or(0.0, f32::from_bits);
                if kn < kk {
                    top.select_nth_unstable(kn - 1);
                }
                let nn = top[..kn].iter().map(|&key| (key & 0xffff_ffff) as usize);
                (NeighborStats { mean_m: sum / others, kth_d2 }, Some(unoriented_normal(self.points, nn, q)))
            })
            .collect()
    }

    /// The unoriented PCA normal of each of the `members` over its `kn` nearest points not flagged in `gone`, itself
    /// among them (as [`Self::stats_and_normals`]).
    pub fn normals(&self, members: &[usize], gone: Option<&[bool]>, kn: usize) -> Vec<Vector3<f32>> {
        let left = gone.map_or(self.points.len(), |g| g.iter().filter(|x| !**x).count());
        let kn = kn.min(left);
        if kn == 0 {
            return vec![Vector3::zeros(); members.len()];
        }
        members
            .par_iter()
            .map_init(Scratch::default, |sc, &i| {
                let q = &self.points[i];
                match self.grid.as_ref().and_then(|g| g.knn_keys(q, kn, gone, sc)) {
                    Some(()) => {
                        let nn = sc.keys[..kn].iter().map(|&key| (key & 0xffff_ffff) as usize);
                        unoriented_normal(self.points, nn, q)
                    }
                    None => unoriented_normal(self.points, self.tree_left(q, kn, gone).iter().map(|x| x.0), q),
                }
            })
            .collect()
    }

    /// The tree's answer, where the grid cannot give one: the sum and the last of [`Self::tree_left`]'s distances.
    fn tree_sum(&self, q: &Point3<f32>, kk: usize, gone: Option<&[bool]>) -> (f64, f32) {
        let left = self.tree_left(q, kk, gone);
        let sum = left.iter().map(|x| x.1.sqrt() as f64).sum();
        (sum, left.last().map_or(0.0, |x| x.1))
    }

    /// The tree's `kk` nearest of `q` not flagged in `gone`, closest first, as (index, squared distance): more
    /// neighbours asked for until `kk` are not gone (or all points were asked for).
    fn tree_left(&self, q: &Point3<f32>, kk: usize, gone: Option<&[bool]>) -> Vec<(usize, f32)> {
        let mut want = kk;
        loop {
            let l = self.tree.knn(q, want.min(self.points.len()));
            let left: Vec<(usize, f32)> = l.into_iter().filter(|x| gone.is_none_or(|g| !g[x.0])).take(kk).collect();
            if left.len() == kk || want >= self.points.len() {
                return left;
            }
            want *= 2;
        }
    }

    /// The points within `r` of `q` (inclusive), as (index, squared distance), unordered: from the grid where there
    /// is one (its cells are near the neighbour distance, so a radius of a few of them is a small block), else the
    /// tree.
    pub fn within(&self, q: &Point3<f32>, r: f32, sc: &mut Scratch) -> Vec<(usize, f32)> {
        match &self.grid {
            Some(g) => {
                let n = g.within(q, r, sc);
                // SAFETY: `within` wrote the first n ids and distances.
                (0..n).map(|i| unsafe { (sc.ids[i].assume_init() as usize, sc.d2[i].assume_init()) }).collect()
            }
            None => self.tree.within(q, r),
        }
    }
}

/// The k-d tree of `points`, and a grid sized to the typical `k`-th neighbour distance when there are enough
/// queries to pay for it.
fn index_for(points: &[Point3<f32>], k: usize, queries: usize) -> (PointIndex, Option<GridIndex>) {
    let tree = PointIndex::new(points);
    // cell = the typical k-th neighbour distance, from a few queries on the tree
    let step = (points.len() / 64).max(1);
    let mut kth: Vec<f32> =
        points.iter().step_by(step).map(|p| tree.knn(p, k).last().map_or(0.0, |x| x.1.sqrt())).collect();
    kth.sort_by(f32::total_cmp);
    let cell = kth.get(kth.len() * 3 / 4).copied().unwrap_or(0.0) * 1.05;
    let grid = if queries >= 256 { GridIndex::new(points, cell) } else { None };
    (tree, grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn sum_of_smallest_equals_sorting_with_ties() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for round in 0..300 {
            let n = 1 + round % 60;
            // few distinct values in half the rounds: ties at the k-th
            let vals: Vec<f32> = (0..n)
                .map(|_| if round % 2 == 0 { rng.random::<f32>() } else { (rng.random_range(0..5u32)) as f32 * 0.25 })
                .collect();
            for k in [1, n / 2 + 1, n] {
                let mut bits: Vec<u32> = vals.iter().map(|v| v.to_bits()).collect();
                let mut sorted = vals.clone();
                sorted.sort_by(f32::total_cmp);
                let want: f64 = sorted[..k].iter().map(|v| v.sqrt() as f64).sum();
                let (sum, kth) = sum_of_smallest(&mut bits, k);
                assert!((sum - want).abs() <= 1e-12 * want.max(1.0), "round {round} k {k}: {sum} vs {want}");
                assert_eq!(kth, sorted[k - 1], "round {round} k {k}");
            }
        }
    }

    #[test]
    fn equals_the_tree() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        // a surface-like cloud with a few far outliers
        let mut pts: Vec<Point3<f32>> = (0..5000)
            .map(|_| {
                let (u, v): (f32, f32) = (rng.random(), rng.random());
                Point3::new(0.06 * u, 0.05 * v, 0.01 * (6.0 * u).sin() + 0.0005 * rng.random::<f32>())
            })
            .collect();
        pts.push(Point3::new(0.3, 0.3, 0.3));
        pts.push(Point3::new(-0.2, 0.1, 0.0));
        let tree = PointIndex::new(&pts);
        let got = knn_batch(&pts, &pts, 30);
        for (i, q) in pts.iter().enumerate() {
            let want = tree.knn(q, 30);
            let gd: Vec<f32> = got[i].iter().map(|x| x.1).collect();
            let wd: Vec<f32> = want.iter().map(|x| x.1).collect();
            assert_eq!(gd, wd, "query {i}");
        }
        // the summaries: the k nearest others' mean distance and the k-th, for every point and for a subset
        let members: Vec<usize> = (0..pts.len()).collect();
        for (k, members) in [(30, &members[..]), (7, &members[100..400])] {
            let stats = neighbor_stats(&pts, members, k);
            for (s, &i) in stats.iter().zip(members) {
                let want = tree.knn(&pts[i], k + 1); // itself first
                let mean = want[1..].iter().map(|x| x.1.sqrt() as f64).sum::<f64>() / k as f64;
                assert!((s.mean_m - mean).abs() <= 1e-6 * mean, "point {i}: {} vs {mean}", s.mean_m);
                assert_eq!(s.kth_d2, want[k].1, "point {i}");
            }
        }
        // radius queries from the statistics' grid, against the tree's
        let index = StatsIndex::new(&pts, 30, pts.len());
        let mut sc = Scratch::default();
        for (i, q) in pts.iter().enumerate().step_by(37) {
            for r in [0.0005, 0.002, 0.006] {
                let mut got: Vec<usize> = index.within(q, r, &mut sc).into_iter().map(|x| x.0).collect();
                let mut want: Vec<usize> = tree.within(q, r).into_iter().map(|x| x.0).collect();
                got.sort_unstable();
                want.sort_unstable();
                assert_eq!(got, want, "point {i}, radius {r}");
            }
        }
        let un = knn_batch_unordered(&pts, &pts, 30);
        for (a, b) in un.iter().zip(&got) {
            let mut a: Vec<f32> = a.iter().map(|x| x.1).collect();
            a.sort_by(f32::total_cmp);
            assert_eq!(a, b.iter().map(|x| x.1).collect::<Vec<_>>());
        }
    }
}
