//! Smoke test of the throughput report: every part of `verify perf` runs and fills
//! in its counts. Timings are machine-dependent, so nothing here checks them.

use sphlab_verification::perf;

#[test]
fn throughput_report_runs_and_counts() {
    let scratch = std::env::temp_dir().join(format!("sphlab-perf-test-{}", std::process::id()));
    let row = perf::dam_break_row(2, "coarse", "f64", 1, perf::Work::Shipped, 0.002, &scratch)
        .expect("dam break runs");
    let wcsph = perf::dam_break_row(2, "coarse", "f64", 1, perf::Work::Wcsph, 0.002, &scratch)
        .expect("dam break runs");
    // The 3-D dam break, a step or two.
    let row_3d = perf::dam_break_row(3, "coarse", "f64", 2, perf::Work::Shipped, 1e-4, &scratch)
        .expect("3-D dam break runs");
    assert_eq!(row_3d.dimension, 3);
    assert!(row_3d.steps > 0 && row_3d.boundary_particles > row_3d.fluid_particles);
    assert!(row_3d.fluid_particle_steps_per_s < row_3d.particle_steps_per_s / 2.0);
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
        ratios: Vec::new(),
        rows: vec![row, wcsph, row_3d],
        scaling: vec![lattice],
        peak_rss_bytes: None,
    };
    // One ratio: the 3-D run has no wcsph twin.
    let ratios = perf::ratios(&report.rows);
    assert_eq!(ratios.len(), 1, "{ratios:?}");
    let expected = report.rows[0].interactions_per_s / report.rows[1].interactions_per_s;
    assert_eq!(
        (ratios[0].dimension, ratios[0].shipped_over_wcsph),
        (2, expected)
    );
    let report = perf::PerfReport { ratios, ..report };
    let md = perf::markdown(&report);
    assert!(md.contains("| shipped | 2 | coarse | f64 | 1 |"), "{md}");
    assert!(md.contains("| wcsph | 2 | coarse | f64 | 1 |"), "{md}");
    assert!(md.contains("| shipped | 3 | coarse | f64 | 2 |"), "{md}");
    assert!(md.contains("| 2 | coarse | f64 | 1 |"), "{md}");
    assert!(md.contains("baseline instructions"), "{md}");
    let json = serde_json::to_value(&report).expect("serialises");
    for key in [
        "precision",
        "threads",
        "fluid_particles",
        "particle_steps_per_s",
        "fluid_particle_steps_per_s",
        "interactions_per_s",
        "bytes_per_particle",
    ] {
        assert!(json["rows"][0].get(key).is_some(), "rows lack {key}");
    }
    assert!(
        json["ratios"][0].get("shipped_over_wcsph").is_some(),
        "{json}"
    );
    let _ = std::fs::remove_dir_all(&scratch);
}
