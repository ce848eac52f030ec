//! The cell grid: its layout, the counting sort of the particles into cells, and the
//! build's gather of every pair within reach.

use super::{split_in_place, ChunkNeighbours, GridError, Periodicity, SearchInput, CHUNK};
use crate::simd::simd_copies;
use crate::simd::Simd;
use crate::{Real, Vector};
use rayon::prelude::*;

/// How the cells tile space, axis by axis.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Layout<T> {
    // Cells along each axis, the low edge of the first, and their width.
    dims: Vec<usize>,
    origin: Vec<T>,
    width: Vec<T>,
    // How many cells each way the stencil spans along each axis.
    reach_cells: Vec<usize>,
}

/// The particles sorted by cell (offsets + indices), with what the stencil's pruning
/// needs of their smoothing lengths.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
pub(super) struct Grid<T: Real, const D: usize> {
    layout: Layout<T>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    cell_of: Vec<u32>,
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
}

/// The candidate runs of `sorted` for the particles of one cell.
#[derive(Clone, Debug, Default)]
pub(super) struct CandidateRuns {
    home: Option<usize>,
    runs: Vec<(u32, u32)>,
}

impl<T: Real> Layout<T> {
    /// Sizes the grid: cells of width `cell` (or a little more, on a periodic axis)
    /// and a stencil that covers `reach`, the longest reach of any pair.
    fn fit<const D: usize>(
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
    fn cell_coords<const D: usize>(&self, x: &Vector<T, D>) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            // Truncation is the floor here: negative values are clamped to 0 anyway.
            let f = ((x[k] - self.origin[k]) / self.width[k]).to_f64();
            c[k] = (f.max(0.0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn linear<const D: usize>(&self, c: &[usize; D]) -> usize {
        let mut idx = 0;
        for k in (0..D).rev() {
            idx = idx * self.dims[k] + c[k];
        }
        idx
    }

    /// The cell coordinate `offset` cells from `home` along axis `k`: wrapped on a
    /// periodic axis, `None` beyond either end of an open one.
    #[inline(always)]
    fn offset_coord<const D: usize>(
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
    fn next_offset<const D: usize>(
        &self,
        offset: &mut [i64; D],
        axes: impl Iterator<Item = usize>,
    ) -> bool {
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

    /// Calls `visit` with every cell of the full stencil around the cell at `home`
    /// (`reach_cells[k]` each way along axis `k`, wrapped on periodic axes), each once.
    fn for_each_stencil_cell<const D: usize>(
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
}

impl<T: Real, const D: usize> Grid<T, D> {
    /// Heap bytes held by the grid (capacities, not lengths).
    pub(super) fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        (self.cell_start.capacity() + self.sorted.capacity() + self.cell_of.capacity())
            * size_of::<u32>()
            + self.sorted_x.capacity() * size_of::<Vector<T, D>>()
            + (self.sorted_h.capacity() + self.cell_hmax.capacity()) * size_of::<T>()
            + self.layout.reach_cells.capacity() * size_of::<usize>()
    }

    /// Builds the grid for `input` and writes into `lists` every pair within
    /// `support · h_ij + skin`; `(h_min, h_max)` is the range of `input.h`
    /// ([`super::smoothing_length_range`]).
    pub(super) fn build(
        &mut self,
        input: SearchInput<'_, T, D>,
        (h_min, h_max): (T, T),
        skin: T,
        simd: Simd,
        lists: &mut Vec<ChunkNeighbours>,
    ) -> Result<(), GridError> {
        let SearchInput {
            x,
            h,
            support,
            periodic,
            ..
        } = input;
        let n = x.len();
        self.uniform_h = (h_min == h_max).then_some(h_max);
        self.h_max = h_max;
        // Cells sized for the smallest particles (at most three of them per reach of
        // the largest), so that a few enlarged particles do not coarsen the grid.
        let cell = (support * h_min + skin).max((support * h_max + skin) / T::lit(3.0));
        self.layout.fit(x, cell, support * h_max + skin, periodic)?;
        self.sort_into_cells(x, h);

        let n_chunks = n.div_ceil(CHUNK);
        lists.resize_with(n_chunks, ChunkNeighbours::default);
        let grid = &*self;
        let wide = simd.allows_wide();
        lists
            .par_iter_mut()
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, out)| {
                build_chunk_copies(wide, grid, c, out, input, skin);
            });
        Ok(())
    }

    fn sort_into_cells(&mut self, x: &[Vector<T, D>], h: &[T]) {
        let n_cells: usize = self.layout.dims.iter().product();
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.resize(x.len(), 0);
        let layout = &self.layout;
        cell_of
            .par_chunks_mut(CHUNK)
            .zip(x.par_chunks(CHUNK))
            .for_each(|(cells, xs)| {
                for (c, xi) in cells.iter_mut().zip(xs) {
                    *c = layout.linear(&layout.cell_coords(xi)) as u32;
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

    /// Whether the stencil of the latest build covers `reach`: it spans
    /// `reach_cells[k]` cells of `width[k]` each way.
    pub(super) fn stencil_covers(&self, reach: T) -> bool {
        let layout = &self.layout;
        (0..D).all(|k| reach <= T::count(layout.reach_cells[k]) * layout.width[k])
    }

    /// Calls `visit` with the indices and the positions of the particles of every
    /// cell of the full stencil around the cell of `x` (wrapped on periodic axes),
    /// each cell once, in the order of the latest build.
    pub(super) fn for_each_stencil_cell(
        &self,
        x: &Vector<T, D>,
        periodic: &Periodicity<T, D>,
        mut visit: impl FnMut(&[u32], &[Vector<T, D>]),
    ) {
        let home = self.layout.cell_coords(x);
        self.layout.for_each_stencil_cell(&home, periodic, |cell| {
            let run = self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize;
            visit(&self.sorted[run.clone()], &self.sorted_x[run]);
        });
    }

    /// The runs of `sorted` that hold the candidates for particles in the cell at
    /// `home` (grid coordinates), written to `runs`, for the reach of `input` widened
    /// by `skin`.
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
        input: SearchInput<'_, T, D>,
        skin: T,
        runs: &mut Vec<(u32, u32)>,
    ) {
        let SearchInput {
            support, periodic, ..
        } = input;
        let layout = &self.layout;
        runs.clear();
        let half_support = support * T::lit(0.5);
        let home_linear = layout.linear(home);
        let reach_to = |cell: usize| match self.uniform_h {
            Some(h) => half_support * (h + h) + skin,
            None => half_support * (self.cell_hmax[home_linear] + self.cell_hmax[cell]) + skin,
        };
        // The gap between the home cell's box and that of the cell `o` steps away
        // along axis `k`; a particle's cell holds `floor((x − origin)/width)`, so the
        // distance from any of its points to that box exceeds it.
        let gap = |k: usize, o: i64| {
            T::count(o.unsigned_abs().saturating_sub(1) as usize) * layout.width[k]
        };
        let widest = match self.uniform_h {
            Some(h) => half_support * (h + h) + skin,
            None => half_support * (self.cell_hmax[home_linear] + self.h_max) + skin,
        };
        let wrap_x = periodic.axes[0].is_some();
        let n0 = layout.dims[0] as i64;
        let r0 = layout.reach_cells[0] as i64;
        let mut offset = [0i64; D];
        for (o, &r) in offset.iter_mut().zip(&layout.reach_cells).skip(1) {
            *o = -(r as i64);
        }
        // Rows: the offsets along axes 1.., the last fastest, each standing for the
        // line of cells along axis 0 through it.
        loop {
            let mut c = [0usize; D];
            let mut in_grid = true;
            let mut across = T::zero();
            for k in 1..D {
                let Some(ck) = layout.offset_coord(k, home[k], offset[k], periodic) else {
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
                    let cell = layout.linear(&c);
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
            if !layout.next_offset(&mut offset, (1..D).rev()) {
                return;
            }
        }
    }

    /// Appends the neighbours of particle `i` of `input` (every particle within its
    /// reach widened by `skin`) to `out`, reading the candidates of its cell from
    /// `runs` (recomputed when `i` lies in another cell than the last particle's:
    /// consecutive particles mostly share a cell once sorted).
    #[inline(always)]
    fn gather(
        &self,
        i: usize,
        input: SearchInput<'_, T, D>,
        skin: T,
        runs: &mut CandidateRuns,
        out: &mut Vec<u32>,
    ) {
        let SearchInput {
            x,
            h,
            n_fluid,
            support,
            periodic,
        } = input;
        let x_i = x[i];
        let home = self.cell_of[i] as usize;
        if runs.home != Some(home) {
            let coords = self.layout.cell_coords(&x_i);
            self.candidate_runs(&coords, input, skin, &mut runs.runs);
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
    /// a build for the same positions.
    pub(super) fn cell_order(&self, n_fluid: usize, order: &mut Vec<u32>) {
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

/// Appends to `out` the candidates `ids[k]` for which `keep(k, &xs[k])` holds.
///
/// Every candidate is written and the cursor advanced only for a kept one: about a
/// third of the candidates are neighbours, in no predictable order, so a branch per
/// candidate would mispredict often. Each block of candidates is tested first and
/// compacted after, so that the tests, which do not depend on the cursor, compile to
/// vector compares.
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

simd_copies! {
    /// [`build_chunk`] for chunk `c`, in its AVX2 copy where `wide` allows it.
    fn build_chunk_copies[T: Real, const D: usize](
        grid: &Grid<T, D>,
        c: usize,
        out: &mut ChunkNeighbours,
        input: SearchInput<'_, T, D>,
        skin: T,
    ) where [] { build_chunk::<T, D> }
}

/// The lists of chunk `c` from the grid, into `out`: every pair of `input` within
/// `support · h_ij + skin`, a fluid particle's fluid neighbours first.
#[inline(always)]
fn build_chunk<T: Real, const D: usize>(
    grid: &Grid<T, D>,
    c: usize,
    out: &mut ChunkNeighbours,
    input: SearchInput<'_, T, D>,
    skin: T,
) {
    let n_fluid = input.n_fluid;
    out.start.clear();
    out.list.clear();
    out.same_h.clear();
    out.start.push(0);
    let end = ((c + 1) * CHUNK).min(input.x.len());
    let mut runs = std::mem::take(&mut out.runs);
    runs.home = None;
    for i in c * CHUNK..end {
        let first = out.list.len();
        grid.gather(i, input, skin, &mut runs, &mut out.list);
        if i < n_fluid {
            let own = &mut out.list[first..];
            split_in_place(own, &mut out.rest, |j| (j as usize) < n_fluid);
        }
        out.start.push(out.list.len() as u32);
    }
    out.runs = runs;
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
