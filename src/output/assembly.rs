//! Streamed assembly of a run's final files (`samples.parquet`, `trajectories.parquet`):
//! the chunks go into the files in plan order while the run goes on, from memory as the
//! workers finish them, or from their checkpoint files for the chunks an earlier run (or
//! a shard) committed. One pass, no read-back of fresh chunks, memory bounded by a few
//! chunks and one row group.
//!
//! Each column gets the encoding that fits what it holds, chosen from the study, not by
//! polars' per-column trial (a distinct-count estimate, then a trial dictionary, for
//! every float column): the parameters the study keeps at their base value are written
//! as a one-entry dictionary (a few bytes per row group), the labels (`block`, `status`,
//! `reason`) as dictionaries, `sample` delta-encoded, and the varied inputs and outputs
//! plain. Nothing is compressed: the plain columns are random doubles (zstd saved 7 % on
//! them at the cost of a pass over every byte), and the others are already a few bytes.
//! Pages keep their min/max and null-count statistics. Row groups hold `ROW_GROUP` rows,
//! whatever the chunk size: the files do not depend on the chunking, the thread count or
//! the shard split.

use super::ROW_GROUP;
use super::checkpoint::{self, Expected, chunk_path};
pub(crate) use super::writer::{Columns, TableWriter};
use super::writer::{dict_f64, dict_str};
use crate::model::Model;
use crate::runner::analyze::Implausible;
use crate::runner::{ChunkResult, ChunkSink, Plan, STATUS_OK, Trajectory, known_status};
use crate::sampling::designs::{Block, Design};
use crate::study::Study;
use polars_arrow::array::PrimitiveArray;
use polars_arrow::bitmap::Bitmap;
use polars_core::prelude::{DataFrame, DataType};
use polars_parquet::write::Encoding;
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex, MutexGuard};

/// Rows of a samples table, borrowed: sample ids from `first` on.
pub(crate) struct SampleRows<'a> {
    pub first: u64,
    pub block: &'a [Block],
    /// The study's varying parameters (`Study::varying`), one column each (owned where
    /// the rows are written once: the arrays take them over).
    pub params: Vec<Cow<'a, [f64]>>,
    /// The kept outputs, one column each: NaN in the rows that failed, null in the file.
    pub outputs: Vec<Cow<'a, [f64]>>,
    pub status: &'a [&'static str],
    pub reason: &'a [Option<String>],
}

impl<'a> SampleRows<'a> {
    pub(crate) fn of(ch: &'a ChunkResult) -> Self {
        SampleRows {
            first: ch.rows.start,
            block: &ch.block,
            params: ch
                .params
                .iter()
                .map(|c| Cow::Borrowed(c.as_slice()))
                .collect(),
            outputs: ch
                .outputs
                .iter()
                .map(|c| Cow::Borrowed(c.as_slice()))
                .collect(),
            status: &ch.status,
            reason: &ch.reason,
        }
    }

    fn len(&self) -> usize {
        self.status.len()
    }
}

/// The columns of a samples table: `sample`, `block`, the parameters (every one in the
/// final file, the varying ones in a chunk file), the kept outputs, `status`, `reason`.
pub(crate) struct SamplesTable<'a> {
    study: &'a Study,
    varying: Vec<usize>,
    /// Every parameter (the final file), or only the varying ones (a chunk file).
    all_params: bool,
    pub(crate) columns: Vec<(String, DataType)>,
}

impl<'a> SamplesTable<'a> {
    pub(crate) fn new(study: &'a Study, model: &dyn Model, all_params: bool) -> Self {
        let varying = study.varying();
        let mut columns: Vec<(String, DataType)> = vec![
            ("sample".into(), DataType::UInt64),
            ("block".into(), DataType::String),
        ];
        for (p, spec) in study.registry.specs.iter().enumerate() {
            if all_params || varying.contains(&p) {
                columns.push((spec.column(), DataType::Float64));
            }
        }
        for &k in &study.outputs {
            columns.push((model.outputs()[k].column(), DataType::Float64));
        }
        columns.push(("status".into(), DataType::String));
        columns.push(("reason".into(), DataType::String));
        SamplesTable {
            study,
            varying,
            all_params,
            columns,
        }
    }

    pub(crate) fn arrays(&self, rows: SampleRows) -> Columns {
        let n = rows.len();
        let mut c = Columns::default();
        c.ids((rows.first..rows.first + n as u64).collect());
        // One block in every row (a whole Monte Carlo design): a constant column.
        if let Some(b0) = rows.block.first()
            && rows.block.iter().all(|b| b == b0)
        {
            c.constant_label(Some(&b0.label()));
        } else {
            c.push(block_array(rows.block), Encoding::RleDictionary);
        }
        let mut varied = rows.params.into_iter();
        for (q, &base) in self.study.base.values.iter().enumerate() {
            if self.varying.contains(&q) {
                c.f64s(varied.next().expect("one column per varying parameter"));
            } else if self.all_params {
                c.constant(base);
            }
        }
        // The outputs are null exactly in the rows that failed: one mask for all of them.
        let valid =
            rows.status.iter().any(|s| *s != STATUS_OK).then(|| {
                Bitmap::from_trusted_len_iter(rows.status.iter().map(|s| *s == STATUS_OK))
            });
        for col in rows.outputs {
            c.opt_f64s(col, valid.as_ref());
        }
        if valid.is_none() {
            // No row failed: every status is ok and every reason null (a reason is given
            // exactly where a row failed).
            debug_assert!(rows.reason.iter().all(Option::is_none));
            c.constant_label(Some(STATUS_OK));
            c.constant_label(None);
        } else {
            c.labels(rows.status.iter().map(|s| Some(*s)));
            c.labels(rows.reason.iter().map(|r| r.as_deref()));
        }
        c
    }
}

/// The `block` column of rows with more than one block: labels formatted once per
/// distinct block, not once per row.
fn block_array(blocks: &[Block]) -> Box<dyn polars_arrow::array::Array> {
    let mut keys: HashMap<Block, u32> = HashMap::new();
    let mut names: Vec<String> = Vec::new();
    let mut last: Option<(Block, u32)> = None;
    let block = blocks
        .iter()
        .map(|b| {
            // Runs of one block (a Saltelli matrix) skip the map.
            if let Some((lb, k)) = last
                && lb == *b
            {
                return Some(k);
            }
            let k = *keys.entry(*b).or_insert_with(|| {
                names.push(b.label());
                names.len() as u32 - 1
            });
            last = Some((*b, k));
            Some(k)
        })
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    dict_str(block, &names)
}

/// The columns of a trajectory table: `sample`, `t_s` and the study's trajectory columns.
pub(crate) fn trajectory_columns(study: &Study, model: &dyn Model) -> Vec<(String, DataType)> {
    let specs = model.trajectory_columns();
    let mut cols: Vec<(String, DataType)> = vec![
        ("sample".into(), DataType::UInt64),
        ("t_s".into(), DataType::Float64),
    ];
    for j in crate::runner::trajectory_columns(study, model) {
        cols.push((specs[j].column(), DataType::Float64));
    }
    cols
}

/// The arrays of trajectory records: the record times as a dictionary of the study's
/// times (by position), the states plain.
pub(crate) fn trajectory_arrays(
    times: &[f64],
    sample: Cow<[u64]>,
    t: &[f64],
    values: Vec<Cow<[f64]>>,
) -> Columns {
    let mut c = Columns::default();
    c.push(
        PrimitiveArray::<u64>::from_vec(sample.into_owned()).boxed(),
        Encoding::DeltaBinaryPacked,
    );
    let mut extra: Vec<f64> = Vec::new();
    let keys: Vec<u32> = t
        .iter()
        .map(
            |t| match times.iter().position(|u| u.to_bits() == t.to_bits()) {
                Some(k) => k as u32,
                None => {
                    extra.push(*t);
                    (times.len() + extra.len() - 1) as u32
                }
            },
        )
        .collect();
    let mut dict = times.to_vec();
    dict.extend(extra);
    c.push(dict_f64(keys, dict), Encoding::RleDictionary);
    for col in values {
        c.f64s(col);
    }
    c
}

/// The first `n` elements of `v`, removed from it.
fn head<T>(v: &mut Vec<T>, n: usize) -> Vec<T> {
    let rest = v.split_off(n);
    std::mem::replace(v, rest)
}

/// Rows waiting for a full row group of `samples.parquet`.
#[derive(Default)]
struct PendingSamples {
    sample: Vec<u64>,
    block: Vec<Block>,
    /// The study's varying parameters (`Study::varying`), one column each.
    params: Vec<Vec<f64>>,
    outputs: Vec<Vec<f64>>,
    status: Vec<&'static str>,
    reason: Vec<Option<String>>,
}

impl PendingSamples {
    fn len(&self) -> usize {
        self.sample.len()
    }

    fn push(&mut self, ch: ChunkResult) {
        if self.sample.is_empty() {
            // Room for a row group (or this chunk), so that the columns grow without
            // being copied; `take` hands a full row group over whole.
            let cap = ROW_GROUP.max(ch.len());
            self.sample.reserve(cap);
            self.block.reserve(cap);
            self.params = (0..ch.params.len())
                .map(|_| Vec::with_capacity(cap))
                .collect();
            self.outputs = (0..ch.outputs.len())
                .map(|_| Vec::with_capacity(cap))
                .collect();
            self.status.reserve(cap);
            self.reason.reserve(cap);
        }
        self.sample.extend(ch.rows.clone());
        self.block.extend(ch.block);
        for (p, c) in self.params.iter_mut().zip(ch.params) {
            p.extend(c);
        }
        for (p, c) in self.outputs.iter_mut().zip(ch.outputs) {
            p.extend(c);
        }
        self.status.extend(ch.status);
        self.reason.extend(ch.reason);
    }

    /// Take the first `n` rows.
    fn take(&mut self, n: usize) -> PendingSamples {
        if n == self.len() {
            return std::mem::take(self);
        }
        PendingSamples {
            sample: head(&mut self.sample, n),
            block: head(&mut self.block, n),
            params: self.params.iter_mut().map(|c| head(c, n)).collect(),
            outputs: self.outputs.iter_mut().map(|c| head(c, n)).collect(),
            status: head(&mut self.status, n),
            reason: head(&mut self.reason, n),
        }
    }
}

/// Rows waiting for a full row group of `trajectories.parquet`.
#[derive(Default)]
struct PendingTraj {
    sample: Vec<u64>,
    t: Vec<f64>,
    values: Vec<Vec<f64>>,
}

impl PendingTraj {
    fn push(&mut self, tr: Trajectory) {
        self.sample.extend(tr.sample);
        self.t.extend(tr.t);
        if self.values.is_empty() {
            self.values = vec![Vec::new(); tr.values.len()];
        }
        for (p, c) in self.values.iter_mut().zip(tr.values) {
            p.extend(c);
        }
    }

    fn take(&mut self, n: usize) -> PendingTraj {
        PendingTraj {
            sample: head(&mut self.sample, n),
            t: head(&mut self.t, n),
            values: self.values.iter_mut().map(|c| head(c, n)).collect(),
        }
    }
}

/// Column `name` of a checkpoint frame (`what`: "" or "trajectory ", for the message).
fn frame_column<'d>(
    df: &'d DataFrame,
    name: &str,
    what: &str,
) -> Result<&'d polars_core::prelude::Column, String> {
    df.column(name)
        .map_err(|_| format!("its {what}file has no column `{name}`"))
}

/// The float64 column `name` of a checkpoint frame, nulls kept.
fn floats(df: &DataFrame, name: &str, what: &str) -> Result<Vec<Option<f64>>, String> {
    Ok(frame_column(df, name, what)?
        .f64()
        .map_err(|_| format!("its {what}column `{name}` is not float64"))?
        .iter()
        .collect())
}

fn nan_if_null(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// What the assembly counted while it wrote the rows.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    pub failed: u64,
    pub valid: u64,
    /// Per kept output, the rows the model calls physically impossible.
    pub implausible: Vec<Implausible>,
}

impl Tally {
    /// Add another chunk's counts (in any order: the first row is the smallest).
    fn add(&mut self, other: Tally) {
        self.failed += other.failed;
        self.valid += other.valid;
        for i in other.implausible {
            match self.implausible.iter_mut().find(|a| a.output == i.output) {
                Some(a) => {
                    a.rows += i.rows;
                    a.first_row = a.first_row.min(i.first_row);
                }
                None => self.implausible.push(i),
            }
        }
    }
}

/// A full row group waiting for the writer.
enum Group {
    Samples(PendingSamples),
    Traj(PendingTraj),
}

/// Full row groups a worker may leave for the writer before it waits for room: two
/// row groups of `samples.parquet` (about 10 MB each for a study like mc2).
const READY_MAX: usize = 2;

struct State {
    next: u64,
    buffer: BTreeMap<u64, ChunkResult>,
    /// The writers; taken out of the state by the worker that writes `ready` (outside
    /// the lock), and back when it is done.
    samples: Option<TableWriter>,
    traj: Option<TableWriter>,
    pending: PendingSamples,
    pending_traj: PendingTraj,
    /// Full row groups in file order (each file's in its order), for the writer.
    ready: VecDeque<Group>,
    /// A worker is writing `ready` out: the others leave their row groups to it.
    writing: bool,
    /// The first error: every later call reports it.
    error: Option<String>,
    tally: Tally,
}

/// The streamed assembly of one run's (or merge's) final files: a `ChunkSink`.
pub struct Assembly<'a> {
    study: &'a Study,
    model: &'a dyn Model,
    design: &'a dyn Design,
    plan: Plan,
    dirs: Vec<PathBuf>,
    /// The chunks read from their checkpoint files instead of arriving from the run.
    from_disk: BTreeSet<u64>,
    /// How far ahead of the next chunk a worker's chunk may be before it waits.
    window: u64,
    varying: Vec<usize>,
    table: SamplesTable<'a>,
    state: Mutex<State>,
    wake: Condvar,
}

impl<'a> Assembly<'a> {
    /// Start the assembly of `plan` into `root` (`samples.parquet`, and
    /// `trajectories.parquet` when the study records trajectories), under temporary
    /// names until `finish`. `from_disk`: the chunks to read from their checkpoint files
    /// in `dirs`; every other chunk must arrive through `accept`.
    #[allow(clippy::too_many_arguments)]
    pub fn create(
        study: &'a Study,
        model: &'a dyn Model,
        design: &'a dyn Design,
        plan: &Plan,
        root: &Path,
        dirs: Vec<PathBuf>,
        from_disk: BTreeSet<u64>,
        threads: usize,
    ) -> io::Result<Self> {
        let rows = plan.total_rows;
        let varying = study.varying();
        let table = SamplesTable::new(study, model, true);
        let samples = TableWriter::create(
            &root.join("samples.parquet"),
            &table.columns,
            Some(super::study_metadata_with_text(study, model, rows)),
            false,
        )?;
        let traj = if study.run.trajectory_times.is_empty() {
            None
        } else {
            Some(TableWriter::create(
                &root.join("trajectories.parquet"),
                &trajectory_columns(study, model),
                Some(super::study_metadata(study, model, rows)),
                false,
            )?)
        };
        Ok(Assembly {
            study,
            model,
            design,
            plan: plan.clone(),
            dirs,
            from_disk,
            window: 4 * threads.max(1) as u64,
            varying,
            table,
            state: Mutex::new(State {
                next: plan.chunks.start,
                buffer: BTreeMap::new(),
                samples: Some(samples),
                traj,
                pending: PendingSamples::default(),
                pending_traj: PendingTraj::default(),
                ready: VecDeque::new(),
                writing: false,
                error: None,
                tally: Tally::default(),
            }),
            wake: Condvar::new(),
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Write every chunk that is next in plan order: buffered, or on disk. `parallel`:
    /// read chunks from disk on the current rayon pool; only where no worker of the run
    /// can be waiting for this lock (`finish`): a rayon thread waiting for its parallel
    /// reads may pick up another task of the pool, and a worker's `accept` there would
    /// wait for the lock this thread holds.
    ///
    /// Full row groups go to `ready`; the drain stops while `READY_MAX` of them wait
    /// there (memory bounded: the writer drains again after each row group it writes).
    fn drain(&self, st: &mut State, parallel: bool) -> io::Result<()> {
        while st.next < self.plan.chunks.end && st.ready.len() < READY_MAX {
            let c = st.next;
            if !st.buffer.contains_key(&c) && self.from_disk.contains(&c) {
                if parallel {
                    self.prefetch(st, c)?;
                } else {
                    let ch = self.load(c)?;
                    st.tally.add(self.count(&ch));
                    st.buffer.insert(c, ch);
                }
            }
            let Some(ch) = st.buffer.remove(&c) else {
                break;
            };
            self.write_chunk(st, ch);
            st.next += 1;
        }
        Ok(())
    }

    /// Read the chunks from `c` on that come from disk (up to `window` of them, in
    /// parallel on the current rayon pool: each is read, hashed and decoded), count them
    /// and buffer them.
    fn prefetch(&self, st: &mut State, c: u64) -> io::Result<()> {
        use rayon::prelude::*;
        let end = self.plan.chunks.end.min(c + self.window.max(1));
        let todo: Vec<u64> = (c..end)
            .take_while(|k| self.from_disk.contains(k) && !st.buffer.contains_key(k))
            .collect();
        let loaded: Vec<ChunkResult> = todo
            .par_iter()
            .map(|&k| self.load(k))
            .collect::<io::Result<_>>()?;
        for ch in loaded {
            st.tally.add(self.count(&ch));
            st.buffer.insert(ch.index, ch);
        }
        Ok(())
    }

    /// Add chunk `ch` to the row groups being filled; full ones go to `ready`.
    fn write_chunk(&self, st: &mut State, mut ch: ChunkResult) {
        let tr = std::mem::take(&mut ch.trajectory);
        st.pending.push(ch);
        while st.pending.len() >= ROW_GROUP {
            let head = st.pending.take(ROW_GROUP);
            st.ready.push_back(Group::Samples(head));
        }
        if !self.study.run.trajectory_times.is_empty() {
            st.pending_traj.push(tr);
            while st.pending_traj.sample.len() >= ROW_GROUP {
                let head = st.pending_traj.take(ROW_GROUP);
                st.ready.push_back(Group::Traj(head));
            }
        }
    }

    /// Write the `ready` row groups in order, with the lock released while each is
    /// encoded and written (so that the other workers hand over their chunks and go on),
    /// unless another worker is writing them already: it takes these too, for it stops
    /// only when it finds `ready` empty under the lock. The first error stops the run.
    fn write_ready<'g>(
        &'g self,
        mut st: MutexGuard<'g, State>,
    ) -> (MutexGuard<'g, State>, io::Result<()>) {
        if st.writing || st.ready.is_empty() {
            return (st, Ok(()));
        }
        st.writing = true;
        let mut samples = st.samples.take().expect("samples writer open until finish");
        let mut traj = st.traj.take();
        let mut r = Ok(());
        while st.error.is_none()
            && let Some(group) = st.ready.pop_front()
        {
            drop(st);
            r = self.write_group(&mut samples, traj.as_mut(), group);
            st = self.lock();
            // The chunks a drain left for want of room (chunks from disk, in a resume).
            r = r.and_then(|()| self.drain(&mut st, false));
            // A worker may wait for room in `ready`.
            self.wake.notify_all();
            if let Err(e) = &r {
                st.error.get_or_insert_with(|| e.to_string());
                break;
            }
        }
        st.samples = Some(samples);
        st.traj = traj;
        st.writing = false;
        self.wake.notify_all();
        (st, r)
    }

    fn write_group(
        &self,
        samples: &mut TableWriter,
        traj: Option<&mut TableWriter>,
        group: Group,
    ) -> io::Result<()> {
        match group {
            Group::Samples(p) => self.write_samples(samples, p),
            Group::Traj(p) => self.write_traj(
                traj.expect("trajectory writer open while trajectories are recorded"),
                p,
            ),
        }
    }

    /// Count the chunk's failures and the rows the model calls physically impossible
    /// (before taking the lock for a chunk that arrives from a worker: in parallel).
    fn count(&self, ch: &ChunkResult) -> Tally {
        let ok: Vec<bool> = ch.status.iter().map(|s| *s == STATUS_OK).collect();
        let valid = ok.iter().filter(|&&k| k).count() as u64;
        let mut t = Tally {
            valid,
            failed: ok.len() as u64 - valid,
            ..Tally::default()
        };
        // Row r's parameters: the base values, with the chunk's columns set per row (the
        // same columns in every row, so the others stay the base values).
        let mut x = self.study.base.values.clone();
        let row = |r: usize, x: &mut [f64]| {
            for (&p, col) in ch.param_index.iter().zip(&ch.params) {
                x[p] = col[r];
            }
        };
        // The kept outputs the model checks at all, column by column.
        for (o, &k) in self.study.outputs.iter().enumerate() {
            if !self.model.checks_plausibility(k) {
                continue;
            }
            let mut found: Option<Implausible> = None;
            self.model
                .implausible_column(k, &ch.outputs[o], &ok, &mut x, &row, &mut |r, why| {
                    found
                        .get_or_insert(Implausible {
                            output: self.model.outputs()[k].key.to_string(),
                            rows: 0,
                            of: 0,
                            first_row: ch.rows.start + r as u64,
                            reason: why,
                        })
                        .rows += 1;
                });
            t.implausible.extend(found);
        }
        t
    }

    fn write_samples(&self, w: &mut TableWriter, p: PendingSamples) -> io::Result<()> {
        let rows = SampleRows {
            first: p.sample.first().copied().unwrap_or(0),
            block: &p.block,
            params: p.params.into_iter().map(Cow::Owned).collect(),
            outputs: p.outputs.into_iter().map(Cow::Owned).collect(),
            status: &p.status,
            reason: &p.reason,
        };
        let n = rows.len();
        let cols = self.table.arrays(rows);
        w.write(n, cols)
    }

    fn write_traj(&self, w: &mut TableWriter, p: PendingTraj) -> io::Result<()> {
        let times = &self.study.run.trajectory_times;
        let n = p.sample.len();
        let values = p.values.into_iter().map(Cow::Owned).collect();
        let cols = trajectory_arrays(times, Cow::Owned(p.sample), &p.t, values);
        w.write(n, cols)
    }

    /// Read chunk `c` from its checkpoint files (verified against its commit record).
    fn load(&self, c: u64) -> io::Result<ChunkResult> {
        let traj = !self.study.run.trajectory_times.is_empty();
        let dir = self
            .dirs
            .iter()
            .find(|d| chunk_path(d, c).exists())
            .ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::NotFound,
                    format!(
                        "chunk {c} is missing from {}",
                        self.dirs
                            .iter()
                            .map(|d| d.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
        let want = Expected {
            rows: self.plan.rows_of(c),
            chunk_size: self.plan.chunk,
            study_hash: &self.study.hash,
            traj,
        };
        let damaged = |why: String| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "chunk {c} ({}) is damaged: {why}; rerun the same command: it moves the damaged chunk aside and recomputes it",
                    chunk_path(dir, c).display()
                ),
            )
        };
        let v = checkpoint::verify(dir, c, &want).map_err(damaged)?;
        let mut ch = self.chunk_of_frame(c, &v.samples).map_err(damaged)?;
        if let Some(t) = &v.trajectories {
            ch.trajectory = self.trajectory_of_frame(t).map_err(damaged)?;
        }
        Ok(ch)
    }

    fn chunk_of_frame(&self, c: u64, df: &DataFrame) -> Result<ChunkResult, String> {
        let rows = self.plan.rows_of(c);
        let mut ch = ChunkResult::empty(
            c,
            rows.clone(),
            self.varying.clone(),
            self.study.outputs.len(),
        );
        ch.block = rows.clone().map(|i| self.design.block(i)).collect();
        let f64s = |name: &str| floats(df, name, "");
        for (j, &p) in self.varying.iter().enumerate() {
            let name = self.study.registry.specs[p].column();
            ch.params[j] = f64s(&name)?.into_iter().map(nan_if_null).collect();
        }
        for (o, &k) in self.study.outputs.iter().enumerate() {
            ch.outputs[o] = f64s(&self.model.outputs()[k].column())?
                .into_iter()
                .map(nan_if_null)
                .collect();
        }
        let strs = |name: &str| -> Result<Vec<Option<String>>, String> {
            let col = frame_column(df, name, "")?
                .str()
                .map_err(|_| format!("its column `{name}` is not a string column"))?;
            Ok(col.iter().map(|v| v.map(str::to_string)).collect())
        };
        for s in strs("status")? {
            let s = s.unwrap_or_default();
            ch.status
                .push(known_status(&s).ok_or_else(|| format!("it has an unknown status `{s}`"))?);
        }
        ch.reason = strs("reason")?;
        Ok(ch)
    }

    fn trajectory_of_frame(&self, df: &DataFrame) -> Result<Trajectory, String> {
        let what = "trajectory ";
        let sample = frame_column(df, "sample", what)?
            .u64()
            .map_err(|_| "its trajectory `sample` is not an unsigned integer column")?
            .iter()
            .map(|v| v.unwrap_or(0))
            .collect();
        let f = |name: &str| -> Result<Vec<f64>, String> {
            Ok(floats(df, name, what)?
                .into_iter()
                .map(nan_if_null)
                .collect())
        };
        let specs = self.model.trajectory_columns();
        let values = crate::runner::trajectory_columns(self.study, self.model)
            .into_iter()
            .map(|j| f(&specs[j].column()))
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Trajectory {
            sample,
            t: f("t_s")?,
            values,
        })
    }

    /// Write the chunks still to come from disk, the last row groups and the footers, and
    /// rename the files into place. Every chunk of the plan must have been written.
    pub fn finish(&self) -> io::Result<Tally> {
        let mut guard = self.lock();
        let st = &mut *guard;
        if let Some(e) = &st.error {
            return Err(io::Error::other(e.clone()));
        }
        // Every worker has returned: nobody writes `ready` but this thread now.
        assert!(!st.writing, "the run's workers have returned");
        let mut samples = st.samples.take().expect("samples writer open until finish");
        let mut traj = st.traj.take();
        loop {
            self.drain(st, true)?;
            if st.ready.is_empty() {
                break;
            }
            while let Some(group) = st.ready.pop_front() {
                self.write_group(&mut samples, traj.as_mut(), group)?;
            }
        }
        if st.next < self.plan.chunks.end {
            return Err(io::Error::other(format!(
                "the assembly stopped at chunk {} of {}: it never arrived",
                st.next, self.plan.chunks.end
            )));
        }
        let rest = std::mem::take(&mut st.pending);
        if rest.len() > 0 {
            self.write_samples(&mut samples, rest)?;
        }
        let rest = std::mem::take(&mut st.pending_traj);
        if let Some(t) = traj.as_mut()
            && !rest.sample.is_empty()
        {
            self.write_traj(t, rest)?;
        }
        if let Some(t) = traj {
            t.commit()?;
        }
        samples.commit()?;
        let mut tally = std::mem::take(&mut st.tally);
        // Implausible rows in the order of the kept outputs.
        let order = |i: &Implausible| {
            self.study
                .outputs
                .iter()
                .position(|&k| self.model.outputs()[k].key == i.output)
        };
        tally.implausible.sort_by_key(order);
        for i in &mut tally.implausible {
            i.of = tally.valid;
        }
        Ok(tally)
    }
}

impl ChunkSink for Assembly<'_> {
    fn abort(&self) {
        let mut st = self.lock();
        st.error
            .get_or_insert_with(|| "the run stopped on an error".to_string());
        self.wake.notify_all();
    }

    fn accept(&self, chunk: ChunkResult) -> io::Result<()> {
        let c = chunk.index;
        let counts = self.count(&chunk);
        let mut st = self.lock();
        st.tally.add(counts);
        loop {
            if let Some(e) = &st.error {
                return Err(io::Error::other(e.clone()));
            }
            if let Err(e) = self.drain(&mut st, false) {
                st.error = Some(e.to_string());
                self.wake.notify_all();
                return Err(e);
            }
            // Wait while the chunk is far ahead of the next one, or while enough row
            // groups wait for the writer (memory bounded either way); with nobody
            // writing them, write them first.
            if c <= st.next + self.window && st.ready.len() < READY_MAX {
                break;
            }
            if !st.writing && !st.ready.is_empty() {
                let (guard, r) = self.write_ready(st);
                st = guard;
                r?;
                continue;
            }
            st = self.wake.wait(st).unwrap_or_else(|p| p.into_inner());
        }
        st.buffer.insert(c, chunk);
        if let Err(e) = self.drain(&mut st, false) {
            st.error = Some(e.to_string());
            self.wake.notify_all();
            return Err(e);
        }
        self.wake.notify_all();
        let (_st, r) = self.write_ready(st);
        r
    }
}
