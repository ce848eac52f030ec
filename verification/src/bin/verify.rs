//! The `verify` command: runs verification studies and writes their reports
//! (`DIR/NAME.json`, `DIR/NAME.md`).

use clap::{Parser, Subcommand};
use sphlab_verification::{
    channel, dam_break, energy, film, hydrostatic, lobovsky, models, perf, precision, report,
    spheric2,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// Verification studies for sphlab.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    study: Study,
}

#[derive(Subcommand, Debug)]
enum Study {
    /// Water at rest in a tank, 2-D and 3-D, f32 and f64: pressure at mid-depth
    /// against rho0 g (H - y), mean speed against sqrt(g H).
    Hydrostatic {
        /// Output folder for hydrostatic.json and hydrostatic.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
    },
    /// Film flow down an inclined plane: the paper's convergence study (Tables 1-2),
    /// three rows x 100-900 particles (100-4900 with --full), errors at t = 4 s
    /// against the analytic profile, observed orders, plots.
    Film {
        /// Run the paper's full range, 100-4900 particles (about 25 min on 2 cores).
        #[arg(long)]
        full: bool,
        /// Output folder for film.json, film.md and the PNG plots.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Extra case overrides KEY=VALUE applied to every run, e.g. viscosity=tensor.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Start-up of plane Poiseuille and Couette flow at 10, 20, 30 particles across,
    /// errors against the analytic series at t = 0.0225 ... 1 s.
    Channel {
        /// Output folder for channel.json and channel.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// The wet-bed dam break's energy budget beside the paper's Table 4, a plot of
    /// each term, and a Δt refinement (CFL 0.5, 0.25, 0.125) at coarse.
    Energy {
        /// All three resolutions (coarse, medium, fine); without it, coarse only.
        #[arg(long)]
        full: bool,
        /// Output folder for energy.json, energy.md and energy.png.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
    },
    /// The wet-bed dam break against the measured profiles of Janosi et al. (0.038 m
    /// layer) and against Stoker's bore (the paper's 0.018 m layer), at the coarse,
    /// medium and fine presets, with pictures (Figs. 13-18), trapped air, and the
    /// effect of each modelling choice (about 30 min on 2 cores).
    DamBreak {
        /// Folder of measured profiles `d38mm_t<time>s.csv` (default: the project's
        /// copy, verification/data/janosi_d38).
        #[arg(long)]
        experiment_dir: Option<PathBuf>,
        /// Output folder for dam_break.json, dam_break.md, pictures and runs/.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Presets to run, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "coarse,medium,fine")]
        presets: Vec<String>,
        /// Preset of the choices table ("none" leaves it out).
        #[arg(long, default_value = "medium")]
        choices: String,
        /// Worker threads (0 = all cores); each run takes one.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Extra case overrides KEY=VALUE applied to every run, e.g.
        /// artificial_viscosity.alpha=1.0.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// The dam break against a wall of Lobovsky et al. (2014), H = 300 mm, 2-D: the
    /// first impact's peaks on the far wall's sensors and the water levels H1-H4
    /// against the measurements (coarse: about 25 s on 2 cores).
    Lobovsky {
        /// Output folder for lobovsky.json, lobovsky.md, lobovsky.png and runs/.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Resolution preset: coarse | medium | fine.
        #[arg(long, default_value = "coarse")]
        preset: String,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Extra case overrides KEY=VALUE, e.g. boundary=dbc.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// SPHERIC Test 2 (Kleefsman et al. 2005), the 3-D dam break hitting a box: the
    /// pressures P1-P8 and water heights H1-H4 against the measurements over 0-2 s
    /// (coarse, 14 particles across the column: 1.5 min on 2 cores; medium 6 min).
    Spheric2 {
        /// Output folder for spheric2.json, spheric2.md, spheric2.png and runs/.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// coarse (14 particles across the 0.55 m column) | medium (20).
        #[arg(long, default_value = "coarse")]
        preset: String,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Extra case overrides KEY=VALUE, e.g. time.end=0.5.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// f32 against f64: the hydrostatic tank and the coarse dam break (energy
    /// deviation, front position, pair interactions per second).
    Precision {
        /// Output folder for precision.json and precision.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
    },
    /// The models beyond the paper (local acoustic step limit, density diffusion),
    /// each combination on the same problems beside the paper's: a 3-D tank's row
    /// mode, a 2-D tank's drift, Lobovsky's impact energy, the bore speed, the
    /// distance to the photographed surfaces, the film's error, the cost.
    Models {
        /// Shorter tanks, coarse dam breaks, the film at 900 only (about 6 min
        /// on 2 cores instead of about an hour).
        #[arg(long)]
        quick: bool,
        /// Output folder for models.json and models.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Worker threads (0 = all cores); each run takes one.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Throughput: the dam break at each preset in f32/f64 on 1 and 2 threads, time
    /// per phase, memory, and cost per step on periodic lattices of 1e4-1e6 particles.
    Perf {
        /// Output folder for perf.json and perf.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Simulated end time of the dam-break runs, in seconds.
        #[arg(long, default_value_t = 0.1)]
        end: f64,
        /// Coarse preset and small lattices only (seconds instead of minutes).
        #[arg(long)]
        quick: bool,
    },
}

fn progress(what: &str) {
    eprintln!("verify: {what} ...");
}

fn finish<R: serde::Serialize>(out: &std::path::Path, name: &str, rep: &R, md: &str) -> ExitCode {
    print!("{md}");
    match report::write_report(out, name, rep, md) {
        Ok((json, _)) => {
            eprintln!("verify: wrote {}", json.display());
            ExitCode::SUCCESS
        }
        Err(e) => fail(&e, 1),
    }
}

fn fail(e: &dyn std::fmt::Display, code: i32) -> ExitCode {
    eprintln!("verify: error: {e}");
    ExitCode::from(code.clamp(1, 255) as u8)
}

fn film_study(full: bool, out: &std::path::Path, threads: usize, set: &[String]) -> ExitCode {
    let extra: Result<Vec<_>, _> = set.iter().map(|s| sphlab::case::parse_set(s)).collect();
    let extra = match extra {
        Ok(e) => e,
        Err(e) => return fail(&e, e.exit_code()),
    };
    let counts: &[usize] = if full {
        &film::PARTICLE_COUNTS
    } else {
        &film::QUICK_COUNTS
    };
    let study = match film::study(&film::PAPER_ROWS, counts, &extra, threads) {
        Ok(s) => s,
        Err(e) => return fail(&e, e.exit_code()),
    };
    let profile_at = if full { 2500 } else { 900 };
    let plots = match film::plots(&study, &film::PAPER_ROWS, out, profile_at) {
        Ok(p) => p,
        Err(e) => return fail(&e, 1),
    };
    finish(out, "film", &study, &film::markdown(&study, &plots))
}

fn channel_study(out: &std::path::Path, threads: usize) -> ExitCode {
    match channel::study(&[], threads) {
        Ok(study) => finish(out, "channel", &study, &channel::markdown(&study)),
        Err(e) => failed(&e),
    }
}

fn failed(e: &sphlab::run::RunError) -> ExitCode {
    eprintln!("verify: error: {e}");
    ExitCode::from(e.exit_code() as u8)
}

fn energy_study(full: bool, out: &std::path::Path) -> ExitCode {
    let r = match energy::study(full, 0, progress) {
        Ok(r) => r,
        Err(e) => return failed(&e),
    };
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("verify: error: cannot create {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    let plot = match energy::plot(&r, &out.join("energy.png")) {
        Ok(()) => Some("energy.png"),
        Err(e) => {
            eprintln!("verify: warning: {e}");
            None
        }
    };
    finish(out, "energy", &r, &energy::markdown(&r, plot))
}

fn dam_break_study(plan: &dam_break::Plan, out: &std::path::Path) -> ExitCode {
    let r = match dam_break::study(plan, |line| eprintln!("verify: {line}")) {
        Ok(r) => r,
        Err(dam_break::DamBreakError::Run(e)) => return failed(&e),
        Err(e) => return fail(&e, 2),
    };
    let pictures = match dam_break::write_outputs(&r, out) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("verify: warning: pictures and surfaces not written: {e}");
            Vec::new()
        }
    };
    finish(out, "dam_break", &r, &dam_break::markdown(&r, &pictures))
}

fn lobovsky_study(out: &std::path::Path, preset: &str, threads: usize, set: &[String]) -> ExitCode {
    let mut sets = vec![("resolution.preset".to_owned(), preset.to_owned())];
    for s in set {
        match sphlab::case::parse_set(s) {
            Ok(kv) => sets.push(kv),
            Err(e) => return fail(&e, e.exit_code()),
        }
    }
    progress("lobovsky");
    let data = lobovsky::data_dir();
    let r = match lobovsky::study(&sets, threads, &data, out) {
        Ok(r) => r,
        Err(lobovsky::LobovskyError::Run(e)) => return failed(&e),
        Err(lobovsky::LobovskyError::Case(e)) => return fail(&e, e.exit_code()),
        Err(e) => return fail(&e, 1),
    };
    let plot = match lobovsky::plot(&r, &data, &out.join("lobovsky.png")) {
        Ok(()) => Some("lobovsky.png"),
        Err(e) => {
            eprintln!("verify: warning: {e}");
            None
        }
    };
    finish(out, "lobovsky", &r, &lobovsky::markdown(&r, plot))
}

fn spheric2_study(out: &std::path::Path, preset: &str, threads: usize, set: &[String]) -> ExitCode {
    let mut sets = Vec::new();
    for s in set {
        match sphlab::case::parse_set(s) {
            Ok(kv) => sets.push(kv),
            Err(e) => return fail(&e, e.exit_code()),
        }
    }
    progress("spheric2");
    let r = match spheric2::study(preset, &sets, threads, &spheric2::data_dir(), out) {
        Ok(r) => r,
        Err(spheric2::Spheric2Error::Run(e)) => return failed(&e),
        Err(spheric2::Spheric2Error::Case(e)) => return fail(&e, e.exit_code()),
        Err(e @ spheric2::Spheric2Error::Preset(_)) => return fail(&e, 2),
        Err(e) => return fail(&e, 1),
    };
    let plot = match spheric2::plot(&r, &out.join("spheric2.png")) {
        Ok(()) => Some("spheric2.png"),
        Err(e) => {
            eprintln!("verify: warning: {e}");
            None
        }
    };
    finish(out, "spheric2", &r, &spheric2::markdown(&r, plot))
}

fn precision_study(out: &std::path::Path) -> ExitCode {
    match precision::study(0, progress) {
        Ok(r) => finish(out, "precision", &r, &precision::markdown(&r)),
        Err(e) => failed(&e),
    }
}

fn main() -> ExitCode {
    match Cli::parse().study {
        Study::Film {
            full,
            out,
            threads,
            set,
        } => film_study(full, &out, threads, &set),
        Study::Channel { out, threads } => channel_study(&out, threads),
        Study::Energy { full, out } => energy_study(full, &out),
        Study::Precision { out } => precision_study(&out),
        Study::Spheric2 {
            out,
            preset,
            threads,
            set,
        } => spheric2_study(&out, &preset, threads, &set),
        Study::Lobovsky {
            out,
            preset,
            threads,
            set,
        } => lobovsky_study(&out, &preset, threads, &set),
        Study::DamBreak {
            experiment_dir,
            out,
            presets,
            choices,
            threads,
            set,
        } => {
            let extra: Result<Vec<_>, _> = set.iter().map(|s| sphlab::case::parse_set(s)).collect();
            let extra = match extra {
                Ok(e) => e,
                Err(e) => return fail(&e, e.exit_code()),
            };
            let plan = dam_break::Plan {
                presets,
                choices_preset: (choices != "none").then_some(choices),
                threads,
                extra,
                ..dam_break::Plan::full(
                    experiment_dir.unwrap_or_else(dam_break::default_experiment_dir),
                )
            };
            dam_break_study(&plan, &out)
        }
        Study::Perf { out, end, quick } => perf_report(&out, end, quick),
        Study::Models {
            quick,
            out,
            threads,
        } => {
            let r = models::study(quick, threads, |what| eprintln!("verify: {what}"));
            let code = finish(&out, "models", &r, &models::markdown(&r));
            if r.failures.is_empty() {
                code
            } else {
                ExitCode::FAILURE
            }
        }
        Study::Hydrostatic { out } => {
            let mut rows = Vec::new();
            // The shipped tanks (Morris walls), then the 2-D f64 tank with DBC and
            // with Adami walls.
            let plan = [
                (2, "f32", "morris"),
                (2, "f64", "morris"),
                (3, "f32", "morris"),
                (3, "f64", "morris"),
                (2, "f64", "dbc"),
                (2, "f64", "adami2012"),
            ];
            for (dimension, precision, walls) in plan {
                eprintln!("verify: hydrostatic {dimension}-D {precision} {walls} walls ...");
                let boundary = format!("\"{walls}\"");
                let result = hydrostatic::case(dimension, precision, &[("boundary", &boundary)])
                    .map_err(sphlab::run::RunError::from)
                    .and_then(|case| hydrostatic::settle(&case, 0));
                match result {
                    Ok(row) => rows.push(row),
                    Err(e) => {
                        eprintln!("verify: error: {e}");
                        return ExitCode::from(e.exit_code() as u8);
                    }
                }
            }
            let md = hydrostatic::markdown(&rows);
            print!("{md}");
            match report::write_report(&out, "hydrostatic", &rows, &md) {
                Ok((json, _)) => {
                    eprintln!("verify: wrote {}", json.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("verify: error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}

fn perf_report(out: &std::path::Path, end: f64, quick: bool) -> ExitCode {
    let scratch = out.join("perf-frames");
    let base = if quick {
        perf::PerfOptions::quick(scratch)
    } else {
        perf::PerfOptions::standard(scratch)
    };
    let opts = perf::PerfOptions {
        end_time: end,
        ..base
    };
    let report = match perf::run(&opts) {
        Ok(report) => report,
        Err(e) => {
            eprintln!("verify: error: {e}");
            return ExitCode::from(e.exit_code() as u8);
        }
    };
    let md = perf::markdown(&report);
    print!("{md}");
    match report::write_report(out, "perf", &report, &md) {
        Ok((json, _)) => {
            eprintln!("verify: wrote {}", json.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("verify: error: {e}");
            ExitCode::FAILURE
        }
    }
}
