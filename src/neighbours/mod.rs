//! Neighbour search: a cell grid built by counting sort, and per-particle neighbour
//! lists stored in fixed chunks (offsets + indices, CSR).
//!
//! The solver keeps Verlet lists ([`Neighbours::update`]): the grid is built with
//! every reach widened by a skin, and the candidates it lists are kept until some
//! particle may have crossed the skin (its displacement plus the growth of its reach
//! exceeds half of it); every step the lists are the kept candidates still within
//! reach. A particle whose reach alone outgrew the skin (a new surface particle's
//! doubled `h`) gets its candidates widened in place, without a build. The lists hold
//! the same pairs as a fresh build, in the order of the last build (widened
//! candidates after the others of their kind) except that a fluid particle's fluid
//! neighbours of its own smoothing length come first ([`ChunkNeighbours::same_h`]).
//!
//! Cells are one support radius of the smallest particles wide (`SUPPORT · h_min`, or
//! a third of the largest reach when smoothing lengths differ more than threefold),
//! and the stencil spans as many cells as the largest reach needs: the `3^D` cells
//! around a particle's own when every `h` is equal, `5^D` with the surface
//! treatment's doubled `h`, less the cells too far from the home cell for the
//! particles in them (each cell's largest `h` is kept). Particles `i` and `j` are
//! neighbours when `|x_ij| ≤ SUPPORT · h_ij`, `h_ij = (h_i + h_j)/2` (the source
//! paper's `|r_ij| ≤ h_i + h_j` for a support of `2h`). Boundary particles list only
//! fluid neighbours: no pass needs boundary–boundary pairs.
//!
//! The lists are built and read chunk by chunk ([`CHUNK`] particles each), and the
//! chunking is independent of the thread count, so every sum runs in the same order
//! on one thread or many: results are bitwise reproducible. Every loop over chunks
//! gives rayon one chunk per job (`with_max_len(1)`): by default it splits the range
//! into a few long pieces that cannot be stolen once begun, and since the boundary
//! chunks at the end cost a fraction of a fluid chunk, one of two threads did 56 % of
//! pass B and the other waited.
//!
//! [`Neighbours`] is the grid (`grid.rs`: cells, the build's gather) and the Verlet
//! state (`verlet.rs`: the candidates, the currency check and the filter that keeps
//! those within reach; `widen.rs`: the in-place widening), each reading the
//! particles through one [`SearchInput`].

mod grid;
mod periodicity;
#[cfg(test)]
mod tests;
mod verlet;
mod widen;

use crate::simd::Simd;
use crate::{Real, Vector};
use grid::{CandidateRuns, Grid};
pub use periodicity::Periodicity;
use rayon::prelude::*;
use verlet::Verlet;

/// Particles per chunk of the neighbour lists and of every parallel pass.
pub const CHUNK: usize = 128;

/// [`Neighbours::update`] widens the candidates of grown particles in place while at
/// most one particle in this many grew; more, and it builds the grid.
pub const WIDEN_AT_MOST: usize = 16;

/// Why the neighbour grid could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A periodic axis shorter than three cells would list some neighbours twice.
    #[error(
        "periodic axis {axis} is {length} m long, shorter than three support radii ({support} m each)"
    )]
    PeriodTooShort {
        /// The axis.
        axis: usize,
        /// Its period \[m\].
        length: f64,
        /// The support radius \[m\].
        support: f64,
    },
    /// Particles spread over far more cells than particles: one has flown away.
    #[error("particle {particle} at {position:?} lies far outside the rest of the particles")]
    Scattered {
        /// The particle farthest from the centroid.
        particle: usize,
        /// Its position \[m\].
        position: Vec<f64>,
    },
    /// A position is NaN or infinite.
    #[error("particle {particle} has a non-finite position {position:?}")]
    NonFinite {
        /// The particle.
        particle: usize,
        /// Its position.
        position: Vec<f64>,
    },
}

/// What the neighbour search reads: the particles, and the rule that makes two of
/// them neighbours (`|x_ij| ≤ support · h_ij`, minimum image on periodic axes).
#[derive(Clone, Copy, Debug)]
pub struct SearchInput<'a, T: Real, const D: usize> {
    /// Positions \[m\].
    pub x: &'a [Vector<T, D>],
    /// Smoothing lengths \[m\], one per position.
    pub h: &'a [T],
    /// Fluid particles come first, `0..n_fluid`; the others are boundary particles,
    /// which list only fluid neighbours.
    pub n_fluid: usize,
    /// The kernel's support radius in units of `h` (2 for the cubic spline).
    pub support: T,
    /// Periodic axes.
    pub periodic: &'a Periodicity<T, D>,
}

/// The neighbours of the particles of one chunk.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ChunkNeighbours {
    /// `start[k]..start[k + 1]` indexes `list` for the chunk's `k`-th particle.
    pub start: Vec<u32>,
    /// Neighbour indices.
    pub list: Vec<u32>,
    // Per particle, how many entries at the front of its list are fluid particles
    // of its own smoothing length (see `Self::same_h`; Verlet lists only, else
    // empty). Every list from a build puts a fluid particle's fluid neighbours first.
    same_h: Vec<u32>,
    // Scratch for the build and for the split, kept to reuse their allocations
    // (not part of the state a checkpoint keeps).
    #[serde(skip)]
    runs: CandidateRuns,
    #[serde(skip)]
    rest: Vec<u32>,
}

impl ChunkNeighbours {
    /// The neighbours of the chunk's `k`-th particle.
    #[inline(always)]
    pub fn of(&self, k: usize) -> &[u32] {
        &self.list[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// How many of the chunk's `k`-th particle's neighbours, at the front of its
    /// list, are fluid particles of its own smoothing length (the pairs the passes
    /// batch in vector lanes, taken there without a test per pair). The Verlet lists
    /// of [`Neighbours::update`] put those first, for fluid particles, and the
    /// others after them, each group in build order; lists built without a skin are
    /// not split and give 0, as do boundary particles. The split holds for the `h`
    /// of that update: the passes trust it, so they need the lists of the latest
    /// update for the `h` they read (the solver's always are).
    #[inline(always)]
    pub fn same_h(&self, k: usize) -> usize {
        self.same_h.get(k).map_or(0, |&n| n as usize)
    }

    /// The chunk's `k`-th particle's neighbours and [`Self::same_h`].
    #[inline(always)]
    pub fn split(&self, k: usize) -> (&[u32], usize) {
        (self.of(k), self.same_h(k))
    }
}

/// Cell grid and neighbour lists, reused from step to step without reallocating.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
pub struct Neighbours<T: Real, const D: usize> {
    grid: Grid<T, D>,
    verlet: Verlet<T, D>,
    /// Per-chunk neighbour lists.
    pub chunks: Vec<ChunkNeighbours>,
    /// Builds of the grid so far (by [`Self::rebuild`] or [`Self::update`]).
    pub builds: u64,
    /// Times [`Self::update`] widened the candidates of particles whose reach grew,
    /// instead of a build.
    pub widenings: u64,
    /// Whether the filter and the build may run their AVX2 copies ([`crate::simd`]).
    pub simd: Simd,
}

impl<T: Real, const D: usize> Neighbours<T, D> {
    /// Total number of (particle, neighbour) entries in the lists.
    pub fn pair_count(&self) -> usize {
        self.chunks.iter().map(|c| c.list.len()).sum()
    }

    /// Heap bytes held by the grid and the lists (capacities, not lengths).
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let lists: usize = self
            .chunks
            .iter()
            .map(|c| {
                let split = c.same_h.capacity() + c.rest.capacity();
                (c.start.capacity() + c.list.capacity() + split) * size_of::<u32>()
            })
            .sum();
        lists
            + self.chunks.capacity() * size_of::<ChunkNeighbours>()
            + self.grid.heap_bytes()
            + self.verlet.widening.heap_bytes()
    }

    /// Rebuilds the grid and the lists for `input`: every pair within reach, with no
    /// skin.
    ///
    /// # Errors
    /// [`GridError`] when a position is not finite, particles are scattered over far
    /// more cells than there are particles, or a periodic axis is too short.
    pub fn rebuild(&mut self, input: SearchInput<'_, T, D>) -> Result<(), GridError> {
        let h_range = smoothing_length_range(input.h);
        let built = self
            .grid
            .build(input, h_range, T::zero(), self.simd, &mut self.chunks);
        if built.is_ok() {
            self.builds += 1;
        }
        // Lists without a skin are current only for these positions.
        self.verlet.invalidate();
        built
    }

    /// Brings the lists up to date for `input`, the same lists as [`Self::rebuild`]
    /// gives (every pair with `|x_ij| ≤ support · h_ij`), through Verlet lists: the
    /// grid is built with every reach widened by a skin of `skin_factor` times the
    /// smallest support radius, and kept while no pair can have come from beyond the
    /// skin into the support (each particle's displacement since the build, plus the
    /// growth of its reach, at most half the skin). Between builds the lists are the
    /// kept candidates still within reach, in the order of the build. When only the
    /// reach of a few particles outgrew the skin (the surface treatment doubles a new
    /// surface particle's `h`), their candidates are widened in place instead
    /// ([`Self::widenings`]). Returns whether the grid was built.
    ///
    /// A skin factor of 0, or a periodic axis too short for the widened reach, builds
    /// the grid every call, as [`Self::rebuild`] does.
    ///
    /// # Errors
    /// As [`Self::rebuild`].
    pub fn update(
        &mut self,
        input: SearchInput<'_, T, D>,
        skin_factor: T,
    ) -> Result<bool, GridError> {
        if skin_factor <= T::zero() {
            return self.rebuild(input).map(|()| true);
        }
        let (current, h_range) = self.verlet.currency(input);
        let widened = !current && self.verlet.widen_grown(&self.grid, input);
        if widened {
            self.widenings += 1;
        }
        let build = !current && !widened;
        if build {
            let skin = skin_factor * input.support * h_range.0;
            let built =
                self.grid
                    .build(input, h_range, skin, self.simd, &mut self.verlet.candidates);
            match built {
                Ok(()) => self.builds += 1,
                Err(GridError::PeriodTooShort { .. }) => {
                    return self.rebuild(input).map(|()| true);
                }
                Err(e) => {
                    self.verlet.invalidate();
                    return Err(e);
                }
            }
            self.verlet.record_build(input, skin, h_range.1);
        }
        self.verlet
            .keep_within_reach(input, h_range, self.simd, &mut self.chunks);
        Ok(build)
    }

    /// The positions the Verlet candidates were built for, numbered by the build
    /// ([`Self::builds`]): what free-surface detection measures displacements from
    /// ([`crate::surface::Dilts2000::detect_since`]). `None` after
    /// [`Self::invalidate`], after [`Self::rebuild`] and before the first build.
    pub fn anchor(&self) -> Option<crate::surface::Anchor<'_, T, D>> {
        let x = &self.verlet.built_x;
        (!x.is_empty()).then_some(crate::surface::Anchor {
            x,
            build: self.builds,
        })
    }

    /// Forgets the Verlet lists, so the next [`Self::update`] builds the grid: for
    /// when the particles have been renumbered.
    pub fn invalidate(&mut self) {
        self.verlet.invalidate();
    }

    /// Whether the Verlet lists of the latest [`Self::update`] still hold every pair
    /// within reach for `input`: each particle's slack (its displacement since the
    /// build, minimum image, plus half a support times the growth of its `h`) is at
    /// most half the skin, less a 5 % margin for rounding.
    pub fn is_current(&self, input: SearchInput<'_, T, D>) -> bool {
        self.verlet.currency(input).0
    }

    /// Whether the next [`Self::update`] for these positions builds the grid whatever
    /// the smoothing lengths do: there are no Verlet lists for these particles, or
    /// some particle moved more than [`Self::is_current`]'s limit since the build
    /// (neither keeping nor widening the candidates then covers its new neighbours).
    /// False where only grown smoothing lengths made the lists stale: a widening may
    /// serve.
    pub fn must_build(
        &self,
        x: &[Vector<T, D>],
        n_fluid: usize,
        periodic: &Periodicity<T, D>,
    ) -> bool {
        self.verlet.must_build(x, n_fluid, periodic)
    }

    /// The order that sorts fluid particles by cell and, after them, boundary
    /// particles by cell: `order[k]` is the particle to put at index `k`. Valid after
    /// [`Self::rebuild`] for the same positions.
    pub fn cell_order(&self, n_fluid: usize, order: &mut Vec<u32>) {
        self.grid.cell_order(n_fluid, order);
    }
}

/// The smallest and the largest smoothing length (both 0 for no particles). NaN
/// entries are skipped, as `max` and `min` skip them. In parallel, chunk by chunk:
/// a serial sweep here left the other threads idle long enough to fall asleep.
/// Minima and maxima are exact in any order.
fn smoothing_length_range<T: Real>(h: &[T]) -> (T, T) {
    let none = (T::MAX, T::zero());
    let (lo, hi) = h
        .par_chunks(CHUNK)
        .map(|hs| hs.iter().fold(none, |r, &b| merge_ranges(r, (b, b))))
        .reduce(|| none, merge_ranges);
    (lo.min(hi), hi)
}

/// The range spanning two ranges `(min, max)`.
#[inline(always)]
fn merge_ranges<T: Real>((lo, hi): (T, T), (lo2, hi2): (T, T)) -> (T, T) {
    (lo.min(lo2), hi.max(hi2))
}

/// Reorders `list` so that the entries for which `front` holds come first and the
/// others after them, each group in its order; returns the size of the first.
/// `rest` is scratch. Branch-free, as the grid's `keep_near` is: each entry is
/// written to both places and only one cursor advances.
#[inline(always)]
fn split_in_place(list: &mut [u32], rest: &mut Vec<u32>, front: impl Fn(u32) -> bool) -> usize {
    if rest.len() < list.len() {
        rest.resize(list.len(), 0);
    }
    let (mut first, mut others) = (0, 0);
    for k in 0..list.len() {
        // The front cursor never passes `k`, so entry `k` is read before it can be
        // overwritten.
        let j = list[k];
        let at_front = front(j);
        list[first] = j;
        first += usize::from(at_front);
        rest[others] = j;
        others += usize::from(!at_front);
    }
    for (slot, &j) in list[first..].iter_mut().zip(&rest[..others]) {
        *slot = j;
    }
    first
}
