//! Periodic axes and the minimum-image convention.

use crate::{Real, Vector};

/// Periodic axes: `Some((lo, hi))` wraps axis `k` onto `[lo, hi)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodicity<T: Real, const D: usize> {
    /// The period interval of each axis, or `None` for an open axis.
    pub axes: [Option<(T, T)>; D],
}

impl<T: Real, const D: usize> Default for Periodicity<T, D> {
    fn default() -> Self {
        Self { axes: [None; D] }
    }
}

impl<T: Real, const D: usize> Periodicity<T, D> {
    /// `true` when any axis is periodic.
    pub fn any(&self) -> bool {
        self.axes.iter().any(Option::is_some)
    }

    /// `x_i − x_j` with the minimum-image convention on periodic axes.
    #[inline(always)]
    pub fn separation(&self, x_i: &Vector<T, D>, x_j: &Vector<T, D>) -> Vector<T, D> {
        self.minimum_image(x_i - x_j)
    }

    /// The minimum image of `d = x_i − x_j`, the difference of two positions in the
    /// periodic intervals, which is what [`Self::separation`] returns: on each
    /// periodic axis, `d` less or plus one period when it is more than half a period.
    #[inline(always)]
    pub fn minimum_image(&self, mut d: Vector<T, D>) -> Vector<T, D> {
        for k in 0..D {
            d[k] = self.image_on(k, d[k]);
        }
        d
    }

    /// The minimum image of the difference `d` of two positions along axis `k`:
    /// [`Self::minimum_image`] one component at a time.
    #[inline(always)]
    pub fn image_on(&self, k: usize, d: T) -> T {
        match self.axes[k] {
            Some((lo, hi)) => {
                let period = hi - lo;
                let half = period * T::lit(0.5);
                if d > half {
                    d - period
                } else if d < -half {
                    d + period
                } else {
                    d
                }
            }
            None => d,
        }
    }

    /// Wraps a position into the periodic intervals.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vector<T, D>) {
        for (k, axis) in self.axes.iter().enumerate() {
            if let Some((lo, hi)) = axis {
                let period = *hi - *lo;
                if x[k] >= *hi {
                    x[k] -= period;
                } else if x[k] < *lo {
                    x[k] += period;
                }
            }
        }
    }
}
