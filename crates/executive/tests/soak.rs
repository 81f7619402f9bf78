//! `robocook soak` (a binary of its own, so that no other test's cells share the machine's shared memory with it
//! while it counts iceoryx2's files).
use std::process::Command;

fn soak(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_robocook")).arg("soak").args(args).output().expect("the binary runs")
}

#[test]
fn consecutive_runs_over_ipc_leave_nothing_behind_and_repeat_for_their_seed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("soak.json");
    let o = soak(&["--runs", "4", "--seeds", "2", "--out", out.to_str().unwrap(), "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let seeds: Vec<u64> = runs.iter().map(|r| r["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [0, 1, 0, 1]);
    for r in runs {
        assert!(r["actions"].as_u64().unwrap() > 0 && r["chamfer_m"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["rss_kib"].as_u64().unwrap() > 0 && r["cell_peak_rss_kib"].as_u64().unwrap() > 0, "{r}");
    }
    // the runs of a seed end bit for bit the same; the two seeds do not
    assert_eq!(runs[0]["chamfer_m"], runs[2]["chamfer_m"]);
    assert_eq!(runs[1]["emd_m"], runs[3]["emd_m"]);
    assert_ne!(runs[0]["chamfer_m"], runs[1]["chamfer_m"]);
    assert_eq!(report["same_per_seed"], true, "{report}");
    assert_eq!(report["fds_flat"], true, "{report}");
    // iceoryx2's files are counted machine-wide: where another process used iceoryx2 when the soak began (a cell
    // served by hand, say), they may come and go with it, and only a machine without any shows the soak's own
    if report["shm_files_before"] == 0 {
        assert_eq!(report["shm_clean"], true, "{report}");
    } else {
        eprintln!("not checked: iceoryx2's files in shared memory (another process had some when the soak began)");
    }
    assert_eq!(o.status.success(), report["passed"].as_bool().unwrap(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_soak_refuses_what_it_cannot_run() {
    for (args, want) in [
        (&["--runs", "1"][..], "--runs: at least 2"),
        (&["--letter", "Q"][..], "the letters are R, O, B, C and K"),
        (&["--dx", "0.5"][..], "dx"),
        (&["--seeds", "0"][..], "--seeds: at least 1"),
    ] {
        let o = soak(args);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want) && !err.contains("panicked"), "{args:?}: {err}");
    }
}
