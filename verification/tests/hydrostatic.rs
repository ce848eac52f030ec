//! Guards the hydrostatic state: water released at rest in a closed tank (the shipped
//! `hydrostatic_2d` and `hydrostatic_3d` cases, cubic spline, Morris walls) must
//! settle to `p = ρ0 g (H − y)` and stay at rest, in f32 and f64, 2-D and 3-D:
//! - the mid-depth pressure within 2 % of `ρ0 g (H − y)`,
//! - the mean fluid speed below 1 % of `sqrt(g H)`,
//! - no fluid particle leaves the tank.
//!
//! The measurement is the `verify hydrostatic` study's own function, so the report
//! and the test check the same numbers. Run with `--nocapture` to see them.

use sphlab_verification::hydrostatic::{case, markdown, settle};

/// Settles the shipped case with `walls` (a boundary model's case-file name) on one
/// thread (the harness runs the tests side by side) and asserts the targets.
fn check(dimension: usize, precision: &str, walls: &str) {
    let boundary = format!("\"{walls}\"");
    let case = case(dimension, precision, &[("boundary", &boundary)])
        .unwrap_or_else(|e| panic!("{walls} walls: {e}"));
    let row = settle(&case, 1).unwrap_or_else(|e| panic!("hydrostatic tank failed: {e}"));
    print!("{}", markdown(std::slice::from_ref(&row)));
    assert_eq!(row.boundary, walls);
    assert!(
        row.band_particles > 0,
        "no fluid particle in the mid-depth band"
    );
    assert!(
        row.pressure_error_percent <= 2.0,
        "mid-depth pressure {:.2} Pa is {:.3} % from rho0 g (H - y) = {:.2} Pa (tolerance 2 %)",
        row.pressure_mid,
        row.pressure_error_percent,
        row.pressure_expected
    );
    assert!(
        row.mean_speed_percent < 1.0,
        "mean speed is {:.4} % of sqrt(gH), not below 1 %",
        row.mean_speed_percent
    );
    assert_eq!(row.leaked_particles, 0, "fluid particles left the tank");
}

#[test]
fn tank_2d_f64() {
    check(2, "f64", "morris");
}

#[test]
fn tank_2d_f32() {
    check(2, "f32", "morris");
}

#[test]
fn tank_3d_f64() {
    check(3, "f64", "morris");
}

#[test]
fn tank_3d_f32() {
    check(3, "f32", "morris");
}

/// The 2-D tank with dynamic boundary particles (`boundary = "dbc"`, Crespo et al.
/// 2007): the bulk must meet the same targets. The pressure beside the floor is
/// printed, not asserted, as `verify hydrostatic` reports it: at rest DBC and Morris
/// walls differ only in the viscous terms' wall velocity, so the two should agree.
#[test]
fn tank_2d_f64_dbc() {
    check(2, "f64", "dbc");
}

/// The 2-D tank with Adami et al. (2012) walls (`boundary = "adami2012"`): the wall
/// particles take the fluid's pressure carried across the wall by the hydrostatic
/// gradient, so the bulk must meet the same targets.
#[test]
fn tank_2d_f64_adami2012() {
    check(2, "f64", "adami2012");
}
