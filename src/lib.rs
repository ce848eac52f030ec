//! sphlab: weakly-compressible SPH for free-surface flows.
#![doc = "(crate tutorial: written with the solver)"]

pub mod boundary;
pub mod case;
pub mod eos;
pub mod kernel;
pub mod neighbours;
pub mod output;
pub mod particles;
pub mod physics;
pub mod real;
pub mod run;
pub mod scene;
pub mod solver;
pub mod viscosity;

pub use real::Real;
pub use sphlab_dimensions::{Tensor, Vector};
