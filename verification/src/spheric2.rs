//! SPHERIC Test 2, the 3-D dam break hitting a box (Kleefsman et al. 2005): the
//! shipped case `cases/spheric2_dam_break_box.toml` against the measured pressures
//! P1–P8 and water heights H1–H4 (`verification/data/spheric_test2`, see its README).
//!
//! For each probe over 0 ≤ t ≤ [`SPAN`] (or the run's end, if earlier): the mean of
//! |simulated − measured| at the measurement's samples (the simulated series
//! interpolated linearly in time), the largest measured and simulated values, and
//! the simulated peak's time less the measured one's. Pressures in Pa, heights in m.
//!
//! Goals (the issue's): H2 and H4 mean absolute error ≤ 1 cm; P1's peak within 15 %
//! and its time within 10 ms.

use crate::series::{self, at, peak, read_csv, FileError, Points};
use serde::Serialize;
use sphlab::case::{Case, CaseError};
use sphlab::output::chart::{stacked_charts, Chart, Mark, Series};
use sphlab::run::{run_case, RunError, RunOptions};
use std::path::{Path, PathBuf};

/// The shipped case.
pub const CASE: &str = include_str!("../../cases/spheric2_dam_break_box.toml");
/// The span compared \[s\].
pub const SPAN: f64 = 2.0;
/// The study's resolutions: particles across the 0.55 m column.
pub const PRESETS: [(&str, u32); 2] = [("coarse", 14), ("medium", 20)];
/// The probes, in the order of the rows.
pub const PROBES: [&str; 12] = [
    "P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "H1", "H2", "H3", "H4",
];

/// The project's copy of the measurements.
pub fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/spheric_test2"))
}

/// Why the study could not run.
#[derive(Debug, thiserror::Error)]
pub enum Spheric2Error {
    /// The run failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The case with the study's overrides is invalid.
    #[error(transparent)]
    Case(#[from] CaseError),
    /// A data or output file could not be read or is malformed, or a plot not drawn.
    #[error(transparent)]
    File(#[from] FileError),
    /// `--preset` names no preset of the study.
    #[error("--preset: `{0}` is not one of coarse (14 particles across the column), medium (20)")]
    Preset(String),
}

/// One probe's comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    /// `P1`…`P8`, `H1`…`H4`.
    pub probe: String,
    /// Mean |simulated − measured| (Pa or m).
    pub mean_abs_error: f64,
    /// The largest measured value.
    pub measured_peak: f64,
    /// The largest simulated value.
    pub simulated_peak: f64,
    /// The simulated peak's time less the measured peak's \[s\].
    pub peak_time_error_s: f64,
}

/// The report (`spheric2.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spheric2Report {
    /// The study's preset.
    pub preset: String,
    /// Particles across the column.
    pub particles_per_depth: u32,
    /// Particle spacing \[m\].
    pub dx: f64,
    /// Fluid and boundary particles.
    pub particles: (usize, usize),
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock seconds of the run.
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// The span compared \[s\].
    pub span: f64,
    /// One row per probe.
    pub rows: Vec<Row>,
    /// Simulated and measured series, per probe, for the plot.
    #[serde(skip)]
    pub series: Vec<(Points, Points)>,
}

/// Runs the case at `preset` with `overrides` into `out/runs/spheric2`, and compares
/// it with the measurements in `data`.
///
/// # Errors
/// [`Spheric2Error`] when the preset, the case, the run or a file fails.
pub fn study(
    preset: &str,
    overrides: &[(String, String)],
    threads: usize,
    data: &Path,
    out: &Path,
) -> Result<Spheric2Report, Spheric2Error> {
    let (_, per_depth) = PRESETS
        .iter()
        .find(|(name, _)| *name == preset)
        .ok_or_else(|| Spheric2Error::Preset(preset.to_owned()))?;
    let mut sets = vec![
        (
            "resolution.particles_per_depth".to_owned(),
            per_depth.to_string(),
        ),
        ("output.vtk".to_owned(), "false".to_owned()),
    ];
    sets.extend_from_slice(overrides);
    let case = Case::from_toml_str_with_overrides(CASE, &sets)?;
    let run_dir = out.join("runs").join("spheric2");
    let mut opts = RunOptions::new(&run_dir);
    opts.threads = Some(threads);
    opts.progress = false;
    opts.force = true;
    let summary = run_case(&case, &opts)?;
    let probes = run_dir.join("probes.csv");
    let (header, rows) = read_csv(&probes)?;
    let measured_file = data.join("test2_exp_data.csv");
    let (m_header, m_rows) = read_csv(&measured_file)?;
    let span = SPAN.min(case.time.end);
    let mut report_rows = Vec::new();
    let mut plotted = Vec::new();
    for name in PROBES {
        let unit = if name.starts_with('P') { "Pa" } else { "m" };
        let sim = series::column(&probes, &header, &rows, name)?;
        let measured: Vec<(f64, f64)> = series::column(
            &measured_file,
            &m_header,
            &m_rows,
            &format!("{name}_{unit}"),
        )?
        .into_iter()
        .filter(|p| p.0 <= span)
        .collect();
        let errors: Vec<f64> = measured
            .iter()
            .map(|&(t, v)| (at(&sim, t) - v).abs())
            .collect();
        let (mp, mt) = peak(&measured, span);
        let (sp, st) = peak(&sim, span);
        report_rows.push(Row {
            probe: name.to_owned(),
            mean_abs_error: errors.iter().sum::<f64>() / errors.len().max(1) as f64,
            measured_peak: mp,
            simulated_peak: sp,
            peak_time_error_s: st - mt,
        });
        plotted.push((sim.into_iter().filter(|p| p.0 <= span).collect(), measured));
    }
    Ok(Spheric2Report {
        preset: preset.to_owned(),
        particles_per_depth: case.particles_per_depth(),
        dx: case.spacing(),
        particles: (summary.fluid_particles, summary.boundary_particles),
        steps: summary.steps,
        wall_seconds: summary.wall_seconds,
        threads: summary.threads,
        span,
        rows: report_rows,
        series: plotted,
    })
}

/// `spheric2.png`: each probe against its measurement, pressures then heights.
///
/// # Errors
/// [`FileError`] when the plot cannot be drawn.
pub fn plot(r: &Spheric2Report, path: &Path) -> Result<(), FileError> {
    let charts: Vec<(Chart, Vec<Series>)> = PROBES
        .iter()
        .zip(&r.series)
        .map(|(name, (sim, measured))| {
            let pressure = name.starts_with('P');
            (
                Chart {
                    title: name.to_string(),
                    x_label: "t [s]".into(),
                    y_label: if pressure { "p [Pa]" } else { "h [m]" }.into(),
                    log_x: false,
                    log_y: false,
                },
                vec![
                    Series {
                        label: "sphlab".into(),
                        points: sim.clone(),
                        mark: Mark::Line,
                        colour: 0,
                    },
                    Series {
                        label: "measured".into(),
                        points: measured.clone(),
                        mark: Mark::Dashed,
                        colour: 1,
                    },
                ],
            )
        })
        .collect();
    stacked_charts(path, &charts).map_err(|e| FileError {
        path: path.to_owned(),
        why: e.to_string(),
    })
}

/// `spheric2.md`.
pub fn markdown(r: &Spheric2Report, plot: Option<&str>) -> String {
    let mut md = format!(
        "# SPHERIC Test 2: 3-D dam break hitting a box\n\n`{}`: {} particles across the \
         0.55 m column (dx = {:.4} m), {} fluid + {} boundary particles, {} steps to \
         t = {} s, {:.0} s on {} threads.\n\n\
         | probe | mean abs error | measured peak | simulated peak | peak time error [s] |\n\
         |---|---|---|---|---|\n",
        r.preset,
        r.particles_per_depth,
        r.dx,
        r.particles.0,
        r.particles.1,
        r.steps,
        r.span,
        r.wall_seconds,
        r.threads
    );
    for row in &r.rows {
        let unit = if row.probe.starts_with('P') {
            "Pa"
        } else {
            "m"
        };
        md += &format!(
            "| {} | {:.4} {unit} | {:.4} | {:.4} | {:+.4} |\n",
            row.probe,
            row.mean_abs_error,
            row.measured_peak,
            row.simulated_peak,
            row.peak_time_error_s
        );
    }
    md += "\nGoals: H2 and H4 mean absolute error <= 0.01 m; P1's peak within 15 % and its \
           time within 0.010 s.\n";
    if let Some(p) = plot {
        md += &format!("\n![probes against the measurements]({p})\n");
    }
    md
}
