//! The energy budget of the wet-bed dam break (SPEC §9, the paper's Table 4).
//!
//! The shipped dam-break case in the paper's 1.0 m tank (`geometry.tank_length = 1.0`,
//! which gives 3 656 / 8 410 / 15 346 fluid particles at the `coarse` / `medium` /
//! `fine` presets against the paper's 3 672 / 8 366 / 15 276) is stepped to the
//! paper's times and the deviation of the budget's total
//! ([`sphlab::energy::EnergyBudget::total`]: kinetic + potential + thermal +
//! Lennard-Jones − wall work) from its initial value is set beside Table 4. A Δt
//! refinement at the coarse resolution (CFL 0.5, 0.25, 0.2, 0.177, 0.125) shows how
//! the deviation scales with the step.

use crate::order::{fit_order, OrderFit};
use serde::Serialize;
use sphlab::case::{Case, CaseError};
use sphlab::energy::EnergyBudget;
use sphlab::output::chart::{stacked_charts, Chart, Mark, Series};
use sphlab::output::OutputError;
use sphlab::run::{drive, RunError, Sampler, View};

/// The paper's output times \[s\] (Table 4).
pub const TABLE_TIMES: [f64; 6] = [0.156, 0.281, 0.343, 0.406, 0.468, 0.531];

/// The paper's Table 4: fluid particles and the deviation of total energy from its
/// initial value \[%\] at [`TABLE_TIMES`].
pub const PAPER_TABLE_4: [(usize, [f64; 6]); 3] = [
    (3672, [0.08, 0.65, 0.97, 1.35, 1.6, 1.95]),
    (8366, [0.04, 0.48, 0.62, 0.84, 0.92, 1.02]),
    (15276, [0.025, 0.3, 0.34, 0.43, 0.49, 0.58]),
];

/// The resolution presets in the order of [`PAPER_TABLE_4`].
pub const PRESETS: [&str; 3] = ["coarse", "medium", "fine"];

/// The CFL numbers of the Δt refinement: the 0.5, 0.25, 0.125, the shipped
/// case's 0.2, and 0.125 √2, so that the stable range (with the surface treatment on,
/// 0.5 and 0.25 are not, see [`STABLE_DEVIATION_PERCENT`]) has three points to fit.
pub const REFINEMENT_CFL: [f64; 5] = [0.5, 0.25, 0.2, 0.176_776_695_296_636_9, 0.125];

/// A refinement run whose `|deviation|` ever exceeds this \[%\] counts as unstable
/// and is left out of the stable fit: time-stepping error that grows without bound,
/// not the Δt^p error the fit measures.
pub const STABLE_DEVIATION_PERCENT: f64 = 1.0;

/// The shipped wet-bed dam break in the paper's 1.0 m tank at `preset`, without
/// output, with further `--set`-style overrides (applied last).
///
/// # Errors
/// [`CaseError`] for an invalid preset or override.
pub fn case(preset: &str, overrides: &[(&str, &str)]) -> Result<Case, CaseError> {
    crate::shipped_dam_break(
        &[
            ("geometry.tank_length", "1.0".to_owned()),
            ("resolution.preset", format!("\"{preset}\"")),
            ("time.end", TABLE_TIMES[5].to_string()),
        ],
        overrides,
    )
}

/// The budget at one instant.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Sample {
    /// Simulated time \[s\].
    pub time: f64,
    /// The budget's terms \[J/m\].
    pub energy: EnergyBudget,
    /// `energy.total()` \[J/m\].
    pub total: f64,
    /// Deviation of the total from its initial value \[%\].
    pub deviation_percent: f64,
    /// The bore front (`summary.json`'s `front_x`) \[m\].
    pub front_x: f64,
}

/// One run of the dam break, sampled in time.
#[derive(Clone, Debug, Serialize)]
pub struct Trace {
    /// "f32" or "f64".
    pub precision: String,
    /// Resolution preset.
    pub preset: String,
    /// Artificial viscosity α.
    pub alpha: f64,
    /// Courant number.
    pub cfl: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Initial particle spacing \[m\].
    pub spacing: f64,
    /// Steps taken.
    pub steps: u64,
    /// Solver wall time \[s\].
    pub solver_seconds: f64,
    /// (particle, neighbour) entries evaluated.
    pub pair_interactions: u64,
    /// `pair_interactions / solver_seconds`.
    pub pair_interactions_per_second: f64,
    /// Total fluid mass at t = 0 and at the end \[kg/m\]; equal bit for bit.
    pub mass_initial: f64,
    /// Total fluid mass at the end \[kg/m\].
    pub mass_final: f64,
    /// Fluid particles that left the tank.
    pub leaked_particles: usize,
    /// The budget at t = 0, every `sample_every` seconds and at [`TABLE_TIMES`].
    pub samples: Vec<Sample>,
}

impl Trace {
    /// The sample at time `t` (within 1e-9 s), if there is one.
    pub fn at(&self, t: f64) -> Option<&Sample> {
        self.samples.iter().find(|s| (s.time - t).abs() < 1e-9)
    }

    /// The largest `|deviation|` over the samples \[%\].
    pub fn max_abs_deviation(&self) -> f64 {
        self.samples
            .iter()
            .map(|s| s.deviation_percent.abs())
            .fold(0.0, f64::max)
    }
}

/// Runs `case` to its end time on `threads` worker threads (0: all cores), sampling
/// the budget every `sample_every` seconds and at [`TABLE_TIMES`].
///
/// # Errors
/// [`RunError`] when the case cannot be run or the run diverges.
pub fn trace(case: &Case, sample_every: f64, threads: usize) -> Result<Trace, RunError> {
    let mut sim = sphlab::simulation::build(case, threads)?;
    let end = case.time.end;
    let mut times: Vec<f64> = TABLE_TIMES.iter().copied().filter(|&t| t <= end).collect();
    let n = (end / sample_every).floor() as usize;
    times.extend((1..=n).map(|k| k as f64 * sample_every));
    times.push(end);
    times.sort_by(f64::total_cmp);
    times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let initial = sim.energy();
    let mass_initial = sim.fluid_mass();
    let sample = |view: &View<'_>| {
        let d = view.diagnostics();
        Sample {
            time: view.time(),
            energy: d.energy,
            total: d.energy.total(),
            deviation_percent: d.energy.deviation_percent(&initial),
            front_x: d.front_x,
        }
    };
    let mut samples = vec![sample(&View::new(&*sim))];
    let mut sampler = Sampler::at(times, |view: &View<'_>| {
        samples.push(sample(view));
        Ok(())
    });
    let outcome = drive(&mut *sim, end, &mut [&mut sampler])?.completed()?;
    let counters = sim.counters();
    let solver_seconds = outcome.solver_seconds;
    Ok(Trace {
        precision: sim.facts().precision.into(),
        preset: case.resolution.preset.as_str().into(),
        alpha: case.artificial_viscosity.alpha,
        cfl: case.time.cfl,
        fluid_particles: sim.facts().fluid_particles,
        spacing: case.spacing(),
        steps: counters.steps,
        solver_seconds,
        pair_interactions: counters.pair_interactions,
        pair_interactions_per_second: counters.pair_interactions as f64 / solver_seconds.max(1e-9),
        mass_initial,
        mass_final: sim.fluid_mass(),
        leaked_particles: sim.leaked_particles(),
        samples,
    })
}

/// One cell of the Table 4 comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Resolution preset.
    pub preset: String,
    /// Artificial viscosity α of the run.
    pub alpha: f64,
    /// Fluid particles in our run.
    pub fluid_particles: usize,
    /// Fluid particles in the paper's run of the same resolution.
    pub paper_fluid_particles: usize,
    /// Time \[s\].
    pub time: f64,
    /// Our deviation of total energy from its initial value \[%\] (signed).
    pub deviation_percent: f64,
    /// The paper's deviation \[%\].
    pub paper_percent: f64,
}

/// One CFL number of the Δt refinement.
#[derive(Clone, Debug, Serialize)]
pub struct RefinementRun {
    /// Courant number.
    pub cfl: f64,
    /// Steps to the end time.
    pub steps: u64,
    /// Deviation at [`TABLE_TIMES`] \[%\] (signed).
    pub deviation_percent: Vec<f64>,
    /// Largest `|deviation|` over the run's samples \[%\].
    pub max_abs_deviation_percent: f64,
    /// Whether that stays below [`STABLE_DEVIATION_PERCENT`].
    pub stable: bool,
}

/// The Δt refinement at one resolution.
#[derive(Clone, Debug, Serialize)]
pub struct DtRefinement {
    /// Resolution preset.
    pub preset: String,
    /// Precision of the runs.
    pub precision: String,
    /// The times of `deviation_percent` \[s\].
    pub times: Vec<f64>,
    /// One entry per CFL number, largest first.
    pub runs: Vec<RefinementRun>,
    /// `|deviation| ≈ C · CFL^p` fitted to the largest deviation over each stable run.
    pub order_of_max: Option<OrderFit>,
    /// The same fit at each of `times`, stable runs only.
    pub order_at_times: Vec<Option<OrderFit>>,
}

/// What `verify energy` reports.
#[derive(Clone, Debug, Serialize)]
pub struct EnergyReport {
    /// Artificial viscosity α of the Table 4 runs (the shipped case's 0.1).
    pub alpha: f64,
    /// Courant number of the Table 4 runs.
    pub cfl: f64,
    /// The cases' choices, for the record.
    pub setup: String,
    /// Our deviation beside the paper's, per resolution and time.
    pub rows: Vec<Row>,
    /// The same at the paper's α = 1 (coarse only).
    pub rows_alpha_one: Vec<Row>,
    /// The Δt refinement at the coarse resolution.
    pub dt_refinement: DtRefinement,
    /// Every run, with its samples (the plot's data).
    pub traces: Vec<Trace>,
}

fn table_rows(trace: &Trace, paper: (usize, [f64; 6])) -> Vec<Row> {
    TABLE_TIMES
        .iter()
        .zip(paper.1)
        .filter_map(|(&t, paper_percent)| {
            trace.at(t).map(|s| Row {
                preset: trace.preset.clone(),
                alpha: trace.alpha,
                fluid_particles: trace.fluid_particles,
                paper_fluid_particles: paper.0,
                time: t,
                deviation_percent: s.deviation_percent,
                paper_percent,
            })
        })
        .collect()
}

/// The Δt refinement of one case over [`REFINEMENT_CFL`].
///
/// # Errors
/// [`RunError`] when a run fails.
pub fn dt_refinement(
    preset: &str,
    overrides: &[(&str, &str)],
    sample_every: f64,
    threads: usize,
    mut progress: impl FnMut(&str),
) -> Result<(DtRefinement, Vec<Trace>), RunError> {
    let mut traces = Vec::new();
    for cfl in REFINEMENT_CFL {
        let cfl_text = cfl.to_string();
        let mut all = overrides.to_vec();
        all.push(("time.cfl", &cfl_text));
        let case = case(preset, &all)?;
        progress(&format!("{preset} {} CFL {cfl}", case.precision));
        traces.push(trace(&case, sample_every, threads)?);
    }
    Ok((refinement_of(&traces), traces))
}

/// Fits the refinement of traces that differ only in their CFL number.
pub fn refinement_of(traces: &[Trace]) -> DtRefinement {
    let end = traces
        .iter()
        .map(|t| t.samples.last().map_or(0.0, |s| s.time))
        .fold(f64::INFINITY, f64::min);
    let times: Vec<f64> = TABLE_TIMES
        .iter()
        .copied()
        .filter(|&t| t <= end + 1e-9)
        .collect();
    let runs: Vec<RefinementRun> = traces
        .iter()
        .map(|tr| RefinementRun {
            cfl: tr.cfl,
            steps: tr.steps,
            deviation_percent: times
                .iter()
                .map(|&t| tr.at(t).map_or(f64::NAN, |s| s.deviation_percent))
                .collect(),
            max_abs_deviation_percent: tr.max_abs_deviation(),
            stable: tr.max_abs_deviation() < STABLE_DEVIATION_PERCENT,
        })
        .collect();
    let stable: Vec<&RefinementRun> = runs.iter().filter(|r| r.stable).collect();
    let order_of_max = fit_order(
        &stable
            .iter()
            .map(|r| (r.cfl, r.max_abs_deviation_percent))
            .collect::<Vec<_>>(),
    );
    let order_at_times = (0..times.len())
        .map(|k| {
            fit_order(
                &stable
                    .iter()
                    .map(|r| (r.cfl, r.deviation_percent[k].abs()))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    DtRefinement {
        preset: traces.first().map_or(String::new(), |t| t.preset.clone()),
        precision: traces
            .first()
            .map_or(String::new(), |t| t.precision.clone()),
        times,
        runs,
        order_of_max,
        order_at_times,
    }
}

/// The whole study: Table 4 at every preset (`full`) or the coarse one only, the
/// coarse run at α = 1, and the Δt refinement at coarse. `progress` is told what
/// runs next.
///
/// # Errors
/// [`RunError`] when a run fails.
pub fn study(
    full: bool,
    threads: usize,
    mut progress: impl FnMut(&str),
) -> Result<EnergyReport, RunError> {
    let sample_every = 0.005;
    let presets: &[&str] = if full { &PRESETS } else { &PRESETS[..1] };
    let mut rows = Vec::new();
    let mut traces = Vec::new();
    let base = case("coarse", &[])?;
    // The Δt refinement's run at the case's CFL (0.2) is the coarse Table 4 run.
    let (dt_refinement, refinement_traces) =
        dt_refinement("coarse", &[], sample_every, threads, &mut progress)?;
    for (k, preset) in presets.iter().enumerate() {
        let trace = match refinement_traces
            .iter()
            .find(|t| t.preset == *preset && (t.cfl - base.time.cfl).abs() < 1e-12)
        {
            Some(t) => t.clone(),
            None => {
                progress(&format!("{preset} CFL {}", base.time.cfl));
                trace(&case(preset, &[])?, sample_every, threads)?
            }
        };
        rows.extend(table_rows(&trace, PAPER_TABLE_4[k]));
        if trace.preset != "coarse" {
            traces.push(trace);
        }
    }
    progress("coarse, alpha = 1");
    let alpha_one = trace(
        &case("coarse", &[("artificial_viscosity.alpha", "1.0")])?,
        sample_every,
        threads,
    )?;
    let rows_alpha_one = table_rows(&alpha_one, PAPER_TABLE_4[0]);
    let mut all = refinement_traces;
    all.extend(traces);
    all.push(alpha_one);
    Ok(EnergyReport {
        alpha: base.artificial_viscosity.alpha,
        cfl: base.time.cfl,
        setup: format!(
            "{} walls, {} kernel, {} viscosity, Tait stiffness {}, alpha = {}, beta = {}, \
             cfl = {}, tank {} m, {}",
            base.boundary,
            base.kernel,
            base.viscosity,
            base.eos.stiffness.as_str(),
            base.artificial_viscosity.alpha,
            base.artificial_viscosity.beta,
            base.time.cfl,
            base.geometry.tank_length(),
            base.precision
        ),
        rows,
        rows_alpha_one,
        dt_refinement,
        traces: all,
    })
}

fn fmt_order(fit: &Option<OrderFit>) -> String {
    fit.map_or("–".into(), |f| {
        format!("{:.2} (R² {:.3})", f.order, f.r_squared)
    })
}

/// The Markdown report.
pub fn markdown(r: &EnergyReport, plot: Option<&str>) -> String {
    let mut md = format!(
        "# Energy budget of the wet-bed dam break (Table 4)\n\n\
         Setup: {}.\n\n\
         Total energy = kinetic + potential (m g y) + thermal (eqs. 28–29, pairwise \
         consistent, with the artificial-viscosity heating) + Lennard-Jones − work done \
         on the fluid by the walls (the lifted gate, and the wall particles' half of \
         each fluid–wall pair's heating). Deviation = 100 (E(t) − E(0)) / E(0), signed.\n\n\
         ## Table 4: ours beside the paper's (alpha = {})\n\n\
         | resolution | fluid particles (paper) |",
        r.setup, r.alpha
    );
    for t in TABLE_TIMES {
        md += &format!(" {t} s |");
    }
    md += "\n|---|---|";
    md += &"---|".repeat(TABLE_TIMES.len());
    md += "\n";
    let table = |md: &mut String, rows: &[Row]| {
        let mut presets: Vec<&str> = rows.iter().map(|r| r.preset.as_str()).collect();
        presets.dedup();
        for preset in presets {
            let of: Vec<&Row> = rows.iter().filter(|r| r.preset == preset).collect();
            let Some(first) = of.first() else { continue };
            *md += &format!(
                "| {preset} (alpha {}) | {} ({}) |",
                first.alpha, first.fluid_particles, first.paper_fluid_particles
            );
            for t in TABLE_TIMES {
                match of.iter().find(|r| (r.time - t).abs() < 1e-9) {
                    Some(r) => {
                        *md += &format!(" {:+.4} ({}) |", r.deviation_percent, r.paper_percent)
                    }
                    None => *md += " – |",
                }
            }
            *md += "\n";
        }
    };
    table(&mut md, &r.rows);
    table(&mut md, &r.rows_alpha_one);
    md += "\nEach cell: our deviation [%] (the paper's).\n\n";
    let d = &r.dt_refinement;
    md += &format!(
        "## Δt refinement ({} resolution, {})\n\n| CFL | steps | max abs deviation [%] |",
        d.preset, d.precision
    );
    for t in &d.times {
        md += &format!(" {t} s |");
    }
    md += "\n|---|---|---|";
    md += &"---|".repeat(d.times.len());
    md += "\n";
    for run in &d.runs {
        md += &format!(
            "| {:.4}{} | {} | {:.5} |",
            run.cfl,
            if run.stable { "" } else { " (unstable)" },
            run.steps,
            run.max_abs_deviation_percent
        );
        for v in &run.deviation_percent {
            md += &format!(" {v:+.5} |");
        }
        md += "\n";
    }
    md += &format!("| observed order | | {} |", fmt_order(&d.order_of_max));
    for fit in &d.order_at_times {
        md += &format!(" {} |", fmt_order(fit));
    }
    md += &format!(
        "\n\nOrder: least-squares slope of log |deviation| against log CFL (Δt ∝ CFL), over \
         the stable runs (|deviation| below {STABLE_DEVIATION_PERCENT} % throughout).\n\n"
    );
    md += "## Runs\n\n| precision | resolution | alpha | CFL | fluid particles | steps | solver s | mass conserved | leaked |\n|---|---|---|---|---|---|---|---|---|\n";
    for t in &r.traces {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} | {} | {} |\n",
            t.precision,
            t.preset,
            t.alpha,
            t.cfl,
            t.fluid_particles,
            t.steps,
            t.solver_seconds,
            if t.mass_final.to_bits() == t.mass_initial.to_bits() {
                "exactly"
            } else {
                "NO"
            },
            t.leaked_particles
        );
    }
    if let Some(p) = plot {
        md += &format!("\n![energy terms and deviation]({p})\n");
    }
    md
}

fn label(t: &Trace) -> String {
    format!(
        "{} {} ({} particles), alpha {}, CFL {}",
        t.preset, t.precision, t.fluid_particles, t.alpha, t.cfl
    )
}

/// A chart of `t [s]` against `y_label`, linear axes.
fn time_chart(title: String, y_label: &str) -> Chart {
    Chart {
        title,
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        log_x: false,
        log_y: false,
    }
}

/// A line through `points`, in palette colour `colour`.
fn line(label: String, points: Vec<(f64, f64)>, colour: usize) -> Series {
    Series {
        label,
        points,
        mark: Mark::Line,
        colour,
    }
}

/// One term of the budget.
type Term = fn(&EnergyBudget) -> f64;

/// Each budget term's change since t = 0 for one trace.
fn terms_chart(t: &Trace) -> (Chart, Vec<Series>) {
    let e0 = t.samples.first().map(|s| s.energy).unwrap_or_default();
    let terms: [(&str, Term); 6] = [
        ("kinetic", |e| e.kinetic),
        ("potential (m g y)", |e| e.potential),
        ("thermal", |e| e.thermal),
        ("Lennard-Jones", |e| e.lennard_jones),
        ("wall work on the fluid", |e| e.wall_work),
        (
            "total (kinetic + potential + thermal + LJ - wall work)",
            |e| e.total(),
        ),
    ];
    let series = terms
        .iter()
        .enumerate()
        .map(|(k, (name, f))| {
            let points = t
                .samples
                .iter()
                .map(|s| (s.time, f(&s.energy) - f(&e0)))
                .collect();
            line((*name).into(), points, k)
        })
        .collect();
    (
        time_chart(
            format!("Budget terms, change since t = 0: {}", label(t)),
            "energy change [J/m]",
        ),
        series,
    )
}

/// Draws the study's plot: the budget terms of the coarse run (and of the finest
/// one, if there is another) and the deviation of every run against time.
///
/// # Errors
/// [`OutputError::Plot`] when drawing fails.
pub fn plot(r: &EnergyReport, path: &std::path::Path) -> Result<(), OutputError> {
    let mut charts = Vec::new();
    let is_base = |t: &&Trace| (t.cfl - r.cfl).abs() < 1e-12 && (t.alpha - r.alpha).abs() < 1e-12;
    let base: Vec<&Trace> = r.traces.iter().filter(is_base).collect();
    if let Some(t) = base.first() {
        charts.push(terms_chart(t));
    }
    if base.len() > 1 {
        if let Some(t) = base.last() {
            charts.push(terms_chart(t));
        }
    }
    let deviation = |(k, t): (usize, &Trace)| {
        let points = t
            .samples
            .iter()
            .map(|s| (s.time, s.deviation_percent))
            .collect();
        line(label(t), points, k)
    };
    // Unstable runs get their own chart, so they do not flatten the others to zero.
    let (stable, unstable): (Vec<&Trace>, Vec<&Trace>) = r
        .traces
        .iter()
        .partition(|t| t.max_abs_deviation() < STABLE_DEVIATION_PERCENT);
    for (runs, title) in [
        (stable, "Deviation of total energy from its initial value"),
        (unstable, "Deviation of total energy: unstable runs"),
    ] {
        if !runs.is_empty() {
            charts.push((
                time_chart(title.into(), "deviation [%]"),
                runs.into_iter().enumerate().map(deviation).collect(),
            ));
        }
    }
    stacked_charts(path, &charts)
}
