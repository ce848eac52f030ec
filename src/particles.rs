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
#[derive(Clone, Debug, Default)]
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
            + bytes(&self.leaked)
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

    /// Reorders every per-particle array so that index `k` holds what index
    /// `order[k]` held. `order` must be a permutation that keeps fluid particles in
    /// `0..n_fluid`; `done` is scratch space, reused so reordering allocates nothing.
    pub fn permute(&mut self, order: &[u32], done: &mut Vec<bool>) {
        debug_assert_eq!(order.len(), self.len());
        permute_in_place(&mut self.x, order, done);
        permute_in_place(&mut self.v, order, done);
        permute_in_place(&mut self.rho, order, done);
        permute_in_place(&mut self.p, order, done);
        permute_in_place(&mut self.c, order, done);
        permute_in_place(&mut self.h, order, done);
        permute_in_place(&mut self.m, order, done);
        permute_in_place(&mut self.wall, order, done);
        permute_in_place(&mut self.depth, order, done);
        permute_in_place(&mut self.id, order, done);
        permute_in_place(&mut self.v_half, order, done);
        permute_in_place(&mut self.rho_half, order, done);
        permute_in_place(&mut self.drho, order, done);
        permute_in_place(&mut self.dv, order, done);
        permute_in_place(&mut self.strain, order, done);
        permute_in_place(&mut self.u, order, done);
        permute_in_place(&mut self.u_half, order, done);
        permute_in_place(&mut self.du, order, done);
        permute_in_place(&mut self.leaked, order, done);
        permute_in_place(&mut self.h0, order, done);
        permute_in_place(&mut self.surface, order, done);
    }
}

/// `new[k] = old[order[k]]`, by following the permutation's cycles.
fn permute_in_place<V: Copy>(values: &mut [V], order: &[u32], done: &mut Vec<bool>) {
    done.clear();
    done.resize(values.len(), false);
    for start in 0..values.len() {
        if done[start] {
            continue;
        }
        let first = values[start];
        let mut k = start;
        loop {
            done[k] = true;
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
    use super::permute_in_place;

    #[test]
    fn permutes_by_cycles() {
        let mut v = vec![10, 11, 12, 13, 14];
        let order = [3, 0, 4, 1, 2];
        let mut done = Vec::new();
        permute_in_place(&mut v, &order, &mut done);
        assert_eq!(v, vec![13, 10, 14, 11, 12]);
    }
}
