//! The Laplacian viscosity of Morris, Fox & Zhu (1997) on a sheared lattice: why the
//! film's error does not fall with resolution (docs/verification.md, "Why the
//! film's error flattens, and why the f32 film looks more accurate").
//!
//! In the film the rows of particles slide past each other. A lattice whose row
//! `k` is shifted along x by `k φ dx` is the film's arrangement at the phase `φ`
//! (φ = γ t at shear rate γ). On it the operator's value for `u = (y²/2, 0)`,
//! whose Laplacian is 1, depends on `φ` alone, not on `dx`: the error is of zeroth
//! order at a fixed `h/dx`, and at φ = 0.5 it is +1.65 % at every spacing.

use sphlab::boundary::Morris1997;
use sphlab::kernel::CubicSpline;
use sphlab::physics::Physics;
use sphlab::scene::PeriodicBox;
use sphlab::solver::{Parallelism, Solver, TimeStepping};
use sphlab::viscosity::Viscosity;

/// The Laplacian viscosity's `∇²u_x` at the centre of a free 15 × 15 lattice of
/// spacing `dx` whose row `k` (counted from the centre) is shifted by `k φ dx`,
/// moving with `u = (y²/2, 0)` (ν = 1, no artificial viscosity, no pressure).
fn laplacian_at_the_centre(dx: f64, phi: f64) -> f64 {
    let sites = 15;
    let layout = PeriodicBox {
        sites,
        dx,
        smoothing_ratio: 1.3,
        density: 1000.0,
        jitter: 0.0,
    };
    let mut particles = layout.particles::<f64, 2>(|_| [0.0; 2]);
    let centre = (sites / 2) as f64 * dx + dx / 2.0;
    let mut middle = 0;
    for (i, x) in particles.x.iter_mut().enumerate() {
        let y = x[1] - centre;
        let row = (y / dx).round();
        x[0] += (row * phi).rem_euclid(1.0) * dx;
        if row == 0.0 && (x[0] - centre).abs() < dx / 4.0 {
            middle = i;
        }
        particles.v[i] = [y * y / 2.0, 0.0].into();
    }
    let mut physics = Physics::unbounded(1000.0, 10.0, 1000.0);
    physics.av.alpha = 0.0;
    physics.av.beta = 0.0;
    let stepping = TimeStepping {
        cfl: 0.25,
        fixed: None,
        local_acoustic: None,
    };
    let par = Parallelism::new(1).expect("one worker thread starts");
    let mut solver = Solver::<f64, 2, CubicSpline, Morris1997>::new(
        particles,
        Vec::new(),
        physics,
        Viscosity::Laplacian,
        stepping,
        par,
    );
    solver.evaluate_rates().expect("rates");
    solver.particles.dv[middle][0]
}

/// The goal a consistent Laplacian would meet: within 0.1 % of the exact value at
/// every phase. Known shortfall: the Morris, Fox & Zhu operator misses it by up to
/// +1.65 % (at φ = 0.5), the same at every dx; this is the film's error floor.
#[test]
#[ignore = "known shortfall: the Morris-Fox-Zhu Laplacian is off by up to 1.65 % on a sheared lattice, at any dx"]
fn the_laplacian_is_consistent_on_a_sheared_lattice() {
    let mut worst: f64 = 0.0;
    for k in 0..=10 {
        let phi = f64::from(k) / 10.0;
        let value = laplacian_at_the_centre(0.01, phi);
        println!("phi {phi:.1}: laplacian {value:.5} (exact 1)");
        worst = worst.max((value - 1.0).abs());
    }
    assert!(worst < 1e-3, "worst error {worst:.4}");
}

/// The operator's error on a sheared lattice is a function of the phase, not of
/// the spacing: the same at dx = 1 cm and 1 mm to round-off, and zero only for the
/// unsheared lattice (to the operator's 2·10⁻⁴ of the ε² h² regulariser).
#[test]
fn the_laplacian_error_on_a_sheared_lattice_does_not_fall_with_dx() {
    for phi in [0.0, 0.3, 0.5] {
        let (coarse, fine) = (
            laplacian_at_the_centre(0.01, phi),
            laplacian_at_the_centre(0.001, phi),
        );
        println!("phi {phi}: dx 1 cm {coarse:.6}, dx 1 mm {fine:.6}");
        assert!(
            (coarse - fine).abs() < 1e-9,
            "the error depends on dx: {coarse} against {fine}"
        );
    }
    let sheared = laplacian_at_the_centre(0.01, 0.5) - 1.0;
    let plain = laplacian_at_the_centre(0.01, 0.0) - 1.0;
    assert!(plain.abs() < 1e-3, "unsheared lattice: {plain}");
    assert!(sheared > 1e-2, "sheared lattice: {sheared}");
}
