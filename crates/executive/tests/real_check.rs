//! The real-data check reproduces the reference's own figures where they need no predictor of ours (the no-change
//! guess and the change between the captures on R1 and O1, `docs/real-check.md`), and the simulated cell runs as a
//! predictor on it.
use robocook_executive::real_check::{SimPredictor, evaluate, load, transitions};
use robocook_perception::PerceptionParams;
use std::path::PathBuf;

fn real_data_dir() -> PathBuf {
    robocook_core::data::real_data_dir()
}

#[test]
fn the_check_reproduces_the_reference_figures_and_the_cell_predicts_on_it() {
    let root = real_data_dir();
    assert!(root.is_dir(), "real data not found at {} (set ROBOCOOK_REAL_DATA)", root.display());
    let transitions = load(&root, &transitions(&root, None).unwrap(), &PerceptionParams::default()).unwrap();
    let names: Vec<_> = transitions.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["O1", "O2", "R1", "R2"]);
    assert!(transitions.iter().all(|t| t.first == t.name.ends_with('1')));
    for t in &transitions {
        // the protocol's preprocessing keeps about 1,500-1,700 real dough points
        assert!((1200..=1900).contains(&t.real.len()), "{}: {} real points", t.name, t.real.len());
        assert_eq!(t.start_surface.len(), 300);
        assert_eq!(t.floor.len(), 300);
        assert!(t.start_dense.len() > 1000, "{}: {} dense points", t.name, t.start_dense.len());
    }
    // the no-change guess and the change between the two captures need nothing of ours but the protocol's
    // preprocessing of the real points: the reference measured them with the original code (R1: no change 4.72 mm,
    // the captures 6.75 mm apart; O1: 6.87 and 9.44 mm). (Its "original GNN" column was a fresh run of the released
    // weights, not the prediction shipped beside the capture that `original_gnn_m` scores: 3.72 against 5.30 on R1.)
    let rows = evaluate(&transitions, |t| Ok(t.start_surface.clone())).unwrap();
    let mm = |v: f64| v * 1e3;
    for (name, no_change, change) in [("R1", 4.72, 6.75), ("O1", 6.87, 9.44)] {
        let r = rows.iter().find(|r| r.transition == name).unwrap();
        assert!(
            (mm(r.no_change_m) - no_change).abs() < 0.1,
            "{name}: no change {:.2} mm, not {no_change}",
            mm(r.no_change_m)
        );
        let got = mm(r.capture_change_chamfer_m);
        assert!((got - change).abs() < 0.1, "{name}: the captures {got:.2} mm apart, not {change}");
    }
    for r in &rows {
        // a capture's own particles are nearer its points than any guess from before the action
        assert!(r.floor_m < r.no_change_m, "{r:?}");
        assert_eq!(r.predictor_m, r.no_change_m, "the predictor here was the no-change guess");
    }
    // the simulated cell as the predictor, on the punch of R2 at 8 mm cells: 300 particles on the dough, near it
    let r2 = transitions.iter().find(|t| t.name == "R2").unwrap();
    let sim = SimPredictor {
        material: robocook_sim::Material::builtin("dough").unwrap(),
        dx: 0.008,
        seed: 0,
        cell: Default::default(),
    };
    let predicted = sim.predict(r2).unwrap();
    assert_eq!(predicted.len(), 300);
    let score = robocook_executive::real_check::score(&r2.real, &predicted);
    assert!(score < 0.008, "the simulated R2 is {:.2} mm from the real points", mm(score));
}

#[test]
fn the_transitions_of_any_letter_in_the_real_datas_layout_are_found_and_a_missing_letter_is_named() {
    use robocook_executive::real_check::RealCheckError;
    let dir = tempfile::tempdir().unwrap();
    let stages = dir.path().join("letters/B/stages");
    for (stage, files) in [
        ("000", &["surface_300.npy", "dense.npy"][..]),
        ("001_gripper_sym_plane", &["actions.npy", "raw_4096_rgb.ply"][..]),
        ("002_press_square", &["actions.npy", "raw_4096_rgb.ply"][..]),
        // a stage without its capture is not a transition
        ("003_roller_large", &["actions.npy"][..]),
    ] {
        std::fs::create_dir_all(stages.join(stage)).unwrap();
        for f in files {
            std::fs::write(stages.join(stage).join(f), b"").unwrap();
        }
    }
    let found = transitions(dir.path(), Some(&["B".to_string()])).unwrap();
    let got: Vec<(&str, &str, &str)> =
        found.iter().map(|t| (t.name.as_str(), t.before.as_str(), t.after.as_str())).collect();
    assert_eq!(got, [("B1", "000", "001_gripper_sym_plane"), ("B2", "001_gripper_sym_plane", "002_press_square")]);
    assert_eq!(transitions(dir.path(), None).unwrap(), found);
    // a letter with a target only (no stages) is not there to check, as one that is missing
    std::fs::create_dir_all(dir.path().join("letters/K/target")).unwrap();
    for missing in ["K", "Z"] {
        let e = transitions(dir.path(), Some(&[missing.to_string()])).unwrap_err();
        assert!(
            matches!(&e, RealCheckError::NoLetter { letter, there, .. } if letter == missing && there == "B"),
            "{e}"
        );
    }
    // the shipped data: R and O, two transitions each
    let shipped = transitions(&real_data_dir(), None).unwrap();
    let names: Vec<&str> = shipped.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["O1", "O2", "R1", "R2"]);
}
