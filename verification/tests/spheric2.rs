//! SPHERIC Test 2 against its measurements (`verify spheric2`; see
//! `sphlab_verification::spheric2`).

use sphlab_verification::spheric2;

fn run(preset: &str, overrides: &[(&str, &str)]) -> spheric2::Spheric2Report {
    let out = std::env::temp_dir().join(format!("sphlab-spheric2-{}", std::process::id()));
    let sets: Vec<(String, String)> = overrides
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let r = spheric2::study(preset, &sets, 0, &spheric2::data_dir(), &out).expect("the study runs");
    let _ = std::fs::remove_dir_all(&out);
    r
}

fn row<'a>(r: &'a spheric2::Spheric2Report, probe: &str) -> &'a spheric2::Row {
    r.rows
        .iter()
        .find(|row| row.probe == probe)
        .expect("a row per probe")
}

/// A fast version: the shipped case at 8 particles across the column (dx = 6.9 cm),
/// to t = 0.7 s (about 6 s on 2 cores). The reservoir's level H4 follows the
/// measurement to within half a spacing, the resolution of a colour-function level
/// (the goal of 1 cm needs finer runs; see the ignored test below), and by then the
/// front has struck the box (P1 above 1 kPa; measured first impact at 0.39 s).
#[test]
fn the_reservoir_drains_as_measured_and_the_front_reaches_the_box() {
    let r = run(
        "coarse",
        &[("resolution.particles_per_depth", "8"), ("time.end", "0.7")],
    );
    let h4 = row(&r, "H4");
    assert!(h4.mean_abs_error <= 0.5 * r.dx, "{h4:?}, dx = {}", r.dx);
    let p1 = row(&r, "P1");
    assert!(
        p1.simulated_peak > 1000.0,
        "the front has reached the box: {p1:?}"
    );
}

/// The goals at the study's coarse resolution (14 particles across the
/// column; 1.5 minutes on 2 cores). Known shortfalls: H2's and H4's mean errors
/// are 3.0 and 2.9 cm (goal 1 cm; the reservoir drains too slowly without the
/// surface treatment, which the shipped case leaves off), P1's first peak is 4 times
/// the measured one (an acoustic spike: no density diffusion) and 0.09 s late (goals
/// 15 % and 10 ms). Run with `cargo test --release -p sphlab-verification --
/// --ignored`, or `verify spheric2`.
#[test]
#[ignore = "known shortfall: H2 3.0 cm, H4 2.9 cm, P1 peak 4x and 0.09 s late (see the comment)"]
fn the_coarse_study_meets_the_goals() {
    let r = run("coarse", &[]);
    for probe in ["H2", "H4"] {
        assert!(
            row(&r, probe).mean_abs_error <= 0.01,
            "{:?}",
            row(&r, probe)
        );
    }
    let p1 = row(&r, "P1");
    assert!(
        (p1.simulated_peak / p1.measured_peak - 1.0).abs() <= 0.15,
        "{p1:?}"
    );
    assert!(p1.peak_time_error_s.abs() <= 0.010, "{p1:?}");
}
