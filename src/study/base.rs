//! The `[base]` section: parameter-set files and inline values, assembled into the base
//! `ParamSet` (every parameter of the model, in SI).

use super::diag::{Diagnostic, Source, Table};
use super::sets;
use crate::params::{ParamSet, Registry};
use sha2::{Digest, Sha256};
use std::path::Path;

/// The local analysis runs at the base point: check in `validate` that the model can be
/// evaluated there (and differentiated), so that a run does not fail at its end.
pub(super) fn check_base_point(
    src: &mut Source<'_>,
    top: &Table<'_, '_>,
    model: &super::ModelSpec,
    base: &ParamSet,
    constants: &[(usize, f64)],
) {
    let m = model.build();
    let mut x = base.values.clone();
    for &(i, v) in constants {
        x[i] = v;
    }
    let mut y = vec![0.0; m.outputs().len()];
    let mut problem = m.evaluate(&x, &mut y).err();
    if problem.is_none() {
        for k in 0..x.len() {
            if let Some(Err(e)) = m.derivative(&x, k, &mut y) {
                problem = Some(e);
                break;
            }
        }
    }
    if let Some(e) = problem {
        let span = top.table.get("base").map(|v| v.span()).unwrap_or(0..0);
        src.error(
            span,
            "base",
            format!("the base point is invalid, and the local analysis runs there: {e}"),
            "change the base values (or the parameter sets) so that the model can be evaluated at the base point",
        );
    }
}

/// Parse `[base]` and assemble the base point. Diagnostics of the set files themselves go to
/// `extra_diags`; `None` when the base is incomplete (the reason is reported). Rover sets
/// that declare a wheel count add it to `wheels` with their span in `sets = [...]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    path: &Path,
    registry: Registry,
    hasher: &mut Sha256,
    extra_diags: &mut Vec<Diagnostic>,
    wheels: &mut Vec<(u64, std::ops::Range<usize>, String)>,
    external: Option<&[(usize, f64)]>,
) -> Option<ParamSet> {
    let study_dir = path.parent().unwrap_or(Path::new("."));
    let mut entries: Vec<(String, f64, Option<f64>, String)> = Vec::new();
    // An external model's nominal values (`value = ...` under [inputs]); [base] is
    // optional, and inputs without a value are filled after [vary] (`fill_external`).
    for &(i, v) in external.unwrap_or_default() {
        entries.push((
            registry.specs[i].key.to_string(),
            v,
            None,
            format!("{}:[inputs]", path.display()),
        ));
    }
    let mut base_span = 0..0;
    // A set file that cannot be read or parsed is reported once; the parameters it would
    // have provided are then not reported as missing one by one.
    let mut set_errors = false;
    if let Some(mut t) = top.table(src, "base") {
        base_span = t.span.clone();
        if let Some(files) = t.strings(src, "sets") {
            for (f, span) in files {
                let p = study_dir.join(&f);
                match super::read_text(&p, super::MAX_STUDY_BYTES) {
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
                                if let Some(w) = set.wheels {
                                    wheels.push((w, span.clone(), f.clone()));
                                }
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
        if let Some(mut vals) = t.table(src, "values") {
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
                let Some((v, vspan)) = vals.number(src, &key) else {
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
        t.finish(src, &["sets", "values"]);
    } else if external.is_none() {
        src.error(
            0..0,
            "base",
            "missing [base] section",
            "add [base] with sets = [\"../data/...\"] or values = { ... }",
        );
    }
    if external.is_some() {
        return Some(external_base(registry, &entries));
    }
    match ParamSet::from_entries(registry, &entries) {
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
    }
}

/// An external model's base point from the entries given (NaN where none is: filled by
/// `fill_external`). Later entries win, so [base] values override [inputs] values.
fn external_base(registry: Registry, entries: &[(String, f64, Option<f64>, String)]) -> ParamSet {
    let n = registry.len();
    let mut b = ParamSet {
        registry,
        values: vec![f64::NAN; n],
        uncertainty: vec![None; n],
        provenance: vec![String::new(); n],
    };
    for (key, v, u, p) in entries {
        if let Some(i) = registry.index(key) {
            b.values[i] = *v;
            b.uncertainty[i] = *u;
            b.provenance[i] = p.clone();
        }
    }
    b
}

/// Complete an external model's base point: a varied input without a value takes its
/// distribution's median (recorded as such); an input neither varied, nor constant, nor
/// derived, nor given a value is an error.
pub(super) fn fill_external(
    src: &mut Source<'_>,
    top: &Table<'_, '_>,
    base: &mut ParamSet,
    inputs: &[super::Input],
    constants: &[(usize, f64)],
) {
    let derived: Vec<String> = match top.table.get("derived").map(|v| v.get_ref()) {
        Some(toml::de::DeValue::Table(t)) => {
            t.iter().map(|(k, _)| k.get_ref().to_string()).collect()
        }
        _ => Vec::new(),
    };
    for i in 0..base.values.len() {
        if !base.values[i].is_nan() {
            continue;
        }
        let spec = base.registry.specs[i];
        if let Some(inp) = inputs.iter().find(|x| x.param == i) {
            base.values[i] = inp.dist.quantile(0.5);
            base.provenance[i] = "median of its [vary] distribution".into();
        } else if let Some(&(_, v)) = constants.iter().find(|c| c.0 == i) {
            base.values[i] = v;
        } else if derived.iter().any(|d| d == spec.key) {
            base.values[i] = 0.0; // replaced by the expression at every point
        } else {
            let span = top.table.get("inputs").map(|v| v.span()).unwrap_or(0..0);
            src.error(
                span,
                &format!("inputs.{}", spec.key),
                format!(
                    "input `{}` has no value: it is neither varied nor given one",
                    spec.key
                ),
                format!(
                    "vary it under [vary], or give it `value = ...` under [inputs] (unit {})",
                    spec.unit
                ),
            );
        }
    }
}
