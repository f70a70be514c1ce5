//! `grouser run`: evaluate a study's design in parallel with checkpoints and resume, the
//! final files streamed while it runs (`output::assembly`), then run the analyses
//! (`finish_outputs`, shared with `merge`), mark the run finished and remove its chunks.
//!
//! Before any chunk is evaluated the output folder is locked, its manifest decides
//! whether the checkpoints there may be resumed (`prepare_folder`), and every chunk file
//! already there is verified (`ParquetChunkStore::open`): a damaged one is named, moved
//! aside and recomputed.

use super::common::{
    Fail, append_run_log, check_memory, check_out, hostname, load, lock_folder, say,
};
use super::exit;
use super::progress::{Progress, duration, rate};
use super::signals::{self, RunProgress};
use grouser::analysis::local::local_analysis;
use grouser::model::Model;
use grouser::output::assembly::Assembly;
use grouser::output::{self, Manifest, ParquetChunkStore, checkpoint, files};
use grouser::runner::analyze;
use grouser::runner::{self, ChunkStore, Plan};
use grouser::study::Study;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The most chunks one run may have (each is a file, plus its commit record).
pub(super) const MAX_CHUNKS: u64 = 1_000_000;

/// Stack size of the worker threads: room for the deepest derived expression a study may
/// hold (`study::expr::MAX_EXPR_LEN`) with a wide margin.
const WORKER_STACK: usize = 16 << 20;

fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

/// The options of `grouser run` (flattened into `Command::Run`).
#[derive(clap::Args)]
pub(super) struct RunArgs {
    /// Output directory (default: the study's `output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run shard K of N (0-based), into OUT/shards/shard-K-of-N.
    #[arg(long, value_parser = super::parse_shard)]
    pub shard: Option<(u64, u64)>,
    /// Worker threads, 1 to 1024 (default: SLURM_CPUS_PER_TASK, SLURM_CPUS_ON_NODE, or
    /// all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=grouser::runner::MAX_THREADS as u64))]
    pub threads: Option<u64>,
    /// Rows per chunk (checkpoint unit, 1 to 1048576); results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=grouser::study::MAX_CHUNK))]
    pub chunk: Option<u64>,
    /// Discard the checkpoints and outputs an earlier run left in OUT (only the files
    /// its manifest.txt names) and start over.
    #[arg(long)]
    pub fresh: bool,
    /// Write OUT/report.html and OUT/figures/ at the end (see `grouser report`).
    #[arg(long)]
    pub report: bool,
    /// Keep the checkpoint chunks in OUT/chunks after a successful run (by default
    /// they are removed once samples.parquet is written; a shard always keeps its
    /// chunks, they are what `grouser merge` reads).
    #[arg(long)]
    pub keep_chunks: bool,
    /// Write checkpoints only for the chunks completed after the run's first SECONDS: a
    /// run that ends sooner writes every row once, into its final files, and a crash
    /// loses at most that much work, which the rerun recomputes. 0 checkpoints every
    /// chunk, as do --keep-chunks and --shard.
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_CHECKPOINT_AFTER,
          value_parser = clap::value_parser!(u64).range(0..=MAX_CHECKPOINT_AFTER))]
    pub checkpoint_after: u64,
}

/// `--checkpoint-after`'s default, seconds.
const DEFAULT_CHECKPOINT_AFTER: u64 = 30;
/// `--checkpoint-after`'s largest value (a day), seconds.
const MAX_CHECKPOINT_AFTER: u64 = 86_400;

pub(super) fn cmd_run(path: &Path, args: RunArgs) -> Result<u8, Fail> {
    let RunArgs {
        out,
        shard,
        threads,
        chunk,
        fresh,
        report,
        keep_chunks,
        checkpoint_after,
    } = args;
    let threads = threads.map(|t| t as usize);
    let study = load(path)?;
    super::common::refuse_external(&study, path, "run")?;
    let model = study.model.build();
    if matches!(study.design, grouser::study::DesignSpec::Local) && study.analyses.local.is_none() {
        let fix = if study.calibration.is_some() {
            format!(
                "its [calibration] runs with `grouser calibrate {}`",
                path.display()
            )
        } else {
            "add a [design] with rows, or `local = true` under [analysis]".to_string()
        };
        return Err(Fail::input(format!(
            "{}: nothing to run: the study has no design rows and no local analysis; {fix}",
            path.display()
        )));
    }
    let root = out.clone().unwrap_or_else(|| study.output.clone());
    check_out(&root, "the output folder")?;
    let design = study.build_design().map_err(|e| {
        Fail::input(format!(
            "{}: the design cannot be built: {e}",
            path.display()
        ))
    })?;
    let dir = match shard {
        Some((k, n)) => root.join("shards").join(format!("shard-{k}-of-{n}")),
        None => root.clone(),
    };
    let _lock = lock_folder(&dir)?;
    let chunk_dir = dir.join("chunks");
    let manifest_path = dir.join("manifest.txt");
    let mut chunk_size = chunk.unwrap_or(study.run.chunk);
    let outputs = match prepare_folder(
        &dir,
        &study,
        shard,
        design.len(),
        fresh,
        chunk,
        &mut chunk_size,
    )? {
        Prepared::Resume(outputs) => outputs,
        Prepared::Finished => {
            say(&format!(
                "{}: already finished in {} ({} rows; its results are there): nothing to do; rerun with --fresh to compute it again",
                study.name,
                dir.display(),
                design.len()
            ));
            if report && shard.is_none() {
                super::report::cmd_report(&root)?;
            }
            return Ok(exit::OK);
        }
    };
    if design.len().div_ceil(chunk_size) > MAX_CHUNKS {
        return Err(Fail::input(format!(
            "{} rows in chunks of {chunk_size} make more than {MAX_CHUNKS} checkpoint files: use a larger --chunk (or `chunk` under [run]), e.g. --chunk {}",
            design.len(),
            design.len().div_ceil(MAX_CHUNKS)
        )));
    }
    let plan = Plan::new(design.len(), chunk_size, shard);
    files::create_dir_all(&chunk_dir)?;
    let abs_study = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let mut manifest = Manifest {
        study_hash: study.hash.clone(),
        study_file: abs_study,
        total_rows: design.len(),
        chunk: chunk_size,
        n_chunks: plan.n_chunks,
        shard,
        outputs,
        finished: false,
    };
    manifest.write(&manifest_path)?;

    let mut resume = format!("grouser run {}", path.display());
    if out.is_some() {
        resume.push_str(&format!(" --out {}", root.display()));
    }
    if let Some((k, n)) = shard {
        resume.push_str(&format!(" --shard {k}/{n}"));
    }
    // A shard's chunks are its result, and --keep-chunks asks for all of them.
    let defer =
        (shard.is_none() && !keep_chunks && checkpoint_after > 0).then_some(checkpoint_after);
    signals::set_progress(Some(RunProgress {
        chunk_dir: chunk_dir.clone(),
        chunks: plan.chunks.clone(),
        resume,
        note: defer.map_or(String::new(), |s| {
            format!(" (none for the chunks of the run's first {s} s: --checkpoint-after)")
        }),
    }));

    let n_threads = runner::thread_count(threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n_threads)
        .stack_size(WORKER_STACK)
        .thread_name(|i| format!("grouser-{i}"))
        .build()
        .map_err(|e| Fail::runtime(format!("cannot start {n_threads} threads: {e}")))?;
    let (mut store, damaged) = pool.install(|| {
        ParquetChunkStore::open(chunk_dir.clone(), &study, model.as_ref(), plan.clone())
    })?;
    if let Some(s) = defer {
        store.checkpoint_after(std::time::Duration::from_secs(s));
    }
    for d in &damaged {
        eprintln!(
            "warning: chunk {} ({}) is damaged: {}; moved it to {} and recomputing it",
            d.chunk,
            d.path.display(),
            d.reason,
            d.moved_to.display()
        );
    }
    let obs = Progress::new();
    let started = Instant::now();
    // The final files are written while the chunks complete (`output::assembly`): the
    // chunks committed by an earlier run are read back in their place.
    let assembly = if shard.is_none() && plan.n_chunks > 0 {
        record_output(&mut manifest, &root, "samples.parquet")?;
        if !study.run.trajectory_times.is_empty() {
            record_output(&mut manifest, &root, "trajectories.parquet")?;
        }
        Some(Assembly::create(
            &study,
            model.as_ref(),
            design.as_ref(),
            &plan,
            &root,
            vec![chunk_dir.clone()],
            store.committed()?,
            n_threads,
        )?)
    } else {
        None
    };
    let sink: &dyn runner::ChunkSink = match &assembly {
        Some(a) => a,
        None => &runner::Discard,
    };
    let summary = pool.install(|| {
        runner::run(
            &study,
            model.as_ref(),
            design.as_ref(),
            &plan,
            &store,
            sink,
            &obs,
        )
    })?;

    let analysis_started = Instant::now();
    let tally = match &assembly {
        Some(a) => {
            obs.phase(&format!(
                "finishing samples.parquet ({} rows)",
                plan.total_rows
            ));
            Some(pool.install(|| a.finish())?)
        }
        None => None,
    };
    let failed_total;
    if shard.is_none() {
        // A local design has no rows: only the analyses at the base point.
        failed_total = tally.as_ref().map_or(0, |t| t.failed);
        let implausible = tally.as_ref().map_or(&[][..], |t| &t.implausible[..]);
        // The analyses run in the run's pool (--threads), not in rayon's global one.
        pool.install(|| {
            finish_outputs(
                &study,
                model.as_ref(),
                &root,
                &plan,
                &mut manifest,
                &obs,
                implausible,
            )
        })?;
        if failed_total > 0 {
            let (st, re) = output::read_status_reason(&root.join("samples.parquet"))?;
            print!("{}", output::summary::failures(&st, &re));
        }
    } else {
        // Failures of the chunks evaluated now are counted by the runner; only the chunks
        // an earlier run committed are read back.
        failed_total = summary.failed
            + output::count_failures(&chunk_dir, summary.resumed_chunks.iter().copied())?;
        let done = dir.join("shard.done");
        files::write_bytes_atomic(
            &done,
            format!(
                "study_hash = {}\nchunks = {}..{}\n",
                study.hash, plan.chunks.start, plan.chunks.end
            )
            .as_bytes(),
        )?;
    }
    if shard.is_none() {
        // Finished: a rerun says so instead of recomputing, and the chunks (a second copy
        // of samples.parquet) go unless asked to stay.
        manifest.finished = true;
        manifest.write(&manifest_path)?;
        if !keep_chunks && let Err(e) = manifest.remove_chunks(&dir) {
            // The results are complete: a chunk folder left behind is not a failure.
            eprintln!("note: the chunks stay: {e}");
        }
    }
    signals::set_progress(None);
    let wall = started.elapsed().as_secs_f64();
    let eval_s = summary.wall.as_secs_f64();
    let eval_rate = if eval_s > 0.0 {
        summary.evaluated as f64 / eval_s
    } else {
        0.0
    };
    append_run_log(
        &dir,
        &format!(
            "study={} hash={} shard={} host={} threads={n_threads} chunk={chunk_size} evaluated={} resumed={} failed={failed_total} damaged={} eval_s={eval_s:.3} wall_s={wall:.3} eval_rate_per_s={eval_rate:.0} version={}",
            study.name,
            short(&study.hash),
            shard
                .map(|(k, n)| format!("{k}/{n}"))
                .unwrap_or_else(|| "none".into()),
            hostname(),
            summary.evaluated,
            summary.resumed,
            damaged.len(),
            output::VERSION
        ),
    )?;
    if design.is_empty() {
        say(&format!(
            "{}: local design, no sampled rows: the local analysis at the base point, {} total -> {}",
            study.name,
            duration(wall),
            dir.display()
        ));
    } else {
        say(&format!(
            "{}: {} rows evaluated in {} ({} on {n_threads} threads)\n  {} resumed from checkpoints, {failed_total} failed; total wall time {} ({} of it finishing the files and analysing)\n  -> {}",
            study.name,
            summary.evaluated,
            duration(eval_s),
            rate(eval_rate),
            summary.resumed,
            duration(wall),
            duration(analysis_started.elapsed().as_secs_f64()),
            dir.display()
        ));
    }
    if report {
        if shard.is_some() {
            eprintln!(
                "note: --report is skipped for a shard: run `grouser report` on the merged directory"
            );
        } else {
            super::report::cmd_report(&root)?;
        }
    }
    Ok(if failed_total > 0 {
        exit::FAILED_SAMPLES
    } else {
        exit::OK
    })
}

/// Decide what the checkpoints already in `dir` mean for this run (the folder is
/// locked): resume them (with the chunk size they were written with), refuse, or, with
/// `--fresh`, discard exactly the files an earlier manifest names. Returns the outputs
/// the folder's manifest keeps listing, or that the run there already finished.
fn prepare_folder(
    dir: &Path,
    study: &Study,
    shard: Option<(u64, u64)>,
    rows: u64,
    fresh: bool,
    chunk: Option<u64>,
    chunk_size: &mut u64,
) -> Result<Prepared, Fail> {
    let manifest_path = dir.join("manifest.txt");
    let chunk_dir = dir.join("chunks");
    if std::fs::symlink_metadata(&manifest_path).is_ok() {
        let m = Manifest::read(&manifest_path).map_err(|e| {
            Fail::runtime(format!(
                "{e}\n  the manifest is damaged: delete {} (the next run rebuilds it from the chunks' commit records), or choose another --out",
                manifest_path.display()
            ))
        })?;
        let same = m.study_hash == study.hash && m.shard == shard && m.total_rows == rows;
        if fresh {
            let n = m.discard(dir)?;
            eprintln!(
                "note: --fresh: removed {n} files of the earlier run (study hash {}) from {}",
                short(&m.study_hash),
                dir.display()
            );
            return Ok(Prepared::Resume(Vec::new()));
        }
        if !same {
            let shard_text = |s: Option<(u64, u64)>| {
                s.map(|(k, n)| format!("shard {k}/{n}"))
                    .unwrap_or_else(|| "no shard".into())
            };
            return Err(Fail::runtime(format!(
                "{} holds checkpoints of another study or shard (study hash {}, {}, {} rows; this run: {}, {}, {rows} rows): rerun with --fresh to discard them (only the files its manifest.txt names), or choose another --out",
                dir.display(),
                short(&m.study_hash),
                shard_text(m.shard),
                m.total_rows,
                short(&study.hash),
                shard_text(shard)
            )));
        }
        if chunk.is_some() && m.chunk != *chunk_size {
            eprintln!(
                "note: resuming with the checkpoint's chunk size {} (not {chunk_size})",
                m.chunk
            );
        }
        *chunk_size = m.chunk;
        if m.finished {
            return Ok(Prepared::Finished);
        }
        return Ok(Prepared::Resume(m.outputs));
    }
    // No manifest: the commit records of the chunks tell whose they are.
    let present = checkpoint::chunk_indices(&chunk_dir)?;
    if present.is_empty() {
        return Ok(Prepared::Resume(Vec::new()));
    }
    if fresh {
        return Err(Fail::runtime(format!(
            "--fresh: {} has no manifest.txt, so grouser cannot tell which files in {} it wrote and deletes none: move {} away, or choose another --out",
            dir.display(),
            chunk_dir.display(),
            chunk_dir.display()
        )));
    }
    let records = checkpoint::records(&chunk_dir)?;
    if let Some(r) = records.iter().find(|r| r.study_hash != study.hash) {
        return Err(Fail::runtime(format!(
            "{} holds checkpoints of another study (study hash {}) and {} has no manifest.txt: grouser neither mixes nor deletes them: move {} away, or choose another --out",
            chunk_dir.display(),
            short(&r.study_hash),
            dir.display(),
            chunk_dir.display()
        )));
    }
    let sizes: std::collections::BTreeSet<u64> = records.iter().map(|r| r.chunk_size).collect();
    if let (1, Some(&c)) = (sizes.len(), sizes.first()) {
        if c != *chunk_size {
            eprintln!(
                "note: {} has no manifest.txt: resuming its checkpoints of this study with their chunk size {c} (not {chunk_size})",
                dir.display()
            );
        }
        *chunk_size = c;
    }
    Ok(Prepared::Resume(Vec::new()))
}

/// What `prepare_folder` found.
enum Prepared {
    /// Run (or resume) into the folder; its manifest lists these outputs.
    Resume(Vec<String>),
    /// The folder holds this study's finished run.
    Finished,
}

/// Record `name` as an output of the folder's manifest (before it is written, so that a
/// later `--fresh` removes it even if this run is killed while writing it).
fn record_output(manifest: &mut Manifest, root: &Path, name: &str) -> Result<(), Fail> {
    if !manifest.outputs.iter().any(|n| n == name) {
        manifest.outputs.push(name.to_string());
        manifest.write(&root.join("manifest.txt"))?;
    }
    Ok(())
}

/// Run the analyses of a complete run (or a merge) whose final files are written;
/// prints the rankings of every kept output on stdout, the progress of each phase on
/// stderr. `implausible`: the rows the model calls physically impossible, per output, as
/// counted by the assembly.
pub(super) fn finish_outputs(
    study: &Study,
    model: &dyn Model,
    root: &Path,
    plan: &Plan,
    manifest: &mut Manifest,
    progress: &Progress,
    implausible: &[analyze::Implausible],
) -> Result<(), Fail> {
    files::create_dir_all(root)?;
    let rows = plan.total_rows;
    let md = output::study_metadata(study, model, rows);
    let local = match &study.analyses.local {
        Some(opts) => {
            progress.phase("local analysis at the base point");
            let r = local_analysis(model, &study.base_point(), &study.base.uncertainty, opts)
                .map_err(|e| Fail::input(format!("the base point cannot be evaluated: {e}")))?;
            record_output(manifest, root, "local.parquet")?;
            // Without a samples file, local.parquet carries the study text.
            let md = if plan.n_chunks == 0 {
                output::study_metadata_with_text(study, model, rows)
            } else {
                md.clone()
            };
            output::tables::write_local(&root.join("local.parquet"), model, &r, md)?;
            Some(r)
        }
        None => None,
    };
    let wants_global = study.analyses.sobol.is_some()
        || study.analyses.morris
        || study.analyses.regression
        || study.analyses.dgsm
        || study.analyses.pce.is_some();
    let names: Vec<String> = study
        .outputs
        .iter()
        .map(|&k| model.outputs()[k].key.to_string())
        .collect();
    let mut res = analyze::GlobalResults::default();
    let mut tabled: Vec<&str> = Vec::new();
    if wants_global && plan.n_chunks > 0 {
        // The analyses hold every row's outputs in memory (and its varied inputs for
        // Morris, regression, DGSM and PCE), one byte of status.
        let inputs = if output::global::analyses_need_inputs(study) {
            study.inputs.len()
        } else {
            0
        };
        let cols = (inputs + study.outputs.len() + 1) as u64;
        check_memory(rows, cols, "the global analyses").map_err(Fail::runtime)?;
        progress.phase("reading the evaluated rows back");
        let ev = output::global::read_evaluated(&root.join("samples.parquet"), study, model)?;
        progress.phase(&format!(
            "global analyses of {} outputs over {} rows",
            names.len(),
            ev.valid.len()
        ));
        res = analyze::analyze(study, Some(model), &names, &ev, local.as_ref());
        progress.phase("writing the analysis tables");
        for name in output::global::GLOBAL_FILES {
            record_output(manifest, root, name)?;
        }
        let files = output::global::write_global(root, &res, &md)?;
        // Keep listing only the tables this run wrote.
        manifest
            .outputs
            .retain(|n| !output::global::GLOBAL_FILES.contains(&n.as_str()) || files.contains(n));
        manifest.write(&root.join("manifest.txt"))?;
        progress.done();
        for w in &res.warnings {
            eprintln!("warning: {w}");
        }
        for &k in &study.outputs {
            let o = model.outputs()[k];
            let label = if o.unit == "1" {
                o.key.to_string()
            } else {
                format!("{} ({})", o.key, o.unit)
            };
            let t = output::summary::rankings(&res, o.key, &label);
            if !t.is_empty() {
                println!("{t}");
                tabled.push(o.key);
            }
        }
        print_wrote(&files);
    } else {
        let outs: Vec<&str> = names.iter().map(String::as_str).collect();
        res.verdicts = analyze::verdicts(study, &outs, &res);
    }
    if !wants_global {
        print_plain_results(study, model, root, plan.n_chunks > 0, rows, local.as_ref())?;
    }
    if !study.run.trajectory_times.is_empty() {
        for name in super::timeline::FILES {
            record_output(manifest, root, name)?;
        }
        let files = if plan.n_chunks > 0 {
            super::timeline::run_tables(study, model, root, &md)?
        } else {
            super::timeline::local_tables(study, model, root, &md)?
        };
        manifest
            .outputs
            .retain(|n| !super::timeline::FILES.contains(&n.as_str()) || files.contains(n));
        manifest.write(&root.join("manifest.txt"))?;
        if !files.is_empty() {
            print_wrote(&files);
        }
    }
    progress.done();
    for i in implausible {
        eprintln!(
            "warning: output {}: {} of {} rows are physically impossible (first: sample {}): {}",
            i.output, i.rows, i.of, i.first_row, i.reason
        );
    }
    // The convergence verdict of every kept output: in its ranking table above, or here.
    print!("{}", output::summary::verdicts(&res.verdicts, &tabled));
    Ok(())
}

/// The results of a run without global analyses, on stdout: the rows of a small grid or
/// list design as a table (`output::summary::sweep`), and the local tables of the kept
/// outputs (`super::local::print_tables`).
fn print_plain_results(
    study: &Study,
    model: &dyn Model,
    root: &Path,
    has_rows: bool,
    rows: u64,
    local: Option<&grouser::analysis::local::LocalResult>,
) -> Result<(), Fail> {
    let small_sweep = matches!(
        study.design,
        grouser::study::DesignSpec::Grid { .. } | grouser::study::DesignSpec::List { .. }
    ) && rows as usize <= output::summary::SWEEP_ROWS;
    if has_rows && small_sweep {
        let path = root.join("samples.parquet");
        let table = output::table::read_table(&path)
            .map_err(|e| Fail::runtime(format!("reading {} back: {e}", path.display())))?;
        let specs = study.registry.specs;
        let inputs: Vec<String> = study
            .inputs
            .iter()
            .map(|i| specs[i.param].column())
            .collect();
        let outputs: Vec<String> = study
            .outputs
            .iter()
            .map(|&k| {
                let o = model.outputs()[k];
                grouser::params::column_name(o.key, o.unit)
            })
            .collect();
        println!("{}", output::summary::sweep(&table, &inputs, &outputs));
    }
    if let Some(r) = local {
        super::local::print_tables(study, model, r);
    }
    Ok(())
}

/// The tables a phase wrote, as lines of at most 100 columns.
fn print_wrote(files: &[String]) {
    for l in output::summary::wrap(&format!("wrote {}", files.join(", ")), 0, 2) {
        println!("{l}");
    }
}
