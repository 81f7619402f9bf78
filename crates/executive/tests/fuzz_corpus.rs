//! Every committed fuzz input through its target's check (`fuzz/checks.rs`, the code the `cargo fuzz` targets run),
//! on stable: the seeds of `fuzz/corpus/<target>/` must be read (they are valid inputs the fuzzer mutates from),
//! and every input of `fuzz/regressions/<target>/` (each a crash the fuzzer found, kept once mended) must be
//! answered without a panic.
use std::path::Path;

#[path = "../../../fuzz/checks.rs"]
mod checks;

type Check = fn(&[u8]) -> bool;

const TARGETS: [(&str, Check); 6] = [
    ("ply", checks::ply),
    ("npy", checks::npy),
    ("frame_dir", checks::frame_dir),
    ("mcap", checks::mcap),
    ("toml", checks::toml),
    ("ipc", checks::ipc),
];

fn inputs(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files
}

#[test]
fn every_seed_is_read_and_every_regression_is_answered_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    for (target, check) in TARGETS {
        let seeds = inputs(&root.join("corpus").join(target));
        assert!(!seeds.is_empty(), "{target}: no seed in fuzz/corpus/{target}");
        for seed in seeds {
            assert!(check(&std::fs::read(&seed).unwrap()), "{} is not read", seed.display());
        }
        for input in inputs(&root.join("regressions").join(target)) {
            check(&std::fs::read(&input).unwrap());
        }
    }
}
