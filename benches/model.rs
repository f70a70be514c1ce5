//! Benchmarks of the `paper-2023` model (issue 2, "Speed"):
//!
//! * `paper/eval/{literal,best_supported}`: one evaluation at the paper's reference point
//!   (Tables I–II), through `Model::evaluate` (domain check, fast path, finiteness check);
//!   `paper/eval_generic/...` is the same through the generic (AD-capable) path only.
//! * `paper/batch_1m/{literal,best_supported}`: 1,000,000 evaluations at varied points (s in
//!   [0.05, 0.3] and θ_en in [0.07, 0.11], the reference study's ranges, by two
//!   low-discrepancy sequences), reported as elements per second.
//! * `paper/eq17/{literal,best_supported}`: the whole local analysis (`local_analysis` with
//!   the default `LocalOptions`: AD and central differences of every output, and the
//!   paper's Eq. 17 loop, 1000 iterations, for output p) over all 22 parameters.
//!
//! Before the timings it prints the accuracy the model runs at: the worst relative error of
//! F_n, F_τx and p at the default node count against a 400-node reference, over the
//! quadrature test's points and 2000 points spread over the reference study's ranges.
//!
//! * `paper/best_rate/...` (printed first): evaluations per second of the batch points
//!   through the fast path and through the generic path, best of `GROUSER_BENCH_REPS`
//!   (default 15) runs of 200,000: less sensitive to other work on a shared machine than
//!   criterion's mean. `GROUSER_BENCH_NODES` changes the node count for these rates,
//!   `GROUSER_BENCH_NO_RATES=1` skips them, `GROUSER_BENCH_PARTS=1` prints a breakdown of
//!   one evaluation instead (see `parts`).
//!
//! Run: `cargo bench --bench model` (add `-- --quick` for a faster, rougher run).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use grouser::analysis::local::{LocalOptions, local_analysis};
use grouser::model::Model;
use grouser::model::paper::{
    DEFAULT_NODES, PaperModel, PaperOptions, REFERENCE, check_points, out,
};
use grouser::model::simd::{self, Level};
use grouser::params::paper::idx;
use std::hint::black_box;

fn presets() -> [(&'static str, PaperOptions); 2] {
    [
        ("literal", PaperOptions::literal()),
        ("best_supported", PaperOptions::best_supported()),
    ]
}

/// Fractional part of i·g (an additive low-discrepancy sequence).
fn frac(i: u64, g: f64) -> f64 {
    (i as f64 * g).fract()
}

/// Point i of the batch: the reference point with s and θ_en varied.
fn batch_point(x: &mut [f64], i: u64) {
    x[idx::S] = 0.05 + 0.25 * frac(i, 0.618_033_988_749_894_9);
    x[idx::THETA_EN] = 0.07 + 0.04 * frac(i, 0.414_213_562_373_095_1);
}

/// Points for the accuracy report: the quadrature test's points and a spread over the
/// ranges of `studies/reference.toml`.
fn accuracy_points() -> Vec<Vec<f64>> {
    let mut pts = check_points();
    let r = REFERENCE;
    for i in 0..2000u64 {
        let mut x = REFERENCE.to_vec();
        let g = [
            0.754_877_666_246_692_7,
            0.569_840_290_998_053_3,
            0.438_579_617_261_473_4,
            0.337_304_569_280_356_1,
            0.259_437_506_549_946_6,
            0.199_733_478_883_285_5,
            0.153_739_062_567_470_8,
            0.118_342_108_025_282_5,
            0.091_091_279_541_636_2,
            0.070_118_012_628_279_3,
        ];
        let u = |j: usize| frac(i + 1, g[j]);
        x[idx::W_W] = 0.006 + 0.003 * u(0);
        x[idx::H_G] = 0.010 + 0.010 * u(1);
        x[idx::W_R] = r[idx::W_R] * (0.9 + 0.2 * u(2));
        x[idx::PHI] = 0.35 + 0.35 * u(3);
        x[idx::K_X] = r[idx::K_X] * (0.8 + 0.4 * u(4));
        x[idx::RHO] = 1450.0 + 400.0 * u(5);
        x[idx::K_P] = r[idx::K_P] * (0.8 + 0.4 * u(6));
        x[idx::N0] = 1.2 + 0.4 * u(7);
        x[idx::S] = 0.05 + 0.25 * u(8);
        x[idx::THETA_EN] = 0.07 + 0.04 * u(9);
        pts.push(x);
    }
    pts
}

fn report_accuracy() {
    let pts = accuracy_points();
    for (name, opts) in presets() {
        let m = PaperModel::new(opts.clone());
        let r = PaperModel::new(PaperOptions { nodes: 400, ..opts });
        let (mut a, mut b) = (vec![0.0; 14], vec![0.0; 14]);
        let mut worst = [0.0f64; 3];
        for x in &pts {
            m.evaluate(x, &mut a).unwrap();
            r.evaluate(x, &mut b).unwrap();
            for (w, k) in worst.iter_mut().zip([out::F_N, out::F_TX, out::P]) {
                if b[k] != 0.0 {
                    *w = w.max(((a[k] - b[k]) / b[k]).abs());
                }
            }
        }
        println!(
            "accuracy {name}: nodes={DEFAULT_NODES}, worst relative error vs 400 nodes over {} points: F_n {:.1e}, F_tx {:.1e}, p {:.1e}",
            pts.len(),
            worst[0],
            worst[1],
            worst[2]
        );
    }
}

fn bench_eval(c: &mut Criterion) {
    report_accuracy();
    let mut g = c.benchmark_group("paper/eval");
    for (name, opts) in presets() {
        let m = PaperModel::new(opts);
        let mut o = vec![0.0; 14];
        g.bench_function(name, |b| {
            b.iter(|| m.evaluate(black_box(&REFERENCE), &mut o).unwrap())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("paper/eval_generic");
    for (name, opts) in presets() {
        let m = PaperModel::new(opts);
        let mut o = vec![0.0; 14];
        g.bench_function(name, |b| {
            b.iter(|| m.evaluate_generic(black_box(&REFERENCE), &mut o).unwrap())
        });
    }
    g.finish();
}

fn bench_batch(c: &mut Criterion) {
    const N: u64 = 1_000_000;
    let mut g = c.benchmark_group("paper/batch_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(N));
    for (name, opts) in presets() {
        let m = PaperModel::new(opts);
        let dm: &dyn Model = &m;
        let mut x = REFERENCE.to_vec();
        let mut o = vec![0.0; 14];
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for i in 0..N {
                    batch_point(&mut x, i);
                    dm.evaluate(black_box(&x), &mut o).unwrap();
                    acc += o[out::P];
                }
                acc
            })
        });
    }
    g.finish();
}

fn bench_eq17(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper/eq17");
    g.sample_size(10);
    for (name, opts) in presets() {
        let m = PaperModel::new(opts);
        let evals = local_analysis(&m, &REFERENCE, &[None; 22], &LocalOptions::default())
            .unwrap()
            .evaluations;
        println!(
            "paper/eq17/{name}: {evals} model evaluations per analysis (22 parameters, 1000 iterations, output p)"
        );
        g.bench_function(name, |b| {
            b.iter(|| {
                local_analysis(
                    &m,
                    black_box(&REFERENCE),
                    &[None; 22],
                    &LocalOptions::default(),
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

/// CPU time of the calling thread, in seconds (`CLOCK_THREAD_CPUTIME_ID`): on a shared
/// machine it does not count the time other processes hold the core.
fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the call to write.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// `n` divided by the best wall time and by the best thread CPU time of `reps` runs of `f`,
/// formatted as "W M/s (cpu C M/s)".
fn rate(reps: usize, n: u64, mut f: impl FnMut()) -> String {
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let (t, c) = (std::time::Instant::now(), thread_cpu());
        f();
        cpu = cpu.min(thread_cpu() - c);
        wall = wall.min(t.elapsed().as_secs_f64());
    }
    format!(
        "{:.3} M/s (cpu {:.3} M/s)",
        n as f64 / wall / 1e6,
        n as f64 / cpu / 1e6
    )
}

/// Evaluations per second, best of `reps` runs of `n` evaluations of the batch points: less
/// sensitive to other work on a shared machine than criterion's mean; the rate by thread
/// CPU time beside it is less sensitive still. Reports the one-row path (`evaluate`), the
/// generic (AD-capable) path, and the batch path (`evaluate_batch`) at every
/// instruction-set level this CPU has.
fn best_rates(reps: usize, n: u64) {
    let nodes: usize = std::env::var("GROUSER_BENCH_NODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_NODES);
    for (name, opts) in presets() {
        let m = PaperModel::new(PaperOptions { nodes, ..opts });
        let mut x = REFERENCE.to_vec();
        let mut o = vec![0.0; 14];
        let mut one = |generic: bool| {
            rate(reps, n, || {
                for i in 0..n {
                    batch_point(&mut x, i);
                    if generic {
                        m.evaluate_generic(black_box(&x), &mut o).unwrap();
                    } else {
                        m.evaluate(black_box(&x), &mut o).unwrap();
                    }
                    black_box(o[out::P]);
                }
            })
        };
        let (fast, generic) = (one(false), one(true));
        println!(
            "paper/best_rate/{name}: fast path one row per call {fast}, generic path {generic}; best of {reps} x {n}, {nodes} nodes"
        );
        // The batch path (one row per SIMD lane), in batches of `BATCH` rows as the runner
        // passes them, at each instruction-set level this CPU has.
        const BATCH: usize = 512;
        let mut xs = vec![0.0; BATCH * 22];
        let mut ys = vec![0.0; BATCH * 14];
        let mut st = vec![Ok(()); BATCH];
        for level in [Level::Avx512, Level::Avx2, Level::Baseline] {
            if level > simd::level() {
                continue;
            }
            let r = rate(reps, n, || {
                let mut i = 0;
                while i < n {
                    for (r, row) in xs.chunks_exact_mut(22).enumerate() {
                        row.copy_from_slice(&REFERENCE);
                        batch_point(row, i + r as u64);
                    }
                    m.evaluate_batch_at(level, black_box(&xs), &mut ys, &mut st);
                    assert!(st.iter().all(|s| s.is_ok()));
                    black_box(ys[out::P]);
                    i += BATCH as u64;
                }
            });
            println!(
                "paper/best_rate/{name}/batch/{level:?}: {r} (evaluate_batch, {BATCH} rows per call); best of {reps} x {n}, {nodes} nodes"
            );
        }
    }
}

fn bench_rates(_c: &mut Criterion) {
    if std::env::var_os("GROUSER_BENCH_NO_RATES").is_some() {
        return;
    }
    let reps = std::env::var("GROUSER_BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(15);
    if std::env::var_os("GROUSER_BENCH_PARTS").is_some() {
        parts();
        return;
    }
    best_rates(reps, 200_000);
}

criterion_group!(benches, bench_rates, bench_eval, bench_batch, bench_eq17);
criterion_main!(benches);

/// `GROUSER_BENCH_PARTS=1`: where the time of one evaluation goes (best of 15 × 200k, ns
/// per call): the batch point update alone, then that plus each of the domain check, the
/// fast path's wheel forces (also with β = 0, no lateral integral) and the whole
/// `evaluate`.
fn parts() {
    let nodes: usize = std::env::var("GROUSER_BENCH_NODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_NODES);
    let m = PaperModel::new(PaperOptions {
        nodes,
        ..PaperOptions::literal()
    });
    let mut x = REFERENCE.to_vec();
    let mut o = vec![0.0; 14];
    let n = 200_000u64;
    let time = |f: &mut dyn FnMut(u64)| {
        let mut best = f64::INFINITY;
        for _ in 0..15 {
            let t = std::time::Instant::now();
            for i in 0..n {
                f(i);
            }
            best = best.min(t.elapsed().as_secs_f64());
        }
        best / n as f64 * 1e9
    };
    let t_pt = time(&mut |i| {
        batch_point(&mut x, i);
        black_box(&x);
    });
    let mut x2 = x.clone();
    let t_dom = time(&mut |i| {
        batch_point(&mut x2, i);
        black_box(m.check_domain(black_box(&x2)).is_ok());
    });
    let mut x3 = x.clone();
    let t_wf = time(&mut |i| {
        batch_point(&mut x3, i);
        black_box(m.wheel_forces_fast(black_box(&x3)));
    });
    let mut x4 = x.clone();
    let t_ev = time(&mut |i| {
        batch_point(&mut x4, i);
        m.evaluate(black_box(&x4), &mut o).unwrap();
        black_box(o[0]);
    });
    let mut x5 = x.clone();
    x5[idx::BETA] = 0.0;
    let t_wf0 = time(&mut |i| {
        batch_point(&mut x5, i);
        black_box(m.wheel_forces_fast(black_box(&x5)));
    });
    println!(
        "parts (ns, nodes={nodes}): point {t_pt:.1}, +check_domain {t_dom:.1}, +wheel_forces_fast {t_wf:.1} (beta=0: {t_wf0:.1}), +evaluate {t_ev:.1}"
    );
}
