//! The cameras against perception: the simulated dough seen by the four corner cameras, perceived by the real
//! pipeline, lands on the dough's true surface.
use nalgebra::{Point3, Vector3};
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::camera::{DepthSensor, Rig, View};
use robocook_sim::surface::dough_surface;
use robocook_sim::{Material, scene};

/// Mean nearest distance from each point of `a` to `b` (brute force: the clouds are small).
fn mean_nearest(a: &[Point3<f32>], b: &[Point3<f32>]) -> f32 {
    a.iter().map(|p| b.iter().map(|q| (p - q).norm_squared()).fold(f32::MAX, f32::min).sqrt()).sum::<f32>()
        / a.len() as f32
}

#[test]
fn perception_of_the_rendered_block_lands_on_its_true_surface() {
    let sim = scene::dough_block(Material::builtin("dough").unwrap(), 0.004, 0).unwrap();
    let spacing = 0.002;
    let view = View::of_dough(sim.positions(), spacing);
    let frame = Rig::corners(640, 360).render(&view, &DepthSensor::d415(1), 0.0, 0, None);
    assert_eq!(frame.views.len(), 4);
    for v in &frame.views {
        let seen = v.depth_mm.iter().filter(|&&d| d > 0).count();
        assert!(seen > 640 * 360 / 2, "{}: {seen} pixels with depth", v.name);
    }
    let mut p = Perception::new(PerceptionParams::default()).unwrap();
    let out = p.perceive_frame(&frame).unwrap();
    assert_eq!(out.particles.len(), 300);
    // the true surface, sampled densely, minus its bottom face (on the table: no camera sees it, nor does the
    // original's 300 particles sample it as a surface of its own)
    let truth = dough_surface(sim.positions(), spacing);
    let samples: Vec<Point3<f32>> = truth.sample_surface(20_000, 0).into_iter().map(|(p, _, _)| p).collect();
    let (to_truth, from_truth) = (mean_nearest(&out.particles, &samples), mean_nearest(&samples, &out.particles));
    // the bound of perception's real-data check (issue 2): as far as two runs of the original pipeline on one frame
    assert!(to_truth + from_truth <= 0.008, "Chamfer to the true surface {to_truth} + {from_truth} m");
    let hi = sim.positions().iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
    let top = out.particles.iter().map(|p| p.z).fold(f32::MIN, f32::max);
    assert!((top - hi.z).abs() < 0.003, "perceived top {top} vs the block's {}", hi.z);
}
