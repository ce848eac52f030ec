//! Guards the implicit viscosity step on the film study: at 100 and 400 particles,
//! Morris walls with h* = 2h, `time.viscous_step = "implicit"` reaches the explicit
//! run's steady L2 error in fewer steps.
//!
//! The bound: the steady error is a spatial discretisation error (the steady state of
//! backward Euler is the steady state of the semi-discrete equations), so the two
//! runs differ only by how far each has settled at t = 4 s and by the different
//! step sizes' effect on the particle arrangement. Within 10 % of the explicit error
//! (relative), or 0.1 percentage points where the error itself is small, is well
//! inside the step from one resolution to the next (a factor of about 2 between 100
//! and 400 particles).

use sphlab_verification::film::{self, PAPER_ROWS};

#[test]
fn implicit_film_matches_explicit_in_fewer_steps() {
    let rows = [PAPER_ROWS[2]];
    let counts = [100, 400];
    let implicit = [("time.viscous_step".to_owned(), "\"implicit\"".to_owned())];
    let explicit = film::study(&rows, &counts, &[], 0).expect("explicit film runs");
    let implicit = film::study(&rows, &counts, &implicit, 0).expect("implicit film runs");
    for (e, i) in explicit.rows.iter().zip(&implicit.rows) {
        assert_eq!(e.particles, i.particles);
        let gap = (i.l2_rel_error_percent - e.l2_rel_error_percent).abs();
        let bound = (0.1 * e.l2_rel_error_percent).max(0.1);
        eprintln!(
            "{} particles: L2 {:.4} % explicit ({} steps), {:.4} % implicit ({} steps)",
            e.particles, e.l2_rel_error_percent, e.steps, i.l2_rel_error_percent, i.steps
        );
        assert!(
            gap <= bound,
            "{} particles: implicit L2 {:.4} % against explicit {:.4} % (bound ±{bound:.3})",
            e.particles,
            i.l2_rel_error_percent,
            e.l2_rel_error_percent
        );
        assert!(
            i.steps < e.steps,
            "{} particles: implicit took {} steps, explicit {}",
            e.particles,
            i.steps,
            e.steps
        );
        assert_eq!(i.leaked_particles, 0);
    }
}
