//! How long a four-camera frame takes to reach the executive over the IPC contract (`docs/ipc.md`): a cell served on
//! another thread renders nothing (it hands out a prepared frame), so what is timed is the contract's own work: the
//! observe request, the frame written into shared memory, the response, and the frame read back into a
//! `CameraFrame` on the executive's side. Prints a table of medians.
//!
//! `cargo run --release -p robocook-executive --example bench_ipc [FRAMES]` (bench/ipc.sh runs it).
use nalgebra::Isometry3;
use robocook_cell::Cell;
use robocook_cell::Failure;
use robocook_cell::ipc::{IpcCell, Names, ServeOptions, frame_bytes, serve};
use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView, RobotSnapshot};
use robocook_core::{Action, ToolKind};
use std::time::{Duration, Instant};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// A cell whose camera frame is ready-made: its observe only moves the frame out (a clone would be timed as the
/// cell's own work and subtracted anyway; the next frame is prepared after the response, off the clock).
struct PreparedCell {
    frame: Option<CameraFrame>,
    size: (u32, u32),
    id: u64,
}

fn frame(size: (u32, u32), id: u64) -> CameraFrame {
    let (w, h) = size;
    let n = (w * h) as usize;
    let views = (0..4)
        .map(|c| CameraView {
            name: format!("cam{c}"),
            intrinsics: CameraIntrinsics {
                width: w,
                height: h,
                fx: 900.0,
                fy: 900.0,
                cx: w as f32 / 2.0,
                cy: h as f32 / 2.0,
            },
            world_from_camera: Isometry3::identity(),
            depth_mm: (0..n).map(|i| (i % 4000) as u16 + c).collect(),
            color: (0..n).map(|i| [i as u8, c as u8, 7]).collect(),
        })
        .collect();
    CameraFrame { timestamp_s: id as f64, frame_id: id, views, robot: None }
}

impl Cell for PreparedCell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        self.id += 1;
        let mut f = self.frame.take().unwrap_or_else(|| frame(self.size, self.id));
        f.frame_id = self.id;
        Ok(f)
    }
    fn robot(&self) -> RobotSnapshot {
        RobotSnapshot { ee_pose: Isometry3::identity(), gripper_width_m: 0.0, tool: None }
    }
    fn fetch(&mut self, _: ToolKind) -> Result<(), Failure> {
        // used as "prepare the next frame": off the observe's clock
        self.frame = Some(frame(self.size, self.id + 1));
        Ok(())
    }
    fn put_back(&mut self) -> Result<(), Failure> {
        Ok(())
    }
    fn act(&mut self, _: &Action) -> Result<(), Failure> {
        Ok(())
    }
    fn lift(&mut self) -> Result<(), Failure> {
        Ok(())
    }
    fn clear_scraps(&mut self) -> Result<(), Failure> {
        Ok(())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(30);
    println!(
        "{:<14} {:>9} {:>13} {:>12} {:>9} {:>11}",
        "cameras", "MB/frame", "observe (ms)", "cell's (ms)", "IPC (ms)", "lent (ms)"
    );
    for size in [(640u32, 360u32), (1280, 720)] {
        let names = Names::with_prefix(&format!("robocook-bench-{}-{}", std::process::id(), size.0)).unwrap();
        let served = names.clone();
        let server = std::thread::spawn(move || {
            let mut cell = PreparedCell { frame: None, size, id: 0 };
            let opts = ServeOptions {
                initial_frame_bytes: 4 * (size.0 * size.1) as usize * 5,
                verbose: false,
                faults: Vec::new(),
            };
            serve(&mut cell, &served, &opts).unwrap()
        });
        let mut client = IpcCell::connect(&names, Duration::from_secs(20)).unwrap();
        let (mut total, mut cell_part, mut ipc, mut lent) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut bytes = 0;
        for i in 0..n + 10 {
            client.fetch(ToolKind::PressSquare).unwrap(); // prepares the next frame, untimed
            let t = Instant::now();
            let f = client.observe().unwrap();
            let dt = t.elapsed().as_secs_f64() * 1e3;
            let busy = client.last_busy().as_secs_f64() * 1e3;
            bytes = frame_bytes(&f);
            // the same, the frame lent in place (as the closed loop's perception takes it)
            client.fetch(ToolKind::PressSquare).unwrap();
            let t = Instant::now();
            let mut pixels = 0;
            client.observe_with(&mut |f| pixels = f.views.iter().map(|v| v.depth_mm.len()).sum()).unwrap();
            let dt_lent = t.elapsed().as_secs_f64() * 1e3 - client.last_busy().as_secs_f64() * 1e3;
            assert_eq!(pixels, 4 * (size.0 * size.1) as usize);
            if i >= 10 {
                // the first frames grow the shared memory and warm the pages
                total.push(dt);
                cell_part.push(busy);
                ipc.push(dt - busy);
                lent.push(dt_lent);
            }
        }
        client.stop_cell().unwrap();
        server.join().unwrap();
        println!(
            "{:<14} {:>9.1} {:>13.2} {:>12.2} {:>9.2} {:>11.2}",
            format!("4 x {}x{}", size.0, size.1),
            bytes as f64 / 1e6,
            median(total),
            median(cell_part),
            median(ipc),
            median(lent)
        );
    }
    println!(
        "\nmedians over {n} frames; IPC = observe (a CameraFrame of its own) - the cell's own part (moving its \
         prepared frame out); lent = the same with the frame lent in place from the shared memory (observe_with, \
         what the closed loop's perception reads)"
    );
}
