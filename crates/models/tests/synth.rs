//! `robocook-torch synth`: a policy's synthetic data rolled out with a dynamics model (the parity fixture's small
//! rod-gripper network): the shards' shapes, resuming, the same bytes for the same seed, and bad input refused.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics/t3_rigid")
}

fn synth(out: &Path, extra: &[&str]) -> std::process::Output {
    synth_on(out, extra, None)
}

fn synth_on(out: &Path, extra: &[&str], threads: Option<&str>) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robocook-torch"));
    if let Some(n) = threads {
        c.env("RAYON_NUM_THREADS", n);
    }
    c.args(["synth", "--tool", "gripper_sym_rod", "--sequences", "6", "--shard", "4", "--json", "--models"])
        .arg(models())
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for s in ["shard_00000", "shard_00001"] {
        for f in ["start.npy", "states.npy", "actions.npy", "shard.json"] {
            v.push((format!("{s}/{f}"), std::fs::read(dir.join(s).join(f)).unwrap()));
        }
    }
    v
}

#[test]
fn synth_writes_resumable_shards_of_rolled_out_sequences() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("a");
    let run = synth(&out, &[]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!((v["shards_written"].as_u64(), v["sequences"].as_u64()), (Some(2), Some(6)), "{v}");
    // shard 0: 4 sequences of 2 actions; shard 1: the last 2
    let (start, shape) = common::read_npy(&out.join("shard_00000/start.npy"));
    assert_eq!(shape, [4, 300, 3]);
    let (states, shape) = common::read_npy(&out.join("shard_00000/states.npy"));
    assert_eq!(shape, [4, 2, 300, 3]);
    let (actions, shape) = common::read_npy(&out.join("shard_00000/actions.npy"));
    assert_eq!(shape, [4, 2, 3]);
    assert_eq!(common::read_npy(&out.join("shard_00001/states.npy")).1, [2, 2, 300, 3]);
    // the actions moved the dough (a pinch beside it may miss it: the GNN then moves nothing), each within the rod
    // gripper's bounds: |theta| <= 90 degrees, the gap >= 1 mm
    let mut moved = Vec::new();
    for b in 0..4 {
        let s0 = common::points(&start[b * 900..(b + 1) * 900]);
        let s1 = common::points(&states[b * 1800..b * 1800 + 900]);
        moved.push(robocook_planner::motion::mean_travel(&s0, &s1));
        for a in 0..2 {
            let p = &actions[(b * 2 + a) * 3..(b * 2 + a + 1) * 3];
            assert!(p[1].abs() <= std::f32::consts::FRAC_PI_2 + 1e-4 && p[2] >= 0.001 - 1e-6, "{p:?}");
        }
    }
    assert!(moved.iter().filter(|m| **m > 1e-4).count() >= 2, "the first actions moved the dough {moved:?} m");
    assert!(states.iter().all(|v| v.is_finite()));
    // resumed: nothing to do; the same settings elsewhere, on one thread and on three, give the same bytes
    let again = synth(&out, &[]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let v: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!((v["shards_written"].as_u64(), v["shards_kept"].as_u64()), (Some(0), Some(2)), "{v}");
    for threads in ["1", "3"] {
        let other = tmp.path().join(format!("t{threads}"));
        assert!(synth_on(&other, &[], Some(threads)).status.success());
        assert!(bytes(&out) == bytes(&other), "the same seed gave other bytes on {threads} threads");
    }
    // other settings in the same folder are refused, by name
    let refused = synth(&out, &["--seed", "3"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("other settings"), "{err}");
}

#[test]
fn synth_refuses_bad_starts_and_a_missing_model() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.npy");
    robocook_core::io::write_npy_f32(&bad, &[10, 3], &[0.0; 30]).unwrap();
    let run = synth(&tmp.path().join("o"), &["--starts", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("bad.npy") && err.contains("(300, 3)"), "{err}");
    let run = Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["synth", "--tool", "roller_large", "--models"])
        .arg(models())
        .arg("--out")
        .arg(tmp.path().join("p"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("no dynamics model of roller_large"), "{err}");
}

/// `robocook-torch policy-check`: the fixture policy against CEM through the fixture GNN on the held-out pairs of a
/// small synthesis (sequence 9 is held out): a row per pair, CEM at least as close as the no-change guess.
#[test]
fn policy_check_holds_a_policy_against_cem_on_held_out_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let run = Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["synth", "--tool", "gripper_sym_rod", "--sequences", "10", "--shard", "10", "--models"])
        .arg(models())
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let policies = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/policy");
    let run = Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["policy-check", "--tool", "gripper_sym_rod", "--pairs", "2", "--proposals", "1,3", "--json", "--models"])
        .arg(models())
        .arg("--policies")
        .arg(&policies)
        .arg("--data")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert!(!rows.is_empty() && rows.len() <= 2, "{v}");
    for r in rows {
        assert_eq!(r["sequence"], 9);
        let (cem, none) = (r["cem_m"].as_f64().unwrap(), r["no_change_m"].as_f64().unwrap());
        assert!(cem <= none + 1e-6, "CEM {cem} worse than no change {none}");
        assert!(r["policy_m"].as_f64().unwrap().is_finite() && r["cem_evaluations"].as_u64().unwrap() >= 40);
        // the best of the policy's three likeliest actions includes its own: never further than it
        let by = r["by_proposals"].as_array().unwrap();
        assert_eq!((by[0][0].as_u64(), by[1][0].as_u64()), (Some(1), Some(3)), "{r}");
        assert_eq!(by[0][1], r["policy_m"]);
        assert!(by[1][1].as_f64().unwrap() <= by[0][1].as_f64().unwrap() + 1e-9, "{r}");
    }
    assert_eq!(v["by_proposals"].as_array().unwrap().len(), 2, "{v}");
    let run = Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["policy-check", "--tool", "gripper_sym_rod", "--proposals", "2,0", "--data"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("--proposals"), "{err}");
    // a dynamics card where the policy's should be is refused by name
    let run = Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["policy-check", "--tool", "gripper_sym_rod", "--models"])
        .arg(models())
        .arg("--policies")
        .arg(models())
        .arg("--data")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("robocook-policy/1"), "{err}");
}

/// `robocook-torch run letter R --planner cem|lbfgs`: the closed loop with CEM, and with L-BFGS, through a GNN (the
/// fixture's rod-gripper network, on a copy of R whose tools are the rod gripper alone), each decision reported; a
/// letter whose tool has no model is refused before the cell starts.
#[test]
fn a_letter_runs_in_the_closed_loop_with_cem_and_lbfgs_through_the_gnn() {
    let tmp = tempfile::tempdir().unwrap();
    let real = robocook_core::data::real_data_dir().join("letters/R");
    let r = tmp.path().join("letters/R");
    for sub in ["initial", "target"] {
        std::fs::create_dir_all(r.join(sub)).unwrap();
    }
    std::fs::copy(real.join("initial/dense.npy"), r.join("initial/dense.npy")).unwrap();
    std::fs::copy(real.join("target/target_300.npy"), r.join("target/target_300.npy")).unwrap();
    std::fs::write(r.join("tools.txt"), "gripper_sym_rod\n").unwrap();
    let run = |planner: &str, models: &Path| {
        Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
            .args(["run", "letter", "R", "--planner", planner, "--dx", "0.008", "--camera-size", "160x90", "--json"])
            .arg("--data")
            .arg(tmp.path())
            .arg("--models")
            .arg(models)
            .output()
            .unwrap()
    };
    for planner in ["cem", "lbfgs"] {
        let out = run(planner, &models());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{planner}: {stderr}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["planner"], planner);
        let decisions = v["decisions"].as_array().unwrap();
        // a stage ends with a reason; every action decided was predicted to bring the dough nearer, and was
        // planned by the planner asked for
        assert!(decisions.last().unwrap()["stage_end"].is_string(), "{v}");
        // (the fixture's small network barely moves the dough: the tool's best action is weighed and the stage
        // ends on it, "no action predicted nearer (best against current)")
        let end = decisions.last().unwrap()["stage_end"].as_str().unwrap();
        assert!(acted_or_weighed(end), "{planner}: {end}");
        let acted: Vec<_> = decisions.iter().filter(|d| d["stage_end"].is_null()).collect();
        assert_eq!(acted.len() as u64, v["actions"].as_u64().unwrap());
        assert!(acted.iter().all(|d| d["predicted_cost_m"].as_f64() < d["current_cost_m"].as_f64()), "{v}");
        assert!(acted.iter().all(|d| d["planned_by"] == planner), "{v}");
        assert!(v["planning_s"].as_f64().unwrap() > 0.0 && v["tools_on_rack"] == true);
    }
    // the punch has no model among the fixture's: refused by name
    std::fs::write(r.join("tools.txt"), "gripper_sym_rod\npunch_circle\n").unwrap();
    let out = run("lbfgs", &models());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("punch_circle"), "{err}");
}

/// Whether a stage's end says its tool's best action was weighed (or the letter is done).
fn acted_or_weighed(end: &str) -> bool {
    end.contains("predicted nearer (") || end.contains("from the target")
}

/// `robocook-torch run dumpling --planner learned`: subgoals that are not a run's folder, or a missing classifier, are
/// refused with a message before the cell starts.
#[test]
fn a_learned_dumpling_refuses_bad_subgoals_and_a_missing_classifier() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |subgoals: &Path, classifier: &Path| {
        Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
            .args(["run", "dumpling", "--planner", "learned", "--subgoals"])
            .arg(subgoals)
            .arg("--classifier")
            .arg(classifier)
            .arg("--models")
            .arg(models())
            .output()
            .unwrap()
    };
    let out = run(tmp.path(), tmp.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no stage folders"), "{err}");
    let goal = tmp.path().join("001_cutter_planar");
    std::fs::create_dir_all(&goal).unwrap();
    let target = robocook_core::data::real_data_dir().join("letters/R/target/target_300.npy");
    std::fs::copy(target, goal.join("surface_300.npy")).unwrap();
    let out = run(tmp.path(), &tmp.path().join("nowhere"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("tool_classifier.json"), "{err}");
}
