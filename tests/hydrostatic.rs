//! Guards the hydrostatic state: water released at rest in a closed tank (the shipped
//! `hydrostatic_2d` and `hydrostatic_3d` cases, cubic spline, Morris walls) must
//! settle to `p = ρ0 g (H − y)` and stay at rest, in f32 and f64, 2-D and 3-D:
//! - the mid-depth pressure within 2 % of `ρ0 g (H − y)`,
//! - the mean fluid speed below 1 % of `sqrt(g H)`,
//! - no fluid particle leaves the tank.
//!
//! Run with `--nocapture` to see the measured numbers.

use sphlab::boundary::Morris1997;
use sphlab::case::{Case, HYDROSTATIC_2D, HYDROSTATIC_3D};
use sphlab::kernel::CubicSpline;
use sphlab::run::build_solver;
use sphlab::Real;
use std::time::Instant;

/// What a settled tank measures.
struct Settled {
    /// Mean SPH pressure in the mid-depth band [Pa].
    band_pressure: f64,
    /// Mean of `ρ0 g (H − y_i)` over the same particles [Pa].
    band_reference: f64,
    /// Particles in the band.
    band_particles: usize,
    /// Mean fluid speed [m/s].
    mean_speed: f64,
    /// `sqrt(g H)` [m/s].
    speed_scale: f64,
    /// Fluid particles that ever left the tank.
    leaked: usize,
}

/// Builds the case's solver in precision `T` and dimension `D` on one thread (the
/// test harness runs the four tests side by side), steps it to the case's
/// `time.end` and measures the settled state.
fn settle<T: Real, const D: usize>(text: &str, overrides: &[(&str, &str)]) -> Settled {
    let mut overrides: Vec<(String, String)> = overrides
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    overrides.push(("precision".into(), T::NAME.into()));
    let case = Case::from_toml_str_with_overrides(text, &overrides).expect("shipped case is valid");
    assert_eq!(case.dimension, D, "case dimension matches the test");
    let (mut solver, scene) =
        build_solver::<T, D, CubicSpline, Morris1997>(&case, 1).expect("solver builds");
    let end = case.time.end;
    let started = Instant::now();
    while solver.time < end - 1e-12 {
        solver
            .step(end)
            .unwrap_or_else(|e| panic!("hydrostatic tank diverged: {e}"));
    }
    let seconds = started.elapsed().as_secs_f64();

    let rho0 = case.fluid.density;
    let g = case.fluid.gravity;
    let depth = case.reference_depth();
    let dx = case.spacing();
    let length = scene.length;
    let width = (case.geometry.tank_width() / dx).round() * dx;

    // Mid-depth pressure: every fluid particle within one spacing of y = H/2 (after
    // settling this band holds about two lattice rows) and in the middle half of the
    // tank along x (and z in 3-D), so that no particle in it has a wall particle
    // inside its kernel support (2.6 dx here, far less than a quarter of the tank).
    // Its mean pressure is compared with the mean of ρ0 g (H − y_i) over the same
    // particles, so the comparison does not depend on where the rows sit.
    let p = &solver.particles;
    let (mut band_pressure, mut band_reference, mut band_particles) = (0.0, 0.0, 0usize);
    let mut mean_speed = 0.0;
    for i in 0..p.n_fluid {
        let x = p.x[i].map(|c| c.to_f64());
        mean_speed += p.v[i].norm().to_f64();
        let central = |c: f64, span: f64| (0.25 * span..=0.75 * span).contains(&c);
        let in_band = (x[1] - 0.5 * depth).abs() <= dx
            && central(x[0], length)
            && (D == 2 || central(x[2], width));
        if in_band {
            band_pressure += p.p[i].to_f64();
            band_reference += rho0 * g * (depth - x[1]);
            band_particles += 1;
        }
    }
    assert!(
        band_particles > 0,
        "no fluid particle in the mid-depth band"
    );
    let settled = Settled {
        band_pressure: band_pressure / band_particles as f64,
        band_reference: band_reference / band_particles as f64,
        band_particles,
        mean_speed: mean_speed / p.n_fluid as f64,
        speed_scale: (g * depth).sqrt(),
        leaked: solver.leaked_particles(),
    };
    println!(
        "hydrostatic {}-D {}: {} fluid + {} boundary particles, {} steps to t = {:.3} s in {:.1} s; \
         mid-depth p = {:.2} Pa vs rho0 g (H - y) = {:.2} Pa over {} particles (error {:+.3} %); \
         mean speed {:.3e} m/s = {:.4} % of sqrt(gH); {} leaked",
        D,
        T::NAME,
        p.n_fluid,
        p.n_boundary(),
        solver.steps,
        solver.time,
        seconds,
        settled.band_pressure,
        settled.band_reference,
        settled.band_particles,
        100.0 * (settled.band_pressure / settled.band_reference - 1.0),
        settled.mean_speed,
        100.0 * settled.mean_speed / settled.speed_scale,
        settled.leaked,
    );
    settled
}

/// The assertions every hydrostatic test makes.
fn check_hydrostatic<T: Real, const D: usize>(text: &str, overrides: &[(&str, &str)]) {
    let s = settle::<T, D>(text, overrides);
    let error = (s.band_pressure / s.band_reference - 1.0).abs();
    assert!(
        error <= 0.02,
        "mid-depth pressure {:.2} Pa is {:.3} % from rho0 g (H - y) = {:.2} Pa (tolerance 2 %)",
        s.band_pressure,
        100.0 * error,
        s.band_reference
    );
    assert!(
        s.mean_speed < 0.01 * s.speed_scale,
        "mean speed {:.3e} m/s is not below 1 % of sqrt(gH) = {:.3e} m/s",
        s.mean_speed,
        s.speed_scale
    );
    assert_eq!(s.leaked, 0, "fluid particles left the tank");
}

/// The shipped 3-D case made cheaper for the suite. As shipped (0.1 m cube, walls
/// 0.1 m high, to t = 0.5 s) it has 7 548 wall particles for 4 000 fluid ones and
/// took 230 s per precision on two loaded cores. Here: a 0.08 m square tank (16
/// particles across, the central band still 4 dx from the walls), walls 0.07 m high
/// (4 dx of freeboard above the 0.05 m water instead of 10 dx, which only cost wall
/// particles no fluid sees), and t = 0.25 s, still 50 acoustic crossings of the
/// column (c0 ≈ 10 m/s, 5 ms per crossing). Resolution (10 particles across the
/// depth), EOS and every model choice are the shipped ones.
const SMALL_3D: &[(&str, &str)] = &[
    ("geometry.tank_length", "0.08"),
    ("geometry.tank_width", "0.08"),
    ("geometry.tank_height", "0.07"),
    ("time.end", "0.25"),
];

macro_rules! hydrostatic_tests {
    ($($name:ident: $t:ty, $d:literal, $case:expr, $overrides:expr;)+) => {
        $(
            #[test]
            fn $name() {
                check_hydrostatic::<$t, $d>($case, $overrides);
            }
        )+
    };
}

hydrostatic_tests! {
    tank_2d_f64: f64, 2, HYDROSTATIC_2D, &[];
    tank_2d_f32: f32, 2, HYDROSTATIC_2D, &[];
    tank_3d_f64: f64, 3, HYDROSTATIC_3D, SMALL_3D;
    tank_3d_f32: f32, 3, HYDROSTATIC_3D, SMALL_3D;
}
