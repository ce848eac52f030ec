//! The `verify` command: verification studies (written with the solver).

fn main() {}
