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
    surface_file_name, Probes, Sampler, Schedule, SurfaceProfiles, TimeSeries, CSV_COLUMNS,
    PROBES_NAME, PROBES_PLOT_NAME,
};
pub use self::resources::checked_threads;

use crate::case::{Case, CaseError};
use crate::checkpoint::{self, Checkpoint, CheckpointError, Clock};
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
    /// Stop at the end of the first step that reaches this simulated time, with a
    /// checkpoint, to be resumed later (`sphlab run --stop-at`); the steps are those
    /// of the run that goes on.
    pub stop_at: Option<f64>,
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
            stop_at: None,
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
        "interrupted by signal {signal} at t = {time:.6} s; the state there is written \
         (carry on with `sphlab resume {}`)", out_dir.display()
    )]
    Interrupted {
        /// The signal's number.
        signal: usize,
        /// Simulated time reached \[s\].
        time: f64,
        /// Where the output is.
        out_dir: PathBuf,
    },
    /// A checkpoint cannot be resumed from (exit code 2, 1 when it cannot be read).
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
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
            Self::Checkpoint(CheckpointError::Io { .. }) => 1,
            Self::Checkpoint(_) => 2,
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
    /// "completed", "diverged", "interrupted" (by a signal) or "stopped" (at
    /// `--stop-at`); the last two leave a checkpoint to resume from.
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
    /// The walls taken out of the run (`remove_at`), in the order they left.
    #[serde(default)]
    pub removed_walls: Vec<crate::simulation::RemovedWall>,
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
    /// Of the fluid particles free-surface detection looked at, the share it knew to
    /// be interior without testing them \[%\] (since the start or the resume; 0
    /// without detection; see [`crate::surface::Dilts2000::detect_since`]).
    pub surface_tests_skipped_percent: f64,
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

    /// What a checkpoint keeps of this observer, so that a run resumed from it
    /// carries on as this one would: a name unique among the run's observers and
    /// the state's bytes. `None` (the default): nothing to keep, the observer's
    /// schedule follows from the time alone.
    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        None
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
    drive_until(sim, end, observers, Control::default())
}

/// Steps between two looks at the interrupt flag of [`drive_until`].
pub const STEPS_BETWEEN_LOOKS: u64 = 8;

/// What [`drive_until`] does besides stepping and showing the state: stopping on a
/// signal or at a time, writing checkpoints, carrying on from one.
#[derive(Default)]
pub struct Control<'a> {
    /// A signal's number once one arrived (0 before): the run stops after the step
    /// in progress.
    pub interrupt: Option<&'a AtomicUsize>,
    /// Stop at the end of the first step that reaches this simulated time, as an
    /// interrupted run stops (with a checkpoint), without changing the steps.
    pub stop_at: Option<f64>,
    /// Where checkpoints go and how often.
    pub checkpoints: Option<Checkpoints>,
    /// The run carries on from a checkpoint: the observers are not shown the start
    /// (they saw it before), and the outcome's clock starts from the checkpoint's.
    pub resumed: Option<Clock>,
}

/// The checkpoints of a run ([`crate::checkpoint`]): every `interval` of simulated
/// time (at the end of the first step past each multiple), at the end, and when the
/// run stops early on a signal or at [`Control::stop_at`].
pub struct Checkpoints {
    path: PathBuf,
    case_toml: String,
    interval: f64,
    next: f64,
    started: Instant,
    wall_before: f64,
    /// Checkpoints written.
    pub written: usize,
}

impl Checkpoints {
    /// Checkpoints of `case` into `path` every `case.output.checkpoint_interval`
    /// (none between when 0), for a run that had spent `clock` before now.
    ///
    /// # Errors
    /// [`RunError::Case`] if the case cannot be written as TOML.
    pub fn new(path: PathBuf, case: &Case, now: f64, clock: Clock) -> Result<Self, RunError> {
        let case_toml = toml::to_string(case).map_err(|e| {
            CaseError::invalid("case", format!("cannot be kept in a checkpoint: {e}"))
        })?;
        let interval = case.output.checkpoint_interval;
        let mut c = Self {
            path,
            case_toml,
            interval,
            next: f64::INFINITY,
            started: Instant::now(),
            wall_before: clock.wall_seconds,
            written: 0,
        };
        c.move_past(now);
        Ok(c)
    }

    fn due(&self) -> Due {
        if self.next.is_finite() {
            Due::After(self.next)
        } else {
            Due::Never
        }
    }

    fn move_past(&mut self, now: f64) {
        if self.interval > 0.0 {
            self.next = ((now / self.interval).floor() + 1.0) * self.interval;
        }
    }

    fn write(
        &mut self,
        sim: &dyn Simulation,
        observers: &[&mut dyn Observer],
        outcome: &Outcome,
    ) -> Result<(), RunError> {
        let header = checkpoint::Header {
            sphlab_version: env!("CARGO_PKG_VERSION").to_owned(),
            case_toml: self.case_toml.clone(),
            time: sim.time(),
            steps: sim.steps(),
            observers: observers
                .iter()
                .filter_map(|o| o.save())
                .map(|(name, state)| (name.to_owned(), state))
                .collect(),
            clock: Clock {
                wall_seconds: self.wall_before + self.started.elapsed().as_secs_f64(),
                solver_seconds: outcome.solver_seconds,
                observer_seconds: outcome.observer_seconds,
            },
        };
        checkpoint::write(&self.path, &header, sim)?;
        self.written += 1;
        self.move_past(sim.time());
        Ok(())
    }
}

/// [`drive`], with what `control` asks for besides:
/// - with [`Control::interrupt`] holding a nonzero signal number, or once the time
///   reaches [`Control::stop_at`], the run stops after the step in progress (at most
///   [`STEPS_BETWEEN_LOOKS`] steps later for a signal): a checkpoint is written, the
///   observers see the state as at a failed step ([`Moment::Stopped`]: a frame is
///   written), and the stop comes back in [`Outcome::interrupted`] (0 for a stop at
///   a time). The steps taken are those of an uninterrupted run up to there.
/// - checkpoints as [`Checkpoints`] says; each keeps the observers' states
///   ([`Observer::save`]) from before they see a stop, so a resumed run's output is
///   that of the run that was not stopped.
///
/// # Errors
/// The first error of an observer or of a checkpoint.
pub fn drive_until(
    sim: &mut dyn Simulation,
    end: f64,
    observers: &mut [&mut dyn Observer],
    mut control: Control<'_>,
) -> Result<Outcome, RunError> {
    let interrupt = control.interrupt;
    let signal = || interrupt.map_or(0, |i| i.load(Ordering::Relaxed));
    let chunk = if interrupt.is_some() {
        STEPS_BETWEEN_LOOKS
    } else {
        u64::MAX
    };
    let mut outcome = Outcome::default();
    match control.resumed {
        Some(clock) => {
            outcome.solver_seconds = clock.solver_seconds;
            outcome.observer_seconds = clock.observer_seconds;
        }
        None => show(&*sim, observers, Moment::Start, &mut outcome)?,
    }
    let stop_at = control.stop_at.unwrap_or(f64::INFINITY);
    while sim.time() < end - DUE_SLACK {
        let (mut target, mut pause) = (end, stop_at);
        let checkpoint_due = control
            .checkpoints
            .as_ref()
            .map_or(Due::Never, Checkpoints::due);
        for due in observers.iter().map(|o| o.due()).chain([checkpoint_due]) {
            match due {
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
        let now = sim.time();
        let running = now < end - DUE_SLACK;
        let s = signal();
        let stop = running && (s != 0 || now >= stop_at - DUE_SLACK);
        if let Some(c) = control.checkpoints.as_mut() {
            if stop || (running && is_due(checkpoint_due, now)) {
                c.write(&*sim, observers, &outcome)?;
            }
        }
        if stop {
            show(&*sim, observers, Moment::Stopped, &mut outcome)?;
            outcome.interrupted = Some(s);
            break;
        }
    }
    if outcome.failure.is_none() && outcome.interrupted.is_none() {
        if let Some(c) = control.checkpoints.as_mut() {
            c.write(&*sim, observers, &outcome)?;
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

/// An observer's state as [`Observer::save`] hands it to a checkpoint.
fn encode_saved<S: Serialize>(name: &'static str, state: &S) -> Option<(&'static str, Vec<u8>)> {
    // Plain data of strings and numbers: postcard cannot fail on it.
    postcard::to_allocvec(state).ok().map(|bytes| (name, bytes))
}

/// An observer's state from a checkpoint.
fn decode_saved<S: serde::de::DeserializeOwned>(name: &str, bytes: &[u8]) -> Result<S, RunError> {
    postcard::from_bytes(bytes).map_err(|e| {
        saved_mismatch(&format!(
            "the state of its `{name}` output cannot be read ({e})"
        ))
    })
}

/// A checkpoint whose content does not fit the run resumed from it.
fn saved_mismatch(why: &str) -> RunError {
    RunError::Checkpoint(CheckpointError::Mismatch {
        path: checkpoint::FILE_NAME.into(),
        why: why.to_owned(),
    })
}

/// The fluid particles carried up by the gate, checked at every output time once the
/// gate's bottom is above the water and while the gate is in the run (see
/// [`simulation::stuck_to_gate`]).
pub struct GateWatch {
    schedule: Schedule,
    x: f64,
    depth: f64,
    motion: crate::boundary::Motion,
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
                motion: crate::primitives::gate_motion(d),
                dx: case.spacing(),
                worst: 0,
            }),
            _ => None,
        }
    }
}

impl GateWatch {
    /// Carries on at `now` from the state a checkpoint kept ([`Observer::save`]).
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not such a state.
    pub fn restore(&mut self, saved: &[u8], now: f64) -> Result<(), RunError> {
        self.worst = decode_saved(GATE, saved)?;
        self.schedule.resume_at(now);
        Ok(())
    }
}

/// The name under which a checkpoint keeps a [`GateWatch`].
const GATE: &str = "gate";

impl Observer for GateWatch {
    fn due(&self) -> Due {
        self.schedule.due()
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        encode_saved(GATE, &self.worst)
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment != Moment::Due {
            return Ok(());
        }
        self.schedule.pass(view.time());
        let t = view.time();
        let present = self.motion.remove_at.is_none_or(|r| t < r);
        if present && self.motion.displacement(t)[1] > self.depth + 2.0 * self.dx {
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
    execute(case, opts, None)
}

/// `sphlab resume`: carries on the run in the output folder `opts.out_dir` from its
/// checkpoint ([`crate::checkpoint`]) to the end of its case, or to the `time.end`
/// that `overrides` give (the one key a resumed run may change). The output is that
/// of the run that was not stopped: the time series, frames, pictures and summary
/// go on from the checkpoint, and what the stopped run wrote after it is dropped.
/// Resuming a run that completed extends it from its end state.
///
/// # Errors
/// [`RunError::Checkpoint`] for a missing, corrupt or foreign checkpoint,
/// [`RunError::Case`] for an override other than `time.end` or an end not after the
/// checkpoint; otherwise as [`run_case`].
pub fn resume_case(
    opts: &RunOptions,
    overrides: &[(String, String)],
) -> Result<RunSummary, RunError> {
    let dir = &opts.out_dir;
    let saved = checkpoint::read(dir)?;
    let mismatch = |why: String| CheckpointError::Mismatch {
        path: dir.join(checkpoint::FILE_NAME),
        why,
    };
    if let Some((key, _)) = overrides.iter().find(|(k, _)| k != "time.end") {
        return Err(CaseError::invalid(
            key,
            format!(
                "a resumed run can change only time.end (--set time.end=T); start a new run \
                 to change {key}"
            ),
        )
        .into());
    }
    let text = &saved.header.case_toml;
    let as_run: Case = toml::from_str(text)
        .map_err(|e| mismatch(format!("its case cannot be read back ({e})")))?;
    // A guard against a case reader that reads the kept case differently.
    if Case::from_toml_str(text).ok().as_ref() != Some(&as_run) {
        return Err(mismatch("its case does not read back as it was run".into()).into());
    }
    let case = Case::from_toml_str_with_overrides(text, overrides)?;
    let time = saved.header.time;
    if case.time.end <= time + DUE_SLACK {
        return Err(CaseError::invalid(
            "time.end",
            format!(
                "must be after the checkpoint's time, t = {time} s (the run is there already); \
                 give a later end with --set time.end=T"
            ),
        )
        .into());
    }
    execute(&case, opts, Some(saved))
}

/// The one body of [`run_case`] and [`resume_case`].
fn execute(
    case: &Case,
    opts: &RunOptions,
    resume: Option<Checkpoint>,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let write = opts.write_output;
    check_features(case, write)?;
    let threads = checked_threads(case, opts.threads)?;
    resources::check_memory(case, opts.max_memory)?;
    let mut sim = simulation::build(case, threads)?;
    let out = &opts.out_dir;
    let (now, clock) = match &resume {
        Some(cp) => {
            sim.restore_state(&cp.state)
                .map_err(|why| saved_mismatch(&why))?;
            if sim.time() != cp.header.time || sim.steps() != cp.header.steps {
                return Err(saved_mismatch("its state is not at its header's time"));
            }
            (sim.time(), cp.header.clock)
        }
        None => (0.0, Clock::default()),
    };
    // The state each output writer kept, when resuming: all or none.
    let saved = |name: &str| -> Result<Option<&[u8]>, RunError> {
        match &resume {
            None => Ok(None),
            Some(cp) => cp.header.observer(name).map(Some).ok_or_else(|| {
                saved_mismatch(&format!("it keeps no state of the `{name}` output"))
            }),
        }
    };
    let mut fixed = vec![output::SUMMARY_NAME];
    if write {
        fixed.extend([output::TIMESERIES_NAME, checkpoint::FILE_NAME]);
        if case.output.vtk {
            fixed.push(output::PVD_NAME);
        }
    }
    let mut folder = match resume {
        None => RunFolder::open(out, opts.force, &fixed)?,
        Some(_) => RunFolder::reopen(out, &fixed)?,
    };
    let end = case.time.end;
    let schedule = Schedule::of(case);
    let csv = if write {
        Some(out.join(output::TIMESERIES_NAME))
    } else {
        None
    };
    let mut series = match saved("timeseries")? {
        None => TimeSeries::new(&*sim, schedule.clone(), csv.as_deref())?,
        Some(state) => TimeSeries::resumed(schedule.clone(), csv.as_deref(), state, now)?,
    };
    let mut gate = GateWatch::of(case, sim.facts().gate_x, schedule.clone());
    if let Some(g) = gate.as_mut() {
        if let Some(state) = saved("gate")? {
            g.restore(state, now)?;
        }
    }
    let mut surface =
        (write && case.output.surface).then(|| SurfaceProfiles::new(out, schedule.snapshots()));
    if let Some(s) = surface.as_mut() {
        if let Some(state) = saved("surface")? {
            s.restore(state, now)?;
        }
    }
    #[cfg(feature = "vtk")]
    let mut vtk = match write && case.output.vtk {
        true => Some(VtkFrames::new(out, case.output.frame_interval, end)?),
        false => None,
    };
    #[cfg(feature = "vtk")]
    if let Some(v) = vtk.as_mut() {
        if let Some(state) = saved("vtk")? {
            v.restore(state, now)?;
        }
    }
    #[cfg(feature = "png")]
    let mut png = (write && case.output.png).then(|| Snapshots::new(&*sim, out, &schedule));
    #[cfg(feature = "png")]
    if let Some(p) = png.as_mut() {
        if let Some(state) = saved("png")? {
            p.restore(state, now)?;
        }
    }
    let mut probes = match write && !case.probes.is_empty() {
        true => match saved("probes")? {
            None => Probes::new(case, out)?,
            Some(state) => Probes::resumed(case, out, state, now)?,
        },
        false => None,
    };
    if let Some(p) = probes.as_ref() {
        folder.record(p.files())?;
    }
    #[cfg(feature = "progress")]
    let mut progress = Progress::new(opts.progress, end);

    if resume.is_some() {
        // What the stopped run wrote after its checkpoint goes; the rest is kept.
        let mut kept: Vec<String> = Vec::new();
        #[cfg(feature = "vtk")]
        kept.extend(vtk.iter().flat_map(VtkFrames::frame_files));
        if let Some(s) = surface.as_ref() {
            kept.extend(s.written.iter().map(|p| folder.relative(p)));
        }
        #[cfg(feature = "png")]
        kept.extend(png.iter().flat_map(|p| p.pictures.iter().cloned()));
        kept.extend(probes.iter().flat_map(Probes::files).map(str::to_owned));
        folder.keep_only(&kept)?;
    }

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
    if let Some(p) = probes.as_mut() {
        observers.push(p);
    }
    #[cfg(feature = "progress")]
    if let Some(p) = progress.as_mut() {
        observers.push(p);
    }
    let control = Control {
        interrupt: opts.interrupt.as_deref(),
        stop_at: opts.stop_at,
        checkpoints: match write {
            true => Some(Checkpoints::new(
                out.join(checkpoint::FILE_NAME),
                case,
                now,
                clock,
            )?),
            false => None,
        },
        resumed: resume.is_some().then_some(clock),
    };
    let outcome = drive_until(&mut *sim, end, &mut observers, control)?;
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
            wall_seconds: clock.wall_seconds + started.elapsed().as_secs_f64(),
            initial_energy: series.initial_energy(),
            max_deviation: series.max_deviation(),
            gate_stuck_particles: gate.map(|g| g.worst),
            frames,
            pictures,
        },
    );
    output::write_json(&out.join(output::SUMMARY_NAME), &summary)?;
    if let Some(signal) = outcome.interrupted.filter(|&s| s != 0) {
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
                (None, Some(0)) => "stopped",
                (None, Some(_)) => "interrupted",
                (None, None) => "completed",
            }
            .into(),
            error: match (&outcome.failure, outcome.interrupted) {
                (Some(e), _) => Some(e.to_string()),
                (None, Some(0)) | (None, None) => None,
                (None, Some(s)) => Some(format!("interrupted by signal {s}")),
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
            removed_walls: sim.removed_walls(),
            kinetic_energy: d.energy.kinetic,
            energy: d.energy,
            energy_deviation_percent: deviation,
            max_energy_deviation_percent: finished.max_deviation.max(deviation.abs()),
            mean_speed: d.mean_speed,
            front_x: d.front_x,
            surface_particles: d.surface_particles,
            surface_tests_skipped_percent: d.surface_tests.skipped_percent(),
            gate_stuck_particles: finished.gate_stuck_particles,
            frames: finished.frames,
            pictures: finished.pictures,
            case_resolved: case.clone(),
        }
    }
}
