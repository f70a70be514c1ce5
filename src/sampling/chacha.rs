//! ChaCha8 keystreams of consecutive streams side by side, one SIMD lane per stream: the
//! words `rand_chacha`'s `ChaCha8Rng` gives, for many Monte Carlo rows at once.
//!
//! The Monte Carlo design gives row `i` the first words of stream `i` of
//! `ChaCha8Rng::seed_from_u64(seed)` (`designs.rs`, "Random streams"). `rand_chacha`
//! computes four consecutive blocks of one stream at a time (256 bytes, of which a
//! 2-input row reads 16), and a row that creates its own generator pays for all four.
//! Here the state words of `L` rows' streams sit side by side (`[u32; L]` per word), so
//! one pass of the 8 rounds yields block `b` of `L` streams, vectorised across streams by
//! the compiler (`L` = 4 on the baseline, 8 with AVX2, 16 with AVX-512, chosen at run time
//! by [`simd::dispatch`]). The arithmetic is 32-bit integer only, so the words are the
//! same at every level, bit for bit those of `rand_chacha` (tested below).
//!
//! Reference: D. J. Bernstein, "ChaCha, a variant of Salsa20" (2008): state words 0–3
//! the constants "expand 32-byte k", 4–11 the key, 12–13 the 64-bit block counter,
//! 14–15 the 64-bit stream (nonce), as `rand_chacha` lays them out.

// Lane loops index several arrays at one lane (`x[a][l]`, `x[b][l]`): the form the
// vectoriser turns into one instruction per state word.
#![allow(clippy::needless_range_loop)]

use crate::model::simd::{self, Kernel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// "expand 32-byte k", little-endian.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// Double rounds of ChaCha8.
const DOUBLE_ROUNDS: usize = 4;

/// The 256-bit key of `ChaCha8Rng::seed_from_u64(seed)` as eight little-endian words.
pub(crate) fn key_of_seed(seed: u64) -> [u32; 8] {
    let bytes = ChaCha8Rng::seed_from_u64(seed).get_seed();
    std::array::from_fn(|i| u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap()))
}

/// One quarter round on every lane.
#[inline(always)]
fn quarter<const L: usize>(x: &mut [[u32; L]; 16], a: usize, b: usize, c: usize, d: usize) {
    for l in 0..L {
        x[a][l] = x[a][l].wrapping_add(x[b][l]);
        x[d][l] = (x[d][l] ^ x[a][l]).rotate_left(16);
        x[c][l] = x[c][l].wrapping_add(x[d][l]);
        x[b][l] = (x[b][l] ^ x[c][l]).rotate_left(12);
        x[a][l] = x[a][l].wrapping_add(x[b][l]);
        x[d][l] = (x[d][l] ^ x[a][l]).rotate_left(8);
        x[c][l] = x[c][l].wrapping_add(x[d][l]);
        x[b][l] = (x[b][l] ^ x[c][l]).rotate_left(7);
    }
}

/// Block `counter` of streams `stream0 .. stream0 + L` (wrapping): word `w` of lane `l`
/// is `out[w][l]`.
#[inline(always)]
fn blocks<const L: usize>(key: &[u32; 8], stream0: u64, counter: u64) -> [[u32; L]; 16] {
    let mut x = [[0u32; L]; 16];
    for w in 0..4 {
        x[w] = [SIGMA[w]; L];
    }
    for w in 0..8 {
        x[4 + w] = [key[w]; L];
    }
    x[12] = [counter as u32; L];
    x[13] = [(counter >> 32) as u32; L];
    for l in 0..L {
        let s = stream0.wrapping_add(l as u64);
        x[14][l] = s as u32;
        x[15][l] = (s >> 32) as u32;
    }
    let init = x;
    for _ in 0..DOUBLE_ROUNDS {
        quarter(&mut x, 0, 4, 8, 12);
        quarter(&mut x, 1, 5, 9, 13);
        quarter(&mut x, 2, 6, 10, 14);
        quarter(&mut x, 3, 7, 11, 15);
        quarter(&mut x, 0, 5, 10, 15);
        quarter(&mut x, 1, 6, 11, 12);
        quarter(&mut x, 2, 7, 8, 13);
        quarter(&mut x, 3, 4, 9, 14);
    }
    for w in 0..16 {
        for l in 0..L {
            x[w][l] = x[w][l].wrapping_add(init[w][l]);
        }
    }
    x
}

/// Rows of `d` values: row `r` (from `start`) holds `map` of the first `d` 64-bit words
/// of stream `start + r`, each word `lo | hi << 32` of two consecutive 32-bit words, as
/// `ChaCha8Rng::next_u64` returns them.
struct Rows<'a, M> {
    key: &'a [u32; 8],
    start: u64,
    d: usize,
    out: &'a mut [f64],
    map: M,
}

impl<M: Fn(u64) -> f64> Rows<'_, M> {
    #[inline(always)]
    fn fill<const L: usize>(self) {
        let d = self.d;
        let rows = self.out.len() / d;
        let mut r0 = 0;
        while r0 < rows {
            let lanes = L.min(rows - r0);
            for b in 0..d.div_ceil(8) {
                let x = blocks::<L>(self.key, self.start.wrapping_add(r0 as u64), b as u64);
                let cols = (d - 8 * b).min(8);
                for l in 0..lanes {
                    let row = &mut self.out[(r0 + l) * d + 8 * b..][..cols];
                    for (k, v) in row.iter_mut().enumerate() {
                        let w = u64::from(x[2 * k][l]) | u64::from(x[2 * k + 1][l]) << 32;
                        *v = (self.map)(w);
                    }
                }
            }
            r0 += L;
        }
    }
}

impl<M: Fn(u64) -> f64> Kernel for Rows<'_, M> {
    type Output = ();
    #[inline(always)]
    fn run<const F: bool, const N: usize>(self) {
        // One register of u32 per state word: 4 lanes on the baseline (SSE2), 8 with
        // AVX2, 16 with AVX-512 (whose copy has N = 8).
        match (F, N) {
            (false, _) => self.fill::<4>(),
            (true, 8) => self.fill::<16>(),
            _ => self.fill::<8>(),
        }
    }
}

/// Fills `out` (whole rows of `d` values, `d ≥ 1`) with rows `start ..` of the streams
/// under `key`, each word passed through `map`, in the best copy this CPU supports.
pub(crate) fn fill_rows(
    key: &[u32; 8],
    start: u64,
    d: usize,
    out: &mut [f64],
    map: impl Fn(u64) -> f64,
) {
    fill_rows_at(simd::level(), key, start, d, out, map);
}

/// [`fill_rows`] in the copy for `level` (or the best this CPU has below it).
pub(crate) fn fill_rows_at(
    level: simd::Level,
    key: &[u32; 8],
    start: u64,
    d: usize,
    out: &mut [f64],
    map: impl Fn(u64) -> f64,
) {
    assert!(
        d >= 1 && out.len().is_multiple_of(d),
        "whole rows of d ≥ 1 values"
    );
    simd::dispatch_at(
        level,
        Rows {
            key,
            start,
            d,
            out,
            map,
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use simd::Level;

    /// The words `rand_chacha` gives stream `stream` under `seed`, as f64 bit patterns.
    fn reference(seed: u64, stream: u64, d: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        (0..d).map(|_| f64::from_bits(rng.next_u64())).collect()
    }

    #[test]
    fn every_lane_width_gives_rand_chachas_words() {
        let seeds = [0u64, 1, 42, 0xdead_beef_cafe_f00d, u64::MAX];
        // Streams near 2^32 and 2^64 cross the carry into the stream's high word; the
        // tail of a run shorter than the lanes, and d past one and two blocks.
        let starts = [0u64, 3, (1 << 32) - 5, u64::MAX - 40];
        for &seed in &seeds {
            let key = key_of_seed(seed);
            for &start in &starts {
                for d in [1usize, 2, 7, 8, 9, 16, 17, 30] {
                    for rows in [1usize, 5, 16, 37] {
                        let want: Vec<f64> = (0..rows as u64)
                            .flat_map(|r| reference(seed, start.wrapping_add(r), d))
                            .collect();
                        for level in [Level::Baseline, Level::Avx2, Level::Avx512] {
                            let mut got = vec![0.0; rows * d];
                            fill_rows_at(level, &key, start, d, &mut got, f64::from_bits);
                            assert!(
                                got.iter()
                                    .zip(&want)
                                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                                "seed {seed}, start {start}, d {d}, rows {rows}, {level:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_block_function_matches_the_published_chacha8_vector() {
        // ChaCha8 with the all-zero key, nonce and counter: the first keystream bytes of
        // the test vector in Bernstein's reference implementation (also in the IETF draft
        // draft-strombergson-chacha-test-vectors-01, TC1, 8 rounds):
        // 3e00ef2f895f40d6 7f5bb8e81f09a5a1 2c840ec3ce9a7f3b 181be188ef711a1e.
        let x = blocks::<4>(&[0; 8], 0, 0);
        let bytes: Vec<u8> = (0..8).flat_map(|w| x[w][0].to_le_bytes()).collect();
        let want = [
            0x3e, 0x00, 0xef, 0x2f, 0x89, 0x5f, 0x40, 0xd6, 0x7f, 0x5b, 0xb8, 0xe8, 0x1f, 0x09,
            0xa5, 0xa1, 0x2c, 0x84, 0x0e, 0xc3, 0xce, 0x9a, 0x7f, 0x3b, 0x18, 0x1b, 0xe1, 0x88,
            0xef, 0x71, 0x1a, 0x1e,
        ];
        assert_eq!(bytes, want);
    }
}
