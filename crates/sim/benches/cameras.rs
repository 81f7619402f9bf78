//! criterion benches of the cameras: the four corner cameras at 640 x 360 with the D415 sensor model over the real
//! dough's block (dx 4 mm, 9,720 particles) under the press plate; the dough's true surface on its own; and a whole
//! frame (surface, then the four cameras). `cargo bench -p robocook-sim --bench cameras`.
use criterion::{Criterion, criterion_group, criterion_main};
use robocook_sim::camera::{DepthSensor, Rig, View};
use robocook_sim::surface::dough_surface;
use robocook_sim::{Material, scene};

fn bench(c: &mut Criterion) {
    let mut sim = scene::dough_block(Material::builtin("dough").expect("shipped"), 0.004, 0).expect("scene");
    sim.bodies.push(scene::press_plate(0.01, 0.05));
    let rig = Rig::corners(640, 360);
    let sensor = DepthSensor::d415(0);
    let view = View::of_sim(&sim);
    let mut g = c.benchmark_group("cameras");
    g.sample_size(20);
    g.bench_function("true surface, 9720 particles", |b| {
        b.iter(|| dough_surface(sim.positions(), sim.particle_volume().cbrt()))
    });
    g.bench_function("render 4 cameras 640x360", |b| b.iter(|| rig.render(&view, &sensor, 0.0, 0, None)));
    g.bench_function("frame: surface + 4 cameras 640x360", |b| {
        b.iter(|| rig.render(&View::of_sim(&sim), &sensor, 0.0, 0, None))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
