//! The scalar type: `Real` is implemented for exactly `f32` and `f64`.
//!
//! It is built on [`nalgebra::RealField`] so that vectors and matrices work, and
//! exposes what sphlab needs from num-traits (conversions, bit patterns) as its own
//! methods. `num_traits::Float` is deliberately not part of the bound: it defines
//! `sqrt`, `abs`, … a second time and every call would become ambiguous (E0034).

use nalgebra::RealField;
use std::fmt::{Debug, Display, LowerExp};

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point type the solver runs in: `f32` or `f64`.
pub trait Real:
    RealField
    + Copy
    + Default
    + Debug
    + Display
    + LowerExp
    + Send
    + Sync
    + serde::Serialize
    + serde::de::DeserializeOwned
    + sealed::Sealed
    + 'static
{
    /// The name a case file uses for this precision.
    const NAME: &'static str;
    /// Machine epsilon.
    const EPSILON: Self;
    /// The largest finite value: the start of a running minimum.
    const MAX: Self;

    /// A literal or any `f64` value, rounded to this precision.
    fn lit(x: f64) -> Self;
    /// A count (`usize`), rounded to this precision.
    fn count(n: usize) -> Self;
    /// Widening (or identity) conversion to `f64`, for reports and output.
    fn to_f64(self) -> f64;
    /// Conversion to `f32`, for compact output frames.
    fn to_f32(self) -> f32;
    /// `true` unless NaN or infinite.
    fn finite(self) -> bool;
    /// Bit pattern, widened to 64 bits, for bitwise comparisons in tests.
    fn bits(self) -> u64;
    /// `x^n` for a small integer power, by repeated multiplication.
    #[inline(always)]
    fn powu(self, n: u32) -> Self {
        let mut acc = Self::one();
        for _ in 0..n {
            acc *= self;
        }
        acc
    }
}

impl Real for f32 {
    const NAME: &'static str = "f32";
    const EPSILON: Self = f32::EPSILON;
    const MAX: Self = f32::MAX;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn count(n: usize) -> Self {
        n as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn bits(self) -> u64 {
        u64::from(self.to_bits())
    }
}

impl Real for f64 {
    const NAME: &'static str = "f64";
    const EPSILON: Self = f64::EPSILON;
    const MAX: Self = f64::MAX;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn count(n: usize) -> Self {
        n as f64
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn bits(self) -> u64 {
        self.to_bits()
    }
}
