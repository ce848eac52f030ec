//! The Verlet state: the candidates of the latest build (every pair within reach
//! plus a skin), whether they still cover every pair, and the filter that keeps
//! those within reach as the lists.

use super::widen::Widening;
use super::{
    merge_ranges, smoothing_length_range, split_in_place, ChunkNeighbours, Periodicity,
    SearchInput, CHUNK,
};
use crate::simd::simd_copies;
use crate::simd::Simd;
use crate::{Real, Vector};
use rayon::prelude::*;

/// The candidates within `reach + skin` at the latest build, and the positions and
/// smoothing lengths they were built for.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
pub(super) struct Verlet<T: Real, const D: usize> {
    pub(super) candidates: Vec<ChunkNeighbours>,
    pub(super) built_x: Vec<Vector<T, D>>,
    pub(super) built_h: Vec<T>,
    pub(super) built_n_fluid: usize,
    pub(super) skin: T,
    // The largest of `built_h`, which the grid's stencil must reach for.
    pub(super) built_h_max: T,
    pub(super) widening: Widening,
}

impl<T: Real, const D: usize> Verlet<T, D> {
    /// Forgets the candidates, so that the next update builds the grid.
    pub(super) fn invalidate(&mut self) {
        self.built_x.clear();
    }

    /// Records that `candidates` now come from a build for `input` with `skin`, whose
    /// largest smoothing length is `h_max`.
    pub(super) fn record_build(&mut self, input: SearchInput<'_, T, D>, skin: T, h_max: T) {
        self.skin = skin;
        self.built_n_fluid = input.n_fluid;
        self.built_x.clear();
        self.built_x.par_extend(input.x.par_iter().copied());
        self.built_h.clear();
        self.built_h.par_extend(input.h.par_iter().copied());
        self.built_h_max = h_max;
    }

    /// [`super::Neighbours::is_current`] and [`smoothing_length_range`] of `h`, from
    /// one parallel sweep (two would leave the threads idle in between, long enough
    /// to sleep).
    pub(super) fn currency(&self, input: SearchInput<'_, T, D>) -> (bool, (T, T)) {
        let SearchInput {
            x,
            h,
            n_fluid,
            support,
            periodic,
        } = input;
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

    /// Whether the candidates come from a build of these particles: the same count,
    /// fluid and all, and not empty (only a successful Verlet build sets `built_x`).
    pub(super) fn built_for(&self, x: &[Vector<T, D>], n_fluid: usize) -> bool {
        !x.is_empty() && self.built_x.len() == x.len() && self.built_n_fluid == n_fluid
    }

    /// How far a particle may move from its position at the build, its reach growth
    /// included, before the lists may miss a neighbour: 0.95 of half the skin (two
    /// particles closing in from both sides use up the whole skin; 5 % is left for
    /// round-off).
    pub(super) fn move_limit(&self) -> T {
        self.skin * T::lit(0.5 * 0.95)
    }

    /// [`super::Neighbours::must_build`].
    pub(super) fn must_build(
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

    /// The lists, into `chunks`, from the candidates: each kept candidate within
    /// reach for `input` (whose [`smoothing_length_range`] is `h_min`, `h_max`),
    /// split as [`ChunkNeighbours::same_h`] says.
    pub(super) fn keep_within_reach(
        &self,
        input: SearchInput<'_, T, D>,
        (h_min, h_max): (T, T),
        simd: Simd,
        chunks: &mut Vec<ChunkNeighbours>,
    ) {
        let n = input.x.len();
        let input = SearchInput {
            x: &input.x[..n],
            h: &input.h[..n],
            ..input
        };
        let uniform = h_min == h_max;
        let wide = simd.allows_wide();
        chunks.resize_with(self.candidates.len(), ChunkNeighbours::default);
        chunks
            .par_iter_mut()
            .zip(self.candidates.par_iter())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, (out, cand))| {
                keep_chunk_copies(wide, c, out, cand, input, uniform);
            });
    }
}

simd_copies! {
    /// [`keep_chunk`] for chunk `c`, in its AVX2 copy where `wide` allows it.
    fn keep_chunk_copies[T: Real, const D: usize](
        c: usize,
        out: &mut ChunkNeighbours,
        cand: &ChunkNeighbours,
        input: SearchInput<'_, T, D>,
        uniform: bool,
    ) where [] { keep_chunk::<T, D> }
}

/// [`keep_candidates`] with the separation for `input.periodic`: the minimum image
/// where an axis is periodic, else the plain difference.
#[inline(always)]
fn keep_chunk<T: Real, const D: usize>(
    c: usize,
    out: &mut ChunkNeighbours,
    cand: &ChunkNeighbours,
    input: SearchInput<'_, T, D>,
    uniform: bool,
) {
    let periodic = input.periodic;
    if periodic.any() {
        keep_candidates(c, out, cand, input, uniform, |a, b| {
            periodic.separation(a, b)
        });
    } else {
        keep_candidates(c, out, cand, input, uniform, |a, b| a - b);
    }
}

/// The candidates of chunk `c` (`cand`) within reach for `input`, into `out`;
/// `uniform` says whether every `h` is equal. `separation` gives `x_i − x_j`
/// (minimum image on periodic axes). The candidates keep their order, except that a
/// fluid particle's fluid neighbours of another smoothing length follow those of its
/// own ([`ChunkNeighbours::same_h`]).
#[inline(always)]
fn keep_candidates<T: Real, const D: usize>(
    c: usize,
    out: &mut ChunkNeighbours,
    cand: &ChunkNeighbours,
    input: SearchInput<'_, T, D>,
    uniform: bool,
    separation: impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
) {
    let SearchInput {
        x,
        h,
        n_fluid,
        support,
        ..
    } = input;
    let half_support = support * T::lit(0.5);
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
    // the grid's `keep_near`); one resize per chunk instead of one per particle. The
    // old entries are overwritten before they count, so they need not be cleared:
    // only the slots beyond the previous list are zeroed.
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
/// `(x, h, half_support, separation)`, as the grid's `keep_near` does; returns the
/// new length and, with `MIXED`, whether some kept candidate's h differs from `h_i`
/// (else false). With `EQUAL_H` (every `h` is `h_i`) the reach is the same for every
/// candidate and their `h` is not read.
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
