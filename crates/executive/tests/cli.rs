//! The `robocook` binary as a user runs it.
use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{stderr_lines, wait_for};

fn real(stage: &str) -> PathBuf {
    robocook_core::data::real_data_dir().join(stage)
}

fn robocook(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_robocook")).args(args).output().expect("the binary runs")
}

#[test]
fn perceive_writes_particles_and_json_timings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.npy");
    let png = dir.path().join("p.png");
    let stage = real("dumpling/003_press_square");
    let o = robocook(&[
        "perceive",
        stage.join("raw_4096_rgb.ply").to_str().unwrap(),
        "--tool",
        "press_square",
        "--reference",
        stage.join("surface_300.npy").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(j["particles"], 300);
    assert_eq!(j["reconstruction"], "alpha");
    assert!(j["emd_m"].as_f64().unwrap() <= 0.0055);
    let stages: Vec<&str> = j["stages"].as_array().unwrap().iter().map(|s| s["stage"].as_str().unwrap()).collect();
    assert!(stages.contains(&"alpha_recon") && stages.contains(&"surface"), "{stages:?}");
    let p = robocook_core::io::read_npy_points(&out).unwrap();
    assert_eq!(p.len(), 300);
    assert!(robocook_core::io::read_npy_points(&dir.path().join("p_normals.npy")).unwrap().len() == 300);
    assert!(image::open(&png).unwrap().width() > 0);
}

#[test]
fn bad_input_fails_with_a_message() {
    let o = robocook(&["perceive", "/nonexistent/cloud.ply"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/cloud.ply"));
    let stage = real("dumpling/000");
    let ply = stage.join("raw_4096_rgb.ply");
    let o = robocook(&["perceive", ply.to_str().unwrap(), "--ee-pose", "0.4,-0.1,0.3,1,0,0,0"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--ee-pose needs --tool"));
    let o = robocook(&["perceive", ply.to_str().unwrap(), "--tool", "spoon"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown tool"));
    let o = robocook(&["perceive", stage.join("surface_300.npy").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected a frame directory or a .ply cloud"));
}

#[test]
fn a_posed_tool_is_cut_from_the_dough() {
    // the press pressed 5 mm into the real dough of dumpling/000 (tool z down, tip at z = 0.03 above (0.42, -0.055))
    let stage = real("dumpling/000");
    let spec = robocook_core::tool::tool_spec(robocook_core::ToolKind::PressSquare);
    let world_from_tool =
        robocook_core::pose::tool_pose_with_tip_at(nalgebra::Vector3::new(0.42, -0.055, 0.03), spec.tip_z_m, 0.0);
    let ee = world_from_tool * robocook_core::tool::ee_from_tool().inverse();
    let pose: Vec<String> = robocook_core::pose::pose_to_xyz_quat(&ee).iter().map(|v| format!("{v}")).collect();
    let o = robocook(&[
        "perceive",
        stage.join("raw_4096_rgb.ply").to_str().unwrap(),
        "--tool",
        "press_square",
        "--ee-pose",
        &pose.join(","),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["stages"].as_array().unwrap().iter().any(|s| s["stage"] == "tool_remove"));
    let o = robocook(&[
        "perceive",
        stage.join("raw_4096_rgb.ply").to_str().unwrap(),
        "--tool",
        "press_square",
        "--ee-pose",
        "1,2,3",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected 7 numbers"));
}

#[test]
fn sim_press_and_pinch_shape_the_block_and_draw_it() {
    let dir = tempfile::tempdir().unwrap();
    let (png, npy) = (dir.path().join("press.png"), dir.path().join("after.npy"));
    let args = ["sim", "press", "--dx", "0.008", "--depth", "0.4", "--json", "--png", png.to_str().unwrap()];
    let out = robocook(&[&args[..], &["--out", npy.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let (h0, h1) = (v["height_m"][0].as_f64().unwrap(), v["height_m"][1].as_f64().unwrap());
    assert!(h1 < 0.65 * h0, "height {h0} -> {h1}");
    assert!(v["extent_x_m"][1].as_f64().unwrap() > v["extent_x_m"][0].as_f64().unwrap());
    assert!((v["volume_ratio"].as_f64().unwrap() - 1.0).abs() < 0.05, "{v}");
    assert!(image::open(&png).unwrap().width() > 0);
    let pts = robocook_core::io::read_npy_points(&npy).unwrap();
    assert_eq!(pts.len() as u64, v["particles"].as_u64().unwrap());
    // the cameras' frames of the pressed dough, perceived by `robocook perceive`: a flat cake, the true surface
    let frames = dir.path().join("frames");
    let out =
        robocook(&["sim", "press", "--dx", "0.008", "--depth", "0.4", "--json", "--frames", frames.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["render_s"].as_array().unwrap().len(), 2);
    let perceived = dir.path().join("perceived.npy");
    let after = frames.join("after");
    let out = robocook(&["perceive", after.to_str().unwrap(), "--out", perceived.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let pts = robocook_core::io::read_npy_points(&perceived).unwrap();
    let truth = robocook_core::io::read_npy_points(&after.join("truth_surface.npy")).unwrap();
    assert_eq!(pts.len(), 300);
    let top = |p: &[nalgebra::Point3<f32>]| p.iter().map(|p| p.z).fold(f32::MIN, f32::max);
    assert!((top(&pts) - top(&truth)).abs() < 0.003, "perceived top {} vs true {}", top(&pts), top(&truth));
    assert!(top(&pts) < h0 as f32 - 0.005, "the perceived dough is pressed: top {} from {h0}", top(&pts));
    let pinch = dir.path().join("pinch.png");
    let out = robocook(&["sim", "pinch", "--dx", "0.008", "--json", "--png", pinch.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert!((v["volume_ratio"].as_f64().unwrap() - 1.0).abs() < 0.05, "{v}");
    assert!(image::open(&pinch).unwrap().width() > 0);
    // bad input: a clear message, not a panic
    let bad_inputs = [
        &["sim", "press", "--depth", "2"][..],
        &["sim", "pinch", "--material", "cheese"][..],
        &["sim", "roll", "--speed", "-1"][..],
        &["sim", "roll", "--material-file", "/nonexistent.toml"][..],
        &["sim", "press", "--camera-size", "640"][..],
        &["sim", "press", "--camera-size", "0x0"][..],
    ];
    for bad in bad_inputs {
        let out = robocook(bad);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error:") && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn sim_act_fetches_presses_and_returns_the_tool() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("act");
    let args = ["sim", "act", "press_square", "--params", "0,0,0.012", "--dx", "0.008", "--camera-size", "160x90"];
    let out = robocook(&[&args[..], &["--json", "--frames", frames.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let (h0, h1) = (v["top_under_tool_m"][0].as_f64().unwrap(), v["top_under_tool_m"][1].as_f64().unwrap());
    assert!(h1 < h0 - 0.005, "top under the press {h0} -> {h1}");
    assert_eq!(v["tool_back_on_rack"], serde_json::json!(true));
    assert_eq!(v["keyframes"], serde_json::json!(15));
    for stage in ["before", "during", "after"] {
        let f = robocook_core::frame::read_frame(&frames.join(stage)).unwrap();
        assert_eq!(f.views.len(), 4);
        assert!(image::open(frames.join(stage).join("cameras.png")).is_ok());
    }
    let during = robocook_core::frame::read_frame(&frames.join("during")).unwrap();
    assert_eq!(during.robot.unwrap().tool, Some(robocook_core::ToolKind::PressSquare));
    let bytes = std::fs::read(frames.join("keyframes.npy")).unwrap();
    let (shape, _) = robocook_core::io::npy_f32_from_bytes(&bytes).unwrap();
    assert_eq!((shape[0], shape[2]), (15, 3));
    for bad in [
        &["sim", "act", "knife", "--params", "0,0"][..],
        &["sim", "act", "press_square", "--params", "0,0,0.5"][..],
        &["sim", "act", "press_square", "--params", "0,0"][..],
        &["sim", "act", "press_square", "--params", "0,x,0.01"][..],
        &["sim", "act", "pusher", "--params", "0,0"][..],
        &["sim", "act", "spatula_small", "--params", "0,0.25"][..],
        &["sim", "act", "hook", "--params", "0.1"][..],
    ] {
        let out = robocook(bad);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error:") && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn run_letter_r_replays_the_real_actions_and_brings_the_dough_nearer_its_target() {
    // 6 mm cells: the rod fingers need 3 cells across (see the sim's cell tests); 320x180 cameras
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("r.mcap");
    let out = robocook(&[
        "run",
        "letter",
        "R",
        "--data",
        real("").to_str().unwrap(),
        "--dx",
        "0.006",
        "--camera-size",
        "320x180",
        "--record",
        mcap.to_str().unwrap(),
        "--png",
        dir.path().join("stages").to_str().unwrap(),
        "--out",
        dir.path().join("final.npy").to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["end"], "done");
    // --out: the final perceived dough, the one the report scores
    let last = robocook_core::io::read_npy_points(&dir.path().join("final.npy")).unwrap();
    assert_eq!(last.len(), 300);
    let target = robocook_core::io::read_npy_points(&real("letters/R/target/target_300.npy")).unwrap();
    let cd = robocook_graph::metrics::chamfer(&last, &target).unwrap();
    assert!((cd - v["final_to_target"]["chamfer_m"].as_f64().unwrap()).abs() < 1e-6);
    assert!(v["final_to_target"]["normal_chamfer"].as_f64().unwrap() > 0.0);
    // a picture of the dough before and after each of the two actions
    for k in 0..3 {
        let png = image::open(dir.path().join(format!("stages/stage_{k:02}.png"))).expect("a stage picture");
        assert_eq!((png.width(), png.height()), (960, 480));
    }
    assert!(!dir.path().join("stages/stage_03.png").exists());
    assert_eq!(v["actions"], 2);
    assert_eq!(v["tools_on_rack"], true);
    let (cd0, cd1) =
        (v["initial_to_target"]["chamfer_m"].as_f64().unwrap(), v["final_to_target"]["chamfer_m"].as_f64().unwrap());
    assert!(cd1 < cd0 - 0.001, "Chamfer to the target {cd0} -> {cd1}");
    let names: Vec<&str> = v["transitions"].as_array().unwrap().iter().map(|t| t["to"].as_str().unwrap()).collect();
    assert_eq!(names.iter().filter(|n| **n == "fetching_tool").count(), 2);
    assert_eq!(names.last(), Some(&"done"));
    // the recording holds the same run
    let out = robocook(&["inspect", mcap.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["end"], "done");
    assert_eq!(r["cut_short"], serde_json::Value::Null);
    assert_eq!(r["transitions"].as_array().unwrap().len(), names.len());
    assert_eq!(r["actions"].as_array().unwrap().len(), 2);
    assert_eq!(r["last_particles"], 300);
    // the cameras' frames perception read: colour and depth per camera, three frames
    for cam in 0..4 {
        for kind in ["color", "depth", "calibration"] {
            assert_eq!(r["messages"][format!("/camera/cam{cam}/{kind}")], 3, "cam{cam} {kind}");
        }
    }
    assert!(!robocook(&["inspect", "/nonexistent.mcap"]).status.success());
    // a letter without a recording, and a missing data folder: clear errors
    for bad in [&["run", "letter", "Z"][..], &["run", "letter", "R", "--data", "/nonexistent"][..]] {
        let out = robocook(bad);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error:") && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn run_shape_refuses_a_bad_target_or_initial_dough_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.npy");
    robocook_core::io::write_npy_points(&short, &vec![nalgebra::Point3::new(0.4, -0.1, 0.01); 200]).unwrap();
    let mut nan = vec![nalgebra::Point3::new(0.4, -0.1, 0.01); 300];
    nan[17].y = f32::NAN;
    let bad = dir.path().join("nan.npy");
    robocook_core::io::write_npy_points(&bad, &nan).unwrap();
    let target = real("letters/R/target/target_300.npy");
    for (args, want) in [
        (vec!["--target", short.to_str().unwrap()], "200 points, a target has 300"),
        (vec!["--target", bad.to_str().unwrap()], "point 17 is not finite"),
        (vec!["--target", "/nonexistent/t.npy"], "/nonexistent/t.npy"),
        (vec!["--initial", "/nonexistent/d.npy", "--target", target.to_str().unwrap()], "no such file"),
    ] {
        let out = robocook(&[&["run", "shape"][..], &args].concat());
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want) && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_killed_cell_is_reported_promptly_and_the_next_run_needs_no_clean_up() {
    use std::process::Stdio;
    let prefix = format!("robocook-kill-{}", std::process::id());
    let data = real("");
    let data = data.to_str().unwrap();
    let small = ["--dx", "0.006", "--camera-size", "320x180"];
    let serve = || {
        Command::new(env!("CARGO_BIN_EXE_robocook"))
            .args(["cell", "serve", "--letter", "R", "--data", data, "--ipc-prefix", &prefix])
            .args(small)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let execute = |mcap: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_robocook"))
            .args(["run", "letter", "R", "--data", data, "--cell", "ipc", "--ipc-prefix", &prefix])
            .args(["--record", mcap.to_str().unwrap()])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let dir = tempfile::tempdir().unwrap();
    let mut seen = Vec::new();

    let mut cell = serve();
    let cell_err = stderr_lines(&mut cell);
    wait_for(&cell_err, "serving", &mut seen);
    let mcap = dir.path().join("killed.mcap");
    let mut exec = execute(&mcap);
    let exec_err = stderr_lines(&mut exec);
    // killed in the middle of the first action
    wait_for(&exec_err, "-> acting", &mut seen);
    std::thread::sleep(std::time::Duration::from_millis(300));
    cell.kill().unwrap();
    let t = std::time::Instant::now();
    let status = exec.wait().unwrap();
    let noticed = t.elapsed();
    cell.wait().unwrap();
    let rest: Vec<String> = exec_err.try_iter().collect();
    assert!(!status.success());
    let text = rest.join("\n");
    assert!(text.contains("the cell's process is gone") && !text.contains("panicked"), "{text}");
    // the contract says within 1 s (the client looks every 100 ms); slack for a busy test machine
    assert!(noticed < std::time::Duration::from_secs(3), "noticed after {noticed:?}");
    // the recording up to the failure reads
    let out = robocook(&["inspect", mcap.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["end"], "failed");
    assert!(r["transitions"].as_array().unwrap().len() >= 4);

    // a new cell on the same names and a new run: no manual clean-up of the dead cell's shared memory
    let mut cell = serve();
    let cell_err = stderr_lines(&mut cell);
    wait_for(&cell_err, "serving", &mut seen);
    let mut exec = execute(&dir.path().join("second.mcap"));
    let exec_err = stderr_lines(&mut exec);
    wait_for(&exec_err, "-> acting", &mut seen);
    exec.kill().unwrap();
    exec.wait().unwrap();
    cell.kill().unwrap();
    cell.wait().unwrap();
}

#[test]
fn real_check_carries_the_actions_out_as_its_cell_config_says() {
    // the press of R2 at 8 mm cells, the table holding its plane or not (`[table] holds_plane`)
    let dir = tempfile::tempdir().unwrap();
    let check = |config: &str| {
        let path = dir.path().join("cell.toml");
        std::fs::write(&path, config).unwrap();
        let out = robocook(&[
            "real-check",
            "--only",
            "R2",
            "--dx",
            "0.008",
            "--cell-config",
            path.to_str().unwrap(),
            "--json",
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["rows"][0]["predictor_m"].as_f64().unwrap()
    };
    let (free, held) = (check("[table]\nholds_plane = false\n"), check("[table]\nholds_plane = true\n"));
    assert!(free.is_finite() && held.is_finite() && free != held, "{free} against {held}");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[table]\nholds_plain = true\n").unwrap();
    let out = robocook(&["real-check", "--only", "R2", "--cell-config", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("holds_plain") && !err.contains("panicked"), "{err}");
}

#[test]
fn sim_perturb_folds_the_dough_and_bad_kinds_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("fold.png");
    let out =
        robocook(&["sim", "perturb", "fold", "--dx", "0.008", "--seed", "3", "--json", "--png", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["particles"][0], v["particles"][1], "a fold keeps every particle");
    let (top0, top1) = (v["top_m"][0].as_f64().unwrap(), v["top_m"][1].as_f64().unwrap());
    assert!(top1 > 1.6 * top0, "top {top0} -> {top1}");
    assert!(png.is_file());
    for bad in [
        &["sim", "perturb", "squash"][..],
        &["sim", "perturb", "fold", "--material", "cheese"][..],
        &["real-check", "--only", "R9"][..],
        &["run", "letter", "R", "--perturb", "0:fold"][..],
        &["run", "letter", "R", "--perturb", "1:squash"][..],
        &["run", "letter", "R", "--cell", "ipc", "--perturb", "1:fold"][..],
        &["real-check", "--dx", "0.5"][..],
        &["real-check", "--letters", "Z"][..],
        &["identify", "--probes", "0"][..],
        &["identify", "--material", "cheese"][..],
        &["identify", "--fit-dx", "0.5"][..],
        &["identify", "--evaluations", "3"][..],
        &["identify", "--out", "/nonexistent/dir/m.toml"][..],
        &["sim", "perturb", "fold", "--cell-config", "/nonexistent.toml"][..],
    ] {
        let out = robocook(bad);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error:") && !err.contains("panicked"), "{err}");
    }
    // the letter that is not there is named, with those that are
    let out = robocook(&["real-check", "--letters", "Z"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no letter 'Z'") && err.contains("there: O, R"), "{err}");
    // a cell configuration's unknown key is named
    let config = dir.path().join("cell.toml");
    std::fs::write(&config, "[motion]\ntravel_sped = 0.3\n").unwrap();
    let out = robocook(&["sim", "perturb", "fold", "--cell-config", config.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("travel_sped"), "{err}");
}

#[test]
fn run_dumpling_over_ipc_goes_through_the_nine_stages_and_returns_every_tool() {
    use std::process::Stdio;
    // the cell in a process of its own; 6 mm cells (the mold's floor is a cell thick) and 320x180 cameras keep it
    // to a few minutes
    let prefix = format!("robocook-dumpling-{}", std::process::id());
    let small = ["--dx", "0.006", "--camera-size", "320x180"];
    let mut cell = Command::new(env!("CARGO_BIN_EXE_robocook"))
        .args(["cell", "serve", "--dumpling", "--ipc-prefix", &prefix])
        .args(small)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let cell_err = stderr_lines(&mut cell);
    let mut seen = Vec::new();
    wait_for(&cell_err, "serving", &mut seen);
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("dumpling.mcap");
    let out = robocook(&[
        "run",
        "dumpling",
        "--cell",
        "ipc",
        "--ipc-prefix",
        &prefix,
        "--record",
        mcap.to_str().unwrap(),
        "--json",
    ]);
    cell.kill().unwrap();
    cell.wait().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("no JSON report ({e}): {stderr}"));
    assert_eq!(v["end"], "done", "{stderr}");
    assert_eq!(v["cell"], "ipc");
    assert_eq!(v["tools_on_rack"], true);
    // the success check's figures are measured whatever its verdict (the exit status follows the verdict)
    let s = &v["success"];
    assert!(s["skin_height_m"].as_f64().is_some_and(|h| h > 0.0 && h < 0.03), "{s}");
    assert!(s["skin_particles_top_95_m"].as_f64().is_some_and(|h| h > 0.0 && h < 0.03), "{s}");
    assert!(
        s["skin_width_m"].as_array().is_some_and(|w| w.len() == 2 && w.iter().all(|w| w.as_f64() > Some(0.0))),
        "{s}"
    );
    assert!(s["filling_visible"].as_f64().is_some_and(|f| (0.0..=1.0).contains(&f)), "{s}");
    // exit 0 when the check passes, 2 when the run finished and the check failed (1 is for errors)
    assert_eq!(out.status.code(), Some(if v["passed"] == true { 0 } else { 2 }), "{stderr}");
    // every stage's tool acted, in the paper's order, each fetched from the rack and returned
    let out = robocook(&["inspect", mcap.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["end"], "done");
    let mut tools: Vec<&str> = r["actions"].as_array().unwrap().iter().map(|a| a["tool"].as_str().unwrap()).collect();
    tools.dedup();
    let stages = [
        "cutter_planar",
        "gripper_sym_plane",
        "press_square",
        "roller_large",
        "cutter_circular",
        "pusher",
        "spatula_small",
        "spatula_large",
        "hook",
    ];
    assert_eq!(tools, stages);
    let states: Vec<&str> = r["transitions"].as_array().unwrap().iter().map(|t| t["to"].as_str().unwrap()).collect();
    let count = |s: &str| states.iter().filter(|n| **n == s).count();
    assert_eq!(count("fetching_tool"), 9);
    assert_eq!(count("returning_tool"), 9);
    assert_eq!(count("clearing_scraps"), 2, "after the knife and after the circle cutter");
}

#[test]
fn collect_writes_one_episode_file_each_and_resumes_an_interrupted_collection() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("press_square");
    let args = |episodes: &str| {
        let mut v = vec!["collect", "--tool", "press_square", "--episodes", episodes, "--sequences", "2"];
        v.extend(["--dx", "0.006", "--camera-size", "64x36", "--json", "--out", out.to_str().unwrap()]);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let collect = |a: &[String]| {
        let o = robocook(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("one JSON object")
    };
    let j = collect(&args("2"));
    assert_eq!((j["episodes_written"].as_u64(), j["episodes_kept"].as_u64()), (Some(2), Some(0)));
    assert_eq!(j["actions"], 4);
    // the seeded golden digest of episode 0's simulated dough (its actions drawn from the seed, the simulator's particles
    // before and after each): a change of the solver's output or of the action sampling fails here until the commit
    // that makes it updates the digest and says why (the cell's own digests: crates/sim/tests/golden.rs)
    let first = robocook_record::read_run(&out.join("episode_0000.mcap")).unwrap();
    let digest = episode_digest(&first);
    assert_eq!(digest, COLLECT_DIGEST, "the collection's output changed: digest {digest:#018x}");
    for e in 0..2 {
        let run = robocook_record::read_run(&out.join(format!("episode_{e:04}.mcap"))).unwrap();
        assert!(run.cut_short.is_none());
        assert_eq!(run.actions.len(), 2);
        assert!(run.actions.iter().all(|a| a["tool"] == "press_square"));
        // before the actions and after each: the simulator's particles, the whole block each time
        assert_eq!(run.true_particles.len(), 3);
        assert!(run.true_particles.iter().all(|(_, p)| p.len() == run.true_particles[0].1.len() && !p.is_empty()));
        // every frame announced by a mark: four cameras' colour and depth each, and the robot's state
        let phases: Vec<&str> = run.marks.iter().map(|m| m["phase"].as_str().unwrap()).collect();
        assert_eq!(run.images.len(), 8 * phases.len());
        assert_eq!(run.robot.len(), phases.len());
        assert_eq!(phases[0], "start");
        for s in 0..2u64 {
            let of = |p: &str| run.marks.iter().filter(|m| m["sequence"] == s && m["phase"] == p).count();
            assert!(of("during") >= 3, "sequence {s}: {phases:?}");
            assert_eq!((of("end"), of("end_repeat")), (1, 1));
            // the tool's travel grows along the action
            let travel: Vec<f64> = run
                .marks
                .iter()
                .filter(|m| m["sequence"] == s && m["phase"] == "during")
                .map(|m| m["tool_travel_m"].as_f64().unwrap())
                .collect();
            assert!(travel.windows(2).all(|w| w[1] > w[0]) && travel[0] > 0.0, "{travel:?}");
        }
        // the frames read back whole, each after its mark, the press held
        let frames = robocook_record::read_frames(&out.join(format!("episode_{e:04}.mcap"))).unwrap();
        assert_eq!(frames.len(), phases.len());
        for (f, m) in frames.iter().zip(&run.marks) {
            assert_eq!(f.mark.as_ref(), Some(m));
            assert_eq!(f.frame.views.len(), 4);
            assert_eq!(f.frame.robot.as_ref().and_then(|r| r.tool), Some(robocook_core::ToolKind::PressSquare));
        }
        // the end seen twice with other camera noise: the same scene, other depth images
        let depth_of = |frame: usize| &run.images.iter().filter(|i| i.2 == "depth").nth(4 * frame).unwrap().3;
        let n = phases.len();
        assert_ne!(depth_of(n - 2), depth_of(n - 1));
    }
    // the two episodes start from different pieces and take different actions
    let first = |e: usize| robocook_record::read_run(&out.join(format!("episode_{e:04}.mcap"))).unwrap();
    let (a, b) = (first(0), first(1));
    assert_ne!(a.actions[0]["params"], b.actions[0]["params"]);
    assert_ne!(a.true_particles[0].1, b.true_particles[0].1);

    // resumed: complete episodes are kept; one cut short (its .partial left) and one more are collected
    std::fs::remove_file(out.join("episode_0001.mcap")).unwrap();
    std::fs::write(out.join("episode_0001.mcap.partial"), b"cut short").unwrap();
    let j = collect(&args("2"));
    assert_eq!((j["episodes_written"].as_u64(), j["episodes_kept"].as_u64()), (Some(1), Some(1)));
    assert!(!out.join("episode_0001.mcap.partial").exists());
    assert_eq!(first(1).actions, b.actions, "the same episode again: it depends on its seed only");
    // more episodes extend the collection; other settings into the same folder are refused, as are tools without a
    // dynamics model
    let j = collect(&args("3"));
    assert_eq!((j["episodes_written"].as_u64(), j["episodes_kept"].as_u64()), (Some(1), Some(2)));
    let mut other = args("3");
    other[6] = "1".into(); // one action an episode, where the first three took two
    let o = robocook(&other.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("other settings"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = robocook(&["collect", "--tool", "cutter_planar", "--out", dir.path().join("x").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("dynamics model"));

    // a unit at a time (what --ray's tasks run): --plan says what is still to do, --only runs just those
    let plan = |a: &[String]| {
        let o = robocook(&[&a.iter().map(String::as_str).collect::<Vec<_>>()[..], &["--plan"]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["units"].clone()
    };
    assert_eq!(plan(&args("5")), serde_json::json!([3, 4]));
    let only = |a: &[String], units: &str| [a, &["--only".to_string(), units.to_string()]].concat();
    let j = collect(&only(&args("5"), "4,4"));
    assert_eq!((j["episodes_written"].as_u64(), j["episodes_kept"].as_u64()), (Some(1), Some(0)));
    assert!(out.join("episode_0004.mcap").exists() && !out.join("episode_0003.mcap").exists());
    assert_eq!(plan(&args("5")), serde_json::json!([3]));
    let j = collect(&only(&args("5"), "0"));
    assert_eq!((j["episodes_written"].as_u64(), j["episodes_kept"].as_u64()), (Some(0), Some(1)));
    let o = robocook(&only(&args("5"), "5").iter().map(String::as_str).collect::<Vec<_>>());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--only 5: the collection has episodes 0 to 4"));
    let o =
        robocook(&[&args("5").iter().map(String::as_str).collect::<Vec<_>>()[..], &["--plan", "--only", "1"]].concat());
    assert!(!o.status.success(), "--plan and --only together");
}

#[test]
fn a_collected_episode_gives_one_sample_an_action_of_sixteen_perceived_keyframes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("press_square");
    let o = robocook(&[
        "collect",
        "--tool",
        "press_square",
        "--episodes",
        "1",
        "--sequences",
        "2",
        "--dx",
        "0.006",
        "--camera-size",
        "160x90",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let episode = out.join("episode_0000.mcap");
    let params = robocook_perception::PerceptionParams::default();
    let samples = robocook_record::episode_samples(&episode, 16, &params).unwrap();
    let run = robocook_record::read_run(&episode).unwrap();
    assert_eq!(samples.len(), 2);
    for (k, s) in samples.iter().enumerate() {
        assert_eq!(s.sequence, k);
        assert_eq!(s.action.tool, robocook_core::ToolKind::PressSquare);
        let recorded: Vec<f32> =
            run.actions[k]["params"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
        assert_eq!(s.action.params, recorded);
        assert_eq!((s.particles.len(), s.tool_particles.len(), s.travel_m.len(), s.frames.len()), (16, 16, 16, 16));
        assert!(s.particles.iter().all(|p| p.len() == 300) && s.end_again.len() == 300);
        assert!(s.tool_particles.iter().all(|p| !p.is_empty()));
        // from the action's start to its end, spaced by the tool's travel
        assert_eq!(s.travel_m[0], 0.0);
        assert!(s.travel_m.windows(2).all(|w| w[1] >= w[0]) && s.travel_m[15] > 0.01, "{:?}", s.travel_m);
        assert!(s.frames.windows(2).all(|w| w[1] >= w[0]), "{:?}", s.frames);
        let steps: Vec<f32> = s.travel_m.windows(2).map(|w| w[1] - w[0]).collect();
        let mean = s.travel_m[15] / 15.0;
        assert!(steps.iter().all(|d| (d - mean).abs() < mean), "uneven keyframes: {steps:?}");
        // the tool moves no further between keyframes than its travel: also from the first keyframe and to the last,
        // whose tool is where its motion near the dough begins and ends, not where the start and end frames saw it
        for k in 0..15 {
            let (a, b) = (&s.tool_particles[k], &s.tool_particles[k + 1]);
            let moved = a.iter().zip(b).map(|(p, q)| (p - q).norm()).sum::<f32>() / a.len() as f32;
            assert!(
                moved <= s.travel_m[k + 1] - s.travel_m[k] + 1e-4,
                "keyframe {k}: moved {moved} m, {:?}",
                s.travel_m
            );
        }
        // the ground truth at the end, the whole dough
        assert_eq!(s.true_end.as_ref().map(Vec::len), Some(run.true_particles[0].1.len()));
    }
    // the pressed dough is perceived afresh while the tool is at it (the frame-consistency rule keeps the previous
    // particles only while the tool is over a centimetre from the dough's hull)
    assert!(samples.iter().any(|s| s.particles[15] != s.particles[0]), "no action changed the perceived dough");
    // the mis-identified simulator's predictions of the two actions, from their perceived starts
    let preds = dir.path().join("mpm");
    let o = robocook(&[
        "mpm-predict",
        episode.to_str().unwrap(),
        "--out",
        preds.to_str().unwrap(),
        "--youngs-scale",
        "2",
        "--yield-scale",
        "2",
        "--dx",
        "0.008",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("E x2, yield x2"));
    let bytes = std::fs::read(preds.join("episode_0000.npy")).unwrap();
    assert!(!preds.join("episode_0000.npy.partial").exists(), "the .partial is renamed once written");
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[2, 300, 3]);
    let values = npy.into_vec::<f32>().unwrap();
    assert!(values.iter().all(|v| v.is_finite()));
    let o =
        robocook(&["mpm-predict", episode.to_str().unwrap(), "--out", preds.to_str().unwrap(), "--yield-scale", "0"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--yield-scale must be a positive"));
    // the second action starts where the first ended
    assert_eq!(samples[1].frames[0], samples[0].frames[15]);
    assert_eq!(samples[1].particles[0].len(), 300);
}

/// The golden digest of `collect_writes_one_episode_file_each_and_resumes_an_interrupted_collection`'s episode 0.
const COLLECT_DIGEST: u64 = 0x5366_c835_bd67_267e;

/// FNV-1a over an episode's actions' parameters and its simulator's particles, bit for bit.
fn episode_digest(run: &robocook_record::Run) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: f32| {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for a in &run.actions {
        a["params"].as_array().unwrap().iter().for_each(|p| eat(p.as_f64().unwrap() as f32));
    }
    run.true_particles.iter().flat_map(|(_, p)| p).for_each(|p| [p.x, p.y, p.z].into_iter().for_each(&mut eat));
    h
}

#[test]
fn eval_letters_keeps_each_run_resumes_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let data = real("");
    let eval = |extra: &[&str]| {
        let base = ["eval", "letters", "--out", out.to_str().unwrap(), "--data", data.to_str().unwrap()];
        robocook(&[&base[..], &["--dx", "0.006", "--camera-size", "320x180"], extra].concat())
    };
    for (args, want) in [
        (&["--planners", "learned,foo"][..], "unknown planner 'foo'"),
        (&["--planners", "rl-gnn"][..], "not built yet"),
        (&["--letters", "R,Z"][..], "unknown letter 'Z'"),
        (&["--seeds", "0"][..], "--seeds: at least 1"),
        (&["--seeds", "rl-gnn=2"][..], "not one of --planners"),
    ] {
        let o = eval(args);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want) && !err.contains("panicked"), "{err}");
    }
    // the replay of R: its run kept, the table, the CSV, every run's JSON and the figure written
    let o = eval(&["--planners", "replay", "--letters", "R"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| replay | 1 |") && table.contains("| paper: RoboCook (learned) |"), "{table}");
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs.json")).unwrap()).unwrap();
    let run = &runs[0];
    assert_eq!(
        (run["planner"].as_str(), run["letter"].as_str(), run["actions"].as_u64()),
        (Some("replay"), Some("R"), Some(2))
    );
    assert!(run["last"]["chamfer_m"].as_f64().unwrap() < run["initial"]["chamfer_m"].as_f64().unwrap());
    assert_eq!(run["tools"], serde_json::json!(["gripper_sym_rod", "punch_circle"]));
    assert_eq!(std::fs::read_to_string(out.join("table.csv")).unwrap().lines().count(), 2);
    assert!(std::fs::read_to_string(out.join("letters.svg")).unwrap().contains("2 cm"));
    let last = robocook_core::io::read_npy_points(&out.join("runs/replay_R_seed0_final.npy")).unwrap();
    assert_eq!(last.len(), 300);
    // again: the finished run is kept, not run again
    let o = eval(&["--planners", "replay", "--letters", "R"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("done before, kept"));
    // the same folder for another evaluation is refused, saying what differs
    let o = eval(&["--planners", "replay", "--letters", "R", "--seeds", "2"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("another evaluation") && err.contains("seeds replay 1 against replay 2"), "{err}");
}
