//! The shared geometry of RoboCook-rs training and inference: neighbour search, sampling and metrics.
//!
//! Every distance the planners and the training losses compute comes from here, in Rust and (through
//! `robocook._native`) in Python, so that the two never drift apart. Points are `Point3<f32>`, metres.
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod components;
pub mod error;
pub mod fps;
pub mod grid_index;
pub mod knn;
pub mod lap;
pub mod metrics;
pub mod normals;
pub mod radius_graph;
pub mod sampling;
mod simd;

pub use error::GraphError;
pub use knn::PointIndex;
pub use radius_graph::{
    EdgeIndex, GraphParams, RadiusGraph, Scene, edge_index, edge_index_serial, radius_graph, radius_graph_batch,
};
