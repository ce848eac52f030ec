//! The boundary models' wall-pass slot (`BoundaryModel::wall_pass`), used by a model
//! written here, outside the crate, as a user would write one.
//!
//! `ShepardWalls` sets each wall particle's pressure from its fluid neighbours after
//! Adami, Hu & Adams (2012), "A generalized wall boundary condition for smoothed
//! particle hydrodynamics", J. Comput. Phys. 231, eq. 27 for walls at rest:
//! `p_w = (Σ_f p_f W_wf + g · Σ_f ρ_f (x_w − x_f) W_wf) / Σ_f W_wf`, held at 0 or above,
//! its density from the equation of state inverted, and the velocity the pair terms
//! see from eq. 22, `v_w = 2 v_wall − ṽ` with `ṽ` the same Shepard average of the
//! fluid's velocity. Its walls do not integrate continuity.
//!
//! Guards that the slot is called before the force passes, that the time step keeps
//! what it wrote (the equation of state does not overwrite the pressure, and walls
//! move with their wall, not with the velocity the pass set), and that a tank with
//! such walls settles to the hydrostatic state. The shipped `Adami2012` is the same
//! model for walls at rest; it is checked against this one to the bit, and its
//! free-slip variant against the plug flow it must give in a channel.

use sphlab::boundary::{Adami2012, BoundaryModel, WallPass};
use sphlab::case::{Case, HYDROSTATIC_2D, POISEUILLE};
use sphlab::kernel::{CubicSpline, Kernel};
use sphlab::setup::build_solver;
use sphlab::{Real, Vector};

#[derive(Clone, Copy, Debug, Default)]
struct ShepardWalls;

impl BoundaryModel for ShepardWalls {
    const NAME: &'static str = "shepard_walls";
    const HAS_PARTICLES: bool = true;
    const REFLECTS: bool = false;
    const WALL_CONTINUITY: bool = false;
    const HAS_WALL_PASS: bool = true;

    fn layers(support_layers: usize) -> usize {
        support_layers.max(1)
    }

    fn wall_pass<T: Real, const D: usize, K: Kernel>(pass: WallPass<'_, T, D>) {
        let n_fluid = pass.n_fluid;
        let mut set = Vec::with_capacity(pass.len());
        for b in 0..pass.len() {
            let i = n_fluid + b;
            let (mut sum_w, mut sum_p) = (T::zero(), T::zero());
            let mut sum_v = Vector::<T, D>::zeros();
            for (j, x_wf, r) in pass.fluid_neighbours(b) {
                let w = K::at::<T, D>((pass.h[i] + pass.h[j]) * T::lit(0.5)).w(r);
                sum_w += w;
                sum_p += (pass.fluid_p[j] + pass.body_force.dot(&x_wf) * pass.fluid_rho[j]) * w;
                sum_v += pass.fluid_v[j] * w;
            }
            let v_wall = pass.walls[usize::from(pass.wall[b])].velocity;
            set.push(if sum_w > T::zero() {
                let p = (sum_p / sum_w).max(T::zero());
                (p, v_wall * T::lit(2.0) - sum_v / sum_w)
            } else {
                (T::zero(), v_wall)
            });
        }
        let eos = pass.eos;
        for (b, (p, v)) in set.into_iter().enumerate() {
            let stiffness = eos.stiffness_at(pass.x[n_fluid + b][1]);
            pass.rho[b] = eos.rho0 * (p / stiffness + T::one()).powf(T::one() / eos.gamma);
            pass.p[b] = p;
            pass.v[b] = v;
        }
    }
}

fn tank(end: f64) -> Case {
    let overrides = [
        ("time.end", end.to_string()),
        ("output.vtk", "false".into()),
        ("output.png", "false".into()),
    ]
    .map(|(k, v)| (k.to_owned(), v));
    Case::from_toml_str_with_overrides(HYDROSTATIC_2D, &overrides).expect("case is valid")
}

/// After one step the walls hold what the pass set (recomputed here from the same
/// state) and have not moved.
#[test]
fn the_step_keeps_what_the_wall_pass_set() {
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, ShepardWalls>(&tank(1.0), 1).expect("solver builds");
    let start: Vec<Vector<f64, 2>> = solver.particles.x[solver.particles.n_fluid..].to_vec();
    for _ in 0..3 {
        solver.step(1.0).expect("steps");
    }
    let p = &solver.particles;
    let n_fluid = p.n_fluid;
    assert_eq!(&p.x[n_fluid..], &start[..], "fixed walls moved");
    // The density the step left is the one the pass gave for the pressure it set,
    // not the continuity equation's: invert the pass's relation and compare.
    let eos = &solver.physics.eos;
    let mut positive = 0;
    for i in n_fluid..p.len() {
        let stiffness = eos.stiffness_at(p.x[i][1]);
        let rho = eos.rho0 * (p.p[i] / stiffness + 1.0).powf(1.0 / eos.gamma);
        assert!(
            (rho - p.rho[i]).abs() <= 1e-9 * rho,
            "wall particle {i}: density {} is not the pass's {rho} for pressure {}",
            p.rho[i],
            p.p[i]
        );
        positive += usize::from(p.p[i] > 0.0);
    }
    assert!(positive > 0, "no wall particle was given a pressure");
}

/// The tank settles with these walls: the mid-depth pressure within 2 % of
/// `ρ0 g (H − y)` and the fluid at rest, as with the shipped walls. The pressure of
/// the two rows beside the floor is printed.
#[test]
fn a_tank_with_shepard_walls_settles() {
    let case = tank(1.0);
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, ShepardWalls>(&case, 1).expect("solver builds");
    solver
        .run_to(case.time.end)
        .unwrap_or_else(|e| panic!("the tank diverged: {e}"));
    let (depth, dx) = (case.reference_depth(), case.spacing());
    let (g, rho0) = (case.fluid.gravity, case.fluid.density);
    let length = case.geometry.tank_length();
    let p = &solver.particles;
    let band = |in_band: &dyn Fn(f64) -> bool| {
        let (mut sum, mut expected, mut n) = (0.0, 0.0, 0usize);
        for i in 0..p.n_fluid {
            let (x, y) = (p.x[i][0], p.x[i][1]);
            if in_band(y) && x > 0.25 * length && x < 0.75 * length {
                sum += p.p[i];
                expected += rho0 * g * (depth - y);
                n += 1;
            }
        }
        (sum / n.max(1) as f64, expected / n.max(1) as f64, n)
    };
    let (mid, mid_expected, n) = band(&|y| (y - 0.5 * depth).abs() < dx);
    let (floor, floor_expected, _) = band(&|y| y > 0.0 && y < 2.0 * dx);
    let speed = (0..p.n_fluid).map(|i| p.v[i].norm()).sum::<f64>() / p.n_fluid as f64;
    let mid_error = 100.0 * (mid / mid_expected - 1.0).abs();
    let speed_percent = 100.0 * speed / (g * depth).sqrt();
    println!(
        "Shepard walls: mid-depth {mid:.2} Pa against {mid_expected:.2} Pa ({mid_error:.3} %), \
         floor rows {floor:.2} Pa against {floor_expected:.2} Pa ({:.3} %), mean speed \
         {speed_percent:.4} % of sqrt(gH), {} leaked",
        100.0 * (floor / floor_expected - 1.0).abs(),
        solver.leaked_particles()
    );
    assert!(n > 0, "no fluid particle in the mid-depth band");
    assert!(mid_error <= 2.0, "mid-depth pressure {mid_error:.3} % off");
    assert!(
        speed_percent < 1.0,
        "mean speed {speed_percent:.4} % of sqrt(gH)"
    );
    assert_eq!(
        solver.leaked_particles(),
        0,
        "fluid particles left the tank"
    );
}

/// The shipped `boundary = "adami2012"` is this file's model for walls at rest (no
/// wall acceleration, no slip): the same bits in every particle field after 40 steps
/// of the tank, on two threads against one.
#[test]
fn the_shipped_adami2012_is_the_model_written_here() {
    let case = tank(1.0);
    let (mut here, _) =
        build_solver::<f64, 2, CubicSpline, ShepardWalls>(&case, 1).expect("solver builds");
    let (mut shipped, _) =
        build_solver::<f64, 2, CubicSpline, Adami2012>(&case, 2).expect("solver builds");
    for _ in 0..40 {
        here.step(1.0).expect("steps");
        shipped.step(1.0).expect("steps");
    }
    let (a, b) = (&here.particles, &shipped.particles);
    assert_eq!(here.time.to_bits(), shipped.time.to_bits(), "time");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.rho), bits(&b.rho), "density");
    assert_eq!(bits(&a.p), bits(&b.p), "pressure");
    for i in 0..a.len() {
        for k in 0..2 {
            assert_eq!(a.x[i][k].to_bits(), b.x[i][k].to_bits(), "x of {i}");
            assert_eq!(a.v[i][k].to_bits(), b.v[i][k].to_bits(), "v of {i}");
        }
    }
}

/// Free-slip Adami walls put no shear on a channel driven by a body force `F` along
/// x: the fluid accelerates as a plug, `u = F t` at every height (Poiseuille's
/// no-slip profile would give a peak of `F L² / 8ν` = 2.5e-5 m/s by 1 s here, an
/// eighth of the plug's 2e-4 m/s). Checked at 0.5 s, 20 particles across.
#[test]
fn free_slip_adami_walls_let_a_channel_slide_as_a_plug() {
    let overrides = [
        ("boundary", "\"adami2012\""),
        ("walls.slip", "\"free_slip\""),
        ("time.end", "0.5"),
        ("output.vtk", "false"),
        ("output.png", "false"),
    ]
    .map(|(k, v)| (k.to_owned(), v.to_owned()));
    let case = Case::from_toml_str_with_overrides(POISEUILLE, &overrides).expect("case is valid");
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, Adami2012>(&case, 1).expect("solver builds");
    solver
        .run_to(case.time.end)
        .unwrap_or_else(|e| panic!("the channel diverged: {e}"));
    let sphlab::case::Geometry::Channel(g) = &case.geometry else {
        panic!("the Poiseuille case is a channel");
    };
    let plug = g.body_force * solver.time;
    let p = &solver.particles;
    let u: Vec<f64> = (0..p.n_fluid).map(|i| p.v[i][0]).collect();
    let (lo, hi) = u
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &u| (lo.min(u), hi.max(u)));
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    let spread = 100.0 * (hi - lo) / plug;
    let off = 100.0 * (mean / plug - 1.0);
    println!(
        "free slip at t = {:.3} s: mean u {off:+.4} % of F t, spread (max - min) {spread:.4} % \
         of F t",
        solver.time
    );
    assert!(off.abs() < 1.0, "mean velocity {off:+.4} % off F t");
    assert!(spread < 1.0, "velocity spread {spread:.4} % of F t");
    // The no-slip walls of the same model hold the fluid back.
    let overrides: Vec<(String, String)> = overrides
        .into_iter()
        .filter(|(k, _)| k != "walls.slip")
        .collect();
    let case = Case::from_toml_str_with_overrides(POISEUILLE, &overrides).expect("case is valid");
    let (mut solver, _) =
        build_solver::<f64, 2, CubicSpline, Adami2012>(&case, 1).expect("solver builds");
    solver.run_to(case.time.end).expect("no-slip channel runs");
    let p = &solver.particles;
    let peak = (0..p.n_fluid).map(|i| p.v[i][0]).fold(f64::MIN, f64::max);
    assert!(
        peak < 0.25 * plug,
        "no-slip peak {peak:.3e} m/s is not held below the plug's {plug:.3e}"
    );
}
