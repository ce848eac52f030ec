//! The generalised wall boundary condition of Adami, Hu & Adams (2012), "A
//! generalized wall boundary condition for smoothed particle hydrodynamics",
//! *J. Comput. Phys.* 231(21), 7057–7075.
//!
//! Dummy particles fill the kernel support behind the wall, as for
//! [`super::Crespo2007`], but they keep no density of their own: at every evaluation
//! of the rates (after the neighbour lists, before the force passes) each dummy
//! particle `w` takes its state from the fluid particles `f` within its support,
//! with Shepard weights `W_wf`:
//!
//! - pressure (their eq. 27), `p_w = Σ_f (p_f + (g − a_w) · x_wf ρ_f) W_wf /
//!   Σ_f W_wf` with `x_wf = x_w − x_f`, `g` the body force and `a_w` the wall's
//!   acceleration ([`super::Motion::acceleration`]): the fluid's pressure carried
//!   across the wall by the hydrostatic (and inertial) gradient, so that a resting
//!   tank's walls carry exactly the weight of the water above them. It is held at 0
//!   or above, so that a wall never pulls on the fluid;
//! - density from the equation of state inverted at that pressure (with the
//!   particle's own stiffness under the paper's depth-dependent `B`), so that the
//!   pair terms see a consistent `p/ρ²`;
//! - velocity (their eq. 22), with `ṽ_w = Σ_f v_f W_wf / Σ_f W_wf` and `v_wall`
//!   the wall's prescribed velocity:
//!   - no-slip (`walls.slip = "no_slip"`, the default): `v_w = 2 v_wall − ṽ_w`, the
//!     fluid's velocity relative to the wall mirrored across it, so the viscous terms
//!     see the shear of a fluid at rest on the wall;
//!   - free-slip (`walls.slip = "free_slip"`): only the normal part is mirrored,
//!     `v_w = ṽ_w + 2 ((v_wall − ṽ_w) · n) n` with `n` the normal of the wall face
//!     nearest to the particle ([`super::WallPass::normal`]), so the viscous terms
//!     see no shear along the wall.
//!
//! The continuity equation of a fluid particle sees the same dummy velocity, so the
//! mirrored normal velocity makes a wall resist penetration through the density as
//! well as through the pressure. A dummy particle with no fluid within its support
//! is set to `p = 0`, `ρ = ρ0` (under `B > 0`) and the wall's velocity. Dummy
//! particles move rigidly with their wall.
//!
//! The paper's wall acceleration enters for walls that move by a velocity table
//! (piecewise-constant acceleration); a wall at constant velocity, such as the
//! dam-break gate, has `a_w = 0`. Corner particles take the normal of their nearest
//! face, which for free slip mirrors one velocity component of the two.

use super::{BoundaryModel, WallPass};
use crate::kernel::Kernel;
use crate::{Real, Vector};

/// Adami et al. (2012) dummy particles; case-file name `"adami2012"`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Adami2012;

impl BoundaryModel for Adami2012 {
    const NAME: &'static str = "adami2012";
    const HAS_PARTICLES: bool = true;
    const REFLECTS: bool = false;
    const WALL_CONTINUITY: bool = false;
    const HAS_WALL_PASS: bool = true;

    fn layers(support_layers: usize) -> usize {
        support_layers.max(1)
    }

    fn wall_pass<T: Real, const D: usize, K: Kernel>(pass: WallPass<'_, T, D>) {
        pass.set_each(|pass, b| extrapolate::<T, D, K>(pass, b));
    }
}

/// `(ρ_w, p_w, v_w)` of dummy particle `b` (the module's formulas).
fn extrapolate<T: Real, const D: usize, K: Kernel>(
    pass: &WallPass<'_, T, D>,
    b: usize,
) -> (T, T, Vector<T, D>) {
    let i = pass.n_fluid + b;
    let h_i = pass.h[i];
    let half = T::lit(0.5);
    let gravity = pass.body_force - pass.wall_acceleration(b);
    let (mut sum_w, mut sum_p) = (T::zero(), T::zero());
    let mut sum_v = Vector::<T, D>::zeros();
    for (j, x_wf, r) in pass.fluid_neighbours(b) {
        let w = K::at::<T, D>((h_i + pass.h[j]) * half).w(r);
        sum_w += w;
        sum_p += (pass.fluid_p[j] + gravity.dot(&x_wf) * pass.fluid_rho[j]) * w;
        sum_v += pass.fluid_v[j] * w;
    }
    let v_wall = pass.walls[usize::from(pass.wall[b])].velocity;
    let eos = pass.eos;
    let stiffness = eos.stiffness_at(pass.x[i][1]);
    if sum_w <= T::zero() {
        return (eos.density_for_pressure(T::zero(), stiffness), T::zero(), v_wall);
    }
    let p = (sum_p / sum_w).max(T::zero());
    let v_fluid = sum_v / sum_w;
    let two = T::lit(2.0);
    let v = if pass.free_slip {
        let n = pass.normal(b);
        v_fluid + n * (two * (v_wall - v_fluid).dot(&n))
    } else {
        v_wall * two - v_fluid
    };
    (eos.density_for_pressure(p, stiffness), p, v)
}
