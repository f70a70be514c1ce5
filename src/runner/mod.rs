//! The runner: evaluates a study's design in parallel (rayon) in chunks, deterministically,
//! with checkpoints and shards. It knows no file format: finished chunks go to a
//! `ChunkStore` (implemented by `output`), progress to an `Observer` (implemented by the
//! binary).
//!
//! Determinism: row i's parameters come from `design.point(i)` alone (each design derives
//! row i's randomness from the seed and i), each row is evaluated independently, and
//! chunk c always covers rows [c·chunk, (c+1)·chunk). So the rows do not depend on the
//! thread count, the order chunks finish in, or the shard split; `output` assembles the
//! final files with row groups that do not depend on the chunk size either.

pub mod analyze;
pub mod timeline;

use crate::model::{Invalid, Model};
use crate::sampling::designs::{Block, Design};
use crate::study::Study;
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Rows per `Model::evaluate_batch` call in `evaluate_chunk`.
const BATCH: usize = 256;

/// Row status strings, as written in the `status` column.
pub const STATUS_OK: &str = "ok";
pub const STATUS_DERIVED: &str = "derived_error";

/// The evaluated rows of one chunk, column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkResult {
    pub index: u64,
    pub rows: Range<u64>,
    pub block: Vec<Block>,
    /// One column per registry parameter.
    pub params: Vec<Vec<f64>>,
    /// One column per kept output; `None` where the row failed.
    pub outputs: Vec<Vec<Option<f64>>>,
    pub status: Vec<&'static str>,
    pub reason: Vec<Option<String>>,
    /// Trajectory records of the ok rows.
    pub trajectory: Trajectory,
}

/// Trajectory records of a chunk: one record per (ok row, record time), column-major over
/// the study's trajectory columns (`trajectory_columns`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    pub sample: Vec<u64>,
    pub t: Vec<f64>,
    /// One column per selected trajectory column.
    pub values: Vec<Vec<f64>>,
}

impl Trajectory {
    fn new(columns: usize) -> Self {
        Trajectory {
            sample: Vec::new(),
            t: Vec::new(),
            values: vec![Vec::new(); columns],
        }
    }

    pub fn len(&self) -> usize {
        self.sample.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sample.is_empty()
    }
}

/// The trajectory columns a study records, as positions in `model.trajectory_columns()`:
/// every column that is not one of the model's outputs (states, per-wheel quantities),
/// and those that are outputs only when the study keeps that output.
pub fn trajectory_columns(study: &Study, model: &dyn Model) -> Vec<usize> {
    let outputs = model.outputs();
    model
        .trajectory_columns()
        .iter()
        .enumerate()
        .filter(|(_, c)| match outputs.iter().position(|o| o.key == c.key) {
            Some(k) => study.outputs.contains(&k),
            None => true,
        })
        .map(|(j, _)| j)
        .collect()
}

impl ChunkResult {
    pub fn failures(&self) -> u64 {
        self.status.iter().filter(|s| **s != STATUS_OK).count() as u64
    }
}

/// Evaluate rows `rows` of the design.
///
/// Without trajectory times the rows go to the model `BATCH` at a time
/// (`Model::evaluate_batch`, bit-identical to `evaluate` row by row); a study that records
/// trajectories is evaluated row by row through `Model::evaluate_trajectory`, each row's
/// records right after its outputs.
pub fn evaluate_chunk(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    index: u64,
    rows: Range<u64>,
) -> ChunkResult {
    let np = study.registry.len();
    let len = (rows.end - rows.start) as usize;
    let mut res = ChunkResult {
        index,
        rows: rows.clone(),
        block: Vec::with_capacity(len),
        params: vec![Vec::with_capacity(len); np],
        outputs: vec![Vec::with_capacity(len); study.outputs.len()],
        status: Vec::with_capacity(len),
        reason: Vec::with_capacity(len),
        trajectory: Trajectory::default(),
    };
    if study.run.trajectory_times.is_empty() {
        evaluate_batched(study, model, design, rows, &mut res);
    } else {
        evaluate_rows(study, model, design, rows, &mut res);
    }
    res
}

/// The outcome of one row: its outputs (all of the model's, in output order) or the
/// status and reason of its failure.
type Outcome<'a> = Result<&'a [f64], (&'static str, String)>;

/// Append the kept outputs, status and reason of one row to `res`.
fn push_outcome(study: &Study, res: &mut ChunkResult, outcome: Outcome) {
    match outcome {
        Ok(y) => {
            for (col, &k) in res.outputs.iter_mut().zip(&study.outputs) {
                col.push(Some(y[k]));
            }
            res.status.push(STATUS_OK);
            res.reason.push(None);
        }
        Err((status, reason)) => {
            for col in res.outputs.iter_mut() {
                col.push(None);
            }
            res.status.push(status);
            res.reason.push(Some(reason));
        }
    }
}

/// Rows `BATCH` at a time through `Model::evaluate_batch` (no trajectory records); the
/// rows whose derived parameters failed are left out of the batch.
fn evaluate_batched(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    rows: Range<u64>,
    res: &mut ChunkResult,
) {
    let np = study.registry.len();
    let all_out = model.outputs().len();
    let mut u = vec![0.0; design.dim()];
    let mut x = vec![0.0; np];
    let mut xs = Vec::with_capacity(BATCH * np);
    let mut ys = vec![0.0; BATCH * all_out];
    let mut st: Vec<Result<(), Invalid>> = Vec::with_capacity(BATCH);
    let mut mapped: Vec<Result<(), String>> = Vec::with_capacity(BATCH);
    let mut start = rows.start;
    while start < rows.end {
        let end = rows.end.min(start + BATCH as u64);
        xs.clear();
        mapped.clear();
        for i in start..end {
            design.point(i, &mut u);
            res.block.push(design.block(i));
            let m = study.point(&u, &mut x);
            for (col, v) in res.params.iter_mut().zip(&x) {
                col.push(*v);
            }
            if m.is_ok() {
                xs.extend_from_slice(&x);
            }
            mapped.push(m);
        }
        let n = xs.len() / np;
        st.clear();
        st.resize(n, Ok(()));
        model.evaluate_batch(&xs, &mut ys[..n * all_out], &mut st);
        let mut j = 0;
        for m in mapped.drain(..) {
            let outcome = match m {
                Err(e) => Err((STATUS_DERIVED, e)),
                Ok(()) => {
                    j += 1;
                    std::mem::replace(&mut st[j - 1], Ok(()))
                        .map(|()| &ys[(j - 1) * all_out..j * all_out])
                        .map_err(|e| (e.status(), e.to_string()))
                }
            };
            push_outcome(study, res, outcome);
        }
        start = end;
    }
}

/// Rows one at a time through `Model::evaluate_trajectory`, each ok row's trajectory
/// records (the study's `trajectory_columns`) after its outputs.
fn evaluate_rows(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    rows: Range<u64>,
    res: &mut ChunkResult,
) {
    let np = study.registry.len();
    let all_out = model.outputs().len();
    let times = &study.run.trajectory_times;
    let tcols = trajectory_columns(study, model);
    res.trajectory = Trajectory::new(tcols.len());
    let ncols = model.trajectory_columns().len();
    let mut records: Vec<f64> = Vec::new();
    let mut u = vec![0.0; design.dim()];
    let mut x = vec![0.0; np];
    let mut y = vec![0.0; all_out];
    for i in rows {
        design.point(i, &mut u);
        res.block.push(design.block(i));
        records.clear();
        let outcome = study
            .point(&u, &mut x)
            .map_err(|e| (STATUS_DERIVED, e))
            .and_then(|_| {
                model
                    .evaluate_trajectory(&x, times, &mut y, &mut records)
                    .map_err(|e| (e.status(), e.to_string()))
            });
        for (col, v) in res.params.iter_mut().zip(&x) {
            col.push(*v);
        }
        let ok = outcome.is_ok();
        push_outcome(study, res, outcome.map(|()| y.as_slice()));
        if ok {
            let tr = &mut res.trajectory;
            for (r, &t) in records.chunks_exact(ncols.max(1)).zip(times) {
                tr.sample.push(i);
                tr.t.push(t);
                for (col, &j) in tr.values.iter_mut().zip(&tcols) {
                    col.push(r[j]);
                }
            }
        }
    }
}

/// Where committed chunks go, and which are already there (checkpoints).
pub trait ChunkStore: Sync {
    /// Indices of chunks already committed.
    fn committed(&self) -> std::io::Result<BTreeSet<u64>>;
    /// Commit one chunk atomically.
    fn commit(&self, chunk: &ChunkResult) -> std::io::Result<()>;
}

/// Progress reports (the binary draws them; tests ignore them).
pub trait Observer: Sync {
    fn start(&self, _total_rows: u64, _already_done: u64) {}
    fn advance(&self, _rows: u64) {}
    fn finish(&self) {}
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// Which chunks this run (or shard) covers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    pub total_rows: u64,
    pub chunk: u64,
    pub n_chunks: u64,
    /// Shard K of N, 0-based.
    pub shard: Option<(u64, u64)>,
    /// The chunks this run evaluates.
    pub chunks: Range<u64>,
}

impl Plan {
    /// The plan of `total_rows` rows in chunks of `chunk` rows, for shard K of N or all.
    ///
    /// # Panics
    /// If `chunk` is 0 or the shard is not K < N: callers validate both (the command line,
    /// the study and the manifest refuse them with a message).
    pub fn new(total_rows: u64, chunk: u64, shard: Option<(u64, u64)>) -> Plan {
        assert!(chunk > 0, "a plan needs a chunk size of at least 1");
        let n_chunks = total_rows.div_ceil(chunk);
        // u128: k * n_chunks overflows u64 for large shard counts.
        let cut = |k: u64, n: u64| (k as u128 * n_chunks as u128 / n as u128) as u64;
        let chunks = match shard {
            None => 0..n_chunks,
            Some((k, n)) => {
                assert!(k < n, "shard K/N needs K < N");
                cut(k, n)..cut(k + 1, n)
            }
        };
        Plan {
            total_rows,
            chunk,
            n_chunks,
            shard,
            chunks,
        }
    }

    pub fn rows_of(&self, c: u64) -> Range<u64> {
        let start = c.saturating_mul(self.chunk).min(self.total_rows);
        start..start.saturating_add(self.chunk).min(self.total_rows)
    }

    pub fn rows(&self) -> u64 {
        self.chunks
            .clone()
            .map(|c| self.rows_of(c).end - self.rows_of(c).start)
            .sum()
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub evaluated: u64,
    pub failed: u64,
    /// Rows already committed by an earlier, interrupted run.
    pub resumed: u64,
    /// The chunks those rows are in (their failures were counted by that run).
    pub resumed_chunks: Vec<u64>,
    pub wall: Duration,
}

/// Evaluate every chunk of `plan` not yet committed in `store`, in parallel on the current
/// rayon pool. Failed samples are rows with a status, never an error; an error here is an
/// I/O failure of the store.
pub fn run(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    plan: &Plan,
    store: &dyn ChunkStore,
    observer: &dyn Observer,
) -> std::io::Result<Summary> {
    let started = Instant::now();
    let done = store.committed()?;
    let resumed_chunks: Vec<u64> = plan.chunks.clone().filter(|c| done.contains(c)).collect();
    let resumed: u64 = resumed_chunks
        .iter()
        .map(|&c| plan.rows_of(c).end - plan.rows_of(c).start)
        .sum();
    observer.start(plan.rows(), resumed);
    let failed = AtomicU64::new(0);
    let evaluated = AtomicU64::new(0);
    // The chunk indices are iterated lazily: a plan may have many more than fit in memory.
    plan.chunks
        .clone()
        .into_par_iter()
        .filter(|c| !done.contains(c))
        .try_for_each(|c| -> std::io::Result<()> {
            let rows = plan.rows_of(c);
            let n = rows.end - rows.start;
            let res = evaluate_chunk(study, model, design, c, rows);
            failed.fetch_add(res.failures(), Ordering::Relaxed);
            store.commit(&res)?;
            evaluated.fetch_add(n, Ordering::Relaxed);
            observer.advance(n);
            Ok(())
        })?;
    observer.finish();
    Ok(Summary {
        evaluated: evaluated.into_inner(),
        failed: failed.into_inner(),
        resumed,
        resumed_chunks,
        wall: started.elapsed(),
    })
}

/// The most worker threads a run starts (more only oversubscribe any machine there is).
pub const MAX_THREADS: usize = 1024;

/// The thread count for a run: an explicit request, else the CPUs Slurm gave the task
/// (`SLURM_CPUS_PER_TASK`, then `SLURM_CPUS_ON_NODE`), else all cores; 1 to
/// `MAX_THREADS`.
pub fn thread_count(requested: Option<usize>) -> usize {
    thread_count_unclamped(requested).clamp(1, MAX_THREADS)
}

fn thread_count_unclamped(requested: Option<usize>) -> usize {
    if let Some(n) = requested {
        return n.max(1);
    }
    for var in ["SLURM_CPUS_PER_TASK", "SLURM_CPUS_ON_NODE"] {
        if let Some(n) = std::env::var(var)
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
            && n > 0
        {
            return n;
        }
    }
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The environment that bounds the pools grouser does not build itself to the run's
/// thread count (`thread_count(requested)`): `POLARS_MAX_THREADS` (polars' own pool,
/// sized from it when polars is first used) and `RAYON_NUM_THREADS` (rayon's global
/// pool, used by commands without a pool of their own). Set it at the start of `main`,
/// before any thread exists. A variable the user set to a smaller positive count is kept.
pub fn pool_env(requested: Option<usize>) -> Vec<(&'static str, String)> {
    let n = thread_count(requested);
    ["POLARS_MAX_THREADS", "RAYON_NUM_THREADS"]
        .into_iter()
        .filter(|var| {
            !std::env::var(var)
                .ok()
                .and_then(|v| v.trim().parse::<usize>().ok())
                .is_some_and(|u| u > 0 && u <= n)
        })
        .map(|var| (var, n.to_string()))
        .collect()
}

/// The design rows `rows` mapped to parameter values, without evaluating a model (for
/// `grouser sample`, so that an external model can evaluate them). Rows whose derived
/// parameters fail get the `derived_error` status.
pub fn sample_chunk(
    study: &Study,
    design: &dyn Design,
    index: u64,
    rows: Range<u64>,
) -> ChunkResult {
    let np = study.registry.len();
    let len = (rows.end - rows.start) as usize;
    let mut res = ChunkResult {
        index,
        rows: rows.clone(),
        block: Vec::with_capacity(len),
        params: vec![Vec::with_capacity(len); np],
        outputs: Vec::new(),
        status: Vec::with_capacity(len),
        reason: Vec::with_capacity(len),
        trajectory: Trajectory::default(),
    };
    let mut u = vec![0.0; design.dim()];
    let mut x = vec![0.0; np];
    for i in rows {
        design.point(i, &mut u);
        res.block.push(design.block(i));
        let r = study.point(&u, &mut x);
        for (col, v) in res.params.iter_mut().zip(&x) {
            col.push(*v);
        }
        match r {
            Ok(()) => {
                res.status.push(STATUS_OK);
                res.reason.push(None);
            }
            Err(e) => {
                res.status.push(STATUS_DERIVED);
                res.reason.push(Some(e));
            }
        }
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_chunks() {
        for (rows, chunk, n) in [
            (1000u64, 64u64, 3u64),
            (10, 4, 4),
            (5, 100, 2),
            (4096, 4096, 7),
        ] {
            let full = Plan::new(rows, chunk, None);
            let mut covered = Vec::new();
            for k in 0..n {
                covered.extend(Plan::new(rows, chunk, Some((k, n))).chunks);
            }
            assert_eq!(covered, full.chunks.collect::<Vec<_>>());
            let total: u64 = (0..n)
                .map(|k| Plan::new(rows, chunk, Some((k, n))).rows())
                .sum();
            assert_eq!(total, rows);
        }
    }
}
