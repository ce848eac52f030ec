//! The `verify` command: runs verification studies and writes their reports
//! (`DIR/NAME.json`, `DIR/NAME.md`).

use clap::{Parser, Subcommand};
use sphlab_verification::{hydrostatic, perf, report};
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
    /// Throughput: the dam break at each preset in f32/f64 on 1 and 2 threads, time
    /// per phase, memory, and cost per step on periodic lattices of 1e4-1e6 particles.
    Perf {
        /// Output folder for perf.json and perf.md.
        #[arg(long, default_value = "verification-output")]
        out: PathBuf,
        /// Simulated end time of the dam-break runs [s].
        #[arg(long, default_value_t = 0.1)]
        end: f64,
        /// Coarse preset and small lattices only (seconds instead of minutes).
        #[arg(long)]
        quick: bool,
    },
}

fn main() -> ExitCode {
    match Cli::parse().study {
        Study::Perf { out, end, quick } => perf_report(&out, end, quick),
        Study::Hydrostatic { out } => {
            let mut rows = Vec::new();
            for dimension in [2, 3] {
                for precision in ["f32", "f64"] {
                    eprintln!("verify: hydrostatic {dimension}-D {precision} ...");
                    let result = hydrostatic::case(dimension, precision, &[])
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
