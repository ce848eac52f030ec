use super::{BoundaryModel, WallParams};
use crate::{Real, Vector};

/// Monaghan (1994), J. Comput. Phys. 110: one layer of boundary particles carrying
/// mass, density and pressure that enter every SPH sum, plus the Lennard-Jones
/// repulsion of eqs. (21)–(22),
/// `f = D [(r0/r)^12 − (r0/r)^6] x_ij / r²` for `r < r0` (an acceleration, m/s²),
/// with `D = 5 g H` and `r0` the initial spacing, so the force vanishes at `r0` and
/// grows steeply closer in.
#[derive(Clone, Copy, Debug, Default)]
pub struct Monaghan1994;

impl BoundaryModel for Monaghan1994 {
    const NAME: &'static str = "monaghan";
    const HAS_PARTICLES: bool = true;
    const REFLECTS: bool = false;

    fn layers(_support_layers: usize) -> usize {
        1
    }

    #[inline(always)]
    fn wall_acceleration<T: Real, const D: usize>(
        x_ij: &Vector<T, D>,
        r: T,
        params: &WallParams<T>,
    ) -> Vector<T, D> {
        if r >= params.lj_r0 || r <= T::zero() {
            return Vector::zeros();
        }
        let s = params.lj_r0 / r;
        let s2 = s * s;
        let s6 = s2 * s2 * s2;
        x_ij * (params.lj_strength * (s6 * s6 - s6) / (r * r))
    }
}
