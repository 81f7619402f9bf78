//! Exact linear assignment (minimum-cost perfect matching on a square cost matrix).
//!
//! Two phases:
//! 1. Warm start: Bertsekas' auction with epsilon scaling finds an almost optimal matching and, more usefully,
//!    almost optimal column prices, in a few cheap passes over the matrix. It is stopped early: its result is not
//!    exact and is not used as the answer.
//! 2. Exact finish: every row whose matched column is not exactly its cheapest at those prices is freed, and each
//!    free row is assigned by a shortest augmenting path over reduced costs (the Dijkstra phase of Jonker and
//!    Volgenant's LAPJV, Computing 38, 1987). This phase keeps dual feasibility and ends with an optimal matching,
//!    whatever prices it starts from; good prices only make its searches short.
//!
//! scipy's `linear_sum_assignment` runs phase 2 alone from zero prices, where the searches are long; that is the
//! difference in speed. Costs are dense and row-major, as both phases read each row many times: f64 for the exact
//! phase, and an f32 copy for the auction, whose scans it halves (measured on the peer's clouds: 300 points
//! ~2.35 -> 1.95 ms, 2048 points ~148 -> 110 ms, alternating the two builds).
// Index loops mirror the published algorithm, where rows, columns and prices are addressed together.
#![allow(clippy::needless_range_loop)]
// The scan loops grow `up` (the set at the current minimum) while walking the columns that were beyond it at the start.
#![allow(clippy::mut_range_bound)]
use nalgebra::Point3;
use rayon::prelude::*;

/// A dense square cost matrix, row-major, with an f32 copy for the auction (half the memory traffic and twice the
/// vector lanes of its scans; the exact phase reads the f64 costs alone).
pub struct CostMatrix {
    n: usize,
    c: Vec<f64>,
    c32: Vec<f32>,
}

impl CostMatrix {
    /// Wraps `n * n` row-major costs. `None` when the length does not match or a cost is not finite (or beyond f32's
    /// range, ~3.4e38, where the auction's copy would be infinite).
    pub fn from_vec(n: usize, c: Vec<f64>) -> Option<Self> {
        let finite = c.len() == n * n && c.iter().all(|x| x.is_finite() && (*x as f32).is_finite());
        finite.then(|| Self { n, c32: c.iter().map(|&x| x as f32).collect(), c })
    }

    /// Pairwise Euclidean distances `|a[i] - b[j]|` in f64 (rows in parallel for large sets). `None` when the sizes
    /// differ.
    pub fn euclidean(a: &[Point3<f32>], b: &[Point3<f32>]) -> Option<Self> {
        if a.len() != b.len() {
            return None;
        }
        let n = a.len();
        let b64: Vec<[f64; 3]> = b.iter().map(|q| [q.x as f64, q.y as f64, q.z as f64]).collect();
        let mut c = vec![0.0f64; n * n];
        let fill = |(row, p): (&mut [f64], &Point3<f32>)| {
            let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
            for (out, q) in row.iter_mut().zip(&b64) {
                *out = ((x - q[0]).powi(2) + (y - q[1]).powi(2) + (z - q[2]).powi(2)).sqrt();
            }
        };
        if n >= 512 {
            c.par_chunks_mut(n.max(1)).zip(a.par_iter()).for_each(fill);
        } else {
            c.chunks_mut(n.max(1)).zip(a.iter()).for_each(fill);
        }
        let c32 = c.iter().map(|&x| x as f32).collect();
        Some(Self { n, c, c32 })
    }

    /// Side length.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Cost of row `i`, column `j`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.c[i * self.n + j]
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.c[i * self.n..(i + 1) * self.n]
    }

    fn row32(&self, i: usize) -> &[f32] {
        &self.c32[i * self.n..(i + 1) * self.n]
    }
}

const NONE: usize = usize::MAX;

/// Solves the assignment problem; returns `row_to_col` of a minimal-cost matching.
pub fn solve(cost: &CostMatrix) -> Vec<usize> {
    let n = cost.n;
    if n <= 1 {
        return vec![0; n];
    }
    let (mut rowsol, mut colsol, mut v) = auction_warm_start(cost);
    // Close each row's epsilon slack by raising its column's price (that can only hurt other rows' optimality,
    // which the next pass checks), then keep only rows whose matched column is exactly their cheapest at prices
    // `v` (reduced cost `c - v`).
    for i in 0..n {
        let j = rowsol[i];
        if j != NONE {
            let row = cost.row(i);
            let best = min_reduced(row, &v);
            v[j] += (row[j] - v[j]) - best;
        }
    }
    let mut free = Vec::new();
    for i in 0..n {
        let j = rowsol[i];
        let row = cost.row(i);
        let best = min_reduced(row, &v);
        if j == NONE || row[j] - v[j] > best {
            if j != NONE {
                colsol[j] = NONE;
            }
            rowsol[i] = NONE;
            free.push(i);
        }
    }
    augment_all(cost, &free, &mut rowsol, &mut colsol, &mut v);
    rowsol
}

/// The smallest reduced cost `row[j] - v[j]` of a row: eight independent minima, so that the compiler can keep them
/// in vector registers (one running minimum is a chain of dependent comparisons; `f64::min` also forbids it).
#[inline]
fn min_reduced(row: &[f64], v: &[f64]) -> f64 {
    const L: usize = 8;
    let mut m = [f64::INFINITY; L];
    let (rc, vc) = (row.chunks_exact(L), v.chunks_exact(L));
    let (rt, vt) = (rc.remainder(), vc.remainder());
    for (r, w) in rc.zip(vc) {
        for l in 0..L {
            let d = r[l] - w[l];
            m[l] = if d < m[l] { d } else { m[l] };
        }
    }
    for (r, w) in rt.iter().zip(vt) {
        let d = r - w;
        m[0] = if d < m[0] { d } else { m[0] };
    }
    m.iter().fold(f64::INFINITY, |a, &b| if b < a { b } else { a })
}

/// Auction with epsilon scaling, in the minimisation form: a free row bids for the column minimising `c + p`,
/// raising its price by the margin over the second best plus epsilon. Returns (rowsol, colsol, v = -p).
///
/// In f32 on the f32 costs: only a warm start, whose prices the exact phase repairs in f64 (f32 resolves the
/// prices to ~1e-7 of the largest cost, a hundredth of the last epsilon). Measured at 300 points: the rescans were
/// two thirds of the solve in f64.
fn auction_warm_start(cost: &CostMatrix) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let n = cost.n;
    let max_c = cost.c32.iter().fold(0.0f32, |m, &x| m.max(x.abs()));
    let mut p = vec![0.0f32; n];
    let mut rowsol = vec![NONE; n];
    let mut colsol = vec![NONE; n];
    if max_c == 0.0 {
        return ((0..n).collect(), (0..n).collect(), vec![0.0; n]);
    }
    // Measured on the peer's clouds (300 and 2048 points): a start at max/8, steps of 10 and a stop at 1e-5 of the
    // largest cost were fastest (steps of 6: 15% slower at 300 points, even at 2048).
    let mut eps = max_c / 8.0;
    let eps_end = max_c * 1e-5;
    let theta = 10.0;
    // Bids per phase are capped: a price war late in a phase costs more than the exact phase saves.
    let bid_cap = 8 * n;
    let mut queue: Vec<usize> = Vec::with_capacity(n);
    let mut cache = vec![BidCache::EMPTY; n];
    let mut scratch = Scratch { ids: vec![0; n + 16], vals: vec![0.0; n + 16], cand: Vec::with_capacity(n) };
    loop {
        rowsol.fill(NONE);
        colsol.fill(NONE);
        queue.clear();
        queue.extend((0..n).rev());
        let mut bids = 0;
        while let Some(i) = queue.pop() {
            bids += 1;
            if bids > bid_cap {
                break;
            }
            let row = cost.row32(i);
            let (j1, w1, w2) =
                if n > CACHE { cache[i].best_two(row, &p, &mut scratch) } else { best_two_scan(row, &p) };
            p[j1] += w2 - w1 + eps;
            let prev = colsol[j1];
            colsol[j1] = i;
            rowsol[i] = j1;
            if prev != NONE {
                rowsol[prev] = NONE;
                queue.push(prev);
            }
        }
        if eps <= eps_end {
            break;
        }
        eps = (eps / theta).max(eps_end);
    }
    let v = p.into_iter().map(|x| -(x as f64)).collect();
    (rowsol, colsol, v)
}

/// Reusable buffers of a rescan: candidate columns and their values (16 slots of slack for the vector stores), and
/// (value, column) pairs for the selection.
struct Scratch {
    ids: Vec<u32>,
    vals: Vec<f32>,
    cand: Vec<(f32, u32)>,
}

/// How many of a row's cheapest columns the auction remembers between bids.
const CACHE: usize = 12;

/// A row's cheapest columns at its last full scan, and the value `c + p` of the next cheapest then. Prices only rise
/// during the auction, so every other column still costs at least `floor`: when the two best cached columns cost no
/// more than that, they are the row's true best two and the bid needs no scan of the whole row.
#[derive(Clone)]
struct BidCache {
    cols: [u32; CACHE],
    floor: f32,
    /// The column that set `floor`: with `cols`, thirteen columns whose current values bound the next rescan.
    floor_col: u32,
}

impl BidCache {
    const EMPTY: Self = Self { cols: [0; CACHE], floor: f32::NEG_INFINITY, floor_col: u32::MAX };

    /// The column minimising `row + p`, that minimum and the second smallest value.
    fn best_two(&mut self, row: &[f32], p: &[f32], scratch: &mut Scratch) -> (usize, f32, f32) {
        let (mut j1, mut w1, mut w2) = (0usize, f32::INFINITY, f32::INFINITY);
        for &j in &self.cols {
            let j = j as usize;
            let w = row[j] + p[j];
            if w < w1 {
                (w2, w1, j1) = (w1, w, j);
            } else if w < w2 {
                w2 = w;
            }
        }
        if w2 <= self.floor {
            return (j1, w1, w2);
        }
        self.rescan(row, p, scratch);
        let j = self.cols[0] as usize;
        (j, row[j] + p[j], row[self.cols[1] as usize] + p[self.cols[1] as usize])
    }

    /// Full scan: the `CACHE` cheapest columns in order, and the next value as the floor.
    fn rescan(&mut self, row: &[f32], p: &[f32], scratch: &mut Scratch) {
        let mut top = [(f32::INFINITY, 0u32); CACHE + 1];
        // The last scan's thirteen columns still exist: their largest current value bounds the 13th smallest, so
        // most columns are rejected by one comparison and few insertions happen. A row's first scan has no such
        // columns: the minima of blocks of the row bound it instead.
        let bound = if self.floor_col != u32::MAX {
            self.cols
                .iter()
                .chain(std::iter::once(&self.floor_col))
                .fold(f32::NEG_INFINITY, |m, &j| m.max(row[j as usize] + p[j as usize]))
        } else {
            block_bound(row, p)
        };
        // Pass 1, branch-free: the columns at or under the bound and their values (in AVX-512 vectors where the CPU
        // has them). Pass 2: order the few found.
        let cnt = under_bound(row, p, bound, scratch);
        let (ids, vals) = (&scratch.ids[..cnt], &scratch.vals[..cnt]);
        if cnt > 3 * CACHE {
            // many under the bound: select the 13 smallest in linear time, then order them
            let cand = &mut scratch.cand;
            cand.clear();
            cand.extend(vals.iter().zip(ids).map(|(&w, &j)| (w, j)));
            cand.select_nth_unstable_by(CACHE, |a, b| a.0.total_cmp(&b.0));
            cand[..CACHE].sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            top.copy_from_slice(&cand[..=CACHE]);
        } else {
            for (&w, &j) in vals.iter().zip(ids) {
                if w < top[CACHE].0 {
                    let mut k = CACHE;
                    while k > 0 && top[k - 1].0 > w {
                        top[k] = top[k - 1];
                        k -= 1;
                    }
                    top[k] = (w, j);
                }
            }
        }
        for (c, t) in self.cols.iter_mut().zip(&top) {
            *c = t.1;
        }
        self.floor = top[CACHE].0;
        self.floor_col = top[CACHE].1;
    }
}

/// Blocks of a row for [`block_bound`].
const BLOCKS: usize = 2 * (CACHE + 1);

/// An upper bound on a row's `CACHE + 1`-th smallest value `row + p` (which a row's first scan needs, to reject most
/// columns by one comparison): the row cut into `BLOCKS` blocks, the `CACHE + 1`-th smallest of their minima, since
/// that many blocks each hold a value at or under it. Infinite for rows too short to cut.
fn block_bound(row: &[f32], p: &[f32]) -> f32 {
    let n = row.len();
    if n < 2 * BLOCKS {
        return f32::INFINITY;
    }
    let bs = n / BLOCKS;
    let mut mins = [f32::INFINITY; BLOCKS];
    for (k, m) in mins.iter_mut().enumerate() {
        let end = if k + 1 == BLOCKS { n } else { (k + 1) * bs };
        *m = row[k * bs..end].iter().zip(&p[k * bs..end]).fold(f32::INFINITY, |m, (c, q)| m.min(c + q));
    }
    let (_, b, _) = mins.select_nth_unstable_by(CACHE, f32::total_cmp);
    *b
}

/// The columns with `row + p <= bound`, ascending, and their values, into `scratch`; how many.
fn under_bound(row: &[f32], p: &[f32], bound: f32, scratch: &mut Scratch) -> usize {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::best() == Some(crate::simd::Isa::Avx512) {
        // SAFETY: the CPU has AVX-512F (and POPCNT), which the function is compiled for.
        return unsafe { crate::simd::avx512::under_bound_f32(row, p, bound, &mut scratch.ids, &mut scratch.vals) };
    }
    let mut cnt = 0;
    for (j, (c, pj)) in row.iter().zip(p).enumerate() {
        scratch.ids[cnt] = j as u32;
        scratch.vals[cnt] = c + pj;
        cnt += (c + pj <= bound) as usize;
    }
    cnt
}

/// The column minimising `row + p`, that minimum and the second smallest value, by a full scan.
fn best_two_scan(row: &[f32], p: &[f32]) -> (usize, f32, f32) {
    let (mut j1, mut w1, mut w2) = (0usize, f32::INFINITY, f32::INFINITY);
    for (j, (c, pj)) in row.iter().zip(p).enumerate() {
        let w = c + pj;
        if w < w2 {
            if w < w1 {
                (w2, w1, j1) = (w1, w, j);
            } else {
                w2 = w;
            }
        }
    }
    (j1, w1, w2)
}

/// LAPJV's augmentation phase: a shortest augmenting path (Dijkstra over reduced costs `c - v`) for each free row.
/// Precondition (dual feasibility): each assigned row's matched column is its cheapest at prices `v`.
fn augment_all(cost: &CostMatrix, free: &[usize], rowsol: &mut [usize], colsol: &mut [usize], v: &mut [f64]) {
    let n = cost.n;
    let mut d = vec![0.0f64; n];
    let mut pred = vec![0usize; n];
    let mut collist: Vec<usize> = (0..n).collect();
    for &freerow in free {
        let row = cost.row(freerow);
        for j in 0..n {
            d[j] = row[j] - v[j];
            pred[j] = freerow;
            collist[j] = j;
        }
        // collist[..low] scanned, collist[low..up] at the current minimum, collist[up..] not yet final.
        let (mut low, mut up) = (0usize, 0usize);
        let mut last = 0usize; // collist[..last] are the columns whose prices change
        let mut min = 0.0f64;
        let endofpath = 'search: loop {
            if up == low {
                last = low;
                min = d[collist[up]];
                up += 1;
                for k in up..n {
                    let j = collist[k];
                    let h = d[j];
                    if h <= min {
                        if h < min {
                            up = low;
                            min = h;
                        }
                        collist[k] = collist[up];
                        collist[up] = j;
                        up += 1;
                    }
                }
                for &j in &collist[low..up] {
                    if colsol[j] == NONE {
                        break 'search j;
                    }
                }
            }
            let j1 = collist[low];
            low += 1;
            let i = colsol[j1];
            let row_i = cost.row(i);
            let h = row_i[j1] - v[j1] - min;
            for k in up..n {
                let j = collist[k];
                let v2 = row_i[j] - v[j] - h;
                if v2 < d[j] {
                    pred[j] = i;
                    if v2 == min {
                        if colsol[j] == NONE {
                            break 'search j;
                        }
                        collist[k] = collist[up];
                        collist[up] = j;
                        up += 1;
                    }
                    d[j] = v2;
                }
            }
        };
        for &j1 in &collist[..last] {
            v[j1] += d[j1] - min;
        }
        let mut j = endofpath;
        loop {
            let i = pred[j];
            colsol[j] = i;
            let next = rowsol[i];
            rowsol[i] = j;
            if i == freerow {
                break;
            }
            j = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(n: usize, c: &[f64]) -> f64 {
        fn rec(i: usize, n: usize, c: &[f64], used: &mut Vec<bool>) -> f64 {
            if i == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..n {
                if !used[j] {
                    used[j] = true;
                    best = best.min(c[i * n + j] + rec(i + 1, n, c, used));
                    used[j] = false;
                }
            }
            best
        }
        rec(0, n, c, &mut vec![false; n])
    }

    fn lcg(s: &mut u64) -> f64 {
        *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*s >> 33) as f64 / (1u64 << 31) as f64
    }

    fn check(n: usize, c: Vec<f64>) {
        let m = CostMatrix::from_vec(n, c.clone()).unwrap();
        let a = solve(&m);
        let mut seen = vec![false; n];
        for &j in &a {
            assert!(!seen[j], "a permutation");
            seen[j] = true;
        }
        let total: f64 = a.iter().enumerate().map(|(i, &j)| c[i * n + j]).sum();
        let want = brute(n, &c);
        assert!((total - want).abs() < 1e-9, "n {n}: {total} vs {want}");
    }

    #[test]
    fn optimal_on_small_random_matrices() {
        let mut s = 12345u64;
        for n in 0..=8 {
            for _ in 0..60 {
                let c: Vec<f64> = (0..n * n).map(|_| lcg(&mut s)).collect();
                check(n, c);
            }
        }
    }

    #[test]
    fn optimal_with_ties_negative_and_integer_costs() {
        // Ties are where the search takes its special branches; negative costs test the price arithmetic.
        let mut s = 7u64;
        for n in 2..=8 {
            for _ in 0..60 {
                let c: Vec<f64> = (0..n * n).map(|_| (lcg(&mut s) * 4.0).floor() - 2.0).collect();
                check(n, c);
            }
            check(n, vec![1.0; n * n]);
            check(n, vec![0.0; n * n]);
        }
    }

    /// The textbook O(n^3) Hungarian method (shortest augmenting paths from zero prices): the oracle.
    fn reference(n: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<usize> {
        if n == 0 {
            return Vec::new();
        }
        // 1-based arrays; column 0 is the virtual start.
        let mut u = vec![0.0f64; n + 1];
        let mut v = vec![0.0f64; n + 1];
        let mut p = vec![0usize; n + 1]; // p[j]: row matched to column j
        let mut way = vec![0usize; n + 1];
        let mut minv = vec![0.0f64; n + 1];
        let mut used = vec![false; n + 1];
        let mut row = vec![0.0f64; n + 1];
        for i in 1..=n {
            p[0] = i;
            let mut j0 = 0usize;
            minv.fill(f64::INFINITY);
            used.fill(false);
            loop {
                used[j0] = true;
                let i0 = p[j0];
                let ui0 = u[i0];
                for (j, r) in row.iter_mut().enumerate().skip(1) {
                    if !used[j] {
                        *r = cost(i0 - 1, j - 1);
                    }
                }
                let mut delta = f64::INFINITY;
                let mut j1 = 0usize;
                for j in 1..=n {
                    if !used[j] {
                        let cur = row[j] - ui0 - v[j];
                        if cur < minv[j] {
                            minv[j] = cur;
                            way[j] = j0;
                        }
                        if minv[j] < delta {
                            delta = minv[j];
                            j1 = j;
                        }
                    }
                }
                for j in 0..=n {
                    if used[j] {
                        u[p[j]] += delta;
                        v[j] -= delta;
                    } else {
                        minv[j] -= delta;
                    }
                }
                j0 = j1;
                if p[j0] == 0 {
                    break;
                }
            }
            loop {
                let j1 = way[j0];
                p[j0] = p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
        let mut row_to_col = vec![0usize; n];
        for j in 1..=n {
            row_to_col[p[j] - 1] = j - 1;
        }
        row_to_col
    }

    #[test]
    fn matches_the_textbook_method_on_larger_problems() {
        // Large enough for the auction's bid cache, its bid cap and the price repair to take part.
        let mut s = 99u64;
        for n in [13, 20, 50, 120] {
            for round in 0..8 {
                let c: Vec<f64> = match round % 4 {
                    0 => (0..n * n).map(|_| lcg(&mut s)).collect(),
                    1 => (0..n * n).map(|_| (lcg(&mut s) * 5.0).floor()).collect(),
                    // differences below f32's resolution at this offset: the f32 auction sees ties, the f64 exact
                    // phase must still find the optimum
                    2 => (0..n * n).map(|_| 1e4 + lcg(&mut s) * 1e-3).collect(),
                    _ => {
                        let p: Vec<[f64; 3]> =
                            (0..2 * n).map(|_| [lcg(&mut s), lcg(&mut s), lcg(&mut s) * 0.2]).collect();
                        (0..n * n)
                            .map(|k| {
                                let (a, b) = (p[k / n], p[n + k % n]);
                                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                            })
                            .collect()
                    }
                };
                let m = CostMatrix::from_vec(n, c.clone()).unwrap();
                let ours: f64 = solve(&m).iter().enumerate().map(|(i, &j)| c[i * n + j]).sum();
                let want: f64 = reference(n, |i, j| c[i * n + j]).iter().enumerate().map(|(i, &j)| c[i * n + j]).sum();
                assert!((ours - want).abs() <= 1e-9 * want.abs().max(1.0), "n {n} round {round}: {ours} vs {want}");
            }
        }
    }

    #[test]
    fn rejects_bad_matrices() {
        assert!(CostMatrix::from_vec(2, vec![0.0; 3]).is_none());
        assert!(CostMatrix::from_vec(2, vec![0.0, f64::NAN, 1.0, 2.0]).is_none());
        assert!(CostMatrix::from_vec(2, vec![0.0, 1e300, 1.0, 2.0]).is_none());
        assert!(CostMatrix::euclidean(&[Point3::origin()], &[]).is_none());
    }
}
