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

use crate::simd::Simd;
use crate::{Real, Vector};
use multiversion::multiversion;
use rayon::prelude::*;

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

/// Periodic axes: `Some((lo, hi))` wraps axis `k` onto `[lo, hi)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodicity<T: Real, const D: usize> {
    /// The period interval of each axis, or `None` for an open axis.
    pub axes: [Option<(T, T)>; D],
}

impl<T: Real, const D: usize> Default for Periodicity<T, D> {
    fn default() -> Self {
        Self { axes: [None; D] }
    }
}

impl<T: Real, const D: usize> Periodicity<T, D> {
    /// `true` when any axis is periodic.
    pub fn any(&self) -> bool {
        self.axes.iter().any(Option::is_some)
    }

    /// `x_i − x_j` with the minimum-image convention on periodic axes.
    #[inline(always)]
    pub fn separation(&self, x_i: &Vector<T, D>, x_j: &Vector<T, D>) -> Vector<T, D> {
        self.minimum_image(x_i - x_j)
    }

    /// The minimum image of `d = x_i − x_j`, the difference of two positions in the
    /// periodic intervals, which is what [`Self::separation`] returns: on each
    /// periodic axis, `d` less or plus one period when it is more than half a period.
    #[inline(always)]
    pub fn minimum_image(&self, mut d: Vector<T, D>) -> Vector<T, D> {
        for (k, axis) in self.axes.iter().enumerate() {
            if let Some((lo, hi)) = axis {
                let period = *hi - *lo;
                let half = period * T::lit(0.5);
                if d[k] > half {
                    d[k] -= period;
                } else if d[k] < -half {
                    d[k] += period;
                }
            }
        }
        d
    }

    /// Wraps a position into the periodic intervals.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vector<T, D>) {
        for (k, axis) in self.axes.iter().enumerate() {
            if let Some((lo, hi)) = axis {
                let period = *hi - *lo;
                if x[k] >= *hi {
                    x[k] -= period;
                } else if x[k] < *lo {
                    x[k] += period;
                }
            }
        }
    }
}

/// The neighbours of the particles of one chunk.
#[derive(Clone, Debug, Default)]
pub struct ChunkNeighbours {
    /// `start[k]..start[k + 1]` indexes `list` for the chunk's `k`-th particle.
    pub start: Vec<u32>,
    /// Neighbour indices.
    pub list: Vec<u32>,
    // Per particle, how many entries at the front of its list are fluid particles
    // of its own smoothing length (see `Self::same_h`; Verlet lists only, else
    // empty). Every list from a build puts a fluid particle's fluid neighbours first.
    same_h: Vec<u32>,
    // Scratch for the build and for the split, kept to reuse their allocations.
    runs: CandidateRuns,
    rest: Vec<u32>,
}

/// The candidate runs of `sorted` for the particles of one cell.
#[derive(Clone, Debug, Default)]
struct CandidateRuns {
    home: Option<usize>,
    runs: Vec<(u32, u32)>,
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
#[derive(Clone, Debug, Default)]
pub struct Neighbours<T: Real, const D: usize> {
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    // Positions and smoothing lengths in `sorted` order, so that the candidates of a
    // stencil row are read from contiguous memory.
    sorted_x: Vec<Vector<T, D>>,
    sorted_h: Vec<T>,
    // Every particle has the same smoothing length (the usual case): the reach of
    // every pair is one constant.
    uniform_h: Option<T>,
    // The largest smoothing length, overall and in each cell (the latter only when
    // they differ), for pruning the stencil.
    h_max: T,
    cell_hmax: Vec<T>,
    cell_of: Vec<u32>,
    // How many cells each way the stencil spans along each axis.
    reach_cells: Vec<usize>,
    dims: Vec<usize>,
    origin: Vec<T>,
    width: Vec<T>,
    /// Per-chunk neighbour lists.
    pub chunks: Vec<ChunkNeighbours>,
    // Verlet lists: the candidates within `reach + skin` at the latest build, and the
    // positions and smoothing lengths they were built for.
    candidates: Vec<ChunkNeighbours>,
    built_x: Vec<Vector<T, D>>,
    built_h: Vec<T>,
    built_n_fluid: usize,
    skin: T,
    // The largest of `built_h`, which the grid's stencil must reach for.
    built_h_max: T,
    // Scratch for `widen_candidates`: the grown particles, the pairs to add (each
    // both ways), a stamp per particle marking the listed ones, and a chunk's new
    // candidates.
    grown: Vec<u32>,
    added: Vec<(u32, u32)>,
    listed: Vec<u32>,
    stamp: u32,
    widened: ChunkNeighbours,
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
            + (self.cell_start.capacity() + self.sorted.capacity() + self.cell_of.capacity())
                * size_of::<u32>()
            + self.sorted_x.capacity() * size_of::<Vector<T, D>>()
            + (self.sorted_h.capacity() + self.cell_hmax.capacity()) * size_of::<T>()
            + self.reach_cells.capacity() * size_of::<usize>()
            + (self.grown.capacity() + self.listed.capacity()) * size_of::<u32>()
            + self.added.capacity() * size_of::<(u32, u32)>()
            + (self.widened.start.capacity() + self.widened.list.capacity()) * size_of::<u32>()
    }

    /// Rebuilds the grid and the lists for positions `x`, smoothing lengths `h`,
    /// support factor `support` (in units of h), with particles `n_fluid..` treated
    /// as boundary particles.
    ///
    /// # Errors
    /// [`GridError`] when a position is not finite, particles are scattered over far
    /// more cells than there are particles, or a periodic axis is too short.
    pub fn rebuild(
        &mut self,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
    ) -> Result<(), GridError> {
        let mut chunks = std::mem::take(&mut self.chunks);
        let h_range = smoothing_length_range(h);
        let built = self.build(
            x,
            h,
            h_range,
            n_fluid,
            support,
            T::zero(),
            periodic,
            &mut chunks,
        );
        self.chunks = chunks;
        // Lists without a skin are current only for these positions.
        self.built_x.clear();
        built
    }

    /// Brings the lists up to date for `x` and `h`, the same lists as
    /// [`Self::rebuild`] gives (every pair with `|x_ij| ≤ support · h_ij`), through
    /// Verlet lists: the grid is built with every reach widened by a skin of
    /// `skin_factor` times the smallest support radius, and kept while no pair can
    /// have come from beyond the skin into the support (each particle's displacement
    /// since the build, plus the growth of its reach, at most half the skin). Between
    /// builds the lists are the kept candidates still within reach, in the order of
    /// the build. When only the reach of a few particles outgrew the skin (the surface
    /// treatment doubles a new surface particle's `h`), their candidates are widened
    /// in place instead ([`Self::widenings`]). Returns whether the grid was built.
    ///
    /// A skin factor of 0, or a periodic axis too short for the widened reach, builds
    /// the grid every call, as [`Self::rebuild`] does.
    ///
    /// # Errors
    /// As [`Self::rebuild`].
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        skin_factor: T,
        periodic: &Periodicity<T, D>,
    ) -> Result<bool, GridError> {
        if skin_factor <= T::zero() {
            return self
                .rebuild(x, h, n_fluid, support, periodic)
                .map(|()| true);
        }
        let (current, h_range) = self.currency(x, h, n_fluid, support, periodic);
        let widened = !current && self.widen_grown(x, h, n_fluid, support, periodic);
        let build = !current && !widened;
        if build {
            let skin = skin_factor * support * h_range.0;
            let mut candidates = std::mem::take(&mut self.candidates);
            let built = self.build(
                x,
                h,
                h_range,
                n_fluid,
                support,
                skin,
                periodic,
                &mut candidates,
            );
            self.candidates = candidates;
            match built {
                Ok(()) => {}
                Err(GridError::PeriodTooShort { .. }) => {
                    return self
                        .rebuild(x, h, n_fluid, support, periodic)
                        .map(|()| true);
                }
                Err(e) => {
                    self.built_x.clear();
                    return Err(e);
                }
            }
            self.skin = skin;
            self.built_n_fluid = n_fluid;
            self.built_x.clear();
            self.built_x.par_extend(x.par_iter().copied());
            self.built_h.clear();
            self.built_h.par_extend(h.par_iter().copied());
            self.built_h_max = h_range.1;
        }
        self.keep_within_reach(x, h, h_range, n_fluid, support, periodic);
        Ok(build)
    }

    /// Brings the candidates up to date without a build when they stopped being
    /// current only because some particles' reach grew (the surface treatment's
    /// enlarged `h`) while every particle moved at most half the skin
    /// ([`Self::is_current`]'s limit): each grown particle gets, for its new `h`,
    /// the candidates a build at the build's positions would list, and is added to
    /// theirs. Returns false, with nothing changed, where a build is needed instead:
    /// a particle moved too far, more than one particle in [`WIDEN_AT_MOST`] grew, or
    /// the grid's stencil is too short for the new reach.
    fn widen_grown(
        &mut self,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
    ) -> bool {
        if !self.built_for(x, n_fluid) {
            return false;
        }
        let n = x.len();
        let half_support = support * T::lit(0.5);
        let limit = self.move_limit();
        let most = n / WIDEN_AT_MOST;
        let mut grown = std::mem::take(&mut self.grown);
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
        // The build's stencil spans `reach_cells[k]` cells of `width[k]` each way.
        let reach = support * h_max + self.skin;
        possible &= (0..D).all(|k| reach <= T::count(self.reach_cells[k]) * self.width[k]);
        if possible {
            self.widen_candidates(&grown, h, n_fluid, half_support, periodic);
            self.built_h_max = h_max;
            self.widenings += 1;
        }
        self.grown = grown;
        possible
    }

    /// [`Self::widen_grown`]'s work for the particles `grown`, one after the other:
    /// the new `h` goes into `built_h`, and every particle of the stencil around the
    /// build's cell that is within `support · h_ij + skin` (build positions and
    /// smoothing lengths) and not yet a candidate is added, both ways. The additions
    /// keep the build's layout: a fluid particle's fluid candidates first.
    fn widen_candidates(
        &mut self,
        grown: &[u32],
        h: &[T],
        n_fluid: usize,
        half_support: T,
        periodic: &Periodicity<T, D>,
    ) {
        let mut added = std::mem::take(&mut self.added);
        let mut listed = std::mem::take(&mut self.listed);
        added.clear();
        listed.resize(h.len(), 0);
        for &g in grown {
            let g = g as usize;
            self.built_h[g] = h[g];
            self.stamp = self.stamp.wrapping_add(1);
            if self.stamp == 0 {
                listed.fill(0);
                self.stamp = 1;
            }
            let stamp = self.stamp;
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
            let home = self.cell_coords(&x_g);
            self.for_each_stencil_cell(&home, periodic, |cell| {
                let run = self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize;
                for (&j, x_j) in self.sorted[run.clone()].iter().zip(&self.sorted_x[run]) {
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
        self.added = added;
        self.listed = listed;
    }

    /// Rewrites chunk `c`'s candidates with `additions` (owner, candidate), sorted by
    /// owner: each owner's fluid additions after its fluid candidates, its boundary
    /// additions at the end.
    fn widen_chunk(&mut self, c: usize, additions: &[(u32, u32)], n_fluid: usize) {
        let out = &mut self.widened;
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

    /// Calls `visit` with every cell of the full stencil around the cell at `home`
    /// (`reach_cells[k]` each way along axis `k`, wrapped on periodic axes), each once.
    fn for_each_stencil_cell(
        &self,
        home: &[usize; D],
        periodic: &Periodicity<T, D>,
        mut visit: impl FnMut(usize),
    ) {
        let mut offset = [0i64; D];
        for (o, &r) in offset.iter_mut().zip(&self.reach_cells) {
            *o = -(r as i64);
        }
        loop {
            let mut c = [0usize; D];
            let mut in_grid = true;
            for k in 0..D {
                let Some(ck) = self.offset_coord(k, home[k], offset[k], periodic) else {
                    in_grid = false;
                    break;
                };
                c[k] = ck;
            }
            if in_grid {
                visit(self.linear(&c));
            }
            if !self.next_offset(&mut offset, 0..D) {
                return;
            }
        }
    }

    /// The cell coordinate `offset` cells from `home` along axis `k`: wrapped on a
    /// periodic axis, `None` beyond either end of an open one.
    #[inline(always)]
    fn offset_coord(
        &self,
        k: usize,
        home: usize,
        offset: i64,
        periodic: &Periodicity<T, D>,
    ) -> Option<usize> {
        let n_k = self.dims[k] as i64;
        let c = home as i64 + offset;
        if periodic.axes[k].is_some() {
            Some(c.rem_euclid(n_k) as usize)
        } else {
            (0..n_k).contains(&c).then_some(c as usize)
        }
    }

    /// Advances `offset` to the next stencil offset, counting along `axes` (the first
    /// fastest), each within `±reach_cells`; false once every offset has been visited.
    #[inline(always)]
    fn next_offset(&self, offset: &mut [i64; D], axes: impl Iterator<Item = usize>) -> bool {
        for k in axes {
            let r = self.reach_cells[k] as i64;
            if offset[k] < r {
                offset[k] += 1;
                return true;
            }
            offset[k] = -r;
        }
        false
    }

    /// Forgets the Verlet lists, so the next [`Self::update`] builds the grid: for
    /// when the particles have been renumbered.
    pub fn invalidate(&mut self) {
        self.built_x.clear();
    }

    /// Whether the Verlet lists of the latest [`Self::update`] still hold every pair
    /// within reach for `x` and `h`: each particle's slack (its displacement since the
    /// build, minimum image, plus half a support times the growth of its `h`) is at
    /// most half the skin, less a 5 % margin for rounding.
    pub fn is_current(
        &self,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
    ) -> bool {
        self.currency(x, h, n_fluid, support, periodic).0
    }

    /// [`Self::is_current`] and [`smoothing_length_range`] of `h`, from one parallel
    /// sweep (two would leave the threads idle in between, long enough to sleep).
    fn currency(
        &self,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
    ) -> (bool, (T, T)) {
        if !self.built_for(x, n_fluid) {
            return (false, smoothing_length_range(h));
        }
        let half_support = support * T::lit(0.5);
        let limit = self.move_limit();
        let (built_x, built_h) = (&self.built_x, &self.built_h);
        let none = (true, (T::MAX, T::zero()));
        // A NaN slack fails the comparison, so a non-finite position forces a build
        // (which reports it). Minima and maxima are exact in any order.
        let (current, (h_lo, h_hi)) = x
            .par_chunks(CHUNK)
            .zip(h.par_chunks(CHUNK))
            .zip(built_x.par_chunks(CHUNK).zip(built_h.par_chunks(CHUNK)))
            .map(|((xs, hs), (bxs, bhs))| {
                let (mut current, mut range) = none;
                for ((xi, &hi), (bxi, &bhi)) in xs.iter().zip(hs).zip(bxs.iter().zip(bhs)) {
                    let moved = periodic.separation(xi, bxi).norm();
                    let grown = half_support * (hi - bhi).max(T::zero());
                    current &= moved + grown <= limit;
                    range = merge_ranges(range, (hi, hi));
                }
                (current, range)
            })
            .reduce(|| none, |(a, ra), (b, rb)| (a && b, merge_ranges(ra, rb)));
        (current, (h_lo.min(h_hi), h_hi))
    }

    /// Whether the lists come from a build of these particles: the same count, fluid
    /// and all, and not empty (only a successful Verlet build sets `built_x`).
    fn built_for(&self, x: &[Vector<T, D>], n_fluid: usize) -> bool {
        !x.is_empty() && self.built_x.len() == x.len() && self.built_n_fluid == n_fluid
    }

    /// How far a particle may move from its position at the build, its reach growth
    /// included, before the lists may miss a neighbour: 0.95 of half the skin (two
    /// particles closing in from both sides use up the whole skin; 5 % is left for
    /// round-off).
    fn move_limit(&self) -> T {
        self.skin * T::lit(0.5 * 0.95)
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
        if !self.built_for(x, n_fluid) {
            return true;
        }
        let limit = self.move_limit();
        // A NaN displacement fails `<=`, so a non-finite position counts as moved.
        !x.par_chunks(CHUNK)
            .zip(self.built_x.par_chunks(CHUNK))
            .all(|(xs, bxs)| {
                xs.iter()
                    .zip(bxs)
                    .all(|(xi, bxi)| periodic.separation(xi, bxi).norm() <= limit)
            })
    }

    /// The lists from the candidates: each kept candidate within reach for `x`, `h`
    /// (whose [`smoothing_length_range`] is `h_min`, `h_max`), split as
    /// [`ChunkNeighbours::same_h`] says.
    fn keep_within_reach(
        &mut self,
        x: &[Vector<T, D>],
        h: &[T],
        (h_min, h_max): (T, T),
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
    ) {
        let half_support = support * T::lit(0.5);
        let n = x.len();
        let (x, h) = (&x[..n], &h[..n]);
        let fields = (x, h, n_fluid, h_min == h_max);
        let wide = self.simd.allows_wide();
        self.chunks
            .resize_with(self.candidates.len(), ChunkNeighbours::default);
        self.chunks
            .par_iter_mut()
            .zip(self.candidates.par_iter())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, (out, cand))| {
                if wide {
                    keep_chunk_wide(c, out, cand, fields, half_support, periodic);
                } else {
                    keep_chunk(c, out, cand, fields, half_support, periodic);
                }
            });
    }

    /// Builds the grid and writes into `lists` every pair within
    /// `support · h_ij + skin`; `h_range` is [`smoothing_length_range`] of `h`.
    #[allow(clippy::too_many_arguments)]
    fn build(
        &mut self,
        x: &[Vector<T, D>],
        h: &[T],
        (h_min, h_max): (T, T),
        n_fluid: usize,
        support: T,
        skin: T,
        periodic: &Periodicity<T, D>,
        lists: &mut Vec<ChunkNeighbours>,
    ) -> Result<(), GridError> {
        let n = x.len();
        self.uniform_h = (h_min == h_max).then_some(h_max);
        self.h_max = h_max;
        // Cells sized for the smallest particles (at most three of them per reach of
        // the largest), so that a few enlarged particles do not coarsen the grid.
        let cell = (support * h_min + skin).max((support * h_max + skin) / T::lit(3.0));
        self.layout(x, cell, support * h_max + skin, periodic)?;
        self.sort_into_cells(x, h);
        self.builds += 1;

        let n_chunks = n.div_ceil(CHUNK);
        lists.resize_with(n_chunks, ChunkNeighbours::default);
        let grid = &*self;
        let wide = self.simd.allows_wide();
        let reach = (support, skin, periodic);
        lists
            .par_iter_mut()
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, out)| {
                if wide {
                    build_chunk_wide(grid, c, out, x, h, n_fluid, reach);
                } else {
                    build_chunk(grid, c, out, x, h, n_fluid, reach);
                }
            });
        Ok(())
    }

    /// Sizes the grid: cells of width `cell` (or a little more, on a periodic axis)
    /// and a stencil that covers `reach`, the longest reach of any pair.
    fn layout(
        &mut self,
        x: &[Vector<T, D>],
        cell: T,
        reach: T,
        periodic: &Periodicity<T, D>,
    ) -> Result<(), GridError> {
        if let Some(i) = x
            .par_iter()
            .position_first(|xi| !xi.iter().all(|c| c.finite()))
        {
            return Err(GridError::NonFinite {
                particle: i,
                position: x[i].iter().map(|c| c.to_f64()).collect(),
            });
        }
        let big = T::MAX;
        // Minima and maxima are exact in any order, so the reduction is reproducible.
        let (lo, hi) = x
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut lo = [big; D];
                let mut hi = [-big; D];
                for xi in chunk {
                    for k in 0..D {
                        lo[k] = lo[k].min(xi[k]);
                        hi[k] = hi[k].max(xi[k]);
                    }
                }
                (lo, hi)
            })
            .reduce(
                || ([big; D], [-big; D]),
                |(mut lo, mut hi), (lo2, hi2)| {
                    for k in 0..D {
                        lo[k] = lo[k].min(lo2[k]);
                        hi[k] = hi[k].max(hi2[k]);
                    }
                    (lo, hi)
                },
            );
        self.dims.clear();
        self.origin.clear();
        self.width.clear();
        self.reach_cells.clear();
        let cells_per_reach = |width: T| ((reach / width).to_f64().ceil() as usize).max(1);
        let mut total: f64 = 1.0;
        for k in 0..D {
            if let Some((plo, phi)) = periodic.axes[k] {
                let length = phi - plo;
                let mut n_cells = (length / cell).floor().to_f64() as usize;
                let mut width = length / T::count(n_cells.max(1));
                // The stencil must not wrap onto itself: with too few small cells,
                // fall back to cells one reach wide.
                if n_cells < 2 * cells_per_reach(width) + 1 {
                    n_cells = (length / reach).floor().to_f64() as usize;
                    width = length / T::count(n_cells.max(1));
                }
                if n_cells < 3 {
                    return Err(GridError::PeriodTooShort {
                        axis: k,
                        length: length.to_f64(),
                        support: reach.to_f64(),
                    });
                }
                self.dims.push(n_cells);
                self.origin.push(plo);
                self.width.push(width);
                self.reach_cells.push(cells_per_reach(width));
            } else {
                let n_cells = ((hi[k] - lo[k]) / cell).floor().to_f64() + 1.0;
                self.dims.push(n_cells as usize);
                self.origin.push(lo[k]);
                self.width.push(cell);
                self.reach_cells.push(cells_per_reach(cell));
            }
            total *= self.dims[k] as f64;
        }
        let limit = 64.0 * x.len() as f64 + 1.0e6;
        if total > limit {
            return Err(scattered(x));
        }
        Ok(())
    }

    #[inline(always)]
    fn cell_coords(&self, x: &Vector<T, D>) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            // Truncation is the floor here: negative values are clamped to 0 anyway.
            let f = ((x[k] - self.origin[k]) / self.width[k]).to_f64();
            c[k] = (f.max(0.0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn linear(&self, c: &[usize; D]) -> usize {
        let mut idx = 0;
        for k in (0..D).rev() {
            idx = idx * self.dims[k] + c[k];
        }
        idx
    }

    fn sort_into_cells(&mut self, x: &[Vector<T, D>], h: &[T]) {
        let n_cells: usize = self.dims.iter().product();
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.resize(x.len(), 0);
        let grid = &*self;
        cell_of
            .par_chunks_mut(CHUNK)
            .zip(x.par_chunks(CHUNK))
            .for_each(|(cells, xs)| {
                for (c, xi) in cells.iter_mut().zip(xs) {
                    *c = grid.linear(&grid.cell_coords(xi)) as u32;
                }
            });
        self.cell_of = cell_of;
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(x.len(), 0);
        // A running cursor per cell, kept in `cell_start` shifted by one and restored
        // afterwards, so the sort needs no extra buffer and stays stable.
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cell_start[c as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        for c in (1..=n_cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        // The gathers run in parallel (into the vectors' own capacity): each is as
        // long as a pass, and the other threads would otherwise fall asleep.
        self.sorted_x.clear();
        self.sorted_x
            .par_extend(self.sorted.par_iter().map(|&i| x[i as usize]));
        self.sorted_h.clear();
        self.cell_hmax.clear();
        if self.uniform_h.is_none() {
            self.sorted_h
                .par_extend(self.sorted.par_iter().map(|&i| h[i as usize]));
            let (starts, hs) = (&self.cell_start, &self.sorted_h);
            self.cell_hmax.extend(starts.windows(2).map(|w| {
                hs[w[0] as usize..w[1] as usize]
                    .iter()
                    .fold(T::zero(), |a, &b| a.max(b))
            }));
        }
    }

    /// The runs of `sorted` that hold the candidates for particles in the cell at
    /// `home` (grid coordinates), written to `runs`.
    ///
    /// The stencil spans `reach_cells[k]` cells each way along axis `k` (1 when every
    /// particle has the same smoothing length). With enlarged particles a cell is left
    /// out when the gap between its box and the home cell's is at least the reach of
    /// the largest particles of the two: the cells stay sized for the base `h`, and
    /// only cells near an enlarged particle widen the stencil. Cells are numbered with
    /// axis 0 fastest, so on an open axis 0 the kept cells of a stencil row are one
    /// contiguous run.
    fn candidate_runs(
        &self,
        home: &[usize; D],
        support: T,
        skin: T,
        periodic: &Periodicity<T, D>,
        runs: &mut Vec<(u32, u32)>,
    ) {
        runs.clear();
        let half_support = support * T::lit(0.5);
        let home_linear = self.linear(home);
        let reach_to = |cell: usize| match self.uniform_h {
            Some(h) => half_support * (h + h) + skin,
            None => half_support * (self.cell_hmax[home_linear] + self.cell_hmax[cell]) + skin,
        };
        // The gap between the home cell's box and that of the cell `o` steps away
        // along axis `k`; a particle's cell holds `floor((x − origin)/width)`, so the
        // distance from any of its points to that box exceeds it.
        let gap = |k: usize, o: i64| {
            T::count(o.unsigned_abs().saturating_sub(1) as usize) * self.width[k]
        };
        let widest = match self.uniform_h {
            Some(h) => half_support * (h + h) + skin,
            None => half_support * (self.cell_hmax[home_linear] + self.h_max) + skin,
        };
        let wrap_x = periodic.axes[0].is_some();
        let n0 = self.dims[0] as i64;
        let r0 = self.reach_cells[0] as i64;
        let mut offset = [0i64; D];
        for (o, &r) in offset.iter_mut().zip(&self.reach_cells).skip(1) {
            *o = -(r as i64);
        }
        // Rows: the offsets along axes 1.., the last fastest, each standing for the
        // line of cells along axis 0 through it.
        loop {
            let mut c = [0usize; D];
            let mut in_grid = true;
            let mut across = T::zero();
            for k in 1..D {
                let Some(ck) = self.offset_coord(k, home[k], offset[k], periodic) else {
                    in_grid = false;
                    break;
                };
                c[k] = ck;
                let g = gap(k, offset[k]);
                across += g * g;
            }
            if in_grid && across < widest * widest {
                let cx = home[0] as i64;
                let mut row: Option<(usize, usize)> = None;
                for o in -r0..=r0 {
                    let c0 = cx + o;
                    c[0] = if wrap_x {
                        c0.rem_euclid(n0) as usize
                    } else if c0 < 0 || c0 >= n0 {
                        continue;
                    } else {
                        c0 as usize
                    };
                    let cell = self.linear(&c);
                    let g = gap(0, o);
                    let reach = reach_to(cell);
                    if across + g * g >= reach * reach {
                        continue;
                    }
                    if wrap_x {
                        runs.push((self.cell_start[cell], self.cell_start[cell + 1]));
                    } else {
                        row = Some(row.map_or((cell, cell), |(first, _)| (first, cell)));
                    }
                }
                if let Some((first, last)) = row {
                    runs.push((self.cell_start[first], self.cell_start[last + 1]));
                }
            }
            // Next row.
            if !self.next_offset(&mut offset, (1..D).rev()) {
                return;
            }
        }
    }

    /// Appends the neighbours of particle `i` to `out`, reading the candidates of its
    /// cell from `runs` (recomputed when `i` lies in another cell than the last
    /// particle's: consecutive particles mostly share a cell once sorted).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn gather(
        &self,
        i: usize,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        skin: T,
        periodic: &Periodicity<T, D>,
        runs: &mut CandidateRuns,
        out: &mut Vec<u32>,
    ) {
        let x_i = x[i];
        let home = self.cell_of[i] as usize;
        if runs.home != Some(home) {
            let coords = self.cell_coords(&x_i);
            self.candidate_runs(&coords, support, skin, periodic, &mut runs.runs);
            runs.home = Some(home);
        }
        let i_is_boundary = i >= n_fluid;
        let half_support = support * T::lit(0.5);
        let h_i = h[i];
        // `half_support · (h_i + h_j)` with h_j = h_i: the same bits as per pair.
        let uniform_reach = self.uniform_h.map(|h| half_support * (h + h) + skin);
        let i = i as u32;
        let n_fluid = n_fluid as u32;
        let open = !periodic.any();
        for &(first, last) in &runs.runs {
            let run = first as usize..last as usize;
            let (ids, xs) = (&self.sorted[run.clone()], &self.sorted_x[run.clone()]);
            let wanted = |j: u32| (j != i) & !(i_is_boundary & (j >= n_fluid));
            match uniform_reach {
                // The common cases get their own loops: plain differences.
                Some(reach) if open => {
                    let reach2 = reach * reach;
                    keep_near(ids, xs, out, |k, x_j| {
                        ((x_i - x_j).norm_squared() <= reach2) & wanted(ids[k])
                    });
                }
                None if open => {
                    let hs = &self.sorted_h[run];
                    keep_near(ids, xs, out, |k, x_j| {
                        let reach = half_support * (h_i + hs[k]) + skin;
                        ((x_i - x_j).norm_squared() <= reach * reach) & wanted(ids[k])
                    });
                }
                _ => {
                    let hs = &self.sorted_h[if uniform_reach.is_some() { 0..0 } else { run }];
                    keep_near(ids, xs, out, |k, x_j| {
                        let reach = match uniform_reach {
                            Some(reach) => reach,
                            None => half_support * (h_i + hs[k]) + skin,
                        };
                        let r2 = periodic.separation(&x_i, x_j).norm_squared();
                        (r2 <= reach * reach) & wanted(ids[k])
                    });
                }
            }
        }
    }

    /// The order that sorts fluid particles by cell and, after them, boundary
    /// particles by cell: `order[k]` is the particle to put at index `k`. Valid after
    /// [`Self::rebuild`] for the same positions.
    pub fn cell_order(&self, n_fluid: usize, order: &mut Vec<u32>) {
        order.clear();
        order.extend(
            self.sorted
                .iter()
                .copied()
                .filter(|&i| (i as usize) < n_fluid),
        );
        order.extend(
            self.sorted
                .iter()
                .copied()
                .filter(|&i| (i as usize) >= n_fluid),
        );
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

/// Appends to `out` the candidates `ids[k]` for which `keep(k, &xs[k])` holds.
///
/// Every candidate is written and the cursor advanced only for a kept one: about a
/// third of the candidates are neighbours, in no predictable order, so a branch per
/// candidate would mispredict often. Each block of candidates is tested first and
/// compacted after, so that the tests, which do not depend on the cursor, compile to
/// vector compares (callgrind, fine wcsph, 1 m tank: the build's gather 592 → 501 M
/// instructions over 11 builds; with a build every step, the neighbour phase
/// 1.01–1.11× faster, the same lists).
#[inline(always)]
fn keep_near<T: Real, const D: usize>(
    ids: &[u32],
    xs: &[Vector<T, D>],
    out: &mut Vec<u32>,
    keep: impl Fn(usize, &Vector<T, D>) -> bool,
) {
    let base = out.len();
    out.resize(base + ids.len(), 0);
    let slots = &mut out[base..];
    let mut kept = 0;
    // Blocks of candidates: first every test of the block (independent of each
    // other, so they may run as vector instructions), then the compaction.
    const BLOCK: usize = 32;
    let mut near = [false; BLOCK];
    for (b, (ids, xs)) in ids.chunks(BLOCK).zip(xs.chunks(BLOCK)).enumerate() {
        let first = b * BLOCK;
        for (k, (n, x_j)) in near.iter_mut().zip(xs).enumerate() {
            *n = keep(first + k, x_j);
        }
        for (&j, &n) in ids.iter().zip(&near) {
            slots[kept] = j;
            kept += usize::from(n);
        }
    }
    out.truncate(base + kept);
}

/// [`build_chunk`] compiled for AVX2 and FMA, run where the CPU has them.
#[multiversion(targets("x86_64+avx2+fma"))]
fn build_chunk_wide<T: Real, const D: usize>(
    grid: &Neighbours<T, D>,
    c: usize,
    out: &mut ChunkNeighbours,
    x: &[Vector<T, D>],
    h: &[T],
    n_fluid: usize,
    reach: (T, T, &Periodicity<T, D>),
) {
    build_chunk(grid, c, out, x, h, n_fluid, reach);
}

/// The lists of chunk `c` from the grid, into `out`: every pair within
/// `support · h_ij + skin` for `reach = (support, skin, periodic)`, a fluid
/// particle's fluid neighbours first.
#[inline(always)]
fn build_chunk<T: Real, const D: usize>(
    grid: &Neighbours<T, D>,
    c: usize,
    out: &mut ChunkNeighbours,
    x: &[Vector<T, D>],
    h: &[T],
    n_fluid: usize,
    (support, skin, periodic): (T, T, &Periodicity<T, D>),
) {
    out.start.clear();
    out.list.clear();
    out.same_h.clear();
    out.start.push(0);
    let end = ((c + 1) * CHUNK).min(x.len());
    let mut runs = std::mem::take(&mut out.runs);
    runs.home = None;
    for i in c * CHUNK..end {
        let first = out.list.len();
        grid.gather(
            i,
            x,
            h,
            n_fluid,
            support,
            skin,
            periodic,
            &mut runs,
            &mut out.list,
        );
        if i < n_fluid {
            let own = &mut out.list[first..];
            split_in_place(own, &mut out.rest, |j| (j as usize) < n_fluid);
        }
        out.start.push(out.list.len() as u32);
    }
    out.runs = runs;
}

/// [`keep_chunk`] compiled for AVX2 and FMA, run where the CPU has them.
#[multiversion(targets("x86_64+avx2+fma"))]
fn keep_chunk_wide<T: Real, const D: usize>(
    c: usize,
    out: &mut ChunkNeighbours,
    cand: &ChunkNeighbours,
    fields: (&[Vector<T, D>], &[T], usize, bool),
    half_support: T,
    periodic: &Periodicity<T, D>,
) {
    keep_chunk(c, out, cand, fields, half_support, periodic);
}

/// [`keep_candidates`] with the separation for `periodic`: the minimum image where
/// an axis is periodic, else the plain difference.
#[inline(always)]
fn keep_chunk<T: Real, const D: usize>(
    c: usize,
    out: &mut ChunkNeighbours,
    cand: &ChunkNeighbours,
    fields: (&[Vector<T, D>], &[T], usize, bool),
    half_support: T,
    periodic: &Periodicity<T, D>,
) {
    if periodic.any() {
        keep_candidates(c, out, cand, fields, half_support, |a, b| {
            periodic.separation(a, b)
        });
    } else {
        keep_candidates(c, out, cand, fields, half_support, |a, b| a - b);
    }
}

/// The candidates of chunk `c` (`cand`) within reach, into `out`, for
/// `(x, h, n_fluid, uniform)`: positions, smoothing lengths, the fluid count and
/// whether every `h` is equal. `separation` gives `x_i − x_j` (minimum image on
/// periodic axes). The candidates keep their order, except that a fluid particle's
/// fluid neighbours of another smoothing length follow those of its own
/// ([`ChunkNeighbours::same_h`]).
#[inline(always)]
fn keep_candidates<T: Real, const D: usize>(
    c: usize,
    out: &mut ChunkNeighbours,
    cand: &ChunkNeighbours,
    (x, h, n_fluid, uniform): (&[Vector<T, D>], &[T], usize, bool),
    half_support: T,
    separation: impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
) {
    let ChunkNeighbours {
        start,
        list,
        same_h,
        rest,
        ..
    } = out;
    start.clear();
    start.push(0);
    same_h.clear();
    // Every candidate is written and the cursor advanced only for a kept one (see
    // `keep_near`); one resize per chunk instead of one per particle. The old
    // entries are overwritten before they count, so they need not be cleared: only
    // the slots beyond the previous list are zeroed.
    list.resize(cand.list.len(), 0);
    let slots = &mut list[..];
    let mut kept = 0;
    for (k, w) in cand.start.windows(2).enumerate() {
        let i = c * CHUNK + k;
        let h_i = h[i];
        let first = kept;
        let candidates = &cand.list[w[0] as usize..w[1] as usize];
        let fluid_i = i < n_fluid;
        let within = (x, h, half_support, &separation);
        let split;
        (kept, split) = if uniform {
            keep_within::<T, D, true, false>(slots, kept, candidates, i, within)
        } else if !fluid_i {
            keep_within::<T, D, false, false>(slots, kept, candidates, i, within)
        } else {
            keep_within::<T, D, false, true>(slots, kept, candidates, i, within)
        };
        // The build put the fluid candidates first, so the kept fluid neighbours
        // end where the trailing boundary particles (few, and only near a wall) begin.
        let mut fluid_end = kept;
        while fluid_end > first && slots[fluid_end - 1] as usize >= n_fluid {
            fluid_end -= 1;
        }
        let same = if !fluid_i {
            0
        } else if split {
            split_in_place(&mut slots[first..fluid_end], rest, |j| h[j as usize] == h_i)
        } else {
            fluid_end - first
        };
        same_h.push(same as u32);
        start.push(kept as u32);
    }
    list.truncate(kept);
}

/// Writes to `slots[kept..]` the `candidates` of particle `i` within reach for
/// `(x, h, half_support, separation)`, as [`keep_near`] does; returns the new length
/// and, with `MIXED`, whether some kept candidate's h differs from `h_i` (else false).
/// With `EQUAL_H` (every `h` is `h_i`) the reach is the same for every candidate and
/// their `h` is not read.
#[inline(always)]
fn keep_within<T: Real, const D: usize, const EQUAL_H: bool, const MIXED: bool>(
    slots: &mut [u32],
    mut kept: usize,
    candidates: &[u32],
    i: usize,
    (x, h, half_support, separation): (
        &[Vector<T, D>],
        &[T],
        T,
        &impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
    ),
) -> (usize, bool) {
    let (x_i, h_i) = (x[i], h[i]);
    // `half_support · (h_i + h_j)`: the bits the build compares with.
    let equal_reach = half_support * (h_i + h_i);
    let equal_reach2 = equal_reach * equal_reach;
    let mut differs = false;
    for &j in candidates {
        let (reach2, h_j) = if EQUAL_H {
            (equal_reach2, h_i)
        } else {
            let h_j = h[j as usize];
            let reach = half_support * (h_i + h_j);
            (reach * reach, h_j)
        };
        let r2 = separation(&x_i, &x[j as usize]).norm_squared();
        let near = r2 <= reach2;
        slots[kept] = j;
        kept += usize::from(near);
        if MIXED {
            differs |= near & (h_j != h_i);
        }
    }
    (kept, differs)
}

/// Reorders `list` so that the entries for which `front` holds come first and the
/// others after them, each group in its order; returns the size of the first.
/// `rest` is scratch. Branch-free, as [`keep_near`] is: each entry is written to
/// both places and only one cursor advances.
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

fn scattered<T: Real, const D: usize>(x: &[Vector<T, D>]) -> GridError {
    let n = T::count(x.len().max(1));
    let centroid = x.iter().fold(Vector::<T, D>::zeros(), |a, b| a + b) / n;
    let (particle, _) = x.iter().enumerate().fold((0, T::zero()), |best, (i, xi)| {
        let d = (xi - centroid).norm();
        if d > best.1 {
            (i, d)
        } else {
            best
        }
    });
    GridError::Scattered {
        particle,
        position: x[particle].iter().map(|c| c.to_f64()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random positions in a box (a fixed linear congruential sequence), with every
    /// `enlarged`-th fluid particle's smoothing length multiplied by `factor`.
    fn scattered_particles<const D: usize>(
        n: usize,
        side: f64,
        h0: f64,
        factor: f64,
        enlarged: usize,
    ) -> (Vec<Vector<f64, D>>, Vec<f64>) {
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let x = (0..n)
            .map(|_| Vector::<f64, D>::from_fn(|_, _| side * next()))
            .collect();
        let h = (0..n)
            .map(|i| if i % enlarged == 0 { factor * h0 } else { h0 })
            .collect();
        (x, h)
    }

    /// The grid's lists, as sorted sets, against the all-pairs definition.
    fn matches_all_pairs<const D: usize>(factor: f64, periodic_axes: &[usize]) {
        // About 20 neighbours each at the base smoothing length 1.3 dx.
        let (n, side, support) = (if D == 2 { 1500 } else { 4000 }, 1.0, 2.0);
        let h0 = 1.3 * side / (n as f64).powf(1.0 / D as f64);
        let n_fluid = n * 4 / 5;
        let (x, h) = scattered_particles::<D>(n, side, h0, factor, 7);
        let mut periodic = Periodicity::<f64, D>::default();
        for &k in periodic_axes {
            periodic.axes[k] = Some((0.0, side));
        }
        let mut grid = Neighbours::<f64, D>::default();
        grid.rebuild(&x, &h, n_fluid, support, &periodic).unwrap();
        let mut listed = 0;
        for i in 0..n {
            let chunk = &grid.chunks[i / CHUNK];
            let mut got: Vec<u32> = chunk.of(i % CHUNK).to_vec();
            got.sort_unstable();
            let want: Vec<u32> = (0..n)
                .filter(|&j| j != i && !(i >= n_fluid && j >= n_fluid))
                .filter(|&j| {
                    let reach = support * 0.5 * (h[i] + h[j]);
                    periodic.separation(&x[i], &x[j]).norm_squared() <= reach * reach
                })
                .map(|j| j as u32)
                .collect();
            assert_eq!(got, want, "particle {i}");
            listed += got.len();
        }
        assert!(listed > 10 * n, "too few pairs to test anything: {listed}");
    }

    #[test]
    fn lists_match_all_pairs_with_uniform_h() {
        matches_all_pairs::<2>(1.0, &[]);
        matches_all_pairs::<3>(1.0, &[]);
    }

    #[test]
    fn lists_match_all_pairs_with_enlarged_particles() {
        matches_all_pairs::<2>(2.0, &[]);
        matches_all_pairs::<2>(1.7, &[]);
        matches_all_pairs::<3>(2.0, &[]);
        // Far more than the three cells per reach the grid allows for.
        matches_all_pairs::<2>(4.0, &[]);
    }

    #[test]
    fn lists_match_all_pairs_on_periodic_axes() {
        matches_all_pairs::<2>(1.0, &[0]);
        matches_all_pairs::<2>(2.0, &[0]);
        matches_all_pairs::<2>(2.0, &[1]);
        matches_all_pairs::<2>(2.0, &[0, 1]);
        matches_all_pairs::<3>(2.0, &[0, 2]);
    }

    /// Verlet lists kept over many small moves (and a growth of some particles'
    /// `h`) give, at every step, the lists a fresh build gives, as sets.
    fn kept_lists_match_fresh_lists<const D: usize>(factor: f64, periodic_axes: &[usize]) {
        let (n, side, support) = (if D == 2 { 1200 } else { 3000 }, 1.0, 2.0);
        let h0 = 1.3 * side / (n as f64).powf(1.0 / D as f64);
        let n_fluid = n * 4 / 5;
        let (mut x, mut h) = scattered_particles::<D>(n, side, h0, factor, 7);
        let mut periodic = Periodicity::<f64, D>::default();
        for &k in periodic_axes {
            periodic.axes[k] = Some((0.0, side));
        }
        let mut kept = Neighbours::<f64, D>::default();
        let mut fresh = Neighbours::<f64, D>::default();
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut builds, mut reuses, mut split_particles) = (0, 0, 0);
        // Growth past the stencil, where a period of three such reaches allows it.
        let beyond = periodic_axes.is_empty() || 3.0 * support * 2.5 * h0 < side;
        for step in 0..40 {
            if step > 0 {
                // A small, uneven move of every fluid particle, wrapped.
                for xi in x.iter_mut().take(n_fluid) {
                    for k in 0..D {
                        xi[k] += 0.03 * support * h0 * next();
                    }
                    periodic.wrap(xi);
                }
            }
            if step == 17 {
                // Some particles grow (the surface treatment's h*).
                for hi in h.iter_mut().step_by(11) {
                    *hi = 1.5 * h0;
                }
            }
            if step == 24 || step == 30 {
                // A build now, so that only growth makes the next step's lists stale.
                kept.invalidate();
            }
            if step == 25 {
                // A few more grow to the largest h: the candidates are widened.
                for hi in h.iter_mut().skip(3).step_by(97) {
                    *hi = 1.5 * h0;
                }
            }
            if step == 31 && beyond {
                // A few grow beyond the build's stencil: a build.
                for hi in h.iter_mut().skip(5).step_by(89) {
                    *hi = 2.5 * h0;
                }
            }
            let (builds_before, widenings_before) = (kept.builds, kept.widenings);
            let built = kept
                .update(&x, &h, n_fluid, support, 0.1, &periodic)
                .unwrap();
            if built {
                builds += 1;
            } else {
                reuses += 1;
            }
            assert_eq!(kept.builds - builds_before, u64::from(built), "step {step}");
            let widened = kept.widenings - widenings_before;
            if step == 25 {
                assert_eq!((built, widened), (false, 1), "step {step}");
            }
            if step == 31 && beyond {
                assert_eq!((built, widened), (true, 0), "step {step}");
            }
            fresh.rebuild(&x, &h, n_fluid, support, &periodic).unwrap();
            for i in 0..n {
                let sorted = |grid: &Neighbours<f64, D>| {
                    let mut l = grid.chunks[i / CHUNK].of(i % CHUNK).to_vec();
                    l.sort_unstable();
                    l
                };
                assert_eq!(sorted(&kept), sorted(&fresh), "step {step}, particle {i}");
                // The split: the fluid neighbours of i's own h first, none after.
                let chunk = &kept.chunks[i / CHUNK];
                let (list, same) = chunk.split(i % CHUNK);
                let of_i =
                    |&j: &u32| i < n_fluid && (j as usize) < n_fluid && h[j as usize] == h[i];
                assert!(list[..same].iter().all(of_i), "step {step}, particle {i}");
                assert!(!list[same..].iter().any(of_i), "step {step}, particle {i}");
                split_particles += usize::from(same > 0 && same < list.len());
            }
        }
        // Some lists were split, with entries on both sides.
        assert!(split_particles > n, "{split_particles} split lists");
        // Both ways through `update` were taken.
        println!("{builds} builds, {reuses} reuses");
        assert!(
            builds >= 5 && reuses >= 10,
            "{builds} builds, {reuses} reuses"
        );
    }

    #[test]
    fn verlet_lists_match_fresh_lists() {
        kept_lists_match_fresh_lists::<2>(1.0, &[]);
        kept_lists_match_fresh_lists::<2>(2.0, &[0]);
        kept_lists_match_fresh_lists::<3>(1.0, &[0, 1]);
    }

    #[test]
    fn smoothing_length_range_is_min_and_max() {
        assert_eq!(smoothing_length_range::<f64>(&[]), (0.0, 0.0));
        assert_eq!(smoothing_length_range(&[0.3, 0.1, 0.2]), (0.1, 0.3));
        assert_eq!(smoothing_length_range(&[0.3, f64::NAN, 0.2]), (0.2, 0.3));
        assert_eq!(smoothing_length_range(&[f64::NAN]), (0.0, 0.0));
        // Several chunks, the extremes and a NaN in different ones.
        let mut h = vec![0.5; 5 * CHUNK + 3];
        h[CHUNK + 7] = 0.25;
        h[3 * CHUNK] = f64::NAN;
        h[5 * CHUNK + 1] = 2.0;
        assert_eq!(smoothing_length_range(&h), (0.25, 2.0));
        assert_eq!(smoothing_length_range(&[2.5f32]), (2.5, 2.5));
    }

    #[test]
    fn invalidated_lists_are_built_again() {
        let (x, h) = scattered_particles::<2>(500, 1.0, 0.05, 1.0, 7);
        let periodic = Periodicity::default();
        let mut grid = Neighbours::<f64, 2>::default();
        assert!(grid.update(&x, &h, 400, 2.0, 0.1, &periodic).unwrap());
        assert!(!grid.update(&x, &h, 400, 2.0, 0.1, &periodic).unwrap());
        grid.invalidate();
        assert!(grid.update(&x, &h, 400, 2.0, 0.1, &periodic).unwrap());
        // No skin: a build every call.
        assert!(grid.update(&x, &h, 400, 2.0, 0.0, &periodic).unwrap());
        assert!(grid.update(&x, &h, 400, 2.0, 0.0, &periodic).unwrap());
    }

    /// The Verlet check and the range of `h` come from one sweep: the check agrees
    /// with a particle-by-particle test of the slack, and the range with
    /// `smoothing_length_range`, with and without lists.
    #[test]
    fn currency_is_the_verlet_check_and_the_range_of_h() {
        let (mut x, mut h) = scattered_particles::<2>(900, 1.0, 0.05, 2.0, 7);
        let periodic = Periodicity::default();
        let (support, skin_factor) = (2.0, 0.1);
        let mut grid = Neighbours::<f64, 2>::default();
        assert_eq!(
            grid.currency(&x, &h, 800, support, &periodic),
            (false, smoothing_length_range(&h)),
            "no lists yet"
        );
        grid.update(&x, &h, 800, support, skin_factor, &periodic)
            .unwrap();
        let limit = grid.move_limit();
        let slack_ok = |x: &[Vector<f64, 2>], h: &[f64]| {
            x.iter().zip(h).enumerate().all(|(i, (xi, &hi))| {
                let moved = (xi - grid.built_x[i]).norm();
                moved + 0.5 * support * (hi - grid.built_h[i]).max(0.0) <= limit
            })
        };
        let check = |x: &[Vector<f64, 2>], h: &[f64]| {
            let (current, range) = grid.currency(x, h, 800, support, &periodic);
            assert_eq!(current, slack_ok(x, h));
            assert_eq!(range, smoothing_length_range(h));
            current
        };
        assert!(check(&x, &h), "just built");
        // A move in the last chunk, within and then beyond the limit.
        x[850][0] += 0.9 * limit;
        assert!(check(&x, &h));
        x[850][0] += 0.2 * limit;
        assert!(!check(&x, &h));
        x[850][0] -= 1.1 * limit;
        // A grown h in the first chunk: the range follows it.
        h[3] = 0.2;
        assert!(!check(&x, &h));
        h[3] = 0.05;
        assert!(check(&x, &h));
    }

    /// `must_build` says exactly when `update` is bound to build: not for lists that
    /// are current or that only grown smoothing lengths made stale (a widening
    /// serves), but for a particle that moved beyond the skin's limit, for lists
    /// without a build (none yet, or invalidated) and for a NaN position.
    #[test]
    fn must_build_only_when_a_particle_moved_beyond_the_skin() {
        // Every seventh particle has the doubled h, so the build's stencil covers
        // another particle growing to it.
        let (mut x, mut h) = scattered_particles::<2>(500, 1.0, 0.05, 2.0, 7);
        let periodic = Periodicity::default();
        let (support, skin_factor) = (2.0, 0.1);
        let mut grid = Neighbours::<f64, 2>::default();
        assert!(grid.must_build(&x, 400, &periodic), "no lists yet");
        assert!(grid
            .update(&x, &h, 400, support, skin_factor, &periodic)
            .unwrap());
        assert!(!grid.must_build(&x, 400, &periodic), "current lists");
        // The skin is 0.1 · 2 · 0.05 = 0.01; the limit 0.95 of half of it.
        let limit = 0.5 * 0.95 * skin_factor * support * 0.05;
        x[3][0] += 0.9 * limit;
        assert!(
            !grid.must_build(&x, 400, &periodic),
            "a move within the limit"
        );
        h[5] *= 2.0;
        assert!(!grid.is_current(&x, &h, 400, support, &periodic));
        assert!(!grid.must_build(&x, 400, &periodic), "only a grown h");
        assert!(!grid
            .update(&x, &h, 400, support, skin_factor, &periodic)
            .unwrap());
        assert_eq!(grid.widenings, 1, "the grown h was widened, not built");
        x[7][1] -= 1.1 * limit;
        assert!(
            grid.must_build(&x, 400, &periodic),
            "a move beyond the limit"
        );
        assert!(grid
            .update(&x, &h, 400, support, skin_factor, &periodic)
            .unwrap());
        assert!(!grid.must_build(&x, 400, &periodic));
        assert!(grid.must_build(&x, 399, &periodic), "another fluid count");
        let mut lost = x.clone();
        lost[9][0] = f64::NAN;
        assert!(grid.must_build(&lost, 400, &periodic), "a NaN position");
        grid.invalidate();
        assert!(grid.must_build(&x, 400, &periodic), "invalidated lists");
    }
}
