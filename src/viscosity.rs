//! Viscosity operators, chosen per force pass (static dispatch inside the pair loop).
//!
//! - [`DeviatoricStress`]: the source paper's form, eqs. (11), (13)–(14) as corrected
//!   in SPEC.md: `dv_i/dt += Σ_j m_j (µ ε_i/ρ_i² + µ ε_j/ρ_j²) · ∇_i W_ij` with the
//!   deviatoric strain rate `ε_i^ab = Σ_j V_j [v_ji^a ∂_b W + v_ji^b ∂_a W − (2/D) δ^ab v_ji·∇W]`
//!   (Liu & Liu 2003; Monaghan 2005).
//! - [`Morris1997Laplacian`]: `Σ_j m_j (µ_i + µ_j) x_ij·∇_i W_ij / (ρ_i ρ_j (r² + 0.01 h_ij²)) v_ij`
//!   (Morris, Fox & Zhu 1997), which needs no strain-rate pass.
//! - [`Inviscid`]: no physical viscosity (artificial viscosity still applies).

use crate::lanes::{build, dot, Lane};
use crate::{Real, Tensor};

/// What a viscosity operator sees of one pair (`S = T`) or of a batch of pairs
/// (`S` = [`crate::lanes::Lanes<T>`]); see [`crate::lanes`].
pub struct ViscousPair<'a, T: Real, S, const D: usize> {
    /// `x_i − x_j`.
    pub x_ij: &'a [S; D],
    /// `g` of `∇_i W_ij = x_ij g` ([`crate::terms::PairGeometry`]).
    pub g: S,
    /// `r² = |x_ij|²`.
    pub r2: S,
    /// Pair smoothing length.
    pub h_ij: S,
    /// `v_i − v_j` as the viscous terms see it (extrapolated across walls).
    pub v_ij: &'a [S; D],
    /// Density of i.
    pub rho_i: S,
    /// Density of j.
    pub rho_j: S,
    /// Mass of j.
    pub m_j: S,
    /// `ε_i/ρ_i²`, the strain rate of i over its density squared (zero when the
    /// operator does not need it).
    pub stress_i: &'a Tensor<T, D>,
    /// `ε_j/ρ_j²` by entry (zero when the operator does not need it).
    pub stress_j: &'a [[S; D]; D],
}

/// A viscosity operator: the viscous acceleration one neighbour gives a fluid
/// particle, written once for one pair and for a batch of pairs ([`Lane`]).
pub trait ViscosityOperator: Copy + Default + Send + Sync + 'static {
    /// The name a case file uses.
    const NAME: &'static str;
    /// Whether the operator reads the strain-rate tensors (computed in an earlier pass).
    const NEEDS_STRAIN: bool;
    /// Whether the operator reads the pair velocity `v_ij`.
    const NEEDS_VELOCITY: bool;
    /// Acceleration on i from j for dynamic viscosity `mu`.
    fn acceleration<T: Real, S: Lane<T>, const D: usize>(
        pair: &ViscousPair<'_, T, S, D>,
        mu: T,
    ) -> [S; D];
}

/// The paper's viscous stress tensor form (deviatoric strain rate).
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviatoricStress;

impl ViscosityOperator for DeviatoricStress {
    const NAME: &'static str = "tensor";
    const NEEDS_STRAIN: bool = true;
    const NEEDS_VELOCITY: bool = false;

    /// `m_j µ (σ_i/ρ_i² + σ_j/ρ_j²) · ∇_i W_ij`.
    #[inline(always)]
    fn acceleration<T: Real, S: Lane<T>, const D: usize>(
        pair: &ViscousPair<'_, T, S, D>,
        mu: T,
    ) -> [S; D] {
        let scale = pair.m_j * S::splat(mu);
        build(scale, |a| {
            let mut row = S::splat(T::zero());
            for b in 0..D {
                let stress = S::splat(pair.stress_i[(a, b)]) + pair.stress_j[a][b];
                row += stress * (pair.x_ij[b] * pair.g);
            }
            row * scale
        })
    }
}

/// Morris, Fox & Zhu (1997) Laplacian viscosity.
#[derive(Clone, Copy, Debug, Default)]
pub struct Morris1997Laplacian;

impl ViscosityOperator for Morris1997Laplacian {
    const NAME: &'static str = "laplacian";
    const NEEDS_STRAIN: bool = false;
    const NEEDS_VELOCITY: bool = true;

    #[inline(always)]
    fn acceleration<T: Real, S: Lane<T>, const D: usize>(
        pair: &ViscousPair<'_, T, S, D>,
        mu: T,
    ) -> [S; D] {
        let c = Self::coefficient(pair, mu);
        build(c, |a| pair.v_ij[a] * c)
    }
}

impl Morris1997Laplacian {
    /// The pair's factor `c_ij = m_j (µ_i + µ_j) x_ij·∇_i W_ij / (ρ_i ρ_j (r² + 0.01 h_ij²))`
    /// of the acceleration `c_ij v_ij` \[1/s\]; it does not read `pair.v_ij`. It is
    /// never positive for a kernel that decreases with r, which makes the implicit
    /// step's matrix diagonally dominant (see [`crate::implicit`]).
    #[inline(always)]
    pub fn coefficient<T: Real, S: Lane<T>, const D: usize>(
        pair: &ViscousPair<'_, T, S, D>,
        mu: T,
    ) -> S {
        let eta2 = S::splat(T::lit(0.01)) * pair.h_ij * pair.h_ij;
        let grad_w: [S; D] = build(pair.g, |a| pair.x_ij[a] * pair.g);
        pair.m_j * S::splat(mu + mu) * dot(pair.x_ij, &grad_w)
            / (pair.rho_i * pair.rho_j * (pair.r2 + eta2))
    }
}

/// No physical viscosity.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inviscid;

impl ViscosityOperator for Inviscid {
    const NAME: &'static str = "none";
    const NEEDS_STRAIN: bool = false;
    const NEEDS_VELOCITY: bool = false;

    #[inline(always)]
    fn acceleration<T: Real, S: Lane<T>, const D: usize>(
        _pair: &ViscousPair<'_, T, S, D>,
        _mu: T,
    ) -> [S; D] {
        [S::splat(T::zero()); D]
    }
}

/// The viscosity operator chosen at run time; the solver matches on it once per pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Viscosity {
    /// [`DeviatoricStress`], the paper's.
    #[default]
    Tensor,
    /// [`Morris1997Laplacian`].
    Laplacian,
    /// [`Inviscid`].
    None,
}
