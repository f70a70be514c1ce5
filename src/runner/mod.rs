//! The runner: evaluates a study's design in parallel (rayon) in chunks, deterministically,
//! with checkpoints and shards. It knows no file format: finished chunks go to a
//! `ChunkStore` (the checkpoints) and then to a `ChunkSink` (the final files, streamed;
//! both implemented by `output`), progress to an `Observer` (implemented by the binary).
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
use std::collections::BTreeSet;
use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Rows per `Model::evaluate_batch` call in `evaluate_chunk`.
const BATCH: usize = 256;

/// Row status strings, as written in the `status` column.
pub const STATUS_OK: &str = "ok";
pub const STATUS_DERIVED: &str = "derived_error";

/// Every status a row can have: ok, a failed derived parameter, or a model's `Invalid`.
pub const STATUSES: [&str; 4] = [STATUS_OK, STATUS_DERIVED, "invalid_domain", "non_finite"];

/// The static status string equal to `s`, if it is one of `STATUSES`.
pub fn known_status(s: &str) -> Option<&'static str> {
    STATUSES.iter().copied().find(|k| *k == s)
}

/// The evaluated rows of one chunk, column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkResult {
    pub index: u64,
    pub rows: Range<u64>,
    pub block: Vec<Block>,
    /// The registry indices of the parameter columns in `params`, ascending: the varied
    /// and derived parameters (`Study::varying`) for an evaluated chunk, every parameter
    /// for `sample_chunk`. The others are the study's base values in every row.
    pub param_index: Vec<usize>,
    /// One column per entry of `param_index`.
    pub params: Vec<Vec<f64>>,
    /// One column per kept output; NaN where the row failed (its status is not
    /// [`STATUS_OK`]), which the files hold as null ([`ChunkResult::output`]).
    pub outputs: Vec<Vec<f64>>,
    pub status: Vec<&'static str>,
    /// Why each row failed: `Some` exactly where the status is not [`STATUS_OK`] (the
    /// files' `reason` column, null in the ok rows).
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
    /// An empty chunk `index` of `rows` holding the parameters `param_index` and
    /// `n_outputs` output columns.
    pub fn empty(index: u64, rows: Range<u64>, param_index: Vec<usize>, n_outputs: usize) -> Self {
        let len = (rows.end - rows.start) as usize;
        ChunkResult {
            index,
            rows,
            block: Vec::with_capacity(len),
            // Not `vec![Vec::with_capacity(len); k]`: its clones have no capacity.
            params: (0..param_index.len())
                .map(|_| Vec::with_capacity(len))
                .collect(),
            param_index,
            outputs: (0..n_outputs).map(|_| Vec::with_capacity(len)).collect(),
            status: Vec::with_capacity(len),
            reason: Vec::with_capacity(len),
            trajectory: Trajectory::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.status.len()
    }

    pub fn is_empty(&self) -> bool {
        self.status.is_empty()
    }

    pub fn failures(&self) -> u64 {
        self.status.iter().filter(|s| **s != STATUS_OK).count() as u64
    }

    /// The column of parameter `p` (a registry index), if the chunk holds it.
    pub fn param(&self, p: usize) -> Option<&[f64]> {
        self.param_index
            .iter()
            .position(|&q| q == p)
            .map(|j| self.params[j].as_slice())
    }

    /// Row `r`'s whole parameter vector: `base` (the study's base values) with the
    /// columns the chunk holds.
    pub fn row_into(&self, r: usize, base: &[f64], x: &mut [f64]) {
        x.copy_from_slice(base);
        for (&p, col) in self.param_index.iter().zip(&self.params) {
            x[p] = col[r];
        }
    }

    /// Kept output `o` row by row, `None` where the row failed: the column as the files
    /// hold it.
    pub fn output(&self, o: usize) -> impl Iterator<Item = Option<f64>> + '_ {
        self.outputs[o]
            .iter()
            .zip(&self.status)
            .map(|(&y, s)| (*s == STATUS_OK).then_some(y))
    }

    /// Append parameter vector `x`'s held columns.
    fn push_params(&mut self, x: &[f64]) {
        for (col, &p) in self.params.iter_mut().zip(&self.param_index) {
            col.push(x[p]);
        }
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
    let mut res = ChunkResult::empty(index, rows.clone(), study.varying(), study.outputs.len());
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
                col.push(y[k]);
            }
            res.status.push(STATUS_OK);
            res.reason.push(None);
        }
        Err((status, reason)) => {
            for col in res.outputs.iter_mut() {
                col.push(f64::NAN);
            }
            res.status.push(status);
            res.reason.push(Some(reason));
        }
    }
}

/// Append `n` evaluated rows to `res`, their outputs `ys` (row after row, all `all_out`
/// of the model's): the same columns as `push_outcome` row by row, written column by
/// column.
fn push_all_ok(study: &Study, res: &mut ChunkResult, ys: &[f64], all_out: usize, n: usize) {
    if all_out > 0 {
        for (col, &k) in res.outputs.iter_mut().zip(&study.outputs) {
            col.extend(ys[..n * all_out].chunks_exact(all_out).map(|y| y[k]));
        }
    }
    res.status.extend(std::iter::repeat_n(STATUS_OK, n));
    res.reason.extend(std::iter::repeat_n(None, n));
}

/// Rows `BATCH` at a time through `Model::evaluate_batch` (no trajectory records); the
/// rows whose derived parameters failed are left out of the batch.
///
/// Every row's parameters are mapped straight into `xs` (row after row) and go into the
/// chunk's columns column by column; only a batch with a failed row copies its other rows
/// into `ok_xs` for the model. `xs` holds the base values from the start: each batch
/// writes every input and derived parameter (`Study::points_on_base`), and nothing else.
fn evaluate_batched(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    rows: Range<u64>,
    res: &mut ChunkResult,
) {
    let np = study.registry.len();
    let all_out = model.outputs().len();
    let d = design.dim();
    let mut us = vec![0.0; BATCH * d];
    let base = &study.base.values;
    let mut xs_full: Vec<f64> = (0..BATCH).flat_map(|_| base.iter().copied()).collect();
    let mut ok_xs = Vec::new();
    let mut ys = vec![0.0; BATCH * all_out];
    let mut st: Vec<Result<(), Invalid>> = Vec::with_capacity(BATCH);
    let mut mapped: Vec<Result<(), String>> = Vec::with_capacity(BATCH);
    let mut start = rows.start;
    while start < rows.end {
        let end = rows.end.min(start + BATCH as u64);
        let len = (end - start) as usize;
        mapped.clear();
        let us = &mut us[..len * d];
        design.points(start, us);
        res.block.extend((start..end).map(|i| design.block(i)));
        let xs = &mut xs_full[..len * np];
        study.points_on_base(us, d, xs, &mut mapped);
        for (col, &p) in res.params.iter_mut().zip(&res.param_index) {
            col.extend(xs.chunks_exact(np).map(|x| x[p]));
        }
        let all_mapped = mapped.iter().all(Result::is_ok);
        let batch = if all_mapped {
            &xs[..]
        } else {
            ok_xs.clear();
            for (x, m) in xs.chunks_exact(np).zip(&mapped) {
                if m.is_ok() {
                    ok_xs.extend_from_slice(x);
                }
            }
            &ok_xs[..]
        };
        let n = batch.len() / np;
        st.clear();
        st.resize(n, Ok(()));
        model.evaluate_batch(batch, &mut ys[..n * all_out], &mut st);
        if all_mapped && st.iter().all(Result::is_ok) {
            // Every row evaluated (the common case): the kept outputs column by column.
            push_all_ok(study, res, &ys, all_out, n);
            start = end;
            continue;
        }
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
        res.push_params(&x);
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
    /// Commit one chunk atomically (or hand it to a thread that will: `flush` waits), or
    /// leave it out by the store's checkpoint policy: a chunk not committed is recomputed
    /// by a resumed run.
    fn commit(&self, chunk: &ChunkResult) -> std::io::Result<()>;
    /// Wait until every chunk handed to `commit` is committed.
    fn flush(&self) -> std::io::Result<()> {
        Ok(())
    }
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

/// Where committed chunks go next: the final files, streamed in plan order while the run
/// goes on (implemented by `output::Assembly`).
pub trait ChunkSink: Sync {
    /// Take a committed chunk. Called once for every chunk the run evaluates, from any
    /// worker; the chunks arrive in about plan order (the runner hands them out in order),
    /// and a sink may block a worker whose chunk is far ahead of the next one it needs
    /// (bounded memory).
    fn accept(&self, chunk: ChunkResult) -> std::io::Result<()>;
    /// The run stops (a worker met an error): wake every worker waiting in `accept`, for
    /// the chunk it waits for may never come.
    fn abort(&self) {}
}

/// A sink that drops every chunk (a shard, whose chunks are its result).
pub struct Discard;
impl ChunkSink for Discard {
    fn accept(&self, _chunk: ChunkResult) -> std::io::Result<()> {
        Ok(())
    }
}

/// Evaluate every chunk of `plan` not yet committed in `store`, in parallel on the current
/// rayon pool, committing each to `store` and then handing it to `sink`. Failed samples
/// are rows with a status, never an error; an error here is an I/O failure of the store
/// or the sink, and stops every worker.
///
/// The workers take chunk indices from one counter in plan order (not rayon's splitting
/// of the range, which would start the second worker half-way through the plan), so the
/// chunks complete in about plan order and the sink can stream them with a few chunks
/// buffered. The rows do not depend on the order either way.
pub fn run(
    study: &Study,
    model: &dyn Model,
    design: &dyn Design,
    plan: &Plan,
    store: &dyn ChunkStore,
    sink: &dyn ChunkSink,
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
    // The chunk indices are handed out lazily: a plan may have many more than fit in memory.
    let next = AtomicU64::new(plan.chunks.start);
    let stop = AtomicBool::new(false);
    let error: Mutex<Option<std::io::Error>> = Mutex::new(None);
    let work = || {
        while !stop.load(Ordering::Relaxed) {
            let c = next.fetch_add(1, Ordering::Relaxed);
            if c >= plan.chunks.end {
                break;
            }
            if done.contains(&c) {
                continue;
            }
            let rows = plan.rows_of(c);
            let n = rows.end - rows.start;
            let res = evaluate_chunk(study, model, design, c, rows);
            let fails = res.failures();
            let r = store.commit(&res).and_then(|()| sink.accept(res));
            if let Err(e) = r {
                stop.store(true, Ordering::Relaxed);
                // The first error is the one reported (the others only say that the run
                // stopped), then the workers waiting in the sink are woken.
                error
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get_or_insert(e);
                sink.abort();
                break;
            }
            failed.fetch_add(fails, Ordering::Relaxed);
            evaluated.fetch_add(n, Ordering::Relaxed);
            observer.advance(n);
        }
    };
    rayon::scope(|s| {
        for _ in 0..rayon::current_num_threads() {
            s.spawn(|_| work());
        }
    });
    let flushed = store.flush();
    if let Some(e) = error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    flushed?;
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
    let mut res = ChunkResult::empty(index, rows.clone(), (0..np).collect(), 0);
    let mut u = vec![0.0; design.dim()];
    let mut x = vec![0.0; np];
    for i in rows {
        design.point(i, &mut u);
        res.block.push(design.block(i));
        let r = study.point(&u, &mut x);
        res.push_params(&x);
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
    use std::sync::Condvar;

    /// A store whose first commit fails (after the other worker is waiting in the sink).
    struct FailFirst;
    impl ChunkStore for FailFirst {
        fn committed(&self) -> std::io::Result<BTreeSet<u64>> {
            Ok(BTreeSet::new())
        }
        fn commit(&self, c: &ChunkResult) -> std::io::Result<()> {
            if c.index == 0 {
                std::thread::sleep(Duration::from_millis(100));
                return Err(std::io::Error::other("disk full (test)"));
            }
            Ok(())
        }
    }

    /// A sink that, like the assembly, makes a chunk wait for chunk 0.
    #[derive(Default)]
    struct WaitForFirst {
        state: Mutex<(bool, bool)>, // (chunk 0 arrived, aborted)
        wake: Condvar,
    }
    impl ChunkSink for WaitForFirst {
        fn accept(&self, c: ChunkResult) -> std::io::Result<()> {
            let mut st = self.state.lock().unwrap();
            if c.index == 0 {
                st.0 = true;
                self.wake.notify_all();
            }
            while !st.0 && !st.1 {
                st = self.wake.wait(st).unwrap();
            }
            if st.1 {
                return Err(std::io::Error::other("the run stopped"));
            }
            Ok(())
        }
        fn abort(&self) {
            self.state.lock().unwrap().1 = true;
            self.wake.notify_all();
        }
    }

    #[test]
    fn a_failed_commit_stops_the_run_and_wakes_the_waiting_workers() {
        let text = "[study]\nname = \"t\"\nseed = 1\n[model]\nname = \"ishigami\"\n[base]\nvalues = { x1 = 0.0, x2 = 0.0, x3 = 0.0 }\n[vary]\nx1 = { dist = \"uniform\", low = -1.0, high = 1.0 }\n[design]\nkind = \"monte-carlo\"\nn = 64\n";
        let study = crate::study::parse(std::path::Path::new("t.toml"), text).unwrap();
        let model = study.model.build();
        let design = study.build_design().unwrap();
        let plan = Plan::new(64, 8, None);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        // Without the sink's `abort`, the worker holding chunk 1 would wait for chunk 0
        // for ever.
        let r = pool.install(|| {
            run(
                &study,
                model.as_ref(),
                design.as_ref(),
                &plan,
                &FailFirst,
                &WaitForFirst::default(),
                &Silent,
            )
        });
        let e = r.expect_err("the commit error ends the run");
        assert_eq!(e.to_string(), "disk full (test)");
    }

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
