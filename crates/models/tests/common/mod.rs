//! Reading the dynamics fixtures (shared by tests/gnn.rs and benches/dynamics.rs).
#![allow(dead_code)]
use nalgebra::Point3;
use std::path::Path;

/// An npy file's float32 values and shape.
pub fn read_npy(path: &Path) -> (Vec<f32>, Vec<u64>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().to_vec();
    (npy.into_vec::<f32>().unwrap(), shape)
}

/// Flat xyz values as points.
pub fn points(v: &[f32]) -> Vec<Point3<f32>> {
    v.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect()
}

/// A fixture folder's input: the dough (`dough.npy`) and the tool's keyframes (`tool.npy`).
pub fn inputs(dir: &Path) -> (Vec<Point3<f32>>, Vec<Vec<Point3<f32>>>) {
    let (dough, _) = read_npy(&dir.join("dough.npy"));
    let (tool, shape) = read_npy(&dir.join("tool.npy"));
    let per = (shape[1] * 3) as usize;
    (points(&dough), tool.chunks_exact(per).map(points).collect())
}
