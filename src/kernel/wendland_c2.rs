use super::Kernel;
use crate::Real;

/// Wendland's C2 kernel (Wendland 1995), support `2h`:
/// `f(q) = (1 − q/2)^4 (2q + 1)`, σ_2 = 7/(4π), σ_3 = 21/(16π). Free of the pairing
/// instability that the cubic spline shows with many neighbours (Dehnen & Aly 2012).
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const NAME: &'static str = "wendland_c2";
    const SUPPORT: f64 = 2.0;

    fn sigma<const D: usize>() -> f64 {
        sphlab_dimensions::wendland_c2_sigma::<D>()
    }

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        if q < T::lit(2.0) {
            let s = T::one() - T::lit(0.5) * q;
            let s2 = s * s;
            s2 * s2 * (T::lit(2.0) * q + T::one())
        } else {
            T::zero()
        }
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        if q < T::lit(2.0) {
            let s = T::one() - T::lit(0.5) * q;
            T::lit(-5.0) * q * s * s * s
        } else {
            T::zero()
        }
    }
}
