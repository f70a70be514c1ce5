//! Rank statistics for comparing sensitivity rankings: average ranks with ties, Spearman ρ,
//! Kendall τ-b, ranking by |value| and top-k overlap.

use super::error::{GsaError, check_len};
use super::stats::pearson;

use std::cmp::Ordering;

/// Numeric order with `-0.0 == 0.0`; `NaN`s are equal to each other and greater than
/// every number (a total preorder, safe for sorting).
fn numeric_cmp(a: f64, b: f64) -> Ordering {
    a.partial_cmp(&b)
        .unwrap_or_else(|| a.is_nan().cmp(&b.is_nan()))
}

/// 1-based ranks with ties given their average rank (`scipy.stats.rankdata` "average").
/// `NaN`s rank last (and tie with each other).
pub fn average_ranks(x: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| numeric_cmp(x[a], x[b]));
    let mut ranks = vec![0.0; x.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && numeric_cmp(x[order[end]], x[order[start]]).is_eq() {
            end += 1;
        }
        // positions start..end (0-based) share the mean of ranks start+1 ..= end
        let avg = (start + end + 1) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = avg;
        }
        start = end;
    }
    ranks
}

fn check_pair(a: &[f64], b: &[f64]) -> Result<(), GsaError> {
    check_len("second ranking", a.len(), b.len())?;
    if a.len() < 2 {
        return Err(GsaError::NotEnoughSamples {
            needed: 2,
            got: a.len(),
        });
    }
    if !a.iter().chain(b).all(|v| v.is_finite()) {
        return Err(GsaError::InvalidArgument(
            "rank statistics need finite values".into(),
        ));
    }
    Ok(())
}

/// Spearman's ρ (Spearman 1904, *The proof and measurement of association between two
/// things*, Am. J. Psychol. 15): Pearson correlation of the average ranks. Fails if either input is
/// constant.
pub fn spearman(a: &[f64], b: &[f64]) -> Result<f64, GsaError> {
    check_pair(a, b)?;
    pearson(&average_ranks(a), &average_ranks(b))
        .ok_or_else(|| GsaError::Degenerate("Spearman correlation of a constant vector".into()))
}

/// Kendall's τ-b, `(n_c − n_d) / √((n_0 − n_1)(n_0 − n_2))` with tie corrections
/// (Kendall 1945, *The treatment of ties in ranking problems*, Biometrika 33); O(n²), meant for rankings of factors. Fails if either input is constant.
pub fn kendall_tau_b(a: &[f64], b: &[f64]) -> Result<f64, GsaError> {
    check_pair(a, b)?;
    let n = a.len();
    let (mut concordant, mut discordant) = (0i64, 0i64);
    let (mut ties_a, mut ties_b) = (0i64, 0i64);
    for i in 0..n {
        for j in i + 1..n {
            let da = (a[i] - a[j]).partial_cmp(&0.0).map_or(0, |o| o as i64);
            let db = (b[i] - b[j]).partial_cmp(&0.0).map_or(0, |o| o as i64);
            match (da, db) {
                (0, 0) => {
                    ties_a += 1;
                    ties_b += 1;
                }
                (0, _) => ties_a += 1,
                (_, 0) => ties_b += 1,
                _ if da == db => concordant += 1,
                _ => discordant += 1,
            }
        }
    }
    let n0 = (n * (n - 1) / 2) as i64;
    let denom = ((n0 - ties_a) as f64 * (n0 - ties_b) as f64).sqrt();
    if denom > 0.0 {
        Ok((concordant - discordant) as f64 / denom)
    } else {
        Err(GsaError::Degenerate(
            "Kendall tau of a constant vector".into(),
        ))
    }
}

/// Indices ordered by decreasing `|value|` (most important first); ties keep index order,
/// `NaN`s come last.
pub fn rank_by_abs_desc(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (values[i].abs(), values[j].abs());
        match (a.is_nan(), b.is_nan()) {
            (false, false) => numeric_cmp(b, a),
            (x, y) => x.cmp(&y),
        }
    });
    order
}

/// `|top_k(a) ∩ top_k(b)| / k`, top sets by decreasing `|value|` ([`rank_by_abs_desc`]).
pub fn top_k_overlap(a: &[f64], b: &[f64], k: usize) -> Result<f64, GsaError> {
    check_len("second ranking", a.len(), b.len())?;
    if k == 0 || k > a.len() {
        return Err(GsaError::InvalidArgument(format!(
            "k must be in 1..={}, got {k}",
            a.len()
        )));
    }
    let ta = &rank_by_abs_desc(a)[..k];
    let tb = &rank_by_abs_desc(b)[..k];
    Ok(ta.iter().filter(|i| tb.contains(i)).count() as f64 / k as f64)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn ranks_with_ties() {
        assert_eq!(
            average_ranks(&[10.0, 20.0, 10.0, 5.0]),
            vec![2.5, 4.0, 2.5, 1.0]
        );
        assert_eq!(average_ranks(&[3.0, 3.0, 3.0]), vec![2.0, 2.0, 2.0]);
        assert_eq!(
            average_ranks(&[0.0, -0.0, f64::NAN, -1.0]),
            vec![2.5, 2.5, 4.0, 1.0]
        );
    }

    #[test]
    fn spearman_hand_examples() {
        // d = rank differences (0, 0, -2, 1, 1): ρ = 1 − 6·6 / (5·24) = 0.7
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [1.0, 2.0, 5.0, 3.0, 4.0];
        assert!((spearman(&a, &b).unwrap() - 0.7).abs() < 1e-15);
        assert!((spearman(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-15);
        // with ties: ranks a = (1, 2.5, 2.5, 4), b = (1, 2, 3, 4):
        // cov = 4.5 / 4 … ρ = 4.5 / √(4.5 · 5) = 0.948683…
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 4.5 / (4.5f64 * 5.0).sqrt()).abs() < 1e-15);
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_err());
    }

    #[test]
    fn kendall_hand_examples() {
        // pairs of (1,2,3,4,5) vs (3,4,1,2,5): discordant (1,3),(1,4),(2,3),(2,4) → 6 − 4
        let t = kendall_tau_b(&[1.0, 2.0, 3.0, 4.0, 5.0], &[3.0, 4.0, 1.0, 2.0, 5.0]).unwrap();
        assert!((t - 0.2).abs() < 1e-15);
        // ties: a = (1, 2, 2, 3), b = (1, 2, 3, 4): n0 = 6, n1 = 1, n2 = 0, nc = 5, nd = 0
        let t = kendall_tau_b(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((t - 5.0 / 30f64.sqrt()).abs() < 1e-15);
        assert!(kendall_tau_b(&[2.0; 3], &[1.0, 2.0, 3.0]).is_err());
    }

    #[test]
    fn top_k_and_abs_ranking() {
        let a = [0.1, -0.9, 0.5, 0.0];
        let b = [0.6, 0.7, 0.01, 0.2];
        assert_eq!(rank_by_abs_desc(&a), vec![1, 2, 0, 3]);
        assert_eq!(top_k_overlap(&a, &b, 2).unwrap(), 0.5);
        assert_eq!(top_k_overlap(&a, &b, 4).unwrap(), 1.0);
        assert_eq!(rank_by_abs_desc(&[f64::NAN, 1.0, -2.0]), vec![2, 1, 0]);
        assert!(top_k_overlap(&a, &b, 5).is_err());
    }
}
