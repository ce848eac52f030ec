//! The observers of a run: the output folder's writers, the samplers of the studies
//! and the progress bar.

use super::{decode_saved, encode_saved, Due, Moment, Observer, RunError, View};
use crate::case::Case;
use crate::energy::EnergyBudget;
use crate::output::CsvSeries;
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A run's output times: a frame every `frame_interval` (at `k · interval`), the
/// snapshot times and the end, merged. The run loop lands a step on each of them
/// whatever is written, so the steps of a run do not depend on its output switches.
#[derive(Clone, Debug)]
pub struct Schedule {
    interval: f64,
    next_frame: u64,
    snapshots: Vec<f64>,
    next_snapshot: usize,
    end: f64,
}

impl Schedule {
    /// The case's frames and snapshots; with PNG output on, the end time is a
    /// snapshot too (the last picture).
    pub fn of(case: &Case) -> Self {
        let end = case.time.end;
        let mut snapshots = case.output.snapshots.clone();
        if case.output.png && !snapshots.iter().any(|&t| (t - end).abs() < 1e-12) {
            snapshots.push(end);
        }
        snapshots.sort_by(f64::total_cmp);
        Self {
            interval: case.output.frame_interval,
            next_frame: 1,
            snapshots,
            next_snapshot: 0,
            end,
        }
    }

    /// The snapshot times.
    pub fn snapshots(&self) -> &[f64] {
        &self.snapshots
    }

    fn frame_time(&self) -> f64 {
        self.next_frame as f64 * self.interval
    }

    fn snapshot_time(&self) -> f64 {
        self.snapshots
            .get(self.next_snapshot)
            .copied()
            .unwrap_or(f64::INFINITY)
    }

    /// The next output time.
    pub fn due(&self) -> Due {
        let next = self.frame_time().min(self.snapshot_time()).min(self.end);
        if next.is_finite() {
            Due::At(next)
        } else {
            Due::Never
        }
    }

    /// Moves past every output time up to `now`, as the run that reached `now` did
    /// (the loop landed a step on each and passed it there): for a run resumed at
    /// `now`.
    pub fn resume_at(&mut self, now: f64) {
        while self.frame_time() <= now + 1e-12 {
            self.next_frame += 1;
        }
        while self.snapshot_time() <= now + 1e-12 {
            self.next_snapshot += 1;
        }
        if now >= self.end - 1e-12 {
            self.end = f64::INFINITY;
        }
    }

    /// Moves past the output times reached at `now`; returns whether a frame and
    /// whether a snapshot was due.
    pub fn pass(&mut self, now: f64) -> (bool, bool) {
        let frame = now >= self.frame_time() - 1e-12;
        let snapshot = now >= self.snapshot_time() - 1e-12;
        if frame {
            self.next_frame += 1;
        }
        if snapshot {
            self.next_snapshot += 1;
        }
        if now >= self.end - 1e-12 {
            self.end = f64::INFINITY;
        }
        (frame, snapshot)
    }
}

/// The columns of `timeseries.csv`.
pub const CSV_COLUMNS: [&str; 17] = [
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

/// The time series: one row of diagnostics and the energy budget at the start and at
/// every output time, into `timeseries.csv` when given a path, and the largest energy
/// deviation over those rows either way.
pub struct TimeSeries {
    schedule: Schedule,
    csv: Option<CsvSeries>,
    initial: EnergyBudget,
    max_deviation: f64,
}

impl TimeSeries {
    /// The series of `sim` at the times of `schedule`, written to `csv` if given.
    ///
    /// # Errors
    /// [`RunError::Output`] when the file cannot be created.
    pub fn new(
        sim: &dyn Simulation,
        schedule: Schedule,
        csv: Option<&Path>,
    ) -> Result<Self, RunError> {
        Ok(Self {
            schedule,
            csv: csv
                .map(|path| CsvSeries::create(path, &CSV_COLUMNS))
                .transpose()?,
            initial: sim.energy(),
            max_deviation: 0.0,
        })
    }

    /// The series of a run resumed at `now` from a checkpoint that kept `saved`
    /// ([`Observer::save`]), appending to `csv` as it was at the checkpoint (rows
    /// written after it are dropped).
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not this series' state or the file
    /// does not hold what the checkpoint says; [`RunError::Output`] when it cannot be
    /// opened.
    pub fn resumed(
        schedule: Schedule,
        csv: Option<&Path>,
        saved: &[u8],
        now: f64,
    ) -> Result<Self, RunError> {
        let state: SeriesState = decode_saved(SERIES, saved)?;
        let mut schedule = schedule;
        schedule.resume_at(now);
        let csv = match (csv, state.csv_bytes) {
            (Some(path), Some(bytes)) => Some(CsvSeries::resume(path, &CSV_COLUMNS, bytes)?),
            (Some(_), None) => {
                return Err(super::saved_mismatch(
                    "the run it was written for kept no timeseries.csv",
                ))
            }
            (None, _) => None,
        };
        Ok(Self {
            schedule,
            csv,
            initial: state.initial,
            max_deviation: state.max_deviation,
        })
    }

    /// The energy budget at the start.
    pub fn initial_energy(&self) -> EnergyBudget {
        self.initial
    }

    /// The largest `|energy deviation|` over the rows \[%\].
    pub fn max_deviation(&self) -> f64 {
        self.max_deviation
    }
}

/// The name under which a checkpoint keeps a [`TimeSeries`].
const SERIES: &str = "timeseries";

/// What a checkpoint keeps of a [`TimeSeries`].
#[derive(Serialize, Deserialize)]
struct SeriesState {
    initial: EnergyBudget,
    max_deviation: f64,
    /// Bytes of `timeseries.csv` written, when there is one.
    csv_bytes: Option<u64>,
}

impl Observer for TimeSeries {
    fn due(&self) -> Due {
        self.schedule.due()
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        encode_saved(
            SERIES,
            &SeriesState {
                initial: self.initial,
                max_deviation: self.max_deviation,
                csv_bytes: self.csv.as_ref().map(CsvSeries::bytes_written),
            },
        )
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        match moment {
            Moment::Stopped => return Ok(()),
            Moment::Due => {
                self.schedule.pass(view.time());
            }
            Moment::Start => {}
        }
        let sim = view.sim();
        let d = view.diagnostics();
        let e = &d.energy;
        let deviation = e.deviation_percent(&self.initial);
        self.max_deviation = self.max_deviation.max(deviation.abs());
        if let Some(csv) = self.csv.as_mut() {
            csv.row(&[
                sim.time(),
                sim.last_dt().0,
                sim.steps() as f64,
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
                d.surface_particles as f64,
            ])?;
        }
        Ok(())
    }
}

/// The name of the free-surface file at time `t`: `t0.156.csv` (milliseconds, or
/// more digits when the time needs them).
pub fn surface_file_name(t: f64) -> String {
    let mut text = format!("{t:.3}");
    if (text.parse::<f64>().unwrap_or(f64::NAN) - t).abs() > 1e-9 {
        text = format!("{t:.6}");
    }
    format!("t{text}.csv")
}

/// The probes' file in a run's output folder.
pub const PROBES_NAME: &str = "probes.csv";
/// The probes' plot in a run's output folder.
pub const PROBES_PLOT_NAME: &str = "probes.png";

/// The case's probes ([`crate::probe`]) into `probes.csv`, one column each after
/// `time`: a row at the start and at the end of the first step past every
/// `output.probe_interval` (the steps are not changed), and with PNG output on a
/// plot of them, `probes.png`, at the finish.
pub struct Probes {
    probes: Vec<crate::case::Probe>,
    interval: f64,
    next: f64,
    csv: CsvSeries,
    plot: Option<PathBuf>,
}

/// The name under which a checkpoint keeps [`Probes`].
const PROBES: &str = "probes";

impl Probes {
    /// The probes of `case` into `out`, `None` when it has none.
    ///
    /// # Errors
    /// [`RunError::Output`] when `probes.csv` cannot be created.
    pub fn new(case: &Case, out: &Path) -> Result<Option<Self>, RunError> {
        Self::open(case, out, None)
    }

    /// The probes of a run resumed at `now` from a checkpoint that kept `saved`:
    /// `probes.csv` is cut back to its rows up to the checkpoint.
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not such a state, [`RunError::Output`]
    /// when the file cannot be opened or does not hold what the checkpoint says.
    pub fn resumed(
        case: &Case,
        out: &Path,
        saved: &[u8],
        now: f64,
    ) -> Result<Option<Self>, RunError> {
        let bytes: u64 = decode_saved(PROBES, saved)?;
        let mut probes = Self::open(case, out, Some(bytes))?;
        if let Some(p) = probes.as_mut() {
            p.move_past(now);
        }
        Ok(probes)
    }

    fn open(case: &Case, out: &Path, resume: Option<u64>) -> Result<Option<Self>, RunError> {
        if case.probes.is_empty() {
            return Ok(None);
        }
        let columns: Vec<&str> = std::iter::once("time")
            .chain(case.probes.iter().map(|p| p.name.trim()))
            .collect();
        let path = out.join(PROBES_NAME);
        let csv = match resume {
            None => CsvSeries::create(&path, &columns)?,
            Some(bytes) => CsvSeries::resume(&path, &columns, bytes)?,
        };
        Ok(Some(Self {
            probes: case.probes.clone(),
            interval: case.output.probe_interval,
            next: 0.0,
            csv,
            plot: (case.output.png && cfg!(feature = "png")).then(|| out.join(PROBES_PLOT_NAME)),
        }))
    }

    fn move_past(&mut self, now: f64) {
        self.next = ((now / self.interval).floor() + 1.0) * self.interval;
    }

    /// The files it writes, relative to the output folder.
    pub fn files(&self) -> Vec<&'static str> {
        let mut files = vec![PROBES_NAME];
        if self.plot.is_some() {
            files.push(PROBES_PLOT_NAME);
        }
        files
    }
}

impl Observer for Probes {
    fn due(&self) -> Due {
        Due::After(self.next)
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment == Moment::Stopped {
            return Ok(());
        }
        let sim = view.sim();
        let row: Vec<f64> = std::iter::once(sim.time())
            .chain(self.probes.iter().map(|p| sim.probe(p)))
            .collect();
        self.csv.row(&row)?;
        self.move_past(sim.time());
        Ok(())
    }

    fn finish(&mut self, _view: &View<'_>) -> Result<(), RunError> {
        #[cfg(feature = "png")]
        if let Some(path) = &self.plot {
            plot_probes(self.csv.path(), path, &self.probes)?;
        }
        Ok(())
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        encode_saved(PROBES, &self.csv.bytes_written())
    }
}

/// `probes.png`: the probes' columns of `csv` against time, one chart per kind.
#[cfg(feature = "png")]
fn plot_probes(csv: &Path, png: &Path, probes: &[crate::case::Probe]) -> Result<(), RunError> {
    use crate::case::ProbeKind;
    use crate::output::chart::{stacked_charts, Chart, Mark, Series};
    let text = std::fs::read_to_string(csv).map_err(crate::output::io_error(csv))?;
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let mut charts = Vec::new();
    for (kind, y_label) in [
        (ProbeKind::Pressure, "pressure [Pa]"),
        (ProbeKind::WaterLevel, "water level [m]"),
        (ProbeKind::Front, "front x [m]"),
        (ProbeKind::Force, "force [N, N/m in 2-D]"),
    ] {
        let series: Vec<Series> = probes
            .iter()
            .enumerate()
            .filter(|(_, p)| p.kind == kind)
            .map(|(k, p)| Series {
                label: p.name.clone(),
                points: rows
                    .iter()
                    .filter_map(|r| Some((*r.first()?, *r.get(k + 1)?)))
                    .collect(),
                mark: Mark::Line,
                colour: k,
            })
            .collect();
        if !series.is_empty() {
            let chart = Chart {
                title: format!("probes: {kind}"),
                x_label: "t [s]".into(),
                y_label: y_label.into(),
                log_x: false,
                log_y: false,
            };
            charts.push((chart, series));
        }
    }
    stacked_charts(png, &charts)?;
    Ok(())
}

/// The free surface (see [`crate::profile`]) at each snapshot time, into
/// `surface/t<time>.csv`.
pub struct SurfaceProfiles {
    dir: PathBuf,
    times: Vec<f64>,
    next: usize,
    /// The profiles written.
    pub written: Vec<PathBuf>,
}

impl SurfaceProfiles {
    /// Profiles at `times` (sorted) into `out/surface/`.
    pub fn new(out: &Path, times: &[f64]) -> Self {
        Self {
            dir: out.join("surface"),
            times: times.to_vec(),
            next: 0,
            written: Vec::new(),
        }
    }
}

impl SurfaceProfiles {
    /// Carries on at `now` from the state a checkpoint kept ([`Observer::save`]).
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not such a state.
    pub fn restore(&mut self, saved: &[u8], now: f64) -> Result<(), RunError> {
        let written: Vec<String> = decode_saved(SURFACE, saved)?;
        self.next = times_up_to(&self.times, now);
        self.written = written.iter().map(|f| self.dir.join(f)).collect();
        Ok(())
    }
}

/// How many of `times` (sorted) a run that reached `now` has passed.
fn times_up_to(times: &[f64], now: f64) -> usize {
    times.iter().take_while(|&&t| t <= now + 1e-12).count()
}

/// The name under which a checkpoint keeps [`SurfaceProfiles`].
const SURFACE: &str = "surface";

impl Observer for SurfaceProfiles {
    fn due(&self) -> Due {
        self.times
            .get(self.next)
            .map_or(Due::Never, |&t| Due::At(t))
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        let names: Vec<String> = self
            .written
            .iter()
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .collect();
        encode_saved(SURFACE, &names)
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment != Moment::Due {
            return Ok(());
        }
        self.next += 1;
        let path = self.dir.join(surface_file_name(view.time()));
        view.sim().profile().write_csv(&path)?;
        self.written.push(path);
        Ok(())
    }
}

/// Calls a function at each of a list of times (the loop lands a step on each), or
/// with [`Sampler::after`] at the first step end past each: how a study samples a
/// run.
pub struct Sampler<F> {
    times: Vec<f64>,
    next: usize,
    land: bool,
    sample: F,
}

impl<F: FnMut(&View<'_>) -> Result<(), RunError>> Sampler<F> {
    /// Calls `sample` at each of `times` (sorted, distinct).
    pub fn at(times: Vec<f64>, sample: F) -> Self {
        Self {
            times,
            next: 0,
            land: true,
            sample,
        }
    }

    /// Calls `sample` at the end of the first step that reaches each of `times`
    /// (sorted), without changing the steps.
    pub fn after(times: Vec<f64>, sample: F) -> Self {
        Self {
            land: false,
            ..Self::at(times, sample)
        }
    }
}

impl<F: FnMut(&View<'_>) -> Result<(), RunError>> Observer for Sampler<F> {
    fn due(&self) -> Due {
        match self.times.get(self.next) {
            Some(&t) if self.land => Due::At(t),
            Some(&t) => Due::After(t),
            None => Due::Never,
        }
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment != Moment::Due {
            return Ok(());
        }
        self.next += 1;
        (self.sample)(view)
    }
}

/// VTK frames (`frames/frame_NNNNN.vtu` and `particles.pvd`) at the start, every
/// frame interval, at the end (also when the end is not a multiple of the interval)
/// and at a failed step.
#[cfg(feature = "vtk")]
pub struct VtkFrames {
    series: crate::output::VtkSeries,
    interval: f64,
    next_frame: u64,
    end: f64,
    /// Simulated time of the latest frame written \[s\].
    last: f64,
}

#[cfg(feature = "vtk")]
impl VtkFrames {
    /// Frames every `interval` seconds and at `end` into `out`.
    ///
    /// # Errors
    /// [`RunError::Output`] when the folder cannot be made.
    pub fn new(out: &Path, interval: f64, end: f64) -> Result<Self, RunError> {
        Ok(Self {
            series: crate::output::VtkSeries::create(out)?,
            interval,
            next_frame: 1,
            end,
            last: f64::NEG_INFINITY,
        })
    }

    /// Frames written so far.
    pub fn frames_written(&self) -> usize {
        self.series.frames_written()
    }

    /// The frames written so far, relative to the output folder.
    pub fn frame_files(&self) -> Vec<String> {
        self.series.frame_files().map(str::to_owned).collect()
    }

    /// Carries on at `now` from the state a checkpoint kept ([`Observer::save`]):
    /// the `.pvd` lists the frames written up to the checkpoint, and frames the
    /// stopped run wrote after it are removed.
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not such a state, [`RunError::Output`]
    /// when the `.pvd` cannot be written or a later frame removed.
    pub fn restore(&mut self, saved: &[u8], now: f64) -> Result<(), RunError> {
        let state: FramesState = decode_saved(FRAMES, saved)?;
        self.series.resume(state.entries)?;
        while self.next_frame as f64 * self.interval <= now + 1e-12 {
            self.next_frame += 1;
        }
        self.last = state.last;
        Ok(())
    }
}

/// The name under which a checkpoint keeps [`VtkFrames`].
#[cfg(feature = "vtk")]
const FRAMES: &str = "vtk";

/// What a checkpoint keeps of [`VtkFrames`].
#[cfg(feature = "vtk")]
#[derive(Serialize, Deserialize)]
struct FramesState {
    /// (time, file) of every frame written.
    entries: Vec<(f64, String)>,
    /// Time of the latest frame.
    last: f64,
}

#[cfg(feature = "vtk")]
impl Observer for VtkFrames {
    fn due(&self) -> Due {
        if self.last >= self.end - 1e-12 {
            return Due::Never;
        }
        Due::At((self.next_frame as f64 * self.interval).min(self.end))
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        encode_saved(
            FRAMES,
            &FramesState {
                entries: self.series.entries().to_vec(),
                last: self.last,
            },
        )
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment == Moment::Due {
            while self.next_frame as f64 * self.interval <= view.time() + 1e-12 {
                self.next_frame += 1;
            }
        }
        // The state at which a run stopped is written too, for a look in ParaView.
        self.series.write(view.frame())?;
        self.last = view.time();
        Ok(())
    }
}

/// PNG pictures of the particles coloured by speed at each snapshot time
/// (`snapshot_tT.TTTs.png`).
#[cfg(feature = "png")]
pub struct Snapshots {
    out: PathBuf,
    times: Vec<f64>,
    next: usize,
    style: crate::output::PictureStyle,
    title: String,
    /// Fluid particles, first in every frame (walls that leave the run shorten the
    /// frames, never this).
    n_fluid: usize,
    /// The pictures written, relative to the output folder.
    pub pictures: Vec<String>,
}

#[cfg(feature = "png")]
impl Snapshots {
    /// Pictures of `sim` at the snapshot times of `schedule`, into `out`.
    pub fn new(sim: &dyn Simulation, out: &Path, schedule: &Schedule) -> Self {
        let case = sim.case();
        let dx = case.spacing();
        let facts = sim.facts();
        Self {
            out: out.to_owned(),
            times: schedule.snapshots().to_vec(),
            next: 0,
            style: crate::output::PictureStyle {
                width_px: 1600,
                bounds: (
                    [-4.0 * dx, facts.tank_length + 4.0 * dx],
                    [-4.0 * dx, case.geometry.tank_height()],
                ),
                title: String::new(),
                max_speed: Some(case.speed_scale()),
            },
            title: if facts.detects_surface {
                format!("{}: t = {{t}} s (red: free-surface particles)", case.name)
            } else {
                format!("{}: t = {{t}} s", case.name)
            },
            n_fluid: facts.fluid_particles,
            pictures: Vec::new(),
        }
    }
}

#[cfg(feature = "png")]
impl Snapshots {
    /// Carries on at `now` from the state a checkpoint kept ([`Observer::save`]).
    ///
    /// # Errors
    /// [`RunError::Checkpoint`] when `saved` is not such a state.
    pub fn restore(&mut self, saved: &[u8], now: f64) -> Result<(), RunError> {
        self.pictures = decode_saved(PICTURES, saved)?;
        self.next = times_up_to(&self.times, now);
        Ok(())
    }
}

/// The name under which a checkpoint keeps [`Snapshots`].
#[cfg(feature = "png")]
const PICTURES: &str = "png";

#[cfg(feature = "png")]
impl Observer for Snapshots {
    fn due(&self) -> Due {
        self.times
            .get(self.next)
            .map_or(Due::Never, |&t| Due::At(t))
    }

    fn save(&self) -> Option<(&'static str, Vec<u8>)> {
        encode_saved(PICTURES, &self.pictures)
    }

    fn observe(&mut self, view: &View<'_>, moment: Moment) -> Result<(), RunError> {
        if moment != Moment::Due {
            return Ok(());
        }
        self.next += 1;
        let t = view.time();
        let name = format!("snapshot_t{t:.3}s.png");
        let style = crate::output::PictureStyle {
            title: self.title.replace("{t}", &format!("{t:.3}")),
            ..self.style.clone()
        };
        let frame = view.frame();
        let is_boundary: Vec<bool> = (0..frame.len()).map(|i| i >= self.n_fluid).collect();
        crate::output::render_particles(&self.out.join(&name), frame, &is_boundary, &style)?;
        self.pictures.push(name);
        Ok(())
    }
}

/// A progress bar on the terminal (simulated time, Δt, time left), redrawn at every
/// 1/500 of the run's time; nothing where stderr is not a terminal.
#[cfg(feature = "progress")]
pub struct Progress {
    bar: indicatif::ProgressBar,
    end: f64,
    next: f64,
}

#[cfg(feature = "progress")]
impl Progress {
    /// The bar for a run to `end`, or `None` when disabled or stderr is no terminal.
    pub fn new(enabled: bool, end: f64) -> Option<Self> {
        use std::io::IsTerminal;
        if !enabled || !std::io::stderr().is_terminal() {
            return None;
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(1000),
            indicatif::ProgressDrawTarget::stderr(),
        );
        let style = indicatif::ProgressStyle::with_template(&format!(
            "{{bar:40}} {{percent:>3}}% of {end} s  {{msg}}  elapsed {{elapsed}}, left ~{{eta}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        bar.set_style(style);
        Some(Self {
            bar,
            end,
            next: 0.0,
        })
    }
}

#[cfg(feature = "progress")]
impl Observer for Progress {
    fn due(&self) -> Due {
        Due::After(self.next)
    }

    fn observe(&mut self, view: &View<'_>, _moment: Moment) -> Result<(), RunError> {
        let t = view.time();
        self.next = t + self.end / 500.0;
        self.bar.set_position((t / self.end * 1000.0) as u64);
        self.bar.set_message(format!(
            "t = {t:.4} s, dt = {:.2e} s",
            view.sim().last_dt().0
        ));
        Ok(())
    }

    fn finish(&mut self, _view: &View<'_>) -> Result<(), RunError> {
        self.bar.finish_and_clear();
        Ok(())
    }
}
