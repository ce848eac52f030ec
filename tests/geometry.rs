//! Geometry from primitives: the tank, `[[fluid_block]]`s and `[[wall_box]]`es are
//! laid with every boundary model's layers once each (corners, an obstacle on the
//! floor, boxes that meet: no particle twice, none missing), bad blocks are refused
//! naming the block, and moving walls follow their motion law and leave the run.

use sphlab::boundary::{BoundaryModel, Crespo2007, Monaghan1994, Morris1997, Reflective};
use sphlab::case::Case;
use sphlab::kernel::{CubicSpline, Kernel};
use sphlab::scene::Scene;
use sphlab::setup::{build_solver, physics_of, scene_of};
use std::collections::HashMap;
use std::path::Path;

/// A 3-D tank with a block of water, an obstacle standing on the floor against the
/// far wall, and a second box on top of the first (boxes that meet), on the lattice
/// of dx = 0.02.
const OBSTACLE_TANK_3D: &str = r#"
name = "obstacle"
dimension = 3
[geometry]
kind = "tank"
tank_length = 0.6
tank_height = 0.3
tank_width = 0.2
depth = 0.12
[resolution]
particles_per_depth = 6
[[fluid_block]]
name = "column"
lo = [0.0, 0.0, 0.0]
hi = [0.2, 0.12, 0.2]
[[wall_box]]
name = "block"
lo = [0.4, 0.0, 0.0]
hi = [0.6, 0.14, 0.14]
[[wall_box]]
name = "cap"
lo = [0.4, 0.14, 0.0]
hi = [0.5, 0.2, 0.14]
"#;

/// [`OBSTACLE_TANK_3D`] in the x-y plane.
const OBSTACLE_TANK_2D: &str = r#"
name = "obstacle"
[geometry]
kind = "tank"
tank_length = 0.6
tank_height = 0.3
depth = 0.12
[resolution]
particles_per_depth = 6
[[fluid_block]]
name = "column"
lo = [0.0, 0.0]
hi = [0.2, 0.12]
[[wall_box]]
name = "block"
lo = [0.4, 0.0]
hi = [0.6, 0.14]
[[wall_box]]
name = "cap"
lo = [0.4, 0.14]
hi = [0.5, 0.2]
"#;

fn scene<const D: usize, B: BoundaryModel>(case: &Case) -> Scene<f64, D> {
    let physics = physics_of::<f64, D>(case).expect("physical case");
    scene_of::<f64, D, CubicSpline, B>(case, &physics.eos)
}

/// Positions in units of dx/2, rounded: equal sites give equal keys.
fn key<const D: usize>(x: &sphlab::Vector<f64, D>, dx: f64) -> Vec<i64> {
    (0..D).map(|k| (2.0 * x[k] / dx).round() as i64).collect()
}

/// Every particle's site once: no two particles share a position.
fn assert_no_duplicates<const D: usize>(scene: &Scene<f64, D>, dx: f64, what: &str) {
    let mut seen = HashMap::new();
    for (i, x) in scene.particles.x.iter().enumerate() {
        if let Some(j) = seen.insert(key(x, dx), i) {
            panic!("{what}: particles {j} and {i} both at {x:?}");
        }
    }
}

fn check_layers<const D: usize, B: BoundaryModel>(case: &Case) {
    let dx = case.spacing();
    let s = scene::<D, B>(case);
    let what = format!("{}-D {}", D, B::NAME);
    assert_no_duplicates(&s, dx, &what);
    let p = &s.particles;
    // No fluid particle inside a wall box, none outside the tank.
    for i in 0..p.n_fluid {
        assert!(
            !s.walls.iter().any(|w| w.contains(&p.x[i])),
            "{what}: fluid particle {i} at {:?} is inside a wall",
            p.x[i]
        );
    }
    if !B::HAS_PARTICLES {
        assert_eq!(p.n_boundary(), 0, "{what} lays no wall particles");
        return;
    }
    // None missing: every lattice site inside a wall box and within the layers'
    // thickness of its faces, in reach of the tank's inside, holds a particle.
    let layers =
        B::layers((CubicSpline::SUPPORT * case.resolution.smoothing_ratio).ceil() as usize);
    let thickness = layers as f64 * dx;
    let present: std::collections::HashSet<Vec<i64>> =
        p.x[p.n_fluid..].iter().map(|x| key(x, dx)).collect();
    let g = &case.geometry;
    let extent = [g.tank_length(), g.tank_height(), g.tank_width()];
    let n: Vec<i64> = (0..D).map(|k| (extent[k] / dx).round() as i64).collect();
    let mut expected = 0usize;
    let mut idx = vec![-(layers as i64); D];
    'sites: loop {
        let x = sphlab::Vector::<f64, D>::from_fn(|k, _| (idx[k] as f64 + 0.5) * dx);
        if let Some(w) = s.walls.iter().position(|w| w.contains(&x)) {
            if s.walls[w].depth(&x) < thickness {
                expected += 1;
                assert!(
                    present.contains(&key(&x, dx)),
                    "{what}: no wall particle at {x:?} (wall {})",
                    s.wall_names[w]
                );
            }
        }
        for k in 0..D {
            idx[k] += 1;
            let top = if k == 1 { n[k] } else { n[k] + layers as i64 };
            if idx[k] < top {
                continue 'sites;
            }
            idx[k] = -(layers as i64);
        }
        break;
    }
    let plates: usize = p.n_boundary() - expected;
    assert_eq!(
        plates, 0,
        "{what}: {plates} wall particles beyond the layers"
    );
}

#[test]
fn an_obstacle_on_the_floor_and_boxes_that_meet_are_laid_once_each() {
    let case = Case::from_toml_str(OBSTACLE_TANK_3D).expect("valid case");
    check_layers::<3, Morris1997>(&case);
    check_layers::<3, Crespo2007>(&case);
    check_layers::<3, Monaghan1994>(&case);
    check_layers::<3, Reflective>(&case);
    let two_d = Case::from_toml_str(OBSTACLE_TANK_2D).expect("valid 2-D case");
    check_layers::<2, Morris1997>(&two_d);
    check_layers::<2, Crespo2007>(&two_d);
}

#[test]
fn the_obstacle_gets_only_its_shell() {
    let case = Case::from_toml_str(OBSTACLE_TANK_3D).expect("valid case");
    let s = scene::<3, Morris1997>(&case);
    let block = s
        .wall_names
        .iter()
        .position(|n| n == "block")
        .expect("named");
    let p = &s.particles;
    let on_block = (p.n_fluid..p.len())
        .filter(|&i| usize::from(p.wall[i]) == block)
        .count();
    // 10 x 7 x 7 sites, less those deeper than the layers from every face.
    let dx = case.spacing();
    let inner = (0..10)
        .flat_map(|i| (0..7).flat_map(move |j| (0..7).map(move |k| (i, j, k))))
        .filter(|&(i, j, k)| {
            let x = sphlab::Vector::<f64, 3>::new(
                0.4 + (i as f64 + 0.5) * dx,
                (j as f64 + 0.5) * dx,
                (k as f64 + 0.5) * dx,
            );
            s.walls[block].depth(&x) >= 3.0 * dx - 1e-12
        })
        .count();
    assert!(
        inner > 0,
        "the test box has an interior deeper than the layers"
    );
    let layers = Morris1997::layers(3);
    assert_eq!(layers, 3, "the count below assumes three layers");
    assert_eq!(on_block, 490 - inner);
}

#[test]
fn the_presets_lay_each_site_once() {
    for text in [
        sphlab::case::DAM_BREAK_WET_BED,
        sphlab::case::HYDROSTATIC_2D,
        sphlab::case::HYDROSTATIC_3D,
    ] {
        let coarse = [("resolution.particles_per_depth".to_owned(), "12".to_owned())];
        let case = Case::from_toml_str_with_overrides(text, &coarse).expect("shipped case");
        match case.dimension {
            3 => {
                check_layers_with_gate::<3, Morris1997>(&case);
                check_layers_with_gate::<3, Crespo2007>(&case);
            }
            _ => {
                check_layers_with_gate::<2, Morris1997>(&case);
                check_layers_with_gate::<2, Monaghan1994>(&case);
            }
        }
    }
}

/// No duplicates, and the gate's plate (if any) one layer of particles.
fn check_layers_with_gate<const D: usize, B: BoundaryModel>(case: &Case) {
    let dx = case.spacing();
    let s = scene::<D, B>(case);
    assert_no_duplicates(&s, dx, &format!("{} {}-D {}", case.name, D, B::NAME));
    if let Some(gate) = s.gate_wall {
        let xg = s.gate_x.expect("a gate has a place");
        let p = &s.particles;
        let on_gate: Vec<usize> = (p.n_fluid..p.len())
            .filter(|&i| usize::from(p.wall[i]) == gate)
            .collect();
        assert!(!on_gate.is_empty());
        assert!(
            on_gate.iter().all(|&i| p.x[i][0] == xg),
            "the gate is one plane"
        );
    }
}

/// Parses a case and expects an error whose message contains each of `needles`.
fn refused(text: &str, needles: &[&str]) {
    match Case::from_toml_str(text) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => {
            let message = e.to_string();
            assert_eq!(e.exit_code(), 2, "{message}");
            for n in needles {
                assert!(message.contains(n), "`{n}` not in: {message}");
            }
        }
    }
}

const TANK_2D: &str = r#"
name = "t"
[geometry]
kind = "tank"
tank_length = 1.0
tank_height = 0.5
depth = 0.2
[resolution]
particles_per_depth = 10
"#;

#[test]
fn bad_blocks_are_refused_naming_the_block() {
    let with = |extra: &str| format!("{TANK_2D}{extra}");
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\n[[wall_box]]\nname = \"rock\"\nlo = [0.3, 0.0]\nhi = [0.5, 0.1]\n"),
        &["fluid_block[0]", "`w`", "overlaps", "`rock`"],
    );
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.5, 0.0]\nhi = [1.2, 0.2]\n"),
        &["fluid_block[0]", "outside the tank", "along x"],
    );
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.1, 0.0]\nhi = [0.1, 0.2]\n"),
        &["fluid_block[0]", "zero size along x"],
    );
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.1, 0.0]\nhi = [0.105, 0.2]\n"),
        &["fluid_block[0]", "holds no particle"],
    );
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.1, 0.0, 0.0]\nhi = [0.3, 0.2, 0.1]\n"),
        &["fluid_block[0].lo", "[x, y]"],
    );
    refused(TANK_2D, &["fluid_block", "at least one"]);
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\n[[wall_box]]\nname = \"g\"\nlo = [0.5, 0.0]\nhi = [0.5, 0.5]\nmotion = [[0.1, 0.0, 1.0], [0.1, 0.0, 2.0]]\n"),
        &["wall_box[0].motion[1]", "after the row before"],
    );
    refused(
        &with("[[fluid_block]]\nname = \"w\"\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\n[[wall_box]]\nname = \"g\"\nlo = [0.5, 0.0]\nhi = [0.5, 0.0]\n"),
        &["wall_box[0]", "along x and y"],
    );
    // A preset's own blocks are named too.
    refused(
        "[[wall_box]]\nname = \"rock\"\nlo = [0.1, 0.0]\nhi = [0.2, 0.05]\n",
        &["wall_box[0]", "reservoir", "`rock`"],
    );
}

/// A dry-bed collapse released at once: a column against the back wall behind a
/// gate that leaves the run at t = 0.
const DRY_BED_RELEASE: &str = r#"
name = "dry_bed_release"
[geometry]
kind = "tank"
tank_length = 0.6
tank_height = 0.3
[resolution]
particles_per_depth = 16
[artificial_viscosity]
alpha = 0.1
[time]
end = 0.15
cfl = 0.2
[[fluid_block]]
name = "column"
lo = [0.0, 0.0]
hi = [0.15, 0.15]
[[wall_box]]
name = "gate"
lo = [0.1546875, 0.0]
hi = [0.1546875, 0.3]
remove_at = 0.0
"#;

#[test]
fn a_gate_removed_at_the_start_releases_the_column_without_leaks() {
    let case = Case::from_toml_str(DRY_BED_RELEASE).expect("valid case");
    let (mut solver, scene) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 2).expect("built");
    let gate = scene.gate_wall.expect("a box named gate");
    let before = solver.particles.n_boundary();
    let e0 = solver.energy();
    solver.run_to(case.time.end).expect("runs");
    assert_eq!(solver.removals.len(), 1);
    let removal = solver.removals[0];
    assert_eq!((removal.wall, removal.time), (gate, 0.0));
    assert_eq!(solver.particles.n_boundary(), before - removal.particles);
    assert!(removal.particles > 0);
    assert_eq!(solver.leaked_particles(), 0);
    // The front has run along the floor well past where the gate stood.
    let front = (0..solver.particles.n_fluid)
        .map(|i| solver.particles.x[i][0])
        .fold(f64::MIN, f64::max);
    assert!(front > 0.25, "front at {front} m");
    // The `front` probe follows the tip: half a spacing ahead of the last centre.
    let dx = case.spacing();
    let probe = sphlab::probe::front_above(&solver, 0.0);
    assert!(
        (probe - front - 0.5 * dx).abs() < 0.05 * dx,
        "front probe {probe} m, last centre {front} m, dx = {dx} m"
    );
    assert_eq!(
        sphlab::probe::front_above(&solver, 0.2),
        0.0,
        "no water 0.2 m up"
    );
    // No work was done on the fluid by the removal: the budget stays balanced.
    let e1 = solver.energy();
    let drift = (e1.total() - e0.total()).abs() / e0.potential.abs().max(1e-12);
    assert!(drift < 0.05, "energy budget drifted by {drift}");
}

#[test]
fn a_wall_follows_its_motion_table() {
    let text = format!(
        "{TANK_2D}[[fluid_block]]\nname = \"w\"\nlo = [0.0, 0.0]\nhi = [0.4, 0.2]\n\
         [[wall_box]]\nname = \"paddle\"\nlo = [0.6, 0.05]\nhi = [0.7, 0.1]\n\
         motion = [[0.0, 0.0, 0.0], [0.02, 0.5, 0.0], [0.04, 0.0, 0.0]]\n"
    );
    let case = Case::from_toml_str_with_overrides(&text, &[("time.end".into(), "0.05".into())])
        .expect("valid case");
    let (mut solver, scene) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 1).expect("built");
    let w = scene
        .wall_names
        .iter()
        .position(|n| n == "paddle")
        .expect("named");
    let p0 = solver
        .particles
        .wall
        .iter()
        .position(|&k| usize::from(k) == w)
        .expect("laid");
    let id = solver.particles.id[p0];
    let x0 = solver.particles.x[p0][0];
    solver.run_to(0.05).expect("runs");
    // The table's integral: a triangle of 0.04 s by 0.5 m/s.
    let travelled = solver.walls[w].lo[0] - 0.6;
    let dt = solver.last_dt.0;
    assert!(
        (travelled - 0.01).abs() < 2.0 * 0.5 * dt + 1e-12,
        "moved {travelled} m, the table 0.01 m (steps of {dt:e} s)"
    );
    assert_eq!(solver.walls[w].velocity[0], 0.0);
    // Its particles moved with it.
    let p = &solver.particles;
    let now = p.id.iter().position(|&k| k == id).expect("still there");
    assert!((p.x[now][0] - x0 - travelled).abs() < 1e-9);
}

/// The shipped dam break's own keys for its gate: `gate_remove_at` (a dry-bed
/// collapse released at once, listed in `summary.json`) and `gate_motion`.
fn dam_break(sets: &[(&str, &str)]) -> Result<Case, sphlab::case::CaseError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/dam_break_wet_bed.toml");
    let mut all = vec![
        ("resolution.particles_per_depth", "16"),
        ("output.vtk", "false"),
        ("output.png", "false"),
        ("output.surface", "false"),
        ("output.snapshots", "[]"),
    ];
    all.extend_from_slice(sets);
    let sets: Vec<(String, String)> = all
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    Case::from_file_with_overrides(path, &sets)
}

#[test]
fn the_dam_break_gate_removed_at_the_start_is_a_dry_bed_release() {
    let case = dam_break(&[
        ("geometry.layer_depth", "0"),
        ("geometry.gate_remove_at", "0"),
        ("time.end", "0.15"),
    ])
    .expect("a valid case");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("geometry-dam-break-release");
    let _ = std::fs::remove_dir_all(&dir);
    let mut opts = sphlab::run::RunOptions::new(&dir);
    opts.progress = false;
    let summary = sphlab::run::run_case(&case, &opts).expect("the run");
    assert_eq!(
        summary.removed_walls.len(),
        1,
        "{:?}",
        summary.removed_walls
    );
    let gone = &summary.removed_walls[0];
    assert_eq!((gone.wall.as_str(), gone.time), ("gate", 0.0));
    // The gate is one plane of particles across the tank's height.
    let rows = (0.3 / case.spacing()).round() as usize;
    assert_eq!(gone.particles, rows, "gate particles");
    assert_eq!(summary.leaked_particles, 0);
    assert_eq!(summary.gate_stuck_particles, Some(0));
    assert!(
        summary.front_x > 0.38 + 0.1,
        "front at {} m",
        summary.front_x
    );
    assert!(
        summary.max_energy_deviation_percent < 1.0,
        "energy {} %",
        summary.max_energy_deviation_percent
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written["removed_walls"][0]["wall"], "gate");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_dam_break_gate_follows_its_table() {
    let case = dam_break(&[
        (
            "geometry.gate_motion",
            "[[0.0, 0.0, 0.0], [0.04, 0.0, 3.0]]",
        ),
        ("time.end", "0.04"),
    ])
    .expect("a valid case");
    let (mut solver, scene) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 2).expect("built");
    let gate = scene.gate_wall.expect("a gate");
    // The height of the gate's lowest particle.
    let bottom = |p: &sphlab::particles::Particles<f64, 2>| {
        (p.n_fluid..p.len())
            .filter(|&i| usize::from(p.wall[i]) == gate)
            .map(|i| p.x[i][1])
            .fold(f64::MAX, f64::min)
    };
    let y0 = bottom(&solver.particles);
    solver.run_to(0.04).expect("runs");
    let y1 = bottom(&solver.particles);
    // A ramp from 0 to 3 m/s over 0.04 s lifts it 0.06 m; the velocity is read at
    // each step's start, so it lags by at most one step's worth.
    let dt = solver.last_dt.0;
    let lift = y1 - y0;
    assert!(
        (lift - 0.06).abs() < 3.0 * dt + 1e-12,
        "lifted {lift} m, the table 0.06 m (steps of {dt:e} s)"
    );
    for (key, value, needle) in [
        (
            "geometry.gate_motion",
            "[[0.1, 0.0, 1.0], [0.05, 0.0, 2.0]]",
            "geometry.gate_motion[1]",
        ),
        (
            "geometry.gate_motion",
            "[[0.0, 1.0]]",
            "geometry.gate_motion[0]",
        ),
        ("geometry.gate_motion", "[]", "geometry.gate_motion"),
        ("geometry.gate_remove_at", "-1", "geometry.gate_remove_at"),
    ] {
        let e = dam_break(&[(key, value)]).expect_err(value);
        assert!(e.to_string().contains(needle), "{value}: {e}");
    }
}
