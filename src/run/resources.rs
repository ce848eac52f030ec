//! What a run may ask of the machine, checked before anything is allocated: the
//! particle count and memory a case needs, and the worker threads.

use crate::case::{Case, CaseError, Geometry, Precision};

/// How many worker threads per core a run may ask for: more only add switching
/// (100 000 threads on 2 cores left the coarse case at t < 0.02 s after a minute).
pub const THREADS_PER_CORE: usize = 4;

/// The thread count of a run (`threads`, from `--threads`, over the case's), refused when
/// above [`THREADS_PER_CORE`] per core of this machine.
///
/// # Errors
/// [`CaseError::Invalid`] naming `--threads` or `threads`, with the limit.
pub fn checked_threads(case: &Case, threads: Option<usize>) -> Result<usize, CaseError> {
    let (threads, key) = match threads {
        Some(t) => (t, "--threads"),
        None => (case.threads, "threads"),
    };
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let limit = THREADS_PER_CORE * cores;
    if threads > limit {
        return Err(CaseError::invalid(
            key,
            format!(
                "must be at most {limit} ({THREADS_PER_CORE} per core; this machine has \
                 {cores}), or 0 for one per core (got {threads})"
            ),
        ));
    }
    Ok(threads)
}

/// Heap bytes per particle assumed by [`Estimate`], f64: about twice what the solver
/// holds in the shipped dam break (`verify perf` reports it), for the neighbour
/// lists of denser packings and the output copies.
const BYTES_PER_PARTICLE_F64: f64 = 1000.0;
/// As [`BYTES_PER_PARTICLE_F64`], f32.
const BYTES_PER_PARTICLE_F32: f64 = 700.0;

/// A case's size, estimated from its geometry and resolution before any particle
/// is laid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Fluid and wall particles (an upper estimate of the walls: every layer of
    /// every wall of the tank).
    pub particles: f64,
    /// Heap bytes the run needs.
    pub bytes: f64,
}

impl Estimate {
    /// The estimate for `case`.
    pub fn of(case: &Case) -> Self {
        let dx = case.spacing();
        let d = i32::from(case.dimension == 3);
        let width = if d == 1 {
            case.geometry.tank_width()
        } else {
            1.0
        };
        let per_volume = 1.0 / dx.powi(2 + d);
        let layers = (3.0 * case.resolution.smoothing_ratio).ceil() * dx;
        let (fluid, walls) = match &case.geometry {
            Geometry::DamBreak(g) => {
                let area = g.reservoir_length * g.reservoir_depth
                    + (g.tank_length - g.reservoir_length) * g.layer_depth;
                let shell = tank_shell(g.tank_length, g.tank_height, g.tank_width, d, layers)
                    + layers * g.reservoir_depth * width;
                (area * width, shell)
            }
            Geometry::Hydrostatic(g) => (
                g.tank_length * g.depth * width,
                tank_shell(g.tank_length, g.tank_height, g.tank_width, d, layers),
            ),
            Geometry::Tank(g) => {
                let blocks: f64 = case
                    .fluid_blocks
                    .iter()
                    .map(|b| {
                        let side = |k: usize| match (b.lo.get(k), b.hi.get(k)) {
                            (Some(lo), Some(hi)) => (hi - lo).max(0.0),
                            _ => 1.0,
                        };
                        side(0) * side(1) * if d == 1 { side(2) } else { 1.0 }
                    })
                    .sum();
                let lid = if g.closed {
                    layers * g.tank_length * width
                } else {
                    0.0
                };
                (
                    blocks,
                    tank_shell(g.tank_length, g.tank_height, g.tank_width, d, layers) + lid,
                )
            }
            Geometry::Film(g) => (g.side * g.side * width, 2.0 * layers * g.side * width),
            Geometry::Channel(g) => (g.width * g.width * width, 2.0 * layers * g.width * width),
        };
        let particles = (fluid + walls) * per_volume;
        let per_particle = match case.precision {
            Precision::F64 => BYTES_PER_PARTICLE_F64,
            Precision::F32 => BYTES_PER_PARTICLE_F32,
        };
        Self {
            particles,
            bytes: particles * per_particle,
        }
    }
}

/// The volume (area in 2-D) of `layers` thick walls around an open tank's floor and
/// sides.
fn tank_shell(length: f64, height: f64, width: f64, d: i32, layers: f64) -> f64 {
    if d == 0 {
        layers * (length + 2.0 * height + 4.0 * layers)
    } else {
        let outer = |a: f64| a + 2.0 * layers;
        outer(length) * outer(width) * (height + layers) - length * width * height
    }
}

/// The memory available to a new process \[bytes\]: `MemAvailable` of
/// `/proc/meminfo`, `None` where the system does not say.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Reads a size such as `64G`, `512M`, `1.5T` or `1000000` (bytes), in powers of 1024.
///
/// # Errors
/// A sentence naming what is allowed.
pub fn parse_bytes(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let (number, unit) = match t.find(|c: char| c.is_ascii_alphabetic()) {
        Some(i) => t.split_at(i),
        None => (t, ""),
    };
    let scale = match unit.trim().to_ascii_uppercase().trim_end_matches('B') {
        "" => 1.0,
        "K" | "KI" => 1024.0,
        "M" | "MI" => 1024f64.powi(2),
        "G" | "GI" => 1024f64.powi(3),
        "T" | "TI" => 1024f64.powi(4),
        _ => {
            return Err(format!(
                "unknown unit `{unit}` in `{text}`; use K, M, G or T"
            ))
        }
    };
    match number.trim().parse::<f64>() {
        Ok(n) if n.is_finite() && n > 0.0 => Ok(n * scale),
        _ => Err(format!(
            "`{text}` is not a size; give a positive number with K, M, G or T, e.g. 64G"
        )),
    }
}

/// `bytes` in the largest binary unit that keeps the number at least 1 (`1.5 GiB`,
/// `12.0 MiB`, `800 B`).
fn size(bytes: f64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes;
    let mut unit = None;
    for u in UNITS {
        if value < 1024.0 {
            break;
        }
        value /= 1024.0;
        unit = Some(u);
    }
    match unit {
        Some(u) => format!("{value:.1} {u}"),
        None => format!("{bytes:.0} B"),
    }
}

/// Refuses a case whose estimated memory exceeds `limit` (default: the machine's
/// available memory) or whose particles could not be numbered.
///
/// # Errors
/// [`CaseError::Invalid`] naming `resolution`, with the estimate and the limit.
pub fn check_memory(case: &Case, limit: Option<f64>) -> Result<Estimate, CaseError> {
    let estimate = Estimate::of(case);
    let key = "resolution";
    if estimate.particles.is_nan() || estimate.particles >= f64::from(u32::MAX) {
        return Err(CaseError::invalid(
            key,
            format!(
                "the case would have about {:.2e} particles (dx = {:.3e} m), more than the \
                 {} one run can number; lower resolution.particles_per_depth or the \
                 geometry's size",
                estimate.particles,
                case.spacing(),
                u32::MAX
            ),
        ));
    }
    let (limit, what) = match limit {
        Some(l) => (l, "--max-memory"),
        None => match available_memory() {
            Some(l) => (l, "the memory available on this machine"),
            None => return Ok(estimate),
        },
    };
    if estimate.bytes > limit {
        return Err(CaseError::invalid(
            key,
            format!(
                "the case would have about {:.3e} particles (dx = {:.3e} m) and need about \
                 {}, more than {what} ({}); lower resolution.particles_per_depth, or give \
                 --max-memory to allow more",
                estimate.particles,
                case.spacing(),
                size(estimate.bytes),
                size(limit)
            ),
        ));
    }
    Ok(estimate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_with_their_units() {
        assert_eq!(parse_bytes("64G").unwrap(), 64.0 * 1024f64.powi(3));
        assert_eq!(parse_bytes("1.5 GiB").unwrap(), 1.5 * 1024f64.powi(3));
        assert_eq!(parse_bytes("1000").unwrap(), 1000.0);
        assert!(parse_bytes("-1G").is_err() && parse_bytes("3X").is_err());
    }

    #[test]
    fn sizes_print_in_a_unit_that_keeps_them_readable() {
        assert_eq!(size(800.0), "800 B");
        assert_eq!(size(1024.0 * 1024.0), "1.0 MiB");
        assert_eq!(size(1.5 * 1024f64.powi(3)), "1.5 GiB");
        assert_eq!(size(64.0 * 1024f64.powi(4)), "64.0 TiB");
    }

    #[test]
    fn the_estimate_is_near_the_particles_laid() {
        for (dimension, preset) in [(2, "coarse"), (2, "medium"), (3, "coarse")] {
            let case = Case::from_toml_str(&format!(
                "dimension = {dimension}\n[resolution]\npreset = \"{preset}\""
            ))
            .unwrap();
            let sim = crate::simulation::build(&case, 1).unwrap();
            let facts = sim.facts();
            let laid = (facts.fluid_particles + facts.boundary_particles) as f64;
            let ratio = Estimate::of(&case).particles / laid;
            assert!(
                (1.0..2.0).contains(&ratio),
                "{dimension}-D {preset}: estimate / laid = {ratio}"
            );
        }
    }

    #[test]
    fn an_absurd_resolution_is_refused_before_allocation() {
        let case = Case::from_toml_str("[resolution]\nparticles_per_depth = 20000").unwrap();
        let e = check_memory(&case, Some(64.0 * 1024f64.powi(3))).unwrap_err();
        assert!(e.to_string().contains("--max-memory"), "{e}");
        let case = Case::from_toml_str("[geometry]\ntank_length = 1e300").unwrap();
        let e = check_memory(&case, None).unwrap_err();
        assert!(e.to_string().contains("number"), "{e}");
    }
}
