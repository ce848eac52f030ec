//! The implicit viscosity step: backward Euler on the Morris et al. (1997) Laplacian
//! in the predictor–corrector's velocity kick, one sparse solve per step.
//!
//! The explicit step is bounded by the viscous limit `Δt ≤ 0.125 h²/ν`, which in the
//! film study sits far below the Courant limit. With [`ViscousStep::Implicit`] the
//! momentum pass computes every acceleration but the Laplacian viscosity (`a_o`), and
//! the kick `v^{n+1/2} = v^{n−1/2} + k v̇^n` becomes
//!
//! `(I − k L) v^{n+1/2} = v^{n−1/2} + k a_o + k b`,
//!
//! where `(L v)_i = Σ_j c_ij (v_i − v_j)` over fluid neighbours, with the pair
//! coefficients `c_ij` of [`crate::viscosity::Morris1997Laplacian`]
//! ([`crate::physics::laplacian_coefficients`]), and a boundary neighbour `B` adds
//! `c_iB β (v_i − v_wall)` (no-slip extrapolation for Morris walls, `β = 1` for
//! Monaghan walls at rest or moving): its `v_i` part goes to the diagonal and its wall
//! velocity to `b`. The Laplacian acts on each component alike, so one matrix serves
//! the D right-hand sides.
//!
//! `c_ij ≤ 0` for kernels that decrease with r, and `m_i c_ij = m_j c_ji` (the pair
//! term is symmetric but for `m_j`), so `M (I − k L)`, with `M` the diagonal of
//! masses, is symmetric, strictly diagonally dominant with a positive diagonal, and so
//! positive definite: it is factored by sparse Cholesky (`LLᵀ`, faer's supernodal or
//! simplicial kernel after an AMD ordering), about half the work of an LU and with no
//! pivoting to decide. Only its upper triangle is assembled, from each particle's own
//! row (`j < i`), so the factor sees an exactly symmetric matrix.
//!
//! The solve runs in f64 whatever `T` is, on one thread (faer's `Par::Seq`), so the
//! result does not depend on the thread count.
//!
//! After the solve, the viscous acceleration `L v^{n+1/2}` is evaluated with the solved
//! velocities and its pairwise heating with that force's work on the relative motion
//! at the predicted `v^n` (where the work of every other force is evaluated); both are
//! added to `dv` and `du`, and the walls' shares to the energy rates pass B summed
//! per chunk ([`crate::physics::ChunkSums`]). The solver's
//! ordinary kick then gives `v^{n+1/2}` again (to round-off), and the predictor
//! `v^{n+1} = v^{n+1/2} + Δt/2 v̇^n` uses the same full acceleration.

use crate::energy::WallPower;
use crate::neighbours::{ChunkNeighbours, CHUNK};
use crate::physics::ChunkSums;
use crate::{Real, Vector};
use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// How the physical viscosity enters the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ViscousStep {
    /// With the other forces, under the viscous limit `0.125 h²/ν`.
    #[default]
    Explicit,
    /// Backward Euler in the velocity kick (this module); Morris Laplacian only.
    Implicit,
}

/// Why the implicit solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The viscosity matrix was not numerically positive definite (a kernel whose
    /// gradient points outwards, or non-finite state).
    #[error("the implicit viscosity matrix is not positive definite ({0})")]
    NotPositiveDefinite(String),
    /// The symbolic analysis failed (out of memory, or an index overflow).
    #[error("the implicit viscosity matrix could not be analysed ({0})")]
    Analysis(String),
}

/// The buffers of the implicit step, kept from step to step. A checkpoint keeps
/// the matrix and the solution; the symbolic factorisation and the numeric scratch
/// are recomputed after a restore (the ordering depends only on the pattern, so
/// they come out the same).
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(bound = "")]
pub struct ImplicitViscosity<T: Real, const D: usize> {
    /// Per chunk, parallel to its neighbour list: `c_ij` (wall factor folded in).
    pub(crate) coefficients: Vec<Vec<T>>,
    /// The upper triangle of `M (I − k L)`, compressed by columns.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    /// The pattern the current symbolic factorisation was computed for.
    #[serde(skip)]
    analysed_col_ptr: Vec<usize>,
    #[serde(skip)]
    analysed_row_idx: Vec<usize>,
    #[serde(skip)]
    symbolic: Option<SymbolicCholesky<usize>>,
    #[serde(skip)]
    factor: Vec<f64>,
    #[serde(skip)]
    stack: Vec<MaybeUninit<u8>>,
    /// Right-hand sides, then solutions: component-major, `n_fluid × D`.
    rhs: Vec<f64>,
    #[serde(skip)]
    column: Vec<(usize, f64)>,
    /// The solved velocities `v^{n+1/2}` of the fluid particles.
    pub(crate) velocity: Vec<Vector<T, D>>,
    /// Symbolic analyses (orderings) computed so far: the pattern changes when
    /// neighbours change or particles are reordered.
    pub analyses: u64,
    /// Solves done so far.
    pub solves: u64,
}

impl<T: Real, const D: usize> Default for ImplicitViscosity<T, D> {
    fn default() -> Self {
        Self {
            coefficients: Vec::new(),
            col_ptr: Vec::new(),
            row_idx: Vec::new(),
            values: Vec::new(),
            analysed_col_ptr: Vec::new(),
            analysed_row_idx: Vec::new(),
            symbolic: None,
            factor: Vec::new(),
            stack: Vec::new(),
            rhs: Vec::new(),
            column: Vec::new(),
            velocity: Vec::new(),
            analyses: 0,
            solves: 0,
        }
    }
}

impl<T: Real, const D: usize> ImplicitViscosity<T, D> {
    /// Sizes the coefficient buffers like the neighbour lists (no allocation once
    /// they have grown to the largest lists seen).
    pub(crate) fn shape_like(&mut self, lists: &[ChunkNeighbours]) {
        self.coefficients.resize_with(lists.len(), Vec::new);
        for (c, list) in self.coefficients.iter_mut().zip(lists) {
            c.resize(list.list.len(), T::zero());
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let usize_bytes = (self.col_ptr.capacity()
            + self.row_idx.capacity()
            + self.analysed_col_ptr.capacity()
            + self.analysed_row_idx.capacity())
            * size_of::<usize>();
        let f64_bytes = (self.values.capacity() + self.factor.capacity() + self.rhs.capacity()) * 8;
        let coefficients: usize = self.coefficients.iter().map(|c| c.capacity()).sum();
        usize_bytes
            + f64_bytes
            + coefficients * size_of::<T>()
            + self.velocity.capacity() * size_of::<Vector<T, D>>()
            + self.stack.capacity()
    }
}

/// `(L u)_i` for fluid particle `i` and the energy side of its viscous pairs:
/// `(acceleration, du/dt, power at the walls' velocity, the walls' half of the
/// heating)`, booked as pass B books every pair force (see
/// [`crate::energy::EnergyBudget`]): each pair heats each of its particles by half
/// of the work its force takes from the relative motion `v_ij`.
///
/// The force is evaluated at `u` (`u_j = fluid[j]` for a fluid neighbour, the wall's
/// velocity `v[j]` for a boundary one), the work at `v` (every particle): the
/// implicit step takes the solved `v^{n+1/2}` for `u` and the predicted `v^n`, which
/// every other force's work is evaluated at, for `v`.
#[inline(always)]
fn row_terms<T: Real, const D: usize>(
    coefficients: &[T],
    neighbours: &[u32],
    n_fluid: usize,
    i: usize,
    fluid: &[Vector<T, D>],
    v: &[Vector<T, D>],
) -> (Vector<T, D>, T, T, T) {
    let half = T::lit(0.5);
    let mut acc = Vector::<T, D>::zeros();
    let (mut du, mut moving, mut exchange) = (T::zero(), T::zero(), T::zero());
    let (u_i, v_i) = (&fluid[i], &v[i]);
    for (&c_ij, &j) in coefficients.iter().zip(neighbours) {
        let j = j as usize;
        let boundary_j = j >= n_fluid;
        let u_j = if boundary_j { &v[j] } else { &fluid[j] };
        let a = (u_i - u_j) * c_ij;
        acc += a;
        let half_work = a.dot(&(v_i - v[j])) * half;
        du -= half_work;
        if boundary_j {
            moving += a.dot(&v[j]);
            exchange += half_work;
        }
    }
    (acc, du, moving, exchange)
}

/// `L v` for every fluid particle into `out[..n_fluid]` (`v` the velocities of every
/// particle, walls included), from coefficients assembled for `lists`.
pub(crate) fn apply<T: Real, const D: usize>(
    coefficients: &[Vec<T>],
    lists: &[ChunkNeighbours],
    n_fluid: usize,
    v: &[Vector<T, D>],
    out: &mut [Vector<T, D>],
) {
    out[..n_fluid]
        .par_chunks_mut(CHUNK)
        .zip(lists.par_iter())
        .zip(coefficients.par_iter())
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, ((out, list), coefficients))| {
            for (k, out_i) in out.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let range = list.start[k] as usize..list.start[k + 1] as usize;
                *out_i = row_terms(&coefficients[range], list.of(k), n_fluid, i, v, v).0;
            }
        });
}

/// The inputs of one solve.
pub(crate) struct KickInput<'a, T: Real, const D: usize> {
    pub lists: &'a [ChunkNeighbours],
    pub n_fluid: usize,
    pub m: &'a [T],
    /// Velocities of every particle (the walls' are read).
    pub v: &'a [Vector<T, D>],
    /// `v^{n−1/2}`.
    pub v_half: &'a [Vector<T, D>],
    /// Every acceleration but the viscous one.
    pub dv: &'a [Vector<T, D>],
    /// The kick `k`.
    pub kick: T,
}

impl<T: Real, const D: usize> ImplicitViscosity<T, D> {
    /// Solves `M (I − k L) v = M (v^{n−1/2} + k a_o + k b)` for the fluid particles
    /// into `self.velocity`, from the coefficients assembled for
    /// `input.lists`.
    ///
    /// Allocates only when the sparsity pattern differs from the one last analysed
    /// (a new AMD ordering and symbolic factorisation, inside faer) or when a buffer
    /// must grow; the pattern changes whenever a pair enters or leaves a neighbour
    /// list and at every reordering by cell.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] when the factorisation meets a
    /// non-positive pivot, [`SolveError::Analysis`] when the analysis fails.
    pub(crate) fn solve(&mut self, input: &KickInput<'_, T, D>) -> Result<(), SolveError> {
        let n = input.n_fluid;
        self.assemble(input);
        let pattern_changed = self.symbolic.is_none()
            || self.col_ptr != self.analysed_col_ptr
            || self.row_idx != self.analysed_row_idx;
        if pattern_changed {
            let pattern =
                SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
            let symbolic = factorize_symbolic_cholesky(
                pattern,
                Side::Upper,
                SymmetricOrdering::Amd,
                CholeskySymbolicParams::default(),
            )
            .map_err(|e| SolveError::Analysis(format!("{e:?}")))?;
            self.symbolic = Some(symbolic);
            self.analysed_col_ptr.clone_from(&self.col_ptr);
            self.analysed_row_idx.clone_from(&self.row_idx);
            self.analyses += 1;
        }
        let Some(symbolic) = &self.symbolic else {
            unreachable!("analysed just above");
        };
        let par = Par::Seq;
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(par, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(D, par));
        let bytes = req.unaligned_bytes_required();
        if self.stack.len() < bytes {
            self.stack.resize(bytes, MaybeUninit::uninit());
        }
        self.factor.resize(symbolic.len_val(), 0.0);
        let pattern =
            SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let matrix = SparseColMatRef::new(pattern, &self.values);
        let stack = MemStack::new(&mut self.stack);
        let llt = symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                matrix,
                Side::Upper,
                LltRegularization::default(),
                par,
                stack,
                Default::default(),
            )
            .map_err(|e| SolveError::NotPositiveDefinite(format!("{e:?}")))?;
        let rhs = MatMut::from_column_major_slice_mut(&mut self.rhs[..n * D], n, D);
        llt.solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut self.stack));
        self.velocity.resize(n, Vector::zeros());
        for (i, v) in self.velocity.iter_mut().enumerate() {
            *v = Vector::from_fn(|d, _| T::lit(self.rhs[d * n + i]));
        }
        self.solves += 1;
        Ok(())
    }

    /// Adds the viscous acceleration at the solved velocities (`self.velocity`; wall
    /// velocities from `v`) and its heating (its work on the relative motion at `v`,
    /// the predicted velocities) to `dv` and `du` of every fluid particle (of mass
    /// `m`), and the walls' share of it to the energy rates of `sums` (one entry per
    /// list chunk, as pass B left them).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn add_viscous_terms(
        &self,
        lists: &[ChunkNeighbours],
        n_fluid: usize,
        m: &[T],
        v: &[Vector<T, D>],
        dv: &mut [Vector<T, D>],
        du: &mut [T],
        sums: &mut [ChunkSums<T>],
    ) {
        let fluid = &self.velocity;
        dv[..n_fluid]
            .par_chunks_mut(CHUNK)
            .zip(du[..n_fluid].par_chunks_mut(CHUNK))
            .zip(sums.par_iter_mut())
            .zip(lists.par_iter())
            .zip(self.coefficients.par_iter())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, ((((dv, du), sums), list), coefficients))| {
                for (k, (dv_i, du_i)) in dv.iter_mut().zip(du.iter_mut()).enumerate() {
                    let i = c * CHUNK + k;
                    let range = list.start[k] as usize..list.start[k + 1] as usize;
                    let (a, heat, moving, exchange) =
                        row_terms(&coefficients[range], list.of(k), n_fluid, i, fluid, v);
                    *dv_i += a;
                    *du_i += heat;
                    let walls = WallPower {
                        moving,
                        exchange,
                        lennard_jones: T::zero(),
                    };
                    walls.book(m[i], &mut sums.wall_rate);
                }
            });
    }

    /// The upper triangle of `M (I − k L)` by columns (column `i` holds `i`'s own
    /// row, `j < i`, then the diagonal) and the right-hand sides.
    fn assemble(&mut self, input: &KickInput<'_, T, D>) {
        let n = input.n_fluid;
        let kick = input.kick.to_f64();
        self.col_ptr.clear();
        self.row_idx.clear();
        self.values.clear();
        self.col_ptr.push(0);
        self.rhs.resize(n * D, 0.0);
        for i in 0..n {
            let (c, k) = (i / CHUNK, i % CHUNK);
            let list = &input.lists[c];
            let range = list.start[k] as usize..list.start[k + 1] as usize;
            let coefficients = &self.coefficients[c][range];
            let m_i = input.m[i].to_f64();
            let mut sum = 0.0;
            let mut wall = [0.0; D];
            self.column.clear();
            for (&c_ij, &j) in coefficients.iter().zip(list.of(k)) {
                let (c_ij, j) = (c_ij.to_f64(), j as usize);
                if c_ij == 0.0 {
                    continue;
                }
                sum += c_ij;
                if j >= n {
                    for (d, w) in wall.iter_mut().enumerate() {
                        *w += c_ij * input.v[j][d].to_f64();
                    }
                } else if j < i {
                    self.column.push((j, m_i * kick * c_ij));
                }
            }
            self.column.sort_unstable_by_key(|&(j, _)| j);
            let mut last = usize::MAX;
            for &(j, value) in &self.column {
                if j == last {
                    // The same neighbour listed twice (it cannot happen with
                    // minimum-image lists, but the matrix must stay well formed).
                    if let Some(v) = self.values.last_mut() {
                        *v += value;
                    }
                } else {
                    self.row_idx.push(j);
                    self.values.push(value);
                    last = j;
                }
            }
            self.row_idx.push(i);
            self.values.push(m_i * (1.0 - kick * sum));
            self.col_ptr.push(self.row_idx.len());
            for (d, w) in wall.iter().enumerate() {
                let b = input.v_half[i][d].to_f64() + kick * input.dv[i][d].to_f64() - kick * w;
                self.rhs[d * n + i] = m_i * b;
            }
        }
    }
}
