//! Benchmarks of the time-stepped `rover` model (issue 9, "Speed"): a 10 s traverse of the
//! KHM rover (four wheels, Wong–Reece contact on the paper's soil, from rest), with the
//! default adaptive integrator (Dormand–Prince 5(4), rtol 1e-6) and with RK4 at 10 ms.
//!
//! Printed first, best of `GROUSER_BENCH_REPS` (default 20) runs, less sensitive to other
//! work on a shared machine than criterion's mean:
//!
//! * milliseconds per traverse and the real-time factor;
//! * right-hand-side evaluations and contact evaluations (4 per right-hand side) per
//!   traverse, and contact evaluations per second;
//! * the share of the traverse's time spent outside contact evaluation: 1 − (contact
//!   evaluations × the time of one contact evaluation, measured alone at the traverse's
//!   typical state) / (time of a traverse);
//! * the projected time of a 188,416-traverse Saltelli study (22 parameters, N = 4096,
//!   second order) on 2 cores.
//!
//! Then criterion: `rover/traverse/{dopri5,rk4_10ms}` and `rover/contact/wong_reece`.
//!
//! Run: `cargo bench --bench rover` (add `-- --quick` for a faster, rougher run).

use criterion::{Criterion, criterion_group, criterion_main};
use grouser::model::Model;
use grouser::model::rover::contact::{Contact, ContactInput, WongContact};
use grouser::model::rover::integrate::Method;
use grouser::model::rover::{ContactOptions, DEFAULT_METHOD, RoverModel, RoverOptions};
use grouser::params::Registry;
use grouser::params::rover::{AngleMode, ContactKind, DriveKind, SlipMode, Variant, Vertical};
use grouser::params::wong::SoilForm;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

const VARIANT: Variant = Variant {
    contact: ContactKind::WongReece(SoilForm::Reece),
    slip: SlipMode::Kinematic,
    angles: AngleMode::Sinkage,
    vertical: Vertical::Dynamic,
    drive: DriveKind::Speed,
};

fn params(registry: Registry) -> Vec<f64> {
    let mut x = vec![f64::NAN; registry.len()];
    for f in [
        "data/rovers/khm.toml",
        "data/soils/paper-table2.toml",
        "data/operations/traverse.toml",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(f);
        let text = std::fs::read_to_string(&path).unwrap();
        let set = grouser::study::sets::parse_set(&path, &text, registry).unwrap();
        for v in set.values {
            x[registry.index(&v.key).unwrap()] = v.value;
        }
    }
    x
}

fn model(method: Method) -> RoverModel {
    let mut o = RoverOptions::new(VARIANT);
    o.method = method;
    o.t_end = 10.0;
    RoverModel::new(o)
}

fn best_of<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn report() {
    let reps: usize = std::env::var("GROUSER_BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    // One contact evaluation, at the traverse's typical state (slip 0.2, sinkage 8 mm).
    let m = model(DEFAULT_METHOD);
    let x = params(m.registry());
    let ContactOptions::WongReece(wo) = m.options.contact.clone() else {
        unreachable!()
    };
    let contact = WongContact::new(wo, &m.layout);
    let cp = contact.params(&x);
    let input = ContactInput {
        sinkage: 0.008,
        slip: 0.2,
        slip_angle: 0.0,
    };
    let n_contact = 20_000;
    let t_contact = best_of(reps.min(5), || {
        for i in 0..n_contact {
            let c = ContactInput {
                slip: 0.2 + 1e-9 * i as f64,
                ..input
            };
            black_box(contact.forces(&cp, black_box(&c)).unwrap());
        }
    }) / n_contact as f64;
    println!(
        "rover/contact: one Wong-Reece contact evaluation {:.0} ns ({:.2} M/s)",
        t_contact * 1e9,
        1e-6 / t_contact
    );
    for (name, method) in [
        ("dopri5 rtol 1e-6", DEFAULT_METHOD),
        ("rk4 10 ms", Method::Rk4 { dt: 0.01 }),
    ] {
        let m = model(method);
        let tr = m.traverse(&x, &[]).unwrap();
        let t = best_of(reps, || {
            black_box(m.traverse(black_box(&x), &[]).unwrap());
        });
        let contacts = tr.stats.evaluations * m.options.wheels;
        let outside = 1.0 - contacts as f64 * t_contact / t;
        println!(
            "rover/traverse ({name}): {:.2} ms per 10 s traverse ({:.0}x real time), {} steps ({} rejected), {} right-hand sides, {} contact evaluations ({:.2} M/s), {:.0} % of the time outside contact evaluation; a 188,416-traverse study on 2 cores: {:.1} min",
            t * 1e3,
            10.0 / t,
            tr.stats.accepted,
            tr.stats.rejected,
            tr.stats.evaluations,
            contacts,
            contacts as f64 / t * 1e-6,
            outside * 100.0,
            188_416.0 * t / 2.0 / 60.0
        );
    }
}

fn bench(c: &mut Criterion) {
    report();
    let x = params(model(DEFAULT_METHOD).registry());
    let mut g = c.benchmark_group("rover/traverse");
    g.sample_size(20);
    for (name, method) in [
        ("dopri5", DEFAULT_METHOD),
        ("rk4_10ms", Method::Rk4 { dt: 0.01 }),
    ] {
        let m = model(method);
        let mut y = vec![0.0; m.outputs().len()];
        g.bench_function(name, |b| {
            b.iter(|| m.evaluate(black_box(&x), &mut y).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
