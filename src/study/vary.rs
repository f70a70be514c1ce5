//! The `[vary]` section: the distributions of the varied inputs (`Input`), constants that
//! replace base values, and the domain checks of each distribution.

use super::choice;
use super::diag::{Source, Table};
use super::model::ModelSpec;
use crate::model::paper::GrouserCount;
use crate::params::{ParamSet, Registry};
use crate::sampling::distributions::Distribution;

/// One independent, varied input.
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
}

/// Parse `[vary]`: the varied inputs, and the `constant` entries as (parameter, value).
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    base: Option<&ParamSet>,
    model: &ModelSpec,
    allow_outside: bool,
) -> (Vec<Input>, Vec<(usize, f64)>) {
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
            let has_values = dt.table.get("values").is_some();
            let values = parse_values(src, &mut dt);
            let parsed = match &values {
                None if has_values => None,
                Some(v) => {
                    let (lo, hi) = v
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                            (a.min(x), b.max(x))
                        });
                    (lo < hi).then_some(Distribution::Uniform { low: lo, high: hi })
                }
                None => parse_distribution(src, &mut dt, reference),
            };
            if let Some(dist) = parsed {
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
fn parse_values(src: &mut Source<'_>, t: &mut Table<'_, '_>) -> Option<Vec<f64>> {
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
        .map(|(x, _)| x)
        .collect();
    t.finish(src, &["values"]);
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
