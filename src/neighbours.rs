//! Neighbour search: a cell grid rebuilt every step by counting sort, and per-particle
//! neighbour lists stored in fixed chunks (offsets + indices, CSR).
//!
//! Cells are at least one support radius wide (`SUPPORT · h_max`), so the neighbours
//! of a particle lie in the `3^D` cells around its own. Particles `i` and `j` are
//! neighbours when `|x_ij| ≤ SUPPORT · h_ij`, `h_ij = (h_i + h_j)/2` (the source
//! paper's `|r_ij| ≤ h_i + h_j` for a support of `2h`). Boundary particles list only
//! fluid neighbours: no pass needs boundary–boundary pairs.
//!
//! The lists are built and read chunk by chunk ([`CHUNK`] particles each), and the
//! chunking is independent of the thread count, so every sum runs in the same order
//! on one thread or many: results are bitwise reproducible.

use crate::{Real, Vector};
use rayon::prelude::*;

/// Particles per chunk of the neighbour lists and of every parallel pass.
pub const CHUNK: usize = 256;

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
        let mut d = x_i - x_j;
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
}

impl ChunkNeighbours {
    /// The neighbours of the chunk's `k`-th particle.
    #[inline(always)]
    pub fn of(&self, k: usize) -> &[u32] {
        &self.list[self.start[k] as usize..self.start[k + 1] as usize]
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
    cell_of: Vec<u32>,
    dims: Vec<usize>,
    origin: Vec<T>,
    width: Vec<T>,
    /// Per-chunk neighbour lists.
    pub chunks: Vec<ChunkNeighbours>,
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
            .map(|c| (c.start.capacity() + c.list.capacity()) * size_of::<u32>())
            .sum();
        lists
            + self.chunks.capacity() * size_of::<ChunkNeighbours>()
            + (self.cell_start.capacity() + self.sorted.capacity() + self.cell_of.capacity())
                * size_of::<u32>()
            + self.sorted_x.capacity() * size_of::<Vector<T, D>>()
            + self.sorted_h.capacity() * size_of::<T>()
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
        let n = x.len();
        let h_max = h.iter().fold(T::zero(), |a, &b| a.max(b));
        let h_min = h.iter().fold(h_max, |a, &b| a.min(b));
        self.uniform_h = (h_min == h_max).then_some(h_max);
        let cell = support * h_max;
        self.layout(x, cell, periodic)?;
        self.sort_into_cells(x, h);

        let n_chunks = n.div_ceil(CHUNK);
        self.chunks.resize_with(n_chunks, ChunkNeighbours::default);
        let mut chunks = std::mem::take(&mut self.chunks);
        let grid = &*self;
        chunks.par_iter_mut().enumerate().for_each(|(c, out)| {
            out.start.clear();
            out.list.clear();
            out.start.push(0);
            let end = ((c + 1) * CHUNK).min(n);
            for i in c * CHUNK..end {
                grid.gather(i, x, h, n_fluid, support, periodic, &mut out.list);
                out.start.push(out.list.len() as u32);
            }
        });
        self.chunks = chunks;
        Ok(())
    }

    fn layout(
        &mut self,
        x: &[Vector<T, D>],
        cell: T,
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
        let big = T::max_value().unwrap_or_else(|| T::lit(1e30));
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
        let mut total: f64 = 1.0;
        for k in 0..D {
            if let Some((plo, phi)) = periodic.axes[k] {
                let length = phi - plo;
                let n_cells = (length / cell).floor().to_f64() as usize;
                if n_cells < 3 {
                    return Err(GridError::PeriodTooShort {
                        axis: k,
                        length: length.to_f64(),
                        support: cell.to_f64(),
                    });
                }
                self.dims.push(n_cells);
                self.origin.push(plo);
                self.width.push(length / T::count(n_cells));
            } else {
                let n_cells = ((hi[k] - lo[k]) / cell).floor().to_f64() + 1.0;
                self.dims.push(n_cells as usize);
                self.origin.push(lo[k]);
                self.width.push(cell);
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
            let f = ((x[k] - self.origin[k]) / self.width[k]).floor().to_f64();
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
        self.sorted_x.clear();
        self.sorted_x
            .extend(self.sorted.iter().map(|&i| x[i as usize]));
        self.sorted_h.clear();
        if self.uniform_h.is_none() {
            self.sorted_h
                .extend(self.sorted.iter().map(|&i| h[i as usize]));
        }
    }

    /// Appends the neighbours of particle `i` to `out`.
    ///
    /// Cells are numbered with axis 0 fastest, so on an open axis 0 the three cells
    /// of a stencil row are one contiguous run of `sorted`: the loop walks
    /// `3^(D−1)` runs instead of `3^D` cells.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn gather(
        &self,
        i: usize,
        x: &[Vector<T, D>],
        h: &[T],
        n_fluid: usize,
        support: T,
        periodic: &Periodicity<T, D>,
        out: &mut Vec<u32>,
    ) {
        let home = self.cell_coords(&x[i]);
        let i_is_boundary = i >= n_fluid;
        let x_i = x[i];
        let half_support = support * T::lit(0.5);
        let h_i = h[i];
        // `half_support · (h_i + h_j)` with h_j = h_i: the same bits as per pair.
        let uniform_reach = self.uniform_h.map(|h| half_support * (h + h));
        let wrap_x = periodic.axes[0].is_some();
        let n0 = self.dims[0] as i64;
        let i = i as u32;
        let n_fluid = n_fluid as u32;
        let open = !periodic.any();
        let mut visit = |first_cell: usize, last_cell: usize| {
            let run = self.cell_start[first_cell] as usize..self.cell_start[last_cell + 1] as usize;
            let (ids, xs) = (&self.sorted[run.clone()], &self.sorted_x[run.clone()]);
            let wanted = |j: u32| (j != i) & !(i_is_boundary & (j >= n_fluid));
            match uniform_reach {
                // The common case gets its own loop: plain differences, one reach.
                Some(reach) if open => {
                    let reach2 = reach * reach;
                    keep_near(ids, xs, out, |k, x_j| {
                        ((x_i - x_j).norm_squared() <= reach2) & wanted(ids[k])
                    });
                }
                _ => {
                    let hs = &self.sorted_h[if uniform_reach.is_some() { 0..0 } else { run }];
                    keep_near(ids, xs, out, |k, x_j| {
                        let reach = match uniform_reach {
                            Some(reach) => reach,
                            None => half_support * (h_i + hs[k]),
                        };
                        let r2 = periodic.separation(&x_i, x_j).norm_squared();
                        (r2 <= reach * reach) & wanted(ids[k])
                    });
                }
            }
        };
        // Rows: the stencil offsets with no step along axis 0, each standing for the
        // line of three cells along axis 0 through it.
        for offset in sphlab_dimensions::stencil::<D>().filter(|o| o[0] == 0) {
            let mut c = [0usize; D];
            let mut inside = true;
            for k in 1..D {
                let n_k = self.dims[k] as i64;
                let mut ck = home[k] as i64 + offset[k];
                if periodic.axes[k].is_some() {
                    ck = ck.rem_euclid(n_k);
                } else if ck < 0 || ck >= n_k {
                    inside = false;
                    break;
                }
                c[k] = ck as usize;
            }
            if !inside {
                continue;
            }
            let cx = home[0] as i64;
            if wrap_x {
                for dx in -1..=1 {
                    c[0] = (cx + dx).rem_euclid(n0) as usize;
                    let cell = self.linear(&c);
                    visit(cell, cell);
                }
            } else {
                c[0] = (cx - 1).max(0) as usize;
                let first = self.linear(&c);
                c[0] = (cx + 1).min(n0 - 1) as usize;
                let last = self.linear(&c);
                visit(first, last);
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

/// Appends to `out` the candidates `ids[k]` for which `keep(k, &xs[k])` holds.
///
/// Every candidate is written and the cursor advanced only for a kept one: about a
/// third of the candidates are neighbours, in no predictable order, so a branch per
/// candidate would mispredict often.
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
    for (k, (&j, x_j)) in ids.iter().zip(xs).enumerate() {
        slots[kept] = j;
        kept += usize::from(keep(k, x_j));
    }
    out.truncate(base + kept);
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
