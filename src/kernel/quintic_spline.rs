use super::Kernel;
use crate::Real;

/// The quintic spline (Schoenberg; used by Morris, Fox & Zhu 1997), support `3h`:
/// `f(q) = (3 − q)^5 − 6 (2 − q)^5 + 15 (1 − q)^5`, each term only while its base is
/// positive; σ_2 = 7/(478π), σ_3 = 1/(120π) (from `∫ f 2πq dq = 478π/7` and
/// `∫ f 4πq² dq = 120π` over `[0, 3]`).
#[derive(Clone, Copy, Debug, Default)]
pub struct QuinticSpline;

#[inline(always)]
fn pos_pow<T: Real>(s: T, n: u32) -> T {
    if s > T::zero() {
        s.powu(n)
    } else {
        T::zero()
    }
}

impl Kernel for QuinticSpline {
    const NAME: &'static str = "quintic_spline";
    const SUPPORT: f64 = 3.0;

    fn sigma<const D: usize>() -> f64 {
        sphlab_dimensions::quintic_spline_sigma::<D>()
    }

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        pos_pow(T::lit(3.0) - q, 5) - T::lit(6.0) * pos_pow(T::lit(2.0) - q, 5)
            + T::lit(15.0) * pos_pow(T::one() - q, 5)
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        T::lit(-5.0)
            * (pos_pow(T::lit(3.0) - q, 4) - T::lit(6.0) * pos_pow(T::lit(2.0) - q, 4)
                + T::lit(15.0) * pos_pow(T::one() - q, 4))
    }
}
