//! Keyed lazy permutation of `0..n`: a small Feistel network over the next power of two, with cycle walking.
//!
//! # Construction
//!
//! Let `b = ceil(log2(n))` (so `2^b` is the next power of two `>= n`). A value
//! `x < 2^b` is split into a high half `hi` of `floor(b/2)` bits and a low half
//! `lo` of `ceil(b/2)` bits. Round `r` (of [`ROUNDS`]) alternates which half is
//! modified:
//!
//! * even `r`: `hi ^= F(k_r, lo) mod 2^|hi|`
//! * odd `r`:  `lo ^= F(k_r, hi) mod 2^|lo|`
//!
//! Each round is an involution of `0..2^b` (xor of one half with a function of
//! the other), so the composition is a bijection of `0..2^b` whatever the round
//! function `F`; this is the alternating ("unbalanced") Feistel scheme of Luby &
//! Rackoff (1988) as used for format-preserving encryption (Black & Rogaway,
//! "Ciphers with Arbitrary Finite Domains", CT-RSA 2002). `F(k, v)` is the
//! 64-bit finaliser of MurmurHash3 applied to `v ^ k`.
//!
//! To restrict the bijection to `0..n` we use **cycle walking** (Black &
//! Rogaway 2002, section 3): apply the permutation repeatedly until the value
//! falls below `n`. The orbit of `x < n` returns to `x`, so this terminates and
//! the result is a bijection of `0..n`; since `2^b < 2n` the expected number of
//! walks is below 2.
//!
//! Nothing is stored per element: a permutation is its `n`, bit split and
//! `ROUNDS` round keys, so any element is available in O(1) memory.

/// Number of Feistel rounds. Eight rounds of a full 64-bit mixer are far more
/// than needed for stratification designs; the cost is negligible.
pub(crate) const ROUNDS: usize = 8;

/// MurmurHash3 64-bit finaliser (`fmix64`, Appleby 2011): a bijective avalanche mixer.
#[inline]
pub(crate) fn mix64(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^= x >> 33;
    x
}

/// A keyed bijection of `0..n` evaluated lazily (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct FeistelPermutation {
    n: u64,
    lo_bits: u32,
    lo_mask: u64,
    hi_mask: u64,
    keys: [u64; ROUNDS],
}

impl FeistelPermutation {
    /// Permutation of `0..n` for the given round keys. `n` must be in `1..=2^63`.
    pub(crate) fn new(n: u64, keys: [u64; ROUNDS]) -> Self {
        assert!(
            (1..=1u64 << 63).contains(&n),
            "FeistelPermutation: n out of range"
        );
        // b = ceil(log2 n): the number of bits of n - 1 (0 for n = 1).
        let bits = 64 - (n - 1).leading_zeros();
        let lo_bits = bits.div_ceil(2);
        let hi_bits = bits / 2;
        Self {
            n,
            lo_bits,
            lo_mask: (1u64 << lo_bits) - 1,
            hi_mask: (1u64 << hi_bits) - 1,
            keys,
        }
    }

    /// Size of the permuted domain.
    #[cfg(test)]
    pub(crate) fn n(&self) -> u64 {
        self.n
    }

    /// One pass of the Feistel network over `0..2^b`.
    #[inline]
    fn forward_pow2(&self, x: u64) -> u64 {
        let mut lo = x & self.lo_mask;
        let mut hi = x >> self.lo_bits;
        for (r, &k) in self.keys.iter().enumerate() {
            if r % 2 == 0 {
                hi ^= mix64(lo ^ k) & self.hi_mask;
            } else {
                lo ^= mix64(hi ^ k) & self.lo_mask;
            }
        }
        (hi << self.lo_bits) | lo
    }

    /// Inverse pass of the Feistel network over `0..2^b` (rounds in reverse).
    #[cfg(test)]
    fn inverse_pow2(&self, x: u64) -> u64 {
        let mut lo = x & self.lo_mask;
        let mut hi = x >> self.lo_bits;
        for (r, &k) in self.keys.iter().enumerate().rev() {
            if r % 2 == 0 {
                hi ^= mix64(lo ^ k) & self.hi_mask;
            } else {
                lo ^= mix64(hi ^ k) & self.lo_mask;
            }
        }
        (hi << self.lo_bits) | lo
    }

    /// Image of `x` (`x < n`) under the permutation, by cycle walking.
    #[inline]
    pub(crate) fn apply(&self, x: u64) -> u64 {
        assert!(
            x < self.n,
            "FeistelPermutation::apply: {x} >= n = {}",
            self.n
        );
        let mut y = self.forward_pow2(x);
        while y >= self.n {
            y = self.forward_pow2(y);
        }
        y
    }

    /// Preimage of `y` (`y < n`): cycle walking with the inverse network.
    #[cfg(test)]
    pub(crate) fn invert(&self, y: u64) -> u64 {
        assert!(
            y < self.n,
            "FeistelPermutation::invert: {y} >= n = {}",
            self.n
        );
        let mut x = self.inverse_pow2(y);
        while x >= self.n {
            x = self.inverse_pow2(x);
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(s: u64) -> [u64; ROUNDS] {
        std::array::from_fn(|r| mix64(s.wrapping_mul(31).wrapping_add(r as u64 + 1)))
    }

    #[test]
    fn is_bijection_for_many_sizes() {
        for n in [
            1u64, 2, 3, 4, 5, 7, 8, 9, 31, 64, 100, 777, 1000, 1024, 4097,
        ] {
            let p = FeistelPermutation::new(n, keys(n));
            assert_eq!(p.n(), n);
            let mut seen = vec![false; n as usize];
            for x in 0..n {
                let y = p.apply(x);
                assert!(y < n);
                assert!(!seen[y as usize], "n = {n}: {y} hit twice");
                seen[y as usize] = true;
                assert_eq!(p.invert(y), x, "n = {n}: inverse fails at {x}");
            }
        }
    }

    #[test]
    fn keys_change_the_permutation_and_it_is_not_identity() {
        let n = 1000;
        let a = FeistelPermutation::new(n, keys(1));
        let b = FeistelPermutation::new(n, keys(2));
        let fixed_a = (0..n).filter(|&x| a.apply(x) == x).count();
        let same = (0..n).filter(|&x| a.apply(x) == b.apply(x)).count();
        // A random permutation has ~1 fixed point and ~1 agreement with another.
        assert!(fixed_a < 10, "{fixed_a} fixed points");
        assert!(same < 10, "{same} agreements");
    }
}
