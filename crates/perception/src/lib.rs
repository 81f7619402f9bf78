//! RoboCook perception: four RGB-D views (or one merged coloured cloud) to 300 dough surface particles.
//!
//! The stages follow the reference pipeline (`shared/reference/robocook-parameters.md`, Perception), each a
//! function with its own parameters: [`rgbd::depth_to_points`], [`rgbd::fuse`], [`rgbd::crop`] (the two in one pass,
//! [`rgbd::fuse_cropped`], for camera views),
//! [`rgbd::segment_by_color`], voxel down-sampling ([`robocook_core::mesh::voxel_downsample`]),
//! [`outlier::remove_outliers_repeated`], the frame-consistency rule ([`consistency`]), the watertight
//! reconstruction ([`poisson`] or [`alpha_shape`], chosen per tool), inside sampling ([`inside`]), the voxel-column
//! concavity filter ([`concavity`]), tool-penetration removal ([`tool_removal`]), a second outlier pass, and the
//! surface: an alpha shape of the samples, Poisson-disk sampled to 300 points with outward normals ([`surface`]).
//! [`pipeline::Perception`] runs them in order and times each.
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod alpha_shape;
pub mod concavity;
pub mod consistency;
pub mod error;
pub mod grid;
pub mod inside;
pub mod normals;
pub mod outlier;
pub mod params;
pub mod pipeline;
pub mod poisson;
pub mod rgbd;
pub mod surface;
pub mod tool_removal;

pub use error::PerceptionError;
pub use params::{PerceptionParams, Reconstruction};
pub use pipeline::{Perceived, Perception, StageTiming, ToolState};
