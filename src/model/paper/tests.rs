//! Tests of the `paper-2023` model: quadrature convergence and continuity, the reference
//! value and named domain errors, the fast and batched paths against the generic one,
//! duals against plain values, the plausibility checks.

use super::*;

fn eval(model: &PaperModel, x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; OUTPUTS.len()];
    model.evaluate(x, &mut out).unwrap();
    out
}

fn adaptive_reference(model_opts: &PaperOptions, x: &[f64]) -> Vec<f64> {
    let m = PaperModel::new(PaperOptions {
        nodes: 400,
        ..model_opts.clone()
    });
    eval(&m, x)
}

/// The column check skips rows by value alone and finds exactly the rows that asking
/// `implausible` about every ok row finds (the trait's default), with their reasons.
#[test]
fn the_column_check_finds_what_the_row_check_finds() {
    let m = PaperModel::new(PaperOptions::default());
    let values = [
        -1e3,
        -1e-300,
        -0.0,
        0.0,
        2.5,
        f64::NAN,
        -7.0,
        f64::NEG_INFINITY,
        1.0,
    ];
    let slips = [0.2, 0.0, -0.1, 0.3, 0.2, 0.1, -0.0, -0.3, 0.2];
    let ok = [true, true, true, true, true, true, false, true, true];
    let row = |r: usize, x: &mut [f64]| x[idx::S] = slips[r];
    for k in 0..OUTPUTS.len() {
        let mut by_rows = Vec::new();
        for (r, &y) in values.iter().enumerate() {
            let mut x = REFERENCE;
            row(r, &mut x);
            if let (true, Some(why)) = (ok[r], m.implausible(&x, k, y)) {
                by_rows.push((r, why));
            }
        }
        let mut by_column = Vec::new();
        let mut x = REFERENCE;
        m.implausible_column(k, &values, &ok, &mut x, &row, &mut |r, why| {
            by_column.push((r, why))
        });
        assert_eq!(by_column, by_rows, "output {k}");
        if m.checks_plausibility(k) {
            // -1e3 at s = 0.2 and -1e-300 at s = 0 (-0.0 is not negative; row 6
            // failed; -inf at s = -0.3 is under braking).
            let rows: Vec<usize> = by_rows.iter().map(|&(r, _)| r).collect();
            assert_eq!(rows, [0, 1], "output {k}");
        }
    }
}

/// `checks_plausibility` names every output `implausible` can flag: for the others it
/// gives no reason whatever the value and slip (a run skips asking about them).
#[test]
fn only_the_checked_outputs_can_be_implausible() {
    let m = PaperModel::new(PaperOptions::default());
    let mut flagged = Vec::new();
    for k in 0..OUTPUTS.len() {
        for s in [-0.2, 0.0, 0.2] {
            let mut x = REFERENCE;
            x[idx::S] = s;
            for y in [-1e3, -1e-9, 0.0, 1e-9, 1e3] {
                if m.implausible(&x, k, y).is_some() {
                    assert!(
                        m.checks_plausibility(k),
                        "output {k} flagged but not checked"
                    );
                    flagged.push(k);
                }
            }
        }
    }
    flagged.dedup();
    assert_eq!(flagged, vec![out::P, out::V, out::F_X]);
}

#[test]
fn quadrature_converges() {
    // Default node count within 2e-8 relative of a 400-node reference, for the paper's
    // point and a spread of points across the domain (both option sets).
    let points = check_points();
    for opts in [PaperOptions::literal(), PaperOptions::best_supported()] {
        let m = PaperModel::new(opts.clone());
        for x in &points {
            let a = eval(&m, x);
            let r = adaptive_reference(&opts, x);
            for k in [out::F_N, out::F_TX, out::F_TY, out::P] {
                let rel = ((a[k] - r[k]) / r[k]).abs();
                if r[k] != 0.0 {
                    assert!(rel < 2e-8, "output {k} rel err {rel:e} at {x:?}");
                }
            }
        }
    }
}

#[test]
fn reuse_of_sigma_between_regions_is_exact() {
    // Region 2's σ at θ_ex + d2·u must equal σ(θ_en − d1·u) evaluated by Eq. 4's second
    // branch directly.
    let x = REFERENCE;
    let (ten, tex) = (x[idx::THETA_EN], x[idx::THETA_EX]);
    let tmax = (x[idx::A1] + x[idx::A2] * x[idx::S]) * ten;
    for u in [0.01, 0.3, 0.77] {
        let th2 = tex + (tmax - tex) * u;
        let arg = ten - (th2 - tex) / (tmax - tex) * (ten - tmax);
        let th1 = ten - (ten - tmax) * u;
        assert!((arg - th1).abs() < 1e-15);
    }
}

#[test]
fn sigma_continuous_at_theta_max() {
    // Eq. 4: both branches give (cos θ_max − cos θ_en)^n at θ = θ_max.
    let x = REFERENCE;
    let (ten, tex) = (x[idx::THETA_EN], x[idx::THETA_EX]);
    let tmax = (x[idx::A1] + x[idx::A2] * x[idx::S]) * ten;
    let n = x[idx::N0] + x[idx::N1] * x[idx::S].abs();
    let br1 = (tmax.cos() - ten.cos()).powf(n);
    let th = tmax - 1e-13;
    let arg = ten - (th - tex) / (tmax - tex) * (ten - tmax);
    let br2 = (arg.cos() - ten.cos()).powf(n);
    assert!(((br1 - br2) / br1).abs() < 1e-9);
}

#[test]
fn lateral_force_vanishes_without_slip_angle() {
    let m = PaperModel::new(PaperOptions::default());
    let mut x = REFERENCE.to_vec();
    x[idx::BETA] = 0.0;
    assert_eq!(eval(&m, &x)[out::F_TY], 0.0);
    x[idx::BETA] = 0.0175;
    assert!(eval(&m, &x)[out::F_TY] > 0.0);
}

#[test]
fn invalid_points_are_named() {
    let m = PaperModel::new(PaperOptions::default());
    let mut out = vec![0.0; OUTPUTS.len()];
    let cases: Vec<(usize, f64, &str)> = vec![
        (idx::M, 0.0, "m"),
        (idx::THETA_EX, 0.0873, "theta_ex"),
        (idx::S, 1.0, "s"),
        (idx::S, -1.0, "s"),
        (idx::W_W, -0.1, "w_w"),
        (idx::N_G, 0.0, "n_g"),
        (idx::A1, 2.0, "a1"),
        (idx::K_X, f64::NAN, "k_x"),
    ];
    for (k, v, key) in cases {
        let mut x = REFERENCE.to_vec();
        x[k] = v;
        match m.evaluate(&x, &mut out) {
            Err(Invalid::Domain { key: got, .. }) => assert_eq!(got, key, "case {key}={v}"),
            other => panic!("{key}={v}: expected a domain error, got {other:?}"),
        }
    }
}

#[test]
fn literal_reference_value_is_plausible() {
    // p = T²/(2m)·(F_n − F_τx + F_g): positive, and the grouser term dominates at the
    // paper's point (docs/paper-notes.md: p ≈ 1e-3 m scale).
    let m = PaperModel::new(PaperOptions::default());
    let o = eval(&m, &REFERENCE);
    assert!(o[out::P] > 0.0);
    let f = o[out::F_N] - o[out::F_TX] + o[out::F_G];
    assert!((o[out::P] - f / (2.0 * 2.28)).abs() < 1e-15);
    assert_eq!(o[out::CHI], 1.0);
}

/// Deterministic spread of points: every other point across and beyond the bundled
/// studies' ranges (both signs of s, β = 0 and β ≠ 0, steep and shallow entry angles),
/// the rest within the ranges of `studies/reference.toml` (s of either sign).
fn spread(count: usize) -> Vec<Vec<f64>> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let m = PaperModel::new(PaperOptions::default());
    let mut pts = Vec::with_capacity(count);
    while pts.len() < count {
        let wide = pts.len() % 2 == 0;
        let mut x = REFERENCE.to_vec();
        let mut uni = |k: usize, lo: f64, hi: f64, nlo: f64, nhi: f64| {
            let u = next();
            x[k] = if wide {
                lo + (hi - lo) * u
            } else {
                nlo + (nhi - nlo) * u
            };
        };
        let r = REFERENCE;
        uni(idx::W_W, 0.004, 0.2, 0.006, 0.009);
        uni(idx::H_G, 0.0, 0.03, 0.01, 0.02);
        uni(idx::W_R, 0.05, 0.5, 0.09, 0.11);
        uni(idx::M, 0.5, 50.0, 2.2, 2.4);
        uni(idx::THETA_EN, 0.02, 1.2, 0.07, 0.11);
        uni(idx::K_X, 0.002, 0.1, 0.8 * r[idx::K_X], 1.2 * r[idx::K_X]);
        uni(idx::A1, 0.1, 0.6, 0.3, 0.36);
        uni(idx::PHI, 0.2, 1.2, 0.35, 0.7);
        uni(idx::S, -0.9, 0.95, -0.3, 0.3);
        uni(idx::A2, 0.0, 0.4, 0.1, 0.12);
        uni(idx::Q, 0.0, 100.0, 0.0, 0.0);
        uni(idx::C, 0.0, 2000.0, 0.2, 0.2);
        uni(idx::RHO, 1000.0, 2000.0, 1450.0, 1850.0);
        uni(idx::K_P, 50.0, 2000.0, 0.8 * r[idx::K_P], 1.2 * r[idx::K_P]);
        uni(idx::K_C, 0.0, 2000.0, r[idx::K_C], r[idx::K_C]);
        uni(idx::K_Y, 0.002, 0.1, 0.02, 0.04);
        uni(idx::N0, 0.3, 2.5, 1.2, 1.6);
        uni(idx::N1, -0.2, 0.5, 0.3, 0.34);
        x[idx::N_G] = (4.0 + 40.0 * next()).floor();
        x[idx::THETA_EX] = -0.5 * x[idx::THETA_EN] * next();
        let beta_max = if wide { 0.6 } else { 0.05 };
        x[idx::BETA] = if next() < 0.3 {
            0.0
        } else {
            beta_max * (2.0 * next() - 1.0)
        };
        if m.check_domain(&x).is_ok() {
            pts.push(x);
        }
    }
    pts
}

#[test]
fn fast_path_agrees_with_generic_path() {
    // The fast f64 path (per row and batched) and the generic path (the one AD
    // differentiates) compute the same function: every force, θ_max, n, χ and the
    // projection to 1e-12 relative, and p, v, F_x to 1e-12 relative to the size of
    // their terms (they are differences).
    // A shear force that nearly cancels (|F_τ| < 1e-3·(|F_n| + |F_g|), e.g. s ≈ 0
    // under the printed Eq. 11, where j is second-order small and changes sign) has a
    // rounding error far above 1e-12 of itself in either path; it is compared at 1e-12
    // of 1e-3·(|F_n| + |F_g|), i.e. 1e-15 of the wheel's force scale.
    let pts = spread(20_000);
    let variants = [
        PaperOptions::literal(),
        PaperOptions::best_supported(),
        PaperOptions {
            grouser_count: GrouserCount::Fractional,
            wheels: 4,
            weights: Weights {
                normal: 2.1,
                shear: 0.3,
                grouser: 2.8,
            },
            grouser_angle: 0.2,
            time: 1.7,
            ..PaperOptions::best_supported()
        },
        PaperOptions {
            nodes: 7,
            ..PaperOptions::literal()
        },
        PaperOptions {
            nodes: 32,
            ..PaperOptions::literal()
        },
    ];
    let close =
        |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale.max(a.abs()).max(b.abs());
    let mut worst = 0.0f64;
    for opts in variants {
        let m = PaperModel::new(opts.clone());
        let mut fast_used = 0;
        let (mut of, mut og) = (vec![0.0; OUTPUTS.len()], vec![0.0; OUTPUTS.len()]);
        // The batch path over all points at once: bit-identical to `evaluate` per row.
        let no = OUTPUTS.len();
        let flat: Vec<f64> = pts.concat();
        let mut ob = vec![0.0; pts.len() * no];
        let mut sb = vec![Ok(()); pts.len()];
        m.evaluate_batch(&flat, &mut ob, &mut sb);
        for (i, x) in pts.iter().enumerate() {
            let (g, gp) = m.wheel_forces_generic(x);
            let fast = m.wheel_forces_fast(x);
            // θ_en − θ_ex = d1 + d2: within π/4 the fast path must apply.
            let span = x[idx::THETA_EN] - x[idx::THETA_EX];
            assert!(
                fast.is_some() || span > FRAC_PI_4,
                "fast path declined at {x:?}"
            );
            if let Some((f, fp)) = fast {
                fast_used += 1;
                let shear_scale = 1e-3 * (g.normal.abs() + g.grouser.abs());
                for (a, b, scale) in [
                    (f.normal, g.normal, 0.0),
                    (f.shear_x, g.shear_x, shear_scale),
                    (f.shear_y, g.shear_y, shear_scale),
                    (f.grouser, g.grouser, 0.0),
                    (f.theta_max, g.theta_max, 0.0),
                    (f.n, g.n, 0.0),
                    (f.chi, g.chi, 0.0),
                    (fp, gp, 0.0),
                ] {
                    if b.abs() >= scale && b != 0.0 {
                        worst = worst.max(((a - b) / b).abs());
                    }
                    assert!(close(a, b, scale), "{a} vs {b} at {x:?} ({opts:?})");
                }
            }
            let rf = m.evaluate(x, &mut of);
            let rg = m.evaluate_generic(x, &mut og);
            assert_eq!(rf, sb[i], "batch vs row at {x:?}");
            if rf.is_ok() {
                let same = of.iter().zip(&ob[i * no..(i + 1) * no]);
                assert!(
                    same.clone().all(|(a, b)| a.to_bits() == b.to_bits()),
                    "batch vs row at {x:?}: {:?}",
                    same.collect::<Vec<_>>()
                );
            }
            assert_eq!(rf.is_ok(), rg.is_ok(), "{rf:?} vs {rg:?} at {x:?}");
            if let (Err(a), Err(b)) = (&rf, &rg) {
                assert_eq!(a, b);
                continue;
            }
            let terms = (og[out::F_N].abs() + og[out::F_TX].abs() + og[out::F_G].abs())
                * f64::from(opts.wheels);
            let shear_scale = 1e-3 * (og[out::F_N].abs() + og[out::F_G].abs());
            let scale_x = terms;
            let scale_p = terms * 0.5 * opts.time * opts.time / x[idx::M];
            let scale_v = terms * opts.time / x[idx::M];
            for k in 0..OUTPUTS.len() {
                let scale = match k {
                    out::P => scale_p,
                    out::V => scale_v,
                    out::F_X => scale_x,
                    out::F_TX | out::F_TY => shear_scale,
                    7 | 8 => shear_scale * f64::from(opts.wheels),
                    _ => 0.0,
                };
                assert!(
                    close(of[k], og[k], scale),
                    "output {k}: {} vs {} at {x:?}",
                    of[k],
                    og[k]
                );
            }
        }
        assert!(
            fast_used * 10 >= pts.len() * 8,
            "fast path used for only {fast_used} of {} points",
            pts.len()
        );
    }
    eprintln!("fast vs generic: worst relative difference {worst:e}");
}

#[test]
fn batch_lanes_are_independent() {
    // Each lane's arithmetic depends on its own row only: any lane count (1, 4, 8, 16),
    // batch boundary and mix of valid, invalid and fallback rows gives the bits of
    // `evaluate` per row, fused or not.
    let mut pts = spread(3_000);
    // Rows outside the domain, with a β ≠ 0 neighbour in the same lane group.
    let bad: [(usize, f64); 6] = [
        (idx::M, 0.0),
        (idx::THETA_EX, 1.5),
        (idx::S, 1.0),
        (idx::A1, 2.0),
        (idx::K_X, f64::NAN),
        (idx::W_W, -0.1),
    ];
    for (j, &(k, v)) in bad.iter().enumerate() {
        let mut x = pts[7 * j].clone();
        x[k] = v;
        pts.insert(7 * j + 3, x);
    }
    // A row where the fast path declines (θ_en − θ_ex > π/4) and one with β = 0.
    let mut x = REFERENCE.to_vec();
    x[idx::THETA_EN] = 1.2;
    x[idx::THETA_EX] = -0.5;
    pts.insert(11, x);
    let mut x = REFERENCE.to_vec();
    x[idx::BETA] = 0.0;
    pts.insert(12, x);
    let no = OUTPUTS.len();
    let flat: Vec<f64> = pts.concat();
    for opts in [PaperOptions::literal(), PaperOptions::best_supported()] {
        let m = PaperModel::new(opts);
        for fused in [false, true] {
            let mut want = vec![0.0; pts.len() * no];
            let mut want_s = vec![Ok(()); pts.len()];
            super::fast::evaluate_rows_with::<1>(&m, &flat, &mut want, &mut want_s, fused);
            let errors = want_s.iter().filter(|s| s.is_err()).count();
            assert!(errors >= bad.len(), "{errors} failed rows");
            let check = |got: &[f64], got_s: &[Result<(), Invalid>], what: &str| {
                for i in 0..pts.len() {
                    // Debug form: a NaN in an error compares unequal to itself.
                    let (a, b) = (format!("{:?}", got_s[i]), format!("{:?}", want_s[i]));
                    assert_eq!(a, b, "{what}: row {i}");
                    if want_s[i].is_ok() {
                        let (a, b) = (&got[i * no..][..no], &want[i * no..][..no]);
                        assert!(
                            a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{what}: row {i}: {a:?} vs {b:?}"
                        );
                    }
                }
            };
            let mut got = vec![0.0; pts.len() * no];
            let mut got_s = vec![Ok(()); pts.len()];
            super::fast::evaluate_rows_with::<4>(&m, &flat, &mut got, &mut got_s, fused);
            check(&got, &got_s, "N = 4");
            super::fast::evaluate_rows_with::<8>(&m, &flat, &mut got, &mut got_s, fused);
            check(&got, &got_s, "N = 8");
            super::fast::evaluate_rows_with::<16>(&m, &flat, &mut got, &mut got_s, fused);
            check(&got, &got_s, "N = 16");
            // Batches that start mid-group, through the dispatched path.
            if fused == crate::model::simd::fuses() {
                for start in [0usize, 1, 5, 13] {
                    let rows = pts.len() - start;
                    let mut got = vec![0.0; rows * no];
                    let mut got_s = vec![Ok(()); rows];
                    m.evaluate_batch(&flat[start * super::fast::NP..], &mut got, &mut got_s);
                    let mut w = want[start * no..].to_vec();
                    let ws = want_s[start..].to_vec();
                    for (i, s) in ws.iter().enumerate() {
                        if s.is_err() {
                            w[i * no..][..no].copy_from_slice(&got[i * no..][..no]);
                        }
                    }
                    assert_eq!(format!("{got_s:?}"), format!("{ws:?}"), "start {start}");
                    assert!(
                        got.iter().zip(&w).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "start {start}"
                    );
                }
            }
        }
    }
}

#[test]
fn quick_domain_check_matches_registry() {
    // `Bounds::contains` must accept exactly what `Domain::contains_relaxed` accepts.
    let m = PaperModel::new(PaperOptions::default());
    let specials = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE,
        f64::from_bits(1),
        f64::MAX,
        f64::MIN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        std::f64::consts::FRAC_PI_2,
        -std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_2 - 1e-16,
        -std::f64::consts::FRAC_PI_2 + 1e-16,
        0.5 + f64::EPSILON,
        0.99999999,
        0.999_999_999_999_999_9,
        1.5,
        24.0,
        24.5,
        -24.0,
    ];
    for (k, spec) in REGISTRY.specs.iter().enumerate() {
        let mut probes: Vec<f64> = specials.to_vec();
        let (lo, hi) = spec.domain.interval();
        for e in [lo, hi] {
            if e.is_finite() {
                probes.extend([
                    e,
                    super::fast::next_up_for_tests(e),
                    -super::fast::next_up_for_tests(-e),
                ]);
            }
        }
        for v in probes {
            let mut x = REFERENCE.to_vec();
            x[k] = v;
            let slow = REGISTRY
                .specs
                .iter()
                .zip(&x)
                .all(|(s, &v)| s.domain.contains_relaxed(v));
            assert_eq!(m.bounds.contains(&x), slow, "{} = {v:e}", spec.key);
        }
    }
}

#[test]
fn dual_and_plain_paths_agree() {
    let m = PaperModel::new(PaperOptions::best_supported());
    let plain = eval(&m, &REFERENCE);
    let xd = seed_duals(&REFERENCE, 0);
    let mut od = vec![Dual64::from(0.0); OUTPUTS.len()];
    m.outputs_generic(&xd, &mut od, 1.0);
    for (a, b) in plain.iter().zip(&od) {
        assert!(
            (a - b.re).abs() <= 1e-12 * a.abs().max(1e-300),
            "{a} vs {}",
            b.re
        );
    }
}
