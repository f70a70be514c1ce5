//! Saltelli cross-matrix designs on other base sequences than one scrambled Sobol'
//! sequence: replicated randomised QMC (R independently scrambled Sobol' sequences,
//! interleaved base row by base row) and Monte Carlo base points.
//!
//! Both keep the row layout of [`SaltelliDesign`] (SALib's `saltelli.sample`): base row
//! `j` occupies rows `j*step .. (j+1)*step` as `A_j, AB_0 .. AB_{d-1}, [BA_0 ..
//! BA_{d-1}], B_j`. What changes is where base point `j` comes from, and with it which
//! confidence intervals are honest:
//!
//! - [`ReplicatedSaltelli`]: base row `j` is point `j / R` of replicate `r = j % R`, and
//!   replicate `r` is the [`SaltelliDesign`] of seed [`replicate_seed`]`(seed, r)` — an
//!   independent Owen scrambling of the same Sobol' sequence. The replicate estimates
//!   are independent and identically distributed, so their spread gives a confidence
//!   interval for the quasi-random error (Owen 1997; L'Ecuyer & Lemieux 2002), where a
//!   bootstrap over rows would measure the much larger Monte Carlo variance. Because the
//!   replicates are interleaved, the first `R·m` base rows hold the first `m` points of
//!   every replicate: nested prefixes stay valid designs (for convergence studies), and
//!   with `m` a power of two each replicate's prefix is a net.
//! - [`MonteCarloSaltelli`]: base point `j` is row `j` of [`MonteCarlo`] in `2d`
//!   dimensions (`A_j` its first `d` coordinates, `B_j` the last `d`). Base rows are
//!   independent, so the bootstrap over base rows is the matching interval.
//!
//! The replicates are built only through [`SaltelliDesign::new`] with a different seed
//! each, so they follow whatever "seed → scrambling" the Sobol' generator implements.

use super::designs::{Block, Design, DesignError, MAX_SOBOL_DIMS, MonteCarlo, SaltelliDesign};

/// Seed of replicate `r` of a replicated design with study seed `seed`: SplitMix64
/// (Steele, Lea & Flood 2014) of `seed` and `r`, so that nearby seeds and replicates give
/// unrelated scramblings.
pub fn replicate_seed(seed: u64, r: u32) -> u64 {
    let mut z = seed
        .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(u64::from(r) + 1))
        .wrapping_add(0x5851_F42D_4C95_7F2D);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Replicated randomised QMC Saltelli design: `replicates` independent scramblings of
/// the Sobol' sequence, interleaved (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplicatedSaltelli {
    reps: Vec<SaltelliDesign>,
    /// Base rows in total (`replicates · per_replicate`).
    n: u64,
    d: usize,
}

impl ReplicatedSaltelli {
    /// `n` base rows in total, split into `replicates >= 2` replicates of `n / replicates`
    /// base rows each (`n` must be a multiple of `replicates`).
    ///
    /// Reference: Owen, "Scrambled net variance for integrals of smooth functions", Ann.
    /// Statist. 25 (1997); L'Ecuyer & Lemieux, "Recent advances in randomized quasi-Monte
    /// Carlo methods" (2002), section 2.
    pub fn new(
        n: u64,
        d: usize,
        second_order: bool,
        seed: u64,
        replicates: u32,
    ) -> Result<Self, DesignError> {
        if replicates < 2 {
            return Err(DesignError::Replicates {
                got: replicates,
                n,
                reason: "at least 2 replicates are needed for an interval",
            });
        }
        if n == 0 || !n.is_multiple_of(u64::from(replicates)) {
            return Err(DesignError::Replicates {
                got: replicates,
                n,
                reason: "n must be a positive multiple of the number of replicates",
            });
        }
        let per = n / u64::from(replicates);
        let reps = (0..replicates)
            .map(|r| SaltelliDesign::new(per, d, second_order, replicate_seed(seed, r)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { reps, n, d })
    }

    /// Number of replicates R.
    pub fn replicates(&self) -> u32 {
        self.reps.len() as u32
    }

    /// Base rows per replicate.
    pub fn per_replicate(&self) -> u64 {
        self.reps[0].base_rows()
    }

    /// Rows per base row (`d + 2`, or `2d + 2` with second order).
    pub fn rows_per_base(&self) -> u64 {
        self.reps[0].rows_per_base()
    }

    /// Replicate of base row `base`: `base % R`.
    pub fn replicate_of(&self, base: u64) -> u32 {
        (base % self.reps.len() as u64) as u32
    }
}

impl Design for ReplicatedSaltelli {
    fn len(&self) -> u64 {
        self.n * self.rows_per_base()
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Row `k` of base row `j` is row `(j / R)·step + k` of replicate `j % R`.
    fn point(&self, index: u64, out: &mut [f64]) {
        assert!(
            index < self.len(),
            "saltelli_rqmc: row {index} out of range"
        );
        let step = self.rows_per_base();
        let (base, k) = (index / step, index % step);
        let r = self.reps.len() as u64;
        self.reps[(base % r) as usize].point((base / r) * step + k, out);
    }
    fn block(&self, index: u64) -> Block {
        assert!(
            index < self.len(),
            "saltelli_rqmc: row {index} out of range"
        );
        self.reps[0].block(index % self.rows_per_base())
    }
    fn name(&self) -> &'static str {
        "saltelli_rqmc"
    }
}

/// Saltelli design on Monte Carlo base points (independent base rows).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MonteCarloSaltelli {
    base: MonteCarlo,
    /// One-base-row layout, for the block of a row.
    layout: SaltelliDesign,
    n: u64,
    d: usize,
}

impl MonteCarloSaltelli {
    /// `n` base rows, `d <= 128` inputs; base point `j` is row `j` of
    /// `MonteCarlo::new(n, 2d, seed)`.
    ///
    /// Reference: Saltelli et al., CPC 181 (2010), with the crude Monte Carlo base sample
    /// of their section 3.
    pub fn new(n: u64, d: usize, second_order: bool, seed: u64) -> Result<Self, DesignError> {
        if 2 * d > MAX_SOBOL_DIMS {
            return Err(DesignError::TooManyDims {
                design: "saltelli",
                max: MAX_SOBOL_DIMS / 2,
                got: d,
                fix: "reduce the number of varied inputs",
            });
        }
        let base = MonteCarlo::new(n, 2 * d, seed)?;
        let layout = SaltelliDesign::new(1, d, second_order, seed)?;
        Ok(Self { base, layout, n, d })
    }

    /// Rows per base row (`d + 2`, or `2d + 2` with second order).
    pub fn rows_per_base(&self) -> u64 {
        self.layout.rows_per_base()
    }
}

impl Design for MonteCarloSaltelli {
    fn len(&self) -> u64 {
        self.n * self.rows_per_base()
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Columns of `A_j` (coordinates `0..d` of Monte Carlo row `j`) or `B_j` (`d..2d`).
    fn point(&self, index: u64, out: &mut [f64]) {
        assert!(index < self.len(), "saltelli_mc: row {index} out of range");
        assert_eq!(
            out.len(),
            self.d,
            "saltelli_mc: output slice has the wrong length"
        );
        let step = self.rows_per_base();
        let mut ab = [0.0; MAX_SOBOL_DIMS];
        let ab = &mut ab[..2 * self.d];
        self.base.point(index / step, ab);
        self.layout.block(index % step).mix_saltelli(ab, out);
    }
    fn block(&self, index: u64) -> Block {
        assert!(index < self.len(), "saltelli_mc: row {index} out of range");
        self.layout.block(index % self.rows_per_base())
    }
    fn name(&self) -> &'static str {
        "saltelli_mc"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(d: &dyn Design, i: u64) -> Vec<f64> {
        let mut x = vec![0.0; d.dim()];
        d.point(i, &mut x);
        x
    }

    #[test]
    fn replicates_are_interleaved_independent_scramblings() {
        let (n, d, r) = (64u64, 3usize, 4u32);
        let rep = ReplicatedSaltelli::new(n, d, true, 11, r).unwrap();
        let step = rep.rows_per_base();
        assert_eq!(rep.len(), n * step);
        assert_eq!(rep.per_replicate(), 16);
        for k in 0..r {
            let alone = SaltelliDesign::new(16, d, true, replicate_seed(11, k)).unwrap();
            for j in 0..16u64 {
                for c in 0..step {
                    let i = (j * u64::from(r) + u64::from(k)) * step + c;
                    assert_eq!(row(&rep, i), row(&alone, j * step + c));
                    assert_eq!(rep.block(i), alone.block(c));
                }
            }
        }
        // Different replicates are different scramblings.
        assert_ne!(row(&rep, 0), row(&rep, step));
        // Each replicate's A column is stratified: its 16 points fill the 16 cells of
        // [0, 1) once (a (0, 4, 1)-net), for every column.
        for k in 0..u64::from(r) {
            for c in 0..d {
                let mut cells: Vec<u64> = (0..16u64)
                    .map(|j| (row(&rep, (j * u64::from(r) + k) * step)[c] * 16.0) as u64)
                    .collect();
                cells.sort();
                assert_eq!(cells, (0..16).collect::<Vec<_>>());
            }
        }
        // Seeds of different replicates and of nearby study seeds differ.
        let mut seeds: Vec<u64> = (0..64)
            .flat_map(|s| (0..16).map(move |k| replicate_seed(s, k)))
            .collect();
        seeds.sort();
        seeds.dedup();
        assert_eq!(seeds.len(), 64 * 16);
    }

    #[test]
    fn replicated_design_rejects_bad_counts() {
        assert!(ReplicatedSaltelli::new(64, 3, false, 0, 1).is_err());
        let e = ReplicatedSaltelli::new(60, 3, false, 0, 8).unwrap_err();
        assert!(e.to_string().contains("multiple"), "{e}");
    }

    #[test]
    fn monte_carlo_saltelli_takes_columns_from_a_and_b() {
        let (n, d) = (5u64, 3usize);
        let mc = MonteCarloSaltelli::new(n, d, true, 4).unwrap();
        let base = MonteCarlo::new(n, 2 * d, 4).unwrap();
        let step = mc.rows_per_base();
        for j in 0..n {
            let ab = row(&base, j);
            let (a, b) = (&ab[..d], &ab[d..]);
            assert_eq!(row(&mc, j * step), a);
            assert_eq!(row(&mc, j * step + step - 1), b);
            for i in 0..d {
                let mut want = a.to_vec();
                want[i] = b[i];
                assert_eq!(row(&mc, j * step + 1 + i as u64), want);
                let mut want = b.to_vec();
                want[i] = a[i];
                assert_eq!(row(&mc, j * step + 1 + (d + i) as u64), want);
            }
        }
        assert_eq!(mc.block(step - 1), Block::B);
    }
}
