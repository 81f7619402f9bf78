//! `robocook-executive`: what drives a cell through a task. So far the tool-switching state machine ([`state`]); the
//! `Cell` trait and its implementations, the IPC contract and the recording follow (issue 5).
#![warn(missing_docs)]

pub mod state;
