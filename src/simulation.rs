//! The solver behind one erased type: [`Simulation`].
//!
//! A case names its precision, dimension, kernel and boundary model as strings;
//! [`build`] is the one place where those names become types. It monomorphises a
//! [`Solver`] for them and hands it back as a `Box<dyn Simulation>`, so everything
//! outside the solver — the run loop and its observers ([`crate::run`]), the verify
//! studies, tests that only look at results — is written once against this trait and
//! compiled once, while the solver's passes stay generic and static inside.
//!
//! The trait speaks `f64` and plain data: the state is read through a
//! [`ParticleFrame`] (a copy, taken at output times), the diagnostics through
//! [`Diagnostics`], the cost through [`Counters`]. Stepping goes through
//! [`Simulation::advance`], which steps inside the solver's thread pool and lands the
//! last step on a target time, exactly as [`Solver::run_to`] does.
//!
//! ```
//! use sphlab::case::{Case, DAM_BREAK_WET_BED};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let overrides = [("resolution.preset".to_owned(), "coarse".to_owned())];
//! let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides)?;
//! let mut sim = sphlab::simulation::build(&case, 1)?;
//! sim.run_to(0.002)?;
//! let facts = sim.facts();
//! println!("{} {}-D, {} fluid particles, t = {} s", facts.precision, facts.dimension,
//!          facts.fluid_particles, sim.time());
//! assert_eq!(sim.leaked_particles(), 0);
//! # Ok(())
//! # }
//! ```

use crate::boundary::{BoundaryModel, BoundaryVisitor};
use crate::case::{Case, CaseError, Precision};
use crate::energy::EnergyBudget;
use crate::kernel::{Kernel, KernelVisitor};
use crate::output::ParticleFrame;
use crate::profile::{Profile, Region, Source, GRID_PER_SPACING};
use crate::run::RunError;
use crate::setup::build_solver;
use crate::solver::{PhaseTimes, Solver, StepError, StepLimit, MIN_STEP_FRACTION};
use crate::{Real, Vector};
use std::marker::PhantomData;

/// What does not change over a run: the types chosen, the particle counts and the
/// layout actually used.
#[derive(Clone, Debug, PartialEq)]
pub struct Facts {
    /// "f32" or "f64".
    pub precision: &'static str,
    /// 2 or 3.
    pub dimension: usize,
    /// The kernel's case-file name.
    pub kernel: &'static str,
    /// The boundary model's case-file name.
    pub boundary: &'static str,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Boundary particles (walls and gate).
    pub boundary_particles: usize,
    /// Worker threads of the solver's pool.
    pub threads: usize,
    /// The vector instructions the hot loops run: "avx2" or "baseline".
    pub simd: &'static str,
    /// Tank length actually used \[m\] (a multiple of the spacing).
    pub tank_length: f64,
    /// Gate position actually used \[m\], if there is a gate.
    pub gate_x: Option<f64>,
    /// Whether free-surface detection is on.
    pub detects_surface: bool,
    /// Per particle in storage order at the start: whether it is a boundary particle
    /// (boundary particles never move in the store, so this holds until a wall leaves
    /// the run and takes its particles out).
    pub is_boundary: Vec<bool>,
}

/// What a run has cost so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Steps taken.
    pub steps: u64,
    /// (particle, neighbour) entries evaluated, counted per particle.
    pub pair_interactions: u64,
    /// Builds of the neighbour grid.
    pub neighbour_builds: u64,
    /// Steps that widened the lists of particles whose `h` grew, instead of a build.
    pub neighbour_widenings: u64,
    /// Time spent in the solver's phases.
    pub phase_times: PhaseTimes,
    /// Heap bytes held by the solver (particles, lists, scratch).
    pub heap_bytes: usize,
}

/// The fluid at one instant, in `f64`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// The energy budget.
    pub energy: EnergyBudget,
    /// Largest fluid speed \[m/s\].
    pub max_speed: f64,
    /// Mean fluid speed \[m/s\].
    pub mean_speed: f64,
    /// Largest `|ρ/ρ0 − 1|` over the fluid.
    pub max_density_deviation: f64,
    /// The bore front: the largest x of a fluid particle centre above the case's
    /// [`front_height`] \[m\] (0 when there is none).
    pub front_x: f64,
    /// Fluid particles flagged as free surface at the latest detection.
    pub surface_particles: usize,
    /// Fluid particles free-surface detection tested, and knew to be interior
    /// without a test, since this simulation was built or resumed.
    pub surface_tests: crate::surface::DetectionCounts,
}

/// A wall taken out of a run at its `remove_at` (see [`crate::boundary::Motion`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RemovedWall {
    /// Its name (`gate`, or the `[[wall_box]]`'s).
    pub wall: String,
    /// The time it left \[s\]: the start of the first step at or after `remove_at`.
    pub time: f64,
    /// Its boundary particles taken out.
    pub particles: usize,
}

/// A running simulation of one case, whatever its types.
///
/// Object safe: [`build`] returns it boxed. Every method that steps leaves the state
/// at the end of a whole step; every reading method is a copy in `f64`.
pub trait Simulation: Send {
    /// The case this simulation runs, every default filled in.
    fn case(&self) -> &Case;
    /// What stays fixed over the run.
    fn facts(&self) -> &Facts;
    /// Simulated time \[s\].
    fn time(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// The latest Δt the state allowed \[s\] and which limit set it.
    fn last_dt(&self) -> (f64, StepLimit);

    /// Steps inside the solver's pool toward `target`, the last step shortened to
    /// land on it, and returns early after the first step that ends at or after
    /// `pause_after` or after `max_steps` steps. Returning early changes nothing: a
    /// later call with the same target takes the same steps as one call would.
    ///
    /// # Errors
    /// The first [`StepError`]; the state is that of the failing step.
    fn advance(&mut self, target: f64, pause_after: f64, max_steps: u64) -> Result<(), StepError>;

    /// Steps until the simulated time reaches `t_end`, the last step landing on it.
    ///
    /// # Errors
    /// As [`Simulation::advance`].
    fn run_to(&mut self, t_end: f64) -> Result<(), StepError> {
        self.advance(t_end, f64::INFINITY, u64::MAX)
    }

    /// The run's cost so far.
    fn counters(&self) -> Counters;
    /// Zeroes the pair-interaction count and the phase times (for timing a stretch
    /// of the run alone).
    fn reset_counters(&mut self);

    /// The energy budget at the current time level (see [`EnergyBudget`]).
    fn energy(&self) -> EnergyBudget;
    /// Kinetic and potential energy of the fluid \[J\] (per metre in 2-D).
    fn mechanical_energy(&self) -> (f64, f64);
    /// Total fluid mass \[kg\] (per metre in 2-D), summed in id order.
    fn fluid_mass(&self) -> f64;
    /// Fluid particles that have ever left the container.
    fn leaked_particles(&self) -> usize;
    /// The walls taken out of the run so far (`remove_at`), in the order they left.
    fn removed_walls(&self) -> Vec<RemovedWall>;
    /// Fluid particles flagged as free surface at the latest detection.
    fn surface_particles(&self) -> usize;
    /// The fluid's diagnostics now.
    fn diagnostics(&self) -> Diagnostics;
    /// Every particle's state now, fluid first.
    fn frame(&self) -> ParticleFrame;
    /// The free surface now (see [`profile_of`]).
    fn profile(&self) -> Profile;
    /// Ids of fluid particles stuck to a lifted gate (see [`stuck_to_gate`]).
    fn stuck_to_gate(&self, gate_x: f64, reservoir_depth: f64) -> Vec<u32>;

    /// What `probe` measures now (see [`crate::probe`]).
    fn probe(&self, probe: &crate::case::Probe) -> f64;

    /// Writes the solver's whole state to `out` (see [`Solver::save`]), for a
    /// checkpoint ([`crate::checkpoint`]).
    ///
    /// # Errors
    /// A message when writing fails.
    fn save_state(&self, out: &mut dyn std::io::Write) -> Result<(), String>;

    /// Replaces the state by one [`Simulation::save_state`] wrote for a simulation
    /// built from the same case (see [`Solver::restore`]).
    ///
    /// # Errors
    /// A message when `bytes` are not such a state; nothing changes then.
    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String>;
}

/// A [`Solver`] with the case it was built from: the one implementation of
/// [`Simulation`], monomorphised by [`build`].
pub struct Typed<T: Real, const D: usize, K, B> {
    /// The solver.
    pub solver: Solver<T, D, K, B>,
    case: Case,
    facts: Facts,
    front_height: f64,
}

impl<T: Real, const D: usize, K: Kernel, B: BoundaryModel> Typed<T, D, K, B> {
    /// Builds the case's solver on `threads` worker threads (0: all cores).
    ///
    /// # Errors
    /// As [`build_solver`].
    pub fn new(case: &Case, threads: usize) -> Result<Self, RunError> {
        let (solver, scene) = build_solver::<T, D, K, B>(case, threads)?;
        let p = &solver.particles;
        let facts = Facts {
            precision: T::NAME,
            dimension: D,
            kernel: K::NAME,
            boundary: B::NAME,
            fluid_particles: p.n_fluid,
            boundary_particles: p.n_boundary(),
            threads: solver.threads(),
            simd: solver.simd.active(),
            tank_length: scene.length,
            gate_x: scene.gate_x,
            detects_surface: solver.surface.detect,
            is_boundary: (0..p.len()).map(|i| !p.is_fluid(i)).collect(),
        };
        Ok(Self {
            solver,
            case: case.clone(),
            facts,
            front_height: front_height(case),
        })
    }
}

impl<T: Real, const D: usize, K: Kernel, B: BoundaryModel> Simulation for Typed<T, D, K, B> {
    fn case(&self) -> &Case {
        &self.case
    }

    fn facts(&self) -> &Facts {
        &self.facts
    }

    fn time(&self) -> f64 {
        self.solver.time
    }

    fn steps(&self) -> u64 {
        self.solver.steps
    }

    fn last_dt(&self) -> (f64, StepLimit) {
        self.solver.last_dt
    }

    fn advance(&mut self, target: f64, pause_after: f64, max_steps: u64) -> Result<(), StepError> {
        self.solver.in_pool(|s| {
            let mut taken = 0;
            let end = self.case.time.end;
            while s.time < target - 1e-12 && taken < max_steps {
                s.step(target)?;
                taken += 1;
                let (dt, limit) = s.last_dt;
                // A step shortened to land on the target may be short by design.
                if dt < MIN_STEP_FRACTION * end && s.time < target - 1e-12 {
                    return Err(StepError::StepTooSmall {
                        time: s.time,
                        dt,
                        limit: limit.name(),
                        end,
                    });
                }
                if s.time >= pause_after - 1e-12 {
                    break;
                }
            }
            Ok(())
        })
    }

    fn counters(&self) -> Counters {
        let s = &self.solver;
        Counters {
            steps: s.steps,
            pair_interactions: s.pair_interactions,
            neighbour_builds: s.neighbours.builds,
            neighbour_widenings: s.neighbours.widenings,
            phase_times: s.phase_times,
            heap_bytes: s.heap_bytes(),
        }
    }

    fn reset_counters(&mut self) {
        self.solver.pair_interactions = 0;
        self.solver.phase_times = PhaseTimes::default();
    }

    fn energy(&self) -> EnergyBudget {
        self.solver.energy()
    }

    fn mechanical_energy(&self) -> (f64, f64) {
        self.solver.mechanical_energy()
    }

    fn fluid_mass(&self) -> f64 {
        self.solver.fluid_mass()
    }

    fn leaked_particles(&self) -> usize {
        self.solver.leaked_particles()
    }

    fn removed_walls(&self) -> Vec<RemovedWall> {
        let names = crate::primitives::wall_names(&self.case);
        self.solver
            .removals
            .iter()
            .map(|r| RemovedWall {
                wall: names.get(r.wall).cloned().unwrap_or_default(),
                time: r.time,
                particles: r.particles,
            })
            .collect()
    }

    fn surface_particles(&self) -> usize {
        self.solver.surface_particles()
    }

    fn diagnostics(&self) -> Diagnostics {
        let s = &self.solver;
        let p = &s.particles;
        let rho0 = s.physics.eos.rho0.to_f64();
        let mut d = Diagnostics {
            energy: s.energy(),
            front_x: front_x(s, self.front_height),
            surface_particles: s.surface_particles(),
            surface_tests: s.surface_tests(),
            ..Diagnostics::default()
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

    fn frame(&self) -> ParticleFrame {
        frame_of(&self.solver)
    }

    fn profile(&self) -> Profile {
        profile_of(&self.solver, &self.case)
    }

    fn stuck_to_gate(&self, gate_x: f64, reservoir_depth: f64) -> Vec<u32> {
        stuck_to_gate(&self.solver, gate_x, reservoir_depth, self.case.spacing())
    }

    fn probe(&self, probe: &crate::case::Probe) -> f64 {
        crate::probe::measure(&self.solver, &self.case, probe)
    }

    fn save_state(&self, out: &mut dyn std::io::Write) -> Result<(), String> {
        self.solver.save(out).map_err(|e| e.to_string())
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.solver.restore(bytes).map_err(|e| {
            format!(
                "the state is not one of a {}-D {} {} {} solver of this case ({e})",
                D,
                T::NAME,
                K::NAME,
                B::NAME
            )
        })
    }
}

/// Builds the case's simulation on `threads` worker threads (0: all cores): the one
/// place where the case's `precision`, `dimension`, `kernel` and `boundary` names
/// become types.
///
/// # Errors
/// [`RunError::Case`] for a dimension other than 2 or 3 or a case the solver cannot
/// set up; [`RunError::Threads`] when the pool cannot start.
pub fn build(case: &Case, threads: usize) -> Result<Box<dyn Simulation>, RunError> {
    match case.precision {
        Precision::F32 => with_dimension::<f32>(case, threads),
        Precision::F64 => with_dimension::<f64>(case, threads),
    }
}

fn with_dimension<T: Real>(case: &Case, threads: usize) -> Result<Box<dyn Simulation>, RunError> {
    match case.dimension {
        2 => with_kernel::<T, 2>(case, threads),
        3 => with_kernel::<T, 3>(case, threads),
        other => Err(CaseError::Invalid {
            key: "dimension".into(),
            message: format!("must be 2 or 3 (got {other})"),
        }
        .into()),
    }
}

fn with_kernel<T: Real, const D: usize>(
    case: &Case,
    threads: usize,
) -> Result<Box<dyn Simulation>, RunError> {
    case.kernel.visit(WithKernel::<T, D> {
        case,
        threads,
        real: PhantomData,
    })
}

/// The dispatch's step from the kernel's name to its type.
struct WithKernel<'a, T, const D: usize> {
    case: &'a Case,
    threads: usize,
    real: PhantomData<T>,
}

impl<T: Real, const D: usize> KernelVisitor for WithKernel<'_, T, D> {
    type Output = Result<Box<dyn Simulation>, RunError>;

    fn visit<K: Kernel>(self) -> Self::Output {
        self.case.boundary.visit(WithBoundary::<T, D, K> {
            case: self.case,
            threads: self.threads,
            types: PhantomData,
        })
    }
}

/// The dispatch's step from the boundary model's name to its type.
struct WithBoundary<'a, T, const D: usize, K> {
    case: &'a Case,
    threads: usize,
    types: PhantomData<(T, K)>,
}

impl<T: Real, const D: usize, K: Kernel> BoundaryVisitor for WithBoundary<'_, T, D, K> {
    type Output = Result<Box<dyn Simulation>, RunError>;

    fn visit<B: BoundaryModel>(self) -> Self::Output {
        Ok(Box::new(Typed::<T, D, K, B>::new(self.case, self.threads)?))
    }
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

/// The height above which fluid counts as the bore front ([`Diagnostics::front_x`]):
/// the still downstream layer plus 1.5 dx for a dam break, none (every particle
/// counts) otherwise.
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
