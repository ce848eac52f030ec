use super::BoundaryModel;

/// Elastic reflection, the crude third option of the source paper: walls carry no
/// particles; a fluid particle that steps into a wall is mirrored back out of it and
/// its velocity component normal to the wall reversed (relative to the wall). The
/// fluid next to a wall has a truncated kernel support, so its density and pressure
/// there are biased low.
#[derive(Clone, Copy, Debug, Default)]
pub struct Reflective;

impl BoundaryModel for Reflective {
    const NAME: &'static str = "reflective";
    const HAS_PARTICLES: bool = false;
    const REFLECTS: bool = true;

    fn layers(_support_layers: usize) -> usize {
        0
    }
}
