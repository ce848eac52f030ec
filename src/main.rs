//! The `sphlab` command line (written with the solver).

fn main() {}
