//! The parts of one learned-planner decision with the shipped models, on the real R's initial dough towards its
//! target (`assets/robocook-real/letters/R`): the tool classifier's forward pass (normals included), then for each
//! tool with a shipped policy its forward pass, the kinematic cell's 16 keyframes of its action, the GNN's rollout of
//! it and the cost of the result (Chamfer + EMD); and a whole tool decision as `learned::LearnedPlanner` makes one
//! (the classifier, then `learned::policy_proposal` for its three likeliest tools that have a policy). Run it on an
//! otherwise idle machine: `cargo bench -p robocook-models --bench decision`.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_models::{Dynamics, Policy, ToolClassifier};
use robocook_planner::cem::cost;
use robocook_planner::learned::policy_proposal;
use robocook_planner::model::{ClassifierModel, DynamicsModel, PolicyModel, ToolMotion};
use robocook_planner::motion::KinematicMotion;
use robocook_sim::cell::CellConfig;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn points(rel: &str) -> Vec<Point3<f32>> {
    robocook_core::io::read_npy_points(&root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn bench(c: &mut Criterion) {
    tch::set_num_threads(2);
    let dough = points("assets/robocook-real/letters/R/initial/surface_300.npy");
    let target = points("assets/robocook-real/letters/R/target/target_300.npy");
    let classifier = ToolClassifier::load(&root().join("models/classifier")).expect("the shipped classifier");
    let mut motion = KinematicMotion::new(CellConfig::default());
    let mut tools = Vec::new();
    for tool in ToolKind::ALL {
        if root().join(format!("models/policy/{}.json", tool.name())).is_file() {
            let policy = Policy::load(&root().join("models/policy"), tool).expect("a shipped policy");
            let model = Dynamics::load(&root().join("models/dynamics"), tool).expect("its dynamics model");
            tools.push((tool, policy, model));
        }
    }
    let mut g = c.benchmark_group("decision");
    g.sample_size(20);
    g.bench_function("classifier", |b| {
        b.iter(|| classifier.probabilities_batch(std::slice::from_ref(&dough), std::slice::from_ref(&target)))
    });
    for (tool, policy, model) in &tools {
        let name = tool.name();
        let action = policy.act(&dough, &target).expect("the policy's action");
        let bounds = motion.bounds(&dough, *tool).expect("bounds");
        let action: Vec<f32> = action.iter().zip(&bounds).map(|(v, [lo, hi])| v.clamp(*lo, *hi)).collect();
        let keys = motion.keyframes(&dough, *tool, &action).expect("the policy's action is carried out");
        let predicted = model.rollout(&dough, &keys).expect("rollout").pop().expect("a step");
        g.bench_function(format!("{name}/policy"), |b| b.iter(|| policy.act(&dough, &target).unwrap()));
        g.bench_function(format!("{name}/motion"), |b| b.iter(|| motion.keyframes(&dough, *tool, &action).unwrap()));
        g.bench_function(format!("{name}/rollout"), |b| b.iter(|| model.rollout(&dough, &keys).unwrap()));
        let (doughs, keys3) = (vec![dough.clone(); 3], vec![keys.clone(); 3]);
        g.bench_function(format!("{name}/rollout_3_batched"), |b| {
            b.iter(|| model.rollout_batch(&doughs, &keys3).unwrap())
        });
        g.bench_function(format!("{name}/cost"), |b| b.iter(|| cost(&predicted, &target).unwrap()));
    }
    g.bench_function("tool_decision", |b| {
        b.iter(|| {
            let p = classifier.probabilities(&dough, &target).unwrap();
            let mut order: Vec<usize> = (0..p.len()).collect();
            order.sort_by(|&a, &b| p[b].total_cmp(&p[a]));
            let mut best = f64::INFINITY;
            for i in order.into_iter().take(3) {
                if let Some((_, policy, model)) = tools.iter().find(|(t, _, _)| *t == ToolKind::ALL[i]) {
                    let pick = policy_proposal(policy, model, &mut motion, &dough, &target, 1).unwrap();
                    best = best.min(pick.cost);
                }
            }
            best
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
