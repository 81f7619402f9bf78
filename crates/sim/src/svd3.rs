//! The 3x3 singular value decomposition every particle needs every substep, with proper rotations:
//! `a = U diag(sigma) V^T`, `det U = det V = 1`, `sigma` in decreasing order of magnitude, the last one negative when
//! `det a < 0` (an inverted element), as Taichi's `svd` returns it.
//!
//! The method of McAdams et al. ("Computing the singular value decomposition of 3x3 matrices with minimal branching
//! and elementary floating point operations", 2011), with exact rather than approximate Givens angles: cyclic Jacobi
//! on `a^T a` gives `V`; the columns of `a V` are sorted by norm; a Givens QR of `a V` gives `U` and the signed
//! singular values on the diagonal. Written here because nalgebra's general SVD (bidiagonalisation, then implicit
//! QR) took ~60% of a substep (measured with perf on the Taichi peer's scene); this one is a few hundred flops.
//!
//! It is written once, over `L` matrices at a time ("lanes"), without branches: every decision is a per-lane select,
//! and a lane whose Jacobi sweeps have converged stops rotating while the others go on. So [`svd`] (one lane) and
//! [`svd_many`] (16 lanes in AVX-512 vectors, 8 in AVX2, 4 elsewhere) give the same bits for the same matrix,
//! whichever lanes its neighbours are in: IEEE arithmetic without fused multiply-adds is the same in every lane width.
//! The scalar form was 42% of a gripper action's substeps (perf); see `bench/mpm.sh` for the figure now.
use nalgebra::{Matrix3, Vector3};

/// Jacobi sweeps at most (converged when the off-diagonal part is 1e-6 of the diagonal: near-identity deformations,
/// most particles, take one or two; f32 cannot go much further).
const SWEEPS: usize = 6;

/// `(U, sigma, V^T)` of one matrix.
pub type Svd = (Matrix3<f32>, Vector3<f32>, Matrix3<f32>);

/// `(U, sigma, V^T)`.
pub fn svd(a: &Matrix3<f32>) -> Svd {
    let mut out = [(Matrix3::zeros(), Vector3::zeros(), Matrix3::zeros())];
    many::<1>(std::slice::from_ref(a), &mut out);
    let [o] = out;
    o
}

/// [`svd`] of each of `a` into `out` (the same length), in the CPU's widest vectors.
pub fn svd_many(a: &[Matrix3<f32>], out: &mut [Svd]) {
    assert_eq!(a.len(), out.len(), "one output per matrix");
    #[cfg(target_arch = "x86_64")]
    {
        static ISA: std::sync::OnceLock<u8> = std::sync::OnceLock::new();
        let isa = *ISA.get_or_init(|| {
            let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            match (avx2 && is_x86_feature_detected!("avx512f"), avx2) {
                (true, _) => 2,
                (false, true) => 1,
                _ => 0,
            }
        });
        // SAFETY: the CPU has the features each is compiled for (checked above).
        match isa {
            2 => return unsafe { many_avx512(a, out) },
            1 => return unsafe { many_avx2(a, out) },
            _ => {}
        }
    }
    many::<4>(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn many_avx512(a: &[Matrix3<f32>], out: &mut [Svd]) {
    many::<16>(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn many_avx2(a: &[Matrix3<f32>], out: &mut [Svd]) {
    many::<8>(a, out)
}

/// The matrices `L` at a time (the last group padded with identities).
#[inline(always)]
fn many<const L: usize>(a: &[Matrix3<f32>], out: &mut [Svd]) {
    for (group, res) in a.chunks(L).zip(out.chunks_mut(L)) {
        let mut m = [[0.0f32; L]; 9];
        for (l, f) in group.iter().enumerate() {
            for r in 0..3 {
                for c in 0..3 {
                    m[3 * r + c][l] = f[(r, c)];
                }
            }
        }
        for e in [0, 4, 8] {
            m[e][group.len()..].fill(1.0);
        }
        let (u, s, vt) = lanes(&m);
        for (l, o) in res.iter_mut().enumerate() {
            *o = (
                Matrix3::from_fn(|r, c| u[3 * r + c][l]),
                Vector3::new(s[0][l], s[1][l], s[2][l]),
                Matrix3::from_fn(|r, c| vt[3 * r + c][l]),
            );
        }
    }
}

type F<const L: usize> = [f32; L];
/// A per-lane condition: all bits set where true.
type Mask<const L: usize> = [u32; L];

#[inline(always)]
fn map<const L: usize>(f: impl Fn(usize) -> f32) -> F<L> {
    let mut o = [0.0; L];
    for (l, x) in o.iter_mut().enumerate() {
        *x = f(l);
    }
    o
}

#[inline(always)]
fn test<const L: usize>(f: impl Fn(usize) -> bool) -> Mask<L> {
    let mut o = [0; L];
    for (l, x) in o.iter_mut().enumerate() {
        *x = if f(l) { u32::MAX } else { 0 };
    }
    o
}

/// `a` where `m`, else `b`.
#[inline(always)]
fn select<const L: usize>(m: &Mask<L>, a: &F<L>, b: &F<L>) -> F<L> {
    map(|l| f32::from_bits((a[l].to_bits() & m[l]) | (b[l].to_bits() & !m[l])))
}

#[inline(always)]
fn and<const L: usize>(a: &Mask<L>, b: &Mask<L>) -> Mask<L> {
    let mut o = *a;
    for l in 0..L {
        o[l] &= b[l];
    }
    o
}

/// The decomposition of `L` matrices (row-major, entry `3 r + c`, each an array over the lanes): U and V^T
/// row-major, sigma.
#[inline(always)]
fn lanes<const L: usize>(a: &[F<L>; 9]) -> ([F<L>; 9], [F<L>; 3], [F<L>; 9]) {
    let at = |r: usize, c: usize| &a[3 * r + c];
    // A^T A as its diagonal and off-diagonal (01, 02, 12)
    let ata = |i: usize, j: usize| -> F<L> {
        map(|l| at(0, i)[l] * at(0, j)[l] + at(1, i)[l] * at(1, j)[l] + at(2, i)[l] * at(2, j)[l])
    };
    let mut d = [ata(0, 0), ata(1, 1), ata(2, 2)];
    let mut o = [ata(0, 1), ata(0, 2), ata(1, 2)];
    // V row-major
    let one: F<L> = [1.0; L];
    let zero: F<L> = [0.0; L];
    let mut v = [one, zero, zero, zero, one, zero, zero, zero, one];
    let mut active: Mask<L> = [u32::MAX; L];
    for _ in 0..SWEEPS {
        let converged = test::<L>(|l| {
            let off = o[0][l] * o[0][l] + o[1][l] * o[1][l] + o[2][l] * o[2][l];
            off <= 1e-12 * (d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l])
        });
        for l in 0..L {
            active[l] &= !converged[l];
        }
        if active.iter().all(|&m| m == 0) {
            break;
        }
        // (p, q, index of pq, of rp, of rq) for the pairs (0, 1), (0, 2), (1, 2)
        for (p, q, pq, rp, rq) in [(0, 1, 0, 1, 2), (0, 2, 1, 0, 2), (1, 2, 2, 0, 1)] {
            jacobi(&active, &mut d, &mut o, &mut v, [p, q, pq, rp, rq]);
        }
    }
    // B = a V; order its columns by decreasing norm, keeping det V = 1 (a swap flips one column's sign)
    let mut b: [F<L>; 9] = std::array::from_fn(|e| {
        let (i, j) = (e / 3, e % 3);
        map(|l| a[3 * i][l] * v[j][l] + a[3 * i + 1][l] * v[3 + j][l] + a[3 * i + 2][l] * v[6 + j][l])
    });
    let norm = |b: &[F<L>; 9], j: usize| -> F<L> {
        map(|l| b[j][l] * b[j][l] + b[3 + j][l] * b[3 + j][l] + b[6 + j][l] * b[6 + j][l])
    };
    let mut norms = [norm(&b, 0), norm(&b, 1), norm(&b, 2)];
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let swap = test::<L>(|l| norms[i][l] < norms[j][l]);
        for m in [&mut b, &mut v] {
            for r in 0..3 {
                let (ci, cj) = (m[3 * r + i], m[3 * r + j]);
                m[3 * r + i] = select(&swap, &cj, &ci);
                m[3 * r + j] = select(&swap, &map(|l| -ci[l]), &cj);
            }
        }
        let (ni, nj) = (norms[i], norms[j]);
        norms[i] = select(&swap, &nj, &ni);
        norms[j] = select(&swap, &ni, &nj);
    }
    // QR of B by Givens rotations: B = U R, R diagonal up to rounding (B's columns are orthogonal)
    let mut u = [one, zero, zero, zero, one, zero, zero, zero, one];
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        // zero B[q][p] using rows p and q
        let (x, y) = (b[3 * p + p], b[3 * q + p]);
        let r: F<L> = map(|l| (x[l] * x[l] + y[l] * y[l]).sqrt());
        let rotate = test::<L>(|l| r[l] != 0.0 && y[l] != 0.0);
        let c: F<L> = map(|l| x[l] / r[l]);
        let s: F<L> = map(|l| y[l] / r[l]);
        for k in 0..3 {
            let (bp, bq) = (b[3 * p + k], b[3 * q + k]);
            b[3 * p + k] = select(&rotate, &map(|l| c[l] * bp[l] + s[l] * bq[l]), &bp);
            b[3 * q + k] = select(&rotate, &map(|l| -s[l] * bp[l] + c[l] * bq[l]), &bq);
            let (up, uq) = (u[3 * k + p], u[3 * k + q]);
            u[3 * k + p] = select(&rotate, &map(|l| c[l] * up[l] + s[l] * uq[l]), &up);
            u[3 * k + q] = select(&rotate, &map(|l| -s[l] * up[l] + c[l] * uq[l]), &uq);
        }
    }
    let mut sigma = [b[0], b[4], b[8]];
    // the first two must come out non-negative; a negative one moves its sign to the last (det-preserving)
    for i in 0..2 {
        let flip = test::<L>(|l| sigma[i][l] < 0.0);
        for e in [i, 2] {
            let s = sigma[e];
            sigma[e] = select(&flip, &map(|l| -s[l]), &s);
        }
        for r in 0..3 {
            for e in [3 * r + i, 3 * r + 2] {
                let x = u[e];
                u[e] = select(&flip, &map(|l| -x[l]), &x);
            }
        }
    }
    let vt = std::array::from_fn(|e| v[3 * (e % 3) + e / 3]);
    (u, sigma, vt)
}

/// One Jacobi rotation in the (p, q) plane zeroing the off-diagonal `pq` of the symmetric matrix (diagonal `d`,
/// off-diagonal `o`; `rp`, `rq` index the entries that pair p and q with the third axis), accumulated into the
/// columns p, q of `v` (Numerical Recipes' update: only the entries the rotation changes), in the lanes that are
/// `active` and whose `pq` is not already zero.
#[inline(always)]
fn jacobi<const L: usize>(
    active: &Mask<L>,
    d: &mut [F<L>; 3],
    o: &mut [F<L>; 3],
    v: &mut [F<L>; 9],
    [p, q, pq, rp, rq]: [usize; 5],
) {
    let apq = o[pq];
    let on = and(active, &test(|l| apq[l] != 0.0));
    let theta: F<L> = map(|l| (d[q][l] - d[p][l]) / (2.0 * apq[l]));
    let t: F<L> = map(|l| 1.0f32.copysign(theta[l]) / (theta[l].abs() + (theta[l] * theta[l] + 1.0).sqrt()));
    let c: F<L> = map(|l| 1.0 / (t[l] * t[l] + 1.0).sqrt());
    let sn: F<L> = map(|l| t[l] * c[l]);
    let (dp, dq) = (d[p], d[q]);
    d[p] = select(&on, &map(|l| dp[l] - t[l] * apq[l]), &dp);
    d[q] = select(&on, &map(|l| dq[l] + t[l] * apq[l]), &dq);
    o[pq] = select(&on, &[0.0; L], &apq);
    let (orp, orq) = (o[rp], o[rq]);
    o[rp] = select(&on, &map(|l| c[l] * orp[l] - sn[l] * orq[l]), &orp);
    o[rq] = select(&on, &map(|l| sn[l] * orp[l] + c[l] * orq[l]), &orq);
    for row in 0..3 {
        let (vp, vq) = (v[3 * row + p], v[3 * row + q]);
        v[3 * row + p] = select(&on, &map(|l| c[l] * vp[l] - sn[l] * vq[l]), &vp);
        v[3 * row + q] = select(&on, &map(|l| sn[l] * vp[l] + c[l] * vq[l]), &vq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn check(a: Matrix3<f32>) {
        let (u, s, vt) = svd(&a);
        let scale = a.norm().max(1e-6);
        let back = u * Matrix3::from_diagonal(&s) * vt;
        assert!((back - a).norm() < 2e-5 * scale, "reconstruction {a} -> {back}");
        for (m, what) in [(u, "U"), (vt, "V^T")] {
            assert!((m * m.transpose() - Matrix3::identity()).norm() < 2e-5, "{what} not orthonormal: {m}");
            assert!((m.determinant() - 1.0).abs() < 2e-5, "{what} not a rotation: {m}");
        }
        assert!(s[0] >= s[1].abs() - 1e-5 * scale && s[1] >= s[2].abs() - 1e-5 * scale, "order {s}");
        assert!(s[0] >= 0.0 && s[1] >= 0.0, "{s}");
        let reference = a.svd(false, false).singular_values;
        let mut mine = [s[0].abs(), s[1].abs(), s[2].abs()];
        mine.sort_by(|x, y| y.total_cmp(x));
        for k in 0..3 {
            assert!((mine[k] - reference[k]).abs() < 2e-5 * scale, "{s} against nalgebra's {reference}");
        }
        if a.determinant() < -1e-6 * scale.powi(3) {
            assert!(s[2] < 0.0, "an inverted matrix has a negative last value: {s}");
        }
    }

    #[test]
    fn random_deformations_identity_rotations_and_degenerate_cases() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..5000 {
            let a = Matrix3::from_fn(|_, _| rng.random::<f32>() * 2.0 - 1.0);
            check(a);
            check(Matrix3::identity() + a * 0.05); // near identity, as most particles
        }
        check(Matrix3::identity());
        check(Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)));
        check(Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)));
        check(Matrix3::from_diagonal(&Vector3::new(0.5, 0.0, 2.0)));
        check(Matrix3::zeros());
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.2, 2.0).into_inner();
        check(r);
        check(r * Matrix3::from_diagonal(&Vector3::new(1.2, 1.2, 0.3)));
        let rank1 = Vector3::new(1.0, 2.0, 3.0) * Vector3::new(0.5, -1.0, 0.2).transpose();
        check(rank1);
    }

    #[test]
    fn many_at_once_gives_the_same_bits_as_one_at_a_time() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        // near-identity, rotated, random and degenerate matrices mixed, so lanes converge after different sweeps;
        // 37 is no multiple of any lane count (the last group is padded)
        let mut a: Vec<Matrix3<f32>> = (0..37 * 5)
            .map(|i| {
                let m = Matrix3::from_fn(|_, _| rng.random::<f32>() * 2.0 - 1.0);
                match i % 4 {
                    0 => Matrix3::identity() + m * 0.01,
                    1 => m,
                    2 => nalgebra::Rotation3::from_scaled_axis(m.column(0).into_owned()).into_inner(),
                    _ => Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
                }
            })
            .collect();
        a.push(Matrix3::zeros());
        for n in [1, 3, 16, 37, a.len()] {
            let mut out = vec![(Matrix3::zeros(), Vector3::zeros(), Matrix3::zeros()); n];
            svd_many(&a[..n], &mut out);
            for (m, got) in a.iter().zip(&out) {
                let want = svd(m);
                let bits = |s: &Svd| {
                    let (u, s, v) = s;
                    u.iter().chain(s.iter()).chain(v.iter()).map(|x| x.to_bits()).collect::<Vec<_>>()
                };
                assert_eq!(bits(got), bits(&want), "{m}");
            }
        }
    }
}
