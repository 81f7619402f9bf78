//! The tool's motion the planners weigh a candidate with: the kinematic cell's 16 keyframes for one action of the
//! rod gripper, the asymmetric gripper and the circle punch on the real R's initial dough (the middle of each
//! tool's action space), as `learned::policy_proposal` and CEM ask for them.
use criterion::{Criterion, criterion_group, criterion_main};
use robocook_core::ToolKind;
use robocook_planner::model::ToolMotion;
use robocook_planner::motion::KinematicMotion;
use robocook_sim::cell::CellConfig;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robocook-real/letters/R/initial/surface_300.npy");
    let dough = robocook_core::io::read_npy_points(&root).expect("R's initial dough");
    let mut motion = KinematicMotion::new(CellConfig::default());
    let mut g = c.benchmark_group("motion");
    g.sample_size(20);
    for tool in [ToolKind::GripperSymRod, ToolKind::GripperAsym, ToolKind::PunchCircle] {
        let bounds = motion.bounds(&dough, tool).expect("bounds");
        let params: Vec<f32> = bounds.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
        motion.keyframes(&dough, tool, &params).expect("the middle of the action space is reachable");
        g.bench_function(tool.name(), |b| b.iter(|| motion.keyframes(&dough, tool, &params).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
