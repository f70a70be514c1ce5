//! Parameter studies on exact values: full-factorial grids in any number of dimensions
//! (Dakota's multidim parameter study), explicit lists of points (Dakota's list parameter
//! study), and grid levels computed in exact decimal arithmetic, so that a grid from 0 to
//! 0.95 in 96 points holds exactly the doubles nearest to 0, 0.01, ..., 0.95 (0.1 is 0.1,
//! not 0.09999999999999999) and a grid of integers holds integers.
//!
//! The designs give unit coordinates like every design (level k of n at `grid_value(k, n)`);
//! the study maps a coordinate back to its level index and takes the level's exact value.

use super::designs::{Block, Design, DesignError, grid_value};

/// Full-factorial grid over `counts[i]` levels per dimension, row-major with the first
/// dimension slowest: row `((k0·n1 + k1)·n2 + k2)…` is `(grid_value(k0, n0), …)`.
#[derive(Debug, Clone)]
pub struct GridN {
    counts: Vec<u64>,
    len: u64,
}

impl GridN {
    /// A grid with `counts[i] >= 1` levels in dimension i (at least one dimension).
    pub fn new(counts: &[u64]) -> Result<GridN, DesignError> {
        if counts.is_empty() || counts.contains(&0) {
            return Err(DesignError::Zero {
                what: "grid points per dimension",
            });
        }
        let len = counts
            .iter()
            .try_fold(1u64, |a, &c| a.checked_mul(c))
            .ok_or(DesignError::Overflow { design: "grid" })?;
        Ok(GridN {
            counts: counts.to_vec(),
            len,
        })
    }

    /// The level index of row `index` in every dimension.
    pub fn levels(&self, index: u64, out: &mut [u64]) {
        let mut r = index;
        for (o, &c) in out.iter_mut().zip(&self.counts).rev() {
            *o = r % c;
            r /= c;
        }
    }
}

impl Design for GridN {
    fn len(&self) -> u64 {
        self.len
    }
    fn dim(&self) -> usize {
        self.counts.len()
    }
    fn point(&self, index: u64, out: &mut [f64]) {
        assert!(index < self.len, "grid: row {index} out of range");
        let mut r = index;
        for (o, &c) in out.iter_mut().zip(&self.counts).rev() {
            *o = grid_value(r % c, c);
            r /= c;
        }
    }
    fn block(&self, _index: u64) -> Block {
        Block::Grid
    }
    fn name(&self) -> &'static str {
        "grid"
    }
}

/// An explicit list of `n` points over `d` inputs: row i takes value i of every input's
/// list; every coordinate of row i is `grid_value(i, n)`.
#[derive(Debug, Clone)]
pub struct ListDesign {
    n: u64,
    d: usize,
}

impl ListDesign {
    pub fn new(n: u64, d: usize) -> Result<ListDesign, DesignError> {
        if n == 0 {
            return Err(DesignError::Zero {
                what: "list length",
            });
        }
        Ok(ListDesign { n, d })
    }
}

impl Design for ListDesign {
    fn len(&self) -> u64 {
        self.n
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn point(&self, index: u64, out: &mut [f64]) {
        assert!(index < self.n, "list: row {index} out of range");
        out.fill(grid_value(index, self.n));
    }
    fn block(&self, _index: u64) -> Block {
        Block::Grid
    }
    fn name(&self) -> &'static str {
        "list"
    }
}

/// The level index of unit coordinate `u` on a grid of `n` levels (the inverse of
/// `grid_value`).
pub fn level_index(u: f64, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    ((u * (n - 1) as f64).round().max(0.0) as usize).min(n - 1)
}

/// A finite double as an exact decimal `m · 10^e`, from its shortest round-trip digits
/// (the digits a user wrote: 0.95 is 95·10⁻²).
fn decimal(v: f64) -> Option<(i128, i32)> {
    let s = format!("{v:e}");
    let (mant, exp) = s.split_once('e')?;
    let exp: i32 = exp.parse().ok()?;
    let neg = mant.starts_with('-');
    let mant = mant.trim_start_matches('-');
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let digits = format!("{int}{frac}");
    let m: i128 = digits.parse().ok()?;
    Some((if neg { -m } else { m }, exp - frac.len() as i32))
}

/// The double nearest to `num / den · 10^exp` (den > 0), correctly rounded: the quotient is
/// written out as a decimal with enough digits (exactly, or 60 significant digits and a
/// sticky non-zero digit) and parsed by Rust's correctly rounded parser.
fn nearest(num: i128, den: i128, exp: i32) -> f64 {
    let neg = num < 0;
    let mut n = num.unsigned_abs();
    let d = den as u128;
    let q = n / d;
    n %= d;
    let mut digits = q.to_string();
    let mut frac = String::new();
    let mut significant = if q == 0 { 0 } else { digits.len() };
    while n != 0 && significant < 60 {
        n *= 10;
        let digit = n / d;
        n %= d;
        frac.push(char::from(b'0' + digit as u8));
        if significant > 0 || digit != 0 {
            significant += 1;
        }
    }
    if n != 0 {
        frac.push('1'); // sticky: strictly above the truncated value
    }
    if !frac.is_empty() {
        digits = format!("{digits}.{frac}");
    }
    let v: f64 = format!("{digits}e{exp}").parse().unwrap_or(f64::NAN);
    if neg { -v } else { v }
}

/// `n >= 2` evenly spaced levels from `low` to `high`, both included, each the double
/// nearest to the exact decimal value `low + k·(high − low)/(n − 1)` of the bounds as
/// written. Falls back to the floating-point formula when the bounds' decimal forms are
/// too far apart in magnitude for 128-bit integers.
pub fn decimal_levels(low: f64, high: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![low];
    }
    let float = || -> Vec<f64> {
        (0..n)
            .map(|k| match k {
                0 => low,
                k if k == n - 1 => high,
                k => low + (high - low) * k as f64 / (n - 1) as f64,
            })
            .collect()
    };
    let (Some((ml, el)), Some((mh, eh))) = (decimal(low), decimal(high)) else {
        return float();
    };
    let e = el.min(eh);
    let scale = |m: i128, ex: i32| -> Option<i128> {
        10i128
            .checked_pow(u32::try_from(ex - e).ok()?)
            .and_then(|p| m.checked_mul(p))
    };
    let (Some(a), Some(b)) = (scale(ml, el), scale(mh, eh)) else {
        return float();
    };
    let steps = (n - 1) as i128;
    let mut out = Vec::with_capacity(n);
    for k in 0..n as i128 {
        let Some(num) = a
            .checked_mul(steps - k)
            .and_then(|x| b.checked_mul(k).and_then(|y| x.checked_add(y)))
        else {
            return float();
        };
        out.push(nearest(num, steps, e));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> f64 {
        s.parse().unwrap()
    }

    #[test]
    fn decimal_grids_hold_the_values_as_written() {
        let s = decimal_levels(0.0, 0.95, 96);
        assert_eq!(s[10], 0.1);
        assert_eq!(s[0], 0.0);
        assert_eq!(s[95], 0.95);
        for (k, v) in s.iter().enumerate() {
            assert_eq!(*v, p(&format!("0.{k:02}")), "level {k}");
        }
        let a1 = decimal_levels(-1.0, 1.0, 201);
        for (k, v) in a1.iter().enumerate() {
            let want = (k as i64 - 100) as f64 / 100.0; // exact: correctly rounded division
            assert_eq!(*v, want, "a1 level {k}");
        }
        let ng = decimal_levels(1.0, 60.0, 60);
        assert!(ng.iter().enumerate().all(|(k, v)| *v == (k + 1) as f64));
        let th = decimal_levels(0.05, 0.25, 41);
        assert_eq!(th[7], 0.085);
        assert_eq!(th[40], 0.25);
        // A step that is not a finite decimal: the correctly rounded thirds.
        let t = decimal_levels(0.0, 1.0, 4);
        assert_eq!(t, vec![0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
        let m = decimal_levels(-1.0, 3.0, 81);
        assert_eq!(m[20], 0.0);
        assert_eq!(m[21], 0.05);
        // Extreme magnitudes fall back to floating point, endpoints still exact.
        let x = decimal_levels(1e-300, 1e300, 3);
        assert_eq!((x[0], x[2]), (1e-300, 1e300));
    }

    #[test]
    fn grid_rows_are_row_major_and_invert_to_their_levels() {
        let g = GridN::new(&[3, 4, 2]).unwrap();
        assert_eq!(g.len(), 24);
        let mut lv = [0u64; 3];
        let mut u = [0.0; 3];
        for i in 0..24 {
            g.levels(i, &mut lv);
            assert_eq!(lv[0] * 8 + lv[1] * 2 + lv[2], i);
            g.point(i, &mut u);
            for (d, n) in [3usize, 4, 2].iter().enumerate() {
                assert_eq!(level_index(u[d], *n), lv[d] as usize);
            }
        }
        // The same coordinates as the 1-D and 2-D grids.
        let g2 = GridN::new(&[5, 7]).unwrap();
        let old = super::super::designs::Grid2::new(5, 7).unwrap();
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        for i in 0..35 {
            g2.point(i, &mut a);
            old.point(i, &mut b);
            assert_eq!(a, b);
        }
        assert!(GridN::new(&[]).is_err());
        assert!(GridN::new(&[u64::MAX, 3]).is_err());
        let l = ListDesign::new(5, 2).unwrap();
        let mut x = [0.0; 2];
        l.point(3, &mut x);
        assert_eq!(level_index(x[0], 5), 3);
        assert_eq!(x[0], x[1]);
    }
}
