//! Statistical outlier removal (as Open3D's `remove_statistical_outlier`).
use nalgebra::Point3;
use rayon::prelude::*;
use robocook_graph::PointIndex;

/// Flags the points whose mean distance to their `k` nearest neighbours is at most `mean + std_ratio * std` of that
/// statistic over the cloud. Returns the keep mask.
pub fn statistical_inliers(points: &[Point3<f32>], k: usize, std_ratio: f32) -> Vec<bool> {
    if points.len() <= k || k == 0 {
        return vec![true; points.len()];
    }
    let idx = PointIndex::new(points);
    // k + 1: the query point is its own first neighbour
    let mean_d: Vec<f64> = points
        .par_iter()
        .map(|p| {
            let nn = idx.knn(p, k + 1);
            nn.iter()
                .skip(1)
                .map(|(_, d2)| (*d2 as f64).sqrt())
                .sum::<f64>()
                / k as f64
        })
        .collect();
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let var = mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let thr = mu + std_ratio as f64 * var.sqrt();
    mean_d.iter().map(|&d| d <= thr).collect()
}

/// The reference's repeated removal: remove with `std_ratio`, then again with `std_ratio + step`, ..., until a pass
/// removes nothing (at most `max_passes`). Returns the kept points.
pub fn remove_outliers_repeated(
    points: &[Point3<f32>],
    k: usize,
    std_ratio: f32,
    step: f32,
    max_passes: usize,
) -> Vec<Point3<f32>> {
    let mut cur = points.to_vec();
    let mut ratio = std_ratio;
    for _ in 0..max_passes {
        let keep = statistical_inliers(&cur, k, ratio);
        let before = cur.len();
        cur = cur
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        if cur.len() == before {
            break;
        }
        ratio += step;
    }
    cur
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_far_points_only() {
        let mut pts: Vec<Point3<f32>> = (0..400)
            .map(|i| Point3::new((i % 20) as f32 * 0.001, (i / 20) as f32 * 0.001, 0.0))
            .collect();
        pts.push(Point3::new(0.5, 0.5, 0.5));
        pts.push(Point3::new(-0.3, 0.1, 0.2));
        let kept = remove_outliers_repeated(&pts, 50, 1.5, 0.5, 10);
        // the repeated passes erode the grid's rim a little, as in the reference
        assert!(kept.len() >= 350, "kept {}", kept.len());
        assert!(kept.iter().all(|p| p.z == 0.0));
    }
}
