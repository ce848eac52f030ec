//! Probes (`[[probe]]`, `probes.csv`): a hydrostatic tank's pressures and water level
//! against `ρ g (H − y)` and `H`, its walls' forces against its weight and thrust,
//! probes that leave the run's steps alone, and bad probes refused with the key
//! named.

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

/// The mean of `values` over the rows at `time >= 0.1` s, once the tank's acoustic
/// ringing after the start has settled.
fn settled_mean(time: &[f64], values: &[f64]) -> f64 {
    let late: Vec<f64> = values
        .iter()
        .zip(time)
        .filter(|(_, &t)| t >= 0.1)
        .map(|(v, _)| *v)
        .collect();
    late.iter().sum::<f64>() / late.len() as f64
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
    let settled = |values: &[f64]| settled_mean(time, values);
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

const FORCES: &str = r#"[{name = "floor_y", kind = "force", body = "floor", component = "y"},
    {name = "floor_x", kind = "force", body = "floor", component = "x"},
    {name = "x0_x", kind = "force", body = "wall_x0", component = "x"},
    {name = "x1_x", kind = "force", body = "wall_x1", component = "x"}]"#;

/// The force probes of a resting tank: the floor carries the water's weight, the end
/// walls `½ ρ g H²` each (per metre of depth, 2-D), opposite and equal, under each
/// wall model with particles.
#[test]
fn a_resting_tank_s_walls_carry_its_weight_and_its_thrust() {
    for boundary in ["morris", "dbc", "monaghan", "adami2012"] {
        resting_tank_forces(boundary);
    }
}

fn resting_tank_forces(boundary: &str) {
    let model = format!("{boundary:?}");
    let case = hydrostatic(&[("probe", FORCES), ("boundary", &model)]).expect("a valid case");
    let dir = run(&case, &format!("forces-{boundary}"));
    let cols = columns(&dir.join("probes.csv"));
    let get = |n: &str| &cols.iter().find(|(name, _)| name == n).unwrap().1;
    let (rho, g, depth, length) = (1000.0, 9.81, 0.2, 0.4);
    let time = get("time");
    let settled = |values: &[f64]| settled_mean(time, values);
    let weight = rho * g * depth * length;
    let thrust = 0.5 * rho * g * depth * depth;
    let floor = settled(get("floor_y")) / -weight - 1.0;
    let x1 = settled(get("x1_x")) / thrust - 1.0;
    let x0 = settled(get("x0_x")) / -thrust - 1.0;
    let sideways = settled(get("floor_x")).abs() / weight;
    eprintln!(
        "{boundary}: mean over t >= 0.1 s: floor {floor:+.4} of -M g, wall_x1 {x1:+.4} and wall_x0 \
         {x0:+.4} of ±ρ g H²/2, floor along x {sideways:.1e} of M g"
    );
    // The weight within 1 % (the settled density carries it, the rest is the
    // ringing's mean); the end walls' thrust within 2 % (the fluid's pressure next
    // to a wall is the kernel's reading, `p_floor` above); no sideways force on the
    // floor, and the end walls' forces opposite (the tank is symmetric), to
    // round-off; nothing before the first step.
    assert!(floor.abs() < 0.01, "{boundary}: floor off by {floor}");
    assert!(
        x1.abs() < 0.02 && x0.abs() < 0.02,
        "{boundary}: end walls off by {x1}, {x0}"
    );
    assert!(sideways < 1e-9, "{boundary}: sideways {sideways}");
    let (a, b) = (get("x0_x"), get("x1_x"));
    let asymmetry = a
        .iter()
        .zip(b)
        .map(|(a, b)| (a + b).abs())
        .fold(0.0, f64::max);
    assert!(
        asymmetry < 1e-9 * thrust,
        "{boundary}: end walls differ by {asymmetry}"
    );
    assert!(
        get("floor_y")[0] == 0.0,
        "{boundary}: before the first step"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn probes_change_no_step() {
    let plain = hydrostatic(&[("time.end", "0.05")]).unwrap();
    let all = PROBES.trim_end_matches(']').to_owned() + ", " + FORCES.trim_start_matches('[');
    let probed = hydrostatic(&[("time.end", "0.05"), ("probe", &all)]).unwrap();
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
        (
            r#"[{name = "a", kind = "force", body = "box", component = "x"}]"#,
            "probe[0].body",
        ),
        (
            r#"[{name = "a", kind = "force", component = "x"}]"#,
            "probe[0].body",
        ),
        (
            r#"[{name = "a", kind = "force", body = "floor", component = "z"}]"#,
            "probe[0].component",
        ),
        (
            r#"[{name = "a", kind = "force", body = "floor", component = "up"}]"#,
            "component",
        ),
        (
            r#"[{name = "a", kind = "force", body = "floor", component = "y", at = [0.1]}]"#,
            "probe[0].at",
        ),
        (
            r#"[{name = "a", kind = "pressure", at = [0.1, 0.1], body = "floor"}]"#,
            "probe[0].body",
        ),
    ] {
        let e = hydrostatic(&[("probe", probes)]).expect_err(probes);
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains(key), "{probes}: {e}");
    }
    let force = r#"[{name = "a", kind = "force", body = "floor", component = "y"}]"#;
    let e = hydrostatic(&[("probe", force), ("boundary", "\"reflective\"")])
        .expect_err("a force probe on reflective walls");
    assert!(e.to_string().contains("probe[0].kind"), "{e}");
    let e = hydrostatic(&[("output.probe_interval", "0")]).expect_err("zero interval");
    assert!(e.to_string().contains("output.probe_interval"), "{e}");
}
