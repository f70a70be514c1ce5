//! Input distributions for sensitivity studies: validation, exact inverse CDFs and analytic moments.
//!
//! Every [`Distribution`] is sampled by the inverse-transform method: a design
//! point `u` in the open unit interval is mapped through [`Distribution::quantile`]
//! (Devroye, *Non-Uniform Random Variate Generation*, 1986, section II.2.1).
//! Normal inverse CDFs use `statrs::function::erf::erfc_inv` (a port of the
//! Boost.Math `erfc_inv` rational approximations), with the symmetry
//! `Phi^-1(u) = -Phi^-1(1-u)` so that both tails keep full relative precision.

use statrs::function::beta::{beta_reg, ln_beta};
use statrs::function::erf::{erfc, erfc_inv};
use statrs::function::gamma::gamma;
use std::f64::consts::SQRT_2;
use std::sync::Arc;

/// Largest magnitude of an integer bound of [`Distribution::DiscreteUniform`]:
/// `2^53`, beyond which not every integer is an `f64`.
pub const MAX_EXACT_INTEGER: i64 = 1 << 53;

/// A univariate input distribution.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Point mass at `value`.
    Constant { value: f64 },
    /// Continuous uniform on `[low, high]`.
    Uniform { low: f64, high: f64 },
    /// Normal with mean `mean` and standard deviation `sd`.
    Normal { mean: f64, sd: f64 },
    /// Normal(`mean`, `sd`) conditioned on `[low, high]`; either bound may be infinite.
    TruncatedNormal {
        mean: f64,
        sd: f64,
        low: f64,
        high: f64,
    },
    /// Log-normal: `ln X ~ Normal(mu, sigma)`.
    LogNormal { mu: f64, sigma: f64 },
    /// Triangular on `[low, high]` with mode `mode`.
    Triangular { low: f64, mode: f64, high: f64 },
    /// Integers `low..=high`, each with probability `1/(high-low+1)`.
    DiscreteUniform { low: i64, high: i64 },
    /// Beta(`alpha`, `beta`) scaled to `[low, high]`.
    Beta {
        alpha: f64,
        beta: f64,
        low: f64,
        high: f64,
    },
    /// Log-uniform (reciprocal) on `[low, high]`, `0 < low < high`: `ln X` is uniform, so
    /// every decade is equally likely (Bekker moduli that span decades).
    LogUniform { low: f64, high: f64 },
    /// Weibull with shape `shape` (k) and scale `scale` (λ): `F(x) = 1 - exp(-(x/λ)^k)`.
    Weibull { shape: f64, scale: f64 },
    /// The empirical distribution of a data column (see [`Empirical`]).
    Empirical(Empirical),
}

/// The empirical distribution of measured values: its quantile function interpolates the
/// sorted values linearly between the Hazen plotting positions `p_i = (i - 1/2)/n` and is
/// constant beyond them, so it is continuous on `[min, max]`, and its mean and variance
/// are those of that piecewise-linear quantile function (exact integrals).
///
/// Reference: Hyndman & Fan, "Sample quantiles in statistical packages", Am. Stat. 50
/// (1996), definition 5.
#[derive(Clone, PartialEq)]
pub struct Empirical {
    /// The values, sorted ascending, all finite.
    pub sorted: Arc<[f64]>,
    /// Where they came from (`file:column`), for metadata and messages.
    pub source: String,
}

impl Empirical {
    /// Sort `values` (which must be finite: checked by `validate`).
    pub fn new(mut values: Vec<f64>, source: impl Into<String>) -> Empirical {
        values.sort_by(f64::total_cmp);
        Empirical {
            sorted: values.into(),
            source: source.into(),
        }
    }

    fn quantile(&self, u: f64) -> f64 {
        let x = &self.sorted;
        let n = x.len();
        let pos = u * n as f64 - 0.5; // fractional index of the Hazen position
        if pos <= 0.0 {
            return x[0];
        }
        let i = pos.floor() as usize;
        if i + 1 >= n {
            return x[n - 1];
        }
        let f = pos - i as f64;
        x[i] + f * (x[i + 1] - x[i])
    }

    /// `(E[X], E[X^2])` of the piecewise-linear quantile function.
    fn moments(&self) -> (f64, f64) {
        let x = &self.sorted;
        let n = x.len() as f64;
        let (first, last) = (x[0], x[x.len() - 1]);
        // Shifted by the first value for accuracy.
        let mut m1 = 0.5 / n * (last - first);
        let mut m2 = 0.5 / n * (last - first) * (last - first);
        for w in x.windows(2) {
            let (a, b) = (w[0] - first, w[1] - first);
            m1 += (a + b) / (2.0 * n);
            m2 += (a * a + a * b + b * b) / (3.0 * n);
        }
        (first + m1, m2 - m1 * m1)
    }
}

impl std::fmt::Debug for Empirical {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Not the values: they go into metadata, where a summary is what is wanted.
        write!(
            f,
            "Empirical {{ source: {:?}, n: {}, min: {}, max: {} }}",
            self.source,
            self.sorted.len(),
            self.sorted.first().copied().unwrap_or(f64::NAN),
            self.sorted.last().copied().unwrap_or(f64::NAN)
        )
    }
}

/// Why a [`Distribution`] is invalid; each message says what would fix it.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DistError {
    /// A parameter that must be finite is infinite or NaN.
    #[error("{param} must be finite, got {value}: give a finite number")]
    NotFinite { param: &'static str, value: f64 },
    /// A scale parameter is not strictly positive.
    #[error("{param} must be > 0, got {value}: give a positive {meaning}")]
    NotPositive {
        param: &'static str,
        value: f64,
        meaning: &'static str,
    },
    /// A truncation bound is NaN.
    #[error("{param} must not be NaN: give a number, or {infinity} for no bound")]
    BoundIsNan {
        param: &'static str,
        infinity: &'static str,
    },
    /// The interval `[low, high]` is empty or a single point.
    #[error(
        "low must be < high, got low = {low}, high = {high}: swap them if they are reversed, or use Constant for a fixed value"
    )]
    EmptyRange { low: f64, high: f64 },
    /// The triangular mode is outside `[low, high]`.
    #[error(
        "mode must lie in [low, high] = [{low}, {high}], got {mode}: move the mode inside the range or widen the range"
    )]
    ModeOutsideRange { low: f64, mode: f64, high: f64 },
    /// An empirical distribution with too few, non-finite or identical values.
    #[error("the data column {column} {problem}")]
    BadData { column: String, problem: String },
    /// A log-uniform lower bound that is not positive.
    #[error(
        "low must be > 0 for a log-uniform distribution, got {low}: give positive bounds (ln X is uniform)"
    )]
    LogOfNonPositive { low: f64 },
    /// An integer bound is too large to be represented exactly as `f64`.
    #[error(
        "{param} must be within +/-2^53 = +/-9007199254740992, got {value}: integers beyond that are not exact as f64, so rescale the parameter"
    )]
    IntegerTooLarge { param: &'static str, value: i64 },
}

fn finite(param: &'static str, value: f64) -> Result<(), DistError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DistError::NotFinite { param, value })
    }
}

fn positive(param: &'static str, value: f64, meaning: &'static str) -> Result<(), DistError> {
    finite(param, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(DistError::NotPositive {
            param,
            value,
            meaning,
        })
    }
}

fn ordered(low: f64, high: f64) -> Result<(), DistError> {
    if low < high {
        Ok(())
    } else {
        Err(DistError::EmptyRange { low, high })
    }
}

/// The uniform quantile of `u ∈ [0, 1]` on `[low, high]` (`Distribution::quantile` and
/// `quantile_each`, one expression for both).
#[inline(always)]
fn uniform_quantile(low: f64, high: f64, u: f64) -> f64 {
    (low + u * (high - low)).clamp(low, high)
}

impl Distribution {
    /// Checks the parameters; a valid distribution has finite moments of its
    /// own parameters and a non-degenerate support (use `Constant` for a point).
    ///
    /// Reference: the parameter domains of Johnson, Kotz & Balakrishnan,
    /// *Continuous Univariate Distributions* (2nd ed., 1994–95).
    pub fn validate(&self) -> Result<(), DistError> {
        match *self {
            Distribution::Constant { value } => finite("value", value),
            Distribution::Uniform { low, high } => {
                finite("low", low)?;
                finite("high", high)?;
                ordered(low, high)
            }
            Distribution::Normal { mean, sd } => {
                finite("mean", mean)?;
                positive("sd", sd, "standard deviation")
            }
            Distribution::TruncatedNormal {
                mean,
                sd,
                low,
                high,
            } => {
                finite("mean", mean)?;
                positive("sd", sd, "standard deviation")?;
                if low.is_nan() {
                    return Err(DistError::BoundIsNan {
                        param: "low",
                        infinity: "-inf",
                    });
                }
                if high.is_nan() {
                    return Err(DistError::BoundIsNan {
                        param: "high",
                        infinity: "+inf",
                    });
                }
                ordered(low, high)
            }
            Distribution::LogNormal { mu, sigma } => {
                finite("mu", mu)?;
                positive("sigma", sigma, "standard deviation of ln X")
            }
            Distribution::Triangular { low, mode, high } => {
                finite("low", low)?;
                finite("mode", mode)?;
                finite("high", high)?;
                ordered(low, high)?;
                if (low..=high).contains(&mode) {
                    Ok(())
                } else {
                    Err(DistError::ModeOutsideRange { low, mode, high })
                }
            }
            Distribution::DiscreteUniform { low, high } => {
                for (param, value) in [("low", low), ("high", high)] {
                    if !(-MAX_EXACT_INTEGER..=MAX_EXACT_INTEGER).contains(&value) {
                        return Err(DistError::IntegerTooLarge { param, value });
                    }
                }
                ordered(low as f64, high as f64)
            }
            Distribution::Beta {
                alpha,
                beta,
                low,
                high,
            } => {
                positive("alpha", alpha, "shape parameter")?;
                positive("beta", beta, "shape parameter")?;
                finite("low", low)?;
                finite("high", high)?;
                ordered(low, high)
            }
            Distribution::LogUniform { low, high } => {
                finite("low", low)?;
                finite("high", high)?;
                if low <= 0.0 {
                    return Err(DistError::LogOfNonPositive { low });
                }
                ordered(low, high)
            }
            Distribution::Weibull { shape, scale } => {
                positive("shape", shape, "shape parameter k")?;
                positive("scale", scale, "scale parameter λ")
            }
            Distribution::Empirical(ref e) => {
                let bad = |problem: String| DistError::BadData {
                    column: e.source.clone(),
                    problem,
                };
                if e.sorted.len() < 2 {
                    return Err(bad(format!(
                        "has {} value(s): give at least 2 measured values",
                        e.sorted.len()
                    )));
                }
                if let Some(v) = e.sorted.iter().find(|v| !v.is_finite()) {
                    return Err(bad(format!(
                        "holds {v}: every value must be finite (remove empty or invalid cells)"
                    )));
                }
                if e.sorted[0] == e.sorted[e.sorted.len() - 1] {
                    return Err(bad(format!(
                        "holds one value ({}) only: use dist = \"constant\"",
                        e.sorted[0]
                    )));
                }
                Ok(())
            }
        }
    }

    /// `quantile` of each `u` into its cell, the same values: the distribution's kind is
    /// matched once for all of them (a uniform input, the common case, in one loop).
    pub fn quantile_each<'a>(&self, cells: impl Iterator<Item = (f64, &'a mut f64)>) {
        match *self {
            Distribution::Uniform { low, high } => {
                for (u, x) in cells {
                    *x = if u.is_nan() {
                        f64::NAN
                    } else {
                        uniform_quantile(low, high, u.clamp(0.0, 1.0))
                    };
                }
            }
            _ => {
                for (u, x) in cells {
                    *x = self.quantile(u);
                }
            }
        }
    }

    /// Inverse CDF at `u`, exact up to floating-point rounding for every variant.
    ///
    /// Meant for `u` in the open interval `(0, 1)`; `u` is clamped into `[0, 1]`
    /// and `u = 0` / `u = 1` give the ends of [`support`](Self::support)
    /// (NaN gives NaN). The result always lies in the support. Results for a
    /// distribution that fails [`validate`](Self::validate) are unspecified.
    ///
    /// * Uniform, triangular: closed forms (Kotz & van Dorp, *Beyond Beta*, 2004, ch. 1).
    /// * Normal, log-normal: `mean + sd * Phi^-1(u)` with `Phi^-1(u) = -sqrt(2) erfc^-1(2u)`
    ///   (Boost.Math / statrs `erfc_inv`), using the symmetric form above 1/2.
    /// * Truncated normal: `Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))` on the standardized
    ///   bounds `a, b` (Devroye 1986, II.2.1); when `a >= 0` the survival function
    ///   `Q = 1 - Phi` is used instead, `Q^-1(Q(a) - u (Q(a) - Q(b)))`, mirrored for
    ///   `b <= 0`; when `Q(a)` underflows (`a` beyond ~37 sd) the equation is solved
    ///   by Newton's method on `ln Q` written with the Mills ratio (Abramowitz &
    ///   Stegun 26.2.14), which never underflows.
    /// * Discrete uniform: `low + floor(u k)`, `k = high - low + 1`, clamped to `[low, high]`.
    /// * Beta: `low + (high - low) I^-1_u(alpha, beta)`: safeguarded Newton on
    ///   `I_x(alpha, beta) - u` (statrs' `beta_reg`) from the tail form, in the lower half
    ///   (the upper by `I_x(a, b) = 1 - I_{1-x}(b, a)`).
    /// * Log-uniform: `low (high/low)^u`. Weibull: `λ (-ln(1-u))^(1/k)` (with `ln_1p`).
    /// * Empirical: linear interpolation between Hazen plotting positions ([`Empirical`]).
    pub fn quantile(&self, u: f64) -> f64 {
        if u.is_nan() {
            return f64::NAN;
        }
        let u = u.clamp(0.0, 1.0);
        match *self {
            Distribution::Constant { value } => value,
            Distribution::Uniform { low, high } => uniform_quantile(low, high, u),
            Distribution::Normal { mean, sd } => mean + sd * std_normal_inv_cdf(u),
            Distribution::TruncatedNormal {
                mean,
                sd,
                low,
                high,
            } => {
                let a = (low - mean) / sd;
                let b = (high - mean) / sd;
                let z = truncated_std_quantile(a, b, u);
                (mean + sd * z).clamp(low, high)
            }
            Distribution::LogNormal { mu, sigma } => (mu + sigma * std_normal_inv_cdf(u)).exp(),
            Distribution::Triangular { low, mode, high } => {
                let width = high - low;
                let f_mode = (mode - low) / width;
                let x = if u <= f_mode {
                    low + (u * width * (mode - low)).sqrt()
                } else {
                    high - ((1.0 - u) * width * (high - mode)).sqrt()
                };
                x.clamp(low, high)
            }
            Distribution::DiscreteUniform { low, high } => {
                let k = (high - low + 1) as f64;
                let offset = (u * k).floor().min(k - 1.0);
                (low as f64 + offset).clamp(low as f64, high as f64)
            }
            Distribution::Beta {
                alpha,
                beta,
                low,
                high,
            } => (low + (high - low) * beta_quantile(alpha, beta, u)).clamp(low, high),
            Distribution::LogUniform { low, high } => (low * (high / low).powf(u)).clamp(low, high),
            Distribution::Weibull { shape, scale } => {
                if u >= 1.0 {
                    f64::INFINITY
                } else {
                    scale * (-(-u).ln_1p()).powf(1.0 / shape)
                }
            }
            Distribution::Empirical(ref e) => e.quantile(u),
        }
    }

    /// Analytic mean.
    ///
    /// References: Johnson, Kotz & Balakrishnan (1994) ch. 13 (normal, truncated
    /// normal `mean + sd (phi(a) - phi(b)) / Z`), ch. 14 (log-normal
    /// `exp(mu + sigma^2/2)`); Kotz & van Dorp (2004) (triangular `(a+b+c)/3`);
    /// Johnson, Kemp & Kotz, *Univariate Discrete Distributions* (2005) (discrete uniform).
    /// Truncated-normal tails use the Mills-ratio form (A&S 26.2.14) so that the
    /// result stays finite and accurate when `phi` and `Z` underflow.
    pub fn mean(&self) -> f64 {
        match *self {
            Distribution::Constant { value } => value,
            Distribution::Uniform { low, high } => 0.5 * (low + high),
            Distribution::Normal { mean, .. } => mean,
            Distribution::TruncatedNormal {
                mean,
                sd,
                low,
                high,
            } => {
                let (m, _) = truncated_std_moments((low - mean) / sd, (high - mean) / sd);
                (mean + sd * m).clamp(low, high)
            }
            Distribution::LogNormal { mu, sigma } => (mu + 0.5 * sigma * sigma).exp(),
            Distribution::Triangular { low, mode, high } => (low + mode + high) / 3.0,
            Distribution::DiscreteUniform { low, high } => 0.5 * (low as f64 + high as f64),
            Distribution::Beta {
                alpha,
                beta,
                low,
                high,
            } => low + (high - low) * alpha / (alpha + beta),
            Distribution::LogUniform { low, high } => (high - low) / (high / low).ln(),
            Distribution::Weibull { shape, scale } => scale * gamma(1.0 + 1.0 / shape),
            Distribution::Empirical(ref e) => e.moments().0,
        }
    }

    /// Analytic variance.
    ///
    /// References as for [`mean`](Self::mean): uniform `(b-a)^2/12`; truncated
    /// normal `sd^2 [1 + (a phi(a) - b phi(b))/Z - ((phi(a) - phi(b))/Z)^2]`
    /// (JKB 1994 eq. 13.135), evaluated in the tails with Mills-ratio
    /// continued-fraction remainders to avoid cancellation; log-normal
    /// `(e^{sigma^2} - 1) e^{2 mu + sigma^2}`; triangular
    /// `(a^2 + b^2 + c^2 - ab - ac - bc)/18`; discrete uniform `(k^2 - 1)/12`.
    pub fn variance(&self) -> f64 {
        match *self {
            Distribution::Constant { .. } => 0.0,
            Distribution::Uniform { low, high } => (high - low) * (high - low) / 12.0,
            Distribution::Normal { sd, .. } => sd * sd,
            Distribution::TruncatedNormal {
                mean,
                sd,
                low,
                high,
            } => {
                let (_, v) = truncated_std_moments((low - mean) / sd, (high - mean) / sd);
                sd * sd * v.max(0.0)
            }
            Distribution::LogNormal { mu, sigma } => {
                let s2 = sigma * sigma;
                s2.exp_m1() * (2.0 * mu + s2).exp()
            }
            Distribution::Triangular { low, mode, high } => {
                (low * low + mode * mode + high * high - low * mode - low * high - mode * high)
                    / 18.0
            }
            Distribution::DiscreteUniform { low, high } => {
                let k = (high - low + 1) as f64;
                (k * k - 1.0) / 12.0
            }
            Distribution::Beta {
                alpha,
                beta,
                low,
                high,
            } => {
                let s = alpha + beta;
                (high - low) * (high - low) * alpha * beta / (s * s * (s + 1.0))
            }
            Distribution::LogUniform { low, high } => {
                let l = (high / low).ln();
                let m = (high - low) / l;
                (high - low) * (high + low) / (2.0 * l) - m * m
            }
            Distribution::Weibull { shape, scale } => {
                let g1 = gamma(1.0 + 1.0 / shape);
                scale * scale * (gamma(1.0 + 2.0 / shape) - g1 * g1)
            }
            Distribution::Empirical(ref e) => e.moments().1.max(0.0),
        }
    }

    /// Closed support `[lo, hi]` (bounds may be infinite).
    ///
    /// Reference: the definitions in Johnson, Kotz & Balakrishnan (1994).
    pub fn support(&self) -> (f64, f64) {
        match *self {
            Distribution::Constant { value } => (value, value),
            Distribution::Uniform { low, high } => (low, high),
            Distribution::Normal { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            Distribution::TruncatedNormal { low, high, .. } => (low, high),
            Distribution::LogNormal { .. } => (0.0, f64::INFINITY),
            Distribution::Triangular { low, high, .. } => (low, high),
            Distribution::DiscreteUniform { low, high } => (low as f64, high as f64),
            Distribution::Beta { low, high, .. } | Distribution::LogUniform { low, high } => {
                (low, high)
            }
            Distribution::Weibull { .. } => (0.0, f64::INFINITY),
            Distribution::Empirical(ref e) => (e.sorted[0], e.sorted[e.sorted.len() - 1]),
        }
    }

    /// Stable lower-case name of the variant: "constant", "uniform", "normal",
    /// "truncated_normal", "lognormal", "triangular", "discrete_uniform", "beta",
    /// "log_uniform", "weibull", "empirical".
    ///
    /// Reference: this crate's own naming (stored in result files; do not change).
    pub fn kind(&self) -> &'static str {
        match self {
            Distribution::Constant { .. } => "constant",
            Distribution::Uniform { .. } => "uniform",
            Distribution::Normal { .. } => "normal",
            Distribution::TruncatedNormal { .. } => "truncated_normal",
            Distribution::LogNormal { .. } => "lognormal",
            Distribution::Triangular { .. } => "triangular",
            Distribution::DiscreteUniform { .. } => "discrete_uniform",
            Distribution::Beta { .. } => "beta",
            Distribution::LogUniform { .. } => "log_uniform",
            Distribution::Weibull { .. } => "weibull",
            Distribution::Empirical(_) => "empirical",
        }
    }

    /// True for distributions with integer values only (`DiscreteUniform`).
    ///
    /// Reference: Johnson, Kemp & Kotz (2005), discrete vs continuous families.
    pub fn is_discrete(&self) -> bool {
        matches!(self, Distribution::DiscreteUniform { .. })
    }
}

/// `I^-1_u(a, b)`: statrs' AS 109 inverse, polished by Newton steps on `I_x(a, b) - u`
/// (density `x^(a-1) (1-x)^(b-1) / B(a, b)`), kept inside `[0, 1]`.
fn beta_quantile(a: f64, b: f64, u: f64) -> f64 {
    if u <= 0.0 {
        return 0.0;
    }
    if u >= 1.0 {
        return 1.0;
    }
    // I_x(a, b) = 1 - I_{1-x}(b, a): solve in the lower half only, where u is exact.
    if u > 0.5 {
        return 1.0 - beta_lower_quantile(b, a, 1.0 - u);
    }
    beta_lower_quantile(a, b, u)
}

/// The solution x of `I_x(a, b) = u` for `0 < u <= 1/2`: safeguarded Newton on the
/// bracket [0, 1] (a bisection step whenever Newton leaves the bracket), started from the
/// lower-tail form `I_x ~ x^a / (a B(a, b))`, which is exact to O(x) in the far tail.
/// statrs' `inv_beta_reg` is not used: it panics for some tail probabilities.
fn beta_lower_quantile(a: f64, b: f64, u: f64) -> f64 {
    let lb = ln_beta(a, b);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut x = ((u.ln() + a.ln() + lb) / a)
        .exp()
        .clamp(f64::MIN_POSITIVE, 0.5);
    for _ in 0..200 {
        let f = beta_reg(a, b, x) - u;
        if f == 0.0 {
            return x;
        }
        if f < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let pdf = ((a - 1.0) * x.ln() + (b - 1.0) * (-x).ln_1p() - lb).exp();
        let newton = x - f / pdf;
        let next = if pdf.is_finite() && pdf > 0.0 && newton > lo && newton < hi {
            newton
        } else if lo == 0.0 {
            // Toward 0 by decades: the root may be hundreds of decades down.
            hi * 0.5f64.min(hi.sqrt())
        } else if hi > 4.0 * lo {
            // Geometric bisection while the bracket spans decades.
            (lo * hi).sqrt()
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 2.0 * f64::EPSILON * x || next <= lo || next >= hi {
            return next.clamp(lo, hi);
        }
        x = next;
    }
    x
}

// ---------------------------------------------------------------------------
// Standard normal helpers.

/// `1 / sqrt(2 pi)`.
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// From here up the survival function is `phi(x) R(x)` with the Mills-ratio
/// continued fraction; below it, the polished `erfc`.
const MILLS_CF_THRESHOLD: f64 = 5.0;

/// Below this `Q(a)` (or target probability) the truncated-normal quantile
/// uses the log-space Newton tail solver.
const TAIL_SF_FLOOR: f64 = 1e-280;

/// Standard normal density.
fn std_normal_pdf(x: f64) -> f64 {
    INV_SQRT_2PI * (-0.5 * x * x).exp()
}

/// `erfc(z)` to near full relative precision: statrs' `erfc` (about 1e-10
/// relative error for `z > 0.5` in statrs 0.19: its Boost-derived rational
/// fits are offset by constants that Boost stores as `f32`) polished by one
/// Newton step through statrs' `erfc_inv` (accurate to ~1 ulp):
/// `p1 = p0 - (z - x0) (2/sqrt pi) e^{-x0^2}` with `x0 = erfc_inv(p0)`.
fn erfc_accurate(z: f64) -> f64 {
    let p0 = erfc(z);
    if !(p0 > 1e-300 && p0 < 2.0) {
        return p0;
    }
    let x0 = erfc_inv(p0);
    p0 - (z - x0) * std::f64::consts::FRAC_2_SQRT_PI * (-x0 * x0).exp()
}

/// Standard normal survival function `Q(x) = 1 - Phi(x)`, full relative
/// precision for `x > 0` (and hence `Phi` for `x < 0`), no NaN in the tails.
fn std_normal_sf(x: f64) -> f64 {
    if x == f64::INFINITY {
        0.0
    } else if x >= MILLS_CF_THRESHOLD {
        std_normal_pdf(x) * mills_cf(x).0
    } else {
        0.5 * erfc_accurate(x / SQRT_2)
    }
}

/// Standard normal CDF `Phi(x) = Q(-x)`, full relative precision in the lower tail.
pub fn std_normal_cdf(x: f64) -> f64 {
    std_normal_sf(-x)
}

/// `Phi^-1(p)` for `p` in `[0, 1]`, accurate in both tails.
pub fn std_normal_inv_cdf(p: f64) -> f64 {
    if p <= 0.5 {
        -SQRT_2 * erfc_inv(2.0 * p)
    } else {
        SQRT_2 * erfc_inv(2.0 * (1.0 - p))
    }
}

/// `Q^-1(q)` for `q` in `[0, 1]`, accurate for small `q`.
fn std_normal_inv_sf(q: f64) -> f64 {
    -std_normal_inv_cdf(q)
}

/// Mills-ratio continued fraction (A&S 26.2.14):
/// `R(x) = Q(x)/phi(x) = 1/(x + 1/(x + 2/(x + 3/(x + ...))))`, evaluated backward.
/// Returns `(R, c, e)` where `1/R = x + c`, `1/c = x + e`, i.e. the first two
/// remainders, from which `1 - xR = cR` and `(1+x^2)R - x = e c R` follow
/// without cancellation. Valid for `x >= MILLS_CF_THRESHOLD`.
fn mills_cf(x: f64) -> (f64, f64, f64) {
    // Backward evaluation of t_k = x + k/t_{k+1}, truncated at k = 48: the
    // fraction is converged to 1 ulp by k = 24 at x = 5 and sooner for larger
    // x (checked against erfc in the tests).
    let mut t = x;
    for k in (3..=48u32).rev() {
        t = x + f64::from(k) / t;
    }
    let e = 2.0 / t; // 2/(x + 3/(x + ...))
    let c = 1.0 / (x + e);
    let r = 1.0 / (x + c);
    (r, c, e)
}

/// Mills ratio `R(x) = Q(x)/phi(x)` and the remainders
/// `m(x) = 1 - x R(x)` and `s(x) = (1 + x^2) R(x) - x`, for `x >= 0`
/// (`x = +inf` gives zeros).
fn mills(x: f64) -> (f64, f64, f64) {
    if x.is_infinite() {
        (0.0, 0.0, 0.0)
    } else if x < MILLS_CF_THRESHOLD {
        let r = std_normal_sf(x) / std_normal_pdf(x);
        (r, 1.0 - x * r, (1.0 + x * x) * r - x)
    } else {
        let (r, c, e) = mills_cf(x);
        (r, c * r, e * c * r)
    }
}

/// `ln Q(x) - ln Q(a)` for `x >= a >= 0`, without underflow.
fn ln_sf_ratio(x: f64, a: f64) -> f64 {
    if x.is_infinite() {
        return f64::NEG_INFINITY;
    }
    let (rx, _, _) = mills(x);
    let (ra, _, _) = mills(a);
    -0.5 * (x - a) * (x + a) + (rx / ra).ln()
}

/// Quantile of the standard normal truncated to `[a, b]` (`a < b`).
fn truncated_std_quantile(a: f64, b: f64, u: f64) -> f64 {
    let v = 1.0 - u;
    let z = if a >= 0.0 {
        upper_tail_quantile(a, b, u, v)
    } else if b <= 0.0 {
        // Mirror: X on [a, b] is -Y with Y on [-b, -a], and F_X(x) = 1 - F_Y(-x);
        // passing (v, u) keeps the small one of the two exact.
        -upper_tail_quantile(-b, -a, v, u)
    } else {
        // Straddles 0: neither Phi(a) nor Q(b) is tiny, invert from the nearer end.
        let pa = std_normal_cdf(a);
        let qb = std_normal_sf(b);
        let mass = 1.0 - pa - qb;
        if u <= 0.5 {
            std_normal_inv_cdf(pa + u * mass)
        } else {
            std_normal_inv_sf(qb + v * mass)
        }
    };
    z.clamp(a, b)
}

/// Upper-tail branch (`0 <= a < b`), given `u` and `v = 1 - u` (the smaller one
/// exact): survival-function inversion `Q^-1(Q(a) - u (Q(a) - Q(b)))`, or the
/// log-space Newton solver when `Q(a)` or the target underflows.
fn upper_tail_quantile(a: f64, b: f64, u: f64, v: f64) -> f64 {
    let qa = std_normal_sf(a);
    let qb = std_normal_sf(b);
    let target = if u <= 0.5 {
        qa - u * (qa - qb)
    } else {
        qb + v * (qa - qb)
    };
    if qa > TAIL_SF_FLOOR && target > TAIL_SF_FLOOR {
        return std_normal_inv_sf(target);
    }
    // ln(target / Q(a)) with lr = ln(Q(b)/Q(a)) and w = 1 - Q(b)/Q(a).
    let lr = ln_sf_ratio(b, a);
    let w = -lr.exp_m1();
    let ln_target = if u <= 0.5 {
        (-u * w).ln_1p()
    } else {
        (lr.exp() + v * w).ln()
    };
    upper_tail_newton(a, b, ln_target)
}

/// Solves `ln(Q(x)/Q(a)) = ln_target` for `x` in `[a, b]` (`a >= 0`) by Newton's
/// method on `h(x) = ln(Q(x)/Q(a)) - ln_target`: `h` is decreasing and
/// concave (`Q` is log-concave) with `h'(x) = -1/R(x)`, so after the first
/// step the iterates decrease monotonically to the root.
fn upper_tail_newton(a: f64, b: f64, ln_target: f64) -> f64 {
    if ln_target == f64::NEG_INFINITY {
        return b;
    }
    let mut x = a;
    for _ in 0..200 {
        let h = ln_sf_ratio(x, a) - ln_target;
        let (r, _, _) = mills(x);
        let next = (x + h * r).clamp(a, b);
        let done = (next - x).abs() <= 4.0 * f64::EPSILON * next.abs();
        x = next;
        if done {
            break;
        }
    }
    x
}

/// Mean and variance of the standard normal truncated to `[a, b]`.
fn truncated_std_moments(a: f64, b: f64) -> (f64, f64) {
    if a >= 0.0 {
        upper_tail_moments(a, b)
    } else if b <= 0.0 {
        let (m, v) = upper_tail_moments(-b, -a);
        (-m, v)
    } else {
        let pdf = |x: f64| {
            if x.is_infinite() {
                0.0
            } else {
                std_normal_pdf(x)
            }
        };
        let x_pdf = |x: f64| {
            if x.is_infinite() {
                0.0
            } else {
                x * std_normal_pdf(x)
            }
        };
        let z = 1.0 - std_normal_cdf(a) - std_normal_sf(b);
        let m = (pdf(a) - pdf(b)) / z;
        let v = 1.0 + (x_pdf(a) - x_pdf(b)) / z - m * m;
        (m, v)
    }
}

/// Moments for `0 <= a < b` in the Mills-ratio form: with `r = phi(b)/phi(a)`,
/// `Z/phi(a) = R(a) - r R(b)`, the shifted variable `Y = X - a` has
/// `E[Y] Z/phi(a) = m(a) - r (m(b) + (b-a) R(b))` and
/// `E[Y^2] Z/phi(a) = s(a) - r (s(b) + (b-a)(2 m(b) + (b-a) R(b)))`,
/// with the cancellation-free remainders `m`, `s` of [`mills`].
fn upper_tail_moments(a: f64, b: f64) -> (f64, f64) {
    let (ra, ma, sa) = mills(a);
    let (zp, n1, n2) = if b.is_infinite() {
        (ra, ma, sa)
    } else {
        let r = (-0.5 * (b - a) * (b + a)).exp();
        let (rb, mb, sb) = mills(b);
        (
            ra - r * rb,
            ma - r * (mb + (b - a) * rb),
            sa - r * (sb + (b - a) * (2.0 * mb + (b - a) * rb)),
        )
    };
    let ey = n1 / zp;
    let ey2 = n2 / zp;
    (a + ey, ey2 - ey * ey)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    const N: usize = 200_000;

    fn open_uniform(rng: &mut ChaCha8Rng) -> f64 {
        ((rng.next_u64() >> 12) as f64 + 0.5) / (1u64 << 52) as f64
    }

    fn tn(mean: f64, sd: f64, low: f64, high: f64) -> Distribution {
        Distribution::TruncatedNormal {
            mean,
            sd,
            low,
            high,
        }
    }

    fn all_cases() -> Vec<Distribution> {
        vec![
            Distribution::Constant { value: 3.7 },
            Distribution::Uniform {
                low: -2.0,
                high: 5.0,
            },
            Distribution::Normal { mean: 1.5, sd: 0.3 },
            tn(0.0, 1.0, -1.0, 2.0),
            tn(10.0, 2.0, 11.0, 30.0),
            tn(0.0, 1.0, 8.0, 9.0),
            tn(0.0, 1.0, -9.0, -8.0),
            tn(0.0, 1.0, 40.0, 41.0),
            tn(0.0, 1.0, -45.0, -44.0),
            tn(5.0, 2.0, f64::NEG_INFINITY, 4.0),
            tn(0.0, 1.0, 0.0, f64::INFINITY),
            tn(0.0, 1.0, 50.0, f64::INFINITY),
            tn(1.0, 0.5, -0.001, 0.002),
            Distribution::LogNormal {
                mu: 0.2,
                sigma: 0.5,
            },
            Distribution::Triangular {
                low: 0.0,
                mode: 0.3,
                high: 2.0,
            },
            Distribution::Triangular {
                low: -1.0,
                mode: -1.0,
                high: 1.0,
            },
            Distribution::Triangular {
                low: -1.0,
                mode: 1.0,
                high: 1.0,
            },
            Distribution::DiscreteUniform { low: -3, high: 7 },
            Distribution::DiscreteUniform { low: 0, high: 1 },
            Distribution::Beta {
                alpha: 2.0,
                beta: 5.0,
                low: 0.0,
                high: 1.0,
            },
            Distribution::Beta {
                alpha: 0.5,
                beta: 0.5,
                low: -2.0,
                high: 3.0,
            },
            Distribution::Beta {
                alpha: 30.0,
                beta: 2.0,
                low: 10.0,
                high: 20.0,
            },
            Distribution::LogUniform {
                low: 1e2,
                high: 1e6,
            },
            Distribution::Weibull {
                shape: 1.5,
                scale: 2.0,
            },
            Distribution::Weibull {
                shape: 0.8,
                scale: 0.1,
            },
            Distribution::Empirical(Empirical::new(
                vec![3.0, 1.0, 2.0, 2.5, 10.0, 4.0, 4.0],
                "t.csv:x",
            )),
        ]
    }

    struct Stats {
        mean: f64,
        var: f64,
        se_mean: f64,
        se_var: f64,
    }

    /// Sample mean, unbiased variance and their standard errors; the SE of the
    /// variance uses the sample central 4th moment: Var(s^2) ~ (mu4 - sigma^4)/n.
    fn stats(xs: &[f64]) -> Stats {
        let n = xs.len() as f64;
        // Shifted by the first value: exact for constants, less rounding otherwise.
        let x0 = xs[0];
        let mean = x0 + xs.iter().map(|x| x - x0).sum::<f64>() / n;
        let (mut m2, mut m4) = (0.0, 0.0);
        for &x in xs {
            let d2 = (x - mean) * (x - mean);
            m2 += d2;
            m4 += d2 * d2;
        }
        let var = m2 / (n - 1.0);
        let m2b = m2 / n;
        let m4 = m4 / n;
        Stats {
            mean,
            var,
            se_mean: (var / n).sqrt(),
            se_var: ((m4 - m2b * m2b).max(0.0) / n).sqrt(),
        }
    }

    fn draws(dist: &Distribution, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..N)
            .map(|_| dist.quantile(open_uniform(&mut rng)))
            .collect()
    }

    fn within(what: &str, dist: &Distribution, got: f64, want: f64, se: f64) {
        let tol = 5.0 * se + 1e-12 * (1.0 + want.abs());
        assert!(
            (got - want).abs() <= tol,
            "{dist:?}: MC {what} {got} vs analytic {want} (5 SE = {})",
            5.0 * se
        );
    }

    #[test]
    fn monte_carlo_moments_match_analytic_for_every_variant() {
        for (i, dist) in all_cases().iter().enumerate() {
            dist.validate().unwrap();
            let xs = draws(dist, 1000 + i as u64);
            let s = stats(&xs);
            within("mean", dist, s.mean, dist.mean(), s.se_mean);
            within("variance", dist, s.var, dist.variance(), s.se_var);
        }
    }

    #[test]
    fn moment_check_has_power() {
        // The 5-SE criterion rejects a 5% error in the variance of a normal
        // and the untruncated mean of a truncated normal.
        let dist = Distribution::Normal { mean: 0.0, sd: 1.0 };
        let s = stats(&draws(&dist, 7));
        assert!((s.var - 1.05).abs() > 5.0 * s.se_var);
        let dist = tn(0.0, 1.0, -1.0, 2.0);
        let s = stats(&draws(&dist, 8));
        assert!((s.mean - 0.0).abs() > 5.0 * s.se_mean);
    }

    #[test]
    fn truncated_normal_extreme_tails_stay_inside_and_finite() {
        for dist in [
            tn(0.0, 1.0, 8.0, 9.0),
            tn(0.0, 1.0, -9.0, -8.0),
            tn(0.0, 1.0, 30.0, 30.5),
            tn(0.0, 1.0, 40.0, 41.0),
            tn(0.0, 1.0, 1e3, 1e3 + 1e-3),
            tn(0.0, 1.0, 50.0, f64::INFINITY),
            tn(0.0, 1.0, f64::NEG_INFINITY, -60.0),
            tn(3.0, 1e-3, 3.5, 4.0),
        ] {
            let (low, high) = dist.support();
            let mut rng = ChaCha8Rng::seed_from_u64(99);
            for u in [0.0, 1.0] {
                let x = dist.quantile(u);
                assert!(low <= x && x <= high, "{dist:?}: quantile({u}) = {x}");
            }
            let extremes = [f64::MIN_POSITIVE, 1e-300, 1e-17, 0.5, 1.0 - 1e-16];
            let us = extremes
                .into_iter()
                .chain((0..N).map(|_| open_uniform(&mut rng)));
            for u in us {
                let x = dist.quantile(u);
                assert!(x.is_finite(), "{dist:?}: quantile({u}) = {x}");
                assert!(low <= x && x <= high, "{dist:?}: quantile({u}) = {x}");
            }
            assert!(dist.mean().is_finite() && dist.variance().is_finite());
            assert!(low <= dist.mean() && dist.mean() <= high);
            assert!(dist.variance() > 0.0, "{dist:?}: {}", dist.variance());
        }
    }

    #[test]
    fn truncated_normal_quantile_inverts_the_cdf() {
        // Moderate case: compare with the defining CDF.
        let (a, b) = (-0.7, 1.9);
        let d = tn(0.0, 1.0, a, b);
        let (pa, pb) = (std_normal_cdf(a), std_normal_cdf(b));
        for k in 1..100 {
            let u = k as f64 / 100.0;
            let x = d.quantile(u);
            let f = (std_normal_cdf(x) - pa) / (pb - pa);
            assert!((f - u).abs() < 1e-13, "u = {u}: F(Q(u)) = {f}");
        }
        // Upper tail: the survival branch and the Newton branch agree where both work.
        for &(a, b) in &[(8.0, 9.0), (20.0, 20.3), (30.0, f64::INFINITY)] {
            for k in 1..50 {
                let u = k as f64 / 50.0;
                let z1 = upper_tail_quantile(a, b, u, 1.0 - u);
                let w = -ln_sf_ratio(b, a).exp_m1();
                let z2 = upper_tail_newton(a, b, (-u * w).ln_1p());
                assert!((z1 - z2).abs() < 1e-12 * z1, "{a},{b},{u}: {z1} vs {z2}");
            }
        }
    }

    #[test]
    fn survival_function_matches_reference_values() {
        // Q(x) = erfc(x/sqrt 2)/2 from glibc's erfc (via CPython's math.erfc).
        let reference = [
            (0.3, 0.3820885778110474),
            (0.5, 0.3085375387259869),
            (1.0, 0.15865525393145707),
            (2.0, 0.02275013194817922),
            (3.0, 0.0013498980316300957),
            (4.9, 4.791832765903205e-07),
            (5.1, 1.6982674071476037e-07),
            (6.0, 9.865876450377012e-10),
            (8.0, 6.220960574271819e-16),
            (12.0, 1.776482112077702e-33),
            (20.0, 2.7536241186063314e-89),
            (30.0, 4.906713927148764e-198),
            (37.0, 5.725571222525139e-300),
        ];
        for (x, q) in reference {
            // Conditioning of Q near x is about x^2: allow a few ulps times that.
            let tol = 4.0 * f64::EPSILON * (1.0 + x * x);
            let got = std_normal_sf(x);
            assert!((got / q - 1.0).abs() < tol, "Q({x}) = {got:e}, want {q:e}");
            let got = std_normal_cdf(-x);
            assert!(
                (got / q - 1.0).abs() < tol,
                "Phi(-{x}) = {got:e}, want {q:e}"
            );
        }
        assert_eq!(std_normal_sf(f64::INFINITY), 0.0);
        assert_eq!(std_normal_sf(f64::NEG_INFINITY), 1.0);
        assert_eq!(std_normal_sf(50.0).max(0.0), std_normal_sf(50.0));
    }

    #[test]
    fn mills_continued_fraction_matches_erfc() {
        for k in 0..=40 {
            let x = MILLS_CF_THRESHOLD + 0.125 * k as f64;
            let direct = 0.5 * erfc_accurate(x / SQRT_2) / std_normal_pdf(x);
            let (cf, c, e) = mills_cf(x);
            let tol = 8.0 * f64::EPSILON * (1.0 + x * x);
            assert!((cf / direct - 1.0).abs() < tol, "x = {x}: {cf} vs {direct}");
            // Remainders agree with their defining (cancelling) forms.
            assert!((c * cf - (1.0 - x * direct)).abs() < 1e-11 * c * cf);
            let s = (1.0 + x * x) * direct - x;
            assert!((e * c * cf - s).abs() < 1e-8 * s);
        }
    }

    #[test]
    fn half_normal_moments_exact() {
        let d = tn(0.0, 1.0, 0.0, f64::INFINITY);
        assert!((d.mean() - (2.0 / PI).sqrt()).abs() < 1e-15);
        assert!((d.variance() - (1.0 - 2.0 / PI)).abs() < 1e-15);
    }

    #[test]
    fn known_quantiles() {
        let n = Distribution::Normal { mean: 0.0, sd: 1.0 };
        assert!((n.quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-14);
        assert!((n.quantile(0.025) + 1.959_963_984_540_054).abs() < 1e-14);
        let q = n.quantile(1e-300);
        assert!((std_normal_cdf(q) / 1e-300 - 1.0).abs() < 1e-12, "{q}");
        let ln = Distribution::LogNormal {
            mu: 0.0,
            sigma: 1.0,
        };
        assert!((ln.quantile(0.5) - 1.0).abs() < 1e-15);
        let t = Distribution::Triangular {
            low: 0.0,
            mode: 1.0,
            high: 2.0,
        };
        assert!((t.quantile(0.5) - 1.0).abs() < 1e-15);
        assert!((t.quantile(0.125) - 0.5).abs() < 1e-15);
        let du = Distribution::DiscreteUniform { low: 1, high: 4 };
        assert_eq!(du.quantile(1e-9), 1.0);
        assert_eq!(du.quantile(0.2499), 1.0);
        assert_eq!(du.quantile(0.25), 2.0);
        assert_eq!(du.quantile(1.0 - 1e-16), 4.0);
        assert_eq!(du.quantile(1.0), 4.0);
        let u = Distribution::Uniform {
            low: 2.0,
            high: 4.0,
        };
        assert_eq!(u.quantile(0.25), 2.5);
        assert_eq!(u.quantile(0.0), 2.0);
        assert_eq!(u.quantile(1.0), 4.0);
        assert!(n.quantile(f64::NAN).is_nan());
        assert_eq!(n.quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(n.quantile(1.0), f64::INFINITY);
    }

    #[test]
    fn quantile_is_monotone_and_in_support() {
        let mut us: Vec<f64> = (1..20_000).map(|k| k as f64 / 20_000.0).collect();
        us.extend([1e-300, 1e-100, 1e-17, 1e-9, 1.0 - 1e-9, 1.0 - 1e-16]);
        us.sort_by(f64::total_cmp);
        for dist in all_cases() {
            let (lo, hi) = dist.support();
            let mut prev = f64::NEG_INFINITY;
            for &u in &us {
                let x = dist.quantile(u);
                assert!(x >= prev, "{dist:?}: not monotone at u = {u}: {x} < {prev}");
                assert!(lo <= x && x <= hi, "{dist:?}: {x} outside support");
                prev = x;
            }
        }
    }

    #[test]
    fn new_distributions_have_their_closed_form_quantiles() {
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * (1.0 + b.abs());
        for &u in &[1e-12, 1e-6, 0.01, 0.2, 0.5, 0.7, 0.99, 1.0 - 1e-9] {
            // Beta(2, 1): F = x^2; Beta(1, 3): F = 1 - (1-x)^3; Beta(1/2, 1/2): arcsine.
            let b21 = Distribution::Beta {
                alpha: 2.0,
                beta: 1.0,
                low: 0.0,
                high: 1.0,
            };
            assert!(close(b21.quantile(u), u.sqrt(), 1e-13), "{u}");
            let b13 = Distribution::Beta {
                alpha: 1.0,
                beta: 3.0,
                low: -1.0,
                high: 1.0,
            };
            let want = -1.0 + 2.0 * (1.0 - (1.0 - u).cbrt());
            assert!(close(b13.quantile(u), want, 1e-12), "{u}");
            let arcsine = Distribution::Beta {
                alpha: 0.5,
                beta: 0.5,
                low: 0.0,
                high: 1.0,
            };
            let want = (PI * u / 2.0).sin().powi(2);
            assert!(
                close(arcsine.quantile(u), want, 1e-12),
                "{u}: {}",
                arcsine.quantile(u)
            );
            let w = Distribution::Weibull {
                shape: 2.0,
                scale: 3.0,
            };
            assert!(close(w.quantile(u), 3.0 * (-(1.0 - u).ln()).sqrt(), 1e-9));
            let lu = Distribution::LogUniform {
                low: 10.0,
                high: 1e4,
            };
            assert!(close(lu.quantile(u).log10(), 1.0 + 3.0 * u, 1e-14));
        }
        let lu = Distribution::LogUniform {
            low: 4.0,
            high: 9.0,
        };
        assert!((lu.quantile(0.5) - 6.0).abs() < 1e-14);
        // Weibull(1, λ) is exponential: mean λ, variance λ².
        let e = Distribution::Weibull {
            shape: 1.0,
            scale: 2.5,
        };
        assert!((e.mean() - 2.5).abs() < 1e-13 && (e.variance() - 6.25).abs() < 1e-12);
        // Empirical: the data at the Hazen positions, interpolated between, flat beyond.
        let d = Distribution::Empirical(Empirical::new(vec![4.0, 1.0, 2.0, 8.0], "f:c"));
        for (i, x) in [1.0, 2.0, 4.0, 8.0].iter().enumerate() {
            assert_eq!(d.quantile((i as f64 + 0.5) / 4.0), *x);
        }
        assert_eq!(d.quantile(0.5), 3.0);
        assert_eq!(d.quantile(0.01), 1.0);
        assert_eq!(d.quantile(0.99), 8.0);
        assert_eq!(d.support(), (1.0, 8.0));
        // Mean by hand: 1/8·1 + 1/4·(1.5 + 3 + 6) + 1/8·8 = 3.75.
        assert!((d.mean() - 3.75).abs() < 1e-14);
        assert!(format!("{d:?}").contains("n: 4"), "{d:?}");
    }

    #[test]
    fn new_distributions_reject_bad_parameters() {
        let bad = [
            (
                Distribution::Beta {
                    alpha: 0.0,
                    beta: 1.0,
                    low: 0.0,
                    high: 1.0,
                },
                "alpha must be > 0",
            ),
            (
                Distribution::LogUniform {
                    low: 0.0,
                    high: 1.0,
                },
                "low must be > 0 for a log-uniform",
            ),
            (
                Distribution::Weibull {
                    shape: 1.0,
                    scale: -1.0,
                },
                "scale must be > 0",
            ),
            (
                Distribution::Empirical(Empirical::new(vec![1.0], "a.csv:x")),
                "the data column a.csv:x has 1 value(s)",
            ),
            (
                Distribution::Empirical(Empirical::new(vec![2.0, 2.0], "a.csv:x")),
                "the data column a.csv:x holds one value (2) only",
            ),
            (
                Distribution::Empirical(Empirical::new(vec![2.0, f64::NAN], "a.csv:x")),
                "the data column a.csv:x holds NaN",
            ),
        ];
        for (d, want) in bad {
            let e = d.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{d:?}: {e}");
        }
    }

    #[test]
    fn kinds_supports_and_discreteness() {
        let kinds: Vec<_> = all_cases().iter().map(|d| d.kind()).collect();
        for k in [
            "constant",
            "uniform",
            "normal",
            "truncated_normal",
            "lognormal",
            "triangular",
            "discrete_uniform",
        ] {
            assert!(kinds.contains(&k), "{k}");
        }
        assert!(Distribution::DiscreteUniform { low: 0, high: 2 }.is_discrete());
        assert!(
            !Distribution::Uniform {
                low: 0.0,
                high: 2.0
            }
            .is_discrete()
        );
        assert_eq!(
            Distribution::LogNormal {
                mu: 0.0,
                sigma: 1.0
            }
            .support(),
            (0.0, f64::INFINITY)
        );
        assert_eq!(
            Distribution::DiscreteUniform { low: -2, high: 3 }.support(),
            (-2.0, 3.0)
        );
    }

    #[test]
    fn validate_rejects_each_bad_case_with_a_fix() {
        let cases: Vec<(Distribution, &str)> = vec![
            (
                Distribution::Normal {
                    mean: 0.0,
                    sd: -1.0,
                },
                "sd must be > 0, got -1: give a positive standard deviation",
            ),
            (
                Distribution::Normal { mean: 0.0, sd: 0.0 },
                "sd must be > 0, got 0: give a positive standard deviation",
            ),
            (
                Distribution::Normal {
                    mean: f64::NAN,
                    sd: 1.0,
                },
                "mean must be finite, got NaN: give a finite number",
            ),
            (
                Distribution::Normal {
                    mean: 0.0,
                    sd: f64::INFINITY,
                },
                "sd must be finite, got inf: give a finite number",
            ),
            (
                Distribution::Constant {
                    value: f64::NEG_INFINITY,
                },
                "value must be finite, got -inf: give a finite number",
            ),
            (
                Distribution::Uniform {
                    low: 2.0,
                    high: 1.0,
                },
                "low must be < high, got low = 2, high = 1: swap them if they are reversed, or use Constant for a fixed value",
            ),
            (
                Distribution::Uniform {
                    low: 1.0,
                    high: 1.0,
                },
                "low must be < high, got low = 1, high = 1",
            ),
            (
                Distribution::Uniform {
                    low: 0.0,
                    high: f64::INFINITY,
                },
                "high must be finite, got inf: give a finite number",
            ),
            (
                tn(0.0, -2.0, 0.0, 1.0),
                "sd must be > 0, got -2: give a positive standard deviation",
            ),
            (
                tn(0.0, 1.0, 3.0, 1.0),
                "low must be < high, got low = 3, high = 1",
            ),
            (
                tn(0.0, 1.0, f64::NAN, 1.0),
                "low must not be NaN: give a number, or -inf for no bound",
            ),
            (
                tn(0.0, 1.0, 0.0, f64::NAN),
                "high must not be NaN: give a number, or +inf for no bound",
            ),
            (
                Distribution::LogNormal {
                    mu: 0.0,
                    sigma: 0.0,
                },
                "sigma must be > 0, got 0: give a positive standard deviation of ln X",
            ),
            (
                Distribution::LogNormal {
                    mu: f64::INFINITY,
                    sigma: 1.0,
                },
                "mu must be finite, got inf",
            ),
            (
                Distribution::Triangular {
                    low: 0.0,
                    mode: 3.0,
                    high: 2.0,
                },
                "mode must lie in [low, high] = [0, 2], got 3: move the mode inside the range or widen the range",
            ),
            (
                Distribution::Triangular {
                    low: 2.0,
                    mode: 2.0,
                    high: 2.0,
                },
                "low must be < high, got low = 2, high = 2",
            ),
            (
                Distribution::DiscreteUniform { low: 5, high: 5 },
                "low must be < high, got low = 5, high = 5",
            ),
            (
                Distribution::DiscreteUniform {
                    low: 0,
                    high: i64::MAX,
                },
                "high must be within +/-2^53",
            ),
        ];
        for (dist, want) in cases {
            let err = dist.validate().expect_err(&format!("{dist:?} accepted"));
            let msg = err.to_string();
            assert!(
                msg.starts_with(want),
                "{dist:?}: got {msg:?}, want {want:?}"
            );
        }
        // Boundary cases that are valid.
        for ok in [
            tn(0.0, 1.0, f64::NEG_INFINITY, f64::INFINITY),
            Distribution::Triangular {
                low: 0.0,
                mode: 0.0,
                high: 1.0,
            },
            Distribution::DiscreteUniform {
                low: -MAX_EXACT_INTEGER,
                high: MAX_EXACT_INTEGER,
            },
        ] {
            ok.validate().unwrap();
        }
    }
}
