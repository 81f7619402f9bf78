//! Runs the pipeline on the synthetic input of `shared/bench/peers/perception_open3d.py` (written with
//! `DUMP_INPUTS=DIR`) and prints one JSON line: per-stage medians over repeats and the Chamfer distance of the 300
//! particles to the true dough surface, scored as the peer scores itself.
//!
//! `cargo run --release -p robocook-perception --example bench_peer -- DIR [REPEATS]` (bench/perception.sh runs
//! it beside the peer).
use nalgebra::Point3;
use robocook_core::io::{npy_f32_from_bytes, read_npy_points};
use robocook_core::{PointCloud, TriMeshData};
use robocook_perception::{Perception, PerceptionParams, Reconstruction};
use std::collections::BTreeMap;
use std::path::Path;

fn load(dir: &Path, name: &str) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e} (run the peer with DUMP_INPUTS)"));
    npy_f32_from_bytes(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(args.get(1).map(String::as_str).unwrap_or("target/peer-inputs"));
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(7);
    let mut clouds = Vec::new();
    for v in 0..4 {
        let (_, p) = load(dir, &format!("perception_view{v}_points_cam.npy"));
        let (_, c) = load(dir, &format!("perception_view{v}_colors.npy"));
        let (_, t) = load(dir, &format!("perception_view{v}_world_from_cam.npy"));
        let m = [
            [t[0], t[1], t[2], t[3]],
            [t[4], t[5], t[6], t[7]],
            [t[8], t[9], t[10], t[11]],
            [t[12], t[13], t[14], t[15]],
        ];
        let pose = robocook_core::pose::pose_from_matrix(&m).expect("peer extrinsics are rigid");
        let pts = p.chunks_exact(3).map(|q| Point3::new(q[0], q[1], q[2])).collect();
        let cols = c.chunks_exact(3).map(|q| [q[0], q[1], q[2]]).collect();
        clouds.push((PointCloud::with_colors(pts, cols), pose));
    }
    let (_, tool) = load(dir, "perception_tool_cylinder_axis_xy_r_z0_z1.npy");
    let tool_mesh = TriMeshData::cylinder_z([tool[0], tool[1]], tool[2], tool[3], tool[4], 64);
    let truth = read_npy_points(&dir.join("perception_true_dough_surface.npy")).expect("true surface");
    // the peer's workspace: centred on the origin, its colour thresholds (hue < 80, s > 0.25, v > 0.3)
    let mut params = PerceptionParams { reconstruction: Reconstruction::Poisson, ..PerceptionParams::default() }
        .with_crop_centre(0.0, 0.0, 0.1);
    params.color.saturation_min = 0.25;
    params.color.value_min = 0.3;
    // Any parameter can be overridden for experiments: PARAMS='{"volume_samples": 30000}'
    if let Ok(j) = std::env::var("PARAMS") {
        let mut v = serde_json::to_value(&params).expect("params serialise");
        let patch: serde_json::Value = serde_json::from_str(&j).expect("PARAMS is JSON");
        for (k, x) in patch.as_object().expect("PARAMS is an object") {
            v[k] = x.clone();
        }
        params = serde_json::from_value(v).expect("PARAMS names known fields");
    }
    let mut stages: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
    let mut order: Vec<&'static str> = Vec::new();
    let mut totals = Vec::new();
    let mut last = None;
    for r in 0..=repeats {
        let mut per = Perception::new(params.clone()).expect("valid parameters");
        let t0 = std::time::Instant::now();
        let out = per
            .perceive_camera_clouds_with_tool_mesh(&clouds, None, Some(std::slice::from_ref(&tool_mesh)))
            .expect("perceives the synthetic scene");
        let wall = t0.elapsed().as_secs_f64();
        if r == 0 {
            order = out.timings.iter().map(|t| t.stage).collect();
            continue; // warm-up, as the peer
        }
        for t in &out.timings {
            stages.entry(t.stage).or_default().push(t.seconds);
        }
        totals.push(wall);
        last = Some(out);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let out = last.expect("at least one repeat");
    if std::env::var("STAGE_QUALITY").is_ok() {
        // where quality is lost: each intermediate set against the true surface (one way each, mm)
        use robocook_graph::metrics::one_way_mean_nearest as owm;
        let merged = robocook_perception::rgbd::fuse(&clouds);
        let roi =
            robocook_perception::rgbd::crop(&merged, Point3::from(params.crop_min), Point3::from(params.crop_max));
        let dough = robocook_perception::rgbd::segment_by_color(&roi, &params.color).expect("colours");
        let (vox, _) = robocook_core::mesh::voxel_downsample(&dough.points, params.voxel_m);
        let k = robocook_perception::outlier::density_adapted_neighbors(&vox, 50, params.voxel_m, 12);
        let obs = robocook_perception::outlier::remove_outliers_repeated(&vox, k, 1.5, 0.5, 20);
        let obs1 = robocook_perception::outlier::remove_outliers_repeated(&vox, k, 1.5, 0.5, 1);
        // the reconstruction itself: how far the true surface is from a dense sampling of the solid (its shrinkage)
        let c = robocook_core::point_cloud::centroid(&obs).expect("non-empty");
        let mut nrm = robocook_perception::normals::pca_normals(&obs, 30, &c);
        let zmin = obs.iter().map(|q| q.z).fold(f32::INFINITY, f32::min);
        let mut pts = obs.clone();
        pts.extend(obs.iter().map(|q| Point3::new(q.x, q.y, zmin)));
        nrm.extend(std::iter::repeat_n(-nalgebra::Vector3::z(), obs.len()));
        let sol = robocook_perception::poisson::poisson_reconstruct(&pts, &nrm, &params.poisson).expect("poisson");
        let solid = robocook_perception::alpha_shape::Solid::Field(sol.field);
        let (lo, hi) = robocook_core::point_cloud::bounds(&obs).expect("non-empty");
        let dense = robocook_perception::inside::sample_inside(&solid, lo, hi, 400_000, 0);
        let upper: Vec<Point3<f32>> = truth.iter().filter(|p| p.z > 0.02).cloned().collect();
        eprintln!("poisson solid      true(z>2cm)->dense inside samples {:.2} mm", 1e3 * owm(&upper, &dense));
        for (name, set) in
            [("voxel", &vox), ("outlier x1", &obs1), ("outlier repeated", &obs), ("particles", &out.particles)]
        {
            let zmin = set.iter().map(|p| p.z).fold(f32::MAX, f32::min);
            eprintln!(
                "{name:<18} n {:>6}  set->true {:.2} mm  true->set {:.2} mm  min z {:.1} mm",
                set.len(),
                1e3 * owm(set, &truth),
                1e3 * owm(&truth, set),
                1e3 * zmin
            );
        }
    }
    for t in &out.timings {
        eprintln!("{:<16} {:>8} points", t.stage, t.points_out);
    }
    let cd = robocook_graph::metrics::chamfer(&out.particles, &truth).expect("finite");
    robocook_core::io::write_npy_points(&dir.join("perception_ours_surface_300.npy"), &out.particles).expect("writes");
    let stage_json: Vec<String> =
        order.iter().map(|s| format!("\"{s}\": {:.6}", med(stages.get_mut(s).expect("stage timed")))).collect();
    println!(
        "{{\"bench\": \"perception_robocook_rs\", \"repeats\": {repeats}, \"unit\": \"s\", \"median_s\": {{{}}}, \"total_wall_median_s\": {:.6}, \"n_particles\": {}, \"chamfer_to_true_surface_m\": {:.5}, \"threads\": {}}}",
        stage_json.join(", "),
        med(&mut totals),
        out.particles.len(),
        cd,
        rayon::current_num_threads()
    );
}
