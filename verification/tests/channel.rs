//! Start-up of plane Poiseuille and Couette flow against the analytic series
//! (analytic.md §2.1–2.2), at 10 × 10 and 20 × 20 particles.

use sphlab_verification::channel::{self, Flow, TIMES};

#[test]
fn channel_flows_converge_to_the_series() {
    converge_to_the_series(&[]);
}

/// The same checks with the walls of Adami et al. (2012), no-slip.
#[test]
fn adami2012_channel_flows_converge_to_the_series() {
    converge_to_the_series(&[("boundary".to_owned(), "\"adami2012\"".to_owned())]);
}

fn converge_to_the_series(extra: &[(String, String)]) {
    for flow in Flow::ALL {
        let coarse = channel::run(flow, 10, extra, 0).expect("coarse run");
        let fine = channel::run(flow, 20, extra, 0).expect("fine run");
        for (c, f) in coarse.iter().zip(&fine) {
            eprintln!(
                "{extra:?} {flow:?} t = {}: L2 {:.4} / {:.4} %, max {:.4} / {:.4} % at 10 / 20",
                c.time,
                c.l2_rel_error_percent,
                f.l2_rel_error_percent,
                c.max_rel_error_percent,
                f.max_rel_error_percent
            );
        }
        assert_eq!(coarse.len(), TIMES.len());
        assert_eq!(fine.len(), TIMES.len());
        for (c, f) in coarse.iter().zip(&fine) {
            // Halving dx at least halves the error (first order or better) while the
            // flow develops (t <= 0.5 s). By t = 1 s the Couette flow is linear in y,
            // which SPH with these walls reproduces at both sizes to a few 1e-6 of
            // the lid speed, so the ratio there says nothing.
            if c.time <= 0.5 {
                assert!(
                    f.l2_rel_error_percent < 0.5 * c.l2_rel_error_percent,
                    "{extra:?} {flow:?} t = {}: L2 {:.4} % at 20 x 20 against {:.4} % at 10 x 10",
                    c.time,
                    f.l2_rel_error_percent,
                    c.l2_rel_error_percent
                );
            }
            // Beyond the impulsive start the 20 x 20 error is below 1 %.
            if f.time >= 0.1 {
                assert!(
                    f.l2_rel_error_percent < 1.0 && f.max_rel_error_percent < 1.0,
                    "{extra:?} {flow:?} t = {}: L2 {:.4} %, max {:.4} % at 20 x 20",
                    f.time,
                    f.l2_rel_error_percent,
                    f.max_rel_error_percent
                );
            }
        }
    }
}
