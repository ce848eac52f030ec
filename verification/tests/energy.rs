//! Guards the energy budget (SPEC §9, the paper's Table 4): the coarse wet-bed dam
//! break in the paper's 1.0 m tank (3 656 fluid particles; the paper's 3 672), run to
//! t = 0.531 s with the shipped case (alpha = 0.1, CFL 0.2, surface treatment on),
//! must
//! - keep the total (kinetic + potential + thermal + Lennard-Jones − wall work) within
//!   the paper's deviation for that resolution at t = 0.281 s, 0.65 %, and within a
//!   tenth of the paper's deviation at every one of its times (the aim). At
//!   CFL 0.25 the deviation reached 7.5 % by 0.531 s, which this catches;
//! - conserve the total fluid mass exactly (bit for bit);
//! - lose no fluid particle.
//!
//! The numbers are the `verify energy` study's own ([`energy::trace`]). Run with
//! `--nocapture` to see them.

use sphlab_verification::energy::{self, PAPER_TABLE_4, TABLE_TIMES};

#[test]
fn coarse_dam_break_energy_deviation_is_within_the_papers() {
    let case = energy::case("coarse", &[]).expect("shipped case is valid");
    let trace = energy::trace(&case, 0.01, 1).unwrap_or_else(|e| panic!("dam break failed: {e}"));
    let at = trace.at(0.281).expect("a sample at t = 0.281 s");
    println!(
        "coarse dam break: {} fluid particles, {} steps to t = 0.281 s in {:.1} s; \
         deviation {:+.5} % (paper: 0.65 %), max |deviation| {:.5} %; \
         kinetic {:.4} J/m, thermal {:.4} J/m, wall work {:.4} J/m (gate {:.4} J/m), front at {:.4} m",
        trace.fluid_particles,
        trace.steps,
        trace.solver_seconds,
        at.deviation_percent,
        trace.max_abs_deviation(),
        at.energy.kinetic,
        at.energy.thermal,
        at.energy.wall_work,
        at.energy.moving_wall_work,
        at.front_x
    );
    assert!(
        at.deviation_percent.abs() <= 0.65,
        "energy deviation {:+.4} % at t = 0.281 s exceeds the paper's 0.65 %",
        at.deviation_percent
    );
    let (_, paper) = PAPER_TABLE_4[0];
    for (&t, &paper) in TABLE_TIMES.iter().zip(&paper) {
        let ours = trace
            .at(t)
            .expect("a sample at every Table 4 time")
            .deviation_percent;
        println!("t = {t} s: deviation {ours:+.5} % (paper {paper} %)");
        assert!(
            ours.abs() <= paper / 10.0,
            "energy deviation {ours:+.4} % at t = {t} s is above a tenth of the paper's {paper} %"
        );
    }
    assert_eq!(
        trace.mass_final.to_bits(),
        trace.mass_initial.to_bits(),
        "total fluid mass changed: {} -> {} kg/m",
        trace.mass_initial,
        trace.mass_final
    );
    assert_eq!(trace.leaked_particles, 0, "fluid particles left the tank");
}
