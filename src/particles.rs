//! Particle state in structure-of-arrays form.
//!
//! One store holds fluid particles first (`0..n_fluid`) and boundary particles after
//! them, so "is `j` a boundary particle" is one comparison and every pass indexes the
//! same arrays. Boundary particles carry the index of the [`Wall`](crate::boundary::Wall)
//! they belong to and their depth inside it (`d_B` of Morris et al. 1997).

use crate::{Real, Tensor, Vector};

/// Marks a fluid particle in [`Particles::wall`].
pub const FLUID: u16 = u16::MAX;

/// Per-particle state. All vectors have the same length.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
pub struct Particles<T: Real, const D: usize> {
    /// Number of fluid particles; they occupy indices `0..n_fluid`.
    pub n_fluid: usize,
    /// Position `x` at the current time level \[m\].
    pub x: Vec<Vector<T, D>>,
    /// Velocity `v` at the current time level (predicted) \[m/s\]; for boundary
    /// particles the wall velocity.
    pub v: Vec<Vector<T, D>>,
    /// Density `ρ` at the current time level (predicted) \[kg/m³\].
    pub rho: Vec<T>,
    /// Pressure \[Pa\], from the equation of state.
    pub p: Vec<T>,
    /// Sound speed \[m/s\], from the equation of state.
    pub c: Vec<T>,
    /// Smoothing length `h` \[m\]: `h0`, or `k · h0` for a free-surface particle
    /// under the surface treatment ([`crate::surface::SurfaceTreatment`]).
    pub h: Vec<T>,
    /// Base smoothing length `h0` \[m\], the `h` the particle was created with; the
    /// radius of its circle (sphere) in free-surface detection.
    pub h0: Vec<T>,
    /// Mass \[kg\] (per unit length in 2-D).
    pub m: Vec<T>,
    /// Wall index for boundary particles, [`FLUID`] for fluid ones.
    pub wall: Vec<u16>,
    /// Depth of a boundary particle inside its wall \[m\]; 0 for fluid.
    pub depth: Vec<T>,
    /// Stable identifier: the particle's index at creation.
    pub id: Vec<u32>,
    /// Velocity at the last half step `v^{n−1/2}` (leapfrog state).
    pub v_half: Vec<Vector<T, D>>,
    /// Density at the last half step `ρ^{n−1/2}`.
    pub rho_half: Vec<T>,
    /// Density rate `dρ/dt` from the latest derivative evaluation.
    pub drho: Vec<T>,
    /// Acceleration `dv/dt` from the latest derivative evaluation.
    pub dv: Vec<Vector<T, D>>,
    /// Deviatoric strain-rate tensor ε (eqs. 13–14, corrected) \[1/s\].
    pub strain: Vec<Tensor<T, D>>,
    /// Thermal energy per unit mass `u` at the current time level (predicted), from
    /// eqs. (28)–(29) made pairwise consistent \[J/kg\]; 0 for boundary particles.
    pub u: Vec<T>,
    /// Thermal energy at the last half step `u^{n−1/2}`.
    pub u_half: Vec<T>,
    /// Heating rate `du/dt` from the latest derivative evaluation \[W/kg\].
    pub du: Vec<T>,
    /// Whether a fluid particle has ever left the tank.
    pub leaked: Vec<bool>,
    /// Whether a fluid particle was on the free surface at the latest detection
    /// (always `false` for boundary particles and when detection is off).
    pub surface: Vec<bool>,
}

/// A particle to add to a store: initial position, velocity, density, mass, h.
#[derive(Clone, Copy, Debug)]
pub struct Seed<T: Real, const D: usize> {
    /// Position \[m\].
    pub x: Vector<T, D>,
    /// Velocity \[m/s\].
    pub v: Vector<T, D>,
    /// Density \[kg/m³\].
    pub rho: T,
    /// Mass \[kg\].
    pub m: T,
    /// Smoothing length \[m\].
    pub h: T,
}

impl<T: Real, const D: usize> Particles<T, D> {
    /// Builds a store from fluid seeds and boundary seeds with their wall index and depth.
    pub fn new(fluid: &[Seed<T, D>], boundary: &[(Seed<T, D>, u16, T)]) -> Self {
        let n = fluid.len() + boundary.len();
        let mut s = Self {
            n_fluid: fluid.len(),
            ..Self::default()
        };
        let all = fluid
            .iter()
            .map(|f| (f, FLUID, T::zero()))
            .chain(boundary.iter().map(|(b, w, d)| (b, *w, *d)));
        for (k, (seed, wall, depth)) in all.enumerate() {
            s.x.push(seed.x);
            s.v.push(seed.v);
            s.rho.push(seed.rho);
            s.m.push(seed.m);
            s.h.push(seed.h);
            s.wall.push(wall);
            s.depth.push(depth);
            s.id.push(k as u32);
        }
        s.p = vec![T::zero(); n];
        s.c = vec![T::zero(); n];
        s.v_half = s.v.clone();
        s.rho_half = s.rho.clone();
        s.drho = vec![T::zero(); n];
        s.dv = vec![Vector::zeros(); n];
        s.strain = vec![Tensor::zeros(); n];
        s.u = vec![T::zero(); n];
        s.u_half = vec![T::zero(); n];
        s.du = vec![T::zero(); n];
        s.leaked = vec![false; n];
        s.h0 = s.h.clone();
        s.surface = vec![false; n];
        s
    }

    /// Total number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// `true` when the store is empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Heap bytes held by the per-particle arrays (capacities, not lengths).
    pub fn heap_bytes(&self) -> usize {
        fn bytes<V>(v: &Vec<V>) -> usize {
            v.capacity() * std::mem::size_of::<V>()
        }
        bytes(&self.x)
            + bytes(&self.v)
            + bytes(&self.rho)
            + bytes(&self.p)
            + bytes(&self.c)
            + bytes(&self.h)
            + bytes(&self.m)
            + bytes(&self.wall)
            + bytes(&self.depth)
            + bytes(&self.id)
            + bytes(&self.v_half)
            + bytes(&self.rho_half)
            + bytes(&self.drho)
            + bytes(&self.dv)
            + bytes(&self.strain)
            + bytes(&self.u)
            + bytes(&self.u_half)
            + bytes(&self.du)
            + bytes(&self.leaked)
            + bytes(&self.h0)
            + bytes(&self.surface)
    }

    /// Number of boundary particles.
    pub fn n_boundary(&self) -> usize {
        self.len() - self.n_fluid
    }

    /// `true` for a fluid particle.
    #[inline(always)]
    pub fn is_fluid(&self, i: usize) -> bool {
        i < self.n_fluid
    }

    /// Takes the boundary particles of wall `w` out of the store (a wall that leaves
    /// the run, [`crate::boundary::Motion::remove_at`]); the others keep their order.
    /// Returns how many were taken out. Neighbour lists built before are stale.
    pub fn remove_wall(&mut self, w: u16) -> usize {
        let keep: Vec<bool> = (0..self.len())
            .map(|i| i < self.n_fluid || self.wall[i] != w)
            .collect();
        let removed = keep.iter().filter(|&&k| !k).count();
        if removed == 0 {
            return 0;
        }
        fn retain<V>(values: &mut Vec<V>, keep: &[bool]) {
            let mut k = keep.iter();
            values.retain(|_| *k.next().unwrap_or(&true));
        }
        let Self {
            n_fluid: _,
            x,
            v,
            rho,
            p,
            c,
            h,
            h0,
            m,
            wall,
            depth,
            id,
            v_half,
            rho_half,
            drho,
            dv,
            strain,
            u,
            u_half,
            du,
            leaked,
            surface,
        } = self;
        retain(x, &keep);
        retain(v, &keep);
        retain(rho, &keep);
        retain(p, &keep);
        retain(c, &keep);
        retain(h, &keep);
        retain(h0, &keep);
        retain(m, &keep);
        retain(wall, &keep);
        retain(depth, &keep);
        retain(id, &keep);
        retain(v_half, &keep);
        retain(rho_half, &keep);
        retain(drho, &keep);
        retain(dv, &keep);
        retain(strain, &keep);
        retain(u, &keep);
        retain(u_half, &keep);
        retain(du, &keep);
        retain(leaked, &keep);
        retain(surface, &keep);
        removed
    }

    /// Reorders every per-particle array so that index `k` holds what index
    /// `order[k]` held. `order` must be a permutation that keeps fluid particles in
    /// `0..n_fluid`; `cycles` is scratch space, reused so reordering allocates
    /// nothing. The permutation's cycles are found once; the arrays then follow them
    /// in parallel, four groups at a time (a serial sweep of a score of arrays left
    /// the other threads idle, asleep by the time the next pass began).
    pub fn permute(&mut self, order: &[u32], cycles: &mut Cycles) {
        debug_assert_eq!(order.len(), self.len());
        cycles.find(order);
        let starts = &cycles.starts[..];
        let Self {
            n_fluid: _,
            x,
            v,
            rho,
            p,
            c,
            h,
            h0,
            m,
            wall,
            depth,
            id,
            v_half,
            rho_half,
            drho,
            dv,
            strain,
            u,
            u_half,
            du,
            leaked,
            surface,
        } = self;
        rayon::join(
            || {
                rayon::join(
                    || {
                        follow_cycles(x, order, starts);
                        follow_cycles(v, order, starts);
                        follow_cycles(v_half, order, starts);
                        follow_cycles(dv, order, starts);
                    },
                    || {
                        follow_cycles(strain, order, starts);
                        follow_cycles(rho, order, starts);
                        follow_cycles(rho_half, order, starts);
                        follow_cycles(drho, order, starts);
                        follow_cycles(p, order, starts);
                    },
                )
            },
            || {
                rayon::join(
                    || {
                        follow_cycles(c, order, starts);
                        follow_cycles(h, order, starts);
                        follow_cycles(h0, order, starts);
                        follow_cycles(m, order, starts);
                        follow_cycles(wall, order, starts);
                        follow_cycles(depth, order, starts);
                    },
                    || {
                        follow_cycles(id, order, starts);
                        follow_cycles(u, order, starts);
                        follow_cycles(u_half, order, starts);
                        follow_cycles(du, order, starts);
                        follow_cycles(leaked, order, starts);
                        follow_cycles(surface, order, starts);
                    },
                )
            },
        );
    }
}

/// Scratch space of [`Particles::permute`]: the cycles of a permutation, each by
/// its first index (fixed points left out).
#[derive(Clone, Debug, Default)]
pub struct Cycles {
    starts: Vec<u32>,
    seen: Vec<bool>,
}

impl Cycles {
    /// Finds the cycles of `order` that move something.
    fn find(&mut self, order: &[u32]) {
        let n = order.len();
        self.seen.clear();
        self.seen.resize(n, false);
        self.starts.clear();
        // A permutation has at most n/2 cycles of two or more, so the capacity
        // reserved here never has to grow.
        self.starts.reserve(n / 2);
        for start in 0..n {
            if self.seen[start] || order[start] as usize == start {
                continue;
            }
            self.starts.push(start as u32);
            let mut k = start;
            while !self.seen[k] {
                self.seen[k] = true;
                k = order[k] as usize;
            }
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.starts.capacity() * std::mem::size_of::<u32>() + self.seen.capacity()
    }
}

/// `new[k] = old[order[k]]` for every `k` on the cycles that begin at `starts`
/// ([`Cycles::find`] of `order`); the other indices are fixed points.
fn follow_cycles<V: Copy>(values: &mut [V], order: &[u32], starts: &[u32]) {
    for &start in starts {
        let start = start as usize;
        let first = values[start];
        let mut k = start;
        loop {
            let from = order[k] as usize;
            if from == start {
                values[k] = first;
                break;
            }
            values[k] = values[from];
            k = from;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{follow_cycles, Cycles};

    fn permuted<V: Copy>(mut values: Vec<V>, order: &[u32]) -> Vec<V> {
        let mut cycles = Cycles::default();
        cycles.find(order);
        follow_cycles(&mut values, order, &cycles.starts);
        values
    }

    #[test]
    fn permutes_by_cycles() {
        let order = [3, 0, 4, 1, 2];
        assert_eq!(
            permuted(vec![10, 11, 12, 13, 14], &order),
            vec![13, 10, 14, 11, 12]
        );
    }

    #[test]
    fn fixed_points_stay_and_every_cycle_is_followed() {
        // Cycles (0 2), (3 4 6) and the fixed points 1 and 5.
        let order = [2, 1, 0, 6, 3, 5, 4];
        let mut cycles = Cycles::default();
        cycles.find(&order);
        assert_eq!(cycles.starts, vec![0, 3]);
        let expected: Vec<u32> = order.iter().map(|&k| 100 + k).collect();
        assert_eq!(permuted((100..107).collect(), &order), expected);
        assert!(permuted(vec![7; 0], &[]).is_empty());
    }
}
