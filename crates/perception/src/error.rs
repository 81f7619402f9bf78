//! Errors of the perception pipeline. Each names the stage and what to check.

/// Why a perception stage could not produce its output.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    /// The input (or a stage's output) holds no point. Check the crop box, the cameras' extrinsics and the lighting.
    #[error("no points left after stage '{stage}' (check the crop box, extrinsics and colour thresholds)")]
    EmptyCloud {
        /// The stage after which nothing was left.
        stage: &'static str,
    },
    /// A point is NaN or infinite: the input is corrupt.
    #[error("point {index} of the input is not finite")]
    NonFinitePoint {
        /// Index of the first bad point.
        index: usize,
    },
    /// Fewer dough-coloured points than a reconstruction needs: no dough in view, or hidden behind the tool.
    #[error(
        "only {found} dough points after stage '{stage}', at least {needed} needed (is the dough in view, or hidden by the tool?)"
    )]
    TooFewDoughPoints {
        /// The stage.
        stage: &'static str,
        /// Points found.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// Colours are missing although colour segmentation is on.
    #[error("the cloud has no colours, but colour segmentation needs them")]
    MissingColors,
    /// Arrays that must have one entry per point do not.
    #[error("{what}: {got} entries for {points} points")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of points.
        points: usize,
    },
    /// A parameter is out of its range.
    #[error("parameter {name} = {value} is invalid: {why}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        why: &'static str,
    },
    /// The watertight reconstruction produced no closed surface (too few or degenerate points).
    #[error("reconstruction '{method}' failed: {reason}")]
    Reconstruction {
        /// Poisson or alpha shape.
        method: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// A camera image does not match its intrinsics.
    #[error("camera {camera}: {reason}")]
    BadCamera {
        /// Camera name.
        camera: String,
        /// What is wrong.
        reason: String,
    },
}
