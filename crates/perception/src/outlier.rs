//! Statistical outlier removal (as Open3D's `remove_statistical_outlier`).
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use robocook_graph::grid_index::{NeighborStats, Scratch, StatsIndex, neighbor_stats};

/// Flags the points whose mean distance to their `k` nearest neighbours is at most `mean + std_ratio * std` of that
/// statistic over the cloud. Returns the keep mask.
pub fn statistical_inliers(points: &[Point3<f32>], k: usize, std_ratio: f32) -> Vec<bool> {
    if points.len() <= k || k == 0 {
        return vec![true; points.len()];
    }
    let all: Vec<usize> = (0..points.len()).collect();
    let mean_d: Vec<f64> = neighbor_stats(points, &all, k).iter().map(|s| s.mean_m).collect();
    threshold_mask(&mean_d, std_ratio)
}

/// The neighbour count that keeps the reference's neighbourhood size on a sparser cloud: the reference's `k` is meant
/// for clouds voxelised at `voxel_m` (dense camera clouds, one point per voxel on the surface); on a cloud whose
/// median spacing `s` is larger (the real captures are 4096-point farthest-point samples, s ~ 2.5 mm), `k` points
/// reach far beyond the reference's neighbourhood and the repeated passes erode thin parts (a rolled sheet's rim).
/// Keeps the neighbourhood's area: `k * (voxel_m / s)^2`, at least `min_k`, at most `k`.
pub fn density_adapted_neighbors(points: &[Point3<f32>], k: usize, voxel_m: f32, min_k: usize) -> usize {
    neighbors_for_spacing(median_spacing(points), k, voxel_m, min_k)
}

/// [`density_adapted_neighbors`] for a cloud whose [`median_spacing`] is known.
pub fn neighbors_for_spacing(spacing: Option<f32>, k: usize, voxel_m: f32, min_k: usize) -> usize {
    match spacing {
        Some(s) if s > voxel_m => ((k as f32 * (voxel_m / s).powi(2)).round() as usize).clamp(min_k.min(k), k),
        _ => k,
    }
}

/// The median distance from a point to its nearest neighbour, over up to 512 points spread through the cloud; None
/// for fewer than two points.
pub fn median_spacing(points: &[Point3<f32>]) -> Option<f32> {
    if points.len() < 2 {
        return None;
    }
    let tree = robocook_graph::PointIndex::new(points);
    let step = (points.len() / 256).max(1);
    let mut d: Vec<f32> =
        points.iter().step_by(step).map(|p| tree.knn(p, 2).get(1).map_or(0.0, |x| x.1.sqrt())).collect();
    d.sort_by(f32::total_cmp);
    Some(d[d.len() / 2])
}

fn threshold_mask(mean_d: &[f64], std_ratio: f32) -> Vec<bool> {
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let var = mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let thr = mu + std_ratio as f64 * var.sqrt();
    mean_d.iter().map(|&d| d <= thr).collect()
}

/// The reference's repeated removal: remove with `std_ratio`, then again with `std_ratio + step`, ..., until a pass
/// removes nothing (at most `max_passes`). Returns the kept points.
///
/// Each pass gives the same result as a fresh k-nearest-neighbour search over the points left, but only the points
/// that lost one of their `k` nearest are searched again: those with a removed point within their `k`-th distance.
/// Only each point's mean and `k`-th distance are kept, no neighbour lists (on the Open3D peer's 17k-point cloud:
/// 90 ms with lists of k + 24 neighbours, see `bench/perception.sh` for the figure now).
pub fn remove_outliers_repeated(
    points: &[Point3<f32>],
    k: usize,
    std_ratio: f32,
    step: f32,
    max_passes: usize,
) -> Vec<Point3<f32>> {
    repeated(points, k, std_ratio, step, max_passes, None).0
}

/// [`remove_outliers_repeated`], and the unoriented PCA normal of each kept point over its `kn` nearest kept points
/// (itself among them): what `normals::pca_normals` of the kept points gives before orienting
/// (`robocook_graph::normals::orient_normal`), without a search of its own. The first pass's search finds the
/// `k + 1` nearest of every point, which hold its `kn` nearest when `kn <= k + 1`; only the points that lost a
/// neighbour within their `k`-th distance in a later pass are searched again.
pub fn remove_outliers_repeated_with_normals(
    points: &[Point3<f32>],
    k: usize,
    std_ratio: f32,
    step: f32,
    max_passes: usize,
    kn: usize,
) -> (Vec<Point3<f32>>, Vec<Vector3<f32>>) {
    let (kept, normals) = repeated(points, k, std_ratio, step, max_passes, Some(kn));
    (kept, normals.expect("asked for"))
}

fn repeated(
    points: &[Point3<f32>],
    k: usize,
    std_ratio: f32,
    step: f32,
    max_passes: usize,
    kn: Option<usize>,
) -> (Vec<Point3<f32>>, Option<Vec<Vector3<f32>>>) {
    if points.len() <= k || k == 0 {
        let normals = kn.map(|kn| {
            robocook_graph::grid_index::knn_map(points, points, kn, |i, nn| {
                robocook_graph::normals::unoriented_normal(points, nn.iter().map(|&j| j as usize), &points[i])
            })
        });
        return (points.to_vec(), normals);
    }
    let mut alive: Vec<usize> = (0..points.len()).collect(); // indices into `points`
    let index = StatsIndex::new(points, k, points.len());
    // by index into `points`; a normal to be found again where it is None
    let (mut stats, mut normals): (Vec<NeighborStats>, Vec<Option<Vector3<f32>>>) = match kn {
        Some(kn) => index.stats_and_normals(&alive, kn).into_iter().unzip(),
        None => (index.stats(&alive, None), Vec::new()),
    };
    let mut gone = vec![false; points.len()];
    let mut ratio = std_ratio;
    for pass in 0..max_passes {
        if alive.len() <= k {
            break;
        }
        let mean_d: Vec<f64> = alive.iter().map(|&i| stats[i].mean_m).collect();
        let keep = threshold_mask(&mean_d, ratio);
        if keep.iter().all(|&x| x) {
            break;
        }
        let removed: Vec<usize> = alive.iter().zip(&keep).filter(|(_, k)| !**k).map(|(i, _)| *i).collect();
        alive = alive.iter().zip(&keep).filter(|(_, k)| **k).map(|(i, _)| *i).collect();
        for &r in &removed {
            gone[r] = true;
        }
        let last = pass + 1 == max_passes;
        if alive.len() <= k || (last && kn.is_none()) {
            break;
        }
        // The points that lost a neighbour: a removed point within their k-th distance (a little slack for the
        // rounding of the distances: searching a point again that kept its neighbours changes nothing).
        let reach = alive.iter().map(|&i| stats[i].kth_d2).fold(0.0f32, f32::max).sqrt() * (1.0 + 1e-5) + 1e-9;
        let hits: Vec<Vec<usize>> = removed
            .par_iter()
            .map_init(Scratch::default, |sc, &r| {
                let near = index.within(&points[r], reach, sc);
                near.into_iter()
                    .filter(|&(i, d2)| !gone[i] && d2 <= stats[i].kth_d2 * (1.0 + 1e-5))
                    .map(|x| x.0)
                    .collect()
            })
            .collect();
        let mut affected = vec![false; points.len()];
        for i in hits.into_iter().flatten() {
            affected[i] = true;
            if let Some(n) = normals.get_mut(i) {
                *n = None; // a neighbour within its k-th distance, so perhaps within its kn-th, is gone
            }
        }
        if last {
            break; // no pass reads the statistics again; the normals above are searched again below
        }
        // searched again among the points left
        let members: Vec<usize> = alive.iter().copied().filter(|&i| affected[i]).collect();
        for (s, &i) in index.stats(&members, Some(&gone)).into_iter().zip(&members) {
            stats[i] = s;
        }
        ratio += step;
    }
    let normals = kn.map(|kn| {
        let again: Vec<usize> = alive.iter().copied().filter(|&i| normals[i].is_none()).collect();
        for (n, &i) in index.normals(&again, Some(&gone), kn).into_iter().zip(&again) {
            normals[i] = Some(n);
        }
        alive.iter().map(|&i| normals[i].expect("found above")).collect()
    });
    (alive.into_iter().map(|i| points[i]).collect(), normals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_far_points_only() {
        let mut pts: Vec<Point3<f32>> =
            (0..400).map(|i| Point3::new((i % 20) as f32 * 0.001, (i / 20) as f32 * 0.001, 0.0)).collect();
        pts.push(Point3::new(0.5, 0.5, 0.5));
        pts.push(Point3::new(-0.3, 0.1, 0.2));
        let kept = remove_outliers_repeated(&pts, 50, 1.5, 0.5, 10);
        // the repeated passes erode the grid's rim a little, as in the reference
        assert!(kept.len() >= 350, "kept {}", kept.len());
        assert!(kept.iter().all(|p| p.z == 0.0));
    }

    #[test]
    fn the_normals_found_on_the_way_are_those_of_the_kept_points() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        // a wavy sheet, sparser towards one edge (the passes take that edge a band at a time), and far outliers
        let mut pts: Vec<Point3<f32>> = (0..6000)
            .map(|_| {
                let u: f32 = rng.random::<f32>().sqrt();
                let v: f32 = rng.random();
                Point3::new(0.06 * u, 0.05 * v, 0.005 * (60.0 * u).sin() + 0.0003 * rng.random::<f32>())
            })
            .collect();
        pts.extend((0..30).map(|i| Point3::new(0.2 + 0.01 * i as f32, -0.1, 0.1)));
        for (k, passes) in [(50, 20), (50, 1), (12, 20)] {
            let (kept, normals) = remove_outliers_repeated_with_normals(&pts, k, 1.5, 0.5, passes, 30);
            assert_eq!(kept, remove_outliers_repeated(&pts, k, 1.5, 0.5, passes));
            assert!(kept.iter().all(|p| p.x < 0.1), "the outliers went ({k}, {passes})");
            assert!(passes == 1 || kept.len() < pts.len() - 100, "and some of the sparse edge ({k}, {passes})");
            let c = robocook_core::point_cloud::centroid(&kept).unwrap();
            let fresh = robocook_graph::normals::pca_normals(&kept, 30, &c);
            for ((n, f), p) in normals.iter().zip(&fresh).zip(&kept) {
                let n = robocook_graph::normals::orient_normal(*n, p, &c);
                assert!((n - f).norm() < 1e-4, "{n:?} vs {f:?} ({k}, {passes})");
            }
        }
    }

    #[test]
    fn incremental_passes_equal_fresh_searches() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<Point3<f32>> = (0..3000)
            .map(|i| {
                let s = if i % 50 == 0 { 0.2 } else { 0.02 };
                Point3::new(rng.random::<f32>() * s, rng.random::<f32>() * s, rng.random::<f32>() * 0.01)
            })
            .collect();
        // reference: a fresh search every pass
        let mut cur = pts.clone();
        let mut ratio = 1.5;
        for _ in 0..20 {
            let keep = statistical_inliers(&cur, 20, ratio);
            let before = cur.len();
            cur = cur.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect();
            if cur.len() == before {
                break;
            }
            ratio += 0.5;
        }
        assert_eq!(remove_outliers_repeated(&pts, 20, 1.5, 0.5, 20), cur);
        assert!(cur.len() < pts.len());
    }
}
