//! How close perception of the rendered block comes to its true surface, by camera size and sensor model (the
//! figures in the README): `cargo run --release -p robocook-sim --example camera_check`.
use nalgebra::Point3;
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::camera::{DepthSensor, Rig, View};
use robocook_sim::surface::dough_surface;
use robocook_sim::{Material, scene};

fn mean_nearest(a: &[Point3<f32>], b: &[Point3<f32>]) -> f32 {
    a.iter().map(|p| b.iter().map(|q| (p - q).norm_squared()).fold(f32::MAX, f32::min).sqrt()).sum::<f32>()
        / a.len() as f32
}

fn main() {
    let sim = scene::dough_block(Material::builtin("dough").expect("shipped"), 0.004, 0).expect("scene");
    let spacing = sim.particle_volume().cbrt();
    let view = View::of_dough(sim.positions(), spacing);
    let truth = dough_surface(sim.positions(), spacing);
    let samples: Vec<Point3<f32>> = truth.sample_surface(20_000, 0).into_iter().map(|(p, _, _)| p).collect();
    let idx = robocook_graph::fps::fps(&samples, 300, 0).expect("fps");
    let s300: Vec<Point3<f32>> = idx.iter().map(|&i| samples[i]).collect();
    println!(
        "300 points of the truth itself: {:.4} + {:.4} m",
        mean_nearest(&s300, &samples),
        mean_nearest(&samples, &s300)
    );
    for (w, h, name, sensor) in [
        (640, 360, "ideal", DepthSensor::ideal()),
        (640, 360, "d415", DepthSensor::d415(1)),
        (1280, 720, "d415", DepthSensor::d415(1)),
    ] {
        let rig = Rig::corners(w, h);
        let t = std::time::Instant::now();
        let frame = rig.render(&view, &sensor, 0.0, 0, None);
        let render = t.elapsed().as_secs_f64();
        let out =
            Perception::new(PerceptionParams::default()).expect("defaults").perceive_frame(&frame).expect("perceived");
        let low = out.particles.iter().map(|p| p.z).fold(f32::MAX, f32::min);
        println!(
            "{w}x{h} {name}: rendered in {:.1} ms; particles to the true surface {:.4} m, the surface to them {:.4} m; lowest particle z {low:.4}",
            render * 1e3,
            mean_nearest(&out.particles, &samples),
            mean_nearest(&samples, &out.particles)
        );
    }
}
