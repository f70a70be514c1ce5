//! The study report: figures drawn from the tidy Parquet tables of a run directory, written
//! as SVG files under `RUN_DIR/figures/` and inlined in one self-contained
//! `RUN_DIR/report.html` (no script, no network).
//!
//! The report reads only files (through `output::table`, never polars or the runner), and
//! chooses its figures by which tables the directory holds: each entry of [`SOURCES`] names
//! the table it needs and draws its figures from it. A new kind of result becomes a new
//! entry here and a drawing function in `figures` (rover traverses: `trajectories.parquet`
//! gives the fan charts, `sobol_t.parquet` the indices along the trajectory).

pub mod figures;
mod html;
pub mod plot;

use crate::output::table::{Table, read_table};
use crate::output::{read_metadata, write_file_atomic};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One figure of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem under `figures/` and the HTML anchor (`sobol-p` -> `fig-sobol-p`).
    pub id: String,
    /// The report section it belongs to.
    pub section: &'static str,
    pub title: String,
    /// Every axis label of every panel.
    pub axis_labels: Vec<String>,
    /// The text shown under the figure.
    pub caption: String,
    pub chart: plot::Chart,
    /// The rendered SVG document.
    pub svg: String,
}

/// A built report.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub dir: PathBuf,
    pub study: String,
    pub figures: Vec<Figure>,
    /// The tables the figures were drawn from.
    pub tables: Vec<String>,
    /// What was found but not drawn, and why.
    pub notes: Vec<String>,
    pub html: String,
}

/// Why a report cannot be made; each message says what would fix it.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(
        "{0}: not a directory: give the run directory (the study's `output`, e.g. runs/reference)"
    )]
    NotADirectory(PathBuf),
    #[error(
        "{0}: no result tables (samples.parquet, sobol.parquet, local.parquet, calibration-residuals.parquet, ...): run the study into this directory first (grouser run STUDY --out DIR)"
    )]
    NoTables(PathBuf),
    #[error(
        "{0}: no `grouser.json` metadata: the file was written by an older grouser; rerun the study"
    )]
    NoMetadata(PathBuf),
    #[error("{0}")]
    Io(String),
    #[error("{0}")]
    Draw(String),
}

/// The run's description, from the `grouser.json` metadata of its tables.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMeta {
    pub json: Value,
}

impl RunMeta {
    fn get(&self, path: &[&str]) -> Option<&Value> {
        let mut v = &self.json;
        for k in path {
            v = v.get(*k)?;
        }
        Some(v)
    }

    fn text(&self, path: &[&str]) -> &str {
        self.get(path).and_then(Value::as_str).unwrap_or("")
    }

    fn list(&self, key: &str) -> Vec<String> {
        self.get(&[key])
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default()
    }

    pub fn study_name(&self) -> &str {
        self.text(&["study", "name"])
    }

    /// The varied parameters' keys, in design order.
    pub fn varied(&self) -> Vec<String> {
        self.list("varied")
    }

    /// The kept outputs' keys, in study order.
    pub fn kept_outputs(&self) -> Vec<String> {
        self.list("kept_outputs")
    }

    /// Whether output `key` is kept (true for every output when the list is missing).
    pub fn is_kept(&self, key: &str) -> bool {
        let k = self.kept_outputs();
        k.is_empty() || k.iter().any(|o| o == key)
    }

    pub fn output_unit(&self, key: &str) -> String {
        unit_text(self.text(&["outputs", key, "unit"]))
    }

    /// `p (m)`, or `n` for a dimensionless output.
    pub fn output_label(&self, key: &str) -> String {
        with_unit(key, self.text(&["outputs", key, "unit"]))
    }

    pub fn output_column(&self, key: &str) -> String {
        match self.text(&["outputs", key, "column"]) {
            "" => key.to_string(),
            c => c.to_string(),
        }
    }

    /// The output key whose column is `column` (`DP_N` -> `DP`), or `column` itself.
    pub fn output_key_of_column(&self, column: &str) -> String {
        self.get(&["outputs"])
            .and_then(Value::as_object)
            .and_then(|m| {
                m.iter()
                    .find(|(_, o)| o.get("column").and_then(Value::as_str) == Some(column))
                    .map(|(k, _)| k.clone())
            })
            .unwrap_or_else(|| column.to_string())
    }

    pub fn param_column(&self, key: &str) -> String {
        match self.text(&["parameters", key, "column"]) {
            "" => key.to_string(),
            c => c.to_string(),
        }
    }

    /// A parameter's key, as written in study files and tables.
    pub fn param_label(&self, key: &str) -> String {
        key.to_string()
    }

    /// `m (kg)`, `a1`.
    pub fn param_axis_label(&self, key: &str) -> String {
        with_unit(key, self.text(&["parameters", key, "unit"]))
    }

    pub fn base_value(&self, key: &str) -> Option<f64> {
        self.get(&["parameters", key, "base"])?.as_f64()
    }
}

fn unit_text(u: &str) -> String {
    if u == "1" {
        String::new()
    } else {
        u.to_string()
    }
}

fn with_unit(key: &str, unit: &str) -> String {
    match unit_text(unit).as_str() {
        "" => key.to_string(),
        u => format!("{key} ({u})"),
    }
}

/// The tables of a run directory, read on demand.
pub struct Tables {
    dir: PathBuf,
    loaded: BTreeMap<String, Table>,
}

impl Tables {
    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn exists(&self, name: &str) -> bool {
        self.path(name).is_file()
    }

    fn load(&mut self, name: &str) -> Result<Option<&Table>, ReportError> {
        if !self.exists(name) {
            return Ok(None);
        }
        if !self.loaded.contains_key(name) {
            let t = read_table(&self.path(name)).map_err(|e| ReportError::Io(e.to_string()))?;
            self.loaded.insert(name.to_string(), t);
        }
        Ok(self.loaded.get(name))
    }
}

type Draw = fn(&mut Tables, &RunMeta) -> Result<Vec<Figure>, ReportError>;

/// A kind of figure and the table it is drawn from.
pub struct Source {
    /// The table whose presence selects these figures.
    pub table: &'static str,
    /// Whether the run's description admits them (e.g. sweeps only for grid designs).
    pub applies: fn(&RunMeta) -> bool,
    pub draw: Draw,
}

fn always(_: &RunMeta) -> bool {
    true
}

fn is_grid(m: &RunMeta) -> bool {
    m.text(&["design", "kind"]) == "grid"
}

fn need<'a>(t: &'a mut Tables, name: &str) -> Result<&'a Table, ReportError> {
    t.load(name)?
        .ok_or_else(|| ReportError::Io(format!("{name} disappeared while the report was made")))
}

/// Every kind of figure the report knows, in report order.
pub const SOURCES: &[Source] = &[
    Source {
        table: "samples.parquet",
        applies: is_grid,
        draw: |t, m| Ok(figures::sweeps(need(t, "samples.parquet")?, m)),
    },
    Source {
        table: "sobol.parquet",
        applies: always,
        draw: |t, m| Ok(figures::sobol_bars(need(t, "sobol.parquet")?, m)),
    },
    Source {
        table: "convergence.parquet",
        applies: always,
        draw: |t, m| Ok(figures::convergence(need(t, "convergence.parquet")?, m)),
    },
    Source {
        table: "trajectories.parquet",
        applies: always,
        draw: |t, m| Ok(figures::traverse_fans(need(t, "trajectories.parquet")?, m)),
    },
    Source {
        table: "sobol_t.parquet",
        applies: always,
        draw: |t, m| Ok(figures::sobol_along(need(t, "sobol_t.parquet")?, m)),
    },
    Source {
        table: "local.parquet",
        applies: always,
        draw: |t, m| Ok(figures::tornado(need(t, "local.parquet")?, m)),
    },
    Source {
        table: "rankings.parquet",
        applies: always,
        draw: |t, m| {
            t.load("agreement.parquet")?;
            let r = need(t, "rankings.parquet")?.clone();
            Ok(figures::rank_scatter(
                &r,
                t.loaded.get("agreement.parquet"),
                m,
            ))
        },
    },
    Source {
        table: "calibration-residuals.parquet",
        applies: always,
        draw: |t, m| {
            t.load("calibration-curve.parquet")?;
            let r = need(t, "calibration-residuals.parquet")?.clone();
            Ok(figures::calibration(
                &r,
                t.loaded.get("calibration-curve.parquet"),
                m,
            ))
        },
    },
];

/// Build the report of run directory `dir` (nothing is written).
pub fn build(dir: &Path) -> Result<Report, ReportError> {
    if !dir.is_dir() {
        return Err(ReportError::NotADirectory(dir.to_path_buf()));
    }
    let mut tables = Tables {
        dir: dir.to_path_buf(),
        loaded: BTreeMap::new(),
    };
    let present: Vec<&Source> = SOURCES.iter().filter(|s| tables.exists(s.table)).collect();
    let first = present
        .first()
        .ok_or_else(|| ReportError::NoTables(dir.to_path_buf()))?;
    let md_path = tables.path(first.table);
    let md = read_metadata(&md_path).map_err(|e| ReportError::Io(e.to_string()))?;
    let json = md
        .iter()
        .find(|(k, _)| k == "grouser.json")
        .and_then(|(_, v)| serde_json::from_str::<Value>(v).ok())
        .ok_or_else(|| ReportError::NoMetadata(md_path.clone()))?;
    let meta = RunMeta { json };
    let mut figs = Vec::new();
    let mut used = Vec::new();
    let mut notes = Vec::new();
    for s in present {
        if !(s.applies)(&meta) {
            continue;
        }
        let drawn = (s.draw)(&mut tables, &meta)?;
        if drawn.is_empty() {
            notes.push(format!("{}: nothing to draw", s.table));
        } else {
            used.push(s.table.to_string());
        }
        figs.extend(drawn);
    }
    for f in figs.iter_mut() {
        f.svg = plot::render(&f.chart).map_err(ReportError::Draw)?;
    }
    let mut report = Report {
        dir: dir.to_path_buf(),
        study: meta.study_name().to_string(),
        figures: figs,
        tables: used,
        notes,
        html: String::new(),
    };
    report.html = html::page(&report, &meta);
    Ok(report)
}

/// Build the report of `dir` and write `dir/report.html` and `dir/figures/*.svg` (stale
/// SVG files of an earlier report are removed). Every file is written atomically.
pub fn write(dir: &Path) -> Result<Report, ReportError> {
    let r = build(dir)?;
    let io = |e: std::io::Error| ReportError::Io(e.to_string());
    let fig_dir = dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(io)?;
    let keep: Vec<String> = r.figures.iter().map(|f| format!("{}.svg", f.id)).collect();
    for e in std::fs::read_dir(&fig_dir).map_err(io)? {
        let p = e.map_err(io)?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.ends_with(".svg") && !keep.iter().any(|k| k == name) {
            std::fs::remove_file(&p).map_err(io)?;
        }
    }
    for f in &r.figures {
        write_file_atomic(&fig_dir.join(format!("{}.svg", f.id)), f.svg.as_bytes()).map_err(io)?;
    }
    write_file_atomic(&dir.join("report.html"), r.html.as_bytes()).map_err(io)?;
    Ok(r)
}
