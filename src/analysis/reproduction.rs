//! Side-by-side reproduction of Hopkins & Zhu's Tables III–IV (∂p/∂x at the reference point).
//!
//! Two readings of the paper's model are compared with the 22 printed values:
//!
//! - **literal**: Eqs. 1–15 as printed (`PaperOptions::literal()`, all force weights 1);
//! - **best supported**: the interpretation `docs/paper-notes.md` derives from
//!   the paper's own tables (`PaperOptions::best_supported()`: normal and grouser forces
//!   projected onto x by sin θ_max, slip factor s in Eq. 11, no grouser cohesion term), with
//!   three force weights (normal, shear, grouser) **calibrated** on a few table entries.
//!
//! ## Calibration
//! p is linear in the weights, so ∂p/∂x = w_n·D_n(x) + w_s·D_s(x) + w_g·D_g(x), where D_t is
//! the exact (AD) derivative of p with only term t switched on (weight 1, the others 0).
//! The weights minimise Σ ((model − paper)/paper)² over the calibration entries: a linear
//! least-squares problem, solved by Householder QR (`global::stats::least_squares`). The
//! entries not used for calibration are *predictions* and are what the reproduction is
//! judged on.
//!
//! The weights multiply the model's own propagation factor T²/(2m) (Eq. 1 from rest); docs/paper-notes.md
//! quotes them in units of T²/m, so its values (about 1.07, 0.15, 1.41) are half of ours.
//!
//! ### The default calibration set
//! `DEFAULT_CALIBRATION` = m, h_g, q, k_x, φ, w_r, ρ. It separates the three terms: h_g and q
//! reach p only through the grouser force, k_x only through the shear, w_r only through the
//! normal and shear forces, φ through shear and grouser, m and ρ through all three. It was
//! chosen by searching every 7-entry subset of the 19 nonzero entries (`CalibrationSearch`,
//! recomputed by every `reproduce` call): leaving out the entries docs/paper-notes.md lists as
//! resisting (θ_en, θ_ex, c) and never taking both entries of an identity-linked pair
//! (a1/a2, n0/n1, K_p/K_c, whose relative rows are identical), no admissible set lands more
//! than 9 of its 12 predicted entries within 5 %, and the default set is among the large
//! majority that reach 9. Without that restriction a set can report "11 of 12" by moving
//! θ_en and c into the calibration set: counting predicted hits is gameable, counting the
//! whole table is not (16 of 19 nonzero entries within 5 % either way, and no 7-entry set of
//! any kind does better; a test checks this).
//!
//! ## Measured at the default set
//! Weights 2.14, 0.294, 2.82 (docs/paper-notes.md's 1.07, 0.15, 1.41 in units of T²/m); 9 of the 12
//! predicted nonzero entries within 5 %, θ_en (0.817×) and c (1.13×) within 2×, θ_ex with
//! the wrong sign (−1.30×); signs agree for 21 of 22 entries (literal: 18); Spearman ρ of
//! the signed values 0.880 (literal: 0.614), of |values| 0.995 (literal: 0.938). The literal
//! reading's magnitudes are off by a median 14× (0.46× for k_x to 104× for c).
//!
//! ## Finite-difference accuracy
//! Each reading is run through `local_analysis` (AD, central differences with step
//! ε^(1/3)·|x|, and the paper's Eq. 17 loop), and the actual error of each procedure against
//! the exact derivative is reported per parameter.
//!
//! Pure: no I/O, no printing. The reports are returned as strings.

use crate::analysis::global::rank::spearman;
use crate::analysis::global::stats::least_squares;
use crate::analysis::local::{Eq17, Eq17Loop, LocalOptions, LocalResult, local_analysis};
use crate::model::paper::{PaperModel, PaperOptions, REFERENCE, Weights, out};
use crate::model::{Invalid, Model, Smoothness};
use crate::params::paper::{REGISTRY, SPECS, idx};
use faer::Mat;
use std::fmt::Write as _;

/// Tables III and IV as printed: (key, value, standard deviation), in registry order.
pub const PAPER_TABLE: [(&str, f64, f64); 22] = [
    ("w_w", 1.08e-1, 4.05e-11),
    ("h_g", 1.02e-1, 6.09e-16),
    ("w_r", 1.85e-3, 2.80e-12),
    ("n_g", 0.0, 0.0),
    ("m", -3.82e-4, 2.15e-17),
    ("theta_en", 1.80e-2, 5.33e-16),
    ("k_x", 2.71e-3, 6.87e-12),
    ("a1", 2.61e-3, 5.61e-12),
    ("phi", 1.58e-3, 1.15e-11),
    ("theta_ex", 3.64e-4, 4.71e-12),
    ("s", 2.62e-4, 6.76e-17),
    ("a2", 2.61e-4, 6.31e-17),
    ("g", 8.86e-5, 6.38e-13),
    ("q", 6.27e-6, 4.13e-18),
    ("c", 1.58e-6, 2.58e-19),
    ("rho", 5.27e-7, 2.99e-14),
    ("K_p", 5.12e-7, 2.94e-14),
    ("K_c", 8.30e-10, 6.79e-21),
    ("beta", 0.0, 0.0),
    ("k_y", 0.0, 0.0),
    ("n0", -3.79e-4, 1.63e-17),
    ("n1", -3.79e-5, 8.24e-18),
];

/// Registry positions in the order Tables III–IV print them (rover parameters, then
/// environment parameters; the paper lists n1 before n0).
pub const PRINTED_ORDER: [usize; 22] = [
    idx::W_W,
    idx::H_G,
    idx::W_R,
    idx::N_G,
    idx::M,
    idx::THETA_EN,
    idx::K_X,
    idx::A1,
    idx::PHI,
    idx::THETA_EX,
    idx::S,
    idx::A2,
    idx::G,
    idx::Q,
    idx::C,
    idx::RHO,
    idx::K_P,
    idx::K_C,
    idx::BETA,
    idx::K_Y,
    idx::N1,
    idx::N0,
];

/// The default calibration set (see the module docs for why).
pub const DEFAULT_CALIBRATION: [&str; 7] = ["m", "h_g", "q", "k_x", "phi", "w_r", "rho"];

/// Entries docs/paper-notes.md lists as resisting the best-supported interpretation: θ_ex keeps the
/// wrong sign, θ_en and c land only within 2×.
pub const NOTES_RESISTING: [&str; 3] = ["theta_en", "theta_ex", "c"];

/// Entries docs/paper-notes.md says keep the wrong sign under the best-supported interpretation.
pub const NOTES_WRONG_SIGN: [&str; 1] = ["theta_ex"];

/// Pairs whose derivatives are tied by an exact identity (dp/da2 = s·dp/da1,
/// dp/dn1 = |s|·dp/dn0, dp/dK_c ∝ dp/dK_p): their relative calibration rows are identical.
pub const LINKED_PAIRS: [(&str, &str); 3] = [("a1", "a2"), ("n0", "n1"), ("K_p", "K_c")];

/// "Within 5 %": |model/paper − 1| ≤ this.
pub const TOLERANCE: f64 = 0.05;

/// Whether an entry calibrated the weights or is predicted by them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Calibrated,
    Predicted,
}

/// One reading's estimates of ∂p/∂x for one parameter, with the actual errors of the
/// numerical procedures against the exact (AD) derivative.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Exact derivative (forward-mode AD).
    pub ad: f64,
    /// The paper's Eq. 17 loop (mean, sd, final step, stencil).
    pub eq17: Option<Eq17>,
    /// Plain central (or one-sided at a boundary) difference with step ε^(1/3)·|x|.
    pub fd: f64,
    /// |Eq. 17 mean − AD| / |AD| (None where AD = 0 or Eq. 17 did not run).
    pub eq17_rel_err: Option<f64>,
    /// |Eq. 17 mean − AD| (None where Eq. 17 did not run).
    pub eq17_abs_err: Option<f64>,
    /// |FD − AD| / |AD| (None where AD = 0).
    pub fd_rel_err: Option<f64>,
    /// |FD − AD|.
    pub fd_abs_err: f64,
    /// AD / paper (None where the paper prints 0).
    pub ratio: Option<f64>,
    /// Sign of AD equals the paper's sign (0 agrees only with 0).
    pub sign_agrees: bool,
}

/// One row of Tables III–IV, side by side.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Registry position.
    pub param: usize,
    pub key: &'static str,
    pub symbol: &'static str,
    pub paper: f64,
    pub paper_sd: f64,
    pub literal: Estimate,
    pub best: Estimate,
    /// Unit-weight term derivatives (D_n, D_s, D_g) under the best-supported options.
    pub terms: [f64; 3],
    pub role: Role,
    /// How p depends on this parameter at the reference (n_g: a step function).
    pub smoothness: Smoothness,
}

impl Entry {
    /// A nonzero paper value that was not used for calibration.
    pub fn is_predicted_nonzero(&self) -> bool {
        self.role == Role::Predicted && self.paper != 0.0
    }
}

/// Rank and count statistics of one reading against the paper's 22 values.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadingSummary {
    /// Spearman ρ of the signed values.
    pub spearman: f64,
    /// Spearman ρ of |values|.
    pub spearman_abs: f64,
    /// Entries (of 22) whose sign agrees with the paper's (0 agrees with 0).
    pub signs_agree: usize,
    /// Predicted nonzero entries within 5 % of the paper's value.
    pub predicted_within_5pct: usize,
    /// Predicted nonzero entries with the paper's sign and within a factor 2.
    pub predicted_within_2x: usize,
    /// All 19 nonzero entries within 5 % (calibrated or not).
    pub all_within_5pct: usize,
    /// Largest relative error of Eq. 17 against AD (over entries with AD ≠ 0).
    pub eq17_max_rel_err: f64,
    /// Largest relative error of plain central differences against AD.
    pub fd_max_rel_err: f64,
    /// Largest relative error of the Eq. 17 loop as printed (`Eq17Loop::Printed`).
    pub eq17_printed_max_rel_err: f64,
    /// p at the reference point, m.
    pub p: f64,
    /// The slip at which p(s) peaks on s ∈ [0, 0.95] (Fig. 7 shows a peak near 0.175).
    pub fig7_peak_s: f64,
}

/// The exhaustive search over calibration sets of the chosen size.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSearch {
    /// Size of each calibration set (the size of the set asked for).
    pub size: usize,
    /// Subsets of the nonzero entries of that size.
    pub subsets: usize,
    /// Subsets free of `NOTES_RESISTING` entries and of both entries of a `LINKED_PAIRS` pair.
    pub admissible: usize,
    /// Admissible subsets that give a full-rank fit with positive weights.
    pub fitted: usize,
    /// The most predicted entries within 5 % any fitted admissible subset achieves.
    pub best_predicted_within_5pct: usize,
    /// How many fitted admissible subsets reach that maximum.
    pub reaching_best: usize,
    /// Range (min, max) of each weight (normal, shear, grouser) over those subsets.
    pub weight_ranges: [(f64, f64); 3],
    /// The most predicted entries within 5 % over *all* subsets (resisting entries allowed).
    pub unrestricted_best: usize,
    /// One subset reaching `unrestricted_best` (registry positions).
    pub unrestricted_example: Vec<usize>,
    /// All nonzero entries within 5 % under that subset's weights.
    pub unrestricted_example_all_within_5pct: usize,
    /// The most nonzero entries (calibrated or predicted) within 5 % over all subsets.
    pub best_all_within_5pct: usize,
}

/// Tables III–IV reproduced by both readings.
#[derive(Debug, Clone, PartialEq)]
pub struct Reproduction {
    /// Rows in registry order (`PRINTED_ORDER` gives the paper's order).
    pub entries: Vec<Entry>,
    pub literal_options: PaperOptions,
    /// Best-supported options with the calibrated weights.
    pub best_options: PaperOptions,
    pub literal_description: String,
    pub best_description: String,
    /// Calibrated weights (normal, shear, grouser), in units of the model's T²/(2m).
    pub weights: Weights,
    /// Registry positions of the calibration entries, in the order given.
    pub calibrated_on: Vec<usize>,
    /// Root-mean-square relative residual over the calibration entries.
    pub calibration_rms: f64,
    /// Condition number of the calibration design (rows D_t(x)/paper(x)).
    pub calibration_condition: f64,
    pub literal: ReadingSummary,
    pub best: ReadingSummary,
    pub search: CalibrationSearch,
}

/// Why a calibration set cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReproductionError {
    #[error("unknown parameter `{key}` in the calibration set{hint}")]
    UnknownKey { key: String, hint: String },
    #[error(
        "`{key}` is 0 in the paper's table: a relative residual is undefined, leave it out of the calibration set"
    )]
    ZeroInPaper { key: &'static str },
    #[error("`{key}` appears twice in the calibration set")]
    Duplicate { key: &'static str },
    #[error("three weights need at least 3 calibration entries, got {got}")]
    TooFew { got: usize },
    #[error("the calibration set cannot separate the three force terms: {0}")]
    Fit(String),
    #[error(transparent)]
    Model(#[from] Invalid),
}

/// Unit-weight term derivatives D_t(x) = ∂p/∂x with only term t on (normal, shear, grouser),
/// under the best-supported options, at `REFERENCE`; indexed `[t][param]`.
pub fn term_derivatives() -> Result<[[f64; 22]; 3], Invalid> {
    let mut d = [[0.0; 22]; 3];
    let unit = [
        Weights {
            normal: 1.0,
            shear: 0.0,
            grouser: 0.0,
        },
        Weights {
            normal: 0.0,
            shear: 1.0,
            grouser: 0.0,
        },
        Weights {
            normal: 0.0,
            shear: 0.0,
            grouser: 1.0,
        },
    ];
    for (t, w) in unit.into_iter().enumerate() {
        let model = PaperModel::new(PaperOptions {
            weights: w,
            ..PaperOptions::best_supported()
        });
        let mut o = vec![0.0; model.outputs().len()];
        for (k, dk) in d[t].iter_mut().enumerate() {
            model
                .derivative(&REFERENCE, k, &mut o)
                .expect("the paper model has an AD path")?;
            *dk = o[out::P];
        }
    }
    Ok(d)
}

/// The `paper-calibrated` preset: the best-supported reading with the three force weights
/// fitted on `DEFAULT_CALIBRATION`, one wheel, T = 1 s — the reading that reproduces the
/// paper's Tables III–IV (`docs/paper-reproduction.md`, whose "best supported" column is
/// exactly this model). The weights are computed here (AD derivatives and a 7 × 3 least
/// squares, once per process), never typed in. They absorb the wheel count and the time
/// factor, which the paper does not state, so the preset keeps `wheels = 1`.
pub fn paper_calibrated() -> PaperOptions {
    static WEIGHTS: std::sync::OnceLock<Weights> = std::sync::OnceLock::new();
    let weights = *WEIGHTS.get_or_init(|| {
        let d = term_derivatives().expect("the paper's reference point is in the model's domain");
        let cal: Vec<usize> = DEFAULT_CALIBRATION.iter().map(|k| position(k)).collect();
        fit_weights(&d, &cal).expect("the default calibration set separates the three terms")
    });
    PaperOptions {
        weights,
        ..PaperOptions::best_supported()
    }
}

fn combine(w: &Weights, d: &[[f64; 22]; 3], k: usize) -> f64 {
    w.normal * d[0][k] + w.shear * d[1][k] + w.grouser * d[2][k]
}

/// The calibration design matrix: rows D_t(x)/paper(x).
fn design(d: &[[f64; 22]; 3], cal: &[usize]) -> Mat<f64> {
    Mat::from_fn(cal.len(), 3, |i, t| d[t][cal[i]] / PAPER_TABLE[cal[i]].1)
}

/// Least-squares weights on relative residuals over the calibration entries `cal`
/// (registry positions, nonzero paper values).
pub fn fit_weights(d: &[[f64; 22]; 3], cal: &[usize]) -> Result<Weights, ReproductionError> {
    if cal.len() < 3 {
        return Err(ReproductionError::TooFew { got: cal.len() });
    }
    let a = design(d, cal);
    let b = Mat::from_fn(cal.len(), 1, |_, _| 1.0);
    let ls = least_squares(a.as_ref(), b.as_ref(), false)
        .map_err(|e| ReproductionError::Fit(e.to_string()))?;
    let c = &ls.coefficients;
    Ok(Weights {
        normal: c[(0, 0)],
        shear: c[(1, 0)],
        grouser: c[(2, 0)],
    })
}

fn within(ratio: f64) -> bool {
    (ratio - 1.0).abs() <= TOLERANCE
}

fn within_2x(ratio: f64) -> bool {
    (0.5..=2.0).contains(&ratio)
}

/// Counts (predicted within 5 %, all nonzero within 5 %) for weights fitted on `cal`.
fn score(d: &[[f64; 22]; 3], w: &Weights, cal: &[usize]) -> (usize, usize) {
    let (mut pred, mut all) = (0, 0);
    for (k, &(_, v, _)) in PAPER_TABLE.iter().enumerate() {
        if v == 0.0 {
            continue;
        }
        if within(combine(w, d, k) / v) {
            all += 1;
            if !cal.contains(&k) {
                pred += 1;
            }
        }
    }
    (pred, all)
}

/// Call `f` with every `k`-subset of `items` (lexicographic order).
fn for_each_subset(items: &[usize], k: usize, f: &mut impl FnMut(&[usize])) {
    fn rec(items: &[usize], k: usize, cur: &mut Vec<usize>, f: &mut impl FnMut(&[usize])) {
        if cur.len() == k {
            f(cur);
            return;
        }
        let need = k - cur.len();
        for i in 0..(items.len() + 1).saturating_sub(need) {
            cur.push(items[i]);
            rec(&items[i + 1..], k, cur, f);
            cur.pop();
        }
    }
    if k <= items.len() {
        rec(items, k, &mut Vec::with_capacity(k), f);
    }
}

fn position(key: &str) -> usize {
    REGISTRY.index(key).expect("a registry key")
}

/// Search every calibration set of `size` nonzero entries (see `CalibrationSearch`).
pub fn search_calibrations(d: &[[f64; 22]; 3], size: usize) -> CalibrationSearch {
    let nonzero: Vec<usize> = (0..22).filter(|&k| PAPER_TABLE[k].1 != 0.0).collect();
    let resisting: Vec<usize> = NOTES_RESISTING.iter().map(|k| position(k)).collect();
    let pairs: Vec<(usize, usize)> = LINKED_PAIRS
        .iter()
        .map(|(a, b)| (position(a), position(b)))
        .collect();
    let mut s = CalibrationSearch {
        size,
        subsets: 0,
        admissible: 0,
        fitted: 0,
        best_predicted_within_5pct: 0,
        reaching_best: 0,
        weight_ranges: [(f64::INFINITY, f64::NEG_INFINITY); 3],
        unrestricted_best: 0,
        unrestricted_example: Vec::new(),
        unrestricted_example_all_within_5pct: 0,
        best_all_within_5pct: 0,
    };
    let mut hits: Vec<(usize, [f64; 3])> = Vec::new();
    for_each_subset(&nonzero, size, &mut |cal| {
        s.subsets += 1;
        let admissible = !cal.iter().any(|k| resisting.contains(k))
            && !pairs
                .iter()
                .any(|(a, b)| cal.contains(a) && cal.contains(b));
        if admissible {
            s.admissible += 1;
        }
        let Ok(w) = fit_weights(d, cal) else { return };
        let ws = [w.normal, w.shear, w.grouser];
        if !ws.iter().all(|v| v.is_finite() && *v > 0.0) {
            return;
        }
        let (pred, all) = score(d, &w, cal);
        if pred > s.unrestricted_best || s.unrestricted_example.is_empty() {
            s.unrestricted_best = pred;
            s.unrestricted_example = cal.to_vec();
            s.unrestricted_example_all_within_5pct = all;
        }
        s.best_all_within_5pct = s.best_all_within_5pct.max(all);
        if admissible {
            s.fitted += 1;
            hits.push((pred, ws));
        }
    });
    s.best_predicted_within_5pct = hits.iter().map(|h| h.0).max().unwrap_or(0);
    for (pred, ws) in &hits {
        if *pred == s.best_predicted_within_5pct {
            s.reaching_best += 1;
            for (range, w) in s.weight_ranges.iter_mut().zip(ws.iter()) {
                range.0 = range.0.min(*w);
                range.1 = range.1.max(*w);
            }
        }
    }
    s
}

fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

fn estimate(r: &LocalResult, k: usize, paper: f64) -> Estimate {
    let row = r.row(k, out::P);
    let ad = row.ad.expect("the paper model has an AD path");
    let rel = |v: f64| (ad != 0.0).then(|| ((v - ad) / ad).abs());
    let eq17 = row.eq17.clone();
    Estimate {
        ad,
        eq17_rel_err: eq17.as_ref().and_then(|e| rel(e.mean)),
        eq17_abs_err: eq17.as_ref().map(|e| (e.mean - ad).abs()),
        eq17,
        fd: row.fd,
        fd_rel_err: rel(row.fd),
        fd_abs_err: (row.fd - ad).abs(),
        ratio: (paper != 0.0).then(|| ad / paper),
        sign_agrees: sign(ad) == sign(paper),
    }
}

/// The slip at which p(s) peaks on a grid s = 0, 0.005, …, 0.95 (other parameters at the
/// reference).
fn fig7_peak(model: &PaperModel) -> Result<f64, Invalid> {
    let mut x = REFERENCE.to_vec();
    let mut o = vec![0.0; model.outputs().len()];
    let (mut best_s, mut best_p) = (f64::NAN, f64::NEG_INFINITY);
    for i in 0..=190 {
        let s = i as f64 * 0.005;
        x[idx::S] = s;
        model.evaluate(&x, &mut o)?;
        if o[out::P] > best_p {
            best_p = o[out::P];
            best_s = s;
        }
    }
    Ok(best_s)
}

/// Largest relative error of the Eq. 17 means of `r` against AD (entries with AD ≠ 0).
fn eq17_worst(r: &LocalResult) -> f64 {
    (0..22)
        .filter_map(|k| {
            let row = r.row(k, out::P);
            let (ad, e) = (row.ad?, row.eq17.as_ref()?);
            (ad != 0.0).then(|| ((e.mean - ad) / ad).abs())
        })
        .fold(0.0, f64::max)
}

fn summarise(
    entries: &[Entry],
    pick: impl Fn(&Entry) -> &Estimate,
    p: f64,
    fig7_peak_s: f64,
    printed: &LocalResult,
) -> ReadingSummary {
    let paper: Vec<f64> = entries.iter().map(|e| e.paper).collect();
    let model: Vec<f64> = entries.iter().map(|e| pick(e).ad).collect();
    let abs = |v: &[f64]| v.iter().map(|x| x.abs()).collect::<Vec<_>>();
    let rho = spearman(&paper, &model).unwrap_or(f64::NAN);
    let rho_abs = spearman(&abs(&paper), &abs(&model)).unwrap_or(f64::NAN);
    let predicted: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.is_predicted_nonzero())
        .collect();
    let ratio = |e: &Entry| pick(e).ratio.unwrap_or(f64::NAN);
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0_f64, f64::max);
    ReadingSummary {
        spearman: rho,
        spearman_abs: rho_abs,
        signs_agree: entries.iter().filter(|e| pick(e).sign_agrees).count(),
        predicted_within_5pct: predicted.iter().filter(|e| within(ratio(e))).count(),
        predicted_within_2x: predicted.iter().filter(|e| within_2x(ratio(e))).count(),
        all_within_5pct: entries
            .iter()
            .filter(|e| e.paper != 0.0 && within(ratio(e)))
            .count(),
        eq17_max_rel_err: max(&mut entries.iter().filter_map(|e| pick(e).eq17_rel_err)),
        fd_max_rel_err: max(&mut entries.iter().filter_map(|e| pick(e).fd_rel_err)),
        eq17_printed_max_rel_err: eq17_worst(printed),
        p,
        fig7_peak_s,
    }
}

/// Reproduce Tables III–IV with the best-supported weights calibrated on `calibrate_on`
/// (parameter keys with nonzero paper values, at least 3). Panics on an unusable
/// calibration set; `try_reproduce` returns the reason instead.
pub fn reproduce(calibrate_on: &[&str]) -> Reproduction {
    try_reproduce(calibrate_on).unwrap_or_else(|e| panic!("paper reproduction: {e}"))
}

/// `reproduce`, with an unusable calibration set reported as an error.
pub fn try_reproduce(calibrate_on: &[&str]) -> Result<Reproduction, ReproductionError> {
    let mut cal = Vec::with_capacity(calibrate_on.len());
    for &key in calibrate_on {
        let k = REGISTRY
            .index(key)
            .ok_or_else(|| ReproductionError::UnknownKey {
                key: key.to_string(),
                hint: REGISTRY
                    .suggest(key)
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default(),
            })?;
        if PAPER_TABLE[k].1 == 0.0 {
            return Err(ReproductionError::ZeroInPaper { key: SPECS[k].key });
        }
        if cal.contains(&k) {
            return Err(ReproductionError::Duplicate { key: SPECS[k].key });
        }
        cal.push(k);
    }
    let d = term_derivatives()?;
    let weights = fit_weights(&d, &cal)?;
    let a = design(&d, &cal);
    let sv = a
        .as_ref()
        .singular_values()
        .map_err(|e| ReproductionError::Fit(format!("{e:?}")))?;
    let (smax, smin) = sv.iter().fold((0.0_f64, f64::INFINITY), |(hi, lo), &v| {
        (hi.max(v), lo.min(v))
    });
    let calibration_rms = (cal
        .iter()
        .map(|&k| (combine(&weights, &d, k) / PAPER_TABLE[k].1 - 1.0).powi(2))
        .sum::<f64>()
        / cal.len() as f64)
        .sqrt();

    let literal_options = PaperOptions::literal();
    let best_options = PaperOptions {
        weights,
        ..PaperOptions::best_supported()
    };
    let lit_model = PaperModel::new(literal_options.clone());
    let best_model = PaperModel::new(best_options.clone());
    let lopts = LocalOptions::default();
    let sigma = [None; 22];
    let lit = local_analysis(&lit_model, &REFERENCE, &sigma, &lopts)?;
    let best = local_analysis(&best_model, &REFERENCE, &sigma, &lopts)?;
    let printed = LocalOptions {
        eq17_loop: Eq17Loop::Printed,
        ..LocalOptions::default()
    };
    let lit_printed = local_analysis(&lit_model, &REFERENCE, &sigma, &printed)?;
    let best_printed = local_analysis(&best_model, &REFERENCE, &sigma, &printed)?;

    let entries: Vec<Entry> = (0..22)
        .map(|k| {
            let (key, paper, paper_sd) = PAPER_TABLE[k];
            debug_assert_eq!(key, SPECS[k].key);
            Entry {
                param: k,
                key: SPECS[k].key,
                symbol: SPECS[k].symbol,
                paper,
                paper_sd,
                literal: estimate(&lit, k, paper),
                best: estimate(&best, k, paper),
                terms: [d[0][k], d[1][k], d[2][k]],
                role: if cal.contains(&k) {
                    Role::Calibrated
                } else {
                    Role::Predicted
                },
                smoothness: best.row(k, out::P).smoothness.clone(),
            }
        })
        .collect();
    let literal = summarise(
        &entries,
        |e| &e.literal,
        lit.values[out::P],
        fig7_peak(&lit_model)?,
        &lit_printed,
    );
    let best_summary = summarise(
        &entries,
        |e| &e.best,
        best.values[out::P],
        fig7_peak(&best_model)?,
        &best_printed,
    );
    Ok(Reproduction {
        entries,
        literal_description: lit_model.describe_options(),
        best_description: best_model.describe_options(),
        literal_options,
        best_options,
        weights,
        calibration_rms,
        calibration_condition: smax / smin,
        search: search_calibrations(&d, cal.len()),
        calibrated_on: cal,
        literal,
        best: best_summary,
    })
}

// ---------------------------------------------------------------------------------------
// Rendering

/// Scientific notation with 3 significant digits and a two-digit signed exponent
/// (`1.08e-01`); exact zero prints as `0`.
fn sci(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return "n/a".into();
    }
    let s = format!("{x:.2e}");
    let (mant, exp) = s.split_once('e').expect("exponent");
    let e: i32 = exp.parse().expect("integer exponent");
    format!("{mant}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
}

/// A ratio to 3 significant digits.
fn ratio_str(r: Option<f64>) -> String {
    match r {
        None => "—".into(),
        Some(r) if !r.is_finite() => "n/a".into(),
        Some(r) => {
            let a = r.abs();
            if a == 0.0 {
                "0".into()
            } else if (0.001..1000.0).contains(&a) {
                let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
                format!("{r:.decimals$}")
            } else {
                sci(r)
            }
        }
    }
}

fn sign_mark(ok: bool) -> &'static str {
    if ok { "yes" } else { "**no**" }
}

fn role_str(e: &Entry) -> &'static str {
    match (e.role, e.paper == 0.0) {
        (Role::Calibrated, _) => "calibrated",
        (Role::Predicted, true) => "predicted (0)",
        (Role::Predicted, false) => "predicted",
    }
}

fn note(e: &Entry) -> String {
    match &e.smoothness {
        Smoothness::Smooth => String::new(),
        Smoothness::StepOnly(_) => "step function: 0 is not a sensitivity".into(),
        Smoothness::Kink(why) => format!("kink: {why}"),
    }
}

fn keys(r: &Reproduction, ks: &[usize]) -> String {
    ks.iter()
        .map(|&k| format!("{} (`{}`)", r.entries[k].symbol, r.entries[k].key))
        .collect::<Vec<_>>()
        .join(", ")
}

fn eq17_err(e: &Estimate) -> String {
    match (e.eq17_rel_err, e.eq17_abs_err) {
        (Some(r), _) => sci(r),
        (None, Some(a)) => format!("abs {}", sci(a)),
        (None, None) => "—".into(),
    }
}

fn fd_err(e: &Estimate) -> String {
    match e.fd_rel_err {
        Some(r) => sci(r),
        None => format!("abs {}", sci(e.fd_abs_err)),
    }
}

/// |literal/paper| over the nonzero entries: (param, value) of the extremes, the median, and
/// how many lie in [10, 100].
struct LiteralSpread {
    min: (usize, f64),
    max: (usize, f64),
    median: f64,
    between_10_and_100: usize,
}

impl LiteralSpread {
    fn of(r: &Reproduction) -> LiteralSpread {
        let mut v: Vec<(usize, f64)> = r
            .entries
            .iter()
            .filter_map(|e| e.literal.ratio.map(|q| (e.param, q.abs())))
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2].1
        } else {
            0.5 * (v[n / 2 - 1].1 + v[n / 2].1)
        };
        LiteralSpread {
            min: v[0],
            max: v[n - 1],
            median,
            between_10_and_100: v.iter().filter(|q| (10.0..=100.0).contains(&q.1)).count(),
        }
    }
}

/// Describe where p(s) peaks on the Fig. 7 grid.
fn peak_str(s: f64) -> String {
    if s <= 0.0 {
        "s = 0 (p falls from the start)".into()
    } else if s >= 0.95 {
        "the end of the grid (p still rising at s = 0.95)".into()
    } else {
        format!("s = {}", ratio_str(Some(s)))
    }
}

/// The report for `docs/paper-reproduction.md`.
pub fn render_markdown(r: &Reproduction) -> String {
    let mut s = String::new();
    let w = &r.weights;
    let lit = &r.literal;
    let best = &r.best;
    let predicted: Vec<usize> = r
        .entries
        .iter()
        .filter(|e| e.is_predicted_nonzero())
        .map(|e| e.param)
        .collect();
    let zeros: Vec<usize> = r
        .entries
        .iter()
        .filter(|e| e.paper == 0.0)
        .map(|e| e.param)
        .collect();

    let _ = writeln!(s, "# Reproducing Tables III–IV of Hopkins & Zhu\n");
    let _ = writeln!(
        s,
        "Generated by `grouser::analysis::reproduction` (`reproduce` + `render_markdown`): every \
         number below is computed, none is typed in except the paper's own values. The output \
         is p, the forward position after T = 1 s from rest, at the paper's reference point \
         (Tables I–II; cohesion c as the bare number 0.2, which docs/paper-notes.md shows the K_c/K_p ratio \
         requires; wheel width 0.00762 m as printed). Derivatives are exact (forward-mode AD) \
         unless a column says otherwise.\n"
    );
    let _ = writeln!(
        s,
        "Regenerate this file with `cargo run --release -- reproduce --write docs/paper-reproduction.md` \
         (the test `tests/golden.rs` fails when the committed copy is out of date).\n"
    );
    let _ = writeln!(s, "## The two readings\n");
    let _ = writeln!(
        s,
        "**Literal** (`PaperOptions::literal()`): Eqs. 1–15 as printed, \
         p = T²/(2m)·(F_n − F_τx + F_g). The normal and grouser forces enter x without \
         projection; Eq. 11 with slip factor (1 − s); Eq. 14 keeps the cohesion term \
         2·c·h_g·√K_p'; χ = ceil(...) (Eq. 15); one wheel; β_g = 0; all weights 1.\n\n\
         `{}`\n",
        r.literal_description
    );
    let _ = writeln!(
        s,
        "**Best supported** (`PaperOptions::best_supported()`, the interpretation docs/paper-notes.md \
         derives from the paper's own ratios): normal and grouser forces projected onto x by \
         sin θ_max (needed for the large ∂p/∂a1); slip factor s instead of (1 − s) in Eq. 11 \
         (gives the paper's sign of ∂p/∂s and Fig. 6's caption); no cohesion term in Eq. 14 \
         (with it ∂p/∂c is about 5.7× too large); bulldozing height h_b = h_g, β_g = 0; \
         longitudinal shear opposing motion; χ = ceil(...); one wheel. Three force weights are \
         calibrated (below), because the wheel count and the time factor are not recoverable. \
         With these weights this is the study preset `paper-calibrated` \
         (`analysis::reproduction::paper_calibrated`), the reading `studies/reference.toml` \
         runs; `best-supported` is the same equations with weights 1.\n\n\
         `{}`\n",
        r.best_description
    );

    let _ = writeln!(s, "## Calibration\n");
    let _ = writeln!(
        s,
        "p is linear in the weights: ∂p/∂x = w_n·D_n(x) + w_s·D_s(x) + w_g·D_g(x), with D_t the AD \
         derivative of p with only term t on. The weights minimise the squared *relative* \
         residuals (model − paper)/paper over the calibration entries (Householder QR).\n"
    );
    let _ = writeln!(
        s,
        "| weight | value (units of T²/(2m)) | same in units of T²/m (docs/paper-notes.md's) |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for (name, v) in [
        ("normal w_n", w.normal),
        ("shear w_s", w.shear),
        ("grouser w_g", w.grouser),
    ] {
        let _ = writeln!(s, "| {name} | {} | {} |", sci(v), sci(v / 2.0));
    }
    let _ = writeln!(
        s,
        "\n- Calibrated on {} entries: {}.",
        r.calibrated_on.len(),
        keys(r, &r.calibrated_on)
    );
    let _ = writeln!(
        s,
        "- RMS relative residual on them: {}; condition number of the calibration design \
         (rows D_t/paper): {}.",
        sci(r.calibration_rms),
        sci(r.calibration_condition)
    );
    let _ = writeln!(
        s,
        "- Predicted ({} nonzero entries): {}.",
        predicted.len(),
        keys(r, &predicted)
    );
    let _ = writeln!(
        s,
        "- Zero in the paper and in both readings (structural, not fitted): {}.",
        keys(r, &zeros)
    );
    let sr = &r.search;
    let _ = writeln!(
        s,
        "\n**Why this set.** The default set separates the terms: h_g and q reach p only \
         through the grouser force, k_x only through the shear, w_r only through normal and \
         shear, φ through shear and grouser, m and ρ through all three. Every {}-entry subset \
         of the 19 nonzero entries was fitted ({} subsets). Excluding the entries docs/paper-notes.md \
         lists as resisting (θ_en, θ_ex, c) and never taking both entries of an \
         identity-linked pair (a1/a2, n0/n1, K_p/K_c) leaves {} admissible subsets, {} of them \
         with a full-rank fit and positive weights. The best any of them does is {} of {} \
         predicted entries within 5 %, and {} subsets reach it, with weights in \
         [{}, {}] (normal), [{}, {}] (shear), [{}, {}] (grouser): the result does not hinge \
         on the choice. This set lands {} of {}.",
        sr.size,
        sr.subsets,
        sr.admissible,
        sr.fitted,
        sr.best_predicted_within_5pct,
        predicted.len(),
        sr.reaching_best,
        sci(sr.weight_ranges[0].0),
        sci(sr.weight_ranges[0].1),
        sci(sr.weight_ranges[1].0),
        sci(sr.weight_ranges[1].1),
        sci(sr.weight_ranges[2].0),
        sci(sr.weight_ranges[2].1),
        best.predicted_within_5pct,
        predicted.len()
    );
    let _ = writeln!(
        s,
        "Without the exclusion a subset can report {} predicted entries within 5 % (e.g. {}{}), \
         but the count of predicted hits is gameable: on the whole table that subset lands {} \
         of the 19 nonzero entries within 5 %, and no subset of any kind does better than {} \
         (this set: {}).\n",
        sr.unrestricted_best,
        keys(r, &sr.unrestricted_example),
        if sr
            .unrestricted_example
            .iter()
            .any(|&k| NOTES_RESISTING.contains(&r.entries[k].key))
        {
            ", which puts resisting entries into the calibration set"
        } else {
            ""
        },
        sr.unrestricted_example_all_within_5pct,
        sr.best_all_within_5pct,
        best.all_within_5pct
    );

    let _ = writeln!(s, "## Tables III–IV side by side\n");
    let _ = writeln!(
        s,
        "Paper's order (Table III: rover parameters; Table IV: environment parameters). \
         Ratios are model/paper; \"sign\" says whether the model has the paper's sign \
         (0 agrees only with 0).\n"
    );
    let _ = writeln!(
        s,
        "| ∂p/∂x | paper | paper sd | literal | literal/paper | sign | best | best/paper | sign | role | note |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, &k) in PRINTED_ORDER.iter().enumerate() {
        if i == 5 {
            let _ = writeln!(s, "| *Table IV* | | | | | | | | | | |");
        } else if i == 0 {
            let _ = writeln!(s, "| *Table III* | | | | | | | | | | |");
        }
        let e = &r.entries[k];
        let _ = writeln!(
            s,
            "| ∂p/∂{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            e.symbol,
            sci(e.paper),
            sci(e.paper_sd),
            sci(e.literal.ad),
            ratio_str(e.literal.ratio),
            sign_mark(e.literal.sign_agrees),
            sci(e.best.ad),
            ratio_str(e.best.ratio),
            sign_mark(e.best.sign_agrees),
            role_str(e),
            note(e)
        );
    }

    let _ = writeln!(s, "\n## Summary\n");
    let _ = writeln!(s, "| | literal | best supported |");
    let _ = writeln!(s, "|---|---|---|");
    let rows: [(&str, String, String); 9] = [
        (
            "Spearman ρ, signed values (22 entries)",
            ratio_str(Some(lit.spearman)),
            ratio_str(Some(best.spearman)),
        ),
        (
            "Spearman ρ, \\|values\\|",
            ratio_str(Some(lit.spearman_abs)),
            ratio_str(Some(best.spearman_abs)),
        ),
        (
            "sign agrees (of 22)",
            lit.signs_agree.to_string(),
            best.signs_agree.to_string(),
        ),
        (
            "predicted nonzero entries within 5 %",
            format!("{} of {}", lit.predicted_within_5pct, predicted.len()),
            format!("{} of {}", best.predicted_within_5pct, predicted.len()),
        ),
        (
            "predicted nonzero entries within 2× (right sign)",
            format!("{} of {}", lit.predicted_within_2x, predicted.len()),
            format!("{} of {}", best.predicted_within_2x, predicted.len()),
        ),
        (
            "all 19 nonzero entries within 5 %",
            lit.all_within_5pct.to_string(),
            best.all_within_5pct.to_string(),
        ),
        ("p at the reference, m", sci(lit.p), sci(best.p)),
        (
            "weights (normal, shear, grouser)",
            "1, 1, 1 (fixed)".into(),
            format!("{}, {}, {}", sci(w.normal), sci(w.shear), sci(w.grouser)),
        ),
        (
            "slip of the peak of p(s), s ∈ [0, 0.95] (Fig. 7: ≈ 0.175)",
            ratio_str(Some(lit.fig7_peak_s)),
            ratio_str(Some(best.fig7_peak_s)),
        ),
    ];
    for (name, a, b) in rows {
        let _ = writeln!(s, "| {name} | {a} | {b} |");
    }
    let spread = LiteralSpread::of(r);
    let _ = writeln!(
        s,
        "\nThe literal reading's |model/paper| over the 19 nonzero entries runs from {} \
         (∂p/∂{}) to {} (∂p/∂{}), median {}; {} of 19 lie between 10× and 100×. Its weights are \
         fixed, so all 19 are predictions; the \"predicted\" rows count only the entries the \
         best-supported reading did not calibrate on, for comparability.\n",
        ratio_str(Some(spread.min.1)),
        r.entries[spread.min.0].symbol,
        ratio_str(Some(spread.max.1)),
        r.entries[spread.max.0].symbol,
        ratio_str(Some(spread.median)),
        spread.between_10_and_100
    );

    let _ = writeln!(
        s,
        "## Eq. 17 and central differences versus the exact derivative\n"
    );
    let _ = writeln!(
        s,
        "Actual errors of each procedure against AD for the same function: the paper's Eq. 17 \
         loop (h₀ = 1e-6, 1000 iterations, first 10 discarded; mean and sd of the rest; see \
         `analysis::local` for how it is read and guarded) and a single central difference \
         with step ε^(1/3)·|x| (one-sided at a domain boundary, e.g. q = 0). Relative errors; \
         \"abs\" where the exact derivative is 0. Largest relative error of Eq. 17: {} \
         (literal), {} (best); of central differences: {} (literal), {} (best). The Eq. 17 \
         columns are the guarded loop (the default); the loop exactly as printed \
         (`analysis.local.eq17 = \"printed\"`) errs by at most {} (literal) and {} (best) \
         here. It goes wrong where p comes from cancellation: on the uncalibrated \
         best-supported reading its step collapses to about 1e-15·|x| and errors exceed 10 % \
         (test `eq17_guard_protects_against_step_collapse_under_cancellation`).\n",
        sci(lit.eq17_max_rel_err),
        sci(best.eq17_max_rel_err),
        sci(lit.fd_max_rel_err),
        sci(best.fd_max_rel_err),
        sci(lit.eq17_printed_max_rel_err),
        sci(best.eq17_printed_max_rel_err)
    );
    let _ = writeln!(
        s,
        "| ∂p/∂x | paper sd | literal Eq. 17 mean | sd | Eq. 17 err | FD err | best Eq. 17 mean | sd | Eq. 17 err | FD err |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for &k in &PRINTED_ORDER {
        let e = &r.entries[k];
        let m = |x: &Estimate| x.eq17.as_ref().map(|q| (q.mean, q.sd));
        let (lm, ls) =
            m(&e.literal).map_or(("—".into(), "—".into()), |(a, b)| (sci(a), sci(b)));
        let (bm, bs) = m(&e.best).map_or(("—".into(), "—".into()), |(a, b)| (sci(a), sci(b)));
        let _ = writeln!(
            s,
            "| ∂p/∂{} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            e.symbol,
            sci(e.paper_sd),
            lm,
            ls,
            eq17_err(&e.literal),
            fd_err(&e.literal),
            bm,
            bs,
            eq17_err(&e.best),
            fd_err(&e.best)
        );
    }

    let _ = writeln!(s, "\n## Where it cannot be reproduced\n");
    let wrong_sign: Vec<&Entry> = r.entries.iter().filter(|e| !e.best.sign_agrees).collect();
    let missed: Vec<&Entry> = r
        .entries
        .iter()
        .filter(|e| {
            e.is_predicted_nonzero()
                && e.best.sign_agrees
                && !within(e.best.ratio.unwrap_or(f64::NAN))
        })
        .collect();
    let calibrated_misses: Vec<&Entry> = r
        .entries
        .iter()
        .filter(|e| e.role == Role::Calibrated && !within(e.best.ratio.unwrap_or(f64::NAN)))
        .collect();
    let list = |v: &[&Entry]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.iter()
                .map(|e| {
                    format!(
                        "∂p/∂{} (best/paper = {})",
                        e.symbol,
                        ratio_str(e.best.ratio)
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let tex = &r.entries[idx::THETA_EX];
    let kx = &r.entries[idx::K_X];
    let [dn, ds, dg] = tex.terms;
    // The shear weight that would give the paper's ∂p/∂θ_ex with the other two weights
    // kept, and what it would do to ∂p/∂k_x (which only the shear term reaches).
    let ws_needed = (tex.paper - w.normal * dn - w.grouser * dg) / ds;
    let _ = writeln!(
        s,
        "- **Wrong sign under the best-supported reading** (measured): {}. docs/paper-notes.md lists \
         θ_ex as the entry that keeps the wrong sign. At the calibrated weights the normal \
         term's contribution to ∂p/∂θ_ex (w_n·D_n = {}) outweighs the shear term's \
         (w_s·D_s = {}; the grouser term contributes {}). The paper's {} would need \
         w_s = {} with the other weights kept, which would put ∂p/∂k_x (reached only through \
         the shear term) at {}× the paper's value: re-weighting cannot fix θ_ex without breaking \
         an entry that now fits.",
        list(&wrong_sign),
        sci(w.normal * dn),
        sci(w.shear * ds),
        sci(w.grouser * dg),
        sci(tex.paper),
        sci(ws_needed),
        ratio_str(Some(ws_needed * kx.terms[1] / kx.paper))
    );
    let _ = writeln!(
        s,
        "- **Right sign, outside 5 %** (predicted entries, measured): {}. docs/paper-notes.md: θ_en and c \
         land only within 2×.",
        list(&missed)
    );
    if !calibrated_misses.is_empty() {
        let _ = writeln!(
            s,
            "- **Calibration entries the three weights cannot fit to 5 %**: {}.",
            list(&calibrated_misses)
        );
    }
    let contact = REFERENCE[idx::THETA_EN].abs() + REFERENCE[idx::THETA_EX].abs();
    let _ = writeln!(
        s,
        "- **n_g**: p depends on n_g only through χ = ceil((|θ_en| + |θ_ex|)·n_g/2π) = {} at \
         the reference, a step function. Both readings, AD and finite differences give 0, as \
         the paper prints, but 0 is not a sensitivity: p jumps where χ changes (first at \
         n_g = 2π/(|θ_en| + |θ_ex|) = {} here, against the paper's 24).",
        (contact * REFERENCE[idx::N_G] / (2.0 * std::f64::consts::PI)).ceil(),
        ratio_str(Some(2.0 * std::f64::consts::PI / contact))
    );
    let _ = writeln!(
        s,
        "- **β and k_y**: 0 because the lateral shear (Eq. 12) has no x component; they agree \
         with the paper trivially and say nothing about the model's fidelity."
    );
    let _ = writeln!(
        s,
        "- **Absolute scale**: the literal reading's magnitudes are off by {}× (median; from \
         {}× for ∂p/∂{} to {}× for ∂p/∂{}), and it has the wrong sign for {} of 22 entries. \
         The wheel count and the time factor (T²/2 versus T²) are not recoverable from the \
         paper, and the calibrated weights ({}, {}, {}) are not clean numbers, so the \
         best-supported reading reproduces the paper's *pattern* given three fitted scales, \
         not its model.",
        ratio_str(Some(spread.median)),
        ratio_str(Some(spread.min.1)),
        r.entries[spread.min.0].symbol,
        ratio_str(Some(spread.max.1)),
        r.entries[spread.max.0].symbol,
        22 - lit.signs_agree,
        sci(w.normal),
        sci(w.shear),
        sci(w.grouser)
    );
    let _ = writeln!(
        s,
        "- **Fig. 7 is not reproduced**: the paper's p(s) peaks near s ≈ 0.175. On s ∈ [0, 0.95] \
         (step 0.005) p peaks at {} under the literal reading and at {} under the \
         best-supported one. Together with θ_ex this hints that the authors' code differs from \
         the printed equations in ways the paper does not record.",
        peak_str(lit.fig7_peak_s),
        peak_str(best.fig7_peak_s)
    );
    let sd_close: Vec<&Entry> = r
        .entries
        .iter()
        .filter(|e| e.paper_sd > 0.0)
        .filter(|e| {
            e.best
                .eq17
                .as_ref()
                .is_some_and(|q| q.sd > 0.0 && (q.sd / e.paper_sd).log10().abs() <= 1.0)
        })
        .collect();
    let _ = writeln!(
        s,
        "- **Standard deviations**: the paper's sds come from its Eq. 17 loop in its own code; \
         ours (table above) are of the same kind, not the same numbers. The best-supported \
         reading's Eq. 17 sd is within a factor 10 of the paper's for {} of the 19 nonzero \
         entries ({}); elsewhere they differ by orders of magnitude in either direction. All \
         are far below the differences between either reading and the paper.",
        sd_close.len(),
        sd_close
            .iter()
            .map(|e| format!("∂p/∂{}", e.symbol))
            .collect::<Vec<_>>()
            .join(", ")
    );
    s
}

/// A compact aligned table in the paper's order, for the terminal.
pub fn render_terminal(r: &Reproduction) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<10} {:>9} {:>9} | {:>9} {:>7} | {:>9} {:>7} {:>5}",
        "dp/dx", "paper", "paper sd", "literal", "ratio", "best", "ratio", "role"
    );
    let _ = writeln!(s, "{}", "-".repeat(78));
    for (i, &k) in PRINTED_ORDER.iter().enumerate() {
        if i == 5 {
            let _ = writeln!(s, "{}", "-".repeat(78));
        }
        let e = &r.entries[k];
        let flag = |est: &Estimate| if est.sign_agrees { ' ' } else { '!' };
        let role = match (e.role, matches!(e.smoothness, Smoothness::StepOnly(_))) {
            (Role::Calibrated, _) => "cal",
            (Role::Predicted, true) => "step",
            (Role::Predicted, false) => "pred",
        };
        let _ = writeln!(
            s,
            "{:<10} {:>9} {:>9} | {:>9} {:>6}{} | {:>9} {:>6}{} {:>5}",
            e.key,
            sci(e.paper),
            sci(e.paper_sd),
            sci(e.literal.ad),
            ratio_str(e.literal.ratio),
            flag(&e.literal),
            sci(e.best.ad),
            ratio_str(e.best.ratio),
            flag(&e.best),
            role
        );
    }
    let (l, b) = (&r.literal, &r.best);
    let n_pred = r
        .entries
        .iter()
        .filter(|e| e.is_predicted_nonzero())
        .count();
    let _ = writeln!(s, "{}", "-".repeat(78));
    let _ = writeln!(
        s,
        "weights (normal, shear, grouser) = {}, {}, {}; calibrated on {}",
        sci(r.weights.normal),
        sci(r.weights.shear),
        sci(r.weights.grouser),
        r.calibrated_on
            .iter()
            .map(|&k| r.entries[k].key)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "Spearman (signed / |.|): literal {} / {}, best {} / {}",
        ratio_str(Some(l.spearman)),
        ratio_str(Some(l.spearman_abs)),
        ratio_str(Some(b.spearman)),
        ratio_str(Some(b.spearman_abs))
    );
    let _ = writeln!(
        s,
        "signs agree: literal {}/22, best {}/22; best predicted within 5 %: {}/{}, within 2x: {}/{}",
        l.signs_agree,
        b.signs_agree,
        b.predicted_within_5pct,
        n_pred,
        b.predicted_within_2x,
        n_pred
    );
    let _ = writeln!(
        s,
        "('!' = sign differs from the paper; 'step' = step function, 0 is not a sensitivity)"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    fn default_run() -> &'static Reproduction {
        static R: OnceLock<Reproduction> = OnceLock::new();
        R.get_or_init(|| reproduce(&DEFAULT_CALIBRATION))
    }

    #[test]
    fn table_transcribed_in_registry_order() {
        for (k, (key, v, sd)) in PAPER_TABLE.iter().enumerate() {
            assert_eq!(*key, SPECS[k].key);
            assert!(sd.is_finite() && *sd >= 0.0);
            assert_eq!(*v == 0.0, ["n_g", "beta", "k_y"].contains(key), "{key}");
        }
        // The paper's values satisfy the identities of docs/paper-notes.md to 3 significant digits.
        let v = |k: usize| PAPER_TABLE[k].1;
        let s = REFERENCE[idx::S];
        assert!((v(idx::A2) / (s * v(idx::A1)) - 1.0).abs() < 5e-3);
        assert!((v(idx::N1) / (s * v(idx::N0)) - 1.0).abs() < 5e-3);
        let c_over =
            REFERENCE[idx::C] / (REFERENCE[idx::RHO] * REFERENCE[idx::G] * REFERENCE[idx::W_W]);
        assert!((v(idx::K_C) / v(idx::K_P) / c_over - 1.0).abs() < 5e-3);
        let mut order = PRINTED_ORDER.to_vec();
        order.sort_unstable();
        assert_eq!(order, (0..22).collect::<Vec<_>>());
    }

    #[test]
    fn paper_calibrated_preset_is_the_reports_best_reading() {
        let r = reproduce(&DEFAULT_CALIBRATION);
        let preset = paper_calibrated();
        assert_eq!(preset, r.best_options);
        assert_eq!(preset.wheels, 1);
        let m = PaperModel::new(preset);
        let mut o = vec![0.0; m.outputs().len()];
        m.evaluate(&REFERENCE, &mut o).unwrap();
        assert_eq!(o[out::P], r.best.p);
        // docs/paper-notes.md: dp/dm = -3.82e-4 implies p(T = 1 s) ≈ 8.7e-4 m.
        assert!((o[out::P] - 8.7e-4).abs() < 0.05e-4, "{}", o[out::P]);
    }

    #[test]
    fn best_supported_signs_and_rank_agree_with_the_paper() {
        let r = default_run();
        for e in &r.entries {
            if NOTES_WRONG_SIGN.contains(&e.key) {
                continue;
            }
            assert!(
                e.best.sign_agrees,
                "{}: best {} vs paper {}",
                e.key, e.best.ad, e.paper
            );
        }
        // Measured: 0.880 (docs/paper-notes.md: about 0.88); of |values|: 0.995.
        assert!(r.best.spearman >= 0.85, "Spearman {}", r.best.spearman);
    }

    #[test]
    fn literal_spearman_is_moderate() {
        // Measured: 0.614 (docs/paper-notes.md: about 0.6); of |values|: 0.938.
        let r = default_run();
        assert!(
            (0.3..=0.8).contains(&r.literal.spearman),
            "literal Spearman {}",
            r.literal.spearman
        );
    }

    #[test]
    fn calibration_is_sound() {
        let r = default_run();
        let w = [r.weights.normal, r.weights.shear, r.weights.grouser];
        assert!(w.iter().all(|v| v.is_finite() && *v > 0.0), "{w:?}");
        assert_eq!(r.calibrated_on.len(), DEFAULT_CALIBRATION.len());
        for e in &r.entries {
            let listed = r.calibrated_on.contains(&e.param);
            assert_eq!(listed, e.role == Role::Calibrated, "{}", e.key);
            if e.role == Role::Predicted {
                assert!(!DEFAULT_CALIBRATION.contains(&e.key), "{}", e.key);
            }
        }
        // p is linear in the weights: the calibrated model's AD derivative is the weighted
        // sum of the unit-term derivatives.
        for e in &r.entries {
            let [dn, ds, dg] = e.terms;
            let lin = r.weights.normal * dn + r.weights.shear * ds + r.weights.grouser * dg;
            assert!(
                (lin - e.best.ad).abs() <= 1e-12 * e.best.ad.abs().max(1e-300),
                "{}: {lin} vs {}",
                e.key,
                e.best.ad
            );
        }
    }

    #[test]
    fn default_set_reaches_the_search_maximum() {
        let r = default_run();
        assert_eq!(
            r.best.predicted_within_5pct,
            r.search.best_predicted_within_5pct
        );
        assert!(r.search.reaching_best > 0 && r.search.reaching_best <= r.search.fitted);
        // No subset of any kind lands more of the whole table within 5 %.
        assert_eq!(r.best.all_within_5pct, r.search.best_all_within_5pct);
    }

    #[test]
    fn zero_entries_and_step_function() {
        let r = default_run();
        for k in [idx::N_G, idx::BETA, idx::K_Y] {
            let e = &r.entries[k];
            assert_eq!(e.literal.ad, 0.0);
            assert_eq!(e.best.ad, 0.0);
            assert!(e.best.sign_agrees && e.literal.sign_agrees);
        }
        assert!(matches!(
            r.entries[idx::N_G].smoothness,
            Smoothness::StepOnly(_)
        ));
        assert!(matches!(r.entries[idx::M].smoothness, Smoothness::Smooth));
    }

    #[test]
    fn procedures_are_accurate() {
        let r = default_run();
        assert!(r.literal.eq17_max_rel_err < 1e-6 && r.best.eq17_max_rel_err < 1e-6);
        assert!(r.literal.fd_max_rel_err < 1e-6 && r.best.fd_max_rel_err < 1e-6);
    }

    #[test]
    fn bad_calibration_sets_are_refused() {
        assert!(matches!(
            try_reproduce(&["m", "h_g"]),
            Err(ReproductionError::TooFew { got: 2 })
        ));
        assert!(matches!(
            try_reproduce(&["m", "h_g", "n_g"]),
            Err(ReproductionError::ZeroInPaper { key: "n_g" })
        ));
        assert!(matches!(
            try_reproduce(&["m", "h_g", "m"]),
            Err(ReproductionError::Duplicate { key: "m" })
        ));
        match try_reproduce(&["m", "h_g", "thetaen"]) {
            Err(e @ ReproductionError::UnknownKey { .. }) => {
                assert!(e.to_string().contains("theta_en"), "{e}")
            }
            other => panic!("{other:?}"),
        }
        // h_g and q reach p only through the grouser term: rank deficient.
        assert!(matches!(
            try_reproduce(&["h_g", "q", "a1", "a2"]).map(|_| ()),
            Err(ReproductionError::Fit(_))
        ));
    }

    #[test]
    fn subsets_are_enumerated_once() {
        let mut n = 0;
        let mut seen = std::collections::HashSet::new();
        for_each_subset(&[1, 2, 3, 4, 5], 3, &mut |c| {
            n += 1;
            assert!(c.windows(2).all(|w| w[0] < w[1]));
            seen.insert(c.to_vec());
        });
        assert_eq!((n, seen.len()), (10, 10));
    }

    #[test]
    fn formatting() {
        assert_eq!(sci(1.08e-1), "1.08e-01");
        assert_eq!(sci(-3.82e-4), "-3.82e-04");
        assert_eq!(sci(0.0), "0");
        assert_eq!(sci(1234.5), "1.23e+03");
        assert_eq!(ratio_str(Some(1.00337)), "1.00");
        assert_eq!(ratio_str(Some(-1.2952)), "-1.30");
        assert_eq!(ratio_str(Some(0.08169)), "0.0817");
        let r = default_run();
        let md = render_markdown(r);
        for needle in [
            "## Calibration",
            "## Where it cannot be reproduced",
            "Fig. 7",
            "∂p/∂θ_ex",
        ] {
            assert!(md.contains(needle), "{needle}");
        }
        let t = render_terminal(r);
        for e in &r.entries {
            assert!(
                t.lines().any(|l| l.starts_with(&format!("{:<10} ", e.key))),
                "{}",
                e.key
            );
        }
    }
}
