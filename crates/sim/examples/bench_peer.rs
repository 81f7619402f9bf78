//! The Taichi MPM peer's scene (`../shared/bench/peers/mpm_taichi.py`) on robocook-sim: 10,000 particles (the peer's
//! own, from its DUMP_INPUTS), a 64^3 grid over the unit cube, E = 5e3, nu = 0.2, yield stress 50, density 1,
//! gravity 30, dt = 1e-4, a 0.12 x 0.12 x 0.1 box pressing down at 0.3 units/s, floor friction 1.5, tool friction 0.9.
//! `cargo run --release -p robocook-sim --example bench_peer -- DIR [REPEATS] [CHUNK]`; prints one JSON line: the
//! median time per substep over REPEATS chunks of CHUNK substeps (after a warm-up chunk), and the peer's sanity
//! figures, computed the same way after as many substeps as the peer runs.
use nalgebra::Vector3;
use robocook_sim::scene;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("usage: bench_peer DIR [REPEATS] [CHUNK]"));
    let repeats: usize = args.next().map_or(7, |s| s.parse().expect("REPEATS is a number"));
    let chunk: usize = args.next().map_or(200, |s| s.parse().expect("CHUNK is a number"));
    let path = dir.join("mpm_particles_10000x3.npy");
    let bytes =
        std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e} (run the peer with DUMP_INPUTS)", path.display()));
    let flat: Vec<f64> = npyz::NpyFile::new(&bytes[..]).expect("npy").into_vec().expect("f64 (N, 3)");
    let x0: Vec<Vector3<f32>> = flat.chunks(3).map(|c| Vector3::new(c[0] as f32, c[1] as f32, c[2] as f32)).collect();
    let n = x0.len();
    let dx = 1.0 / 64.0;
    let half = Vector3::from(scene::TAICHI_TOOL_HALF);
    let mut sim = scene::taichi_peer(x0.clone()).expect("the peer's scene");
    let t = Instant::now();
    sim.substep();
    let first = t.elapsed().as_secs_f64();
    sim.run(chunk / 4);
    let mut per: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            sim.run(chunk);
            t.elapsed().as_secs_f64() / chunk as f64
        })
        .collect();
    per.sort_by(f64::total_cmp);
    let med = per[per.len() / 2];
    sim.run(50); // the peer runs 50 more substeps for its kernel breakdown: compare the states at the same time
    let xs = sim.positions();
    let tp = sim.bodies[0].pose.translation;
    let tp = Vector3::new(tp.x, tp.y, tp.z);
    let sdf = |p: &Vector3<f32>| sim.bodies[0].signed_distance(*p).0;
    let under = |p: &Vector3<f32>| (p.x - tp.x).abs() < 0.04 && (p.y - tp.y).abs() < 0.04;
    let top0 = x0.iter().filter(|p| under(p)).map(|p| p.z).fold(f32::MIN, f32::max);
    let top1 = xs.iter().filter(|p| under(p)).map(|p| p.z).fold(f32::MIN, f32::max);
    let ext = |v: &[Vector3<f32>]| {
        v.iter().map(|p| p.x).fold(f32::MIN, f32::max) - v.iter().map(|p| p.x).fold(f32::MAX, f32::min)
    };
    let pen = xs.iter().map(|p| -sdf(p)).fold(0.0f32, f32::max) / dx;
    let j: Vec<f32> = sim.deformation().iter().map(|f| f.determinant()).collect();
    let j_mean = j.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    println!(
        "{{\"bench\": \"robocook-sim\", \"threads\": {}, \"per_substep_ms\": {:.4}, \"min_per_substep_ms\": {:.4}, \"first_substep_ms\": {:.3}, \"sanity\": {{\"substeps_run\": {}, \"any_nan\": {}, \"min_z_over_floor\": {:.5}, \"tool_bottom_z\": {:.5}, \"max_penetration_into_tool_dx\": {:.3}, \"top_z_under_tool_centre_initial\": {:.5}, \"top_z_under_tool_centre_final\": {:.5}, \"xy_extent_initial\": {:.4}, \"xy_extent_final\": {:.4}, \"J_min_mean_max\": [{:.4}, {:.4}, {:.4}], \"volume_ratio\": {:.4}}}}}",
        rayon::current_num_threads(),
        med * 1e3,
        per[0] * 1e3,
        first * 1e3,
        1 + chunk / 4 + repeats * chunk + 50,
        xs.iter().any(|p| p.iter().any(|c| c.is_nan())),
        xs.iter().map(|p| p.z).fold(f32::MAX, f32::min) - 3.0 * dx,
        tp.z - half.z,
        pen,
        top0,
        top1,
        ext(&x0),
        ext(xs),
        j.iter().cloned().fold(f32::MAX, f32::min),
        j_mean,
        j.iter().cloned().fold(f32::MIN, f32::max),
        sim.volume() / (0.2 * 0.2 * 0.12),
    );
}
