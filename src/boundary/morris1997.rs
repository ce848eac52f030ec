use super::{BoundaryModel, WallParams};
use crate::{Real, Vector};

/// Morris, Fox & Zhu (1997), J. Comput. Phys. 136: boundary particles fill the kernel
/// support behind the wall; their density evolves by continuity with the fluid (so
/// their pressure pushes back), and for the viscous terms a fluid particle `a` sees
/// boundary particle `B` moving with the velocity extrapolated across the wall,
/// `v_B = v_w − (d_B/d_a)(v_a − v_w)`, so `v_a − v_B = β (v_a − v_w)` with
/// `β = min(β_max, 1 + d_B/d_a)`. The cap (1.5 in the paper) keeps fluid particles
/// that come very close to the wall from seeing an unbounded shear.
#[derive(Clone, Copy, Debug, Default)]
pub struct Morris1997;

impl BoundaryModel for Morris1997 {
    const NAME: &'static str = "morris";
    const HAS_PARTICLES: bool = true;
    const REFLECTS: bool = false;
    const NEEDS_WALL_DISTANCE: bool = true;

    fn layers(support_layers: usize) -> usize {
        support_layers.max(1)
    }

    #[inline(always)]
    fn viscous_relative_velocity<T: Real, const D: usize>(
        v_a: &Vector<T, D>,
        v_wall: &Vector<T, D>,
        d_a: T,
        d_b: T,
        params: &WallParams<T>,
    ) -> Vector<T, D> {
        (v_a - v_wall) * Self::viscous_wall_factor(d_a, d_b, params)
    }

    #[inline(always)]
    fn viscous_wall_factor<T: Real>(d_a: T, d_b: T, params: &WallParams<T>) -> T {
        if d_a > T::zero() {
            (T::one() + d_b / d_a).min(params.beta_max)
        } else {
            params.beta_max
        }
    }
}
