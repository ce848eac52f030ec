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
//! - [`Crespo2007`] (`"dbc"`): dynamic boundary particles filling the kernel support,
//!   which obey continuity and the equation of state but do not move (beyond their
//!   wall's prescribed motion); the fluid sees the wall's own velocity.
//! - [`Adami2012`] (`"adami2012"`): dummy particles filling the kernel support whose
//!   pressure and velocity are extrapolated from the fluid at every evaluation of
//!   the rates (no continuity of their own); no-slip or free-slip (`walls.slip`).
//!
//! Boundary particles integrate continuity and take their pressure from the equation
//! of state, held at or above ρ0 so that walls never pull. A new model is one file
//! here and one line in the registry below; see `docs/adding-a-model.md`.

crate::registry::models! {
    /// Solid-wall model, by its case-file name ([`BoundaryModel::NAME`]).
    pub enum BoundaryName: BoundaryModel, BoundaryVisitor {
        morris1997::Morris1997 as Morris,
        monaghan1994::Monaghan1994 as Monaghan,
        reflective::Reflective as Reflective,
        crespo2007::Crespo2007 as Dbc,
        adami2012::Adami2012 as Adami,
    }
}

mod motion;
pub use motion::Motion;

use crate::eos::Tait;
use crate::kernel::Kernel;
use crate::neighbours::{ChunkNeighbours, Periodicity, CHUNK};
use crate::{Real, Vector};

/// An axis-aligned solid box `[lo, hi]` moving with a constant velocity.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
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

    /// The box of a wall that has left the run ([`Motion::remove_at`]): empty, so it
    /// contains no point and lies infinitely far from every one, and still.
    pub fn vacated() -> Self {
        Self {
            lo: Vector::from_element(T::MAX),
            hi: Vector::from_element(-T::MAX),
            velocity: Vector::zeros(),
        }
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
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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

    /// Whether boundary particles integrate the continuity equation, their density
    /// setting their pressure through the equation of state (held at ρ0 or above).
    /// True for every model here; a model whose [`Self::wall_pass`] sets the wall
    /// particles' density and pressure says `false`, and the time step then leaves
    /// both as the pass set them.
    const WALL_CONTINUITY: bool = true;

    /// Whether the model has a [`Self::wall_pass`]; `false` skips it.
    const HAS_WALL_PASS: bool = false;

    /// The wall pass: sets the boundary particles' density, pressure and velocity
    /// from the fluid (a gather over each one's fluid neighbours, as Adami et al.
    /// 2012 and English et al. 2021 do). It runs at every evaluation of the rates,
    /// after the neighbour lists are built and before the force passes, which see
    /// what it wrote. The velocity it writes is the one the pair terms see; the
    /// particles themselves move with their wall. Only models with
    /// [`Self::HAS_WALL_PASS`] are called.
    #[inline(always)]
    fn wall_pass<T: Real, const D: usize, K: Kernel>(_pass: WallPass<'_, T, D>) {}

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

/// What a [`BoundaryModel::wall_pass`] reads and writes. Particle indices are the
/// solver's: fluid `0..n_fluid`, boundary particles after them; the slices `rho`,
/// `p` and `v` hold the boundary particles only (`rho[b]` is particle
/// `n_fluid + b`).
pub struct WallPass<'a, T: Real, const D: usize> {
    /// Fluid particles, the first `n_fluid` of every particle slice.
    pub n_fluid: usize,
    /// Every particle's position \[m\].
    pub x: &'a [Vector<T, D>],
    /// Every particle's mass \[kg\].
    pub m: &'a [T],
    /// Every particle's smoothing length \[m\].
    pub h: &'a [T],
    /// The fluid particles' velocities \[m/s\].
    pub fluid_v: &'a [Vector<T, D>],
    /// The fluid particles' densities \[kg/m³\].
    pub fluid_rho: &'a [T],
    /// The fluid particles' pressures \[Pa\].
    pub fluid_p: &'a [T],
    /// Each boundary particle's wall, an index into `walls`.
    pub wall: &'a [u16],
    /// Each boundary particle's depth inside its wall \[m\].
    pub depth: &'a [T],
    /// The walls, with their prescribed velocities.
    pub walls: &'a [Wall<T, D>],
    /// The body force per unit mass (gravity) \[m/s²\].
    pub body_force: Vector<T, D>,
    /// Each wall's acceleration at the state's time \[m/s²\], one per entry of
    /// `walls` ([`Motion::acceleration`]).
    pub accelerations: &'a [Vector<T, D>],
    /// The case's `walls.slip`: whether the walls are free-slip for the viscous
    /// terms (no-slip otherwise). Only models that extrapolate the velocity read it.
    pub free_slip: bool,
    /// The equation of state (the depth-dependent stiffness reads `x[1]`).
    pub eos: Tait<T>,
    /// The boundary particles' densities, to set.
    pub rho: &'a mut [T],
    /// The boundary particles' pressures, to set.
    pub p: &'a mut [T],
    /// The boundary particles' velocities as the pair terms see them, to set.
    pub v: &'a mut [Vector<T, D>],
    pub(crate) lists: &'a [ChunkNeighbours],
    pub(crate) periodic: &'a Periodicity<T, D>,
    pub(crate) support: T,
}

impl<T: Real, const D: usize> WallPass<'_, T, D> {
    /// The boundary particles.
    pub fn len(&self) -> usize {
        self.rho.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.rho.is_empty()
    }

    /// Sets each boundary particle's density, pressure and velocity to what `f`
    /// gives for it, `(ρ, p, v) = f(pass, b)`, on the solver's threads. Each particle
    /// is set from the fluid alone, so the result is the same bits on any number of
    /// threads. Inside `f` the output slices are empty (they are being written):
    /// read the inputs only.
    pub fn set_each<F>(mut self, f: F)
    where
        F: Fn(&Self, usize) -> (T, T, Vector<T, D>) + Sync,
    {
        use rayon::prelude::*;
        let rho = std::mem::take(&mut self.rho);
        let p = std::mem::take(&mut self.p);
        let v = std::mem::take(&mut self.v);
        let this = &self;
        rho.par_iter_mut()
            .zip(p.par_iter_mut())
            .zip(v.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(b, ((rho, p), v))| (*rho, *p, *v) = f(this, b));
    }

    /// The acceleration of boundary particle `b`'s wall \[m/s²\]
    /// ([`Self::accelerations`]).
    pub fn wall_acceleration(&self, b: usize) -> Vector<T, D> {
        self.accelerations
            .get(usize::from(self.wall[b]))
            .copied()
            .unwrap_or_else(Vector::zeros)
    }

    /// The fluid neighbours `j` of boundary particle `b` within the kernel support
    /// of their mean smoothing length, with `x_bj = x_b − x_j` (across periodic axes)
    /// and `r = |x_bj|`.
    pub fn fluid_neighbours(
        &self,
        b: usize,
    ) -> impl Iterator<Item = (usize, Vector<T, D>, T)> + '_ {
        let i = self.n_fluid + b;
        let (x_i, h_i) = (self.x[i], self.h[i]);
        let list = self.lists[i / CHUNK].of(i % CHUNK);
        list.iter().filter_map(move |&j| {
            let j = j as usize;
            if j >= self.n_fluid {
                return None;
            }
            let x_ij = self.periodic.separation(&x_i, &self.x[j]);
            let r = x_ij.norm();
            let reach = self.support * (h_i + self.h[j]) * T::lit(0.5);
            (r < reach).then_some((j, x_ij, r))
        })
    }

    /// The outward normal of boundary particle `b`'s wall, from the face of the box
    /// nearest to it (for walls of zero thickness, such as the gate, the side the
    /// particle is on).
    pub fn normal(&self, b: usize) -> Vector<T, D> {
        let wall = &self.walls[usize::from(self.wall[b])];
        let x = &self.x[self.n_fluid + b];
        let mut best = (T::MAX, 0, T::one());
        for k in 0..D {
            for (gap, sign) in [
                (x[k] - wall.lo[k], -T::one()),
                (wall.hi[k] - x[k], T::one()),
            ] {
                if gap.abs() < best.0 {
                    best = (gap.abs(), k, sign);
                }
            }
        }
        let mut n = Vector::zeros();
        n[best.1] = best.2;
        n
    }
}
