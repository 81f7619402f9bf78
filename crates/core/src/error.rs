//! Errors of the core crate: reading and writing files, malformed inputs.
use std::path::PathBuf;

/// An error of the core crate. Each variant says what was wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A file could not be opened, read or written. Check the path and permissions.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A `.npy` file is not a float array of the expected shape.
    #[error("{path}: not a usable .npy array: {reason}")]
    Npy {
        /// The file concerned.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A `.ply` file could not be parsed (only `vertex` elements with x, y, z and optional colours are read).
    #[error("{path}: not a usable .ply point cloud: {reason}")]
    Ply {
        /// The file concerned.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// An STL mesh could not be parsed.
    #[error("STL mesh {name}: {reason}")]
    Stl {
        /// The mesh's name.
        name: String,
        /// What was wrong.
        reason: String,
    },
    /// A camera frame directory is missing a file or holds inconsistent data.
    #[error("camera frame {path}: {reason}")]
    Frame {
        /// The frame directory or file concerned.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// An array has the wrong shape.
    #[error("{what}: expected shape {expected}, got {got:?}")]
    Shape {
        /// Which array.
        what: String,
        /// The expected shape, e.g. "(N, 3)".
        expected: String,
        /// The shape given.
        got: Vec<usize>,
    },
    /// A tool name that is not in the catalogue.
    #[error("unknown tool '{name}'; known tools: {known}")]
    UnknownTool {
        /// The name given.
        name: String,
        /// The catalogue's names, comma separated.
        known: String,
    },
    /// A pose given as text or numbers could not be read.
    #[error("bad pose: {reason}")]
    Pose {
        /// What was wrong.
        reason: String,
    },
}

impl CoreError {
    /// Wraps an IO error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CoreError::Io { path: path.into(), source }
    }
}
