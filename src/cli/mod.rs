//! The command line: clap commands, progress bars (indicatif, on stderr, hidden when stderr
//! is not a terminal), the run log, and exit codes. All numerical work lives in the
//! library; this module is glue.
//!
//! Exit codes (the contract in `exit`, documented in the README): 0 success; 1 a run-time
//! failure; 2 bad input; 3 finished, but some samples failed or nothing could be analysed;
//! 130 / 143 interrupted by SIGINT / SIGTERM.
//!
//! This file holds the clap definition and the dispatcher; each command lives in its own
//! file, the pieces they share in `common.rs`.

mod analyze;
mod calibrate;
mod common;
mod local;
mod merge;
mod progress;
mod report;
mod reproduce;
mod run;
mod salib;
mod sample;
mod signals;
mod timeline;
mod validate;

/// The exit-code contract, the same for every command (README, "Exit codes").
pub(crate) mod exit {
    /// Success.
    pub const OK: u8 = 0;
    /// A run-time failure: an I/O error, an output folder in use by another run,
    /// checkpoints that cannot be resumed or merged, a missing shard.
    pub const RUNTIME: u8 = 1;
    /// Bad input: a study file, a data file or a command-line argument that is missing,
    /// unreadable or invalid; nothing is written. (clap's usage errors are 2 too.)
    pub const INPUT: u8 = 2;
    /// Finished, but some samples failed (rows with a status and a reason), or `analyze`
    /// found no row it could analyse, or `calibrate`'s data (and priors) do not determine
    /// every fitted parameter.
    pub const FAILED_SAMPLES: u8 = 3;
    /// Interrupted by SIGINT (128 + 2) or SIGTERM (128 + 15).
    pub const SIGINT: u8 = 130;
    pub const SIGTERM: u8 = 143;
}

use clap::{CommandFactory, Parser, Subcommand};
use common::Fail;
use std::path::PathBuf;
use std::process::ExitCode;

/// `grouser --version`: the package version and the git commit it was built from
/// (`build.rs`; `unknown` when built without git and without `GROUSER_GIT_COMMIT`).
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("GROUSER_GIT_COMMIT"),
    ")"
);

#[derive(Parser)]
#[command(
    name = "grouser",
    version = VERSION,
    about = "Design studies of wheeled rovers on deformable soil: terramechanics models, local and global sensitivity, Parquet results"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a study: evaluate its design in parallel, checkpointing chunks, then write
    /// samples.parquet and the analyses the study asks for.
    Run {
        /// The study file (TOML), e.g. studies/reference.toml.
        study: PathBuf,
        #[command(flatten)]
        args: run::RunArgs,
    },
    /// Draw the figures of a run directory: RUN_DIR/report.html (self-contained) and the
    /// same figures as SVG files under RUN_DIR/figures/.
    Report {
        /// A run's output folder (the `output` of its study, or the run's --out).
        run_dir: PathBuf,
    },
    /// Check study files without running them.
    Validate {
        /// Study files to check (one or more), e.g. studies/*.toml.
        studies: Vec<PathBuf>,
    },
    /// Merge shard directories (or a folder holding shard-K-of-N folders) into OUT.
    Merge {
        /// The run's output folder, where the merged files are written.
        #[arg(long)]
        out: PathBuf,
        /// Shard folders (shard-K-of-N), or folders holding them (e.g. OUT/shards).
        dirs: Vec<PathBuf>,
    },
    /// Local sensitivity at the study's base point: ranked tables and local.parquet.
    Local {
        /// The study file (TOML); its [base] is the point of the derivatives.
        study: PathBuf,
        /// Output folder for local.parquet (default: the study's output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write a study's design (parameters per row, no model evaluation) for an external
    /// model to evaluate: Parquet, CSV or NumPy .npy, chosen by the file's extension.
    Sample {
        /// The study file (TOML) whose design is written.
        study: PathBuf,
        /// Output file: .parquet, .csv or .npy (default: OUT/design.parquet).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a study's analyses on outputs produced by an external model: Parquet or CSV (a
    /// `sample` column and one numeric column per output) or .npy (one column per output,
    /// in sample order), chosen by the file's extension.
    Analyze {
        /// The study file (TOML) whose analyses are run.
        study: PathBuf,
        /// The external model's outputs (.parquet, .csv or .npy), one row per design sample.
        #[arg(long)]
        outputs: PathBuf,
        /// The design rows the outputs belong to (.parquet, .csv or .npy): grouser's own,
        /// checked against the study, or another tool's (SALib's Saltelli layout).
        #[arg(long)]
        design: Option<PathBuf>,
        /// Output folder for the analysis tables (default: OUT/analyze-<outputs file stem>,
        /// OUT being the study's output); a run's own folder is refused.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Calibrate a wheel model's soil parameters against measured single-wheel data (the
    /// study's [calibration] section): Levenberg-Marquardt within bounds, standard errors,
    /// correlations, residuals, and validation on other trials.
    Calibrate {
        /// The study file (TOML) with a [calibration] section.
        study: PathBuf,
        /// Output folder for the calibration tables (default: the study's output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Reproduce the paper's Tables III-IV side by side (and optionally write the report).
    Reproduce {
        /// Write the Markdown report here (e.g. docs/paper-reproduction.md).
        #[arg(long)]
        write: Option<PathBuf>,
    },
    /// SALib interchange: import a SALib ProblemSpec as a study, or export a study's
    /// problem as one.
    Salib {
        #[command(subcommand)]
        action: SalibAction,
    },
    /// Print a shell completion script to stdout, e.g.
    /// `grouser completions bash > ~/.local/share/bash-completion/completions/grouser`.
    Completions {
        /// The shell to complete for.
        shell: clap_complete::Shell,
    },
    /// Print grouser's man page (roff) to stdout, e.g. `grouser man | man -l -`, or write
    /// one page per command into a folder.
    Man {
        /// Write grouser.1 and grouser-COMMAND.1 into this folder instead of printing.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum SalibAction {
    /// Write a study file for a SALib ProblemSpec (JSON: names, bounds, dists, groups,
    /// outputs): an external model with a saltelli design, whose rows are SALib's
    /// sampler's (`grouser analyze --design X.npy` reads them).
    Import {
        /// The ProblemSpec, saved from Python with json.dump(problem, f).
        problem: PathBuf,
        /// The study file to write (default: print it to stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Saltelli base rows N (SALib's N), 1 to 65536.
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(1..=65536))]
        n: u64,
        /// Without second-order indices (SALib's calc_second_order=False).
        #[arg(long)]
        first_order_only: bool,
        /// The study's seed (grouser's own design; a SALib design brings its rows).
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Write a study's problem as a SALib ProblemSpec (JSON; values in SI units).
    Export {
        /// The study file (TOML).
        study: PathBuf,
        /// The JSON file to write (default: print it to stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub(super) fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}` is not K/N: write e.g. --shard 0/4"))?;
    let k: u64 = k
        .parse()
        .map_err(|_| format!("shard index `{k}` is not a number"))?;
    let n: u64 = n
        .parse()
        .map_err(|_| format!("shard count `{n}` is not a number"))?;
    if n == 0 || k >= n {
        return Err(format!(
            "shard {k}/{n}: K must be in 0..N (0-based), e.g. 0/4 .. 3/4"
        ));
    }
    Ok((k, n))
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let requested = match &cli.command {
        Command::Run { args, .. } => args.threads.map(|t| t as usize),
        _ => None,
    };
    for (var, n) in grouser::runner::pool_env(requested) {
        // SAFETY: no other thread exists yet (signals::install starts the first one), so
        // nothing reads the environment while it changes.
        unsafe { std::env::set_var(var, n) };
    }
    signals::install();
    // A closed stdout (`grouser completions bash | head`, `grouser local … | head`) ends the
    // process quietly, as it does for any Unix filter, instead of a panic in `println!`
    // (exit 101). Results reach stdout only after every file is committed.
    // SAFETY: restoring the default disposition of one signal; no handler is replaced that
    // another part of the program relies on (signal-hook handles only SIGINT and SIGTERM).
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let r = match cli.command {
        Command::Run { study, args } => run::cmd_run(&study, args),
        Command::Report { run_dir } => report::cmd_report(&run_dir),
        Command::Validate { studies } => validate::cmd_validate(&studies),
        Command::Merge { out, dirs } => merge::cmd_merge(&out, &dirs),
        Command::Local { study, out } => local::cmd_local(&study, out),
        Command::Reproduce { write } => reproduce::cmd_reproduce(write),
        Command::Sample { study, out } => sample::cmd_sample(&study, out),
        Command::Calibrate { study, out } => calibrate::cmd_calibrate(&study, out),
        Command::Analyze {
            study,
            outputs,
            design,
            out,
        } => analyze::cmd_analyze(&study, &outputs, design, out),
        Command::Salib { action } => match action {
            SalibAction::Import {
                problem,
                out,
                n,
                first_order_only,
                seed,
            } => salib::cmd_import(&problem, out, n, !first_order_only, seed),
            SalibAction::Export { study, out } => salib::cmd_export(&study, out),
        },
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "grouser",
                &mut std::io::stdout(),
            );
            Ok(exit::OK)
        }
        Command::Man { out } => man(out),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(Fail(code, msg)) => {
            eprintln!("{msg}");
            ExitCode::from(code)
        }
    }
}

/// `grouser man`: the man page of grouser (stdout), or of every command (into a folder).
fn man(out: Option<PathBuf>) -> Result<u8, Fail> {
    let cmd = Cli::command();
    match out {
        None => {
            clap_mangen::Man::new(cmd)
                .render(&mut std::io::stdout())
                .map_err(|e| Fail::runtime(format!("cannot write the man page: {e}")))?;
        }
        Some(dir) => {
            grouser::output::files::create_dir_all(&dir)?;
            clap_mangen::generate_to(cmd, &dir).map_err(|e| {
                Fail::runtime(format!(
                    "cannot write the man pages into {}: {e}",
                    dir.display()
                ))
            })?;
            eprintln!("wrote the man pages into {}", dir.display());
        }
    }
    Ok(exit::OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every argument of every command says what it is (`--help`, the man page).
    #[test]
    fn every_argument_has_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                let id = a.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if a.get_help().is_none() && a.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sc in cmd.get_subcommands() {
                if sc.get_about().is_none() {
                    missing.push(format!("{path} {} (the command)", sc.get_name()));
                }
                walk(sc, &format!("{path} {}", sc.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&Cli::command(), "grouser", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:?}");
        Cli::command().debug_assert();
    }

    #[test]
    fn version_names_the_commit() {
        assert!(VERSION.starts_with(env!("CARGO_PKG_VERSION")));
        assert!(VERSION.contains("(commit "), "{VERSION}");
    }
}
