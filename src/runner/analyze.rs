//! Runs the global analyses a study asks for on its evaluated rows (Sobol' with bootstrap
//! and convergence, Morris, regression, DGSM and active subspaces from exact gradients,
//! PCE) and the local-versus-global rankings, producing tidy long-format rows. Knows no
//! file format: `output` reads the rows and writes the tables.

use crate::analysis::global::{active, dgsm, morris, pce, rank, regression, sobol};
use crate::analysis::local::{LocalOptions, LocalResult, local_analysis};
use crate::model::Model;
use crate::sampling::distributions::Distribution;
use crate::study::{DesignSpec, SaltelliBase, SobolSpec, Study};

/// The evaluated rows of a study, as plain columns.
#[derive(Debug, Clone, Default)]
pub struct Evaluated {
    /// Physical values of each varied input, per row.
    pub inputs: Vec<Vec<f64>>,
    /// Each kept output per row (NaN where the row failed).
    pub outputs: Vec<Vec<f64>>,
    /// Row status is ok.
    pub valid: Vec<bool>,
}

/// One estimate in tidy long format: easy to pivot in polars and pandas.
///
/// Within one table, (output, parameter, index) is unique: each index has one preferred
/// estimate, and an alternative estimator of the same quantity gets an index name of its
/// own (`S1_janon` beside `S1`, `R2_rank` beside `R2`), so that a pivot on `output` with
/// `parameter` as the row key never meets two values. The column is written as `measure`
/// (`index` would collide with pandas' `DataFrame.index`).
#[derive(Debug, Clone, PartialEq)]
pub struct Tidy {
    pub output: String,
    pub parameter: String,
    pub index: String,
    pub estimate: f64,
    pub ci_low: Option<f64>,
    pub ci_high: Option<f64>,
    pub n_used: u64,
    pub method: String,
    /// How the interval was obtained (`rqmc-student-t(8)`, `bootstrap-percentile(100)`,
    /// `normal-se`, or `none`).
    pub ci_method: String,
}

impl Tidy {
    fn with_ci(mut self, method: &str) -> Self {
        self.ci_method = method.into();
        self
    }
}

/// One point of a convergence study (indices on nested subsets of the Sobol' design).
#[derive(Debug, Clone, PartialEq)]
pub struct Convergence {
    pub output: String,
    pub parameter: String,
    pub index: String,
    pub n_base: u64,
    pub estimate: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    /// Whether the rule holds at this N (see `CONVERGENCE_RULE`).
    pub converged: bool,
}

/// The convergence rule on one set of total indices: (holds, largest half-width / largest
/// ST, position of the widest interval). Without intervals the rule cannot hold.
fn st_rule(st: &[crate::analysis::global::stats::Estimate]) -> (bool, f64, usize) {
    let max_st = st.iter().map(|e| e.value).fold(0.0f64, f64::max);
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, e) in st.iter().enumerate() {
        let hw = (e.ci_high - e.ci_low) / 2.0;
        if hw.is_nan() || hw > worst {
            worst = hw;
            at = i;
        }
    }
    let ratio = if max_st > 0.0 {
        worst / max_st
    } else {
        f64::NAN
    };
    (ratio < 0.1, ratio, at)
}

/// The stated rule for "N is large enough".
pub const CONVERGENCE_RULE: &str = "every ST has a 95 % half-width below 10 % of the largest ST of that output (SALib #373's rule of thumb)";

/// Whether one output's estimates have converged by the study's stated rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerdictStatus {
    /// The rule holds at the study's size.
    Converged,
    /// The rule does not hold: the estimates are not results yet.
    NotConverged,
    /// The rule cannot be applied (no sampling error, or no intervals): `note` says why.
    NotAssessed,
}

impl VerdictStatus {
    pub fn label(&self) -> &'static str {
        match self {
            VerdictStatus::Converged => "converged",
            VerdictStatus::NotConverged => "NOT converged",
            VerdictStatus::NotAssessed => "not assessed",
        }
    }
}

/// The convergence verdict for one output, as data (the CLI prints it; a report can reuse
/// it): the rule, whether it holds, the ratio it tests, and the size the trend suggests.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub output: String,
    /// The estimates the rule is applied to (`ST`, `mu_star`, `nu`, `loo_error`, or empty).
    pub measure: String,
    pub rule: String,
    pub status: VerdictStatus,
    /// The size the verdict is for, in `unit`.
    pub n: u64,
    /// What `n` counts: `base rows`, `trajectories` or `rows`.
    pub unit: &'static str,
    /// The quantity the rule bounds (largest half-width over largest estimate, or the LOO
    /// error); NaN when not assessed.
    pub ratio: f64,
    /// The parameter with the widest interval.
    pub limiting_parameter: String,
    /// Converged: the smallest nested size from which the rule held (where known).
    /// Not converged: the size the trend of the nested subsets (or the 1/√n rate) suggests.
    pub suggested_n: Option<u64>,
    pub note: String,
}

/// The rule's threshold: half-widths below this fraction of the largest index.
pub const CONVERGENCE_THRESHOLD: f64 = 0.1;

/// The rule on Morris μ*.
pub const MORRIS_RULE: &str = "every mu_star has a 95 % bootstrap half-width below 10 % of the largest mu_star of that output";

/// The rule on DGSM ν.
pub const DGSM_RULE: &str =
    "every DGSM nu has a 95 % half-width below 10 % of the largest nu of that output";

/// The rule on a PCE surrogate.
pub const PCE_RULE: &str =
    "the PCE's relative leave-one-out error is below 0.01 (1 % of the output variance)";

/// Round `n` up to `multiple`·2^k (a whole number of replicates of power-of-two nets).
fn round_up_pow2(n: f64, multiple: u64) -> u64 {
    let per = (n / multiple as f64).max(1.0);
    let k = per.log2().ceil().clamp(0.0, 40.0);
    multiple * (1u64 << (k as u32))
}

/// Largest half-width / largest estimate over `rows` (one output, one index), and the
/// parameter with the widest interval; `None` without intervals.
fn interval_ratio<'a>(
    rows: impl Iterator<Item = (&'a str, f64, f64, f64)>,
) -> Option<(f64, String)> {
    let (mut max_est, mut worst, mut at) = (0.0f64, -1.0f64, String::new());
    for (p, est, lo, hi) in rows {
        if !(lo.is_finite() && hi.is_finite()) {
            return None;
        }
        max_est = max_est.max(est.abs());
        let hw = (hi - lo) / 2.0;
        if hw > worst {
            worst = hw;
            at = p.to_string();
        }
    }
    (worst >= 0.0 && max_est > 0.0).then(|| (worst / max_est, at))
}

/// The convergence verdict of every kept output (`outs`) of a study whose analyses gave
/// `res`; a study without sampling error (grid, local) gets `NotAssessed` with the reason.
pub fn verdicts(study: &Study, outs: &[&str], res: &GlobalResults) -> Vec<Verdict> {
    let verdict = |o: &str, measure: &str, rule: &str, status, n, unit, note: String| Verdict {
        output: o.to_string(),
        measure: measure.into(),
        rule: rule.into(),
        status,
        n,
        unit,
        ratio: f64::NAN,
        limiting_parameter: String::new(),
        suggested_n: None,
        note,
    };
    let mut out = Vec::new();
    for &o in outs {
        let v = match &study.design {
            DesignSpec::Saltelli {
                n,
                base,
                replicates,
                ..
            } if study.analyses.sobol.is_some() => {
                let reps = if *base == SaltelliBase::Sobol {
                    u64::from(*replicates)
                } else {
                    1
                };
                let constant = res
                    .warnings
                    .iter()
                    .any(|w| w.starts_with(&format!("output {o} has zero variance")));
                let mut sizes: Vec<u64> = res
                    .convergence
                    .iter()
                    .filter(|c| c.output == o)
                    .map(|c| c.n_base)
                    .collect();
                sizes.dedup();
                let trend: Vec<(u64, f64, String)> = sizes
                    .iter()
                    .filter_map(|&nb| {
                        interval_ratio(
                            res.convergence
                                .iter()
                                .filter(|c| c.output == o && c.n_base == nb && c.index == "ST")
                                .map(|c| (c.parameter.as_str(), c.estimate, c.ci_low, c.ci_high)),
                        )
                        .map(|(r, p)| (nb, r, p))
                    })
                    .collect();
                let mut v = verdict(
                    o,
                    "ST",
                    CONVERGENCE_RULE,
                    VerdictStatus::NotAssessed,
                    *n,
                    "base rows",
                    String::new(),
                );
                if constant {
                    v.status = VerdictStatus::Converged;
                    v.note = "constant output: every index is 0 by definition".into();
                } else if let Some((last_n, ratio, at)) =
                    trend.last().cloned().filter(|t| t.0 == *n)
                {
                    v.ratio = ratio;
                    v.limiting_parameter = at;
                    if ratio < CONVERGENCE_THRESHOLD {
                        v.status = VerdictStatus::Converged;
                        // Smallest nested size from which the rule held throughout.
                        let since = trend
                            .iter()
                            .rev()
                            .take_while(|t| t.1 < CONVERGENCE_THRESHOLD)
                            .last()
                            .map(|t| t.0)
                            .unwrap_or(last_n);
                        v.suggested_n = Some(since);
                        v.note = format!("the rule holds from n = {since} on");
                    } else {
                        v.status = VerdictStatus::NotConverged;
                        // Half-width ∝ n^-α over the larger half of the nested subsets.
                        let tail: Vec<&(u64, f64, String)> = trend.iter().rev().take(4).collect();
                        let alpha = if tail.len() >= 3 {
                            let xs: Vec<f64> = tail.iter().map(|t| (t.0 as f64).ln()).collect();
                            let ys: Vec<f64> = tail.iter().map(|t| t.1.ln()).collect();
                            let (mx, my) = (
                                crate::analysis::global::stats::mean(&xs),
                                crate::analysis::global::stats::mean(&ys),
                            );
                            let sxy: f64 =
                                xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
                            let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
                            -sxy / sxx
                        } else {
                            f64::NAN
                        };
                        let (alpha, how) = if alpha.is_finite() && alpha >= 0.25 {
                            (
                                alpha.min(1.5),
                                format!("half-width ∝ n^-{alpha:.2} over the nested subsets"),
                            )
                        } else {
                            (0.5, "the nested subsets show no clear trend; assuming the Monte Carlo rate n^-1/2".to_string())
                        };
                        let target =
                            *n as f64 * (ratio / (0.8 * CONVERGENCE_THRESHOLD)).powf(1.0 / alpha);
                        let sug = round_up_pow2(target, reps);
                        v.suggested_n = Some(sug);
                        v.note = format!("{how}: about n = {sug} would meet the rule");
                    }
                } else {
                    v.note = if reps < 2 && *base == SaltelliBase::Sobol {
                        "no intervals: the design is a single scrambled Sobol' sequence; set replicates >= 2 under [design]".into()
                    } else {
                        "no Sobol' indices were computed for this output (see the warnings)".into()
                    };
                }
                v
            }
            DesignSpec::Morris { trajectories, .. } if study.analyses.morris => {
                let mut v = verdict(
                    o,
                    "mu_star",
                    MORRIS_RULE,
                    VerdictStatus::NotAssessed,
                    u64::from(*trajectories),
                    "trajectories",
                    String::new(),
                );
                if let Some((ratio, at)) = interval_ratio(
                    res.morris
                        .iter()
                        .filter(|t| t.output == o && t.index == "mu_star")
                        .map(|t| {
                            (
                                t.parameter.as_str(),
                                t.estimate,
                                t.ci_low.unwrap_or(f64::NAN),
                                t.ci_high.unwrap_or(f64::NAN),
                            )
                        }),
                ) {
                    v.ratio = ratio;
                    v.limiting_parameter = at;
                    let sug = (f64::from(*trajectories)
                        * (ratio / (0.8 * CONVERGENCE_THRESHOLD)).powi(2))
                    .ceil() as u64;
                    if ratio < CONVERGENCE_THRESHOLD {
                        v.status = VerdictStatus::Converged;
                    } else {
                        v.status = VerdictStatus::NotConverged;
                        v.suggested_n = Some(sug.max(u64::from(*trajectories) + 1));
                        v.note = format!(
                            "half-width ∝ 1/√r: about {} trajectories would meet the rule",
                            sug.max(u64::from(*trajectories) + 1)
                        );
                    }
                } else {
                    v.note = "Morris indices were not computed for this output (see the warnings)"
                        .into();
                }
                v
            }
            DesignSpec::Grid { .. } | DesignSpec::Local => verdict(
                o,
                "",
                "",
                VerdictStatus::NotAssessed,
                0,
                "rows",
                format!(
                    "a {} study evaluates fixed points: it has no sampling error to converge",
                    study.design.kind()
                ),
            ),
            d => {
                let rows = match d {
                    DesignSpec::MonteCarlo { n }
                    | DesignSpec::LatinHypercube { n }
                    | DesignSpec::Sobol { n } => *n,
                    DesignSpec::Saltelli { n, .. } => *n,
                    _ => 0,
                };
                let dgsm = interval_ratio(
                    res.dgsm
                        .iter()
                        .filter(|t| t.output == o && t.index == "nu")
                        .map(|t| {
                            (
                                t.parameter.as_str(),
                                t.estimate,
                                t.ci_low.unwrap_or(f64::NAN),
                                t.ci_high.unwrap_or(f64::NAN),
                            )
                        }),
                );
                let loo = res
                    .pce
                    .iter()
                    .find(|t| t.output == o && t.index == "loo_error")
                    .map(|t| t.estimate);
                if let Some(l) = loo {
                    let mut v = verdict(
                        o,
                        "loo_error",
                        PCE_RULE,
                        VerdictStatus::Converged,
                        rows,
                        "rows",
                        String::new(),
                    );
                    v.ratio = l;
                    if l.is_nan() || l >= 0.01 {
                        v.status = VerdictStatus::NotConverged;
                        v.note = "more rows or another degree would lower the leave-one-out error"
                            .into();
                    }
                    v
                } else if let Some((ratio, at)) = dgsm {
                    let mut v = verdict(
                        o,
                        "nu",
                        DGSM_RULE,
                        VerdictStatus::Converged,
                        rows,
                        "rows",
                        String::new(),
                    );
                    v.ratio = ratio;
                    v.limiting_parameter = at;
                    if ratio >= CONVERGENCE_THRESHOLD {
                        let sug = (rows as f64 * (ratio / (0.8 * CONVERGENCE_THRESHOLD)).powi(2))
                            .ceil() as u64;
                        v.status = VerdictStatus::NotConverged;
                        v.suggested_n = Some(sug);
                        v.note = format!("half-width ∝ 1/√n: about n = {sug} would meet the rule");
                    }
                    v
                } else {
                    verdict(o, "", "", VerdictStatus::NotAssessed, rows, "rows", "no analysis with intervals was requested (regression coefficients carry none)".into())
                }
            }
        };
        out.push(v);
    }
    out
}

/// Rows whose output the model calls physically impossible ([`Model::implausible`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    pub output: String,
    /// Rows (of the evaluated ones) with an impossible value of this output.
    pub rows: u64,
    /// Rows evaluated.
    pub of: u64,
    /// The first such row.
    pub first_row: u64,
    pub reason: &'static str,
}

/// One ranking entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Ranking {
    pub output: String,
    pub parameter: String,
    pub measure: String,
    pub value: f64,
    /// 1 = most influential (by |value|).
    pub rank: u32,
}

/// Agreement of two rankings of one output.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    pub output: String,
    pub measure_a: String,
    pub measure_b: String,
    pub spearman: f64,
    pub kendall: f64,
    pub top3_overlap: f64,
}

/// Everything the global analyses produced.
#[derive(Debug, Clone, Default)]
pub struct GlobalResults {
    pub sobol: Vec<Tidy>,
    pub morris: Vec<Tidy>,
    pub regression: Vec<Tidy>,
    pub dgsm: Vec<Tidy>,
    pub pce: Vec<Tidy>,
    pub active: Vec<Tidy>,
    pub convergence: Vec<Convergence>,
    pub rankings: Vec<Ranking>,
    pub agreement: Vec<Agreement>,
    pub warnings: Vec<String>,
    /// How the Sobol' intervals were obtained (`Intervals::label`), empty without Sobol'.
    pub sobol_intervals: String,
    /// The convergence verdict of every output ([`verdicts`]).
    pub verdicts: Vec<Verdict>,
}

fn opt(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn tidy(
    output: &str,
    parameter: &str,
    index: &str,
    e: &crate::analysis::global::stats::Estimate,
    n: usize,
    method: &str,
) -> Tidy {
    Tidy {
        output: output.into(),
        parameter: parameter.into(),
        index: index.into(),
        estimate: e.value,
        ci_low: opt(e.ci_low),
        ci_high: opt(e.ci_high),
        n_used: n as u64,
        method: method.into(),
        ci_method: if e.se.is_nan() {
            "none"
        } else {
            "bootstrap-percentile"
        }
        .into(),
    }
}

fn plain(output: &str, parameter: &str, index: &str, v: f64, n: usize, method: &str) -> Tidy {
    Tidy {
        output: output.into(),
        parameter: parameter.into(),
        index: index.into(),
        estimate: v,
        ci_low: None,
        ci_high: None,
        n_used: n as u64,
        method: method.into(),
        ci_method: "none".into(),
    }
}

/// Rows of the design that are independent random points (for regression, PCE, DGSM):
/// all rows, or the A and B blocks of a Saltelli design.
fn random_rows(study: &Study, n_rows: usize) -> Vec<usize> {
    match study.design {
        DesignSpec::Saltelli { second_order, .. } => {
            // With [groups], one cross block per group.
            let d = study.sobol_factors().len();
            let step = if second_order { 2 * d + 2 } else { d + 2 };
            (0..n_rows)
                .filter(|i| i % step == 0 || i % step == step - 1)
                .collect()
        }
        DesignSpec::MonteCarlo { .. }
        | DesignSpec::LatinHypercube { .. }
        | DesignSpec::Sobol { .. } => (0..n_rows).collect(),
        _ => Vec::new(),
    }
}

/// Total derivatives of every kept output with respect to each varied input at `x`, by AD
/// through the model and central differences through derived-parameter expressions.
fn gradient(study: &Study, model: &dyn Model, x: &[f64]) -> Option<Vec<Vec<f64>>> {
    derivatives(study, model, x).map(|(_, total)| total)
}

/// Derivatives indexed `[output][input]`.
type Gradients = Vec<Vec<f64>>;

/// Partial (derived parameters held fixed) and total (through the derived parameters)
/// derivatives of every kept output with respect to each varied input at `x`, indexed
/// `[output][input]`: AD through the model, central differences through the derived
/// expressions. `None` when the model has no AD derivative at `x`.
fn derivatives(study: &Study, model: &dyn Model, x: &[f64]) -> Option<(Gradients, Gradients)> {
    let m = model.outputs().len();
    let mut partial = vec![vec![0.0; m]; study.registry.len()];
    let mut needed: Vec<usize> = study.inputs.iter().map(|i| i.param).collect();
    needed.extend(study.derived.iter().map(|d| d.param));
    for &k in &needed {
        match model.derivative(x, k, &mut partial[k]) {
            Some(Ok(())) => {}
            _ => return None,
        }
    }
    let mut g = vec![vec![0.0; study.inputs.len()]; study.outputs.len()];
    let mut gp = g.clone();
    for (i, inp) in study.inputs.iter().enumerate() {
        // dx_d/dx_i for each derived d, by central differences on the expressions.
        let mut dd = vec![0.0; study.derived.len()];
        if !study.derived.is_empty() {
            let h = 1e-6 * x[inp.param].abs().max(1e-6);
            let eval = |v: f64| -> Option<Vec<f64>> {
                let mut y = x.to_vec();
                y[inp.param] = v;
                for d in &study.derived {
                    y[d.param] = d.eval(study.registry, &y).ok()?;
                }
                Some(study.derived.iter().map(|d| y[d.param]).collect())
            };
            let (up, dn) = (eval(x[inp.param] + h)?, eval(x[inp.param] - h)?);
            for (j, v) in dd.iter_mut().enumerate() {
                *v = (up[j] - dn[j]) / (2.0 * h);
            }
        }
        for (o, &k) in study.outputs.iter().enumerate() {
            let mut total = partial[inp.param][k];
            gp[o][i] = total;
            for (j, d) in study.derived.iter().enumerate() {
                total += partial[d.param][k] * dd[j];
            }
            g[o][i] = total;
        }
    }
    Some((gp, g))
}

/// The method label of μ*: Campolongo's, or SALib's scaled effects.
fn morris_method(study: &Study) -> &'static str {
    if study.analyses.morris_scaled {
        "morris-scaled-sin-gernaey-2009"
    } else {
        "campolongo-2007"
    }
}

fn germ(dist: &Distribution) -> Option<pce::Germ> {
    match *dist {
        Distribution::Uniform { low, high } => Some(pce::Germ::Uniform { low, high }),
        Distribution::Normal { mean, sd } => Some(pce::Germ::Normal { mean, sd }),
        _ => None,
    }
}

/// The number of independent replicates a Saltelli design's intervals come from: its
/// scramblings on a Sobol' base, 1 (the bootstrap over independent rows) on a Monte Carlo
/// base.
pub fn design_replicates(base: &SaltelliBase, replicates: u32) -> usize {
    match base {
        SaltelliBase::Sobol => replicates as usize,
        SaltelliBase::MonteCarlo => 1,
    }
}

/// Sobol' indices with the interval that fits the design: the Student-t interval over
/// `reps` >= 2 independent scramblings of a Sobol' design (replicated RQMC), else the
/// bootstrap over independent (Monte Carlo) base rows with `bootstrap` resamples (0: no
/// interval). The end-of-run indices and the time-resolved ones (`runner::timeline`) use
/// it alike.
#[allow(clippy::too_many_arguments)]
pub fn sobol_by_design(
    layout: &sobol::SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    reps: usize,
    spec: &SobolSpec,
    bootstrap: usize,
    seed: u64,
    s2: bool,
) -> Result<sobol::SobolResult, crate::analysis::global::error::GsaError> {
    let opts = sobol::SobolOptions {
        bootstrap,
        confidence: spec.confidence,
        seed,
    };
    match (reps >= 2, s2) {
        (true, true) => sobol::sobol_replicated(layout, y, valid, reps, spec.confidence),
        (true, false) => {
            sobol::sobol_replicated_first_total(layout, y, valid, reps, spec.confidence)
        }
        (false, true) => sobol::sobol(layout, y, valid, &opts),
        (false, false) => sobol::sobol_first_total(layout, y, valid, &opts),
    }
}

/// Run the analyses `study` asks for. `local` is the local analysis at the base point, when
/// one was computed.
///
/// `model` is `None` for outputs produced by an external model (`grouser analyze`): then the
/// measures that need the model (DGSM from gradients, the local derivatives in the
/// rankings) are skipped. `output_names` name the columns of `ev.outputs`.
pub fn analyze(
    study: &Study,
    model: Option<&dyn Model>,
    output_names: &[String],
    ev: &Evaluated,
    local: Option<&LocalResult>,
) -> GlobalResults {
    let mut res = GlobalResults::default();
    let names: Vec<&str> = study
        .inputs
        .iter()
        .map(|i| study.registry.specs[i.param].key)
        .collect();
    let outs: Vec<&str> = output_names.iter().map(|s| s.as_str()).collect();
    let d = names.len();
    let n_rows = ev.valid.len();
    let seed = study.seed;

    // Sobol' indices and convergence: of the inputs, or of the groups with [groups] (the
    // cross blocks then move whole groups, and the same estimators give group indices).
    let factors = study.sobol_factors();
    if let (
        Some(spec),
        DesignSpec::Saltelli {
            n,
            second_order,
            base,
            replicates,
        },
    ) = (&study.analyses.sobol, &study.design)
    {
        let names: Vec<&str> = factors.iter().map(|s| s.as_str()).collect();
        let d = names.len();
        let layout = sobol::SaltelliLayout {
            n: *n as usize,
            d,
            second_order: *second_order,
        };
        let reps = design_replicates(base, *replicates);
        let estimate =
            |layout: &sobol::SaltelliLayout, y: &[f64], valid: &[bool], boot: usize, s2: bool| {
                sobol_by_design(layout, y, valid, reps, spec, boot, seed, s2)
            };
        let outputs = if n_rows == layout.n_rows() {
            &ev.outputs[..]
        } else {
            res.warnings.push(format!(
                "Sobol' indices not computed: {n_rows} rows, but the saltelli design has {}",
                layout.n_rows()
            ));
            &[][..]
        };
        if reps < 2 && *base == SaltelliBase::Sobol && !outputs.is_empty() {
            res.warnings.push(
                "Sobol' indices have no confidence intervals: the design is a single scrambled Sobol' sequence (replicates = 1), and a bootstrap over its rows would not measure its error; set replicates >= 2 under [design]".into(),
            );
        }
        for (o, y) in outs.iter().zip(outputs) {
            match estimate(&layout, y, &ev.valid, spec.bootstrap, true) {
                Ok(r) => {
                    if r.zero_variance {
                        res.warnings.push(format!("output {o} has zero variance over the design: its Sobol' indices are 0 by definition"));
                    }
                    if r.n_dropped > 0 {
                        res.warnings.push(format!("output {o}: {} of {} base rows dropped from every index because one of their rows failed", r.n_dropped, r.n_dropped + r.n_used));
                    }
                    let ci = r.intervals.label();
                    res.sobol_intervals = ci.clone();
                    for (i, p) in names.iter().enumerate() {
                        for (index, e, method) in [
                            ("S1", &r.s1[i], "saltelli-2010"),
                            ("S1_janon", &r.s1_janon[i], "janon-2014"),
                            ("ST", &r.st[i], "jansen-1999"),
                        ] {
                            res.sobol
                                .push(tidy(o, p, index, e, r.n_used, method).with_ci(&ci));
                        }
                    }
                    for s2 in &r.s2 {
                        res.sobol.push(
                            tidy(
                                o,
                                &format!("{}:{}", names[s2.j], names[s2.k]),
                                "S2",
                                &s2.estimate,
                                r.n_used,
                                "saltelli-2002",
                            )
                            .with_ci(&ci),
                        );
                    }
                }
                Err(e) => res
                    .warnings
                    .push(format!("output {o}: Sobol' indices not computed: {e}")),
            }
            // Nested subsets of reps·m base rows, m doubling from 8 (or from 64 with one
            // sequence): the first m points of every replicate, each a net for m = 2^k.
            if reps < 2 && *base == SaltelliBase::Sobol {
                continue;
            }
            let total = *n as usize;
            let mut nb = (reps * (64 / reps).max(8)).min(total);
            loop {
                let sub = sobol::SaltelliLayout {
                    n: nb,
                    d,
                    second_order: *second_order,
                };
                let rows = nb * sub.step();
                // S1 and ST only: the table holds no S2.
                if let Ok(r) = estimate(
                    &sub,
                    &y[..rows],
                    &ev.valid[..rows],
                    spec.bootstrap.max(50),
                    false,
                ) {
                    let ok = st_rule(&r.st).0;
                    for (i, p) in names.iter().enumerate() {
                        for (idx, e) in [("S1", &r.s1[i]), ("ST", &r.st[i])] {
                            res.convergence.push(Convergence {
                                output: o.to_string(),
                                parameter: p.to_string(),
                                index: idx.into(),
                                n_base: nb as u64,
                                estimate: e.value,
                                ci_low: e.ci_low,
                                ci_high: e.ci_high,
                                converged: ok,
                            });
                        }
                    }
                }
                if nb >= total {
                    break;
                }
                nb = (nb * 2).min(total);
            }
        }
    }

    // Morris.
    if let (true, DesignSpec::Morris { trajectories, .. }) = (study.analyses.morris, &study.design)
    {
        // Morris needs the unit-space grid points: rebuild them from the design.
        if let Ok(design) = study.build_design() {
            let mut x = vec![0.0; n_rows * d];
            for i in 0..n_rows {
                design.point(i as u64, &mut x[i * d..(i + 1) * d]);
            }
            for (o, y) in outs.iter().zip(&ev.outputs) {
                let opts = morris::MorrisOptions {
                    bootstrap: 100,
                    confidence: 0.95,
                    seed,
                };
                let r = *trajectories as usize;
                let outcome = if study.analyses.morris_scaled {
                    // SALib's scaled effects use the values passed to the model.
                    let xp: Vec<f64> = (0..n_rows)
                        .flat_map(|i| ev.inputs.iter().map(move |c| c[i]))
                        .collect();
                    morris::morris_scaled(&x, &xp, y, &ev.valid, r, d, &opts)
                } else {
                    morris::morris(&x, y, &ev.valid, r, d, &opts)
                };
                match outcome {
                    Ok(r) => {
                        for (i, p) in names.iter().enumerate() {
                            res.morris.push(plain(
                                o,
                                p,
                                "mu",
                                r.mu[i],
                                r.n_effects[i],
                                if study.analyses.morris_scaled {
                                    "morris-scaled-sin-gernaey-2009"
                                } else {
                                    "morris-1991"
                                },
                            ));
                            res.morris.push(
                                tidy(
                                    o,
                                    p,
                                    "mu_star",
                                    &r.mu_star_ci[i],
                                    r.n_effects[i],
                                    morris_method(study),
                                )
                                .with_ci("bootstrap-percentile(100)"),
                            );
                            res.morris.push(plain(
                                o,
                                p,
                                "sigma",
                                r.sigma[i],
                                r.n_effects[i],
                                if study.analyses.morris_scaled {
                                    "morris-scaled-sin-gernaey-2009"
                                } else {
                                    "morris-1991"
                                },
                            ));
                        }
                    }
                    Err(e) => res
                        .warnings
                        .push(format!("output {o}: Morris not computed: {e}")),
                }
            }
        }
    }

    // The independent random rows, for the measures that regress on the inputs (none
    // are held otherwise: `read_evaluated` reads the inputs only for them).
    let a = &study.analyses;
    let rows = if a.regression || a.dgsm || a.pce.is_some() {
        random_rows(study, n_rows)
    } else {
        Vec::new()
    };
    let used: Vec<usize> = rows.iter().copied().filter(|&i| ev.valid[i]).collect();
    let xmat: Vec<f64> = used
        .iter()
        .flat_map(|&i| ev.inputs.iter().map(move |c| c[i]))
        .collect();

    // Regression-based measures.
    if study.analyses.regression && used.len() > d + 1 {
        for (o, y) in outs.iter().zip(&ev.outputs) {
            let yv: Vec<f64> = used.iter().map(|&i| y[i]).collect();
            match (
                regression::src(&xmat, &yv, used.len(), d),
                regression::srrc(&xmat, &yv, used.len(), d),
                regression::prcc(&xmat, &yv, used.len(), d),
            ) {
                (Ok(s), Ok(sr), Ok(pr)) => {
                    for (i, p) in names.iter().enumerate() {
                        res.regression.push(plain(
                            o,
                            p,
                            "SRC",
                            s.coefficients[i],
                            used.len(),
                            "src",
                        ));
                        res.regression.push(plain(
                            o,
                            p,
                            "SRRC",
                            sr.coefficients[i],
                            used.len(),
                            "srrc",
                        ));
                        res.regression
                            .push(plain(o, p, "PRCC", pr[i], used.len(), "prcc"));
                    }
                    res.regression
                        .push(plain(o, "", "R2", s.r2, used.len(), "src"));
                    res.regression
                        .push(plain(o, "", "R2_rank", sr.r2, used.len(), "srrc"));
                }
                _ => res.warnings.push(format!(
                    "output {o}: regression not computed (degenerate inputs)"
                )),
            }
        }
    }

    // DGSM and active subspaces from exact gradients (no extra model runs for the model,
    // central differences through derived expressions).
    if let (true, false, Some(model)) = (study.analyses.dgsm, used.is_empty(), model) {
        let mut grads: Vec<Vec<f64>> = vec![Vec::with_capacity(used.len() * d); outs.len()];
        let mut gvalid = Vec::with_capacity(used.len());
        let mut x = vec![0.0; study.registry.len()];
        for &r in &used {
            x.copy_from_slice(&study.base.values);
            for (inp, col) in study.inputs.iter().zip(&ev.inputs) {
                x[inp.param] = col[r];
            }
            for dv in &study.derived {
                x[dv.param] = dv.eval(study.registry, &x).unwrap_or(f64::NAN);
            }
            match gradient(study, model, &x) {
                Some(g) => {
                    for (o, go) in g.iter().enumerate() {
                        grads[o].extend(go);
                    }
                    gvalid.push(true);
                }
                None => {
                    for gr in grads.iter_mut() {
                        gr.extend(std::iter::repeat_n(0.0, d));
                    }
                    gvalid.push(false);
                }
            }
        }
        for (o, name) in outs.iter().enumerate() {
            let yv: Vec<f64> = used.iter().map(|&i| ev.outputs[o][i]).collect();
            let var = crate::analysis::global::stats::variance(&yv, 0);
            if let Ok(r) = dgsm::dgsm(&grads[o], &gvalid, used.len(), d) {
                for (i, p) in names.iter().enumerate() {
                    res.dgsm.push(Tidy {
                        output: name.to_string(),
                        parameter: p.to_string(),
                        index: "nu".into(),
                        estimate: r.nu[i],
                        ci_low: opt(r.nu[i] - 1.96 * r.nu_se[i]),
                        ci_high: opt(r.nu[i] + 1.96 * r.nu_se[i]),
                        n_used: r.n_used as u64,
                        method: "sobol-kucherenko-2009".into(),
                        ci_method: "normal-se".into(),
                    });
                    if let Some(g) = germ(&study.inputs[i].dist)
                        && let Ok(b) = dgsm::total_index_bound(r.nu[i], &g, var)
                    {
                        res.dgsm.push(plain(
                            name,
                            p,
                            "ST_upper_bound",
                            b,
                            r.n_used,
                            "sobol-kucherenko-2009",
                        ));
                    }
                }
            }
            // Active subspace on inputs scaled by their standard deviations.
            let sds: Vec<f64> = study
                .inputs
                .iter()
                .map(|i| i.dist.variance().sqrt())
                .collect();
            let scaled: Vec<f64> = grads[o]
                .chunks(d)
                .flat_map(|g| g.iter().zip(&sds).map(|(a, s)| a * s).collect::<Vec<_>>())
                .collect();
            if let Ok(a) = active::active_subspace(&scaled, &gvalid, used.len(), d) {
                for (k, ev_k) in a.eigenvalues.iter().enumerate() {
                    res.active.push(plain(
                        name,
                        "",
                        &format!("eigenvalue_{}", k + 1),
                        *ev_k,
                        a.n_used,
                        "constantine-2015",
                    ));
                    for (i, p) in names.iter().enumerate() {
                        res.active.push(plain(
                            name,
                            p,
                            &format!("eigenvector_{}", k + 1),
                            a.eigenvectors[k][i],
                            a.n_used,
                            "constantine-2015",
                        ));
                    }
                }
            }
        }
    }

    // PCE.
    if let Some(spec) = &study.analyses.pce {
        let germs: Option<Vec<pce::Germ>> = study.inputs.iter().map(|i| germ(&i.dist)).collect();
        if let Some(germs) = germs {
            for (o, name) in outs.iter().enumerate() {
                let yv: Vec<f64> = used.iter().map(|&i| ev.outputs[o][i]).collect();
                match pce::fit_pce(
                    &xmat,
                    &yv,
                    used.len(),
                    &germs,
                    &pce::PceOptions {
                        degree: spec.degree,
                        q_norm: spec.q_norm,
                    },
                ) {
                    Ok(p) => {
                        let s = p.sobol();
                        for (i, pn) in names.iter().enumerate() {
                            res.pce.push(plain(
                                name,
                                pn,
                                "S1",
                                s.s1[i],
                                p.n_train,
                                "pce-sudret-2008",
                            ));
                            res.pce.push(plain(
                                name,
                                pn,
                                "ST",
                                s.st[i],
                                p.n_train,
                                "pce-sudret-2008",
                            ));
                        }
                        res.pce.push(plain(
                            name,
                            "",
                            "loo_error",
                            p.loo_error,
                            p.n_train,
                            "blatman-sudret-2010",
                        ));
                    }
                    Err(e) => res
                        .warnings
                        .push(format!("output {name}: PCE not fitted: {e}")),
                }
            }
        }
    }

    // Local versus global rankings. The local measures are taken at the base point with
    // the derived parameters evaluated on it, and use the *total* derivative through the
    // derived parameters (as the global indices and DGSM see the inputs); the partial
    // derivative at fixed derived parameters is shown next to it when the study has any.
    let x0 = study.base_point();
    let ders = model.and_then(|m| derivatives(study, m, &x0).map(|d| (m, d)));
    let computed;
    let local = match (&ders, local, model) {
        (Some(_), _, _) => None,
        (None, Some(l), _) => Some(l),
        (None, None, None) => None,
        (None, None, Some(model)) => {
            computed = local_analysis(
                model,
                &x0,
                &study.base.uncertainty,
                &LocalOptions {
                    eq17_outputs: vec![],
                    ..LocalOptions::default()
                },
            )
            .ok();
            computed.as_ref()
        }
    };
    let f0: Option<Vec<f64>> = match (&ders, local) {
        (Some((m, _)), _) => {
            let mut v = vec![0.0; m.outputs().len()];
            m.evaluate(&x0, &mut v).ok().map(|_| v)
        }
        (None, Some(l)) => Some(l.values.clone()),
        (None, None) => None,
    };
    for (o, &name) in outs.iter().enumerate() {
        let mut measures: Vec<(String, Vec<f64>)> = Vec::new();
        let ko = study.outputs.get(o).copied();
        let local_ders: Option<(Vec<f64>, Vec<f64>, Vec<f64>)> = match (&ders, local, ko) {
            (Some((_, (gp, g))), _, Some(_)) => Some((
                gp[o].clone(),
                g[o].clone(),
                study.inputs.iter().map(|i| x0[i.param]).collect(),
            )),
            (None, Some(l), Some(ko)) => {
                let der: Vec<f64> = study
                    .inputs
                    .iter()
                    .map(|i| l.row(i.param, ko).derivative())
                    .collect();
                Some((
                    der.clone(),
                    der,
                    study.inputs.iter().map(|i| l.point[i.param]).collect(),
                ))
            }
            _ => None,
        };
        if let (Some((partial, total, xs)), Some(f0), Some(ko)) = (local_ders, &f0, ko) {
            let f = f0[ko];
            let el: Vec<f64> = total
                .iter()
                .zip(&xs)
                .map(|(g, x)| if f != 0.0 { x / f * g } else { 0.0 })
                .collect();
            let contrib: Vec<f64> = study
                .inputs
                .iter()
                .zip(&total)
                .map(|(i, g)| (g * i.dist.variance().sqrt()).abs())
                .collect();
            let sum: f64 = contrib.iter().map(|c| c * c).sum();
            let fosm: Vec<f64> = contrib
                .iter()
                .map(|c| if sum > 0.0 { c * c / sum } else { 0.0 })
                .collect();
            measures.push(("total_derivative".into(), total));
            if !study.derived.is_empty() {
                measures.push(("partial_derivative".into(), partial));
            }
            measures.push(("elasticity".into(), el));
            measures.push(("spread_contribution".into(), contrib));
            measures.push(("spread_fosm_share".into(), fosm));
        }
        let pick = |rows: &[Tidy], index: &str, method: &str| -> Option<Vec<f64>> {
            let v: Vec<f64> = names
                .iter()
                .filter_map(|p| {
                    rows.iter()
                        .find(|t| {
                            t.output == name
                                && t.parameter == *p
                                && t.index == index
                                && t.method == method
                        })
                        .map(|t| t.estimate)
                })
                .collect();
            (v.len() == d).then_some(v)
        };
        if let Some(v) = pick(&res.sobol, "S1", "saltelli-2010") {
            measures.push(("S1".into(), v));
        }
        if let Some(v) = pick(&res.sobol, "ST", "jansen-1999") {
            measures.push(("ST".into(), v));
        }
        if let Some(v) = pick(&res.dgsm, "ST_upper_bound", "sobol-kucherenko-2009") {
            measures.push(("DGSM_bound".into(), v));
        }
        if let Some(v) = pick(&res.pce, "ST", "pce-sudret-2008") {
            measures.push(("PCE_ST".into(), v));
        }
        if let Some(v) = pick(&res.morris, "mu_star", morris_method(study)) {
            measures.push(("mu_star".into(), v));
        }
        for (m, vals) in &measures {
            let order = rank::rank_by_abs_desc(vals);
            for (r, &i) in order.iter().enumerate() {
                res.rankings.push(Ranking {
                    output: name.into(),
                    parameter: names[i].into(),
                    measure: m.clone(),
                    value: vals[i],
                    rank: r as u32 + 1,
                });
            }
        }
        let reference = measures
            .iter()
            .position(|(m, _)| m == "ST")
            .or_else(|| measures.iter().position(|(m, _)| m == "mu_star"));
        if let Some(r) = reference {
            let (rname, rvals) = measures[r].clone();
            let ra: Vec<f64> = rvals.iter().map(|v| v.abs()).collect();
            for (m, vals) in &measures {
                if *m == rname {
                    continue;
                }
                let a: Vec<f64> = vals.iter().map(|v| v.abs()).collect();
                let (Ok(sp), Ok(kt), Ok(top)) = (
                    rank::spearman(&a, &ra),
                    rank::kendall_tau_b(&a, &ra),
                    rank::top_k_overlap(&a, &ra, 3.min(d)),
                ) else {
                    continue;
                };
                res.agreement.push(Agreement {
                    output: name.into(),
                    measure_a: m.clone(),
                    measure_b: rname.clone(),
                    spearman: sp,
                    kendall: kt,
                    top3_overlap: top,
                });
            }
        }
    }
    res.verdicts = verdicts(study, &outs, &res);
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::distributions::Distribution;

    fn small() -> Study {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/studies/small.toml");
        crate::study::load(&p).unwrap()
    }

    fn ranking<'a>(res: &'a GlobalResults, measure: &str, param: &str) -> Option<&'a Ranking> {
        res.rankings
            .iter()
            .find(|r| r.output == "p" && r.measure == measure && r.parameter == param)
    }

    #[test]
    fn rankings_use_total_derivatives_through_derived_parameters() {
        // small.toml varies w_w, and m = 2.0 + 4·0.06925·w_w/0.00762 is derived from it.
        let study = small();
        let model = study.model.build();
        let names: Vec<String> = study
            .outputs
            .iter()
            .map(|&k| model.outputs()[k].key.to_string())
            .collect();
        let res = analyze(
            &study,
            Some(model.as_ref()),
            &names,
            &Evaluated::default(),
            None,
        );
        let reg = study.registry;
        let (ww, m) = (reg.index("w_w").unwrap(), reg.index("m").unwrap());
        // The base point carries the derived mass.
        let mut x = study.base.values.clone();
        x[m] = 2.0 + 4.0 * 0.06925 * x[ww] / 0.00762;
        let p = model.outputs().iter().position(|o| o.key == "p").unwrap();
        let d = |k: usize| {
            let mut g = vec![0.0; model.outputs().len()];
            model.derivative(&x, k, &mut g).unwrap().unwrap();
            g[p]
        };
        let partial = d(ww);
        let total = partial + d(m) * 4.0 * 0.06925 / 0.00762;
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        let t = ranking(&res, "total_derivative", "w_w").unwrap().value;
        assert!(rel(t, total) < 1e-8, "{t} vs {total}");
        assert!(rel(total, partial) > 1e-3, "the coupling must matter here");
        let pd = ranking(&res, "partial_derivative", "w_w").unwrap().value;
        assert!(rel(pd, partial) < 1e-12, "{pd} vs {partial}");
        // One meaning per name: the rankings' contribution uses the [vary] spread.
        assert!(ranking(&res, "uncertainty_contribution", "w_w").is_none());
        assert!(ranking(&res, "local_derivative", "w_w").is_none());
        let sd = match study.inputs[0].dist {
            Distribution::Uniform { low, high } => (high - low) / 12f64.sqrt(),
            ref other => panic!("w_w is uniform in small.toml, got {other:?}"),
        };
        let c = ranking(&res, "spread_contribution", "w_w").unwrap().value;
        assert!(rel(c, total.abs() * sd) < 1e-8, "{c}");
        // Elasticity from the total derivative at the base point.
        let mut f = vec![0.0; model.outputs().len()];
        model.evaluate(&x, &mut f).unwrap();
        let e = ranking(&res, "elasticity", "w_w").unwrap().value;
        assert!(rel(e, x[ww] / f[p] * total) < 1e-8, "{e}");
        let shares: f64 = res
            .rankings
            .iter()
            .filter(|r| r.output == "p" && r.measure == "spread_fosm_share")
            .map(|r| r.value)
            .sum();
        assert!((shares - 1.0).abs() < 1e-12);
    }

    /// Convergence rows of output `p` with two ST estimates (0.5 and 0.1) whose largest
    /// half-width is `ratio · 0.5` at each nested size.
    fn nested(sizes_and_ratios: &[(u64, f64)]) -> Vec<Convergence> {
        let mut rows = Vec::new();
        for &(n, ratio) in sizes_and_ratios {
            for (parameter, est, hw) in [("a", 0.5, ratio * 0.5), ("b", 0.1, ratio * 0.25)] {
                rows.push(Convergence {
                    output: "p".into(),
                    parameter: parameter.into(),
                    index: "ST".into(),
                    n_base: n,
                    estimate: est,
                    ci_low: est - hw,
                    ci_high: est + hw,
                    converged: ratio < CONVERGENCE_THRESHOLD,
                });
            }
        }
        rows
    }

    #[test]
    fn verdicts_apply_the_rule_and_extrapolate_the_trend() {
        let mut study = small();
        study.analyses.sobol = Some(crate::study::SobolSpec {
            bootstrap: 0,
            confidence: 0.95,
        });
        // small.toml: saltelli, n = 256 base rows, 8 replicates.
        let mut res = GlobalResults {
            convergence: nested(&[(64, 0.8), (128, 0.4), (256, 0.2)]),
            ..GlobalResults::default()
        };
        let v = &verdicts(&study, &["p"], &res)[0];
        assert_eq!(v.status, VerdictStatus::NotConverged);
        assert_eq!((v.n, v.unit, v.measure.as_str()), (256, "base rows", "ST"));
        assert!((v.ratio - 0.2).abs() < 1e-12 && v.limiting_parameter == "a");
        // Half-width ∝ 1/n: 0.2 → 0.08 (the rule with a 20 % margin) needs 2.5 × 256 = 640
        // base rows, rounded up to 8 replicates of a power of two: 1024.
        assert_eq!(v.suggested_n, Some(1024), "{}", v.note);
        assert!(v.note.contains("n^-1.00"), "{}", v.note);

        res.convergence = nested(&[(64, 0.3), (128, 0.08), (256, 0.05)]);
        let v = &verdicts(&study, &["p"], &res)[0];
        assert_eq!(v.status, VerdictStatus::Converged);
        assert_eq!(v.suggested_n, Some(128), "{}", v.note);

        // No trend (the half-width does not shrink): the 1/√n rate is assumed, and said.
        res.convergence = nested(&[(64, 0.3), (128, 0.3), (256, 0.3)]);
        let v = &verdicts(&study, &["p"], &res)[0];
        assert_eq!(v.status, VerdictStatus::NotConverged);
        assert!(v.note.contains("no clear trend"), "{}", v.note);
        assert_eq!(v.suggested_n, Some(4096)); // 256 · (0.3/0.08)² = 3600 → 8 · 512

        // A grid or local study has nothing to converge, and says so.
        study.design = DesignSpec::Local;
        let v = &verdicts(&study, &["p"], &GlobalResults::default())[0];
        assert_eq!(v.status, VerdictStatus::NotAssessed);
        assert!(v.note.contains("no sampling error"), "{}", v.note);
    }
}
