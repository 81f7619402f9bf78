// Each target uses one of these; the others are dead code in its binary.
#![allow(dead_code)]
//! What each fuzz target does with its input, shared by the targets (`fuzz_targets/*.rs`, `cargo fuzz`) and by the
//! test that runs every committed corpus and regression file through them on stable
//! (`crates/executive/tests/fuzz_corpus.rs`). Each reader must return an error or a value, never panic; each check
//! returns whether the input was read, so that the test can hold the seeds to being valid.
use std::path::PathBuf;

/// A scratch path of this process's for the readers that take a file.
fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("robocook-fuzz-{}-{name}", std::process::id()))
}

/// `robocook_core::io::read_ply`.
pub fn ply(data: &[u8]) -> bool {
    let path = scratch("cloud.ply");
    std::fs::write(&path, data).expect("the input is written");
    let Ok(cloud) = robocook_core::io::read_ply(&path) else { return false };
    assert!(cloud.colors.as_ref().is_none_or(|c| c.len() == cloud.len()));
    true
}

/// The `.npy` readers (initial doughs, targets, synthetic shards): values whose count is the shape's product.
pub fn npy(data: &[u8]) -> bool {
    let _ = robocook_core::io::npy_points_from_bytes(data);
    let Ok((shape, values)) = robocook_core::io::npy_f32_from_bytes(data) else { return false };
    assert_eq!(shape.iter().product::<usize>(), values.len());
    true
}

fn split<'a>(data: &'a [u8], sep: &[u8]) -> (&'a [u8], &'a [u8]) {
    match data.windows(sep.len()).position(|w| w == sep) {
        Some(i) => (&data[..i], &data[i + sep.len()..]),
        None => (data, &[]),
    }
}

/// `robocook_core::frame::read_frame` on a frame directory made of the input: up to the first `\n--\n` it is
/// `frame.json`, up to the next `d.png`, the rest `c.png` (the seeds' frame.json names those two files); a frame
/// read has images of its intrinsics' size.
pub fn frame_dir(data: &[u8]) -> bool {
    let dir = scratch("frame");
    std::fs::create_dir_all(&dir).expect("the folder is made");
    let (json, rest) = split(data, b"\n--\n");
    let (depth, color) = split(rest, b"\n--\n");
    for (name, bytes) in [("frame.json", json), ("d.png", depth), ("c.png", color)] {
        std::fs::write(dir.join(name), bytes).expect("the input is written");
    }
    let Ok(frame) = robocook_core::frame::read_frame(&dir) else { return false };
    for v in &frame.views {
        let px = v.intrinsics.width as usize * v.intrinsics.height as usize;
        assert_eq!((v.depth_mm.len(), v.color.len()), (px, px));
    }
    true
}

/// The recording readers, `robocook_record::read_run` and `read_frames`: what the file holds, up to where it is cut
/// short.
pub fn mcap(data: &[u8]) -> bool {
    let path = scratch("run.mcap");
    std::fs::write(&path, data).expect("the input is written");
    let _ = robocook_record::read_frames(&path);
    let Ok(run) = robocook_record::read_run(&path) else { return false };
    assert!(run.counts.values().sum::<usize>() >= run.transitions.len() + run.actions.len());
    true
}

/// The cell's configuration (`--cell-config`) and a material (`--material FILE`) from any text: whether either read.
pub fn toml(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else { return false };
    let config = robocook_sim::cell::CellConfig::from_toml(text, "fuzz.toml").is_ok();
    let material = robocook_sim::material::Material::from_toml(text, "fuzz.toml").is_ok();
    config || material
}

/// A plain-number `#[repr(C)]` value from the front of `data` (zeros where `data` ends first), and what follows.
fn take<T: Copy + Default>(data: &[u8]) -> (T, &[u8]) {
    let n = std::mem::size_of::<T>();
    let mut value = T::default();
    let have = n.min(data.len());
    // SAFETY: T is one of the IPC's #[repr(C)] wire types, made of integers and floats only, for which every bit
    // pattern is a value; at most size_of::<T>() bytes are copied into it.
    unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), (&raw mut value).cast::<u8>(), have) };
    (value, &data[have..])
}

/// The IPC's wire types as the other process's bytes: a frame header, a response and a request as their layouts
/// hold them, then the frame's payload. `read_frame` checks every offset against the payload; the response's
/// failure and robot state and the request's command decode or are refused. Whether the frame read.
pub fn ipc(data: &[u8]) -> bool {
    use robocook_cell::ipc::{FrameHeader, Request, Response, read_frame};
    let (header, rest) = take::<FrameHeader>(data);
    let (response, rest) = take::<Response>(rest);
    let (request, payload) = take::<Request>(rest);
    let _ = response.failure();
    let _ = response.robot.snapshot();
    let _ = request.command();
    let Ok(frame) = read_frame(&header, payload) else { return false };
    assert_eq!(frame.views.len(), header.n_views as usize);
    true
}
