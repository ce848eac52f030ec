//! The solver: state, the paper's predictor–corrector (eqs. 17–19) and the adaptive
//! time step (eq. 20 plus viscous and body-force limits).

use crate::boundary::{BoundaryModel, Wall};
use crate::kernel::Kernel;
use crate::neighbours::{GridError, Neighbours, Periodicity};
use crate::particles::Particles;
use crate::physics::{self, Fields, Physics};
use crate::viscosity::{DeviatoricStress, Inviscid, Morris1997Laplacian, Viscosity};
use crate::{Real, Vector};
use rayon::prelude::*;
use std::marker::PhantomData;

/// How many threads the passes use: a runtime value. Results do not depend on it.
#[derive(Debug)]
pub struct Parallelism {
    pool: rayon::ThreadPool,
}

impl Parallelism {
    /// `threads` worker threads; 0 means one per core.
    ///
    /// # Errors
    /// When the operating system refuses to start the threads.
    pub fn new(threads: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        Ok(Self { pool })
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs `f` on this pool.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }
}

/// Time-step control (eq. 20 and the usual viscous and force limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStepping<T> {
    /// Courant number C of `Δt ≤ C min h / max (c + |v|)`, in [0.25, 0.5] in the paper.
    pub cfl: T,
    /// A fixed Δt instead of the adaptive one.
    pub fixed: Option<T>,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A fluid particle's state became non-physical.
    #[error(
        "diverged at t = {time:.6} s: particle {particle} has {quantity} = {value:e} ({limit})"
    )]
    Diverged {
        /// Simulated time \[s\].
        time: f64,
        /// Particle identifier (its index at creation).
        particle: u32,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
        /// The limit it broke.
        limit: &'static str,
    },
    /// The neighbour grid could not be built.
    #[error("at t = {time:.6} s: {source}")]
    Grid {
        /// Simulated time \[s\].
        time: f64,
        /// The cause.
        source: GridError,
    },
}

/// Wall-clock time spent in each phase of [`Solver::step`], summed over the steps
/// taken: one `Instant` read per phase per step, so keeping it costs nothing
/// measurable.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Reordering by cell and the neighbour grid and lists.
    pub neighbours: std::time::Duration,
    /// The pair passes (density rate, strain rate, acceleration).
    pub forces: std::time::Duration,
    /// Δt, the predictor–corrector update, the equation of state and the checks.
    pub integration: std::time::Duration,
}

/// Which limit set the latest Δt.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum StepLimit {
    /// The acoustic (Courant) limit.
    #[default]
    Courant,
    /// The viscous diffusion limit `0.125 h²/ν`.
    Viscous,
    /// The body-force limit `0.25 sqrt(h/|a|)`.
    Force,
    /// A fixed step.
    Fixed,
}

/// The weakly-compressible SPH solver, generic over precision `T`, dimension `D`,
/// kernel `K` and boundary model `B`.
pub struct Solver<T: Real, const D: usize, K, B> {
    /// Particle state.
    pub particles: Particles<T, D>,
    /// Solid walls (tank sides, gate).
    pub walls: Vec<Wall<T, D>>,
    /// Physical parameters.
    pub physics: Physics<T, D>,
    /// Viscosity operator.
    pub viscosity: Viscosity,
    /// Periodic axes.
    pub periodic: Periodicity<T, D>,
    /// Time stepping.
    pub stepping: TimeStepping<T>,
    /// Fluid particles outside this box `(lo, hi)` count as leaked.
    pub container: Option<(Vector<T, D>, Vector<T, D>)>,
    /// Neighbour grid and lists.
    pub neighbours: Neighbours<T, D>,
    /// Simulated time \[s\], kept in f64 whatever `T` is.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// (particle, neighbour) entries evaluated so far, counted once per step.
    pub pair_interactions: u64,
    /// The Δt the latest state allowed and the limit that set it. The step actually
    /// taken may have been shorter, to land exactly on `t_limit`.
    pub last_dt: (f64, StepLimit),
    /// Particles are reordered by cell every this many steps (0: never), so that
    /// neighbours sit close together in memory.
    pub reorder_every: u64,
    /// Time per phase, summed over the steps taken.
    pub phase_times: PhaseTimes,
    order: Vec<u32>,
    done: Vec<bool>,
    // Per-particle factors of the pair terms (see `physics::particle_terms`),
    // recomputed every evaluation, so never permuted.
    pressure_term: Vec<T>,
    volume: Vec<T>,
    stress: Vec<crate::Tensor<T, D>>,
    dt_prev: T,
    par: std::sync::Arc<Parallelism>,
    policy: PhantomData<(K, B)>,
}

/// The paper's choice: cubic spline kernel, Morris walls.
pub type PaperSolver<T, const D: usize> =
    Solver<T, D, crate::kernel::CubicSpline, crate::boundary::Morris1997>;
/// The paper's solver in 2-D.
pub type PaperSolver2d<T> = PaperSolver<T, 2>;

impl<T: Real, const D: usize, K: Kernel, B: BoundaryModel> Solver<T, D, K, B> {
    /// A solver over the given particles and walls. Pressures and sound speeds are
    /// evaluated at once so the initial state is complete.
    pub fn new(
        particles: Particles<T, D>,
        walls: Vec<Wall<T, D>>,
        physics: Physics<T, D>,
        viscosity: Viscosity,
        stepping: TimeStepping<T>,
        par: Parallelism,
    ) -> Self {
        sphlab_dimensions::assert_supported::<D>();
        let mut s = Self {
            particles,
            walls,
            physics,
            viscosity,
            periodic: Periodicity::default(),
            stepping,
            container: None,
            neighbours: Neighbours::default(),
            time: 0.0,
            steps: 0,
            pair_interactions: 0,
            last_dt: (0.0, StepLimit::Courant),
            reorder_every: 25,
            phase_times: PhaseTimes::default(),
            order: Vec::new(),
            done: Vec::new(),
            pressure_term: Vec::new(),
            volume: Vec::new(),
            stress: Vec::new(),
            dt_prev: T::zero(),
            par: std::sync::Arc::new(par),
            policy: PhantomData,
        };
        s.update_pressure();
        s
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.par.threads()
    }

    /// Runs `f` with this solver on one of its own worker threads. Every pass then
    /// schedules its work from inside the pool; called from outside, each pass would
    /// queue a job through rayon's global injector, which allocates a block every
    /// few dozen jobs. A run loop inside `in_pool` makes steady-state steps
    /// allocation-free.
    pub fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        let par = std::sync::Arc::clone(&self.par);
        par.install(|| f(self))
    }

    fn update_pressure(&mut self) {
        let eos = self.physics.eos;
        let p = &mut self.particles;
        let n_fluid = p.n_fluid;
        let (x, rho, pressure, sound) = (&p.x, &mut p.rho, &mut p.p, &mut p.c);
        self.par.install(|| {
            rho.par_iter_mut()
                .zip(pressure.par_iter_mut())
                .zip(sound.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((rho, p_i), c_i))| {
                    // Walls never pull: a boundary particle below ρ0 would hold fluid
                    // to a receding wall (the lifted gate) by tension.
                    if i >= n_fluid && *rho < eos.rho0 {
                        *rho = eos.rho0;
                    }
                    let b = eos.stiffness_at(x[i][1]);
                    (*p_i, *c_i) = eos.pressure_and_sound_speed(*rho, b);
                });
        });
    }

    /// Evaluates `dρ/dt`, the strain rate and `dv/dt` at the current state.
    ///
    /// # Errors
    /// [`StepError::Grid`] when the neighbour grid cannot be built.
    pub fn evaluate_rates(&mut self) -> Result<(), StepError> {
        let support = T::lit(K::SUPPORT);
        let time = self.time;
        let started = std::time::Instant::now();
        let Self {
            particles: p,
            neighbours,
            periodic,
            par,
            ..
        } = self;
        par.install(|| neighbours.rebuild(&p.x, &p.h, p.n_fluid, support, periodic))
            .map_err(|source| StepError::Grid { time, source })?;
        self.pair_interactions += self.neighbours.pair_count() as u64;
        let listed = std::time::Instant::now();
        self.phase_times.neighbours += listed - started;
        match self.viscosity {
            Viscosity::Tensor => self.rates::<DeviatoricStress>(),
            Viscosity::Laplacian => self.rates::<Morris1997Laplacian>(),
            Viscosity::None => self.rates::<Inviscid>(),
        }
        self.phase_times.forces += listed.elapsed();
        Ok(())
    }

    /// Heap bytes the solver holds: the particle store, the neighbour grid and lists,
    /// and the per-particle scratch of the pair passes and of reordering.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.particles.heap_bytes()
            + self.neighbours.heap_bytes()
            + (self.pressure_term.capacity() + self.volume.capacity()) * size_of::<T>()
            + self.stress.capacity() * size_of::<crate::Tensor<T, D>>()
            + self.order.capacity() * size_of::<u32>()
            + self.done.capacity()
    }

    /// The read-only view of the state that the pair passes take.
    pub fn fields(&self) -> Fields<'_, T, D> {
        let p = &self.particles;
        Fields {
            n_fluid: p.n_fluid,
            x: &p.x,
            v: &p.v,
            rho: &p.rho,
            p: &p.p,
            c: &p.c,
            h: &p.h,
            m: &p.m,
            wall: &p.wall,
            depth: &p.depth,
            strain: &p.strain,
            pressure_term: &self.pressure_term,
            volume: &self.volume,
            stress: &self.stress,
            walls: &self.walls,
            periodic: &self.periodic,
        }
    }

    fn rates<V: crate::viscosity::ViscosityOperator>(&mut self) {
        // Each pass's outputs are moved out of the store (only the vector headers
        // move) while the pass reads the rest through `fields()`. Pass A computes the
        // strain rates and reads none, so it may see them moved out.
        let n = self.particles.len();
        self.pressure_term.resize(n, T::zero());
        self.volume.resize(n, T::zero());
        self.stress.resize(n, crate::Tensor::zeros());
        {
            let p = &self.particles;
            let (pressure_term, volume) = (&mut self.pressure_term, &mut self.volume);
            self.par.install(|| {
                physics::particle_terms(&p.m, &p.rho, &p.p, pressure_term, volume);
            });
        }
        let mut drho = std::mem::take(&mut self.particles.drho);
        let mut strain = std::mem::take(&mut self.particles.strain);
        let mut stress = std::mem::take(&mut self.stress);
        let lists = &self.neighbours.chunks;
        self.par.install(|| {
            physics::continuity_and_strain::<T, D, K, B, V>(
                &self.fields(),
                &self.physics,
                lists,
                &mut drho,
                &mut strain,
                &mut stress,
            );
        });
        self.particles.drho = drho;
        self.particles.strain = strain;
        self.stress = stress;
        let mut dv = std::mem::take(&mut self.particles.dv);
        let lists = &self.neighbours.chunks;
        self.par.install(|| {
            physics::momentum::<T, D, K, B, V>(&self.fields(), &self.physics, lists, &mut dv);
        });
        self.particles.dv = dv;
    }

    /// The time step allowed by the current state, and the limit that set it.
    pub fn allowed_dt(&self) -> (T, StepLimit) {
        if let Some(dt) = self.stepping.fixed {
            return (dt, StepLimit::Fixed);
        }
        let p = &self.particles;
        let n_fluid = p.n_fluid;
        let big = T::max_value().unwrap_or_else(|| T::lit(1e30));
        let (h_min, signal, acc) = self.par.install(|| {
            (0..p.len())
                .into_par_iter()
                .map(|i| {
                    let speed = if i < n_fluid {
                        p.v[i].norm()
                    } else {
                        T::zero()
                    };
                    let acc = if i < n_fluid {
                        p.dv[i].norm()
                    } else {
                        T::zero()
                    };
                    let h = if i < n_fluid { p.h[i] } else { big };
                    (h, p.c[i] + speed, acc)
                })
                .reduce(
                    || (big, T::zero(), T::zero()),
                    |a, b| (a.0.min(b.0), a.1.max(b.1), a.2.max(b.2)),
                )
        });
        let mut dt = (self.stepping.cfl * h_min / signal, StepLimit::Courant);
        let nu = self.physics.mu / self.physics.eos.rho0;
        if nu > T::zero() {
            let visc = T::lit(0.125) * h_min * h_min / nu;
            if visc < dt.0 {
                dt = (visc, StepLimit::Viscous);
            }
        }
        if acc > T::zero() {
            let force = T::lit(0.25) * (h_min / acc).sqrt();
            if force < dt.0 {
                dt = (force, StepLimit::Force);
            }
        }
        dt
    }

    /// Advances by one step of the predictor–corrector, not past `t_limit`.
    ///
    /// On entry `v`, `ρ` hold the predicted values at `t^n` (the paper's predictor
    /// `v^n = v^{n−1/2} + Δt/2 v̇^{n−1}`); the rates are evaluated there; the
    /// corrector gives `v^{n+1/2} = v^{n−1/2} + Δt v̇^n`, `x^{n+1} = x^n + Δt v^{n+1/2}`,
    /// and the predictor for the next step is applied at once. With a variable step
    /// the kick spans `(Δt_{n−1} + Δt_n)/2`, which reduces to the paper's `Δt` when the
    /// step is constant; the first step starts from `Δt_{−1} = 0`, the paper's
    /// `ρ^{1/2} = ρ^0 + Δt/2 ρ̇^0`.
    ///
    /// # Errors
    /// [`StepError`] when the state diverges or the grid cannot be built.
    pub fn step(&mut self, t_limit: f64) -> Result<(), StepError> {
        let started = std::time::Instant::now();
        if self.reorder_every > 0 && self.steps > 0 && self.steps.is_multiple_of(self.reorder_every)
        {
            let n_fluid = self.particles.n_fluid;
            self.neighbours.cell_order(n_fluid, &mut self.order);
            self.particles.permute(&self.order, &mut self.done);
        }
        self.phase_times.neighbours += started.elapsed();
        self.evaluate_rates()?;
        let integrating = std::time::Instant::now();
        let (allowed, limit) = self.allowed_dt();
        self.last_dt = (allowed.to_f64(), limit);
        let remaining = t_limit - self.time;
        let dt = if remaining > 0.0 && allowed.to_f64() >= remaining {
            T::lit(remaining)
        } else {
            allowed
        };
        self.advance(dt);
        self.time += dt.to_f64();
        self.steps += 1;
        self.update_pressure();
        let checked = self.check();
        self.phase_times.integration += integrating.elapsed();
        checked
    }

    fn advance(&mut self, dt: T) {
        let half = T::lit(0.5);
        let kick = (self.dt_prev + dt) * half;
        let predict = dt * half;
        self.dt_prev = dt;
        for wall in &mut self.walls {
            wall.advance(dt);
        }
        let Self {
            particles: p,
            walls,
            periodic,
            par,
            ..
        } = self;
        let n_fluid = p.n_fluid;
        let reflect = B::REFLECTS;
        let walls = &*walls;
        let periodic = &*periodic;
        par.install(|| {
            let (x, v, v_half, dv) = (&mut p.x, &mut p.v, &mut p.v_half, &p.dv);
            x.par_iter_mut()
                .zip(v.par_iter_mut())
                .zip(v_half.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((x, v), vh))| {
                    if i < n_fluid {
                        *vh += dv[i] * kick;
                        *x += *vh * dt;
                        if reflect {
                            for wall in walls {
                                wall.reflect(x, vh);
                            }
                        }
                        periodic.wrap(x);
                        *v = *vh + dv[i] * predict;
                    } else {
                        *x += *v * dt;
                    }
                });
            let (rho, rho_half, drho) = (&mut p.rho, &mut p.rho_half, &p.drho);
            rho.par_iter_mut()
                .zip(rho_half.par_iter_mut())
                .zip(drho.par_iter())
                .for_each(|((rho, rh), d)| {
                    *rh += *d * kick;
                    *rho = *rh + *d * predict;
                });
        });
    }

    fn check(&mut self) -> Result<(), StepError> {
        let time = self.time;
        let rho0 = self.physics.eos.rho0;
        let p = &mut self.particles;
        for i in 0..p.n_fluid {
            let id = p.id[i];
            let diverged = |quantity, value: f64, limit| StepError::Diverged {
                time,
                particle: id,
                quantity,
                value,
                limit,
            };
            let rho = p.rho[i];
            if !rho.finite() {
                return Err(diverged("density", rho.to_f64(), "not finite"));
            }
            let ratio = (rho / rho0).to_f64();
            if !(0.5..=1.5).contains(&ratio) {
                return Err(diverged("density", rho.to_f64(), "outside ±50 % of ρ0"));
            }
            if !p.v[i].iter().all(|c| c.finite()) {
                return Err(diverged("velocity", p.v[i].norm().to_f64(), "not finite"));
            }
            if !p.x[i].iter().all(|c| c.finite()) {
                return Err(diverged("position", p.x[i].norm().to_f64(), "not finite"));
            }
            if let Some((lo, hi)) = &self.container {
                let x = &p.x[i];
                if (0..D).any(|k| x[k] < lo[k] || x[k] > hi[k]) {
                    p.leaked[i] = true;
                }
            }
        }
        Ok(())
    }

    /// Fluid particles that have ever left the container.
    pub fn leaked_particles(&self) -> usize {
        self.particles.leaked[..self.particles.n_fluid]
            .iter()
            .filter(|&&l| l)
            .count()
    }

    /// Kinetic and potential energy of the fluid \[J\] (per unit length in 2-D),
    /// potential measured against the body force: `−m F·x`.
    pub fn mechanical_energy(&self) -> (f64, f64) {
        let p = &self.particles;
        let f = self.physics.body_force;
        let mut kinetic = 0.0;
        let mut potential = 0.0;
        for i in 0..p.n_fluid {
            let m = p.m[i].to_f64();
            kinetic += 0.5 * m * p.v[i].norm_squared().to_f64();
            potential -= m * f.dot(&p.x[i]).to_f64();
        }
        (kinetic, potential)
    }
}
