//! The IPC contract end to end in one process: a cell served on one thread, the executive's client on another.
//! (The cell killed in another process: `tests/cli.rs`.)
use nalgebra::{Isometry3, Vector3};
use robocook_cell::Cell;
use robocook_cell::Failure;
use robocook_cell::ipc::{IpcCell, Names, ServeOptions, serve};
use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView, RobotSnapshot};
use robocook_core::{Action, ToolKind};
use std::time::Duration;

/// A cell that keeps the tool accounting and renders a small, known frame.
struct FakeCell {
    held: Option<ToolKind>,
    frames: u64,
}

fn view(name: &str, w: u32, h: u32, seed: u16) -> CameraView {
    let n = (w * h) as usize;
    CameraView {
        name: name.into(),
        intrinsics: CameraIntrinsics { width: w, height: h, fx: 400.0, fy: 401.0, cx: w as f32 / 2.0, cy: 3.5 },
        world_from_camera: Isometry3::new(Vector3::new(0.4, -0.1, 0.5), Vector3::new(0.1, 2.9, -0.3)),
        depth_mm: (0..n).map(|i| (i as u16).wrapping_mul(7).wrapping_add(seed)).collect(),
        color: (0..n).map(|i| [i as u8, (i / 3) as u8, seed as u8]).collect(),
    }
}

impl Cell for FakeCell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        self.frames += 1;
        let views = vec![view("cam0", 32, 8, 1), view("cam1", 16, 16, 2), view("a-long-camera-name", 8, 4, 3)];
        Ok(CameraFrame {
            timestamp_s: 1.25 * self.frames as f64,
            frame_id: self.frames,
            views,
            robot: Some(self.robot()),
        })
    }
    fn robot(&self) -> RobotSnapshot {
        let ee = Isometry3::new(Vector3::new(0.3, 0.0, 0.4), Vector3::new(3.1, 0.0, 0.2));
        RobotSnapshot { ee_pose: ee, gripper_width_m: 0.05, tool: self.held }
    }
    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        if self.held.is_some() {
            return Err(Failure::GraspFailed { tool, reason: "the gripper is not empty".into() });
        }
        if tool == ToolKind::Hook {
            return Err(Failure::ToolMissing { tool });
        }
        self.held = Some(tool);
        Ok(())
    }
    fn put_back(&mut self) -> Result<(), Failure> {
        self.held = None;
        Ok(())
    }
    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        if self.held != Some(action.tool) {
            return Err(Failure::ActionFailed {
                tool: Some(action.tool),
                reason: format!("not holding it ({:?})", action.params),
            });
        }
        Ok(())
    }
    fn lift(&mut self) -> Result<(), Failure> {
        Ok(())
    }
    fn clear_scraps(&mut self) -> Result<(), Failure> {
        Ok(())
    }
}

#[test]
fn every_command_crosses_the_process_boundary_intact() {
    let names = Names::with_prefix(&format!("robocook-test-{}", std::process::id())).unwrap();
    let served = names.clone();
    let server = std::thread::spawn(move || {
        let mut cell = FakeCell { held: None, frames: 0 };
        serve(&mut cell, &served, &ServeOptions::default()).unwrap()
    });
    let mut client = IpcCell::connect(&names, Duration::from_secs(20)).expect("the served cell answers");
    assert_eq!(client.robot().tool, None);

    // frames arrive exactly as rendered (the fake renders the same content for the same id)
    let mut reference = FakeCell { held: None, frames: 0 };
    for _ in 0..3 {
        let got = client.observe().unwrap();
        let mut want = reference.observe().unwrap();
        assert_eq!(got.frame_id, want.frame_id);
        assert_eq!(got.timestamp_s, want.timestamp_s);
        // names are carried up to 16 bytes
        want.views[2].name.truncate(16);
        for (g, w) in got.views.iter().zip(&want.views) {
            assert_eq!(
                (&g.name, &g.intrinsics, &g.depth_mm, &g.color),
                (&w.name, &w.intrinsics, &w.depth_mm, &w.color)
            );
            assert!((g.world_from_camera.to_homogeneous() - w.world_from_camera.to_homogeneous()).norm() < 1e-5);
        }
        assert_eq!(got.views.len(), 3);
        let r = got.robot.unwrap();
        assert!((r.ee_pose.translation.vector - Vector3::new(0.3, 0.0, 0.4)).norm() < 1e-6);
    }

    // lent in place from the shared memory: the same images
    let mut lent = None;
    client.observe_with(&mut |f| lent = Some(f.to_frame())).unwrap();
    let (lent, mut want) = (lent.unwrap(), reference.observe().unwrap());
    want.views[2].name.truncate(16);
    assert_eq!(lent.frame_id, want.frame_id);
    for (g, w) in lent.views.iter().zip(&want.views) {
        assert_eq!((&g.name, &g.depth_mm, &g.color), (&w.name, &w.depth_mm, &w.color));
    }

    // commands and their failures, reasons and tools included
    client.fetch(ToolKind::PressSquare).unwrap();
    assert_eq!(client.robot().tool, Some(ToolKind::PressSquare));
    let act = Action { tool: ToolKind::PressSquare, params: vec![0.01, -0.02, 0.5] };
    client.act(&act).unwrap();
    let wrong = Action { tool: ToolKind::RollerLarge, params: vec![0.25] };
    assert_eq!(
        client.act(&wrong),
        Err(Failure::ActionFailed { tool: Some(ToolKind::RollerLarge), reason: "not holding it ([0.25])".into() })
    );
    assert_eq!(
        client.fetch(ToolKind::CutterPlanar),
        Err(Failure::GraspFailed { tool: ToolKind::CutterPlanar, reason: "the gripper is not empty".into() })
    );
    client.lift().unwrap();
    client.put_back().unwrap();
    assert_eq!(client.robot().tool, None);
    assert_eq!(client.fetch(ToolKind::Hook), Err(Failure::ToolMissing { tool: ToolKind::Hook }));
    let too_many = Action { tool: ToolKind::PressSquare, params: vec![0.0; 17] };
    assert!(matches!(client.act(&too_many), Err(Failure::ActionFailed { .. })));

    client.stop_cell().unwrap();
    let report = server.join().unwrap();
    assert!(report.stopped_by_request);
    assert_eq!(report.frames, 4);
    // the cell is gone: the next command fails as a lost cell, promptly
    let t = std::time::Instant::now();
    assert!(matches!(client.lift(), Err(Failure::CellGone { .. })));
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
}

#[test]
fn connecting_without_a_cell_says_so() {
    let names = Names::with_prefix(&format!("robocook-none-{}", std::process::id())).unwrap();
    let e = IpcCell::connect(&names, Duration::from_millis(200)).err().expect("nothing serves");
    assert!(e.to_string().contains("robocook cell serve"), "{e}");
    assert!(matches!(Names::with_prefix("bad prefix/"), Err(robocook_cell::ipc::IpcError::BadPrefix { .. })));
}
