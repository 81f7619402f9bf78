//! The tool classifier through tch equals PyTorch's on the parity fixture (`py/tests/make_classifier_fixture.py`),
//! and its card is checked: another model's card, a class list not the catalogue's, weights that are not the card's,
//! and bad input refused.
mod common;

use robocook_core::ToolKind;
use robocook_models::ToolClassifier;
use robocook_planner::model::ClassifierModel;
use std::path::PathBuf;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/classifier")
}

fn clouds(name: &str) -> Vec<Vec<nalgebra::Point3<f32>>> {
    let (v, shape) = common::read_npy(&fixture().join(name));
    assert_eq!(shape[1..], [300, 3]);
    v.chunks_exact(900).map(common::points).collect()
}

#[test]
fn the_classifier_in_rust_equals_pytorch_to_1e_5() {
    let classifier = ToolClassifier::load(&fixture()).unwrap();
    let (expected, shape) = common::read_npy(&fixture().join("expected.npy"));
    assert_eq!(shape, [4, 15]);
    let got = classifier.probabilities_batch(&clouds("current.npy"), &clouds("target.npy")).unwrap();
    let flat: Vec<f32> = got.iter().flatten().copied().collect();
    let worst = flat.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "worst {worst}: {flat:?} against {expected:?}");
    for p in &got {
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{p:?}");
    }
    // the fixture's four inputs were taught four different tools: an input the network ignored would not pass
    let best: Vec<usize> = got.iter().map(|p| (0..15).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap()).collect();
    assert_eq!(
        best,
        [ToolKind::GripperSymRod, ToolKind::PunchCircle, ToolKind::GripperAsym, ToolKind::CutterPlanar]
            .map(ToolKind::index)
    );
    // one pair alone gives its row of the batch
    let one = classifier.probabilities(&clouds("current.npy")[3], &clouds("target.npy")[3]).unwrap();
    assert!(one.iter().zip(&expected[45..60]).all(|(a, b)| (a - b).abs() <= 1e-5), "{one:?}");
}

#[test]
fn the_classifier_refuses_other_cards_weights_and_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    // a policy's card where the classifier's is wanted: no tool_classifier.json there
    let policy = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/policy");
    let e = ToolClassifier::load(&policy).unwrap_err().to_string();
    assert!(e.contains("tool_classifier.json") && e.contains("no model card"), "{e}");
    // a policy's card under the classifier's name
    std::fs::copy(policy.join("gripper_sym_rod.json"), tmp.path().join("tool_classifier.json")).unwrap();
    let e = ToolClassifier::load(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("robocook-classifier/1"), "{e}");
    // classes in another order
    let card = std::fs::read_to_string(fixture().join("tool_classifier.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&card).unwrap();
    json["config"]["classes"].as_array_mut().unwrap().swap(0, 1);
    std::fs::write(tmp.path().join("tool_classifier.json"), json.to_string()).unwrap();
    std::fs::copy(fixture().join("tool_classifier.pt"), tmp.path().join("tool_classifier.pt")).unwrap();
    let e = ToolClassifier::load(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("catalogue's 15 tools"), "{e}");
    // weights that are not the card's
    std::fs::write(tmp.path().join("tool_classifier.json"), &card).unwrap();
    std::fs::copy(policy.join("gripper_sym_rod.pt"), tmp.path().join("tool_classifier.pt")).unwrap();
    let e = ToolClassifier::load(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("SHA-256"), "{e}");
    // bad clouds
    let classifier = ToolClassifier::load(&fixture()).unwrap();
    let cur = clouds("current.npy");
    let e = classifier.probabilities(&cur[0][..299], &cur[1]).unwrap_err().to_string();
    assert!(e.contains("299 points"), "{e}");
    let mut nan = cur[1].clone();
    nan[3].z = f32::NAN;
    let e = classifier.probabilities(&cur[0], &nan).unwrap_err().to_string();
    assert!(e.contains("target") && e.contains("non-finite"), "{e}");
}

/// The shipped classifier (`models/classifier/`) loads against its card and gives probabilities.
#[test]
fn the_shipped_classifier_loads_and_classifies() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/classifier");
    let classifier = ToolClassifier::load(&dir).unwrap();
    for p in classifier.probabilities_batch(&clouds("current.npy"), &clouds("target.npy")).unwrap() {
        assert_eq!(p.len(), 15);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4 && p.iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}
