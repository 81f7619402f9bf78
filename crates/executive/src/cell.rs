//! The `Cell` trait: what the executive asks of a robot cell, simulated or real. Nothing above it knows which one it
//! talks to. Each command answers done or the [`Failure`] that ended it.
use crate::state::{Action, Failure};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, FrameRef, RobotSnapshot};
use robocook_sim::SimError;

/// A robot cell: four RGB-D cameras, the arm, the tool rack.
pub trait Cell {
    /// The four cameras' frame of this instant.
    fn observe(&mut self) -> Result<CameraFrame, Failure>;
    /// The frame of this instant lent to `use_frame`, without a copy where the cell can (the IPC cell lends the
    /// shared memory the cell wrote; by default, [`Cell::observe`]'s frame).
    fn observe_with(&mut self, use_frame: &mut dyn FnMut(&FrameRef<'_>)) -> Result<(), Failure> {
        let frame = self.observe()?;
        use_frame(&frame.as_frame_ref());
        Ok(())
    }
    /// The arm's state.
    fn robot(&self) -> RobotSnapshot;
    /// Fetches `tool` from its rack slot (the gripper empty).
    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure>;
    /// Puts the held tool back in its slot.
    fn put_back(&mut self) -> Result<(), Failure>;
    /// Runs one action with the held tool.
    fn act(&mut self, action: &Action) -> Result<(), Failure>;
    /// Lifts the held tool clear of the cameras.
    fn lift(&mut self) -> Result<(), Failure>;
}

/// The simulated cell in this process: its actions end with the tool lifted to the travel height, above the
/// cameras' working volume, so [`Cell::lift`] has nothing left to do.
impl Cell for robocook_sim::cell::Cell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        Ok(robocook_sim::cell::Cell::observe(self))
    }

    fn robot(&self) -> RobotSnapshot {
        robocook_sim::cell::Cell::robot(self)
    }

    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        robocook_sim::cell::Cell::fetch(self, tool).map_err(|e| rack_failure(tool, e))
    }

    fn put_back(&mut self) -> Result<(), Failure> {
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        robocook_sim::cell::Cell::put_back(self).map_err(|e| rack_failure(tool, e))
    }

    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        let fail = |e: SimError| match e {
            SimError::Unreachable { .. } => Failure::Unreachable { reason: e.to_string() },
            e => Failure::ActionFailed { tool: action.tool, reason: e.to_string() },
        };
        if !robocook_sim::cell::is_simulated(action.tool) {
            return Err(Failure::ActionFailed {
                tool: action.tool,
                reason: robocook_sim::cell::not_simulated(action.tool),
            });
        }
        robocook_sim::cell::Cell::act(self, &action.params, |_, _| ()).map_err(fail)?;
        Ok(())
    }

    fn lift(&mut self) -> Result<(), Failure> {
        Ok(())
    }
}

fn rack_failure(tool: ToolKind, e: SimError) -> Failure {
    match e {
        SimError::Unreachable { .. } => Failure::Unreachable { reason: e.to_string() },
        e => Failure::GraspFailed { tool, reason: e.to_string() },
    }
}
