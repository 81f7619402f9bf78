//! Faults at every state of the executive (issue 32's fault matrix, its first part): a served cell injects each fault
//! (`robocook cell serve --fault`, docs/ipc.md "Faults") into a run over IPC at coarse cells, and the run either
//! recovers and finishes or fails saying why, its recording readable to the failure and every tool accounted for.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{stderr_lines, wait_for};

/// What the run should come to.
enum Ends {
    /// Finished, after asking again this many times.
    Recovered { retries: usize },
    /// Failed in `state`, saying `why`, the tools as `tools` says (RunReport::tools).
    Failed { state: &'static str, why: &'static str, tools: &'static str },
}

/// Serves the letter R's cell (the dumpling's with `dumpling`) with `faults`, runs the task against it with a
/// recording, and checks how it ended.
fn run_with_faults(dumpling: bool, faults: &[&str], ends: Ends) {
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let prefix = format!("robocook-fault-{}-{n}", std::process::id());
    let data = robocook_core::data::real_data_dir();
    let small = ["--dx", "0.006", "--camera-size", "320x180"];
    let mut serve = Command::new(env!("CARGO_BIN_EXE_robocook"));
    serve.args(["cell", "serve", "--data", data.to_str().unwrap(), "--ipc-prefix", &prefix]).args(small);
    serve.args(if dumpling { vec!["--dumpling"] } else { vec!["--letter", "R"] });
    for f in faults {
        serve.args(["--fault", f]);
    }
    let mut cell = serve.stderr(Stdio::piped()).spawn().unwrap();
    let cell_err = stderr_lines(&mut cell);
    let mut seen = Vec::new();
    wait_for(&cell_err, "serving", &mut seen);

    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("run.mcap");
    let mut run = Command::new(env!("CARGO_BIN_EXE_robocook"));
    run.arg("run").args(if dumpling {
        vec!["dumpling"]
    } else {
        vec!["letter", "R", "--data", data.to_str().unwrap()]
    });
    run.args(["--cell", "ipc", "--ipc-prefix", &prefix, "--record", mcap.to_str().unwrap()]);
    if dumpling {
        run.args(["--dx", "0.006"]);
    }
    let mut exec = run.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let exec_err = stderr_lines(&mut exec);
    // the run ends by itself: finished, or the lost cell noticed within a second
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = exec.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(300) {
            exec.kill().unwrap();
            panic!("{faults:?}: the run did not end in 300 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let _ = cell.kill();
    cell.wait().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let text: String = exec_err.try_iter().collect::<Vec<_>>().join("\n");
    assert!(!text.contains("panicked"), "{faults:?}:\n{text}");

    // the recording reads up to the end, whatever the end
    let out = Command::new(env!("CARGO_BIN_EXE_robocook"))
        .args(["inspect", mcap.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{faults:?}: {}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let transitions = r["transitions"].as_array().unwrap();
    let retries = transitions.iter().filter(|t| t["event"] == "retry").count();
    match ends {
        Ends::Recovered { retries: want } => {
            assert!(status.success(), "{faults:?}: not recovered:\n{text}");
            assert_eq!(r["end"], "done", "{faults:?}");
            assert_eq!(retries, want, "{faults:?}: retries\n{text}");
            // done only with every tool back on the rack (State::Done)
            assert_eq!(transitions.last().unwrap()["event"], "tool_returned", "{faults:?}");
        }
        Ends::Failed { state, why, tools } => {
            assert!(!status.success(), "{faults:?}: the run passed:\n{text}");
            assert_eq!(r["end"], "failed", "{faults:?}");
            let last = transitions.last().unwrap();
            assert_eq!(last["from"], state, "{faults:?}: failed in {}\n{text}", last["from"]);
            assert!(last["failure"].as_str().unwrap().contains(why), "{faults:?}: {last}");
            assert!(text.contains(why) && text.contains(tools), "{faults:?}: wants '{why}' and '{tools}':\n{text}");
        }
    }
}

const GONE: &str = "the cell's process is gone";
const RACK: &str = "every tool on the rack";
const ROD_LOST: &str = "gripper_sym_rod still in the gripper of the lost cell";
const PUNCH_LOST: &str = "punch_circle still in the gripper of the lost cell";

#[test]
fn a_cell_killed_in_any_state_is_a_failure_that_says_so_with_the_recording_intact() {
    // letter R's replay: perceive, plan, fetch the rod gripper, act, lift, perceive, plan, put it back, fetch the
    // punch, act, lift, perceive, plan (done), put it back
    for (fault, state, tools) in [
        ("kill:observe:1", "perceiving", RACK),
        // killed as the executive perceives and plans: noticed at the fetch that follows
        ("kill-after:observe:1", "fetching_tool", RACK),
        ("kill:fetch:1", "fetching_tool", RACK),
        ("kill:act:1", "acting", ROD_LOST),
        ("kill:lift:1", "lifting", ROD_LOST),
        ("kill:observe:2", "perceiving", ROD_LOST),
        ("kill-after:observe:2", "returning_tool", ROD_LOST),
        ("kill:put-back:1", "returning_tool", ROD_LOST),
        ("kill:act:2", "acting", PUNCH_LOST),
        ("kill:put-back:2", "returning_tool", PUNCH_LOST),
    ] {
        run_with_faults(false, &[fault], Ends::Failed { state, why: GONE, tools });
    }
    // the dumpling's knife leaves scraps to clear
    let knife = "cutter_planar still in the gripper of the lost cell";
    run_with_faults(true, &["kill:clear-scraps:1"], Ends::Failed { state: "clearing_scraps", why: GONE, tools: knife });
}

#[test]
fn a_lost_frame_or_a_failed_grasp_is_asked_again_and_the_run_finishes() {
    run_with_faults(false, &["drop:observe:2"], Ends::Recovered { retries: 1 });
    run_with_faults(false, &["drop:observe:1", "drop:observe:2"], Ends::Recovered { retries: 2 });
    run_with_faults(false, &["grasp:fetch:1"], Ends::Recovered { retries: 1 });
    run_with_faults(false, &["grasp:fetch:2", "grasp:fetch:3"], Ends::Recovered { retries: 2 });
    // a late frame within the deadline is no fault at all
    run_with_faults(false, &["delay:observe:1:300", "delay:observe:3:300"], Ends::Recovered { retries: 0 });
}

#[test]
fn a_frame_or_a_grasp_that_keeps_failing_ends_the_run_saying_why() {
    let frames = ["drop:observe:2", "drop:observe:3", "drop:observe:4"];
    run_with_faults(
        false,
        &frames,
        Ends::Failed { state: "perceiving", why: "never arrived", tools: "gripper_sym_rod put back in its slot" },
    );
    let grasps = ["grasp:fetch:1", "grasp:fetch:2", "grasp:fetch:3"];
    run_with_faults(
        false,
        &grasps,
        Ends::Failed { state: "fetching_tool", why: "grasping gripper_sym_rod failed", tools: RACK },
    );
}
