//! Everything in sphlab that depends on the spatial dimension `D`.
//!
//! The solver is generic over `const D: usize`; the facts that change with `D`
//! (vector aliases, kernel normalisation constants, unit-ball measures) live here so
//! that the numerics elsewhere read the same in 2-D and 3-D.
//! Every function is guarded by a compile-time assertion, so asking for `D = 4`
//! fails to build with a sentence rather than at run time.

use nalgebra::{SMatrix, SVector};

/// A column vector of `D` components.
pub type Vector<T, const D: usize> = SVector<T, D>;

/// A `D × D` matrix (strain-rate and stress tensors).
pub type Tensor<T, const D: usize> = SMatrix<T, D, D>;

/// Fails the build for any dimension other than 2 or 3.
#[inline(always)]
pub const fn assert_supported<const D: usize>() {
    const {
        assert!(
            D == 2 || D == 3,
            "sphlab supports spatial dimensions 2 and 3 only"
        )
    }
}

/// Normalisation σ_D of Monaghan's cubic spline, `W = σ_D / h^D · f(q)` with
/// `f(q) = 2/3 − q² + q³/2` on `[0, 1]` and `(2 − q)³/6` on `[1, 2]`
/// (Monaghan & Lattanzio 1985; the source paper's eq. 8).
pub const fn cubic_spline_sigma<const D: usize>() -> f64 {
    assert_supported::<D>();
    match D {
        2 => 15.0 / (7.0 * std::f64::consts::PI),
        _ => 3.0 / (2.0 * std::f64::consts::PI),
    }
}

/// Normalisation of the Wendland C2 kernel `W = σ_D / h^D (1 − q/2)^4 (2q + 1)`,
/// `0 ≤ q ≤ 2` (Wendland 1995; Dehnen & Aly 2012 for the constants).
pub const fn wendland_c2_sigma<const D: usize>() -> f64 {
    assert_supported::<D>();
    match D {
        2 => 7.0 / (4.0 * std::f64::consts::PI),
        _ => 21.0 / (16.0 * std::f64::consts::PI),
    }
}

/// Normalisation of the quintic spline
/// `W = σ_D / h^D [(3 − q)^5 − 6 (2 − q)^5 + 15 (1 − q)^5]` (terms present only
/// while their base is positive), support `3h` (Morris, Fox & Zhu 1997).
///
/// σ_D is the reciprocal of `∫_0^3 f(q) S_D q^{D−1} dq`, which is `478π/7` in 2-D and
/// exactly `120π` in 3-D. (The 3-D value `3/(359π)` found in some references is
/// wrong: it leaves `∫ W dV = 1.0028`.)
pub const fn quintic_spline_sigma<const D: usize>() -> f64 {
    assert_supported::<D>();
    match D {
        2 => 7.0 / (478.0 * std::f64::consts::PI),
        _ => 1.0 / (120.0 * std::f64::consts::PI),
    }
}

/// Measure of the unit ball: π in 2-D, 4π/3 in 3-D.
pub const fn unit_ball_measure<const D: usize>() -> f64 {
    assert_supported::<D>();
    match D {
        2 => std::f64::consts::PI,
        _ => 4.0 / 3.0 * std::f64::consts::PI,
    }
}

/// Lattice spacing that gives a square (2-D) or cubic (3-D) lattice cell of the
/// given particle volume: `V^(1/D)`.
pub fn spacing_of_volume<const D: usize>(volume: f64) -> f64 {
    assert_supported::<D>();
    volume.powf(1.0 / D as f64)
}

/// Volume (area in 2-D) of a lattice cell of spacing `dx`: `dx^D`.
pub fn volume_of_spacing<const D: usize>(dx: f64) -> f64 {
    assert_supported::<D>();
    dx.powi(D as i32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_ball() {
        assert!((unit_ball_measure::<2>() - std::f64::consts::PI).abs() < 1e-15);
        assert!((volume_of_spacing::<3>(0.5) - 0.125).abs() < 1e-15);
        assert!((spacing_of_volume::<2>(0.25) - 0.5).abs() < 1e-15);
    }
}
