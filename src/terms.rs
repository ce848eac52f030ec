//! The pair terms of the passes, each written once.
//!
//! Every function here is generic over a [`Lane`]: the per-pair path of the passes
//! ([`crate::physics`]) calls it with `S = T` for one pair, the lane path with
//! [`crate::lanes::Lanes<T>`] for [`crate::lanes::LANES`] fluid pairs at once. A pass
//! is a composition of these terms; the viscous terms are those of the chosen
//! [`crate::viscosity::ViscosityOperator`], written the same way.
//!
//! Convention (crate-wide): `x_ij = x_i − x_j`, `v_ij = v_i − v_j`,
//! `∇_i W_ij = x_ij g` with `g = (dW/dr)/r` at `h_ij = (h_i + h_j)/2`.

use crate::kernel::{Kernel, KernelAt};
use crate::lanes::{build, dot, Lane};
use crate::Real;

/// The geometry of a pair (or a batch of pairs) `(i, j)`: `x_ij` and `v_ij` by
/// component, `r² = |x_ij|²`, `r`, `v_ij · x_ij` and the factor `g` of
/// `∇_i W_ij = x_ij g`, zero for coincident pairs (`r` at or below the coincidence
/// radius), which exert nothing.
#[derive(Clone, Copy)]
pub struct PairGeometry<S, const D: usize> {
    /// `x_i − x_j` (minimum image on periodic axes) \[m\].
    pub x_ij: [S; D],
    /// `v_i − v_j` \[m/s\].
    pub v_ij: [S; D],
    /// `|x_ij|²` \[m²\].
    pub r2: S,
    /// `|x_ij|` \[m\].
    pub r: S,
    /// `v_ij · x_ij` \[m²/s\].
    pub vr: S,
    /// `(dW/dr)/r` of the pair's kernel, or zero for a coincident pair \[1/m^(D+2)\].
    pub g: S,
}

impl<S, const D: usize> PairGeometry<S, D> {
    /// The geometry of `x_ij`, `v_ij` with the pair kernel `kernel`; pairs with
    /// `r ≤ coincident` get `g = 0`.
    #[inline(always)]
    pub fn new<T: Real, K: Kernel>(
        x_ij: [S; D],
        v_ij: [S; D],
        kernel: &KernelAt<T, D, K>,
        coincident: T,
    ) -> Self
    where
        S: Lane<T>,
    {
        let r2 = dot(&x_ij, &x_ij);
        let vr = dot(&v_ij, &x_ij);
        let r = r2.square_root();
        let dw_over_r = r.map(|r| kernel.dw_dr(r)) / r;
        Self {
            x_ij,
            v_ij,
            r2,
            r,
            vr,
            g: r.where_above(coincident, dw_over_r),
        }
    }
}

/// The density rate one neighbour gives (SPEC eq. 12): `m_j v_ij · ∇_i W_ij`.
#[inline(always)]
pub fn continuity<T: Real, S: Lane<T>, const D: usize>(m_j: S, geo: &PairGeometry<S, D>) -> S {
    m_j * (geo.vr * geo.g)
}

/// Adds one neighbour's part of the SPH gradient of a vector field `u` at `i`,
/// `Σ_j V_j u_ji ⊗ ∇_i W_ij` (`∇u` with `(a, b)` entry `∂_b u^a`), to `gradient`:
/// `u_ji = u_j − u_i` and `V_j = m_j/ρ_j`. With `u = v` this is the velocity gradient
/// of the strain rate (SPEC eq. 14); with `u = x` the moment matrix that
/// renormalises it at walls (the identity for a full support).
#[inline(always)]
pub fn gradient<T: Real, S: Lane<T>, const D: usize>(
    gradient: &mut [[S; D]; D],
    u_ji: &[S; D],
    volume_j: S,
    geo: &PairGeometry<S, D>,
) {
    for (row, &u) in gradient.iter_mut().zip(u_ji) {
        let weighted = u * volume_j;
        for (entry, &x) in row.iter_mut().zip(&geo.x_ij) {
            *entry += weighted * (x * geo.g);
        }
    }
}

/// The constants of Monaghan's artificial viscosity (SPEC eqs. 15–16) for pairs of
/// one smoothing length `h_ij`.
#[derive(Clone, Copy, Debug)]
pub struct PairSmoothing<T> {
    /// `h_ij` \[m\].
    pub h: T,
    /// Pairs with `r` at or below this count as coincident: `10⁻⁹ h_ij` \[m\].
    pub coincident: T,
    /// `ε² h_ij²`, the softening of `µ_ij` \[m²\].
    pub softening: T,
}

impl<T: Real> PairSmoothing<T> {
    /// The constants of `h_ij` for the artificial viscosity's `ε²` (`epsilon2`).
    #[inline(always)]
    pub fn new(h_ij: T, epsilon2: T) -> Self {
        Self {
            h: h_ij,
            coincident: h_ij * T::lit(1e-9),
            softening: epsilon2 * h_ij * h_ij,
        }
    }
}

/// What particle `i` brings to each of its pairs in the pressure and
/// artificial-viscosity term.
#[derive(Clone, Copy, Debug)]
pub struct PressureOf<T> {
    /// `ρ_i` \[kg/m³\].
    pub rho: T,
    /// `c_i` \[m/s\].
    pub c: T,
    /// `p_i/ρ_i²` \[m⁵/(kg s²)\].
    pub pressure_term: T,
    /// Artificial viscosity's α.
    pub alpha: T,
    /// Artificial viscosity's β.
    pub beta: T,
}

/// One pair's pressure and artificial-viscosity term (SPEC eqs. 11, 15–16): the
/// acceleration of `i` is `−pressure`, `pressure = m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij)
/// ∇_i W_ij`, and `heating` is half its work on the relative motion,
/// `½ pressure · v_ij`, which heats `i` (SPEC eq. 29, made pairwise consistent).
pub struct PressureForce<S, const D: usize> {
    /// `m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_i W_ij` \[m/s²\].
    pub pressure: [S; D],
    /// `½ pressure · v_ij` \[W/kg\].
    pub heating: S,
}

/// Monaghan's `Π_ij = (−α c̄ µ + β µ²)/ρ̄` with `µ = h v_ij·x_ij/(r² + ε²h²)` for
/// approaching pairs (`v_ij·x_ij < 0`), else 0 (SPEC eqs. 15–16). With `v_ij·x_ij`
/// clamped to `≤ 0` and the two divisions merged it needs no branch (approaching and
/// receding neighbours alternate unpredictably) and one division:
/// `Π = h vr (β h vr − α c̄ (r² + ε²h²)) / ((r² + ε²h²)² ρ̄)`.
#[inline(always)]
pub fn artificial_viscosity<T: Real, S: Lane<T>, const D: usize>(
    i: &PressureOf<T>,
    smoothing: &PairSmoothing<T>,
    geo: &PairGeometry<S, D>,
    rho_j: S,
    c_j: S,
) -> S {
    let half = S::splat(T::lit(0.5));
    let hv = S::splat(smoothing.h) * geo.vr.minimum(S::splat(T::zero()));
    let softened = geo.r2 + S::splat(smoothing.softening);
    let c_mean = (S::splat(i.c) + c_j) * half;
    let rho_mean = (S::splat(i.rho) + rho_j) * half;
    hv * (S::splat(i.beta) * hv - S::splat(i.alpha) * c_mean * softened)
        / (softened * softened * rho_mean)
}

/// The pressure and artificial-viscosity term of one pair ([`PressureForce`]).
#[inline(always)]
pub fn pressure_force<T: Real, S: Lane<T>, const D: usize>(
    i: &PressureOf<T>,
    smoothing: &PairSmoothing<T>,
    geo: &PairGeometry<S, D>,
    m_j: S,
    rho_j: S,
    c_j: S,
    pressure_term_j: S,
) -> PressureForce<S, D> {
    let pi = artificial_viscosity(i, smoothing, geo, rho_j, c_j);
    let s = m_j * (S::splat(i.pressure_term) + pressure_term_j + pi);
    let gs = geo.g * s;
    PressureForce {
        pressure: build(gs, |a| geo.x_ij[a] * gs),
        heating: s * (geo.vr * geo.g) * S::splat(T::lit(0.5)),
    }
}

/// Half the work of a viscous acceleration `a` of `i` on the relative motion,
/// `½ a · v_ij`, which the pair takes from it as heat of `i` (SPEC eq. 29).
#[inline(always)]
pub fn viscous_heating<T: Real, S: Lane<T>, const D: usize>(a: &[S; D], v_ij: &[S; D]) -> S {
    dot(a, v_ij) * S::splat(T::lit(0.5))
}
