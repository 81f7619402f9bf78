//! Exact linear assignment (minimum-cost perfect matching on a square cost matrix).
//!
//! The shortest-augmenting-path method with dual potentials (Jonker-Volgenant family, the method behind scipy's
//! `linear_sum_assignment`): exact, O(n^3) in the worst case. Costs are f64 for exactness.

/// Solves the square assignment problem for `cost(i, j)`; returns `row_to_col` with the minimal total cost.
pub fn solve(n: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<usize> {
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

    #[test]
    fn optimal_on_small_random_matrices() {
        let mut s = 12345u64;
        for n in 1..=7 {
            for _ in 0..20 {
                let c: Vec<f64> = (0..n * n)
                    .map(|_| {
                        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                        (s >> 33) as f64 / (1u64 << 31) as f64
                    })
                    .collect();
                let a = solve(n, |i, j| c[i * n + j]);
                let mut seen = vec![false; n];
                for &j in &a {
                    assert!(!seen[j]);
                    seen[j] = true;
                }
                let total: f64 = a.iter().enumerate().map(|(i, &j)| c[i * n + j]).sum();
                assert!((total - brute(n, &c)).abs() < 1e-12);
            }
        }
    }
}
