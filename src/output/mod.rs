//! Parquet output (through polars; the only module that knows polars): checkpoint chunk
//! files committed atomically, the final `samples.parquet` / `trajectories.parquet`
//! assembled from them with row groups that do not depend on the chunk size, the run
//! manifest that guards resumes, and `local.parquet`.
//!
//! The schema is a documented boundary (`docs/output.md`): column names carry units, the
//! file's key-value metadata carries the study text, its hash, the grouser version, the
//! seed and the model options. Nothing about a particular run (wall time, host, threads)
//! goes into a Parquet file: that is the run log's job, so the bytes depend only on the
//! study.

pub mod global;
pub mod tables;

use crate::model::Model;
use crate::runner::{ChunkResult, ChunkStore};
use crate::study::Study;
use polars::prelude::*;
use std::collections::BTreeSet;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Rows per row group of the assembled files (a constant, so the bytes do not depend on
/// the run's chunk size).
pub const ROW_GROUP: usize = 65_536;

/// The grouser version written into every file.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

fn pl(e: PolarsError) -> io::Error {
    io::Error::other(e.to_string())
}

/// Key-value metadata for a study's files.
pub fn study_metadata(study: &Study, model: &dyn Model, rows: u64) -> Vec<(String, String)> {
    let units: Vec<String> = study
        .registry
        .specs
        .iter()
        .map(|p| format!("{}={}", p.column(), p.unit))
        .chain(study.outputs.iter().map(|&k| {
            let o = model.outputs()[k];
            format!("{}={}", o.column(), o.unit)
        }))
        .collect();
    let base: Vec<String> = study
        .registry
        .specs
        .iter()
        .zip(&study.base.values)
        .map(|(p, v)| format!("{}={v:e}", p.key))
        .collect();
    let inputs: Vec<String> = study
        .inputs
        .iter()
        .map(|i| format!("{}={:?}", study.registry.specs[i.param].key, i.dist))
        .collect();
    let derived: Vec<String> = study
        .derived
        .iter()
        .map(|d| format!("{}={}", study.registry.specs[d.param].key, d.expr))
        .collect();
    vec![
        ("grouser.version".into(), VERSION.into()),
        ("grouser.study_name".into(), study.name.clone()),
        ("grouser.study_hash".into(), study.hash.clone()),
        ("grouser.study_text".into(), study.text.clone()),
        ("grouser.seed".into(), study.seed.to_string()),
        ("grouser.model".into(), model.name().into()),
        ("grouser.model_options".into(), model.describe_options()),
        ("grouser.design".into(), format!("{:?}", study.design)),
        ("grouser.rows".into(), rows.to_string()),
        ("grouser.inputs".into(), inputs.join("; ")),
        ("grouser.derived".into(), derived.join("; ")),
        ("grouser.base_values".into(), base.join("; ")),
        ("grouser.units".into(), units.join("; ")),
    ]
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

/// A checkpoint chunk: atomic like `write_atomic`, but uncompressed (it is read once, by
/// the assembly, and deleted with the run folder; compressing it twice costs more than
/// the disk it saves).
fn write_checkpoint(path: &Path, df: &mut DataFrame) -> io::Result<()> {
    write_atomic_with(path, df, None, ParquetCompression::Uncompressed)
}

fn write_atomic_with(
    path: &Path,
    df: &mut DataFrame,
    metadata: Option<Vec<(String, String)>>,
    compression: ParquetCompression,
) -> io::Result<()> {
    let tmp = path.with_extension("parquet.tmp");
    {
        let file = File::create(&tmp)?;
        let mut w = ParquetWriter::new(&file)
            .with_compression(compression)
            .with_key_value_metadata(metadata.map(KeyValueMetadata::from_static))
            .with_row_group_size(Some(ROW_GROUP));
        w = w.set_parallel(false);
        w.finish(df).map_err(pl)?;
        file.sync_all()?;
    }
    fs::rename(&tmp, path)?;
    if let Some(dir) = path.parent() {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Read a Parquet file into a frame.
pub fn read(path: &Path) -> io::Result<DataFrame> {
    let f = File::open(path)
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    ParquetReader::new(f).finish().map_err(pl)
}

/// A Parquet file's key-value metadata.
pub fn read_metadata(path: &Path) -> io::Result<Vec<(String, String)>> {
    let f = File::open(path)?;
    let mut r = ParquetReader::new(f);
    let md = r.get_metadata().map_err(pl)?;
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
    for (p, v) in study.registry.specs.iter().zip(&ch.params) {
        cols.push(Column::new(p.column().as_str().into(), v.clone()));
    }
    for (&k, v) in study.outputs.iter().zip(&ch.outputs) {
        cols.push(Column::new(
            model.outputs()[k].column().as_str().into(),
            v.clone(),
        ));
    }
    cols.push(Column::new("status".into(), ch.status.clone()));
    cols.push(Column::new("reason".into(), ch.reason.clone()));
    DataFrame::new(n, cols).map_err(pl)
}

/// The frame of one chunk's trajectory records.
pub fn trajectory_frame(
    study: &Study,
    model: &dyn Model,
    ch: &ChunkResult,
) -> io::Result<DataFrame> {
    let n = ch.trajectory.len();
    let mut cols: Vec<Column> = vec![
        Column::new(
            "sample".into(),
            ch.trajectory.iter().map(|r| r.0).collect::<Vec<u64>>(),
        ),
        Column::new(
            "t_s".into(),
            ch.trajectory.iter().map(|r| r.1).collect::<Vec<f64>>(),
        ),
    ];
    for (j, &k) in study.outputs.iter().enumerate() {
        cols.push(Column::new(
            model.outputs()[k].column().as_str().into(),
            ch.trajectory.iter().map(|r| r.2[j]).collect::<Vec<f64>>(),
        ));
    }
    DataFrame::new(n, cols).map_err(pl)
}

fn chunk_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("chunk-{c:08}.parquet"))
}

fn traj_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("traj-{c:08}.parquet"))
}

/// Checkpoints as Parquet chunk files in `DIR/chunks/`. A chunk counts as committed once
/// its `chunk-N.parquet` exists: that file is renamed into place last.
pub struct ParquetChunkStore<'a> {
    pub dir: PathBuf,
    pub study: &'a Study,
    pub model: &'a dyn Model,
}

impl ChunkStore for ParquetChunkStore<'_> {
    fn committed(&self) -> io::Result<BTreeSet<u64>> {
        committed_chunks(&self.dir)
    }

    fn commit(&self, ch: &ChunkResult) -> io::Result<()> {
        fs::create_dir_all(&self.dir)?;
        if !self.study.run.trajectory_times.is_empty() {
            let mut t = trajectory_frame(self.study, self.model, ch)?;
            write_checkpoint(&traj_path(&self.dir, ch.index), &mut t)?;
        }
        let mut df = chunk_frame(self.study, self.model, ch)?;
        write_checkpoint(&chunk_path(&self.dir, ch.index), &mut df)
    }
}

/// Indices of the committed chunks in a chunk folder.
pub fn committed_chunks(dir: &Path) -> io::Result<BTreeSet<u64>> {
    let mut set = BTreeSet::new();
    let Ok(entries) = fs::read_dir(dir) else {
        return Ok(set);
    };
    for e in entries {
        let name = e?.file_name().to_string_lossy().to_string();
        if let Some(num) = name
            .strip_prefix("chunk-")
            .and_then(|r| r.strip_suffix(".parquet"))
        {
            if let Ok(c) = num.parse() {
                set.insert(c);
            }
        }
    }
    Ok(set)
}

/// Stream chunk files (each found in one of `dirs`) into one file at `out`, with row
/// groups of `ROW_GROUP` rows and the study's metadata. Memory stays at about one row
/// group. `traj` selects the trajectory files instead of the sample files.
pub fn assemble(
    dirs: &[PathBuf],
    n_chunks: u64,
    out: &Path,
    metadata: Vec<(String, String)>,
    traj: bool,
) -> io::Result<u64> {
    let tmp = out.with_extension("parquet.tmp");
    let file = File::create(&tmp)?;
    let mut writer: Option<BatchedWriter<File>> = None;
    let mut pending: Option<DataFrame> = None;
    let mut rows = 0u64;
    let flush = |df: &mut DataFrame, writer: &mut Option<BatchedWriter<File>>| -> io::Result<()> {
        if writer.is_none() {
            *writer = Some(
                ParquetWriter::new(file.try_clone()?)
                    .with_compression(ParquetCompression::Zstd(None))
                    .with_key_value_metadata(Some(KeyValueMetadata::from_static(metadata.clone())))
                    .set_parallel(false)
                    .batched(df.schema())
                    .map_err(pl)?,
            );
        }
        df.rechunk_mut();
        writer
            .as_mut()
            .expect("writer just created")
            .write_batch(df)
            .map_err(pl)
    };
    for c in 0..n_chunks {
        let path = dirs
            .iter()
            .map(|d| {
                if traj {
                    traj_path(d, c)
                } else {
                    chunk_path(d, c)
                }
            })
            .find(|p| p.exists())
            .ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::NotFound,
                    format!(
                        "chunk {c} is missing from {}",
                        dirs.iter()
                            .map(|d| d.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
        let df = read(&path)?;
        rows += df.height() as u64;
        let mut acc = match pending.take() {
            None => df,
            Some(mut p) => {
                p.vstack_mut_owned(df).map_err(pl)?;
                p
            }
        };
        while acc.height() >= ROW_GROUP {
            let mut head = acc.slice(0, ROW_GROUP);
            flush(&mut head, &mut writer)?;
            acc = acc.slice(ROW_GROUP as i64, acc.height() - ROW_GROUP);
        }
        pending = Some(acc);
    }
    if let Some(mut p) = pending.take() {
        if p.height() > 0 || writer.is_none() {
            flush(&mut p, &mut writer)?;
        }
    }
    match writer {
        Some(w) => {
            w.finish().map_err(pl)?;
        }
        None => {
            return Err(io::Error::other("no chunks to assemble"));
        }
    }
    file.sync_all()?;
    drop(file);
    fs::rename(&tmp, out)?;
    Ok(rows)
}

/// The run manifest: what a directory's checkpoints belong to. A resume or a merge refuses
/// to mix checkpoints of another study.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    pub study_hash: String,
    pub study_file: PathBuf,
    pub total_rows: u64,
    pub chunk: u64,
    pub n_chunks: u64,
    /// (K, N) for a shard.
    pub shard: Option<(u64, u64)>,
}

impl Manifest {
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let shard = self
            .shard
            .map(|(k, n)| format!("{k}/{n}"))
            .unwrap_or_else(|| "none".into());
        let text = format!(
            "# grouser run manifest: the checkpoints in this folder belong to this study\nstudy_hash = {}\nstudy_file = {}\ntotal_rows = {}\nchunk = {}\nn_chunks = {}\nshard = {shard}\n",
            self.study_hash,
            self.study_file.display(),
            self.total_rows,
            self.chunk,
            self.n_chunks
        );
        let tmp = path.with_extension("tmp");
        let mut f = File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        fs::rename(tmp, path)
    }

    pub fn read(path: &Path) -> io::Result<Manifest> {
        let text = fs::read_to_string(path)?;
        let get = |k: &str| -> io::Result<String> {
            text.lines()
                .find_map(|l| {
                    l.strip_prefix(k)
                        .and_then(|r| r.trim_start().strip_prefix('='))
                        .map(|v| v.trim().to_string())
                })
                .ok_or_else(|| {
                    io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("{}: missing `{k}`", path.display()),
                    )
                })
        };
        let num = |k: &str| -> io::Result<u64> {
            get(k)?.parse().map_err(|_| {
                io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("{}: bad `{k}`", path.display()),
                )
            })
        };
        let shard = match get("shard")?.as_str() {
            "none" => None,
            s => {
                let (k, n) = s
                    .split_once('/')
                    .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "bad shard"))?;
                Some((
                    k.parse().map_err(|_| io::Error::other("bad shard"))?,
                    n.parse().map_err(|_| io::Error::other("bad shard"))?,
                ))
            }
        };
        Ok(Manifest {
            study_hash: get("study_hash")?,
            study_file: PathBuf::from(get("study_file")?),
            total_rows: num("total_rows")?,
            chunk: num("chunk")?,
            n_chunks: num("n_chunks")?,
            shard,
        })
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
    let md = study_metadata(study, model, ch.status.len() as u64);
    write_atomic(path, &mut df, Some(md))
}

/// Write a small table of string and float columns (in that order) with metadata.
pub fn write_table(
    path: &Path,
    strings: Vec<(&str, Vec<String>)>,
    floats: Vec<(&str, Vec<Option<f64>>)>,
    md: Vec<(String, String)>,
) -> io::Result<()> {
    let n = strings
        .first()
        .map(|c| c.1.len())
        .or_else(|| floats.first().map(|c| c.1.len()))
        .unwrap_or(0);
    let mut cols: Vec<Column> = strings
        .into_iter()
        .map(|(k, v)| Column::new(k.into(), v))
        .collect();
    cols.extend(floats.into_iter().map(|(k, v)| Column::new(k.into(), v)));
    let mut df = DataFrame::new(n, cols).map_err(pl)?;
    write_atomic(path, &mut df, Some(md))
}
