//! Writes a small recording with every kind of message the readers decode (a transition with its action, perceived
//! and true particles, the robot's state, a collection mark, one camera frame of 16 x 9 pixels), a seed of the
//! `mcap` fuzz target: `cargo run -p robocook-record --example fuzz_seed -- OUT.mcap` (fuzz/make_seeds.py runs it).
use nalgebra::{Isometry3, Point3};
use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView, RobotSnapshot};
use robocook_core::{Action, ToolKind};
use robocook_record::{Recorder, TransitionRecord};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).ok_or("usage: fuzz_seed OUT.mcap")?;
    let mut r = Recorder::create(std::path::Path::new(&out))?;
    let action = Action { tool: ToolKind::GripperSymRod, params: vec![0.0, 0.5, 0.01] };
    let plan =
        TransitionRecord { from: "planning", event: "planned", to: "acting", failure: None, planned: Some(&action) };
    r.transition(&plan, 0.1)?;
    let points: Vec<Point3<f32>> = (0..10).map(|i| Point3::new(0.4 + i as f32 * 1e-3, 0.0, 0.01)).collect();
    r.particles(&points, 0.2)?;
    r.true_particles(&points[..4], 0.2)?;
    let robot = RobotSnapshot {
        ee_pose: Isometry3::translation(0.4, 0.0, 0.2),
        gripper_width_m: 0.03,
        tool: Some(action.tool),
    };
    r.robot(&robot, 0.3)?;
    r.mark(0, "start", 0, 0.0, 0.3)?;
    let (w, h) = (16, 9);
    let view = CameraView {
        name: "cam0".into(),
        intrinsics: CameraIntrinsics::d415(w, h),
        world_from_camera: Isometry3::translation(0.1, 0.2, 0.5),
        depth_mm: (0..w * h).map(|i| 400 + i as u16).collect(),
        color: (0..w * h).map(|i| [i as u8, 200, 90]).collect(),
    };
    let frame = CameraFrame { timestamp_s: 0.3, frame_id: 0, views: vec![view], robot: Some(robot) };
    r.frame(&frame.as_frame_ref(), 0.3)?;
    let done =
        TransitionRecord { from: "acting", event: "action_done", to: "perceiving", failure: None, planned: None };
    r.transition(&done, 0.4)?;
    r.finish()?;
    Ok(())
}
