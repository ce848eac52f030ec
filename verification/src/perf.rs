//! Throughput report: how fast the solver runs, where the time goes, and how the
//! cost per step grows with the particle count.
//!
//! Two parts:
//!
//! - **The dam break** ([`dam_break_row`]): the default wet-bed case at each preset
//!   (coarse, medium, fine) in f32 and f64 on 1 and 2 threads, run to a shortened end
//!   time (0.1 s by default: gate lift and the start of the collapse), writing a VTK
//!   frame every `output.frame_interval` as the real run does. Each row gives
//!   particle-steps per second (`(fluid + boundary) · steps / solver seconds`),
//!   interactions per second (neighbour-list entries evaluated, counted per particle
//!   as DualSPHysics does), neighbours per particle, the time per phase
//!   ([`sphlab::solver::PhaseTimes`] plus the frame output) and the solver's heap per
//!   particle ([`sphlab::solver::Solver::heap_bytes`]). Each row is run twice
//!   ([`Work`]): with the shipped physics, and with the work the peers' weakly
//!   compressible dam breaks do (artificial viscosity only, no free-surface
//!   treatment), which is what their quoted throughputs measure.
//! - **Scaling** ([`lattice_row`]): periodic jittered lattices (the benchmarks'
//!   scene: Taylor–Green velocity, no walls, tensor viscosity, cubic spline,
//!   h = 1.3 dx) of 10⁴, 10⁵ and 10⁶ particles in 2-D and about 10⁵ and 10⁶ in 3-D,
//!   timing a few full steps after one warm-up step.
//!
//! Timings are wall-clock and depend on the machine and its load; the report records
//! the load average before it starts. Nothing here is asserted on.

use serde::Serialize;
use sphlab::boundary::Morris1997;
use sphlab::case::{Case, DAM_BREAK_WET_BED};
use sphlab::kernel::CubicSpline;
use sphlab::physics::Physics;
use sphlab::run::{drive, RunError, VtkFrames};
use sphlab::scene::PeriodicBox;
use sphlab::solver::{Parallelism, PhaseSeconds, Solver, TimeStepping};
use sphlab::viscosity::Viscosity;
use sphlab::Real;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which physics a dam-break row runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Work {
    /// The shipped case: tensor viscosity, free-surface detection every step with
    /// `h* = 2h` and `p = 0`.
    Shipped,
    /// The peers' work: the same case with `viscosity = "none"` (artificial
    /// viscosity only) and `surface.detect = false`.
    Wcsph,
}

impl Work {
    /// The name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Self::Shipped => "shipped",
            Self::Wcsph => "wcsph",
        }
    }

    fn overrides(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Self::Shipped => &[],
            Self::Wcsph => &[("viscosity", "none"), ("surface.detect", "false")],
        }
    }
}

/// One dam-break run.
#[derive(Clone, Debug, Serialize)]
pub struct PerfRow {
    /// 2 or 3.
    pub dimension: usize,
    /// "coarse", "medium" or "fine".
    pub preset: String,
    /// "shipped" or "wcsph" ([`Work`]).
    pub work: String,
    /// "f32" or "f64".
    pub precision: String,
    /// Worker threads.
    pub threads: usize,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated end time \[s\].
    pub end_time: f64,
    /// Wall-clock seconds in solver steps (output excluded).
    pub solver_seconds: f64,
    /// `(fluid + boundary) · steps / solver_seconds`.
    pub particle_steps_per_s: f64,
    /// `fluid · steps / solver_seconds`: the fluid's share, which is what a run
    /// advances (in 3-D the walls hold twice as many particles as the fluid).
    pub fluid_particle_steps_per_s: f64,
    /// Neighbour-list entries evaluated per second of solver time.
    pub interactions_per_s: f64,
    /// Mean neighbour-list entries per particle and step.
    pub neighbours_per_particle: f64,
    /// Time per phase.
    pub phase_seconds: PhaseSeconds,
    /// Solver heap at the end divided by all particles \[bytes\].
    pub bytes_per_particle: f64,
    /// Kinetic energy at the end \[J/m\], to compare precisions and versions.
    pub kinetic_energy: f64,
}

/// Steps of one periodic lattice.
#[derive(Clone, Debug, Serialize)]
pub struct ScalingRow {
    /// 2 or 3.
    pub dimension: usize,
    /// "f32" or "f64".
    pub precision: String,
    /// Worker threads.
    pub threads: usize,
    /// Particles (all fluid).
    pub fluid_particles: usize,
    /// Timed steps.
    pub steps: u64,
    /// Wall-clock seconds per step.
    pub seconds_per_step: f64,
    /// Nanoseconds per particle and step.
    pub ns_per_particle_step: f64,
    /// `particles · steps / seconds`.
    pub particle_steps_per_s: f64,
    /// Neighbour-list entries evaluated per second.
    pub interactions_per_s: f64,
    /// Mean neighbour-list entries per particle.
    pub neighbours_per_particle: f64,
    /// Time per phase over the timed steps.
    pub phase_seconds: PhaseSeconds,
    /// Solver heap divided by particles \[bytes\].
    pub bytes_per_particle: f64,
}

/// The shipped physics against the peers' work on the same dam break: how much of
/// plain WCSPH's rate the paper's method keeps.
#[derive(Clone, Debug, Serialize)]
pub struct WorkRatio {
    /// 2 or 3.
    pub dimension: usize,
    /// The preset.
    pub preset: String,
    /// "f32" or "f64".
    pub precision: String,
    /// Worker threads.
    pub threads: usize,
    /// Interactions per second of the shipped run over those of the wcsph run.
    pub shipped_over_wcsph: f64,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct PerfReport {
    /// Simulated end time of the dam-break rows \[s\].
    pub end_time: f64,
    /// Cores the operating system offers.
    pub available_cores: usize,
    /// The vector instructions the hot loops ran (`sphlab::simd`): "avx2" or
    /// "baseline".
    pub simd: String,
    /// `/proc/loadavg` (1, 5, 15 min) before the first run, where readable.
    pub load_before: Option<String>,
    /// The dam-break runs.
    pub rows: Vec<PerfRow>,
    /// For each dam break run in both works, shipped over wcsph ([`ratios()`]).
    pub ratios: Vec<WorkRatio>,
    /// The lattice runs.
    pub scaling: Vec<ScalingRow>,
    /// Peak resident set of the whole process (`VmHWM`) at the end \[bytes\], where
    /// readable: an upper bound for the largest lattice.
    pub peak_rss_bytes: Option<u64>,
}

/// What the report covers.
#[derive(Clone, Debug)]
pub struct PerfOptions {
    /// Simulated end time of the dam breaks \[s\].
    pub end_time: f64,
    /// Presets to run (2-D).
    pub presets: Vec<String>,
    /// Presets of the 3-D dam break (f64 only; none: no 3-D rows).
    pub presets_3d: Vec<String>,
    /// Simulated end time of the 3-D dam breaks \[s\].
    pub end_time_3d: f64,
    /// Thread counts to run.
    pub threads: Vec<usize>,
    /// The physics to run each dam break with.
    pub works: Vec<Work>,
    /// Lattice sites per axis, 2-D.
    pub sites_2d: Vec<usize>,
    /// Lattice sites per axis, 3-D.
    pub sites_3d: Vec<usize>,
    /// Where the dam breaks write their frames (removed afterwards).
    pub scratch: PathBuf,
}

impl PerfOptions {
    /// The default report: every preset, 1 and 2 threads, to 0.1 s; the coarse 3-D
    /// dam break (94 852 fluid and 191 762 boundary particles) to 0.01 s; lattices
    /// of 10⁴, 10⁵, 10⁶ (2-D) and 46³ ≈ 10⁵, 100³ = 10⁶ (3-D) particles.
    pub fn standard(scratch: impl Into<PathBuf>) -> Self {
        Self {
            end_time: 0.1,
            presets: ["coarse", "medium", "fine"].map(String::from).to_vec(),
            presets_3d: vec!["coarse".into()],
            end_time_3d: 0.01,
            threads: vec![1, 2],
            works: vec![Work::Shipped, Work::Wcsph],
            sites_2d: vec![100, 316, 1000],
            sites_3d: vec![46, 100],
            scratch: scratch.into(),
        }
    }
}

impl PerfOptions {
    /// A quick look (seconds, not minutes): the coarse preset only, the 3-D dam
    /// break to 0.001 s, lattices of 10⁴ (2-D) and 22³ (3-D) particles.
    pub fn quick(scratch: impl Into<PathBuf>) -> Self {
        Self {
            presets: vec!["coarse".into()],
            end_time_3d: 0.001,
            sites_2d: vec![100],
            sites_3d: vec![22],
            ..Self::standard(scratch)
        }
    }
}

/// Runs the dam break in `dimension` (2 or 3) at `preset` in `precision` on
/// `threads` threads to `end_time` with the physics of `work`, writing its frames
/// under `scratch`.
///
/// # Errors
/// [`RunError`] when the case cannot be built, the run diverges or a frame cannot be
/// written.
pub fn dam_break_row(
    dimension: usize,
    preset: &str,
    precision: &str,
    threads: usize,
    work: Work,
    end_time: f64,
    scratch: &Path,
) -> Result<PerfRow, RunError> {
    let mut overrides: Vec<(String, String)> = [
        ("dimension", dimension.to_string()),
        ("resolution.preset", preset.to_string()),
        ("precision", precision.to_string()),
        ("time.end", end_time.to_string()),
    ]
    .map(|(k, v)| (k.to_string(), v))
    .to_vec();
    overrides.extend(
        work.overrides()
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string())),
    );
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)?;
    let dir = scratch.join(format!(
        "{dimension}d-{preset}-{precision}-{threads}-{}",
        work.name()
    ));
    let mut row = time_dam_break(&case, threads, &dir)?;
    row.preset = preset.into();
    row.work = work.name().into();
    // The frames were only written to time the output phase.
    let _ = std::fs::remove_dir_all(&dir);
    Ok(row)
}

/// Runs `case` to its end, writing a VTK frame every frame interval into `dir`, and
/// times it.
fn time_dam_break(case: &Case, threads: usize, dir: &Path) -> Result<PerfRow, RunError> {
    let mut sim = sphlab::simulation::build(case, threads)?;
    let mut vtk = VtkFrames::new(dir, case.output.frame_interval, case.time.end)?;
    let outcome = drive(&mut *sim, case.time.end, &mut [&mut vtk])?.completed()?;
    let facts = sim.facts();
    let c = sim.counters();
    let n = facts.fluid_particles + facts.boundary_particles;
    let seconds = outcome.solver_seconds.max(1e-9);
    Ok(PerfRow {
        dimension: facts.dimension,
        preset: String::new(),
        work: String::new(),
        precision: facts.precision.into(),
        threads: facts.threads,
        fluid_particles: facts.fluid_particles,
        boundary_particles: facts.boundary_particles,
        steps: c.steps,
        end_time: sim.time(),
        solver_seconds: outcome.solver_seconds,
        particle_steps_per_s: n as f64 * c.steps as f64 / seconds,
        fluid_particle_steps_per_s: facts.fluid_particles as f64 * c.steps as f64 / seconds,
        interactions_per_s: c.pair_interactions as f64 / seconds,
        neighbours_per_particle: c.pair_interactions as f64
            / (c.steps.max(1) as f64 * n.max(1) as f64),
        phase_seconds: c.phase_times.seconds(outcome.observer_seconds),
        bytes_per_particle: c.heap_bytes as f64 / n as f64,
        kinetic_energy: sim.mechanical_energy().0,
    })
}

/// Times `steps` full steps (after one warm-up step) of the periodic lattice of
/// `sites` per axis in precision `T`, dimension `D`, on `threads` threads.
///
/// # Errors
/// [`RunError`] when the thread pool cannot start or a step fails.
pub fn lattice_row<T: Real, const D: usize>(
    sites: usize,
    threads: usize,
    steps: u64,
) -> Result<ScalingRow, RunError> {
    let layout = PeriodicBox {
        sites,
        dx: 0.01,
        smoothing_ratio: 1.3,
        density: 1000.0,
        jitter: 0.1,
    };
    let length = layout.period();
    let k = 2.0 * std::f64::consts::PI / length;
    let particles = layout.particles::<T, D>(|x| {
        // Taylor–Green vortex, as in the benchmarks.
        let mut v = [0.0; D];
        let cz = x.get(2).map_or(1.0, |z| (k * z).cos());
        v[0] = (k * x[0]).sin() * (k * x[1]).cos() * cz;
        v[1] = -(k * x[0]).cos() * (k * x[1]).sin() * cz;
        v
    });
    let par = Parallelism::new(threads).map_err(|e| RunError::Threads {
        threads,
        message: e.to_string(),
    })?;
    let stepping = TimeStepping {
        cfl: T::lit(0.25),
        fixed: None,
        local_acoustic: None,
    };
    let mut s = Solver::<T, D, CubicSpline, Morris1997>::new(
        particles,
        Vec::new(),
        Physics::unbounded(1000.0, 10.0, 1.0e-3),
        Viscosity::Tensor,
        stepping,
        par,
    );
    s.periodic = layout.periodicity();
    let seconds = s.in_pool(|s| {
        s.step(f64::INFINITY)?;
        s.phase_times = Default::default();
        s.pair_interactions = 0;
        let started = Instant::now();
        for _ in 0..steps {
            s.step(f64::INFINITY)?;
        }
        Ok::<_, RunError>(started.elapsed().as_secs_f64())
    })?;
    let n = s.particles.len();
    let ps = n as f64 * steps as f64;
    Ok(ScalingRow {
        dimension: D,
        precision: T::NAME.into(),
        threads: s.threads(),
        fluid_particles: n,
        steps,
        seconds_per_step: seconds / steps as f64,
        ns_per_particle_step: seconds * 1e9 / ps,
        particle_steps_per_s: ps / seconds,
        interactions_per_s: s.pair_interactions as f64 / seconds,
        neighbours_per_particle: s.pair_interactions as f64 / ps,
        phase_seconds: s.phase_times.seconds(0.0),
        bytes_per_particle: s.heap_bytes() as f64 / n as f64,
    })
}

/// Timed steps for a lattice of `n` particles: about 4·10⁵ particle-steps, at least 3.
fn lattice_steps(n: usize) -> u64 {
    (400_000 / n.max(1)).clamp(3, 40) as u64
}

/// Runs the whole report, printing progress to stderr.
///
/// # Errors
/// The first [`RunError`] of any run.
pub fn run(opts: &PerfOptions) -> Result<PerfReport, RunError> {
    let load_before = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    let mut rows = Vec::new();
    let runs_2d = opts
        .presets
        .iter()
        .flat_map(|p| ["f64", "f32"].map(|precision| (2, p.as_str(), precision, opts.end_time)));
    let runs_3d = opts
        .presets_3d
        .iter()
        .map(|p| (3, p.as_str(), "f64", opts.end_time_3d));
    let runs: Vec<_> = runs_2d.chain(runs_3d).collect();
    // The works of one run go one after the other, so that a ratio of the two sees
    // the same machine load.
    for &(dimension, preset, precision, end_time) in &runs {
        for &threads in &opts.threads {
            for &work in &opts.works {
                eprintln!(
                    "verify: perf dam break {} {dimension}-D {preset} {precision} {threads} thread(s) ...",
                    work.name()
                );
                rows.push(dam_break_row(
                    dimension,
                    preset,
                    precision,
                    threads,
                    work,
                    end_time,
                    &opts.scratch,
                )?);
            }
        }
    }
    let _ = std::fs::remove_dir(&opts.scratch);
    let threads = opts.threads.iter().copied().max().unwrap_or(1);
    let mut scaling = Vec::new();
    for &sites in &opts.sites_2d {
        let steps = lattice_steps(sites * sites);
        eprintln!("verify: perf lattice 2-D {} particles ...", sites * sites);
        scaling.push(lattice_row::<f64, 2>(sites, threads, steps)?);
        scaling.push(lattice_row::<f32, 2>(sites, threads, steps)?);
    }
    for &sites in &opts.sites_3d {
        let steps = lattice_steps(sites.pow(3));
        eprintln!("verify: perf lattice 3-D {} particles ...", sites.pow(3));
        scaling.push(lattice_row::<f64, 3>(sites, threads, steps)?);
        scaling.push(lattice_row::<f32, 3>(sites, threads, steps)?);
    }
    Ok(PerfReport {
        end_time: opts.end_time,
        available_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        simd: sphlab::simd::Simd::Auto.active().into(),
        load_before,
        ratios: ratios(&rows),
        rows,
        scaling,
        peak_rss_bytes: peak_rss(),
    })
}

/// Shipped over wcsph interactions per second, for every dam break that `rows`
/// holds in both works, in the rows' order.
pub fn ratios(rows: &[PerfRow]) -> Vec<WorkRatio> {
    let same_run = |a: &PerfRow, b: &PerfRow| {
        (a.dimension, &a.preset, &a.precision, a.threads)
            == (b.dimension, &b.preset, &b.precision, b.threads)
    };
    rows.iter()
        .filter(|r| r.work == Work::Shipped.name())
        .filter_map(|shipped| {
            let wcsph = rows
                .iter()
                .find(|r| r.work == Work::Wcsph.name() && same_run(r, shipped))?;
            Some(WorkRatio {
                dimension: shipped.dimension,
                preset: shipped.preset.clone(),
                precision: shipped.precision.clone(),
                threads: shipped.threads,
                shipped_over_wcsph: shipped.interactions_per_s / wcsph.interactions_per_s,
            })
        })
        .collect()
}

fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Peers' throughput on the 2-D dam break, ~15 000 fluid particles, 2 threads,
/// particle-steps per second, as quoted in issue 6 (measured elsewhere).
const PEERS: [(&str, f64); 3] = [
    ("DualSPHysics 5.4", 2.2e6),
    ("PySPH 1.0b2 (upper)", 2.0e6),
    ("SPlisHSPlasH 2.16 (upper)", 2.9e6),
];

/// The report as Markdown.
pub fn markdown(r: &PerfReport) -> String {
    let mut md = String::from("# Throughput\n\n");
    md += &format!(
        "Default wet-bed dam break to t = {} s (VTK frame every 0.02 s), {} cores, {} \
         instructions in the hot loops, load average before the runs: {}. Particle-steps/s = (fluid + boundary) · steps / \
         solver seconds; interactions = neighbour-list entries evaluated. Work \
         \"shipped\" is the case as shipped (tensor viscosity, free-surface treatment \
         every step); \"wcsph\" is the peers' work (artificial viscosity only, no \
         surface treatment).\n\n",
        r.end_time,
        r.available_cores,
        r.simd,
        r.load_before.as_deref().unwrap_or("unknown"),
    );
    md += "| work | D | preset | precision | threads | fluid + boundary | steps | M particle-steps/s | M fluid particle-steps/s | M interactions/s | neighbours | neighbours s | forces s | integration s | output s | bytes/particle |";
    for (name, _) in PEERS {
        md += &format!(" × {name} |");
    }
    md += "\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|";
    md += &"---|".repeat(PEERS.len());
    md += "\n";
    for row in &r.rows {
        let p = &row.phase_seconds;
        md += &format!(
            "| {} | {} | {} | {} | {} | {} + {} | {} | {:.2} | {:.2} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} |",
            row.work,
            row.dimension,
            row.preset,
            row.precision,
            row.threads,
            row.fluid_particles,
            row.boundary_particles,
            row.steps,
            row.particle_steps_per_s / 1e6,
            row.fluid_particle_steps_per_s / 1e6,
            row.interactions_per_s / 1e6,
            row.neighbours_per_particle,
            p.neighbours,
            p.forces,
            p.integration,
            p.output,
            row.bytes_per_particle,
        );
        for (_, peer) in PEERS {
            md += &format!(" {:.2} |", row.particle_steps_per_s / peer);
        }
        md += "\n";
    }
    md += "\nThe peers' numbers are those quoted in issue 6 (2-D, 2 threads, ~15 000 \
           fluid particles); compare them with the 2-D 2-thread rows.\n";
    if !r.ratios.is_empty() {
        md += "\n## Shipped over wcsph\n\nInteractions per second of the shipped run over \
               those of the wcsph run of the same dam break.\n\n\
               | D | preset | precision | threads | shipped / wcsph |\n|---|---|---|---|---|\n";
        for q in &r.ratios {
            md += &format!(
                "| {} | {} | {} | {} | {:.2} |\n",
                q.dimension, q.preset, q.precision, q.threads, q.shipped_over_wcsph
            );
        }
    }
    let find = |work: &str, preset: &str, precision: &str, threads: usize| {
        r.rows.iter().find(|row| {
            row.dimension == 2
                && row.work == work
                && row.preset == preset
                && row.precision == precision
                && row.threads == threads
        })
    };
    md += "\n| work | preset | f32 / f64 (2 threads) | neighbours | forces | integration | 2 / 1 threads (f64) |\n|---|---|---|---|---|---|---|\n";
    for work in [Work::Shipped, Work::Wcsph].map(Work::name) {
        for preset in ["coarse", "medium", "fine"] {
            if let (Some(f32_2), Some(f64_2), Some(f64_1)) = (
                find(work, preset, "f32", 2),
                find(work, preset, "f64", 2),
                find(work, preset, "f64", 1),
            ) {
                // Each phase's f64 time over its f32 time: how much faster f32 ran it.
                let (p32, p64) = (&f32_2.phase_seconds, &f64_2.phase_seconds);
                md += &format!(
                    "| {work} | {preset} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                    f32_2.particle_steps_per_s / f64_2.particle_steps_per_s,
                    p64.neighbours / p32.neighbours,
                    p64.forces / p32.forces,
                    p64.integration / p32.integration,
                    f64_2.particle_steps_per_s / f64_1.particle_steps_per_s
                );
            }
        }
    }
    md += "\nThe phase columns are each phase's f64 seconds over its f32 seconds (2 \
           threads): how much faster f32 ran it.\n";
    md += "\n## Cost per step against particle count\n\nPeriodic jittered lattices \
           (Taylor–Green velocity, tensor viscosity, cubic spline, h = 1.3 dx), timed \
           after one warm-up step.\n\n";
    md += "| D | precision | threads | particles | steps | s/step | ns per particle-step | M particle-steps/s | M interactions/s | neighbours | neighbours s | forces s | integration s | bytes/particle |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for row in &r.scaling {
        let p = &row.phase_seconds;
        md += &format!(
            "| {} | {} | {} | {} | {} | {:.4} | {:.0} | {:.2} | {:.1} | {:.1} | {:.3} | {:.3} | {:.3} | {:.0} |\n",
            row.dimension,
            row.precision,
            row.threads,
            row.fluid_particles,
            row.steps,
            row.seconds_per_step,
            row.ns_per_particle_step,
            row.particle_steps_per_s / 1e6,
            row.interactions_per_s / 1e6,
            row.neighbours_per_particle,
            p.neighbours,
            p.forces,
            p.integration,
            row.bytes_per_particle,
        );
    }
    if let Some(rss) = r.peak_rss_bytes {
        md += &format!(
            "\nPeak resident set of the process: {:.0} MiB.\n",
            rss as f64 / (1024.0 * 1024.0)
        );
    }
    md
}
