//! criterion bench of the whole pipeline on real captures (the merged 4096-point clouds of
//! `assets/robocook-real`, or `ROBOCOOK_REAL_DATA`): `cargo bench -p robocook-perception`. The four-view
//! synthetic comparison with the Open3D peer is `bench/perception.sh`.
use criterion::{Criterion, criterion_group, criterion_main};
use robocook_core::ToolKind;
use robocook_core::io::read_ply;
use robocook_perception::{Perception, PerceptionParams};
use std::path::PathBuf;

fn real_data_dir() -> PathBuf {
    robocook_core::data::real_data_dir()
}

fn bench_real(c: &mut Criterion) {
    let root = real_data_dir();
    let mut g = c.benchmark_group("perceive real capture");
    g.sample_size(20);
    for (stage, tool) in [("dumpling/000", None), ("dumpling/004_roller_large", Some(ToolKind::RollerLarge))] {
        let path = root.join(stage).join("raw_4096_rgb.ply");
        let cloud = match read_ply(&path) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("skipping {stage}: {e}");
                continue;
            }
        };
        let mut p = Perception::new(PerceptionParams::default()).expect("default parameters are valid");
        p.set_tool_hint(tool);
        g.bench_function(stage, |b| b.iter(|| p.perceive_cloud(&cloud, None).expect("perceives")));
    }
    g.finish();
}

criterion_group!(benches, bench_real);
criterion_main!(benches);
