//! Benchmarks of `grouser::analysis::global::sobol::sobol` (issue 4, "Speed and memory"):
//! first, total and second-order Sobol' indices with 100 bootstrap resamples on Ishigami
//! outputs (D = 3) laid out as a Saltelli design with second order, at N = 2^16
//! (`sobol_2e16`, 524,288 rows) and N = 2^18 (`sobol_2e18`, 2,097,152 rows).
//!
//! The design rows come from a seeded uniform generator on [−π, π]³ (A and B), in the
//! documented layout (A, AB_1..AB_3, BA_1..BA_3, B per base row); only the outputs are
//! kept in memory.
//!
//! A second mode serves `scripts/bench_salib.py`, which times SALib on the same data:
//! with `GROUSER_SOBOL_N=<base rows>` (and optionally `GROUSER_SOBOL_Y=<file of
//! little-endian f64 outputs in SALib's row order>`, `GROUSER_SOBOL_REPS=<k>`), the binary
//! runs `sobol` k times (default 3) on those outputs, prints the best wall time and the
//! point estimates, and exits without running criterion. Run it under `/usr/bin/time -v`
//! for the peak RSS.
//!
//! Run: `cargo bench --bench sobol` (threads: RAYON_NUM_THREADS, default all cores).

use criterion::{Criterion, criterion_group, criterion_main};
use grouser::analysis::global::sobol::{SaltelliLayout, SobolOptions, sobol};
use grouser::analysis::global::testfns::ishigami;
use rand::{RngExt, SeedableRng};
use std::f64::consts::PI;
use std::hint::black_box;

const D: usize = 3;

/// Ishigami outputs on a Saltelli design with second order and `n` base rows.
fn ishigami_outputs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let layout = SaltelliLayout {
        n,
        d: D,
        second_order: true,
    };
    let mut y = Vec::with_capacity(layout.n_rows());
    for _ in 0..n {
        let a: [f64; D] = std::array::from_fn(|_| rng.random_range(-PI..PI));
        let b: [f64; D] = std::array::from_fn(|_| rng.random_range(-PI..PI));
        y.push(ishigami(&a));
        for i in 0..D {
            let mut ab = a;
            ab[i] = b[i];
            y.push(ishigami(&ab));
        }
        for i in 0..D {
            let mut ba = b;
            ba[i] = a[i];
            y.push(ishigami(&ba));
        }
        y.push(ishigami(&b));
    }
    y
}

fn options() -> SobolOptions {
    SobolOptions {
        bootstrap: 100,
        confidence: 0.95,
        seed: 1,
    }
}

/// The `GROUSER_SOBOL_N` mode (see the module docs).
fn once(n: usize) {
    let layout = SaltelliLayout {
        n,
        d: D,
        second_order: true,
    };
    let y = match std::env::var_os("GROUSER_SOBOL_Y") {
        Some(path) => {
            let bytes = std::fs::read(&path).expect("read GROUSER_SOBOL_Y");
            bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        }
        None => ishigami_outputs(n, 7),
    };
    assert_eq!(y.len(), layout.n_rows(), "outputs must have N·(2D+2) rows");
    let valid = vec![true; y.len()];
    let reps: usize = std::env::var("GROUSER_SOBOL_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let mut best = f64::INFINITY;
    let mut res = None;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let r = sobol(&layout, &y, &valid, &options()).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        res = Some(r);
    }
    let r = res.unwrap();
    let threads = rayon::current_num_threads();
    println!(
        "grouser_sobol_seconds: {best:.6} (best of {reps}, N={n}, D={D}, second order, 100 resamples, {threads} threads)"
    );
    let join = |v: Vec<f64>| {
        v.iter()
            .map(|x| format!("{x:.17e}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    println!("S1: {}", join(r.s1.iter().map(|e| e.value).collect()));
    println!("ST: {}", join(r.st.iter().map(|e| e.value).collect()));
    println!(
        "S2: {}",
        join(r.s2.iter().map(|e| e.estimate.value).collect())
    );
}

fn bench_sobol(c: &mut Criterion) {
    if let Some(n) = std::env::var("GROUSER_SOBOL_N")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        once(n);
        std::process::exit(0);
    }
    let mut g = c.benchmark_group("sobol");
    g.sample_size(10);
    for (name, k) in [("sobol_2e16", 16), ("sobol_2e18", 18)] {
        let n = 1usize << k;
        let layout = SaltelliLayout {
            n,
            d: D,
            second_order: true,
        };
        let y = ishigami_outputs(n, 7);
        let valid = vec![true; y.len()];
        g.bench_function(name, |b| {
            b.iter(|| sobol(&layout, black_box(&y), &valid, &options()).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench_sobol);
criterion_main!(benches);
