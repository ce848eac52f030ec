//! Guards free-surface detection after Dilts (2000) (`sphlab::surface`, SPEC §7) and
//! the surface treatment in the solver:
//! - lattice bodies (spacing dx, h = s dx, s = 1.0 … 2.0, f32 and f64) flag exactly
//!   their outer layer: a 2-D square, a 2-D digital disc, a 3-D block (every particle
//!   on a face, edges and corners included, and nothing one layer in);
//! - the exact 2-D arc coverage agrees with a dense sampling of each circle on
//!   jittered lattices (sampling may only miss gaps, never invent them);
//! - boundary particles, and for the reflective model the wall boxes, cover: a block
//!   resting on a floor is not flagged along the floor;
//! - the dam break, run to t = 0.406 s with the treatment on (20 particles across the
//!   column; the coarse preset under `--ignored`), keeps surface particles at p = 0
//!   and h = 2 h0 (the others at h0), and flags a plausible fraction of its
//!   particles; a PNG with the surface marked is written for a look;
//! - along that dam break, Verlet lists that widen the candidates of new surface
//!   particles instead of building hold the pairs of a fresh build at every step;
//! - the solver's detection, which does not test again particles whose interior is
//!   proven to last, gives at every step of a 2-D and a 3-D dam break the flags of a
//!   full test.

use sphlab::boundary::{Morris1997, Wall};
use sphlab::case::{Case, DAM_BREAK_WET_BED};
use sphlab::kernel::{CubicSpline, Kernel};
use sphlab::neighbours::{Neighbours, Periodicity, SearchInput, CHUNK};
use sphlab::output::{render_particles, PictureStyle};
use sphlab::setup::build_solver;
use sphlab::simulation::frame_of;
use sphlab::solver::Parallelism;
use sphlab::surface::{Dilts2000, SurfaceInput};
use sphlab::{Real, Vector};

/// Lattice spacing of the test bodies [m].
const DX: f64 = 0.01;

/// Flags of `fluid` (then `boundary`) particles at the given positions [m], all with
/// `h = ratio · DX`, the walls covering when `walls` is not empty, on `threads` threads.
fn flags_with<T: Real, const D: usize>(
    fluid: &[[f64; D]],
    boundary: &[[f64; D]],
    ratio: f64,
    walls: &[Wall<T, D>],
    periodic: &Periodicity<T, D>,
    threads: usize,
) -> Vec<bool> {
    let x: Vec<Vector<T, D>> = fluid
        .iter()
        .chain(boundary)
        .map(|p| Vector::from_fn(|k, _| T::lit(p[k])))
        .collect();
    let h = vec![T::lit(ratio * DX); x.len()];
    let par = Parallelism::new(threads).expect("thread pool");
    let mut grid = Neighbours::<T, D>::default();
    let support = T::lit(CubicSpline::SUPPORT);
    let search = SearchInput {
        x: &x,
        h: &h,
        n_fluid: fluid.len(),
        support,
        periodic,
    };
    par.install(|| grid.rebuild(search))
        .expect("neighbour grid");
    let input = SurfaceInput {
        n_fluid: fluid.len(),
        x: &x,
        radius: &h,
        walls,
        walls_cover: !walls.is_empty(),
        periodic,
    };
    let mut surface = vec![true; x.len()];
    let mut detector = Dilts2000::<T, D>::new();
    par.install(|| detector.detect(&input, &grid.chunks, &mut surface));
    assert!(
        surface[fluid.len()..].iter().all(|&s| !s),
        "a boundary particle was flagged"
    );
    surface.truncate(fluid.len());
    surface
}

fn flags<T: Real, const D: usize>(fluid: &[[f64; D]], ratio: f64) -> Vec<bool> {
    flags_with::<T, D>(fluid, &[], ratio, &[], &Periodicity::default(), 2)
}

/// Lattice sites `(i + 1/2) DX` for the index set `keep`.
fn sites<const D: usize>(indices: &[[i64; D]]) -> Vec<[f64; D]> {
    indices
        .iter()
        .map(|idx| std::array::from_fn(|k| (idx[k] as f64 + 0.5) * DX))
        .collect()
}

/// All indices of `0..n` along every axis.
fn cube<const D: usize>(n: i64) -> Vec<[i64; D]> {
    let total = n.pow(D as u32);
    (0..total)
        .map(|mut m| {
            std::array::from_fn(|_| {
                let c = m % n;
                m /= n;
                c
            })
        })
        .collect()
}

/// Describes the first mismatch between `got` and `expected` at lattice `indices`.
fn compare<const D: usize>(what: &str, indices: &[[i64; D]], got: &[bool], expected: &[bool]) {
    let wrong: Vec<String> = indices
        .iter()
        .zip(got.iter().zip(expected))
        .filter(|(_, (g, e))| g != e)
        .map(|(idx, (g, _))| format!("{idx:?} flagged = {g}"))
        .collect();
    assert!(
        wrong.is_empty(),
        "{what}: {} of {} particles misclassified, e.g. {:?}",
        wrong.len(),
        indices.len(),
        &wrong[..wrong.len().min(6)]
    );
}

const RATIOS: [f64; 5] = [1.0, 1.3, 1.5, 1.75, 2.0];

fn square<T: Real>() {
    let n = 12;
    let indices = cube::<2>(n);
    let expected: Vec<bool> = indices
        .iter()
        .map(|idx| idx.iter().any(|&c| c == 0 || c == n - 1))
        .collect();
    for ratio in RATIOS {
        let got = flags::<T, 2>(&sites(&indices), ratio);
        compare(
            &format!("{} square, h = {ratio} dx", T::NAME),
            &indices,
            &got,
            &expected,
        );
    }
}

#[test]
fn square_flags_exactly_its_outer_layer_f64() {
    square::<f64>();
}

#[test]
fn square_flags_exactly_its_outer_layer_f32() {
    square::<f32>();
}

/// A digital disc: the lattice sites within `radius` (in units of DX) of a centre that
/// is off the lattice's symmetry points. Its outer layer: the sites with at least one
/// of their four axial lattice neighbours outside the disc. (A site whose axial
/// neighbours are all present but a diagonal one is missing is covered, since the
/// axial discs overlap by 2 · 67.4° − 90° at s = 1.3.)
///
/// Up to h = 1.5 dx exactly the outer layer is flagged. From h ≈ 1.6 dx on, a site at
/// the inner corner of a step of the digital boundary (one axial neighbour missing,
/// the diagonal one beside it present) is covered: the diagonal disc (half-angle
/// acos(√2 / 2s)) and the side disc (acos(1 / 2s)) overlap once the two half-angles
/// sum to more than 135°. Dilts' criterion is then still applied exactly, but the
/// step is smoothed over, so for h ≥ 1.75 dx the flags must be the outer layer less
/// some such step corners, and nothing else.
fn disc<T: Real>() {
    for radius in [4.6, 7.3, 11.8] {
        let centre = [0.27, -0.41];
        let inside = |i: i64, j: i64| {
            let (x, y) = (i as f64 - centre[0], j as f64 - centre[1]);
            x * x + y * y <= radius * radius
        };
        let r = radius.ceil() as i64 + 1;
        let indices: Vec<[i64; 2]> = (-r..=r)
            .flat_map(|i| (-r..=r).map(move |j| [i, j]))
            .filter(|&[i, j]| inside(i, j))
            .collect();
        let expected: Vec<bool> = indices
            .iter()
            .map(|&[i, j]| {
                !(inside(i + 1, j) && inside(i - 1, j) && inside(i, j + 1) && inside(i, j - 1))
            })
            .collect();
        // One axial neighbour missing and a diagonal beside it present.
        let step_corner = |i: i64, j: i64| {
            let axial = [(1, 0), (-1, 0), (0, 1), (0, -1)];
            let missing: Vec<_> = axial
                .iter()
                .filter(|(a, b)| !inside(i + a, j + b))
                .collect();
            missing.len() == 1 && {
                let (a, b) = *missing[0];
                inside(i + a - b, j + b + a) || inside(i + a + b, j + b - a)
            }
        };
        for ratio in RATIOS {
            let got = flags::<T, 2>(&sites(&indices), ratio);
            let what = format!("{} disc of radius {radius} dx, h = {ratio} dx", T::NAME);
            if ratio <= 1.5 {
                compare(&what, &indices, &got, &expected);
            } else {
                let smoothed: Vec<bool> = indices
                    .iter()
                    .zip(got.iter().zip(&expected))
                    .map(|(&[i, j], (&g, &e))| {
                        if e && !g && step_corner(i, j) {
                            false
                        } else {
                            e
                        }
                    })
                    .collect();
                compare(&what, &indices, &got, &smoothed);
            }
        }
    }
}

#[test]
fn disc_flags_exactly_its_outer_layer_f64() {
    disc::<f64>();
}

#[test]
fn disc_flags_exactly_its_outer_layer_f32() {
    disc::<f32>();
}

/// A 3-D block flags exactly its faces: every particle with a coordinate index at 0 or
/// n − 1 (which includes the edges and corners, where several faces meet), and none
/// of the particles one layer in.
fn block<T: Real>() {
    let n = 8;
    let indices = cube::<3>(n);
    let expected: Vec<bool> = indices
        .iter()
        .map(|idx| idx.iter().any(|&c| c == 0 || c == n - 1))
        .collect();
    for ratio in [1.0, 1.3, 2.0] {
        let got = flags::<T, 3>(&sites(&indices), ratio);
        compare(
            &format!("{} block, h = {ratio} dx", T::NAME),
            &indices,
            &got,
            &expected,
        );
    }
}

#[test]
fn block_flags_exactly_its_faces_f64() {
    block::<f64>();
}

#[test]
fn block_flags_exactly_its_faces_f32() {
    block::<f32>();
}

/// Whether part of particle `i`'s circle (radius r) is outside every disc (radius r)
/// of the others, checked at `samples` points of the circle: a reference that can
/// only miss gaps narrower than the sample spacing.
fn sampled_surface(x: &[[f64; 2]], r: f64, samples: usize) -> Vec<bool> {
    (0..x.len())
        .map(|i| {
            (0..samples).any(|s| {
                let a = std::f64::consts::TAU * (s as f64 + 0.5) / samples as f64;
                let p = [x[i][0] + r * a.cos(), x[i][1] + r * a.sin()];
                !x.iter()
                    .enumerate()
                    .any(|(j, q)| j != i && (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) <= r * r)
            })
        })
        .collect()
}

/// A deterministic value in [-1/2, 1/2) from an index (a multiplicative hash).
fn jitter(i: usize, axis: usize) -> f64 {
    sphlab::scene::hash_unit(i, axis)
}

#[test]
fn exact_arcs_agree_with_dense_sampling_on_jittered_lattices() {
    let n = 14;
    for (amplitude, ratio) in [(0.2, 1.3), (0.4, 1.3), (0.6, 1.0), (0.6, 1.5)] {
        let x: Vec<[f64; 2]> = sites(&cube::<2>(n))
            .iter()
            .enumerate()
            .map(|(i, p)| std::array::from_fn(|k| p[k] + amplitude * DX * jitter(i, k)))
            .collect();
        let exact = flags::<f64, 2>(&x, ratio);
        let sampled = sampled_surface(&x, ratio * DX, 7200);
        let invented = (0..x.len()).filter(|&i| sampled[i] && !exact[i]).count();
        let missed = (0..x.len()).filter(|&i| exact[i] && !sampled[i]).count();
        let count = exact.iter().filter(|&&s| s).count();
        println!(
            "jitter ±{:.0} % dx, h = {ratio} dx: {count} exact, {} sampled, {missed} gaps below the sampling",
            50.0 * amplitude,
            sampled.iter().filter(|&&s| s).count()
        );
        assert_eq!(invented, 0, "sampling found gaps the exact test did not");
        // A gap narrower than 0.05° is possible but rare; more than one in a
        // 196-particle body would mean the arcs are computed wrongly.
        assert!(
            missed <= 1,
            "{missed} particles flagged without a sampled gap"
        );
        // Jitter moves a few edge particles in and out of cover, but the outer layer
        // stays mostly flagged.
        assert!(
            count >= 3 * (n as usize - 1),
            "{count} flags: not even most of the outer layer"
        );
    }
}

/// A 2-D block resting on a floor at y = 0 against a back wall at x = 0: with the
/// floor and wall as boundary particles (three layers, as Morris walls) or as
/// covering wall boxes (the reflective model), only the top row and the free side are
/// surface.
#[test]
fn walls_and_boundary_particles_cover() {
    let n = 10;
    let indices = cube::<2>(n);
    let fluid = sites(&indices);
    let expected: Vec<bool> = indices
        .iter()
        .map(|&[i, j]| i == n - 1 || j == n - 1)
        .collect();

    let mut boundary = Vec::new();
    for i in -3..n + 3 {
        for j in -3..n + 3 {
            if (i < 0 || j < 0) && i < n + 3 {
                boundary.push([i, j]);
            }
        }
    }
    let boundary = sites(&boundary);
    let got = flags_with::<f64, 2>(&fluid, &boundary, 1.3, &[], &Periodicity::default(), 2);
    compare("boundary particles", &indices, &got, &expected);

    let far = 1.0e6;
    let floor = Wall {
        lo: Vector::from([-far, -far]),
        hi: Vector::from([far, 0.0]),
        velocity: Vector::zeros(),
    };
    let back = Wall {
        lo: Vector::from([-far, -far]),
        hi: Vector::from([0.0, far]),
        velocity: Vector::zeros(),
    };
    let got = flags_with::<f64, 2>(&fluid, &[], 1.3, &[floor, back], &Periodicity::default(), 2);
    compare("wall boxes", &indices, &got, &expected);

    // The same in 3-D with a floor box: only the faces other than the floor.
    let n = 6;
    let indices = cube::<3>(n);
    let expected: Vec<bool> = indices
        .iter()
        .map(|idx| idx[1] == n - 1 || [idx[0], idx[2]].iter().any(|&c| c == 0 || c == n - 1))
        .collect();
    let floor = Wall {
        lo: Vector::from([-far, -far, -far]),
        hi: Vector::from([far, 0.0, far]),
        velocity: Vector::zeros(),
    };
    let got = flags_with::<f64, 3>(
        &sites(&indices),
        &[],
        1.3,
        &[floor],
        &Periodicity::default(),
        2,
    );
    compare("3-D floor box", &indices, &got, &expected);
}

#[test]
fn flags_do_not_depend_on_the_thread_count() {
    let x: Vec<[f64; 2]> = sites(&cube::<2>(40))
        .iter()
        .enumerate()
        .map(|(i, p)| std::array::from_fn(|k| p[k] + 0.5 * DX * jitter(i, k)))
        .collect();
    let one = flags_with::<f64, 2>(&x, &[], 1.3, &[], &Periodicity::default(), 1);
    let three = flags_with::<f64, 2>(&x, &[], 1.3, &[], &Periodicity::default(), 3);
    assert_eq!(one, three);
}

/// The time of the paper's Fig. 14 snapshot at which the fraction is checked [s].
const CHECK_TIME: f64 = 0.406;

/// The wet-bed dam break with the default surface treatment (detection every step,
/// h* = 2 h), to t = 0.406 s, at `particles_per_depth` across the 0.15 m column.
/// Checked:
/// - every flagged fluid particle is held at p = 0 with h = 2 h0, every other one has
///   h = h0 (the flags and h of the latest detection, applied after one step);
/// - the surface fraction is plausible. The wet bed makes the free surface span the
///   whole tank, from the back wall to the end wall, so at least one particle per
///   spacing along the tank length L is on it: the lower bound is 0.9 L/dx (a few
///   particles may be shielded where the surface folds). The bore adds length (a
///   plunging front, a jet, droplets) but less than half again the tank length, and
///   the surface layer is at most two particles thick (with h* = 2 h the top layer
///   floats a fraction of dx above the next, which then opens in places): the upper
///   bound is 2 × 1.5 L/dx = 3 L/dx. A detector that flagged the bulk (or nothing)
///   would land far outside.
fn dam_break_surface(particles_per_depth: u32) {
    let overrides = [
        (
            "resolution.particles_per_depth".to_string(),
            particles_per_depth.to_string(),
        ),
        ("time.end".to_string(), CHECK_TIME.to_string()),
    ];
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)
        .expect("shipped case is valid");
    assert!(
        case.surface.detect,
        "the dam break uses the surface treatment"
    );
    let (mut solver, scene) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 2).expect("solver builds");
    let started = std::time::Instant::now();
    solver
        .run_to(CHECK_TIME)
        .unwrap_or_else(|e| panic!("dam break failed: {e}"));
    let seconds = started.elapsed().as_secs_f64();

    let p = &solver.particles;
    let dx = case.spacing();
    let k = solver.surface.h_factor;
    for i in 0..p.n_fluid {
        if p.surface[i] {
            assert_eq!(
                p.p[i], 0.0,
                "surface particle {} has p = {}",
                p.id[i], p.p[i]
            );
            assert_eq!(
                p.h[i],
                k * p.h0[i],
                "surface particle {} has h = {}",
                p.id[i],
                p.h[i]
            );
        } else {
            assert_eq!(
                p.h[i], p.h0[i],
                "interior particle {} has h = {}",
                p.id[i], p.h[i]
            );
        }
    }
    let count = solver.surface_particles();
    let fraction = count as f64 / p.n_fluid as f64;
    let lower = 0.9 * scene.length / dx;
    let upper = 3.0 * scene.length / dx;
    println!(
        "dam break ({particles_per_depth} across) to t = {:.3} s: {} steps in {seconds:.1} s; {count} of {} fluid \
         particles on the surface ({:.1} %); band [{lower:.0}, {upper:.0}]; \
         {} leaked",
        solver.time,
        solver.steps,
        p.n_fluid,
        100.0 * fraction,
        solver.leaked_particles()
    );
    assert_eq!(solver.leaked_particles(), 0);
    assert!(
        (lower..=upper).contains(&(count as f64)),
        "{count} surface particles, outside [{lower:.0}, {upper:.0}]"
    );

    // A picture for a look by eye, kept beside the test binary's scratch files.
    let frame = frame_of(&solver);
    let is_boundary: Vec<bool> = (0..p.len()).map(|i| !p.is_fluid(i)).collect();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "dam_break_{particles_per_depth}_surface_0.406s.png"
    ));
    let style = PictureStyle {
        width_px: 1600,
        bounds: ([-4.0 * dx, scene.length + 4.0 * dx], [-4.0 * dx, 0.3]),
        title: format!(
            "dam break, {particles_per_depth} particles across, t = {:.3} s (red: free surface)",
            solver.time
        ),
        max_speed: Some((2.0 * 9.81 * 0.15_f64).sqrt()),
    };
    render_particles(&path, &frame, &is_boundary, &style).expect("picture renders");
    println!("picture: {}", path.display());
}

/// 20 particles across the column (dx = 7.5 mm, about 1 400 fluid particles): a quarter
/// of a minute on two idle cores.
#[test]
fn dam_break_surface_at_0_406_s() {
    dam_break_surface(20);
}

/// The coarse preset (35 across, 4 124 fluid particles): about 30 s on two idle cores,
/// several minutes on a loaded box, so left to `--ignored`.
#[test]
#[ignore = "several minutes on a loaded two-core machine"]
fn coarse_dam_break_surface_at_0_406_s() {
    dam_break_surface(35);
}

/// A measurement, not a check: the share of free-surface detection in the step of the
/// default dam break (medium preset, 9 472 fluid particles, treatment on), to
/// t = 0.15 s on two threads. Every 20 steps the detector is also run on its own, on
/// the state and lists of that step, so that both timings see the same machine load.
/// `cargo test --release --test surface -- --ignored --nocapture detection_cost`.
#[test]
#[ignore = "a timing measurement of about a minute; run it by name"]
fn detection_cost_on_the_medium_dam_break() {
    let overrides = [("time.end".to_string(), "0.15".to_string())];
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)
        .expect("shipped case is valid");
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 2).expect("solver builds");
    let end = case.time.end;
    let (steps, step_seconds, samples, detect_seconds) = solver.in_pool(|s| {
        let mut detector = Dilts2000::<f64, 2>::new();
        let mut flags = vec![false; s.particles.len()];
        let (mut steps, mut step_seconds, mut samples, mut detect_seconds) = (0u64, 0.0, 0u64, 0.0);
        while s.time < end - 1e-12 {
            let t0 = std::time::Instant::now();
            s.step(end).expect("step");
            step_seconds += t0.elapsed().as_secs_f64();
            steps += 1;
            if steps % 20 == 0 {
                let p = &s.particles;
                let input = SurfaceInput {
                    n_fluid: p.n_fluid,
                    x: &p.x,
                    radius: &p.h0,
                    walls: &s.walls,
                    walls_cover: false,
                    periodic: &s.periodic,
                };
                let t0 = std::time::Instant::now();
                detector.detect(&input, &s.neighbours.chunks, &mut flags);
                detect_seconds += t0.elapsed().as_secs_f64();
                samples += 1;
            }
        }
        (steps, step_seconds, samples, detect_seconds)
    });
    let per_step = step_seconds / steps as f64;
    let per_detect = detect_seconds / samples.max(1) as f64;
    println!(
        "medium dam break to t = {end} s: {steps} steps, {:.2} ms a step, detection {:.3} ms \
         ({:.1} % of a step; {samples} samples); {} surface particles at the end",
        1e3 * per_step,
        1e3 * per_detect,
        100.0 * per_detect / per_step,
        solver.surface_particles()
    );
}

/// Verlet lists that widen the candidates of newly enlarged surface particles
/// (`Neighbours::update`) hold, at every step of the dam break with the treatment on
/// (20 particles across the column, to t = 0.1 s), the pairs a fresh build gives for
/// the same positions and smoothing lengths; and they do widen, instead of building,
/// on some steps.
#[test]
fn widened_lists_match_fresh_lists_along_the_dam_break() {
    let overrides = [
        (
            "resolution.particles_per_depth".to_string(),
            "20".to_string(),
        ),
        ("time.end".to_string(), "0.1".to_string()),
    ];
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)
        .expect("shipped case is valid");
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, Morris1997>(&case, 1).expect("solver builds");
    let support = CubicSpline::SUPPORT;
    let skin = case.neighbours.skin;
    let (mut kept, mut fresh) = (Neighbours::<f64, 2>::default(), Neighbours::default());
    let (mut steps, mut builds) = (0, 0);
    solver.in_pool(|s| {
        while s.time < case.time.end - 1e-12 {
            s.step(case.time.end).expect("step");
            steps += 1;
            let p = &s.particles;
            let search = SearchInput {
                x: &p.x,
                h: &p.h,
                n_fluid: p.n_fluid,
                support,
                periodic: &s.periodic,
            };
            let built = kept.update(search, skin).expect("lists update");
            builds += usize::from(built);
            fresh.rebuild(search).expect("lists build");
            for i in 0..p.len() {
                let sorted = |grid: &Neighbours<f64, 2>| {
                    let mut l = grid.chunks[i / CHUNK].of(i % CHUNK).to_vec();
                    l.sort_unstable();
                    l
                };
                assert_eq!(sorted(&kept), sorted(&fresh), "step {steps}, particle {i}");
            }
        }
    });
    println!(
        "{steps} steps, {builds} builds, {} widenings",
        kept.widenings
    );
    assert!(kept.widenings > 0, "no step widened the lists");
    assert!(builds < steps, "{builds} builds in {steps} steps");
}

/// Along a 3-D dam break (10 particles across the column, to t = 0.08 s), the
/// solver's detection, which skips particles whose interior is proven to last, gives
/// at every step exactly the flags of a full test of every particle on the same
/// state (from lists built afresh for it), and does skip some.
#[test]
fn skipping_interior_particles_keeps_the_flags_in_3d() {
    skipping_keeps_the_flags::<3>(10, 0.08);
}

/// As [`skipping_interior_particles_keeps_the_flags_in_3d`], in 2-D (20 particles
/// across the column, to t = 0.3 s: the jet has hit the layer).
#[test]
fn skipping_interior_particles_keeps_the_flags_in_2d() {
    skipping_keeps_the_flags::<2>(20, 0.3);
}

/// The dam break in `D` dimensions with `across` particles across the column, to
/// `end` [s]: the solver's flags against a full test at every step.
fn skipping_keeps_the_flags<const D: usize>(across: u32, end: f64) {
    let overrides = [
        ("dimension".to_string(), D.to_string()),
        (
            "resolution.particles_per_depth".to_string(),
            across.to_string(),
        ),
        ("time.end".to_string(), end.to_string()),
    ];
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)
        .expect("shipped case is valid");
    let (mut solver, _) =
        build_solver::<f64, D, CubicSpline, Morris1997>(&case, 2).expect("solver builds");
    let end = case.time.end;
    let support = CubicSpline::SUPPORT;
    let mut steps = 0;
    solver.in_pool(|s| {
        let mut detector = Dilts2000::<f64, D>::new();
        let mut grid = Neighbours::<f64, D>::default();
        let mut full = Vec::new();
        while s.time < end - 1e-12 {
            let p = &s.particles;
            let search = SearchInput {
                x: &p.x,
                h: &p.h,
                n_fluid: p.n_fluid,
                support,
                periodic: &s.periodic,
            };
            grid.rebuild(search).expect("neighbour grid");
            let input = SurfaceInput {
                n_fluid: p.n_fluid,
                x: &p.x,
                radius: &p.h0,
                walls: &s.walls,
                walls_cover: false,
                periodic: &s.periodic,
            };
            full.resize(p.len(), false);
            detector.detect(&input, &grid.chunks, &mut full);
            // By id: the step may reorder the particles before it detects.
            let mut by_id = vec![false; p.id.iter().max().map_or(0, |&m| m as usize + 1)];
            for i in 0..p.n_fluid {
                by_id[p.id[i] as usize] = full[i];
            }
            let time = s.time;
            s.step(end).expect("step");
            steps += 1;
            let p = &s.particles;
            let full_of = |i: usize| by_id[p.id[i] as usize];
            if let Some(i) = (0..p.n_fluid).find(|&i| p.surface[i] != full_of(i)) {
                panic!(
                    "step {steps} (t = {time} s): particle {} flagged {} by the solver, {} by \
                     a full test",
                    p.id[i],
                    p.surface[i],
                    full_of(i)
                );
            }
        }
    });
    let counts = solver.surface_tests();
    let surface = solver.surface_particles();
    println!(
        "{D}-D: {steps} steps: {} particle tests, {} skipped; {surface} of {} particles on the \
         surface at the end",
        counts.tested, counts.skipped, solver.particles.n_fluid
    );
    assert!(steps > 20, "only {steps} steps");
    assert!(
        counts.skipped > 0,
        "no particle was skipped in {steps} steps ({} tests)",
        counts.tested
    );
    assert!(surface > 0, "no surface particle");
}
