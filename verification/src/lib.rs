//! Verification studies for sphlab.
//!
//! Each study is a function that runs the solver and returns a typed report; the
//! `verify` binary writes those reports (JSON + Markdown) and the tests assert on the
//! same functions, so a number in a report and a number a test checks are the same
//! number.
//!
//! Studies so far: [`hydrostatic`] (water at rest in a tank, 2-D and 3-D, f32 and
//! f64), [`energy`] (the dam break's energy budget beside the paper's Table 4, and
//! its Δt refinement) and [`precision`] (f32 against f64). The convergence and
//! experiment studies build on the same pieces: [`order::fit_order`] fits an
//! observed order of convergence, [`report`] writes the files and [`plot`] draws
//! line plots.

pub mod energy;
pub mod hydrostatic;
pub mod order;
pub mod plot;
pub mod precision;
pub mod report;
