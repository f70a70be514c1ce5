//! Study files (`studies/*.toml`): read in two stages, spanned raw TOML → validated
//! `Study`, collecting every problem with file:line:column, the key and the fix. This is
//! the only module that knows TOML. The file format is documented in `docs/study-files.md`
//! and by the commented examples in `studies/`.

pub mod diag;
pub mod expr;
pub mod sets;

use crate::analysis::local::LocalOptions;
use crate::model::Model;
use crate::model::paper::{GrouserCount, PaperModel, PaperOptions, Projection, ShearDisplacement};
use crate::model::testfns::{GFunction, Ishigami, Linear};
use crate::model::wong_reece::{Sidewall, WongReeceModel, WongReeceOptions};
use crate::params::wong::{SinkageInput, SlipInput, SoilForm};
use crate::params::{ParamSet, Registry};
use crate::sampling::designs::{self, Design};
use crate::sampling::distributions::Distribution;
use diag::{Diagnostic, Diagnostics, Source, Table};
use sha2::{Digest, Sha256};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The model a study runs, with its options.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSpec {
    Paper(PaperOptions),
    WongReece(WongReeceOptions),
    Ishigami,
    GFunction,
    Linear,
}

pub const MODEL_NAMES: &[&str] = &[
    "paper-2023",
    "wong-reece",
    "ishigami",
    "g-function",
    "linear",
];

impl ModelSpec {
    pub fn build(&self) -> Box<dyn Model> {
        match self {
            ModelSpec::Paper(o) => Box::new(PaperModel::new(o.clone())),
            ModelSpec::WongReece(o) => Box::new(WongReeceModel::new(o.clone())),
            ModelSpec::Ishigami => Box::new(Ishigami::default()),
            ModelSpec::GFunction => Box::new(GFunction::default()),
            ModelSpec::Linear => Box::new(Linear::default()),
        }
    }
}

/// One independent, varied input.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Position in the model's registry.
    pub param: usize,
    pub dist: Distribution,
}

/// The design of a study.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignSpec {
    MonteCarlo {
        n: u64,
    },
    LatinHypercube {
        n: u64,
    },
    Sobol {
        n: u64,
    },
    Saltelli {
        n: u64,
        second_order: bool,
    },
    Grid {
        points: Vec<u64>,
    },
    Morris {
        trajectories: u32,
        levels: u32,
    },
    /// No sampled rows: only the local analysis at the base point.
    Local,
}

impl DesignSpec {
    pub fn kind(&self) -> &'static str {
        match self {
            DesignSpec::MonteCarlo { .. } => "monte-carlo",
            DesignSpec::LatinHypercube { .. } => "latin-hypercube",
            DesignSpec::Sobol { .. } => "sobol",
            DesignSpec::Saltelli { .. } => "saltelli",
            DesignSpec::Grid { .. } => "grid",
            DesignSpec::Morris { .. } => "morris",
            DesignSpec::Local => "local",
        }
    }

    /// Build the lazy design over `d` unit dimensions.
    pub fn build(&self, d: usize, seed: u64) -> Result<Box<dyn Design>, String> {
        let e = |e: designs::DesignError| e.to_string();
        Ok(match self {
            DesignSpec::MonteCarlo { n } => {
                Box::new(designs::MonteCarlo::new(*n, d, seed).map_err(e)?)
            }
            DesignSpec::LatinHypercube { n } => {
                Box::new(designs::LatinHypercube::new(*n, d, seed).map_err(e)?)
            }
            DesignSpec::Sobol { n } => Box::new(designs::SobolPoints::new(*n, d, seed).map_err(e)?),
            DesignSpec::Saltelli { n, second_order } => {
                Box::new(designs::SaltelliDesign::new(*n, d, *second_order, seed).map_err(e)?)
            }
            DesignSpec::Grid { points } => match points.as_slice() {
                [n] => Box::new(designs::Grid1::new(*n).map_err(e)?),
                [a, b] => Box::new(designs::Grid2::new(*a, *b).map_err(e)?),
                _ => return Err("a grid has one or two dimensions".into()),
            },
            DesignSpec::Morris {
                trajectories,
                levels,
            } => Box::new(designs::MorrisDesign::new(*trajectories, d, *levels, seed).map_err(e)?),
            DesignSpec::Local => Box::new(NoRows { d }),
        })
    }
}

/// The design of a `local` study: no sampled rows.
struct NoRows {
    d: usize,
}

impl Design for NoRows {
    fn len(&self) -> u64 {
        0
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn point(&self, _index: u64, _out: &mut [f64]) {}
    fn block(&self, _index: u64) -> designs::Block {
        designs::Block::Sample
    }
    fn name(&self) -> &'static str {
        "local"
    }
}

/// Which analyses to run after the design has been evaluated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Analyses {
    pub local: Option<LocalOptions>,
    pub sobol: Option<SobolSpec>,
    pub morris: bool,
    pub regression: bool,
    pub dgsm: bool,
    pub pce: Option<PceSpec>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SobolSpec {
    pub bootstrap: usize,
    pub confidence: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PceSpec {
    pub degree: usize,
    pub q_norm: f64,
}

/// Run-time settings that do not change results.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Rows per chunk (the unit of parallel work and of checkpoints). Results do not depend
    /// on it.
    pub chunk: u64,
    /// Times at which each sample's trajectory is recorded (empty: none).
    pub trajectory_times: Vec<f64>,
    /// Let sampled values leave the parameter's domain (sweeps across a boundary, such as
    /// the paper's Fig. 3): such rows are recorded as invalid instead of rejecting the study.
    pub allow_outside_domain: bool,
}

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
}

/// Which measured trials a calibration (or a validation) uses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Selection {
    pub wheel: Option<String>,
    pub beta_deg: Option<f64>,
    pub vry_min_mm_s: Option<f64>,
    pub vry_max_mm_s: Option<f64>,
    /// Parameter values that replace the base values for these trials (from extra set
    /// files, e.g. another wheel's geometry).
    pub overrides: Vec<(usize, f64)>,
    /// How the selection is written, for reports.
    pub label: String,
}

/// The `[calibration]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSpec {
    pub data: PathBuf,
    pub select: Selection,
    pub sigma_dp: Option<f64>,
    pub sigma_z: Option<f64>,
    /// (parameter, low, high), SI; the start is the base value.
    pub fit: Vec<(usize, f64, f64)>,
    pub validate: Vec<Selection>,
    /// Leave each commanded rim speed (slip level) out in turn and predict it.
    pub hold_out_vry: bool,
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
    /// Fill a parameter vector for unit point `u` (one coordinate per input): base values,
    /// then inputs by inverse CDF, then derived parameters in dependency order.
    pub fn point(&self, u: &[f64], x: &mut [f64]) -> Result<(), String> {
        x.copy_from_slice(&self.base.values);
        for (inp, &ui) in self.inputs.iter().zip(u) {
            x[inp.param] = inp.dist.quantile(ui);
        }
        for d in &self.derived {
            x[d.param] = d.eval(self.registry, x)?;
        }
        Ok(())
    }
}

/// Why a study cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("cannot read study file {path}: {source}: check the path")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(Diagnostics),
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
];

/// Load and validate a study file.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|source| StudyError::Read {
        path: path.to_path_buf(),
        source,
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

    // [study]
    let mut name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut description = String::new();
    let mut seed = 0u64;
    let mut output = PathBuf::from("runs").join(&name);
    match top.table(&mut src, "study") {
        Some(mut t) => {
            if let Some((n, _)) = t.string(&mut src, "name") {
                output = PathBuf::from("runs").join(&n);
                name = n;
            }
            description = t
                .string(&mut src, "description")
                .map(|v| v.0)
                .unwrap_or_default();
            match t.unsigned(&mut src, "seed") {
                Some((s, _)) => seed = s,
                None if t.table.get("seed").is_none() => src.error(
                    t.span.clone(),
                    "study.seed",
                    "missing `seed`",
                    "add `seed = 1` (any non-negative integer): results are reproducible from it",
                ),
                None => {}
            }
            if let Some((o, _)) = t.string(&mut src, "output") {
                output = PathBuf::from(o);
            }
            t.finish(&mut src, &["name", "description", "seed", "output"]);
        }
        None => src.error(
            0..0,
            "study",
            "missing [study] section",
            "add [study] with name and seed",
        ),
    }

    // [model]
    let mut model = ModelSpec::Paper(PaperOptions::default());
    match top.table(&mut src, "model") {
        Some(mut t) => {
            let mname = choice(&mut src, &mut t, "name", MODEL_NAMES).map(|v| v.0);
            if mname.is_none() && t.table.get("name").is_none() {
                src.error(
                    t.span.clone(),
                    "model.name",
                    "missing `name`",
                    format!(
                        "add `name = \"paper-2023\"` (models: {})",
                        MODEL_NAMES.join(", ")
                    ),
                );
            }
            let paper_keys = [
                "preset",
                "projection",
                "shear_displacement",
                "grouser_cohesion",
                "grouser_count",
                "wheels",
                "weights",
                "time",
                "nodes",
                "grouser_angle",
            ];
            match mname.as_deref() {
                Some("paper-2023") | None => {
                    let mut o = PaperOptions::default();
                    if let Some((p, _)) =
                        choice(&mut src, &mut t, "preset", &["literal", "best-supported"])
                    {
                        o = if p == "literal" {
                            PaperOptions::literal()
                        } else {
                            PaperOptions::best_supported()
                        };
                    }
                    if let Some((v, _)) =
                        choice(&mut src, &mut t, "projection", &["none", "sin-theta-max"])
                    {
                        o.projection = if v == "none" {
                            Projection::None
                        } else {
                            Projection::SinThetaMax
                        };
                    }
                    if let Some((v, _)) = choice(
                        &mut src,
                        &mut t,
                        "shear_displacement",
                        &["printed", "slip-factor"],
                    ) {
                        o.shear_displacement = if v == "printed" {
                            ShearDisplacement::Printed
                        } else {
                            ShearDisplacement::SlipFactor
                        };
                    }
                    if let Some((v, _)) = t.boolean(&mut src, "grouser_cohesion") {
                        o.grouser_cohesion = v;
                    }
                    if let Some((v, _)) =
                        choice(&mut src, &mut t, "grouser_count", &["ceil", "fractional"])
                    {
                        o.grouser_count = if v == "ceil" {
                            GrouserCount::Ceil
                        } else {
                            GrouserCount::Fractional
                        };
                    }
                    if let Some((v, span)) = t.unsigned(&mut src, "wheels") {
                        if v == 0 || v > 64 {
                            src.error(
                                span,
                                "model.wheels",
                                format!("wheels must be between 1 and 64, got {v}"),
                                "give the number of identical wheels, e.g. 4",
                            );
                        } else {
                            o.wheels = v as u32;
                        }
                    }
                    if let Some((v, span)) = t.number(&mut src, "time") {
                        if v <= 0.0 {
                            src.error(
                                span,
                                "model.time",
                                format!("time must be > 0 s, got {v}"),
                                "give the propagation time T in seconds, e.g. 1.0",
                            );
                        } else {
                            o.time = v;
                        }
                    }
                    if let Some(n) =
                        nodes_option(&mut src, &mut t, crate::model::paper::DEFAULT_NODES, 2e-8)
                    {
                        o.nodes = n;
                    }
                    if let Some((v, _)) = t.number(&mut src, "grouser_angle") {
                        o.grouser_angle = v;
                    }
                    if let Some(mut w) = t.table(&mut src, "weights") {
                        for (k, slot) in [
                            ("normal", &mut o.weights.normal),
                            ("shear", &mut o.weights.shear),
                            ("grouser", &mut o.weights.grouser),
                        ] {
                            if let Some((v, _)) = w.number(&mut src, k) {
                                *slot = v;
                            }
                        }
                        w.finish(&mut src, &["normal", "shear", "grouser"]);
                    }
                    model = ModelSpec::Paper(o);
                    let mut known = vec!["name"];
                    known.extend(paper_keys);
                    t.finish(&mut src, &known);
                }
                Some("wong-reece") => {
                    let mut o = WongReeceOptions::default();
                    if let Some((v, _)) =
                        choice(&mut src, &mut t, "form", &["bekker", "reece", "reece-k"])
                    {
                        o.form = SoilForm::from_tag(&v).unwrap_or(SoilForm::Reece);
                    }
                    if let Some((v, _)) = choice(&mut src, &mut t, "slip", &["ratio", "kinematic"])
                    {
                        o.slip = if v == "ratio" {
                            SlipInput::Ratio
                        } else {
                            SlipInput::Kinematic
                        };
                    }
                    if let Some((v, _)) =
                        choice(&mut src, &mut t, "sinkage", &["entry-angle", "load"])
                    {
                        o.sinkage = if v == "load" {
                            SinkageInput::Load
                        } else {
                            SinkageInput::EntryAngle
                        };
                    }
                    if let Some((v, _)) = t.boolean(&mut src, "grouser_thrust") {
                        o.grouser_thrust = v;
                    }
                    if let Some((v, _)) = choice(
                        &mut src,
                        &mut t,
                        "sidewall",
                        &["off", "sin-beta", "ishigami"],
                    ) {
                        o.sidewall = match v.as_str() {
                            "off" => Sidewall::Off,
                            "ishigami" => Sidewall::Ishigami,
                            _ => Sidewall::SinBeta,
                        };
                    }
                    if let Some(n) = nodes_option(
                        &mut src,
                        &mut t,
                        crate::model::wong_reece::DEFAULT_NODES,
                        1e-9,
                    ) {
                        o.nodes = n;
                    }
                    if let Some((v, span)) = t.number(&mut src, "max_entry_angle") {
                        if !(v > 0.0 && v <= std::f64::consts::FRAC_PI_2) {
                            src.error(
                                span,
                                "model.max_entry_angle",
                                format!("max_entry_angle must be in (0, π/2], got {v}"),
                                "give an angle in rad, e.g. 1.0",
                            );
                        } else {
                            o.max_entry_angle = v;
                        }
                    }
                    for k in paper_keys {
                        if let Some(v) = t.raw(k) {
                            src.error(
                                v.span(),
                                &format!("model.{k}"),
                                format!("`{k}` is an option of paper-2023, not of wong-reece"),
                                "remove it",
                            );
                        }
                    }
                    model = ModelSpec::WongReece(o);
                    t.finish(
                        &mut src,
                        &[
                            "name",
                            "form",
                            "slip",
                            "sinkage",
                            "grouser_thrust",
                            "sidewall",
                            "nodes",
                            "max_entry_angle",
                        ],
                    );
                }
                Some(other) => {
                    model = match other {
                        "ishigami" => ModelSpec::Ishigami,
                        "g-function" => ModelSpec::GFunction,
                        _ => ModelSpec::Linear,
                    };
                    for k in paper_keys {
                        if let Some(v) = t.raw(k) {
                            src.error(
                                v.span(),
                                &format!("model.{k}"),
                                format!("`{k}` is an option of paper-2023, not of {other}"),
                                "remove it",
                            );
                        }
                    }
                    t.finish(&mut src, &["name"]);
                }
            }
        }
        None => src.error(
            0..0,
            "model",
            "missing [model] section",
            "add [model] with name = \"paper-2023\"",
        ),
    }
    let registry = model.build().registry();

    // [base]
    let mut entries: Vec<(String, f64, Option<f64>, String)> = Vec::new();
    let mut base_span = 0..0;
    let study_dir = path.parent().unwrap_or(Path::new("."));
    // A set file that cannot be read or parsed is reported once; the parameters it would
    // have provided are then not reported as missing one by one.
    let mut set_errors = false;
    if let Some(mut t) = top.table(&mut src, "base") {
        base_span = t.span.clone();
        if let Some(files) = t.strings(&mut src, "sets") {
            for (f, span) in files {
                let p = study_dir.join(&f);
                match std::fs::read_to_string(&p) {
                    Err(e) => {
                        set_errors = true;
                        src.error(
                            span,
                            "base.sets",
                            format!("cannot read parameter set `{}`: {e}", p.display()),
                            "paths are relative to the study file's directory",
                        )
                    }
                    Ok(settext) => {
                        hasher.update(settext.as_bytes());
                        match sets::parse_set(&p, &settext, registry) {
                            Ok(set) => {
                                for v in set.values {
                                    entries.push((v.key, v.value, v.sd, v.provenance));
                                }
                            }
                            Err(d) => {
                                set_errors = true;
                                extra_diags.extend(d)
                            }
                        }
                    }
                }
            }
        }
        if let Some(mut vals) = t.table(&mut src, "values") {
            for (key, kspan) in vals.keys() {
                vals.mark_used(&key);
                let Some(spec) = registry.get(&key) else {
                    let hint = registry.did_you_mean(&key);
                    src.error(
                        kspan,
                        &format!("base.values.{key}"),
                        format!("unknown parameter `{key}`"),
                        format!(
                            "{hint}parameters: {}",
                            registry.keys().collect::<Vec<_>>().join(", ")
                        ),
                    );
                    continue;
                };
                let Some((v, vspan)) = vals.number(&mut src, &key) else {
                    continue;
                };
                if !spec.domain.contains(v) {
                    src.error(
                        vspan,
                        &format!("base.values.{key}"),
                        format!(
                            "{} = {v} is outside its domain ({})",
                            spec.symbol, spec.domain
                        ),
                        format!("give a value {} (SI unit {})", spec.domain, spec.unit),
                    );
                    continue;
                }
                // inline values override the set files
                entries.retain(|e| e.0 != key);
                let (line, _) = src.line_col(kspan.start);
                entries.push((key, v, None, format!("{}:{line}", path.display())));
            }
        }
        t.finish(&mut src, &["sets", "values"]);
    } else {
        src.error(
            0..0,
            "base",
            "missing [base] section",
            "add [base] with sets = [\"../data/...\"] or values = { ... }",
        );
    }
    let base = match ParamSet::from_entries(registry, &entries) {
        Ok(b) => Some(b),
        Err(errs) => {
            if !set_errors {
                let missing: Vec<&str> = errs
                    .iter()
                    .filter_map(|e| match e {
                        crate::params::SetError::Missing { key, .. } => Some(*key),
                        _ => None,
                    })
                    .collect();
                if missing.len() > 1 {
                    src.error(
                        base_span.clone(),
                        "base",
                        format!("{} parameters are missing: {}", missing.len(), missing.join(", ")),
                        "name parameter-set files under `sets = [...]` (e.g. \"../data/rovers/khm.toml\", \"../data/soils/paper-table2.toml\"), or give the values under [base] values",
                    );
                }
                for e in errs.iter().filter(|e| {
                    missing.len() <= 1 || !matches!(e, crate::params::SetError::Missing { .. })
                }) {
                    src.error(
                        base_span.clone(),
                        "base",
                        e.to_string(),
                        "complete the parameter sets, or add the value under [base] values",
                    );
                }
            }
            None
        }
    };

    // [vary]
    let mut inputs: Vec<Input> = Vec::new();
    let mut constants: Vec<(usize, f64)> = Vec::new();
    let allow_outside = top
        .table
        .get("run")
        .and_then(|r| match r.get_ref() {
            toml::de::DeValue::Table(t) => t
                .get("allow_outside_domain")
                .map(|v| matches!(v.get_ref(), toml::de::DeValue::Boolean(true))),
            _ => None,
        })
        .unwrap_or(false);
    if let Some(mut t) = top.table(&mut src, "vary") {
        for (key, kspan) in t.keys() {
            t.mark_used(&key);
            let kp = format!("vary.{key}");
            let Some(pi) = registry.index(&key) else {
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!(
                        "{hint}parameters: {}",
                        registry.keys().collect::<Vec<_>>().join(", ")
                    ),
                );
                continue;
            };
            let Some(mut dt) = t.table(&mut src, &key) else {
                continue;
            };
            let reference = base.as_ref().map(|b| b.values[pi]);
            if let Some(dist) = parse_distribution(&mut src, &mut dt, reference) {
                let spec = registry.specs[pi];
                if let Err(e) = dist.validate() {
                    src.error(
                        dt.span.clone(),
                        &kp,
                        e.to_string(),
                        "fix the distribution's parameters",
                    );
                } else {
                    let (lo, hi) = dist.support();
                    let (dlo, dhi) = spec.domain.interval();
                    let outside = lo < dlo
                        || hi > dhi
                        || (spec.domain.lower_open() && lo <= dlo && dlo.is_finite())
                        || (spec.domain.upper_open() && hi >= dhi && dhi.is_finite());
                    if outside && !allow_outside {
                        src.error(dt.span.clone(), &kp, format!("the distribution's support [{lo}, {hi}] leaves the domain of {} ({})", spec.symbol, spec.domain), "narrow the bounds (use truncated-normal for an unbounded distribution), or set `allow_outside_domain = true` under [run] to record such rows as invalid");
                    }
                    // n_g is an integer, unless partial grouser contact is modelled.
                    let fractional = matches!(&model, ModelSpec::Paper(o) if o.grouser_count == GrouserCount::Fractional);
                    if spec.domain.is_integer()
                        && !dist.is_discrete()
                        && !matches!(dist, Distribution::Constant { .. })
                        && !allow_outside
                        && !fractional
                    {
                        src.error(dt.span.clone(), &kp, format!("{} takes integer values, but `{}` is continuous", spec.symbol, dist.kind()), "use dist = \"discrete-uniform\", or set grouser_count = \"fractional\" under [model], which makes non-integer values meaningful");
                    }
                    match dist {
                        Distribution::Constant { value } => constants.push((pi, value)),
                        d => inputs.push(Input { param: pi, dist: d }),
                    }
                }
            }
        }
    }

    let vary_keys = match top.table.get("vary").map(|v| v.get_ref()) {
        Some(toml::de::DeValue::Table(t)) => t.len(),
        _ => 0,
    };

    // [derived]
    let mut derived: Vec<expr::Derived> = Vec::new();
    if let Some(mut t) = top.table(&mut src, "derived") {
        let mut raw = Vec::new();
        for (key, kspan) in t.keys() {
            let kp = format!("derived.{key}");
            let Some(pi) = registry.index(&key) else {
                t.mark_used(&key);
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!("{hint}a derived parameter must be one of the model's parameters"),
                );
                continue;
            };
            let Some((e, espan)) = t.string(&mut src, &key) else {
                continue;
            };
            if inputs.iter().any(|i| i.param == pi) || constants.iter().any(|c| c.0 == pi) {
                src.error(
                    kspan,
                    &kp,
                    format!("`{key}` is both varied and derived"),
                    "remove it from [vary] or from [derived]",
                );
                continue;
            }
            raw.push((pi, e, espan));
        }
        match expr::compile_all(registry, &raw) {
            Ok(d) => {
                // evalexpr accepts some incomplete expressions ("w_w +"): evaluate each
                // once at the base point so that they fail here, not in every row.
                if let Some(b) = &base {
                    let mut x = b.values.clone();
                    for (pi, v) in &constants {
                        x[*pi] = *v;
                    }
                    for dv in &d {
                        match dv.eval(registry, &x) {
                            Ok(v) => x[dv.param] = v,
                            Err(e) => {
                                let span = raw
                                    .iter()
                                    .find(|r| r.0 == dv.param)
                                    .map(|r| r.2.clone())
                                    .unwrap_or(0..0);
                                src.error(span, &format!("derived.{}", registry.specs[dv.param].key), format!("the expression cannot be evaluated at the base point: {e}"), "write a complete arithmetic expression over parameter keys, e.g. \"2.0 + 4 * 0.06925 * w_w / 0.00762\"");
                            }
                        }
                    }
                }
                derived = d
            }
            Err(errs) => {
                for (span, key, msg, help) in errs {
                    src.error(span, &key, msg, help);
                }
            }
        }
    }

    // [outputs]
    let model_outputs = model.build().outputs();
    let mut outputs: Vec<usize> = (0..model_outputs.len()).collect();
    if let Some(mut t) = top.table(&mut src, "outputs") {
        if let Some(keep) = t.strings(&mut src, "keep") {
            outputs.clear();
            for (k, span) in keep {
                match model_outputs.iter().position(|o| o.key == k) {
                    Some(i) if !outputs.contains(&i) => outputs.push(i),
                    Some(_) => src.error(
                        span,
                        "outputs.keep",
                        format!("output `{k}` listed twice"),
                        "list each output once",
                    ),
                    None => src.error(
                        span,
                        "outputs.keep",
                        format!("unknown output `{k}`"),
                        format!(
                            "the model's outputs are {}",
                            model_outputs
                                .iter()
                                .map(|o| o.key)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ),
                }
            }
            if outputs.is_empty() {
                src.error(
                    t.span.clone(),
                    "outputs.keep",
                    "no outputs to keep",
                    "list at least one output, e.g. keep = [\"p\"]",
                );
            }
        }
        t.finish(&mut src, &["keep"]);
    }

    // [design]
    let mut design = DesignSpec::Local;
    let d = inputs.len();
    match top.table(&mut src, "design") {
        Some(mut t) => {
            let kinds = ["monte-carlo", "latin-hypercube", "sobol", "saltelli", "grid", "morris", "local"];
            let kind = choice(&mut src, &mut t, "kind", &kinds);
            if kind.is_none() && t.table.get("kind").is_none() {
                src.error(t.span.clone(), "design.kind", "missing `kind`", format!("use one of: {}", kinds.join(", ")));
            }
            let n = t.unsigned(&mut src, "n");
            let need_n = |src: &mut Source<'_>, n: &Option<(u64, Range<usize>)>, span: &Range<usize>| -> u64 {
                match n {
                    Some((0, s)) => {
                        src.error(s.clone(), "design.n", "n must be > 0", "give the number of samples (base rows for saltelli)");
                        0
                    }
                    Some((v, _)) => *v,
                    None => {
                        src.error(span.clone(), "design.n", "missing `n`", "give the number of samples, e.g. n = 1024");
                        0
                    }
                }
            };
            let mut known = vec!["kind"];
            if let Some((k, kspan)) = kind {
                let span = t.span.clone();
                design = match k.as_str() {
                    "monte-carlo" => DesignSpec::MonteCarlo { n: need_n(&mut src, &n, &span) },
                    "latin-hypercube" => DesignSpec::LatinHypercube { n: need_n(&mut src, &n, &span) },
                    "sobol" => DesignSpec::Sobol { n: need_n(&mut src, &n, &span) },
                    "saltelli" => {
                        known.push("second_order");
                        let so = t.boolean(&mut src, "second_order").map(|v| v.0).unwrap_or(false);
                        DesignSpec::Saltelli { n: need_n(&mut src, &n, &span), second_order: so }
                    }
                    "grid" => {
                        known.push("points");
                        let pts_span = t.table.get("points").map(|v| v.span()).unwrap_or_else(|| kspan.clone());
                        let pts: Vec<u64> = t.numbers(&mut src, "points").unwrap_or_default().iter().map(|(v, _)| *v as u64).collect();
                        if pts.len() != d || !(1..=2).contains(&d) {
                            src.error(pts_span.clone(), "design.points", format!("a grid needs one point count per varied parameter (1 or 2 of them); {d} varied, {} counts given", pts.len()), "vary one or two parameters and give points = [n] or [n1, n2]");
                        }
                        if pts.iter().any(|p| *p < 2) {
                            src.error(pts_span, "design.points", "each grid dimension needs at least 2 points", "give counts >= 2");
                        }
                        DesignSpec::Grid { points: pts }
                    }
                    "morris" => {
                        known.extend(["trajectories", "levels"]);
                        let r = t.unsigned(&mut src, "trajectories").map(|v| v.0).unwrap_or(10);
                        let (levels, lspan) = t.unsigned(&mut src, "levels").unwrap_or((4, kspan.clone()));
                        if levels < 2 || levels % 2 == 1 {
                            src.error(lspan, "design.levels", format!("levels must be an even number >= 2, got {levels}"), "use levels = 4");
                        }
                        DesignSpec::Morris { trajectories: r as u32, levels: levels as u32 }
                    }
                    _ => DesignSpec::Local,
                };
                if !matches!(design, DesignSpec::Local | DesignSpec::Grid { .. }) && vary_keys == 0 {
                    src.error(kspan.clone(), "design.kind", format!("a {k} design needs at least one varied parameter"), "add distributions under [vary], or use kind = \"local\"");
                }
                if matches!(design, DesignSpec::MonteCarlo { .. } | DesignSpec::LatinHypercube { .. } | DesignSpec::Sobol { .. } | DesignSpec::Saltelli { .. }) {
                    known.push("n");
                } else if n.is_some() {
                    src.error(kspan.clone(), "design.n", format!("`n` does not apply to a {k} design"), "remove it");
                }
                if d > 0 && src.diags.is_empty() {
                    if let Err(e) = design.build(d, seed) {
                        src.error(kspan, "design", format!("the design cannot be built: {e}"), "reduce n or the number of varied parameters");
                    }
                }
            }
            t.finish(&mut src, &known);
        }
        None if top.table.get("calibration").is_some() => {}
        None => src.error(0..0, "design", "missing [design] section", "add [design] with kind = \"saltelli\" (or monte-carlo, latin-hypercube, sobol, grid, morris, local)"),
    }

    // [analysis]
    let mut analyses = Analyses::default();
    if let Some(mut t) = top.table(&mut src, "analysis") {
        if let Some(v) = t.raw("local") {
            match v.get_ref() {
                toml::de::DeValue::Boolean(true) => analyses.local = Some(LocalOptions::default()),
                toml::de::DeValue::Boolean(false) => {}
                toml::de::DeValue::Table(lt) => {
                    let mut lt = Table::new("analysis.local", v.span(), lt);
                    let mut o = LocalOptions::default();
                    if let Some((h, span)) = lt.number(&mut src, "h0") {
                        if h <= 0.0 {
                            src.error(
                                span,
                                "analysis.local.h0",
                                format!("h0 must be > 0, got {h}"),
                                "the paper uses h0 = 1e-6",
                            );
                        }
                        o.h0 = h;
                    }
                    if let Some((i, _)) = lt.unsigned(&mut src, "iterations") {
                        o.iterations = i as usize;
                    }
                    if let Some((i, span)) = lt.unsigned(&mut src, "discard") {
                        if i as usize >= o.iterations {
                            src.error(
                                span,
                                "analysis.local.discard",
                                "discard must be smaller than iterations",
                                "the paper discards 10 of 1000",
                            );
                        }
                        o.discard = i as usize;
                    }
                    if let Some(outs) = lt.strings(&mut src, "eq17_outputs") {
                        o.eq17_outputs = outs
                            .iter()
                            .filter_map(|(k, span)| {
                                let p = model_outputs.iter().position(|o| o.key == k);
                                if p.is_none() {
                                    src.error(
                                        span.clone(),
                                        "analysis.local.eq17_outputs",
                                        format!("unknown output `{k}`"),
                                        "use output keys such as \"p\"",
                                    );
                                }
                                p
                            })
                            .collect();
                    }
                    lt.finish(&mut src, &["h0", "iterations", "discard", "eq17_outputs"]);
                    analyses.local = Some(o);
                }
                other => src.error(
                    v.span(),
                    "analysis.local",
                    format!(
                        "expected true, false or a table, found {}",
                        diag::kind(other)
                    ),
                    "write local = true",
                ),
            }
        }
        if let Some(v) = t.raw("sobol") {
            let mut spec = SobolSpec {
                bootstrap: 100,
                confidence: 0.95,
            };
            match v.get_ref() {
                toml::de::DeValue::Boolean(b) => {
                    if !b {
                        spec.bootstrap = usize::MAX;
                    }
                }
                toml::de::DeValue::Table(st) => {
                    let mut st = Table::new("analysis.sobol", v.span(), st);
                    if let Some((b, _)) = st.unsigned(&mut src, "bootstrap") {
                        spec.bootstrap = b as usize;
                    }
                    if let Some((c, span)) = st.number(&mut src, "confidence") {
                        if !(0.0 < c && c < 1.0) {
                            src.error(
                                span,
                                "analysis.sobol.confidence",
                                format!("confidence must be in (0, 1), got {c}"),
                                "use 0.95",
                            );
                        }
                        spec.confidence = c;
                    }
                    st.finish(&mut src, &["bootstrap", "confidence"]);
                }
                other => src.error(
                    v.span(),
                    "analysis.sobol",
                    format!("expected true or a table, found {}", diag::kind(other)),
                    "write sobol = { bootstrap = 100 }",
                ),
            }
            if spec.bootstrap != usize::MAX {
                if !matches!(design, DesignSpec::Saltelli { .. }) {
                    src.error(
                        v.span(),
                        "analysis.sobol",
                        format!(
                            "Sobol' indices need a saltelli design, this study's design is {}",
                            design.kind()
                        ),
                        "set kind = \"saltelli\" under [design]",
                    );
                }
                analyses.sobol = Some(spec);
            }
        }
        if let Some((b, span)) = t.boolean(&mut src, "morris") {
            if b && !matches!(design, DesignSpec::Morris { .. }) {
                src.error(
                    span,
                    "analysis.morris",
                    format!(
                        "Morris screening needs a morris design, this study's design is {}",
                        design.kind()
                    ),
                    "set kind = \"morris\" under [design]",
                );
            }
            analyses.morris = b;
        }
        for (key, slot) in [
            ("regression", &mut analyses.regression),
            ("dgsm", &mut analyses.dgsm),
        ] {
            if let Some((b, span)) = t.boolean(&mut src, key) {
                if b && !matches!(
                    design,
                    DesignSpec::MonteCarlo { .. }
                        | DesignSpec::LatinHypercube { .. }
                        | DesignSpec::Sobol { .. }
                        | DesignSpec::Saltelli { .. }
                ) {
                    src.error(span, &format!("analysis.{key}"), format!("{key} needs a random design (monte-carlo, latin-hypercube, sobol or saltelli), this study's design is {}", design.kind()), "change [design] kind");
                }
                *slot = b;
            }
        }
        if let Some(mut pt) = t.table(&mut src, "pce") {
            let degree = pt
                .unsigned(&mut src, "degree")
                .map(|v| v.0 as usize)
                .unwrap_or(4);
            let q_norm = pt.number(&mut src, "q_norm").map(|v| v.0).unwrap_or(1.0);
            if !(q_norm > 0.0 && q_norm <= 1.0) {
                src.error(
                    pt.span.clone(),
                    "analysis.pce.q_norm",
                    format!("q_norm must be in (0, 1], got {q_norm}"),
                    "use 1 (total degree) or e.g. 0.75 (hyperbolic)",
                );
            }
            for inp in &inputs {
                if !matches!(
                    inp.dist,
                    Distribution::Uniform { .. } | Distribution::Normal { .. }
                ) {
                    src.error(
                        pt.span.clone(),
                        "analysis.pce",
                        format!(
                            "the PCE supports uniform and normal inputs; `{}` is {}",
                            registry.specs[inp.param].key,
                            inp.dist.kind()
                        ),
                        "use uniform or normal distributions for a PCE study",
                    );
                }
            }
            pt.finish(&mut src, &["degree", "q_norm"]);
            analyses.pce = Some(PceSpec { degree, q_norm });
        }
        t.finish(
            &mut src,
            &["local", "sobol", "morris", "regression", "dgsm", "pce"],
        );
    }

    // [run]
    let mut run = RunSpec {
        chunk: 4096,
        trajectory_times: Vec::new(),
        allow_outside_domain: allow_outside,
    };
    if let Some(mut t) = top.table(&mut src, "run") {
        if let Some((c, span)) = t.unsigned(&mut src, "chunk") {
            if c == 0 {
                src.error(
                    span,
                    "run.chunk",
                    "chunk must be > 0",
                    "use e.g. chunk = 4096",
                );
            } else {
                run.chunk = c;
            }
        }
        if let Some(times) = t.numbers(&mut src, "trajectory_times") {
            for (v, span) in &times {
                if *v < 0.0 {
                    src.error(
                        span.clone(),
                        "run.trajectory_times",
                        format!("times must be >= 0 s, got {v}"),
                        "give times in seconds from the start",
                    );
                }
            }
            run.trajectory_times = times.into_iter().map(|v| v.0).collect();
        }
        let _ = t.boolean(&mut src, "allow_outside_domain");
        t.finish(
            &mut src,
            &["chunk", "trajectory_times", "allow_outside_domain"],
        );
    }

    // [calibration]
    let mut calibration = None;
    if let Some(mut t) = top.table(&mut src, "calibration") {
        calibration = parse_calibration(&mut src, &mut t, registry, study_dir, &mut hasher);
        let model_name = match &model {
            ModelSpec::WongReece(_) => "wong-reece",
            _ => "other",
        };
        if model_name != "wong-reece" {
            src.error(
                t.span.clone(),
                "calibration",
                "calibration against single-wheel data needs the wong-reece model",
                "set name = \"wong-reece\" under [model]",
            );
        }
        t.finish(
            &mut src,
            &[
                "data", "select", "targets", "report", "fit", "validate", "hold_out",
            ],
        );
    }

    top.finish(&mut src, TOP_KEYS);
    let mut diags = extra_diags;
    src.diags.sort_by_key(|d| (d.line, d.column));
    diags.extend(src.diags);
    if !diags.is_empty() {
        return Err(diags);
    }
    let mut base = base.expect("base is complete when there are no diagnostics");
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
    })
}

/// The `nodes` option of a wheel model (2 to 1000 Gauss-Legendre nodes per region).
fn nodes_option(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    default: usize,
    accuracy: f64,
) -> Option<usize> {
    let (v, span) = t.unsigned(src, "nodes")?;
    if (2..=1000).contains(&v) {
        Some(v as usize)
    } else {
        src.error(
            span,
            "model.nodes",
            format!("nodes must be between 2 and 1000, got {v}"),
            format!("the default {default} is within {accuracy:e} of a converged reference"),
        );
        None
    }
}

/// Parse one trial selection (`{ wheel = "grouser", beta_deg = 0.0, vry_min_mm_s = 10.0 }`).
fn parse_selection(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    registry: Registry,
    study_dir: &Path,
    hasher: &mut Sha256,
) -> Selection {
    let mut sel = Selection {
        wheel: t.string(src, "wheel").map(|v| v.0),
        beta_deg: t.number(src, "beta_deg").map(|v| v.0),
        vry_min_mm_s: t.number(src, "vry_min_mm_s").map(|v| v.0),
        vry_max_mm_s: t.number(src, "vry_max_mm_s").map(|v| v.0),
        overrides: Vec::new(),
        label: String::new(),
    };
    if let Some(files) = t.strings(src, "sets") {
        for (f, span) in files {
            let p = study_dir.join(&f);
            match std::fs::read_to_string(&p) {
                Err(e) => src.error(
                    span,
                    &t.key_path("sets"),
                    format!("cannot read parameter set `{}`: {e}", p.display()),
                    "paths are relative to the study file's directory",
                ),
                Ok(text) => {
                    hasher.update(text.as_bytes());
                    match sets::parse_set(&p, &text, registry) {
                        Ok(set) => sel.overrides.extend(
                            set.values
                                .iter()
                                .filter_map(|v| registry.index(&v.key).map(|i| (i, v.value))),
                        ),
                        Err(d) => {
                            for x in d {
                                src.diags.push(x);
                            }
                        }
                    }
                }
            }
        }
    }
    t.finish(
        src,
        &["wheel", "beta_deg", "vry_min_mm_s", "vry_max_mm_s", "sets"],
    );
    let mut parts = Vec::new();
    if let Some(w) = &sel.wheel {
        parts.push(format!("wheel {w}"));
    }
    if let Some(b) = sel.beta_deg {
        parts.push(format!("β {b}°"));
    }
    if let Some(v) = sel.vry_min_mm_s {
        parts.push(format!("V_ry ≥ {v} mm/s"));
    }
    if let Some(v) = sel.vry_max_mm_s {
        parts.push(format!("V_ry ≤ {v} mm/s"));
    }
    sel.label = parts.join(", ");
    sel
}

fn parse_calibration(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    registry: Registry,
    study_dir: &Path,
    hasher: &mut Sha256,
) -> Option<CalibrationSpec> {
    let data = match t.string(src, "data") {
        Some((d, span)) => {
            let p = study_dir.join(&d);
            match std::fs::read(&p) {
                Ok(bytes) => hasher.update(&bytes),
                Err(e) => src.error(
                    span,
                    "calibration.data",
                    format!("cannot read measurements `{}`: {e}", p.display()),
                    "paths are relative to the study file's directory",
                ),
            }
            p
        }
        None => {
            src.error(t.span.clone(), "calibration.data", "missing `data`", "name the measured single-wheel CSV, e.g. data = \"../data/measurements/pavlov-johnson-single-wheel.csv\"");
            PathBuf::new()
        }
    };
    let select = match t.table(src, "select") {
        Some(mut st) => parse_selection(src, &mut st, registry, study_dir, hasher),
        None => Selection::default(),
    };
    let (mut sigma_dp, mut sigma_z) = (None, None);
    if let Some(mut tt) = t.table(src, "targets") {
        for (key, slot) in [("DP", &mut sigma_dp), ("z", &mut sigma_z)] {
            if let Some((v, span)) = tt.number(src, key) {
                if v <= 0.0 {
                    src.error(
                        span,
                        &format!("calibration.targets.{key}"),
                        format!("the standard uncertainty must be > 0, got {v}"),
                        "give the measurement's standard uncertainty in SI units (N, m)",
                    );
                } else {
                    *slot = Some(v);
                }
            }
        }
        tt.finish(src, &["DP", "z"]);
    }
    if sigma_dp.is_none() && sigma_z.is_none() {
        src.error(
            t.span.clone(),
            "calibration.targets",
            "no calibration target",
            "give targets = { DP = 0.33 } (and/or z = 0.001)",
        );
    }
    let _ = t.strings(src, "report");
    let mut fit = Vec::new();
    if let Some(ft) = t.table(src, "fit") {
        for (key, kspan) in ft.keys() {
            let kp = format!("calibration.fit.{key}");
            let Some(pi) = registry.index(&key) else {
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!("{hint}fit parameters of the model"),
                );
                continue;
            };
            let mut ftab = Table::new("calibration.fit", ft.span.clone(), ft.table);
            match ftab.numbers(src, &key) {
                Some(v) if v.len() == 2 && v[0].0 < v[1].0 => fit.push((pi, v[0].0, v[1].0)),
                Some(_) => src.error(
                    kspan,
                    &kp,
                    "bounds must be [low, high] with low < high",
                    "write e.g. fit.phi = [0.44, 0.79]",
                ),
                None => {}
            }
        }
    }
    if fit.is_empty() {
        src.error(
            t.span.clone(),
            "calibration.fit",
            "no parameter to fit",
            "add e.g. fit.phi = [0.44, 0.79] (bounds in SI)",
        );
    }
    let mut validate = Vec::new();
    if let Some((arr, _)) = t.array(src, "validate") {
        for (i, v) in arr.iter().enumerate() {
            match v.get_ref() {
                toml::de::DeValue::Table(vt) => {
                    let mut vt = Table::new(&format!("calibration.validate[{i}]"), v.span(), vt);
                    validate.push(parse_selection(src, &mut vt, registry, study_dir, hasher));
                }
                other => src.error(
                    v.span(),
                    "calibration.validate",
                    format!("expected a table, found {}", diag::kind(other)),
                    "write validate = [{ wheel = \"smooth\", beta_deg = 0.0 }]",
                ),
            }
        }
    }
    let hold_out_vry = match t.string(src, "hold_out") {
        Some((h, _)) if h == "vry" => true,
        Some((h, span)) => {
            src.error(
                span,
                "calibration.hold_out",
                format!("`{h}` is not a valid choice"),
                "use \"vry\" (leave each slip level out in turn)",
            );
            false
        }
        None => false,
    };
    Some(CalibrationSpec {
        data,
        select,
        sigma_dp,
        sigma_z,
        fit,
        validate,
        hold_out_vry,
    })
}

/// Parse one `[vary]` entry. `reference` is the base value, for relative forms.
fn parse_distribution(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    reference: Option<f64>,
) -> Option<Distribution> {
    let kinds = [
        "constant",
        "uniform",
        "normal",
        "truncated-normal",
        "lognormal",
        "triangular",
        "discrete-uniform",
        "relative",
        "relative-normal",
    ];
    let Some((kind, kspan)) = choice(src, t, "dist", &kinds) else {
        if t.table.get("dist").is_none() {
            src.error(
                t.span.clone(),
                &t.key_path("dist"),
                "missing `dist`",
                format!("give dist = one of {}", kinds.join(", ")),
            );
        }
        return None;
    };
    let need = |src: &mut Source<'_>, t: &mut Table<'_, '_>, key: &str| -> Option<f64> {
        let v = t.number(src, key).map(|v| v.0);
        if v.is_none() && t.table.get(key).is_none() {
            src.error(
                kspan.clone(),
                &t.key_path(key),
                format!("a {kind} distribution needs `{key}`"),
                format!("add `{key} = ...`"),
            );
        }
        v
    };
    let dist = match kind.as_str() {
        "constant" => {
            let value = need(src, t, "value");
            t.finish(src, &["dist", "value"]);
            Distribution::Constant { value: value? }
        }
        "uniform" => {
            let (low, high) = (need(src, t, "low"), need(src, t, "high"));
            t.finish(src, &["dist", "low", "high"]);
            Distribution::Uniform {
                low: low?,
                high: high?,
            }
        }
        "normal" => {
            let (mean, sd) = (need(src, t, "mean"), need(src, t, "sd"));
            t.finish(src, &["dist", "mean", "sd"]);
            Distribution::Normal {
                mean: mean?,
                sd: sd?,
            }
        }
        "truncated-normal" => {
            let (mean, sd, low, high) = (
                need(src, t, "mean"),
                need(src, t, "sd"),
                need(src, t, "low"),
                need(src, t, "high"),
            );
            t.finish(src, &["dist", "mean", "sd", "low", "high"]);
            Distribution::TruncatedNormal {
                mean: mean?,
                sd: sd?,
                low: low?,
                high: high?,
            }
        }
        "lognormal" => {
            let (mu, sigma) = (need(src, t, "mu"), need(src, t, "sigma"));
            t.finish(src, &["dist", "mu", "sigma"]);
            Distribution::LogNormal {
                mu: mu?,
                sigma: sigma?,
            }
        }
        "triangular" => {
            let (low, mode, high) = (
                need(src, t, "low"),
                need(src, t, "mode"),
                need(src, t, "high"),
            );
            t.finish(src, &["dist", "low", "mode", "high"]);
            Distribution::Triangular {
                low: low?,
                mode: mode?,
                high: high?,
            }
        }
        "discrete-uniform" => {
            let (low, high) = (need(src, t, "low"), need(src, t, "high"));
            t.finish(src, &["dist", "low", "high"]);
            let (low, high) = (low?, high?);
            if low.fract() != 0.0 || high.fract() != 0.0 {
                src.error(
                    kspan,
                    &t.key_path("low"),
                    format!("discrete-uniform bounds must be integers, got {low} and {high}"),
                    "give whole numbers",
                );
                return None;
            }
            Distribution::DiscreteUniform {
                low: low as i64,
                high: high as i64,
            }
        }
        "relative" | "relative-normal" => {
            let key = if kind == "relative" { "spread" } else { "sd" };
            let spread = need(src, t, key);
            t.finish(src, &["dist", key]);
            let spread = spread?;
            let r = reference?;
            if spread <= 0.0 {
                src.error(
                    kspan,
                    &t.key_path(key),
                    format!("{key} must be > 0, got {spread}"),
                    format!("give a fraction of the base value, e.g. {key} = 0.1 for 10 %"),
                );
                return None;
            }
            if r == 0.0 {
                src.error(
                    kspan,
                    &t.path,
                    "a relative distribution needs a non-zero base value",
                    "give absolute bounds with dist = \"uniform\"",
                );
                return None;
            }
            if kind == "relative" {
                let (a, b) = (r * (1.0 - spread), r * (1.0 + spread));
                Distribution::Uniform {
                    low: a.min(b),
                    high: a.max(b),
                }
            } else {
                Distribution::Normal {
                    mean: r,
                    sd: (r * spread).abs(),
                }
            }
        }
        _ => unreachable!("choice() only returns listed kinds"),
    };
    Some(dist)
}
