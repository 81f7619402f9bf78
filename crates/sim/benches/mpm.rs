//! criterion benches of the dough solver: one substep of the Taichi peer's scene (10,000 particles in a
//! 0.2 x 0.2 x 0.12 block, 64^3 grid over the unit cube, a box pressing; generated here with its distribution, so the
//! bench needs no peer output) and of the real dough's block at 5 mm (5,280 particles, SI units) under a plate.
//! `cargo bench -p robocook-sim`; the side-by-side table with Taichi is `bench/mpm.sh`.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robocook_sim::{Grid, Material, Mpm, MpmParams, RigidBoundary, Table, dough};

fn peer_scene() -> Mpm {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let dx = 1.0 / 64.0;
    let lo = Vector3::new(0.4, 0.4, 3.0 * dx);
    let x: Vec<Vector3<f32>> = (0..10_000)
        .map(|_| lo + Vector3::new(0.2 * rng.random::<f32>(), 0.2 * rng.random::<f32>(), 0.12 * rng.random::<f32>()))
        .collect();
    let m = Material {
        name: "taichi-peer".into(),
        youngs_modulus: 5e3,
        poisson_ratio: 0.2,
        yield_stress: 50.0,
        density: 1.0,
        table_friction: 1.5,
        tool_friction: 0.9,
        description: String::new(),
    };
    let grid = Grid { origin: Vector3::zeros(), dx, size: [64; 3] };
    let params = MpmParams { dt: 1e-4, gravity: Vector3::new(0.0, 0.0, -30.0), contact_softness: 666.0 };
    let mut sim = Mpm::new(grid, params, m, x, 0.2 * 0.2 * 0.12 / 1e4).expect("scene");
    sim.table = Some(Table { height: 3.0 * dx, friction: None });
    let mut tool = RigidBoundary::cuboid(Vector3::new(0.06, 0.06, 0.05), Vector3::new(0.5, 0.5, lo.z + 0.174));
    tool.linear_velocity = Vector3::new(0.0, 0.0, -0.3);
    sim.bodies.push(tool);
    sim.run(300); // the tool in contact
    sim
}

fn real_scale() -> Mpm {
    let dx = 0.005;
    let (pts, vol) = dough::block(Vector3::new(0.36, -0.0875, 0.0), Vector3::new(0.42, -0.0325, 0.024), dx / 2.0, 1);
    let m = Material::builtin("dough").expect("shipped");
    let grid = Grid::covering(Vector3::new(0.29, -0.15, -0.01), Vector3::new(0.49, 0.03, 0.08), dx).expect("grid");
    let params = MpmParams::for_grid(&m, dx);
    let mut sim = Mpm::new(grid, params, m, pts, vol).expect("scene");
    sim.table = Some(Table { height: 0.0, friction: None });
    let mut plate = RigidBoundary::cuboid(Vector3::new(0.05, 0.05, 0.01), Vector3::new(0.39, -0.06, 0.035));
    plate.linear_velocity = Vector3::new(0.0, 0.0, -0.05);
    sim.bodies.push(plate);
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
