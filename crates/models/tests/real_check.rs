//! The dynamics models through the executive: a model as the real-data check's predictor (library and command line).
use robocook_executive::real_check::{GnnPredictor, SimPredictor, load, transitions};
use robocook_models::TorchRuntime;
use robocook_perception::PerceptionParams;
use std::path::PathBuf;

fn real_data_dir() -> PathBuf {
    robocook_core::data::real_data_dir()
}

/// A dynamics model as the predictor (the parity fixture's small rod-gripper network): the tool's 16 keyframes come
/// from the simulated cell, spaced by its travel, and the rollout moves the start's particles.
#[test]
fn a_dynamics_model_predicts_on_the_check_from_the_cells_tool_motion() {
    let transitions =
        load(&real_data_dir(), &transitions(&real_data_dir(), None).unwrap(), &PerceptionParams::default()).unwrap();
    let r1 = transitions.iter().find(|t| t.name == "R1").unwrap();
    assert_eq!(r1.tool, robocook_core::ToolKind::GripperSymRod);
    let sim = SimPredictor {
        material: robocook_sim::Material::builtin("dough").unwrap(),
        dx: 0.008,
        seed: 0,
        cell: Default::default(),
    };
    // the tool's motion alone
    let mut cell = sim.start_cell(r1).unwrap();
    let keys = robocook_planner::motion::act_with_tool_keyframes(&mut cell, &r1.actions[0].params, 16).unwrap();
    let n = robocook_core::tool::tool_spec(r1.tool).parts.iter().map(|p| p.particles.len()).sum::<usize>();
    assert_eq!(keys.len(), 16);
    assert!(keys.iter().all(|k| k.len() == n));
    let moved = robocook_planner::motion::mean_travel;
    let steps: Vec<f32> = keys.windows(2).map(|w| moved(&w[0], &w[1])).collect();
    let total: f32 = steps.iter().sum();
    assert!(total > 0.01, "the tool hardly moved: {steps:?}");
    assert!(steps.iter().all(|s| *s < 0.25 * total), "uneven keyframes: {steps:?}");
    // the rollout from the start's particles
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics/t3_rigid");
    let gnn = GnnPredictor { runtime: &TorchRuntime, models, sim };
    let predicted = gnn.predict(r1).unwrap();
    assert_eq!(predicted.len(), 300);
    assert!(predicted.iter().all(|p| p.iter().all(|v| v.is_finite())));
    let shift = moved(&predicted, &r1.start_surface);
    assert!(shift > 1e-4, "the rollout did not move the dough ({shift} m)");
}

/// `robocook-torch real-check --predictor gnn`: the command line runs the model's row; a card of another tool in the
/// models folder is refused by name.
#[test]
fn the_torch_binary_runs_the_check_with_a_model() {
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics/t3_rigid");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_robocook-torch"))
        .args(["real-check", "--predictor", "gnn", "--only", "R1", "--dx", "0.008", "--json", "--models"])
        .arg(&models)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap_or_else(|| panic!("{v}"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["transition"], "R1");
    assert!(rows[0]["predictor_m"].as_f64().unwrap() > 0.0);
}
