//! Probes: what a case's `[[probe]]` tables measure, one column each of
//! `probes.csv`.
//!
//! - **`pressure`** at a point `x`: the Shepard-normalised kernel sum over the fluid,
//!   `p(x) = Σ_j p_j V_j W(|x − x_j|, h_j) / Σ_j V_j W(|x − x_j|, h_j)` with
//!   `V_j = m_j/ρ_j` and each particle's base smoothing length `h_j` (the `h0` it was
//!   created with, not the enlarged `h*` of a surface particle), summed in particle
//!   order. The normalisation makes it the kernel-weighted mean of the pressures
//!   nearby, so a point **on a wall face**, whose support is half inside the wall,
//!   reads the mean over the fluid half: the pressure about 0.7 h inside the fluid
//!   (on the floor of the coarse 2-D hydrostatic tank 2.5 % below `ρ g H`; see
//!   `tests/probes.rs`). Wall
//!   particles are not counted: their pressure is the wall model's, not the fluid's.
//!   A point no fluid particle reaches reads 0 (dry, atmospheric).
//! - **`water_level`** along the vertical line at `x` (and `z` in 3-D): the highest
//!   height at which the colour function `c = Σ_j V_j W` (fluid and fixed wall
//!   particles, as the surface profiles of [`crate::profile`] use it) falls to 1/2,
//!   sampled every quarter spacing from above the highest fluid particle near the
//!   line downwards and interpolated linearly between samples. The scan stops one
//!   spacing above the tank floor, where the floor's own colour begins; a line with
//!   less water than that reads the floor's height (dry).
//!
//! - **`front`** above the height `y`: the largest x reached by the water whose
//!   centres lie at or above `y`: the largest `x_j` of such a fluid particle plus half
//!   its own width `(m_j/ρ_j)^(1/D) / 2` (a particle stands for the water up to half a
//!   spacing ahead of its centre). On a dry bed `y = 0` follows the tip, however thin;
//!   over a wet bed a `y` above the undisturbed layer follows the bore. Particles that
//!   have left the tank are not counted; with no water above `y` it reads 0.
//!
//! - **`force`** on a wall body (`body`, a tank wall or a `[[wall_box]]` by name;
//!   `component` x, y or z): `F = −Σ_i m_i Σ_B a_iB`, the reaction to what the body's
//!   particles `B` give the fluid particles `i` next to them in pass B: the pressure
//!   and artificial-viscosity pair force, the explicit viscous term and the wall
//!   model's own force (Lennard-Jones for Monaghan walls), in N (N per metre of
//!   depth in 2-D). It is the force the step just taken was integrated with (its
//!   rates are evaluated once, at the step's start, `t − Δt`), summed in particle
//!   order. Walls without
//!   particles (`reflective`) have no pairs and are refused; with `viscous_step =
//!   "implicit"` the viscous part is left out (the solve does not split it by wall).
//!   A resting tank's floor reads the water's weight, `−M g` (see `tests/probes.rs`).
//!
//! Each sample costs one sweep over the particles per probe; four probes at the
//! default interval cost well under 1 % of a dam-break run.

use crate::boundary::BoundaryModel;
use crate::case::{Case, Probe, ProbeKind};
use crate::kernel::{Kernel, KernelAt};
use crate::solver::Solver;
use crate::{Real, Vector};

/// What `probe` reads from the solver's state now.
pub fn measure<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    case: &Case,
    probe: &Probe,
) -> f64 {
    match probe.kind {
        ProbeKind::Pressure => pressure_at(s, &probe.at),
        ProbeKind::WaterLevel => {
            let z = probe.at.get(1).copied().unwrap_or(0.0);
            water_level_at(s, case, probe.at[0], z)
        }
        ProbeKind::Front => front_above(s, probe.at[0]),
        ProbeKind::Force => force_on(s, case, probe),
    }
}

/// One component of the fluid's force on a probe's wall body (see the module
/// docs) \[N; N/m in 2-D\]: 0 when the body is not watched (the solver was built
/// without the case's probes).
pub fn force_on<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    case: &Case,
    probe: &Probe,
) -> f64 {
    let (Some(body), Some(component)) = (&probe.body, probe.component) else {
        return 0.0;
    };
    crate::primitives::wall_names(case)
        .iter()
        .position(|n| n == body.trim())
        .and_then(|w| s.physics.forces.slot(w as u16))
        .map_or(0.0, |slot| s.wall_force(slot)[component.axis()])
}

/// The x of the water's leading edge above height `y` \[m\] (see the module docs).
pub fn front_above<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    y: f64,
) -> f64 {
    let p = &s.particles;
    (0..p.n_fluid)
        .filter(|&j| !p.leaked[j] && p.x[j][1].to_f64() >= y)
        .map(|j| {
            let width = (p.m[j] / p.rho[j]).to_f64().powf(1.0 / D as f64);
            p.x[j][0].to_f64() + 0.5 * width
        })
        .fold(None, |best: Option<f64>, x| {
            Some(best.map_or(x, |b| b.max(x)))
        })
        .unwrap_or(0.0)
}

/// The point `at` as a vector (missing coordinates 0).
fn point<const D: usize>(at: &[f64]) -> Vector<f64, D> {
    Vector::from_fn(|k, _| at.get(k).copied().unwrap_or(0.0))
}

fn position<T: Real, const D: usize>(x: &Vector<T, D>) -> Vector<f64, D> {
    x.map(Real::to_f64)
}

/// The fluid's pressure at `at` \[Pa\] (see the module docs).
pub fn pressure_at<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    at: &[f64],
) -> f64 {
    let p = &s.particles;
    let x = point::<D>(at);
    let (mut weighted, mut weights) = (0.0, 0.0);
    for j in 0..p.n_fluid {
        let h = p.h0[j].to_f64();
        let r = (x - position(&p.x[j])).norm();
        if r < K::SUPPORT * h {
            let w = KernelAt::<f64, D, K>::new(h).w(r) * (p.m[j] / p.rho[j]).to_f64();
            weighted += w * p.p[j].to_f64();
            weights += w;
        }
    }
    if weights > 0.0 {
        weighted / weights
    } else {
        0.0
    }
}

/// The height of the free surface over the vertical line at `x` (and `z` in 3-D)
/// \[m\] (see the module docs).
pub fn water_level_at<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    case: &Case,
    x: f64,
    z: f64,
) -> f64 {
    let p = &s.particles;
    let dx = case.spacing();
    let moving: Vec<bool> = s
        .walls
        .iter()
        .map(|w| w.velocity.norm() > T::zero())
        .collect();
    // The particles whose support reaches the line: horizontal distance below it.
    let horizontal = |q: &Vector<f64, D>| {
        let mut d2 = (q[0] - x).powi(2);
        if D == 3 {
            d2 += (q[2] - z).powi(2);
        }
        d2.sqrt()
    };
    let near: Vec<(Vector<f64, D>, f64, KernelAt<f64, D, K>)> = (0..p.len())
        .filter(|&j| p.is_fluid(j) || !moving[usize::from(p.wall[j])])
        .filter_map(|j| {
            let q = position(&p.x[j]);
            let h = p.h0[j].to_f64();
            (horizontal(&q) < K::SUPPORT * h).then(|| {
                let volume = (p.m[j] / p.rho[j]).to_f64();
                (q, volume, KernelAt::new(h))
            })
        })
        .collect();
    let floor = s
        .container
        .as_ref()
        .map(|(lo, _)| lo[1].to_f64())
        .filter(|y| y.abs() < crate::scene::FAR)
        .unwrap_or(0.0);
    let reach = K::SUPPORT * case.smoothing_length();
    let Some(top) = (0..p.n_fluid)
        .map(|j| position(&p.x[j]))
        .filter(|q| horizontal(q) < reach)
        .map(|q| q[1])
        .filter(|y| y.is_finite())
        .reduce(f64::max)
    else {
        return floor;
    };
    let colour = |y: f64| -> f64 {
        let mut at = Vector::<f64, D>::zeros();
        at[0] = x;
        at[1] = y;
        if D == 3 {
            at[2] = z;
        }
        near.iter()
            .map(|(q, volume, w)| {
                let r = (at - q).norm();
                if r < w.support() {
                    volume * w.w(r)
                } else {
                    0.0
                }
            })
            .sum()
    };
    let step = 0.25 * dx;
    let lowest = floor + dx;
    let mut y = top + reach;
    let mut above = colour(y);
    while y > lowest {
        let below = y - step;
        let c = colour(below);
        if c >= 0.5 && above < 0.5 {
            // Between `below` (c ≥ 1/2) and `y` (c < 1/2).
            return below + step * (c - 0.5) / (c - above);
        }
        above = c;
        y = below;
    }
    floor
}
