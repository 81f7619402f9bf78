//! `robocook-executive`: what drives a cell through a task, and the `robocook` command line over it.
//! - [`state`]: the tool-switching state machine; [`driver`]: the closed loop of state machine, [`Cell`]
//!   (`robocook-cell`), perception and planner; [`drive`]: that loop as a run shows it (progress, recording,
//!   pictures, Ctrl-C);
//! - [`tasks`]: the tasks `robocook run` drives, each in one module with its configuration;
//! - [`real_check`]: a predictor held against the real captures; [`collect`]: helpers of the data collection;
//! - [`render`]: pictures of particle clouds and camera frames;
//! - [`cli`]: the `robocook` program's subcommands, one file each; they parse arguments and print.
//!
//! The learned models run through `robocook_planner::model::ModelRuntime`, which the `robocook-torch` binary
//! (`robocook-models`) hands to [`cli::main`]; this crate never links libtorch.
//!
//! [`Cell`]: robocook_cell::Cell
#![warn(missing_docs)]

pub mod act;
pub mod cli;
pub mod collect;
pub mod drive;
pub mod driver;
pub mod eval;
pub mod identify;
pub mod policy_check;
pub mod real_check;
pub mod render;
pub mod soak;
pub mod state;
pub mod synth;
pub mod tasks;
