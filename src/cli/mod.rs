//! The command line: clap commands, progress bars (indicatif, on stderr, hidden when stderr
//! is not a terminal), the run log, and exit codes. All numerical work lives in the
//! library; this module is glue.
//!
//! Exit codes: 0 success; 1 a run-time failure (I/O, a missing shard, a refused resume);
//! 2 bad input (a study file, a data file or the command line); 3 the run completed but
//! some samples failed (recorded as rows with a status and a reason).

use clap::{Parser, Subcommand};
use grouser::analysis::local::local_analysis;
use grouser::model::Model;
use grouser::output::{self, Manifest, ParquetChunkStore};
use grouser::runner::{self, Observer, Plan};
use grouser::study::{self, Study, StudyError};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "grouser",
    version,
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
        study: PathBuf,
        /// Output directory (default: the study's `output`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run shard K of N (0-based), into OUT/shards/shard-K-of-N.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(u64, u64)>,
        /// Worker threads (default: SLURM_CPUS_PER_TASK, SLURM_CPUS_ON_NODE, or all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Rows per chunk (checkpoint unit); results do not depend on it.
        #[arg(long)]
        chunk: Option<u64>,
        /// Discard checkpoints of an earlier run of a different study in OUT and start over.
        #[arg(long)]
        fresh: bool,
    },
    /// Check study files without running them.
    Validate { studies: Vec<PathBuf> },
    /// Merge shard directories (or a folder holding shard-K-of-N folders) into OUT.
    Merge {
        #[arg(long)]
        out: PathBuf,
        dirs: Vec<PathBuf>,
    },
    /// Local sensitivity at the study's base point: ranked tables and local.parquet.
    Local {
        study: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write a study's design as Parquet (parameters per row, no model evaluation), for an
    /// external model to evaluate.
    Sample {
        study: PathBuf,
        /// Output file (default: OUT/design.parquet).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a study's analyses on outputs produced by an external model: a Parquet file with
    /// a `sample` column and one numeric column per output.
    Analyze {
        study: PathBuf,
        #[arg(long)]
        outputs: PathBuf,
        /// The design file written by `grouser sample`, checked against the study.
        #[arg(long)]
        design: Option<PathBuf>,
        /// Output directory for the analysis tables (default: the study's output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Calibrate a wheel model's soil parameters against measured single-wheel data (the
    /// study's [calibration] section): Levenberg-Marquardt within bounds, standard errors,
    /// correlations, residuals, and validation on other trials.
    Calibrate {
        study: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Reproduce the paper's Tables III-IV side by side (and optionally write the report).
    Reproduce {
        /// Write the Markdown report here (e.g. docs/paper-reproduction.md).
        #[arg(long)]
        write: Option<PathBuf>,
    },
}

fn parse_shard(s: &str) -> Result<(u64, u64), String> {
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

/// An error with its exit code.
struct Fail(u8, String);

impl From<std::io::Error> for Fail {
    fn from(e: std::io::Error) -> Self {
        Fail(1, format!("error: {e}"))
    }
}

fn load(path: &Path) -> Result<Study, Fail> {
    study::load(path).map_err(|e| match e {
        StudyError::Read { .. } => Fail(2, format!("error: {e}")),
        StudyError::Invalid(d) => Fail(2, d.to_string()),
    })
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run {
            study,
            out,
            shard,
            threads,
            chunk,
            fresh,
        } => cmd_run(&study, out, shard, threads, chunk, fresh),
        Command::Validate { studies } => cmd_validate(&studies),
        Command::Merge { out, dirs } => cmd_merge(&out, &dirs),
        Command::Local { study, out } => cmd_local(&study, out),
        Command::Reproduce { write } => cmd_reproduce(write),
        Command::Sample { study, out } => cmd_sample(&study, out),
        Command::Calibrate { study, out } => cmd_calibrate(&study, out),
        Command::Analyze {
            study,
            outputs,
            design,
            out,
        } => cmd_analyze(&study, &outputs, design, out),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(Fail(code, msg)) => {
            eprintln!("{msg}");
            ExitCode::from(code)
        }
    }
}

fn cmd_validate(studies: &[PathBuf]) -> Result<u8, Fail> {
    let mut bad = false;
    for p in studies {
        match load(p) {
            Ok(s) => {
                let model = s.model.build();
                let d = s
                    .design
                    .build(s.inputs.len(), s.seed)
                    .map(|d| d.len())
                    .unwrap_or(0);
                println!(
                    "{}: ok ({} model, {} design, {} varied, {} derived, {d} rows)",
                    p.display(),
                    model.name(),
                    s.design.kind(),
                    s.inputs.len(),
                    s.derived.len()
                );
            }
            Err(Fail(_, msg)) => {
                eprintln!("{msg}");
                bad = true;
            }
        }
    }
    Ok(if bad { 2 } else { 0 })
}

/// The indicatif progress bar, as a runner observer.
struct Bar(ProgressBar);

impl Observer for Bar {
    fn start(&self, total: u64, done: u64) {
        self.0.set_length(total);
        self.0.set_position(done);
        self.0.reset_eta();
    }
    fn advance(&self, rows: u64) {
        self.0.inc(rows);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

fn bar() -> Bar {
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} samples ({per_sec}, ETA {eta})",
        )
        .expect("valid progress template"),
    );
    Bar(pb)
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

fn append_run_log(dir: &Path, line: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("run.log"))?;
    writeln!(f, "{line}")
}

fn cmd_run(
    path: &Path,
    out: Option<PathBuf>,
    shard: Option<(u64, u64)>,
    threads: Option<usize>,
    chunk: Option<u64>,
    fresh: bool,
) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let root = out.unwrap_or_else(|| study.output.clone());
    let design = study
        .design
        .build(study.inputs.len(), study.seed)
        .map_err(|e| {
            Fail(
                2,
                format!("error: {}: the design cannot be built: {e}", path.display()),
            )
        })?;
    let dir = match shard {
        Some((k, n)) => root.join("shards").join(format!("shard-{k}-of-{n}")),
        None => root.clone(),
    };
    let chunk_dir = dir.join("chunks");
    let manifest_path = dir.join("manifest.txt");
    let mut chunk_size = chunk.unwrap_or(study.run.chunk);
    let abs_study = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    if manifest_path.exists() {
        let m = Manifest::read(&manifest_path)?;
        if m.study_hash != study.hash || m.shard != shard || m.total_rows != design.len() {
            if !fresh {
                return Err(Fail(
                    1,
                    format!(
                        "error: {} holds checkpoints of a different study or shard (hash {} vs {}): rerun with --fresh to discard them, or choose another --out",
                        dir.display(),
                        &m.study_hash[..12],
                        &study.hash[..12]
                    ),
                ));
            }
            std::fs::remove_dir_all(&chunk_dir).ok();
            std::fs::remove_file(&manifest_path).ok();
        } else {
            if chunk.is_some() && m.chunk != chunk_size {
                eprintln!(
                    "note: resuming with the checkpoint's chunk size {} (not {chunk_size})",
                    m.chunk
                );
            }
            chunk_size = m.chunk;
        }
    } else if fresh {
        std::fs::remove_dir_all(&chunk_dir).ok();
    }
    let plan = Plan::new(design.len(), chunk_size, shard);
    std::fs::create_dir_all(&chunk_dir)?;
    Manifest {
        study_hash: study.hash.clone(),
        study_file: abs_study,
        total_rows: design.len(),
        chunk: chunk_size,
        n_chunks: plan.n_chunks,
        shard,
    }
    .write(&manifest_path)?;

    let n_threads = runner::thread_count(threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n_threads)
        .build()
        .map_err(|e| Fail(1, format!("error: cannot start {n_threads} threads: {e}")))?;
    let store = ParquetChunkStore {
        dir: chunk_dir.clone(),
        study: &study,
        model: model.as_ref(),
    };
    let obs = bar();
    let started = Instant::now();
    let summary =
        pool.install(|| runner::run(&study, model.as_ref(), design.as_ref(), &plan, &store, &obs))?;
    // Failures of the chunks evaluated now are counted by the runner; only the chunks an
    // earlier run committed are read back.
    let failed_total = summary.failed
        + output::count_failures(&chunk_dir, summary.resumed_chunks.iter().copied())?;

    if shard.is_none() {
        finish_outputs(
            &study,
            model.as_ref(),
            &root,
            std::slice::from_ref(&chunk_dir),
            plan.n_chunks,
            design.len(),
        )?;
    } else {
        std::fs::write(
            dir.join("shard.done"),
            format!(
                "study_hash = {}\nchunks = {}..{}\n",
                study.hash, plan.chunks.start, plan.chunks.end
            ),
        )?;
    }
    let wall = started.elapsed().as_secs_f64();
    let rate = if summary.wall.as_secs_f64() > 0.0 {
        summary.evaluated as f64 / summary.wall.as_secs_f64()
    } else {
        0.0
    };
    append_run_log(
        &dir,
        &format!(
            "study={} hash={} shard={} host={} threads={n_threads} chunk={chunk_size} evaluated={} resumed={} failed={failed_total} wall_s={wall:.3} rate_per_s={rate:.0} version={}",
            study.name,
            &study.hash[..12],
            shard
                .map(|(k, n)| format!("{k}/{n}"))
                .unwrap_or_else(|| "none".into()),
            hostname(),
            summary.evaluated,
            summary.resumed,
            output::VERSION
        ),
    )?;
    eprintln!(
        "{}: {} evaluations ({} resumed from checkpoints), {failed_total} failed, {wall:.2} s, {rate:.0} samples/s on {n_threads} threads -> {}",
        study.name,
        summary.evaluated,
        summary.resumed,
        dir.display()
    );
    Ok(if failed_total > 0 { 3 } else { 0 })
}

/// Assemble the final files of a complete run (or a merge) and run the analyses.
fn finish_outputs(
    study: &Study,
    model: &dyn Model,
    root: &Path,
    chunk_dirs: &[PathBuf],
    n_chunks: u64,
    rows: u64,
) -> Result<(), Fail> {
    std::fs::create_dir_all(root)?;
    let md = output::study_metadata(study, model, rows);
    if n_chunks > 0 {
        let written = output::assemble(
            chunk_dirs,
            n_chunks,
            &root.join("samples.parquet"),
            md.clone(),
            false,
        )?;
        if written != rows {
            std::fs::remove_file(root.join("samples.parquet")).ok();
            return Err(Fail(
                1,
                format!(
                    "error: the checkpoints hold {written} rows, the design has {rows}: the chunk files are inconsistent; rerun with --fresh"
                ),
            ));
        }
        if !study.run.trajectory_times.is_empty() {
            output::assemble(
                chunk_dirs,
                n_chunks,
                &root.join("trajectories.parquet"),
                md.clone(),
                true,
            )?;
        }
    }
    let local = match &study.analyses.local {
        Some(opts) => {
            let r = local_analysis(model, &study.base.values, &study.base.uncertainty, opts)
                .map_err(|e| Fail(1, format!("error: the base point cannot be evaluated: {e}")))?;
            output::tables::write_local(&root.join("local.parquet"), model, &r, md.clone())?;
            Some(r)
        }
        None => None,
    };
    let wants_global = study.analyses.sobol.is_some()
        || study.analyses.morris
        || study.analyses.regression
        || study.analyses.dgsm
        || study.analyses.pce.is_some();
    if wants_global && n_chunks > 0 {
        let ev = output::global::read_evaluated(&root.join("samples.parquet"), study, model)?;
        let names: Vec<String> = study
            .outputs
            .iter()
            .map(|&k| model.outputs()[k].key.to_string())
            .collect();
        let res =
            grouser::runner::analyze::analyze(study, Some(model), &names, &ev, local.as_ref());
        for w in &res.warnings {
            eprintln!("warning: {w}");
        }
        let files = output::global::write_global(root, &res, &md)?;
        if let Some(&k) = study.outputs.first() {
            eprint!(
                "{}",
                output::global::render_rankings(&res, model.outputs()[k].key)
            );
        }
        eprintln!("wrote {}", files.join(", "));
    }
    Ok(())
}

fn cmd_local(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let opts = study.analyses.local.clone().unwrap_or_default();
    let r = local_analysis(
        model.as_ref(),
        &study.base.values,
        &study.base.uncertainty,
        &opts,
    )
    .map_err(|e| {
        Fail(
            2,
            format!("error: {}: the base point is invalid: {e}", path.display()),
        )
    })?;
    for &j in &study.outputs {
        if opts.eq17_outputs.contains(&j) || study.outputs.len() <= 3 {
            println!("{}", output::tables::render_local(model.as_ref(), &r, j));
        }
    }
    let root = out.unwrap_or_else(|| study.output.clone());
    std::fs::create_dir_all(&root)?;
    let md = output::study_metadata(&study, model.as_ref(), 0);
    output::tables::write_local(&root.join("local.parquet"), model.as_ref(), &r, md)?;
    eprintln!(
        "wrote {} ({} rows, {} model evaluations)",
        root.join("local.parquet").display(),
        r.rows.len(),
        r.evaluations
    );
    Ok(0)
}

fn cmd_merge(out: &Path, dirs: &[PathBuf]) -> Result<u8, Fail> {
    // Collect shard folders: given directly, or inside a parent folder.
    let mut shard_dirs: Vec<PathBuf> = Vec::new();
    for d in dirs {
        if d.join("manifest.txt").exists() {
            shard_dirs.push(d.clone());
        } else if let Ok(rd) = std::fs::read_dir(d) {
            let mut sub: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("manifest.txt").exists())
                .collect();
            sub.sort();
            shard_dirs.extend(sub);
        } else {
            return Err(Fail(
                2,
                format!(
                    "error: {} is not a shard folder (no manifest.txt) and not a folder of shards",
                    d.display()
                ),
            ));
        }
    }
    if shard_dirs.is_empty() {
        return Err(Fail(
            2,
            "error: no shard folders found: pass OUT/shards or the shard-K-of-N folders".into(),
        ));
    }
    let manifests: Vec<(PathBuf, Manifest)> = shard_dirs
        .iter()
        .map(|d| Ok((d.clone(), Manifest::read(&d.join("manifest.txt"))?)))
        .collect::<Result<_, std::io::Error>>()?;
    let first = &manifests[0].1;
    let n = first.shard.map(|s| s.1).ok_or_else(|| {
        Fail(
            2,
            format!(
                "error: {} is not a shard (no --shard in its manifest)",
                manifests[0].0.display()
            ),
        )
    })?;
    for (d, m) in &manifests {
        if m.study_hash != first.study_hash
            || m.shard.map(|s| s.1) != Some(n)
            || m.chunk != first.chunk
            || m.total_rows != first.total_rows
        {
            return Err(Fail(
                1,
                format!(
                    "error: {} comes from a different study, shard count or chunk size than {}: merge only shards of one `grouser run --shard K/{n} --chunk {}`",
                    d.display(),
                    manifests[0].0.display(),
                    first.chunk
                ),
            ));
        }
    }
    // The folder the shards were run into (`ROOT/shards/shard-K-of-N`): reruns go there.
    let shard_root = manifests[0]
        .0
        .parent()
        .and_then(|p| p.parent())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| out.to_path_buf());
    let study = load(&first.study_file)?;
    if study.hash != first.study_hash {
        return Err(Fail(
            1,
            format!(
                "error: the study file {} changed since the shards ran: restore it, or rerun the shards",
                first.study_file.display()
            ),
        ));
    }
    let mut missing = Vec::new();
    for k in 0..n {
        let found = manifests.iter().find(|(_, m)| m.shard == Some((k, n)));
        let complete = found.is_some_and(|(d, m)| {
            let plan = Plan::new(m.total_rows, m.chunk, Some((k, n)));
            d.join("shard.done").exists()
                && output::committed_chunks(&d.join("chunks"))
                    .map(|c| plan.chunks.clone().all(|i| c.contains(&i)))
                    .unwrap_or(false)
        });
        if !complete {
            missing.push(k);
        }
    }
    if !missing.is_empty() {
        let list = missing
            .iter()
            .map(|k| format!("{k}/{n}"))
            .collect::<Vec<_>>()
            .join(", ");
        let cmds = missing
            .iter()
            .map(|k| {
                format!(
                    "  grouser run {} --out {} --shard {k}/{n} --chunk {}",
                    first.study_file.display(),
                    shard_root.display(),
                    first.chunk
                )
            })
            .collect::<Vec<_>>()
            .join("\n");
        let array = missing
            .iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(",");
        return Err(Fail(
            1,
            format!(
                "error: cannot merge: {} of {n} shards missing or incomplete: {list}\nrerun only those:\n{cmds}\nor on Slurm: scripts/slurm/submit.sh {} {n} --out {} --chunk {} --only {array}",
                missing.len(),
                first.study_file.display(),
                shard_root.display(),
                first.chunk
            ),
        ));
    }
    let model = study.model.build();
    let chunk_dirs: Vec<PathBuf> = manifests.iter().map(|(d, _)| d.join("chunks")).collect();
    finish_outputs(
        &study,
        model.as_ref(),
        out,
        &chunk_dirs,
        first.n_chunks,
        first.total_rows,
    )?;
    append_run_log(
        out,
        &format!(
            "merge study={} hash={} shards={n} host={}",
            study.name,
            &study.hash[..12],
            hostname()
        ),
    )?;
    eprintln!("merged {n} shards of {} into {}", study.name, out.display());
    Ok(0)
}

fn cmd_reproduce(write: Option<PathBuf>) -> Result<u8, Fail> {
    use grouser::analysis::reproduction;
    let r = reproduction::try_reproduce(&reproduction::DEFAULT_CALIBRATION)
        .map_err(|e| Fail(1, format!("error: {e}")))?;
    print!("{}", reproduction::render_terminal(&r));
    if let Some(path) = write {
        let text = reproduction::render_markdown(&r);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&path, text)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(0)
}

fn cmd_sample(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let design = study
        .design
        .build(study.inputs.len(), study.seed)
        .map_err(|e| Fail(2, format!("error: {}: {e}", path.display())))?;
    let file = out.unwrap_or_else(|| study.output.join("design.parquet"));
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    output::write_design(&file, &study, model.as_ref(), &ch)?;
    eprintln!(
        "wrote {} ({} rows, {} design, {} varied inputs)",
        file.display(),
        design.len(),
        study.design.kind(),
        study.inputs.len()
    );
    Ok(0)
}

fn cmd_analyze(
    path: &Path,
    outputs: &Path,
    design_file: Option<PathBuf>,
    out: Option<PathBuf>,
) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let design = study
        .design
        .build(study.inputs.len(), study.seed)
        .map_err(|e| Fail(2, format!("error: {}: {e}", path.display())))?;
    if let Some(df) = design_file {
        let md = output::read_metadata(&df)?;
        let hash = md
            .iter()
            .find(|(k, _)| k == "grouser.study_hash")
            .map(|(_, v)| v.clone())
            .unwrap_or_default();
        if hash != study.hash {
            return Err(Fail(
                2,
                format!(
                    "error: {} was not written by `grouser sample {}` (study hash differs): regenerate the design",
                    df.display(),
                    path.display()
                ),
            ));
        }
    }
    let rows = design.len() as usize;
    let (names, cols) = output::global::read_external_outputs(outputs, rows)
        .map_err(|e| Fail(2, format!("error: {e}")))?;
    // Inputs are regenerated from the study (deterministic), not trusted from a file.
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    let inputs: Vec<Vec<f64>> = study
        .inputs
        .iter()
        .map(|i| ch.params[i.param].clone())
        .collect();
    let valid: Vec<bool> = (0..rows)
        .map(|r| ch.status[r] == runner::STATUS_OK && cols.iter().all(|c| c[r].is_finite()))
        .collect();
    let ev = grouser::runner::analyze::Evaluated {
        inputs,
        outputs: cols,
        valid,
    };
    let res = grouser::runner::analyze::analyze(&study, None, &names, &ev, None);
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    let dir = out.unwrap_or_else(|| study.output.clone());
    std::fs::create_dir_all(&dir)?;
    let md = output::study_metadata(&study, model.as_ref(), rows as u64);
    let files = output::global::write_global(&dir, &res, &md)?;
    for n in &names {
        eprint!("{}", output::global::render_rankings(&res, n));
    }
    eprintln!(
        "analysed {} outputs of {rows} rows; wrote {} in {}",
        names.len(),
        files.join(", "),
        dir.display()
    );
    Ok(0)
}

fn cmd_calibrate(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    use grouser::analysis::calibrate::{self, FitParam, LmOptions, Trial, TrialMapping};
    use grouser::model::wong_reece::out as wr;
    let study = load(path)?;
    let spec = study.calibration.clone().ok_or_else(|| {
        Fail(
            2,
            format!(
                "error: {}: no [calibration] section: add one (see docs/wong-reece.md)",
                path.display()
            ),
        )
    })?;
    let model = study.model.build();
    let text = std::fs::read_to_string(&spec.data)?;
    let trials = calibrate::parse_single_wheel_csv(&text)
        .map_err(|e| Fail(2, format!("error: {}: {e}", spec.data.display())))?;
    let pick = |sel: &grouser::study::Selection| -> Vec<&Trial> {
        trials
            .iter()
            .filter(|t| sel.wheel.as_ref().is_none_or(|w| &t.wheel == w))
            .filter(|t| sel.beta_deg.is_none_or(|b| t.beta_deg == b))
            .filter(|t| sel.vry_min_mm_s.is_none_or(|v| t.vry_mm_s >= v))
            .filter(|t| sel.vry_max_mm_s.is_none_or(|v| t.vry_mm_s <= v))
            .collect()
    };
    let with = |base: &[f64], ov: &[(usize, f64)]| -> Vec<f64> {
        let mut b = base.to_vec();
        for &(i, v) in ov {
            b[i] = v;
        }
        b
    };
    let base = with(&study.base.values, &spec.select.overrides);
    let fit: Vec<FitParam> = spec
        .fit
        .iter()
        .map(|&(param, low, high)| FitParam {
            param,
            low,
            high,
            start: base[param].clamp(low, high),
        })
        .collect();
    let map = TrialMapping {
        sigma_dp: spec.sigma_dp,
        sigma_z: spec.sigma_z,
    };
    let both = TrialMapping {
        sigma_dp: Some(1.0),
        sigma_z: Some(1.0),
    };
    let sel = pick(&spec.select);
    if sel.is_empty() {
        return Err(Fail(
            2,
            format!(
                "error: {}: [calibration] select matches no trial of {}",
                path.display(),
                spec.data.display()
            ),
        ));
    }
    let obs = calibrate::observations_from_trials(model.as_ref(), &sel, &map)
        .map_err(|e| Fail(2, format!("error: {e}")))?;
    let fail = |e: calibrate::CalibrationError| match e {
        calibrate::CalibrationError::Setup(_) => Fail(2, format!("error: {e}")),
        _ => Fail(1, format!("error: {e}")),
    };
    let c = calibrate::calibrate(model.as_ref(), &base, &obs, &fit, &LmOptions::default())
        .map_err(fail)?;
    let keys: Vec<&str> = c
        .params
        .iter()
        .map(|&i| study.registry.specs[i].key)
        .collect();
    println!(
        "calibration of {} on {} trials ({}): {} after {} iterations",
        study.name,
        sel.len(),
        spec.select.label,
        c.stop,
        c.iterations
    );
    println!(
        "{:<10} {:>12} {:>12} {:>12} {:>12}  bound",
        "parameter", "value", "std error", "low", "high"
    );
    for (k, name) in keys.iter().enumerate() {
        println!(
            "{name:<10} {:>12.5e} {:>12} {:>12.4e} {:>12.4e}  {}",
            c.values[k],
            c.std_errors[k]
                .map(|s| format!("{s:.3e}"))
                .unwrap_or_else(|| "-".into()),
            c.low[k],
            c.high[k],
            if c.at_bound[k] {
                "at bound: fixed by the bound, not the data"
            } else {
                ""
            }
        );
    }
    println!("correlations:");
    for (k, row) in c.correlation.iter().enumerate() {
        println!(
            "  {:<10} {}",
            keys[k],
            row.iter()
                .map(|v| if v.is_finite() {
                    format!("{v:>6.2}")
                } else {
                    format!("{:>6}", "-")
                })
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let mut sets: Vec<(String, Vec<calibrate::Residual>)> = Vec::new();
    let fitted_obs = calibrate::observations_from_trials(model.as_ref(), &sel, &both)
        .map_err(|e| Fail(2, format!("error: {e}")))?;
    let r = calibrate::residuals(model.as_ref(), &base, &fitted_obs, &c.params, &c.values)
        .map_err(|(i, e)| Fail(1, format!("error: trial {i}: {e}")))?;
    sets.push(("fit".into(), r));
    for v in &spec.validate {
        let vb = with(&study.base.values, &v.overrides);
        let vsel = pick(v);
        if vsel.is_empty() {
            eprintln!("warning: validation set `{}` matches no trial", v.label);
            continue;
        }
        let vobs = calibrate::observations_from_trials(model.as_ref(), &vsel, &both)
            .map_err(|e| Fail(2, format!("error: {e}")))?;
        match calibrate::residuals(model.as_ref(), &vb, &vobs, &c.params, &c.values) {
            Ok(r) => sets.push((format!("validate: {}", v.label), r)),
            Err((i, e)) => eprintln!(
                "warning: validation `{}`: trial {i} cannot be evaluated: {e}",
                v.label
            ),
        }
    }
    if spec.hold_out_vry {
        let mut levels: Vec<f64> = sel.iter().map(|t| t.vry_mm_s).collect();
        levels.sort_by(|a, b| a.total_cmp(b));
        levels.dedup();
        let mut held = Vec::new();
        for lv in levels {
            let train: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s != lv).collect();
            let test: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s == lv).collect();
            let tobs = calibrate::observations_from_trials(model.as_ref(), &train, &map)
                .map_err(|e| Fail(2, format!("error: {e}")))?;
            let Ok(cc) =
                calibrate::calibrate(model.as_ref(), &base, &tobs, &fit, &LmOptions::default())
            else {
                continue;
            };
            let hobs = calibrate::observations_from_trials(model.as_ref(), &test, &both)
                .map_err(|e| Fail(2, format!("error: {e}")))?;
            if let Ok(r) =
                calibrate::residuals(model.as_ref(), &base, &hobs, &cc.params, &cc.values)
            {
                held.extend(r);
            }
        }
        sets.push(("held-out slip levels".into(), held));
    }
    println!(
        "{:<48} {:>6} {:>10} {:>10} {:>12} {:>12}",
        "trials", "n", "DP rms N", "DP max N", "z rms mm", "z max mm"
    );
    for (label, r) in &sets {
        let (drms, dmax, n) = calibrate::error_summary(r, wr::DP);
        let (zrms, zmax, _) = calibrate::error_summary(r, wr::Z);
        println!(
            "{label:<48} {n:>6} {drms:>10.3} {dmax:>10.3} {:>12.2} {:>12.2}",
            zrms * 1e3,
            zmax * 1e3
        );
    }
    let dir = out.unwrap_or_else(|| study.output.clone());
    std::fs::create_dir_all(&dir)?;
    let md = output::study_metadata(&study, model.as_ref(), 0);
    output::write_table(
        &dir.join("calibration.parquet"),
        vec![
            ("parameter", keys.iter().map(|k| k.to_string()).collect()),
            (
                "at_bound",
                c.at_bound.iter().map(|b| b.to_string()).collect(),
            ),
        ],
        vec![
            ("start", c.start.iter().map(|v| Some(*v)).collect()),
            ("value", c.values.iter().map(|v| Some(*v)).collect()),
            ("std_error", c.std_errors.clone()),
            ("low", c.low.iter().map(|v| Some(*v)).collect()),
            ("high", c.high.iter().map(|v| Some(*v)).collect()),
        ],
        md.clone(),
    )?;
    let outs = model.outputs();
    let rows: Vec<(&str, &calibrate::Residual)> = sets
        .iter()
        .flat_map(|(l, r)| r.iter().map(move |x| (l.as_str(), x)))
        .collect();
    output::write_table(
        &dir.join("calibration-residuals.parquet"),
        vec![
            ("set", rows.iter().map(|r| r.0.to_string()).collect()),
            (
                "output",
                rows.iter().map(|r| outs[r.1.output].column()).collect(),
            ),
        ],
        vec![
            (
                "observation",
                rows.iter().map(|r| Some(r.1.observation as f64)).collect(),
            ),
            (
                "measured",
                rows.iter().map(|r| Some(r.1.measured)).collect(),
            ),
            ("model", rows.iter().map(|r| Some(r.1.model)).collect()),
            ("error", rows.iter().map(|r| Some(r.1.error())).collect()),
        ],
        md,
    )?;
    eprintln!(
        "wrote calibration.parquet and calibration-residuals.parquet in {}",
        dir.display()
    );
    Ok(0)
}
