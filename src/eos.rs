//! Tait's equation of state (the source paper's eqs. 9–10).
//!
//! `p = B [ (ρ/ρ0)^γ − 1 ]`, sound speed `c = sqrt(γ B/ρ0 · (ρ/ρ0)^(γ−1))`.
//! The stiffness `B` is either the common constant `B = f ρ0 g H / γ` (so that
//! `c0² = f g H`; with `f = 200`, `c0 ≈ 10 sqrt(2 g H)`), or the paper's depth-dependent
//! `B = f ρ0 g (H − y) / γ`, under which the hydrostatic state has the uniform density
//! `ρ0 (1 + γ/f)^(1/γ)` (0.49 % above ρ0 for f = 200, γ = 7).

use crate::Real;

/// How the stiffness `B` of the Tait equation is chosen.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Stiffness<T> {
    /// `B` the same for every particle.
    Constant {
        /// The stiffness `B` \[Pa\].
        b: T,
    },
    /// The paper's eq. (10): `B = scale · (H − y)`, `scale = f ρ0 g / γ`, with the
    /// depth `H − y` floored at `min_depth` so that particles at or above the initial
    /// surface keep a finite sound speed and resist compression.
    Depth {
        /// `f ρ0 g / γ` \[Pa/m\].
        scale: T,
        /// The reference height `H` \[m\] (initial column height).
        surface: T,
        /// Floor on `H − y` \[m\]; sphlab uses `0.05 H`.
        min_depth: T,
    },
}

/// The Tait equation of state with the reference density and exponent.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tait<T> {
    /// Reference density ρ0 \[kg/m³\].
    pub rho0: T,
    /// Exponent γ (7 for water).
    pub gamma: T,
    /// Stiffness choice.
    pub stiffness: Stiffness<T>,
}

impl<T: Real> Tait<T> {
    /// Stiffness `B` \[Pa\] for a particle at height `y`.
    #[inline(always)]
    pub fn stiffness_at(&self, y: T) -> T {
        match self.stiffness {
            Stiffness::Constant { b } => b,
            Stiffness::Depth {
                scale,
                surface,
                min_depth,
            } => scale * (surface - y).max(min_depth),
        }
    }

    /// Pressure `p(ρ)` and sound speed `c(ρ)` for stiffness `b`.
    #[inline(always)]
    pub fn pressure_and_sound_speed(&self, rho: T, b: T) -> (T, T) {
        let ratio = rho / self.rho0;
        let exponent = self.gamma - T::one();
        // An integer exponent (γ = 7: ratio⁶) by multiplication, a tenth of `powf`'s
        // cost; within a few ulp of it.
        // The test truncates instead of calling `round` (a library call per particle).
        let whole = exponent.to_f64() as u32;
        let pow_m1 = if exponent >= T::zero()
            && exponent <= T::lit(16.0)
            && f64::from(whole) == exponent.to_f64()
        {
            ratio.powu(whole)
        } else {
            ratio.powf(exponent)
        };
        let pressure = b * (pow_m1 * ratio - T::one());
        let c2 = self.gamma * b / self.rho0 * pow_m1;
        (pressure, c2.max(T::zero()).sqrt())
    }

    /// The density at which the pressure equals `p` (inverse of the Tait equation).
    pub fn density_for_pressure(&self, p: T, b: T) -> T {
        if b <= T::zero() {
            return self.rho0;
        }
        self.rho0 * (T::one() + p / b).powf(T::one() / self.gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_stiffness_gives_uniform_hydrostatic_density() {
        // Regression guard for eq. (10): with B ∝ (H − y) the hydrostatic density is
        // the same at every depth, ρ0 (1 + γ/f)^(1/γ).
        let (rho0, g, h, f, gamma) = (1000.0, 9.81, 0.15, 200.0, 7.0);
        let eos = Tait {
            rho0,
            gamma,
            stiffness: Stiffness::Depth {
                scale: f * rho0 * g / gamma,
                surface: h,
                min_depth: 0.0,
            },
        };
        let expected = rho0 * (1.0f64 + gamma / f).powf(1.0 / gamma);
        for y in [0.0, 0.03, 0.1, 0.14] {
            let b = eos.stiffness_at(y);
            let rho = eos.density_for_pressure(rho0 * g * (h - y), b);
            assert!(
                (rho - expected).abs() < 1e-9,
                "y = {y}: {rho} vs {expected}"
            );
            let (p, _) = eos.pressure_and_sound_speed(rho, b);
            assert!((p - rho0 * g * (h - y)).abs() < 1e-6);
        }
        assert!((expected / rho0 - 1.0 - 0.0049).abs() < 1e-4);
    }

    #[test]
    fn sound_speed_of_constant_form() {
        let b: f64 = 200.0 * 1000.0 * 9.81 * 0.15 / 7.0;
        let eos = Tait {
            rho0: 1000.0,
            gamma: 7.0,
            stiffness: Stiffness::Constant { b },
        };
        let (p, c) = eos.pressure_and_sound_speed(1000.0, b);
        assert_eq!(p, 0.0);
        assert!((c * c - 200.0 * 9.81 * 0.15).abs() < 1e-9);
    }
}
