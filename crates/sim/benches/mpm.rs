//! criterion benches of the dough solver: one substep of the Taichi peer's scene (10,000 particles in a
//! 0.2 x 0.2 x 0.12 block, 64^3 grid over the unit cube, a box pressing; generated here with its distribution, so the
//! bench needs no peer output) and of the real dough's block at 5 mm (5,280 particles, SI units) under a plate.
//! `cargo bench -p robocook-sim`; the side-by-side table with Taichi is `bench/mpm.sh`.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robocook_sim::{Material, Mpm, scene};

fn peer_scene() -> Mpm {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let dx = 1.0 / 64.0;
    let lo = Vector3::new(0.4, 0.4, 3.0 * dx);
    let x: Vec<Vector3<f32>> = (0..10_000)
        .map(|_| lo + Vector3::new(0.2 * rng.random::<f32>(), 0.2 * rng.random::<f32>(), 0.12 * rng.random::<f32>()))
        .collect();
    let mut sim = scene::taichi_peer(x).expect("scene");
    sim.run(300); // the tool in contact
    sim
}

fn real_scale() -> Mpm {
    let mut sim = scene::dough_block(Material::builtin("dough").expect("shipped"), 0.005, 1).expect("scene");
    sim.bodies.push(scene::press_plate(0.002, 0.05));
    sim.run(100);
    sim
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mpm substep");
    g.sample_size(20);
    let mut sim = peer_scene();
    g.bench_function("peer scene, 10k particles, 64^3", |b| b.iter(|| sim.substep()));
    let mut sim = real_scale();
    g.bench_function("real dough block, 5 mm, 5280 particles", |b| b.iter(|| sim.substep()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
