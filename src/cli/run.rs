//! `grouser run`: evaluate a study's design in parallel with checkpoints and resume, then
//! assemble the final files and run the analyses (`finish_outputs`, shared with `merge`).

use super::common::{Fail, append_run_log, bar, hostname, load};
use grouser::analysis::local::local_analysis;
use grouser::model::Model;
use grouser::output::{self, Manifest, ParquetChunkStore};
use grouser::runner::{self, Plan};
use grouser::study::Study;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub(super) fn cmd_run(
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
pub(super) fn finish_outputs(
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
