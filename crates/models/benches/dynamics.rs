//! Rollouts of the dynamics GNN through tch: a gripper action (5 steps of t = 3), the rollers' schedule (15 steps of
//! t = 1), and three candidate actions as one batch against three rollouts one after another. The models and inputs
//! are the folders of `ROBOCOOK_BENCH_DYNAMICS` (`t3_rigid/`, `t1/`: a card, its TorchScript, `dough.npy`,
//! `tool.npy`), written by `bench/dynamics.sh` at the width it is asked for; by default the test fixtures (width 16).
//! It also prints the share of each rollout spent building graphs and normals in Rust.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_models::Dynamics;
use robocook_planner::model::DynamicsModel;
use std::path::{Path, PathBuf};

#[path = "../tests/common/mod.rs"]
mod common;

type Input = (Vec<Point3<f32>>, Vec<Vec<Point3<f32>>>);

fn load(case: &str) -> (Dynamics, Input) {
    let root = std::env::var_os("ROBOCOOK_BENCH_DYNAMICS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dynamics"));
    let dir = root.join(case);
    let model = Dynamics::load(&dir, ToolKind::GripperSymRod).unwrap();
    (model, common::inputs(&dir))
}

fn bench(c: &mut Criterion) {
    tch::set_num_threads(2);
    let mut g = c.benchmark_group("dynamics");
    g.sample_size(20);
    for (case, name) in [("t3_rigid", "gripper_action_5_steps"), ("t1", "roller_schedule_15_steps")] {
        let (model, (dough, tool)) = load(case);
        // the share over 20 warm rollouts (the first pays libtorch's and the allocator's start-up)
        let profiled =
            || model.rollout_batch_profiled(std::slice::from_ref(&dough), std::slice::from_ref(&tool)).unwrap().1;
        for _ in 0..3 {
            profiled();
        }
        let mut prof = profiled();
        for _ in 1..20 {
            let p = profiled();
            prof.graph_s += p.graph_s;
            prof.network_s += p.network_s;
        }
        prof.graph_s /= 20.0;
        prof.network_s /= 20.0;
        let share = prof.graph_s / (prof.graph_s + prof.network_s);
        eprintln!(
            "{name}: width {}, {} steps, {} edges; graphs + normals {:.1}% of the rollout ({:.2} of {:.2} ms)",
            model.card().config.width,
            prof.steps,
            prof.edges,
            100.0 * share,
            1e3 * prof.graph_s,
            1e3 * (prof.graph_s + prof.network_s)
        );
        g.bench_function(name, |b| b.iter(|| model.rollout(&dough, &tool).unwrap()));
        if case == "t3_rigid" {
            let doughs = vec![dough.clone(); 3];
            let tools = vec![tool.clone(); 3];
            g.bench_function("gripper_3_candidates_batched", |b| {
                b.iter(|| model.rollout_batch(&doughs, &tools).unwrap())
            });
            g.bench_function("gripper_3_candidates_one_by_one", |b| {
                b.iter(|| (0..3).map(|_| model.rollout(&dough, &tool).unwrap()).collect::<Vec<_>>())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
