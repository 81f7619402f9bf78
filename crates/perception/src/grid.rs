//! A dense scalar grid over an axis-aligned box: trilinear sampling and iso-surface extraction (surface nets).
use nalgebra::{Point3, Vector3};
use robocook_core::TriMeshData;

/// Values at the nodes of a regular grid. Node `(i, j, k)` is at `origin + cell_m * (i, j, k)`; x varies fastest.
#[derive(Clone, Debug)]
pub struct ScalarGrid {
    /// Position of node (0, 0, 0).
    pub origin: Point3<f32>,
    /// Node spacing, m.
    pub cell_m: f32,
    /// Nodes per axis.
    pub dims: [usize; 3],
    /// Node values, `dims[0] * dims[1] * dims[2]`.
    pub values: Vec<f32>,
}

impl ScalarGrid {
    /// A grid of `fill` covering `[lo, hi]` with at least one node beyond each side.
    pub fn covering(lo: Point3<f32>, hi: Point3<f32>, cell_m: f32, margin_cells: usize, fill: f32) -> Self {
        let m = margin_cells as f32 * cell_m;
        let origin = lo - Vector3::repeat(m);
        let ext = hi - lo + Vector3::repeat(2.0 * m);
        let dims = [0, 1, 2].map(|a| ((ext[a] / cell_m).ceil() as usize + 1).max(2));
        Self { origin, cell_m, dims, values: vec![fill; dims[0] * dims[1] * dims[2]] }
    }

    /// Linear index of node (i, j, k).
    #[inline]
    pub fn idx(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Node position.
    #[inline]
    pub fn node(&self, i: usize, j: usize, k: usize) -> Point3<f32> {
        self.origin + Vector3::new(i as f32, j as f32, k as f32) * self.cell_m
    }

    /// Continuous grid coordinates of a point.
    #[inline]
    pub fn to_grid(&self, p: &Point3<f32>) -> Vector3<f32> {
        (p - self.origin) / self.cell_m
    }

    /// Trilinear interpolation; points outside the grid take the nearest boundary value.
    pub fn sample(&self, p: &Point3<f32>) -> f32 {
        let g = self.to_grid(p);
        let mut base = [0usize; 3];
        let mut frac = [0f32; 3];
        for a in 0..3 {
            let max = (self.dims[a] - 2) as f32;
            let x = g[a].clamp(0.0, max + 1.0);
            let b = x.floor().min(max);
            base[a] = b as usize;
            frac[a] = x - b;
        }
        let mut acc = 0.0;
        for dk in 0..2 {
            for dj in 0..2 {
                for di in 0..2 {
                    let w = (if di == 1 { frac[0] } else { 1.0 - frac[0] })
                        * (if dj == 1 { frac[1] } else { 1.0 - frac[1] })
                        * (if dk == 1 { frac[2] } else { 1.0 - frac[2] });
                    acc += w * self.values[self.idx(base[0] + di, base[1] + dj, base[2] + dk)];
                }
            }
        }
        acc
    }

    /// The closed surface where the field crosses zero (negative inside), outward-oriented, in world coordinates.
    /// The boundary nodes must be positive for the surface to be closed; callers pad their grids.
    pub fn zero_surface(&self) -> TriMeshData {
        robocook_core::mesh::zero_surface(&self.values, self.dims, self.origin, self.cell_m)
    }
}

/// Exact squared Euclidean distance transform (Felzenszwalb-Huttenlocher), in cells^2: for each node, the squared
/// distance to the nearest node where `seed` is true. Nodes with no seed anywhere get `f32::INFINITY`.
///
/// One pass per axis over independent lines, in parallel, each line read into a thread's buffers, transformed and
/// written back in place (a vector per line and a copy of the field per axis before: the surface's two transforms
/// were a third of the pipeline's surface stage).
pub fn squared_edt(dims: [usize; 3], seed: &[bool]) -> Vec<f32> {
    use rayon::prelude::*;
    let n = dims[0] * dims[1] * dims[2];
    let mut d: Vec<f32> = seed.iter().map(|&s| if s { 0.0 } else { f32::INFINITY }).collect();
    debug_assert_eq!(d.len(), n);
    let strides = [1, dims[0], dims[0] * dims[1]];
    for axis in 0..3 {
        let len = dims[axis];
        let (o1, o2) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let ptr = SyncPtr(d.as_mut_ptr());
        (0..dims[o1] * dims[o2]).into_par_iter().for_each_init(
            || (vec![0f32; len], vec![0f32; len], vec![0usize; len], vec![0f32; len + 1]),
            |(f, out, v, z), line| {
                let p = ptr;
                let start = (line % dims[o1]) * strides[o1] + (line / dims[o1]) * strides[o2];
                // SAFETY: each line is a distinct set of nodes (`start + i * stride` for its own (o1, o2)
                // coordinates), all within the field; no other line reads or writes them during this pass.
                unsafe {
                    for (i, x) in f.iter_mut().enumerate() {
                        *x = *p.0.add(start + i * strides[axis]);
                    }
                    edt_1d(f, out, v, z);
                    for (i, x) in out.iter().enumerate() {
                        *p.0.add(start + i * strides[axis]) = *x;
                    }
                }
            },
        );
    }
    d
}

/// [`squared_edt`] within a distance: exact where the squared distance is at most `max_cells^2`; elsewhere a value
/// above `max_cells^2`, at least the exact one, and at most `(max_cells + 1)^2` (finite, so that fields built from
/// it interpolate).
///
/// What a morphological closing by a ball of `alpha` cells needs, for `max_cells` a little over `alpha`: the
/// squared distance is the minimum of `dx^2 + dy^2 + dz^2` over the seeds, and when it is at most `max_cells^2`
/// each term is too, so one pass per axis over the offsets `-max_cells ..= max_cells` finds it. Each pass is a
/// minimum over shifted copies of whole rows, which the compiler vectorises: measured on the surface's 257k-node
/// grid (alpha = 4 cells), ~1 ms a transform against ~8 ms for the exact one's parabola envelopes.
pub fn squared_edt_bounded(dims: [usize; 3], seed: &[bool], max_cells: usize) -> Vec<f32> {
    use rayon::prelude::*;
    let n = dims[0] * dims[1] * dims[2];
    debug_assert_eq!(seed.len(), n);
    let far = ((max_cells + 1) * (max_cells + 1)) as f32;
    let mut src: Vec<f32> = seed.iter().map(|&s| if s { 0.0 } else { far }).collect();
    let mut dst = vec![0f32; n];
    let b = max_cells as isize;
    // x: within each line, the minimum over shifted copies of the line
    dst.par_chunks_mut(dims[0]).zip(src.par_chunks(dims[0])).for_each(|(out, line)| {
        out.copy_from_slice(line);
        let len = line.len() as isize;
        for d in 1..=b.min(len - 1) {
            let (d, w) = (d as usize, (d * d) as f32);
            // out[i] against line[i + d] and line[i - d]
            for (o, &x) in out[..line.len() - d].iter_mut().zip(&line[d..]) {
                *o = o.min(x + w);
            }
            for (o, &x) in out[d..].iter_mut().zip(&line[..line.len() - d]) {
                *o = o.min(x + w);
            }
        }
    });
    std::mem::swap(&mut src, &mut dst);
    // y and z: each output row the minimum over the rows `d` away along the axis, plus d^2
    for axis in 1..3 {
        let s = [1, dims[0], dims[0] * dims[1]][axis];
        let len = dims[axis];
        let src_ref = &src;
        dst.par_chunks_mut(dims[0]).enumerate().for_each(|(r, out)| {
            // row r starts at node r * nx: its coordinate along the axis, and the rows around it
            let start = r * dims[0];
            let c = (start / s) % len;
            out.copy_from_slice(&src_ref[start..start + dims[0]]);
            for d in 1..=b {
                let w = (d * d) as f32;
                for cc in [c as isize - d, c as isize + d] {
                    if cc < 0 || cc >= len as isize {
                        continue;
                    }
                    let other = (start as isize + (cc - c as isize) * s as isize) as usize;
                    for (o, &x) in out.iter_mut().zip(&src_ref[other..other + dims[0]]) {
                        *o = o.min(x + w);
                    }
                }
            }
        });
        std::mem::swap(&mut src, &mut dst);
    }
    for v in &mut src {
        *v = v.min(far);
    }
    src
}

#[derive(Clone, Copy)]
struct SyncPtr(*mut f32);
// SAFETY: shared between the threads of one pass, which touch disjoint lines (see `squared_edt`).
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

fn edt_1d(f: &[f32], out: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    // lower envelope of parabolas rooted at finite samples
    let mut k: isize = -1;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            if k < 0 {
                k = 0;
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                break;
            }
            let p = v[k as usize];
            let s = ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
            if s <= z[k as usize] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k as usize] = q;
            z[k as usize] = s;
            z[k as usize + 1] = f32::INFINITY;
            break;
        }
    }
    if k < 0 {
        out.fill(f32::INFINITY);
        return;
    }
    let mut j = 0usize;
    for (q, o) in out.iter_mut().enumerate() {
        while z[j + 1] < q as f32 {
            j += 1;
        }
        let p = v[j];
        let dq = q as f32 - p as f32;
        *o = dq * dq + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edt_matches_brute_force() {
        let dims = [7, 5, 4];
        let n = 7 * 5 * 4;
        let seed: Vec<bool> = (0..n).map(|i| i % 17 == 3).collect();
        let d = squared_edt(dims, &seed);
        for k in 0..4 {
            for j in 0..5 {
                for i in 0..7 {
                    let mut best = f32::INFINITY;
                    for kk in 0..4 {
                        for jj in 0..5 {
                            for ii in 0..7 {
                                if seed[ii + 7 * (jj + 5 * kk)] {
                                    let dd = (i as f32 - ii as f32).powi(2)
                                        + (j as f32 - jj as f32).powi(2)
                                        + (k as f32 - kk as f32).powi(2);
                                    best = best.min(dd);
                                }
                            }
                        }
                    }
                    assert_eq!(d[i + 7 * (j + 5 * k)], best);
                }
            }
        }
    }

    #[test]
    fn bounded_edt_is_exact_within_its_bound() {
        let dims = [23, 17, 11];
        let n = dims[0] * dims[1] * dims[2];
        let seed: Vec<bool> = (0..n).map(|i| (i * 7919) % 211 == 5).collect();
        let exact = squared_edt(dims, &seed);
        for b in [1usize, 3, 5] {
            let got = squared_edt_bounded(dims, &seed, b);
            let far = ((b + 1) * (b + 1)) as f32;
            for (i, (&g, &e)) in got.iter().zip(&exact).enumerate() {
                if e <= (b * b) as f32 {
                    assert_eq!(g, e, "node {i}, bound {b}");
                } else {
                    assert!(g > (b * b) as f32 && g >= e.min(far) && g <= far, "node {i}, bound {b}: {g} vs {e}");
                }
            }
        }
    }

    #[test]
    fn sphere_surface_is_closed_and_sized() {
        let mut g = ScalarGrid::covering(Point3::new(-1.0, -1.0, -1.0), Point3::new(1.0, 1.0, 1.0), 0.05, 2, 0.0);
        for k in 0..g.dims[2] {
            for j in 0..g.dims[1] {
                for i in 0..g.dims[0] {
                    let p = g.node(i, j, k);
                    let id = g.idx(i, j, k);
                    g.values[id] = p.coords.norm() - 0.8;
                }
            }
        }
        let m = g.zero_surface();
        let v = 4.0 / 3.0 * std::f32::consts::PI * 0.8f32.powi(3);
        assert!((m.signed_volume() - v).abs() / v < 0.02, "{} vs {v}", m.signed_volume());
        assert!((g.sample(&Point3::new(0.3, 0.0, 0.0)) + 0.5).abs() < 1e-3);
    }
}
