//! `robocook-record`: what a run leaves behind and what the models learn from. [`recording`] writes a run as one
//! MCAP file on JSON channels with Foxglove's schemas and reads it back ([`read_run`] by topic, [`read_frames`] whole
//! camera frames); [`dataset`] turns a data-collection episode (`robocook collect`) into a dynamics model's training
//! samples. The Python module reads and writes the same files through this crate alone (no IPC, no CLI).
#![warn(missing_docs)]

pub mod dataset;
pub mod recording;

pub use dataset::{DatasetError, Sample, episode_samples, keyframe_indices};
pub use recording::{RecordError, RecordedFrame, Recorder, Run, TransitionRecord, read_frames, read_run};
