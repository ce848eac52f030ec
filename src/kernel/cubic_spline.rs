use super::Kernel;
use crate::Real;

/// Monaghan's cubic B-spline (the source paper's eq. 8), support `2h`:
/// `f(q) = 2/3 − q² + q³/2` for `q ≤ 1`, `(2 − q)³/6` for `1 < q ≤ 2`, else 0;
/// σ_2 = 15/(7π), σ_3 = 3/(2π) (Monaghan & Lattanzio 1985).
#[derive(Clone, Copy, Debug, Default)]
pub struct CubicSpline;

impl Kernel for CubicSpline {
    const NAME: &'static str = "cubic_spline";
    const SUPPORT: f64 = 2.0;

    fn sigma<const D: usize>() -> f64 {
        sphlab_dimensions::cubic_spline_sigma::<D>()
    }

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        let two = T::lit(2.0);
        if q <= T::one() {
            T::lit(2.0 / 3.0) - q * q + T::lit(0.5) * q * q * q
        } else if q < two {
            let s = two - q;
            s * s * s * T::lit(1.0 / 6.0)
        } else {
            T::zero()
        }
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        // Both pieces evaluated and one selected: the pair loops see q on both sides
        // of 1 in no predictable order, and a select costs less than a mispredicted
        // branch. `max` makes the outer piece vanish for q ≥ 2.
        let s = (T::lit(2.0) - q).max(T::zero());
        let outer = T::lit(-0.5) * s * s;
        let inner = q * (T::lit(1.5) * q - T::lit(2.0));
        if q <= T::one() {
            inner
        } else {
            outer
        }
    }
}
