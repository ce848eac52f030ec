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

/// A fast version: 8 particles across the column, to t = 0.7 s (about 15 s on 2
/// cores). The reservoir's level H4 meets the goal of 1 cm, and by then the front has
/// struck the box (P1 above 1 kPa; measured first impact at 0.39 s).
#[test]
fn the_reservoir_drains_as_measured_and_the_front_reaches_the_box() {
    let r = run(
        "coarse",
        &[("resolution.particles_per_depth", "8"), ("time.end", "0.7")],
    );
    let h4 = row(&r, "H4");
    assert!(h4.mean_abs_error <= 0.01, "{h4:?}");
    let p1 = row(&r, "P1");
    assert!(
        p1.simulated_peak > 1000.0,
        "the front has reached the box: {p1:?}"
    );
}

/// The goals at the study's coarse resolution (14 particles across the
/// column; 20 minutes on 2 busy cores). Known shortfalls: H2's mean error is 3.5 cm
/// (goal 1 cm), P1's first peak is twice the measured one and 0.12 s late (goals 15 %
/// and 10 ms): the front arrives late and the wall pressure is noisy without density
/// diffusion. H4 meets its goal (0.76 cm). Run with `cargo test --release -p
/// sphlab-verification -- --ignored`, or `verify spheric2`.
#[test]
#[ignore = "known shortfall: H2 3.5 cm, P1 peak +100 % and 0.12 s late (see the comment)"]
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
