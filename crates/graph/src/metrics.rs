//! Distances between particle sets: Chamfer distance and the exact earth mover's distance.
use crate::error::{GraphError, check_points};
use crate::knn::PointIndex;
use nalgebra::Point3;
use rayon::prelude::*;

/// Chamfer distance: the mean nearest-neighbour distance from `a` to `b` plus that from `b` to `a`, m.
pub fn chamfer(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<f64, GraphError> {
    check_points("first cloud", a)?;
    check_points("second cloud", b)?;
    #[cfg(target_arch = "x86_64")]
    if a.len().saturating_mul(b.len()) <= tile::MAX_PAIRS
        && let Some(cd) = tile::chamfer(a, b)
    {
        return Ok(cd);
    }
    if a.len().max(b.len()) <= SWEEP_MAX {
        let (sa, sb) = (XSorted::new(a), XSorted::new(b));
        return Ok(sa.mean_nearest(&sb) + sb.mean_nearest(&sa));
    }
    Ok(one_way_mean_nearest(a, b) + one_way_mean_nearest(b, a))
}

/// Where the distance tile of [`tile`] is not compiled or the CPU lacks its vector units, up to this many points per
/// cloud Chamfer sweeps x-sorted clouds instead of querying k-d trees: sorting is cheaper than building a tree, and
/// the sweep stops as soon as the gap along x exceeds the best distance found (measured on the peer's clouds: ~70
/// against ~190 us at 300 points; at 2048 the two are even).
const SWEEP_MAX: usize = 1024;

/// Chamfer as one pass over the whole distance tile, both directions at once, in explicit vectors
/// ([`crate::simd`]): 16 (or 8) points of `b` stay in registers while every point of `a` streams past, keeping each
/// `b` point's running minimum in a register and each `a` point's lane minima in a small array reduced at the end. No
/// sort, no tree, no branch. Measured on the peer's clouds (this machine, median of 101): 300 points 11.9 us
/// (AVX-512) / 18.4 us (AVX2) against 38-63 us for the x-sorted sweep; 2048 points 0.43 / 0.77 ms against ~1.4 ms
/// for the k-d trees.
#[cfg(target_arch = "x86_64")]
mod tile {
    use crate::simd::{Columns, Isa};
    use nalgebra::Point3;

    /// Up to this many point pairs (|a| |b|) the tile is used: quadratic, but at 4096 x 4096 still ~2 ms, on a
    /// par with the k-d trees.
    pub(super) const MAX_PAIRS: usize = 4096 * 4096;

    /// The Chamfer distance, or `None` when the kernels have no build for this CPU.
    pub(super) fn chamfer(a: &[Point3<f32>], b: &[Point3<f32>]) -> Option<f64> {
        let isa = crate::simd::best()?;
        let cols = Columns::new(b);
        // SAFETY: `simd::best` checked the CPU for the features each kernel is compiled with.
        match isa {
            Isa::Avx512 => Some(unsafe { avx512(a, &cols) }),
            Isa::Avx2 => Some(unsafe { avx2(a, &cols) }),
        }
    }

    /// One kernel per vector width, from one body.
    macro_rules! kernel {
        ($name:ident, $isa:ident, $features:literal) => {
            #[target_feature(enable = $features)]
            pub(super) fn $name(a: &[Point3<f32>], b: &Columns) -> f64 {
                use crate::simd::$isa::*;
                let mut row_min = vec![[f32::INFINITY; W]; a.len()];
                let mut col_sum = 0.0f64;
                for j in (0..b.padded_len()).step_by(W) {
                    let [x, y, z] = b.block::<W>(j);
                    let (qx, qy, qz) = (load(x), load(y), load(z));
                    let mut col = splat(f32::INFINITY);
                    for (p, row) in a.iter().zip(row_min.iter_mut()) {
                        let d = dist2_fused(qx, qy, qz, [p.x, p.y, p.z]);
                        col = min(col, d);
                        let m = min(load(row), d);
                        store(row, m);
                    }
                    let mut lanes = [0.0f32; W];
                    store(&mut lanes, col);
                    col_sum += lanes.iter().take(b.len.saturating_sub(j)).map(|&d| (d as f64).sqrt()).sum::<f64>();
                }
                let row_sum: f64 = row_min
                    .iter()
                    .map(|r| (r.iter().fold(f32::INFINITY, |m, &d| if d < m { d } else { m }) as f64).sqrt())
                    .sum();
                row_sum / a.len() as f64 + col_sum / b.len as f64
            }
        };
    }
    kernel!(avx512, avx512, "avx512f,avx2,fma,popcnt,bmi1");
    kernel!(avx2, avx2, "avx2,fma,popcnt,bmi1");

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Both widths, where this CPU has them, against the portable sweep, on uneven sizes (padding lanes) and
        /// one-point clouds.
        #[test]
        fn kernels_match_the_sweep() {
            let cloud = |n: usize, s: f32| -> Vec<Point3<f32>> {
                (0..n)
                    .map(|i| {
                        let f = i as f32 * 0.731 + s;
                        Point3::new(f.sin() * 0.04, (f * 1.7).cos() * 0.03, (f * 0.37).sin() * 0.02)
                    })
                    .collect()
            };
            let isa = crate::simd::best();
            for (n, m) in [(1, 1), (1, 17), (3, 5), (300, 300), (301, 299), (15, 1000), (2048, 33)] {
                let (a, b) = (cloud(n, 0.0), cloud(m, 5.0));
                let (sa, sb) = (super::super::XSorted::new(&a), super::super::XSorted::new(&b));
                let expected = sa.mean_nearest(&sb) + sb.mean_nearest(&sa);
                let cols = Columns::new(&b);
                let mut got = vec![];
                if isa == Some(Isa::Avx512) {
                    got.push(unsafe { avx512(&a, &cols) });
                }
                if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                    got.push(unsafe { avx2(&a, &cols) });
                }
                for g in got {
                    assert!((g - expected).abs() < 1e-9, "{n}x{m}: {g} vs {expected}");
                }
            }
        }
    }
}

/// A cloud sorted along x, coordinates apart.
struct XSorted {
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
}

/// Lanes of the sweep's blocks, and the padding (points at infinity) on both ends of the sorted arrays.
const SWEEP_LANES: usize = 8;

impl XSorted {
    fn new(pts: &[Point3<f32>]) -> Self {
        let order = crate::simd::x_order(pts);
        let pick = |a: usize| {
            let pad = std::iter::repeat_n(f32::INFINITY, SWEEP_LANES);
            pad.clone().chain(order.iter().map(|&i| pts[i as usize][a])).chain(pad).collect()
        };
        Self { xs: pick(0), ys: pick(1), zs: pick(2) }
    }

    /// Mean distance from each of these points to its nearest in `to`. Exact: the sweep outwards from the query's
    /// place in x order goes block by block (eight candidates at once, vectorised) and stops in each direction once
    /// a whole block lies farther along x alone than the best distance found.
    #[allow(clippy::needless_range_loop)] // lane loops: the index form is what vectorises
    #[inline(always)]
    fn mean_nearest(&self, to: &XSorted) -> f64 {
        const L: usize = SWEEP_LANES;
        let (n, m) = (self.xs.len() - 2 * L, to.xs.len() - 2 * L);
        let block = |j: usize, px: f32, py: f32, pz: f32| {
            let (xs, ys, zs) = (&to.xs[j..j + L], &to.ys[j..j + L], &to.zs[j..j + L]);
            let mut d = [0.0f32; L];
            for l in 0..L {
                let (dx, dy, dz) = (xs[l] - px, ys[l] - py, zs[l] - pz);
                d[l] = dx * dx + dy * dy + dz * dz;
            }
            d.iter().fold(f32::INFINITY, |a, &b| if b < a { b } else { a })
        };
        let mut pos = L; // first sorted position (padded index) with x >= the query's
        let mut sum = 0.0f64;
        for i in L..L + n {
            let (px, py, pz) = (self.xs[i], self.ys[i], self.zs[i]);
            while pos < L + m && to.xs[pos] < px {
                pos += 1;
            }
            let mut best = f32::INFINITY;
            // rightwards: blocks [j, j + L) from pos; the padding ends it
            let mut j = pos;
            while j < L + m {
                best = best.min(block(j, px, py, pz));
                let gap = to.xs[j + L - 1] - px;
                j += L;
                if gap * gap >= best {
                    break;
                }
            }
            // leftwards: blocks [j - L, j) down from pos
            let mut j = pos;
            while j > L {
                best = best.min(block(j - L, px, py, pz));
                let gap = px - to.xs[j - L];
                j -= L;
                if gap * gap >= best {
                    break;
                }
            }
            sum += (best as f64).sqrt();
        }
        sum / n as f64
    }
}

/// Mean distance from each point of `from` to its nearest point of `to` (no input checks).
pub fn one_way_mean_nearest(from: &[Point3<f32>], to: &[Point3<f32>]) -> f64 {
    let idx = PointIndex::new(to);
    let sum: f64 = if from.len() > 2048 {
        from.par_iter().map(|p| idx.nearest(p).map_or(0.0, |(_, d2)| (d2 as f64).sqrt())).sum()
    } else {
        from.iter().map(|p| idx.nearest(p).map_or(0.0, |(_, d2)| (d2 as f64).sqrt())).sum()
    };
    sum / from.len() as f64
}

/// The exact earth mover's distance and its matching.
#[derive(Clone, Debug, PartialEq)]
pub struct Emd {
    /// Mean Euclidean distance between matched points, m.
    pub mean_distance_m: f64,
    /// `a[i]` is matched to `b[assignment[i]]`.
    pub assignment: Vec<usize>,
}

/// Exact EMD between equal-sized sets: the one-to-one matching minimising the summed Euclidean distance, solved
/// exactly (no approximation), and the mean matched distance.
pub fn emd(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<Emd, GraphError> {
    check_points("first cloud", a)?;
    check_points("second cloud", b)?;
    if a.len() != b.len() {
        return Err(GraphError::SizeMismatch { a: a.len(), b: b.len() });
    }
    let cost = crate::lap::CostMatrix::euclidean(a, b).ok_or(GraphError::SizeMismatch { a: a.len(), b: b.len() })?;
    let assignment = crate::lap::solve(&cost);
    let total: f64 = assignment.iter().enumerate().map(|(i, &j)| cost.at(i, j)).sum();
    Ok(Emd { mean_distance_m: total / a.len() as f64, assignment })
}

/// Neighbourhood of the normals that [`normal_chamfer`] computes (the GNN's: 1 cm, 8 neighbours).
pub const NORMAL_RADIUS_M: f32 = 0.01;
/// Neighbour count of those normals.
pub const NORMAL_NEIGHBORS: usize = 8;

/// "CD of normals" (the paper's third metric; not in the public code, defined here): the Chamfer distance between
/// the two clouds' top-surface normals. Each cloud's outward normals come from [`crate::normals::particle_normals`]
/// (1 cm, 8 neighbours); its top surface is the points whose normal faces up (`n_z > 0`). Each top point is paired
/// with the nearest top point of the other cloud by position, and the distance is `|n_a - n_b|` (0 to 2): the mean
/// over `a`'s top points plus the mean over `b`'s.
pub fn normal_chamfer(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<f64, GraphError> {
    let na = crate::normals::particle_normals(a, NORMAL_RADIUS_M, NORMAL_NEIGHBORS)?;
    let nb = crate::normals::particle_normals(b, NORMAL_RADIUS_M, NORMAL_NEIGHBORS)?;
    normal_chamfer_with(a, &na, b, &nb)
}

/// [`normal_chamfer`] with the normals given (unit, outward).
pub fn normal_chamfer_with(
    a: &[Point3<f32>],
    na: &[nalgebra::Vector3<f32>],
    b: &[Point3<f32>],
    nb: &[nalgebra::Vector3<f32>],
) -> Result<f64, GraphError> {
    check_points("first cloud", a)?;
    check_points("second cloud", b)?;
    for (what, got, expected) in [("first normals", na.len(), a.len()), ("second normals", nb.len(), b.len())] {
        if got != expected {
            return Err(GraphError::LengthMismatch { what, got, expected });
        }
    }
    let top = |p: &[Point3<f32>], n: &[nalgebra::Vector3<f32>]| -> (Vec<Point3<f32>>, Vec<nalgebra::Vector3<f32>>) {
        p.iter().zip(n).filter(|(_, n)| n.z > 0.0).map(|(p, n)| (*p, *n)).unzip()
    };
    let (pa, ta) = top(a, na);
    let (pb, tb) = top(b, nb);
    if pa.is_empty() {
        return Err(GraphError::Empty { what: "first cloud's top surface" });
    }
    if pb.is_empty() {
        return Err(GraphError::Empty { what: "second cloud's top surface" });
    }
    let one_way =
        |pf: &[Point3<f32>], nf: &[nalgebra::Vector3<f32>], pt: &[Point3<f32>], nt: &[nalgebra::Vector3<f32>]| {
            let idx = PointIndex::new(pt);
            pf.iter().zip(nf).map(|(p, n)| idx.nearest(p).map_or(0.0, |(j, _)| (n - nt[j]).norm() as f64)).sum::<f64>()
                / pf.len() as f64
        };
    Ok(one_way(&pa, &ta, &pb, &tb) + one_way(&pb, &tb, &pa, &ta))
}

/// Two clouds to compare.
pub type CloudPair<'a> = (&'a [Point3<f32>], &'a [Point3<f32>]);

/// [`chamfer`] over many pairs, in parallel.
pub fn chamfer_batch(pairs: &[CloudPair<'_>]) -> Result<Vec<f64>, GraphError> {
    pairs.par_iter().map(|(a, b)| chamfer(a, b)).collect()
}

/// [`emd`] over many pairs, in parallel.
pub fn emd_batch(pairs: &[CloudPair<'_>]) -> Result<Vec<Emd>, GraphError> {
    pairs.par_iter().map(|(a, b)| emd(a, b)).collect()
}

/// [`normal_chamfer`] over many pairs, in parallel.
pub fn normal_chamfer_batch(pairs: &[CloudPair<'_>]) -> Result<Vec<f64>, GraphError> {
    pairs.par_iter().map(|(a, b)| normal_chamfer(a, b)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u32) -> Vec<Point3<f32>> {
        (0..n)
            .map(|i| {
                let f = (i as u32 * 7 + seed * 131) as f32;
                Point3::new((f * 0.37).sin() * 0.03, (f * 0.71).cos() * 0.03, (f * 1.13).sin() * 0.01)
            })
            .collect()
    }

    #[test]
    fn chamfer_matches_brute_force() {
        let (a, b) = (cloud(200, 1), cloud(150, 2));
        let brute = |x: &[Point3<f32>], y: &[Point3<f32>]| {
            x.iter().map(|p| y.iter().map(|q| (p - q).norm() as f64).fold(f64::MAX, f64::min)).sum::<f64>()
                / x.len() as f64
        };
        let want = brute(&a, &b) + brute(&b, &a);
        assert!((chamfer(&a, &b).unwrap() - want).abs() < 1e-7);
        assert!(chamfer(&a, &a).unwrap().abs() < 1e-9);
    }

    #[test]
    fn sweep_and_tree_agree() {
        for (n, m) in [(1, 1), (7, 300), (300, 9), (1000, 900)] {
            let (a, b) = (cloud(n, 3), cloud(m, 4));
            let (sa, sb) = (XSorted::new(&a), XSorted::new(&b));
            assert!((sa.mean_nearest(&sb) - one_way_mean_nearest(&a, &b)).abs() < 1e-9, "{n} {m}");
            assert!((sb.mean_nearest(&sa) - one_way_mean_nearest(&b, &a)).abs() < 1e-9, "{n} {m}");
        }
    }

    #[test]
    fn emd_properties() {
        let (a, b) = (cloud(100, 1), cloud(100, 5));
        let e = emd(&a, &b).unwrap();
        assert!(e.mean_distance_m > 0.0);
        assert!((emd(&b, &a).unwrap().mean_distance_m - e.mean_distance_m).abs() < 1e-12);
        assert!(emd(&a, &a).unwrap().mean_distance_m.abs() < 1e-12);
        // a shifted copy matches point to point at the shift distance
        let s: Vec<_> = a.iter().map(|p| p + nalgebra::Vector3::new(0.0, 0.0, 1e-4)).collect();
        assert!((emd(&a, &s).unwrap().mean_distance_m - 1e-4).abs() < 1e-7);
        // EMD is never below the one-way nearest distance
        assert!(e.mean_distance_m >= one_way_mean_nearest(&a, &b) - 1e-12);
    }

    #[test]
    fn normal_chamfer_sees_a_dent() {
        // a flat 6 x 6 cm slab top (z = 0.02) with sides, against the same slab with a bump in the middle
        let slab = |bump: f32| -> Vec<Point3<f32>> {
            let mut v = vec![];
            for i in 0..20 {
                for j in 0..20 {
                    let (x, y) = (-0.03 + 0.06 * i as f32 / 19.0, -0.03 + 0.06 * j as f32 / 19.0);
                    let r2 = x * x + y * y;
                    v.push(Point3::new(x, y, 0.02 + bump * (-r2 / 1e-4).exp()));
                    v.push(Point3::new(x, y, 0.0));
                }
            }
            v
        };
        let (flat, bumped) = (slab(0.0), slab(0.008));
        assert!(normal_chamfer(&flat, &flat).unwrap() < 1e-6);
        let d = normal_chamfer(&flat, &bumped).unwrap();
        assert!(d > 0.05 && d < 2.0, "{d}");
        assert!((normal_chamfer(&bumped, &flat).unwrap() - d).abs() < 1e-9, "symmetric");
        let r = chamfer_batch(&[(&flat, &bumped), (&flat, &flat)]).unwrap();
        assert!(r[0] > 0.0 && r[1] == 0.0);
        let e = emd_batch(&[(&flat, &bumped)]).unwrap();
        assert_eq!(e[0], emd(&flat, &bumped).unwrap());
        assert!((normal_chamfer_batch(&[(&flat, &bumped)]).unwrap()[0] - d).abs() < 1e-12);
        let below: Vec<_> = flat.iter().filter(|p| p.z < 0.01).cloned().collect();
        let nz: Vec<_> = below.iter().map(|_| nalgebra::Vector3::new(0.0, 0.0, -1.0)).collect();
        assert!(matches!(normal_chamfer_with(&below, &nz, &flat, &nz), Err(GraphError::LengthMismatch { .. })));
        assert!(matches!(normal_chamfer_with(&below, &nz, &below, &nz), Err(GraphError::Empty { .. })));
    }

    #[test]
    fn bad_input_is_an_error() {
        let a = cloud(10, 1);
        assert!(matches!(chamfer(&a, &[]), Err(GraphError::Empty { .. })));
        assert!(matches!(emd(&a, &cloud(9, 1)), Err(GraphError::SizeMismatch { a: 10, b: 9 })));
        let mut n = a.clone();
        n[3].y = f32::NAN;
        assert!(matches!(emd(&a, &n), Err(GraphError::NonFinite { index: 3, .. })));
    }
}
