//! Analytic start-up solutions of the unidirectional viscous flows
//! (`../shared/reference/analytic.md` §2): `u_t = ν u_yy + F`, fluid at rest at
//! `t = 0`, velocity along x as a function of the wall-normal coordinate y; and
//! Stoker's shallow-water dam break over a wet bed (analytic.md §1.2).
//!
//! Each series is summed until its terms fall below `1e-15` of the steady peak
//! (the terms decay at least like `exp(−k² π² τ)` and, at `t = 0`, like `1/k²` or
//! `1/k³`); the tests check the tables of analytic.md.

use std::f64::consts::PI;

/// Most series terms summed; enough at any `t > 0` for the tolerance above, and
/// the small-`t` limit is only approached, never evaluated, by the studies.
const MAX_TERMS: usize = 200_000;

/// The transient film down an inclined plane (analytic.md §2.3): wall at `y = 0`,
/// free surface at `y = depth`, driving acceleration `g_sin` along the slope,
/// kinematic viscosity `nu`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Film {
    /// Driving acceleration `G = g sin α` \[m/s²\].
    pub g_sin: f64,
    /// Kinematic viscosity ν \[m²/s\].
    pub nu: f64,
    /// Film thickness \[m\].
    pub depth: f64,
}

impl Film {
    /// The steady (Nusselt) profile, eq. (26): `(G/ν)(h y − y²/2)`.
    pub fn steady(&self, y: f64) -> f64 {
        self.g_sin / self.nu * (self.depth * y - 0.5 * y * y)
    }

    /// The steady surface velocity `G h²/(2ν)`, the peak of the profile.
    pub fn steady_peak(&self) -> f64 {
        self.steady(self.depth)
    }

    /// The start-up solution at time `t` (a sine series in `λ_n = (2n+1)π/2`).
    pub fn at(&self, y: f64, t: f64) -> f64 {
        let h = self.depth;
        let scale = self.g_sin * h * h / self.nu;
        let mut sum = 0.0;
        for n in 0..MAX_TERMS {
            let lambda = (2 * n + 1) as f64 * PI / 2.0;
            let decay = (-lambda * lambda * self.nu * t / (h * h)).exp();
            let term = 2.0 / lambda.powi(3) * (lambda * y / h).sin() * decay;
            sum += term;
            if 2.0 / lambda.powi(3) * decay < 1e-15 {
                break;
            }
        }
        self.steady(y) - scale * sum
    }
}

/// Transient plane Poiseuille flow (analytic.md §2.1): walls at `y = 0` and
/// `y = width`, body force `force` along x switched on at `t = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poiseuille {
    /// Body force per unit mass `F` \[m/s²\].
    pub force: f64,
    /// Kinematic viscosity ν \[m²/s\].
    pub nu: f64,
    /// Channel width `L` \[m\].
    pub width: f64,
}

impl Poiseuille {
    /// The steady profile `(F/(2ν)) y (L − y)`.
    pub fn steady(&self, y: f64) -> f64 {
        self.force / (2.0 * self.nu) * y * (self.width - y)
    }

    /// The steady centre-line velocity `F L²/(8ν)`.
    pub fn steady_peak(&self) -> f64 {
        self.steady(0.5 * self.width)
    }

    /// The start-up solution at time `t`.
    pub fn at(&self, y: f64, t: f64) -> f64 {
        let l = self.width;
        let scale = 4.0 * self.force * l * l / (self.nu * PI.powi(3));
        let mut sum = 0.0;
        for n in 0..MAX_TERMS {
            let k = (2 * n + 1) as f64;
            let decay = (-k * k * PI * PI * self.nu * t / (l * l)).exp();
            sum += (k * PI * y / l).sin() * decay / k.powi(3);
            if decay / k.powi(3) < 1e-15 {
                break;
            }
        }
        self.steady(y) - scale * sum
    }
}

/// Transient Couette flow (analytic.md §2.2): the wall at `y = 0` fixed, the wall
/// at `y = width` moving at `speed` along x from `t = 0`, no body force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Couette {
    /// Speed of the moving wall `v0` \[m/s\].
    pub speed: f64,
    /// Kinematic viscosity ν \[m²/s\].
    pub nu: f64,
    /// Gap `L` \[m\].
    pub width: f64,
}

impl Couette {
    /// The steady profile `v0 y / L`.
    pub fn steady(&self, y: f64) -> f64 {
        self.speed * y / self.width
    }

    /// The start-up solution at time `t`.
    pub fn at(&self, y: f64, t: f64) -> f64 {
        let l = self.width;
        let mut sum = 0.0;
        for n in 1..MAX_TERMS {
            let k = n as f64;
            let decay = (-k * k * PI * PI * self.nu * t / (l * l)).exp();
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            sum += 2.0 * sign / (k * PI) * (k * PI * y / l).sin() * decay;
            if decay / k < 1e-15 {
                break;
            }
        }
        self.steady(y) + self.speed * sum
    }
}

/// Stoker's (1957) dam break over a wet bed in shallow water (analytic.md §1.2):
/// still water `h0` upstream and `h1 > 0` downstream of a dam removed at once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stoker {
    /// Upstream depth \[m\].
    pub h0: f64,
    /// Downstream depth \[m\], in `(0, h0)`.
    pub h1: f64,
    /// Gravity \[m/s²\].
    pub g: f64,
}

impl Stoker {
    /// Wave speed `c_m = √(g h_m)` of the uniform state behind the bore: the root
    /// in `(√(g h1), √(g h0))` of
    /// `(c² − g h1)² (c² + g h1) − 8 g h1 c² (c0 − c)² = 0`, by bisection.
    pub fn c_m(&self) -> f64 {
        let (g, h1) = (self.g, self.h1);
        let c0 = (g * self.h0).sqrt();
        let f = |c: f64| {
            (c * c - g * h1).powi(2) * (c * c + g * h1) - 8.0 * g * h1 * c * c * (c0 - c).powi(2)
        };
        let (mut lo, mut hi) = ((g * h1).sqrt(), c0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Depth of the uniform state behind the bore, `h_m = c_m²/g` \[m\].
    pub fn plateau_depth(&self) -> f64 {
        self.c_m().powi(2) / self.g
    }

    /// Bore speed `s = 2 c_m² (c0 − c_m) / (c_m² − g h1)` \[m/s\].
    pub fn bore_speed(&self) -> f64 {
        let c = self.c_m();
        let c0 = (self.g * self.h0).sqrt();
        2.0 * c * c * (c0 - c) / (c * c - self.g * self.h1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stoker_matches_the_reference_table() {
        // analytic.md §1.2: h0, h1, c_m, h_m, s.
        let rows = [
            (0.15, 0.018, 0.788564, 0.063388, 1.185673),
            (0.15, 0.038, 0.903302, 0.083176, 1.140603),
            (1.0, 0.1, 1.971414, 0.396175, 3.105134),
            (0.005, 0.001, 0.157832, 0.002539, 0.209963),
        ];
        for (h0, h1, c_m, h_m, s) in rows {
            let st = Stoker { h0, h1, g: 9.81 };
            approx::assert_abs_diff_eq!(st.c_m(), c_m, epsilon = 1e-6);
            approx::assert_abs_diff_eq!(st.plateau_depth(), h_m, epsilon = 1e-6);
            approx::assert_abs_diff_eq!(st.bore_speed(), s, epsilon = 1e-6);
        }
    }

    // The check values of analytic.md (2000- or 5000-term sums, printed to 7 digits).
    #[test]
    fn poiseuille_matches_the_reference_table() {
        let p = Poiseuille {
            force: 2e-4,
            nu: 1e-6,
            width: 1e-3,
        };
        let rows = [
            (0.0225, 4.465475e-6, 4.047879e-6),
            (0.045, 8.469141e-6, 7.036100e-6),
            (0.1125, 1.649983e-5, 1.273941e-5),
            (0.225, 2.219960e-5, 1.676982e-5),
            (0.5, 2.481444e-5, 1.861879e-5),
            (1.0, 2.499867e-5, 1.874906e-5),
        ];
        for (t, mid, quarter) in rows {
            approx::assert_relative_eq!(p.at(0.5e-3, t), mid, max_relative = 2e-6);
            approx::assert_relative_eq!(p.at(0.25e-3, t), quarter, max_relative = 2e-6);
        }
        approx::assert_relative_eq!(p.steady_peak(), 2.5e-5, max_relative = 1e-12);
    }

    #[test]
    fn couette_matches_the_reference_table() {
        let c = Couette {
            speed: 2.5e-5,
            nu: 1e-6,
            width: 1e-3,
        };
        let rows = [
            (0.0225, 4.605531e-7, 5.964821e-6),
            (0.045, 2.389503e-6, 1.011642e-5),
            (0.1125, 7.256882e-6, 1.494847e-5),
            (0.225, 1.077257e-5, 1.752742e-5),
            (0.5, 1.238554e-5, 1.866906e-5),
            (1.0, 1.249918e-5, 1.874942e-5),
        ];
        for (t, mid, three_quarters) in rows {
            approx::assert_relative_eq!(c.at(0.5e-3, t), mid, max_relative = 1e-5);
            approx::assert_relative_eq!(c.at(0.75e-3, t), three_quarters, max_relative = 2e-6);
        }
    }

    #[test]
    fn film_matches_the_reference_table() {
        // U = u ν / (G h²) at η = y/h and τ = ν t / h²; with G = ν = h = 1, U = u.
        let f = Film {
            g_sin: 1.0,
            nu: 1.0,
            depth: 1.0,
        };
        let rows = [
            (0.05, [0.038202, 0.048149, 0.049817, 0.049978]),
            (0.10, [0.062530, 0.088439, 0.097046, 0.098873]),
            (0.20, [0.097984, 0.152080, 0.177785, 0.185193]),
            (0.50, [0.161243, 0.268741, 0.329916, 0.349727]),
            (1.00, [0.202003, 0.344056, 0.428320, 0.456239]),
            (2.00, [0.217330, 0.372376, 0.465321, 0.496289]),
        ];
        for (tau, values) in rows {
            for (k, want) in values.into_iter().enumerate() {
                let eta = 0.25 * (k + 1) as f64;
                approx::assert_abs_diff_eq!(f.at(eta, tau), want, epsilon = 1e-6);
            }
        }
        approx::assert_abs_diff_eq!(f.steady(0.5), 0.375, epsilon = 1e-15);
        approx::assert_abs_diff_eq!(f.steady_peak(), 0.5, epsilon = 1e-15);
    }
}
