//! `robocook-executive`: what drives a cell through a task: the tool-switching state machine ([`state`]), the
//! [`cell::Cell`] trait (implemented by the simulated cell and by [`ipc::IpcCell`], a cell in another process), the
//! IPC contract over iceoryx2 and its server ([`ipc`]), the closed loop that drives a cell with perception and a
//! planner ([`driver`]), and the MCAP recording of a run ([`record`]).
#![warn(missing_docs)]

pub mod cell;
pub mod driver;
pub mod ipc;
pub mod record;
pub mod state;
