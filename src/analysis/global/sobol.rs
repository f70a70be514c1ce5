//! Sobol' variance-based sensitivity indices (first, total and second order) from an
//! explicit Saltelli cross-matrix design, with seeded, thread-count-independent bootstrap
//! confidence intervals.
//!
//! # Design layout
//! For base row `j` the model was run, in this order, on `A_j`, `AB_1,j … AB_d,j`,
//! `[BA_1,j … BA_d,j` when second order is requested`]`, `B_j` — SALib's
//! `saltelli.sample` layout. `AB_i` is `A` with column `i` taken from `B`; `BA_i` is `B`
//! with column `i` taken from `A`. The layout is passed explicitly, never inferred.
//!
//! # Agreement with SALib
//! Like SALib ≥ 1.4 (`sobol.analyze`), the output is first centred and scaled,
//! `Y ← (Y − mean(Y)) / std(Y)` over all rows of the used base rows (population std; as
//! a product with 1/std, within an ulp of the quotient),
//! and the estimators below are applied to the standardised output with
//! `V = var(concat(f_A, f_B))` (ddof 0). The first-order Saltelli 2010 estimator is not
//! shift invariant, so this step is needed for results to agree with SALib without
//! bootstrap (the reference test agrees within 1e-14 and asserts 1e-10). SALib's `S1_conf` equals `ci_normal_high − value` here when the
//! same replicates are used (ours come from a different generator).
//!
//! # Failed runs
//! A base row is used only if all its `step` rows are `valid` and finite; otherwise it is
//! dropped from every index (the normalisation, `V` and the bootstrap see only used rows),
//! so a run equals, bit for bit, a run on the design with those base rows removed.

use rand::RngExt;
use rayon::prelude::*;

use super::error::{GsaError, check_len};
use super::stats::{Estimate, check_confidence, replicate_rng};

/// Shape of a Saltelli cross-matrix design (SALib's row order, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SaltelliLayout {
    /// Number of base rows (rows of `A` and of `B`).
    pub n: usize,
    /// Number of inputs.
    pub d: usize,
    /// Whether the `BA_i` rows are present (needed for second-order indices).
    pub second_order: bool,
}

impl SaltelliLayout {
    /// Rows per base row: `2d + 2` with second order, `d + 2` without.
    pub fn step(&self) -> usize {
        if self.second_order {
            2 * self.d + 2
        } else {
            self.d + 2
        }
    }

    /// Total number of model runs, `n · step`.
    pub fn n_rows(&self) -> usize {
        self.n * self.step()
    }

    /// Builds the cross-matrix design from `A` and `B` (`n x d` row-major each) as an
    /// `n_rows() x d` row-major matrix in the layout's order.
    pub fn design(&self, a: &[f64], b: &[f64]) -> Result<Vec<f64>, GsaError> {
        let (n, d) = (self.n, self.d);
        check_len("A", n * d, a.len())?;
        check_len("B", n * d, b.len())?;
        let mut out = Vec::with_capacity(self.n_rows() * d);
        for j in 0..n {
            let ra = &a[j * d..(j + 1) * d];
            let rb = &b[j * d..(j + 1) * d];
            out.extend_from_slice(ra);
            for i in 0..d {
                out.extend(
                    ra.iter()
                        .enumerate()
                        .map(|(c, &v)| if c == i { rb[c] } else { v }),
                );
            }
            if self.second_order {
                for i in 0..d {
                    out.extend(
                        rb.iter()
                            .enumerate()
                            .map(|(c, &v)| if c == i { ra[c] } else { v }),
                    );
                }
            }
            out.extend_from_slice(rb);
        }
        Ok(out)
    }
}

/// Options of [`sobol`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SobolOptions {
    /// Number of bootstrap replicates (base rows resampled with replacement); 0 = none.
    pub bootstrap: usize,
    /// Confidence level of the intervals, in (0, 1).
    pub confidence: f64,
    /// Seed of the bootstrap streams (replicate `b` uses ChaCha8 stream `b`).
    pub seed: u64,
}

impl Default for SobolOptions {
    fn default() -> Self {
        Self {
            bootstrap: 100,
            confidence: 0.95,
            seed: 0,
        }
    }
}

/// A second-order index `S_jk` (`j < k`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    /// First input.
    pub j: usize,
    /// Second input (`k > j`).
    pub k: usize,
    /// The estimate.
    pub estimate: Estimate,
}

/// Sobol' indices with their bootstrap intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolResult {
    /// First order, Saltelli et al. (2010) estimator.
    pub s1: Vec<Estimate>,
    /// First order, Janon et al. (2014) / Monod et al. (2006) efficient estimator.
    pub s1_janon: Vec<Estimate>,
    /// Total order, Jansen (1999) estimator.
    pub st: Vec<Estimate>,
    /// Second order (Saltelli 2002), pairs `j < k` in lexicographic order; empty without
    /// second order.
    pub s2: Vec<SecondOrder>,
    /// Base rows used.
    pub n_used: usize,
    /// Base rows dropped because one of their runs failed.
    pub n_dropped: usize,
    /// Indices of the dropped base rows, ascending.
    pub dropped: Vec<usize>,
    /// True when the output is constant over the used rows: every index is then 0.
    pub zero_variance: bool,
    /// Mean of the raw output over all rows of the used base rows.
    pub output_mean: f64,
    /// Population standard deviation of the raw output over the same rows.
    pub output_std: f64,
    /// How the intervals were obtained.
    pub intervals: Intervals,
}

impl SobolResult {
    /// The second-order index of inputs `j` and `k` (either order), if computed.
    pub fn s2(&self, j: usize, k: usize) -> Option<&Estimate> {
        let (j, k) = if j < k { (j, k) } else { (k, j) };
        self.s2
            .iter()
            .find(|s| s.j == j && s.k == k)
            .map(|s| &s.estimate)
    }
}

// Layout of the sums accumulated in one pass over the base rows.
const SUM_A: usize = 0;
const SUM_B: usize = 1;
const SUM_A2: usize = 2;
const SUM_B2: usize = 3;
const SUM_AXB: usize = 4;
const N_BASE: usize = 5;
// Per input i, at N_BASE + PER_INPUT * i: Σ fB(fABi − fA), Σ (fA − fABi)², Σ fABi,
// Σ fABi², Σ fB fABi.
const PER_INPUT: usize = 5;

/// Number of independent partial sums per accumulated quantity. The lanes are combined in
/// a fixed order, so results are deterministic, and the element-wise lane arithmetic
/// vectorises.
const LANES: usize = 4;

type Lane = [f64; LANES];

#[inline(always)]
fn mul(x: Lane, y: Lane) -> Lane {
    std::array::from_fn(|l| x[l] * y[l])
}

#[inline(always)]
fn sub(x: Lane, y: Lane) -> Lane {
    std::array::from_fn(|l| x[l] - y[l])
}

/// Base rows per block: a block is standardised into a scratch (`step` columns of this
/// many rows, ~750 kB at 22 inputs with second order) that every pass sharing the call
/// reads before the next block (`accumulate`), so a group of passes reads the outputs
/// from memory once.
const BLOCK: usize = 2048;

/// Bootstrap replicates per pass over the outputs (`accumulate`), at least: each
/// standardised block serves a group of replicates, whose counts take 4 bytes per base row
/// each, per thread. Groups grow up to `BOOT_COUNTS` counts per thread on small designs.
const BOOT_GROUP: usize = 8;
/// Counts per thread (4 MB) up to which bootstrap groups grow beyond `BOOT_GROUP`.
const BOOT_COUNTS: usize = 1 << 20;

/// Adds `Σ_r term(cols[0][r], …, cols[M-1][r])` for `K` quantities to the lane accumulators
/// `acc`. `term` works on blocks of `LANES` consecutive rows; a tail block is zero-padded,
/// so `term` must map all-zero inputs (weight 0) to zero.
#[inline(always)]
fn lane_sums<const M: usize, const K: usize>(
    cols: [&[f64]; M],
    acc: &mut [Lane; K],
    term: impl Fn([Lane; M]) -> [Lane; K],
) {
    let n = cols[0].len();
    // Accumulate in registers, not through the reference.
    let mut local = *acc;
    let acc_out = acc;
    let acc = &mut local;
    let add = |acc: &mut [Lane; K], v: [Lane; K]| {
        for (a, x) in acc.iter_mut().zip(v) {
            for l in 0..LANES {
                a[l] += x[l];
            }
        }
    };
    let full = n - n % LANES;
    let mut r = 0;
    while r < full {
        let block: [Lane; M] = std::array::from_fn(|m| {
            let c: &Lane = cols[m][r..r + LANES].try_into().expect("block of LANES");
            *c
        });
        add(acc, term(block));
        r += LANES;
    }
    if full < n {
        let block: [Lane; M] = std::array::from_fn(|m| {
            let mut c = [0.0; LANES];
            c[..n - full].copy_from_slice(&cols[m][full..n]);
            c
        });
        add(acc, term(block));
    }
    *acc_out = local;
}

/// Combines lanes in a fixed order.
fn reduce_lanes(a: &Lane) -> f64 {
    let mut h = *a;
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            h[l] += h[l + width];
        }
    }
    h[0]
}

/// The lane accumulators of one weighted pass (see `accumulate`).
struct Acc {
    base: [Lane; N_BASE],
    input: Vec<[Lane; PER_INPUT]>,
    pair: Vec<[Lane; 1]>,
}

impl Acc {
    fn new(d: usize, n_pairs: usize) -> Acc {
        Acc {
            base: [[0.0; LANES]; N_BASE],
            input: vec![[[0.0; LANES]; PER_INPUT]; d],
            pair: vec![[[0.0; LANES]; 1]; n_pairs],
        }
    }

    /// Adds one block: `col(c)` is design row `c` of the block's base rows, `w` their
    /// multiplicities.
    fn add<'c>(&mut self, col: impl Fn(usize) -> &'c [f64], w: &[f64], d: usize, step: usize) {
        let (fa, fb) = (col(0), col(step - 1));
        lane_sums([w, fa, fb], &mut self.base, |[w, a, b]| {
            let (wa, wb) = (mul(w, a), mul(w, b));
            [wa, wb, mul(wa, a), mul(wb, b), mul(wb, a)]
        });
        for (i, acc) in self.input.iter_mut().enumerate() {
            lane_sums([w, fa, fb, col(1 + i)], acc, |[w, a, b, ab]| {
                let diff = sub(ab, a);
                let (wb, wab) = (mul(w, b), mul(w, ab));
                [
                    mul(wb, diff),
                    mul(mul(w, diff), diff),
                    wab,
                    mul(wab, ab),
                    mul(wb, ab),
                ]
            });
        }
        if !self.pair.is_empty() {
            let mut p = 0;
            for j in 0..d {
                for k in j + 1..d {
                    lane_sums(
                        [w, col(1 + d + j), col(1 + k)],
                        &mut self.pair[p],
                        |[w, ba, ab]| [mul(mul(w, ba), ab)],
                    );
                    p += 1;
                }
            }
        }
    }

    /// The sums, laid out as `finish` reads them.
    fn sums(&self) -> Vec<f64> {
        let flat = self
            .base
            .iter()
            .chain(self.input.iter().flatten())
            .chain(self.pair.iter().flatten());
        flat.map(reduce_lanes).collect()
    }
}

/// `passes` weighted passes over the used base rows of `prep`, which are standardised
/// (unless the output has zero variance) a block of `BLOCK` base rows at a time into a
/// column-wise scratch (`col(c)` is design row `c` of every base row of the block, so
/// column 0 is `f_A` and column `step - 1` is `f_B`) that every pass then reads: one
/// standardisation and one read of the outputs serve all the passes. `weight(k, range,
/// w)` fills `w` with the multiplicities, in pass `k`, of the used base rows `range`
/// (positions in `prep.used`). Each pass's sums depend on its weights alone, not on how
/// many passes share the call.
fn accumulate(
    prep: &Prepared,
    passes: usize,
    weight: impl Fn(usize, std::ops::Range<usize>, &mut [f64]),
) -> Vec<Vec<f64>> {
    let (d, step, n) = (prep.d, prep.step, prep.n_used);
    let n_pairs = if prep.second_order {
        d * (d - 1) / 2
    } else {
        0
    };
    let mut accs: Vec<Acc> = (0..passes).map(|_| Acc::new(d, n_pairs)).collect();
    // Columns `stride` apart, one cache line more than the block: with a power-of-two
    // stride every column of a row would map to the same L1 set.
    let stride = BLOCK.min(n) + 8;
    let mut scratch = vec![0.0; stride * step];
    let mut w = vec![0.0; BLOCK.min(n)];
    for start in (0..n).step_by(BLOCK) {
        let end = (start + BLOCK).min(n);
        let len = end - start;
        prep.standardise(start..end, &mut scratch, stride);
        let scratch = &scratch;
        let col = |c: usize| &scratch[c * stride..c * stride + len];
        for (k, acc) in accs.iter_mut().enumerate() {
            weight(k, start..end, &mut w[..len]);
            acc.add(col, &w[..len], d, step);
        }
    }
    accs.iter().map(Acc::sums).collect()
}

/// Turns the sums of a sample of `n` base rows into indices laid out as
/// `[S1 (d), S1 Janon (d), ST (d), S2 (pairs)]`.
fn finish(sums: &[f64], n: f64, d: usize, second_order: bool, out: &mut Vec<f64>) {
    out.clear();
    let inv = 1.0 / n;
    let m_ab = 0.5 * (sums[SUM_A] + sums[SUM_B]) * inv;
    let sq = 0.5 * (sums[SUM_A2] + sums[SUM_B2]) * inv;
    let v = sq - m_ab * m_ab;
    let n_pairs = if second_order { d * (d - 1) / 2 } else { 0 };
    // V below the rounding error of the difference sq − m² is zero: a subsample (bootstrap
    // or RQMC replicate) whose A and B rows all give the same value, e.g. a rare 0/1
    // output that no A or B row of it shows, would otherwise divide by rounding noise.
    if v.partial_cmp(&(64.0 * f64::EPSILON * sq)) != Some(std::cmp::Ordering::Greater) {
        out.resize(3 * d + n_pairs, 0.0);
        return;
    }
    let per = |i: usize| &sums[N_BASE + PER_INPUT * i..N_BASE + PER_INPUT * (i + 1)];
    for i in 0..d {
        out.push(per(i)[0] * inv / v);
    }
    for i in 0..d {
        let s = per(i);
        let m = 0.5 * (sums[SUM_B] + s[2]) * inv;
        let num = s[4] * inv - m * m;
        let den = 0.5 * (sums[SUM_B2] + s[3]) * inv - m * m;
        out.push(if den > 0.0 { num / den } else { 0.0 });
    }
    for i in 0..d {
        out.push(0.5 * per(i)[1] * inv / v);
    }
    if second_order {
        let pairs = &sums[N_BASE + PER_INPUT * d..];
        let mut p = 0;
        for j in 0..d {
            for k in j + 1..d {
                let vjk = (pairs[p] - sums[SUM_AXB]) * inv / v;
                out.push(vjk - out[j] - out[k]);
                p += 1;
            }
        }
    }
}

/// Sobol' indices from model outputs on a Saltelli design.
///
/// Estimators (applied to the standardised output, see the module docs):
/// * first order, Saltelli et al. (2010), *Variance based sensitivity analysis of model
///   output. Design and estimator for the total sensitivity index*, CPC 181:
///   `S1_i = mean(f_B (f_ABi − f_A)) / V`;
/// * first order, Janon, Klein, Lagnoux, Nodet & Prieur (2014), *Asymptotic normality and
///   efficiency of two Sobol index estimators*, ESAIM:PS 18 (Monod et al. 2006):
///   `(mean(f_B f_ABi) − m²) / (mean((f_B² + f_ABi²)/2) − m²)`, `m = mean((f_B + f_ABi)/2)`;
/// * total order, Jansen (1999), *Analysis of variance designs for model output*, CPC 117:
///   `ST_i = mean((f_A − f_ABi)²) / (2V)`;
/// * second order, Saltelli (2002), *Making best use of model evaluations to compute
///   sensitivity indices*, CPC 145, as SALib computes it:
///   `V_jk = mean(f_BAj f_ABk − f_A f_B) / V`, `S2_jk = V_jk − S1_j − S1_k`;
///
/// with `V` the population variance of `concat(f_A, f_B)`.
///
/// `y[r]` is the output of design row `r` and `valid[r]` whether that run succeeded. A
/// constant output yields all indices 0 and `zero_variance = true` (a bootstrap replicate
/// whose `V` is 0 likewise contributes zeros). Bootstrap replicates resample base rows with
/// replacement (as multiplicity counts, one pass per replicate, in parallel with rayon);
/// replicate `b` draws from its own ChaCha8 stream, so results do not depend on the number
/// of threads.
pub fn sobol(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    opts: &SobolOptions,
) -> Result<SobolResult, GsaError> {
    sobol_with(layout, y, valid, opts, true)
}

/// [`sobol`] without the second-order indices (`s2` empty), also on a layout with the
/// `BA_i` rows: S1 and ST (and their intervals) are bit-identical to `sobol`'s, at a
/// fraction of the cost when `d` is large (the d(d−1)/2 pair sums are the bulk of a pass).
/// The convergence table's nested estimates use it.
pub fn sobol_first_total(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    opts: &SobolOptions,
) -> Result<SobolResult, GsaError> {
    sobol_with(layout, y, valid, opts, false)
}

fn sobol_with(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    opts: &SobolOptions,
    s2: bool,
) -> Result<SobolResult, GsaError> {
    check_confidence(opts.confidence)?;
    let prep = prepare(layout, y, valid, s2)?;
    let (d, second_order) = (layout.d, prep.second_order);
    let n_used = prep.n_used;
    let (point, replicates) = if prep.zero_variance {
        (
            vec![0.0; prep.n_idx],
            vec![vec![0.0; prep.n_idx]; opts.bootstrap],
        )
    } else {
        let n_u32 = u32::try_from(n_used)
            .map_err(|_| GsaError::InvalidArgument("more than 2^32 - 1 base rows".into()))?;
        let point = prep.point();
        // Replicates in groups of `BOOT_GROUP` or, on small designs, more (up to
        // `BOOT_COUNTS` counts per thread, at most one group per thread), each group one
        // pass over the outputs; their number a multiple of the threads and their sizes
        // within one of each other (balanced threads). Replicate `b` draws its counts from
        // its own stream, and its sums do not depend on the group it is in.
        let b_total = opts.bootstrap;
        let threads = rayon::current_num_threads().max(1);
        let size = (BOOT_COUNTS / n_used)
            .max(BOOT_GROUP)
            .min(b_total.div_ceil(threads).max(1));
        let n_groups = threads * b_total.div_ceil(threads * size);
        let groups: Vec<Vec<Vec<f64>>> = (0..n_groups)
            .into_par_iter()
            .map_init(
                || vec![vec![0u32; n_used]; b_total.div_ceil(n_groups.max(1))],
                |counts, g| {
                    let group = g * b_total / n_groups..(g + 1) * b_total / n_groups;
                    if group.is_empty() {
                        return Vec::new(); // fewer replicates than threads
                    }
                    for (counts, b) in counts.iter_mut().zip(group.clone()) {
                        counts.fill(0);
                        let mut rng = replicate_rng(opts.seed, b, 0);
                        for _ in 0..n_used {
                            counts[rng.random_range(0..n_u32) as usize] += 1;
                        }
                    }
                    let sums = accumulate(&prep, group.len(), |k, rows, w| {
                        for (w, &c) in w.iter_mut().zip(&counts[k][rows]) {
                            *w = f64::from(c);
                        }
                    });
                    sums.iter()
                        .map(|sums| {
                            let mut out = Vec::with_capacity(prep.n_idx);
                            finish(sums, n_used as f64, d, second_order, &mut out);
                            out
                        })
                        .collect()
                },
            )
            .collect();
        let replicates: Vec<Vec<f64>> = groups.into_iter().flatten().collect();
        (point, replicates)
    };
    let intervals = if opts.bootstrap >= 2 {
        Intervals::Bootstrap {
            resamples: opts.bootstrap,
        }
    } else {
        Intervals::None
    };
    Ok(
        prep.result(layout, &point, &replicates, intervals, |v, reps| {
            Estimate::from_replicates(v, reps, opts.confidence)
        }),
    )
}

/// Sobol' indices with confidence intervals from independent replicates of a randomised
/// QMC design (replicated RQMC; `sampling::cross::ReplicatedSaltelli`).
///
/// Base row `j` belongs to replicate `j % replicates` (the interleaved layout). The
/// estimate is the one [`sobol`] computes on all used base rows; each replicate's indices
/// are computed from its own used base rows alone (same estimators, same standardisation),
/// and the interval is the Student-t interval `value ± t(R−1)·sd/√R` over the R replicate
/// estimates, with `se = sd/√R` (Owen 1997; L'Ecuyer & Lemieux 2002). Unlike the
/// bootstrap, which resamples rows as if they were independent and so measures Monte
/// Carlo variance, this measures the quasi-random error of a scrambled net.
///
/// Needs `replicates >= 2` and at least two used base rows in every replicate.
pub fn sobol_replicated(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    replicates: usize,
    confidence: f64,
) -> Result<SobolResult, GsaError> {
    sobol_replicated_with(layout, y, valid, replicates, confidence, true)
}

/// [`sobol_replicated`] without the second-order indices (see [`sobol_first_total`]).
pub fn sobol_replicated_first_total(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    replicates: usize,
    confidence: f64,
) -> Result<SobolResult, GsaError> {
    sobol_replicated_with(layout, y, valid, replicates, confidence, false)
}

fn sobol_replicated_with(
    layout: &SaltelliLayout,
    y: &[f64],
    valid: &[bool],
    replicates: usize,
    confidence: f64,
    s2: bool,
) -> Result<SobolResult, GsaError> {
    check_confidence(confidence)?;
    if replicates < 2 {
        return Err(GsaError::InvalidArgument(format!(
            "replicated RQMC intervals need at least 2 replicates, got {replicates}"
        )));
    }
    let prep = prepare(layout, y, valid, s2)?;
    let (d, second_order) = (layout.d, prep.second_order);
    let mut per = vec![0usize; replicates];
    for &j in &prep.used {
        per[j % replicates] += 1;
    }
    if let Some(got) = per.iter().copied().find(|&c| c < 2) {
        return Err(GsaError::NotEnoughSamples { needed: 2, got });
    }
    let (point, reps) = if prep.zero_variance {
        (
            vec![0.0; prep.n_idx],
            vec![vec![0.0; prep.n_idx]; replicates],
        )
    } else {
        // Pass r < R is replicate r (its base rows weigh 1, the others 0), pass R the
        // estimate on every used base row; the passes are split into one group per thread,
        // each group one read of the outputs.
        let passes: Vec<usize> = (0..=replicates).collect();
        let group = passes.len().div_ceil(rayon::current_num_threads().max(1));
        let mut sums: Vec<Vec<f64>> = passes
            .par_chunks(group)
            .flat_map_iter(|g| {
                accumulate(&prep, g.len(), |k, rows, w| {
                    let r = g[k];
                    for (w, &j) in w.iter_mut().zip(&prep.used[rows]) {
                        *w = if r == replicates || j % replicates == r {
                            1.0
                        } else {
                            0.0
                        };
                    }
                })
            })
            .collect();
        let finished = |sums: &[f64], n: usize| {
            let mut out = Vec::with_capacity(prep.n_idx);
            finish(sums, n as f64, d, second_order, &mut out);
            out
        };
        let point = finished(&sums.pop().expect("the all-rows pass"), prep.n_used);
        let reps = sums
            .iter()
            .zip(&per)
            .map(|(s, &n)| finished(s, n))
            .collect();
        (point, reps)
    };
    Ok(prep.result(
        layout,
        &point,
        &reps,
        Intervals::Replicates { replicates },
        |v, r| Estimate::from_independent_replicates(v, r, confidence),
    ))
}

/// How the intervals of a [`SobolResult`] were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intervals {
    /// No intervals (every interval field is NaN).
    None,
    /// Percentile bootstrap over base rows: right for independent (Monte Carlo) base rows.
    Bootstrap { resamples: usize },
    /// Student-t interval over independent replicates of a randomised QMC design.
    Replicates { replicates: usize },
}

impl Intervals {
    /// Stable label, stored in result files.
    pub fn label(&self) -> String {
        match self {
            Intervals::None => "none".into(),
            Intervals::Bootstrap { resamples } => format!("bootstrap-percentile({resamples})"),
            Intervals::Replicates { replicates } => format!("rqmc-student-t({replicates})"),
        }
    }
}

/// The used base rows of a Saltelli run and their standardisation. The outputs are not
/// copied: `accumulate` standardises each block of used base rows into a scratch of
/// `BLOCK` base rows, column-wise, as it goes (the memory of an analysis is then the
/// output column itself, whatever N).
struct Prepared<'a> {
    /// The outputs, design row by design row (`step` rows per base row).
    y: &'a [f64],
    step: usize,
    /// Indices of the used base rows, ascending.
    used: Vec<usize>,
    dropped: Vec<usize>,
    n_used: usize,
    n_idx: usize,
    d: usize,
    second_order: bool,
    output_mean: f64,
    output_std: f64,
    zero_variance: bool,
}

/// `s2`: compute the second-order indices (when the layout has the `BA_i` rows).
fn prepare<'a>(
    layout: &SaltelliLayout,
    y: &'a [f64],
    valid: &[bool],
    s2: bool,
) -> Result<Prepared<'a>, GsaError> {
    let (d, step) = (layout.d, layout.step());
    if d == 0 || layout.n == 0 {
        return Err(GsaError::InvalidArgument(
            "Saltelli layout needs n >= 1 and d >= 1".into(),
        ));
    }
    check_len("y", layout.n_rows(), y.len())?;
    check_len("valid", layout.n_rows(), valid.len())?;

    // Which base rows are usable.
    let mut used = Vec::with_capacity(layout.n);
    let mut dropped = Vec::new();
    for (j, (rows, ok)) in y
        .chunks_exact(step)
        .zip(valid.chunks_exact(step))
        .enumerate()
    {
        if ok.iter().all(|&v| v) && rows.iter().all(|v| v.is_finite()) {
            used.push(j);
        } else {
            dropped.push(j);
        }
    }
    let n_used = used.len();
    if n_used < 2 {
        return Err(GsaError::NotEnoughSamples {
            needed: 2,
            got: n_used,
        });
    }
    // Standardise exactly as SALib: (Y - mean) / std over all used rows (population std).
    let values = || used.iter().flat_map(|&j| &y[j * step..(j + 1) * step]);
    let len = (n_used * step) as f64;
    let output_mean = values().sum::<f64>() / len;
    let output_std = (values()
        .map(|&v| (v - output_mean) * (v - output_mean))
        .sum::<f64>()
        / len)
        .sqrt();
    let (lo, hi) = values().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
        (lo.min(v), hi.max(v))
    });
    let max_abs = lo.abs().max(hi.abs());
    let zero_variance = lo == hi || output_std <= 64.0 * f64::EPSILON * max_abs;
    let second_order = layout.second_order && s2;
    let n_pairs = if second_order { d * (d - 1) / 2 } else { 0 };
    Ok(Prepared {
        y,
        step,
        used,
        dropped,
        n_used,
        n_idx: 3 * d + n_pairs,
        d,
        second_order,
        output_mean,
        output_std,
        zero_variance,
    })
}

impl Prepared<'_> {
    /// The used base rows `range` (positions in `used`), standardised as SALib does
    /// (`(v − mean) / std`, unless the output has zero variance), into `out` column-wise:
    /// `out[c * stride + jj]` is design row `c` of the `jj`-th of them.
    fn standardise(&self, range: std::ops::Range<usize>, out: &mut [f64], stride: usize) {
        let step = self.step;
        // A multiplication by 1/std (within an ulp of the quotient): this runs once per
        // pass group and block, where a division would cost as much as the pass.
        let (mean, inv_std) = if self.zero_variance {
            (0.0, 1.0)
        } else {
            (self.output_mean, 1.0 / self.output_std)
        };
        for (jj, &j) in self.used[range].iter().enumerate() {
            for (c, &v) in self.y[j * step..(j + 1) * step].iter().enumerate() {
                out[c * stride + jj] = (v - mean) * inv_std;
            }
        }
    }

    /// Indices on all used base rows, laid out as in `finish`.
    fn point(&self) -> Vec<f64> {
        let sums = accumulate(self, 1, |_, _, w| w.fill(1.0)).remove(0);
        let mut point = Vec::with_capacity(self.n_idx);
        finish(
            &sums,
            self.n_used as f64,
            self.d,
            self.second_order,
            &mut point,
        );
        point
    }

    /// The result from the point indices and the replicate (bootstrap or RQMC) indices.
    fn result(
        self,
        layout: &SaltelliLayout,
        point: &[f64],
        replicates: &[Vec<f64>],
        intervals: Intervals,
        summarise: impl Fn(f64, &mut [f64]) -> Estimate,
    ) -> SobolResult {
        let d = layout.d;
        let mut column = vec![0.0; replicates.len()];
        let mut estimate = |q: usize| {
            for (c, r) in column.iter_mut().zip(replicates) {
                *c = r[q];
            }
            if replicates.is_empty() {
                Estimate::point(point[q])
            } else {
                summarise(point[q], &mut column)
            }
        };
        let s1 = (0..d).map(&mut estimate).collect();
        let s1_janon = (d..2 * d).map(&mut estimate).collect();
        let st = (2 * d..3 * d).map(&mut estimate).collect();
        let mut s2 = Vec::new();
        let mut q = 3 * d;
        if self.second_order {
            for j in 0..d {
                for k in j + 1..d {
                    s2.push(SecondOrder {
                        j,
                        k,
                        estimate: estimate(q),
                    });
                    q += 1;
                }
            }
        }
        SobolResult {
            s1,
            s1_janon,
            st,
            s2,
            n_used: self.n_used,
            n_dropped: self.dropped.len(),
            dropped: self.dropped,
            zero_variance: self.zero_variance,
            output_mean: self.output_mean,
            output_std: self.output_std,
            intervals: if replicates.len() >= 2 {
                intervals
            } else {
                Intervals::None
            },
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns::{self, points};
    use super::*;
    use std::f64::consts::PI;

    fn eval(design: &[f64], d: usize, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
        design.chunks_exact(d).map(f).collect()
    }

    fn ishigami_run(n: usize, second_order: bool, opts: &SobolOptions) -> SobolResult {
        let layout = SaltelliLayout {
            n,
            d: 3,
            second_order,
        };
        let (a, b) = points::sobol_ab(n, 3, 7, -PI, PI);
        let x = layout.design(&a, &b).unwrap();
        let y = eval(&x, 3, testfns::ishigami);
        sobol(&layout, &y, &vec![true; y.len()], opts).unwrap()
    }

    #[test]
    fn first_and_total_only_equal_the_full_estimates_bit_for_bit() {
        let layout = SaltelliLayout {
            n: 1 << 10,
            d: 3,
            second_order: true,
        };
        let (a, b) = points::sobol_ab(layout.n, 3, 7, -PI, PI);
        let x = layout.design(&a, &b).unwrap();
        let y = eval(&x, 3, testfns::ishigami);
        let mut valid = vec![true; y.len()];
        valid[5] = false; // a dropped base row
        let opts = SobolOptions {
            bootstrap: 30,
            confidence: 0.9,
            seed: 5,
        };
        let bits = |e: &[Estimate]| -> Vec<[u64; 3]> {
            e.iter()
                .map(|e| [e.value.to_bits(), e.ci_low.to_bits(), e.ci_high.to_bits()])
                .collect()
        };
        for (full, part) in [
            (
                sobol(&layout, &y, &valid, &opts).unwrap(),
                sobol_first_total(&layout, &y, &valid, &opts).unwrap(),
            ),
            (
                sobol_replicated(&layout, &y, &valid, 4, 0.9).unwrap(),
                sobol_replicated_first_total(&layout, &y, &valid, 4, 0.9).unwrap(),
            ),
        ] {
            assert_eq!(full.s2.len(), 3);
            assert!(part.s2.is_empty());
            assert_eq!(bits(&full.s1), bits(&part.s1));
            assert_eq!(bits(&full.s1_janon), bits(&part.s1_janon));
            assert_eq!(bits(&full.st), bits(&part.st));
            assert_eq!((full.n_used, full.n_dropped), (part.n_used, part.n_dropped));
        }
    }

    #[test]
    fn ishigami_accuracy_and_bootstrap_coverage() {
        let opts = SobolOptions {
            bootstrap: 100,
            confidence: 0.95,
            seed: 42,
        };
        let r = ishigami_run(1 << 14, true, &opts);
        let (a, b) = (testfns::ISHIGAMI_A, testfns::ISHIGAMI_B);
        let s1 = testfns::ishigami_s1(a, b);
        let st = testfns::ishigami_st(a, b);
        let s13 = testfns::ishigami_s13(a, b);
        let check = |name: &str, e: &Estimate, exact: f64, tol: f64| {
            assert!(
                (e.value - exact).abs() < tol,
                "{name}: {} vs exact {exact}",
                e.value
            );
            assert!(
                e.ci_low <= exact && exact <= e.ci_high,
                "{name}: exact {exact} outside [{}, {}]",
                e.ci_low,
                e.ci_high
            );
            assert!(e.ci_normal_low < e.value && e.value < e.ci_normal_high && e.se > 0.0);
        };
        for i in 0..3 {
            check("S1", &r.s1[i], s1[i], 0.01);
            check("S1 Janon", &r.s1_janon[i], s1[i], 0.01);
            check("ST", &r.st[i], st[i], 0.01);
        }
        check("S13", r.s2(0, 2).unwrap(), s13, 0.01);
        check("S12", r.s2(0, 1).unwrap(), 0.0, 0.01);
        check("S23", r.s2(2, 1).unwrap(), 0.0, 0.01);
        assert_eq!(
            (r.n_used, r.n_dropped, r.zero_variance),
            (1 << 14, 0, false)
        );
    }

    #[test]
    fn g_function_first_and_total_order() {
        let n = 1 << 12;
        let a = testfns::G_FUNCTION_A;
        let layout = SaltelliLayout {
            n,
            d: 6,
            second_order: false,
        };
        let (xa, xb) = points::sobol_ab(n, 6, 3, 0.0, 1.0);
        let x = layout.design(&xa, &xb).unwrap();
        let y = eval(&x, 6, |p| testfns::g_function(p, &a));
        let opts = SobolOptions {
            bootstrap: 0,
            ..SobolOptions::default()
        };
        let r = sobol(&layout, &y, &vec![true; y.len()], &opts).unwrap();
        let (s1, st) = (testfns::g_function_s1(&a), testfns::g_function_st(&a));
        for i in 0..6 {
            assert!(
                (r.s1[i].value - s1[i]).abs() < 0.005,
                "S1[{i}] {} vs {}",
                r.s1[i].value,
                s1[i]
            );
            assert!(
                (r.st[i].value - st[i]).abs() < 0.005,
                "ST[{i}] {} vs {}",
                r.st[i].value,
                st[i]
            );
            assert!(!r.s1[i].has_interval());
        }
        assert!(r.s2.is_empty());
    }

    #[test]
    fn linear_model_shares() {
        let n = 1 << 12;
        let w = [1.0, 2.0, 3.0];
        let layout = SaltelliLayout {
            n,
            d: 3,
            second_order: true,
        };
        let (xa, xb) = points::sobol_ab(n, 3, 11, 0.0, 1.0);
        let x = layout.design(&xa, &xb).unwrap();
        let y = eval(&x, 3, |p| testfns::linear(p, &w));
        let r = sobol(&layout, &y, &vec![true; y.len()], &SobolOptions::default()).unwrap();
        let exact = testfns::linear_indices(&w, &[1.0 / 12.0; 3]);
        for i in 0..3 {
            assert!((r.s1[i].value - exact[i]).abs() < 0.01);
            assert!((r.s1_janon[i].value - exact[i]).abs() < 0.01);
            assert!((r.st[i].value - exact[i]).abs() < 0.01);
        }
        for s in &r.s2 {
            assert!(s.estimate.value.abs() < 0.01);
        }
    }

    #[test]
    fn constant_output_gives_zero_indices_without_nan() {
        let layout = SaltelliLayout {
            n: 64,
            d: 4,
            second_order: true,
        };
        let y = vec![0.1; layout.n_rows()];
        let r = sobol(&layout, &y, &vec![true; y.len()], &SobolOptions::default()).unwrap();
        assert!(r.zero_variance);
        let all: Vec<&Estimate> =
            r.s1.iter()
                .chain(&r.s1_janon)
                .chain(&r.st)
                .chain(r.s2.iter().map(|s| &s.estimate))
                .collect();
        assert_eq!(all.len(), 4 * 3 + 6);
        for e in all {
            for v in [
                e.value,
                e.ci_low,
                e.ci_high,
                e.ci_normal_low,
                e.ci_normal_high,
                e.se,
            ] {
                assert_eq!(v, 0.0);
            }
        }
    }

    #[test]
    fn failed_rows_are_dropped_consistently() {
        let n = 256;
        let layout = SaltelliLayout {
            n,
            d: 3,
            second_order: true,
        };
        let step = layout.step();
        let (xa, xb) = points::sobol_ab(n, 3, 5, -PI, PI);
        let x = layout.design(&xa, &xb).unwrap();
        let clean = eval(&x, 3, testfns::ishigami);
        let mut y = clean.clone();
        let mut valid = vec![true; y.len()];
        y[3 * step + 1] = f64::NAN; // AB_1 of base row 3
        y[10 * step + 3] = f64::INFINITY; // AB_3 of base row 10
        y[17 * step + 2] = f64::NAN; // AB_2 of base row 17
        valid[40 * step + 5] = false; // BA_2 of base row 40
        valid[41 * step] = false; // A of base row 41
        valid[99 * step + step - 1] = false; // B of base row 99
        let bad = [3, 10, 17, 40, 41, 99];
        let opts = SobolOptions {
            bootstrap: 30,
            confidence: 0.9,
            seed: 9,
        };
        let r = sobol(&layout, &y, &valid, &opts).unwrap();
        assert_eq!(r.n_used, n - bad.len());
        assert_eq!(r.n_dropped, bad.len());
        assert_eq!(r.dropped, bad);

        let kept: Vec<f64> = clean
            .chunks_exact(step)
            .enumerate()
            .filter(|(j, _)| !bad.contains(j))
            .flat_map(|(_, rows)| rows.iter().copied())
            .collect();
        let small = SaltelliLayout {
            n: n - bad.len(),
            ..layout
        };
        let r2 = sobol(&small, &kept, &vec![true; kept.len()], &opts).unwrap();
        assert_eq!(r.s1, r2.s1);
        assert_eq!(r.s1_janon, r2.s1_janon);
        assert_eq!(r.st, r2.st);
        assert_eq!(r.s2, r2.s2);
        assert_eq!(
            (r.output_mean, r.output_std),
            (r2.output_mean, r2.output_std)
        );
        assert_eq!((r2.n_used, r2.n_dropped), (n - bad.len(), 0));
        assert!(r.s1.iter().all(|e| e.value.is_finite() && e.se.is_finite()));
    }

    /// `f` run in a rayon pool of `threads` threads.
    fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    #[test]
    fn bootstrap_is_independent_of_thread_count() {
        let opts = SobolOptions {
            bootstrap: 40,
            confidence: 0.95,
            seed: 123,
        };
        // 4099 base rows: two full blocks and a tail of 3 (not a multiple of the lanes);
        // 1, 2 and 3 threads split the 40 replicates into 5, 6 and 6 groups.
        let run = |threads: usize| on_threads(threads, || ishigami_run(4099, true, &opts));
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        assert!(one.s1[0].has_interval());
        // Two replicates on three threads: one of the three groups is empty.
        let two = SobolOptions {
            bootstrap: 2,
            ..opts
        };
        let run_two = |threads: usize| on_threads(threads, || ishigami_run(4099, true, &two));
        assert_eq!(run_two(1), run_two(3));
        // and a different seed changes the intervals
        let other = ishigami_run(4099, true, &SobolOptions { seed: 124, ..opts });
        assert_ne!(one.s1[0].ci_low, other.s1[0].ci_low);
        assert_eq!(one.s1[0].value, other.s1[0].value);
    }

    #[test]
    fn replicated_intervals_are_independent_of_thread_count() {
        // Three blocks (the last of 3 base rows), 5 replicates, some base rows dropped:
        // the passes are grouped by thread, and no grouping may change a bit.
        let layout = SaltelliLayout {
            n: 4099,
            d: 3,
            second_order: true,
        };
        let (a, b) = weyl_ab(layout.n, layout.d);
        let y = eval(&layout.design(&a, &b).unwrap(), layout.d, testfns::ishigami);
        let mut valid = vec![true; y.len()];
        for r in [5, 777, 20_000, 32_000] {
            valid[r] = false;
        }
        let run = |threads: usize| {
            on_threads(threads, || {
                sobol_replicated(&layout, &y, &valid, 5, 0.9).unwrap()
            })
        };
        let one = run(1);
        assert_eq!(one.n_dropped, 4);
        assert!(one.s1[0].has_interval());
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        assert_eq!(one, run(4));
    }

    /// Weyl-sequence design reproducible bit for bit in Python (`scripts/salib_reference.py`).
    fn weyl_ab(n: usize, d: usize) -> (Vec<f64>, Vec<f64>) {
        const PRIMES: [f64; 12] = [2., 3., 5., 7., 11., 13., 17., 19., 23., 29., 31., 37.];
        let unit = |j: usize, c: usize| ((j + 1) as f64 * (PRIMES[c].sqrt() % 1.0)) % 1.0;
        let map = |u: f64| -PI + 2.0 * PI * u;
        let a = (0..n * d).map(|q| map(unit(q / d, q % d))).collect();
        let b = (0..n * d).map(|q| map(unit(q / d, d + q % d))).collect();
        (a, b)
    }

    #[test]
    fn agrees_with_salib_without_bootstrap() {
        // SALib 1.6 sobol.analyze(problem, Y, calc_second_order=True) on the same Y.
        const S1: [f64; 3] = [0.2345891953484755, 0.4982642694799455, -0.0836019957608518];
        const ST: [f64; 3] = [0.2707918334559673, 0.42228659271877567, 0.21675770617761805];
        const S2: [f64; 3] = [
            -0.10142732454914599,
            0.286547291174347,
            -0.02672671840210429,
        ];
        let layout = SaltelliLayout {
            n: 64,
            d: 3,
            second_order: true,
        };
        let (a, b) = weyl_ab(64, 3);
        let x = layout.design(&a, &b).unwrap();
        let y = eval(&x, 3, testfns::ishigami);
        let opts = SobolOptions {
            bootstrap: 0,
            ..SobolOptions::default()
        };
        let r = sobol(&layout, &y, &vec![true; y.len()], &opts).unwrap();
        for i in 0..3 {
            assert!(
                (r.s1[i].value - S1[i]).abs() < 1e-10,
                "S1 {} vs {}",
                r.s1[i].value,
                S1[i]
            );
            assert!(
                (r.st[i].value - ST[i]).abs() < 1e-10,
                "ST {} vs {}",
                r.st[i].value,
                ST[i]
            );
            assert!(
                (r.s2[i].estimate.value - S2[i]).abs() < 1e-10,
                "S2 {} vs {}",
                r.s2[i].estimate.value,
                S2[i]
            );
        }
    }

    #[test]
    fn rejects_bad_arguments() {
        let layout = SaltelliLayout {
            n: 4,
            d: 2,
            second_order: false,
        };
        let y = vec![1.0; 16];
        let ok = vec![true; 16];
        let opts = SobolOptions::default();
        assert!(matches!(
            sobol(&layout, &y[..15], &ok[..15], &opts),
            Err(GsaError::Length { .. })
        ));
        assert!(matches!(
            sobol(
                &layout,
                &y,
                &ok,
                &SobolOptions {
                    confidence: 1.0,
                    ..opts
                }
            ),
            Err(GsaError::InvalidArgument(_))
        ));
        let mut bad = ok.clone();
        bad[0] = false;
        bad[4] = false;
        bad[8] = false;
        assert!(matches!(
            sobol(&layout, &y, &bad, &opts),
            Err(GsaError::NotEnoughSamples { needed: 2, got: 1 })
        ));
        assert_eq!(layout.design(&[0.0; 8], &[1.0; 8]).unwrap().len(), 16 * 2);
        assert!(layout.design(&[0.0; 7], &[1.0; 8]).is_err());
    }
}

#[cfg(test)]
mod coverage {
    //! Interval coverage against exact values, on the designs grouser builds.
    use super::super::testfns;
    use super::*;
    use crate::sampling::cross::{MonteCarloSaltelli, ReplicatedSaltelli};
    use crate::sampling::designs::{Design, SaltelliDesign};

    const A: [f64; 3] = [0.0, 9.0, 99.0];

    fn outputs(design: &dyn Design) -> Vec<f64> {
        let mut x = vec![0.0; design.dim()];
        (0..design.len())
            .map(|i| {
                design.point(i, &mut x);
                testfns::g_function(&x, &A)
            })
            .collect()
    }

    /// (intervals holding the exact value, intervals, mean width, RMS error) of S1 and ST
    /// over `seeds` independent designs.
    fn coverage(seeds: u64, run: impl Fn(u64) -> SobolResult) -> (usize, usize, f64, f64) {
        let (s1, st) = (testfns::g_function_s1(&A), testfns::g_function_st(&A));
        let (mut inside, mut total, mut width, mut err2) = (0, 0, 0.0, 0.0);
        for seed in 0..seeds {
            let r = run(seed);
            for i in 0..3 {
                for (e, exact) in [(&r.s1[i], s1[i]), (&r.st[i], st[i])] {
                    total += 1;
                    inside += usize::from(e.ci_low <= exact && exact <= e.ci_high);
                    width += e.ci_high - e.ci_low;
                    err2 += (e.value - exact).powi(2);
                }
            }
        }
        let n = total as f64;
        (inside, total, width / n, (err2 / n).sqrt())
    }

    #[test]
    fn rqmc_intervals_fit_sobol_designs_and_the_bootstrap_fits_monte_carlo() {
        // G-function a = (0, 9, 99), N = 2^13 base rows, 40 independent designs: 240
        // nominal 95 % intervals of S1 and ST. A proper 95 % interval holds the exact
        // value about 228 times (binomial sd 3.4) and is a few RMS errors wide.
        let n = 1u64 << 13;
        let layout = SaltelliLayout {
            n: n as usize,
            d: 3,
            second_order: false,
        };
        let ok = vec![true; layout.n_rows()];
        let band = 214..=237;

        // Replicated RQMC: 8 independent scramblings of 1024 points each.
        let (inside, total, width, rmse) = coverage(40, |seed| {
            let d = ReplicatedSaltelli::new(n, 3, false, seed, 8).unwrap();
            let r = sobol_replicated(&layout, &outputs(&d), &ok, 8, 0.95).unwrap();
            assert_eq!(r.intervals, Intervals::Replicates { replicates: 8 });
            r
        });
        assert!(
            band.contains(&inside),
            "RQMC: {inside}/{total} exact values inside"
        );
        assert!(
            width < 6.0 * rmse && width > 2.0 * rmse,
            "RQMC: width {width:e} vs RMS error {rmse:e}"
        );

        // The bootstrap over base rows on a Monte Carlo Saltelli design.
        let boot = |seed| SobolOptions {
            bootstrap: 100,
            confidence: 0.95,
            seed,
        };
        let (inside, total, width, rmse) = coverage(40, |seed| {
            let d = MonteCarloSaltelli::new(n, 3, false, seed).unwrap();
            sobol(&layout, &outputs(&d), &ok, &boot(seed)).unwrap()
        });
        assert!(
            band.contains(&inside),
            "Monte Carlo + bootstrap: {inside}/{total} exact values inside"
        );
        assert!(
            width < 6.0 * rmse && width > 2.0 * rmse,
            "Monte Carlo + bootstrap: width {width:e} vs RMS error {rmse:e}"
        );

        // What the replicates replace: the bootstrap on one scrambled Sobol' sequence
        // treats its rows as independent and measures Monte Carlo variance, about a
        // hundred times the actual quasi-random error.
        let (inside, total, width, rmse) = coverage(10, |seed| {
            let d = SaltelliDesign::new(n, 3, false, seed).unwrap();
            sobol(&layout, &outputs(&d), &ok, &boot(seed)).unwrap()
        });
        assert_eq!(inside, total);
        assert!(width > 50.0 * rmse, "{width:e} vs {rmse:e}");
    }

    #[test]
    fn replicated_intervals_drop_failed_rows_per_replicate() {
        let n = 256u64;
        let layout = SaltelliLayout {
            n: n as usize,
            d: 3,
            second_order: true,
        };
        let d = ReplicatedSaltelli::new(n, 3, true, 5, 4).unwrap();
        let y = outputs(&d);
        let mut valid = vec![true; y.len()];
        valid[3 * layout.step() + 2] = false; // base row 3: replicate 3
        let r = sobol_replicated(&layout, &y, &valid, 4, 0.9).unwrap();
        assert_eq!((r.n_used, r.dropped.clone()), (255, vec![3]));
        assert!(
            r.s1.iter()
                .chain(&r.st)
                .all(|e| e.ci_low < e.value && e.value < e.ci_high)
        );
        assert_eq!(r.s2.len(), 3);
        // Too few rows in a replicate, or a single replicate, is an error.
        assert!(sobol_replicated(&layout, &y, &valid, 1, 0.9).is_err());
        assert!(sobol_replicated(&layout, &y, &valid, 200, 0.9).is_err());
    }

    #[test]
    fn a_subsample_whose_a_and_b_rows_do_not_vary_gives_zeros_not_rounding_noise() {
        // A rare two-valued output (a rover getting stuck): a replicate (or bootstrap
        // resample) of 64 base rows whose A and B rows all show the same standardised
        // value c, while an AB_i row differs. Its V = mean(f²) − mean(f)² is rounding noise
        // (here 4ε·c²); it gave ST ~ 1e15 in a bundled study.
        let (n, c, d) = (64.0, -0.0723, 2);
        let mut sums = vec![0.0; N_BASE + PER_INPUT * d];
        sums[SUM_A] = n * c;
        sums[SUM_B] = n * c;
        sums[SUM_A2] = n * c * c * (1.0 + 4.0 * f64::EPSILON);
        sums[SUM_B2] = sums[SUM_A2];
        sums[N_BASE + 1] = 1.0; // Σ (f_A − f_AB1)² of the one differing AB_1 row
        let mut out = Vec::new();
        finish(&sums, n, d, false, &mut out);
        assert_eq!(out, vec![0.0; 3 * d], "{out:?}");
    }
}
