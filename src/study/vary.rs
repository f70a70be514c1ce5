//! The `[vary]` section: the distributions of the varied inputs (`Input`), constants that
//! replace base values, and the domain checks of each distribution.

use super::MAX_DATA_BYTES;
use super::choice;
use super::diag::{Source, Table};
use super::model::ModelSpec;
use crate::model::paper::GrouserCount;
use crate::params::{ParamSet, Registry};
use crate::sampling::distributions::{Distribution, Empirical};
use sha2::{Digest, Sha256};
use std::path::Path;

/// One varied input.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Position in the model's registry.
    pub param: usize,
    /// The distribution; for an explicit `values` list, uniform over the listed range
    /// (for the domain checks and reports; grid and list designs take the values).
    pub dist: Distribution,
    /// The exact values of a grid or list design, in level order: the `values` list as
    /// written, or the grid's levels computed from the distribution (`Study::point` maps
    /// level k to `levels[k]`). `None` for sampled designs.
    pub levels: Option<Vec<f64>>,
    /// The unit the study wrote the distribution in (`unit = "mm"`) and its factor to
    /// SI, when it was not the parameter's SI unit; recorded in the files' metadata.
    pub given_unit: Option<(String, f64)>,
}

/// Parse `[vary]`: the varied inputs, and the `constant` entries as (parameter, value).
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    base: Option<&ParamSet>,
    model: &ModelSpec,
    allow_outside: bool,
    data: DataFiles<'_>,
) -> (Vec<Input>, Vec<(usize, f64)>) {
    let DataFiles { study_dir, hasher } = data;
    let mut inputs: Vec<Input> = Vec::new();
    let mut constants: Vec<(usize, f64)> = Vec::new();
    if let Some(mut t) = top.table(src, "vary") {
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
            let Some(mut dt) = t.table(src, &key) else {
                continue;
            };
            let reference = base.map(|b| b.values[pi]);
            let spec = registry.specs[pi];
            let data = DataFiles { study_dir, hasher };
            let has_values = dt.table.get("values").is_some();
            // A `values` list takes `unit` too (a distribution reads its own).
            let list_unit = if has_values {
                given_unit(src, &mut dt, spec.unit)
            } else {
                Ok(None)
            };
            let values = match &list_unit {
                Ok(u) => parse_values(src, &mut dt, u.as_ref().map_or(1.0, |g| g.1)),
                Err(()) => None,
            };
            let parsed = match &values {
                None if has_values => None,
                Some(v) => {
                    let (lo, hi) = v
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                            (a.min(x), b.max(x))
                        });
                    (lo < hi).then_some((
                        Distribution::Uniform { low: lo, high: hi },
                        list_unit.clone().ok().flatten(),
                    ))
                }
                None => parse_distribution(src, &mut dt, reference, spec.unit, data),
            };
            if let Some((dist, given_unit)) = parsed {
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
                    let fractional = matches!(model, ModelSpec::Paper(o) if o.grouser_count == GrouserCount::Fractional);
                    let integral = values
                        .as_ref()
                        .is_some_and(|v| v.iter().all(|x| x.fract() == 0.0));
                    if spec.domain.is_integer()
                        && !dist.is_discrete()
                        && !integral
                        && !matches!(dist, Distribution::Constant { .. })
                        && !allow_outside
                        && !fractional
                    {
                        src.error(dt.span.clone(), &kp, format!("{} takes integer values, but `{}` is continuous", spec.symbol, dist.kind()), "use dist = \"discrete-uniform\", or set grouser_count = \"fractional\" under [model], which makes non-integer values meaningful");
                    }
                    match dist {
                        Distribution::Constant { value } => constants.push((pi, value)),
                        d => inputs.push(Input {
                            param: pi,
                            dist: d,
                            levels: values,
                            given_unit,
                        }),
                    }
                }
            }
        }
    }

    (inputs, constants)
}

/// An explicit `values = [...]` list (for grid and list designs): at least two distinct
/// finite numbers, each used exactly as written. `None` when the entry has no `values`.
/// The `unit` of a `[vary]` entry, when it is not the parameter's SI unit `si`: the unit and
/// its factor to SI. `Err` once the error is reported.
fn given_unit(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    si: &str,
) -> Result<Option<(String, f64)>, ()> {
    let Some((u, uspan)) = t.string(src, "unit") else {
        return Ok(None);
    };
    if u == si {
        return Ok(None);
    }
    match super::sets::to_si(1.0, &u, si) {
        Ok(f) => Ok(Some((u, f))),
        Err(accepted) => {
            src.error(
                uspan,
                &t.key_path("unit"),
                format!("unit `{u}` does not convert to this parameter's SI unit `{si}`"),
                if accepted.is_empty() {
                    format!("give the values in {si} and drop `unit`")
                } else {
                    format!("use one of: {accepted}")
                },
            );
            Err(())
        }
    }
}

/// `x` in a unit whose factor to SI is `f`: divided by `1/f` when that is a whole number
/// (mm, g: 80 mm is the double nearest to 0.08 m, as if written in metres), else times `f`.
fn to_si(x: f64, f: f64) -> f64 {
    let inv = 1.0 / f;
    if f < 1.0 && inv.fract() == 0.0 {
        x / inv
    } else {
        x * f
    }
}

fn parse_values(src: &mut Source<'_>, t: &mut Table<'_, '_>, factor: f64) -> Option<Vec<f64>> {
    t.table.get("values")?;
    let span = t
        .table
        .get("values")
        .map(|v| v.span())
        .unwrap_or(t.span.clone());
    let path = t.key_path("values");
    if t.table.get("dist").is_some() {
        src.error(
            span.clone(),
            &path,
            "give either `values` or `dist`, not both",
            "keep `values = [...]` for a list of exact values, or a distribution",
        );
    }
    let v: Vec<f64> = t
        .numbers(src, "values")
        .unwrap_or_default()
        .into_iter()
        .map(|(x, _)| to_si(x, factor))
        .collect();
    t.finish(src, &["values", "unit"]);
    let distinct = v.iter().any(|x| *x != v[0]);
    if v.len() < 2 || !distinct {
        src.error(
            span,
            &path,
            format!(
                "`values` needs at least two distinct numbers, got {}",
                v.len()
            ),
            "list the values to run, e.g. values = [0.05, 0.1, 0.2], or use dist = \"constant\"",
        );
        return None;
    }
    Some(v)
}

/// The number of keys under `[vary]`, valid or not.
pub(super) fn key_count(top: &Table<'_, '_>) -> usize {
    match top.table.get("vary").map(|v| v.get_ref()) {
        Some(toml::de::DeValue::Table(t)) => t.len(),
        _ => 0,
    }
}

/// Where an empirical distribution's data files are found, and the study hash they join.
pub(super) struct DataFiles<'a> {
    pub study_dir: &'a Path,
    pub hasher: &'a mut Sha256,
}

/// The distribution kinds of `[vary]`.
pub const DIST_KINDS: &[&str] = &[
    "constant",
    "uniform",
    "normal",
    "truncated-normal",
    "lognormal",
    "triangular",
    "discrete-uniform",
    "relative",
    "relative-normal",
    "beta",
    "log-uniform",
    "weibull",
    "empirical",
];

/// Parse one `[vary]` entry: the distribution in SI and the unit it was given in.
/// `reference` is the base value, for relative forms; `si` the parameter's SI unit.
fn parse_distribution(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    reference: Option<f64>,
    si: &str,
    data: DataFiles<'_>,
) -> Option<(Distribution, Option<(String, f64)>)> {
    // `unit = "mm"`: the numbers of this entry are in that unit, converted here once.
    let given_unit = given_unit(src, t, si).ok()?;
    let factor = given_unit.as_ref().map_or(1.0, |g| g.1);
    let kinds = DIST_KINDS;
    let Some((kind, kspan)) = choice(src, t, "dist", kinds) else {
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
    // A number of the entry as written (`raw`), or converted to SI (`need`: locations and
    // scales, which carry the unit; shapes and fractions are dimensionless).
    let raw = |src: &mut Source<'_>, t: &mut Table<'_, '_>, key: &str| -> Option<f64> {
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
    let need = |src: &mut Source<'_>, t: &mut Table<'_, '_>, key: &str| -> Option<f64> {
        raw(src, t, key).map(|v| to_si(v, factor))
    };
    let finish = |src: &mut Source<'_>, t: &mut Table<'_, '_>, keys: &[&str]| {
        let mut known = vec!["dist", "unit"];
        known.extend_from_slice(keys);
        t.finish(src, &known);
    };
    let dist = match kind.as_str() {
        "constant" => {
            let value = need(src, t, "value");
            finish(src, t, &["value"]);
            Distribution::Constant { value: value? }
        }
        "uniform" | "log-uniform" => {
            let (low, high) = (need(src, t, "low"), need(src, t, "high"));
            finish(src, t, &["low", "high"]);
            let (low, high) = (low?, high?);
            if kind == "uniform" {
                Distribution::Uniform { low, high }
            } else {
                Distribution::LogUniform { low, high }
            }
        }
        "normal" => {
            let (mean, sd) = (need(src, t, "mean"), need(src, t, "sd"));
            finish(src, t, &["mean", "sd"]);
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
            finish(src, t, &["mean", "sd", "low", "high"]);
            Distribution::TruncatedNormal {
                mean: mean?,
                sd: sd?,
                low: low?,
                high: high?,
            }
        }
        "lognormal" => {
            // ln(X·f) = ln X + ln f: the unit shifts mu.
            let (mu, sigma) = (raw(src, t, "mu"), raw(src, t, "sigma"));
            finish(src, t, &["mu", "sigma"]);
            Distribution::LogNormal {
                mu: mu? + factor.ln(),
                sigma: sigma?,
            }
        }
        "triangular" => {
            let (low, mode, high) = (
                need(src, t, "low"),
                need(src, t, "mode"),
                need(src, t, "high"),
            );
            finish(src, t, &["low", "mode", "high"]);
            Distribution::Triangular {
                low: low?,
                mode: mode?,
                high: high?,
            }
        }
        "beta" => {
            let (alpha, beta) = (raw(src, t, "alpha"), raw(src, t, "beta"));
            let (low, high) = (need(src, t, "low"), need(src, t, "high"));
            finish(src, t, &["alpha", "beta", "low", "high"]);
            Distribution::Beta {
                alpha: alpha?,
                beta: beta?,
                low: low?,
                high: high?,
            }
        }
        "weibull" => {
            let (shape, scale) = (raw(src, t, "shape"), need(src, t, "scale"));
            finish(src, t, &["shape", "scale"]);
            Distribution::Weibull {
                shape: shape?,
                scale: scale?,
            }
        }
        "empirical" => {
            let file = t.string(src, "file");
            let column = t.string(src, "column");
            finish(src, t, &["file", "column"]);
            if file.is_none() && t.table.get("file").is_none() {
                src.error(
                    kspan.clone(),
                    &t.key_path("file"),
                    "an empirical distribution needs `file`",
                    "add `file = \"data/....csv\"` (CSV or Parquet, relative to the study file) and `column = \"...\"`",
                );
            }
            if column.is_none() && t.table.get("column").is_none() {
                src.error(
                    kspan.clone(),
                    &t.key_path("column"),
                    "an empirical distribution needs `column`",
                    "add `column = \"...\"`: the data file's column that holds the values",
                );
            }
            let ((file, fspan), (column, _)) = (file?, column?);
            let path = data.study_dir.join(&file);
            let read = super::read_bytes(&path, MAX_DATA_BYTES)
                .map_err(|e| format!("cannot read the data file {}: {e}", path.display()))
                .and_then(|bytes| {
                    data.hasher.update(&bytes);
                    crate::tables::column_of(&path, bytes, &column)
                });
            match read {
                Ok(values) => {
                    let values = values.into_iter().map(|v| to_si(v, factor)).collect();
                    Distribution::Empirical(Empirical::new(values, format!("{file}:{column}")))
                }
                Err(e) => {
                    src.error(
                        fspan,
                        &t.key_path("file"),
                        e,
                        "paths are relative to the study file's directory",
                    );
                    return None;
                }
            }
        }
        "discrete-uniform" => {
            let (low, high) = (raw(src, t, "low"), raw(src, t, "high"));
            finish(src, t, &["low", "high"]);
            let (low, high) = (low?, high?);
            if factor != 1.0 {
                src.error(
                    kspan,
                    &t.key_path("unit"),
                    "a discrete-uniform distribution takes integers in the parameter's own unit",
                    format!("drop `unit` and give the bounds in {si}"),
                );
                return None;
            }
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
            let spread = raw(src, t, key);
            finish(src, t, &[key]);
            if given_unit.is_some() {
                src.error(
                    kspan.clone(),
                    &t.key_path("unit"),
                    format!(
                        "a {kind} distribution is a fraction of the base value and has no unit"
                    ),
                    "drop `unit`",
                );
                return None;
            }
            let spread = spread?;
            let r = reference?;
            if r.is_nan() {
                src.error(
                    kspan,
                    &t.path,
                    format!("a {kind} distribution is relative to the base value, and this input has none"),
                    "give the input a nominal `value = ...` under [inputs] (or [base] values), or absolute bounds with dist = \"uniform\"",
                );
                return None;
            }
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
    Some((dist, given_unit))
}
