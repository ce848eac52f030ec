//! The `sphlab` command: runs a case file, or with no arguments the paper's wet-bed
//! dam break into `output/`.

use clap::{Parser, Subcommand};
use sphlab::case::{parse_set, Case, CaseError};
use sphlab::run::{run_case, RunError, RunOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Weakly-compressible SPH for free-surface flows.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a case file (see cases/ for examples).
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "output")]
        out: PathBuf,
        /// Override a key of the case file, e.g. `--set time.end=0.1`; repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads (0 = all cores); overrides the case's `threads`.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Print the built-in dam-break case file (the default job) to stdout.
    DefaultCase,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => {
            eprintln!("sphlab: no case given, running the paper's wet-bed dam break (cases/dam_break_wet_bed.toml) into output/");
            launch(Ok(Case::default_dam_break()), RunOptions::new("output"))
        }
        Some(Command::DefaultCase) => {
            print!("{}", sphlab::case::DAM_BREAK_WET_BED);
            Ok(())
        }
        Some(Command::Run {
            case,
            out,
            set,
            threads,
            quiet,
        }) => {
            let overrides: Result<Vec<_>, CaseError> = set.iter().map(|s| parse_set(s)).collect();
            let parsed = overrides.and_then(|o| Case::from_file_with_overrides(&case, &o));
            let mut opts = RunOptions::new(out);
            opts.threads = threads;
            opts.progress = !quiet;
            launch(parsed, opts)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sphlab: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn launch(case: Result<Case, CaseError>, opts: RunOptions) -> Result<(), RunError> {
    let case = case?;
    eprintln!(
        "sphlab: case `{}`: {}-D, {}, {} kernel, {} walls, {} viscosity, {} Tait stiffness, dx = {:.5} m, to t = {} s -> {}",
        case.name,
        case.dimension,
        case.precision.as_str(),
        case.kernel.as_str(),
        case.boundary.as_str(),
        case.viscosity.as_str(),
        case.stiffness_form(),
        case.spacing(),
        case.time.end,
        opts.out_dir.display()
    );
    let s = run_case(&case, &opts)?;
    eprintln!(
        "sphlab: done: {} fluid + {} boundary particles, {} steps to t = {:.4} s in {:.1} s ({:.2} M particle-steps/s, {:.1} M interactions/s, {} threads), {} leaked; output in {}",
        s.fluid_particles,
        s.boundary_particles,
        s.steps,
        s.end_time,
        s.wall_seconds,
        s.particle_steps_per_second / 1e6,
        s.pair_interactions_per_second / 1e6,
        s.threads,
        s.leaked_particles,
        opts.out_dir.display()
    );
    Ok(())
}
