//! Solid boundaries: wall geometry and the boundary models chosen at compile time.
//!
//! A [`Wall`] is an axis-aligned solid box (possibly of zero thickness, like the
//! dam-break gate, or unbounded on some sides, like a tank's floor) with a prescribed
//! velocity. A [`BoundaryModel`] says how walls act on the fluid:
//! - [`Morris1997`]: several layers of boundary particles filling the kernel support,
//!   whose density evolves by continuity; fluid particles see their velocity
//!   extrapolated across the wall for the viscous terms (no slip).
//! - [`Monaghan1994`]: one layer of boundary particles that enter every SPH sum, plus
//!   a repulsive Lennard-Jones force on fluid particles (eqs. 21–22).
//! - [`Reflective`]: no boundary particles; a fluid particle that enters a wall is put
//!   back and its normal velocity (relative to the wall) reversed.

mod monaghan1994;
mod morris1997;
mod reflective;

pub use monaghan1994::Monaghan1994;
pub use morris1997::Morris1997;
pub use reflective::Reflective;

use crate::{Real, Vector};

/// An axis-aligned solid box `[lo, hi]` moving with a constant velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall<T: Real, const D: usize> {
    /// Lower corner \[m\] (use a large negative value for an unbounded side).
    pub lo: Vector<T, D>,
    /// Upper corner \[m\].
    pub hi: Vector<T, D>,
    /// Prescribed velocity \[m/s\].
    pub velocity: Vector<T, D>,
}

impl<T: Real, const D: usize> Wall<T, D> {
    /// Euclidean distance from `x` to the box (0 inside it).
    #[inline(always)]
    pub fn distance(&self, x: &Vector<T, D>) -> T {
        let mut d2 = T::zero();
        for k in 0..D {
            let out = (self.lo[k] - x[k]).max(x[k] - self.hi[k]).max(T::zero());
            d2 += out * out;
        }
        d2.sqrt()
    }

    /// Depth of a point inside the box: distance to the nearest face (0 outside).
    pub fn depth(&self, x: &Vector<T, D>) -> T {
        let mut depth = T::MAX;
        for k in 0..D {
            let inside = (x[k] - self.lo[k]).min(self.hi[k] - x[k]);
            depth = depth.min(inside);
        }
        depth.max(T::zero())
    }

    /// `true` when `x` lies strictly inside the box.
    pub fn contains(&self, x: &Vector<T, D>) -> bool {
        (0..D).all(|k| x[k] > self.lo[k] && x[k] < self.hi[k])
    }

    /// Moves the box by `velocity · dt`.
    pub fn advance(&mut self, dt: T) {
        self.lo += self.velocity * dt;
        self.hi += self.velocity * dt;
    }

    /// Puts a point that entered the box back out through the nearest face and
    /// reverses its velocity component normal to that face, relative to the wall.
    /// Returns `true` when it moved the point.
    pub fn reflect(&self, x: &mut Vector<T, D>, v: &mut Vector<T, D>) -> bool {
        if !self.contains(x) {
            return false;
        }
        let mut best = (T::MAX, 0, false);
        for k in 0..D {
            let below = x[k] - self.lo[k];
            let above = self.hi[k] - x[k];
            if below < best.0 {
                best = (below, k, false);
            }
            if above < best.0 {
                best = (above, k, true);
            }
        }
        let (pen, k, upper) = best;
        let two = T::lit(2.0);
        x[k] = if upper {
            self.hi[k] + pen
        } else {
            self.lo[k] - pen
        };
        v[k] = two * self.velocity[k] - v[k];
        true
    }
}

/// Parameters the boundary models read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallParams<T> {
    /// Lennard-Jones strength `D` \[m²/s²\] (eq. 22; Monaghan suggests `5 g H`).
    pub lj_strength: T,
    /// Lennard-Jones cut-off `r0` \[m\], the initial particle spacing.
    pub lj_r0: T,
    /// Morris cap on `1 + d_B/d_a` (1.5 in Morris et al. 1997).
    pub beta_max: T,
}

/// How solid walls act on the fluid; a zero-sized compile-time choice.
pub trait BoundaryModel: Copy + Default + Send + Sync + std::fmt::Debug + 'static {
    /// The name a case file uses for this model.
    const NAME: &'static str;
    /// Whether walls are represented by boundary particles at all.
    const HAS_PARTICLES: bool;
    /// Whether a fluid particle that enters a wall is reflected back.
    const REFLECTS: bool;

    /// Layers of boundary particles to lay along a wall, given how many layers the
    /// kernel support spans.
    fn layers(support_layers: usize) -> usize;

    /// `v_a − v_B`: the velocity of fluid particle `a` (at distance `d_a` from the
    /// wall) relative to boundary particle `B` (depth `d_b` inside it) as the viscous
    /// terms see it. Unless a model extrapolates, the wall's own velocity.
    #[inline(always)]
    fn viscous_relative_velocity<T: Real, const D: usize>(
        v_a: &Vector<T, D>,
        v_wall: &Vector<T, D>,
        _d_a: T,
        _d_b: T,
        _params: &WallParams<T>,
    ) -> Vector<T, D> {
        v_a - v_wall
    }

    /// `β` of `v_a − v_B = β (v_a − v_wall)`: the factor by which the viscous terms
    /// see the fluid's velocity relative to the wall across a boundary particle.
    /// [`Self::viscous_relative_velocity`] is linear in `v_a`, so the implicit
    /// viscosity step puts `β` into its matrix. 1 unless a model extrapolates.
    #[inline(always)]
    fn viscous_wall_factor<T: Real>(_d_a: T, _d_b: T, _params: &WallParams<T>) -> T {
        T::one()
    }

    /// Whether [`Self::viscous_relative_velocity`] needs the distances (so the pair
    /// loop can skip computing them).
    const NEEDS_WALL_DISTANCE: bool = false;

    /// Extra acceleration of a fluid particle from one boundary particle at `x_ij`,
    /// `r = |x_ij|` (zero unless the model has a wall force).
    #[inline(always)]
    fn wall_acceleration<T: Real, const D: usize>(
        _x_ij: &Vector<T, D>,
        _r: T,
        _params: &WallParams<T>,
    ) -> Vector<T, D> {
        Vector::zeros()
    }
}
