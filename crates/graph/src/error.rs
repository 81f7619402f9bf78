//! Errors of the graph and metrics functions.

/// Bad input to a graph, sampling or metric function.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// A point set that must not be empty is empty.
    #[error("{what} is empty")]
    Empty {
        /// Which set.
        what: &'static str,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what}: point {index} is not finite")]
    NonFinite {
        /// Which set.
        what: &'static str,
        /// Index of the first bad point.
        index: usize,
    },
    /// Two sets that must have the same size do not (exact EMD pairs points one to one).
    #[error("size mismatch: {a} vs {b} points (exact EMD needs equal sizes)")]
    SizeMismatch {
        /// Size of the first set.
        a: usize,
        /// Size of the second set.
        b: usize,
    },
    /// A per-item array does not have one entry per item.
    #[error("{what}: {got} entries, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of items.
        expected: usize,
    },
    /// A value lies outside its allowed range.
    #[error("{what}: {value} is out of range ({range})")]
    OutOfRange {
        /// Which value.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        range: &'static str,
    },
    /// A radius or count that must be positive is not.
    #[error("{what} must be positive, got {value}")]
    NotPositive {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Checks a point set: non-empty and finite.
pub fn check_points(what: &'static str, pts: &[nalgebra::Point3<f32>]) -> Result<(), GraphError> {
    if pts.is_empty() {
        return Err(GraphError::Empty { what });
    }
    match pts.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        Some(index) => Err(GraphError::NonFinite { what, index }),
        None => Ok(()),
    }
}
