//! Normals by principal component analysis: the shared implementation in `robocook-graph`.
pub use robocook_graph::normals::pca_normals;
