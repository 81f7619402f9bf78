//! `robocook-executive`: what drives a cell through a task: the tool-switching state machine ([`state`]), the
//! [`cell::Cell`] trait (implemented by the simulated cell), and the closed loop that drives one with perception and
//! a planner ([`driver`]). The IPC client and server and the recording follow (issue 5).
#![warn(missing_docs)]

pub mod cell;
pub mod driver;
pub mod record;
pub mod state;
