//! Times exact kNN on a perception-like cloud: the k-d tree against the grid (`cargo run --release --example knn_timing`).
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use robocook_graph::PointIndex;
use robocook_graph::grid_index::knn_batch;
use std::time::Instant;

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // 15k points on an ellipsoid-like surface, 1 mm apart, as after perception's voxel stage
    let pts: Vec<Point3<f32>> = (0..15000)
        .map(|_| {
            let u: [f32; 3] = [rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5];
            let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            Point3::new(0.04 * u[0] / n, 0.035 * u[1] / n, 0.03 * u[2] / n)
        })
        .collect();
    for k in [31, 51] {
        let t = Instant::now();
        let tree = PointIndex::new(&pts);
        let a: usize = pts.iter().map(|p| tree.knn(p, k).len()).sum();
        let t_tree = t.elapsed();
        let t = Instant::now();
        let b: usize = knn_batch(&pts, &pts, k).iter().map(|l| l.len()).sum();
        let t_grid = t.elapsed();
        // how often the grid certifies its answer
        let tree2 = PointIndex::new(&pts);
        let mut kth: Vec<f32> = pts.iter().step_by(200).map(|p| tree2.knn(p, k).last().unwrap().1.sqrt()).collect();
        kth.sort_by(f32::total_cmp);
        let cell = kth[kth.len() * 3 / 4] * 1.05;
        let g = robocook_graph::grid_index::GridIndex::new(&pts, cell).unwrap();
        let mut cand = robocook_graph::grid_index::Scratch::default();
        let mut best = f64::MAX;
        let mut ok = 0;
        for _ in 0..5 {
            let t = Instant::now();
            ok = pts.iter().filter(|p| g.knn(p, k, &mut cand).is_some()).count();
            best = best.min(t.elapsed().as_secs_f64());
        }
        let mut best_tree = f64::MAX;
        for _ in 0..5 {
            let t = Instant::now();
            let n: usize = pts.iter().map(|p| tree2.knn(p, k).len()).sum();
            assert_eq!(n, k * pts.len());
            best_tree = best_tree.min(t.elapsed().as_secs_f64());
        }
        println!(
            "k={k}, 1 thread, best of 5: grid {:.1} ms (certified {ok} of {}), k-d tree {:.1} ms",
            best * 1e3,
            pts.len(),
            best_tree * 1e3
        );
        println!(
            "k={k}: tree (1 thread) {:.1} ms, knn_batch ({} threads) {:.1} ms ({a} {b})",
            t_tree.as_secs_f64() * 1e3,
            rayon::current_num_threads(),
            t_grid.as_secs_f64() * 1e3
        );
    }
}
