//! No density diffusion: the source paper's continuity equation (SPEC eq. 12).

use super::{DensityDiffusion, DiffusionPair, DiffusionParams};
use crate::lanes::Lane;
use crate::Real;

/// No density diffusion (the paper's choice); name `"none"`.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoDiffusion;

impl DensityDiffusion for NoDiffusion {
    const NAME: &'static str = "none";
    const ACTIVE: bool = false;

    #[inline(always)]
    fn rate<T: Real, S: Lane<T>, const D: usize>(
        _pair: &DiffusionPair<'_, S, D>,
        _params: &DiffusionParams<T>,
    ) -> S {
        S::splat(T::zero())
    }
}
