//! The values the pair terms compute with: one pair's scalar, or a batch of pairs.
//!
//! Every pair term of the passes ([`crate::terms`], [`crate::viscosity`]) is written
//! once, generic over a [`Lane`]: the scalar `T` itself (one pair, the per-pair path
//! that wall pairs and comparisons take) or [`Lanes<T>`] ([`LANES`] pairs side by
//! side, the path of fluid–fluid pairs). A `Lanes` operation is the same operation
//! on each lane in turn, written as a loop over a fixed-size array that the compiler
//! turns into vector instructions; it neither reorders nor fuses anything, so a lane
//! gives the bits the scalar path gives for the same expression (see [`crate::simd`]
//! for why the AVX2 copies agree too). Only the order in which pair contributions
//! are *summed* differs between the two paths: per lane, then across lanes.
//!
//! The per-particle constants of a term (`ρ_i`, `c_i`, …) enter as [`Lane::splat`]
//! values, so one expression serves both paths.

use crate::Real;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// Pairs per batch of the fluid–fluid lane paths of passes A and B: four `f64`
/// lanes fill an AVX2 register.
pub const LANES: usize = 4;

/// A value of the pair terms: `T` for one pair, [`Lanes<T>`] for [`LANES`] pairs.
///
/// The method names differ from those of [`Real`] (`minimum`, not `min`) so that a
/// call on a `T` is never ambiguous between the two traits.
pub trait Lane<T: Real>:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// What picks the pairs' neighbours: `usize` for one pair, `[usize; LANES]`.
    type Index: Copy;

    /// `x` in every lane.
    fn splat(x: T) -> Self;
    /// `value(j)` for the pairs' neighbours `j`.
    fn gather(j: Self::Index, value: impl Fn(usize) -> T) -> Self;
    /// The neighbours' entries of a per-particle field.
    #[inline(always)]
    fn load(field: &[T], j: Self::Index) -> Self {
        Self::gather(j, |j| field[j])
    }
    /// `f` applied to every lane.
    fn map(self, f: impl Fn(T) -> T) -> Self;
    /// The smaller of the two, lane by lane.
    fn minimum(self, other: Self) -> Self;
    /// The square root, lane by lane.
    fn square_root(self) -> Self;
    /// `value` where `self > threshold`, zero elsewhere, lane by lane.
    fn where_above(self, threshold: T, value: Self) -> Self;
    /// The lanes added from the first to the last, starting at zero (one pair: the
    /// value itself).
    fn total(self) -> T;
}

impl<T: Real> Lane<T> for T {
    type Index = usize;

    #[inline(always)]
    fn splat(x: T) -> Self {
        x
    }

    #[inline(always)]
    fn gather(j: usize, value: impl Fn(usize) -> T) -> Self {
        value(j)
    }

    #[inline(always)]
    fn map(self, f: impl Fn(T) -> T) -> Self {
        f(self)
    }

    #[inline(always)]
    fn minimum(self, other: Self) -> Self {
        nalgebra::RealField::min(self, other)
    }

    #[inline(always)]
    fn square_root(self) -> Self {
        nalgebra::ComplexField::sqrt(self)
    }

    #[inline(always)]
    fn where_above(self, threshold: T, value: Self) -> Self {
        if self > threshold {
            value
        } else {
            T::zero()
        }
    }

    #[inline(always)]
    fn total(self) -> T {
        self
    }
}

/// [`LANES`] values of `T`, one per pair of a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<T>(pub [T; LANES]);

// The lane operations below are written out for four lanes, as straight-line code
// with no loop: the compiler then has nothing to unroll before it packs them into
// vector instructions, which keeps the optimisation of the pair loops (thousands of
// such operations once inlined) fast.
const _: () = assert!(LANES == 4, "the lane operations are written for four lanes");

impl<T: Real> Lanes<T> {
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(T, T) -> T) -> Self {
        let (a, b) = (self.0, other.0);
        Self([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
}

impl<T: Real> Lane<T> for Lanes<T> {
    type Index = [usize; LANES];

    #[inline(always)]
    fn splat(x: T) -> Self {
        Self([x; LANES])
    }

    #[inline(always)]
    fn gather(j: [usize; LANES], value: impl Fn(usize) -> T) -> Self {
        Self([value(j[0]), value(j[1]), value(j[2]), value(j[3])])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(T) -> T) -> Self {
        let a = self.0;
        Self([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }

    #[inline(always)]
    fn minimum(self, other: Self) -> Self {
        self.zip(other, nalgebra::RealField::min)
    }

    #[inline(always)]
    fn square_root(self) -> Self {
        self.map(nalgebra::ComplexField::sqrt)
    }

    #[inline(always)]
    fn where_above(self, threshold: T, value: Self) -> Self {
        self.zip(value, |x, v| if x > threshold { v } else { T::zero() })
    }

    #[inline(always)]
    fn total(self) -> T {
        let a = self.0;
        T::zero() + a[0] + a[1] + a[2] + a[3]
    }
}

macro_rules! lane_operators {
    ($($trait:ident $method:ident $op:tt;)*) => {$(
        impl<T: Real> $trait for Lanes<T> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.zip(other, |a, b| a $op b)
            }
        }
    )*};
}

lane_operators! {
    Add add +;
    Sub sub -;
    Mul mul *;
    Div div /;
}

impl<T: Real> AddAssign for Lanes<T> {
    #[inline(always)]
    fn add_assign(&mut self, other: Self) {
        *self = *self + other;
    }
}

impl<T: Real> SubAssign for Lanes<T> {
    #[inline(always)]
    fn sub_assign(&mut self, other: Self) {
        *self = *self - other;
    }
}

impl<T: Real> Neg for Lanes<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

/// The dot product of two lane vectors, summed from zero over the components.
#[inline(always)]
pub fn dot<T: Real, S: Lane<T>, const D: usize>(a: &[S; D], b: &[S; D]) -> S {
    let mut sum = S::splat(T::zero());
    for k in 0..D {
        sum += a[k] * b[k];
    }
    sum
}

/// The array `[value(0), …, value(N − 1)]`, written as a plain loop (with `seed` as
/// the entries' initial value): `std::array::from_fn` and `<[_; N]>::map` go through
/// adapters that the compiler does not always inline into the pair loops, and a
/// call per entry there costs more than the entry.
#[inline(always)]
pub fn build<S: Copy, const N: usize>(seed: S, mut value: impl FnMut(usize) -> S) -> [S; N] {
    let mut out = [seed; N];
    for (k, entry) in out.iter_mut().enumerate() {
        *entry = value(k);
    }
    out
}
