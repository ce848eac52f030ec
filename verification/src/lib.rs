//! Verification studies for sphlab.
//!
//! Each study is a function that runs the solver and returns a typed report; the
//! `verify` binary writes those reports (JSON + Markdown) and the tests assert on the
//! same functions, so a number in a report and a number a test checks are the same
//! number.
//!
//! Studies so far: [`hydrostatic`] (water at rest in a tank, 2-D and 3-D, f32 and
//! f64), [`film`] (the paper's convergence study on a film down an inclined plane),
//! [`channel`] (start-up of Poiseuille and Couette flow) against the series of
//! [`analytic`], [`energy`] (the dam break's energy budget beside the paper's
//! Table 4, and its Δt refinement) and [`precision`] (f32 against f64). They share
//! [`order::fit_order`], which fits an observed order of convergence, and [`report`],
//! which writes the files; their line plots come from [`sphlab::output::chart`].
//! [`perf`] is the throughput report (timings, not a study).

pub mod analytic;
pub mod channel;
pub mod energy;
pub mod film;
pub mod hydrostatic;
pub mod order;
pub mod perf;
pub mod precision;
pub mod report;
