//! Acceptance tests of the time-stepped `rover` model: reduction to the paper's model,
//! steady-state slip against the single-wheel DP curve, static sinkage, the energy
//! balance, exact symmetry, integrator convergence, independence of output sampling, AD
//! against Richardson-extrapolated central differences, and the traction limit on a grade.

use grouser::model::Model;
use grouser::model::paper::{PaperModel, PaperOptions};
use grouser::model::rover::integrate::Method;
use grouser::model::rover::{ContactOptions, RoverModel, RoverOptions, out};
use grouser::model::wong_reece::{self, WongReeceModel, WongReeceOptions, brent};
use grouser::params::Registry;
use grouser::params::rover::{AngleMode, ContactKind, DriveKind, SlipMode, Variant, Vertical};
use grouser::params::wong::{SinkageInput, SlipInput, SoilForm};
use std::path::Path;

const KHM: &str = "data/rovers/khm.toml";
const PAPER_SOIL: &str = "data/soils/paper-table2.toml";
const TRAVERSE: &str = "data/operations/traverse.toml";
const WONG: ContactKind = ContactKind::WongReece(SoilForm::Reece);

fn variant(contact: ContactKind, drive: DriveKind) -> Variant {
    Variant {
        contact,
        slip: SlipMode::Kinematic,
        angles: AngleMode::Sinkage,
        vertical: Vertical::Dynamic,
        drive,
    }
}

/// A parameter vector for `registry` from set files (relative to the crate root) and
/// overrides; panics naming any missing parameter.
fn params(registry: Registry, files: &[&str], overrides: &[(&str, f64)]) -> Vec<f64> {
    let mut x = vec![f64::NAN; registry.len()];
    for f in files {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(f);
        let text = std::fs::read_to_string(&path).unwrap();
        let set = grouser::study::sets::parse_set(&path, &text, registry)
            .unwrap_or_else(|d| panic!("{f}: {d:?}"));
        for v in set.values {
            x[registry.index(&v.key).unwrap()] = v.value;
        }
    }
    for (k, v) in overrides {
        x[registry.index(k).unwrap_or_else(|| panic!("no {k}"))] = *v;
    }
    for (spec, v) in registry.specs.iter().zip(&x) {
        assert!(v.is_finite(), "parameter {} missing", spec.key);
    }
    x
}

fn khm(v: Variant, t_end: f64, method: Method) -> RoverModel {
    let mut o = RoverOptions::new(v);
    o.t_end = t_end;
    o.method = method;
    RoverModel::new(o)
}

fn run(m: &RoverModel, x: &[f64], times: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut y = vec![0.0; out::COUNT];
    let mut rec = Vec::new();
    m.evaluate_trajectory(x, times, &mut y, &mut rec)
        .unwrap_or_else(|e| panic!("{e}"));
    (y, rec)
}

/// Column `key` of record `row`.
fn col(m: &RoverModel, rec: &[f64], row: usize, key: &str) -> f64 {
    let cols = m.trajectory_columns();
    let j = cols
        .iter()
        .position(|c| c.key == key)
        .unwrap_or_else(|| panic!("no column {key}"));
    rec[row * cols.len() + j]
}

const RK4: Method = Method::Rk4 { dt: 0.005 };

/// One wheel, vertical motion frozen, slip and angles held at the paper's values: the
/// rover's x(T) is the paper-2023 model's p(T) (constant force from rest: RK4 integrates
/// the quadratic exactly, up to rounding).
#[test]
fn reduces_to_the_paper_model() {
    let v = Variant {
        contact: ContactKind::Paper,
        slip: SlipMode::Fixed,
        angles: AngleMode::Fixed,
        vertical: Vertical::Frozen,
        drive: DriveKind::Speed,
    };
    for paper in [PaperOptions::literal(), PaperOptions::best_supported()] {
        let mut o = RoverOptions::new(v);
        o.contact = ContactOptions::Paper(paper.clone());
        o.wheels = 1;
        o.t_end = paper.time;
        o.method = Method::Rk4 { dt: 0.01 };
        o.events.target_distance = 1e9;
        let rover = RoverModel::new(o);
        let x = params(rover.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[]);
        let mut y = vec![0.0; out::COUNT];
        rover.evaluate(&x, &mut y).unwrap();

        let pm = PaperModel::new(paper.clone());
        let xp = params(pm.registry(), &[KHM, PAPER_SOIL], &[]);
        let mut yp = vec![0.0; pm.outputs().len()];
        pm.evaluate(&xp, &mut yp).unwrap();
        let p = yp[grouser::model::paper::out::P];
        let rel = (y[out::X] - p).abs() / p.abs();
        assert!(
            rel < 1e-10,
            "{paper:?}: rover x(T) = {} vs p(T) = {p} ({rel:e})",
            y[out::X]
        );
        assert_eq!(
            y[out::HEADING],
            0.0,
            "a wheel under the CG makes no yaw moment"
        );
    }
}

/// The single-wheel Wong–Reece model of the rover's wheels on the paper's soil, given the
/// load and the slip ratio.
fn single_wheel() -> (WongReeceModel, Vec<f64>) {
    let m = WongReeceModel::new(WongReeceOptions {
        form: SoilForm::Reece,
        slip: SlipInput::Ratio,
        sinkage: SinkageInput::Load,
        ..WongReeceOptions::default()
    });
    let x = params(
        m.registry(),
        &[KHM, PAPER_SOIL],
        &[("s", 0.0), ("beta", 0.0), ("W", 5.0)],
    );
    (m, x)
}

/// DP(s) of one wheel under load W.
fn dp(m: &WongReeceModel, x: &[f64], w: f64, s: f64) -> f64 {
    let r = m.registry();
    let mut x = x.to_vec();
    x[r.index("W").unwrap()] = w;
    x[r.index("s").unwrap()] = s;
    let mut y = vec![0.0; wong_reece::out::COUNT];
    m.evaluate(&x, &mut y).unwrap();
    y[wong_reece::out::DP]
}

/// Straight drive at constant ω converges to the slip s* with Σ DP_i(s*; W_i) = m·g·sin α,
/// from the single-wheel model's DP curve under each wheel's load.
#[test]
fn steady_state_slip_matches_the_dp_curve() {
    let (wheel, xw) = single_wheel();
    for grade_deg in [0.0f64, 5.0] {
        let m = khm(variant(WONG, DriveKind::Speed), 30.0, RK4);
        let x = params(
            m.registry(),
            &[KHM, PAPER_SOIL, TRAVERSE],
            &[("grade", grade_deg.to_radians())],
        );
        let (_, rec) = run(&m, &x, &[30.0]);
        let names = ["fl", "fr", "rl", "rr"];
        let loads: Vec<f64> = names
            .iter()
            .map(|w| col(&m, &rec, 0, &format!("load_{w}")))
            .collect();
        let slip = col(&m, &rec, 0, "slip_fl");
        for w in &names[1..] {
            let s = col(&m, &rec, 0, &format!("slip_{w}"));
            assert!(
                (s - slip).abs() < 1e-9,
                "all wheels share the slip: {s} vs {slip}"
            );
        }
        let mass = x[m.registry().index("m").unwrap()];
        let pull = mass * 9.81 * grade_deg.to_radians().sin();
        let mut net = |s: f64| -> Result<f64, ()> {
            Ok(loads.iter().map(|&w| dp(&wheel, &xw, w, s)).sum::<f64>() - pull)
        };
        let (a, b) = (0.0, 0.95);
        let (fa, fb) = (net(a).unwrap(), net(b).unwrap());
        let s_star = brent(&mut net, a, b, fa, fb, 1e-14, 1e-13, 200).unwrap();
        assert!(
            (slip - s_star).abs() < 1e-6,
            "grade {grade_deg}°: rover slip {slip} vs DP-curve slip {s_star}"
        );
        // Vertical equilibrium of the loads.
        let total: f64 = loads.iter().sum();
        let normal = mass * 9.81 * grade_deg.to_radians().cos();
        assert!(
            (total - normal).abs() < 1e-8 * normal,
            "{total} vs {normal}"
        );
    }
}

/// At rest (no command, flat ground) each wheel's sinkage is the single-wheel sinkage
/// under m·g/4, and stays so: on Earth, the Moon (1.62 m/s²) and a small body (0.01 m/s²),
/// where the soil spring's heave frequency is lower but the equilibrium the same.
#[test]
fn static_sinkage_equals_the_single_wheel_sinkage() {
    let m = khm(variant(WONG, DriveKind::Speed), 2.0, RK4);
    let (wheel, xw) = single_wheel();
    for g in [9.81, 1.62, 0.01] {
        let x = params(
            m.registry(),
            &[KHM, PAPER_SOIL, TRAVERSE],
            &[("omega", 0.0), ("g", g)],
        );
        let (y, rec) = run(&m, &x, &[0.0, 2.0]);
        let mass = x[m.registry().index("m").unwrap()];
        let mut xs = xw.clone();
        xs[wheel.registry().index("W").unwrap()] = mass * g / 4.0;
        xs[wheel.registry().index("g").unwrap()] = g; // the soil's weight term ρ·g too
        let mut ys = vec![0.0; wong_reece::out::COUNT];
        wheel.evaluate(&xs, &mut ys).unwrap();
        let z = ys[wong_reece::out::Z];
        for row in 0..2 {
            for w in ["fl", "fr", "rl", "rr"] {
                let s = col(&m, &rec, row, &format!("sinkage_{w}"));
                assert!((s - z).abs() < 1e-9 * z, "g {g}, row {row} {w}: {s} vs {z}");
            }
        }
        assert_eq!(y[out::X], 0.0);
        assert_eq!(y[out::ENERGY], 0.0);
    }
}

/// Work of the drive = ΔKE + ΔPE + energy dissipated in the soil (integrated separately
/// from the contact forces and the rim velocities), to integration accuracy, for speed
/// and motor drives, from rest and rolling, on a slope and in a turn.
#[test]
fn energy_balance_holds_to_integration_accuracy() {
    let tight = Method::Dopri5 {
        rtol: 1e-10,
        atol: 1e-12,
        h_max: 0.05,
        h_init: 1e-4,
    };
    let cases: [&[(&str, f64)]; 3] = [
        &[],
        &[("grade", 0.1), ("side_slope", 0.05)],
        &[("d_omega", 0.3), ("d_duty", 0.3)],
    ];
    for drive in [DriveKind::Speed, DriveKind::Motor] {
        for ov in cases {
            for (method, rolling, tol) in [
                // From rest the start-up crosses the branches of Eq. 6 (kinks in the
                // right-hand side), which costs RK4 its order there: 1e-5 at 1 ms.
                (Method::Rk4 { dt: 0.001 }, false, 1e-4),
                (tight, false, 1e-8),
                (tight, true, 1e-8),
            ] {
                let m = khm(variant(WONG, drive), 6.0, method);
                let mut keep: Vec<(&str, f64)> = ov
                    .iter()
                    .copied()
                    .filter(|(k, _)| m.registry().index(k).is_some())
                    .collect();
                if rolling {
                    keep.push(("v0", 0.05));
                }
                let x = params(m.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &keep);
                let (y, _) = run(&m, &x, &[]);
                let e = y[out::ENERGY];
                assert!(e > 0.1, "{drive:?} {keep:?}: the drive does work ({e} J)");
                let r = y[out::ENERGY_RESIDUAL];
                assert!(
                    r.abs() < tol * e,
                    "{drive:?} {keep:?} {method:?}: residual {r:e} J of {e} J"
                );
            }
        }
    }
    // The residual falls with the step (RK4, rolling start).
    let mut prev = f64::INFINITY;
    for dt in [0.01, 0.005, 0.0025] {
        let m = khm(variant(WONG, DriveKind::Speed), 6.0, Method::Rk4 { dt });
        let x = params(
            m.registry(),
            &[KHM, PAPER_SOIL, TRAVERSE],
            &[("t_ramp", 0.0), ("v0", 0.054)],
        );
        let (y, _) = run(&m, &x, &[]);
        let r = y[out::ENERGY_RESIDUAL].abs();
        assert!(r < prev / 8.0, "dt {dt}: residual {r:e} after {prev:e}");
        prev = r;
    }
}

/// Symmetric commands on flat ground: lateral drift, yaw and roll are exactly zero.
#[test]
fn symmetric_commands_give_exactly_zero_yaw_drift_and_roll() {
    let times: Vec<f64> = (0..=10).map(|i| i as f64).collect();
    for drive in [DriveKind::Speed, DriveKind::Motor] {
        let m = khm(variant(WONG, drive), 10.0, RK4);
        let x = params(m.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[]);
        let (y, rec) = run(&m, &x, &times);
        assert!(
            y[out::X] > 0.1,
            "{drive:?}: the rover moves ({})",
            y[out::X]
        );
        for k in [out::Y, out::HEADING, out::ROLL] {
            assert_eq!(y[k], 0.0, "{drive:?}: output {k}");
        }
        for (row, t) in times.iter().enumerate() {
            for c in [
                "y",
                "heading",
                "roll",
                "vy",
                "wx",
                "wz",
                "slip_angle_fl",
                "slip_angle_rr",
            ] {
                assert_eq!(col(&m, &rec, row, c), 0.0, "{drive:?} t = {t}: {c}");
            }
        }
    }
    // ... and a positive right-minus-left command turns the rover left.
    let m = khm(variant(WONG, DriveKind::Speed), 10.0, RK4);
    let x = params(
        m.registry(),
        &[KHM, PAPER_SOIL, TRAVERSE],
        &[("d_omega", 0.2)],
    );
    let (y, _) = run(&m, &x, &[]);
    assert!(
        y[out::HEADING] > 0.05 && y[out::Y] > 0.0,
        "heading {}",
        y[out::HEADING]
    );
}

/// RK4's error falls 16× (±20 %) per halving of the step on a smooth traverse (rolling
/// from the start, constant command), and DOPRI5 meets its tolerance against a reference
/// run at 1e-12.
#[test]
fn integrators_converge_at_their_order() {
    let v = variant(WONG, DriveKind::Speed);
    // Rolling from the start near the steady speed, so that no wheel's slip crosses 0
    // (where n = n0 + n1·|s| has a kink and RK4's order drops locally).
    let ov = [("t_ramp", 0.0), ("v0", 0.0555), ("d_omega", 0.05)];
    let reference = Method::Dopri5 {
        rtol: 1e-12,
        atol: 1e-14,
        h_max: 0.01,
        h_init: 1e-5,
    };
    let m = khm(v, 4.0, reference);
    let x = params(m.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &ov);
    let (yr, _) = run(&m, &x, &[]);
    let steps = [0.004, 0.002, 0.001, 0.0005];
    let errs: Vec<[f64; 3]> = steps
        .iter()
        .map(|&dt| {
            let (y, _) = run(&khm(v, 4.0, Method::Rk4 { dt }), &x, &[]);
            [out::X, out::HEADING, out::ENERGY].map(|k| (y[k] - yr[k]).abs())
        })
        .collect();
    // The smallest errors each output reaches above the reference's own accuracy (~1e-13
    // of the energy, ~1e-15 of x and heading): x and heading at 2, 1, 0.5 ms, the energy
    // at 4, 2, 1 ms.
    for (k, range) in [(0, 1..4), (1, 1..4), (2, 0..3)] {
        for i in range.clone().skip(1) {
            let ratio = errs[i - 1][k] / errs[i][k];
            assert!(
                (ratio / 16.0 - 1.0).abs() < 0.2,
                "output {k}: error ratio {ratio} from dt {} to {} ({:e} -> {:e})",
                steps[i - 1],
                steps[i],
                errs[i - 1][k],
                errs[i][k]
            );
        }
    }
    for tol in [1e-5, 1e-7, 1e-9] {
        let m = khm(
            v,
            4.0,
            Method::Dopri5 {
                rtol: tol,
                atol: tol * 1e-3,
                h_max: 0.1,
                h_init: 1e-3,
            },
        );
        let (y, _) = run(&m, &x, &[]);
        for k in [out::X, out::HEADING, out::ENERGY] {
            let err = (y[k] - yr[k]).abs();
            assert!(
                err < 10.0 * tol * yr[k].abs(),
                "tol {tol}, output {k}: error {err:e}"
            );
        }
    }
}

/// Outputs are bit-identical whatever the record times.
#[test]
fn outputs_do_not_depend_on_output_sampling() {
    for method in [
        RK4,
        Method::Dopri5 {
            rtol: 1e-6,
            atol: 1e-9,
            h_max: 0.1,
            h_init: 1e-3,
        },
    ] {
        let m = khm(variant(WONG, DriveKind::Speed), 5.0, method);
        let x = params(
            m.registry(),
            &[KHM, PAPER_SOIL, TRAVERSE],
            &[("d_omega", 0.1)],
        );
        let (a, _) = run(&m, &x, &[]);
        let (b, rb) = run(&m, &x, &[0.0, 0.3333, 1.0, 2.5, 5.0]);
        let (c, rc) = run(&m, &x, &[2.5]);
        assert_eq!(a, b);
        assert_eq!(a, c);
        let n = m.trajectory_columns().len();
        assert_eq!(&rb[3 * n..4 * n], &rc[..], "the record at 2.5 s");
    }
}

/// AD derivatives of the final x and the energy with respect to every parameter agree with
/// Richardson-extrapolated central differences to 1e-6 relative (for parameters with an
/// elasticity below 1e-4, to 1e-10 of |f|/|x|).
#[test]
fn ad_derivatives_agree_with_richardson_differences() {
    let m = khm(
        variant(WONG, DriveKind::Speed),
        3.0,
        Method::Rk4 { dt: 0.005 },
    );
    // A rolling start at a constant command, in a turn: every wheel's slip stays away
    // from 0, where Eq. 6 switches branches and n0 + n1·|s| has a kink (a start from rest
    // crosses it during the spin-up, and central differences then straddle kinks).
    let x = params(
        m.registry(),
        &[KHM, PAPER_SOIL, TRAVERSE],
        &[("d_omega", 0.05), ("v0", 0.054), ("t_ramp", 0.0)],
    );
    let f = |x: &[f64]| -> [f64; 2] {
        let mut y = vec![0.0; out::COUNT];
        m.evaluate(x, &mut y).unwrap();
        [y[out::X], y[out::ENERGY]]
    };
    let f0 = f(&x);
    let mut checked = 0;
    for (k, spec) in m.registry().specs.iter().enumerate() {
        if spec.domain.is_integer() || spec.key == "t_ramp" {
            // n_g: an integer (unused without grouser thrust); t_ramp = 0 sits on its
            // domain's boundary, where only a one-sided derivative exists.
            continue;
        }
        let mut ad = vec![0.0; out::COUNT];
        m.derivative(&x, k, &mut ad).unwrap().unwrap();
        // A zero-valued parameter (cg_x, I_xy, grade, ...) is stepped on the scale 0.01.
        let scale = if x[k] == 0.0 { 0.01 } else { x[k].abs() };
        let cd = |h: f64| -> [f64; 2] {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let (a, b) = (f(&xp), f(&xm));
            [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
        };
        let h = 1e-3 * scale;
        let (d1, d2) = (cd(h), cd(h / 2.0));
        for (j, key) in [(out::X, "x"), (out::ENERGY, "energy")].iter().enumerate() {
            let rich = (4.0 * d2[j] - d1[j]) / 3.0;
            let a = ad[key.0];
            // Parameters with an elasticity below 1e-4 (I_xx for x, ...) are compared on
            // the scale 1e-4·|f|/|x|: their central differences are rounding-limited.
            let floor = 1e-4 * f0[j].abs() / scale;
            let err = (a - rich).abs();
            assert!(
                err <= 1e-6 * a.abs().max(floor),
                "d{}/d{}: AD {a:e} vs Richardson {rich:e} (central {:e}, {:e})",
                key.1,
                spec.key,
                d1[j],
                d2[j]
            );
        }
        checked += 1;
    }
    assert!(checked > 30, "{checked} parameters checked");
}

/// A grade above the traction limit ends stuck, one below does not; the limit agrees with
/// the single-wheel DP curve (four wheels sharing the load, stuck at slip 0.9) within 1°,
/// on Earth and on the Moon (g enters the loads and the soil's weight term alike).
#[test]
fn traction_limit_agrees_with_the_dp_curve() {
    for g in [9.81, 1.62] {
        traction_limit_at(g);
    }
}

fn traction_limit_at(g: f64) {
    let (wheel, mut xw) = single_wheel();
    xw[wheel.registry().index("g").unwrap()] = g;
    let m0 = khm(variant(WONG, DriveKind::Speed), 12.0, RK4);
    let x0 = params(m0.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[("g", g)]);
    let mass = x0[m0.registry().index("m").unwrap()];
    let s_stuck = m0.options.events.stuck_slip;
    let mut excess = |a: f64| -> Result<f64, ()> {
        let w = mass * g * a.cos() / 4.0;
        Ok(4.0 * dp(&wheel, &xw, w, s_stuck) - mass * g * a.sin())
    };
    let (lo, hi) = (0.0, 1.2);
    let (flo, fhi) = (excess(lo).unwrap(), excess(hi).unwrap());
    let limit = brent(&mut excess, lo, hi, flo, fhi, 1e-12, 1e-12, 200).unwrap();
    eprintln!("g = {g}: traction limit {:.2}°", limit.to_degrees());
    for (delta, stuck) in [(-1.0f64, false), (1.0, true)] {
        let a = limit + delta.to_radians();
        let x = params(
            m0.registry(),
            &[KHM, PAPER_SOIL, TRAVERSE],
            &[("grade", a), ("g", g)],
        );
        let mut y = vec![0.0; out::COUNT];
        m0.evaluate(&x, &mut y).unwrap();
        assert_eq!(
            y[out::STUCK] == 1.0,
            stuck,
            "g {g}, grade {:.2}° (limit {:.2}°): stuck = {}, slip_mean {}",
            a.to_degrees(),
            limit.to_degrees(),
            y[out::STUCK],
            y[out::SLIP_MEAN]
        );
    }
}

/// Under the default adaptive integrator every derivative is finite and agrees with the
/// derivative at a 1e-10 tolerance to 1e-3 relative (or 1e-5 of |f|/|x|): the error control covers the derivative parts (a
/// straight traverse's lateral modes are exactly 0 in value, so the values alone would let
/// the steps outgrow the derivatives' stability limit, and the derivatives blow up).
#[test]
fn adaptive_derivatives_are_finite_and_converged() {
    let v = variant(WONG, DriveKind::Speed);
    let adaptive = khm(v, 6.0, grouser::model::rover::DEFAULT_METHOD);
    let fine = khm(
        v,
        6.0,
        Method::Dopri5 {
            rtol: 1e-10,
            atol: 1e-13,
            h_max: 0.1,
            h_init: 1e-3,
        },
    );
    let x = params(adaptive.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[]);
    let mut y = vec![0.0; out::COUNT];
    adaptive.evaluate(&x, &mut y).unwrap();
    for (k, spec) in adaptive.registry().specs.iter().enumerate() {
        let (mut a, mut b) = (vec![0.0; out::COUNT], vec![0.0; out::COUNT]);
        adaptive.derivative(&x, k, &mut a).unwrap().unwrap();
        fine.derivative(&x, k, &mut b).unwrap().unwrap();
        for j in [out::X, out::HEADING, out::ENERGY] {
            let scale = y[j].abs().max(1e-3) / x[k].abs().max(1e-2);
            assert!(
                (a[j] - b[j]).abs() <= 1e-3 * b[j].abs() + 1e-5 * scale,
                "d{}/d{}: default tolerance {:e}, 1e-10 {:e}",
                adaptive.outputs()[j].key,
                spec.key,
                a[j],
                b[j]
            );
        }
    }
}

/// The default traverse (KHM, Wong–Reece contact on the paper's soil, speed drive, DOPRI5 at
/// rtol 1e-6, 10 s) gives the figures docs/rover.md prints, so that a change of the model's
/// physics or defaults shows here and in the docs together (regenerate both).
#[test]
fn the_default_traverse_gives_the_documented_figures() {
    let m = RoverModel::new(RoverOptions::new(variant(WONG, DriveKind::Speed)));
    let x = params(m.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[]);
    let (y, _) = run(&m, &x, &[]);
    // docs/rover.md, "Convergence at the defaults": the default row.
    for (k, want, tol) in [
        (out::X, 0.543259081, 1e-9),
        (out::SLIP_MEAN, 0.206118782, 1e-9),
        (out::ENERGY, 2.2096110, 1e-7),
    ] {
        assert!(
            (y[k] - want).abs() <= tol,
            "output {k}: {} against the documented {want}",
            y[k]
        );
    }
    assert!(y[out::ENERGY_RESIDUAL].abs() < 1e-6 * y[out::ENERGY]);
}

/// The target-distance event: t_target is the time the path length reaches the target
/// (located on the dense output), `reached` is set, and with stop_at_target the traverse
/// ends there, at that distance.
#[test]
fn the_target_distance_is_located_on_the_trajectory() {
    let v = variant(WONG, DriveKind::Speed);
    let m = RoverModel::new(RoverOptions::new(v));
    let x = params(m.registry(), &[KHM, PAPER_SOIL, TRAVERSE], &[]);
    let (y, _) = run(&m, &x, &[]);
    let target = RoverOptions::new(v).events.target_distance;
    let t_hit = y[out::T_TARGET];
    assert_eq!(y[out::REACHED], 1.0);
    assert!(t_hit > 0.0 && t_hit < 10.0, "t_target {t_hit}");
    // The trajectory sampled at t_target is at the target distance.
    let (_, rec) = run(&m, &x, &[t_hit]);
    let d = col(&m, &rec, 0, "distance");
    assert!((d - target).abs() < 1e-9, "distance {d} at t_target");
    // Stopping there: the traverse ends at t_target with the distance travelled = target.
    let mut o = RoverOptions::new(v);
    o.events.stop_at_target = true;
    let stop = RoverModel::new(o);
    let (ys, _) = run(&stop, &x, &[]);
    assert_eq!(ys[out::REACHED], 1.0);
    assert!(
        (ys[out::T_STOP] - t_hit).abs() < 1e-6,
        "t_stop {}",
        ys[out::T_STOP]
    );
    assert!(
        (ys[out::DISTANCE] - target).abs() < 1e-6,
        "{}",
        ys[out::DISTANCE]
    );
    // Never reached: t_target is the end time and reached is 0.
    let mut far = RoverOptions::new(v);
    far.events.target_distance = 100.0;
    let (yf, _) = run(&RoverModel::new(far), &x, &[]);
    assert_eq!((yf[out::REACHED], yf[out::T_TARGET]), (0.0, 10.0));
}

/// The tip-over event: a side slope rolls the rover (the downhill wheels carry more load and
/// sink deeper); past the roll limit the traverse ends as tipped, with tilt_max beyond the
/// limit, and below the limit it runs to the end.
#[test]
fn a_roll_past_the_limit_ends_the_traverse_as_tipped() {
    let v = variant(WONG, DriveKind::Speed);
    let m = RoverModel::new(RoverOptions::new(v));
    let x = params(
        m.registry(),
        &[KHM, PAPER_SOIL, TRAVERSE],
        &[("side_slope", 10f64.to_radians())],
    );
    let (y, _) = run(&m, &x, &[]);
    let tilt = y[out::TILT_MAX];
    assert_eq!(y[out::TIPPED], 0.0);
    assert!(tilt > 0.0 && tilt < 1.0, "tilt_max {tilt}");
    let mut o = RoverOptions::new(v);
    o.events.tip_roll = 0.5 * tilt;
    let (yt, _) = run(&RoverModel::new(o), &x, &[]);
    assert_eq!(yt[out::TIPPED], 1.0);
    assert!(yt[out::T_STOP] < 10.0, "t_stop {}", yt[out::T_STOP]);
    assert!(yt[out::TILT_MAX] > 0.5 * tilt);
}
