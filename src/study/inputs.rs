//! The `[inputs]` section and `[model] outputs` of an external model (`[model] name =
//! "external"`): any number of named inputs with SI units, domains and optional nominal
//! values, and named outputs with units. Also the rules that keep an external model out
//! of what only grouser's own models can do (evaluate, differentiate, calibrate).
//!
//! ```toml
//! [model]
//! name = "external"
//! description = "my FE wheel model"
//! outputs = { drawbar_pull = { unit = "N" }, sinkage = "m" }
//!
//! [inputs]
//! width = { unit = "m", domain = "positive", value = 0.1, description = "wheel width" }
//! phi = { unit = "rad", domain = [0.0, 1.5707963267948966] }
//! ```

use super::diag::{Source, Table};
use crate::model::external::{External, ExternalInput, ExternalOutput};
use crate::params::Domain;
use toml::de::DeValue;

/// The largest number of inputs or outputs an external model may declare.
pub const MAX_EXTERNAL: usize = 10_000;

/// A declared key must be usable as a column name and in expressions.
fn valid_key(k: &str) -> bool {
    let mut c = k.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

/// Names grouser's own columns use; an input or output may not take them.
const RESERVED: &[&str] = &["sample", "block", "status", "reason"];

fn check_key(src: &mut Source<'_>, span: std::ops::Range<usize>, path: &str, key: &str) -> bool {
    if !valid_key(key) {
        src.error(
            span,
            path,
            format!("`{key}` is not a valid name"),
            "use letters, digits and _ (starting with a letter or _), e.g. wheel_width",
        );
        return false;
    }
    if RESERVED.contains(&key) {
        src.error(
            span,
            path,
            format!("`{key}` is a column grouser writes itself"),
            format!("choose another name (reserved: {})", RESERVED.join(", ")),
        );
        return false;
    }
    true
}

/// A unit string: free text, `"1"` for dimensionless (the default).
fn unit_of(src: &mut Source<'_>, t: &mut Table<'_, '_>) -> String {
    match t.string(src, "unit") {
        Some((u, span)) if u.trim().is_empty() || u.contains(['=', ';', ',']) => {
            src.error(
                span,
                &t.key_path("unit"),
                format!("`{u}` is not a unit"),
                "give the SI unit, e.g. \"m\", \"N\", \"Pa\", or \"1\" for a dimensionless value",
            );
            "1".into()
        }
        Some((u, _)) => u,
        None => "1".into(),
    }
}

fn domain_of(src: &mut Source<'_>, t: &mut Table<'_, '_>) -> Domain {
    let fix = "give domain = \"real\", \"positive\", \"non-negative\", or [low, high] (closed)";
    let Some(v) = t.raw("domain") else {
        return Domain::Real;
    };
    let path = t.key_path("domain");
    match v.get_ref() {
        DeValue::String(s) => match s.as_ref() {
            "real" => Domain::Real,
            "positive" => Domain::Positive,
            "non-negative" => Domain::NonNegative,
            other => {
                src.error(v.span(), &path, format!("unknown domain `{other}`"), fix);
                Domain::Real
            }
        },
        DeValue::Array(a) => {
            let nums: Vec<Option<f64>> =
                a.iter().map(|x| super::diag::number(x.get_ref())).collect();
            match nums[..] {
                [Some(lo), Some(hi)] if lo.is_finite() && hi.is_finite() && lo < hi => {
                    Domain::Closed(lo, hi)
                }
                _ => {
                    src.error(
                        v.span(),
                        &path,
                        "a domain interval is [low, high] with finite low < high",
                        fix,
                    );
                    Domain::Real
                }
            }
        }
        other => {
            src.error(
                v.span(),
                &path,
                format!(
                    "expected a string or an array, found {}",
                    super::diag::kind(other)
                ),
                fix,
            );
            Domain::Real
        }
    }
}

/// Parse an external model: its outputs and description from the `[model]` table `mt`,
/// its inputs from `[inputs]`. Returns the model and the inputs' nominal values
/// (`value = ...`, registry position and value).
pub(super) fn parse_external(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    mt: &mut Table<'_, '_>,
) -> (External, Vec<(usize, f64)>) {
    let description = mt
        .string(src, "description")
        .map(|v| v.0)
        .unwrap_or_default();
    let mut outputs = Vec::new();
    match mt.table(src, "outputs") {
        Some(ot) => {
            // In file order (TOML tables are sorted by key).
            let mut keys = ot.keys();
            keys.sort_by_key(|k| k.1.start);
            for (key, kspan) in keys {
                let path = format!("model.outputs.{key}");
                if !check_key(src, kspan, &path, &key) {
                    continue;
                }
                let v = &ot.table.get(key.as_str()).expect("a listed key");
                let (unit, description) = match v.get_ref() {
                    DeValue::String(u) => (u.to_string(), String::new()),
                    DeValue::Table(t) => {
                        let mut tt = Table::new(&path, v.span(), t);
                        let unit = unit_of(src, &mut tt);
                        let d = tt.string(src, "description").map(|v| v.0).unwrap_or_default();
                        tt.finish(src, &["unit", "description"]);
                        (unit, d)
                    }
                    other => {
                        src.error(
                            v.span(),
                            &path,
                            format!("expected a unit string or a table, found {}", super::diag::kind(other)),
                            format!("write {key} = \"N\" or {key} = {{ unit = \"N\", description = \"...\" }}"),
                        );
                        continue;
                    }
                };
                outputs.push(ExternalOutput {
                    key,
                    unit,
                    description,
                });
            }
            if outputs.is_empty() {
                src.error(
                    ot.span.clone(),
                    "model.outputs",
                    "an external model needs at least one output",
                    "name its outputs, e.g. outputs = { drawbar_pull = \"N\" }",
                );
            }
        }
        None if mt.table.get("outputs").is_none() => src.error(
            mt.span.clone(),
            "model.outputs",
            "an external model needs named outputs",
            "add outputs = { NAME = \"UNIT\", ... }, e.g. outputs = { drawbar_pull = \"N\", sinkage = \"m\" }: `grouser analyze` reads these columns",
        ),
        None => {}
    }
    let mut inputs = Vec::new();
    let mut nominal = Vec::new();
    match top.table(src, "inputs") {
        Some(it) => {
            let mut keys = it.keys();
            keys.sort_by_key(|k| k.1.start);
            for (key, kspan) in keys {
                let path = format!("inputs.{key}");
                if !check_key(src, kspan.clone(), &path, &key) {
                    continue;
                }
                let v = &it.table.get(key.as_str()).expect("a listed key");
                let DeValue::Table(t) = v.get_ref() else {
                    src.error(
                        v.span(),
                        &path,
                        format!("expected a table, found {}", super::diag::kind(v.get_ref())),
                        format!("write {key} = {{ unit = \"m\", domain = \"positive\" }}"),
                    );
                    continue;
                };
                let mut tt = Table::new(&path, v.span(), t);
                let unit = unit_of(src, &mut tt);
                let domain = domain_of(src, &mut tt);
                let description = tt.string(src, "description").map(|v| v.0).unwrap_or_default();
                if let Some((x, xspan)) = tt.number(src, "value") {
                    if domain.contains(x) {
                        nominal.push((inputs.len(), x));
                    } else {
                        src.error(
                            xspan,
                            &tt.key_path("value"),
                            format!("{key} = {x} is outside its domain ({domain})"),
                            format!("give a value {domain}"),
                        );
                    }
                }
                tt.finish(src, &["unit", "domain", "value", "description"]);
                inputs.push(ExternalInput {
                    key,
                    unit,
                    domain,
                    description,
                });
            }
            if inputs.is_empty() {
                src.error(
                    it.span.clone(),
                    "inputs",
                    "an external model needs at least one input",
                    "name its inputs, e.g. width = { unit = \"m\", domain = \"positive\" }",
                );
            }
        }
        None if top.table.get("inputs").is_none() => src.error(
            mt.span.clone(),
            "inputs",
            "an external model needs an [inputs] section",
            "add [inputs] naming each input with its unit and domain, e.g. width = { unit = \"m\", domain = \"positive\" }",
        ),
        None => {}
    }
    for (what, n) in [("inputs", inputs.len()), ("outputs", outputs.len())] {
        if n > MAX_EXTERNAL {
            src.error(
                mt.span.clone(),
                "model",
                format!("{n} {what}: more than the {MAX_EXTERNAL} an external model may have"),
                "group or drop some",
            );
        }
    }
    if let Some(k) = inputs
        .iter()
        .find(|i| outputs.iter().any(|o| o.key == i.key))
    {
        src.error(
            mt.span.clone(),
            "model.outputs",
            format!("`{}` is both an input and an output", k.key),
            "give them different names",
        );
    }
    (External::new(&inputs, &outputs, &description), nominal)
}

/// `[inputs]` in a study whose model is not external.
pub(super) fn refuse_inputs(src: &mut Source<'_>, top: &mut Table<'_, '_>, model: &str) {
    if let Some(v) = top.raw("inputs") {
        src.error(
            v.span(),
            "inputs",
            format!("[inputs] names the inputs of an external model, but this study's model is `{model}`, whose parameters are fixed"),
            "remove [inputs], or set name = \"external\" under [model]",
        );
    }
}

/// What an external model cannot do: grouser cannot evaluate it at the base point (the
/// local analysis, a local design), differentiate it (DGSM) or fit it (`[calibration]`).
pub(super) fn check_external(
    src: &mut Source<'_>,
    top: &Table<'_, '_>,
    analyses: &super::Analyses,
    design: &super::DesignSpec,
) {
    let span_of = |path: &[&str]| -> std::ops::Range<usize> {
        let mut t = top.table;
        let mut span = 0..0;
        for (i, k) in path.iter().enumerate() {
            match t.get(*k) {
                Some(v) => {
                    span = v.span();
                    match v.get_ref() {
                        DeValue::Table(inner) if i + 1 < path.len() => t = inner,
                        _ => break,
                    }
                }
                None => break,
            }
        }
        span
    };
    let why = "an external model is evaluated outside grouser: `grouser sample` writes its design, `grouser analyze` reads its outputs";
    if analyses.local.is_some() {
        src.error(
            span_of(&["analysis", "local"]),
            "analysis.local",
            "the local analysis differentiates the model at the base point, and grouser cannot evaluate an external model",
            format!("remove `local` ({why})"),
        );
    }
    if matches!(design, super::DesignSpec::Local) {
        src.error(
            span_of(&["design", "kind"]),
            "design.kind",
            "a local design evaluates the model at the base point, and grouser cannot evaluate an external model",
            format!("use a sampling design ({why})"),
        );
    }
    if analyses.dgsm {
        src.error(
            span_of(&["analysis", "dgsm"]),
            "analysis.dgsm",
            "DGSM needs the model's exact gradients, which an external model does not give grouser",
            "remove `dgsm` (regression, Sobol', Morris and PCE work from the outputs alone)",
        );
    }
    if let Some(v) = top.table.get("calibration") {
        src.error(
            v.span(),
            "calibration",
            "calibration fits grouser's own wheel models, not an external model",
            "remove [calibration]",
        );
    }
}
