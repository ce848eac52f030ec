//! The pair passes: continuity and strain rate (pass A), momentum (pass B).
//!
//! Each pass is a gather: particle `i` sums over its neighbour list and writes only
//! its own outputs, so the passes run in parallel without locks or atomics and give
//! the same bits on any number of threads.
//!
//! Convention: `x_ij = x_i − x_j`, `v_ij = v_i − v_j`, `grad_w = ∇_i W(x_ij, h_ij)`,
//! `h_ij = (h_i + h_j)/2`, which keeps every pair force antisymmetric.

use crate::boundary::{BoundaryModel, Wall, WallParams};
use crate::eos::Tait;
use crate::kernel::{Kernel, KernelAt};
use crate::neighbours::{ChunkNeighbours, Periodicity, CHUNK};
use crate::simd::Simd;
use crate::viscosity::{Inviscid, Morris1997Laplacian, ViscosityOperator, ViscousPair};
use crate::{Real, Tensor, Vector};
use multiversion::{multiversion, target::match_target};
use rayon::prelude::*;

/// Monaghan's artificial viscosity (eqs. 15–16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArtificialViscosity<T> {
    /// Linear (bulk) coefficient α; the paper uses 1.
    pub alpha: T,
    /// Quadratic (von Neumann–Richtmyer) coefficient β; the paper uses 1.
    pub beta: T,
    /// Regularisation ε of `µ_ij = h v·r / (r² + ε² h²)`; the paper uses 0.1.
    pub epsilon: T,
}

/// Every physical parameter the passes read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics<T: Real, const D: usize> {
    /// Equation of state.
    pub eos: Tait<T>,
    /// Dynamic viscosity µ \[Pa·s\].
    pub mu: T,
    /// Body force per unit mass \[m/s²\] (gravity: `(0, −g)`).
    pub body_force: Vector<T, D>,
    /// Artificial viscosity.
    pub av: ArtificialViscosity<T>,
    /// Wall parameters.
    pub walls: WallParams<T>,
}

impl<T: Real, const D: usize> Physics<T, D> {
    /// Water-like physics without body force or walls: constant Tait stiffness
    /// `B = ρ0 c0² / γ` (γ = 7), dynamic viscosity `mu`, the paper's artificial
    /// viscosity (α = β = 1, ε = 0.1). For periodic boxes in tests and benchmarks.
    pub fn unbounded(rho0: f64, c0: f64, mu: f64) -> Self {
        let gamma = 7.0;
        Self {
            eos: Tait {
                rho0: T::lit(rho0),
                gamma: T::lit(gamma),
                stiffness: crate::eos::Stiffness::Constant {
                    b: T::lit(rho0 * c0 * c0 / gamma),
                },
            },
            mu: T::lit(mu),
            body_force: Vector::zeros(),
            av: ArtificialViscosity {
                alpha: T::one(),
                beta: T::one(),
                epsilon: T::lit(0.1),
            },
            walls: WallParams {
                lj_strength: T::zero(),
                lj_r0: T::zero(),
                beta_max: T::lit(1.5),
            },
        }
    }
}

/// Read-only view of the fields the passes need.
#[derive(Clone, Copy)]
pub struct Fields<'a, T: Real, const D: usize> {
    /// Number of fluid particles (they come first).
    pub n_fluid: usize,
    /// Positions.
    pub x: &'a [Vector<T, D>],
    /// Velocities (wall velocity for boundary particles).
    pub v: &'a [Vector<T, D>],
    /// Densities.
    pub rho: &'a [T],
    /// Pressures.
    pub p: &'a [T],
    /// Sound speeds.
    pub c: &'a [T],
    /// Smoothing lengths.
    pub h: &'a [T],
    /// Masses.
    pub m: &'a [T],
    /// Wall index of boundary particles.
    pub wall: &'a [u16],
    /// Depth of boundary particles inside their wall.
    pub depth: &'a [T],
    /// Strain rates (read by pass B).
    pub strain: &'a [Tensor<T, D>],
    /// `p/ρ²` of every particle ([`particle_terms`]).
    pub pressure_term: &'a [T],
    /// `m/ρ` of every particle ([`particle_terms`]).
    pub volume: &'a [T],
    /// `ε/ρ²` of every particle (written by pass A, read by pass B).
    pub stress: &'a [Tensor<T, D>],
    /// Wall geometry.
    pub walls: &'a [Wall<T, D>],
    /// Periodic axes.
    pub periodic: &'a Periodicity<T, D>,
    /// Evaluate the passes' fluid–fluid pairs in vector lanes where the operator
    /// allows it (the default); `false` takes the per-pair path for every pair, for
    /// comparisons. The two agree to round-off.
    pub lanes: bool,
    /// Whether the passes may run their AVX2 copies ([`crate::simd`]).
    pub simd: Simd,
}

impl<T: Real, const D: usize> Fields<'_, T, D> {
    /// The same view with every per-particle slice cut to the particle count, so
    /// that one bounds check on a neighbour index covers every field a pair loop
    /// reads (the lengths are then one value the compiler can see).
    #[inline(always)]
    fn resliced(&self) -> Self {
        let n = self.x.len();
        Self {
            x: &self.x[..n],
            v: &self.v[..n],
            rho: &self.rho[..n],
            p: &self.p[..n],
            c: &self.c[..n],
            h: &self.h[..n],
            m: &self.m[..n],
            pressure_term: &self.pressure_term[..n],
            volume: &self.volume[..n],
            ..*self
        }
    }
}

/// The geometry of one (i, j) pair, shared by every pass.
struct Pair<T: Real, const D: usize> {
    x_ij: Vector<T, D>,
    r2: T,
    r: T,
    h_ij: T,
    grad: Vector<T, D>,
}

/// `x_ij` (minimum image), `r`, `h_ij = (h_i + h_j)/2` and `∇_i W_ij` for particle `i`
/// at `x_i` with smoothing length `h_i` (and its kernels `kernels`) and its neighbour
/// `j`; `None` for coincident particles, which exert no force (the kernel gradient
/// vanishes at r = 0).
#[inline(always)]
fn pair<T: Real, const D: usize, K: Kernel>(
    f: &Fields<'_, T, D>,
    x_i: &Vector<T, D>,
    h_i: T,
    kernels: &mut PairKernels<T, D, K>,
    j: usize,
) -> Option<Pair<T, D>> {
    let x_ij = f.periodic.separation(x_i, &f.x[j]);
    let r2 = x_ij.norm_squared();
    let r = r2.sqrt();
    let h_j = f.h[j];
    let h_ij = (h_i + h_j) * T::lit(0.5);
    if r <= coincidence_radius(h_ij) {
        return None;
    }
    let dw = kernels.at(h_i, h_j, h_ij).dw_dr(r);
    let grad = x_ij * (dw / r);
    Some(Pair {
        x_ij,
        r2,
        r,
        h_ij,
        grad,
    })
}

/// The distance below which a pair of smoothing length `h_ij` counts as coincident
/// and exerts nothing: `10⁻⁹ h_ij`.
#[inline(always)]
fn coincidence_radius<T: Real>(h_ij: T) -> T {
    h_ij * T::lit(1e-9)
}

/// The kernels of particle `i`'s pairs. Equal smoothing lengths (the usual case) give
/// `h_ij = h_i` exactly, so i's kernel, built once per particle, stands in for the
/// per-pair one; for another `h_j` the kernel of the latest such `h_j` is kept, since
/// smoothing lengths take few values (`h0` and the enlarged surface `k h0`). Either
/// saves a division and a power per pair, with the same bits.
struct PairKernels<T: Real, const D: usize, K> {
    own: KernelAt<T, D, K>,
    other_h: T,
    other: KernelAt<T, D, K>,
}

impl<T: Real, const D: usize, K: Kernel> PairKernels<T, D, K> {
    fn new(h_i: T) -> Self {
        let own = K::at::<T, D>(h_i);
        Self {
            own,
            other_h: h_i,
            other: own,
        }
    }

    /// The kernel at `h_ij = (h_i + h_j)/2`, given as well.
    #[inline(always)]
    fn at(&mut self, h_i: T, h_j: T, h_ij: T) -> &KernelAt<T, D, K> {
        if h_j == h_i {
            return &self.own;
        }
        if h_j != self.other_h {
            self.other_h = h_j;
            self.other = K::at::<T, D>(h_ij);
        }
        &self.other
    }
}

/// The kernel of the lane batch that takes particle `i`'s fluid neighbours of another
/// smoothing length than `h_i`: that of `h_ij = (h_i + h_j)/2` for the latest such
/// `h_j`. Smoothing lengths take few values (`h0` and the enlarged surface `k h0`), so
/// the kernel seldom changes within one particle's list; when it does, the batch is
/// flushed first. Pairs that would take it are `h_j ≠ h_i`, about an eighth of the
/// fluid pairs of the default dam break.
struct OtherSmoothing<T, const D: usize, K> {
    h_j: T,
    h_ij: T,
    kernel: KernelAt<T, D, K>,
}

impl<T: Real, const D: usize, K: Kernel> OtherSmoothing<T, D, K> {
    /// No other `h_j` yet: `h_j = h_i`, which never asks for a switch.
    fn new(h_i: T, kernel: KernelAt<T, D, K>) -> Self {
        Self {
            h_j: h_i,
            h_ij: h_i,
            kernel,
        }
    }

    /// Whether `h_j` differs from the batch's; if so the caller flushes the batch and
    /// then calls [`Self::switch`].
    #[inline(always)]
    fn differs(&self, h_j: T) -> bool {
        h_j != self.h_j
    }

    /// Takes the kernel of `h_ij = (h_i + h_j)/2`.
    #[inline(never)]
    fn switch(&mut self, h_i: T, h_j: T) {
        self.h_j = h_j;
        self.h_ij = (h_i + h_j) * T::lit(0.5);
        self.kernel = K::at::<T, D>(self.h_ij);
    }
}

/// The distance from a fluid particle to the walls of its boundary neighbours,
/// remembered for the latest wall: neighbours of one wall come in runs, and the
/// distance depends only on the fluid particle and the wall.
struct WallDistance<T> {
    wall: u16,
    distance: T,
}

impl<T: Real> WallDistance<T> {
    fn new() -> Self {
        Self {
            wall: crate::particles::FLUID,
            distance: T::zero(),
        }
    }

    #[inline(always)]
    fn of<const D: usize>(&mut self, f: &Fields<'_, T, D>, x_i: &Vector<T, D>, j: usize) -> T {
        let wall = f.wall[j];
        if wall != self.wall {
            self.wall = wall;
            self.distance = f.walls[wall as usize].distance(x_i);
        }
        self.distance
    }
}

/// The per-particle factors of the pair terms, evaluated once per particle instead
/// of once per pair (the same operations, so the same bits): `p/ρ²` into
/// `pressure_term` and `m/ρ` into `volume`.
pub fn particle_terms<T: Real>(
    m: &[T],
    rho: &[T],
    p: &[T],
    pressure_term: &mut [T],
    volume: &mut [T],
) {
    pressure_term
        .par_chunks_mut(CHUNK)
        .zip(volume.par_chunks_mut(CHUNK))
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, (pressure_term, volume))| {
            let base = c * CHUNK;
            for (k, (pt, vol)) in pressure_term.iter_mut().zip(volume.iter_mut()).enumerate() {
                let i = base + k;
                *pt = p[i] / (rho[i] * rho[i]);
                *vol = m[i] / rho[i];
            }
        });
}

/// Pass A: density rate (eq. 12) for every particle and, when `V` needs it, the
/// deviatoric strain rate ε and `ε/ρ²` (`stress`, what pass B reads). Boundary
/// particles gather from fluid neighbours only. Reads `f.volume`, not `f.strain` or
/// `f.stress`.
pub fn continuity_and_strain<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    drho: &mut [T],
    strain: &mut [Tensor<T, D>],
    stress: &mut [Tensor<T, D>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    drho.par_chunks_mut(CHUNK)
        .zip(strain.par_chunks_mut(CHUNK))
        .zip(stress.par_chunks_mut(CHUNK))
        .zip(lists.par_iter())
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, (((drho, strain), stress), list))| {
            let outputs = drho
                .iter_mut()
                .zip(strain.iter_mut())
                .zip(stress.iter_mut());
            for (k, ((drho_i, strain_i), stress_i)) in outputs.enumerate() {
                let i = c * CHUNK + k;
                let (d, s) = pass_a_particle::<T, D, K, B, V>(f, phys, i, list.split(k));
                *drho_i = d;
                *strain_i = s;
                if V::NEEDS_STRAIN {
                    *stress_i = s / (f.rho[i] * f.rho[i]);
                }
            }
        });
}

/// The geometry of a batch of pairs `(i, j_l)`, loaded straight from the fields into
/// lane values (not stored one by one and read back as vectors, which would stall
/// store forwarding): `x_ij` and `v_ij` per component, `r²`, `v_ij · x_ij`, and the
/// factor `g` of `∇_i W = x_ij g`, zero for coincident pairs (`r ≤ coincident`).
struct LaneGeometry<T, const D: usize> {
    x_ij: [[T; LANES]; D],
    v_ij: [[T; LANES]; D],
    r2: [T; LANES],
    vr: [T; LANES],
    g: [T; LANES],
}

#[inline(always)]
fn lane_geometry<T: Real, const D: usize, K: Kernel>(
    f: &Fields<'_, T, D>,
    kernel: &KernelAt<T, D, K>,
    x_i: &Vector<T, D>,
    v_i: &Vector<T, D>,
    j: &[usize; LANES],
    coincident: T,
) -> LaneGeometry<T, D> {
    let zero = [T::zero(); LANES];
    let mut geo = LaneGeometry {
        x_ij: [zero; D],
        v_ij: [zero; D],
        r2: zero,
        vr: zero,
        g: zero,
    };
    // The neighbours' positions and velocities into lanes first, then the
    // differences lane-wise, so that they run as vector subtractions.
    for (l, &j) in j.iter().enumerate() {
        for a in 0..D {
            geo.x_ij[a][l] = f.x[j][a];
            geo.v_ij[a][l] = f.v[j][a];
        }
    }
    for a in 0..D {
        for l in 0..LANES {
            geo.x_ij[a][l] = x_i[a] - geo.x_ij[a][l];
            geo.v_ij[a][l] = v_i[a] - geo.v_ij[a][l];
        }
    }
    if f.periodic.any() {
        for l in 0..LANES {
            let x = f
                .periodic
                .minimum_image(Vector::from_fn(|a, _| geo.x_ij[a][l]));
            for a in 0..D {
                geo.x_ij[a][l] = x[a];
            }
        }
    }
    for l in 0..LANES {
        let mut r2 = T::zero();
        let mut vr = T::zero();
        for a in 0..D {
            r2 += geo.x_ij[a][l] * geo.x_ij[a][l];
            vr += geo.v_ij[a][l] * geo.x_ij[a][l];
        }
        let r = r2.sqrt();
        let dw_over_r = kernel.dw_dr(r) / r;
        geo.r2[l] = r2;
        geo.vr[l] = vr;
        geo.g[l] = if r > coincident { dw_over_r } else { T::zero() };
    }
    geo
}

/// Pass A's fluid neighbours of a fluid particle `i` of one smoothing length `h_ij`
/// (`i`'s own, or that of [`OtherSmoothing`]), batched [`LANES`] at a time as in
/// [`FluidLanes`]: the density rate and the velocity gradient `Σ V_j v_ji ⊗ ∇_i W`.
/// Unused lanes hold `i` itself.
struct StrainLanes<T, const D: usize> {
    batch: LaneIndices,
    drho: [T; LANES],
    grad_v: [[[T; LANES]; D]; D],
}

impl<T: Real, const D: usize> StrainLanes<T, D> {
    fn new() -> Self {
        let zero = [T::zero(); LANES];
        Self {
            batch: LaneIndices::new(),
            drho: zero,
            grad_v: [[zero; D]; D],
        }
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn flush<K: Kernel>(
        &mut self,
        f: &Fields<'_, T, D>,
        kernel: &KernelAt<T, D, K>,
        i: usize,
        x_i: &Vector<T, D>,
        v_i: &Vector<T, D>,
        coincident: T,
        strain: bool,
    ) {
        let j = self.batch.take(i);
        let geo = lane_geometry(f, kernel, x_i, v_i, &j, coincident);
        let (x_ij, v_ij) = (&geo.x_ij, &geo.v_ij);
        let m = j.map(|j| f.m[j]);
        let volume = j.map(|j| f.volume[j]);
        for l in 0..LANES {
            let g = geo.g[l];
            self.drho[l] += m[l] * (geo.vr[l] * g);
            if strain {
                // v_ji ⊗ ∇_i W V_j with v_ji = −v_ij.
                for (row, v) in self.grad_v.iter_mut().zip(v_ij) {
                    let va = -v[l] * volume[l];
                    for (entry, x) in row.iter_mut().zip(x_ij) {
                        entry[l] += va * (x[l] * g);
                    }
                }
            }
        }
    }
}

// One call per particle, not per pair: kept out of line so profiles name it.
#[inline(never)]
fn pass_a_particle<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (T, Tensor<T, D>)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    if f.simd.allows_wide() {
        pass_a_wide::<T, D, K, B, V>(f, phys, i, neighbours)
    } else {
        pass_a_baseline::<T, D, K, B, V>(f, phys, i, neighbours)
    }
}

/// [`pass_a_body`] compiled for AVX2 and FMA, run where the CPU has them. On a CPU
/// without them the dispatcher's default copy runs [`pass_a_baseline`], so the
/// baseline code is compiled once, not once here and once there.
#[multiversion(targets("x86_64+avx2+fma"))]
fn pass_a_wide<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (T, Tensor<T, D>)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    match_target! {
        "x86_64+avx2+fma" => pass_a_body::<T, D, K, B, V>(f, phys, i, neighbours),
        _ => pass_a_baseline::<T, D, K, B, V>(f, phys, i, neighbours),
    }
}

/// [`pass_a_body`] for the target's baseline instruction set.
#[inline(never)]
fn pass_a_baseline<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (T, Tensor<T, D>)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    pass_a_body::<T, D, K, B, V>(f, phys, i, neighbours)
}

#[inline(always)]
fn pass_a_body<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    (neighbours, same_h): (&[u32], usize),
) -> (T, Tensor<T, D>)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    let x_i = f.x[i];
    let v_i = f.v[i];
    let h_i = f.h[i];
    let mut kernels = PairKernels::<T, D, K>::new(h_i);
    let fluid_i = i < f.n_fluid;
    let mut wall_distance = WallDistance::new();
    let mut drho = T::zero();
    let mut grad_v = Tensor::<T, D>::zeros();
    let f = &f.resliced();
    let batched = f.lanes && fluid_i;
    let strain = V::NEEDS_STRAIN;
    // Fluid neighbours of i's own h in `lanes`, of another h in `other_lanes`.
    let mut lanes = StrainLanes::<T, D>::new();
    let mut other_lanes = StrainLanes::<T, D>::new();
    let lane_kernel = K::at::<T, D>(h_i);
    let mut other = OtherSmoothing::new(h_i, lane_kernel);
    let coincident = coincidence_radius::<T>;
    // The leading neighbours of i's own h (`ChunkNeighbours::same_h`) go to the lanes
    // without a test; the rest are sorted one by one.
    let (same, rest) = neighbours.split_at(if batched { same_h } else { 0 });
    let mut runs = same.chunks_exact(LANES);
    for run in &mut runs {
        lanes.batch.fill(run);
        lanes.flush(f, &lane_kernel, i, &x_i, &v_i, coincident(h_i), strain);
    }
    for &j in runs.remainder() {
        lanes.batch.push(j as usize);
    }
    for &j in rest {
        let j = j as usize;
        if batched && j < f.n_fluid {
            let h_j = f.h[j];
            if h_j == h_i {
                if lanes.batch.push(j) {
                    lanes.flush(f, &lane_kernel, i, &x_i, &v_i, coincident(h_i), strain);
                }
                continue;
            }
            if other.differs(h_j) {
                if other_lanes.batch.len > 0 {
                    let eps = coincident(other.h_ij);
                    other_lanes.flush(f, &other.kernel, i, &x_i, &v_i, eps, strain);
                }
                other.switch(h_i, h_j);
            }
            if other_lanes.batch.push(j) {
                let eps = coincident(other.h_ij);
                other_lanes.flush(f, &other.kernel, i, &x_i, &v_i, eps, strain);
            }
            continue;
        }
        let Some(Pair { grad, .. }) = pair::<T, D, K>(f, &x_i, h_i, &mut kernels, j) else {
            continue;
        };
        let v_ij = v_i - f.v[j];
        drho += f.m[j] * v_ij.dot(&grad);
        if V::NEEDS_STRAIN {
            // v_ji as the viscous terms see it: across a wall, the extrapolated
            // (no-slip) velocity of the boundary particle.
            let v_ji = if fluid_i && j >= f.n_fluid {
                let d_a = if B::NEEDS_WALL_DISTANCE {
                    wall_distance.of(f, &x_i, j)
                } else {
                    T::zero()
                };
                -B::viscous_relative_velocity(&v_i, &f.v[j], d_a, f.depth[j], &phys.walls)
            } else if !fluid_i {
                wall_relative_velocity::<T, D, B>(f, phys, i, j)
            } else {
                -v_ij
            };
            grad_v += (v_ji * f.volume[j]) * grad.transpose();
        }
    }
    if batched {
        if lanes.batch.len > 0 {
            lanes.flush(f, &lane_kernel, i, &x_i, &v_i, coincident(h_i), strain);
        }
        if other_lanes.batch.len > 0 {
            let eps = coincident(other.h_ij);
            other_lanes.flush(f, &other.kernel, i, &x_i, &v_i, eps, strain);
        }
        let sum = |v: &[T; LANES]| v.iter().fold(T::zero(), |a, &b| a + b);
        for batch in [&lanes, &other_lanes] {
            drho += sum(&batch.drho);
            for a in 0..D {
                for b in 0..D {
                    grad_v[(a, b)] += sum(&batch.grad_v[a][b]);
                }
            }
        }
    }
    let strain = if V::NEEDS_STRAIN {
        deviatoric(&grad_v)
    } else {
        Tensor::zeros()
    };
    (drho, strain)
}

/// The deviatoric strain rate of a velocity gradient `g` (SPEC eq. 14):
/// `g + gᵀ − (2/D) tr(g) I`.
#[inline(always)]
fn deviatoric<T: Real, const D: usize>(g: &Tensor<T, D>) -> Tensor<T, D> {
    let trace = g.trace();
    let mut s = g + g.transpose();
    let iso = trace * T::lit(2.0) / T::count(D);
    for a in 0..D {
        s[(a, a)] -= iso;
    }
    s
}

/// `v_j − v_i` as the viscous terms see it, for a boundary particle `i` and its
/// fluid neighbour `j`: `i`'s velocity extrapolated across its wall for `j`
/// (no-slip for Morris walls; plain for the others).
#[inline(always)]
fn wall_relative_velocity<T: Real, const D: usize, B: BoundaryModel>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    j: usize,
) -> Vector<T, D> {
    let d_a = if B::NEEDS_WALL_DISTANCE {
        f.walls[f.wall[i] as usize].distance(&f.x[j])
    } else {
        T::zero()
    };
    B::viscous_relative_velocity(&f.v[j], &f.v[i], d_a, f.depth[i], &phys.walls)
}

/// Pass B: acceleration of every fluid particle (eq. 11 with artificial viscosity,
/// the chosen viscosity operator, the wall force of `B` and the body force).
/// Entries for boundary particles are set to zero. The energy terms of the same pass
/// are computed and dropped; the solver calls [`momentum_and_heating`].
pub fn momentum<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    dv: &mut [Vector<T, D>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    dv.par_chunks_mut(CHUNK)
        .zip(lists.par_iter())
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, (dv, list))| {
            for (k, dv_i) in dv.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                *dv_i = if i < f.n_fluid {
                    pass_b_particle::<T, D, K, B, V, false>(f, phys, i, list.split(k)).0
                } else {
                    Vector::zeros()
                };
            }
        });
}

/// Pass B with its energy terms: as [`momentum`], and for every fluid particle its
/// heating rate `du/dt` (SPEC eq. 29, made pairwise consistent); entries for
/// boundary particles are zero. `sums` gets each chunk's [`ChunkSums`] (one entry
/// per list chunk), the fluid particles' [`WallPower`] among them.
pub fn momentum_and_heating<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    dv: &mut [Vector<T, D>],
    du: &mut [T],
    sums: &mut [ChunkSums<T>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    dv.par_chunks_mut(CHUNK)
        .zip(du.par_chunks_mut(CHUNK))
        .zip(lists.par_iter().zip(sums.par_iter_mut()))
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, ((dv, du), (list, sums)))| {
            let mut chunk = ChunkSums::default();
            for (k, (dv_i, du_i)) in dv.iter_mut().zip(du.iter_mut()).enumerate() {
                let i = c * CHUNK + k;
                (*dv_i, *du_i) = if i < f.n_fluid {
                    let (a, heat, _) =
                        pass_b_particle::<T, D, K, B, V, false>(f, phys, i, list.split(k));
                    chunk.add_fluid(f, i, &a, &heat.walls);
                    (a, heat.du)
                } else {
                    chunk.bounds.add_boundary(f, i);
                    (Vector::zeros(), T::zero())
                };
            }
            *sums = chunk;
        });
}

/// Passes A and B fused, for viscosity operators that need no strain rate
/// (`V::NEEDS_STRAIN` false): one sweep over the lists gives `dρ/dt` for every
/// particle and, for every fluid particle, what [`momentum_and_heating`] gives. The
/// pair geometry is evaluated once instead of twice. Every output has the same bits
/// as the two passes give for `Inviscid`; for the Laplacian, pass A batches fluid
/// pairs in lanes and pass B does not, so `dρ/dt` agrees only to round-off.
///
/// # Panics
/// When `V` needs the strain rate: pass B would read strain rates pass A has not
/// written yet.
#[allow(clippy::too_many_arguments)]
pub fn continuity_momentum_and_heating<T, const D: usize, K, B, V>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    drho: &mut [T],
    dv: &mut [Vector<T, D>],
    du: &mut [T],
    sums: &mut [ChunkSums<T>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    assert!(
        !V::NEEDS_STRAIN,
        "the fused pass cannot compute strain rates"
    );
    drho.par_chunks_mut(CHUNK)
        .zip(dv.par_chunks_mut(CHUNK))
        .zip(du.par_chunks_mut(CHUNK))
        .zip(lists.par_iter().zip(sums.par_iter_mut()))
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, (((drho, dv), du), (list, sums)))| {
            let mut chunk = ChunkSums::default();
            let outputs = drho.iter_mut().zip(dv.iter_mut()).zip(du.iter_mut());
            for (k, ((drho_i, dv_i), du_i)) in outputs.enumerate() {
                let i = c * CHUNK + k;
                (*drho_i, *dv_i, *du_i) = if i < f.n_fluid {
                    let (a, heat, d) =
                        pass_b_particle::<T, D, K, B, V, true>(f, phys, i, list.split(k));
                    chunk.add_fluid(f, i, &a, &heat.walls);
                    (d, a, heat.du)
                } else {
                    // Pass A reads of `V` only whether it needs the strain rate, so
                    // every such operator shares the `Inviscid` copy (same bits).
                    let (d, _) = pass_a_particle::<T, D, K, B, Inviscid>(f, phys, i, list.split(k));
                    chunk.bounds.add_boundary(f, i);
                    (d, Vector::zeros(), T::zero())
                };
            }
            *sums = chunk;
        });
}

/// What the time-step limits need from a set of particles, gathered by pass B for
/// each chunk of the lists ([`ChunkSums`]): the smallest fluid smoothing length, the
/// largest signal speed `c + |v|` (boundary particles count with `|v| = 0`) and the
/// largest fluid `|dv/dt|²`. Minima and maxima are exact, so the chunks combine to
/// the same bits in any grouping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepBounds<T> {
    /// Smallest fluid `h` \[m\].
    pub h_min: T,
    /// Largest `c + |v|` \[m/s\].
    pub signal: T,
    /// Largest fluid `|dv/dt|²` \[m²/s⁴\].
    pub acc2: T,
}

impl<T: Real> Default for StepBounds<T> {
    /// The bounds of no particle: `h_min` the largest finite value, the others 0.
    fn default() -> Self {
        Self {
            h_min: T::MAX,
            signal: T::zero(),
            acc2: T::zero(),
        }
    }
}

impl<T: Real> StepBounds<T> {
    /// Takes in fluid particle `i` with acceleration `dv`.
    #[inline(always)]
    pub fn add_fluid<const D: usize>(&mut self, f: &Fields<'_, T, D>, i: usize, dv: &Vector<T, D>) {
        self.h_min = self.h_min.min(f.h[i]);
        self.signal = self.signal.max(f.c[i] + f.v[i].norm());
        self.acc2 = self.acc2.max(dv.norm_squared());
    }

    /// Takes in boundary particle `i`.
    #[inline(always)]
    pub fn add_boundary<const D: usize>(&mut self, f: &Fields<'_, T, D>, i: usize) {
        self.signal = self.signal.max(f.c[i]);
    }

    /// The bounds of both sets.
    pub fn merge(self, other: Self) -> Self {
        Self {
            h_min: self.h_min.min(other.h_min),
            signal: self.signal.max(other.signal),
            acc2: self.acc2.max(other.acc2),
        }
    }
}

/// What pass B gathers for each chunk of the lists, so that neither Δt nor the energy
/// budget needs a sweep of its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChunkSums<T> {
    /// The chunk's time-step bounds.
    pub bounds: StepBounds<T>,
    /// The chunk's `Σ m_i w_i` over its fluid particles' [`WallPower`] `w_i`, in
    /// particle order ([`WallPower::book`]) \[W\]: the energy accounts' rates,
    /// moving, exchange and Lennard-Jones. The implicit viscosity step adds its own
    /// terms to them.
    pub wall_rate: [f64; 3],
}

impl<T: Real> Default for ChunkSums<T> {
    /// The sums of no particle.
    fn default() -> Self {
        Self {
            bounds: StepBounds::default(),
            wall_rate: [0.0; 3],
        }
    }
}

impl<T: Real> ChunkSums<T> {
    /// Takes in fluid particle `i` with acceleration `dv` and wall power `power`.
    #[inline(always)]
    pub fn add_fluid<const D: usize>(
        &mut self,
        f: &Fields<'_, T, D>,
        i: usize,
        dv: &Vector<T, D>,
        power: &WallPower<T>,
    ) {
        self.bounds.add_fluid(f, i, dv);
        power.book(f.m[i], &mut self.wall_rate);
    }
}

/// What the walls give one fluid particle, per unit mass \[W/kg\], split the way the
/// energy budget books it (see [`crate::solver::EnergyBudget`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallPower<T> {
    /// `Σ_B a_iB · v_B`: the power of every wall-particle force (Lennard-Jones
    /// included) at the wall's own velocity; nonzero only at moving walls (the gate).
    pub moving: T,
    /// `Σ_B ½ a_iB · v_iB` over the pressure, artificial-viscosity and viscous forces:
    /// the wall particle's half of the pair's heating, which the wall keeps. Booked as
    /// work on the fluid so that the fluid's budget closes.
    pub exchange: T,
    /// `Σ_B −a_iB^LJ · v_iB`: the rate of change of the Lennard-Jones potential.
    pub lennard_jones: T,
}

impl<T: Real> WallPower<T> {
    /// Adds the power of a particle of mass `m` to the rates `rate` \[W\] (moving,
    /// exchange, Lennard-Jones), in f64.
    #[inline(always)]
    pub fn book(&self, m: T, rate: &mut [f64; 3]) {
        let m = m.to_f64();
        rate[0] += m * self.moving.to_f64();
        rate[1] += m * self.exchange.to_f64();
        rate[2] += m * self.lennard_jones.to_f64();
    }
}

/// The energy side of one fluid particle's pass-B sum.
#[derive(Clone, Copy, Debug, Default)]
struct Heating<T> {
    du: T,
    walls: WallPower<T>,
}

impl<T: Real> Heating<T> {
    /// Books one pair. `a_diss` is the acceleration of i by j's pressure, artificial
    /// viscosity and viscous forces, `a_wall` the wall force (Lennard-Jones), `v_ij`
    /// the true relative velocity (not the extrapolated one the viscous terms see)
    /// and `v_j` the velocity of j. Each pair heats each of its particles by half of
    /// the work its forces take from the relative motion, `−a_diss · v_ij m_i`; for a
    /// wall pair, the wall's half and the work at the wall's velocity go to
    /// [`WallPower`].
    #[inline(always)]
    fn add<const D: usize>(
        &mut self,
        a_diss: &Vector<T, D>,
        a_wall: &Vector<T, D>,
        v_ij: &Vector<T, D>,
        v_j: &Vector<T, D>,
        boundary_j: bool,
    ) {
        let half_work = a_diss.dot(v_ij) * T::lit(0.5);
        self.du -= half_work;
        if boundary_j {
            self.walls.moving += (a_diss + a_wall).dot(v_j);
            self.walls.exchange += half_work;
            self.walls.lennard_jones -= a_wall.dot(v_ij);
        }
    }
}

/// Pairs per batch of the fluid–fluid lane paths of passes A and B.
const LANES: usize = 4;

/// The neighbours `j` of one lane batch of [`StrainLanes`] or [`FluidLanes`],
/// added one at a time or [`LANES`] at once.
struct LaneIndices {
    len: usize,
    j: [usize; LANES],
}

impl LaneIndices {
    fn new() -> Self {
        Self {
            len: 0,
            j: [0; LANES],
        }
    }

    /// Adds neighbour `j`; true when the batch is full.
    #[inline(always)]
    fn push(&mut self, j: usize) -> bool {
        self.j[self.len] = j;
        self.len += 1;
        self.len == LANES
    }

    /// Fills the batch with the [`LANES`] neighbours of `run`.
    #[inline(always)]
    fn fill(&mut self, run: &[u32]) {
        self.j = std::array::from_fn(|l| run[l] as usize);
        self.len = LANES;
    }

    /// The batch's indices, unused lanes set to `i` (a coincident pair, which adds
    /// exact zeros), and the batch emptied.
    #[inline(always)]
    fn take(&mut self, i: usize) -> [usize; LANES] {
        for l in self.len..LANES {
            self.j[l] = i;
        }
        self.len = 0;
        self.j
    }
}

/// Fluid neighbours of particle `i` of one smoothing length `h_ij` (`i`'s own, or
/// that of [`OtherSmoothing`]), batched [`LANES`] at a time: each batch's data is
/// loaded into per-lane values and the pair terms (square root and divisions
/// included) run as vector instructions. Unused lanes hold `i` itself, a coincident
/// pair, which adds exact zeros.
struct FluidLanes<T, const D: usize> {
    batch: LaneIndices,
    // Per-lane sums: density rate, acceleration, heating.
    drho: [T; LANES],
    acc: [[T; LANES]; D],
    du: [T; LANES],
}

/// What every pair of particle `i` shares in [`FluidLanes`].
#[derive(Clone, Copy)]
struct LaneConstants<T, const D: usize> {
    i: usize,
    stress: Tensor<T, D>,
    mu: T,
    x: Vector<T, D>,
    v: Vector<T, D>,
    smoothing: LaneSmoothing<T>,
    rho: T,
    c: T,
    pressure_term: T,
    alpha: T,
    beta: T,
}

/// The constants of a lane batch that depend on its pairs' `h_ij`: `h_ij` itself,
/// the [`coincidence_radius`] and the softening `ε² h_ij²` of Π_ij.
#[derive(Clone, Copy)]
struct LaneSmoothing<T> {
    h: T,
    coincident: T,
    softening: T,
}

impl<T: Real> LaneSmoothing<T> {
    fn new(h_ij: T, epsilon2: T) -> Self {
        Self {
            h: h_ij,
            coincident: coincidence_radius(h_ij),
            softening: epsilon2 * h_ij * h_ij,
        }
    }
}

impl<T: Real, const D: usize> FluidLanes<T, D> {
    fn new() -> Self {
        let zero = [T::zero(); LANES];
        Self {
            batch: LaneIndices::new(),
            drho: zero,
            acc: [zero; D],
            du: zero,
        }
    }

    /// Adds the batch's pair terms to the lane sums and empties it; with `tensor`
    /// (a constant where it is inlined), the viscous stress term of
    /// [`crate::viscosity::DeviatoricStress`] too.
    #[inline(always)]
    fn flush<K: Kernel>(
        &mut self,
        f: &Fields<'_, T, D>,
        kernel: &KernelAt<T, D, K>,
        k: &LaneConstants<T, D>,
        tensor: bool,
    ) {
        let half = T::lit(0.5);
        let j = self.batch.take(k.i);
        let geo = lane_geometry(f, kernel, &k.x, &k.v, &j, k.smoothing.coincident);
        let (x_ij, v_ij) = (&geo.x_ij, &geo.v_ij);
        let rho = j.map(|j| f.rho[j]);
        let c = j.map(|j| f.c[j]);
        let pt = j.map(|j| f.pressure_term[j]);
        let m = j.map(|j| f.m[j]);
        let mut stress = [[[T::zero(); LANES]; D]; D];
        if tensor {
            // σ_j into lanes, then σ_i + σ_j lane-wise (as vector additions).
            for (l, &j) in j.iter().enumerate() {
                let s_j = &f.stress[j];
                for a in 0..D {
                    for b in 0..D {
                        stress[a][b][l] = s_j[(a, b)];
                    }
                }
            }
            for (a, row) in stress.iter_mut().enumerate() {
                for (b, lanes) in row.iter_mut().enumerate() {
                    for s in lanes {
                        *s = k.stress[(a, b)] + *s;
                    }
                }
            }
        }
        for l in 0..LANES {
            let (r2, vr, g) = (geo.r2[l], geo.vr[l], geo.g[l]);
            let v_grad = vr * g;
            self.drho[l] += m[l] * v_grad;
            // Π_ij as in `pass_b_particle`.
            let hv = k.smoothing.h * vr.min(T::zero());
            let softened = r2 + k.smoothing.softening;
            let c_mean = (k.c + c[l]) * half;
            let rho_mean = (k.rho + rho[l]) * half;
            let pi =
                hv * (k.beta * hv - k.alpha * c_mean * softened) / (softened * softened * rho_mean);
            let s = m[l] * (k.pressure_term + pt[l] + pi);
            for (acc, x) in self.acc.iter_mut().zip(x_ij) {
                acc[l] -= x[l] * (g * s);
            }
            // Half the work of the pair force on the relative motion heats i.
            self.du[l] += s * v_grad * half;
            if tensor {
                // (σ_i/ρ_i² + σ_j/ρ_j²) ∇_i W m_j µ.
                let scale = m[l] * k.mu;
                let mut work = T::zero();
                for a in 0..D {
                    let mut row = T::zero();
                    for b in 0..D {
                        row += stress[a][b][l] * (x_ij[b][l] * g);
                    }
                    let a_visc = row * scale;
                    self.acc[a][l] += a_visc;
                    work += a_visc * v_ij[a][l];
                }
                self.du[l] -= work * half;
            }
        }
    }

    /// The lane sums, added in a fixed order.
    #[inline(always)]
    fn totals(&self) -> (T, Vector<T, D>, T) {
        let sum = |v: &[T; LANES]| v.iter().fold(T::zero(), |a, &b| a + b);
        (
            sum(&self.drho),
            Vector::from_fn(|a, _| sum(&self.acc[a])),
            sum(&self.du),
        )
    }
}

#[inline(never)]
fn pass_b_particle<T, const D: usize, K, B, V, const CONTINUITY: bool>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (Vector<T, D>, Heating<T>, T)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    if f.simd.allows_wide() {
        pass_b_wide::<T, D, K, B, V, CONTINUITY>(f, phys, i, neighbours)
    } else {
        pass_b_baseline::<T, D, K, B, V, CONTINUITY>(f, phys, i, neighbours)
    }
}

/// [`pass_b_body`] compiled for AVX2 and FMA, run where the CPU has them. On a CPU
/// without them the dispatcher's default copy runs [`pass_b_baseline`], so the
/// baseline code is compiled once, not once here and once there.
#[multiversion(targets("x86_64+avx2+fma"))]
fn pass_b_wide<T, const D: usize, K, B, V, const CONTINUITY: bool>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (Vector<T, D>, Heating<T>, T)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    match_target! {
        "x86_64+avx2+fma" => pass_b_body::<T, D, K, B, V, CONTINUITY>(f, phys, i, neighbours),
        _ => pass_b_baseline::<T, D, K, B, V, CONTINUITY>(f, phys, i, neighbours),
    }
}

/// [`pass_b_body`] for the target's baseline instruction set.
#[inline(never)]
fn pass_b_baseline<T, const D: usize, K, B, V, const CONTINUITY: bool>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: (&[u32], usize),
) -> (Vector<T, D>, Heating<T>, T)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    pass_b_body::<T, D, K, B, V, CONTINUITY>(f, phys, i, neighbours)
}

#[inline(always)]
fn pass_b_body<T, const D: usize, K, B, V, const CONTINUITY: bool>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    (neighbours, same_h): (&[u32], usize),
) -> (Vector<T, D>, Heating<T>, T)
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
    V: ViscosityOperator,
{
    let f = &f.resliced();
    let half = T::lit(0.5);
    let av = phys.av;
    let epsilon2 = av.epsilon * av.epsilon;
    let x_i = f.x[i];
    let v_i = f.v[i];
    let h_i = f.h[i];
    let mut kernels = PairKernels::<T, D, K>::new(h_i);
    let rho_i = f.rho[i];
    let c_i = f.c[i];
    let p_i = f.pressure_term[i];
    let zero_stress = Tensor::<T, D>::zeros();
    let stress_i = if V::NEEDS_STRAIN {
        &f.stress[i]
    } else {
        &zero_stress
    };
    let mut wall_distance = WallDistance::new();
    let mut acc = Vector::<T, D>::zeros();
    let mut heat = Heating::default();
    // With `CONTINUITY` (the fused pass), the density rate of the same pairs, summed
    // as pass A sums it when both batch the same pairs; unused otherwise (the lanes
    // still add it: one multiply-add per pair).
    let mut drho = T::zero();
    // Without viscous terms or with the stress tensor, fluid neighbours go through
    // `FluidLanes`: those of i's own h in `lanes`, those of another h in `other_lanes`.
    let batched = f.lanes && !V::NEEDS_VELOCITY;
    let tensor = V::NEEDS_STRAIN;
    let mut lanes = FluidLanes::<T, D>::new();
    let mut other_lanes = FluidLanes::<T, D>::new();
    let lane_kernel = K::at::<T, D>(h_i);
    let mut other = OtherSmoothing::new(h_i, lane_kernel);
    let lane_constants = LaneConstants {
        i,
        stress: *stress_i,
        mu: phys.mu,
        x: x_i,
        v: v_i,
        smoothing: LaneSmoothing::new(h_i, epsilon2),
        rho: rho_i,
        c: c_i,
        pressure_term: p_i,
        alpha: av.alpha,
        beta: av.beta,
    };
    let mut other_constants = lane_constants;
    // As in pass A: the leading neighbours of i's own h go to the lanes untested.
    let (same, rest) = neighbours.split_at(if batched { same_h } else { 0 });
    let mut runs = same.chunks_exact(LANES);
    for run in &mut runs {
        lanes.batch.fill(run);
        lanes.flush(f, &lane_kernel, &lane_constants, tensor);
    }
    for &j in runs.remainder() {
        lanes.batch.push(j as usize);
    }
    for &j in rest {
        let j = j as usize;
        if batched && j < f.n_fluid {
            let h_j = f.h[j];
            if h_j == h_i {
                if lanes.batch.push(j) {
                    lanes.flush(f, &lane_kernel, &lane_constants, tensor);
                }
                continue;
            }
            if other.differs(h_j) {
                if other_lanes.batch.len > 0 {
                    other_lanes.flush(f, &other.kernel, &other_constants, tensor);
                }
                other.switch(h_i, h_j);
                other_constants.smoothing = LaneSmoothing::new(other.h_ij, epsilon2);
            }
            if other_lanes.batch.push(j) {
                other_lanes.flush(f, &other.kernel, &other_constants, tensor);
            }
            continue;
        }
        let Some(Pair {
            x_ij,
            r2,
            r,
            h_ij,
            grad,
        }) = pair::<T, D, K>(f, &x_i, h_i, &mut kernels, j)
        else {
            continue;
        };
        let rho_j = f.rho[j];
        let v_ij = v_i - f.v[j];
        let m_j = f.m[j];
        if CONTINUITY {
            drho += m_j * v_ij.dot(&grad);
        }
        // Monaghan's Π_ij = (−α c̄ µ + β µ²)/ρ̄ with µ = h vr/(r² + ε²h²) for
        // approaching pairs (vr < 0), else 0. With vr clamped to ≤ 0 and the two
        // divisions merged it needs no branch (approaching and receding neighbours
        // alternate unpredictably) and one division:
        // Π = h vr (β h vr − α c̄ (r² + ε²h²)) / ((r² + ε²h²)² ρ̄).
        let hv = h_ij * v_ij.dot(&x_ij).min(T::zero());
        let softened = r2 + epsilon2 * h_ij * h_ij;
        let c_mean = (c_i + f.c[j]) * half;
        let rho_mean = (rho_i + rho_j) * half;
        let pi_ij =
            hv * (av.beta * hv - av.alpha * c_mean * softened) / (softened * softened * rho_mean);
        let a_pressure = grad * (m_j * (p_i + f.pressure_term[j] + pi_ij));
        acc -= a_pressure;
        let mut a_diss = -a_pressure;
        let boundary_j = j >= f.n_fluid;
        if V::NEEDS_STRAIN || V::NEEDS_VELOCITY {
            let v_visc = if V::NEEDS_VELOCITY && boundary_j {
                let d_a = if B::NEEDS_WALL_DISTANCE {
                    wall_distance.of(f, &x_i, j)
                } else {
                    T::zero()
                };
                B::viscous_relative_velocity(&v_i, &f.v[j], d_a, f.depth[j], &phys.walls)
            } else {
                v_ij
            };
            let pair = ViscousPair {
                x_ij: &x_ij,
                grad_w: &grad,
                r2,
                h_ij,
                v_ij: v_visc,
                rho_i,
                rho_j,
                m_j,
                stress_i,
                stress_j: if V::NEEDS_STRAIN {
                    &f.stress[j]
                } else {
                    &zero_stress
                },
            };
            let a_visc = V::acceleration(&pair, phys.mu);
            acc += a_visc;
            a_diss += a_visc;
        }
        let a_wall = if boundary_j {
            let a = B::wall_acceleration(&x_ij, r, &phys.walls);
            acc += a;
            a
        } else {
            Vector::zeros()
        };
        heat.add(&a_diss, &a_wall, &v_ij, &f.v[j], boundary_j);
    }
    if batched {
        if lanes.batch.len > 0 {
            lanes.flush(f, &lane_kernel, &lane_constants, tensor);
        }
        if other_lanes.batch.len > 0 {
            other_lanes.flush(f, &other.kernel, &other_constants, tensor);
        }
        for batch in [&lanes, &other_lanes] {
            let (lane_drho, lane_acc, lane_du) = batch.totals();
            drho += lane_drho;
            acc += lane_acc;
            heat.du += lane_du;
        }
    }
    (acc + phys.body_force, heat, drho)
}

/// Renormalised strain rates of boundary particles (Morris walls, tensor viscosity).
///
/// Pass A gives a boundary particle `B` the strain `Σ_a V_a v_aB ⊗ ∇_B W` over its
/// fluid neighbours only, with `v_aB` the no-slip extrapolation. Its support is cut
/// by the wall, so even a linear velocity field comes out short, by the fraction of
/// the support that lies in the fluid (about half for the first wall layer, less
/// deeper in). The fluid next to the wall then feels a stress divergence that is
/// wrong by O(σ/h), which grows as dx shrinks. Here the gradient is divided by the
/// moment matrix of the same sum, `M = −Σ_a V_a x_Ba ⊗ ∇_B W`, which makes it exact
/// for linear fields (`M = I` for a full support). A particle whose `M` is nearly
/// singular (too few fluid neighbours to span the space) gets zero strain.
pub fn renormalised_boundary_strain<T, const D: usize, K, B>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    strain: &mut [Tensor<T, D>],
    stress: &mut [Tensor<T, D>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
{
    strain
        .par_chunks_mut(CHUNK)
        .zip(stress.par_chunks_mut(CHUNK))
        .zip(lists.par_iter())
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, ((strain, stress), list))| {
            for (k, (strain_i, stress_i)) in strain.iter_mut().zip(stress.iter_mut()).enumerate() {
                let i = c * CHUNK + k;
                if i >= f.n_fluid {
                    let s = boundary_strain_particle::<T, D, K, B>(f, phys, i, list.of(k));
                    *strain_i = s;
                    *stress_i = s / (f.rho[i] * f.rho[i]);
                }
            }
        });
}

#[inline(never)]
fn boundary_strain_particle<T, const D: usize, K, B>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: &[u32],
) -> Tensor<T, D>
where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
{
    let x_i = f.x[i];
    let h_i = f.h[i];
    let mut kernels = PairKernels::<T, D, K>::new(h_i);
    let mut grad_v = Tensor::<T, D>::zeros();
    let mut moment = Tensor::<T, D>::zeros();
    for &j in neighbours {
        let j = j as usize;
        let Some(Pair { x_ij, grad, .. }) = pair::<T, D, K>(f, &x_i, h_i, &mut kernels, j) else {
            continue;
        };
        let volume = f.m[j] / f.rho[j];
        let v_ji = wall_relative_velocity::<T, D, B>(f, phys, i, j);
        grad_v += (v_ji * volume) * grad.transpose();
        moment -= (x_ij * volume) * grad.transpose();
    }
    let Some(inverse) = well_conditioned_inverse(&moment) else {
        return Tensor::zeros();
    };
    deviatoric(&(grad_v * inverse))
}

/// The inverse of a moment matrix by Gauss–Jordan elimination with partial
/// pivoting, or `None` when a pivot falls below 0.1: the neighbours do not span the
/// space well enough (the full-support matrix is the identity).
fn well_conditioned_inverse<T: Real, const D: usize>(m: &Tensor<T, D>) -> Option<Tensor<T, D>> {
    let mut a = *m;
    let mut inv = Tensor::<T, D>::identity();
    for col in 0..D {
        let pivot = (col..D).max_by(|&r, &s| {
            a[(r, col)]
                .abs()
                .partial_cmp(&a[(s, col)].abs())
                .unwrap_or(std::cmp::Ordering::Equal)
        })?;
        let p = a[(pivot, col)];
        // NaN pivots fail the comparison too.
        if p.abs().partial_cmp(&T::lit(0.1)) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        a.swap_rows(col, pivot);
        inv.swap_rows(col, pivot);
        for k in 0..D {
            a[(col, k)] /= p;
            inv[(col, k)] /= p;
        }
        for r in 0..D {
            if r != col {
                let factor = a[(r, col)];
                for k in 0..D {
                    let (ack, ick) = (a[(col, k)], inv[(col, k)]);
                    a[(r, k)] -= factor * ack;
                    inv[(r, k)] -= factor * ick;
                }
            }
        }
    }
    Some(inv)
}

/// The pair coefficients of the Morris et al. (1997) Laplacian viscosity, for the
/// implicit viscosity step: for every fluid particle `i` and every entry `j` of its
/// neighbour list, the `c_ij` with which pass B's viscous acceleration reads
/// `Σ_j c_ij (v_i − v_j)`, `v_j` the wall's velocity for a boundary particle `j`, whose
/// wall factor `β` ([`BoundaryModel::viscous_wall_factor`]) is folded into `c_ij`.
/// `coefficients[c]` runs parallel to `lists[c].list`; entries of boundary particles
/// and of coincident pairs are zero. A gather, like the passes.
pub fn laplacian_coefficients<T, const D: usize, K, B>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    lists: &[ChunkNeighbours],
    coefficients: &mut [Vec<T>],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
{
    coefficients
        .par_iter_mut()
        .zip(lists.par_iter())
        .enumerate()
        .with_max_len(1)
        .for_each(|(c, (coefficients, list))| {
            for k in 0..list.start.len().saturating_sub(1) {
                let i = c * CHUNK + k;
                let range = list.start[k] as usize..list.start[k + 1] as usize;
                let row = &mut coefficients[range];
                if i < f.n_fluid {
                    laplacian_row::<T, D, K, B>(f, phys, i, list.of(k), row);
                } else {
                    row.fill(T::zero());
                }
            }
        });
}

#[inline(never)]
fn laplacian_row<T, const D: usize, K, B>(
    f: &Fields<'_, T, D>,
    phys: &Physics<T, D>,
    i: usize,
    neighbours: &[u32],
    row: &mut [T],
) where
    T: Real,
    K: Kernel,
    B: BoundaryModel,
{
    let x_i = f.x[i];
    let h_i = f.h[i];
    let mut kernels = PairKernels::<T, D, K>::new(h_i);
    let rho_i = f.rho[i];
    let zero_stress = Tensor::<T, D>::zeros();
    let mut wall_distance = WallDistance::new();
    for (c_ij, &j) in row.iter_mut().zip(neighbours) {
        let j = j as usize;
        let Some(Pair {
            x_ij,
            r2,
            h_ij,
            grad,
            ..
        }) = pair::<T, D, K>(f, &x_i, h_i, &mut kernels, j)
        else {
            *c_ij = T::zero();
            continue;
        };
        let pair = ViscousPair {
            x_ij: &x_ij,
            grad_w: &grad,
            r2,
            h_ij,
            v_ij: Vector::zeros(),
            rho_i,
            rho_j: f.rho[j],
            m_j: f.m[j],
            stress_i: &zero_stress,
            stress_j: &zero_stress,
        };
        let c = Morris1997Laplacian::coefficient(&pair, phys.mu);
        *c_ij = if j >= f.n_fluid {
            let d_a = if B::NEEDS_WALL_DISTANCE {
                wall_distance.of(f, &x_i, j)
            } else {
                T::zero()
            };
            c * B::viscous_wall_factor(d_a, f.depth[j], &phys.walls)
        } else {
            c
        };
    }
}
