//! The dynamics GNN through tch against PyTorch: the fixtures in `tests/fixtures/dynamics/` (made by
//! `py/tests/make_dynamics_fixture.py`) hold small TorchScript networks with their cards, an input (a perceived dough
//! and 16 keyframes of a rod gripper's particles) and the rollout PyTorch eager computed from it.
mod common;

use common::{inputs, read_npy};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_models::Dynamics;
use robocook_planner::model::{DynamicsModel, ModelError};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics")
}

fn max_diff(a: &[Vec<Point3<f32>>], b: &[f32]) -> f32 {
    a.iter().flatten().flat_map(|p| [p.x, p.y, p.z]).zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn tch_rollouts_agree_with_pytorch_to_1e_5() {
    for case in ["t3_rigid", "t1"] {
        let dir = fixtures().join(case);
        let model = Dynamics::load(&dir, ToolKind::GripperSymRod).unwrap();
        let (dough, tool) = inputs(&dir);
        let got = model.rollout(&dough, &tool).unwrap();
        let (want, shape) = read_npy(&dir.join("expected.npy"));
        assert_eq!(got.len() as u64, shape[0], "{case}: steps");
        let d = max_diff(&got, &want);
        assert!(d <= 1e-5, "{case}: tch and PyTorch differ by {d} m");
        // the dough moved: the fixture exercises contact, not the zero-motion gate only
        let moved = got.last().unwrap().iter().zip(&dough).map(|(p, q)| (p - q).norm()).fold(0.0, f32::max);
        assert!(moved > 1e-4, "{case}: the rollout did not move the dough ({moved} m)");
    }
}

#[test]
fn a_batch_of_candidates_gives_each_its_own_rollout() {
    let dir = fixtures().join("t3_rigid");
    let model = Dynamics::load(&dir, ToolKind::GripperSymRod).unwrap();
    let (dough, tool) = inputs(&dir);
    let single = model.rollout(&dough, &tool).unwrap();
    // the second candidate: the tool held still (no contact change from the start), the third: the same as the first
    let still: Vec<Vec<Point3<f32>>> = vec![tool[0].clone(); tool.len()];
    let batch =
        model.rollout_batch(&[dough.clone(), dough.clone(), dough.clone()], &[tool.clone(), still, tool]).unwrap();
    assert_eq!(batch.len(), 3);
    let flat: Vec<f32> = single.iter().flatten().flat_map(|p| [p.x, p.y, p.z]).collect();
    assert!(max_diff(&batch[0], &flat) <= 1e-5 && max_diff(&batch[2], &flat) <= 1e-5);
    assert!(max_diff(&batch[1], &flat) > 1e-4, "a different tool motion should give a different prediction");
}

#[test]
fn the_rollout_s_gradient_through_the_network_matches_its_finite_differences() {
    use robocook_planner::cem::cost;
    for case in ["t3_rigid", "t1"] {
        let dir = fixtures().join(case);
        let model = Dynamics::load(&dir, ToolKind::GripperSymRod).unwrap();
        let (dough, tool) = inputs(&dir);
        // a target the end lies well away from: the dough moved 2 cm along x
        let target: Vec<Point3<f32>> = dough.iter().map(|p| p + nalgebra::Vector3::new(0.02, 0.0, 0.0)).collect();
        let g = model.rollout_gradient(&dough, &tool, &target).unwrap();
        let end = model.rollout(&dough, &tool).unwrap().pop().unwrap();
        assert_eq!(g.predicted, end, "{case}: the gradient's rollout is the rollout");
        assert!((g.cost - cost(&end, &target).unwrap()).abs() < 1e-12, "{case}: its cost is the planners' cost");
        assert_eq!((g.tool_gradient.len(), g.tool_gradient[0].len()), (tool.len(), tool[0].len()));
        // along the gradient, a central difference of the whole rollout's cost (graphs rebuilt) gives its norm
        let norm: f64 = g.tool_gradient.iter().flatten().map(|v| v.norm_squared() as f64).sum::<f64>().sqrt();
        assert!(norm > 1e-3, "{case}: the tool's motion moves the cost ({norm})");
        let eps = 2e-5_f64;
        let moved = |sign: f64| {
            let k: Vec<Vec<Point3<f32>>> = tool
                .iter()
                .zip(&g.tool_gradient)
                .map(|(f, gf)| f.iter().zip(gf).map(|(p, d)| p + d * (sign * eps / norm) as f32).collect())
                .collect();
            cost(&model.rollout(&dough, &k).unwrap().pop().unwrap(), &target).unwrap()
        };
        let fd = (moved(1.0) - moved(-1.0)) / (2.0 * eps);
        eprintln!("{case}: |gradient| {norm:.5}, central difference along it {fd:.5}");
        assert!((fd - norm).abs() < 0.15 * norm, "{case}: finite difference {fd} against the gradient's norm {norm}");
    }
}

#[test]
fn bad_models_and_inputs_are_clear_errors() {
    let src = fixtures().join("t3_rigid");
    let tmp = tempfile::tempdir().unwrap();
    let copy = |dir: &Path| {
        std::fs::create_dir_all(dir).unwrap();
        for f in ["gripper_sym_rod.json", "gripper_sym_rod.pt"] {
            std::fs::copy(src.join(f), dir.join(f)).unwrap();
        }
    };
    // no card
    let e = Dynamics::load(tmp.path(), ToolKind::GripperSymRod).unwrap_err();
    assert!(matches!(e, ModelError::File { .. }) && e.to_string().contains("no model card"), "{e}");
    // the weights corrupted: the card's SHA-256 no longer matches
    let d = tmp.path().join("corrupt");
    copy(&d);
    let mut w = std::fs::read(d.join("gripper_sym_rod.pt")).unwrap();
    let n = w.len();
    w[n / 2] ^= 0xff;
    std::fs::write(d.join("gripper_sym_rod.pt"), &w).unwrap();
    let e = Dynamics::load(&d, ToolKind::GripperSymRod).unwrap_err();
    assert!(matches!(e, ModelError::Mismatch { .. }) && e.to_string().contains("SHA-256"), "{e}");
    // the weights missing
    std::fs::remove_file(d.join("gripper_sym_rod.pt")).unwrap();
    let e = Dynamics::load(&d, ToolKind::GripperSymRod).unwrap_err();
    assert!(e.to_string().contains("no weights file"), "{e}");
    // a card that is not JSON, and a card whose shape is not the network's
    let d = tmp.path().join("card");
    copy(&d);
    std::fs::write(d.join("gripper_sym_rod.json"), "{ not json").unwrap();
    assert!(Dynamics::load(&d, ToolKind::GripperSymRod).unwrap_err().to_string().contains("not a model card"));
    let mut card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("gripper_sym_rod.json")).unwrap()).unwrap();
    card["config"]["t"] = serde_json::json!(1);
    std::fs::write(d.join("gripper_sym_rod.json"), card.to_string()).unwrap();
    let e = Dynamics::load(&d, ToolKind::GripperSymRod).unwrap_err();
    assert!(e.to_string().contains("does not match its card"), "{e}");
    // the card of another tool under this tool's name
    let d = tmp.path().join("other");
    copy(&d);
    std::fs::rename(d.join("gripper_sym_rod.json"), d.join("gripper_sym_plane.json")).unwrap();
    let e = Dynamics::load(&d, ToolKind::GripperSymPlane).unwrap_err();
    assert!(e.to_string().contains("the card is for"), "{e}");
    // inputs of the wrong size or not finite
    let model = Dynamics::load(&src, ToolKind::GripperSymRod).unwrap();
    let (dough, tool) = inputs(&src);
    let e = model.rollout(&dough[..299], &tool).unwrap_err();
    assert!(matches!(e, ModelError::Input(_)) && e.to_string().contains("299 dough particles"), "{e}");
    let e = model.rollout(&dough, &tool[..15]).unwrap_err();
    assert!(e.to_string().contains("15 tool keyframes"), "{e}");
    let mut short = tool.clone();
    short[3].pop();
    assert!(matches!(model.rollout(&dough, &short).unwrap_err(), ModelError::Input(_)));
    let mut nan = dough.clone();
    nan[7].x = f32::NAN;
    assert!(model.rollout(&nan, &tool).unwrap_err().to_string().contains("non-finite"));
}

#[test]
fn every_shipped_model_loads_with_its_card() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/dynamics");
    let mut n = 0;
    for kind in ToolKind::ALL {
        if dir.join(format!("{}.json", kind.name())).is_file() {
            let model = Dynamics::load(&dir, kind).unwrap_or_else(|e| panic!("{}: {e}", kind.name()));
            assert!(model.card().json["metrics"]["whole_action"]["gnn"]["chamfer"].is_number());
            n += 1;
        }
    }
    assert!(n >= 1, "no shipped dynamics model in {}", dir.display());
}
