//! Farthest-point sampling.
use crate::error::{GraphError, check_points};
use nalgebra::Point3;

/// Picks `k` indices by farthest-point sampling starting from `start` (the reference starts from a seeded random
/// index; pass it in). Returns all indices when `k >= points.len()`.
pub fn farthest_point_sampling(points: &[Point3<f32>], k: usize, start: usize) -> Result<Vec<usize>, GraphError> {
    check_points("points", points)?;
    let n = points.len();
    if k >= n {
        return Ok((0..n).collect());
    }
    let mut picked = Vec::with_capacity(k);
    let mut d2 = vec![f32::INFINITY; n];
    let mut cur = start % n;
    for _ in 0..k {
        picked.push(cur);
        let c = points[cur];
        let mut best = (0usize, -1.0f32);
        for (i, p) in points.iter().enumerate() {
            let d = (p - c).norm_squared();
            if d < d2[i] {
                d2[i] = d;
            }
            if d2[i] > best.1 {
                best = (i, d2[i]);
            }
        }
        cur = best.0;
    }
    Ok(picked)
}

/// Farthest-point sampling from a start index drawn from `seed` (ChaCha8: the same on every platform).
pub fn fps(points: &[Point3<f32>], k: usize, seed: u64) -> Result<Vec<usize>, GraphError> {
    use rand::{Rng, SeedableRng};
    check_points("points", points)?;
    let start = rand_chacha::ChaCha8Rng::seed_from_u64(seed).random_range(0..points.len());
    farthest_point_sampling(points, k, start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_points() {
        let pts: Vec<_> = (0..100).map(|i| Point3::new(i as f32, 0.0, 0.0)).collect();
        let s = farthest_point_sampling(&pts, 3, 0).unwrap();
        assert_eq!(s[0], 0);
        assert_eq!(s[1], 99);
        assert!((s[2] as i32 - 49).abs() <= 1);
        assert_eq!(farthest_point_sampling(&pts, 200, 0).unwrap().len(), 100);
        assert!(matches!(farthest_point_sampling(&[], 3, 0), Err(GraphError::Empty { .. })));
        let a = fps(&pts, 10, 7).unwrap();
        assert_eq!(a, fps(&pts, 10, 7).unwrap(), "seeded");
        assert!(a.contains(&0) || a.contains(&99), "spread to an end");
    }
}
