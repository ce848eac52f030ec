//! sphlab benchmarks (written with the solver).

fn main() {}
