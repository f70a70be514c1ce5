//! scratch
use grouser::model::Model;
use grouser::model::paper::{PaperModel, PaperOptions, REFERENCE, out};
use grouser::params::paper::idx;
use std::time::Instant;
fn eval(m: &PaperModel, x: &[f64]) -> Vec<f64> {
    let mut o = vec![0.0; 14];
    m.evaluate(x, &mut o).unwrap();
    o
}
fn main() {
    let mut points = vec![REFERENCE.to_vec()];
    for (k, v) in [
        (idx::THETA_EN, 0.5),
        (idx::N0, 0.5),
        (idx::N0, 2.5),
        (idx::S, 0.8),
        (idx::S, -0.6),
        (idx::A1, 0.05),
        (idx::THETA_EX, -0.08),
        (idx::K_X, 0.005),
        (idx::BETA, 0.3),
        (idx::THETA_EN, 0.07),
        (idx::THETA_EN, 0.11),
        (idx::S, 0.05),
        (idx::S, 0.3),
        (idx::N0, 1.2),
        (idx::N0, 1.6),
        (idx::PHI, 0.35),
        (idx::PHI, 0.7),
    ] {
        let mut x = REFERENCE.to_vec();
        x[k] = v;
        points.push(x);
    }
    for opts in [PaperOptions::literal(), PaperOptions::best_supported()] {
        let refm = PaperModel::new(PaperOptions {
            nodes: 400,
            ..opts.clone()
        });
        for n in 4..=12 {
            let m = PaperModel::new(PaperOptions {
                nodes: n,
                ..opts.clone()
            });
            let mut worst = [0.0f64; 4];
            let mut worst_test = 0.0f64;
            for (pi, x) in points.iter().enumerate() {
                let a = eval(&m, x);
                let r = eval(&refm, x);
                for (i, k) in [out::F_N, out::F_TX, out::F_TY, out::P]
                    .into_iter()
                    .enumerate()
                {
                    if r[k] != 0.0 {
                        let e = ((a[k] - r[k]) / r[k]).abs();
                        worst[i] = worst[i].max(e);
                        if pi < 10 {
                            worst_test = worst_test.max(e);
                        }
                    }
                }
            }
            println!(
                "{:?} nodes={n} worst Fn {:.1e} Ftx {:.1e} Fty {:.1e} p {:.1e} (test pts {:.1e})",
                opts.projection, worst[0], worst[1], worst[2], worst[3], worst_test
            );
        }
    }
    let m = PaperModel::new(PaperOptions::literal());
    let mut o = vec![0.0; 14];
    let mut x = REFERENCE.to_vec();
    for _ in 0..3 {
        let t = Instant::now();
        let mut acc = 0.0;
        for i in 0..1_000_000u32 {
            x[idx::S] = 0.05 + 0.25 * (i as f64 / 1e6);
            m.evaluate(std::hint::black_box(&x), &mut o).unwrap();
            acc += o[0];
        }
        let dt = t.elapsed().as_secs_f64();
        println!("1M evals {dt:.3}s => {:.2} M/s acc {acc}", 1.0 / dt);
    }
}
