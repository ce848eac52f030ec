//! # sphlab
//!
//! Weakly-compressible SPH (smoothed-particle hydrodynamics) for free-surface flows,
//! after the method of "Modelling dam break by SPH" (the source paper; its equations
//! are rendered in English in the project's `SPEC.md`): cubic-spline kernel, Tait
//! equation of state, continuity, momentum with the viscous stress tensor and
//! Monaghan's artificial viscosity, the paper's predictor–corrector with an adaptive
//! step, and Morris or Monaghan boundary particles.
//!
//! ## Vocabulary
//! - [`Real`]: the float type, `f32` or `f64`. Constants go through `T::lit(0.5)`.
//! - [`Vector<T, D>`]: an `nalgebra` column vector; `D` (2 or 3) is a const generic
//!   everywhere, so 2-D and 3-D build together.
//! - [`solver::Solver<T, D, K, B>`]: the solver, generic over precision, dimension,
//!   kernel `K` ([`kernel::CubicSpline`], [`kernel::WendlandC2`],
//!   [`kernel::QuinticSpline`]) and boundary model `B` ([`boundary::Morris1997`],
//!   [`boundary::Monaghan1994`], [`boundary::Reflective`]). The viscosity operator
//!   ([`viscosity::Viscosity`]) is picked once per pass.
//! - [`case::Case`]: a case file; [`simulation::build`] is the one place where its
//!   names (`precision = "f32"`, `kernel = "wendland_c2"`, …) become those types, and
//!   hands back a `Box<dyn` [`simulation::Simulation`]`>` that the run loop
//!   ([`run::drive`]), its observers and the verify studies talk to.
//!
//! ## A 2-D dam break in a few lines
//! ```
//! use sphlab::boundary::Morris1997;
//! use sphlab::case::{Case, DAM_BREAK_WET_BED};
//! use sphlab::kernel::CubicSpline;
//! use sphlab::setup::build_solver;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // The paper's wet-bed dam break at the coarse preset (35 particles across the
//! // 0.15 m column), with one override, as `--set` would give it.
//! let overrides = [("resolution.preset".to_owned(), "coarse".to_owned())];
//! let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)?;
//! let (mut solver, scene) = build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 1)?;
//! let t_end = 0.002;
//! solver.run_to(t_end)?; // steps in the solver's pool; the last one lands on t_end
//! let p = &solver.particles;
//! assert_eq!(solver.leaked_particles(), 0);
//! println!(
//!     "{} fluid, {} boundary particles, gate at x = {:?} m, {} steps, last dt = {:.2e} s",
//!     p.n_fluid, p.n_boundary(), scene.gate_x, solver.steps, solver.last_dt.0
//! );
//! # Ok(())
//! # }
//! ```
//! The same run through the erased type is `sphlab::simulation::build(&case, 1)?`,
//! whatever the case's types. The `sphlab` binary runs a case file that way and writes
//! VTK frames, a CSV time series, PNG pictures and `summary.json` ([`run::run_case`]).
//!
//! ## Cargo features
//! The library needs only its numeric dependencies with `default-features = false`.
//! The default features add the writers and the command line, none changing a result:
//! `cli` (the `sphlab` binary, clap), `vtk` (VTK frames and the `.pvd` series,
//! vtkio), `png` (PNG pictures and charts, plotters) and `progress` (the progress bar,
//! indicatif).
//!
//! ## Conventions
//! - SI units throughout; y (axis 1) points up in 2-D and 3-D, gravity along −y.
//! - Pairs: `x_ij = x_i − x_j`, `v_ij = v_i − v_j`, `grad_w = ∇_i W(x_ij, h_ij)`,
//!   `h_ij = (h_i + h_j)/2`; suffixes `_i`, `_j`, `_ij`.
//! - Particle state is structure-of-arrays ([`particles::Particles`]), fluid first.
//! - Every pair pass is a gather over CSR neighbour lists in fixed chunks, so results
//!   are bitwise identical on any number of threads.

pub mod boundary;
pub mod case;
pub mod checkpoint;
pub mod diffusion;
pub mod energy;
pub mod eos;
pub mod implicit;
pub mod kernel;
pub mod lanes;
pub mod neighbours;
pub mod output;
pub mod particles;
pub mod physics;
pub mod primitives;
pub mod probe;
pub mod profile;
pub mod real;
pub mod registry;
pub mod run;
pub mod scene;
pub mod setup;
pub mod simd;
pub mod simulation;
pub mod solver;
pub mod surface;
pub mod terms;
pub mod viscosity;

pub use real::Real;
pub use sphlab_dimensions::{Tensor, Vector};
