//! Running a case: the one place where the names in a case file become types, the
//! time loop with its outputs, and the run summary.
//!
//! [`run_case`] matches `precision`, `dimension`, `kernel` and `boundary` onto a
//! monomorphised [`Solver`]; everything below that match is generic and static.

use crate::boundary::{BoundaryModel, Monaghan1994, Morris1997, Reflective, WallParams};
use crate::case::{
    BoundaryName, Case, CaseError, KernelName, Precision, SimdName, ViscosityName, ViscousStepName,
};
use crate::eos::{Stiffness, Tait};
use crate::implicit::ViscousStep;
use crate::kernel::{CubicSpline, Kernel, QuinticSpline, WendlandC2};
use crate::output::{self, CsvSeries, OutputError, ParticleFrame, PictureStyle, VtkSeries};
use crate::physics::{ArtificialViscosity, Physics};
use crate::profile::{Profile, Region, Source, GRID_PER_SPACING};
use crate::scene::{ChannelLayout, ChannelTop, Gate, TankLayout};
use crate::simd::Simd;
use crate::solver::{EnergyBudget, Parallelism, PhaseSeconds, Solver, StepError, TimeStepping};
use crate::surface::SurfaceTreatment;
use crate::viscosity::Viscosity;
use crate::{Real, Vector};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// How a run is carried out (as opposed to what is simulated, which is the case).
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder; created if missing.
    pub out_dir: PathBuf,
    /// Worker threads, overriding the case's `threads` (0 = all cores).
    pub threads: Option<usize>,
    /// Show a progress bar (on a terminal only).
    pub progress: bool,
    /// Write VTK, PNG and CSV output (the summary is always written).
    pub write_output: bool,
}

impl RunOptions {
    /// Output into `out_dir`, with progress and all outputs.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            threads: None,
            progress: true,
            write_output: true,
        }
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The case is invalid (exit code 2).
    #[error(transparent)]
    Case(#[from] CaseError),
    /// The simulation diverged; the frames written so far are kept.
    #[error("{source} (output so far kept in {out_dir})")]
    Diverged {
        /// The cause.
        source: StepError,
        /// Where the output is.
        out_dir: PathBuf,
        /// The summary of the run up to the failure.
        summary: Box<RunSummary>,
    },
    /// A step failed in a run that keeps no output folder (studies, tests).
    #[error(transparent)]
    Step(#[from] StepError),
    /// Writing output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The thread pool could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Requested threads.
        threads: usize,
        /// The cause.
        message: String,
    },
}

impl RunError {
    /// The process exit code for this error: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Case(e) => e.exit_code(),
            _ => 1,
        }
    }
}

/// What a run reports in `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Case name.
    pub case: String,
    /// "completed" or "diverged".
    pub status: String,
    /// The divergence message, if any.
    pub error: Option<String>,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles (walls and gate).
    pub boundary_particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached \[s\].
    pub end_time: f64,
    /// Wall-clock time of the whole run \[s\].
    pub wall_seconds: f64,
    /// Wall-clock time spent in solver steps, output excluded \[s\].
    pub solver_seconds: f64,
    /// (particle, neighbour) entries evaluated over the run, counted per particle.
    pub pair_interactions: u64,
    /// `pair_interactions / solver_seconds`.
    pub pair_interactions_per_second: f64,
    /// `(fluid + boundary particles) · steps / solver_seconds`.
    pub particle_steps_per_second: f64,
    /// Mean neighbours per particle and step.
    pub neighbours_per_particle: f64,
    /// Builds of the neighbour grid (once per step without a Verlet skin).
    pub neighbour_builds: u64,
    /// Steps that widened the lists of particles whose `h` grew, instead of a build.
    pub neighbour_widenings: u64,
    /// Where the time went: the solver's phases (their sum is about
    /// `solver_seconds`) and the output \[s\].
    pub phase_seconds: PhaseSeconds,
    /// Worker threads.
    pub threads: usize,
    /// The vector instructions the hot loops ran: "avx2" or "baseline".
    pub simd: String,
    /// "f32" or "f64".
    pub precision: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Kernel name.
    pub kernel: String,
    /// Boundary model name.
    pub boundary: String,
    /// Viscosity operator name.
    pub viscosity: String,
    /// Tait stiffness form: "depth" (eq. 10) or "constant".
    pub eos_stiffness: String,
    /// Initial particle spacing \[m\].
    pub spacing: f64,
    /// Smoothing length \[m\].
    pub smoothing_length: f64,
    /// Tank length actually used \[m\] (a multiple of the spacing).
    pub tank_length: f64,
    /// Gate position actually used \[m\], if there is a gate.
    pub gate_x: Option<f64>,
    /// Fluid particles that ever left the tank.
    pub leaked_particles: usize,
    /// Final kinetic energy \[J\] (per metre in 2-D).
    pub kinetic_energy: f64,
    /// The energy budget at the end (see [`EnergyBudget`]) \[J\] (per metre in 2-D).
    pub energy: EnergyBudget,
    /// Deviation of the budget's total from its initial value at the end time \[%\].
    pub energy_deviation_percent: f64,
    /// The largest `|deviation|` over the run, sampled at every row of
    /// `timeseries.csv` (every frame and snapshot time) \[%\].
    pub max_energy_deviation_percent: f64,
    /// Mean fluid speed at the end \[m/s\].
    pub mean_speed: f64,
    /// The most fluid particles ever found stuck to the lifted gate (see
    /// [`stuck_to_gate`]), checked at every output time once the gate bottom is
    /// above the water; `None` without a gate.
    pub gate_stuck_particles: Option<usize>,
    /// Largest x reached by the bore front \[m\] (dam break).
    pub front_x: f64,
    /// Fluid particles flagged as free surface at the end (0 without detection).
    pub surface_particles: usize,
    /// VTK frames written.
    pub frames: usize,
    /// PNG pictures written, relative to the output folder.
    pub pictures: Vec<String>,
    /// The case as run, every default filled in.
    pub case_resolved: Case,
}

/// Something to do with the solver types a case names: [`dispatch`] calls
/// [`SolverTypes::call`] with the case's precision, dimension, kernel and boundary
/// model as type parameters. This is the one place where names become types.
pub trait SolverTypes {
    /// What the call returns.
    type Output;
    /// Runs with the chosen types.
    ///
    /// # Errors
    /// Whatever the implementation reports.
    fn call<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
        self,
        case: &Case,
    ) -> Result<Self::Output, RunError>;
}

/// Matches the case's `precision`, `dimension`, `kernel` and `boundary` onto types
/// and calls `job` with them.
///
/// # Errors
/// [`RunError::Case`] for a dimension other than 2 or 3; otherwise what `job` returns.
pub fn dispatch<J: SolverTypes>(case: &Case, job: J) -> Result<J::Output, RunError> {
    match case.precision {
        Precision::F32 => with_dimension::<f32, J>(case, job),
        Precision::F64 => with_dimension::<f64, J>(case, job),
    }
}

fn with_dimension<T: Real, J: SolverTypes>(case: &Case, job: J) -> Result<J::Output, RunError> {
    match case.dimension {
        2 => with_kernel::<T, 2, J>(case, job),
        3 => with_kernel::<T, 3, J>(case, job),
        other => Err(CaseError::Invalid {
            key: "dimension".into(),
            message: format!("must be 2 or 3 (got {other})"),
        }
        .into()),
    }
}

fn with_kernel<T: Real, const D: usize, J: SolverTypes>(
    case: &Case,
    job: J,
) -> Result<J::Output, RunError> {
    match case.kernel {
        KernelName::CubicSpline => with_boundary::<T, D, CubicSpline, J>(case, job),
        KernelName::WendlandC2 => with_boundary::<T, D, WendlandC2, J>(case, job),
        KernelName::QuinticSpline => with_boundary::<T, D, QuinticSpline, J>(case, job),
    }
}

fn with_boundary<T: Real, const D: usize, K: Kernel, J: SolverTypes>(
    case: &Case,
    job: J,
) -> Result<J::Output, RunError> {
    match case.boundary {
        BoundaryName::Morris => job.call::<T, D, K, Morris1997>(case),
        BoundaryName::Monaghan => job.call::<T, D, K, Monaghan1994>(case),
        BoundaryName::Reflective => job.call::<T, D, K, Reflective>(case),
    }
}

/// Runs a case into `opts.out_dir`.
///
/// # Errors
/// [`RunError::Case`] for a case the solver cannot run, [`RunError::Diverged`] when the
/// simulation blows up (output so far kept), [`RunError::Output`] on I/O failure.
pub fn run_case(case: &Case, opts: &RunOptions) -> Result<RunSummary, RunError> {
    struct Run<'a>(&'a RunOptions);
    impl SolverTypes for Run<'_> {
        type Output = RunSummary;
        fn call<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
            self,
            case: &Case,
        ) -> Result<RunSummary, RunError> {
            run_typed::<T, D, K, B>(case, self.0)
        }
    }
    dispatch(case, Run(opts))
}

/// The case's tank, gate and resolution as a [`TankLayout`].
pub fn layout_of(case: &Case) -> TankLayout {
    use crate::case::Geometry;
    let g = &case.geometry;
    TankLayout {
        dx: case.spacing(),
        smoothing_ratio: case.resolution.smoothing_ratio,
        length: g.tank_length(),
        height: g.tank_height(),
        width: g.tank_width(),
        depth: g.reference_depth(),
        gate: match g {
            Geometry::DamBreak(d) => Some(Gate {
                x: d.reservoir_length,
                layer_depth: d.layer_depth,
                speed: d.gate_speed,
            }),
            _ => None,
        },
    }
}

/// A film's or channel's layout; `None` for a tank. The square is repeated along
/// the periodic axes as often as the largest kernel support (`surface_h_factor`
/// times the smoothing length, for enlarged surface particles) needs.
pub fn channel_layout_of<K: Kernel>(case: &Case, surface_h_factor: f64) -> Option<ChannelLayout> {
    use crate::case::Geometry;
    let top = match &case.geometry {
        Geometry::Film(_) => ChannelTop::FreeSurface,
        Geometry::Channel(c) => ChannelTop::Wall { speed: c.lid_speed },
        Geometry::DamBreak(_) | Geometry::Hydrostatic(_) => return None,
    };
    let sites = case.particles_per_depth() as usize;
    let ratio = case.resolution.smoothing_ratio;
    Some(ChannelLayout {
        sites,
        width: case.reference_depth(),
        smoothing_ratio: ratio,
        repeats: ChannelLayout::repeats_for(sites, K::SUPPORT * ratio * surface_h_factor),
        top,
    })
}

/// The case's particles and walls.
pub fn scene_of<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    case: &Case,
    eos: &Tait<T>,
) -> crate::scene::Scene<T, D> {
    let largest_h_factor = if case.surface.detect {
        case.surface.h_factor
    } else {
        1.0
    };
    match channel_layout_of::<K>(case, largest_h_factor) {
        Some(layout) => layout.build::<T, D, K, B>(eos),
        None => layout_of(case).build::<T, D, K, B>(eos, case.fluid.gravity),
    }
}

/// The physical parameters of a case in precision `T`.
///
/// # Errors
/// [`CaseError::Invalid`] for `fluid.gravity = 0`: the Tait stiffness is set from `g H`.
pub fn physics_of<T: Real, const D: usize>(case: &Case) -> Result<Physics<T, D>, CaseError> {
    let g = case.fluid.gravity;
    if g <= 0.0 && case.eos.sound_speed.is_none() {
        return Err(CaseError::Invalid {
            key: "fluid.gravity".into(),
            message: format!(
                "must be > 0 (got {g}): the Tait stiffness B = f rho0 g H / gamma is set from \
                 it (or give eos.sound_speed)"
            ),
        });
    }
    let rho0 = case.fluid.density;
    let gamma = case.eos.gamma;
    let depth = case.reference_depth();
    let f = case.eos.stiffness_factor;
    let stiffness = match (case.eos.sound_speed, case.eos.stiffness) {
        (Some(c0), _) => Stiffness::Constant {
            b: T::lit(rho0 * c0 * c0 / gamma),
        },
        (None, crate::case::Stiffness::Depth) => Stiffness::Depth {
            scale: T::lit(f * rho0 * g / gamma),
            surface: T::lit(depth),
            min_depth: T::lit(0.05 * depth),
        },
        (None, crate::case::Stiffness::Constant) => Stiffness::Constant {
            b: T::lit(f * rho0 * g * depth / gamma),
        },
    };
    let mut body_force = Vector::<T, D>::zeros();
    body_force[0] = T::lit(case.geometry.body_force_x());
    body_force[1] = T::lit(-g);
    Ok(Physics {
        eos: Tait {
            rho0: T::lit(rho0),
            gamma: T::lit(gamma),
            stiffness,
        },
        mu: T::lit(match case.viscosity {
            ViscosityName::None => 0.0,
            _ => case.fluid.viscosity,
        }),
        body_force,
        av: ArtificialViscosity {
            alpha: T::lit(case.artificial_viscosity.alpha),
            beta: T::lit(case.artificial_viscosity.beta),
            epsilon: T::lit(case.artificial_viscosity.epsilon),
        },
        walls: WallParams {
            lj_strength: T::lit(
                case.walls
                    .lj_strength
                    .unwrap_or(case.walls.lj_factor * g * depth),
            ),
            lj_r0: T::lit(case.spacing()),
            beta_max: T::lit(case.walls.beta_max),
        },
    })
}

/// A case's solver and the scene it was built from (tank length and gate used).
pub type BuiltCase<T, const D: usize, K, B> = (Solver<T, D, K, B>, crate::scene::Scene<T, D>);

/// The case's solver, built and ready to step, with the gate position used.
///
/// # Errors
/// As [`physics_of`]; [`RunError::Threads`] when the pool cannot start.
pub fn build_solver<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    case: &Case,
    threads: usize,
) -> Result<BuiltCase<T, D, K, B>, RunError> {
    let physics = physics_of::<T, D>(case)?;
    let mut scene = scene_of::<T, D, K, B>(case, &physics.eos);
    let viscosity = match case.viscosity {
        ViscosityName::Tensor => Viscosity::Tensor,
        ViscosityName::Laplacian => Viscosity::Laplacian,
        ViscosityName::None => Viscosity::None,
    };
    let par = Parallelism::new(threads).map_err(|e| RunError::Threads {
        threads,
        message: e.to_string(),
    })?;
    let stepping = TimeStepping {
        cfl: T::lit(case.time.cfl),
        fixed: case.time.dt.map(T::lit),
    };
    let particles = std::mem::take(&mut scene.particles);
    let walls = scene.walls.clone();
    let mut solver = Solver::new(particles, walls, physics, viscosity, stepping, par);
    solver.container = Some(scene.container);
    solver.periodic = scene.periodic;
    solver.viscous_step = match case.time.viscous_step {
        ViscousStepName::Explicit => ViscousStep::Explicit,
        ViscousStepName::Implicit => ViscousStep::Implicit,
    };
    solver.neighbour_skin = T::lit(case.neighbours.skin);
    solver.simd = match case.simd {
        SimdName::Auto => Simd::Auto,
        SimdName::Off => Simd::Off,
    };
    solver.surface = SurfaceTreatment {
        detect: case.surface.detect,
        h_factor: T::lit(case.surface.h_factor),
        every: case.surface.every,
    };
    Ok((solver, scene))
}

/// One output frame of the solver's state, in f64.
pub fn frame_of<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
) -> ParticleFrame {
    let p = &s.particles;
    let v3 = |v: &Vector<T, D>| {
        let mut a = [0.0; 3];
        for k in 0..D {
            a[k] = v[k].to_f64();
        }
        a
    };
    let field = |f: &[T]| f.iter().map(|x| x.to_f64()).collect::<Vec<_>>();
    let kind = (0..p.len())
        .map(|i| if p.is_fluid(i) { 0.0 } else { 1.0 })
        .collect();
    ParticleFrame {
        time: s.time,
        dimension: D,
        positions: p.x.iter().map(v3).collect(),
        velocities: p.v.iter().map(v3).collect(),
        scalars: vec![
            ("density".into(), field(&p.rho)),
            ("pressure".into(), field(&p.p)),
            ("h".into(), field(&p.h)),
            ("thermal_energy".into(), field(&p.u)),
            ("kind".into(), kind),
            ("id".into(), p.id.iter().map(|&i| f64::from(i)).collect()),
            (
                "surface".into(),
                p.surface.iter().map(|&s| f64::from(u8::from(s))).collect(),
            ),
        ],
    }
}

/// The most nodes of a free-surface profile's grid (see [`profile_of`]): a tank of
/// 1.5 m × 0.3 m at the fine preset's dx has about 4 × 10⁵.
pub const MAX_PROFILE_NODES: usize = 16_000_000;

/// The name of the free-surface file at time `t`: `t0.156.csv` (milliseconds, or
/// more digits when the time needs them).
pub fn surface_file_name(t: f64) -> String {
    let mut text = format!("{t:.3}");
    if (text.parse::<f64>().unwrap_or(f64::NAN) - t).abs() > 1e-9 {
        text = format!("{t:.6}");
    }
    format!("t{text}.csv")
}

/// The free surface of a tank or channel run at the solver's current time (see
/// [`crate::profile`]): the colour function of the fluid and the fixed walls, in the
/// tank's inside kept one spacing off the side walls and the floor, up to the wall
/// tops or above the highest fluid particle. Without a tank (film, channels) the
/// region spans the period along a periodic x and otherwise the fluid's extent plus
/// a support radius; its grid is coarsened, if need be, to at most
/// [`MAX_PROFILE_NODES`] nodes.
pub fn profile_of<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    case: &Case,
) -> Profile {
    let p = &s.particles;
    let dx = case.spacing();
    let moving: Vec<bool> = s
        .walls
        .iter()
        .map(|w| w.velocity.norm() > T::zero())
        .collect();
    let sources: Vec<Source<D>> = (0..p.len())
        .filter(|&i| p.is_fluid(i) || !moving[usize::from(p.wall[i])])
        .map(|i| Source {
            x: std::array::from_fn(|k| p.x[i][k].to_f64()),
            volume: (p.m[i] / p.rho[i]).to_f64(),
            h: p.h0[i].to_f64(),
        })
        .collect();
    // The fluid's extent along x and y (finite positions only).
    let extent = |k: usize| {
        (0..p.n_fluid)
            .map(|i| p.x[i][k].to_f64())
            .filter(|c| c.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                (lo.min(c), hi.max(c))
            })
    };
    let reach = 2.0 * case.smoothing_length() * K::SUPPORT;
    let ((x_min, x_max), (y_min, highest)) = (extent(0), extent(1));
    // A container side counts where it is a wall; an open side is at ±`scene::FAR`.
    let wall = |c: T| Some(c.to_f64()).filter(|c| c.abs() < crate::scene::FAR);
    let side = |k: usize, upper: bool| {
        s.container
            .as_ref()
            .and_then(|(lo, hi)| wall(if upper { hi[k] } else { lo[k] }))
    };
    let (x_lo, x_hi) = match s.periodic.axes[0] {
        Some((lo, hi)) => (lo.to_f64(), hi.to_f64()),
        None => (
            side(0, false).map_or(x_min - reach, |c| c + dx),
            side(0, true).map_or(x_max + reach, |c| c - dx),
        ),
    };
    let y_lo = side(1, false).map_or(y_min - reach, |c| c + dx);
    let y_hi = case.geometry.tank_height().max(highest + reach);
    let (x_lo, y_lo) = (
        if x_lo.is_finite() { x_lo } else { 0.0 },
        if y_lo.is_finite() { y_lo } else { 0.0 },
    );
    let (x_hi, y_hi) = (x_hi.max(x_lo), y_hi.max(y_lo));
    let nodes = ((x_hi - x_lo) / (GRID_PER_SPACING * dx) + 1.0)
        * ((y_hi - y_lo) / (GRID_PER_SPACING * dx) + 1.0);
    let coarsening = (nodes / MAX_PROFILE_NODES as f64).sqrt().max(1.0);
    let region = Region {
        lo: [x_lo, y_lo],
        hi: [x_hi, y_hi],
        cell: GRID_PER_SPACING * dx * coarsening,
        plane: [0.5 * case.geometry.tank_width()],
        spacing: dx,
    };
    Profile::extract::<K, D>(s.time, &sources, &region)
}

/// Diagnostics of the fluid at one instant.
struct Diagnostics {
    energy: EnergyBudget,
    max_speed: f64,
    mean_speed: f64,
    max_density_deviation: f64,
    front_x: f64,
}

fn diagnostics<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    s: &Solver<T, D, K, B>,
    front_height: f64,
) -> Diagnostics {
    let p = &s.particles;
    let rho0 = s.physics.eos.rho0.to_f64();
    let mut d = Diagnostics {
        energy: s.energy(),
        max_speed: 0.0,
        mean_speed: 0.0,
        max_density_deviation: 0.0,
        front_x: front_x(s, front_height),
    };
    for i in 0..p.n_fluid {
        let speed = p.v[i].norm().to_f64();
        d.max_speed = d.max_speed.max(speed);
        d.mean_speed += speed;
        d.max_density_deviation = d
            .max_density_deviation
            .max((p.rho[i].to_f64() / rho0 - 1.0).abs());
    }
    d.mean_speed /= p.n_fluid.max(1) as f64;
    d
}

/// The height above which fluid counts as the bore front (`summary.json`'s
/// `front_x`): the still downstream layer plus 1.5 dx for a dam break, none (every
/// particle counts) otherwise.
pub fn front_height(case: &Case) -> f64 {
    match &case.geometry {
        crate::case::Geometry::DamBreak(d) => d.layer_depth + 1.5 * case.spacing(),
        _ => f64::NEG_INFINITY,
    }
}

/// The bore front: the largest x of a fluid particle above `front_height` \[m\]
/// (0 when there is none).
pub fn front_x<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    solver: &Solver<T, D, K, B>,
    front_height: f64,
) -> f64 {
    let p = &solver.particles;
    (0..p.n_fluid)
        .filter(|&i| p.x[i][1].to_f64() > front_height)
        .map(|i| p.x[i][0].to_f64())
        .fold(0.0, f64::max)
}

/// The running check for fluid carried up by the gate.
struct GateCheck {
    x: f64,
    depth: f64,
    speed: f64,
    worst: usize,
}

/// Fluid particles stuck to a lifted gate: within `2 dx` of the gate plane and
/// higher than the initial reservoir surface + `2 dx`. Once the gate bottom is above
/// the water, such a particle can only have been carried up by the gate (by wall
/// tension or by the no-slip condition pulling it along). Returns their ids.
pub fn stuck_to_gate<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    solver: &Solver<T, D, K, B>,
    gate_x: f64,
    reservoir_depth: f64,
    dx: f64,
) -> Vec<u32> {
    let p = &solver.particles;
    (0..p.n_fluid)
        .filter(|&i| {
            let x = &p.x[i];
            (x[0].to_f64() - gate_x).abs() <= 2.0 * dx && x[1].to_f64() > reservoir_depth + 2.0 * dx
        })
        .map(|i| p.id[i])
        .collect()
}

const CSV_COLUMNS: [&str; 17] = [
    "time",
    "dt",
    "steps",
    "kinetic_energy",
    "potential_energy",
    "mechanical_energy",
    "max_speed",
    "mean_speed",
    "max_density_deviation",
    "front_x",
    "thermal_energy",
    "lennard_jones_energy",
    "wall_work",
    "moving_wall_work",
    "total_energy",
    "energy_deviation_percent",
    "surface_particles",
];

fn run_typed<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
    case: &Case,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let threads = opts.threads.unwrap_or(case.threads);
    let (mut solver, scene) = build_solver::<T, D, K, B>(case, threads)?;
    let dx = case.spacing();
    // The bore front: the farthest fluid above the still downstream layer.
    let front_height = front_height(case);
    let mut gate_check = match (&case.geometry, scene.gate_x) {
        (crate::case::Geometry::DamBreak(d), Some(x)) => Some(GateCheck {
            x,
            depth: d.reservoir_depth,
            speed: d.gate_speed,
            worst: 0,
        }),
        _ => None,
    };
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(|source| OutputError::Io {
        path: out.clone(),
        source,
    })?;
    let write = opts.write_output;
    let mut vtk = if write && case.output.vtk {
        Some(VtkSeries::create(out)?)
    } else {
        None
    };
    let mut csv = if write {
        Some(CsvSeries::create(
            &out.join("timeseries.csv"),
            &CSV_COLUMNS,
        )?)
    } else {
        None
    };
    let is_boundary: Vec<bool> = (0..solver.particles.len())
        .map(|i| !solver.particles.is_fluid(i))
        .collect();
    let picture_bounds = (
        [-4.0 * dx, scene.length + 4.0 * dx],
        [-4.0 * dx, case.geometry.tank_height()],
    );
    let max_speed_scale = case.speed_scale();
    let mut pictures = Vec::new();

    let end = case.time.end;
    let interval = case.output.frame_interval;
    let mut snapshots: Vec<f64> = case.output.snapshots.clone();
    if write && case.output.png && !snapshots.iter().any(|&t| (t - end).abs() < 1e-12) {
        snapshots.push(end);
    }
    snapshots.sort_by(f64::total_cmp);
    let mut next_snapshot = 0;
    let mut next_frame = 0u64;

    let bar = progress_bar(opts.progress, end);
    let mut solver_seconds = 0.0;
    let mut output_seconds = 0.0;
    let initial_energy = solver.energy();
    let mut max_deviation: f64 = 0.0;
    let mut emit = |solver: &Solver<T, D, K, B>,
                    pictures: &mut Vec<String>,
                    frame_due: bool,
                    snapshot_due: bool|
     -> Result<(), RunError> {
        let writing = Instant::now();
        let d = diagnostics(solver, front_height);
        let e = &d.energy;
        let deviation = e.deviation_percent(&initial_energy);
        max_deviation = max_deviation.max(deviation.abs());
        if let Some(csv) = csv.as_mut() {
            csv.row(&[
                solver.time,
                solver.last_dt.0,
                solver.steps as f64,
                e.kinetic,
                e.potential,
                e.kinetic + e.potential,
                d.max_speed,
                d.mean_speed,
                d.max_density_deviation,
                d.front_x,
                e.thermal,
                e.lennard_jones,
                e.wall_work,
                e.moving_wall_work,
                e.total(),
                deviation,
                solver.surface_particles() as f64,
            ])?;
        }
        if frame_due {
            if let Some(vtk) = vtk.as_mut() {
                vtk.write(&frame_of(solver))?;
            }
        }
        if snapshot_due && write && case.output.png {
            let name = format!("snapshot_t{:.3}s.png", solver.time);
            let style = PictureStyle {
                width_px: 1600,
                bounds: picture_bounds,
                title: if solver.surface.detect {
                    format!(
                        "{}: t = {:.3} s (red: free-surface particles)",
                        case.name, solver.time
                    )
                } else {
                    format!("{}: t = {:.3} s", case.name, solver.time)
                },
                max_speed: Some(max_speed_scale),
            };
            output::render_particles(&out.join(&name), &frame_of(solver), &is_boundary, &style)?;
            pictures.push(name);
        }
        if snapshot_due && write && case.output.surface {
            let path = out.join("surface").join(surface_file_name(solver.time));
            profile_of(solver, case).write_csv(&path)?;
        }
        output_seconds += writing.elapsed().as_secs_f64();
        Ok(())
    };

    emit(&solver, &mut pictures, true, false)?;
    next_frame += 1;
    let mut failure = None;
    while solver.time < end - 1e-12 {
        let frame_t = next_frame as f64 * interval;
        let snap_t = snapshots
            .get(next_snapshot)
            .copied()
            .unwrap_or(f64::INFINITY);
        let target = frame_t.min(snap_t).min(end);
        let t0 = Instant::now();
        let stepped = solver.in_pool(|solver| {
            while solver.time < target - 1e-12 {
                solver.step(target)?;
                if solver.steps % 50 == 0 {
                    bar.set_position((solver.time / end * 1000.0) as u64);
                    bar.set_message(format!(
                        "t = {:.4} s, dt = {:.2e} s",
                        solver.time, solver.last_dt.0
                    ));
                }
            }
            Ok(())
        });
        if let Err(e) = stepped {
            failure = Some(e);
        }
        solver_seconds += t0.elapsed().as_secs_f64();
        if failure.is_some() {
            break;
        }
        let frame_due = solver.time >= frame_t - 1e-12;
        let snapshot_due = solver.time >= snap_t - 1e-12;
        if frame_due {
            next_frame += 1;
        }
        if snapshot_due {
            next_snapshot += 1;
        }
        emit(&solver, &mut pictures, frame_due, snapshot_due)?;
        if let Some(g) = gate_check.as_mut() {
            if g.speed * solver.time > g.depth + 2.0 * dx {
                g.worst = g.worst.max(stuck_to_gate(&solver, g.x, g.depth, dx).len());
            }
        }
    }
    bar.finish_and_clear();
    if failure.is_some() {
        // The state at which the run stopped, for a look in ParaView.
        if let Some(vtk) = vtk.as_mut() {
            vtk.write(&frame_of(&solver))?;
        }
    }
    let frames = vtk.as_ref().map_or(0, VtkSeries::frames_written);

    let d = diagnostics(&solver, front_height);
    let n = solver.particles.len();
    let summary = RunSummary {
        case: case.name.clone(),
        status: if failure.is_some() {
            "diverged"
        } else {
            "completed"
        }
        .into(),
        error: failure.as_ref().map(ToString::to_string),
        fluid_particles: solver.particles.n_fluid,
        boundary_particles: solver.particles.n_boundary(),
        steps: solver.steps,
        end_time: solver.time,
        wall_seconds: started.elapsed().as_secs_f64(),
        solver_seconds,
        pair_interactions: solver.pair_interactions,
        pair_interactions_per_second: solver.pair_interactions as f64 / solver_seconds.max(1e-9),
        particle_steps_per_second: (n as f64) * solver.steps as f64 / solver_seconds.max(1e-9),
        neighbour_builds: solver.neighbours.builds,
        neighbour_widenings: solver.neighbours.widenings,
        phase_seconds: solver.phase_times.seconds(output_seconds),
        neighbours_per_particle: solver.pair_interactions as f64
            / (solver.steps.max(1) as f64 * n.max(1) as f64),
        threads: solver.threads(),
        simd: solver.simd.active().into(),
        precision: T::NAME.into(),
        dimension: D,
        kernel: K::NAME.into(),
        boundary: B::NAME.into(),
        viscosity: case.viscosity.as_str().into(),
        eos_stiffness: case.stiffness_form().into(),
        spacing: dx,
        smoothing_length: case.smoothing_length(),
        tank_length: scene.length,
        gate_x: scene.gate_x,
        leaked_particles: solver.leaked_particles(),
        kinetic_energy: d.energy.kinetic,
        energy: d.energy,
        energy_deviation_percent: d.energy.deviation_percent(&initial_energy),
        max_energy_deviation_percent: max_deviation
            .max(d.energy.deviation_percent(&initial_energy).abs()),
        mean_speed: d.mean_speed,
        front_x: d.front_x,
        surface_particles: solver.surface_particles(),
        gate_stuck_particles: gate_check.map(|g| g.worst),
        frames,
        pictures,
        case_resolved: case.clone(),
    };
    output::write_json(&out.join("summary.json"), &summary)?;
    match failure {
        Some(source) => Err(RunError::Diverged {
            source,
            out_dir: out.clone(),
            summary: Box::new(summary),
        }),
        None => Ok(summary),
    }
}

fn progress_bar(enabled: bool, end: f64) -> ProgressBar {
    if !enabled {
        return ProgressBar::hidden();
    }
    // indicatif draws only when stderr is a terminal, so CI logs stay quiet.
    let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template(&format!(
        "{{bar:40}} {{percent:>3}}% of {end} s  {{msg}}  elapsed {{elapsed}}, left ~{{eta}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}
