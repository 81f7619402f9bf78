//! The 3x3 singular value decomposition every particle needs every substep, with proper rotations:
//! `a = U diag(sigma) V^T`, `det U = det V = 1`, `sigma` in decreasing order of magnitude, the last one negative when
//! `det a < 0` (an inverted element), as Taichi's `svd` returns it.
//!
//! The method of McAdams et al. ("Computing the singular value decomposition of 3x3 matrices with minimal branching
//! and elementary floating point operations", 2011), with exact rather than approximate Givens angles: cyclic Jacobi
//! on `a^T a` gives `V`; the columns of `a V` are sorted by norm; a Givens QR of `a V` gives `U` and the signed
//! singular values on the diagonal. Written here because nalgebra's general SVD (bidiagonalisation, then implicit
//! QR) took ~60% of a substep (measured with perf on the Taichi peer's scene); this one is a few hundred flops.
use nalgebra::{Matrix3, Vector3};

/// Jacobi sweeps at most (converged when the off-diagonal part is 1e-6 of the diagonal: near-identity deformations,
/// most particles, take one or two; f32 cannot go much further).
const SWEEPS: usize = 6;

/// `(U, sigma, V^T)`.
pub fn svd(a: &Matrix3<f32>) -> (Matrix3<f32>, Vector3<f32>, Matrix3<f32>) {
    // A^T A as its diagonal and off-diagonal (01, 02, 12); V row-major
    let ata = a.transpose() * a;
    let mut d = [ata[(0, 0)], ata[(1, 1)], ata[(2, 2)]];
    let mut o = [ata[(0, 1)], ata[(0, 2)], ata[(1, 2)]];
    let mut vr = [[1.0f32, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..SWEEPS {
        let off = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
        if off <= 1e-12 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) {
            break;
        }
        // (p, q, index of pq, of rp, of rq) for the pairs (0, 1), (0, 2), (1, 2)
        for (p, q, pq, rp, rq) in [(0, 1, 0, 1, 2), (0, 2, 1, 0, 2), (1, 2, 2, 0, 1)] {
            jacobi(&mut d, &mut o, &mut vr, [p, q, pq, rp, rq]);
        }
    }
    let mut v = Matrix3::from_fn(|i, j| vr[i][j]);
    // B = a V; order its columns by decreasing norm, keeping det V = 1 (a swap flips one column's sign)
    let mut b = a * v;
    let mut norms = Vector3::new(b.column(0).norm_squared(), b.column(1).norm_squared(), b.column(2).norm_squared());
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if norms[i] < norms[j] {
            b.swap_columns(i, j);
            v.swap_columns(i, j);
            norms.swap_rows(i, j);
            b.column_mut(j).neg_mut();
            v.column_mut(j).neg_mut();
        }
    }
    // QR of B by Givens rotations: B = U R, R diagonal up to rounding (B's columns are orthogonal)
    let mut u = Matrix3::identity();
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        // zero B[q][p] using rows p and q
        let (x, y) = (b[(p, p)], b[(q, p)]);
        let r = (x * x + y * y).sqrt();
        if r == 0.0 || y == 0.0 {
            continue;
        }
        let (c, s) = (x / r, y / r);
        for k in 0..3 {
            let (bp, bq) = (b[(p, k)], b[(q, k)]);
            b[(p, k)] = c * bp + s * bq;
            b[(q, k)] = -s * bp + c * bq;
            let (up, uq) = (u[(k, p)], u[(k, q)]);
            u[(k, p)] = c * up + s * uq;
            u[(k, q)] = -s * up + c * uq;
        }
    }
    let mut sigma = Vector3::new(b[(0, 0)], b[(1, 1)], b[(2, 2)]);
    // the first two must come out non-negative; a negative one moves its sign to the last (det-preserving)
    for i in 0..2 {
        if sigma[i] < 0.0 {
            sigma[i] = -sigma[i];
            sigma[2] = -sigma[2];
            u.column_mut(i).neg_mut();
            u.column_mut(2).neg_mut();
        }
    }
    (u, sigma, v.transpose())
}

/// One Jacobi rotation in the (p, q) plane zeroing the off-diagonal `pq` of the symmetric matrix (diagonal `d`,
/// off-diagonal `o`; `rp`, `rq` index the entries that pair p and q with the third axis), accumulated into the
/// columns p, q of `v` (Numerical Recipes' update: only the entries the rotation changes).
#[inline(always)]
fn jacobi(d: &mut [f32; 3], o: &mut [f32; 3], v: &mut [[f32; 3]; 3], [p, q, pq, rp, rq]: [usize; 5]) {
    let apq = o[pq];
    if apq == 0.0 {
        return;
    }
    let theta = (d[q] - d[p]) / (2.0 * apq);
    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
    let c = 1.0 / (t * t + 1.0).sqrt();
    let sn = t * c;
    d[p] -= t * apq;
    d[q] += t * apq;
    o[pq] = 0.0;
    let (orp, orq) = (o[rp], o[rq]);
    o[rp] = c * orp - sn * orq;
    o[rq] = sn * orp + c * orq;
    for row in v.iter_mut() {
        let (vp, vq) = (row[p], row[q]);
        row[p] = c * vp - sn * vq;
        row[q] = sn * vp + c * vq;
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
}
