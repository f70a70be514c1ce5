//! The `[analysis]` section: which analyses run after the design is evaluated (`Analyses`,
//! `SobolSpec`, `PceSpec`) and which design each one needs.

use super::design::{DesignSpec, SaltelliBase};
use super::diag::{self, Source, Table};
use super::vary::Input;
use crate::analysis::local::{Eq17Loop, LocalOptions};
use crate::model::OutputSpec;
use crate::params::Registry;
use crate::sampling::distributions::Distribution;

/// Which analyses to run after the design has been evaluated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Analyses {
    pub local: Option<LocalOptions>,
    pub sobol: Option<SobolSpec>,
    pub morris: bool,
    /// Morris with scaled elementary effects (`morris = { scaled = true }`, SALib's
    /// `scaled=True`).
    pub morris_scaled: bool,
    pub regression: bool,
    pub dgsm: bool,
    pub pce: Option<PceSpec>,
}

/// The most bootstrap resamples of the Sobol' indices (the interval's Monte Carlo error
/// is negligible long before).
pub const MAX_BOOTSTRAP: u64 = 10_000;
/// The most iterations of the paper's Eq. 17 loop (the paper uses 1000).
pub const MAX_LOCAL_ITERATIONS: u64 = 100_000;
/// The highest PCE degree, and the most basis terms a PCE may have.
pub const MAX_PCE_DEGREE: u64 = 30;
pub const MAX_PCE_TERMS: usize = 10_000;

/// Sobol' indices: the confidence level of their intervals, and the bootstrap resamples
/// where the bootstrap is the honest interval (a Monte Carlo base; on a Sobol' base the
/// intervals come from the design's replicates and `bootstrap` is 0).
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

/// Number of PCE basis terms over `d` inputs (`None`: too many to count, far beyond the
/// limit): the total-degree count C(d + p, p) bounds it; the exact (hyperbolic) count is
/// enumerated only when that bound is small.
fn pce_terms(d: usize, degree: usize, q: f64) -> Option<usize> {
    let mut bound: u128 = 1;
    for i in 1..=degree as u128 {
        bound = bound.checked_mul(d as u128 + i)? / i;
        if bound > 1_000_000 {
            return None;
        }
    }
    if q >= 1.0 || d == 0 {
        return Some(bound as usize);
    }
    crate::analysis::global::pce::multi_indices(d, degree, q)
        .ok()
        .map(|m| m.len())
}

/// Parse `[analysis]`, checked against the study's design and inputs.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    design: &DesignSpec,
    model_outputs: &[OutputSpec],
    inputs: &[Input],
    registry: Registry,
) -> Analyses {
    let mut analyses = Analyses::default();
    if let Some(mut t) = top.table(src, "analysis") {
        if let Some(v) = t.raw("local") {
            match v.get_ref() {
                toml::de::DeValue::Boolean(true) => analyses.local = Some(LocalOptions::default()),
                toml::de::DeValue::Boolean(false) => {}
                toml::de::DeValue::Table(lt) => {
                    let mut lt = Table::new("analysis.local", v.span(), lt);
                    let mut o = LocalOptions::default();
                    if let Some((h, span)) = lt.number(src, "h0") {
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
                    if let Some((i, span)) = lt.unsigned(src, "iterations") {
                        if !(1..=MAX_LOCAL_ITERATIONS).contains(&i) {
                            src.error(
                                span,
                                "analysis.local.iterations",
                                format!("iterations must be between 1 and {MAX_LOCAL_ITERATIONS}, got {i}"),
                                "the paper iterates Eq. 17 1000 times",
                            );
                        } else {
                            o.iterations = i as usize;
                        }
                    }
                    let discard = lt.unsigned(src, "discard");
                    if let Some((i, _)) = discard {
                        o.discard = usize::try_from(i).unwrap_or(usize::MAX);
                    }
                    if o.discard >= o.iterations {
                        let span = discard.map(|d| d.1).unwrap_or_else(|| lt.span.clone());
                        src.error(
                            span,
                            "analysis.local.discard",
                            format!(
                                "discard ({}) must be smaller than iterations ({})",
                                o.discard, o.iterations
                            ),
                            "the paper discards 10 of 1000",
                        );
                        o.discard = 0;
                    }
                    if let Some(outs) = lt.strings(src, "eq17_outputs") {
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
                    if let Some((v, _)) = super::choice(
                        src,
                        &mut lt,
                        "eq17",
                        &["guarded", "printed", "printed-secant"],
                    ) {
                        o.eq17_loop = match v.as_str() {
                            "printed" => Eq17Loop::Printed,
                            "printed-secant" => Eq17Loop::PrintedSecant,
                            _ => Eq17Loop::Guarded,
                        };
                    }
                    lt.finish(
                        src,
                        &["h0", "iterations", "discard", "eq17_outputs", "eq17"],
                    );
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
            let monte_carlo = matches!(
                design,
                DesignSpec::Saltelli {
                    base: SaltelliBase::MonteCarlo,
                    ..
                }
            );
            let mut spec = SobolSpec {
                bootstrap: if monte_carlo { 100 } else { 0 },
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
                    if let Some((b, span)) = st.unsigned(src, "bootstrap") {
                        if monte_carlo || !matches!(design, DesignSpec::Saltelli { .. }) {
                            if b > MAX_BOOTSTRAP {
                                src.error(
                                    span,
                                    "analysis.sobol.bootstrap",
                                    format!("bootstrap must be at most {MAX_BOOTSTRAP}, got {b}"),
                                    "100 to 1000 resamples give stable 95% intervals, e.g. bootstrap = 200",
                                );
                            } else {
                                spec.bootstrap = b as usize;
                            }
                        } else {
                            src.error(
                                span,
                                "analysis.sobol.bootstrap",
                                "the bootstrap resamples base rows as if they were independent, but a scrambled Sobol' design's rows are not: its intervals would measure Monte Carlo variance, far above the quasi-random error",
                                "remove `bootstrap`: the intervals come from the design's independent replicates ([design] replicates, default 8); or set base = \"monte-carlo\" under [design] for bootstrap intervals",
                            );
                        }
                    }
                    if let Some((c, span)) = st.number(src, "confidence") {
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
                    st.finish(src, &["bootstrap", "confidence"]);
                }
                other => src.error(
                    v.span(),
                    "analysis.sobol",
                    format!("expected true or a table, found {}", diag::kind(other)),
                    "write sobol = true, or sobol = { confidence = 0.95 }",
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
        let morris = match t.raw("morris").map(|v| (v.get_ref(), v.span())) {
            None => None,
            Some((toml::de::DeValue::Boolean(b), span)) => Some((*b, span)),
            Some((toml::de::DeValue::Table(mt), span)) => {
                let mut mt = Table::new("analysis.morris", span.clone(), mt);
                if let Some((sc, _)) = mt.boolean(src, "scaled") {
                    analyses.morris_scaled = sc;
                }
                mt.finish(src, &["scaled"]);
                Some((true, span))
            }
            Some((other, span)) => {
                src.error(
                    span,
                    "analysis.morris",
                    format!("expected true, false or a table, found {}", diag::kind(other)),
                    "write morris = true, or morris = { scaled = true } for scaled elementary effects",
                );
                None
            }
        };
        if let Some((b, span)) = morris {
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
            if let Some((b, span)) = t.boolean(src, key) {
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
        if let Some(mut pt) = t.table(src, "pce") {
            let (degree, dspan) = pt.unsigned(src, "degree").unwrap_or((4, pt.span.clone()));
            let q_norm = pt.number(src, "q_norm").map(|v| v.0).unwrap_or(1.0);
            let q_ok = q_norm > 0.0 && q_norm <= 1.0;
            if !q_ok {
                src.error(
                    pt.span.clone(),
                    "analysis.pce.q_norm",
                    format!("q_norm must be in (0, 1], got {q_norm}"),
                    "use 1 (total degree) or e.g. 0.75 (hyperbolic)",
                );
            }
            let degree = if !(1..=MAX_PCE_DEGREE).contains(&degree) {
                src.error(
                    dspan,
                    "analysis.pce.degree",
                    format!("degree must be between 1 and {MAX_PCE_DEGREE}, got {degree}"),
                    "degrees 2 to 8 are typical, e.g. degree = 4",
                );
                4
            } else {
                let degree = degree as usize;
                if q_ok {
                    if let Some(terms) = pce_terms(inputs.len(), degree, q_norm) {
                        if terms > MAX_PCE_TERMS {
                            src.error(
                                dspan,
                                "analysis.pce.degree",
                                format!(
                                    "a degree-{degree} PCE over {} inputs has {terms} basis terms, more than {MAX_PCE_TERMS}",
                                    inputs.len()
                                ),
                                "lower the degree, or use q_norm < 1 (hyperbolic truncation)",
                            );
                        }
                    } else {
                        src.error(
                            dspan,
                            "analysis.pce.degree",
                            format!(
                                "a degree-{degree} PCE over {} inputs has more than 1000000 total-degree basis terms (grouser allows {MAX_PCE_TERMS})",
                                inputs.len()
                            ),
                            "lower the degree, or use q_norm < 1 (hyperbolic truncation)",
                        );
                    }
                }
                degree
            };
            for inp in inputs {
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
            pt.finish(src, &["degree", "q_norm"]);
            analyses.pce = Some(PceSpec { degree, q_norm });
        }
        t.finish(
            src,
            &["local", "sobol", "morris", "regression", "dgsm", "pce"],
        );
    }
    analyses
}
