//! Widening in place: the candidates of particles whose reach outgrew the skin (the
//! surface treatment's enlarged `h`), brought up to date without a build.

use super::grid::Grid;
use super::verlet::Verlet;
use super::{ChunkNeighbours, SearchInput, CHUNK, WIDEN_AT_MOST};
use crate::Real;

/// Scratch for the widening, kept to reuse its allocations.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(super) struct Widening {
    // The grown particles.
    grown: Vec<u32>,
    // The pairs to add, each both ways.
    added: Vec<(u32, u32)>,
    // A stamp per particle, marking those already listed for the current grown one.
    listed: Vec<u32>,
    stamp: u32,
    // A chunk's new candidates.
    widened: ChunkNeighbours,
}

impl Widening {
    /// Heap bytes held by the scratch (capacities, not lengths).
    pub(super) fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        (self.grown.capacity() + self.listed.capacity()) * size_of::<u32>()
            + self.added.capacity() * size_of::<(u32, u32)>()
            + (self.widened.start.capacity() + self.widened.list.capacity()) * size_of::<u32>()
    }
}

impl<T: Real, const D: usize> Verlet<T, D> {
    /// Brings the candidates up to date for `input` without a build when they
    /// stopped being current only because some particles' reach grew (the surface
    /// treatment's enlarged `h`) while every particle moved at most half the skin
    /// ([`Self::move_limit`]): each grown particle gets, for its new `h`, the
    /// candidates a build of `grid` at the build's positions would list, and is added
    /// to theirs. Returns false, with nothing changed, where a build is needed
    /// instead: a particle moved too far, more than one particle in
    /// [`WIDEN_AT_MOST`] grew, or the grid's stencil is too short for the new reach.
    pub(super) fn widen_grown(&mut self, grid: &Grid<T, D>, input: SearchInput<'_, T, D>) -> bool {
        let SearchInput {
            x,
            h,
            n_fluid,
            support,
            periodic,
        } = input;
        if !self.built_for(x, n_fluid) {
            return false;
        }
        let n = x.len();
        let half_support = support * T::lit(0.5);
        let limit = self.move_limit();
        let most = n / WIDEN_AT_MOST;
        let mut grown = std::mem::take(&mut self.widening.grown);
        grown.clear();
        let mut h_max = self.built_h_max;
        let mut possible = true;
        for (i, (x_i, built_x_i)) in x.iter().zip(&self.built_x).enumerate() {
            let moved = periodic.separation(x_i, built_x_i).norm();
            let growth = half_support * (h[i] - self.built_h[i]).max(T::zero());
            if moved + growth <= limit {
                continue;
            }
            // A displacement that is not finite fails here too, so the build reports it.
            if !moved.finite() || moved > limit || grown.len() >= most {
                possible = false;
                break;
            }
            grown.push(i as u32);
            h_max = h_max.max(h[i]);
        }
        let reach = support * h_max + self.skin;
        possible &= grid.stencil_covers(reach);
        if possible {
            self.widen_candidates(grid, &grown, input);
            self.built_h_max = h_max;
        }
        self.widening.grown = grown;
        possible
    }

    /// [`Self::widen_grown`]'s work for the particles `grown`, one after the other:
    /// the new `h` goes into `built_h`, and every particle of the stencil around the
    /// build's cell that is within `support · h_ij + skin` (build positions and
    /// smoothing lengths) and not yet a candidate is added, both ways. The additions
    /// keep the build's layout: a fluid particle's fluid candidates first.
    fn widen_candidates(&mut self, grid: &Grid<T, D>, grown: &[u32], input: SearchInput<'_, T, D>) {
        let SearchInput {
            h,
            n_fluid,
            support,
            periodic,
            ..
        } = input;
        let half_support = support * T::lit(0.5);
        let mut added = std::mem::take(&mut self.widening.added);
        let mut listed = std::mem::take(&mut self.widening.listed);
        added.clear();
        listed.resize(h.len(), 0);
        for &g in grown {
            let g = g as usize;
            self.built_h[g] = h[g];
            let scratch = &mut self.widening;
            scratch.stamp = scratch.stamp.wrapping_add(1);
            if scratch.stamp == 0 {
                listed.fill(0);
                scratch.stamp = 1;
            }
            let stamp = scratch.stamp;
            for &j in self.candidates[g / CHUNK].of(g % CHUNK) {
                listed[j as usize] = stamp;
            }
            for &(a, b) in &added {
                if a as usize == g {
                    listed[b as usize] = stamp;
                }
            }
            let (x_g, h_g) = (self.built_x[g], self.built_h[g]);
            let boundary_g = g >= n_fluid;
            grid.for_each_stencil_cell(&x_g, periodic, |ids, xs| {
                for (&j, x_j) in ids.iter().zip(xs) {
                    let ju = j as usize;
                    if ju == g || (boundary_g && ju >= n_fluid) || listed[ju] == stamp {
                        continue;
                    }
                    let reach = half_support * (h_g + self.built_h[ju]) + self.skin;
                    if periodic.separation(&x_g, x_j).norm_squared() <= reach * reach {
                        added.push((g as u32, j));
                        added.push((j, g as u32));
                    }
                }
            });
        }
        // Each particle's additions in index order, chunk by chunk.
        added.sort_unstable();
        let mut at = 0;
        while at < added.len() {
            let c = added[at].0 as usize / CHUNK;
            let end = at + added[at..].partition_point(|&(a, _)| a as usize / CHUNK == c);
            self.widen_chunk(c, &added[at..end], n_fluid);
            at = end;
        }
        self.widening.added = added;
        self.widening.listed = listed;
    }

    /// Rewrites chunk `c`'s candidates with `additions` (owner, candidate), sorted by
    /// owner: each owner's fluid additions after its fluid candidates, its boundary
    /// additions at the end.
    fn widen_chunk(&mut self, c: usize, additions: &[(u32, u32)], n_fluid: usize) {
        let out = &mut self.widening.widened;
        let cand = &mut self.candidates[c];
        out.start.clear();
        out.list.clear();
        out.start.push(0);
        let fluid = |j: u32| (j as usize) < n_fluid;
        let mut next = 0;
        for k in 0..cand.start.len() - 1 {
            let i = (c * CHUNK + k) as u32;
            let old = cand.of(k);
            let first = next;
            while next < additions.len() && additions[next].0 == i {
                next += 1;
            }
            let new = &additions[first..next];
            let fluid_end = old.partition_point(|&j| fluid(j));
            out.list.extend_from_slice(&old[..fluid_end]);
            out.list
                .extend(new.iter().map(|&(_, j)| j).filter(|&j| fluid(j)));
            out.list.extend_from_slice(&old[fluid_end..]);
            out.list
                .extend(new.iter().map(|&(_, j)| j).filter(|&j| !fluid(j)));
            out.start.push(out.list.len() as u32);
        }
        cand.start.clear();
        cand.start.extend_from_slice(&out.start);
        cand.list.clear();
        cand.list.extend_from_slice(&out.list);
    }
}
