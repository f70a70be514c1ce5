//! Owen-scrambled Sobol' points by index: Joe–Kuo direction numbers (256 dimensions, 32
//! bits, so up to 2^32 points) and Burley's hash-based nested uniform scrambling.
//!
//! Point `i`, coordinate `j` under seed `s` is computed from `(i, j, s)` alone:
//!
//! 1. the index is shuffled by a nested uniform scramble of its bits (Burley 2020, §4),
//!    which maps the first 2^m indices onto one aligned block of 2^m Sobol' indices, so
//!    every prefix of 2^m points is still a (t, m, s)-net;
//! 2. the Sobol' point is the XOR of the direction vectors v_j,k over the set bits k of the
//!    shuffled index (Sobol' 1967; direction numbers `new-joe-kuo-6.21201`, Joe & Kuo
//!    2008, in `data/sobol/`);
//! 3. its 32 bits are scrambled by a nested uniform (Owen 1995) scramble seeded per
//!    dimension: bit b of the result depends on bit b and the bits above it only, and for
//!    each prefix of bits it is a permutation, so nets stay nets (tested below). The
//!    permutation is Laine & Karras's hash on the reversed bits, with the constants of
//!    Vegdahl's improved version (Burley 2020; N. Vegdahl, "Building a better LK hash",
//!    2021).
//!
//! Reference: B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4), 2020.

use std::sync::OnceLock;

/// Dimensions available (the Joe–Kuo lines in `data/sobol/`, plus dimension 1).
pub const DIMS: usize = 256;

/// Bits per coordinate: direction vectors are 32-bit, so indices below 2^32 are distinct.
pub const BITS: u32 = 32;

/// The Joe–Kuo direction numbers (first 256 lines of `new-joe-kuo-6.21201`).
const JOE_KUO: &str = include_str!("../../data/sobol/new-joe-kuo-6.256.txt");

/// Direction vectors `v[j][k]` for dimensions `j < DIMS` and bits `k < 32`.
fn vectors() -> &'static [[u32; 32]; DIMS] {
    static V: OnceLock<Box<[[u32; 32]; DIMS]>> = OnceLock::new();
    V.get_or_init(|| {
        let mut v = Box::new([[0u32; 32]; DIMS]);
        // Dimension 1: the van der Corput sequence in base 2.
        for k in 0..32 {
            v[0][k] = 1 << (31 - k);
        }
        let mut j = 1;
        for line in JOE_KUO.lines().skip(1) {
            let f: Vec<u32> = line
                .split_whitespace()
                .map(|t| t.parse().expect("data/sobol: a number"))
                .collect();
            if f.len() < 4 || j >= DIMS {
                continue;
            }
            let (s, a, m) = (f[1] as usize, f[2], &f[3..]);
            assert_eq!(
                m.len(),
                s,
                "data/sobol: dimension {} has {} m_i",
                f[0],
                m.len()
            );
            let vj = &mut v[j];
            for k in 0..s.min(32) {
                vj[k] = m[k] << (31 - k);
            }
            // Recurrence of Bratley & Fox (1988): v_k = v_{k−s} ⊕ (v_{k−s} >> s) ⊕ ⊕_i a_i v_{k−i}.
            for k in s..32 {
                let mut x = vj[k - s] ^ (vj[k - s] >> s);
                for i in 1..s {
                    if (a >> (s - 1 - i)) & 1 == 1 {
                        x ^= vj[k - i];
                    }
                }
                vj[k] = x;
            }
            j += 1;
        }
        assert_eq!(j, DIMS, "data/sobol: expected {} dimensions", DIMS);
        v
    })
}

/// Coordinate `dim` of the unscrambled Sobol' point `index`, as a 32-bit fraction.
#[inline]
pub fn sobol_bits(index: u32, dim: usize) -> u32 {
    let v = &vectors()[dim];
    let mut x = 0;
    let mut i = index;
    while i != 0 {
        let k = i.trailing_zeros();
        x ^= v[k as usize];
        i &= i - 1;
    }
    x
}

/// Laine–Karras style permutation of reversed bits: every step changes bit b only
/// through bits ≤ b (xor with an even multiple, add, multiply by an odd number), and is
/// invertible. Constants of Vegdahl (2021).
#[inline]
fn lk_hash(mut x: u32, seed: u32) -> u32 {
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x
}

/// Nested uniform scramble of the bits of `x` (most significant bit first).
#[inline]
pub fn owen_scramble(x: u32, seed: u32) -> u32 {
    lk_hash(x.reverse_bits(), seed).reverse_bits()
}

/// A 64-bit mixer (splitmix64's finaliser), for seeds.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The scrambling seeds of one sequence: one for the index shuffle, one per dimension.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scrambler {
    shuffle: u32,
    dims: Vec<u32>,
}

impl Scrambler {
    /// Seeds for dimensions `0..d` (`d <= DIMS`) from a 64-bit seed.
    pub fn new(seed: u64, d: usize) -> Scrambler {
        assert!(d <= DIMS, "at most {DIMS} Sobol' dimensions");
        let s = |k: u64| (mix64(seed ^ mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15))) >> 32) as u32;
        Scrambler {
            shuffle: s(u64::MAX),
            dims: (0..d as u64).map(s).collect(),
        }
    }

    /// The shuffled Sobol' index of point `index`.
    #[inline]
    pub fn shuffled(&self, index: u32) -> u32 {
        owen_scramble(index, self.shuffle)
    }

    /// Coordinate `dim` of the point whose shuffled index is `shuffled`, as a 32-bit
    /// fraction.
    #[inline]
    pub fn coord_bits(&self, shuffled: u32, dim: usize) -> u32 {
        owen_scramble(sobol_bits(shuffled, dim), self.dims[dim])
    }

    /// Coordinate `dim` of point `index` in (0, 1): the centre of its 2^-32 cell,
    /// `(k + 1/2)/2^32`, in [2^-33, 1 − 2^-33].
    #[inline]
    pub fn coord(&self, shuffled: u32, dim: usize) -> f64 {
        to_open(self.coord_bits(shuffled, dim))
    }

    /// All `out.len()` coordinates of point `index`.
    pub fn point(&self, index: u32, out: &mut [f64]) {
        let i = self.shuffled(index);
        for (j, x) in out.iter_mut().enumerate() {
            *x = self.coord(i, j);
        }
    }
}

/// `(k + 1/2)/2^32`: exact in f64, strictly inside (0, 1).
#[inline]
pub fn to_open(k: u32) -> f64 {
    (f64::from(k) + 0.5) * (1.0 / 4_294_967_296.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unscrambled_points_follow_the_direction_numbers() {
        // Natural order (point i = XOR of v_k over the set bits k of i), by hand from the
        // file: dimension 1 is van der Corput; dimension 2 (s = 1, a = 0, m = 1) has
        // v = 1/2, 3/4, 5/8, ...; dimension 3 (s = 2, a = 1, m = 1 3) has
        // v = 1/2, 3/4, 3/8, ....
        let f = |i: u32, d: usize| f64::from(sobol_bits(i, d)) / 4_294_967_296.0;
        let d1: Vec<f64> = (0..8).map(|i| f(i, 0)).collect();
        assert_eq!(d1, [0.0, 0.5, 0.25, 0.75, 0.125, 0.625, 0.375, 0.875]);
        let d2: Vec<f64> = (0..8).map(|i| f(i, 1)).collect();
        assert_eq!(d2, [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875]);
        let d3: Vec<f64> = (0..8).map(|i| f(i, 2)).collect();
        assert_eq!(d3, [0.0, 0.5, 0.75, 0.25, 0.375, 0.875, 0.625, 0.125]);
        // The last line of the file is dimension 256: v_0 = m_1·2^31 = 2^31.
        assert_eq!(vectors()[255][0], 1 << 31);
        assert_eq!(vectors()[255][1], 1 << 30); // m_2 = 1
        assert_eq!(vectors()[255][3], 5 << 28); // m_4 = 5
    }

    #[test]
    fn owen_scramble_is_a_nested_permutation() {
        // For each prefix length b, the top b bits of the output depend only on the top b
        // bits of the input, and distinct prefixes map to distinct prefixes.
        for seed in [0u32, 1, 0xdead_beef] {
            for b in [1u32, 3, 8] {
                let mut seen = vec![None; 1 << b];
                for x in 0..(1u32 << 12) {
                    let xin = x << 20; // top 12 bits vary
                    let prefix_in = xin >> (32 - b);
                    let prefix_out = owen_scramble(xin, seed) >> (32 - b);
                    match seen[prefix_in as usize] {
                        None => seen[prefix_in as usize] = Some(prefix_out),
                        Some(p) => assert_eq!(p, prefix_out, "seed {seed} b {b}"),
                    }
                }
                let mut outs: Vec<u32> = seen.iter().map(|p| p.unwrap()).collect();
                outs.sort();
                outs.dedup();
                assert_eq!(outs.len(), 1 << b, "seed {seed} b {b}: not a permutation");
            }
        }
    }
}
