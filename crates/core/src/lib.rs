//! Shared vocabulary of RoboCook-rs.
//!
//! Everything the other crates agree on: point clouds ([`PointCloud`]), poses (`Isometry3<f32>`, world frame,
//! metres, z up, table at z = 0), triangle meshes ([`TriMeshData`]), the catalogue of the 15 RoboCook tools and the
//! dumpling mold ([`tool`]), the on-disk camera-frame format ([`frame`]), small file formats ([`io`]) and where the
//! real data is ([`data`]).
//! No heavy dependencies: no physics, no Python, no command-line parsing.
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod data;
pub mod error;
pub mod frame;
pub mod io;
pub mod mesh;
pub mod point_cloud;
pub mod pose;
pub mod tool;

pub use error::CoreError;
pub use mesh::TriMeshData;
pub use point_cloud::PointCloud;
pub use tool::{Action, ToolCategory, ToolKind, ToolSpec};

/// Re-export so downstream crates use the same nalgebra.
pub use nalgebra;
