//! The simulated RoboCook cell: the dough, the four cameras, the Panda with the tool rack, and the cell that steps
//! them together ([`cell`]: fetch a tool, act on the dough through the inverse kinematics, put the tool back).
//!
//! The dough: a 3D MLS-MPM solver (Hu et al. 2018) with fixed-corotated elasticity and von Mises
//! plasticity on the logarithm of the singular values, as PlasticineLab does, parallel with rayon and deterministic
//! whatever the thread count ([`mpm`]); materials in TOML ([`material`]); the table and the tools acting on the dough
//! as moving signed-distance boundaries with friction, the tools as parry shapes ([`boundary`]). Written here rather
//! than taken from a crate: no maintained Rust crate offers MLS-MPM with plasticity and moving SDF boundaries, and the
//! solver is small (a few hundred lines) and the place where this project's speed is decided.
//!
//! Units are SI (metres, seconds, kilograms, pascals) in the cell; the solver itself is unit-agnostic, so the Taichi
//! peer's normalised scene (a unit cube, E = 5e3, density 1) runs on it unchanged for the side-by-side benchmark.
#![warn(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x > 0.0)` also rejects NaN

pub mod arm;
pub mod boundary;
pub mod camera;
pub mod cell;
pub mod dough;
pub mod error;
pub mod identify;
pub mod material;
pub mod mpm;
pub mod packing;
pub mod rigid;
pub mod scene;
pub mod surface;
pub mod svd3;

pub use boundary::{RigidBoundary, Table};
pub use error::{Bounds, SimError};
pub use material::Material;
pub use mpm::{Blade, BladeShape, Grid, Mpm, MpmParams};
