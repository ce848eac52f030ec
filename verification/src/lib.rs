//! Verification studies for sphlab.
//!
//! Each study is a function that runs the solver and returns a typed report; the
//! `verify` binary writes those reports (JSON + Markdown) and the tests assert on the
//! same functions, so a number in a report and a number a test checks are the same
//! number.
//!
//! Studies so far: [`hydrostatic`] (water at rest in a tank, 2-D and 3-D, f32 and
//! f64); [`perf`] is the throughput report (timings, not a study). The convergence, energy, precision and experiment studies build on these
//! pieces: [`order::fit_order`] fits an observed order of convergence and
//! [`report`] writes the files.

pub mod hydrostatic;
pub mod order;
pub mod perf;
pub mod report;
