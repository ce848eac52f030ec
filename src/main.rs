//! The `sphlab` command: runs a case file, or with no arguments the paper's wet-bed
//! dam break into `output/`.

use clap::{Parser, Subcommand};
use sphlab::case::{parse_set, Case, CaseError};
use sphlab::run::{resume_case, run_case, RunError, RunOptions, RunSummary};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

/// Weakly-compressible SPH for free-surface flows.
///
/// With no command, runs the paper's wet-bed dam break (cases/dam_break_wet_bed.toml,
/// 0.6 s of simulated time) into ./output.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Replace an earlier run's output in the output folder (removes only the files
    /// its manifest.txt lists) instead of refusing.
    #[arg(long, global = true)]
    force: bool,
    /// The most memory a run may need, e.g. `64G` (its estimate is checked before
    /// anything is allocated); default: what the machine has available.
    #[arg(long, global = true, value_name = "SIZE", value_parser = parse_size)]
    max_memory: Option<f64>,
}

fn parse_size(text: &str) -> Result<f64, String> {
    sphlab::run::resources::parse_bytes(text)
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
        /// Stop at this simulated time [s] with a checkpoint, to go on later with
        /// `sphlab resume` (the steps are those of the whole run).
        #[arg(long, value_name = "T")]
        stop_at: Option<f64>,
    },
    /// Carry on a stopped, interrupted or finished run from the checkpoint in its
    /// output folder; the output is that of the run that was not stopped.
    Resume {
        /// The run's output folder.
        #[arg(default_value = "output")]
        dir: PathBuf,
        /// A later end time, `--set time.end=T` (the one key a resumed run may
        /// change).
        #[arg(long = "set", value_name = "time.end=T")]
        set: Vec<String>,
        /// Worker threads (0 = all cores); the results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Stop again at this simulated time [s], with a checkpoint.
        #[arg(long, value_name = "T")]
        stop_at: Option<f64>,
    },
    /// Print the built-in dam-break case file (the default job) to stdout.
    DefaultCase,
}

/// Ctrl-C (SIGINT) or SIGTERM: the run stops after the step in progress and writes
/// its state and summary; a second Ctrl-C ends the process at once.
fn interrupt_flag() -> Option<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicUsize::new(0));
    let pressed = Arc::new(AtomicBool::new(false));
    let registered = signal_hook::flag::register_conditional_shutdown(SIGINT, 130, pressed.clone())
        .and_then(|_| signal_hook::flag::register(SIGINT, pressed))
        .and_then(|_| signal_hook::flag::register_usize(SIGINT, flag.clone(), SIGINT as usize))
        .and_then(|_| signal_hook::flag::register_usize(SIGTERM, flag.clone(), SIGTERM as usize));
    match registered {
        Ok(_) => Some(flag),
        Err(e) => {
            eprintln!(
                "sphlab: warning: cannot catch Ctrl-C ({e}); an interrupted run writes nothing"
            );
            None
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let interrupt = interrupt_flag();
    let result = match cli.command {
        None => {
            eprintln!("sphlab: no case given, running the paper's wet-bed dam break (cases/dam_break_wet_bed.toml) into output/");
            let mut opts = RunOptions::new("output");
            opts.force = cli.force;
            opts.max_memory = cli.max_memory;
            opts.interrupt = interrupt;
            launch(Ok(Case::default_dam_break()), opts)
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
            stop_at,
        }) => {
            let overrides: Result<Vec<_>, CaseError> = set.iter().map(|s| parse_set(s)).collect();
            let parsed = overrides.and_then(|o| Case::from_file_with_overrides(&case, &o));
            let mut opts = RunOptions::new(out);
            opts.threads = threads;
            opts.progress = !quiet;
            opts.force = cli.force;
            opts.max_memory = cli.max_memory;
            opts.interrupt = interrupt;
            opts.stop_at = stop_at;
            launch(parsed, opts)
        }
        Some(Command::Resume {
            dir,
            set,
            threads,
            quiet,
            stop_at,
        }) => {
            let mut opts = RunOptions::new(dir);
            opts.threads = threads;
            opts.progress = !quiet;
            opts.max_memory = cli.max_memory;
            opts.interrupt = interrupt;
            opts.stop_at = stop_at;
            set.iter()
                .map(|s| parse_set(s))
                .collect::<Result<Vec<_>, CaseError>>()
                .map_err(RunError::from)
                .and_then(|overrides| {
                    eprintln!(
                        "sphlab: resuming the run in {} from its checkpoint",
                        opts.out_dir.display()
                    );
                    resume_case(&opts, &overrides)
                })
                .map(|s| report(&s, &opts))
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
        "sphlab: case `{}`: {}-D, {}, {} kernel, {} walls, {} viscosity, {} Tait stiffness, dx = {} m, to t = {} s -> {}",
        case.name,
        case.dimension,
        case.precision.as_str(),
        case.kernel.as_str(),
        case.boundary.as_str(),
        case.viscosity.as_str(),
        case.stiffness_form(),
        short(case.spacing()),
        case.time.end,
        opts.out_dir.display()
    );
    let s = run_case(&case, &opts)?;
    report(&s, &opts);
    Ok(())
}

/// The closing line of a run.
fn report(s: &RunSummary, opts: &RunOptions) {
    if s.status == "stopped" {
        eprintln!(
            "sphlab: stopped at t = {:.4} s as asked; carry on with `sphlab resume {}`",
            s.end_time,
            opts.out_dir.display()
        );
    }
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
}

/// `x` with four significant digits, in exponent form when small or large.
fn short(x: f64) -> String {
    if (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.5}")
    } else {
        format!("{x:.3e}")
    }
}
