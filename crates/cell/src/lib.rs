//! `robocook-cell`: what the executive asks of a robot cell, simulated or real, and how it asks across processes.
//! The [`Cell`] trait is implemented by the simulated cell in this process and [`Perturbed`] (the same with its
//! dough perturbed between actions, [`sim`]) and by [`ipc::IpcCell`], a cell in another process over iceoryx2 shared
//! memory, whose other end is [`ipc::serve`]. Each command answers done or the [`Failure`] that ended it; the
//! failures travel the IPC as a [`FailureCode`] with their data.
#![warn(missing_docs)]

mod failure;
pub mod ipc;
pub mod sim;

pub use failure::{Failure, FailureCode};
pub use robocook_core::Action;
pub use sim::Perturbed;

use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, FrameRef, RobotSnapshot};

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
    /// Clears the scraps of the last cut off the table: the knife's excess, the ring around the circle cutter's
    /// skin (a person does it in the real cell; the robot waits, the tool lifted). A cell that cannot (none was
    /// cut) fails it as the action it follows.
    fn clear_scraps(&mut self) -> Result<(), Failure>;
}
