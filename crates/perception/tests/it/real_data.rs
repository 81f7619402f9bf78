//! The real-data check: on each real capture that has the original perception's output beside it, our 300 particles
//! are as close to the original's as two runs of the original are to each other (Chamfer <= 0.008 m, exact EMD
//! <= 0.0055 m). The data ships in `assets/robocook-real` (`robocook_core::data::real_data_dir`; ROBOCOOK_REAL_DATA points
//! elsewhere); the test fails loudly if it is missing.
use robocook_core::ToolKind;
use robocook_core::io::{read_npy_points, read_ply};
use robocook_graph::metrics::{chamfer, emd};
use robocook_perception::{Perception, PerceptionParams};
use std::path::PathBuf;

pub fn real_data_dir() -> PathBuf {
    robocook_core::data::real_data_dir()
}

/// (stage, the tool that acted before the capture (it selects the original's variants), Chamfer bound, EMD bound)
const STAGES: [(&str, Option<ToolKind>, f64, f64); 7] = [
    ("dumpling/000", None, 0.008, 0.0055),
    ("dumpling/001_cutter_planar", Some(ToolKind::CutterPlanar), 0.008, 0.0055),
    ("dumpling/002_gripper_sym_plane", Some(ToolKind::GripperSymPlane), 0.008, 0.0055),
    ("dumpling/003_press_square", Some(ToolKind::PressSquare), 0.008, 0.0055),
    ("dumpling/004_roller_large", Some(ToolKind::RollerLarge), 0.008, 0.0055),
    ("letters/R/stages/000", None, 0.008, 0.0055),
    ("letters/O/stages/000", None, 0.008, 0.0055),
];

#[test]
fn matches_the_original_perception_on_real_captures() {
    check_real_captures(PerceptionParams::default());
}

/// The reference's own values where the defaults depart from them (`PerceptionParams::reference`) stay as close.
#[test]
fn the_reference_settings_match_it_too() {
    check_real_captures(PerceptionParams::reference());
}

fn check_real_captures(params: PerceptionParams) {
    let root = real_data_dir();
    assert!(root.is_dir(), "real data not found at {} (set ROBOCOOK_REAL_DATA)", root.display());
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (stage, tool, cd_max, emd_max) in STAGES {
        let dir = root.join(stage);
        let cloud = read_ply(&dir.join("raw_4096_rgb.ply")).expect("real capture reads");
        let reference = read_npy_points(&dir.join("surface_300.npy")).expect("reference reads");
        let mut perception = Perception::new(params.clone()).unwrap();
        perception.set_tool_hint(tool);
        let out = perception.perceive_cloud(&cloud, None).expect("perceives");
        assert_eq!(out.particles.len(), 300, "{stage}");
        assert_eq!(out.normals.len(), 300, "{stage}");
        let cd = chamfer(&out.particles, &reference).unwrap();
        let e = emd(&out.particles, &reference).unwrap().mean_distance_m;
        report.push(format!("{stage:<32} CD {cd:.4} m  EMD {e:.4} m"));
        if cd > cd_max || e > emd_max {
            failures.push(format!("{stage}: CD {cd:.4} (<= {cd_max}), EMD {e:.4} (<= {emd_max})"));
        }
    }
    println!("{}", report.join("\n"));
    assert!(failures.is_empty(), "{failures:#?}\n{}", report.join("\n"));
}

#[test]
fn normals_point_out_of_the_dough() {
    let dir = real_data_dir().join("dumpling/000");
    let cloud = read_ply(&dir.join("raw_4096_rgb.ply")).unwrap();
    let out = Perception::new(PerceptionParams::default()).unwrap().perceive_cloud(&cloud, None).unwrap();
    let c = robocook_core::point_cloud::centroid(&out.particles).unwrap();
    let outward = out.particles.iter().zip(&out.normals).filter(|(p, n)| n.dot(&(*p - c)) > 0.0).count();
    assert!(outward >= 285, "{outward} of 300 normals point outward");
    for n in &out.normals {
        assert!((n.norm() - 1.0).abs() < 1e-4);
    }
}
