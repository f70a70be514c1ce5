//! Parquet output (through polars; the only module that knows polars): checkpoint chunk
//! files committed atomically, the final `samples.parquet` / `trajectories.parquet`
//! streamed from the chunks in plan order (`assembly`) with row groups that do not depend
//! on the chunk size, the run manifest that guards resumes, and `local.parquet`.
//!
//! The schema is a documented boundary (`docs/output.md`): column names carry units, the
//! file's key-value metadata carries the study text, its hash, the grouser version, the
//! seed and the model options. Nothing about a particular run (wall time, host, threads)
//! goes into a Parquet file: that is the run log's job, so the bytes depend only on the
//! study.

pub mod assembly;
pub mod checkpoint;
pub mod files;
pub mod global;
pub mod lock;
pub mod summary;
pub mod table;
pub mod tables;
pub mod timeline;
mod writer;

use crate::model::Model;
use crate::runner::{ChunkResult, ChunkStore, Plan};
use crate::study::Study;
use checkpoint::{ChunkRecord, Expected, chunk_path, record_path, traj_path};
use files::{TempFile, io_at, io_kind_at};
use polars_core::prelude::*;
use polars_io::prelude::*;
use std::borrow::Cow;
use std::collections::BTreeSet;
use std::fs::{self, File};
use std::io;
use std::path::{Path, PathBuf};

/// Rows per row group of the assembled files (a constant, so the bytes do not depend on
/// the run's chunk size).
pub const ROW_GROUP: usize = 65_536;

/// The grouser version written into every file.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A column of one value per row: `f` applied to each of `rows`.
pub(crate) fn column<R, T>(name: &str, rows: &[R], f: impl Fn(&R) -> T) -> Column
where
    Series: NamedFrom<Vec<T>, [T]>,
{
    Column::new(name.into(), rows.iter().map(f).collect::<Vec<T>>())
}

/// Write `cols` (each `height` rows) to `path` atomically with `metadata`: every tidy table
/// of the analyses goes through here.
pub(crate) fn write_columns(
    path: &Path,
    height: usize,
    cols: Vec<Column>,
    metadata: Vec<(String, String)>,
) -> io::Result<()> {
    let mut df = DataFrame::new(height, cols).map_err(pl)?;
    write_atomic(path, &mut df, Some(metadata))
}

fn pl(e: PolarsError) -> io::Error {
    io::Error::other(e.to_string())
}

/// The JSON document of a study's metadata (key `grouser.json`, and inside
/// `PANDAS_ATTRS` so that pandas puts it in `DataFrame.attrs["grouser"]`): the study file
/// as JSON, the model and its options, the design, and a map from each parameter and
/// output key to its column name and unit (`h_g` -> `h_g_m`, `m`). See docs/output.md.
pub fn study_json(study: &Study, model: &dyn Model, rows: u64) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let num = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
    let file: Value = study.file_as_json();
    let mut params = Map::new();
    for (i, p) in study.registry.specs.iter().enumerate() {
        let mut e = Map::new();
        e.insert("column".into(), p.column().into());
        e.insert("unit".into(), p.unit.into());
        e.insert("symbol".into(), p.symbol.into());
        e.insert("name".into(), p.name.into());
        e.insert("base".into(), num(study.base.values[i]));
        let role = if let Some(inp) = study.inputs.iter().find(|x| x.param == i) {
            e.insert("distribution".into(), distribution_json(&inp.dist));
            // `unit = "mm"` under [vary]: the distribution above is in SI, converted once.
            if let Some((u, factor)) = &inp.given_unit {
                e.insert(
                    "given_unit".into(),
                    json!({"unit": u, "factor_to_si": num(*factor)}),
                );
            }
            "varied"
        } else if let Some(d) = study.derived.iter().find(|d| d.param == i) {
            e.insert("expression".into(), d.expr.clone().into());
            "derived"
        } else {
            "fixed"
        };
        e.insert("role".into(), role.into());
        params.insert(p.key.into(), Value::Object(e));
    }
    let mut outputs = Map::new();
    for &k in &study.outputs {
        let o = model.outputs()[k];
        outputs.insert(
            o.key.into(),
            json!({"column": o.column(), "unit": o.unit, "description": o.description}),
        );
    }
    let mut options = Map::new();
    for (k, v) in model.options() {
        let val = if let Ok(b) = v.parse::<bool>() {
            Value::Bool(b)
        } else if let Ok(i) = v.parse::<i64>() {
            Value::from(i)
        } else if let Ok(x) = v.parse::<f64>() {
            num(x)
        } else {
            Value::String(v)
        };
        options.insert(k.into(), val);
    }
    let mut design = file
        .get("design")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    design.insert("kind".into(), study.design.kind().into());
    design.insert("rows".into(), rows.into());
    json!({
        "format": "grouser-metadata-1",
        "grouser_version": VERSION,
        "study": {
            "name": study.name,
            "description": study.description,
            "hash": study.hash,
            "seed": study.seed,
            "file": file,
        },
        "model": {"name": model.name(), "options": options, "description": model.describe_options()},
        "design": design,
        "varied": study.inputs.iter().map(|i| study.registry.specs[i.param].key).collect::<Vec<_>>(),
        "kept_outputs": study.outputs.iter().map(|&k| model.outputs()[k].key).collect::<Vec<_>>(),
        "parameters": params,
        "outputs": outputs,
    })
}

/// A distribution as JSON, with the study file's spelling of its fields.
fn distribution_json(d: &crate::sampling::distributions::Distribution) -> serde_json::Value {
    use crate::sampling::distributions::Distribution as D;
    use serde_json::json;
    let f = |v: f64| serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into);
    match *d {
        D::Constant { value } => json!({"dist": "constant", "value": f(value)}),
        D::Uniform { low, high } => json!({"dist": "uniform", "low": f(low), "high": f(high)}),
        D::Normal { mean, sd } => json!({"dist": "normal", "mean": f(mean), "sd": f(sd)}),
        D::TruncatedNormal {
            mean,
            sd,
            low,
            high,
        } => {
            json!({"dist": "truncated-normal", "mean": f(mean), "sd": f(sd), "low": f(low), "high": f(high)})
        }
        D::LogNormal { mu, sigma } => json!({"dist": "lognormal", "mu": f(mu), "sigma": f(sigma)}),
        D::Triangular { low, mode, high } => {
            json!({"dist": "triangular", "low": f(low), "mode": f(mode), "high": f(high)})
        }
        D::DiscreteUniform { low, high } => {
            json!({"dist": "discrete-uniform", "low": low, "high": high})
        }
        D::Beta {
            alpha,
            beta,
            low,
            high,
        } => {
            json!({"dist": "beta", "alpha": f(alpha), "beta": f(beta), "low": f(low), "high": f(high)})
        }
        D::LogUniform { low, high } => {
            json!({"dist": "log-uniform", "low": f(low), "high": f(high)})
        }
        D::Weibull { shape, scale } => {
            json!({"dist": "weibull", "shape": f(shape), "scale": f(scale)})
        }
        D::Empirical(ref e) => {
            json!({"dist": "empirical", "source": e.source, "values": e.sorted.len()})
        }
    }
}

/// Key-value metadata for a study's files: a few flat keys for quick looks
/// (`grouser.version`, `grouser.study_name`, `grouser.study_hash`, `grouser.seed`,
/// `grouser.model`, `grouser.rows`), the whole description as JSON under `grouser.json`,
/// and the same JSON as `PANDAS_ATTRS` = `{"grouser": ...}`, which pandas (>= 2.1) reads
/// into `DataFrame.attrs`. The study itself (its text, and as JSON under `study.file`) goes
/// into one file per run (`study_metadata_with_text`: samples.parquet, or local.parquet /
/// design.parquet where there is no samples file); every file carries the study hash.
pub fn study_metadata(study: &Study, model: &dyn Model, rows: u64) -> Vec<(String, String)> {
    metadata(study, model, rows, false)
}

/// `study_metadata` plus the study text (`grouser.study_text`, and `study.file` in the JSON).
pub fn study_metadata_with_text(
    study: &Study,
    model: &dyn Model,
    rows: u64,
) -> Vec<(String, String)> {
    metadata(study, model, rows, true)
}

fn metadata(study: &Study, model: &dyn Model, rows: u64, text: bool) -> Vec<(String, String)> {
    let mut doc = study_json(study, model, rows);
    if !text && let Some(s) = doc.get_mut("study").and_then(|s| s.as_object_mut()) {
        s.remove("file");
    }
    let attrs = serde_json::json!({ "grouser": &doc });
    let mut md = vec![
        ("grouser.version".into(), VERSION.into()),
        ("grouser.study_name".into(), study.name.clone()),
        ("grouser.study_hash".into(), study.hash.clone()),
    ];
    if text {
        md.push(("grouser.study_text".into(), study.text.clone()));
    }
    md.extend([
        ("grouser.seed".into(), study.seed.to_string()),
        ("grouser.model".into(), model.name().into()),
        ("grouser.rows".into(), rows.to_string()),
        ("grouser.json".into(), doc.to_string()),
        ("PANDAS_ATTRS".into(), attrs.to_string()),
    ]);
    md
}

/// Write `df` to `path` atomically (zstd): a temporary file, fsync, rename, fsync of the
/// folder.
pub fn write_atomic(
    path: &Path,
    df: &mut DataFrame,
    metadata: Option<Vec<(String, String)>>,
) -> io::Result<()> {
    write_atomic_with(path, df, metadata, ParquetCompression::Zstd(None))
}

/// The writer's key-value metadata for a frame of `schema`: `md`, preceded by the
/// `ARROW:schema` entry polars would write, rebuilt to carry `md` as the Arrow schema's own
/// metadata. pyarrow takes a Parquet file's schema metadata from that entry only, so
/// without this `pyarrow.parquet.read_schema(f).metadata` and pandas' `DataFrame.attrs`
/// would not see grouser's keys (polars reads both forms).
fn with_arrow_schema(schema: &Schema, md: Vec<(String, String)>) -> io::Result<KeyValueMetadata> {
    arrow_schema_pairs(schema, md).map(KeyValueMetadata::from_static)
}

/// The pairs of `with_arrow_schema`: the `ARROW:schema` entry first, then `md`.
pub(crate) fn arrow_schema_pairs(
    schema: &Schema,
    md: Vec<(String, String)>,
) -> io::Result<Vec<(String, String)>> {
    use base64::Engine as _;
    let b64 = base64::engine::general_purpose::STANDARD;
    let bad =
        |e: String| io::Error::other(format!("cannot attach metadata to the Arrow schema: {e}"));
    let arrow = schema.to_arrow(CompatLevel::newest());
    let kv = polars_parquet::write::schema_to_metadata_key(&arrow);
    let bytes = b64
        .decode(kv.value.unwrap_or_default())
        .map_err(|e| bad(e.to_string()))?;
    // Legacy IPC framing: 0xFFFFFFFF, a little-endian u32 length, the message.
    let msg = bytes.get(8..).ok_or_else(|| bad("short schema".into()))?;
    let (s, ipc, _) =
        polars_arrow::io::ipc::read::deserialize_schema(msg).map_err(|e| bad(e.to_string()))?;
    let meta: polars_arrow::datatypes::Metadata = md
        .iter()
        .map(|(k, v)| (k.as_str().into(), v.as_str().into()))
        .collect();
    let ser = polars_arrow::io::ipc::write::schema_to_bytes(&s, &ipc.fields, Some(&meta));
    let mut framed = Vec::with_capacity(ser.len() + 8);
    framed.extend_from_slice(&[255u8, 255, 255, 255]);
    framed.extend_from_slice(&(ser.len() as u32).to_le_bytes());
    framed.extend_from_slice(&ser);
    let mut all = Vec::with_capacity(md.len() + 1);
    all.push((kv.key, b64.encode(&framed)));
    all.extend(md);
    Ok(all)
}

fn write_atomic_with(
    path: &Path,
    df: &mut DataFrame,
    metadata: Option<Vec<(String, String)>>,
    compression: ParquetCompression,
) -> io::Result<()> {
    let mut tmp = write_parquet_temp(path, df, metadata, compression)?;
    tmp.finish()?;
    tmp.persist()
}

/// Write `df` as Parquet into a temporary file for `path` (not yet fsynced or renamed).
fn write_parquet_temp(
    path: &Path,
    df: &mut DataFrame,
    metadata: Option<Vec<(String, String)>>,
    compression: ParquetCompression,
) -> io::Result<TempFile> {
    let kv = match metadata {
        Some(md) => Some(with_arrow_schema(df.schema(), md)?),
        None => None,
    };
    let mut tmp = TempFile::create(path)?;
    let r = ParquetWriter::new(&mut tmp)
        .with_compression(compression)
        .with_key_value_metadata(kv)
        .with_row_group_size(Some(ROW_GROUP))
        .set_parallel(false)
        .finish(df);
    match r {
        Ok(_) => Ok(tmp),
        Err(e) => Err(tmp.write_error(e)),
    }
}

/// Write `bytes` to `path` atomically (`files::write_bytes_atomic`: a unique temporary
/// file, fsync, rename).
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    files::write_bytes_atomic(path, bytes).map(|_| ())
}

/// The `status` and `reason` columns of a samples file (only those two are read).
pub fn read_status_reason(path: &Path) -> io::Result<(Vec<String>, Vec<Option<String>>)> {
    let f = File::open(path).map_err(|e| io_kind_at("open", path, e))?;
    let df = ParquetReader::new(f)
        .with_columns(Some(vec!["status".into(), "reason".into()]))
        .finish()
        .map_err(pl)?;
    let st = df.column("status").map_err(pl)?.str().map_err(pl)?;
    let re = df.column("reason").map_err(pl)?.str().map_err(pl)?;
    Ok((
        st.iter().map(|v| v.unwrap_or("").to_string()).collect(),
        re.iter().map(|v| v.map(str::to_string)).collect(),
    ))
}

/// Read a Parquet file into a frame.
pub fn read(path: &Path) -> io::Result<DataFrame> {
    let f = File::open(path).map_err(|e| io_kind_at("open", path, e))?;
    ParquetReader::new(f)
        .finish()
        .map_err(|e| io_at("read the Parquet file", path, e))
}

/// A Parquet file's key-value metadata.
pub fn read_metadata(path: &Path) -> io::Result<Vec<(String, String)>> {
    let f = File::open(path).map_err(|e| io_kind_at("open", path, e))?;
    let mut r = ParquetReader::new(f);
    let md = r
        .get_metadata()
        .map_err(|e| io_at("read the Parquet metadata of", path, e))?;
    Ok(md
        .key_value_metadata()
        .as_ref()
        .map(|kv| {
            kv.iter()
                .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default())
}

/// Column names of the samples table, in order.
pub fn sample_columns(study: &Study, model: &dyn Model) -> Vec<String> {
    let mut c = vec!["sample".to_string(), "block".to_string()];
    c.extend(study.registry.specs.iter().map(|p| p.column()));
    c.extend(study.outputs.iter().map(|&k| model.outputs()[k].column()));
    c.push("status".into());
    c.push("reason".into());
    c
}

/// The frame of one chunk's rows.
pub fn chunk_frame(study: &Study, model: &dyn Model, ch: &ChunkResult) -> io::Result<DataFrame> {
    let n = ch.status.len();
    let mut cols: Vec<Column> = Vec::new();
    cols.push(Column::new(
        "sample".into(),
        ch.rows.clone().collect::<Vec<u64>>(),
    ));
    // Block labels: formatted once per distinct block, not once per row.
    let mut labels: Vec<(crate::sampling::designs::Block, String)> = Vec::new();
    let idx: Vec<usize> = ch
        .block
        .iter()
        .map(|b| match labels.iter().position(|(k, _)| k == b) {
            Some(i) => i,
            None => {
                labels.push((*b, b.label()));
                labels.len() - 1
            }
        })
        .collect();
    let block: Vec<&str> = idx.iter().map(|&i| labels[i].1.as_str()).collect();
    cols.push(Column::new("block".into(), block));
    for (&p, v) in ch.param_index.iter().zip(&ch.params) {
        let name = study.registry.specs[p].column();
        cols.push(Column::new(name.as_str().into(), v.clone()));
    }
    // A design file's chunk (`runner::sample_chunk`) holds no outputs.
    for (o, &k) in (0..ch.outputs.len()).zip(&study.outputs) {
        cols.push(Column::new(
            model.outputs()[k].column().as_str().into(),
            ch.output(o).collect::<Vec<Option<f64>>>(),
        ));
    }
    cols.push(Column::new("status".into(), ch.status.clone()));
    cols.push(Column::new("reason".into(), ch.reason.clone()));
    DataFrame::new(n, cols).map_err(pl)
}

/// The frame of one chunk's trajectory records: sample, t_s and the study's trajectory
/// columns (`runner::trajectory_columns`) with units in their names.
pub fn trajectory_frame(
    study: &Study,
    model: &dyn Model,
    ch: &ChunkResult,
) -> io::Result<DataFrame> {
    let tr = &ch.trajectory;
    let mut cols: Vec<Column> = vec![
        Column::new("sample".into(), tr.sample.clone()),
        Column::new("t_s".into(), tr.t.clone()),
    ];
    let specs = model.trajectory_columns();
    for (&j, v) in crate::runner::trajectory_columns(study, model)
        .iter()
        .zip(&tr.values)
    {
        cols.push(Column::new(specs[j].column().as_str().into(), v.clone()));
    }
    DataFrame::new(tr.len(), cols).map_err(pl)
}

/// A chunk that failed verification on resume, and where it was moved.
#[derive(Debug, Clone)]
pub struct Damaged {
    pub chunk: u64,
    pub path: PathBuf,
    pub reason: String,
    pub moved_to: PathBuf,
}

/// Checkpoints as Parquet chunk files in `DIR/chunks/`, each with its commit record
/// (`checkpoint`). A chunk counts as committed once its `chunk-N.parquet` exists and
/// verifies: that file is renamed into place last.
///
/// Checkpoints by cost (`checkpoint_after`): the chunks a run completes in its first
/// seconds are not written at all, so that a run that ends sooner writes each row once
/// (into the final files) instead of twice plus the fsyncs; a crash then loses at most
/// that much work, which the resumed run recomputes.
pub struct ParquetChunkStore<'a> {
    pub dir: PathBuf,
    pub study: &'a Study,
    pub model: &'a dyn Model,
    pub plan: Plan,
    committed: BTreeSet<u64>,
    /// Chunks completed before this instant are not written (`checkpoint_after`).
    defer_until: Option<std::time::Instant>,
    table: assembly::SamplesTable<'a>,
    committer: Committer,
}

impl<'a> ParquetChunkStore<'a> {
    /// Open the store of `plan` in `dir`: verify every chunk file of the plan already
    /// there; the damaged ones are moved aside (into `dir/damaged/`) and reported, so that
    /// the run recomputes them.
    pub fn open(
        dir: PathBuf,
        study: &'a Study,
        model: &'a dyn Model,
        plan: Plan,
    ) -> io::Result<(Self, Vec<Damaged>)> {
        use rayon::prelude::*;
        let mut committed = BTreeSet::new();
        let mut damaged = Vec::new();
        let present = checkpoint::chunk_indices(&dir)?;
        let candidates: Vec<u64> = plan
            .chunks
            .clone()
            .filter(|c| present.contains(c))
            .collect();
        // Verified in parallel (on the caller's rayon pool): a resume reads every byte.
        let verdicts: Vec<(u64, Result<(), String>)> = candidates
            .par_iter()
            .map(|&c| {
                let want = Expected {
                    rows: plan.rows_of(c),
                    chunk_size: plan.chunk,
                    study_hash: &study.hash,
                    traj: !study.run.trajectory_times.is_empty(),
                };
                (c, checkpoint::verify(&dir, c, &want).map(|_| ()))
            })
            .collect();
        for (c, verdict) in verdicts {
            match verdict {
                Ok(()) => {
                    committed.insert(c);
                }
                Err(reason) => {
                    let moved_to = checkpoint::move_aside(&dir, c)?;
                    damaged.push(Damaged {
                        chunk: c,
                        path: chunk_path(&dir, c),
                        reason,
                        moved_to,
                    });
                }
            }
        }
        Ok((
            ParquetChunkStore {
                dir,
                study,
                model,
                plan,
                committed,
                defer_until: None,
                table: assembly::SamplesTable::new(study, model, false),
                committer: Committer::start(4)?,
            },
            damaged,
        ))
    }

    /// Write no checkpoint for the chunks completed in the next `after` (from now): a run
    /// that ends within it writes its rows only once, and a crash within it loses at
    /// most that much work. Zero (the default of `open`) checkpoints every chunk.
    pub fn checkpoint_after(&mut self, after: std::time::Duration) {
        self.defer_until = std::time::Instant::now().checked_add(after);
    }
}

impl ChunkStore for ParquetChunkStore<'_> {
    fn committed(&self) -> io::Result<BTreeSet<u64>> {
        Ok(self.committed.clone())
    }

    /// Write the chunk's files (hashed as they are written) and hand them to the
    /// committer thread, which makes them durable and renames them into place
    /// (`Committer`); the worker goes on computing meanwhile.
    fn commit(&self, ch: &ChunkResult) -> io::Result<()> {
        if self
            .defer_until
            .is_some_and(|t| std::time::Instant::now() < t)
        {
            return Ok(());
        }
        let name = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default()
        };
        let mut files = Vec::new();
        let mut temps = Vec::new();
        let p = chunk_path(&self.dir, ch.index);
        let mut w = assembly::TableWriter::create(&p, &self.table.columns, None, true)?;
        w.write(ch.len(), self.table.arrays(assembly::SampleRows::of(ch)))?;
        let mut tmp = w.end()?;
        files.push((name(&p), tmp.written()?));
        temps.push(tmp);
        if !self.study.run.trajectory_times.is_empty() {
            let p = traj_path(&self.dir, ch.index);
            let cols = assembly::trajectory_columns(self.study, self.model);
            let mut w = assembly::TableWriter::create(&p, &cols, None, true)?;
            let tr = &ch.trajectory;
            if !tr.is_empty() {
                let times = &self.study.run.trajectory_times;
                let values = tr
                    .values
                    .iter()
                    .map(|v| Cow::Borrowed(v.as_slice()))
                    .collect();
                let arrays =
                    assembly::trajectory_arrays(times, Cow::Borrowed(&tr.sample), &tr.t, values);
                w.write(tr.len(), arrays)?;
            }
            let mut tmp = w.end()?;
            files.push((name(&p), tmp.written()?));
            temps.push(tmp);
        }
        let record = ChunkRecord {
            chunk: ch.index,
            rows: ch.rows.clone(),
            chunk_size: self.plan.chunk,
            study_hash: self.study.hash.clone(),
            files,
        };
        self.committer.send(CommitJob {
            dir: self.dir.clone(),
            chunk: ch.index,
            temps,
            record,
        })
    }

    fn flush(&self) -> io::Result<()> {
        self.committer.finish()
    }
}

/// One chunk's files, written and flushed, waiting to be committed.
struct CommitJob {
    dir: PathBuf,
    chunk: u64,
    /// The chunk file, then its trajectory file (if any).
    temps: Vec<TempFile>,
    record: ChunkRecord,
}

impl CommitJob {
    /// Fsync the files, rename the trajectory file into place, write and fsync the
    /// commit record and rename it, rename the chunk file last, then fsync the folder
    /// once for the renames. A chunk file under its final name has its record (a crash
    /// of the machine before the folder's fsync may lose either rename: the verification
    /// on resume then recomputes the chunk).
    fn commit(self) -> io::Result<()> {
        let mut temps = self.temps;
        for t in temps.iter_mut() {
            t.sync()?;
        }
        let chunk = temps.remove(0);
        for t in temps {
            t.persist_unsynced()?;
        }
        let mut rec = TempFile::create(&record_path(&self.dir, self.chunk))?;
        {
            use std::io::Write as _;
            rec.write_all(self.record.to_text().as_bytes())
                .map_err(|e| io_kind_at("write", rec.target(), e))?;
        }
        rec.finish()?;
        rec.persist_unsynced()?;
        chunk.persist_unsynced()?;
        files::sync_dir(&self.dir);
        Ok(())
    }
}

/// The thread (`commit`) that makes chunk files durable while the workers go on: the
/// fsyncs of a chunk's files, record and folder (about 2 ms of waiting per chunk here)
/// no longer stall the evaluation. It computes nothing; a queue of a few chunks bounds
/// the memory, and the first error stops the run (`send` and `finish` return it).
struct Committer {
    queue: std::sync::Mutex<Option<std::sync::mpsc::SyncSender<CommitJob>>>,
    thread: std::sync::Mutex<Option<std::thread::JoinHandle<()>>>,
    error: std::sync::Arc<std::sync::Mutex<Option<(io::ErrorKind, String)>>>,
}

impl Committer {
    fn start(depth: usize) -> io::Result<Committer> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<CommitJob>(depth);
        let error: std::sync::Arc<std::sync::Mutex<Option<(io::ErrorKind, String)>>> =
            Default::default();
        let err = error.clone();
        let thread = std::thread::Builder::new()
            .name("commit".into())
            .spawn(move || {
                for job in rx {
                    let failed = err.lock().unwrap_or_else(|p| p.into_inner()).is_some();
                    // After an error the rest are dropped (their temporary files removed).
                    if failed {
                        continue;
                    }
                    if let Err(e) = job.commit() {
                        *err.lock().unwrap_or_else(|p| p.into_inner()) =
                            Some((e.kind(), e.to_string()));
                    }
                }
            })
            .map_err(|e| io::Error::other(format!("cannot start the commit thread: {e}")))?;
        Ok(Committer {
            queue: std::sync::Mutex::new(Some(tx)),
            thread: std::sync::Mutex::new(Some(thread)),
            error,
        })
    }

    fn failure(&self) -> Option<io::Error> {
        self.error
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            .map(|(k, m)| io::Error::new(*k, m.clone()))
    }

    fn send(&self, job: CommitJob) -> io::Result<()> {
        if let Some(e) = self.failure() {
            return Err(e);
        }
        let tx = self.queue.lock().unwrap_or_else(|p| p.into_inner()).clone();
        match tx {
            Some(tx) if tx.send(job).is_ok() => Ok(()),
            _ => Err(self
                .failure()
                .unwrap_or_else(|| io::Error::other("the commit thread has stopped"))),
        }
    }

    /// Wait until every chunk handed over is committed; the first error, if any.
    fn finish(&self) -> io::Result<()> {
        drop(self.queue.lock().unwrap_or_else(|p| p.into_inner()).take());
        if let Some(t) = self.thread.lock().unwrap_or_else(|p| p.into_inner()).take() {
            let _ = t.join();
        }
        match self.failure() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for Committer {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// Indices of the chunk files in a chunk folder (verified or not).
pub fn committed_chunks(dir: &Path) -> io::Result<BTreeSet<u64>> {
    checkpoint::chunk_indices(dir)
}

/// The run manifest (`manifest.txt`): what a folder's checkpoints belong to, and which
/// output files grouser wrote there. A resume or a merge refuses to mix checkpoints of
/// another study; `--fresh` deletes only the files a manifest names.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    pub study_hash: String,
    pub study_file: PathBuf,
    pub total_rows: u64,
    pub chunk: u64,
    pub n_chunks: u64,
    /// (K, N) for a shard.
    pub shard: Option<(u64, u64)>,
    /// Output files grouser wrote into the folder (plain names, e.g. `sobol.parquet`).
    pub outputs: Vec<String>,
    /// The run finished: its final files are written and its chunks removed (unless it
    /// kept them). `state = finished` in the file; `running` (or no `state`) otherwise.
    pub finished: bool,
}

/// Whether `name` may be listed as an output: a plain file name inside the folder.
fn plain_name(name: &str) -> bool {
    let p = Path::new(name);
    !name.is_empty()
        && !name.starts_with('.')
        && p.components().count() == 1
        && matches!(p.components().next(), Some(std::path::Component::Normal(_)))
}

impl Manifest {
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let shard = self
            .shard
            .map(|(k, n)| format!("{k}/{n}"))
            .unwrap_or_else(|| "none".into());
        let text = format!(
            "# grouser run manifest: the checkpoints in this folder belong to this study\nstudy_hash = {}\nstudy_file = {}\ntotal_rows = {}\nchunk = {}\nn_chunks = {}\nshard = {shard}\noutputs = {}\nstate = {}\n",
            self.study_hash,
            self.study_file.display(),
            self.total_rows,
            self.chunk,
            self.n_chunks,
            self.outputs.join(" "),
            if self.finished { "finished" } else { "running" }
        );
        files::write_bytes_atomic(path, text.as_bytes()).map(|_| ())
    }

    /// Read and check a manifest: every value is validated (a hand-edited or damaged
    /// manifest is an error naming the line, never a panic later).
    pub fn read(path: &Path) -> io::Result<Manifest> {
        let text = fs::read_to_string(path).map_err(|e| io_kind_at("read", path, e))?;
        let bad = |line: Option<usize>, m: String| {
            let at = line.map(|l| format!(":{l}")).unwrap_or_default();
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}{at}: {m}", path.display()),
            )
        };
        let get = |k: &str| -> io::Result<(String, usize)> {
            text.lines()
                .enumerate()
                .find_map(|(i, l)| {
                    l.strip_prefix(k)
                        .and_then(|r| r.trim_start().strip_prefix('='))
                        .map(|v| (v.trim().to_string(), i + 1))
                })
                .ok_or_else(|| bad(None, format!("missing `{k}`")))
        };
        let num = |k: &str| -> io::Result<u64> {
            let (v, l) = get(k)?;
            v.parse().map_err(|_| {
                bad(
                    Some(l),
                    format!("`{k} = {v}` is not a non-negative integer"),
                )
            })
        };
        let (study_hash, l) = get("study_hash")?;
        if study_hash.len() != 64 || !study_hash.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad(
                Some(l),
                format!("`study_hash = {study_hash}` is not a SHA-256 (64 hex digits)"),
            ));
        }
        let total_rows = num("total_rows")?;
        let chunk = num("chunk")?;
        if chunk == 0 || chunk > crate::study::MAX_CHUNK {
            return Err(bad(
                Some(get("chunk")?.1),
                format!(
                    "`chunk = {chunk}`: must be between 1 and {}",
                    crate::study::MAX_CHUNK
                ),
            ));
        }
        let n_chunks = num("n_chunks")?;
        if n_chunks != total_rows.div_ceil(chunk) {
            return Err(bad(
                Some(get("n_chunks")?.1),
                format!(
                    "`n_chunks = {n_chunks}` does not match {total_rows} rows in chunks of {chunk}"
                ),
            ));
        }
        let (sh, l) = get("shard")?;
        let shard = match sh.as_str() {
            "none" => None,
            s => {
                let parsed = s
                    .split_once('/')
                    .and_then(|(k, n)| Some((k.parse::<u64>().ok()?, n.parse::<u64>().ok()?)))
                    .filter(|(k, n)| k < n);
                Some(parsed.ok_or_else(|| {
                    bad(
                        Some(l),
                        format!("`shard = {s}` is not none or K/N with K < N"),
                    )
                })?)
            }
        };
        let outputs = match get("outputs") {
            Ok((v, l)) => {
                let names: Vec<String> = v.split_whitespace().map(str::to_string).collect();
                if let Some(n) = names.iter().find(|n| !plain_name(n)) {
                    return Err(bad(
                        Some(l),
                        format!("output `{n}` is not a plain file name in this folder"),
                    ));
                }
                names
            }
            Err(_) => Vec::new(),
        };
        let finished = match get("state") {
            Ok((v, _)) if v == "finished" => true,
            Ok((v, _)) if v == "running" => false,
            Ok((v, l)) => {
                return Err(bad(
                    Some(l),
                    format!("`state = {v}` is not running or finished"),
                ));
            }
            Err(_) => false,
        };
        Ok(Manifest {
            study_hash,
            study_file: PathBuf::from(get("study_file")?.0),
            total_rows,
            chunk,
            n_chunks,
            shard,
            outputs,
            finished,
        })
    }

    /// Delete the chunk files, commit records and trajectory files of this manifest's
    /// chunks from `dir/chunks` (and the folder, if that empties it). Returns how many
    /// files were removed.
    /// A chunk folder that is a symbolic link is refused (grouser never deletes through
    /// links).
    pub fn remove_chunks(&self, dir: &Path) -> io::Result<usize> {
        let chunks = dir.join("chunks");
        match fs::symlink_metadata(&chunks) {
            Ok(m) if m.file_type().is_symlink() => {
                return Err(io_at(
                    "remove the checkpoints in",
                    &chunks,
                    "it is a symbolic link, and grouser does not delete through links: remove it yourself",
                ));
            }
            Ok(m) if m.is_dir() => {}
            _ => return Ok(0),
        }
        let mut n = 0;
        for c in checkpoint::chunk_indices(&chunks)?
            .into_iter()
            .filter(|&c| c < self.n_chunks)
        {
            for p in [
                chunk_path(&chunks, c),
                record_path(&chunks, c),
                traj_path(&chunks, c),
            ] {
                n += usize::from(files::remove_plain_file(&p)?);
            }
        }
        let _ = fs::remove_dir(&chunks); // only if now empty
        Ok(n)
    }

    /// Delete every file this manifest says grouser wrote in `dir`: its chunk files and
    /// commit records, the outputs it lists, `shard.done`, and the manifest itself; never
    /// through a symbolic link, never a file it does not name (moved-aside chunks in
    /// `chunks/damaged/` and foreign files stay). Returns how many files were removed.
    pub fn discard(&self, dir: &Path) -> io::Result<usize> {
        let mut n = self.remove_chunks(dir)?;
        for name in self
            .outputs
            .iter()
            .map(String::as_str)
            .chain(["shard.done"])
        {
            let p = dir.join(name);
            // A Parquet output is removed only if it says it is this study's.
            if name.ends_with(".parquet") && files::is_plain_file(&p) {
                let ours = read_metadata(&p).ok().is_some_and(|md| {
                    md.iter()
                        .any(|(k, v)| k == "grouser.study_hash" && *v == self.study_hash)
                });
                if !ours {
                    continue;
                }
            }
            n += usize::from(files::remove_plain_file(&p)?);
        }
        n += usize::from(files::remove_plain_file(&dir.join("manifest.txt"))?);
        Ok(n)
    }
}

/// Number of failed rows in the given committed chunks.
pub fn count_failures(dir: &Path, chunks: impl IntoIterator<Item = u64>) -> io::Result<u64> {
    let mut n = 0;
    for c in chunks {
        let df = read(&chunk_path(dir, c))?;
        let st = df.column("status").map_err(pl)?.str().map_err(pl)?;
        n += st
            .iter()
            .filter(|s| *s != Some(crate::runner::STATUS_OK))
            .count() as u64;
    }
    Ok(n)
}

/// Write a design file (parameters per row, no outputs) with the study's metadata.
pub fn write_design(
    path: &Path,
    study: &Study,
    model: &dyn Model,
    ch: &ChunkResult,
) -> io::Result<()> {
    let mut df = chunk_frame(study, model, ch)?;
    match crate::tables::Format::of(path)
        .map_err(|m| io::Error::new(io::ErrorKind::InvalidInput, m))?
    {
        crate::tables::Format::Parquet => {
            let md = study_metadata_with_text(study, model, ch.status.len() as u64);
            write_atomic(path, &mut df, Some(md))
        }
        // The same columns as the Parquet design (no metadata: CSV has no place for it).
        crate::tables::Format::Csv => {
            let bytes = crate::tables::encode_csv(&mut df).map_err(|e| io_at("encode", path, e))?;
            write_bytes_atomic(path, &bytes)
        }
        // The parameters only (every parameter of the model, in registry order: for an
        // external model the [inputs] order), one row per sample: a float64 array.
        crate::tables::Format::Npy => {
            let rows = ch.status.len();
            let cols = ch.params.len();
            let mut data = Vec::with_capacity(rows * cols);
            for r in 0..rows {
                data.extend(ch.params.iter().map(|c| c[r]));
            }
            write_bytes_atomic(path, &crate::tables::encode_npy(rows, cols, &data))
        }
    }
}

/// Write `bytes` to `path` atomically (temporary file, fsync, rename).
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    use std::io::Write as _;
    let mut tmp = TempFile::create(path)?;
    if let Err(e) = tmp.write_all(bytes) {
        return Err(tmp.write_error(e));
    }
    tmp.commit().map(|_| ())
}

/// Write a small table of string, unsigned-integer and float columns (in that order) with
/// metadata.
pub fn write_table(
    path: &Path,
    strings: Vec<(&str, Vec<String>)>,
    ints: Vec<(&str, Vec<Option<u32>>)>,
    floats: Vec<(&str, Vec<Option<f64>>)>,
    md: Vec<(String, String)>,
) -> io::Result<()> {
    let n = strings
        .first()
        .map(|c| c.1.len())
        .or_else(|| ints.first().map(|c| c.1.len()))
        .or_else(|| floats.first().map(|c| c.1.len()))
        .unwrap_or(0);
    let mut cols: Vec<Column> = strings
        .into_iter()
        .map(|(k, v)| Column::new(k.into(), v))
        .collect();
    cols.extend(ints.into_iter().map(|(k, v)| Column::new(k.into(), v)));
    cols.extend(floats.into_iter().map(|(k, v)| Column::new(k.into(), v)));
    write_columns(path, n, cols, md)
}
