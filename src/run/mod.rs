//! Running a case: the one run loop, its observers and the run summary.
//!
//! [`drive`] steps a [`Simulation`] to an end time and shows its state to a list of
//! [`Observer`]s, each at the times it asks for ([`Due`]): the writers of the output
//! folder (VTK frames, the CSV time series, PNG snapshots, free-surface profiles), the
//! gate check, the progress bar, and the samplers of the verify studies. The loop
//! lands a step on every time an observer asks for with [`Due::At`], so a run's steps
//! are set by its schedule and never by which writers are on. [`run_case`] is
//! `sphlab run`: it builds the case's simulation, attaches the output folder's
//! observers, drives the run and writes `summary.json`.
//!
//! Nothing here is generic over the solver's types: they are erased once, in
//! [`crate::simulation::build`].

mod observers;
pub mod resources;

#[cfg(feature = "progress")]
pub use self::observers::Progress;
#[cfg(feature = "png")]
pub use self::observers::Snapshots;
#[cfg(feature = "vtk")]
pub use self::observers::VtkFrames;
pub use self::observers::{
    surface_file_name, Sampler, Schedule, SurfaceProfiles, TimeSeries, CSV_COLUMNS,
};
pub use self::resources::checked_threads;

use crate::case::{Case, CaseError};
use crate::energy::EnergyBudget;
use crate::output::{self, FolderError, OutputError, ParticleFrame, RunFolder};
use crate::simulation::{self, Diagnostics, Simulation};
use crate::solver::{PhaseSeconds, StepError};
use serde::Serialize;
use std::cell::OnceCell;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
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
    /// Replace an earlier run's output in `out_dir` (only the files its manifest
    /// lists; see [`crate::output::RunFolder`]) instead of refusing to run.
    pub force: bool,
    /// The memory a run may need \[bytes\] (its estimate, before any allocation;
    /// see [`resources::check_memory`]); `None`: what the machine has available.
    pub max_memory: Option<f64>,
    /// Set to a signal's number (2 for SIGINT, 15 for SIGTERM) to stop the run after
    /// the step in progress, with its state written (see [`drive_until`]).
    pub interrupt: Option<Arc<AtomicUsize>>,
}

impl RunOptions {
    /// Output into `out_dir`, with progress and all outputs.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            threads: None,
            progress: true,
            write_output: true,
            force: false,
            max_memory: None,
            interrupt: None,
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
    /// The output folder is in use or holds an earlier run's output (exit code 2).
    #[error(transparent)]
    Folder(#[from] FolderError),
    /// The run was stopped by a signal; its state at the stop is written.
    #[error(
        "interrupted by signal {signal} at t = {time:.6} s; the state there is written, \
         output in {}", out_dir.display()
    )]
    Interrupted {
        /// The signal's number.
        signal: usize,
        /// Simulated time reached \[s\].
        time: f64,
        /// Where the output is.
        out_dir: PathBuf,
    },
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
            Self::Folder(FolderError::Io(_)) => 1,
            Self::Folder(_) => 2,
            // The shell's convention for a process ended by a signal.
            Self::Interrupted { signal, .. } => 128 + *signal as i32,
            _ => 1,
        }
    }
}

/// What a run reports in `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Case name.
    pub case: String,
    /// "completed", "diverged" or "interrupted".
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
    /// [`crate::simulation::stuck_to_gate`]), checked at every output time once the gate bottom is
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

/// When an observer next wants to see the state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Due {
    /// At this time: the loop lands a step on it.
    At(f64),
    /// At the end of the first step that reaches this time, wherever that falls: the
    /// steps are not changed.
    After(f64),
    /// Not again.
    Never,
}

/// Why an observer is shown the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Moment {
    /// Before the first step.
    Start,
    /// At a time the observer asked for.
    Due,
    /// A step failed; the state is that of the failing step.
    Stopped,
}

/// The state shown to observers at one moment: the simulation, and the frame and
/// diagnostics taken from it at most once, however many observers read them.
pub struct View<'a> {
    sim: &'a dyn Simulation,
    frame: OnceCell<ParticleFrame>,
    diagnostics: OnceCell<Diagnostics>,
}

impl<'a> View<'a> {
    /// A view of `sim` as it is now.
    pub fn new(sim: &'a dyn Simulation) -> Self {
        Self {
            sim,
            frame: OnceCell::new(),
            diagnostics: OnceCell::new(),
        }
    }

    /// The simulation.
    pub fn sim(&self) -> &'a dyn Simulation {
        self.sim
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Every particle's state (taken on first use).
    pub fn frame(&self) -> &ParticleFrame {
        self.frame.get_or_init(|| self.sim.frame())
    }

    /// The fluid's diagnostics (taken on first use).
    pub fn diagnostics(&self) -> &Diagnostics {
        self.diagnostics.get_or_init(|| self.sim.diagnostics())
    }
}

/// Something the run loop shows the state to at its own times.
pub trait Observer {
    /// When this observer next wants to see the state.
    fn due(&self) -> Due;

    /// Looks at the state. With [`Moment::Due`] the observer is called once the
    /// simulation has reached (or, for [`Due::After`], passed) its due time, and must
    /// move its schedule past the current time.
    ///
    /// # Errors
    /// Whatever the observer could not do (an output file it could not write); the
    /// run stops with it.
    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError>;

    /// Called once after the last step, whether the run completed or stopped.
    ///
    /// # Errors
    /// As [`Observer::observe`].
    fn finish(&mut self, _view: &View<'_>) -> Result<(), RunError> {
        Ok(())
    }
}

/// What [`drive`] reports.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Wall-clock time spent stepping \[s\].
    pub solver_seconds: f64,
    /// Wall-clock time spent in the observers \[s\].
    pub observer_seconds: f64,
    /// The step that failed, if one did; the observers have seen its state.
    pub failure: Option<StepError>,
    /// The signal that stopped the run, if one did; the observers have seen the
    /// state at the stop.
    pub interrupted: Option<usize>,
}

impl Outcome {
    /// The outcome of a run that completed; a failed step as [`RunError::Step`].
    ///
    /// # Errors
    /// [`RunError::Step`] with the failure.
    pub fn completed(self) -> Result<Self, RunError> {
        match self.failure {
            Some(e) => Err(e.into()),
            None => Ok(self),
        }
    }
}

/// The time below which an observer counts as due at simulated time `now`.
const DUE_SLACK: f64 = 1e-12;

fn is_due(due: Due, now: f64) -> bool {
    match due {
        Due::At(t) | Due::After(t) => now >= t - DUE_SLACK,
        Due::Never => false,
    }
}

/// The one run loop: steps `sim` to `end`, showing the state to every observer at
/// the start, at its due times, on a failed step and at the finish.
///
/// A failed step does not make this an error: it comes back in
/// [`Outcome::failure`], after the observers have seen the failing state.
///
/// # Errors
/// The first error of an observer.
pub fn drive(
    sim: &mut dyn Simulation,
    end: f64,
    observers: &mut [&mut dyn Observer],
) -> Result<Outcome, RunError> {
    drive_until(sim, end, observers, None)
}

/// Steps between two looks at the interrupt flag of [`drive_until`].
pub const STEPS_BETWEEN_LOOKS: u64 = 8;

/// [`drive`], stopping early when `interrupt` holds a nonzero signal number: after
/// the step in progress (at most [`STEPS_BETWEEN_LOOKS`] steps later), the
/// observers see the state as at a failed step ([`Moment::Stopped`]: a frame is
/// written), and the signal comes back in [`Outcome::interrupted`]. The steps taken
/// are those of an uninterrupted run up to there.
///
/// # Errors
/// The first error of an observer.
pub fn drive_until(
    sim: &mut dyn Simulation,
    end: f64,
    observers: &mut [&mut dyn Observer],
    interrupt: Option<&AtomicUsize>,
) -> Result<Outcome, RunError> {
    let signal = || interrupt.map_or(0, |i| i.load(Ordering::Relaxed));
    let chunk = if interrupt.is_some() {
        STEPS_BETWEEN_LOOKS
    } else {
        u64::MAX
    };
    let mut outcome = Outcome::default();
    show(&*sim, observers, Moment::Start, &mut outcome)?;
    while sim.time() < end - DUE_SLACK {
        let (mut target, mut pause) = (end, f64::INFINITY);
        for o in observers.iter() {
            match o.due() {
                Due::At(t) => target = target.min(t),
                Due::After(t) => pause = pause.min(t),
                Due::Never => {}
            }
        }
        let started = Instant::now();
        let stepped = sim.advance(target, pause, chunk);
        outcome.solver_seconds += started.elapsed().as_secs_f64();
        if let Err(e) = stepped {
            show(&*sim, observers, Moment::Stopped, &mut outcome)?;
            outcome.failure = Some(e);
            break;
        }
        show(&*sim, observers, Moment::Due, &mut outcome)?;
        let s = signal();
        if s != 0 && sim.time() < end - DUE_SLACK {
            show(&*sim, observers, Moment::Stopped, &mut outcome)?;
            outcome.interrupted = Some(s);
            break;
        }
    }
    let started = Instant::now();
    let view = View::new(&*sim);
    for o in observers.iter_mut() {
        o.finish(&view)?;
    }
    outcome.observer_seconds += started.elapsed().as_secs_f64();
    Ok(outcome)
}

fn show(
    sim: &dyn Simulation,
    observers: &mut [&mut dyn Observer],
    moment: Moment,
    outcome: &mut Outcome,
) -> Result<(), RunError> {
    let started = Instant::now();
    let view = View::new(sim);
    let now = sim.time();
    for o in observers.iter_mut() {
        if moment != Moment::Due || is_due(o.due(), now) {
            o.observe(&view, moment)?;
        }
    }
    outcome.observer_seconds += started.elapsed().as_secs_f64();
    Ok(())
}

/// The fluid particles carried up by the gate, checked at every output time once the
/// gate's bottom is above the water (see [`simulation::stuck_to_gate`]).
pub struct GateWatch {
    schedule: Schedule,
    x: f64,
    depth: f64,
    speed: f64,
    dx: f64,
    /// The most stuck particles seen at one time.
    pub worst: usize,
}

impl GateWatch {
    /// The watch for the case's gate, if it has one, at the times of `schedule`.
    pub fn of(case: &Case, gate_x: Option<f64>, schedule: Schedule) -> Option<Self> {
        match (&case.geometry, gate_x) {
            (crate::case::Geometry::DamBreak(d), Some(x)) => Some(Self {
                schedule,
                x,
                depth: d.reservoir_depth,
                speed: d.gate_speed,
                dx: case.spacing(),
                worst: 0,
            }),
            _ => None,
        }
    }
}

impl Observer for GateWatch {
    fn due(&self) -> Due {
        self.schedule.due()
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment != Moment::Due {
            return Ok(());
        }
        self.schedule.pass(view.time());
        if self.speed * view.time() > self.depth + 2.0 * self.dx {
            let stuck = view.sim().stuck_to_gate(self.x, self.depth).len();
            self.worst = self.worst.max(stuck);
        }
        Ok(())
    }
}

/// Runs a case into `opts.out_dir`.
///
/// # Errors
/// [`RunError::Case`] for a case the solver cannot run (or an output this build
/// cannot write), [`RunError::Diverged`] when the simulation blows up (output so far
/// kept), [`RunError::Output`] on I/O failure.
pub fn run_case(case: &Case, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let write = opts.write_output;
    check_features(case, write)?;
    let threads = checked_threads(case, opts.threads)?;
    resources::check_memory(case, opts.max_memory)?;
    let mut sim = simulation::build(case, threads)?;
    let out = &opts.out_dir;
    let mut fixed = vec!["summary.json"];
    if write {
        fixed.push("timeseries.csv");
        if case.output.vtk {
            fixed.push("particles.pvd");
        }
    }
    let mut folder = RunFolder::open(out, opts.force, &fixed)?;
    let end = case.time.end;
    let schedule = Schedule::of(case);
    let csv = if write {
        Some(out.join("timeseries.csv"))
    } else {
        None
    };
    let mut series = TimeSeries::new(&*sim, schedule.clone(), csv.as_deref())?;
    let mut gate = GateWatch::of(case, sim.facts().gate_x, schedule.clone());
    let mut surface =
        (write && case.output.surface).then(|| SurfaceProfiles::new(out, schedule.snapshots()));
    #[cfg(feature = "vtk")]
    let mut vtk = match write && case.output.vtk {
        true => Some(VtkFrames::new(out, case.output.frame_interval, end)?),
        false => None,
    };
    #[cfg(feature = "png")]
    let mut png = (write && case.output.png).then(|| Snapshots::new(&*sim, out, &schedule));
    #[cfg(feature = "progress")]
    let mut progress = Progress::new(opts.progress, end);

    let mut observers: Vec<&mut dyn Observer> = vec![&mut series];
    if let Some(g) = gate.as_mut() {
        observers.push(g);
    }
    if let Some(s) = surface.as_mut() {
        observers.push(s);
    }
    #[cfg(feature = "vtk")]
    if let Some(v) = vtk.as_mut() {
        observers.push(v);
    }
    #[cfg(feature = "png")]
    if let Some(p) = png.as_mut() {
        observers.push(p);
    }
    #[cfg(feature = "progress")]
    if let Some(p) = progress.as_mut() {
        observers.push(p);
    }
    let interrupt = opts.interrupt.as_deref();
    let outcome = drive_until(&mut *sim, end, &mut observers, interrupt)?;
    drop(observers);

    #[cfg(feature = "vtk")]
    if let Some(v) = vtk.as_ref() {
        folder.record(v.frame_files())?;
    }
    if let Some(s) = surface.as_ref() {
        folder.record(&s.written)?;
    }
    #[cfg(feature = "png")]
    if let Some(p) = png.as_ref() {
        folder.record(&p.pictures)?;
    }
    #[cfg(feature = "vtk")]
    let frames = vtk.as_ref().map_or(0, VtkFrames::frames_written);
    #[cfg(not(feature = "vtk"))]
    let frames = 0;
    #[cfg(feature = "png")]
    let pictures = png.map(|p| p.pictures).unwrap_or_default();
    #[cfg(not(feature = "png"))]
    let pictures = Vec::new();
    let summary = RunSummary::new(
        &*sim,
        &outcome,
        Finished {
            wall_seconds: started.elapsed().as_secs_f64(),
            initial_energy: series.initial_energy(),
            max_deviation: series.max_deviation(),
            gate_stuck_particles: gate.map(|g| g.worst),
            frames,
            pictures,
        },
    );
    output::write_json(&out.join("summary.json"), &summary)?;
    if let Some(signal) = outcome.interrupted {
        return Err(RunError::Interrupted {
            signal,
            time: summary.end_time,
            out_dir: out.clone(),
        });
    }
    match outcome.failure {
        Some(source) => Err(RunError::Diverged {
            source,
            out_dir: out.clone(),
            summary: Box::new(summary),
        }),
        None => Ok(summary),
    }
}

/// Refuses output this build cannot write, before any work.
fn check_features(case: &Case, write: bool) -> Result<(), CaseError> {
    let missing = |key: &str, feature: &str| {
        CaseError::invalid(
            key,
            format!(
                "this sphlab was built without the `{feature}` feature; set {key} = false \
                 or build with `--features {feature}`"
            ),
        )
    };
    if write && case.output.vtk && !cfg!(feature = "vtk") {
        return Err(missing("output.vtk", "vtk"));
    }
    if write && case.output.png && !cfg!(feature = "png") {
        return Err(missing("output.png", "png"));
    }
    Ok(())
}

/// What the run loop's caller adds to a summary.
struct Finished {
    wall_seconds: f64,
    initial_energy: EnergyBudget,
    max_deviation: f64,
    gate_stuck_particles: Option<usize>,
    frames: usize,
    pictures: Vec<String>,
}

impl RunSummary {
    fn new(sim: &dyn Simulation, outcome: &Outcome, finished: Finished) -> Self {
        let case = sim.case();
        let facts = sim.facts();
        let counters = sim.counters();
        let d = sim.diagnostics();
        let n = facts.fluid_particles + facts.boundary_particles;
        let seconds = outcome.solver_seconds.max(1e-9);
        let deviation = d.energy.deviation_percent(&finished.initial_energy);
        Self {
            case: case.name.clone(),
            status: match (&outcome.failure, outcome.interrupted) {
                (Some(_), _) => "diverged",
                (None, Some(_)) => "interrupted",
                (None, None) => "completed",
            }
            .into(),
            error: match (&outcome.failure, outcome.interrupted) {
                (Some(e), _) => Some(e.to_string()),
                (None, Some(s)) => Some(format!("interrupted by signal {s}")),
                (None, None) => None,
            },
            fluid_particles: facts.fluid_particles,
            boundary_particles: facts.boundary_particles,
            steps: counters.steps,
            end_time: sim.time(),
            wall_seconds: finished.wall_seconds,
            solver_seconds: outcome.solver_seconds,
            pair_interactions: counters.pair_interactions,
            pair_interactions_per_second: counters.pair_interactions as f64 / seconds,
            particle_steps_per_second: (n as f64) * counters.steps as f64 / seconds,
            neighbour_builds: counters.neighbour_builds,
            neighbour_widenings: counters.neighbour_widenings,
            phase_seconds: counters.phase_times.seconds(outcome.observer_seconds),
            neighbours_per_particle: counters.pair_interactions as f64
                / (counters.steps.max(1) as f64 * n.max(1) as f64),
            threads: facts.threads,
            simd: facts.simd.into(),
            precision: facts.precision.into(),
            dimension: facts.dimension,
            kernel: facts.kernel.into(),
            boundary: facts.boundary.into(),
            viscosity: case.viscosity.as_str().into(),
            eos_stiffness: case.stiffness_form().into(),
            spacing: case.spacing(),
            smoothing_length: case.smoothing_length(),
            tank_length: facts.tank_length,
            gate_x: facts.gate_x,
            leaked_particles: sim.leaked_particles(),
            kinetic_energy: d.energy.kinetic,
            energy: d.energy,
            energy_deviation_percent: deviation,
            max_energy_deviation_percent: finished.max_deviation.max(deviation.abs()),
            mean_speed: d.mean_speed,
            front_x: d.front_x,
            surface_particles: d.surface_particles,
            gate_stuck_particles: finished.gate_stuck_particles,
            frames: finished.frames,
            pictures: finished.pictures,
            case_resolved: case.clone(),
        }
    }
}
