//! Morris elementary-effects screening (μ, μ*, σ) from one-at-a-time trajectories, with an
//! optional seeded bootstrap interval on μ*.

use rand::RngExt;

use super::error::{GsaError, check_len};
use super::stats::{Estimate, check_confidence, replicate_rng, variance};

/// Options of [`morris`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MorrisOptions {
    /// Bootstrap replicates for the μ* interval (trajectories resampled with replacement);
    /// 0 = none.
    pub bootstrap: usize,
    /// Confidence level of the interval, in (0, 1).
    pub confidence: f64,
    /// Seed of the bootstrap streams.
    pub seed: u64,
}

impl Default for MorrisOptions {
    fn default() -> Self {
        Self {
            bootstrap: 1000,
            confidence: 0.95,
            seed: 0,
        }
    }
}

/// Morris screening measures per factor.
#[derive(Debug, Clone, PartialEq)]
pub struct MorrisResult {
    /// Mean of the elementary effects.
    pub mu: Vec<f64>,
    /// Mean of the absolute elementary effects (Campolongo et al. 2007).
    pub mu_star: Vec<f64>,
    /// Standard deviation of the elementary effects (ddof 1, as SALib); `NaN` with a single
    /// used trajectory.
    pub sigma: Vec<f64>,
    /// Number of elementary effects used per factor (one per used trajectory).
    pub n_effects: Vec<usize>,
    /// μ* with its bootstrap interval (`value == mu_star[i]`; intervals `NaN` when
    /// `bootstrap == 0`).
    pub mu_star_ci: Vec<Estimate>,
    /// The elementary effects, `effects[i][t]` for factor `i` and used trajectory `t`.
    pub effects: Vec<Vec<f64>>,
    /// Trajectories used.
    pub n_used: usize,
    /// Trajectories dropped because one of their runs failed.
    pub n_dropped: usize,
    /// Indices of the dropped trajectories, ascending.
    pub dropped: Vec<usize>,
}

/// Morris (1991), *Factorial sampling plans for preliminary computational experiments*,
/// Technometrics 33(2); μ* of Campolongo, Cariboni & Saltelli (2007), *An effective screening
/// design for sensitivity analysis of large models*, EMS 22(10).
///
/// `x` is row-major `(r·(d+1)) x d`, trajectory `t` occupying rows `t(d+1) … t(d+1)+d`, in
/// unit space (so effects are per unit of the normalised input, as in SALib). Each
/// consecutive pair of rows of a trajectory must differ in exactly one factor, and each
/// factor must change exactly once per trajectory; the signed step `Δ` is read from `x`,
/// and `EE = (y_{k+1} − y_k) / Δ` (equal to SALib's `(y(x+Δ) − y(x)) / Δ`). A trajectory
/// with an invalid or non-finite output is dropped from every factor.
pub fn morris(
    x: &[f64],
    y: &[f64],
    valid: &[bool],
    r: usize,
    d: usize,
    opts: &MorrisOptions,
) -> Result<MorrisResult, GsaError> {
    morris_with(x, None, y, valid, r, d, opts)
}

/// Morris with scaled elementary effects (SALib's `scaled=True`, after Sin & Gernaey,
/// ESCAPE 19, 2009): each effect is the derivative estimate in physical units,
/// `(y_hi − y_lo) / (x_hi − x_lo)` with `x` the values passed to the model (`x_phys`, same
/// layout as `x`), times `σ_x / σ_y`, the population standard deviations of that input and
/// of the output over the trajectory's points (0 where `σ_y = 0`, as SALib). Scaled effects
/// compare outputs and inputs of different units; the ranking is that of the plain ones.
pub fn morris_scaled(
    x: &[f64],
    x_phys: &[f64],
    y: &[f64],
    valid: &[bool],
    r: usize,
    d: usize,
    opts: &MorrisOptions,
) -> Result<MorrisResult, GsaError> {
    check_len("x_phys", x.len(), x_phys.len())?;
    morris_with(x, Some(x_phys), y, valid, r, d, opts)
}

fn morris_with(
    x: &[f64],
    x_phys: Option<&[f64]>,
    y: &[f64],
    valid: &[bool],
    r: usize,
    d: usize,
    opts: &MorrisOptions,
) -> Result<MorrisResult, GsaError> {
    if r == 0 || d == 0 {
        return Err(GsaError::InvalidArgument(
            "Morris needs r >= 1 trajectories and d >= 1 factors".into(),
        ));
    }
    let rows = r * (d + 1);
    check_len("x", rows * d, x.len())?;
    check_len("y", rows, y.len())?;
    check_len("valid", rows, valid.len())?;
    check_confidence(opts.confidence)?;
    if !x.iter().all(|v| v.is_finite()) {
        return Err(GsaError::InvalidDesign(
            "x contains non-finite values".into(),
        ));
    }

    let mut effects = vec![Vec::with_capacity(r); d];
    let mut dropped = Vec::new();
    let mut ee = vec![0.0; d];
    let mut seen = vec![false; d];
    for t in 0..r {
        let base = t * (d + 1);
        seen.fill(false);
        for k in 0..d {
            let (r0, r1) = (base + k, base + k + 1);
            let (x0, x1) = (&x[r0 * d..(r0 + 1) * d], &x[r1 * d..(r1 + 1) * d]);
            let mut changed = (0..d).filter(|&c| x0[c] != x1[c]);
            let i = match (changed.next(), changed.next()) {
                (Some(i), None) => i,
                _ => {
                    return Err(GsaError::InvalidDesign(format!(
                        "trajectory {t}, step {k}: exactly one factor must change"
                    )));
                }
            };
            if std::mem::replace(&mut seen[i], true) {
                return Err(GsaError::InvalidDesign(format!(
                    "trajectory {t}: factor {i} changes more than once"
                )));
            }
            ee[i] = match x_phys {
                None => (y[r1] - y[r0]) / (x1[i] - x0[i]),
                Some(p) => {
                    let pop_sd = |v: &mut dyn Iterator<Item = f64>| {
                        let v: Vec<f64> = v.collect();
                        let m = v.iter().sum::<f64>() / v.len() as f64;
                        (v.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / v.len() as f64).sqrt()
                    };
                    let sy = pop_sd(&mut (base..=base + d).map(|q| y[q]));
                    let sx = pop_sd(&mut (base..=base + d).map(|q| p[q * d + i]));
                    let dydx = (y[r1] - y[r0]) / (p[r1 * d + i] - p[r0 * d + i]);
                    if sy != 0.0 { dydx * sx / sy } else { 0.0 }
                }
            };
        }
        let rows_ok = (base..base + d + 1).all(|q| valid[q] && y[q].is_finite());
        if rows_ok && ee.iter().all(|e| e.is_finite()) {
            for (list, &e) in effects.iter_mut().zip(&ee) {
                list.push(e);
            }
        } else {
            dropped.push(t);
        }
    }
    let n_used = r - dropped.len();
    if n_used == 0 {
        return Err(GsaError::NotEnoughSamples { needed: 1, got: 0 });
    }

    let mean_abs = |list: &[f64], idx: &mut dyn Iterator<Item = usize>| {
        let mut s = 0.0;
        let mut c = 0usize;
        for j in idx {
            s += list[j].abs();
            c += 1;
        }
        s / c as f64
    };
    let mut mu = Vec::with_capacity(d);
    let mut mu_star = Vec::with_capacity(d);
    let mut sigma = Vec::with_capacity(d);
    let mut mu_star_ci = Vec::with_capacity(d);
    // One resample of trajectories per replicate, shared by all factors.
    let resamples: Vec<Vec<usize>> = (0..opts.bootstrap)
        .map(|b| {
            let mut rng = replicate_rng(opts.seed, b, 0);
            (0..n_used)
                .map(|_| rng.random_range(0..n_used as u64) as usize)
                .collect()
        })
        .collect();
    for list in &effects {
        let m = list.iter().sum::<f64>() / n_used as f64;
        let ms = mean_abs(list, &mut (0..n_used));
        mu.push(m);
        mu_star.push(ms);
        sigma.push(if n_used > 1 {
            variance(list, 1).sqrt()
        } else {
            f64::NAN
        });
        let mut reps: Vec<f64> = resamples
            .iter()
            .map(|idx| mean_abs(list, &mut idx.iter().copied()))
            .collect();
        mu_star_ci.push(if reps.is_empty() {
            Estimate::point(ms)
        } else {
            Estimate::from_replicates(ms, &mut reps, opts.confidence)
        });
    }
    Ok(MorrisResult {
        mu,
        mu_star,
        sigma,
        n_effects: vec![n_used; d],
        mu_star_ci,
        effects,
        n_used,
        n_dropped: dropped.len(),
        dropped,
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns;
    use super::*;
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    use std::f64::consts::PI;

    /// Morris trajectories on the 4-level grid {0, 1/3, 2/3, 1} with Δ = 2/3 (two levels):
    /// random start levels, random factor order, step +Δ where possible and −Δ otherwise.
    fn trajectories(r: usize, d: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut x = Vec::with_capacity(r * (d + 1) * d);
        for _ in 0..r {
            let mut k: Vec<i32> = (0..d).map(|_| rng.random_range(0..4)).collect();
            let mut order: Vec<usize> = (0..d).collect();
            order.shuffle(&mut rng);
            x.extend(k.iter().map(|&l| f64::from(l) / 3.0));
            for &i in &order {
                k[i] += if k[i] + 2 <= 3 { 2 } else { -2 };
                x.extend(k.iter().map(|&l| f64::from(l) / 3.0));
            }
        }
        x
    }

    fn ishigami_unit(u: &[f64]) -> f64 {
        let p: Vec<f64> = u.iter().map(|v| -PI + 2.0 * PI * v).collect();
        testfns::ishigami(&p)
    }

    #[test]
    fn ishigami_mu_star_2_is_exact() {
        let (r, d) = (50, 3);
        let x = trajectories(r, d, 17);
        let y: Vec<f64> = x.chunks_exact(d).map(ishigami_unit).collect();
        let opts = MorrisOptions {
            bootstrap: 200,
            ..MorrisOptions::default()
        };
        let res = morris(&x, &y, &vec![true; y.len()], r, d, &opts).unwrap();
        // 7 sin² changes by 7·3/4 = 5.25 between the levels, so |EE| = 5.25 / (2/3).
        assert!((res.mu_star[1] - 7.875).abs() < 1e-12, "{}", res.mu_star[1]);
        assert_eq!(res.n_effects, vec![r; 3]);
        assert_eq!((res.n_used, res.n_dropped), (r, 0));
        for i in 0..d {
            let ci = &res.mu_star_ci[i];
            assert_eq!(ci.value, res.mu_star[i]);
            assert!(ci.ci_low <= ci.value && ci.value <= ci.ci_high);
            assert!(res.sigma[i] >= 0.0);
            assert!(res.mu[i].abs() <= res.mu_star[i] + 1e-12);
        }
        // x1 and x3 interact, so their effects vary; x2's |EE| are all equal.
        assert!(res.sigma[2] > 1.0);
        assert!(res.mu_star_ci[1].se < 1e-12);
    }

    #[test]
    fn scaled_effects_are_dimensionless_and_match_a_linear_model() {
        let (r, d) = (30, 3);
        let x = trajectories(r, d, 5);
        // Physical inputs: x_phys = 2 + 10 u (so Δx_phys = 10 Δu); y = 3 x1 - x2 + 0 x3.
        let xp: Vec<f64> = x.iter().map(|u| 2.0 + 10.0 * u).collect();
        let y: Vec<f64> = xp.chunks_exact(d).map(|p| 3.0 * p[0] - p[1]).collect();
        let valid = vec![true; y.len()];
        let o = MorrisOptions {
            bootstrap: 0,
            ..MorrisOptions::default()
        };
        let a = morris_scaled(&x, &xp, &y, &valid, r, d, &o).unwrap();
        // Rescaling the output or an input leaves scaled effects unchanged.
        let y2: Vec<f64> = y.iter().map(|v| -4.0e3 * v + 7.0).collect();
        let b = morris_scaled(&x, &xp, &y2, &valid, r, d, &o).unwrap();
        let xp3: Vec<f64> = xp.iter().map(|v| 1e-3 * v).collect();
        let c = morris_scaled(&x, &xp3, &y, &valid, r, d, &o).unwrap();
        for i in 0..d {
            assert!((a.mu_star[i] - b.mu_star[i]).abs() < 1e-9 * (1.0 + a.mu_star[i]));
            assert!((a.mu_star[i] - c.mu_star[i]).abs() < 1e-9 * (1.0 + a.mu_star[i]));
            assert!((a.mu[i] + b.mu[i]).abs() < 1e-9 * (1.0 + a.mu_star[i]));
        }
        // Per trajectory, EE_i = β_i σ_xi / σ_y: x3 has no effect, x1's is 3 x2's (in |EE|,
        // since x1 and x2 move by the same Δ in the same trajectories).
        assert_eq!(a.mu_star[2], 0.0);
        for t in 0..r {
            let e = (a.effects[0][t] / a.effects[1][t]) / (-3.0);
            let sx = |i: usize| {
                let v: Vec<f64> = (0..=d).map(|q| xp[(t * (d + 1) + q) * d + i]).collect();
                let m = v.iter().sum::<f64>() / v.len() as f64;
                v.iter().map(|a| (a - m).powi(2)).sum::<f64>().sqrt()
            };
            assert!((e - sx(0) / sx(1)).abs() < 1e-9, "trajectory {t}");
        }
    }

    #[test]
    fn agrees_with_salib() {
        // SALib 1.6 morris.analyze(problem, X, Y, num_levels=4) on the same deterministic
        // design (scripts/salib_reference.py).
        const MU: [f64; 3] = [
            8.953813332259728,
            -2.3092638912203257e-15,
            -4.999036882666493,
        ];
        const MU_STAR: [f64; 3] = [8.953813332259728, 7.875, 4.999036882666495];
        const SIGMA: [f64; 3] = [6.453728864547992, 8.300978857941995, 6.45372886454799];
        let (r, d) = (10, 3);
        let mut x = Vec::new();
        for t in 0..r {
            let mut k: Vec<i32> = (0..d).map(|c| ((t * 7 + c * 3) % 4) as i32).collect();
            x.extend(k.iter().map(|&l| f64::from(l) / 3.0));
            for s in 0..d {
                let i = (s + t) % d;
                k[i] += if k[i] + 2 <= 3 { 2 } else { -2 };
                x.extend(k.iter().map(|&l| f64::from(l) / 3.0));
            }
        }
        let y: Vec<f64> = x.chunks_exact(d).map(ishigami_unit).collect();
        let opts = MorrisOptions {
            bootstrap: 0,
            ..MorrisOptions::default()
        };
        let res = morris(&x, &y, &vec![true; y.len()], r, d, &opts).unwrap();
        for i in 0..d {
            assert!(
                (res.mu[i] - MU[i]).abs() < 1e-10,
                "mu {} vs {}",
                res.mu[i],
                MU[i]
            );
            assert!((res.mu_star[i] - MU_STAR[i]).abs() < 1e-10);
            assert!((res.sigma[i] - SIGMA[i]).abs() < 1e-10);
            assert!(!res.mu_star_ci[i].has_interval());
        }
    }

    #[test]
    fn failed_trajectories_are_dropped() {
        let (r, d) = (20, 3);
        let x = trajectories(r, d, 3);
        let mut y: Vec<f64> = x.chunks_exact(d).map(ishigami_unit).collect();
        let mut valid = vec![true; y.len()];
        y[5 * (d + 1) + 2] = f64::NAN;
        valid[11 * (d + 1)] = false;
        let opts = MorrisOptions {
            bootstrap: 0,
            ..MorrisOptions::default()
        };
        let res = morris(&x, &y, &valid, r, d, &opts).unwrap();
        assert_eq!(res.dropped, vec![5, 11]);
        assert_eq!(res.n_effects, vec![r - 2; 3]);
        // equal to a run without those trajectories
        let keep = |t: &usize| *t != 5 && *t != 11;
        let rows = d + 1;
        let x2: Vec<f64> = (0..r)
            .filter(keep)
            .flat_map(|t| x[t * rows * d..(t + 1) * rows * d].iter().copied())
            .collect();
        let y2: Vec<f64> = (0..r)
            .filter(keep)
            .flat_map(|t| y[t * rows..(t + 1) * rows].iter().copied())
            .collect();
        let res2 = morris(&x2, &y2, &vec![true; y2.len()], r - 2, d, &opts).unwrap();
        assert_eq!(
            (res.mu.clone(), res.mu_star.clone(), res.sigma.clone()),
            (res2.mu, res2.mu_star, res2.sigma)
        );
    }

    #[test]
    fn rejects_non_trajectory_designs() {
        let d = 2;
        // second step changes both factors
        let x = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
        let y = [0.0, 1.0, 2.0];
        let opts = MorrisOptions::default();
        assert!(matches!(
            morris(&x, &y, &[true; 3], 1, d, &opts),
            Err(GsaError::InvalidDesign(_))
        ));
        // factor 0 changes twice
        let x = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        assert!(matches!(
            morris(&x, &y, &[true; 3], 1, d, &opts),
            Err(GsaError::InvalidDesign(_))
        ));
        assert!(matches!(
            morris(&x[..5], &y, &[true; 3], 1, d, &opts),
            Err(GsaError::Length { .. })
        ));
    }
}
