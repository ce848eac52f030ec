//! Checkpoints and `sphlab resume`: a run stopped part-way and resumed gives bitwise
//! the output of the run that was not stopped (time series, frames, `.pvd`, surface
//! profiles, pictures, the summary's physics), for every boundary model, with the gate
//! moving and the surface treatment on, in f32 and f64, 2-D and 3-D, periodic and
//! implicit, with probes, on another number of threads; and a checkpoint that is missing, damaged,
//! of another format or asked for a change it cannot take is refused with exit code 2.

use sphlab::case::{Case, DAM_BREAK_WET_BED};
use sphlab::checkpoint::{self, CheckpointError};
use sphlab::run::{resume_case, run_case, RunError, RunOptions};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

/// A fresh folder under cargo's per-target temporary folder.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("restart-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read_case(file: &str, sets: &[(&str, &str)]) -> Case {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(file);
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    Case::from_file_with_overrides(path, &sets).expect("a valid case")
}

fn options(out: &Path, threads: usize) -> RunOptions {
    let mut opts = RunOptions::new(out);
    opts.progress = false;
    opts.threads = Some(threads);
    opts
}

/// Every file a run wrote, relative to its folder, but the checkpoint, the manifest
/// and the summary (whose timings differ).
fn outputs(dir: &Path) -> Vec<String> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("a folder").flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let name = path
                .strip_prefix(dir)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            if !matches!(
                name.as_str(),
                "checkpoint.bin" | "manifest.txt" | "summary.json" | ".sphlab.lock"
            ) {
                files.push(name);
            }
        }
    }
    files.sort();
    files
}

/// The summary without what depends on the machine's speed.
fn physics_of_summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("a summary");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let map = v.as_object_mut().unwrap();
    // Timings, the thread count and the share of skipped surface tests (a resumed
    // run tests every particle at its first detection) are costs, not physics.
    map.retain(|k, _| {
        !k.contains("second") && k != "threads" && k != "surface_tests_skipped_percent"
    });
    v
}

/// Runs `case` whole on 2 threads, and stopped at `stop` then resumed on 1 thread;
/// asserts that both folders hold the same bytes.
fn assert_resume_is_bitwise(name: &str, case: &Case, stop: f64) {
    let whole = scratch(&format!("{name}-whole"));
    let parts = scratch(&format!("{name}-parts"));
    let a = run_case(case, &options(&whole, 2)).expect("the whole run");
    let mut opts = options(&parts, 2);
    opts.stop_at = Some(stop);
    let stopped = run_case(case, &opts).expect("the stopped run");
    assert_eq!(stopped.status, "stopped");
    assert!(stopped.end_time >= stop && stopped.end_time < case.time.end);
    assert!(
        stopped.steps < a.steps,
        "{name}: stopped after {} of {} steps",
        stopped.steps,
        a.steps
    );
    let b = resume_case(&options(&parts, 1), &[]).expect("the resumed run");
    assert_eq!(b.status, "completed");
    assert_eq!((a.steps, a.end_time), (b.steps, b.end_time), "{name}");
    let files = outputs(&whole);
    assert!(
        files.iter().any(|f| f == "timeseries.csv"),
        "{name}: {files:?}"
    );
    assert_eq!(files, outputs(&parts), "{name}: the same files");
    for f in &files {
        let x = std::fs::read(whole.join(f)).unwrap();
        let y = std::fs::read(parts.join(f)).unwrap();
        assert!(x == y, "{name}: {f} differs after a resume");
    }
    assert_eq!(
        physics_of_summary(&whole),
        physics_of_summary(&parts),
        "{name}"
    );
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}

/// The coarse paper case, short: gate moving, Dilts detection and h* = 2h on.
fn dam_break(sets: &[(&str, &str)]) -> Case {
    let mut all = vec![
        ("resolution.particles_per_depth", "16"),
        ("time.end", "0.03"),
        ("output.frame_interval", "0.01"),
        ("output.snapshots", "[0.02]"),
    ];
    all.extend_from_slice(sets);
    read_case("dam_break_wet_bed.toml", &all)
}

#[test]
fn dam_break_morris_f64_resumes_bitwise() {
    let probes = r#"[{name = "gate_foot", kind = "pressure", at = [0.38, 0.01]},
        {name = "bed", kind = "water_level", at = [0.6]}]"#;
    let case = dam_break(&[("probe", probes)]);
    assert_eq!(case.probes.len(), 2);
    assert!(case.surface.detect);
    assert_resume_is_bitwise("morris", &case, 0.013);
}

#[test]
fn dam_break_monaghan_f32_resumes_bitwise() {
    let case = dam_break(&[("boundary", "monaghan"), ("precision", "f32")]);
    assert_resume_is_bitwise("monaghan", &case, 0.017);
}

#[test]
fn dam_break_reflective_resumes_bitwise() {
    let case = dam_break(&[("boundary", "reflective"), ("output.png", "false")]);
    assert_resume_is_bitwise("reflective", &case, 0.011);
}

#[test]
fn dam_break_dbc_f32_resumes_bitwise() {
    let case = dam_break(&[
        ("boundary", "dbc"),
        ("precision", "f32"),
        ("output.png", "false"),
    ]);
    assert_resume_is_bitwise("dbc", &case, 0.021);
}

#[test]
fn dam_break_3d_resumes_bitwise() {
    let case = dam_break(&[
        ("dimension", "3"),
        ("resolution.particles_per_depth", "9"),
        ("time.end", "0.02"),
        ("output.png", "false"),
    ]);
    assert_resume_is_bitwise("3d", &case, 0.009);
}

#[test]
fn periodic_film_with_implicit_viscosity_resumes_bitwise() {
    let case = read_case(
        "film_inclined_plane.toml",
        &[
            ("resolution.particles_per_depth", "10"),
            ("time.viscous_step", "implicit"),
            ("time.end", "0.02"),
            ("output.frame_interval", "0.005"),
        ],
    );
    assert!(case.surface.detect);
    assert_resume_is_bitwise("film", &case, 0.0071);
}

#[test]
fn hydrostatic_3d_resumes_bitwise() {
    let case = read_case(
        "hydrostatic_3d.toml",
        &[
            ("resolution.particles_per_depth", "6"),
            ("time.end", "0.02"),
            ("output.frame_interval", "0.005"),
        ],
    );
    assert_resume_is_bitwise("hydrostatic3d", &case, 0.012);
}

#[test]
fn periodic_checkpoints_and_a_signal_leave_a_checkpoint_to_resume_from() {
    let case = dam_break(&[
        ("output.png", "false"),
        ("output.checkpoint_interval", "0.005"),
    ]);
    let whole = scratch("signal-whole");
    let parts = scratch("signal-parts");
    run_case(&case, &options(&whole, 1)).expect("the whole run");
    // A signal that arrived before the first step: the run stops after it has
    // taken its first few steps.
    let mut opts = options(&parts, 1);
    opts.interrupt = Some(Arc::new(AtomicUsize::new(15)));
    match run_case(&case, &opts) {
        Err(e @ RunError::Interrupted { .. }) => assert_eq!(e.exit_code(), 128 + 15),
        other => panic!("expected an interruption, got {other:?}"),
    }
    let cp = checkpoint::read(&parts).expect("a checkpoint at the interruption");
    assert!(cp.header.time > 0.0 && cp.header.steps > 0);
    let b = resume_case(&options(&parts, 2), &[]).expect("the resumed run");
    assert_eq!(b.status, "completed");
    for f in outputs(&whole) {
        assert!(
            std::fs::read(whole.join(&f)).unwrap() == std::fs::read(parts.join(&f)).unwrap(),
            "{f} differs after a resume"
        );
    }
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}

/// A finished run with its checkpoint, for the refusals below.
fn finished_run(name: &str) -> PathBuf {
    let dir = scratch(name);
    let case = dam_break(&[
        ("output.png", "false"),
        ("output.vtk", "false"),
        ("output.snapshots", "[]"),
        ("time.end", "0.004"),
    ]);
    run_case(&case, &options(&dir, 1)).expect("a run");
    dir
}

fn refusal(dir: &Path, sets: &[(&str, &str)]) -> RunError {
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    resume_case(&options(dir, 1), &sets).expect_err("a refusal")
}

#[test]
fn a_finished_run_is_extended_with_a_later_end() {
    let dir = finished_run("extend");
    let rows = |d: &Path| {
        std::fs::read_to_string(d.join("timeseries.csv"))
            .unwrap()
            .lines()
            .count()
    };
    let before = rows(&dir);
    let s = resume_case(&options(&dir, 1), &[("time.end".into(), "0.006".into())])
        .expect("an extension");
    assert_eq!(s.status, "completed");
    assert!((s.end_time - 0.006).abs() < 1e-12);
    assert_eq!(rows(&dir), before + 1, "one more row, at the new end");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn damaged_foreign_or_missing_checkpoints_are_refused() {
    let dir = finished_run("refuse");
    let path = dir.join(checkpoint::FILE_NAME);
    let good = std::fs::read(&path).unwrap();

    // An end not after the checkpoint, and a change a resume cannot take.
    let e = refusal(&dir, &[]);
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("time.end"), "{e}");
    let e = refusal(&dir, &[("fluid.viscosity", "0.1")]);
    assert_eq!(e.exit_code(), 2);
    assert!(
        e.to_string().contains("fluid.viscosity") && e.to_string().contains("only time.end"),
        "{e}"
    );

    // One flipped bit in the state, a truncated file, another format version.
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    let truncated = good[..good.len() - 100].to_vec();
    let mut other_format = good.clone();
    other_format[8..12].copy_from_slice(&(checkpoint::FORMAT_VERSION + 1).to_le_bytes());
    for (what, bytes, expect) in [
        ("flipped", flipped, "checksum"),
        ("truncated", truncated, "checksum"),
        ("other format", other_format, "format"),
        ("not a checkpoint", b"hello".to_vec(), "does not start"),
    ] {
        std::fs::write(&path, &bytes).unwrap();
        let e = refusal(&dir, &[("time.end", "0.006")]);
        assert_eq!(e.exit_code(), 2, "{what}: {e}");
        assert!(matches!(e, RunError::Checkpoint(_)), "{what}: {e:?}");
        assert!(e.to_string().contains(expect), "{what}: {e}");
    }
    std::fs::remove_file(&path).unwrap();
    let e = refusal(&dir, &[("time.end", "0.006")]);
    assert!(
        matches!(e, RunError::Checkpoint(CheckpointError::Missing { .. })),
        "{e:?}"
    );
    assert_eq!(e.exit_code(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A resume reads the case back from the checkpoint's TOML: every shipped case and
/// the default job must read back equal to itself.
#[test]
fn every_shipped_case_reads_back_from_its_toml() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut cases = vec![Case::from_toml_str(DAM_BREAK_WET_BED).unwrap()];
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        cases.push(Case::from_file(entry.path()).expect("a shipped case"));
    }
    for case in cases {
        let text = toml::to_string(&case).expect("TOML");
        let back =
            Case::from_toml_str(&text).unwrap_or_else(|e| panic!("{}: {e}\n{text}", case.name));
        assert_eq!(back, case, "{}", case.name);
    }
}

/// A tank of boxes: a gate that leaves the run at 0.01 s and a paddle on a motion
/// table; stopped before the removal, and after it.
#[test]
fn a_resume_across_a_wall_removal_and_a_motion_table_is_bitwise() {
    let text = r#"
name = "boxes"
[geometry]
kind = "tank"
tank_length = 0.6
tank_height = 0.3
[resolution]
particles_per_depth = 16
[time]
end = 0.03
[output]
frame_interval = 0.01
snapshots = [0.02]
[[fluid_block]]
name = "column"
lo = [0.0, 0.0]
hi = [0.15, 0.15]
[[wall_box]]
name = "gate"
lo = [0.1546875, 0.0]
hi = [0.1546875, 0.3]
velocity = [0.0, 0.5]
remove_at = 0.01
[[wall_box]]
name = "paddle"
lo = [0.45, 0.0]
hi = [0.5, 0.05]
motion = [[0.0, 0.0, 0.0], [0.02, -0.5, 0.0], [0.03, 0.0, 0.0]]
[[probe]]
name = "tip"
kind = "front"
at = [0.0]
"#;
    let case = Case::from_toml_str(text).expect("valid case");
    assert_resume_is_bitwise("removal-before", &case, 0.005);
    assert_resume_is_bitwise("removal-after", &case, 0.015);
}
