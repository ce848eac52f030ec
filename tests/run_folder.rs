//! Runs a user can trust with their output folder: a folder holding an earlier run
//! is refused unless forced, forcing removes only that run's files, the final state
//! is always a frame, an interrupted run writes its state and says so, and the
//! binary refuses what the machine cannot hold before allocating it.

use sphlab::case::{Case, DAM_BREAK_WET_BED};
use sphlab::run::{run_case, RunError, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("folder-{name}"));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).expect("old scratch folder can be removed");
    }
    dir
}

/// The coarse dam break to `end`, VTK and CSV on, no pictures.
fn coarse(end: f64) -> Case {
    let overrides = [
        ("resolution.preset", "coarse"),
        ("time.end", &end.to_string()),
        ("output.png", "false"),
        ("output.frame_interval", "0.004"),
    ]
    .map(|(k, v)| (k.to_owned(), v.to_owned()));
    Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides).expect("case is valid")
}

fn quiet(out: &Path) -> RunOptions {
    let mut opts = RunOptions::new(out);
    opts.progress = false;
    opts
}

fn frames(out: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(out.join("frames"))
        .expect("frames folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The times the `.pvd` lists.
fn pvd_times(out: &Path) -> Vec<f64> {
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).expect("particles.pvd");
    pvd.lines()
        .filter_map(|l| l.split("timestep=\"").nth(1))
        .map(|t| t.split('"').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn an_earlier_run_is_refused_then_replaced_by_force_keeping_the_users_files() {
    let out = scratch("reuse");
    run_case(&coarse(0.01), &quiet(&out)).expect("first run");
    assert_eq!(
        frames(&out).len(),
        4,
        "frames at 0, 4, 8 ms and the end, 10 ms"
    );
    std::fs::write(out.join("my_notes.txt"), "mine").unwrap();

    let again = run_case(&coarse(0.005), &quiet(&out));
    match &again {
        Err(e @ RunError::Folder(_)) => {
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains("--force"), "{e}");
        }
        other => panic!("a reused folder was not refused: {other:?}"),
    }
    assert_eq!(frames(&out).len(), 4, "the refused run changed the folder");

    let mut forced = quiet(&out);
    forced.force = true;
    run_case(&coarse(0.005), &forced).expect("forced run");
    // 0, 4 ms and the end: nothing of the first run's four frames is left over.
    assert_eq!(
        frames(&out),
        ["frame_00000.vtu", "frame_00001.vtu", "frame_00002.vtu"]
    );
    assert_eq!(pvd_times(&out).last().copied(), Some(0.005));
    assert!(
        out.join("my_notes.txt").exists(),
        "--force removed a file of the user's"
    );
    assert!(
        !out.join(".sphlab.lock").exists(),
        "the lock outlived the run"
    );
}

#[test]
fn the_final_state_is_a_frame_when_the_end_is_off_the_frame_times() {
    let out = scratch("final");
    let summary = run_case(&coarse(0.006), &quiet(&out)).expect("run");
    let times = pvd_times(&out);
    assert_eq!(times.first().copied(), Some(0.0));
    assert_eq!(times.get(1).copied(), Some(0.004));
    assert_eq!(times.last().copied(), Some(summary.end_time));
    assert!((summary.end_time - 0.006).abs() < 1e-12);
    assert_eq!(summary.frames, 3);
}

#[test]
fn an_interrupted_run_writes_its_state_and_says_so() {
    let out = scratch("interrupted");
    let mut opts = quiet(&out);
    // As the signal handler of the binary sets it, before the first step.
    opts.interrupt = Some(Arc::new(AtomicUsize::new(15)));
    let e = run_case(&coarse(0.05), &opts).unwrap_err();
    assert!(matches!(e, RunError::Interrupted { signal: 15, .. }), "{e}");
    assert_eq!(e.exit_code(), 143);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted");
    let t = summary["end_time"].as_f64().unwrap();
    assert!(t > 0.0 && t < 0.05, "stopped at {t}");
    assert_eq!(
        pvd_times(&out).last().copied(),
        Some(t),
        "no frame at the stop"
    );
    let manifest = std::fs::read_to_string(out.join("manifest.txt")).unwrap();
    assert!(
        manifest.lines().any(|l| l == "frames/frame_00001.vtu"),
        "{manifest}"
    );
}

#[test]
fn sizes_beyond_the_machine_are_refused_before_any_allocation() {
    let out = scratch("huge");
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "cases/dam_break_wet_bed.toml", "--quiet", "--out"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_sphlab"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(&args)
            .output()
            .expect("sphlab runs")
    };
    for (extra, says) in [
        (
            &["--set", "resolution.particles_per_depth=100000"][..],
            "particles",
        ),
        (&["--set", "geometry.tank_length=1e300"][..], "particles"),
        (&["--threads", "100000"][..], "--threads"),
        (
            &["--set", "resolution.preset=fine", "--max-memory", "1M"][..],
            "--max-memory",
        ),
    ] {
        let done = run(extra);
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(says), "{extra:?}: {stderr}");
        assert!(!out.exists(), "{extra:?} made the output folder");
    }
}
