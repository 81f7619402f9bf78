//! criterion benches of robocook-graph on scenes shaped like the Python peers' (`../shared/bench/peers/`): 300 dough
//! particles on a 4 x 3.5 x 3 cm ellipsoid, two 100-particle finger plates, clouds of 300 and 2048 points for the
//! metrics. `cargo bench -p robocook-graph`; the side-by-side table with the peers is `bench/graph.sh`.
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robocook_graph::metrics::{chamfer, emd, normal_chamfer};
use robocook_graph::{GraphParams, Scene, radius_graph, radius_graph_batch};
use std::hint::black_box;

fn ellipsoid(rng: &mut ChaCha8Rng, n: usize, scale: [f32; 3]) -> Vec<Point3<f32>> {
    (0..n)
        .map(|_| {
            let u: [f32; 3] = [rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5];
            let norm = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt().max(1e-6);
            let j = 1.0 + 0.02 * (rng.random::<f32>() - 0.5);
            Point3::new(
                0.04 * scale[0] * u[0] / norm * j,
                0.035 * scale[1] * u[1] / norm * j,
                0.03 * scale[2] * u[2] / norm * j,
            )
        })
        .collect()
}

fn scene(seed: u64) -> (Vec<Point3<f32>>, Vec<Point3<f32>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cand = ellipsoid(&mut rng, 1200, [1.0; 3]);
    let idx = robocook_graph::fps::farthest_point_sampling(&cand, 300, 0).expect("points");
    let dough = idx.into_iter().map(|i| cand[i]).collect();
    let squeeze = 0.002 + 0.008 * rng.random::<f32>();
    let mut tool = Vec::with_capacity(200);
    for side in [-1.0f32, 1.0] {
        for i in 0..10 {
            for j in 0..10 {
                let (y, z) = (-0.03 + 0.06 * i as f32 / 9.0, -0.03 + 0.06 * j as f32 / 9.0);
                tool.push(Point3::new(side * (0.04 - squeeze), y, z));
            }
        }
    }
    (dough, tool)
}

fn bench_graph(c: &mut Criterion) {
    let scenes: Vec<_> = (0..64).map(scene).collect();
    let p = GraphParams { dough_radius_m: 0.0155, tool_radius_m: 0.0155, max_tool_neighbors: 4, self_loops: false };
    let (d0, t0) = &scenes[0];
    c.bench_function("radius_graph 300+200", |b| {
        b.iter(|| radius_graph(&Scene { dough: black_box(d0), tool: black_box(t0), floor: &[] }, &p).unwrap())
    });
    let batch: Vec<Scene<'_>> = scenes.iter().map(|(d, t)| Scene { dough: d, tool: t, floor: &[] }).collect();
    c.bench_function("radius_graph_batch 64 x (300+200)", |b| {
        b.iter(|| radius_graph_batch(black_box(&batch), &p).unwrap())
    });
    c.bench_function("fps 1200 -> 300", |b| {
        let cand = ellipsoid(&mut ChaCha8Rng::seed_from_u64(9), 1200, [1.0; 3]);
        b.iter(|| robocook_graph::fps::fps(black_box(&cand), 300, 0).unwrap())
    });
    c.bench_function("particle normals 300", |b| {
        b.iter(|| robocook_graph::normals::particle_normals(black_box(d0), 0.01, 8).unwrap())
    });
}

fn bench_metrics(c: &mut Criterion) {
    let mut g = c.benchmark_group("metrics");
    g.sample_size(20);
    for n in [300usize, 2048] {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + n as u64);
        let x = ellipsoid(&mut rng, n, [1.0; 3]);
        let y: Vec<_> = ellipsoid(&mut rng, n, [1.1, 1.1, 0.8])
            .into_iter()
            .map(|p| p + nalgebra::Vector3::new(0.003, 0.0, -0.003))
            .collect();
        g.bench_with_input(BenchmarkId::new("chamfer", n), &n, |b, _| {
            b.iter(|| chamfer(black_box(&x), black_box(&y)).unwrap())
        });
        if n > 1000 {
            g.sample_size(10);
        }
        g.bench_with_input(BenchmarkId::new("emd", n), &n, |b, _| {
            b.iter(|| emd(black_box(&x), black_box(&y)).unwrap())
        });
        if n == 300 {
            g.bench_with_input(BenchmarkId::new("normal_chamfer", n), &n, |b, _| {
                b.iter(|| normal_chamfer(black_box(&x), black_box(&y)).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_graph, bench_metrics);
criterion_main!(benches);
