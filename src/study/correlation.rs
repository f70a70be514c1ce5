//! The `[correlation]` section: correlated inputs through a Gaussian copula
//! (`sampling::copula`), validated here (square, symmetric, unit diagonal, entries in
//! (-1, 1), positive definite), and the analyses that lose their meaning with dependent
//! inputs refused, naming what to use instead.
//!
//! ```toml
//! [correlation]
//! inputs = ["c", "phi"]
//! matrix = [[1.0, -0.5],
//!           [-0.5, 1.0]]
//! ```

use super::Analyses;
use super::design::DesignSpec;
use super::diag::{Source, Table};
use super::vary::Input;
use crate::params::Registry;
use crate::sampling::copula::{CorrelationError, GaussianCopula};

/// Parse `[correlation]` against the varied inputs.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    inputs: &[Input],
) -> Option<GaussianCopula> {
    let mut t = top.table(src, "correlation")?;
    let names = t.strings(src, "inputs");
    let rows = t.array(src, "matrix");
    t.finish(src, &["inputs", "matrix"]);
    let Some(names) = names else {
        if t.table.get("inputs").is_none() {
            src.error(t.span.clone(), "correlation.inputs", "missing `inputs`", "list the correlated inputs, e.g. inputs = [\"c\", \"phi\"], in the order of the matrix's rows");
        }
        return None;
    };
    let mut coords = Vec::new();
    let mut ok = true;
    for (name, span) in &names {
        let pos = registry
            .index(name)
            .and_then(|pi| inputs.iter().position(|i| i.param == pi));
        match pos {
            Some(p) if coords.contains(&p) => {
                src.error(
                    span.clone(),
                    "correlation.inputs",
                    format!("`{name}` is listed twice"),
                    "list each input once",
                );
                ok = false;
            }
            Some(p) => coords.push(p),
            None => {
                src.error(
                    span.clone(),
                    "correlation.inputs",
                    format!("`{name}` is not a varied input"),
                    format!(
                        "{}correlate inputs that have a distribution under [vary]",
                        registry.did_you_mean(name)
                    ),
                );
                ok = false;
            }
        }
    }
    if names.len() < 2 && ok {
        src.error(
            t.span.clone(),
            "correlation.inputs",
            "a correlation needs at least two inputs",
            "list two or more varied inputs",
        );
        ok = false;
    }
    let Some((rows, rspan)) = rows else {
        if t.table.get("matrix").is_none() {
            src.error(t.span.clone(), "correlation.matrix", "missing `matrix`", "give the correlation matrix, one row per input: matrix = [[1.0, -0.5], [-0.5, 1.0]]");
        }
        return None;
    };
    let mut matrix = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let key = format!("correlation.matrix[{i}]");
        match row.get_ref() {
            toml::de::DeValue::Array(a) => {
                let mut r = Vec::new();
                for (j, v) in a.iter().enumerate() {
                    match super::diag::number(v.get_ref()) {
                        Some(x) => r.push(x),
                        None => {
                            src.error(
                                v.span(),
                                &format!("{key}[{j}]"),
                                format!(
                                    "expected a number, found {}",
                                    super::diag::kind(v.get_ref())
                                ),
                                "give correlations as numbers in (-1, 1)",
                            );
                            ok = false;
                        }
                    }
                }
                matrix.push(r);
            }
            other => {
                src.error(
                    row.span(),
                    &key,
                    format!(
                        "expected a row (an array), found {}",
                        super::diag::kind(other)
                    ),
                    "write the matrix as an array of rows: [[1.0, 0.3], [0.3, 1.0]]",
                );
                ok = false;
            }
        }
    }
    if !ok {
        return None;
    }
    let n = coords.len();
    match GaussianCopula::new(coords, matrix) {
        Ok(c) => Some(c),
        Err(e) => {
            let key = match &e {
                CorrelationError::NotFinite { i, j, .. }
                | CorrelationError::NotSymmetric { i, j, .. }
                | CorrelationError::OutOfRange { i, j, .. } => {
                    format!("correlation.matrix[{i}][{j}]")
                }
                CorrelationError::Diagonal { i, .. } => format!("correlation.matrix[{i}][{i}]"),
                _ => "correlation.matrix".to_string(),
            };
            let fix = match &e {
                CorrelationError::NotSquare { .. } => format!("give {n} rows of {n} numbers, one per input listed under `inputs`"),
                CorrelationError::NotPositiveDefinite { .. } => "weaken the strongest correlations (e.g. towards 0) until the matrix is positive definite".to_string(),
                _ => "fix that entry".to_string(),
            };
            src.error(rspan, &key, e.to_string(), fix);
            None
        }
    }
}

/// With correlated inputs, refuse the analyses that assume independent inputs.
///
/// Sobol' indices from a Saltelli design are refused: the cross blocks resample one input
/// independently of the others, which breaks the correlation, and the variance
/// decomposition they estimate does not exist for dependent inputs. Shapley effects (Song,
/// Nelson & Staum 2016) would remain meaningful, and grouser does not compute them (yet):
/// the message says so and points to sampling designs with regression. Morris'
/// one-at-a-time steps and the PCE's independent germs are refused for the same reason.
pub(super) fn check(
    src: &mut Source<'_>,
    top: &Table<'_, '_>,
    design: &DesignSpec,
    analyses: &Analyses,
) {
    let span = top
        .table
        .get("correlation")
        .map(|v| v.span())
        .unwrap_or(0..0);
    let hint = "for correlated inputs use a monte-carlo, latin-hypercube or sobol design with regression = true under [analysis] (rank correlations stay meaningful; grouser does not compute Shapley effects yet), or remove [correlation] for Sobol' indices of independent inputs";
    match design {
        DesignSpec::Saltelli { .. } => src.error(
            span.clone(),
            "correlation",
            "Sobol' indices assume independent inputs: a saltelli design resamples each input on its own, which breaks the correlation, and the variance decomposition does not exist for dependent inputs",
            hint,
        ),
        DesignSpec::Morris { .. } => src.error(
            span.clone(),
            "correlation",
            "Morris screening steps one input at a time, which breaks the correlation",
            hint,
        ),
        DesignSpec::Grid { .. } => src.error(
            span.clone(),
            "correlation",
            "a grid sweeps inputs one at a time, which breaks the correlation",
            "remove [correlation] for a sweep",
        ),
        _ => {}
    }
    if analyses.pce.is_some() {
        src.error(
            span,
            "correlation",
            "the PCE expands in independent germs and cannot represent correlated inputs",
            "remove pce under [analysis]; regression = true (SRC, SRRC, PRCC) stays meaningful with correlated inputs (grouser does not compute Shapley effects yet)",
        );
    }
}
