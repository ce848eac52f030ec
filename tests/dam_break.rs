//! Guards the start of the coarse wet-bed dam break (SPEC §8; 35 particles across the
//! 0.15 m reservoir) with Morris, Monaghan, reflective, DBC and Adami walls, to
//! t = 0.12 s, when the gate (lifted at 1.5 m/s) has cleared the reservoir surface by
//! 0.03 m:
//! - no step fails (no divergence) and no fluid speed reaches the sound speed c0;
//! - no fluid particle leaves the tank;
//! - the bore front (the farthest fluid above the downstream layer) is downstream of
//!   the gate;
//! - no fluid is stuck to the gate: once the gate bottom is above the water surface,
//!   no fluid particle may be within 2 dx of the gate plane and higher than the
//!   initial reservoir depth + 2 dx. Such a particle can only have been carried up
//!   by the gate (by wall tension, or by the no-slip extrapolation pulling it along).

use sphlab::boundary::{
    Adami2012, BoundaryModel, Crespo2007, Monaghan1994, Morris1997, Reflective,
};
use sphlab::case::{Case, DAM_BREAK_WET_BED};
use sphlab::kernel::CubicSpline;
use sphlab::setup::build_solver;
use sphlab::simulation::stuck_to_gate;
use std::time::Instant;

/// When the checks are made [s]: the gate bottom is at 1.5 m/s · 0.12 s = 0.18 m.
const CHECK_TIME: f64 = 0.12;

fn check_dam_break<B: BoundaryModel>() {
    let overrides = [
        ("resolution.preset".to_string(), "coarse".to_string()),
        ("time.end".to_string(), CHECK_TIME.to_string()),
    ];
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)
        .expect("shipped case is valid");
    let (mut solver, scene) =
        build_solver::<f64, 2, CubicSpline, B>(&case, 1).expect("solver builds");
    let geometry = match &case.geometry {
        sphlab::case::Geometry::DamBreak(d) => d.clone(),
        other => panic!("not a dam break: {other:?}"),
    };
    let dx = case.spacing();
    let gate_x = scene.gate_x.expect("the dam break has a gate");
    let c0 = (case.eos.stiffness_factor * case.fluid.gravity * geometry.reservoir_depth).sqrt();

    let started = Instant::now();
    let mut max_speed: f64 = 0.0;
    while solver.time < CHECK_TIME - 1e-12 {
        solver
            .step(CHECK_TIME)
            .unwrap_or_else(|e| panic!("{} walls: dam break diverged: {e}", B::NAME));
        let p = &solver.particles;
        for i in 0..p.n_fluid {
            max_speed = max_speed.max(p.v[i].norm());
        }
    }
    let seconds = started.elapsed().as_secs_f64();

    let gate_bottom = geometry.gate_speed * solver.time;
    assert!(
        gate_bottom > geometry.reservoir_depth + 2.0 * dx,
        "the check time must come after the gate clears the water"
    );
    let p = &solver.particles;
    let front_height = geometry.layer_depth + 1.5 * dx;
    let mut front_x = f64::NEG_INFINITY;
    for i in 0..p.n_fluid {
        let x = p.x[i];
        if x[1] > front_height {
            front_x = front_x.max(x[0]);
        }
    }
    let stuck = stuck_to_gate(&solver, gate_x, geometry.reservoir_depth, dx);
    let leaked = solver.leaked_particles();
    println!(
        "dam break, {} walls: {} fluid + {} boundary particles, {} steps to t = {:.3} s in {:.1} s; \
         front at x = {:.4} m ({:.4} m past the gate at {:.4} m); max speed {:.3} m/s (c0 = {:.2}); \
         {} leaked; {} stuck to the gate{}",
        B::NAME,
        p.n_fluid,
        p.n_boundary(),
        solver.steps,
        solver.time,
        seconds,
        front_x,
        front_x - gate_x,
        gate_x,
        max_speed,
        c0,
        leaked,
        stuck.len(),
        if stuck.is_empty() {
            String::new()
        } else {
            format!(" (first few ids: {:?})", &stuck[..stuck.len().min(5)])
        }
    );

    assert!(
        max_speed < c0,
        "a fluid speed of {max_speed:.3} m/s reached the sound speed {c0:.2} m/s"
    );
    assert_eq!(leaked, 0, "fluid particles left the tank");
    assert!(
        front_x > gate_x + 2.0 * dx,
        "the front at x = {front_x:.4} m has not passed the gate at x = {gate_x:.4} m"
    );
    assert!(
        stuck.is_empty(),
        "{} fluid particles are stuck to the gate above y = {:.4} m",
        stuck.len(),
        geometry.reservoir_depth + 2.0 * dx
    );
}

#[test]
fn coarse_dam_break_with_morris_walls() {
    check_dam_break::<Morris1997>();
}

#[test]
fn coarse_dam_break_with_monaghan_walls() {
    check_dam_break::<Monaghan1994>();
}

#[test]
fn coarse_dam_break_with_reflective_walls() {
    check_dam_break::<Reflective>();
}

#[test]
fn coarse_dam_break_with_dbc_walls() {
    check_dam_break::<Crespo2007>();
}

#[test]
fn coarse_dam_break_with_adami2012_walls() {
    check_dam_break::<Adami2012>();
}
