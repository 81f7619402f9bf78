//! Recordings in the first encoding (every message JSON, images as base64 PNG inside it) keep reading as they read
//! when they were written, whatever the recorder writes later (issue 31 changes it): two small files made by today's
//! commands, committed in `fixtures/json_v1`, and what the readers make of them, pinned.
//! - `press_square_episode.mcap`: `robocook collect --tool press_square --episodes 1 --sequences 1 --dx 0.008
//!   --camera-size 96x54` (episode 0);
//! - `run_letter_R.mcap`: `robocook run letter R --dx 0.008 --camera-size 96x54 --record ...`.
use robocook_record::{read_frames, read_run};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/json_v1").join(name)
}

/// FNV-1a over bytes: the decoded content, pinned in one number.
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// The clouds' coordinates, in order, in one number.
fn digest_clouds(clouds: &[(f64, Vec<nalgebra::Point3<f32>>)]) -> u64 {
    fnv(clouds.iter().flat_map(|(_, p)| p.iter().flat_map(|q| q.coords.iter().flat_map(|c| c.to_le_bytes()))))
}

fn digest_frames(path: &Path) -> (usize, u64) {
    let frames = read_frames(path).unwrap();
    let mut bytes = Vec::new();
    for f in &frames {
        for v in &f.frame.views {
            bytes.extend(v.name.bytes());
            bytes.extend(v.depth_mm.iter().flat_map(|d| d.to_le_bytes()));
            bytes.extend(v.color.iter().flatten().copied());
            bytes.extend(v.world_from_camera.translation.vector.iter().flat_map(|c| c.to_le_bytes()));
            bytes.extend(
                [v.intrinsics.fx, v.intrinsics.fy, v.intrinsics.cx, v.intrinsics.cy]
                    .iter()
                    .flat_map(|c| c.to_le_bytes()),
            );
        }
        if let Some(m) = &f.mark {
            bytes.extend(m.to_string().bytes());
        }
    }
    (frames.len(), fnv(bytes))
}

#[test]
fn a_collection_episode_in_the_first_encoding_reads_as_it_did() {
    let path = fixture("press_square_episode.mcap");
    let run = read_run(&path).unwrap();
    assert!(run.cut_short.is_none());
    assert_eq!(run.actions.len(), 1);
    assert_eq!(run.actions[0]["tool"], "press_square");
    assert_eq!(
        run.actions[0]["params"],
        serde_json::json!([-0.00204470194876194, 0.00044187717139720917, 0.016582857817411423])
    );
    assert_eq!(run.true_particles.len(), 2, "before the action and after it");
    let particles = digest_clouds(&run.true_particles);
    let (frames, images) = digest_frames(&path);
    eprintln!(
        "{} marks, {} images, {frames} frames, particles {particles:#018x}, frames {images:#018x}, action {}",
        run.marks.len(),
        run.images.len(),
        run.actions[0]
    );
    assert_eq!(run.marks.len(), frames);
    assert_eq!(run.images.len(), 8 * frames);
    assert_eq!((frames, particles, images), EPISODE);
}

#[test]
fn a_run_recording_in_the_first_encoding_reads_as_it_did() {
    let path = fixture("run_letter_R.mcap");
    let run = read_run(&path).unwrap();
    assert!(run.cut_short.is_none());
    let transitions: Vec<String> =
        run.transitions.iter().map(|t| format!("{}:{}>{}", t["from"], t["event"], t["to"]).replace('"', "")).collect();
    assert_eq!(transitions.first().map(String::as_str), Some("idle:start>perceiving"));
    assert_eq!(transitions.last().map(String::as_str), Some("returning_tool:tool_returned>done"));
    let tools: Vec<&str> = run.actions.iter().map(|a| a["tool"].as_str().unwrap()).collect();
    assert_eq!(tools, ["gripper_sym_rod", "punch_circle"]);
    let particles = digest_clouds(&run.particles);
    let (frames, images) = digest_frames(&path);
    eprintln!(
        "{} transitions, {} clouds, {frames} frames, particles {particles:#018x}, frames {images:#018x}",
        transitions.len(),
        run.particles.len()
    );
    assert_eq!((transitions.len(), run.particles.len(), frames, particles, images), RUN);
}

/// Frames, the true particles' digest and the frames' digest of the episode, as the first encoding's reader reads it.
const EPISODE: (usize, u64, u64) = (25, 0x861b_0ae8_dd57_ef27, 0x6a96_11e5_3636_2ba7);
/// Transitions, particle clouds, frames and the two digests of the run.
const RUN: (usize, usize, usize, u64, u64) = (15, 3, 3, 0x285c_255f_20df_e32e, 0xf249_86e3_e7af_898e);
