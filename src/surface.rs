//! Free-surface detection after Dilts (2000), and the settings of the surface
//! treatment (SPEC §7).
//!
//! Dilts, G. A. (2000), "Moving least-squares particle hydrodynamics II: conservation
//! and boundaries", Int. J. Numer. Meth. Engng 48: a fluid particle `i` lies on the
//! free surface when part of its circle (2-D) or sphere (3-D) of radius `r_i` is not
//! covered by the discs (balls) of radius `r_j` around its neighbours.
//!
//! ## Choices
//! - **Radius.** `r_i = h0_i`, the particle's *base* smoothing length (the paper's
//!   "radius h_i"), never the enlarged `h* = k h0` of a surface particle: a radius
//!   that grew with the flag would feed back into the next detection. With the
//!   kernels' support of at least `2h`, every disc that can reach particle `i`'s
//!   circle (`|x_ij| < r_i + r_j = h0_i + h0_j`) is in its neighbour list, whatever
//!   the current (enlarged) smoothing lengths are.
//! - **What covers.** Fluid and boundary neighbours alike. For a boundary model without
//!   wall particles ([`crate::boundary::Reflective`]) the wall boxes themselves cover
//!   whatever part of the circle (sphere) lies inside them, so particles at a wall are
//!   not flagged; models with wall particles are covered by those.
//! - **On a lattice** of spacing `dx` with `h0 = s dx`, a neighbour at distance `d`
//!   covers an arc of half-angle `acos(d / 2 s dx)` centred on its direction. For
//!   `s ≥ 1/√2` the four axial neighbours leave nothing uncovered, and a particle whose
//!   axial neighbour in some direction is missing keeps an uncovered arc around that
//!   direction of half-width `90° − acos(1/2s)` (22.6° at `s = 1.3`, 30° at `s = 1`,
//!   14.5° at `s = 2`): the outermost layer of a lattice body is flagged and nothing
//!   else, for every smoothing ratio from 1 to 2 (tested in `tests/surface.rs`).
//!
//! ## 2-D: exact arc coverage
//! Each neighbour's disc covers one arc of `i`'s circle (or all of it, or none). The
//! arcs are kept as intervals of a *pseudo-angle* (the "diamond angle", a monotone,
//! piecewise-rational function of the direction in `[0, 4)`), so the test needs square
//! roots and divisions but no trigonometry; the union of the intervals is checked by
//! sorting and one sweep. Gaps narrower than `sqrt(ε)` of the float type (about
//! 3·10⁻⁴ rad in f32, 1.5·10⁻⁸ rad in f64) count as covered, so that rounding of
//! positions cannot open a gap where two arcs meet. Interior particles usually stop
//! early: a 64-sector bit mask collects the sectors that some arc covers completely
//! and, once it is full, the circle is covered without any sort; neighbours closer
//! than `r_i` (arcs wider than 120°) are taken first so that it fills soon.
//!
//! ## 3-D: a fixed set of directions
//! The sphere is sampled by [`DIRECTIONS_3D`] points on a generalised spiral
//! (Rakhmanov, Saff & Zhou 1994), the same for every particle. A particle is on the
//! surface when some point `x_i + r_i u_k` lies in no neighbour's ball. Every
//! uncovered point is truly uncovered, so the approximation never flags an interior
//! particle; it can only miss a gap that fits between the points. The spiral's
//! covering radius is 10.3° (every direction on the sphere lies within 10.3° of one of
//! the points), below the narrowest gap of a flat lattice face up to `s = 2` (14.5°;
//! 22.6° at `s = 1.3`). Consecutive spiral points are neighbours on the sphere, so the
//! ball that covered the previous point is tried first and usually covers the next.
//!
//! ## Interior particles are not tested again until they could have changed
//! A particle found interior keeps a budget: half the smallest margin by which its
//! sample points lie inside their balls (in 2-D: a margin its circle is shown to be
//! covered with, by a test with shrunk discs), less how far the particles had moved
//! from the neighbour lists' build at the test. While every particle stays within that
//! budget of its position at the build, no separation can have changed enough to
//! uncover a point, so the particle is interior without a test
//! ([`Dilts2000::detect_since`] gives the proof). The flags are exactly those of a
//! full test; only the work differs.
//!
//! ## Cost and determinism
//! One gather over the neighbour lists, in the lists' fixed chunks, in parallel; each
//! particle writes only its own flag, so the result does not depend on the number of
//! threads. In 2-D the arcs of four discs are computed at once, as vector
//! instructions (in an AVX2 copy where the CPU has it, as for the pair passes: see
//! [`crate::simd`]); each lane runs the operations of one disc, so the flags are the
//! same either way. Scratch space (arcs, nearby balls) is kept per chunk and reused,
//! so steady-state detection allocates nothing.

use crate::boundary::Wall;
use crate::neighbours::{ChunkNeighbours, Periodicity, CHUNK};
use crate::simd::simd_copies;
use crate::simd::Simd;
use crate::{Real, Vector};
use rayon::prelude::*;

/// Number of directions sampling the sphere in 3-D (covering radius 10.3°).
pub const DIRECTIONS_3D: usize = 192;

/// 3-D: the margin, as a fraction of `r_i`, that the search for a ball holding a
/// sample point aims for when budgets are kept ([`Dilts2000::detect_since`]). Where
/// it is reached, a particle tested right after a build keeps its budget (`0.15
/// r_i`) until the lists are built again, after a move of `0.1425 h` (the default
/// skin), for `h ≤ 1.05 r_i`. On a cubic lattice with `h = 1.3 dx` the deepest
/// cover of every point is `0.36 r_i`.
const MARGIN_3D: f64 = 0.3;

/// 2-D: the margin, as a fraction of `r_i`, by which the discs are shrunk in the test
/// that gives an interior particle its budget ([`Dilts2000::detect_since`]).
const MARGIN_2D: f64 = 0.4;

/// The surface treatment of SPEC §7: detection, zero pressure and an enlarged
/// smoothing length `h* = h_factor · h0` for surface particles.
///
/// [`Default`] is off, so a [`Solver`](crate::solver::Solver) built in code behaves as
/// before unless it is switched on; [`SurfaceTreatment::paper`] is the source paper's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceTreatment<T> {
    /// Detect the free surface and treat surface particles.
    pub detect: bool,
    /// `k` of `h* = k h0` for surface particles, `≥ 1` (the paper: 2; 1 keeps h and
    /// only zeroes the pressure).
    pub h_factor: T,
    /// Detect every this many steps (`≥ 1`; 0 counts as 1). In between, the flags of
    /// the last detection stay in force.
    pub every: u64,
}

impl<T: Real> Default for SurfaceTreatment<T> {
    fn default() -> Self {
        Self {
            detect: false,
            h_factor: T::lit(2.0),
            every: 1,
        }
    }
}

impl<T: Real> SurfaceTreatment<T> {
    /// The paper's treatment: detection every step, `h* = 2 h`.
    pub fn paper() -> Self {
        Self {
            detect: true,
            h_factor: T::lit(2.0),
            every: 1,
        }
    }

    /// Whether detection runs at step number `step` (counted from 0).
    pub fn due(&self, step: u64) -> bool {
        self.detect && step.is_multiple_of(self.every.max(1))
    }
}

/// What detection reads.
#[derive(Clone, Copy)]
pub struct SurfaceInput<'a, T: Real, const D: usize> {
    /// Fluid particles come first, `0..n_fluid`; only they are classified.
    pub n_fluid: usize,
    /// Positions \[m\].
    pub x: &'a [Vector<T, D>],
    /// Radius of each particle's circle (sphere) and disc (ball) \[m\]: the base
    /// smoothing length `h0`.
    pub radius: &'a [T],
    /// Wall boxes.
    pub walls: &'a [Wall<T, D>],
    /// Whether the wall boxes cover (for boundary models without wall particles).
    pub walls_cover: bool,
    /// Periodic axes (neighbours across a seam are seen at their minimum image).
    pub periodic: &'a Periodicity<T, D>,
}

/// Per-chunk scratch space, reused from call to call.
#[derive(Clone, Debug, Default)]
struct Scratch<T: Real, const D: usize> {
    /// 2-D: covered pseudo-angle intervals `[start, end]`, none wrapping.
    arcs: Vec<[T; 2]>,
    /// 2-D: the discs of one batch of [`Discs::cover`].
    discs: Discs<T>,
    /// 3-D: the balls that reach the sphere.
    balls: Vec<Ball<T, D>>,
}

/// The Dilts (2000) free-surface detector: exact arc coverage in 2-D, a fixed set of
/// [`DIRECTIONS_3D`] directions in 3-D (see the module docs).
#[derive(Clone, Debug)]
pub struct Dilts2000<T: Real, const D: usize> {
    /// Whether detection may run its AVX2 copy ([`crate::simd`]); the flags are
    /// the same either way.
    pub simd: Simd,
    directions: Vec<Vector<T, D>>,
    scratch: Vec<Scratch<T, D>>,
    /// Per fluid particle (to the end of its chunk): how far every particle may
    /// still move from the anchor before this particle must be tested again
    /// (negative: test it next time).
    budget: Vec<T>,
    /// The anchor's build the budgets count from (`None`: no budgets).
    anchor_build: Option<u64>,
    /// The particle and fluid counts the budgets were recorded for.
    budget_shape: (usize, usize),
    /// Fluid particles tested, and skipped because their budget held, so far.
    pub tests: DetectionCounts,
}

/// How many fluid particles [`Dilts2000`] tested, and how many it skipped because
/// their interior was proven to last (3-D; see [`Dilts2000::detect_since`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DetectionCounts {
    /// Fluid particles whose sphere was tested.
    pub tested: u64,
    /// Fluid particles known to be interior without a test.
    pub skipped: u64,
}

impl DetectionCounts {
    /// `skipped` as a percentage of all the particles looked at (0 for none).
    pub fn skipped_percent(&self) -> f64 {
        let all = self.tested + self.skipped;
        if all == 0 {
            0.0
        } else {
            100.0 * self.skipped as f64 / all as f64
        }
    }
}

/// Positions that every particle's displacement is measured from: the neighbour
/// lists' build ([`crate::neighbours::Neighbours::anchor`]), numbered by the build.
#[derive(Clone, Copy, Debug)]
pub struct Anchor<'a, T: Real, const D: usize> {
    /// Each particle's position at the build, in the particles' current order.
    pub x: &'a [Vector<T, D>],
    /// Which build; budgets from another build are void.
    pub build: u64,
}

impl<T: Real, const D: usize> Default for Dilts2000<T, D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const D: usize> Dilts2000<T, D> {
    /// Heap bytes held: the 3-D directions and the per-chunk scratch.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.directions.capacity() * size_of::<Vector<T, D>>()
            + self.budget.capacity() * size_of::<T>()
            + self.scratch.capacity() * size_of::<Scratch<T, D>>()
            + self
                .scratch
                .iter()
                .map(|s| {
                    s.arcs.capacity() * size_of::<[T; 2]>()
                        + s.balls.capacity() * size_of::<Ball<T, D>>()
                })
                .sum::<usize>()
    }

    /// A detector for dimension `D` (2 or 3).
    pub fn new() -> Self {
        sphlab_dimensions::assert_supported::<D>();
        let directions = if D == 3 {
            spiral_directions(DIRECTIONS_3D)
        } else {
            Vec::new()
        };
        Self {
            simd: Simd::Auto,
            directions,
            scratch: Vec::new(),
            budget: Vec::new(),
            anchor_build: None,
            budget_shape: (0, 0),
            tests: DetectionCounts::default(),
        }
    }

    /// Forgets every budget, so that the next detection tests every particle: for
    /// when positions changed in a way the anchor does not record.
    pub fn forget(&mut self) {
        self.anchor_build = None;
    }

    /// The unit directions that sample the sphere (3-D; empty in 2-D).
    pub fn directions(&self) -> &[Vector<T, D>] {
        &self.directions
    }

    /// Classifies every particle: `surface[i]` is `true` for a fluid particle on the
    /// free surface, `false` for an interior fluid particle and for every boundary
    /// particle. `lists` are the neighbour lists in [`CHUNK`]s, as
    /// [`Neighbours::chunks`](crate::neighbours::Neighbours::chunks), built with
    /// smoothing lengths at least `radius` and a support of at least `2h`.
    ///
    /// Runs on the current rayon pool. Tests every fluid particle and forgets the
    /// budgets of [`Self::detect_since`].
    pub fn detect(
        &mut self,
        input: &SurfaceInput<'_, T, D>,
        lists: &[ChunkNeighbours],
        surface: &mut [bool],
    ) {
        self.detect_since(input, lists, None, surface);
    }

    /// [`Self::detect`], with the same flags, but a fluid particle found interior is
    /// not tested again while no particle can have moved far enough from `anchor`
    /// to open a gap in its circle (sphere).
    ///
    /// **Why the flags are the same.** When particle `i` is found interior, each
    /// sample point `x_i + r_i u` lies in some neighbour's ball `|p − x_j| ≤ r_j`;
    /// the test records the smallest margin `s_i = min_u (r_j − |p − x_j|)` over the
    /// points, and `M_c`, the largest distance of any particle from its anchor
    /// position at that moment. At a later detection with the largest distance `M`,
    /// every particle is within `M_c + M` of where it was at the test, so each
    /// separation `x_j − x_i` has changed by at most `2 (M_c + M)`, and every point
    /// is still inside the same ball while `2 (M_c + M) < s_i`. The particle is then
    /// interior without a test. The margin is taken as `σ / 2 r_j` from `σ = r_j² −
    /// |p − x_j|²` (a lower bound of `r_j − |p − x_j|`), less a round-off allowance
    /// of `64 ε r_i`. A particle next to a covering wall box
    /// ([`SurfaceInput::walls_cover`]) gets no margin and is tested every time.
    ///
    /// **2-D.** The exact arc test gives no margin, so the particle is first tested
    /// with every disc shrunk by `m = 0.4 r_i`: covered so, each point of the
    /// circle lies at least `m` inside a full disc, and the same argument holds with
    /// `s_i = m` (less `4 √ε r_i` for the test's gap tolerance). A particle that
    /// fails it gets the exact test and no budget. With covering wall boxes every
    /// particle gets the exact test only.
    ///
    /// Budgets are kept per particle and void when the anchor's build changes, when
    /// `anchor` is `None` or does not match the particles, and after
    /// [`Self::forget`]; a distance that is not finite voids them too. Which
    /// particles are skipped depends on the positions only, never on the thread
    /// count. Without an anchor this is [`Self::detect`], at its cost.
    ///
    /// On entry `surface` should hold the flags of the previous call: a particle
    /// flagged then gets the plain test at once, without the search for a margin
    /// (it seldom has one). The flags written do not depend on what it held.
    pub fn detect_since(
        &mut self,
        input: &SurfaceInput<'_, T, D>,
        lists: &[ChunkNeighbours],
        anchor: Option<Anchor<'_, T, D>>,
        surface: &mut [bool],
    ) {
        if self.scratch.len() < lists.len() {
            self.scratch.resize_with(lists.len(), Scratch::default);
        }
        let n = input.x.len();
        let shape = (n, input.n_fluid);
        let anchor = anchor.filter(|a| a.x.len() == n);
        let moved = anchor.and_then(|a| largest_displacement(input.x, a.x, input.periodic));
        let budgets = Budgets {
            keep: moved.is_some() && (D == 3 || !input.walls_cover),
            moved: moved.unwrap_or(T::zero()),
            valid: moved.is_some()
                && self.anchor_build == anchor.map(|a| a.build)
                && self.budget_shape == shape,
        };
        self.anchor_build = moved.and(anchor.map(|a| a.build));
        self.budget_shape = shape;
        // Only the chunks that hold fluid particles are tested; the rest are walls.
        let fluid_end = (input.n_fluid.div_ceil(CHUNK) * CHUNK).min(n);
        let (surface, walls) = surface.split_at_mut(fluid_end.min(surface.len()));
        walls.fill(false);
        self.budget.resize(fluid_end, -T::one());
        let directions = &self.directions;
        let wide = self.simd.allows_wide();
        let (tested, skipped) = surface
            .par_chunks_mut(CHUNK)
            .zip(self.budget.par_chunks_mut(CHUNK))
            .zip(lists.par_iter())
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .with_max_len(1)
            .map(|(c, (((flags, budget), list), scratch))| {
                let chunk = Chunk {
                    c,
                    flags,
                    budget,
                    list,
                    scratch,
                };
                flag_chunk_copies(wide, input, chunk, directions, budgets)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        self.tests.tested += tested;
        self.tests.skipped += skipped;
    }
}

/// The largest distance (minimum image) of a particle from its anchor position, or
/// `None` when one is not finite.
fn largest_displacement<T: Real, const D: usize>(
    x: &[Vector<T, D>],
    anchor: &[Vector<T, D>],
    periodic: &Periodicity<T, D>,
) -> Option<T> {
    // A NaN fails `<=` and is kept, so it reaches the final check.
    let larger = |a: T, b: T| if b <= a { a } else { b };
    let largest = x
        .par_chunks(CHUNK)
        .zip(anchor.par_chunks(CHUNK))
        .map(|(xs, ax)| {
            xs.iter().zip(ax).fold(T::zero(), |m, (xi, ai)| {
                larger(m, periodic.separation(xi, ai).norm_squared())
            })
        })
        .reduce(T::zero, larger);
    largest.is_finite().then(|| largest.sqrt())
}

/// What one detection does with the budgets of [`Dilts2000::detect_since`].
#[derive(Clone, Copy)]
struct Budgets<T> {
    /// The largest distance of any particle from its anchor position now.
    moved: T,
    /// Whether the stored budgets count from this anchor.
    valid: bool,
    /// Whether budgets are worth recording (there is an anchor; in 2-D, no wall box
    /// covers).
    keep: bool,
}

/// The particles of chunk `c` of one detection: their flags, budgets, neighbour
/// lists and the chunk's scratch space.
struct Chunk<'a, T: Real, const D: usize> {
    c: usize,
    flags: &'a mut [bool],
    budget: &'a mut [T],
    list: &'a ChunkNeighbours,
    scratch: &'a mut Scratch<T, D>,
}

simd_copies! {
    /// [`flag_chunk_any`] for one chunk, in its AVX2 copy where `wide` allows it.
    fn flag_chunk_copies[T: Real, const D: usize](
        input: &SurfaceInput<'_, T, D>,
        chunk: Chunk<'_, T, D>,
        directions: &[Vector<T, D>],
        budgets: Budgets<T>,
    ) -> (u64, u64) where [] { flag_chunk_any::<T, D> }
}

/// [`flag_chunk`] with the separation for the input's periodic axes.
#[inline(always)]
fn flag_chunk_any<T: Real, const D: usize>(
    input: &SurfaceInput<'_, T, D>,
    chunk: Chunk<'_, T, D>,
    directions: &[Vector<T, D>],
    budgets: Budgets<T>,
) -> (u64, u64) {
    // Without periodic axes the separation is a plain difference, with no test per
    // axis and neighbour.
    if input.periodic.any() {
        flag_chunk(input, chunk, directions, budgets, |a, b| {
            input.periodic.separation(a, b)
        })
    } else {
        flag_chunk(input, chunk, directions, budgets, |a, b| a - b)
    }
}

/// [`Dilts2000::detect_since`] for the particles of one chunk. `separation` gives
/// `x_i − x_j` (minimum image on periodic axes). Returns how many fluid particles
/// it tested and how many it skipped.
#[inline(always)]
fn flag_chunk<T: Real, const D: usize>(
    input: &SurfaceInput<'_, T, D>,
    chunk: Chunk<'_, T, D>,
    directions: &[Vector<T, D>],
    budgets: Budgets<T>,
    separation: impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
) -> (u64, u64) {
    let Chunk {
        c,
        flags,
        budget,
        list,
        scratch,
    } = chunk;
    let (mut tested, mut skipped) = (0, 0);
    for (k, (flag, budget)) in flags.iter_mut().zip(budget).enumerate() {
        let i = c * CHUNK + k;
        if i >= input.n_fluid {
            *flag = false;
            continue;
        }
        if budgets.valid && budgets.moved < *budget {
            *flag = false;
            skipped += 1;
            continue;
        }
        tested += 1;
        // A particle on the surface at the previous detection seldom has a margin,
        // so it gets the plain test at once.
        let aim = budgets.keep && !*flag;
        *flag = if D == 2 {
            // First with every disc shrunk by the margin: covered so, the circle stays
            // covered by the full discs while the budget lasts.
            let margin = T::lit(MARGIN_2D) * input.radius[i];
            let list = list.of(k);
            if aim && !uncovered_arc(input, i, list, scratch, &separation, margin) {
                let allowance = T::lit(4.0) * gap_tolerance::<T>() * input.radius[i];
                *budget = (margin - allowance) * T::lit(0.5) - budgets.moved;
                false
            } else {
                *budget = -T::one();
                uncovered_arc(input, i, list, scratch, &separation, T::zero())
            }
        } else {
            let target = if aim {
                T::lit(MARGIN_3D) * input.radius[i]
            } else {
                T::zero()
            };
            match uncovered_direction(
                input,
                i,
                list.of(k),
                directions,
                target,
                &mut scratch.balls,
                &separation,
            ) {
                Some(margin) => {
                    *budget = margin * T::lit(0.5) - budgets.moved;
                    false
                }
                None => {
                    *budget = -T::one();
                    true
                }
            }
        };
    }
    (tested, skipped)
}

/// Directions on the generalised spiral of Rakhmanov, Saff & Zhou (1994): heights
/// evenly spaced from pole to pole, each azimuth advanced by `3.6 / sqrt(n (1 − z²))`,
/// so that consecutive points are neighbours on the sphere.
fn spiral_directions<T: Real, const D: usize>(n: usize) -> Vec<Vector<T, D>> {
    let mut out = Vec::with_capacity(n);
    let mut phi: f64 = 0.0;
    for k in 0..n {
        let z = -1.0 + 2.0 * k as f64 / (n - 1) as f64;
        let rho = (1.0 - z * z).max(0.0).sqrt();
        if k == 0 || k == n - 1 {
            phi = 0.0;
        } else {
            phi = (phi + 3.6 / ((n as f64).sqrt() * rho)) % std::f64::consts::TAU;
        }
        let u = [rho * phi.cos(), rho * phi.sin(), z];
        out.push(Vector::from_fn(|a, _| T::lit(u[a])));
    }
    out
}

/// Pseudo-angle of a direction `(x, y) ≠ 0`: monotone in the polar angle, 0 along +x,
/// 1 along +y, 2 along −x, 3 along −y, in `[0, 4)`.
#[inline(always)]
fn pseudo_angle<T: Real>(x: T, y: T) -> T {
    let zero = T::zero();
    if y >= zero {
        if x >= zero {
            y / (x + y)
        } else {
            T::one() - x / (y - x)
        }
    } else if x < zero {
        T::lit(2.0) - y / (-x - y)
    } else {
        T::lit(3.0) + x / (x - y)
    }
}

/// A direction with pseudo-angle `p` in `[0, 4)` (not normalised: `|x| + |y| = 1`).
#[inline(always)]
fn from_pseudo_angle<T: Real>(p: T) -> (T, T) {
    let (one, two, three, four) = (T::one(), T::lit(2.0), T::lit(3.0), T::lit(4.0));
    if p < one {
        (one - p, p)
    } else if p < two {
        (one - p, two - p)
    } else if p < three {
        (p - three, two - p)
    } else {
        (p - three, p - four)
    }
}

/// The part of a circle that a disc covers.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Cover<T> {
    /// Nothing (or one point).
    None,
    /// The whole circle.
    All,
    /// The counter-clockwise arc from pseudo-angle `.0` to `.1` (wrapping past 4 when
    /// `.1 < .0`).
    Arc(T, T),
}

/// Discs taken together by [`Discs::cover`]: four, the `f64` lanes of an AVX2
/// register.
const DISC_LANES: usize = 4;

/// Up to [`DISC_LANES`] discs `(x_j − x_i, r_j)` of neighbours of one particle, and
/// what [`disc_covers`] finds for them.
///
/// It lives in the per-chunk [`Scratch`], in memory: the lane results are stored
/// there, and stores are what the compiler's vectoriser starts from.
#[derive(Clone, Debug, Default)]
struct Discs<T> {
    dx: [T; DISC_LANES],
    dy: [T; DISC_LANES],
    r: [T; DISC_LANES],
    len: usize,
    /// `|x_j − x_i|²` and `|x_j − x_i|`.
    d2: [T; DISC_LANES],
    d: [T; DISC_LANES],
    /// The ends of the covered arc, as pseudo-angles, and its [`sector_range`].
    start: [T; DISC_LANES],
    end: [T; DISC_LANES],
    lo: [i32; DISC_LANES],
    hi: [i32; DISC_LANES],
}

impl<T: Real> Discs<T> {
    /// Adds a disc; `true` when the lanes are full.
    #[inline(always)]
    fn push(&mut self, dx: T, dy: T, r: T) -> bool {
        self.dx[self.len] = dx;
        self.dy[self.len] = dy;
        self.r[self.len] = r;
        self.len += 1;
        self.len == DISC_LANES
    }

    /// Records the arcs of the circle of radius `r_i` that the discs cover in `arcs`
    /// and `mask`, and empties the lanes; `true` when the circle is found covered (a
    /// disc holds all of it, or the mask is full).
    #[inline(always)]
    fn cover(&mut self, r_i: T, arcs: &mut Vec<[T; 2]>, mask: &mut u64) -> bool {
        let n = std::mem::take(&mut self.len);
        if n == 0 {
            return false;
        }
        // Unused lanes repeat the first disc, so that they compute nothing undefined.
        for l in n..DISC_LANES {
            (self.dx[l], self.dy[l], self.r[l]) = (self.dx[0], self.dy[0], self.r[0]);
        }
        disc_covers(self, r_i);
        for l in 0..n {
            match self.kind(l, r_i) {
                Cover::None => {}
                Cover::All => return true,
                Cover::Arc(start, end) => {
                    push_sectors(start, end, (self.lo[l], self.hi[l]), arcs, mask);
                    if *mask == u64::MAX {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// What disc `l` covers of the circle of radius `r_i`, after [`disc_covers`].
    #[inline(always)]
    fn kind(&self, l: usize, r_i: T) -> Cover<T> {
        let (d, r_j) = (self.d[l], self.r[l]);
        let reach = r_i + r_j;
        if self.d2[l] >= reach * reach {
            Cover::None
        } else if d + r_i <= r_j {
            Cover::All
        } else if d + r_j <= r_i {
            Cover::None
        } else {
            Cover::Arc(self.start[l], self.end[l])
        }
    }
}

/// The distances, arc ends and sector ranges of the discs of `discs` on the circle of
/// radius `r_i` at the origin (read by [`Discs::kind`]). Each lane runs the
/// operations of the one-disc reference `disc_cover` (in the tests), so it gives the
/// same values (see [`pseudo_angles`] for the sign of a zero); the lanes are written
/// without branches so that they compile to vector instructions.
#[inline(always)]
fn disc_covers<T: Real>(discs: &mut Discs<T>, r_i: T) {
    let Discs {
        dx,
        dy,
        r: r_j,
        d2,
        d,
        start,
        end,
        lo,
        hi,
        ..
    } = discs;
    let zero = [T::zero(); DISC_LANES];
    let (mut cos_a, mut sin_a, mut ex, mut ey) = (zero, zero, zero, zero);
    let (mut sx, mut sy, mut tx, mut ty) = (zero, zero, zero, zero);
    for l in 0..DISC_LANES {
        d2[l] = dx[l] * dx[l] + dy[l] * dy[l];
        d[l] = d2[l].sqrt();
    }
    // Half-angle α of the covered arc, by the law of cosines.
    for l in 0..DISC_LANES {
        cos_a[l] = (r_i * r_i + d2[l] - r_j[l] * r_j[l]) / (T::lit(2.0) * r_i * d[l]);
        sin_a[l] = (T::one() - cos_a[l] * cos_a[l]).max(T::zero()).sqrt();
        ex[l] = dx[l] / d[l];
        ey[l] = dy[l] / d[l];
    }
    // The arc's ends: the direction e turned by −α and by +α.
    for l in 0..DISC_LANES {
        sx[l] = ex[l] * cos_a[l] + ey[l] * sin_a[l];
        sy[l] = ey[l] * cos_a[l] - ex[l] * sin_a[l];
        tx[l] = ex[l] * cos_a[l] - ey[l] * sin_a[l];
        ty[l] = ey[l] * cos_a[l] + ex[l] * sin_a[l];
    }
    pseudo_angles(&sx, &sy, start);
    pseudo_angles(&tx, &ty, end);
    for l in 0..DISC_LANES {
        (lo[l], hi[l]) = sector_range(start[l], end[l]);
    }
}

/// [`pseudo_angle`] of [`DISC_LANES`] directions into `out`, without branches, so
/// that the lanes run as vector instructions. In every quadrant the denominator of
/// [`pseudo_angle`] is `|x| + |y|` and the quotient, with the sign the quadrant
/// gives it, is `|y|` or `|x|` over that, so each lane computes the same value
/// (a zero quotient may differ in sign, which no comparison sees).
#[inline(always)]
fn pseudo_angles<T: Real>(x: &[T; DISC_LANES], y: &[T; DISC_LANES], out: &mut [T; DISC_LANES]) {
    let zero = T::zero();
    for l in 0..DISC_LANES {
        let (x, y) = (x[l], y[l]);
        let (upper, right) = (y >= zero, x >= zero);
        let num = if upper == right { y.abs() } else { x.abs() };
        let base = match (upper, right) {
            (true, true) => 0.0,
            (true, false) => 1.0,
            (false, false) => 2.0,
            (false, true) => 3.0,
        };
        out[l] = T::lit(base) + num / (x.abs() + y.abs());
    }
}

/// The arc of the circle of radius `r_i` at the origin that the disc of radius `r_j`
/// centred at `(dx, dy)` covers.
///
/// The one-disc reference for [`disc_covers`], in tests.
#[cfg(test)]
fn disc_cover<T: Real>(dx: T, dy: T, r_i: T, r_j: T) -> Cover<T> {
    let d2 = dx * dx + dy * dy;
    let reach = r_i + r_j;
    if d2 >= reach * reach {
        return Cover::None;
    }
    let d = d2.sqrt();
    if d + r_i <= r_j {
        return Cover::All;
    }
    if d + r_j <= r_i {
        return Cover::None;
    }
    // Half-angle α of the covered arc, by the law of cosines.
    let cos_a = (r_i * r_i + d2 - r_j * r_j) / (T::lit(2.0) * r_i * d);
    let sin_a = (T::one() - cos_a * cos_a).max(T::zero()).sqrt();
    let (ex, ey) = (dx / d, dy / d);
    let start = pseudo_angle(ex * cos_a + ey * sin_a, ey * cos_a - ex * sin_a);
    let end = pseudo_angle(ex * cos_a - ey * sin_a, ey * cos_a + ex * sin_a);
    Cover::Arc(start, end)
}

/// The range `lo..hi` of the 64 pseudo-angle sectors `[k/16, (k+1)/16)` that lie
/// wholly inside the non-wrapping interval `[start, end]`, and the ends a wrapping
/// arc needs: `lo = ⌈16 start⌉` and `hi = ⌊16 end⌋`, clamped to `[0, 64]`.
#[inline(always)]
fn sector_range<T: Real>(start: T, end: T) -> (i32, i32) {
    let sixteen = T::lit(16.0);
    // Floor and ceiling of values clamped to [0, 64] by truncation, which compiles
    // to a conversion (a vector one in `disc_covers`) instead of a libm call on the
    // baseline x86-64 target.
    let floor = |v: f64| v.clamp(0.0, 64.0) as i32;
    let ceil = |v: f64| {
        let t = floor(v);
        t + i32::from(f64::from(t) < v.min(64.0))
    };
    (
        ceil((start * sixteen).to_f64()),
        floor((end * sixteen).to_f64()),
    )
}

/// Bits of the sectors `lo..hi` (none when `hi <= lo`).
#[inline(always)]
fn sector_mask(lo: i32, hi: i32) -> u64 {
    if hi <= lo {
        return 0;
    }
    let width = hi - lo;
    let ones = if width >= 64 {
        u64::MAX
    } else {
        (1u64 << width) - 1
    };
    ones << lo
}

/// Records the covered arc `[start, end]` (wrapping when `end < start`) in `arcs` and
/// `mask`.
#[inline(always)]
fn push_arc<T: Real>(start: T, end: T, arcs: &mut Vec<[T; 2]>, mask: &mut u64) {
    push_sectors(start, end, sector_range(start, end), arcs, mask);
}

/// [`push_arc`] with the arc's [`sector_range`] `(lo, hi)` computed already.
#[inline(always)]
fn push_sectors<T: Real>(
    start: T,
    end: T,
    (lo, hi): (i32, i32),
    arcs: &mut Vec<[T; 2]>,
    mask: &mut u64,
) {
    if start <= end {
        arcs.push([start, end]);
        *mask |= sector_mask(lo, hi);
    } else {
        // [start, 4) and [0, end]: ⌊16 · 4⌋ = 64 and ⌈16 · 0⌉ = 0.
        arcs.push([start, T::lit(4.0)]);
        arcs.push([T::zero(), end]);
        *mask |= sector_mask(lo, 64) | sector_mask(0, hi);
    }
}

/// Gaps narrower than this (in pseudo-angle, about radians) count as covered.
#[inline(always)]
fn gap_tolerance<T: Real>() -> T {
    T::EPSILON.sqrt()
}

/// Whether the intervals cover all of `[0, 4)`, up to [`gap_tolerance`].
fn arcs_cover<T: Real>(arcs: &mut [[T; 2]]) -> bool {
    let tolerance = gap_tolerance::<T>();
    arcs.sort_unstable_by(|a, b| a[0].partial_cmp(&b[0]).unwrap_or(std::cmp::Ordering::Equal));
    let mut reach = T::zero();
    for arc in arcs.iter() {
        if arc[0] > reach + tolerance {
            return false;
        }
        reach = reach.max(arc[1]);
    }
    reach >= T::lit(4.0) - tolerance
}

/// 2-D: whether part of particle `i`'s circle is covered by no neighbour's disc (nor,
/// when they cover, by a wall).
///
/// The answer does not depend on the order in which the discs are taken (a disc that
/// holds the whole circle, a full sector mask and the union of the arcs are all
/// order-free), so the order serves only to stop early.
#[inline(always)]
fn uncovered_arc<T: Real, const D: usize>(
    input: &SurfaceInput<'_, T, D>,
    i: usize,
    neighbours: &[u32],
    scratch: &mut Scratch<T, D>,
    separation: &impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
    shrink: T,
) -> bool {
    let x_i = input.x[i];
    let r_i = input.radius[i];
    let Scratch { arcs, discs, .. } = scratch;
    arcs.clear();
    discs.len = 0;
    let mut mask = 0u64;
    // Near neighbours (closer than r_i) first: each covers an arc of more than 120°,
    // and in the bulk a handful of them fill the mask before the rest is looked at.
    // The discs are taken DISC_LANES at a time as they come.
    for near in [true, false] {
        for &j in neighbours {
            let j = j as usize;
            // x_j − x_i, the direction from i to the covering disc.
            let x_ji = separation(&input.x[j], &x_i);
            let (dx, dy, r_j) = (x_ji[0], x_ji[1], (input.radius[j] - shrink).max(T::zero()));
            let d2 = dx * dx + dy * dy;
            if (d2 < r_i * r_i) != near {
                continue;
            }
            // A disc that does not reach the circle covers nothing (as `Discs::kind`
            // finds): only the far ones can miss it.
            let reach = r_i + r_j;
            if !near && d2 >= reach * reach {
                continue;
            }
            if discs.push(dx, dy, r_j) && discs.cover(r_i, arcs, &mut mask) {
                return false;
            }
        }
        if discs.cover(r_i, arcs, &mut mask) {
            return false;
        }
    }
    if input.walls_cover {
        for wall in input.walls {
            if wall.distance(&x_i) >= r_i {
                continue;
            }
            if wall_arcs(&x_i, r_i, wall, arcs, &mut mask) {
                return false;
            }
        }
    }
    mask != u64::MAX && !arcs_cover(arcs)
}

/// `true` when `x` lies in the closed box of `wall`.
#[inline(always)]
fn in_closed_box<T: Real, const D: usize>(wall: &Wall<T, D>, x: &Vector<T, D>) -> bool {
    (0..D).all(|k| x[k] >= wall.lo[k] && x[k] <= wall.hi[k])
}

/// 2-D: adds to `arcs` the parts of the circle of radius `r` around `c` that lie in
/// the closed box of `wall`; returns `true` when the box holds the whole circle.
///
/// The circle crosses the box's four face lines in at most eight points; between two
/// consecutive crossings it is wholly inside or wholly outside, which its midpoint
/// tells.
fn wall_arcs<T: Real, const D: usize>(
    c: &Vector<T, D>,
    r: T,
    wall: &Wall<T, D>,
    arcs: &mut Vec<[T; 2]>,
    mask: &mut u64,
) -> bool {
    let mut cuts = [T::zero(); 8];
    let mut n = 0;
    for k in 0..2 {
        for plane in [wall.lo[k], wall.hi[k]] {
            let off = plane - c[k];
            if off.abs() < r {
                let t = (r * r - off * off).sqrt();
                for s in [t, -t] {
                    cuts[n] = if k == 0 {
                        pseudo_angle(off, s)
                    } else {
                        pseudo_angle(s, off)
                    };
                    n += 1;
                }
            }
        }
    }
    let point_at = |p: T| {
        let (ux, uy) = from_pseudo_angle(p);
        let scale = r / (ux * ux + uy * uy).sqrt();
        let mut x = *c;
        x[0] += ux * scale;
        x[1] += uy * scale;
        x
    };
    if n == 0 {
        return in_closed_box(wall, &point_at(T::zero()));
    }
    let cuts = &mut cuts[..n];
    cuts.sort_unstable_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let four = T::lit(4.0);
    for m in 0..n {
        let start = cuts[m];
        let end = if m + 1 < n {
            cuts[m + 1]
        } else {
            cuts[0] + four
        };
        let mut mid = (start + end) * T::lit(0.5);
        if mid >= four {
            mid -= four;
        }
        if in_closed_box(wall, &point_at(mid)) {
            let end = if end >= four { end - four } else { end };
            push_arc(start, end, arcs, mask);
        }
    }
    false
}

/// 3-D: a neighbour's ball that reaches the sphere.
#[derive(Clone, Copy, Debug)]
struct Ball<T: Real, const D: usize> {
    /// `x_j − x_i`.
    x: Vector<T, D>,
    /// `r_j²`.
    r2: T,
    /// `1 / 2 r_j`: `σ / 2 r_j` is a lower bound of the margin `r_j − |p − x_j|`
    /// from `σ = r_j² − |p − x_j|²`.
    half_inverse: T,
    /// The `σ` of the target margin.
    target: T,
}

/// 3-D (any D): whether some sample point `x_i + r_i u` of particle `i`'s sphere lies
/// in no neighbour's ball (nor, when they cover, in a wall): `None` when one does,
/// else the smallest margin by which the points lie inside their balls (0 where a
/// wall covers), less round-off (see [`Dilts2000::detect_since`]).
///
/// For each point the ball that held the previous one is tried first, then the
/// others in list order; the first that holds the point by at least `target` (a
/// length) is taken, else the one that holds it deepest. With `target = 0` that is
/// the first ball that holds it at all, the cheapest search.
#[inline(always)]
fn uncovered_direction<T: Real, const D: usize>(
    input: &SurfaceInput<'_, T, D>,
    i: usize,
    neighbours: &[u32],
    directions: &[Vector<T, D>],
    target: T,
    balls: &mut Vec<Ball<T, D>>,
    separation: &impl Fn(&Vector<T, D>, &Vector<T, D>) -> Vector<T, D>,
) -> Option<T> {
    let x_i = input.x[i];
    let r_i = input.radius[i];
    let round_off = T::lit(64.0) * T::EPSILON * r_i;
    balls.clear();
    for &j in neighbours {
        let j = j as usize;
        let x_ji = separation(&input.x[j], &x_i);
        let r_j = input.radius[j];
        let d2 = x_ji.norm_squared();
        let reach = r_i + r_j;
        if d2 >= reach * reach {
            continue;
        }
        let d = d2.sqrt();
        if d + r_i <= r_j {
            return Some((r_j - d - r_i - round_off).max(T::zero()));
        }
        if d + r_j > r_i {
            balls.push(Ball {
                x: x_ji,
                r2: r_j * r_j,
                half_inverse: T::lit(0.5) / r_j,
                target: T::lit(2.0) * r_j * target,
            });
        }
    }
    let mut last = 0;
    // The smallest margin so far.
    let mut margin = T::MAX;
    'directions: for u in directions {
        let p = u * r_i;
        let inside = |ball: &Ball<T, D>| ball.r2 - (p - ball.x).norm_squared();
        if let Some(ball) = balls.get(last) {
            let sigma = inside(ball);
            if sigma >= ball.target {
                margin = margin.min(sigma * ball.half_inverse);
                continue;
            }
        }
        let mut deepest: Option<(usize, T)> = None;
        for (b, ball) in balls.iter().enumerate() {
            let sigma = inside(ball);
            if sigma >= ball.target {
                last = b;
                margin = margin.min(sigma * ball.half_inverse);
                continue 'directions;
            }
            if sigma >= T::zero() {
                let depth = sigma * ball.half_inverse;
                if deepest.is_none_or(|(_, deepest)| depth > deepest) {
                    deepest = Some((b, depth));
                }
            }
        }
        if let Some((b, depth)) = deepest {
            last = b;
            margin = margin.min(depth);
            continue;
        }
        if input.walls_cover {
            let x = x_i + p;
            if input.walls.iter().any(|w| in_closed_box(w, &x)) {
                margin = T::zero();
                continue;
            }
        }
        return None;
    }
    Some((margin - round_off).max(T::zero()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_angle_is_monotone_and_inverts() {
        let mut last = -1.0;
        for k in 0..3600 {
            let a = f64::from(k) * std::f64::consts::TAU / 3600.0;
            let p = pseudo_angle(a.cos(), a.sin());
            assert!(p > last && (0.0..4.0).contains(&p), "{k}: {p} after {last}");
            last = p;
            let (x, y) = from_pseudo_angle(p);
            let tau = std::f64::consts::TAU;
            let diff = (y.atan2(x) - a).rem_euclid(tau);
            assert!(diff < 1e-9 || diff > tau - 1e-9, "{a}: {diff}");
        }
    }

    #[test]
    fn arc_of_a_lattice_neighbour() {
        // d = dx, r = 1.3 dx: half-angle acos(1/2.6) = 67.4° around +x.
        let Cover::Arc(start, end) = disc_cover(1.0_f64, 0.0, 1.3, 1.3) else {
            panic!("expected an arc");
        };
        let half = (1.0_f64 / 2.6).acos();
        let (sx, sy) = from_pseudo_angle(start);
        let (ex, ey) = from_pseudo_angle(end);
        assert!((sy.atan2(sx) + half).abs() < 1e-12);
        assert!((ey.atan2(ex) - half).abs() < 1e-12);
        assert!(matches!(disc_cover(0.1, 0.0, 1.0, 1.5), Cover::All));
        assert!(matches!(disc_cover(0.1, 0.0, 1.5, 1.0), Cover::None));
        assert!(matches!(disc_cover(3.0, 0.0, 1.5, 1.5), Cover::None));
    }

    /// The lanes give the reference's values, in every quadrant and for every kind
    /// of cover, including the axis directions and equal radii.
    fn lanes_match_the_reference<T: Real>() {
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = |span: f64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            T::lit(span * (2.0 * u - 1.0))
        };
        let same = |a: Cover<T>, b: Cover<T>| match (a, b) {
            // Equal values; a zero may differ in sign (see `pseudo_angles`).
            (Cover::Arc(s0, e0), Cover::Arc(s1, e1)) => s0 == s1 && e0 == e1,
            (a, b) => a == b,
        };
        let (mut arcs, mut all) = (0, 0);
        let r_i = T::lit(1.3);
        for round in 0..20_000 {
            let mut discs = Discs::<T>::default();
            // Lattice directions every fifth round (on the axes and a diagonal),
            // equal radii every other round.
            let lattice = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (1.0, -1.0)];
            for &(x, y) in &lattice {
                let (dx, dy) = if round % 5 == 0 {
                    (T::lit(x), T::lit(y))
                } else {
                    (next(3.0), next(3.0))
                };
                let r_j = r_i + next(1.0) * T::lit(f64::from(round % 2));
                discs.push(dx, dy, r_j);
            }
            disc_covers(&mut discs, r_i);
            for l in 0..DISC_LANES {
                let (dx, dy, r_j) = (discs.dx[l], discs.dy[l], discs.r[l]);
                let (lane, one) = (discs.kind(l, r_i), disc_cover(dx, dy, r_i, r_j));
                assert!(same(lane, one), "{lane:?} vs {one:?}");
                if let Cover::Arc(start, end) = one {
                    assert_eq!((discs.lo[l], discs.hi[l]), sector_range(start, end));
                }
                arcs += usize::from(matches!(one, Cover::Arc(..)));
                all += usize::from(matches!(one, Cover::All));
            }
        }
        assert!(
            arcs > 20_000 && all > 100,
            "{arcs} arcs, {all} whole circles"
        );
    }

    #[test]
    fn disc_lanes_match_the_one_disc_reference() {
        lanes_match_the_reference::<f32>();
        lanes_match_the_reference::<f64>();
    }

    #[test]
    fn sector_bits_are_conservative() {
        let bits = |start: f64, end: f64| {
            let (lo, hi) = sector_range(start, end);
            sector_mask(lo, hi)
        };
        assert_eq!(bits(0.0, 4.0), u64::MAX);
        assert_eq!(bits(0.01, 0.125), 0b10);
        assert_eq!(bits(0.5, 0.5), 0);
        assert_eq!(bits(3.9, 4.0), 1 << 63);
        // A wrapping arc from 3.9 to 0.2: sector 63 and sectors 0 to 2.
        let mut mask = 0;
        push_arc(3.9, 0.2, &mut Vec::new(), &mut mask);
        assert_eq!(mask, (1 << 63) | 0b111);
    }

    #[test]
    fn box_covers_the_arc_inside_it() {
        // A half-plane y <= 0 and a circle of radius 1 centred at y = 0.5: the box
        // holds the arc below y = 0, i.e. from -150° to -30°.
        let wall = Wall::<f64, 2> {
            lo: Vector::from([-1e6, -1e6]),
            hi: Vector::from([1e6, 0.0]),
            velocity: Vector::zeros(),
        };
        let mut arcs = Vec::new();
        let mut mask = 0;
        let all = wall_arcs(&Vector::from([0.0, 0.5]), 1.0, &wall, &mut arcs, &mut mask);
        assert!(!all);
        assert_eq!(arcs.len(), 1);
        let angle = |p: f64| {
            let (x, y) = from_pseudo_angle(p);
            y.atan2(x).to_degrees()
        };
        assert!((angle(arcs[0][0]) + 150.0).abs() < 1e-9, "{arcs:?}");
        assert!((angle(arcs[0][1]) + 30.0).abs() < 1e-9, "{arcs:?}");
        // Inside the box entirely.
        let mut arcs = Vec::new();
        assert!(wall_arcs(
            &Vector::from([0.0, -5.0]),
            1.0,
            &wall,
            &mut arcs,
            &mut mask
        ));
    }

    #[test]
    fn spiral_covers_the_sphere_within_eleven_degrees() {
        let dirs = spiral_directions::<f64, 3>(DIRECTIONS_3D);
        assert_eq!(dirs.len(), DIRECTIONS_3D);
        // Probe directions on a much finer spiral.
        let probes = spiral_directions::<f64, 3>(40_000);
        let mut worst: f64 = 0.0;
        for q in &probes {
            let best = dirs.iter().map(|u| u.dot(q)).fold(-1.0, f64::max);
            worst = worst.max(best.min(1.0).acos().to_degrees());
        }
        assert!(worst < 11.0, "covering radius {worst}°");
        for u in &dirs {
            assert!((u.norm() - 1.0).abs() < 1e-12);
        }
    }
}
