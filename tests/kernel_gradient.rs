//! The kernel-gradient correction of the continuity equation (Bonet & Lok 1999,
//! `[corrections] kernel_gradient = "bonet_lok1999"`).
//!
//! On a jittered cluster of particles moving with a linear velocity field
//! `v = A x`, the exact density rate is `−ρ tr(A)` everywhere. The corrected term
//! must give it to round-off at every particle whose moment matrix is invertible
//! (all of them here, edges included: the correction does not need a full
//! support), while the plain SPH term misses it by a sizeable fraction of
//! `ρ |A|` (jitter breaks the lattice symmetry that its exactness relies on). A
//! pure shear (`tr A = 0`, the film's flow) is the first field.

use sphlab::boundary::Morris1997;
use sphlab::kernel::CubicSpline;
use sphlab::physics::Physics;
use sphlab::scene::PeriodicBox;
use sphlab::solver::{Parallelism, Solver, TimeStepping};
use sphlab::viscosity::Viscosity;

/// The density rates of a free (not periodic) jittered cluster of `n^D`
/// particles with `v = A x`, with the plain or the corrected continuity.
fn density_rates<const D: usize>(n: usize, a: [[f64; D]; D], corrected: bool) -> Vec<f64> {
    let layout = PeriodicBox {
        sites: n,
        dx: 0.01,
        smoothing_ratio: 1.3,
        density: 1000.0,
        jitter: 0.4,
    };
    let particles = layout
        .particles::<f64, D>(|x| std::array::from_fn(|r| (0..D).map(|c| a[r][c] * x[c]).sum()));
    let stepping = TimeStepping {
        cfl: 0.25,
        fixed: None,
        local_acoustic: None,
    };
    let par = Parallelism::new(1).expect("one worker thread starts");
    let mut solver = Solver::<f64, D, CubicSpline, Morris1997>::new(
        particles,
        Vec::new(),
        Physics::unbounded(1000.0, 10.0, 0.0),
        Viscosity::None,
        stepping,
        par,
    );
    solver.corrected_continuity = corrected;
    solver.evaluate_rates().expect("rates");
    solver.particles.drho.clone()
}

/// The largest error of the plain and of the corrected rates against `−ρ tr(A)`,
/// relative to `ρ |A|` (Frobenius norm).
fn errors<const D: usize>(n: usize, a: [[f64; D]; D]) -> (f64, f64) {
    let trace: f64 = (0..D).map(|k| a[k][k]).sum();
    let norm = a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    let exact = -1000.0 * trace;
    let worst = |rates: Vec<f64>| {
        rates
            .iter()
            .map(|r| (r - exact).abs() / (1000.0 * norm))
            .fold(0.0, f64::max)
    };
    (
        worst(density_rates(n, a, false)),
        worst(density_rates(n, a, true)),
    )
}

fn check<const D: usize>(n: usize, fields: &[[[f64; D]; D]]) {
    for a in fields {
        let (plain, corrected) = errors::<D>(n, *a);
        println!("{D}-D, A = {a:?}: worst error / (rho |A|): plain {plain:.2e}, corrected {corrected:.2e}");
        // The plain term's miss is O(1) at the cluster's edges and a few per cent
        // inside; the corrected one is round-off.
        assert!(
            plain > 1e-2,
            "the plain term is exact here: the test shows nothing"
        );
        assert!(
            corrected < 1e-10,
            "the corrected term misses by {corrected:e}"
        );
    }
}

#[test]
fn the_corrected_continuity_is_exact_for_linear_velocity_fields() {
    check::<2>(12, &[[[0.0, 1.0], [0.0, 0.0]], [[0.3, -0.7], [0.2, 0.5]]]);
    check::<3>(
        7,
        &[
            [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
            [[0.3, -0.7, 0.1], [0.2, 0.5, -0.4], [0.6, 0.0, -0.2]],
        ],
    );
}

/// `[corrections] kernel_gradient` selects the correction for a run: the film's
/// densities after a few steps differ from those of the plain term.
#[test]
fn a_case_key_selects_the_correction() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/film_inclined_plane.toml");
    let run = |kind: &str| {
        let sets: Vec<(String, String)> = [
            ("resolution.particles_per_depth", "10"),
            ("time.end", "0.05"),
            ("corrections.kernel_gradient", kind),
        ]
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
        let case = sphlab::case::Case::from_file_with_overrides(&path, &sets).expect("valid");
        let mut sim = sphlab::simulation::build(&case, 1).expect("built");
        sim.run_to(case.time.end).expect("runs");
        sim.frame().scalar("density").expect("densities").to_vec()
    };
    assert!(
        run("\"none\"") != run("\"bonet_lok1999\""),
        "the key changed nothing"
    );
}
