//! Probes (`[[probe]]`, `probes.csv`): a hydrostatic tank's pressures and water level
//! against `ρ g (H − y)` and `H`, probes that leave the run's steps alone, and bad
//! probes refused with the key named.

use sphlab::case::{Case, CaseError};
use sphlab::run::{run_case, RunOptions};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("probes-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn hydrostatic(sets: &[(&str, &str)]) -> Result<Case, CaseError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
    let mut all = vec![
        ("time.end", "0.2"),
        ("output.vtk", "false"),
        ("output.png", "false"),
        ("output.snapshots", "[]"),
    ];
    all.extend_from_slice(sets);
    let sets: Vec<(String, String)> = all
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    Case::from_file_with_overrides(path, &sets)
}

const PROBES: &str = r#"[{name = "p_mid", kind = "pressure", at = [0.2, 0.1]},
    {name = "p_floor", kind = "pressure", at = [0.2, 0.0]},
    {name = "level", kind = "water_level", at = [0.2]}]"#;

fn run(case: &Case, name: &str) -> PathBuf {
    let dir = scratch(name);
    let mut opts = RunOptions::new(&dir);
    opts.progress = false;
    opts.threads = Some(1);
    run_case(case, &opts).expect("the run");
    dir
}

/// The columns of a CSV file by header name.
fn columns(path: &Path) -> Vec<(String, Vec<f64>)> {
    let text = std::fs::read_to_string(path).expect("the file");
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut cols: Vec<(String, Vec<f64>)> = names.into_iter().map(|n| (n, Vec::new())).collect();
    for line in lines {
        for (c, v) in cols.iter_mut().zip(line.split(',')) {
            c.1.push(v.parse().unwrap());
        }
    }
    cols
}

#[test]
fn a_hydrostatic_tank_reads_rho_g_depth_and_its_depth() {
    let case = hydrostatic(&[("probe", PROBES)]).expect("a valid case");
    let dir = run(&case, "tank");
    let cols = columns(&dir.join("probes.csv"));
    let get = |n: &str| &cols.iter().find(|(name, _)| name == n).unwrap().1;
    let (rho, g, depth, dx) = (1000.0, 9.81, 0.2, case.spacing());
    let rows = get("time").len();
    // A row at the start and one per 1e-4 s after.
    assert!(rows > 1500, "{rows} rows");
    // The tank rings acoustically after the start; over the second half of the run
    // the rings average out.
    let time = get("time");
    let settled = |values: &[f64]| {
        let late: Vec<f64> = values
            .iter()
            .zip(time)
            .filter(|(_, &t)| t >= 0.1)
            .map(|(v, _)| *v)
            .collect();
        late.iter().sum::<f64>() / late.len() as f64
    };
    let mid = settled(get("p_mid")) / (rho * g * (depth - 0.1)) - 1.0;
    let floor = settled(get("p_floor")) / (rho * g * depth) - 1.0;
    let level = (settled(get("level")) - depth) / dx;
    let ring = get("p_mid")
        .iter()
        .map(|p| (p / (rho * g * (depth - 0.1)) - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "mean over t >= 0.1 s: p_mid {mid:+.4}, p_floor {floor:+.4}, level {level:+.3} dx; \
         largest |p_mid| deviation {ring:.4}"
    );
    // Mid-depth within 1.5 %. On the floor the Shepard mean over the fluid half of
    // the support reads from about 0.7 h inside the fluid (2.5 % short of ρ g H
    // here), so within 4 %. The surface within half a spacing of the depth.
    assert!(mid.abs() < 0.015, "p_mid off by {mid}");
    assert!(floor.abs() < 0.04, "p_floor off by {floor}");
    assert!(level.abs() < 0.5, "level off by {level} dx");
    assert!(ring < 0.06, "p_mid rings by {ring}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn probes_change_no_step() {
    let plain = hydrostatic(&[("time.end", "0.05")]).unwrap();
    let probed = hydrostatic(&[("time.end", "0.05"), ("probe", PROBES)]).unwrap();
    let a = run(&plain, "plain");
    let b = run(&probed, "probed");
    let series = |d: &Path| std::fs::read(d.join("timeseries.csv")).unwrap();
    assert!(series(&a) == series(&b), "the time series differ");
    assert!(!a.join("probes.csv").exists());
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn bad_probes_are_refused_naming_the_key() {
    for (probes, key) in [
        (
            r#"[{name = "a", kind = "pressure", at = [0.1]}]"#,
            "probe[0].at",
        ),
        (
            r#"[{name = "a", kind = "water_level", at = [0.1, 0.2]}]"#,
            "probe[0].at",
        ),
        (
            r#"[{name = "a", kind = "water_level", at = [0.1]}, {name = "a", kind = "pressure", at = [0.1, 0.1]}]"#,
            "probe[1].name",
        ),
        (
            r#"[{name = "time", kind = "pressure", at = [0.1, 0.1]}]"#,
            "probe[0].name",
        ),
        (r#"[{name = "a", kind = "speed", at = [0.1, 0.1]}]"#, "kind"),
        (
            r#"[{name = "a", kind = "pressure", at = [0.1, 0.1], size = 2}]"#,
            "size",
        ),
    ] {
        let e = hydrostatic(&[("probe", probes)]).expect_err(probes);
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains(key), "{probes}: {e}");
    }
    let e = hydrostatic(&[("output.probe_interval", "0")]).expect_err("zero interval");
    assert!(e.to_string().contains("output.probe_interval"), "{e}");
}
