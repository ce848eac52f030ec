//! The kernel suite: every kernel, in every precision and dimension, passes the same
//! properties. Each body is written once, generic over `(T, D, K)`, and the
//! `kernel_suite!` macro at the bottom instantiates it as
//! `<kernel>::<precision>_<D>d::<property>`.
//!
//! Tolerances come in two kinds. Where the exact answer is known and only rounding
//! separates us from it (normalisation by exact quadrature, `Σ ∇W` on a symmetric
//! lattice, finite differences, monotonicity) the bound is a multiple of `T::EPSILON`,
//! so f32 and f64 are each held to their own precision. Where the error is the
//! discretisation error of a particle sum on a lattice (partition of unity, the
//! `−I` identity) it does not depend on the precision, and the bound is absolute,
//! set from measurement at `h = 1.3 dx` with a margin of about two.

use sphlab::kernel::{CubicSpline, Kernel, KernelAt, QuinticSpline, WendlandC2};
use sphlab::{Real, Tensor, Vector};

/// `h / dx` for the lattice sums: the usual SPH choice.
const H_OVER_DX: f64 = 1.3;

/// Surface measure of the unit sphere: `S_2 = 2π`, `S_3 = 4π`.
fn unit_sphere_surface<const D: usize>() -> f64 {
    match D {
        2 => 2.0 * std::f64::consts::PI,
        3 => 4.0 * std::f64::consts::PI,
        _ => unreachable!("the kernels are instantiated for D = 2 and 3 only"),
    }
}

fn eps<T: Real>() -> f64 {
    T::EPSILON.to_f64()
}

/// Prints what a property measured (shown with `--nocapture`) and checks the bound.
fn check<T: Real, const D: usize, K: Kernel>(property: &str, measured: f64, bound: f64) {
    let case = format!("{} {} {D}-D {property}", K::NAME, T::NAME);
    eprintln!("measured: {case} = {measured:.2e} (bound {bound:.1e})");
    assert!(measured <= bound, "{case} = {measured:e} exceeds {bound:e}");
}

/// The discretisation errors of lattice sums at `h = 1.3 dx`, which differ by orders
/// of magnitude between kernels: each kernel carries its own bounds, about twice the
/// worst it was measured at over f32/f64, 2-D/3-D and the evaluation points, so that
/// a regression in one is not hidden by the slack another needs. The errors do not
/// depend on the precision: f32 rounding over the ~100–400 terms is ~1e-6.
trait LatticeBounds: Kernel {
    /// `|Σ V W − 1|`.
    const PARTITION_OF_UNITY: f64;
    /// `h |Σ V ∇W|` at a point off the lattice.
    const GRADIENT_SUM_OFF_SITE: f64;
    /// `max |Σ V x_ij ⊗ ∇W_ij + I|`.
    const GRADIENT_CONSISTENCY: f64;
}

/// Measured 4.4e-3 / 1.1e-2 / 2.3e-2 (worst of 2-D and 3-D).
impl LatticeBounds for CubicSpline {
    const PARTITION_OF_UNITY: f64 = 1e-2;
    const GRADIENT_SUM_OFF_SITE: f64 = 2.5e-2;
    const GRADIENT_CONSISTENCY: f64 = 5e-2;
}

/// Measured 1.05e-2 / 3.5e-2 / 2.6e-2, all in 2-D. The partition of unity misses the
/// 1e-2 that the splines meet: at `h = 1.3 dx` the C2 Wendland kernel (support
/// 2.6 dx) is the least accurate of the three on a lattice; its error falls to
/// 5.1e-3 at `h = 1.5 dx` and 1.2e-3 at `h = 2 dx` (measured, 2-D), in line with
/// Dehnen & Aly (2012) running Wendland kernels with more neighbours than the cubic
/// spline. The bound guards the measured value; it is not a target.
impl LatticeBounds for WendlandC2 {
    const PARTITION_OF_UNITY: f64 = 1.5e-2;
    const GRADIENT_SUM_OFF_SITE: f64 = 7e-2;
    const GRADIENT_CONSISTENCY: f64 = 5e-2;
}

/// Measured 1.4e-4 / 4.8e-4 / 7.7e-4: support 3.9 dx, and a smoother shape.
impl LatticeBounds for QuinticSpline {
    const PARTITION_OF_UNITY: f64 = 3e-4;
    const GRADIENT_SUM_OFF_SITE: f64 = 1e-3;
    const GRADIENT_CONSISTENCY: f64 = 2e-3;
}

/// `max |dW/dr|` over the support, sampled every `h/100`: the scale gradient errors
/// are measured against.
fn gradient_scale<T: Real, const D: usize, K: Kernel>(kernel: &KernelAt<T, D, K>, h: f64) -> f64 {
    (0..=(100.0 * K::SUPPORT) as usize)
        .map(|k| kernel.dw_dr(T::lit(k as f64 / 100.0 * h)).to_f64().abs())
        .fold(0.0, f64::max)
}

/// Smoothing lengths the pointwise properties are checked at: a power of two (exact
/// `1/h`), a typical laboratory value in metres, and a large one.
const SMOOTHING_LENGTHS: [f64; 3] = [1.0, 0.013, 7.3];

/// Every knot of the three kernels sits at an integer `q`.
fn knots<K: Kernel>() -> impl Iterator<Item = f64> {
    (1..=K::SUPPORT as usize).map(|k| k as f64)
}

/// Points of a square (2-D) or cubic (3-D) lattice of spacing `dx` that lie within
/// the support of a kernel centred at `x_i`, generated in a fixed order.
fn lattice_around<T: Real, const D: usize>(
    x_i: &Vector<T, D>,
    dx: T,
    support: T,
) -> Vec<Vector<T, D>> {
    let n = (support / dx).to_f64().ceil() as i64 + 2;
    let side = (2 * n + 1) as usize;
    (0..side.pow(D as u32))
        .map(|mut k| {
            Vector::<T, D>::from_fn(|_, _| {
                let index = (k % side) as i64 - n;
                k /= side;
                T::lit(index as f64) * dx
            })
        })
        .filter(|x_j| (x_i - x_j).norm() < support)
        .collect()
}

/// Evaluation points for the lattice sums, in units of `dx`: a lattice site, where
/// the lattice is symmetric about `x_i`, and two points off the lattice.
fn evaluation_offsets<const D: usize>() -> [Vector<f64, D>; 3] {
    const OFFSET_A: [f64; 3] = [0.37, 0.21, 0.13];
    const OFFSET_B: [f64; 3] = [0.5, 0.5, 0.5];
    [
        Vector::zeros(),
        Vector::from_fn(|a, _| OFFSET_A[a]),
        Vector::from_fn(|a, _| OFFSET_B[a]),
    ]
}

/// A lattice of spacing `dx = 0.01` and the kernel at `h = 1.3 dx`.
fn lattice_kernel<T: Real, const D: usize, K: Kernel>() -> (T, T, KernelAt<T, D, K>) {
    let dx = 0.01;
    let h = H_OVER_DX * dx;
    (T::lit(dx), T::lit(h), K::at::<T, D>(T::lit(h)))
}

/// `Σ_j f(x_i − x_j)` over the lattice points in the support around `x_i`, for each
/// evaluation point (site first).
fn lattice_sums<T: Real, const D: usize, K: Kernel, S>(
    term: impl Fn(&KernelAt<T, D, K>, Vector<T, D>) -> S,
) -> Vec<S>
where
    S: std::ops::Add<Output = S> + num_traits::Zero,
{
    let (dx, _, kernel) = lattice_kernel::<T, D, K>();
    evaluation_offsets::<D>()
        .into_iter()
        .map(|offset| {
            let x_i: Vector<T, D> = offset.map(T::lit) * dx;
            lattice_around(&x_i, dx, kernel.support())
                .iter()
                .fold(S::zero(), |acc, x_j| acc + term(&kernel, x_i - x_j))
        })
        .collect()
}

/// `∫ W dV = 1`, as `∫_0^{SUPPORT h} W(r) S_D r^{D−1} dr` in f64 arithmetic on the
/// precision-`T` kernel.
///
/// The quadrature is 5-point Gauss–Legendre on sub-intervals that end at the knots
/// (integer `q`). Each kernel is a polynomial of degree ≤ 5 between knots, so the
/// integrand has degree ≤ 7 there and the rule (exact to degree 9) has no truncation
/// error: what is left is the rounding of `W` in `T` (σ_D/h^D and the shape, a few
/// ulps), so the bound is 16 ε of `T`: 1.9e-6 in f32, 3.6e-15 in f64. A wrong σ_D
/// shows up as an O(1e-3) or larger error.
fn normalisation<T: Real, const D: usize, K: Kernel>() {
    const NODES: [f64; 5] = [
        -0.906_179_845_938_664,
        -0.538_469_310_105_683_1,
        0.0,
        0.538_469_310_105_683_1,
        0.906_179_845_938_664,
    ];
    const WEIGHTS: [f64; 5] = [
        0.236_926_885_056_189_1,
        0.478_628_670_499_366_5,
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
    ];
    const PIECES_PER_UNIT_Q: usize = 4;
    let mut worst = 0.0f64;
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let pieces = PIECES_PER_UNIT_Q * K::SUPPORT as usize;
        let width = K::SUPPORT * h / pieces as f64;
        let mut integral = 0.0;
        for piece in 0..pieces {
            let mid = (piece as f64 + 0.5) * width;
            for (node, weight) in NODES.iter().zip(WEIGHTS) {
                let r = mid + 0.5 * width * node;
                let w = kernel.w(T::lit(r)).to_f64();
                integral +=
                    0.5 * width * weight * w * unit_sphere_surface::<D>() * r.powi(D as i32 - 1);
            }
        }
        worst = worst.max((integral - 1.0).abs());
    }
    check::<T, D, K>("|∫W dV − 1|", worst, 16.0 * eps::<T>());
}

/// `Σ_j V W(x_i − x_j) ≈ 1` on a lattice with `h = 1.3 dx`, at a lattice site and
/// off it; the bound is the kernel's [`LatticeBounds::PARTITION_OF_UNITY`].
fn partition_of_unity<T: Real, const D: usize, K: LatticeBounds>() {
    let (dx, _, _) = lattice_kernel::<T, D, K>();
    let volume = dx.powu(D as u32);
    let worst = lattice_sums::<T, D, K, T>(|kernel, x_ij| volume * kernel.w(x_ij.norm()))
        .into_iter()
        .map(|sum| (sum.to_f64() - 1.0).abs())
        .fold(0.0, f64::max);
    check::<T, D, K>("|Σ V W − 1|", worst, K::PARTITION_OF_UNITY);
}

/// `Σ_j V ∇_i W_ij ≈ 0`, measured as `h |Σ V ∇W|`, i.e. against the natural
/// gradient scale `1/h`.
///
/// At a lattice site `x_i = 0`, so `x_ij = −x_j`, and the points `±k dx` are exact
/// negatives of each other: the terms cancel in pairs and only the rounding of the
/// running sum of O(1/h) terms is left, so 64 ε covers it (measured below 1 ε). Off
/// the lattice the sum is the discretisation error of
/// `∫ ∇W dV = 0`, bounded by [`LatticeBounds::GRADIENT_SUM_OFF_SITE`].
fn gradient_sum<T: Real, const D: usize, K: LatticeBounds>() {
    let (dx, h, _) = lattice_kernel::<T, D, K>();
    let volume = dx.powu(D as u32);
    let sums = lattice_sums::<T, D, K, Vector<T, D>>(|kernel, x_ij| {
        kernel.grad_w(&x_ij, x_ij.norm()) * volume
    });
    let errors: Vec<f64> = sums.iter().map(|sum| (sum * h).norm().to_f64()).collect();
    check::<T, D, K>("h |Σ V ∇W| on site", errors[0], 64.0 * eps::<T>());
    let off_site = errors[1..].iter().copied().fold(0.0, f64::max);
    check::<T, D, K>("h |Σ V ∇W| off site", off_site, K::GRADIENT_SUM_OFF_SITE);
}

/// `Σ_j V x_ij ⊗ ∇_i W_ij ≈ −I`, the discrete form of `∫ y ⊗ ∇W(y) dV = −I`
/// (integration by parts with `∫ W dV = 1`), in the max-norm of the difference; the
/// bound is the kernel's [`LatticeBounds::GRADIENT_CONSISTENCY`].
fn gradient_consistency<T: Real, const D: usize, K: LatticeBounds>() {
    let (dx, _, _) = lattice_kernel::<T, D, K>();
    let volume = dx.powu(D as u32);
    let worst = lattice_sums::<T, D, K, Tensor<T, D>>(|kernel, x_ij| {
        x_ij * kernel.grad_w(&x_ij, x_ij.norm()).transpose() * volume
    })
    .into_iter()
    .map(|sum| (sum + Tensor::<T, D>::identity()).amax().to_f64())
    .fold(0.0, f64::max);
    check::<T, D, K>("max |Σ V x_ij ⊗ ∇W_ij + I|", worst, K::GRADIENT_CONSISTENCY);
}

/// `W = 0` and `dW/dr = 0` for `r ≥ SUPPORT h`, `W > 0` strictly inside.
///
/// Exactly zero from one rounding past the support on. At `r = support()` itself
/// `q = r · (1/h)` can round to just below `SUPPORT` (both `1/h` and the product are
/// rounded), and the tail `(SUPPORT − q)^n`, `n ≥ 3`, then leaks a value of order
/// ε³ W(0) (measured e.g. 2.5e-60 against W(0) ≈ 3e3 for f64 Wendland at h = 0.013):
/// far below anything a sum can see, so there it is bounded rather than zero — by
/// 8 ε³ W(0), and `dW/dr` by 8 ε² max|dW/dr| (the tail's derivative has one power
/// fewer), since `SUPPORT − q ≤ SUPPORT · ε`.
fn compact_support<T: Real, const D: usize, K: Kernel>() {
    let e = eps::<T>();
    let (mut leak_w, mut leak_dw) = (0.0f64, 0.0f64);
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let support = kernel.support();
        leak_w = leak_w.max(kernel.w(support).to_f64().abs() / kernel.w(T::zero()).to_f64());
        leak_dw = leak_dw.max(kernel.dw_dr(support).to_f64().abs() / gradient_scale(&kernel, h));
        let outside = [
            support * (T::one() + T::lit(2.0) * T::EPSILON),
            support * T::lit(1.001),
            support * T::lit(1.5),
            support * T::lit(1e3),
        ];
        for r in outside {
            assert_eq!(kernel.w(r), T::zero(), "W({r:e}) with h = {h}");
            assert_eq!(kernel.dw_dr(r), T::zero(), "dW/dr({r:e}) with h = {h}");
        }
        // Up to 1 − 1e-3 of the support, which keeps W well above f32's underflow
        // even for the quintic spline, whose tail is (3 − q)^5.
        for k in 0..=1000 {
            let r = support * T::lit(k as f64 / 1000.0 * (1.0 - 1e-3));
            let w = kernel.w(r);
            assert!(w > T::zero(), "W({r:e}) = {w:e} with h = {h}");
        }
    }
    check::<T, D, K>("W(support) / W(0)", leak_w, 8.0 * e.powi(3));
    check::<T, D, K>("|dW/dr(support)| / max|dW/dr|", leak_dw, 8.0 * e.powi(2));
}

/// `W` and `dW/dr` are continuous at the knots (integer `q` inside the support, and
/// the support itself), probed at `q = k ± δ`, `δ = 1e-3`.
///
/// For `W` the two sides are extrapolated to the knot with their own slope,
/// `W(k ∓ δ) ± δ h W'(k ∓ δ)`; for a continuous `W` with continuous `W'` they agree
/// up to `δ² h² max|W''| ≤ 5 δ² W(0)` (`|f''| / f(0)` is at most 3, 5 and 2 for the
/// cubic, Wendland and quintic shapes), so a jump must stay below 16 δ² W(0) =
/// 1.6e-5 W(0); a wrong branch constant is a jump of O(1e-2) or more. For `dW/dr` the
/// plain difference `|W'(k + δ) − W'(k − δ)| ≤ 2 δ h max|W''|`, which is at most
/// `6 δ max|W'|` for these shapes; the bound is 8 δ max|W'|.
fn continuity_at_knots<T: Real, const D: usize, K: Kernel>() {
    let delta = 1e-3;
    let (mut jump_w, mut jump_dw) = (0.0f64, 0.0f64);
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let w_scale = kernel.w(T::zero()).to_f64();
        let dw_scale = gradient_scale(&kernel, h);
        for knot in knots::<K>() {
            let (below, above) = (T::lit((knot - delta) * h), T::lit((knot + delta) * h));
            let from_below = kernel.w(below).to_f64()
                + (knot * h - below.to_f64()) * kernel.dw_dr(below).to_f64();
            let from_above = kernel.w(above).to_f64()
                - (above.to_f64() - knot * h) * kernel.dw_dr(above).to_f64();
            jump_w = jump_w.max((from_above - from_below).abs() / w_scale);
            let dw_difference = (kernel.dw_dr(above) - kernel.dw_dr(below)).to_f64();
            jump_dw = jump_dw.max(dw_difference.abs() / dw_scale);
        }
    }
    check::<T, D, K>("jump of W at knots / W(0)", jump_w, 16.0 * delta * delta);
    check::<T, D, K>("jump of dW/dr at knots / max|dW/dr|", jump_dw, 8.0 * delta);
}

/// `dW/dr` against central differences of `W` at `q` away from the knots.
///
/// The step `δ = ε^{1/3} h` balances truncation (`δ² W'''/6`) against rounding
/// (`ε W / δ`); both are then O(ε^{2/3}) in units of the gradient scale
/// `max |dW/dr|`: 2.4e-5 in f32, 3.7e-11 in f64. The bound is 16 ε^{2/3}, for the
/// constants in `h² W''' / W'` and `W / (h W')`, which reach ~7 for the quintic.
fn derivative_matches_finite_differences<T: Real, const D: usize, K: Kernel>() {
    let mut worst = 0.0f64;
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let step = eps::<T>().cbrt() * h;
        let dw_scale = gradient_scale(&kernel, h);
        let qs = [0.15, 0.4, 0.7, 0.9, 1.2, 1.5, 1.85, 2.3, 2.6, 2.9];
        for q in qs.into_iter().filter(|&q| q < K::SUPPORT) {
            let r = T::lit(q * h);
            // The quotient divides by the distance between the points as rounded to T.
            let (r_plus, r_minus) = (T::lit(q * h + step), T::lit(q * h - step));
            let quotient = (kernel.w(r_plus).to_f64() - kernel.w(r_minus).to_f64())
                / (r_plus.to_f64() - r_minus.to_f64());
            worst = worst.max((kernel.dw_dr(r).to_f64() - quotient).abs() / dw_scale);
        }
    }
    let bound = 16.0 * eps::<T>().powf(2.0 / 3.0);
    check::<T, D, K>("|dW/dr − FD| / max|dW/dr|", worst, bound);
}

/// `grad_w(x, r) = dw_dr(r) x / r` in several directions, and exactly zero at
/// `r = 0`. `grad_w` computes the same products, so the only difference allowed is
/// their rounding: 4 ε relative, or absolute against `|dW/dr|` for small components.
fn gradient_is_radial<T: Real, const D: usize, K: Kernel>() {
    let directions = [
        [1.0, 0.0, 0.0],
        [0.6, -0.8, 0.0],
        [-0.3, 0.5, 0.7],
        [0.2, 0.9, -0.4],
    ];
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let zero = Vector::<T, D>::zeros();
        assert_eq!(kernel.grad_w(&zero, T::zero()), zero);
        for direction in directions {
            let unit = Vector::<f64, D>::from_fn(|a, _| direction[a]).normalize();
            for q in [0.05, 0.5, 1.0, 1.5, 2.5] {
                let x_ij: Vector<T, D> = (unit * q * h).map(T::lit);
                let r = x_ij.norm();
                let dw_dr = kernel.dw_dr(r);
                approx::assert_relative_eq!(
                    kernel.grad_w(&x_ij, r),
                    x_ij * (dw_dr / r),
                    epsilon = dw_dr.abs() * T::lit(4.0) * T::EPSILON,
                    max_relative = T::lit(4.0) * T::EPSILON
                );
            }
        }
    }
}

/// `W` is non-increasing in `r` and `dW/dr ≤ 0`, on a grid of 20 000 points over
/// the support and a little beyond.
///
/// Both are exact statements about the shapes, but `f(q)` sums terms of both signs,
/// so rounding can make a step look uphill. The quintic is the worst case: its
/// `f(0) = 66 = 243 − 192 + 15` carries the rounding of terms ~7 times larger, and a
/// rise of 9 ε W(0) was seen in f32 near `q = 0`, so `W` may rise by at most
/// 32 ε W(0) between neighbouring points. Its `f'(0) = 0 = −5 (81 − 96 + 15)` is a
/// cancellation of terms ~100 times `max|f'|`-sized ones, so `dW/dr` may be
/// positive by at most 256 ε max|dW/dr|.
fn monotone<T: Real, const D: usize, K: Kernel>() {
    const SAMPLES: usize = 20_000;
    let (mut rise, mut positive_slope) = (0.0f64, 0.0f64);
    for h in SMOOTHING_LENGTHS {
        let kernel = K::at::<T, D>(T::lit(h));
        let w_scale = kernel.w(T::zero()).to_f64();
        let dw_scale = gradient_scale(&kernel, h);
        let mut previous = w_scale;
        for k in 1..=SAMPLES {
            let r = T::lit(k as f64 / SAMPLES as f64 * K::SUPPORT * 1.01 * h);
            let w = kernel.w(r).to_f64();
            rise = rise.max((w - previous) / w_scale);
            positive_slope = positive_slope.max(kernel.dw_dr(r).to_f64() / dw_scale);
            previous = w;
        }
    }
    check::<T, D, K>("rise of W / W(0)", rise, 32.0 * eps::<T>());
    check::<T, D, K>("max dW/dr / max|dW/dr|", positive_slope, 256.0 * eps::<T>());
}

/// Instantiates every property for one `(T, D, kernel)`.
macro_rules! properties {
    ($module:ident, $t:ty, $d:literal, $k:ty) => {
        mod $module {
            use super::*;

            #[test]
            fn normalisation() {
                super::normalisation::<$t, $d, $k>();
            }
            #[test]
            fn partition_of_unity() {
                super::partition_of_unity::<$t, $d, $k>();
            }
            #[test]
            fn gradient_sum() {
                super::gradient_sum::<$t, $d, $k>();
            }
            #[test]
            fn gradient_consistency() {
                super::gradient_consistency::<$t, $d, $k>();
            }
            #[test]
            fn compact_support() {
                super::compact_support::<$t, $d, $k>();
            }
            #[test]
            fn continuity_at_knots() {
                super::continuity_at_knots::<$t, $d, $k>();
            }
            #[test]
            fn derivative_matches_finite_differences() {
                super::derivative_matches_finite_differences::<$t, $d, $k>();
            }
            #[test]
            fn gradient_is_radial() {
                super::gradient_is_radial::<$t, $d, $k>();
            }
            #[test]
            fn monotone() {
                super::monotone::<$t, $d, $k>();
            }
        }
    };
}

/// One module per kernel, holding `f32_2d`, `f32_3d`, `f64_2d`, `f64_3d`.
macro_rules! kernel_suite {
    ($($module:ident: $k:ty),* $(,)?) => {
        $(
            mod $module {
                use super::*;

                properties!(f32_2d, f32, 2, $k);
                properties!(f32_3d, f32, 3, $k);
                properties!(f64_2d, f64, 2, $k);
                properties!(f64_3d, f64, 3, $k);
            }
        )*
    };
}

kernel_suite!(
    cubic_spline: CubicSpline,
    wendland_c2: WendlandC2,
    quintic_spline: QuinticSpline,
);
