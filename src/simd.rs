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
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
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
