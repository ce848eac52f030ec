//! Guards the `sphlab` command line: a bad case file or `--set` must stop with exit
//! code 2 and a message on stderr naming the offending key (or file), before any
//! work is done (no output folder, no `summary.json`); and a good short run must
//! exit 0 and write the summary, the VTK series, the CSV time series and a PNG.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty scratch folder for one test under cargo's per-target temp dir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).expect("old scratch folder can be removed");
    }
    std::fs::create_dir_all(&dir).expect("scratch folder can be created");
    dir
}

fn sphlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(args)
        .output()
        .expect("the sphlab binary runs")
}

/// Writes `text` as a case file, runs `sphlab run FILE --out OUT --quiet EXTRA...`
/// and checks exit code 2, that stderr names `key`, and that no output was made.
fn rejects(name: &str, text: &str, extra: &[&str], key: &str) {
    let dir = scratch(name);
    let case = dir.join("case.toml");
    std::fs::write(&case, text).expect("case file can be written");
    rejects_file(&dir, &case, extra, key);
}

fn rejects_file(dir: &Path, case: &Path, extra: &[&str], key: &str) {
    let out = dir.join("out");
    let mut args = vec![
        "run",
        case.to_str().expect("scratch path is UTF-8"),
        "--out",
        out.to_str().expect("scratch path is UTF-8"),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let result = sphlab(&args);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(
        result.status.code(),
        Some(2),
        "expected exit code 2 for a case naming {key}; stderr:\n{stderr}"
    );
    assert!(
        stderr.contains(key),
        "stderr does not name {key}:\n{stderr}"
    );
    assert!(
        !out.join("summary.json").exists(),
        "a rejected case wrote a summary"
    );
    assert!(!out.exists(), "a rejected case created its output folder");
}

#[test]
fn unknown_key() {
    rejects(
        "unknown-key",
        "name = \"x\"\nkernal = \"cubic_spline\"\n",
        &[],
        "kernal",
    );
}

#[test]
fn unknown_key_in_a_section() {
    rejects(
        "unknown-section-key",
        "[time]\nend = 0.1\nstop = 1.0\n",
        &[],
        "time.stop",
    );
}

#[test]
fn surface_h_factor_below_one() {
    rejects(
        "surface-h-factor",
        "[surface]\nh_factor = 0.5\n",
        &[],
        "surface.h_factor",
    );
}

#[test]
fn surface_every_zero_from_set() {
    let dir = scratch("surface-every");
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/dam_break_wet_bed.toml");
    rejects_file(&dir, &case, &["--set", "surface.every=0"], "surface.every");
}

#[test]
fn negative_viscosity() {
    rejects(
        "negative-viscosity",
        "[fluid]\nviscosity = -1.0\n",
        &[],
        "fluid.viscosity",
    );
}

#[test]
fn zero_particles_per_depth() {
    rejects(
        "zero-particles",
        "[resolution]\nparticles_per_depth = 0\n",
        &[],
        "resolution.particles_per_depth",
    );
}

#[test]
fn negative_particles_per_depth() {
    // The spacing is depth / particles_per_depth: a negative count is a negative spacing.
    rejects(
        "negative-particles",
        "[resolution]\nparticles_per_depth = -35\n",
        &[],
        "resolution.particles_per_depth",
    );
}

#[test]
fn depth_above_the_tank() {
    rejects(
        "depth-above-tank",
        "[geometry]\nkind = \"hydrostatic\"\ntank_height = 0.4\ndepth = 0.5\n",
        &[],
        "geometry.depth",
    );
}

#[test]
fn reservoir_above_the_tank() {
    rejects(
        "reservoir-above-tank",
        "[geometry]\ntank_height = 0.3\nreservoir_depth = 0.4\n",
        &[],
        "geometry.reservoir_depth",
    );
}

#[test]
fn gate_outside_the_tank() {
    rejects(
        "gate-outside",
        "[geometry]\ntank_length = 1.5\nreservoir_length = 1.6\n",
        &[],
        "geometry.reservoir_length",
    );
}

#[test]
fn wrong_type() {
    rejects(
        "wrong-type",
        "[fluid]\ndensity = \"1000\"\n",
        &[],
        "fluid.density",
    );
}

#[test]
fn unknown_kernel() {
    rejects("unknown-kernel", "kernel = \"gaussian\"\n", &[], "kernel");
}

#[test]
fn bad_set_key() {
    rejects(
        "bad-set-key",
        "",
        &["--set", "time.ending=1.0"],
        "time.ending",
    );
}

#[test]
fn bad_set_value() {
    rejects(
        "bad-set-value",
        "",
        &["--set", "resolution.preset=ultra"],
        "resolution.preset",
    );
}

#[test]
fn set_without_a_value() {
    rejects("set-without-value", "", &["--set", "time.end"], "time.end");
}

#[test]
fn snapshot_after_the_end() {
    rejects(
        "snapshot-after-end",
        "[time]\nend = 0.6\n[output]\nsnapshots = [0.1, 0.7]\n",
        &[],
        "output.snapshots",
    );
}

#[test]
fn zero_gravity() {
    // Valid to the schema (gravity >= 0) but refused when the solver is built: the
    // Tait stiffness is set from g H. Still bad input, still before any output.
    rejects(
        "zero-gravity",
        "[fluid]\ngravity = 0.0\n",
        &[],
        "fluid.gravity",
    );
}

#[test]
fn missing_file() {
    let dir = scratch("missing-file");
    let case = dir.join("no-such-case.toml");
    rejects_file(&dir, &case, &[], "no-such-case.toml");
}

#[test]
fn malformed_toml() {
    // No key to name: the message must say the file is not TOML and where.
    rejects(
        "malformed-toml",
        "[fluid\ndensity = 1000.0\n",
        &[],
        "line 1",
    );
    rejects(
        "malformed-toml-2",
        "[fluid\ndensity = 1000.0\n",
        &[],
        "TOML",
    );
}

#[test]
fn good_short_run_writes_every_output() {
    let dir = scratch("good-run");
    let out = dir.join("out");
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
    let result = sphlab(&[
        "run",
        case.to_str().expect("manifest path is UTF-8"),
        "--set",
        "time.end=0.01",
        "--out",
        out.to_str().expect("scratch path is UTF-8"),
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "stderr:\n{stderr}");

    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json written");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("summary.json is JSON");
    for key in [
        "fluid_particles",
        "boundary_particles",
        "steps",
        "end_time",
        "wall_seconds",
        "pair_interactions",
        "threads",
        "precision",
        "dimension",
        "kernel",
        "boundary",
        "leaked_particles",
        "energy_deviation_percent",
        "max_energy_deviation_percent",
        "surface_particles",
        "surface_tests_skipped_percent",
    ] {
        assert!(
            summary.get(key).is_some(),
            "summary.json lacks {key}:\n{text}"
        );
    }
    let number = |key: &str| {
        summary[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} is not a number"))
    };
    assert!(number("fluid_particles") > 0.0);
    assert!(number("boundary_particles") > 0.0);
    assert!(number("steps") > 0.0);
    assert!((number("end_time") - 0.01).abs() < 1e-9, "end_time: {text}");
    assert!(number("wall_seconds") > 0.0);
    assert!(number("pair_interactions") > 0.0);
    assert!(number("threads") >= 1.0);
    assert_eq!(number("leaked_particles"), 0.0);
    let skipped = number("surface_tests_skipped_percent");
    assert!((0.0..=100.0).contains(&skipped), "skipped {skipped} %");
    assert_eq!(number("dimension"), 2.0);
    assert_eq!(summary["precision"], "f64");
    assert_eq!(summary["kernel"], "cubic_spline");
    assert_eq!(summary["boundary"], "morris");
    // The solver's phases are timed inside its steps, so they cannot add up to more
    // than the solver seconds (a phase timed twice, or one timed outside the steps,
    // would); the output is timed outside them, within the wall time.
    let phase = |name: &str| {
        summary["phase_seconds"][name]
            .as_f64()
            .unwrap_or_else(|| panic!("phase_seconds.{name} is not a number:\n{text}"))
    };
    let phases = ["neighbours", "forces", "integration"].map(phase);
    assert!(
        phases.iter().all(|&t| t > 0.0),
        "a phase took no time: {text}"
    );
    let solver = number("solver_seconds");
    assert!(
        phases.iter().sum::<f64>() <= solver,
        "phases exceed solver_seconds: {text}"
    );
    assert!(phase("output") > 0.0 && phase("output") + solver <= number("wall_seconds"));

    assert!(out.join("particles.pvd").is_file(), "no particles.pvd");
    let has = |folder: &Path, extension: &str| {
        std::fs::read_dir(folder)
            .map(|entries| {
                entries
                    .filter_map(Result::ok)
                    .any(|e| e.path().extension().is_some_and(|x| x == extension))
            })
            .unwrap_or(false)
    };
    assert!(has(&out.join("frames"), "vtu"), "no frames/*.vtu");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("timeseries.csv written");
    assert!(
        csv.lines().count() >= 2,
        "timeseries.csv has no data rows:\n{csv}"
    );
    let header = csv.lines().next().unwrap_or_default();
    for column in [
        "kinetic_energy",
        "potential_energy",
        "thermal_energy",
        "lennard_jones_energy",
        "wall_work",
        "total_energy",
        "energy_deviation_percent",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "timeseries.csv lacks the {column} column: {header}"
        );
    }
    assert!(
        number("max_energy_deviation_percent") >= number("energy_deviation_percent").abs(),
        "the maximum deviation is below the final one: {text}"
    );
    assert!(
        csv.lines()
            .next()
            .is_some_and(|header| header.split(',').any(|c| c == "surface_particles")),
        "timeseries.csv has no surface_particles column:\n{csv}"
    );
    // The hydrostatic tank runs with the surface treatment on: its top layer is flagged.
    assert!(
        number("surface_particles") > 0.0,
        "no surface particles: {text}"
    );
    assert!(has(&out, "png"), "no PNG picture");

    // The free surface at the end (a snapshot time): the line of the water at rest,
    // within a spacing of the depth across the middle of the tank.
    let surface = std::fs::read_to_string(out.join("surface/t0.010.csv"))
        .expect("surface/t0.010.csv written");
    let mut lines = surface.lines();
    assert_eq!(lines.next(), Some("curve,x_m,y_m,cavity"));
    let case_text = std::fs::read_to_string(&case).expect("case file readable");
    let case = sphlab::case::Case::from_toml_str(&case_text).expect("shipped case is valid");
    let (depth, length, dx) = (
        case.reference_depth(),
        case.geometry.tank_length(),
        number("spacing"),
    );
    let mut middle = 0;
    for line in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().expect("a number"))
            .collect();
        assert_eq!(v.len(), 4, "row {line}");
        assert_eq!(v[3], 0.0, "the tank at rest traps no air: {line}");
        if (v[1] - 0.5 * length).abs() < length / 6.0 {
            middle += 1;
            assert!(
                (v[2] - depth).abs() < dx,
                "surface at y = {} against depth {depth}",
                v[2]
            );
        }
    }
    assert!(
        middle > 10,
        "only {middle} surface points across the middle"
    );
}

/// A run that blows up (a fixed step far above the acoustic limit) must stop with
/// exit code 1 and a message naming the time, the particle and the quantity, and
/// keep what it wrote: the summary (status "diverged"), the series and the frames,
/// including the state at which it stopped.
#[test]
fn diverging_run_stops_with_a_message_and_keeps_its_output() {
    let dir = scratch("diverging");
    let out = dir.join("out");
    let result = sphlab(&[
        "run",
        concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break_wet_bed.toml"),
        "--out",
        out.to_str().expect("scratch path is UTF-8"),
        "--quiet",
        "--set",
        "resolution.preset=coarse",
        "--set",
        "time.dt=0.002",
        "--set",
        "time.end=0.5",
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "stderr:\n{stderr}");
    for word in ["diverged at t =", "particle", "density"] {
        assert!(stderr.contains(word), "stderr lacks {word:?}:\n{stderr}");
    }
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json is kept"),
    )
    .expect("summary.json is JSON");
    assert_eq!(summary["status"], "diverged");
    assert!(summary["error"]
        .as_str()
        .is_some_and(|e| e.contains("particle")));
    assert!(out.join("particles.pvd").exists());
    assert!(out.join("timeseries.csv").exists());
    let frames = std::fs::read_dir(out.join("frames"))
        .expect("frames folder is kept")
        .count();
    assert!(
        frames >= 2,
        "the initial frame and the failing state are kept ({frames})"
    );
}

/// Every case file in `cases/` runs a short while to completion with the outputs it
/// asks for (VTK, PNG, free-surface profile), exit code 0. The periodic cases (film,
/// Poiseuille, Couette) have no tank: their surface profile once sized its grid from
/// an unbounded region and aborted at the final snapshot, allocating 65 TB.
#[test]
fn every_shipped_case_runs_to_its_end() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut names: Vec<_> = std::fs::read_dir(&cases)
        .expect("cases/ can be listed")
        .map(|e| e.expect("cases/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "cases/ holds {names:?}");
    for case in names {
        let stem = case
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("UTF-8 name");
        let out = scratch(&format!("case-{stem}")).join("out");
        // The coarsest preset is enough to check that the dam break runs.
        let mut args = vec![
            "run",
            case.to_str().expect("manifest path is UTF-8"),
            "--set",
            "time.end=0.002",
            "--out",
            out.to_str().expect("scratch path is UTF-8"),
            "--quiet",
        ];
        if stem.starts_with("dam_break") {
            args.extend(["--set", "resolution.preset=coarse"]);
        }
        let result = sphlab(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(0), "{stem}: stderr:\n{stderr}");
        let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
        let summary: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        assert_eq!(summary["status"], "completed", "{stem}: {text}");
        assert!(
            summary["steps"].as_u64().is_some_and(|n| n > 0),
            "{stem}: {text}"
        );
    }
}

#[test]
fn an_empty_case_file_is_refused() {
    rejects("empty-file", "", &[], "sets no key");
    rejects("comments-only", "# nothing here\n\n", &[], "sets no key");
}

#[test]
fn a_sound_speed_beside_depth_stiffness_is_refused() {
    rejects(
        "sound-speed-and-depth",
        "[eos]\nstiffness = \"depth\"\n",
        &["--set", "eos.sound_speed=30"],
        "eos.stiffness",
    );
}

#[test]
fn stop_at_then_resume() {
    let dir = scratch("stop-resume");
    let out = dir.join("out");
    let out_s = out.to_str().expect("scratch path is UTF-8");
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/dam_break_wet_bed.toml");
    let stopped = sphlab(&[
        "run",
        case.to_str().expect("UTF-8"),
        "--out",
        out_s,
        "--quiet",
        "--set",
        "resolution.particles_per_depth=16",
        "--set",
        "time.end=0.01",
        "--set",
        "output.png=false",
        "--stop-at",
        "0.004",
    ]);
    let err = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(0), "{err}");
    assert!(err.contains("sphlab resume"), "{err}");
    assert!(out.join("checkpoint.bin").is_file());
    let resumed = sphlab(&["resume", out_s, "--quiet"]);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(0), "{err}");
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("a summary");
    assert!(summary.contains("\"status\": \"completed\""), "{summary}");
    // At its end already: a later end is needed.
    let again = sphlab(&["resume", out_s, "--quiet"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert!(err.contains("time.end"), "{err}");
    let none = sphlab(&["resume", dir.join("nothing").to_str().expect("UTF-8")]);
    let err = String::from_utf8_lossy(&none.stderr);
    assert_eq!(none.status.code(), Some(2), "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
}
