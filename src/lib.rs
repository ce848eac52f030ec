//! sphlab: weakly-compressible SPH for free-surface flows.
#![doc = "(crate tutorial: written with the solver)"]

pub mod kernel;
pub mod output;
pub mod real;

pub use real::Real;
pub use sphlab_dimensions::{Tensor, Vector};
