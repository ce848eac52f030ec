//! Guards the dam break against the experiment and against Stoker's bore (SPEC §8,
//! the paper's Figs. 13–18), with the `verify dam-break` study's own functions:
//! - the experiment's case (0.038 m layer) at the coarse preset, to t = 0.281 s: at
//!   each measured time up to then, the mean distance from the measured points
//!   (level-shifted, see [`dam_break::level_shift`]) to the simulated surface must
//!   stay below [`PHOTO_UNCERTAINTY`] + dx. The bound is the photographs' own
//!   uncertainty, which each point carries, plus one particle spacing, the finest
//!   detail a particle surface resolves at this preset;
//! - the paper's case (0.018 m layer) at the coarse preset, to t = 0.406 s: the
//!   bore front's least-squares speed over 0.156–0.406 s within 15 % of Stoker's
//!   1.186 m/s (the real front trails Stoker slightly; analytic.md §1.3).
//!
//! Run with `--nocapture` to see the numbers.

use sphlab_verification::dam_break::{self, CHOICES, EXPERIMENT_LAYER, FRONT_FIT, PAPER_LAYER};

/// The photographs' vertical uncertainty, upper end (reference README: 5–8 mm) \[m\].
const PHOTO_UNCERTAINTY: f64 = 0.008;

/// The time the experiment's case runs to \[s\].
const EXPERIMENT_END: f64 = 0.281;

#[test]
fn coarse_experiment_case_stays_within_the_photographs_uncertainty_plus_dx() {
    let measured: Vec<_> = dam_break::read_experiment(&dam_break::default_experiment_dir())
        .expect("the project's copy of the measured profiles reads")
        .into_iter()
        .filter(|m| m.time <= EXPERIMENT_END + 1e-9)
        .collect();
    assert!(
        measured.len() >= 2,
        "expected the 0.156 and 0.281 s profiles"
    );
    let times: Vec<f64> = measured.iter().map(|m| m.time).collect();
    let case = dam_break::case(EXPERIMENT_LAYER, "coarse", EXPERIMENT_END, &[])
        .expect("shipped case is valid");
    let obs = dam_break::observe(&case, CHOICES[0].label, &times, false)
        .unwrap_or_else(|e| panic!("dam break failed: {e}"));
    let comparisons = dam_break::compare(&obs, &measured);
    assert_eq!(
        comparisons.len(),
        measured.len(),
        "a surface at every measured time"
    );
    let bound = PHOTO_UNCERTAINTY + obs.spacing;
    for c in &comparisons {
        println!(
            "0.038 m layer, coarse, t = {:.3} s: {} points, shift {:+.1} mm, mean {:.2} mm \
             (bound {:.2} mm), max {:.1} mm",
            c.time,
            c.points,
            c.level_shift_m * 1e3,
            c.mean_distance_m * 1e3,
            bound * 1e3,
            c.max_distance_m * 1e3
        );
        assert!(
            c.mean_distance_m < bound,
            "t = {} s: mean distance {:.2} mm to the measured surface, above {:.2} mm",
            c.time,
            c.mean_distance_m * 1e3,
            bound * 1e3
        );
    }
}

#[test]
fn coarse_paper_case_front_runs_within_15_percent_of_stoker() {
    let case =
        dam_break::case(PAPER_LAYER, "coarse", FRONT_FIT.1, &[]).expect("shipped case is valid");
    let obs = dam_break::observe(&case, CHOICES[0].label, &[], false)
        .unwrap_or_else(|e| panic!("dam break failed: {e}"));
    let front = dam_break::front(&obs);
    println!(
        "0.018 m layer, coarse: front speed {:.3} m/s over {}-{} s, Stoker {:.3} m/s \
         ({:+.1} %); farthest particle {:.3} m/s",
        front.speed,
        FRONT_FIT.0,
        FRONT_FIT.1,
        front.stoker_speed,
        front.speed_error_percent,
        front.particle_speed
    );
    approx::assert_abs_diff_eq!(front.stoker_speed, 1.185673, epsilon = 1e-6);
    assert!(
        front.speed_error_percent.abs() < 15.0,
        "front speed {:.3} m/s is {:+.1} % from Stoker's {:.3} m/s",
        front.speed,
        front.speed_error_percent,
        front.stoker_speed
    );
}
