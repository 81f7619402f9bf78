//! Poisson surface reconstruction on a regular grid (Kazhdan, Bolitho and Hoppe 2006, unscreened).
//!
//! Why our own: the one Rust crate (`poisson_reconstruction` 0.4) took 60 s for 38k points at depth 6 here, against
//! 0.5 s for Open3D. Depth `d` here means the same resolution as Open3D's: `2^d` cells across the larger extent of
//! the points' box scaled by 1.1. The normal field is splatted trilinearly on the grid nodes (then smoothed by one
//! [1, 2, 1] pass), its divergence is the right-hand side, and the Poisson equation with zero Dirichlet boundary is
//! solved by geometric multigrid (vertex-centred, red-black Gauss-Seidel, full weighting, trilinear prolongation;
//! a full-multigrid start, then one V-cycle).
//! The surface is the iso-level equal to the mean of the solution at the input points, extracted by surface nets:
//! closed and watertight by construction (the grid boundary is outside), so the original's MeshFix repair step has
//! nothing to repair.
use crate::PerceptionError;
use crate::grid::ScalarGrid;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// Poisson reconstruction parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoissonParams {
    /// Octree depth equivalent: 2^depth cells across the scaled box (reference: 6).
    pub depth: u32,
    /// Box scale (Open3D's default 1.1).
    pub scale: f32,
    /// Multigrid V-cycles after the full-multigrid start (which is one V-cycle per level). Default 0: one more
    /// took a third of the reconstruction's time (4 of 12 ms on the peer's synthetic scene) and moved neither the
    /// Chamfer distance to its true surface (0.00435 / 0.00428 m over two seeds with it, 0.00443 / 0.00426 without)
    /// nor the real captures' distances to the original's output by more than 0.0002 m.
    pub v_cycles: u32,
}

impl Default for PoissonParams {
    fn default() -> Self {
        Self { depth: 6, scale: 1.1, v_cycles: 0 }
    }
}

/// The indicator-like solution and its iso-level: inside where `field.sample(p) < 0`.
pub struct PoissonSolution {
    /// `chi - iso` on the grid nodes; negative inside.
    pub field: ScalarGrid,
}

const LEVELS: usize = 3; // coarsening steps: node counts are 8k + 1 per axis

/// Reconstructs the indicator function of the solid bounded by oriented points (normals pointing out).
pub fn poisson_reconstruct(
    points: &[Point3<f32>],
    normals: &[Vector3<f32>],
    params: &PoissonParams,
) -> Result<PoissonSolution, PerceptionError> {
    if points.len() < 10 || normals.len() != points.len() {
        return Err(PerceptionError::Reconstruction {
            method: "poisson",
            reason: format!("{} points with {} normals; at least 10 needed", points.len(), normals.len()),
        });
    }
    if !(1..=9).contains(&params.depth) || !(params.scale >= 1.0) {
        return Err(PerceptionError::BadParameter {
            name: "poisson.depth/scale",
            value: params.depth as f64,
            why: "depth in 1..=9, scale >= 1",
        });
    }
    let (lo, hi) = robocook_core::point_cloud::bounds(points).expect("non-empty");
    let ext = hi - lo;
    let max_ext = ext.max().max(1e-4);
    let h = max_ext * params.scale / (1u32 << params.depth) as f32;
    let center = nalgebra::center(&lo, &hi);
    let half = ext * 0.5 * params.scale + Vector3::repeat(2.0 * h);
    // node counts of the form 8k + 1 so that the grid coarsens exactly
    let step = 1usize << LEVELS;
    let dims = [0, 1, 2].map(|a| {
        let cells = ((2.0 * half[a] / h).ceil() as usize).max(step);
        cells.div_ceil(step) * step + 1
    });
    let origin = center
        - Vector3::new((dims[0] - 1) as f32 * h * 0.5, (dims[1] - 1) as f32 * h * 0.5, (dims[2] - 1) as f32 * h * 0.5);
    let mut grid = ScalarGrid { origin, cell_m: h, dims, values: vec![0.0; dims[0] * dims[1] * dims[2]] };

    // splat the normal field
    let n = grid.values.len();
    let mut vf = [vec![0f32; n], vec![0f32; n], vec![0f32; n]];
    for (p, nrm) in points.iter().zip(normals) {
        let g = grid.to_grid(p);
        let b = [0, 1, 2].map(|a| (g[a].floor() as usize).min(dims[a] - 2));
        let f = [0, 1, 2].map(|a| g[a] - b[a] as f32);
        for dk in 0..2 {
            for dj in 0..2 {
                for di in 0..2 {
                    let w = (if di == 1 { f[0] } else { 1.0 - f[0] })
                        * (if dj == 1 { f[1] } else { 1.0 - f[1] })
                        * (if dk == 1 { f[2] } else { 1.0 - f[2] });
                    let id = grid.idx(b[0] + di, b[1] + dj, b[2] + dk);
                    for a in 0..3 {
                        vf[a][id] += w * nrm[a];
                    }
                }
            }
        }
    }
    vf.par_iter_mut().for_each(|comp| {
        for axis in 0..3 {
            smooth_121(comp, dims, axis);
        }
    });
    // right-hand side: divergence (central differences) on interior nodes
    let mut rhs = vec![0f32; n];
    let s = [1, dims[0], dims[0] * dims[1]];
    rhs.par_chunks_mut(s[2]).enumerate().for_each(|(k, plane)| {
        if k == 0 || k == dims[2] - 1 {
            return;
        }
        for j in 1..dims[1] - 1 {
            for i in 1..dims[0] - 1 {
                let id = i + s[1] * j + s[2] * k;
                let mut d = 0.0;
                for a in 0..3 {
                    d += vf[a][id + s[a]] - vf[a][id - s[a]];
                }
                plane[i + s[1] * j] = d / (2.0 * h);
            }
        }
    });
    let mut mg = Multigrid::new(dims, h);
    mg.levels[0].f = rhs;
    mg.full_multigrid();
    for _ in 0..params.v_cycles {
        mg.v_cycle(0);
    }
    grid.values = std::mem::take(&mut mg.levels[0].u);
    let iso = points.iter().map(|p| grid.sample(p) as f64).sum::<f64>() / points.len() as f64;
    let iso = iso as f32;
    grid.values.iter_mut().for_each(|v| *v -= iso);
    if !grid.values.iter().any(|v| *v < 0.0) {
        return Err(PerceptionError::Reconstruction { method: "poisson", reason: "no interior found".into() });
    }
    Ok(PoissonSolution { field: grid })
}

/// The bottom that closes a dough resting on the table for the unscreened solve: points on the plane of the lowest
/// observation, `spacing_m` apart on a square lattice, inside the convex hull (in plan) of the observations within
/// `band_m` of the lowest. Their normals face down. Filled at the observations' own spacing, the patch weighs in the
/// solve as much as a seen surface (a 2 mm fill on the synthetic 1 mm cloud: Chamfer 0.0052 m to its true
/// surface, against 0.0043 m).
pub fn contact_patch(observed: &[Point3<f32>], band_m: f32, spacing_m: f32) -> Vec<Point3<f32>> {
    let zmin = observed.iter().map(|q| q.z).fold(f32::INFINITY, f32::min);
    let low: Vec<[f32; 2]> = observed.iter().filter(|q| q.z <= zmin + band_m).map(|q| [q.x, q.y]).collect();
    let hull = convex_hull_2d(&low);
    if hull.len() < 3 || !(spacing_m > 0.0) {
        return Vec::new();
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for h in &hull {
        for a in 0..2 {
            lo[a] = lo[a].min(h[a]);
            hi[a] = hi[a].max(h[a]);
        }
    }
    let n = [0, 1].map(|a| ((hi[a] - lo[a]) / spacing_m).floor() as usize + 1);
    let mut patch = Vec::with_capacity(n[0] * n[1]);
    for j in 0..n[1] {
        for i in 0..n[0] {
            let q = [lo[0] + i as f32 * spacing_m, lo[1] + j as f32 * spacing_m];
            if in_convex_ccw(&hull, q) {
                patch.push(Point3::new(q[0], q[1], zmin));
            }
        }
    }
    patch
}

/// Andrew's monotone chain: the hull's corners counter-clockwise, collinear points dropped. (parry3d's 2D hull is
/// built only for parry2d.)
fn convex_hull_2d(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut v: Vec<[f32; 2]> = points.iter().copied().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
    v.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    v.dedup();
    if v.len() < 3 {
        return v;
    }
    let mut hull: Vec<[f32; 2]> = Vec::with_capacity(v.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let push = |q: [f32; 2], hull: &mut Vec<[f32; 2]>| {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        };
        if pass == 0 {
            v.iter().for_each(|&q| push(q, &mut hull));
        } else {
            v.iter().rev().for_each(|&q| push(q, &mut hull));
        }
        hull.pop(); // the last point of each chain starts the other
    }
    hull
}

fn cross(o: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn in_convex_ccw(hull: &[[f32; 2]], q: [f32; 2]) -> bool {
    (0..hull.len()).all(|i| cross(hull[i], hull[(i + 1) % hull.len()], q) >= 0.0)
}

/// One [1, 2, 1] / 4 pass along `axis`, zero beyond the ends, in place: the array seen as `[outer][len][s]` (`s`
/// the axis' stride), each line updated with the previous row kept aside, so that the inner loop runs over `s`
/// contiguous values (vectorised; x, the contiguous axis, line by line). The copy of the whole field per pass it
/// replaced, with a division and a modulo per node, made splatting and smoothing a fifth of the reconstruction.
fn smooth_121(v: &mut [f32], dims: [usize; 3], axis: usize) {
    let s = [1, dims[0], dims[0] * dims[1]][axis];
    let len = dims[axis];
    if axis == 0 {
        // along the contiguous lines themselves
        for line in v.chunks_mut(len) {
            let mut prev = 0.0;
            for c in 0..len {
                let x = line[c];
                let next = if c + 1 < len { line[c + 1] } else { 0.0 };
                line[c] = 0.25 * prev + 0.5 * x + 0.25 * next;
                prev = x;
            }
        }
        return;
    }
    let mut prev = vec![0f32; s];
    let mut cur = vec![0f32; s];
    for block in v.chunks_mut(len * s) {
        prev.fill(0.0);
        for c in 0..len {
            let (head, tail) = block.split_at_mut((c + 1) * s);
            let row = &mut head[c * s..];
            cur.copy_from_slice(row);
            if c + 1 < len {
                let next = &tail[..s];
                for (((o, &p), &x), &n) in row.iter_mut().zip(&prev).zip(&cur).zip(next) {
                    *o = 0.25 * p + 0.5 * x + 0.25 * n;
                }
            } else {
                for ((o, &p), &x) in row.iter_mut().zip(&prev).zip(&cur) {
                    *o = 0.25 * p + 0.5 * x;
                }
            }
            std::mem::swap(&mut prev, &mut cur);
        }
    }
}

/// Levels with fewer nodes than this are swept on one thread: dispatching their few planes to the pool cost more
/// than it saved (the coarsest level's 60 sweeps per V-cycle were ~600 dispatches a reconstruction).
const PARALLEL_NODES: usize = 50_000;

struct Level {
    dims: [usize; 3],
    h: f32,
    u: Vec<f32>,
    f: Vec<f32>,
}

struct Multigrid {
    levels: Vec<Level>,
}

impl Multigrid {
    fn new(dims: [usize; 3], h: f32) -> Self {
        let mut levels = Vec::new();
        let mut d = dims;
        let mut hh = h;
        for l in 0..=LEVELS {
            let n = d[0] * d[1] * d[2];
            levels.push(Level { dims: d, h: hh, u: vec![0.0; n], f: vec![0.0; n] });
            if l < LEVELS {
                d = d.map(|x| (x - 1) / 2 + 1);
                hh *= 2.0;
            }
        }
        Self { levels }
    }

    /// Full multigrid: the right-hand side restricted to every level, the coarsest solved, and each finer level
    /// started from the interpolated coarser solution and improved by one V-cycle. It reaches the accuracy of five
    /// V-cycles from zero (same particles on the seven real clouds) for the cost of about two.
    fn full_multigrid(&mut self) {
        let last = self.levels.len() - 1;
        for l in 0..last {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fine, coarse) = (&fine[l], &mut coarse[0]);
            restrict(&fine.f, fine.dims, &mut coarse.f, coarse.dims);
        }
        for lv in &mut self.levels {
            lv.u.fill(0.0);
        }
        self.v_cycle(last);
        for l in (0..last).rev() {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            prolong_add(&coarse[0].u, coarse[0].dims, &mut fine[l].u, fine[l].dims);
            self.v_cycle(l);
        }
    }

    fn v_cycle(&mut self, l: usize) {
        if l == self.levels.len() - 1 {
            for _ in 0..60 {
                gauss_seidel(&mut self.levels[l]);
            }
            return;
        }
        for _ in 0..2 {
            gauss_seidel(&mut self.levels[l]);
        }
        let r = residual(&self.levels[l]);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (fine, coarse) = (&fine[l], &mut coarse[0]);
        restrict(&r, fine.dims, &mut coarse.f, coarse.dims);
        coarse.u.fill(0.0);
        self.v_cycle(l + 1);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        prolong_add(&coarse[0].u, coarse[0].dims, &mut fine[l].u, fine[l].dims);
        for _ in 0..2 {
            gauss_seidel(&mut self.levels[l]);
        }
    }
}

/// One red-black Gauss-Seidel sweep of (sum of neighbours - 6 u) / h^2 = f on interior nodes; boundary stays 0.
fn gauss_seidel(lv: &mut Level) {
    let [nx, ny, nz] = lv.dims;
    let h2 = lv.h * lv.h;
    let sxy = nx * ny;
    let parallel = lv.u.len() >= PARALLEL_NODES;
    for color in 0..2 {
        let f = &lv.f;
        let u_ptr = SyncPtr(lv.u.as_mut_ptr());
        let plane = |k: usize| {
            let u = u_ptr;
            for j in 1..ny - 1 {
                let mut i = 1 + (j + k + color + 1) % 2;
                while i < nx - 1 {
                    let id = i + nx * j + sxy * k;
                    // SAFETY: this sweep writes only nodes with (i + j + k) % 2 == color, one thread per plane; every
                    // node it reads (the six neighbours) has the other colour, so no read races with a write.
                    unsafe {
                        let p = u.0;
                        let s = *p.add(id - 1)
                            + *p.add(id + 1)
                            + *p.add(id - nx)
                            + *p.add(id + nx)
                            + *p.add(id - sxy)
                            + *p.add(id + sxy);
                        *p.add(id) = (s - h2 * f[id]) / 6.0;
                    }
                    i += 2;
                }
            }
        };
        if parallel {
            (1..nz - 1).into_par_iter().for_each(plane);
        } else {
            (1..nz - 1).for_each(plane);
        }
    }
}

#[derive(Clone, Copy)]
struct SyncPtr(*mut f32);
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

fn residual(lv: &Level) -> Vec<f32> {
    let [nx, ny, nz] = lv.dims;
    let inv_h2 = 1.0 / (lv.h * lv.h);
    let sxy = nx * ny;
    let mut r = vec![0f32; lv.u.len()];
    r.par_chunks_mut(sxy).enumerate().for_each(|(k, plane)| {
        if k == 0 || k == nz - 1 {
            return;
        }
        let u = &lv.u;
        for j in 1..ny - 1 {
            for i in 1..nx - 1 {
                let id = i + nx * j + sxy * k;
                let lap = (u[id - 1] + u[id + 1] + u[id - nx] + u[id + nx] + u[id - sxy] + u[id + sxy] - 6.0 * u[id])
                    * inv_h2;
                plane[i + nx * j] = lv.f[id] - lap;
            }
        }
    });
    r
}

/// Full weighting ([1/2, 1, 1/2] per axis, / 8) of the fine residual onto the coarse grid's interior nodes, one axis
/// at a time (x, then y, then z, each pass halving that axis): a third of the reads of the 27-tap stencil it replaced,
/// and contiguous inner loops. Boundary nodes stay 0.
fn restrict(r: &[f32], fd: [usize; 3], fc: &mut [f32], cd: [usize; 3]) {
    // x: (fd2, fd1, cd0)
    let mut tx = vec![0f32; fd[2] * fd[1] * cd[0]];
    tx.par_chunks_mut(cd[0]).zip(r.par_chunks(fd[0])).for_each(|(out, line)| {
        for (i, o) in out.iter_mut().enumerate().take(cd[0] - 1).skip(1) {
            *o = 0.5 * line[2 * i - 1] + line[2 * i] + 0.5 * line[2 * i + 1];
        }
    });
    // y: (fd2, cd1, cd0)
    let row = cd[0];
    let mut ty = vec![0f32; fd[2] * cd[1] * cd[0]];
    ty.par_chunks_mut(cd[1] * row).zip(tx.par_chunks(fd[1] * row)).for_each(|(out, plane)| {
        for j in 1..cd[1] - 1 {
            let (a, b, c) = (&plane[(2 * j - 1) * row..], &plane[2 * j * row..], &plane[(2 * j + 1) * row..]);
            for (i, o) in out[j * row..(j + 1) * row].iter_mut().enumerate() {
                *o = 0.5 * a[i] + b[i] + 0.5 * c[i];
            }
        }
    });
    // z: (cd2, cd1, cd0), interior planes
    let plane = cd[0] * cd[1];
    fc.fill(0.0);
    fc.par_chunks_mut(plane).enumerate().for_each(|(k, out)| {
        if k == 0 || k == cd[2] - 1 {
            return;
        }
        let (a, b, c) = (&ty[(2 * k - 1) * plane..], &ty[2 * k * plane..], &ty[(2 * k + 1) * plane..]);
        for j in 1..cd[1] - 1 {
            for i in 1..cd[0] - 1 {
                let id = i + cd[0] * j;
                out[id] = (0.5 * a[id] + b[id] + 0.5 * c[id]) / 8.0;
            }
        }
    });
}

/// Adds the trilinear interpolation of the coarse correction to the fine grid's interior nodes, one axis at a time
/// (z, then y, then x, each pass doubling that axis: an even fine index sits on a coarse node, an odd one halfway).
fn prolong_add(uc: &[f32], cd: [usize; 3], uf: &mut [f32], fd: [usize; 3]) {
    let up = |src: &[f32], i: usize| if i.is_multiple_of(2) { src[i / 2] } else { 0.5 * (src[i / 2] + src[i / 2 + 1]) };
    // z: (fd2, cd1, cd0)
    let cplane = cd[0] * cd[1];
    let mut tz = vec![0f32; fd[2] * cplane];
    tz.par_chunks_mut(cplane).enumerate().for_each(|(k, out)| {
        if k.is_multiple_of(2) {
            out.copy_from_slice(&uc[k / 2 * cplane..(k / 2 + 1) * cplane]);
        } else {
            let (a, b) = (&uc[k / 2 * cplane..], &uc[(k / 2 + 1) * cplane..]);
            for (i, o) in out.iter_mut().enumerate() {
                *o = 0.5 * (a[i] + b[i]);
            }
        }
    });
    // y: (fd2, fd1, cd0)
    let row = cd[0];
    let mut ty = vec![0f32; fd[2] * fd[1] * row];
    ty.par_chunks_mut(fd[1] * row).zip(tz.par_chunks(cplane)).for_each(|(out, plane)| {
        for j in 0..fd[1] {
            let o = &mut out[j * row..(j + 1) * row];
            if j.is_multiple_of(2) {
                o.copy_from_slice(&plane[j / 2 * row..(j / 2 + 1) * row]);
            } else {
                let (a, b) = (&plane[j / 2 * row..], &plane[(j / 2 + 1) * row..]);
                for (i, x) in o.iter_mut().enumerate() {
                    *x = 0.5 * (a[i] + b[i]);
                }
            }
        }
    });
    // x, added into the interior of the fine grid
    let fplane = fd[0] * fd[1];
    uf.par_chunks_mut(fplane).enumerate().for_each(|(k, out)| {
        if k == 0 || k == fd[2] - 1 {
            return;
        }
        for j in 1..fd[1] - 1 {
            let line = &ty[(k * fd[1] + j) * row..(k * fd[1] + j + 1) * row];
            let o = &mut out[j * fd[0]..(j + 1) * fd[0]];
            for (i, x) in o.iter_mut().enumerate().take(fd[0] - 1).skip(1) {
                *x += up(line, i);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_contact_patch_fills_the_lowest_bands_outline() {
        // a cone-like dough: rings narrowing towards the table, the lowest (radius 2 cm) 3 mm up
        let mut obs = Vec::new();
        for ring in 0..10 {
            let (z, r) = (0.003 + 0.004 * ring as f32, 0.02 + 0.002 * ring as f32);
            for k in 0..120 {
                let a = k as f32 / 120.0 * std::f32::consts::TAU;
                obs.push(Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
        let patch = contact_patch(&obs, 0.002, 0.001);
        assert!(patch.iter().all(|p| p.z == 0.003));
        // the lowest ring's disc (radius 2 cm, 1 mm lattice): pi r^2 / 1 mm^2 ~ 1257 points, none beyond the ring
        assert!((1150..=1300).contains(&patch.len()), "{} points", patch.len());
        assert!(patch.iter().all(|p| p.coords.xy().norm() <= 0.02 + 1e-6));
        // a band taking in the second ring too widens it to that ring
        let wider = contact_patch(&obs, 0.005, 0.001);
        assert!(wider.iter().any(|p| p.coords.xy().norm() > 0.021));
        assert!(contact_patch(&obs[..2], 0.002, 0.001).is_empty(), "two points have no outline");
    }

    /// The transfers as stencils over every node (the implementation before the separable passes): the oracles.
    fn restrict_stencil(r: &[f32], fd: [usize; 3], cd: [usize; 3]) -> Vec<f32> {
        let w = [0.5f32, 1.0, 0.5];
        let mut fc = vec![0f32; cd[0] * cd[1] * cd[2]];
        for k in 1..cd[2] - 1 {
            for j in 1..cd[1] - 1 {
                for i in 1..cd[0] - 1 {
                    let mut acc = 0.0;
                    for dk in 0..3 {
                        for dj in 0..3 {
                            for di in 0..3 {
                                let (fi, fj, fk) = (2 * i + di - 1, 2 * j + dj - 1, 2 * k + dk - 1);
                                acc += w[di] * w[dj] * w[dk] * r[fi + fd[0] * (fj + fd[1] * fk)];
                            }
                        }
                    }
                    fc[i + cd[0] * (j + cd[1] * k)] = acc / 8.0;
                }
            }
        }
        fc
    }

    fn prolong_stencil(uc: &[f32], cd: [usize; 3], fd: [usize; 3]) -> Vec<f32> {
        let at = |i: usize, j: usize, k: usize| uc[i + cd[0] * (j + cd[1] * k)];
        let taps = |i: usize| {
            if i.is_multiple_of(2) { ([i / 2, i / 2], [1.0f32, 0.0]) } else { ([i / 2, i / 2 + 1], [0.5, 0.5]) }
        };
        let mut uf = vec![0f32; fd[0] * fd[1] * fd[2]];
        for k in 1..fd[2] - 1 {
            for j in 1..fd[1] - 1 {
                for i in 1..fd[0] - 1 {
                    let ((ii, wi), (jj, wj), (kk, wk)) = (taps(i), taps(j), taps(k));
                    let mut v = 0.0;
                    for c in 0..2 {
                        for b in 0..2 {
                            for a in 0..2 {
                                v += wi[a] * wj[b] * wk[c] * at(ii[a], jj[b], kk[c]);
                            }
                        }
                    }
                    uf[i + fd[0] * (j + fd[1] * k)] = v;
                }
            }
        }
        uf
    }

    #[test]
    fn separable_transfers_equal_the_stencils() {
        let (cd, fd) = ([6, 5, 4], [11, 9, 7]);
        let mut x = 0.3f32;
        let mut next = || {
            x = (x * 3.7 + 0.13).fract();
            x - 0.5
        };
        let r: Vec<f32> = (0..fd[0] * fd[1] * fd[2]).map(|_| next()).collect();
        let mut fc = vec![1f32; cd[0] * cd[1] * cd[2]];
        restrict(&r, fd, &mut fc, cd);
        for (a, b) in fc.iter().zip(restrict_stencil(&r, fd, cd)) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let uc: Vec<f32> = (0..cd[0] * cd[1] * cd[2]).map(|_| next()).collect();
        let mut uf = vec![0f32; fd[0] * fd[1] * fd[2]];
        prolong_add(&uc, cd, &mut uf, fd);
        for (a, b) in uf.iter().zip(prolong_stencil(&uc, cd, fd)) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn sphere_is_recovered() {
        let n = 4000;
        let r = 0.03f32;
        let c = Point3::new(0.4, -0.1, 0.03);
        let (mut pts, mut nrm) = (Vec::new(), Vec::new());
        for i in 0..n {
            let t = i as f32 * 2.399_963;
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let s = (1.0 - z * z).sqrt();
            let d = Vector3::new(s * t.cos(), s * t.sin(), z);
            pts.push(c + d * r);
            nrm.push(d);
        }
        let sol = poisson_reconstruct(&pts, &nrm, &PoissonParams::default()).unwrap();
        assert!(sol.field.sample(&c) < 0.0);
        assert!(sol.field.sample(&(c + Vector3::new(0.0, 0.0, 0.8 * r))) < 0.0);
        assert!(sol.field.sample(&(c + Vector3::new(0.0, 1.2 * r, 0.0))) > 0.0);
        let mesh = sol.field.zero_surface();
        let v = 4.0 / 3.0 * std::f32::consts::PI * r.powi(3);
        assert!((mesh.signed_volume() - v).abs() / v < 0.08, "volume {} vs {v}", mesh.signed_volume());
    }
}
