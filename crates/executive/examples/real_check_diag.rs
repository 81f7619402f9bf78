//! Diagnosis of the real-data check: what the simulated dough costs before any action (the start's dense points
//! filled into MPM particles and their true surface sampled, held against the start's own capture), and where the
//! prediction's mean lies against the real points'. `cargo run --release -p robocook-executive --example
//! real_check_diag [MATERIAL] [DX]`.
use nalgebra::{Point3, Vector3};
use robocook_executive::real_check::{SimPredictor, load, score, surface_particles, transitions};
use robocook_perception::PerceptionParams;
use robocook_sim::Material;

fn mean(p: &[Point3<f32>]) -> Vector3<f32> {
    p.iter().map(|p| p.coords).sum::<Vector3<f32>>() / p.len() as f32
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let material = Material::named_or_file(args.get(1).map(String::as_str).unwrap_or("dough")).unwrap();
    let dx: f32 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.004);
    let root = robocook_core::data::real_data_dir();
    let transitions = load(&root, &transitions(&root, None).unwrap(), &PerceptionParams::default()).unwrap();
    let sim = SimPredictor { material: material.clone(), dx, seed: 0, cell: Default::default() };
    for t in &transitions {
        let cloud: Vec<Vector3<f32>> = t.start_dense.iter().map(|p| p.coords).collect();
        let dough = robocook_sim::scene::dough_from_cloud(material.clone(), dx, 0, &cloud).unwrap();
        let still = surface_particles(dough.positions(), 300, 0).unwrap();
        let pp = PerceptionParams::default();
        let alpha = |pts: &[Point3<f32>]| -> Vec<Point3<f32>> {
            let (mesh, _) =
                robocook_perception::alpha_shape::alpha_shape(pts, pp.surface_alpha_m, pp.surface_cells_per_alpha)
                    .unwrap();
            robocook_perception::surface::poisson_disk_on_mesh(&mesh, 300, pp.poisson_disk_init_factor, 0)
                .into_iter()
                .map(|x| x.0)
                .collect()
        };
        let mpm_pts: Vec<Point3<f32>> = dough.positions().iter().map(|p| Point3::from(*p)).collect();
        println!(
            "{}: real-before vs alpha(start dense) {:.2} mm, vs alpha(filled particles) {:.2} mm",
            t.name,
            score(&t.real_before, &alpha(&t.start_dense)) * 1e3,
            score(&t.real_before, &alpha(&mpm_pts)) * 1e3
        );
        let mut settled = dough;
        let pz = |d: &robocook_sim::Mpm| {
            let mut z: Vec<f32> = d.positions().iter().map(|p| p.z).collect();
            z.sort_by(f32::total_cmp);
            (z[z.len() * 99 / 100], z[0])
        };
        let z0 = pz(&settled);
        for _ in 0..1500 {
            settled.substep();
        }
        let z1 = pz(&settled);
        let vmax = settled.velocities().iter().map(|v| v.norm()).fold(0.0f32, f32::max);
        println!(
            "{}: particles' top (99%) and lowest {z0:?} -> {z1:?} after 1500 substeps ({:.2} s), vmax {vmax:.4}",
            t.name,
            1500.0 * settled.params.dt
        );
        let predicted = sim.predict(t).unwrap();
        let top = |p: &[Point3<f32>]| {
            let mut z: Vec<f32> = p.iter().map(|p| p.z).collect();
            z.sort_by(f32::total_cmp);
            z[z.len() * 9 / 10]
        };
        println!(
            "{}: before the action: real-before vs start surface {:.2} mm, vs the filled dough's surface {:.2} mm | \
             after: sim {:.2} mm, no change {:.2} mm | xy mean real {:?} sim {:?} start {:?} | top (90%) real {:.4} sim {:.4} start {:.4}",
            t.name,
            score(&t.real_before, &t.start_surface) * 1e3,
            score(&t.real_before, &still) * 1e3,
            score(&t.real, &predicted) * 1e3,
            score(&t.real, &t.start_surface) * 1e3,
            (mean(&t.real).xy() * 1e3).map(|v| (v * 10.0).round() / 10.0),
            (mean(&predicted).xy() * 1e3).map(|v| (v * 10.0).round() / 10.0),
            (mean(&t.start_surface).xy() * 1e3).map(|v| (v * 10.0).round() / 10.0),
            top(&t.real),
            top(&predicted),
            top(&t.start_surface),
        );
    }
}
