//! Which vector instruction sets the hot loops may use.
//!
//! The pair passes ([`crate::physics`]), the neighbour lists' filter and grid build
//! ([`crate::neighbours`]) and free-surface detection ([`crate::surface`]) are
//! compiled twice: once for the target's baseline
//! (SSE2 on x86-64) and once for AVX2 with FMA, through [`multiversion`]. The AVX2 copy
//! runs where the CPU reports both features at run time (detected once per
//! process); elsewhere, and with [`Simd::Off`], the baseline copy runs.
//!
//! The two copies give the same bits: Rust never fuses `a * b + c` into one
//! rounding by itself, and neither copy reassociates a sum, so the wider registers
//! (and AVX's three-operand instructions) change how fast the same operations run,
//! not what they compute.

/// Whether the hot loops may run their AVX2 copies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Simd {
    /// The AVX2 copies where the CPU has AVX2 and FMA (the default).
    #[default]
    Auto,
    /// The baseline copies always, for comparisons.
    Off,
}

impl Simd {
    /// Whether the AVX2 copies may run (they still need the CPU's support).
    pub fn allows_wide(self) -> bool {
        self == Self::Auto
    }

    /// The instruction set the hot loops run on this CPU: `"avx2"` or `"baseline"`.
    pub fn active(self) -> &'static str {
        if self.allows_wide() && cpu_has_avx2_fma() {
            "avx2"
        } else {
            "baseline"
        }
    }
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
fn cpu_has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
fn cpu_has_avx2_fma() -> bool {
    false
}

/// Writes a hot loop's two copies and the function that picks one:
///
/// ```text
/// simd_copies! {
///     /// Docs of the picking function.
///     fn name[T: Real, const D: usize](a: A, b: B) -> R where [] { body::<T, D> }
/// }
/// ```
///
/// gives `fn name<T: Real, const D: usize>(wide: bool, a: A, b: B) -> R`, kept out
/// of line so that profiles name it, which runs `body` (an `#[inline(always)]`
/// function) compiled for AVX2 and FMA when `wide` is true and the CPU has both,
/// and otherwise compiled for the target's baseline. The baseline copy is compiled
/// once: [`multiversion`]'s dispatcher, on a CPU without AVX2, calls it too.
macro_rules! simd_copies {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [$($generics:tt)*] ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
        where [$($bounds:tt)*]
        { $body:ident::<$($targ:tt),*> }
    ) => {
        $(#[$meta])*
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        $vis fn $name<$($generics)*>(wide: bool, $($arg: $ty),*) $(-> $ret)?
        where
            $($bounds)*
        {
            #[multiversion::multiversion(targets("x86_64+avx2+fma"))]
            #[allow(clippy::too_many_arguments)]
            fn wide_copy<$($generics)*>($($arg: $ty),*) $(-> $ret)?
            where
                $($bounds)*
            {
                multiversion::target::match_target! {
                    "x86_64+avx2+fma" => $body::<$($targ),*>($($arg),*),
                    _ => baseline_copy::<$($targ),*>($($arg),*),
                }
            }

            #[inline(never)]
            #[allow(clippy::too_many_arguments)]
            fn baseline_copy<$($generics)*>($($arg: $ty),*) $(-> $ret)?
            where
                $($bounds)*
            {
                $body::<$($targ),*>($($arg),*)
            }

            if wide {
                wide_copy::<$($targ),*>($($arg),*)
            } else {
                baseline_copy::<$($targ),*>($($arg),*)
            }
        }
    };
}

pub(crate) use simd_copies;
