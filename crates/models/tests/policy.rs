//! A policy network through tch equals PyTorch's on the parity fixture (`py/tests/make_policy_fixture.py`), and its
//! card is checked: another model's card, another tool's, weights that are not the card's, and bad input refused.
mod common;

use robocook_core::ToolKind;
use robocook_models::Policy;
use robocook_planner::model::PolicyModel;
use std::path::PathBuf;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/policy")
}

fn clouds(name: &str) -> Vec<Vec<nalgebra::Point3<f32>>> {
    let (v, shape) = common::read_npy(&fixture().join(name));
    assert_eq!(shape[1..], [300, 3]);
    v.chunks_exact(900).map(common::points).collect()
}

#[test]
fn the_policy_in_rust_equals_pytorch_to_1e_5() {
    let policy = Policy::load(&fixture(), ToolKind::GripperSymRod).unwrap();
    assert_eq!(policy.params(), ["r", "theta", "d"]);
    let (expected, shape) = common::read_npy(&fixture().join("expected.npy"));
    assert_eq!(shape, [4, 3]);
    let got = policy.act_batch(&clouds("current.npy"), &clouds("target.npy")).unwrap();
    let got: Vec<f32> = got.into_iter().flatten().collect();
    let worst = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "{got:?} against {expected:?}");
    // one pair alone gives its row of the batch
    let one = policy.act(&clouds("current.npy")[2], &clouds("target.npy")[2]).unwrap();
    assert!(one.iter().zip(&expected[6..9]).all(|(a, b)| (a - b).abs() <= 1e-5), "{one:?}");
    // the fixture's actions differ between inputs: an input the network ignored would not pass
    assert!((expected[0] - expected[6]).abs() > 1e-3);
}

#[test]
fn a_policy_refuses_other_cards_weights_and_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let copy = |name: &str| std::fs::copy(fixture().join(name), tmp.path().join(name)).unwrap();
    // a dynamics card where a policy's is wanted
    let dynamics = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics/t1");
    let e = Policy::load(&dynamics, ToolKind::GripperSymRod).unwrap_err().to_string();
    assert!(e.contains("robocook-policy/1"), "{e}");
    // another tool's
    let e = Policy::load(&fixture(), ToolKind::RollerLarge).unwrap_err().to_string();
    assert!(e.contains("roller_large.json"), "{e}");
    // weights that are not the card's
    copy("gripper_sym_rod.json");
    std::fs::copy(dynamics.join("gripper_sym_rod.pt"), tmp.path().join("gripper_sym_rod.pt")).unwrap();
    let e = Policy::load(tmp.path(), ToolKind::GripperSymRod).unwrap_err().to_string();
    assert!(e.contains("SHA-256"), "{e}");
    // bad clouds
    let policy = Policy::load(&fixture(), ToolKind::GripperSymRod).unwrap();
    let cur = clouds("current.npy");
    let e = policy.act(&cur[0][..200], &cur[1]).unwrap_err().to_string();
    assert!(e.contains("200 points") && e.contains("300"), "{e}");
    let mut nan = cur[1].clone();
    nan[7].x = f32::NAN;
    let e = policy.act(&cur[0], &nan).unwrap_err().to_string();
    assert!(e.contains("target") && e.contains("non-finite"), "{e}");
}

/// Every shipped policy (`models/policy/<tool>.json`) loads against its card and acts within its data's range.
#[test]
fn the_shipped_policies_load_and_act() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/policy");
    let cards: Vec<_> = std::fs::read_dir(&dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension() == Some("json".as_ref())).collect()
        })
        .unwrap_or_default();
    for card in cards {
        let name = card.file_stem().unwrap().to_string_lossy().into_owned();
        let tool = ToolKind::from_name(&name).unwrap();
        let policy = Policy::load(&dir, tool).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (cur, tgt) = (clouds("current.npy"), clouds("target.npy"));
        let c = &policy.card().config;
        for a in policy.act_batch(&cur, &tgt).unwrap() {
            for (i, v) in a.iter().enumerate() {
                let w = (c.hi[i] - c.lo[i]) / (c.bins[i] - 1) as f32;
                assert!(
                    *v >= c.lo[i] - w && *v <= c.hi[i] + w,
                    "{name}: {} = {v} out of {:?}",
                    c.params[i],
                    (c.lo[i], c.hi[i])
                );
            }
        }
    }
}

/// The policy's proposals: the first is its own action, the rest distinct and each within a bin's width of one of
/// its parameter's bin centres; a smaller count gives the first of a larger one's.
#[test]
fn the_policy_proposes_its_own_action_first_then_the_next_likeliest() {
    let policy = Policy::load(&fixture(), ToolKind::GripperSymRod).unwrap();
    let (cur, tgt) = (clouds("current.npy"), clouds("target.npy"));
    let own = policy.act_batch(&cur, &tgt).unwrap();
    let proposed = policy.propose_batch(&cur, &tgt, 6).unwrap();
    assert_eq!(proposed.len(), cur.len());
    let c = &policy.card().config;
    for (b, props) in proposed.iter().enumerate() {
        assert_eq!(props.len(), 6, "3 bins of each of 3 parameters make 27 combinations, 6 asked");
        assert!(props[0].iter().zip(&own[b]).all(|(p, a)| (p - a).abs() <= 1e-5), "{:?} vs {:?}", props[0], own[b]);
        for (i, x) in props.iter().enumerate() {
            assert!(props[..i].iter().all(|y| y != x), "pair {b}: proposal {i} repeats an earlier one");
            for (k, v) in x.iter().enumerate() {
                let w = (c.hi[k] - c.lo[k]) / (c.bins[k] - 1) as f32;
                let near = c.bin_centres[k].iter().map(|m| (m - v).abs()).fold(f32::MAX, f32::min);
                assert!(near <= w * 1.0001, "{} = {v} is {near} from its nearest bin centre", c.params[k]);
            }
        }
        let fewer = policy.propose_batch(&cur[b..b + 1], &tgt[b..b + 1], 2).unwrap();
        assert_eq!(fewer[0].len(), 2);
        assert!(fewer[0].iter().zip(props).all(|(f, p)| f.iter().zip(p).all(|(x, y)| (x - y).abs() <= 1e-5)));
    }
}
