//! Lazy sampling designs on the open unit hypercube: Monte Carlo, Latin hypercube, Sobol', Saltelli, grids, Morris.
//!
//! Every design computes row `index` from `(parameters, seed, index)` alone:
//! nothing is stored per row, so memory does not grow with the number of rows
//! and a row is identical whichever thread asks for it and in whatever order.
//! Coordinates are strictly inside `(0, 1)` so that they can be mapped through
//! [`Distribution::quantile`](super::distributions::Distribution::quantile).
//!
//! # Random streams
//!
//! Random designs use ChaCha8 (Bernstein, "ChaCha, a variant of Salsa20", 2008)
//! as `ChaCha8Rng::seed_from_u64(seed)` with `set_stream(s)`: the 64-bit seed is
//! expanded into the 256-bit key by `rand_core`'s PCG32 expansion and each
//! stream `s` is an independent 2^68-word sequence under that key. Uniforms
//! are `((w >> 12) + 1/2) / 2^52` for a 64-bit word `w`: 2^52 equiprobable values
//! centred in their cells, in `[2^-53, 1 - 2^-53]`, never 0 or 1.

use super::feistel::{FeistelPermutation, ROUNDS};
use super::sobol::{self, Scrambler};
use rand::seq::SliceRandom;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Largest number of Sobol' points per sequence: the direction vectors have 32 bits
/// (`sobol::BITS`), so `2^32` points are distinct and stratified.
pub const MAX_SOBOL_POINTS: u64 = 1 << 32;

/// Number of Sobol' dimensions (Joe–Kuo `new-joe-kuo-6.21201`, first 256, in `data/sobol/`).
pub const MAX_SOBOL_DIMS: usize = sobol::DIMS;

/// Largest number of Latin-hypercube rows: `2^53`, so that every stratum
/// boundary `k/n` and every stratum index is exact in `f64`.
pub const MAX_LHS_POINTS: u64 = 1 << 53;

/// Clamp applied to grid coordinates (Grid1, Grid2, Morris): a grid value
/// `t = k/(n-1)` is returned as `t.clamp(GRID_EPS, 1 - GRID_EPS)`, so the
/// endpoints 0 and 1 become `1e-12` and `1 - 1e-12` (quantiles of unbounded
/// distributions stay finite) and interior values are returned unchanged.
pub const GRID_EPS: f64 = 1e-12;

/// Stream reserved for the Latin-hypercube permutation keys (row streams are `< 2^53`).
const LHS_KEY_STREAM: u64 = u64::MAX;

/// Why a design cannot be built; each message says what would fix it.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum DesignError {
    /// A size parameter is zero.
    #[error("{what} must be at least 1, got 0: give a positive {what}")]
    Zero { what: &'static str },
    /// Too many rows for the design.
    #[error("{design}: at most {max} {what} are supported, got {got}: {fix}")]
    TooManyPoints {
        design: &'static str,
        what: &'static str,
        max: u64,
        got: u64,
        fix: &'static str,
    },
    /// Too many dimensions for the design.
    #[error("{design}: at most {max} dimensions are supported, got {got}: {fix}")]
    TooManyDims {
        design: &'static str,
        max: usize,
        got: usize,
        fix: &'static str,
    },
    /// Morris levels must be an even number >= 2.
    #[error(
        "morris: levels must be even and >= 2, got {got}: use an even number of grid levels such as 4, 6 or 8"
    )]
    BadLevels { got: u32 },
    /// The number of rows overflows `u64`.
    #[error("{design}: the number of rows overflows u64: use smaller sizes")]
    Overflow { design: &'static str },
    /// A replicated design's replicate count does not fit its size (`sampling::cross`).
    #[error("saltelli: {got} replicates of n = {n} base rows: {reason}")]
    Replicates {
        got: u32,
        n: u64,
        reason: &'static str,
    },
}

/// Which block of a design a row belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Block {
    /// A plain sample row (Monte Carlo, Latin hypercube, Sobol').
    Sample,
    /// Saltelli matrix A.
    A,
    /// Saltelli matrix B.
    B,
    /// Saltelli `AB_i`: A with column `i` (0-based) taken from B.
    AB(u32),
    /// Saltelli `BA_i`: B with column `i` (0-based) taken from A (second order only).
    BA(u32),
    /// A grid row (one-at-a-time sweeps).
    Grid,
    /// Morris row: step `step` (0..=d) of trajectory `trajectory`.
    MorrisStep { trajectory: u32, step: u32 },
}

impl Block {
    /// Fill a Saltelli row of this block from its base point `ab` = (A's d columns, then
    /// B's): A, B, AB_i (A with column i from B) or BA_i (B with column i from A).
    pub(crate) fn mix_saltelli(self, ab: &[f64], out: &mut [f64]) {
        let d = out.len();
        for (c, x) in out.iter_mut().enumerate() {
            let from_b = match self {
                Block::A => false,
                Block::B => true,
                Block::AB(i) => c == i as usize,
                Block::BA(i) => c != i as usize,
                _ => unreachable!("saltelli rows are A, B, AB or BA"),
            };
            *x = ab[if from_b { d + c } else { c }];
        }
    }

    /// Stable label stored in result files: "sample", "A", "B", "AB_3", "BA_3",
    /// "grid", "morris" (the `AB`/`BA` number is the 0-based column index).
    ///
    /// Reference: the `A`, `B`, `AB_i`, `BA_i` names of Saltelli et al.,
    /// *Global Sensitivity Analysis: The Primer* (2008), section 4.6.
    pub fn label(&self) -> String {
        match self {
            Block::Sample => "sample".to_owned(),
            Block::A => "A".to_owned(),
            Block::B => "B".to_owned(),
            Block::AB(i) => format!("AB_{i}"),
            Block::BA(i) => format!("BA_{i}"),
            Block::Grid => "grid".to_owned(),
            Block::MorrisStep { .. } => "morris".to_owned(),
        }
    }
}

/// A design: `len()` rows of `dim()` coordinates in `(0, 1)`, computed lazily by index.
pub trait Design: Sync + Send {
    /// Number of rows.
    fn len(&self) -> u64;
    /// True when the design has no rows (never, for designs built by `new`).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Number of coordinates per row.
    fn dim(&self) -> usize;
    /// Writes row `index` into `out`. Panics if `index >= len()` or `out.len() != dim()`.
    fn point(&self, index: u64, out: &mut [f64]);
    /// Writes rows `start ..` into `out`, `dim()` values each, one after the other: the
    /// values [`point`](Design::point) gives row by row (a design may compute them
    /// faster together). Panics if `out.len()` is not a multiple of `dim()` or the rows
    /// pass `len()`.
    fn points(&self, start: u64, out: &mut [f64]) {
        assert!(
            out.len().is_multiple_of(self.dim()),
            "whole rows of dim() values"
        );
        for (k, row) in out.chunks_exact_mut(self.dim()).enumerate() {
            self.point(start + k as u64, row);
        }
    }
    /// Block of row `index`.
    fn block(&self, index: u64) -> Block;
    /// Stable design name.
    fn name(&self) -> &'static str;
}

fn check_row(design: &dyn Design, index: u64, out: &[f64]) {
    assert!(
        index < design.len(),
        "{}: row {index} out of range (len {})",
        design.name(),
        design.len()
    );
    assert_eq!(
        out.len(),
        design.dim(),
        "{}: output slice has the wrong length",
        design.name()
    );
}

fn nonzero(what: &'static str, v: u64) -> Result<(), DesignError> {
    if v == 0 {
        Err(DesignError::Zero { what })
    } else {
        Ok(())
    }
}

/// `((w >> 12) + 1/2) / 2^52`: in `[2^-53, 1 - 2^-53]`, exact.
#[inline(always)]
fn open_uniform(w: u64) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 52) as f64;
    ((w >> 12) as f64 + 0.5) * SCALE
}

/// The RNG of row (or trajectory) stream `stream` under `seed`.
fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Grid coordinate `k/(n-1)` clamped to `[GRID_EPS, 1 - GRID_EPS]`; `n = 1` gives 0.5.
///
/// Reference: one-at-a-time sweeps, Saltelli et al., *The Primer* (2008), section 1.2.3.
pub fn grid_value(k: u64, n: u64) -> f64 {
    if n <= 1 {
        0.5
    } else {
        clamp_grid(k as f64 / (n - 1) as f64)
    }
}

#[inline]
fn clamp_grid(t: f64) -> f64 {
    t.clamp(GRID_EPS, 1.0 - GRID_EPS)
}

// ---------------------------------------------------------------------------

/// Plain Monte Carlo: row `i` is `d` uniforms from stream `i` of `ChaCha8Rng::seed_from_u64(seed)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MonteCarlo {
    n: u64,
    d: usize,
    seed: u64,
    /// The key of `ChaCha8Rng::seed_from_u64(seed)`, for [`Design::points`].
    key: [u32; 8],
}

impl MonteCarlo {
    /// `n` rows of `d` independent uniforms.
    ///
    /// Reference: Metropolis & Ulam, "The Monte Carlo method", JASA 44 (1949);
    /// generator: Bernstein (2008) ChaCha with 8 rounds.
    pub fn new(n: u64, d: usize, seed: u64) -> Result<Self, DesignError> {
        nonzero("n", n)?;
        nonzero("d", d as u64)?;
        let key = super::chacha::key_of_seed(seed);
        Ok(Self { n, d, seed, key })
    }
}

impl Design for MonteCarlo {
    fn len(&self) -> u64 {
        self.n
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Coordinate `j` of row `i` is the `j`-th `u64` of ChaCha8 stream `i` (Bernstein 2008).
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        let mut rng = stream_rng(self.seed, index);
        for x in out.iter_mut() {
            *x = open_uniform(rng.next_u64());
        }
    }
    /// The streams of many rows at once, side by side in SIMD lanes (`chacha.rs`): the
    /// same words as `point`, without a generator per row.
    fn points(&self, start: u64, out: &mut [f64]) {
        assert!(
            out.len().is_multiple_of(self.d),
            "whole rows of {} values",
            self.d
        );
        let end = start.checked_add((out.len() / self.d) as u64);
        assert!(
            end.is_some_and(|e| e <= self.n),
            "rows from {start} pass the design's {} rows",
            self.n
        );
        super::chacha::fill_rows(&self.key, start, self.d, out, open_uniform);
    }
    fn block(&self, _index: u64) -> Block {
        Block::Sample
    }
    fn name(&self) -> &'static str {
        "monte_carlo"
    }
}

// ---------------------------------------------------------------------------

/// Latin hypercube: in dimension `j` row `i` lies in stratum `perm_j(i)` of `n`,
/// jittered uniformly inside it.
///
/// `perm_j` is a keyed Feistel bijection of `0..n` with cycle walking (see
/// `feistel.rs`), so no permutation table is stored. Its `ROUNDS` = 8 keys for
/// dimension `j` are the 64-bit words `j*ROUNDS .. (j+1)*ROUNDS` of stream
/// `2^64 - 1` of `ChaCha8Rng::seed_from_u64(seed)`; the jitter of `(i, j)` is
/// word `j` of stream `i` (the same stream layout as [`MonteCarlo`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LatinHypercube {
    n: u64,
    d: usize,
    seed: u64,
    perms: Vec<FeistelPermutation>,
}

impl LatinHypercube {
    /// `n` rows (`1..=2^53`) in `d` dimensions.
    ///
    /// Reference: McKay, Beckman & Conover, "A comparison of three methods for
    /// selecting values of input variables", Technometrics 21 (1979); lazy
    /// permutation: Black & Rogaway, "Ciphers with arbitrary finite domains" (2002).
    pub fn new(n: u64, d: usize, seed: u64) -> Result<Self, DesignError> {
        nonzero("n", n)?;
        nonzero("d", d as u64)?;
        if n > MAX_LHS_POINTS {
            return Err(DesignError::TooManyPoints {
                design: "latin_hypercube",
                what: "rows",
                max: MAX_LHS_POINTS,
                got: n,
                fix: "use fewer rows",
            });
        }
        let mut key_rng = stream_rng(seed, LHS_KEY_STREAM);
        let perms = (0..d)
            .map(|_| {
                let keys: [u64; ROUNDS] = std::array::from_fn(|_| key_rng.next_u64());
                FeistelPermutation::new(n, keys)
            })
            .collect();
        Ok(Self { n, d, seed, perms })
    }

    /// Stratum of row `index` in dimension `j`: `perm_j(index)`.
    ///
    /// Reference: McKay et al. (1979); Black & Rogaway (2002) cycle walking.
    pub fn stratum(&self, index: u64, j: usize) -> u64 {
        self.perms[j].apply(index)
    }
}

/// `(p + v)/n`, nudged by ulps so that `floor(x n) == p` and `0 < x < 1`.
fn in_stratum(p: u64, n: u64, v: f64) -> f64 {
    let (pf, nf) = (p as f64, n as f64);
    let mut x = (pf + v) / nf;
    // Rounding of p + v or of the division can land on a stratum boundary.
    while (x * nf).floor() > pf {
        x = f64::from_bits(x.to_bits() - 1);
    }
    while (x * nf).floor() < pf || x <= 0.0 {
        x = f64::from_bits(x.to_bits() + 1);
    }
    x
}

impl Design for LatinHypercube {
    fn len(&self) -> u64 {
        self.n
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Coordinate `j` is `(perm_j(i) + v_ij) / n` with jitter `v_ij` (McKay et al. 1979),
    /// nudged by ulps so that `floor(u n) == perm_j(i)` holds exactly in `f64`.
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        let mut rng = stream_rng(self.seed, index);
        for (x, perm) in out.iter_mut().zip(&self.perms) {
            let v = open_uniform(rng.next_u64());
            *x = in_stratum(perm.apply(index), self.n, v);
        }
    }
    fn block(&self, _index: u64) -> Block {
        Block::Sample
    }
    fn name(&self) -> &'static str {
        "latin_hypercube"
    }
}

// ---------------------------------------------------------------------------

/// Owen-scrambled Sobol' points (`sampling::sobol`): row `i` is point `i` of the
/// sequence seeded by `seed`, in `d` dimensions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SobolPoints {
    n: u64,
    d: usize,
    scrambler: Scrambler,
}

/// The "too many points" error of the Sobol'-based designs.
fn too_many_sobol(design: &'static str, what: &'static str, got: u64) -> DesignError {
    DesignError::TooManyPoints {
        design,
        what,
        max: MAX_SOBOL_POINTS,
        got,
        fix: "use at most 4294967296 (2^32); a power of two keeps the net property",
    }
}

impl SobolPoints {
    /// `n <= 2^32` points in `d <= 256` dimensions.
    ///
    /// Reference: Sobol', USSR Comput. Math. Math. Phys. 7 (1967); direction
    /// numbers Joe & Kuo, SIAM J. Sci. Comput. 30 (2008); scrambling Owen (1995)
    /// via the hash approximation of Burley, "Practical Hash-based Owen
    /// Scrambling", JCGT 9(4) (2020). The first `2^m` points of each 1-D
    /// projection form a `(0, m, 1)`-net.
    pub fn new(n: u64, d: usize, seed: u64) -> Result<Self, DesignError> {
        nonzero("n", n)?;
        nonzero("d", d as u64)?;
        if d > MAX_SOBOL_DIMS {
            return Err(DesignError::TooManyDims {
                design: "sobol",
                max: MAX_SOBOL_DIMS,
                got: d,
                fix: "reduce the number of varied inputs (or use LatinHypercube/MonteCarlo)",
            });
        }
        if n > MAX_SOBOL_POINTS {
            return Err(too_many_sobol("sobol", "points", n));
        }
        let scrambler = Scrambler::new(seed, d);
        Ok(Self { n, d, scrambler })
    }
}

impl Design for SobolPoints {
    fn len(&self) -> u64 {
        self.n
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Point `index` of the scrambled sequence (Burley 2020), each coordinate centred in
    /// its `2^-32` cell.
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        self.scrambler.point(index as u32, out);
    }
    fn block(&self, _index: u64) -> Block {
        Block::Sample
    }
    fn name(&self) -> &'static str {
        "sobol"
    }
}

// ---------------------------------------------------------------------------

/// Saltelli cross-matrix design for Sobol' indices, in the row layout of SALib's
/// `saltelli.sample`.
///
/// Base point `j` is the Owen-scrambled Sobol' point `j` in `2d` dimensions
/// (same sequence as [`SobolPoints`] with `2d` dims and the same seed):
/// `A_j` = its first `d` coordinates, `B_j` = its last `d`. Base row `j`
/// occupies rows `j*step .. (j+1)*step` as
/// `A_j, AB_0 .. AB_{d-1}, [BA_0 .. BA_{d-1} if second order], B_j`,
/// `step = d + 2` or `2d + 2`. `AB_i` is `A_j` with column `i` from `B_j`,
/// `BA_i` is `B_j` with column `i` from `A_j` (0-based `i`).
///
/// Each thread keeps the last base point it computed (`BASE_CACHE`), so that the
/// `step` rows of one base row, evaluated in order, compute it once; a row is the same
/// whether or not it comes from the cache.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SaltelliDesign {
    n: u64,
    d: usize,
    second_order: bool,
    scrambler: Scrambler,
    /// Distinguishes designs in the per-thread cache of base points.
    id: u64,
}

/// Ids of Saltelli designs, for `BASE_CACHE`.
static NEXT_DESIGN_ID: AtomicU64 = AtomicU64::new(1);

thread_local! {
    /// The last Saltelli base point computed on this thread: (design id, base row, its
    /// `2d` coordinates).
    static BASE_CACHE: RefCell<(u64, u64, Vec<f64>)> = const { RefCell::new((0, 0, Vec::new())) };
}

impl SaltelliDesign {
    /// `n <= 2^32` base rows, `d <= 128` inputs (the base sequence uses `2d <= 256` dims).
    ///
    /// Reference: Saltelli, "Making best use of model evaluations to compute
    /// sensitivity indices", CPC 145 (2002); Saltelli et al., CPC 181 (2010);
    /// layout of SALib `SALib.sample.saltelli.sample` (Herman & Usher, JOSS 2017).
    pub fn new(n: u64, d: usize, second_order: bool, seed: u64) -> Result<Self, DesignError> {
        nonzero("n", n)?;
        nonzero("d", d as u64)?;
        if 2 * d > MAX_SOBOL_DIMS {
            return Err(DesignError::TooManyDims {
                design: "saltelli",
                max: MAX_SOBOL_DIMS / 2,
                got: d,
                fix: "reduce the number of varied inputs (the base Sobol' sequence needs 2d <= 256 dimensions)",
            });
        }
        if n > MAX_SOBOL_POINTS {
            return Err(too_many_sobol("saltelli", "base rows", n));
        }
        Ok(Self {
            n,
            d,
            second_order,
            scrambler: Scrambler::new(seed, 2 * d),
            id: NEXT_DESIGN_ID.fetch_add(1, Ordering::Relaxed),
        })
    }

    /// Number of base rows `n`.
    pub fn base_rows(&self) -> u64 {
        self.n
    }

    /// Whether the `BA_i` blocks (for second-order indices) are present.
    pub fn second_order(&self) -> bool {
        self.second_order
    }

    /// Rows per base row: `d + 2`, or `2d + 2` with second order (SALib layout).
    ///
    /// Reference: SALib `saltelli.sample`, `N * (2D + 2)` / `N * (D + 2)` rows.
    pub fn rows_per_base(&self) -> u64 {
        if self.second_order {
            2 * self.d as u64 + 2
        } else {
            self.d as u64 + 2
        }
    }

    /// Base row (Sobol' point index) of design row `index`: `index / rows_per_base()`.
    ///
    /// Reference: SALib `saltelli.sample` layout.
    pub fn base_row(&self, index: u64) -> u64 {
        index / self.rows_per_base()
    }

    /// Row of block `block` of base row `base`, or `None` when that block is not
    /// part of this design (out-of-range `base` or column, `BA` without second
    /// order, or a non-Saltelli block).
    ///
    /// Reference: SALib `saltelli.sample` layout.
    pub fn checked_index_of(&self, base: u64, block: Block) -> Option<u64> {
        if base >= self.n {
            return None;
        }
        let d = self.d as u64;
        let offset = match block {
            Block::A => 0,
            Block::AB(i) if u64::from(i) < d => 1 + u64::from(i),
            Block::BA(i) if self.second_order && u64::from(i) < d => 1 + d + u64::from(i),
            Block::B => self.rows_per_base() - 1,
            _ => return None,
        };
        Some(base * self.rows_per_base() + offset)
    }

    /// Row of block `block` of base row `base`; panics where
    /// [`checked_index_of`](Self::checked_index_of) gives `None`.
    ///
    /// Reference: SALib `saltelli.sample` layout.
    pub fn index_of(&self, base: u64, block: Block) -> u64 {
        self.checked_index_of(base, block).unwrap_or_else(|| {
            panic!(
                "saltelli: no block {block:?} for base row {base} (n = {}, d = {}, second_order = {})",
                self.n, self.d, self.second_order
            )
        })
    }
}

impl Design for SaltelliDesign {
    fn len(&self) -> u64 {
        self.n * self.rows_per_base()
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Row of the SALib `saltelli.sample` layout (Saltelli 2002): columns taken
    /// from `A_j` or `B_j` of base Sobol' point `j = base_row(index)`.
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        let base = self.base_row(index);
        let d = self.d;
        let block = self.block(index);
        BASE_CACHE.with_borrow_mut(|(id, row, ab)| {
            if *id != self.id || *row != base || ab.len() != 2 * d {
                ab.resize(2 * d, 0.0);
                self.scrambler.point(base as u32, ab);
                (*id, *row) = (self.id, base);
            }
            block.mix_saltelli(ab, out);
        });
    }
    fn block(&self, index: u64) -> Block {
        assert!(index < self.len(), "saltelli: row {index} out of range");
        let step = self.rows_per_base();
        let k = index % step;
        let d = self.d as u64;
        if k == 0 {
            Block::A
        } else if k == step - 1 {
            Block::B
        } else if k <= d {
            Block::AB((k - 1) as u32)
        } else {
            Block::BA((k - 1 - d) as u32)
        }
    }
    fn name(&self) -> &'static str {
        "saltelli"
    }
}

// ---------------------------------------------------------------------------

/// One-dimensional grid of `n` points `k/(n-1)`, endpoints included and
/// clamped by [`GRID_EPS`]; `n = 1` gives the single point 0.5.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid1 {
    n: u64,
}

impl Grid1 {
    /// `n >= 1` grid points.
    ///
    /// Reference: one-at-a-time sweeps, Saltelli et al., *The Primer* (2008), 1.2.3.
    pub fn new(n: u64) -> Result<Self, DesignError> {
        nonzero("n", n)?;
        Ok(Self { n })
    }
}

impl Design for Grid1 {
    fn len(&self) -> u64 {
        self.n
    }
    fn dim(&self) -> usize {
        1
    }
    /// `grid_value(index, n)` (one-at-a-time sweep, Saltelli et al. 2008).
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        out[0] = grid_value(index, self.n);
    }
    fn block(&self, _index: u64) -> Block {
        Block::Grid
    }
    fn name(&self) -> &'static str {
        "grid1"
    }
}

/// Two-dimensional `n1 x n2` grid, row-major (first coordinate slowest):
/// row `k1 * n2 + k2` is `(grid_value(k1, n1), grid_value(k2, n2))`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid2 {
    n1: u64,
    n2: u64,
}

impl Grid2 {
    /// `n1, n2 >= 1` points per axis.
    ///
    /// Reference: full-factorial two-factor sweep, Montgomery, *Design and
    /// Analysis of Experiments* (2017), ch. 5.
    pub fn new(n1: u64, n2: u64) -> Result<Self, DesignError> {
        nonzero("n1", n1)?;
        nonzero("n2", n2)?;
        if n1.checked_mul(n2).is_none() {
            return Err(DesignError::Overflow { design: "grid2" });
        }
        Ok(Self { n1, n2 })
    }
}

impl Design for Grid2 {
    fn len(&self) -> u64 {
        self.n1 * self.n2
    }
    fn dim(&self) -> usize {
        2
    }
    /// Row-major full factorial (Montgomery 2017, ch. 5): first coordinate slowest.
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        out[0] = grid_value(index / self.n2, self.n1);
        out[1] = grid_value(index % self.n2, self.n2);
    }
    fn block(&self, _index: u64) -> Block {
        Block::Grid
    }
    fn name(&self) -> &'static str {
        "grid2"
    }
}

// ---------------------------------------------------------------------------

/// Morris elementary-effects design: `r` trajectories of `d + 1` rows on a
/// `levels`-level grid, as SALib's `morris.sample` without optimisation.
///
/// With `p = levels` (even) the grid is `{0, 1/(p-1), ..., 1}` and
/// `Delta = p / (2 (p-1))`, i.e. `p/2` grid steps. Trajectory `t` draws from
/// stream `t` of `ChaCha8Rng::seed_from_u64(seed)`, in this order: a base
/// level `x*_i` uniform on the lower half `{0, ..., p/2 - 1}` for each factor
/// (SALib `generate_x_star`: `linspace(0, 1 - Delta, p/2)`), a sign `s_i = +-1`
/// for each factor, and a uniformly shuffled factor order (Fisher–Yates).
/// Row 0 is `x* + Delta (1 - s)/2`; row `k` (`k >= 1`) equals row `k-1` except
/// factor `order[k-1]`, which moves by `s * Delta` (SALib `compute_b_star`,
/// `B* = J x* + (Delta/2)((2B - J) D* + J)` with `P*` a permutation).
/// All values stay on the grid.
///
/// [`point`](Design::point) returns the grid values clamped by [`GRID_EPS`]
/// (so 0 and 1 become `1e-12` and `1 - 1e-12`); elementary effects must be
/// divided by the *signed Delta in unit space* from
/// [`step_info`](Self::step_info), not by the difference of clamped values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MorrisDesign {
    r: u32,
    d: usize,
    levels: u32,
    seed: u64,
}

/// One trajectory's random choices.
struct Trajectory {
    /// Level index (0..p) of each factor in row 0.
    start: Vec<u32>,
    /// Sign of each factor's step.
    up: Vec<bool>,
    /// `order[k]` is the factor changed between rows `k` and `k+1`.
    order: Vec<usize>,
}

impl MorrisDesign {
    /// `r >= 1` trajectories, `d >= 1` factors, `levels` even and `>= 2`.
    ///
    /// Reference: Morris, "Factorial sampling plans for preliminary
    /// computational experiments", Technometrics 33 (1991); Campolongo, Cariboni
    /// & Saltelli, Environ. Model. Softw. 22 (2007); SALib `morris.sample`.
    pub fn new(r: u32, d: usize, levels: u32, seed: u64) -> Result<Self, DesignError> {
        nonzero("r", u64::from(r))?;
        nonzero("d", d as u64)?;
        if levels < 2 || levels & 1 == 1 {
            return Err(DesignError::BadLevels { got: levels });
        }
        if d >= u32::MAX as usize {
            return Err(DesignError::TooManyDims {
                design: "morris",
                max: u32::MAX as usize - 1,
                got: d,
                fix: "use fewer factors",
            });
        }
        Ok(Self { r, d, levels, seed })
    }

    /// Number of grid levels `p`.
    pub fn levels(&self) -> u32 {
        self.levels
    }

    /// `Delta = p / (2 (p - 1))` in unit space (2/3 for `p = 4`).
    ///
    /// Reference: Morris (1991), section 3; SALib `compute_delta`.
    pub fn delta(&self) -> f64 {
        let p = f64::from(self.levels);
        p / (2.0 * (p - 1.0))
    }

    fn trajectory(&self, t: u32) -> Trajectory {
        let mut rng = stream_rng(self.seed, u64::from(t));
        let half = self.levels / 2;
        let start_low: Vec<u32> = (0..self.d).map(|_| rng.random_range(0..half)).collect();
        let up: Vec<bool> = (0..self.d).map(|_| rng.random::<bool>()).collect();
        let mut order: Vec<usize> = (0..self.d).collect();
        order.shuffle(&mut rng);
        let start = start_low
            .iter()
            .zip(&up)
            .map(|(&a, &u)| if u { a } else { a + half })
            .collect();
        Trajectory { start, up, order }
    }

    fn split(&self, index: u64) -> (u32, u32) {
        assert!(index < self.len(), "morris: row {index} out of range");
        let per = self.d as u64 + 1;
        ((index / per) as u32, (index % per) as u32)
    }

    /// Grid level indices (`0..levels`) of row `index`; the unit-space value is
    /// `level / (levels - 1)`.
    ///
    /// Reference: Morris (1991) `p`-level grid.
    pub fn grid_levels(&self, index: u64, out: &mut [u32]) {
        assert_eq!(
            out.len(),
            self.d,
            "morris: output slice has the wrong length"
        );
        let (t, k) = self.split(index);
        let tr = self.trajectory(t);
        out.copy_from_slice(&tr.start);
        let half = self.levels / 2;
        for &f in &tr.order[..k as usize] {
            if tr.up[f] {
                out[f] += half;
            } else {
                out[f] -= half;
            }
        }
    }

    /// Unclamped unit-space grid values `level / (levels - 1)` of row `index`.
    ///
    /// Reference: Morris (1991) `p`-level grid.
    pub fn grid_point(&self, index: u64, out: &mut [f64]) {
        let mut lv = vec![0u32; self.d];
        self.grid_levels(index, &mut lv);
        let denom = f64::from(self.levels - 1);
        for (x, &l) in out.iter_mut().zip(&lv) {
            *x = f64::from(l) / denom;
        }
    }

    /// `(trajectory, step, changed_factor, delta_signed)` of row `index`.
    ///
    /// For `step = 0` (the trajectory's base row) the factor is `None` and the
    /// delta 0. For `step >= 1`, row `index` equals row `index - 1` except
    /// factor `changed_factor`, whose unit-space value changed by
    /// `delta_signed = +-Delta`; the elementary effect is
    /// `(y[index] - y[index - 1]) / delta_signed`.
    ///
    /// Reference: Morris (1991) elementary effects; Campolongo et al. (2007).
    pub fn step_info(&self, index: u64) -> (u32, u32, Option<usize>, f64) {
        let (t, k) = self.split(index);
        if k == 0 {
            return (t, 0, None, 0.0);
        }
        let tr = self.trajectory(t);
        let f = tr.order[k as usize - 1];
        let delta = if tr.up[f] {
            self.delta()
        } else {
            -self.delta()
        };
        (t, k, Some(f), delta)
    }
}

impl Design for MorrisDesign {
    fn len(&self) -> u64 {
        u64::from(self.r) * (self.d as u64 + 1)
    }
    fn dim(&self) -> usize {
        self.d
    }
    /// Grid values of the trajectory row (Morris 1991), clamped by [`GRID_EPS`].
    fn point(&self, index: u64, out: &mut [f64]) {
        check_row(self, index, out);
        self.grid_point(index, out);
        for x in out.iter_mut() {
            *x = clamp_grid(*x);
        }
    }
    fn block(&self, index: u64) -> Block {
        let (trajectory, step) = self.split(index);
        Block::MorrisStep { trajectory, step }
    }
    fn name(&self) -> &'static str {
        "morris"
    }
}

// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(design: &dyn Design) -> Vec<Vec<f64>> {
        (0..design.len())
            .map(|i| {
                let mut p = vec![0.0; design.dim()];
                design.point(i, &mut p);
                p
            })
            .collect()
    }

    fn all_designs() -> Vec<Box<dyn Design>> {
        vec![
            Box::new(MonteCarlo::new(300, 5, 11).unwrap()),
            Box::new(LatinHypercube::new(777, 6, 12).unwrap()),
            Box::new(SobolPoints::new(1024, 9, 13).unwrap()),
            Box::new(SaltelliDesign::new(64, 4, true, 14).unwrap()),
            Box::new(SaltelliDesign::new(64, 4, false, 15).unwrap()),
            Box::new(Grid1::new(11).unwrap()),
            Box::new(Grid2::new(5, 7).unwrap()),
            Box::new(MorrisDesign::new(20, 5, 4, 16).unwrap()),
        ]
    }

    #[test]
    fn points_are_order_and_thread_independent_and_strictly_inside() {
        for design in all_designs() {
            let forward = rows(design.as_ref());
            let n = design.len();
            // Reverse order, fresh buffers.
            for i in (0..n).rev() {
                let mut p = vec![0.0; design.dim()];
                design.point(i, &mut p);
                let same = p
                    .iter()
                    .zip(&forward[i as usize])
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{}: row {i} differs in reverse order", design.name());
            }
            // Two threads, interleaved rows, reverse order in each.
            let d: &dyn Design = design.as_ref();
            std::thread::scope(|s| {
                let handles: Vec<_> = (0..2u64)
                    .map(|t| {
                        s.spawn(move || {
                            let mut got = Vec::new();
                            for i in (0..n).rev().filter(|i| i % 2 == t) {
                                let mut p = vec![0.0; d.dim()];
                                d.point(i, &mut p);
                                got.push((i, p));
                            }
                            got
                        })
                    })
                    .collect();
                for h in handles {
                    for (i, p) in h.join().unwrap() {
                        assert_eq!(p, forward[i as usize], "{}: row {i} (thread)", d.name());
                    }
                }
            });
            for (i, p) in forward.iter().enumerate() {
                for &x in p {
                    assert!(x > 0.0 && x < 1.0, "{}: row {i} has {x}", design.name());
                }
            }
        }
    }

    #[test]
    fn points_of_a_run_of_rows_are_the_rows_one_by_one() {
        for design in all_designs() {
            let forward = rows(design.as_ref());
            let (n, d) = (design.len(), design.dim());
            // Runs of every length up to 40 from row n mod 7 (the Monte Carlo design
            // computes up to 16 rows side by side), the last row, the last 17 rows, and
            // the whole design at once.
            let mut runs: Vec<(u64, u64)> = (1..=40).map(|k| (n % 7, k)).collect();
            runs.extend([(0, n), (n - 1, 1), (n.saturating_sub(17), 17)]);
            for (start, k) in runs {
                let k = k.min(n - start);
                let mut got = vec![f64::NAN; k as usize * d];
                design.points(start, &mut got);
                for (r, row) in got.chunks_exact(d).enumerate() {
                    let want = &forward[start as usize + r];
                    let same = row
                        .iter()
                        .zip(want)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(
                        same,
                        "{}: row {} of run {start}+{k}",
                        design.name(),
                        start as usize + r
                    );
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "pass the design's 300 rows")]
    fn monte_carlo_points_past_the_end_panic() {
        let mc = MonteCarlo::new(300, 5, 11).unwrap();
        mc.points(296, &mut [0.0; 25]);
    }

    #[test]
    fn seeds_change_random_designs() {
        let pairs: Vec<(Box<dyn Design>, Box<dyn Design>)> = vec![
            (
                Box::new(MonteCarlo::new(10, 3, 1).unwrap()),
                Box::new(MonteCarlo::new(10, 3, 2).unwrap()),
            ),
            (
                Box::new(LatinHypercube::new(10, 3, 1).unwrap()),
                Box::new(LatinHypercube::new(10, 3, 2).unwrap()),
            ),
            (
                Box::new(SobolPoints::new(10, 3, 1).unwrap()),
                Box::new(SobolPoints::new(10, 3, 2).unwrap()),
            ),
            (
                Box::new(MorrisDesign::new(10, 3, 4, 1).unwrap()),
                Box::new(MorrisDesign::new(10, 3, 4, 2).unwrap()),
            ),
        ];
        for (a, b) in pairs {
            assert_ne!(rows(a.as_ref()), rows(b.as_ref()), "{}", a.name());
        }
    }

    #[test]
    fn monte_carlo_moments() {
        let n = 200_000u64;
        let d = 4;
        let mc = MonteCarlo::new(n, d, 2024).unwrap();
        let mut sum = vec![0.0; d];
        let mut cols: Vec<Vec<f64>> = (0..d).map(|_| Vec::with_capacity(n as usize)).collect();
        let mut p = vec![0.0; d];
        for i in 0..n {
            mc.point(i, &mut p);
            for j in 0..d {
                sum[j] += p[j];
                cols[j].push(p[j]);
            }
        }
        let nf = n as f64;
        for (j, col) in cols.iter().enumerate() {
            let mean = sum[j] / nf;
            let (mut m2, mut m4) = (0.0, 0.0);
            for &x in col {
                let d2 = (x - mean) * (x - mean);
                m2 += d2;
                m4 += d2 * d2;
            }
            let var = m2 / (nf - 1.0);
            let m4 = m4 / nf;
            let se_mean = (var / nf).sqrt();
            let se_var = ((m4 - (m2 / nf).powi(2)) / nf).sqrt();
            assert!((mean - 0.5).abs() <= 5.0 * se_mean, "col {j}: mean {mean}");
            assert!(
                (var - 1.0 / 12.0).abs() <= 5.0 * se_var,
                "col {j}: var {var}"
            );
        }
        // Columns are uncorrelated.
        let r = {
            let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
            for (x, y) in cols[0].iter().zip(&cols[1]) {
                sxy += (x - 0.5) * (y - 0.5);
                sxx += (x - 0.5) * (x - 0.5);
                syy += (y - 0.5) * (y - 0.5);
            }
            sxy / (sxx * syy).sqrt()
        };
        assert!(r.abs() < 5.0 / nf.sqrt(), "correlation {r}");
    }

    #[test]
    fn monte_carlo_uses_documented_streams() {
        let mc = MonteCarlo::new(100, 3, 77).unwrap();
        let mut p = [0.0; 3];
        mc.point(42, &mut p);
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        rng.set_stream(42);
        for x in p {
            assert_eq!(x, open_uniform(rng.next_u64()));
        }
        assert_eq!(open_uniform(0), 2f64.powi(-53));
        assert_eq!(open_uniform(u64::MAX), 1.0 - 2f64.powi(-53));
    }

    #[test]
    fn latin_hypercube_strata_are_permutations() {
        for n in [1u64, 2, 3, 777, 1000, 1024] {
            let d = 5;
            let lhs = LatinHypercube::new(n, d, 31 + n).unwrap();
            let pts = rows(&lhs);
            let mut strata_by_dim = Vec::new();
            for j in 0..d {
                let mut seen = vec![false; n as usize];
                let mut strata = Vec::with_capacity(n as usize);
                for (i, p) in pts.iter().enumerate() {
                    let s = (p[j] * n as f64).floor() as usize;
                    assert!(s < n as usize);
                    assert!(!seen[s], "n = {n}, dim {j}: stratum {s} twice");
                    seen[s] = true;
                    assert_eq!(s as u64, lhs.stratum(i as u64, j));
                    strata.push(s);
                }
                assert!(seen.iter().all(|&b| b));
                strata_by_dim.push(strata);
            }
            if n >= 777 {
                // Dimensions are permuted differently, and not by the identity.
                for j in 0..d {
                    let fixed = strata_by_dim[j]
                        .iter()
                        .enumerate()
                        .filter(|&(i, &s)| i == s)
                        .count();
                    assert!(fixed < 10, "dim {j}: {fixed} fixed points");
                    for k in 0..j {
                        assert_ne!(strata_by_dim[j], strata_by_dim[k]);
                    }
                }
            }
        }
    }

    #[test]
    fn latin_hypercube_jitter_fills_strata() {
        // The position inside the stratum is uniform: mean 1/2, variance 1/12.
        let n = 50_000u64;
        let lhs = LatinHypercube::new(n, 2, 5).unwrap();
        let mut p = [0.0; 2];
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            lhs.point(i, &mut p);
            let f = p[0] * n as f64 - lhs.stratum(i, 0) as f64;
            assert!((0.0..1.0).contains(&f));
            s += f;
            s2 += f * f;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n as f64).sqrt());
        assert!((var - 1.0 / 12.0).abs() < 0.005);
    }

    #[test]
    fn in_stratum_holds_at_the_boundaries() {
        let top = 1.0 - 2f64.powi(-53);
        for n in [1u64, 3, 7, 777, 1 << 40, (1 << 53) - 1] {
            for p in [0, n / 2, n - 1] {
                for v in [2f64.powi(-53), 0.5, top] {
                    let x = in_stratum(p, n, v);
                    assert!(x > 0.0 && x < 1.0, "n {n} p {p} v {v}: {x}");
                    assert_eq!((x * n as f64).floor(), p as f64, "n {n} p {p} v {v}");
                }
            }
        }
    }

    /// Whether the first `2^m` values `coord(i)` put exactly one point in each interval
    /// `[k/2^m, (k+1)/2^m)`.
    fn is_1d_net(coord: impl Fn(u64) -> f64, m: u32) -> bool {
        let n = 1usize << m;
        let mut count = vec![0u8; n];
        for i in 0..n as u64 {
            count[(coord(i) * n as f64) as usize] += 1;
        }
        count.iter().all(|&c| c == 1)
    }

    /// Coordinate `j` of row `i` of `design`.
    fn coord(design: &dyn Design, j: usize) -> impl Fn(u64) -> f64 + '_ {
        move |i| {
            let mut p = vec![0.0; design.dim()];
            design.point(i, &mut p);
            p[j]
        }
    }

    /// Whether the first `2^m` points of coordinates (0, 1) put exactly one point in each
    /// elementary interval of shape 2^-a × 2^-(m−a), for every `a` in `shapes`.
    fn is_2d_net(design: &dyn Design, m: u32, shapes: &[u32]) -> bool {
        let n = 1u64 << m;
        let mut pts = Vec::with_capacity(n as usize);
        let mut p = vec![0.0; design.dim()];
        for i in 0..n {
            design.point(i, &mut p);
            pts.push((p[0], p[1]));
        }
        shapes.iter().all(|&a| {
            let (nx, ny) = (1u64 << a, 1u64 << (m - a));
            let mut count = vec![0u8; n as usize];
            for &(x, y) in &pts {
                let (cx, cy) = ((x * nx as f64) as u64, (y * ny as f64) as u64);
                count[(cx * ny + cy) as usize] += 1;
            }
            count.iter().all(|&c| c == 1)
        })
    }

    #[test]
    fn sobol_one_dimensional_projections_are_nets() {
        for seed in [0u64, 1, 0xdead_beef_1234_5678] {
            let s = SobolPoints::new(1 << 10, 9, seed).unwrap();
            for j in 0..9 {
                for m in [1, 4, 10] {
                    assert!(is_1d_net(coord(&s, j), m), "seed {seed} dim {j} m {m}");
                }
            }
        }
        // Past the old limit of 2^16: 2^20 points of the design's sequence, in low, middle
        // and the last dimensions (one coordinate at a time, as `SobolPoints::point`
        // computes them: see the test below), and every prefix of 2^m points.
        let sc = sobol::Scrambler::new(42, 256);
        for j in [0, 1, 2, 37, 128, 254, 255] {
            let c = |i: u64| sc.coord(sc.shuffled(i as u32), j);
            assert!(is_1d_net(c, 20), "dim {j}: 2^20 points");
            if j == 37 {
                for m in [17, 18, 19] {
                    assert!(is_1d_net(c, m), "dim {j}: 2^{m} points");
                }
            }
        }
    }

    #[test]
    fn sobol_two_dimensional_elementary_intervals() {
        // Sobol' dimensions 1 and 2 form a (0, m, 2)-net for every m (Owen scrambling
        // keeps it): one point in every elementary interval of area 2^-m.
        for seed in [0u64, 7, u64::MAX] {
            let s = SobolPoints::new(1 << 10, 2, seed).unwrap();
            assert!(is_2d_net(&s, 10, &[0, 1, 2, 4, 5, 7, 9, 10]), "seed {seed}");
        }
        let s = SobolPoints::new(1 << 18, 2, 3).unwrap();
        assert!(is_2d_net(&s, 18, &[1, 5, 9, 13, 17]), "2^18 points");
        assert!(is_2d_net(&s, 17, &[3, 8, 16]), "2^17 points");
    }

    #[test]
    fn sobol_points_are_the_scrambled_sequence_and_cells_are_exact() {
        let s = SobolPoints::new(4096, 256, 99).unwrap();
        let sc = sobol::Scrambler::new(99, 256);
        let mut p = vec![0.0; 256];
        for i in (0..4096).step_by(37) {
            s.point(i, &mut p);
            for (j, &x) in p.iter().enumerate() {
                let k = sc.coord_bits(sc.shuffled(i as u32), j);
                assert_eq!(x, (f64::from(k) + 0.5) / 2f64.powi(32));
                assert_eq!((x * 2f64.powi(32)).fract(), 0.5, "x·2^32 not a cell centre");
            }
        }
        // Different seeds scramble differently; the same seed reproduces.
        let t = SobolPoints::new(4096, 256, 100).unwrap();
        let (mut a, mut b) = (vec![0.0; 256], vec![0.0; 256]);
        s.point(5, &mut a);
        t.point(5, &mut b);
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
        SobolPoints::new(4096, 256, 99).unwrap().point(5, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn sobol_limits_are_enforced() {
        assert!(SobolPoints::new(MAX_SOBOL_POINTS, 256, 0).is_ok());
        assert!(SaltelliDesign::new(1 << 24, 22, true, 0).is_ok());
        let e = SobolPoints::new(10, 257, 0).unwrap_err();
        assert!(e.to_string().contains("at most 256 dimensions"), "{e}");
        let e = SobolPoints::new(MAX_SOBOL_POINTS + 1, 2, 0).unwrap_err();
        assert!(e.to_string().contains("at most 4294967296 points"), "{e}");
        let e = SaltelliDesign::new(MAX_SOBOL_POINTS + 1, 2, false, 0).unwrap_err();
        assert!(
            e.to_string().contains("at most 4294967296 base rows"),
            "{e}"
        );
        assert!(SaltelliDesign::new(8, 128, true, 0).is_ok());
        let e = SaltelliDesign::new(8, 129, true, 0).unwrap_err();
        assert!(e.to_string().contains("at most 128 dimensions"), "{e}");
        let e = MonteCarlo::new(0, 2, 0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "n must be at least 1, got 0: give a positive n"
        );
        assert!(LatinHypercube::new(MAX_LHS_POINTS + 1, 1, 0).is_err());
    }

    #[test]
    fn saltelli_past_2_16_base_rows() {
        // 2^24 base rows, 22 inputs, second order: rows of a base row far past 2^16 are
        // its Sobol' point's A and B halves, in any order, from any thread's cache.
        let (n, d) = (1u64 << 24, 22usize);
        let s = SaltelliDesign::new(n, d, true, 5).unwrap();
        let base = SobolPoints::new(n, 2 * d, 5).unwrap();
        let mut ab = vec![0.0; 2 * d];
        let mut p = vec![0.0; d];
        for j in [0, 70_000, (1 << 20) + 3, n - 1] {
            base.point(j, &mut ab);
            for blk in [Block::B, Block::AB(3), Block::A, Block::BA(21)] {
                s.point(s.index_of(j, blk), &mut p);
                for c in 0..d {
                    let want = match blk {
                        Block::A => ab[c],
                        Block::B => ab[d + c],
                        Block::AB(i) => ab[if c == i as usize { d + c } else { c }],
                        Block::BA(i) => ab[if c == i as usize { c } else { d + c }],
                        _ => unreachable!(),
                    };
                    assert_eq!(p[c].to_bits(), want.to_bits(), "base {j} {blk:?} col {c}");
                }
            }
        }
        // The A and B columns of the first 2^17 base rows are nets.
        let a = SaltelliDesign::new(1 << 17, 2, false, 9).unwrap();
        let (mut col_a, mut col_b) = (vec![0u8; 1 << 17], vec![0u8; 1 << 17]);
        let mut q = [0.0; 2];
        for j in 0..1u64 << 17 {
            a.point(a.index_of(j, Block::A), &mut q);
            col_a[(q[1] * (1 << 17) as f64) as usize] += 1;
            a.point(a.index_of(j, Block::B), &mut q);
            col_b[(q[0] * (1 << 17) as f64) as usize] += 1;
        }
        assert!(col_a.iter().chain(&col_b).all(|&c| c == 1));
    }

    #[test]
    fn saltelli_cross_matrices_are_exact() {
        for second_order in [true, false] {
            let (n, d) = (32u64, 5usize);
            let s = SaltelliDesign::new(n, d, second_order, 3).unwrap();
            let base = SobolPoints::new(n, 2 * d, 3).unwrap();
            assert_eq!(s.rows_per_base(), if second_order { 12 } else { 7 });
            assert_eq!(s.len(), n * s.rows_per_base());
            let get = |i: u64| {
                let mut p = vec![0.0; d];
                s.point(i, &mut p);
                p
            };
            for j in 0..n {
                let mut ab = vec![0.0; 2 * d];
                base.point(j, &mut ab);
                let (a_ref, b_ref) = ab.split_at(d);
                let a = get(s.index_of(j, Block::A));
                let b = get(s.index_of(j, Block::B));
                assert_eq!(a, a_ref);
                assert_eq!(b, b_ref);
                for i in 0..d {
                    let abi = get(s.index_of(j, Block::AB(i as u32)));
                    for c in 0..d {
                        let want = if c == i { b[c] } else { a[c] };
                        assert_eq!(abi[c].to_bits(), want.to_bits(), "AB_{i} col {c}");
                    }
                    if second_order {
                        let bai = get(s.index_of(j, Block::BA(i as u32)));
                        for c in 0..d {
                            let want = if c == i { a[c] } else { b[c] };
                            assert_eq!(bai[c].to_bits(), want.to_bits(), "BA_{i} col {c}");
                        }
                    } else {
                        assert_eq!(s.checked_index_of(j, Block::BA(i as u32)), None);
                    }
                }
            }
        }
    }

    #[test]
    fn saltelli_layout_matches_salib_loop() {
        // Rebuild the matrix with SALib's `saltelli.sample` loop from the base
        // rows and compare row by row.
        let (n, d) = (16u64, 3usize);
        for second_order in [true, false] {
            let s = SaltelliDesign::new(n, d, second_order, 8).unwrap();
            let base = rows(&SobolPoints::new(n, 2 * d, 8).unwrap());
            let mut salib: Vec<Vec<f64>> = Vec::new();
            for row in &base {
                salib.push(row[..d].to_vec());
                for k in 0..d {
                    salib.push(
                        (0..d)
                            .map(|j| if j == k { row[j + d] } else { row[j] })
                            .collect(),
                    );
                }
                if second_order {
                    for k in 0..d {
                        salib.push(
                            (0..d)
                                .map(|j| if j == k { row[j] } else { row[j + d] })
                                .collect(),
                        );
                    }
                }
                salib.push(row[d..].to_vec());
            }
            assert_eq!(rows(&s), salib);
        }
    }

    #[test]
    fn saltelli_index_round_trip() {
        for second_order in [true, false] {
            let s = SaltelliDesign::new(10, 4, second_order, 0).unwrap();
            for i in 0..s.len() {
                let blk = s.block(i);
                let base = s.base_row(i);
                assert_eq!(s.index_of(base, blk), i, "row {i} {blk:?}");
            }
            assert_eq!(s.checked_index_of(10, Block::A), None);
            assert_eq!(s.checked_index_of(0, Block::AB(4)), None);
            assert_eq!(s.checked_index_of(0, Block::Grid), None);
            assert_eq!(s.block(0), Block::A);
            assert_eq!(s.block(1), Block::AB(0));
            assert_eq!(s.block(s.rows_per_base() - 1), Block::B);
            if second_order {
                assert_eq!(s.block(5), Block::BA(0));
            }
        }
    }

    #[test]
    fn grids_endpoints_and_counts() {
        let g = Grid1::new(5).unwrap();
        assert_eq!(g.len(), 5);
        let v: Vec<f64> = rows(&g).into_iter().map(|p| p[0]).collect();
        assert_eq!(v, vec![1e-12, 0.25, 0.5, 0.75, 1.0 - 1e-12]);
        assert_eq!(rows(&Grid1::new(1).unwrap()), vec![vec![0.5]]);
        assert_eq!(
            rows(&Grid1::new(2).unwrap()),
            vec![vec![GRID_EPS], vec![1.0 - GRID_EPS]]
        );
        let g2 = Grid2::new(3, 4).unwrap();
        assert_eq!(g2.len(), 12);
        let r = rows(&g2);
        assert_eq!(r[0], vec![GRID_EPS, GRID_EPS]);
        assert_eq!(r[1], vec![GRID_EPS, 1.0 / 3.0]);
        assert_eq!(r[3], vec![GRID_EPS, 1.0 - GRID_EPS]);
        assert_eq!(r[4], vec![0.5, GRID_EPS]);
        assert_eq!(r[11], vec![1.0 - GRID_EPS, 1.0 - GRID_EPS]);
        // Every (k1, k2) pair exactly once.
        let mut pairs: Vec<(u64, u64)> = r
            .iter()
            .map(|p| ((p[0] * 2.0).round() as u64, (p[1] * 3.0).round() as u64))
            .collect();
        pairs.sort();
        pairs.dedup();
        assert_eq!(pairs.len(), 12);
        assert_eq!(g2.block(3), Block::Grid);
        assert!(Grid2::new(u64::MAX, 2).is_err());
        assert!(Grid1::new(0).is_err());
    }

    #[test]
    fn morris_trajectories_are_one_factor_steps() {
        let (r, d, p) = (50u32, 6usize, 4u32);
        let m = MorrisDesign::new(r, d, p, 42).unwrap();
        assert_eq!(m.delta(), 2.0 / 3.0);
        assert_eq!(m.len(), u64::from(r) * (d as u64 + 1));
        let mut starts_high = 0;
        for t in 0..u64::from(r) {
            let mut changed = vec![false; d];
            for k in 0..=d as u64 {
                let i = t * (d as u64 + 1) + k;
                let mut lv = vec![0u32; d];
                let mut x = vec![0.0; d];
                let mut y = vec![0.0; d];
                m.grid_levels(i, &mut lv);
                m.grid_point(i, &mut x);
                m.point(i, &mut y);
                for c in 0..d {
                    assert!(lv[c] < p);
                    assert_eq!(x[c], f64::from(lv[c]) / f64::from(p - 1));
                    assert_eq!(y[c], clamp_grid(x[c]));
                }
                let (tt, kk, f, delta) = m.step_info(i);
                assert_eq!((u64::from(tt), u64::from(kk)), (t, k));
                assert_eq!(
                    m.block(i),
                    Block::MorrisStep {
                        trajectory: tt,
                        step: kk
                    }
                );
                if k == 0 {
                    assert_eq!((f, delta), (None, 0.0));
                    starts_high += lv.iter().filter(|&&l| l >= p / 2).count();
                    continue;
                }
                let mut prev_lv = vec![0u32; d];
                let mut prev_x = vec![0.0; d];
                m.grid_levels(i - 1, &mut prev_lv);
                m.grid_point(i - 1, &mut prev_x);
                let diffs: Vec<usize> = (0..d).filter(|&c| lv[c] != prev_lv[c]).collect();
                assert_eq!(diffs.len(), 1, "row {i}: {diffs:?}");
                let c = diffs[0];
                assert_eq!(Some(c), f);
                assert!(!changed[c], "factor {c} moved twice");
                changed[c] = true;
                let step = i64::from(lv[c]) - i64::from(prev_lv[c]);
                assert_eq!(step.unsigned_abs(), u64::from(p / 2));
                assert_eq!(step.signum() as f64 * m.delta(), delta);
                assert!((x[c] - prev_x[c] - delta).abs() < 4.0 * f64::EPSILON);
            }
            assert!(changed.iter().all(|&b| b));
        }
        // Signs are random: some trajectories start in the upper half.
        assert!(starts_high > 0 && starts_high < r as usize * d);
    }

    #[test]
    fn morris_levels_validated_and_delta() {
        assert!(MorrisDesign::new(1, 1, 3, 0).is_err());
        assert!(MorrisDesign::new(1, 1, 0, 0).is_err());
        let e = MorrisDesign::new(1, 2, 5, 0).unwrap_err();
        assert!(
            e.to_string().starts_with("morris: levels must be even"),
            "{e}"
        );
        let m = MorrisDesign::new(3, 2, 2, 0).unwrap();
        assert_eq!(m.delta(), 1.0);
        let m6 = MorrisDesign::new(3, 2, 6, 0).unwrap();
        assert_eq!(m6.delta(), 0.6);
        assert_eq!(m6.levels(), 6);
    }

    #[test]
    fn block_labels_are_stable() {
        assert_eq!(Block::Sample.label(), "sample");
        assert_eq!(Block::A.label(), "A");
        assert_eq!(Block::B.label(), "B");
        assert_eq!(Block::AB(3).label(), "AB_3");
        assert_eq!(Block::BA(3).label(), "BA_3");
        assert_eq!(Block::Grid.label(), "grid");
        assert_eq!(
            Block::MorrisStep {
                trajectory: 2,
                step: 1
            }
            .label(),
            "morris"
        );
        let names: Vec<_> = all_designs().iter().map(|d| d.name()).collect();
        assert!(names.contains(&"latin_hypercube") && names.contains(&"saltelli"));
    }
}
