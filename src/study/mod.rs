//! Study files (`studies/*.toml`): read in two stages, spanned raw TOML → validated
//! `Study`, collecting every problem with file:line:column, the key and the fix. This is
//! the only module that knows TOML. The file format is documented in `docs/study-files.md`
//! and by the commented examples in `studies/`.
//!
//! `parse` reads the sections in a fixed order, each in its own module, passing on what
//! later sections need (the registry of the model, the base point, the inputs, the design).

mod analysis;
mod base;
mod calibration;
mod correlation;
mod derived;
mod design;
pub mod diag;
pub mod expr;
mod groups;
mod inputs;
mod model;
mod outputs;
mod rover;
mod run;
pub mod salib;
pub mod sets;
mod vary;

pub use analysis::{Analyses, PceSpec, SobolSpec};
pub use calibration::{CalibrationSpec, Selection};
pub use design::{DEFAULT_REPLICATES, DesignSpec, SaltelliBase};
pub use model::{MODEL_NAMES, ModelSpec};
pub use run::{MAX_CHUNK, RunSpec};
pub use vary::Input;

use crate::params::{ParamSet, Registry};
use crate::sampling::copula::{CopulaDesign, GaussianCopula};
use crate::sampling::designs::Design;
use crate::sampling::grouped::{GroupedSaltelli, Groups};
use diag::{Diagnostic, Diagnostics, Source, Table};
use sha2::{Digest, Sha256};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A validated study.
pub struct Study {
    pub file: PathBuf,
    pub text: String,
    /// SHA-256 of the study text and of every parameter-set file it reads.
    pub hash: String,
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub output: PathBuf,
    pub model: ModelSpec,
    pub registry: Registry,
    pub base: ParamSet,
    pub inputs: Vec<Input>,
    pub derived: Vec<expr::Derived>,
    /// Indices of the model outputs kept.
    pub outputs: Vec<usize>,
    pub design: DesignSpec,
    pub analyses: Analyses,
    pub run: RunSpec,
    /// `[calibration]`: fit parameters to measured single-wheel data (`grouser calibrate`).
    pub calibration: Option<CalibrationSpec>,
    /// `[groups]`: Sobol' indices of groups of inputs (a saltelli design with grouped
    /// cross blocks).
    pub groups: Option<Groups>,
    /// `[correlation]`: a Gaussian copula over some of the inputs.
    pub correlation: Option<GaussianCopula>,
}

impl std::fmt::Debug for Study {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Study")
            .field("file", &self.file)
            .field("name", &self.name)
            .field("design", &self.design)
            .finish_non_exhaustive()
    }
}

impl Study {
    /// The study's design over its varied inputs: grouped cross blocks with `[groups]`,
    /// through the Gaussian copula with `[correlation]`. Every command builds it here.
    pub fn build_design(&self) -> Result<Box<dyn Design>, String> {
        let d = self.inputs.len();
        let design: Box<dyn Design> = match (&self.design, &self.groups) {
            (
                DesignSpec::Saltelli {
                    n, second_order, ..
                },
                Some(g),
            ) => Box::new(GroupedSaltelli::new(
                *n,
                g.clone(),
                *second_order,
                self.seed,
            )?),
            _ => self.design.build(d, self.seed)?,
        };
        Ok(match &self.correlation {
            Some(c) => Box::new(CopulaDesign {
                inner: design,
                copula: c.clone(),
            }),
            None => design,
        })
    }

    /// The names of the factors of the Sobol' indices: the groups' names with
    /// `[groups]`, else the varied inputs' keys.
    pub fn sobol_factors(&self) -> Vec<String> {
        match &self.groups {
            Some(g) => g.names.clone(),
            None => self
                .inputs
                .iter()
                .map(|i| self.registry.specs[i.param].key.to_string())
                .collect(),
        }
    }

    /// The study file as written, as a JSON value (for the metadata of result files).
    pub fn file_as_json(&self) -> serde_json::Value {
        toml::from_str(&self.text).unwrap_or(serde_json::Value::Null)
    }

    /// Fill a parameter vector for unit point `u` (one coordinate per input): base values,
    /// then inputs (the exact level of a grid or list design, else by inverse CDF), then
    /// derived parameters in dependency order.
    pub fn point(&self, u: &[f64], x: &mut [f64]) -> Result<(), String> {
        x.copy_from_slice(&self.base.values);
        for (inp, &ui) in self.inputs.iter().zip(u) {
            x[inp.param] = match &inp.levels {
                Some(lv) => lv[crate::sampling::grid::level_index(ui, lv.len())],
                None => inp.dist.quantile(ui),
            };
        }
        self.derive(x)
    }

    /// The derived parameters of `x` in dependency order, each first set to its base
    /// value: where one fails, it and those after it keep their base values.
    fn derive(&self, x: &mut [f64]) -> Result<(), String> {
        for dp in &self.derived {
            x[dp.param] = self.base.values[dp.param];
        }
        for dp in &self.derived {
            x[dp.param] = dp.eval(self.registry, x)?;
        }
        Ok(())
    }

    /// [`Study::point`] for a run of rows: `us` holds the rows' unit points (`d`
    /// coordinates each), `xs` as many parameter rows (the registry's length each) that
    /// hold the base values in every parameter that is neither varied nor derived (the
    /// others are written whatever they held); each row's result is appended to `mapped`.
    /// The same values as `point` row by row: the inputs go column by column (a
    /// distribution's kind is matched once per column, `Distribution::quantile_each`),
    /// then each row's derived parameters.
    pub fn points_on_base(
        &self,
        us: &[f64],
        d: usize,
        xs: &mut [f64],
        mapped: &mut Vec<Result<(), String>>,
    ) {
        let np = self.base.values.len();
        for (i, inp) in self.inputs.iter().enumerate().take(d) {
            let cells = (us.chunks_exact(d).map(|u| u[i])).zip(xs.chunks_exact_mut(np));
            let cells = cells.map(|(u, x)| (u, &mut x[inp.param]));
            match &inp.levels {
                Some(lv) => {
                    for (u, x) in cells {
                        *x = lv[crate::sampling::grid::level_index(u, lv.len())];
                    }
                }
                None => inp.dist.quantile_each(cells),
            }
        }
        mapped.extend(xs.chunks_exact_mut(np).map(|x| self.derive(x)));
    }

    /// The parameters that can differ from their base value in a row, ascending registry
    /// indices: the varied inputs and the derived parameters. The checkpoints store only
    /// these; every other parameter is its base value in every row.
    pub fn varying(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .inputs
            .iter()
            .map(|i| i.param)
            .chain(self.derived.iter().map(|d| d.param))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The study's base point: the base values with the derived parameters evaluated on
    /// them (loading checked that they evaluate there). The local analysis runs here.
    pub fn base_point(&self) -> Vec<f64> {
        let mut x = self.base.values.clone();
        for d in &self.derived {
            if let Ok(v) = d.eval(self.registry, &x) {
                x[d.param] = v;
            }
        }
        x
    }
}

/// Why a study cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("cannot read the study file {}: {reason}", path.display())]
    Read { path: PathBuf, reason: String },
    #[error("{0}")]
    Invalid(Diagnostics),
}

/// The largest study file or parameter-set file grouser reads (studies are a few KiB).
pub const MAX_STUDY_BYTES: u64 = 1 << 20;
/// The largest measurement file (`[calibration] data`) grouser reads.
pub const MAX_DATA_BYTES: u64 = 256 << 20;

/// Read a text input file: a regular file (never a FIFO, a device or a folder, which are
/// refused without blocking), at most `max` bytes, UTF-8. `Err` says why, and what to do.
pub fn read_text(path: &Path, max: u64) -> Result<String, String> {
    let bytes = read_bytes(path, max)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        format!("it is not UTF-8 text (invalid byte at offset {at}, line {line}): save it as UTF-8")
    })
}

/// Read an input file's bytes: a regular file (never a FIFO, a device or a folder, which
/// are refused without blocking), at most `max` bytes. `Err` says why, and what to do.
pub fn read_bytes(path: &Path, max: u64) -> Result<Vec<u8>, String> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    // O_NONBLOCK: opening a FIFO must not wait for a writer.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| format!("{e}: check the path"))?;
    let m = f.metadata().map_err(|e| e.to_string())?;
    let ft = m.file_type();
    if !ft.is_file() {
        let kind = if ft.is_dir() {
            "a folder"
        } else if ft.is_fifo() {
            "a FIFO (named pipe)"
        } else if ft.is_char_device() || ft.is_block_device() {
            "a device"
        } else if ft.is_socket() {
            "a socket"
        } else {
            "not a regular file"
        };
        return Err(format!(
            "it is {kind}, not a regular file: give a file's path"
        ));
    }
    if m.len() > max {
        return Err(format!(
            "it is {} bytes, more than the {max} bytes grouser reads from such a file: is it the right file?",
            m.len()
        ));
    }
    let mut bytes = Vec::with_capacity(m.len() as usize);
    f.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max {
        return Err(format!(
            "it is more than the {max} bytes grouser reads from such a file: is it the right file?"
        ));
    }
    Ok(bytes)
}

const TOP_KEYS: &[&str] = &[
    "study",
    "model",
    "base",
    "vary",
    "derived",
    "outputs",
    "design",
    "analysis",
    "run",
    "calibration",
    "inputs",
    "groups",
    "correlation",
];

/// Load and validate a study file.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let text = read_text(path, MAX_STUDY_BYTES).map_err(|reason| StudyError::Read {
        path: path.to_path_buf(),
        reason,
    })?;
    parse(path, &text).map_err(|d| StudyError::Invalid(Diagnostics(d)))
}

fn choice(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    key: &str,
    allowed: &[&str],
) -> Option<(String, Range<usize>)> {
    let (v, span) = t.string(src, key)?;
    if allowed.contains(&v.as_str()) {
        Some((v, span))
    } else {
        let path = t.key_path(key);
        src.error(
            span.clone(),
            &path,
            format!("`{v}` is not a valid choice"),
            format!(
                "use one of: {}",
                allowed
                    .iter()
                    .map(|a| format!("\"{a}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        None
    }
}

/// The `[study]` section: name, description, seed and output directory.
struct Header {
    name: String,
    description: String,
    seed: u64,
    output: PathBuf,
}

fn parse_header(src: &mut Source<'_>, top: &mut Table<'_, '_>, path: &Path) -> Header {
    let mut name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut description = String::new();
    let mut seed = 0u64;
    let mut output = PathBuf::from("runs").join(&name);
    match top.table(src, "study") {
        Some(mut t) => {
            if let Some((n, _)) = t.string(src, "name") {
                output = PathBuf::from("runs").join(&n);
                name = n;
            }
            description = t
                .string(src, "description")
                .map(|v| v.0)
                .unwrap_or_default();
            match t.unsigned(src, "seed") {
                Some((s, _)) => seed = s,
                None if t.table.get("seed").is_none() => src.error(
                    t.span.clone(),
                    "study.seed",
                    "missing `seed`",
                    "add `seed = 1` (any non-negative integer): results are reproducible from it",
                ),
                None => {}
            }
            if let Some((o, span)) = t.string(src, "output") {
                if o.trim().is_empty() {
                    src.error(
                        span,
                        "study.output",
                        "`output` is empty (it would mean the current folder)",
                        "name the output folder, e.g. output = \"runs/mystudy\"",
                    );
                } else {
                    output = PathBuf::from(o);
                }
            }
            t.finish(src, &["name", "description", "seed", "output"]);
        }
        None => src.error(
            0..0,
            "study",
            "missing [study] section",
            "add [study] with name and seed",
        ),
    }
    Header {
        name,
        description,
        seed,
        output,
    }
}

/// Parse and validate a study's text. `path` names the file in diagnostics and anchors
/// relative paths to parameter sets.
pub fn parse(path: &Path, text: &str) -> Result<Study, Vec<Diagnostic>> {
    let mut src = Source::new(path, text);
    let Some(root) = src.parse() else {
        return Err(src.diags);
    };
    let mut top = Table::new("", root.span(), root.get_ref());
    let mut extra_diags: Vec<Diagnostic> = Vec::new();
    let mut hasher = Sha256::new();
    hasher.update(text.as_bytes());
    let study_dir = path.parent().unwrap_or(Path::new("."));
    let Header {
        name,
        description,
        seed,
        output,
    } = parse_header(&mut src, &mut top, path);
    let mut nominal = Vec::new();
    let mut model = model::parse(&mut src, &mut top, &mut nominal);
    if !model.is_external() {
        inputs::refuse_inputs(&mut src, &mut top, model.build().name());
    }
    let registry = model.build().registry();
    let external = model.is_external().then_some(&nominal[..]);
    let mut declared_wheels = Vec::new();
    let mut base = base::parse(
        &mut src,
        &mut top,
        path,
        registry,
        &mut hasher,
        &mut extra_diags,
        &mut declared_wheels,
        external,
    );
    rover::reconcile_wheels(&mut src, &top, &mut model, &declared_wheels);
    let allow_outside = run::allow_outside_domain(&top);
    let (mut inputs, constants) = vary::parse(
        &mut src,
        &mut top,
        registry,
        base.as_ref(),
        &model,
        allow_outside,
        vary::DataFiles {
            study_dir,
            hasher: &mut hasher,
        },
    );
    // An external model's varied inputs come in its [inputs] order (TOML sorts [vary] by
    // key): a .npy design's columns and a SALib problem's names follow that order.
    if model.is_external() {
        inputs.sort_by_key(|i| i.param);
    }
    let vary_keys = vary::key_count(&top);
    if let (true, Some(b)) = (model.is_external(), base.as_mut()) {
        base::fill_external(&mut src, &top, b, &inputs, &constants);
    }
    let derived = derived::parse(
        &mut src,
        &mut top,
        registry,
        base.as_ref(),
        &inputs,
        &constants,
    );
    let model_outputs = model.build().outputs();
    let outputs = outputs::parse(&mut src, &mut top, model_outputs, registry);
    let lists: Vec<Option<usize>> = inputs
        .iter()
        .map(|i| i.levels.as_ref().map(Vec::len))
        .collect();
    let design = design::parse(&mut src, &mut top, &lists, vary_keys, seed);
    let analyses = analysis::parse(
        &mut src,
        &mut top,
        &design,
        model_outputs,
        &inputs,
        registry,
    );
    let run = run::parse(&mut src, &mut top, allow_outside);
    // The base point is evaluated only for a study that is otherwise valid: a rover whose
    // t_end is refused must not run its traverse first.
    if (analyses.local.is_some() || matches!(design, DesignSpec::Local))
        && src.diags.is_empty()
        && extra_diags.is_empty()
        && let Some(b) = &base
    {
        base::check_base_point(&mut src, &top, &model, b, &constants);
    }
    if model.is_external() {
        inputs::check_external(&mut src, &top, &analyses, &design);
    }
    let groups = groups::parse(&mut src, &mut top, registry, &inputs, &design);
    let correlation = correlation::parse(&mut src, &mut top, registry, &inputs);
    if correlation.is_some() {
        correlation::check(&mut src, &top, &design, &analyses);
    }
    let calibration = if model.is_external() {
        top.mark_used("calibration");
        None
    } else {
        calibration::parse(&mut src, &mut top, registry, study_dir, &mut hasher, &model)
    };

    top.finish(&mut src, TOP_KEYS);
    let mut diags = extra_diags;
    src.diags.sort_by_key(|d| (d.line, d.column));
    diags.extend(src.diags);
    if !diags.is_empty() {
        return Err(diags);
    }
    let mut base = base.expect("base is complete when there are no diagnostics");
    design::set_levels(&design, &mut inputs);
    for (pi, v) in constants {
        base.values[pi] = v;
    }
    let hash: String = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    Ok(Study {
        file: path.to_path_buf(),
        text: text.to_string(),
        hash,
        name,
        description,
        seed,
        output,
        model,
        registry,
        base,
        inputs,
        derived,
        outputs,
        design,
        analyses,
        run,
        calibration,
        groups,
        correlation,
    })
}
