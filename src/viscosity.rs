//! Viscosity operators, chosen per force pass (static dispatch inside the pair loop).
//!
//! - [`DeviatoricStress`]: the source paper's form, eqs. (11), (13)–(14) as corrected
//!   in SPEC.md: `dv_i/dt += Σ_j m_j (µ ε_i/ρ_i² + µ ε_j/ρ_j²) · ∇_i W_ij` with the
//!   deviatoric strain rate `ε_i^ab = Σ_j V_j [v_ji^a ∂_b W + v_ji^b ∂_a W − (2/D) δ^ab v_ji·∇W]`
//!   (Liu & Liu 2003; Monaghan 2005).
//! - [`Morris1997Laplacian`]: `Σ_j m_j (µ_i + µ_j) x_ij·∇_i W_ij / (ρ_i ρ_j (r² + 0.01 h_ij²)) v_ij`
//!   (Morris, Fox & Zhu 1997), which needs no strain-rate pass.
//! - [`Inviscid`]: no physical viscosity (artificial viscosity still applies).

use crate::{Real, Tensor, Vector};

/// What a viscosity operator sees of one (i, j) pair.
pub struct ViscousPair<'a, T: Real, const D: usize> {
    /// `x_i − x_j`.
    pub x_ij: &'a Vector<T, D>,
    /// `∇_i W_ij`.
    pub grad_w: &'a Vector<T, D>,
    /// `r² = |x_ij|²`.
    pub r2: T,
    /// Pair smoothing length.
    pub h_ij: T,
    /// `v_i − v_j` as the viscous terms see it (extrapolated across walls).
    pub v_ij: Vector<T, D>,
    /// Densities of i and j.
    pub rho_i: T,
    /// Density of j.
    pub rho_j: T,
    /// Mass of j.
    pub m_j: T,
    /// `ε_i/ρ_i²`, the strain rate of i over its density squared (zero when the
    /// operator does not need it).
    pub stress_i: &'a Tensor<T, D>,
    /// `ε_j/ρ_j²`.
    pub stress_j: &'a Tensor<T, D>,
}

/// A viscosity operator: the viscous acceleration one neighbour gives a fluid particle.
pub trait ViscosityOperator: Copy + Default + Send + Sync + 'static {
    /// The name a case file uses.
    const NAME: &'static str;
    /// Whether the operator reads the strain-rate tensors (computed in an earlier pass).
    const NEEDS_STRAIN: bool;
    /// Whether the operator reads the pair velocity `v_ij`.
    const NEEDS_VELOCITY: bool;
    /// Acceleration on i from j for dynamic viscosity `mu`.
    fn acceleration<T: Real, const D: usize>(pair: &ViscousPair<'_, T, D>, mu: T) -> Vector<T, D>;
}

/// The paper's viscous stress tensor form (deviatoric strain rate).
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviatoricStress;

impl ViscosityOperator for DeviatoricStress {
    const NAME: &'static str = "tensor";
    const NEEDS_STRAIN: bool = true;
    const NEEDS_VELOCITY: bool = false;

    #[inline(always)]
    fn acceleration<T: Real, const D: usize>(pair: &ViscousPair<'_, T, D>, mu: T) -> Vector<T, D> {
        (pair.stress_i + pair.stress_j) * pair.grad_w * (pair.m_j * mu)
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
    fn acceleration<T: Real, const D: usize>(pair: &ViscousPair<'_, T, D>, mu: T) -> Vector<T, D> {
        pair.v_ij * Self::coefficient(pair, mu)
    }
}

impl Morris1997Laplacian {
    /// The pair's factor `c_ij = m_j (µ_i + µ_j) x_ij·∇_i W_ij / (ρ_i ρ_j (r² + 0.01 h_ij²))`
    /// of the acceleration `c_ij v_ij` \[1/s\]; it does not read `pair.v_ij`. It is
    /// never positive for a kernel that decreases with r, which makes the implicit
    /// step's matrix diagonally dominant (see [`crate::implicit`]).
    #[inline(always)]
    pub fn coefficient<T: Real, const D: usize>(pair: &ViscousPair<'_, T, D>, mu: T) -> T {
        let eta2 = T::lit(0.01) * pair.h_ij * pair.h_ij;
        pair.m_j * (mu + mu) * pair.x_ij.dot(pair.grad_w)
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
    fn acceleration<T: Real, const D: usize>(
        _pair: &ViscousPair<'_, T, D>,
        _mu: T,
    ) -> Vector<T, D> {
        Vector::zeros()
    }
}

/// The viscosity operator chosen at run time; the solver matches on it once per pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Viscosity {
    /// [`DeviatoricStress`], the paper's.
    #[default]
    Tensor,
    /// [`Morris1997Laplacian`].
    Laplacian,
    /// [`Inviscid`].
    None,
}
