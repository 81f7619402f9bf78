//! `robocook-executive`: what drives a cell through a task: the tool-switching state machine ([`state`]), the
//! [`cell::Cell`] trait (implemented by the simulated cell, by [`cell::Perturbed`], the simulated cell with its dough
//! perturbed between actions, and by [`ipc::IpcCell`], a cell in another process), the
//! IPC contract over iceoryx2 and its server ([`ipc`]), the closed loop that drives a cell with perception and a
//! planner ([`driver`]), the MCAP recording of a run ([`record`]), and the real-data check of a predictor against
//! the real captures ([`real_check`]), the dumpling's success check ([`dumpling`]), and the training samples of a
//! dynamics model from a data-collection episode ([`dataset`]).
#![warn(missing_docs)]

pub mod cell;
pub mod dataset;
pub mod driver;
pub mod dumpling;
pub mod ipc;
pub mod real_check;
pub mod record;
pub mod state;
