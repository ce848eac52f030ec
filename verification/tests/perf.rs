//! Smoke test of the throughput report: every part of `verify perf` runs and fills
//! in its counts. Timings are machine-dependent, so nothing here checks them.

use sphlab_verification::perf;

#[test]
fn throughput_report_runs_and_counts() {
    let scratch = std::env::temp_dir().join(format!("sphlab-perf-test-{}", std::process::id()));
    let row = perf::dam_break_row("coarse", "f64", 1, perf::Work::Shipped, 0.002, &scratch)
        .expect("dam break runs");
    let wcsph = perf::dam_break_row("coarse", "f64", 1, perf::Work::Wcsph, 0.002, &scratch)
        .expect("dam break runs");
    assert_eq!(
        (row.work.as_str(), wcsph.work.as_str()),
        ("shipped", "wcsph")
    );
    // The peers' work runs the same particles.
    assert!(wcsph.steps > 0 && wcsph.fluid_particles == row.fluid_particles);
    assert!(row.steps > 0 && row.fluid_particles > 0 && row.boundary_particles > 0);
    assert!(row.neighbours_per_particle > 5.0, "{row:?}");
    assert!(row.bytes_per_particle > 100.0, "{row:?}");
    let lattice = perf::lattice_row::<f32, 2>(40, 1, 2).expect("lattice steps");
    assert_eq!(lattice.fluid_particles, 1600);
    assert!(lattice.neighbours_per_particle > 15.0, "{lattice:?}");
    let report = perf::PerfReport {
        end_time: 0.002,
        available_cores: 1,
        simd: "baseline".into(),
        load_before: None,
        rows: vec![row, wcsph],
        scaling: vec![lattice],
        peak_rss_bytes: None,
    };
    let md = perf::markdown(&report);
    assert!(md.contains("| shipped | coarse | f64 | 1 |"), "{md}");
    assert!(md.contains("| wcsph | coarse | f64 | 1 |"), "{md}");
    assert!(md.contains("baseline instructions"), "{md}");
    let json = serde_json::to_value(&report).expect("serialises");
    for key in [
        "precision",
        "threads",
        "fluid_particles",
        "particle_steps_per_s",
        "interactions_per_s",
        "bytes_per_particle",
    ] {
        assert!(json["rows"][0].get(key).is_some(), "rows lack {key}");
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
