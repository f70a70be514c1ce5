//! Branch-free `f64` math kernels and run-time instruction-set dispatch for the wheel
//! models' fast paths: polynomial exp, expm1, ln, sin/cos and versine, lane helpers, and
//! [`dispatch`], which runs a [`Kernel`] in the best copy the CPU supports.
//!
//! # Why these kernels
//!
//! A wheel–soil contact integral evaluates a handful of transcendental functions per
//! quadrature node (σ = k·(cos θ − cos θ_en)^n is one ln and one exp; Janosi–Hanamoto
//! shear is an expm1), tens of times per evaluation. libm calls are opaque to the
//! vectoriser and branch on their argument; these kernels are `#[inline(always)]`,
//! branch-free (every select is a mask or a blend) and written on plain `f64`, so that a
//! loop over lanes (`for l in 0..N { ... }` on `[f64; N]` arrays) compiles to vector
//! instructions. Accuracy: below 2 ulp against `std` on the stated ranges (tested in
//! `tests::fast_kernels_are_accurate`); coefficients are near-minimax fits or Taylor
//! series, each below 1.4e-17 relative truncation.
//!
//! # How to use them
//!
//! Every kernel takes a `const F: bool`: `true` fuses `a·b + c` into one FMA (only valid
//! inside code compiled with the `fma` target feature), `false` rounds twice (any CPU).
//! A model writes its fast path as a function generic over `F` (and, if it vectorises
//! across evaluations, over the lane count `N`), wraps it in a type implementing
//! [`Kernel`], and calls [`dispatch`]:
//!
//! ```
//! use grouser::model::simd::{self, Kernel};
//!
//! /// Σ e^(−x_i) over a slice.
//! struct SumExp<'a>(&'a [f64]);
//!
//! impl Kernel for SumExp<'_> {
//!     type Output = f64;
//!     #[inline(always)]
//!     fn run<const F: bool, const N: usize>(self) -> f64 {
//!         let mut acc = [0.0f64; N];
//!         let mut chunks = self.0.chunks_exact(N);
//!         for c in &mut chunks {
//!             for l in 0..N {
//!                 acc[l] += simd::exp::<F>(-c[l]);
//!             }
//!         }
//!         let tail: f64 = chunks.remainder().iter().map(|&x| simd::exp::<F>(-x)).sum();
//!         acc.iter().sum::<f64>() + tail
//!     }
//! }
//!
//! let s = simd::dispatch(SumExp(&[0.0, 1.0, 2.0]));
//! assert!((s - (1.0 + (-1.0f64).exp() + (-2.0f64).exp())).abs() < 1e-15);
//! ```
//!
//! `run` must be `#[inline(always)]` (and so must everything it calls), so that its body
//! is compiled inside the target-feature copy that [`dispatch`] selects; a call that is not
//! inlined runs baseline code.
//!
//! # Ranges
//!
//! | kernel | valid for | notes |
//! |---|---|---|
//! | [`exp`] | any x | NaN propagates; overflow +inf, underflow subnormal/0 |
//! | [`exp_m1`] | any x | accurate near 0; +inf from x > 709.43 (true overflow 709.78) |
//! | [`exp_m1_tier`] | \|x\| ≤ 1/8, 0.34, 0.68 or any (`TIER_*`) | shorter polynomials for bounded arguments |
//! | [`exp_m1_tiny`] | \|x\| ≤ 1/64 | 7-term series |
//! | [`ln`] | finite x > 0 (normal or subnormal) | |
//! | [`sin_cos`] | \|x\| ≤ 1e5 | Cody–Waite reduction by π/2 |
//! | [`sin_vers`] | \|r\| ≤ π/4 | (sin r, 1 − cos r) without cancellation |
//! | [`sin_vers_tier`] | \|r\| ≤ 1/4 (`TIER_SMALL`) or π/4 | |

/// Lanes of one AVX2 register of `f64`; the blocks of the node-vectorised fast paths.
pub const W: usize = 4;

/// A kernel with one copy per instruction-set level, run by [`dispatch`].
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The kernel's body. `F`: whether [`mad`] may fuse (true only in the FMA copies).
    /// `N`: the number of `f64` lanes a kernel that vectorises across independent items
    /// should use in this copy (8 with AVX-512, 4 with AVX2+FMA and in the baseline). A kernel
    /// whose results must not depend on the CPU beyond `F` must not let `N` change its
    /// arithmetic per lane. Must be `#[inline(always)]`.
    fn run<const F: bool, const N: usize>(self) -> Self::Output;
}

/// The AVX2+FMA copy of `k` (selected at run time).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run::<true, 4>()
}

/// The AVX-512 copy of `k` (x86-64-v4: F, VL, DQ, BW; selected at run time).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn run_avx512<K: Kernel>(k: K) -> K::Output {
    k.run::<true, 8>()
}

/// An instruction-set level with a copy of every kernel, lowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// The compilation target's baseline (SSE2 on x86-64): `F = false`, `N = 4`.
    Baseline,
    /// AVX2 and FMA: `F = true`, `N = 4`.
    Avx2,
    /// AVX-512 (F, VL, DQ, BW) with FMA: `F = true`, `N = 8`.
    Avx512,
}

/// The best level this CPU supports (detected once by `std`, then a cached load).
#[inline]
pub fn level() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") {
            if has!("avx512f") && has!("avx512vl") && has!("avx512dq") && has!("avx512bw") {
                return Level::Avx512;
            }
            return Level::Avx2;
        }
    }
    Level::Baseline
}

/// Whether [`dispatch`] runs the fused (`F = true`) copies on this CPU.
pub fn fuses() -> bool {
    level() != Level::Baseline
}

/// Runs `k` in the best copy this CPU supports ([`level`]): AVX-512 (`N = 8`) or AVX2
/// (`N = 4`), both with FMA, on x86-64 CPUs that have them, else the baseline copy
/// (`F = false`, `N = 4`).
#[inline]
pub fn dispatch<K: Kernel>(k: K) -> K::Output {
    dispatch_at(level(), k)
}

/// Runs `k` in the copy for `want`, or for [`level`] where this CPU does not support
/// `want` (for benchmarks comparing the levels on one machine).
#[inline]
pub fn dispatch_at<K: Kernel>(want: Level, k: K) -> K::Output {
    match want.min(level()) {
        // SAFETY: `level` checked that the CPU has every feature the copy is compiled for.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { run_avx512(k) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { run_avx2(k) },
        _ => k.run::<false, 4>(),
    }
}

/// `a·b + c`, fused where the target has FMA (`F = true` only inside the FMA copy).
#[inline(always)]
pub fn mad<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F { a.mul_add(b, c) } else { a * b + c }
}

/// `c[0] + c[1]·z + ... + c[K−1]·z^(K−1)`: the two lowest orders as in Horner's scheme
/// (so the final roundings are Horner's), the rest by Estrin's scheme (pairs combined
/// with z, z², z⁴, ...): about log2(K) + 2 dependent steps instead of K − 1, which
/// matters where a loop is latency-bound (as the node-vectorised paths are).
#[inline(always)]
pub fn horner<const F: bool, const K: usize>(z: f64, c: &[f64; K]) -> f64 {
    const { assert!(K >= 1 && K <= 34) };
    if K <= 3 {
        let mut p = c[K - 1];
        let mut i = K - 1;
        while i > 0 {
            i -= 1;
            p = mad::<F>(p, z, c[i]);
        }
        return p;
    }
    let mut t = [0.0f64; 32];
    t[..K - 2].copy_from_slice(&c[2..]);
    let mut n = K - 2;
    let mut p = z;
    while n > 1 {
        let mut j = 0;
        while 2 * j < n {
            t[j] = if 2 * j + 1 < n {
                mad::<F>(t[2 * j + 1], p, t[2 * j])
            } else {
                t[2 * j]
            };
            j += 1;
        }
        n = n.div_ceil(2);
        p *= p;
    }
    mad::<F>(mad::<F>(t[0], z, c[1]), z, c[0])
}

const fn inv_factorials<const K: usize>(first: u32, step: u32, alternate: bool) -> [f64; K] {
    // c[i] = ±1/(first + step·i)!
    let mut c = [0.0; K];
    let mut i = 0;
    while i < K {
        let m = first + step * i as u32;
        let mut f = 1.0;
        let mut j = 2;
        while j <= m {
            f *= j as f64;
            j += 1;
        }
        c[i] = if alternate && i % 2 == 1 {
            -1.0 / f
        } else {
            1.0 / f
        };
        i += 1;
    }
    c
}

// Polynomial coefficients. The `*_MM` sets are near-minimax fits (Chebyshev
// interpolation in 50-digit arithmetic, coefficients rounded to f64; max relative error
// of the rounded polynomial on its interval as stated, below 2^-56 = 1.4e-17 in every
// case); the others are Taylor series. The kernels' accuracy against std (< 2 ulp) is
// tested in `fast_kernels_are_accurate`.

/// sin r/r as a polynomial in z = r², |r| ≤ π/4 (error 1.3e-17).
const SIN_MM: [f64; 7] = [
    1.0,
    -0.16666666666666616,
    0.008333333333320363,
    -0.000198412698286503,
    2.755731337640013e-06,
    -2.5050716974102745e-08,
    1.5894736651849094e-10,
];
/// vers r/r² = (1 − cos r)/r² in z = r², |r| ≤ π/4 (error 1.5e-18).
const VERS_MM: [f64; 7] = [
    0.5,
    -0.04166666666666664,
    0.0013888888888880775,
    -2.480158729369346e-05,
    2.7557315566341895e-07,
    -2.0875886738047052e-09,
    1.1367998654022494e-11,
];
/// Taylor series of sin r/r and vers r/r² in z = r² for |r| ≤ 1/4 (truncation < 1e-17).
const SIN6: [f64; 6] = inv_factorials::<6>(1, 2, true);
const VERS6: [f64; 6] = inv_factorials::<6>(2, 2, true);
/// (e^r − 1)/r, |r| ≤ ln2/2, 11 coefficients (error 2.4e-17): the reduced argument of
/// `exp` and `exp_m1`.
const EXPM1_11: [f64; 11] = [
    1.0,
    0.5000000000000006,
    0.1666666666666667,
    0.04166666666657314,
    0.008333333333326141,
    0.0013888888932488599,
    0.00019841269874800493,
    2.4801504346997686e-05,
    2.7557255425746435e-06,
    2.7626357241447223e-07,
    2.510520637395701e-08,
];
/// (e^x − 1)/x, |x| ≤ ln2/2 (error 1.8e-18): tiers MID and WIDE without reduction.
const EXPM1_MM: [f64; 12] = [
    1.0,
    0.5,
    0.1666666666666668,
    0.04166666666666668,
    0.008333333333319601,
    0.0013888888888879082,
    0.00019841269890047113,
    2.480158733642132e-05,
    2.7557240918578656e-06,
    2.755726330147453e-07,
    2.511003760607976e-08,
    2.091812945504989e-09,
];
/// (e^x − 1)/x, |x| ≤ 1/8 (error 1.1e-17): tier SMALL.
const EXPM1_SMALL_MM: [f64; 9] = [
    1.0,
    0.49999999999999944,
    0.1666666666666666,
    0.041666666667159555,
    0.00833333333337814,
    0.0013888887753297243,
    0.00019841268808950876,
    2.481127714200542e-05,
    2.7566127929189027e-06,
];
/// (e^x − 1)/x = Σ x^k/(k+1)!, k ≤ 6, |x| ≤ 1/64 (truncation < 6e-18): lateral tier.
const EXPM1_7: [f64; 7] = inv_factorials::<7>(1, 1, false);
/// ln m = f·P(f), f = m − 1, m ∈ [√½, √2): Chebyshev interpolant of log1p(f)/f at 21
/// nodes (50-digit arithmetic), coefficients rounded to f64 (relative error 2.5e-17). No
/// division: on the ratio-2 interval this needs degree 20, against 8 terms in s² of the
/// atanh series in s = (m − 1)/(m + 1), but one vector division costs the issue
/// throughput of ~30 FMAs.
const LOG1P_MM: [f64; 21] = [
    1.0,
    -0.5000000000000004,
    0.33333333333332743,
    -0.24999999999974418,
    0.20000000000149037,
    -0.1666666667138451,
    0.14285714273397784,
    -0.12499999601468635,
    0.11111111418906434,
    -0.10000018224285462,
    0.09090917973087682,
    -0.08332850783237133,
    0.0769159854322757,
    -0.07150262128235735,
    0.06684296177196371,
    -0.061900598300090454,
    0.056666906356964954,
    -0.05707612212605521,
    0.0652589937253437,
    -0.059241499774533246,
    0.025489911800405576,
];

/// (sin r, 1 − cos r) for |r| ≤ π/4.
#[inline(always)]
pub fn sin_vers<const F: bool>(r: f64) -> (f64, f64) {
    let z = r * r;
    (
        r * horner::<F, 7>(z, &SIN_MM),
        z * horner::<F, 7>(z, &VERS_MM),
    )
}

/// 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
const MAGIC: f64 = 6755399441055744.0;
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;

/// x = n·ln2 + r with |r| ≤ ln2/2: (r, s1, s2) with 2^n = s1·s2, both halves normal
/// (their product is subnormal, 0 or inf where 2^n is).
#[inline(always)]
fn reduce_exp<const F: bool>(x: f64) -> (f64, f64, f64) {
    let x = x.clamp(-746.0, 710.0); // NaN stays NaN
    let t = mad::<F>(x, std::f64::consts::LOG2_E, MAGIC);
    let n = t - MAGIC;
    let r = mad::<F>(-n, LN2_HI, x);
    let r = mad::<F>(-n, LN2_LO, r);
    // 2^n as 2^n1·2^n2, n1 = round(n/2).
    let t1 = mad::<F>(n, 0.5, MAGIC);
    let n2 = n - (t1 - MAGIC);
    let t2 = n2 + MAGIC;
    let bias = 1023u64.wrapping_sub(MAGIC.to_bits());
    let s1 = f64::from_bits(t1.to_bits().wrapping_add(bias) << 52);
    let s2 = f64::from_bits(t2.to_bits().wrapping_add(bias) << 52);
    (r, s1, s2)
}

/// e^x for any x (NaN propagates; overflow gives +inf, underflow subnormals/0).
#[inline(always)]
pub fn exp<const F: bool>(x: f64) -> f64 {
    let (r, s1, s2) = reduce_exp::<F>(x);
    let pm1 = r * horner::<F, 11>(r, &EXPM1_11);
    mad::<F>(s1, pm1, s1) * s2
}

/// e^x − 1 for any x, accurate near 0: 2^n·(e^r − 1) + (2^n − 1), where 2^n − 1 is
/// exact (0 for |x| ≤ ln2/2). +inf from x > 709.43 (see the body).
#[inline(always)]
pub fn exp_m1<const F: bool>(x: f64) -> f64 {
    // Below −64 the result is −1 to the last bit; on [−64, 709.43], 2^n is a normal number.
    // Above, +inf a little early (the true overflow is at 709.78) rather than finite and
    // wrong.
    const TOP: f64 = 709.43;
    let big = x > TOP;
    let x = x.clamp(-64.0, TOP); // NaN stays NaN
    let t = mad::<F>(x, std::f64::consts::LOG2_E, MAGIC);
    let n = t - MAGIC;
    let r = mad::<F>(-n, LN2_HI, x);
    let r = mad::<F>(-n, LN2_LO, r);
    let s = f64::from_bits(
        t.to_bits()
            .wrapping_add(1023u64.wrapping_sub(MAGIC.to_bits()))
            << 52,
    );
    let pm1 = r * horner::<F, 11>(r, &EXPM1_11);
    let e = mad::<F>(s, pm1, s - 1.0);
    if big { f64::INFINITY } else { e }
}

/// Argument tiers of [`exp_m1_tier`] and [`sin_vers_tier`]: a caller that can bound its
/// arguments picks the shortest accurate polynomial. Tier `TIER_SMALL`: expm1 arguments
/// ≤ 1/8 and angles ≤ 1/4.
pub const TIER_SMALL: u8 = 0;
/// expm1 arguments ≤ 0.34 (angles ≤ π/4).
pub const TIER_MID: u8 = 1;
/// Arguments ≤ 0.68: expm1(x) = e·(e + 2), e = expm1(x/2) by the MID polynomial.
pub const TIER_WIDE: u8 = 2;
/// Any argument (full range reduction).
pub const TIER_ANY: u8 = 3;

/// `exp_m1` for the arguments of tier `T`.
#[inline(always)]
pub fn exp_m1_tier<const F: bool, const T: u8>(x: f64) -> f64 {
    match T {
        TIER_SMALL => x * horner::<F, 9>(x, &EXPM1_SMALL_MM),
        TIER_MID => x * horner::<F, 12>(x, &EXPM1_MM),
        TIER_WIDE => {
            let h = 0.5 * x;
            let e = h * horner::<F, 12>(h, &EXPM1_MM);
            e * (e + 2.0)
        }
        _ => exp_m1::<F>(x),
    }
}

/// `exp_m1` for |x| ≤ 1/64: Σ x^k/k!, k ≤ 7 (truncation below 6e-18).
#[inline(always)]
pub fn exp_m1_tiny<const F: bool>(x: f64) -> f64 {
    x * horner::<F, 7>(x, &EXPM1_7)
}

/// `sin_vers` for the node angles of tier `T`.
#[inline(always)]
pub fn sin_vers_tier<const F: bool, const T: u8>(r: f64) -> (f64, f64) {
    if T == TIER_SMALL {
        let z = r * r;
        (r * horner::<F, 6>(z, &SIN6), z * horner::<F, 6>(z, &VERS6))
    } else {
        sin_vers::<F>(r)
    }
}

/// ln x for finite x > 0 (normal or subnormal).
#[inline(always)]
pub fn ln<const F: bool>(x: f64) -> f64 {
    let sub = x < f64::MIN_POSITIVE;
    let x = if sub { x * 18014398509481984.0 } else { x }; // 2^54
    let k_off = if sub { 54.0 } else { 0.0 };
    // Split x = 2^k·m with m in [√½, √2).
    const SQRT_HALF: u64 = 0x3FE6_A09E_667F_3BCD;
    let bits = x.to_bits();
    let kb = bits.wrapping_sub(SQRT_HALF).wrapping_add(1024 << 52) >> 52; // k + 1024
    let m = f64::from_bits(bits.wrapping_sub(kb << 52).wrapping_add(1024 << 52));
    let kf = f64::from_bits(0x4330_0000_0000_0000 | kb) - (4503599627370496.0 + 1024.0) - k_off;
    let f = m - 1.0; // exact (Sterbenz)
    let lm = f * horner::<F, 21>(f, &LOG1P_MM);
    mad::<F>(kf, LN2_HI, mad::<F>(kf, LN2_LO, lm))
}

const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_5e-21;

/// (sin x, cos x) for |x| ≤ 1e5 (Cody–Waite reduction by π/2 in three parts).
#[inline(always)]
pub fn sin_cos<const F: bool>(x: f64) -> (f64, f64) {
    let t = mad::<F>(x, std::f64::consts::FRAC_2_PI, MAGIC);
    let q = t - MAGIC;
    let r = mad::<F>(-q, PIO2_1, x);
    let r = mad::<F>(-q, PIO2_2, r);
    let r = mad::<F>(-q, PIO2_3, r);
    let (sr, vr) = sin_vers::<F>(r);
    let cr = 1.0 - vr;
    // Quadrant q mod 4 from the low bits of t; selects and sign flips by bit masks
    // (branch-free, so that four angles go through one vector pass).
    let q = t.to_bits();
    let swap = 0u64.wrapping_sub(q & 1);
    let (srb, crb) = (sr.to_bits(), cr.to_bits());
    let s = (crb & swap) | (srb & !swap);
    let c = (srb & swap) | (crb & !swap);
    let s = s ^ ((q & 2) << 62);
    let c = c ^ ((q.wrapping_add(1) & 2) << 62);
    (f64::from_bits(s), f64::from_bits(c))
}

/// sin and cos of four angles at once.
#[inline(always)]
pub fn sin_cos4<const F: bool>(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let mut s = [0.0; 4];
    let mut c = [0.0; 4];
    for l in 0..4 {
        (s[l], c[l]) = sin_cos::<F>(x[l]);
    }
    (s, c)
}

/// Lane-wise quotients (one vector division).
#[inline(always)]
pub fn div4(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let mut q = [0.0; 4];
    for l in 0..4 {
        q[l] = a[l] / b[l];
    }
    q
}

#[cfg(test)]
pub(crate) mod kernels {
    //! The kernels at both settings of `F`, for the tests.
    macro_rules! both {
        ($($name:ident => $k:ident $(<$t:ident>)? -> $ret:ty;)*) => {$(
            pub fn $name(x: f64, fused: bool) -> $ret {
                if fused {
                    super::$k::<true $(, { super::$t })?>(x)
                } else {
                    super::$k::<false $(, { super::$t })?>(x)
                }
            }
        )*};
    }
    both! {
        exp => exp -> f64;
        ln => ln -> f64;
        exp_m1 => exp_m1 -> f64;
        exp_m1_small => exp_m1_tier<TIER_SMALL> -> f64;
        exp_m1_mid => exp_m1_tier<TIER_MID> -> f64;
        exp_m1_wide => exp_m1_tier<TIER_WIDE> -> f64;
        exp_m1_tiny => exp_m1_tiny -> f64;
        sin_cos => sin_cos -> (f64, f64);
        sin_vers => sin_vers -> (f64, f64);
        sin_vers_small => sin_vers_tier<TIER_SMALL> -> (f64, f64);
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_4;

    #[test]
    fn fast_kernels_are_accurate() {
        use super::kernels;
        let rel = |a: f64, b: f64| {
            if b == 0.0 {
                a.abs()
            } else {
                ((a - b) / b).abs()
            }
        };
        for fused in [false, true] {
            let mut x = -708.0;
            while x < 709.7 {
                assert!(rel(kernels::exp(x, fused), x.exp()) < 4e-16, "exp({x})");
                x += 0.0137;
            }
            let mut x = -40.0;
            while x < 700.0 {
                for y in [x, x * 1e-7, x * 1e-13] {
                    assert!(
                        rel(kernels::exp_m1(y, fused), y.exp_m1()) < 4e-16,
                        "exp_m1({y})"
                    );
                }
                x += 0.0137;
            }
            // the tiered kernels on their ranges
            let mut y: f64 = -0.68;
            while y <= 0.68 {
                let e = y.exp_m1();
                assert!(
                    rel(kernels::exp_m1_wide(y, fused), e) < 5e-16,
                    "exp_m1_wide({y})"
                );
                y += 0.000_41;
            }
            let mut y: f64 = -0.34;
            while y <= 0.34 {
                let e = y.exp_m1();
                assert!(
                    rel(kernels::exp_m1_mid(y, fused), e) < 4e-16,
                    "exp_m1_mid({y})"
                );
                if y.abs() <= 1.0 / 64.0 {
                    assert!(
                        rel(kernels::exp_m1_tiny(y, fused), e) < 4e-16,
                        "exp_m1_tiny({y})"
                    );
                }
                if y.abs() <= 0.125 {
                    assert!(
                        rel(kernels::exp_m1_small(y, fused), e) < 4e-16,
                        "exp_m1_small({y})"
                    );
                }
                y += 0.000_37;
            }
            let mut r = 1e-9;
            while r <= 0.25 {
                let (s, v) = kernels::sin_vers_small(r, fused);
                let vers = 2.0 * (0.5 * r).sin().powi(2);
                assert!(
                    rel(s, r.sin()) < 3e-16 && rel(v, vers) < 5e-16,
                    "sin_vers_small({r})"
                );
                r *= 1.01;
            }
            assert_eq!(kernels::exp_m1(-800.0, fused), -1.0);
            assert_eq!(kernels::exp_m1(-64.5, fused), -1.0);
            assert_eq!(kernels::exp_m1(709.5, fused), f64::INFINITY);
            assert!(rel(kernels::exp_m1(709.42, fused), 709.42f64.exp_m1()) < 4e-16);
            assert_eq!(kernels::exp_m1(-0.0, fused), 0.0);
            assert!(kernels::exp_m1(f64::NAN, fused).is_nan());
            assert_eq!(kernels::exp_m1(0.0, fused), 0.0);
            assert_eq!(kernels::exp(710.0, fused), f64::INFINITY);
            assert_eq!(kernels::exp(-800.0, fused), 0.0);
            assert!(kernels::exp(f64::NAN, fused).is_nan());
            assert!(rel(kernels::exp(-740.0, fused), (-740.0f64).exp()) < 1e-3); // subnormal
            for e in -1074..1024 {
                for m in [1.0, 1.1, 1.3, 1.41, 1.42, 1.5, 1.9] {
                    let x = m * 2f64.powi(e);
                    if x.is_finite() && x > 0.0 {
                        let (a, b) = (kernels::ln(x, fused), x.ln());
                        assert!(
                            (a - b).abs() <= 3e-16 * b.abs().max(1.0),
                            "ln({x}): {a} vs {b}"
                        );
                    }
                }
            }
            let mut x = -20.0;
            while x < 20.0 {
                let (s, c) = kernels::sin_cos(x, fused);
                assert!(
                    (s - x.sin()).abs() < 3e-16 && (c - x.cos()).abs() < 3e-16,
                    "sin_cos({x})"
                );
                x += 0.00731;
            }
            // relative accuracy next to the zeros used by the model (cos near π/2)
            for x in [1e-4, 1e-6, 1e-7, -1e-7].map(|d| std::f64::consts::FRAC_PI_2 - d) {
                let (_, c) = kernels::sin_cos(x, fused);
                assert!(rel(c, x.cos()) < 1e-15, "cos({x})");
            }
            let mut r = 1e-9;
            while r <= FRAC_PI_4 {
                let (s, v) = kernels::sin_vers(r, fused);
                let vers = 2.0 * (0.5 * r).sin().powi(2);
                assert!(
                    rel(s, r.sin()) < 3e-16 && rel(v, vers) < 5e-16,
                    "sin_vers({r})"
                );
                r *= 1.01;
            }
        }
    }
}
