//! The `wong-reece` wheel model: limits and identities, the Ishigami regolith golden case,
//! soil presets, and the calibration against Pavlov & Johnson's measured grousered wheel.
//!
//! `cargo test --release --test wong_reece`; the calibration report of docs/wong-reece.md
//! is printed by `cargo test --release --test wong_reece -- --ignored --nocapture report`.

use grouser::analysis::calibrate::{
    self, Calibration, FitParam, LmOptions, Observation, Trial, TrialMapping, error_summary,
};
use grouser::model::Model;
use grouser::model::wong_reece::{
    SinkageError, WongReeceModel, WongReeceOptions, out, slip_from_speeds,
};
use grouser::params::wong::{SinkageInput, SlipInput, SoilForm, slot};
use grouser::params::{ParamSet, SetError};
use grouser::study::sets::parse_set;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn model(form: SoilForm, sinkage: SinkageInput) -> WongReeceModel {
    WongReeceModel::new(WongReeceOptions {
        form,
        sinkage,
        ..Default::default()
    })
}

/// Base point from set files plus inline values (SI), as a study would assemble it.
fn base_point(
    m: &WongReeceModel,
    files: &[&str],
    inline: &[(&str, f64)],
) -> Result<Vec<f64>, Vec<SetError>> {
    let reg = m.registry();
    let mut entries: Vec<(String, f64, Option<f64>, String)> = Vec::new();
    for f in files {
        let p = root().join(f);
        let text = std::fs::read_to_string(&p).unwrap();
        let set = parse_set(&p, &text, reg).unwrap_or_else(|d| panic!("{f}: {d:?}"));
        for v in set.values {
            entries.push((v.key, v.value, v.sd, v.provenance));
        }
    }
    for (k, v) in inline {
        entries.retain(|e| e.0 != *k);
        entries.push((k.to_string(), *v, None, "inline".into()));
    }
    ParamSet::from_entries(reg, &entries).map(|s| s.values)
}

const ISHIGAMI_WHEEL: &[(&str, f64)] = &[
    ("w_r", 0.09),
    ("w_w", 0.11),
    ("h_g", 0.0),
    ("n_g", 0.0),
    ("lambda_s", 0.0),
    ("g", 9.81),
    ("s", 0.0),
    ("beta", 0.0),
    ("W", 64.68),
];

fn ishigami() -> (WongReeceModel, Vec<f64>) {
    let m = model(SoilForm::Bekker, SinkageInput::Load);
    let x = base_point(
        &m,
        &["data/soils/ishigami-2007-regolith.toml"],
        ISHIGAMI_WHEEL,
    )
    .unwrap();
    (m, x)
}

/// A small zoo of complete points: one per soil form, with a load the wheel can carry.
fn zoo() -> Vec<(&'static str, WongReeceModel, Vec<f64>)> {
    let mut v = Vec::new();
    let (m, x) = ishigami();
    v.push(("ishigami", m, x));
    let m = model(SoilForm::Bekker, SinkageInput::Load);
    let x = base_point(
        &m,
        &[
            "data/measurements/pavlov-johnson-grouser-wheel.toml",
            "data/soils/pavlov-johnson-testbed.toml",
        ],
        &[
            ("s", 0.0),
            ("beta", 0.0),
            ("W", 24.0),
            ("a1", 0.4),
            ("a2", 0.2),
            ("kappa_ex", 0.5),
        ],
    )
    .unwrap();
    v.push(("pavlov-testbed", m, x));
    let m = model(SoilForm::Reece, SinkageInput::Load);
    let x = base_point(
        &m,
        &["data/soils/mars-sand-reece.toml"],
        &[
            ("w_r", 0.1),
            ("w_w", 0.08),
            ("h_g", 0.008),
            ("n_g", 24.0),
            ("lambda_s", 0.5),
            ("g", 3.71),
            ("s", 0.0),
            ("beta", 0.0),
            ("W", 6.0),
            ("kappa_ex", 0.3),
        ],
    )
    .unwrap();
    v.push(("mars-sand-reece", m, x));
    let m = model(SoilForm::ReeceK, SinkageInput::Load);
    let x = base_point(
        &m,
        &["data/soils/wong-reece-1967-compact-sand.toml"],
        &[
            ("w_r", 0.627),
            ("w_w", 0.152),
            ("h_g", 0.0),
            ("n_g", 0.0),
            ("lambda_s", 0.0),
            ("g", 9.81),
            ("rho", 1600.0),
            ("s", 0.0),
            ("beta", 0.0),
            ("W", 9000.0),
            ("kappa_ex", 0.0),
        ],
    )
    .unwrap();
    v.push(("wong-reece-1967-compact", m, x));
    v
}

fn eval(m: &WongReeceModel, x: &[f64]) -> Vec<f64> {
    let mut o = vec![0.0; out::COUNT];
    m.evaluate(x, &mut o).unwrap_or_else(|e| panic!("{e}"));
    o
}

fn set(m: &WongReeceModel, x: &mut [f64], key: &str, v: f64) {
    x[m.registry().index(key).unwrap_or_else(|| panic!("{key}"))] = v;
}

#[test]
fn lateral_force_vanishes_at_zero_slip_and_slip_angle() {
    for (name, m, mut x) in zoo() {
        for s in [0.0, 0.4, -0.4] {
            set(&m, &mut x, "s", s);
            set(&m, &mut x, "beta", 0.0);
            assert_eq!(eval(&m, &x)[out::F_Y], 0.0, "{name} s={s}");
        }
        set(&m, &mut x, "s", 0.2);
        set(&m, &mut x, "beta", 0.1);
        let fy = eval(&m, &x)[out::F_Y];
        set(&m, &mut x, "beta", -0.1);
        let fy_neg = eval(&m, &x)[out::F_Y];
        assert!(
            fy > 0.0 && (fy + fy_neg).abs() < 1e-9 * fy,
            "{name}: F_y(β) = {fy}, F_y(−β) = {fy_neg}"
        );
    }
}

#[test]
fn drawbar_pull_is_continuous_across_zero_slip() {
    for (name, m, mut x) in zoo() {
        let mut at = |s: f64| {
            set(&m, &mut x, "s", s);
            eval(&m, &x)[out::DP]
        };
        let (dm, d0, dp) = (at(-1e-9), at(0.0), at(1e-9));
        let scale = d0.abs().max(1.0);
        assert!(
            (dp - d0).abs() < 1e-6 * scale && (d0 - dm).abs() < 1e-6 * scale,
            "{name}: DP {dm} | {d0} | {dp}"
        );
        // and the two branches of Eq. 6 give the same s at v = rω
        assert_eq!(slip_from_speeds(1.0, 10.0, 0.1), 0.0);
    }
}

#[test]
fn torque_is_nonnegative_when_driving() {
    for (name, m, mut x) in zoo() {
        for i in 1..=19 {
            let s = 0.05 * i as f64;
            set(&m, &mut x, "s", s);
            let t = eval(&m, &x)[out::T];
            assert!(t >= 0.0, "{name} s={s}: T = {t}");
        }
    }
}

#[test]
fn load_increases_with_entry_angle() {
    for form in SoilForm::ALL {
        let (_, mload, xload) = zoo()
            .into_iter()
            .find(|z| z.1.options.form == form)
            .unwrap();
        let m = model(form, SinkageInput::EntryAngle);
        // same point with θ_en in place of W
        let mut x = vec![0.0; m.registry().len()];
        for (i, spec) in m.registry().specs.iter().enumerate() {
            x[i] = match mload.registry().index(spec.key) {
                Some(j) => xload[j],
                None => 0.1,
            };
        }
        for s in [0.0, 0.5, -0.5] {
            set(&m, &mut x, "s", s);
            let mut prev = 0.0;
            for i in 1..=40 {
                let t = 1.2 * i as f64 / 40.0;
                set(&m, &mut x, "theta_en", t);
                let w = eval(&m, &x)[out::W];
                assert!(w > prev, "{form:?} s={s}: W({t}) = {w} <= {prev}");
                prev = w;
            }
        }
    }
}

#[test]
fn inverse_solve_matches_the_load_and_the_forward_model() {
    for (name, m, mut x) in zoo() {
        let fwd = model(m.options.form, SinkageInput::EntryAngle);
        let w0 = x[m.registry().index("W").unwrap()];
        for s in [0.0, 0.3, 0.9, -0.3, -0.8] {
            for f in [0.5, 1.0, 2.0] {
                set(&m, &mut x, "s", s);
                set(&m, &mut x, "W", w0 * f);
                let o = eval(&m, &x);
                assert!(
                    ((o[out::W] - w0 * f) / (w0 * f)).abs() < 1e-9,
                    "{name} s={s}: W {} vs {}",
                    o[out::W],
                    w0 * f
                );
                // the forward model at the solved entry angle carries the load
                let mut xf: Vec<f64> = fwd
                    .registry()
                    .specs
                    .iter()
                    .map(|sp| m.registry().index(sp.key).map(|j| x[j]).unwrap_or(0.0))
                    .collect();
                set(&fwd, &mut xf, "theta_en", o[out::THETA_EN]);
                let of = eval(&fwd, &xf);
                assert!(
                    ((of[out::W] - w0 * f) / (w0 * f)).abs() < 1e-9,
                    "{name} s={s}: forward W {}",
                    of[out::W]
                );
                assert_eq!(of[out::DP], o[out::DP]);
            }
        }
    }
}

#[test]
fn sinkage_solve_costs_at_most_20_plain_evaluations() {
    let mut worst = 0;
    let mut total = 0;
    let mut n = 0;
    for (name, m, mut x) in zoo() {
        let w0 = x[m.registry().index("W").unwrap()];
        for s in [0.0, 0.2, 0.5, 0.9, -0.2, -0.6, -1.0] {
            for f in [0.25, 0.5, 1.0, 2.0, 4.0] {
                set(&m, &mut x, "s", s);
                set(&m, &mut x, "W", w0 * f);
                let mut o = vec![0.0; out::COUNT];
                match m.evaluate_counted(&x, &mut o) {
                    Ok(k) => {
                        assert!(k <= 20, "{name} s={s} W={}: {k} evaluations", w0 * f);
                        worst = worst.max(k);
                        total += k;
                        n += 1;
                    }
                    Err(e) => assert!(
                        e.to_string().contains("no equilibrium"),
                        "{name} s={s}: {e}"
                    ),
                }
            }
        }
    }
    assert!(n > 100, "{n} solved points");
    eprintln!(
        "sinkage solve: mean {:.1}, worst {worst} plain evaluations over {n} points",
        total as f64 / n as f64
    );
}

#[test]
fn no_equilibrium_is_a_typed_error() {
    let (m, mut x) = ishigami();
    set(&m, &mut x, "W", 1e7);
    let p = m.canonical(&x);
    match m.solve_entry_angle(&p) {
        Err(SinkageError::NoEquilibrium {
            load,
            max_load,
            max_entry_angle,
            ..
        }) => {
            assert_eq!(load, 1e7);
            assert!(max_load < load && max_entry_angle > 1.5);
        }
        other => panic!("expected NoEquilibrium, got {other:?}"),
    }
    let mut o = vec![0.0; out::COUNT];
    let e = m.evaluate(&x, &mut o).unwrap_err();
    assert!(e.to_string().contains("no equilibrium sinkage"), "{e}");
    assert_eq!(e.status(), "invalid_domain");
}

#[test]
fn slip_from_speeds_has_both_branches() {
    let m = WongReeceModel::new(WongReeceOptions {
        form: SoilForm::Bekker,
        slip: SlipInput::Kinematic,
        ..Default::default()
    });
    let (mr, xr) = ishigami();
    let r = 0.09;
    for (v, omega, s) in [
        (0.01, 0.2, 1.0 - 0.01 / (0.09 * 0.2)),
        (0.01, 0.1, 0.09 * 0.1 / 0.01 - 1.0),
        (0.009, 0.1, 0.0),
        (0.01, 0.0, -1.0),
    ] {
        let mut x: Vec<f64> = m
            .registry()
            .specs
            .iter()
            .map(|sp| mr.registry().index(sp.key).map(|j| xr[j]).unwrap_or(0.0))
            .collect();
        set(&m, &mut x, "v", v);
        set(&m, &mut x, "omega", omega);
        let o = eval(&m, &x);
        assert!(
            (o[out::S] - s).abs() < 1e-15,
            "v={v} ω={omega}: s = {} vs {s}",
            o[out::S]
        );
        assert!((slip_from_speeds(v, omega, r) - s).abs() < 1e-15);
        let mut xs = xr.clone();
        set(&mr, &mut xs, "s", s);
        let os = eval(&mr, &xs);
        assert!(
            (o[out::DP] - os[out::DP]).abs() < 1e-9 * os[out::DP].abs().max(1.0),
            "v={v} ω={omega}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Ishigami's regolith case against the independent Python implementation

#[test]
fn ishigami_regolith_matches_the_golden_file() {
    let text = std::fs::read_to_string(root().join("tests/golden/ishigami-regolith.csv")).unwrap();
    let (m, mut x) = ishigami();
    let mut dps = Vec::new();
    let mut zs = Vec::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("s,"))
    {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        set(&m, &mut x, "s", f[0]);
        let o = eval(&m, &x);
        for (k, col, tol) in [
            (out::THETA_EN, 1, 1e-8),
            (out::Z, 2, 1e-8),
            (out::DP, 4, 1e-7),
            (out::T, 5, 1e-7),
        ] {
            let rel = (o[k] - f[col]).abs() / f[col].abs().max(1.0);
            assert!(
                rel < tol,
                "s={}: output {k} = {} vs golden {} ({rel:e})",
                f[0],
                o[k],
                f[col]
            );
        }
        dps.push(o[out::DP]);
        zs.push(o[out::Z]);
    }
    assert_eq!(dps.len(), 10);
    // Expected shape: DP rises with slip and saturates (decreasing increments); sinkage
    // grows slowly with slip at constant n (the shear's vertical component changes).
    for w in dps.windows(3) {
        assert!(w[1] > w[0] && w[2] > w[1], "DP not rising: {dps:?}");
        assert!(w[2] - w[1] < w[1] - w[0], "DP not saturating: {dps:?}");
    }
    assert!(dps[0] < 0.0 && dps[9] > 0.4 * 64.68, "{dps:?}");
    assert!(zs[0] > 0.01 && zs[9] < 0.02, "{zs:?}");
}

// ---------------------------------------------------------------------------------------
// Presets

#[test]
fn every_soil_preset_loads_with_its_form() {
    let mut n = 0;
    for e in std::fs::read_dir(root().join("data/soils")).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        if !text.contains("model = \"wong-reece\"") {
            continue;
        }
        let tag = text
            .lines()
            .find_map(|l| l.strip_prefix("form = \""))
            .unwrap_or_else(|| panic!("{}: no form tag", p.display()));
        let form = SoilForm::from_tag(tag.trim_end_matches('"')).unwrap();
        let reg = model(form, SinkageInput::Load).registry();
        let set = parse_set(&p, &text, reg).unwrap_or_else(|d| panic!("{}: {d:?}", p.display()));
        assert_eq!(set.form, Some(form));
        assert!(!set.source.is_empty(), "{}: no source", p.display());
        // each is loadable by the other forms' models only as an error
        for other in SoilForm::ALL.into_iter().filter(|f| *f != form) {
            let e = parse_set(&p, &text, model(other, SinkageInput::Load).registry()).unwrap_err();
            assert!(
                e.iter().any(|d| d.message.contains("mixing forms")),
                "{}: {e:?}",
                p.display()
            );
        }
        n += 1;
    }
    assert!(n >= 20, "{n} presets");
}

#[test]
fn preset_errors_are_clear() {
    let m = model(SoilForm::Bekker, SinkageInput::Load);
    // Missing parameter: Wong's table publishes no shear modulus.
    let e = base_point(
        &m,
        &["data/soils/wong-table-2.3-dry-sand-lll.toml"],
        ISHIGAMI_WHEEL,
    )
    .unwrap_err();
    let msgs: Vec<String> = e.iter().map(|e| e.to_string()).collect();
    assert!(
        msgs.iter()
            .any(|s| s.contains("parameter `k_x` is missing") && s.contains("unit m")),
        "{msgs:?}"
    );
    // Wrong unit tag for a Bekker modulus.
    let text =
        std::fs::read_to_string(root().join("data/soils/ishigami-2007-regolith.toml")).unwrap();
    let bad = text.replace("unit = \"N/m^(n+2)\"", "unit = \"kPa\"");
    let d = parse_set(Path::new("bad.toml"), &bad, m.registry()).unwrap_err();
    assert!(
        d.iter()
            .any(|d| d.key == "values.k_phi.unit" && d.help.contains("kN/m^(n+2)")),
        "{d:?}"
    );
    // Mixed forms within a set.
    let mixed = text.replace("k_phi = {", "K_phi = {");
    let d = parse_set(Path::new("mixed.toml"), &mixed, m.registry()).unwrap_err();
    assert!(
        d.iter()
            .any(|d| d.key == "values.K_phi" && d.message.contains("mixing forms")),
        "{d:?}"
    );
    // Units as published are converted: 0.80 kPa, 37.2°, 1.5 in, 20 lb/in².
    let x = ishigami().1;
    let reg = ishigami().0.registry();
    assert_eq!(x[reg.index("c").unwrap()], 800.0);
    assert!((x[reg.index("phi").unwrap()] - 37.2f64.to_radians()).abs() < 1e-15);
    let (_, mk, xk) = zoo()
        .into_iter()
        .find(|z| z.0 == "wong-reece-1967-compact")
        .map(|z| (z.0, z.1, z.2))
        .unwrap();
    assert!((xk[mk.registry().index("k_x").unwrap()] - 0.0381).abs() < 1e-12);
    assert!((xk[mk.registry().index("k1").unwrap()] - 20.0 * 6894.757293168).abs() < 1e-6);
}

// ---------------------------------------------------------------------------------------
// Calibration against the measured grousered wheel

fn trials() -> Vec<Trial> {
    let text =
        std::fs::read_to_string(root().join("data/measurements/pavlov-johnson-single-wheel.csv"))
            .unwrap();
    calibrate::parse_single_wheel_csv(&text).unwrap()
}

/// The calibration study of docs/wong-reece.md (wong-calibrate-grouser): Bekker form, k_c and k_phi from
/// the source's plate tests, κ_ex = 0.5 fixed, seven parameters fitted to DP.
pub struct Setup {
    pub model: WongReeceModel,
    pub base: Vec<f64>,
    pub fit: Vec<FitParam>,
}

const FIT: &[(&str, f64, f64)] = &[
    // key, low, high (SI); start values are the base point's
    ("k_x", 0.001, 0.08),
    ("c", 0.0, 1000.0),
    (
        "phi",
        25.0 * std::f64::consts::PI / 180.0,
        std::f64::consts::FRAC_PI_4,
    ), // 25°-45°
    ("n0", 0.3, 2.0),
    ("n1", 0.0, 1.5),
    ("a1", 0.2, 0.7),
    ("a2", 0.0, 0.6),
];

fn setup(wheel: &str) -> Setup {
    let m = model(SoilForm::Bekker, SinkageInput::Load);
    let base = base_point(
        &m,
        &[
            &format!("data/measurements/pavlov-johnson-{wheel}-wheel.toml"),
            "data/soils/pavlov-johnson-testbed.toml",
        ],
        &[
            ("s", 0.0),
            ("beta", 0.0),
            ("W", 24.0),
            ("a1", 0.4),
            ("a2", 0.2),
            ("kappa_ex", 0.5),
        ],
    )
    .unwrap();
    let reg = m.registry();
    let fit = FIT
        .iter()
        .map(|&(k, low, high)| {
            let param = reg.index(k).unwrap();
            FitParam {
                param,
                low,
                high,
                start: base[param].clamp(low, high),
                prior: None,
            }
        })
        .collect();
    Setup {
        model: m,
        base,
        fit,
    }
}

fn select<'a>(
    t: &'a [Trial],
    wheel: &str,
    beta: f64,
    keep: impl Fn(&Trial) -> bool,
) -> Vec<&'a Trial> {
    t.iter()
        .filter(|t| t.wheel == wheel && t.beta_deg == beta && keep(t))
        .collect()
}

fn driving(t: &Trial) -> bool {
    t.vry_mm_s >= 10.0
}

const DP_ONLY: TrialMapping = TrialMapping {
    sigma_dp: Some(0.33),
    sigma_z: None,
    z_free_offset: false,
};
const BOTH: TrialMapping = TrialMapping {
    sigma_dp: Some(0.33),
    sigma_z: Some(0.001),
    z_free_offset: false,
};

fn run(s: &Setup, obs: &[Observation]) -> Calibration {
    calibrate::calibrate(&s.model, &s.base, obs, &s.fit, &LmOptions::default()).unwrap()
}

#[test]
fn calibration_on_the_grousered_wheel_meets_the_acceptance() {
    let t = trials();
    let sel = select(&t, "grouser", 0.0, driving);
    assert_eq!(sel.len(), 15);
    let s = setup("grouser");
    let obs = calibrate::observations_from_trials(&s.model, &sel, &DP_ONLY).unwrap();
    let c = run(&s, &obs);
    assert!(c.converged, "stopped by {}", c.stop);
    let (rms, max, n) = error_summary(&c.residuals, out::DP);
    assert_eq!(n, 15);
    eprintln!(
        "DP rms {rms:.4} N, max {max:.4} N, values {:?}, stop {} after {} iterations",
        c.values, c.stop, c.iterations
    );
    assert!(rms <= 0.5, "RMS DP error {rms} N > 0.5 N");
    assert!(max <= 1.0, "max DP error {max} N > 1.0 N");
    for (j, &(k, low, high)) in FIT.iter().enumerate() {
        assert!(
            low <= c.values[j] && c.values[j] <= high,
            "{k} = {} outside [{low}, {high}]",
            c.values[j]
        );
    }
    // Reproducible from the fixed start.
    let c2 = run(&s, &obs);
    for (a, b) in c.values.iter().zip(&c2.values) {
        assert!((a - b).abs() <= 1e-6 * a.abs().max(1e-12), "{a} vs {b}");
    }
    // The interior parameters carry standard errors and a unit-diagonal correlation matrix.
    for j in 0..FIT.len() {
        if !c.at_bound[j] {
            assert!(c.std_errors[j].unwrap() > 0.0);
            assert!((c.correlation[j][j] - 1.0).abs() < 1e-12);
        }
    }
}

fn fmt_fit(s: &Setup, c: &Calibration) -> String {
    let reg = s.model.registry();
    let mut o = String::from(
        "| parameter | start | fitted | std. error | bounds |\n|---|---|---|---|---|\n",
    );
    for (j, &p) in c.params.iter().enumerate() {
        let k = reg.specs[p].key;
        let (f, unit) = if k == "phi" {
            (180.0 / std::f64::consts::PI, "°")
        } else if k == "c" {
            (1e-3, " kPa")
        } else if k == "k_x" {
            (1e3, " mm")
        } else {
            (1.0, "")
        };
        o += &format!(
            "| {k} | {:.4}{unit} | {:.4}{unit} | {} | [{:.3}, {:.3}]{unit}{} |\n",
            c.start[j] * f,
            c.values[j] * f,
            c.std_errors[j]
                .map(|e| format!("{:.3}{unit}", e * f))
                .unwrap_or_else(|| "— (on bound)".into()),
            c.low[j] * f,
            c.high[j] * f,
            if c.at_bound[j] { " **on bound**" } else { "" }
        );
    }
    o
}

fn predict(
    s: &Setup,
    values: &[f64],
    sel: &[&Trial],
    map: &TrialMapping,
) -> (Vec<calibrate::Residual>, usize) {
    let obs = calibrate::observations_from_trials(&s.model, sel, map).unwrap();
    let params: Vec<usize> = s.fit.iter().map(|f| f.param).collect();
    let mut res = Vec::new();
    let mut failed = 0;
    for (i, o) in obs.iter().enumerate() {
        match calibrate::residuals(&s.model, &s.base, std::slice::from_ref(o), &params, values) {
            Ok(r) => res.extend(r.into_iter().map(|mut r| {
                r.observation = i;
                r
            })),
            Err(_) => failed += 1,
        }
    }
    (res, failed)
}

#[test]
#[ignore = "prints the calibration report of docs/wong-reece.md"]
fn report() {
    let t = trials();
    let s = setup("grouser");
    let sel = select(&t, "grouser", 0.0, driving);
    let obs = calibrate::observations_from_trials(&s.model, &sel, &DP_ONLY).unwrap();
    let t0 = std::time::Instant::now();
    let c = run(&s, &obs);
    let secs = t0.elapsed().as_secs_f64();
    let (rms, max, _) = error_summary(&c.residuals, out::DP);
    println!("## Fit: grousered wheel, β = 0, 15 trials, DP only (σ 0.33 N)\n");
    println!("{}", fmt_fit(&s, &c));
    println!(
        "RMS DP error {rms:.3} N, max {max:.3} N; χ²/dof = {:.2} (dof {}); {} iterations, stop `{}`, {} model calls, {secs:.2} s\n",
        2.0 * c.cost / c.dof as f64,
        c.dof,
        c.iterations,
        c.stop,
        c.evaluations
    );
    println!(
        "| trial | slip | load N | DP measured N | DP model N | error N | sinkage measured mm | model mm |\n|---|---|---|---|---|---|---|---|"
    );
    let (zres, _) = predict(
        &s,
        &c.values,
        &sel,
        &TrialMapping {
            sigma_dp: None,
            sigma_z: Some(0.001),
            z_free_offset: false,
        },
    );
    for (i, r) in c.residuals.iter().enumerate() {
        let tr = sel[r.observation];
        println!(
            "| {} | {:.4} | {:.2} | {:.3} | {:.3} | {:+.3} | {:.1} | {:.1} |",
            i + 1,
            tr.slip,
            tr.fz_n,
            r.measured,
            r.model,
            r.error(),
            zres[i].measured * 1e3,
            zres[i].model * 1e3
        );
    }
    let (zr, zm, _) = error_summary(&zres, out::Z);
    println!(
        "\nsinkage (not fitted): RMS error {:.1} mm, max {:.1} mm\n",
        zr * 1e3,
        zm * 1e3
    );
    println!("### Correlations (interior parameters)\n");
    let reg = s.model.registry();
    let names: Vec<&str> = c.params.iter().map(|&p| reg.specs[p].key).collect();
    println!(
        "| | {} |\n|---{}|",
        names.join(" | "),
        "|---".repeat(names.len())
    );
    for (j, n) in names.iter().enumerate() {
        let row: Vec<String> = (0..names.len())
            .map(|k| {
                if c.correlation[j][k].is_nan() {
                    "—".into()
                } else {
                    format!("{:+.2}", c.correlation[j][k])
                }
            })
            .collect();
        println!("| {n} | {} |", row.join(" | "));
    }

    println!("\n### The same fit with the bounds widened (c ≤ 5 kPa, a1 ≤ 0.95, −0.5 ≤ a2)\n");
    let mut sw = setup("grouser");
    for f in sw.fit.iter_mut() {
        match reg.specs[f.param].key {
            "c" => f.high = 5000.0,
            "a1" => f.high = 0.95,
            "a2" => f.low = -0.5,
            _ => {}
        }
    }
    let cw = run(&sw, &obs);
    let (wr, wm, _) = error_summary(&cw.residuals, out::DP);
    println!(
        "RMS DP error {wr:.3} N, max {wm:.3} N\n\n{}",
        fmt_fit(&sw, &cw)
    );

    println!("\n## Held-out slips (leave one slip level out, refit on the other 12 trials)\n");
    println!(
        "| held-out Vry mm/s | slip | fit RMS N | held-out RMS N | held-out max N |\n|---|---|---|---|---|"
    );
    let mut all_held = Vec::new();
    for vry in [10.0, 12.0, 20.0, 40.0, 100.0] {
        let train: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s != vry).collect();
        let held: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s == vry).collect();
        let ob = calibrate::observations_from_trials(&s.model, &train, &DP_ONLY).unwrap();
        let ch = run(&s, &ob);
        let (fr, _, _) = error_summary(&ch.residuals, out::DP);
        let (res, _) = predict(&s, &ch.values, &held, &DP_ONLY);
        let (hr, hm, _) = error_summary(&res, out::DP);
        all_held.extend(res);
        println!(
            "| {vry} | {:.2} | {fr:.3} | {hr:.3} | {hm:.3} |",
            held.iter().map(|t| t.slip).sum::<f64>() / held.len() as f64
        );
    }
    let (ar, am, _) = error_summary(&all_held, out::DP);
    println!("| all | | | {ar:.3} | {am:.3} |");

    println!("\n## Braking slips (s < 0, grousered wheel, β = 0), with the fitted values\n");
    let brake = select(&t, "grouser", 0.0, |t| t.vry_mm_s < 10.0);
    println!(
        "| Vry mm/s | slip | load N | DP measured N | DP model N | sinkage measured mm | model mm |\n|---|---|---|---|---|---|---|"
    );
    let (bres, bfail) = predict(&s, &c.values, &brake, &BOTH);
    for r in bres.chunks(2) {
        let tr = brake[r[0].observation];
        println!(
            "| {} | {:.3} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} |",
            tr.vry_mm_s,
            tr.slip,
            tr.fz_n,
            r[0].measured,
            r[0].model,
            r[1].measured * 1e3,
            r[1].model * 1e3
        );
    }
    let (br, bm, bn) = error_summary(&bres, out::DP);
    println!(
        "\nbraking: {bn} trials evaluated ({bfail} without equilibrium), DP RMS error {br:.2} N, max {bm:.2} N\n"
    );

    println!("## Smooth wheel (β = 0, slips 0 to 0.9)\n");
    let ss = setup("smooth");
    let smooth = select(&t, "smooth", 0.0, driving);
    let (sres, sfail) = predict(&ss, &c.values, &smooth, &DP_ONLY);
    let (sr, sm, _) = error_summary(&sres, out::DP);
    let sobs = calibrate::observations_from_trials(&ss.model, &smooth, &DP_ONLY).unwrap();
    let cs = run(&ss, &sobs);
    let (csr, csm, _) = error_summary(&cs.residuals, out::DP);
    println!(
        "grousered-wheel soil values on the smooth wheel (h_g = 0): DP RMS error {sr:.3} N, max {sm:.3} N ({sfail} failed)\n"
    );
    println!(
        "smooth wheel fitted on its own: DP RMS error {csr:.3} N, max {csm:.3} N\n\n{}",
        fmt_fit(&ss, &cs)
    );
    println!(
        "| slip | DP measured N | grouser-soil model N | own-fit model N |\n|---|---|---|---|"
    );
    for (a, b) in sres.iter().zip(&cs.residuals) {
        println!(
            "| {:.3} | {:.3} | {:.3} | {:.3} |",
            smooth[a.observation].slip, a.measured, a.model, b.model
        );
    }

    println!("\n## Joint fit of DP and sinkage (σ 0.33 N, 1 mm)\n");
    let jobs = calibrate::observations_from_trials(&s.model, &sel, &BOTH).unwrap();
    let cj = run(&s, &jobs);
    let (jr, jm, _) = error_summary(&cj.residuals, out::DP);
    let (jzr, jzm, _) = error_summary(&cj.residuals, out::Z);
    println!(
        "DP RMS {jr:.3} N, max {jm:.3} N; sinkage RMS {:.2} mm, max {:.2} mm\n\n{}",
        jzr * 1e3,
        jzm * 1e3,
        fmt_fit(&s, &cj)
    );

    println!("\n## Sinkage solve cost\n");
    let fwd = model(SoilForm::Bekker, SinkageInput::EntryAngle);
    let mut x = s.base.clone();
    for (j, &p) in c.params.iter().enumerate() {
        x[p] = c.values[j];
    }
    let mut counts = Vec::new();
    let mut o = vec![0.0; out::COUNT];
    for tr in &sel {
        let mut xi = x.clone();
        set(&s.model, &mut xi, "s", tr.slip);
        set(&s.model, &mut xi, "W", tr.fz_n);
        counts.push(s.model.evaluate_counted(&xi, &mut o).unwrap());
    }
    let xf: Vec<f64> = fwd
        .registry()
        .specs
        .iter()
        .map(|sp| {
            s.model
                .registry()
                .index(sp.key)
                .map(|j| x[j])
                .unwrap_or(0.4)
        })
        .collect();
    let reps = 20000;
    let t1 = std::time::Instant::now();
    for i in 0..reps {
        let mut xi = xf.clone();
        xi[fwd.registry().index("theta_en").unwrap()] = 0.5 + 1e-6 * (i % 7) as f64;
        fwd.evaluate(&xi, &mut o).unwrap();
    }
    let plain = t1.elapsed().as_secs_f64() / reps as f64;
    let t2 = std::time::Instant::now();
    for i in 0..reps {
        let mut xi = x.clone();
        set(&s.model, &mut xi, "s", 0.5 + 1e-6 * (i % 7) as f64);
        s.model.evaluate(&xi, &mut o).unwrap();
    }
    let solved = t2.elapsed().as_secs_f64() / reps as f64;
    println!(
        "evaluations per solve over the 15 calibration trials: {:?}; mean {:.1}",
        counts,
        counts.iter().sum::<usize>() as f64 / counts.len() as f64
    );
    println!(
        "plain evaluation (θ_en given) {:.2} µs, evaluation with the solve {:.2} µs: {:.1} plain evaluations",
        plain * 1e6,
        solved * 1e6,
        solved / plain
    );
    let _ = slot::COUNT;
}
