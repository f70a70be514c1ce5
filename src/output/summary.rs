//! The end of a run for the terminal: a ranking table per kept output (Sobol' S1 and ST with
//! their intervals, ties marked where intervals overlap, the local measures beside them,
//! the rank agreement and the convergence verdict), and a breakdown of failed rows by
//! status with their reasons grouped without the values embedded in them. Every table fits
//! in 100 columns and formats numbers one way.

use crate::runner::analyze::{GlobalResults, Tidy, Verdict, VerdictStatus};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// An index (S1, ST) with three decimals, always: the columns line up and compare.
fn idx(v: f64) -> String {
    if !v.is_finite() {
        "-".into()
    } else {
        format!("{v:.3}")
    }
}

/// A dimensional value with three significant digits.
fn sci(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        // -0.0 (e.g. the elasticity of a parameter whose base value is 0) prints as 0.
        return "0".into();
    }
    if v.abs() < 0.01 || v.abs() >= 1e4 {
        format!("{v:.2e}")
    } else {
        let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}")
    }
}

fn est_ci(t: Option<&Tidy>) -> String {
    match t {
        None => "-".into(),
        Some(t) => match (t.ci_low, t.ci_high) {
            (Some(lo), Some(hi)) => format!("{} [{}, {}]", idx(t.estimate), idx(lo), idx(hi)),
            _ => idx(t.estimate),
        },
    }
}

/// The ranking table of one output. `label` names it with its unit (`p (m)`).
pub fn rankings(res: &GlobalResults, output: &str, label: &str) -> String {
    let params: Vec<String> = {
        let mut p: Vec<String> = Vec::new();
        for r in res.rankings.iter().filter(|r| r.output == output) {
            if !p.contains(&r.parameter) {
                p.push(r.parameter.clone());
            }
        }
        p
    };
    if params.is_empty() {
        return String::new();
    }
    let find = |rows: &'_ [Tidy], p: &str, m: &str| -> Option<Tidy> {
        rows.iter()
            .find(|t| t.output == output && t.parameter == p && t.index == m)
            .cloned()
    };
    let local = |p: &str, m: &str| -> Option<f64> {
        res.rankings
            .iter()
            .find(|r| r.output == output && r.parameter == p && r.measure == m)
            .map(|r| r.value)
    };
    // The global measure that orders the rows: ST, else μ*, else the local contribution.
    let (gname, grows): (&str, &[Tidy]) = if res.sobol.iter().any(|t| t.output == output) {
        ("ST", &res.sobol)
    } else if res.morris.iter().any(|t| t.output == output) {
        ("mu_star", &res.morris)
    } else {
        ("", &[])
    };
    let key = |p: &str| -> f64 {
        match gname {
            "" => local(p, "spread_contribution")
                .or_else(|| local(p, "total_derivative"))
                .unwrap_or(0.0)
                .abs(),
            g => find(grows, p, g).map(|t| t.estimate).unwrap_or(f64::NAN),
        }
    };
    let mut order = params.clone();
    order.sort_by(|a, b| key(b).total_cmp(&key(a)).then(a.cmp(b)));
    let mut s = String::new();
    let n = grows
        .iter()
        .find(|t| t.output == output)
        .map(|t| t.n_used)
        .unwrap_or(0);
    let how = match gname {
        "ST" => format!("ranked by ST (Sobol', N = {n} base rows, 95 % intervals)"),
        "mu_star" => format!("ranked by mu* (Morris, {n} elementary effects, 95 % intervals)"),
        _ => "ranked by |df/dx|·σ_vary at the base point (the total derivative through derived parameters times the [vary] sd)".into(),
    };
    for l in wrap(&format!("{label}: {how}"), 0, 2) {
        let _ = writeln!(s, "{l}");
    }
    let has = |m: &str| params.iter().any(|p| local(p, m).is_some());
    let (uc, el) = (has("spread_contribution"), has("elasticity"));
    let second = if gname == "ST" { "S1" } else { "" };
    let _ = write!(s, "{:>4} {:<10}", "rank", "parameter");
    if !gname.is_empty() {
        let _ = write!(s, " {:<24}", format!("{gname} [95 % CI]"));
    }
    if !second.is_empty() {
        let _ = write!(s, " {:<24}", "S1 [95 % CI]");
    }
    if uc {
        let _ = write!(s, " {:>14}", "|df/dx|·σ_vary");
    }
    if el {
        let _ = write!(s, " {:>10}", "elasticity");
    }
    let _ = writeln!(s);
    let mut ties = false;
    let mut prev: Option<(f64, f64)> = None;
    for (r, p) in order.iter().enumerate() {
        let g = find(grows, p, gname);
        let ci = g.as_ref().and_then(|t| Some((t.ci_low?, t.ci_high?)));
        let tie = matches!((prev, ci), (Some((a, b)), Some((c, d))) if c <= b && a <= d);
        ties |= tie;
        prev = ci;
        let rank = format!("{}{}", r + 1, if tie { "=" } else { "" });
        let _ = write!(s, "{rank:>4} {p:<10}");
        if !gname.is_empty() {
            let _ = write!(s, " {:<24}", est_ci(g.as_ref()));
        }
        if !second.is_empty() {
            let _ = write!(s, " {:<24}", est_ci(find(&res.sobol, p, "S1").as_ref()));
        }
        if uc {
            let v = local(p, "spread_contribution").unwrap_or(f64::NAN);
            let _ = write!(s, " {:>14}", sci(v));
        }
        if el {
            let v = local(p, "elasticity").unwrap_or(f64::NAN);
            let _ = write!(s, " {:>10}", sci(v));
        }
        let _ = writeln!(s);
    }
    if ties {
        let _ = writeln!(
            s,
            "  `=`: its {gname} interval overlaps the row above's: the order of the two is not resolved"
        );
    }
    let agree: Vec<String> = res
        .agreement
        .iter()
        .filter(|a| {
            a.output == output
                && ["spread_contribution", "elasticity", "S1"].contains(&a.measure_a.as_str())
        })
        .map(|a| {
            format!(
                "{} {:.2}/{:.2}",
                a.measure_a.replace("spread_contribution", "|df/dx|·σ_vary"),
                a.spearman,
                a.kendall
            )
        })
        .collect();
    if let (false, Some(b)) = (
        agree.is_empty(),
        res.agreement.iter().find(|a| a.output == output),
    ) {
        let _ = writeln!(
            s,
            "  agreement with {} (Spearman/Kendall): {}",
            b.measure_b,
            agree.join(", ")
        );
    }
    if let Some(v) = convergence_verdict(res, output) {
        for l in wrap(&format!("convergence: {v}"), 2, 4) {
            let _ = writeln!(s, "{l}");
        }
    }
    s
}

/// `text` broken at spaces into lines of at most 100 columns: the first indented by
/// `first`, the others by `rest` spaces.
pub fn wrap(text: &str, first: usize, rest: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = " ".repeat(first);
    let mut empty = true;
    for word in text.split(' ') {
        let len = line.chars().count();
        if !empty && len + 1 + word.chars().count() > 100 {
            lines.push(std::mem::replace(&mut line, " ".repeat(rest)));
            empty = true;
        }
        if !empty {
            line.push(' ');
        }
        line.push_str(word);
        empty = false;
    }
    lines.push(line);
    lines
}

/// The convergence verdict of one output: the analysis' `Verdict` when it computed one
/// (the rule, the ratio it tests, the n the trend suggests), else the `converged` flags it
/// wrote for each N of the nested subsets (the rule is `runner::analyze::CONVERGENCE_RULE`).
pub fn convergence_verdict(res: &GlobalResults, output: &str) -> Option<String> {
    if let Some(v) = res.verdicts.iter().find(|v| v.output == output) {
        return Some(verdict_text(v));
    }
    let mut by_n: BTreeMap<u64, bool> = BTreeMap::new();
    for c in res.convergence.iter().filter(|c| c.output == output) {
        by_n.insert(c.n_base, c.converged);
    }
    let (&n_max, &ok) = by_n.iter().next_back()?;
    Some(if ok {
        let first = by_n
            .iter()
            .rev()
            .take_while(|(_, c)| **c)
            .last()
            .map(|(n, _)| *n)
            .unwrap_or(n_max);
        format!("converged from N = {first} on (every ST half-width < 10 % of the largest ST)")
    } else {
        format!(
            "NOT converged at N = {n_max} (an ST half-width >= 10 % of the largest ST): raise n"
        )
    })
}

/// One verdict as a line: the status, where it was judged, the ratio the rule bounds, and
/// what to do.
pub fn verdict_text(v: &Verdict) -> String {
    let status = v.status.label();
    match v.status {
        VerdictStatus::NotAssessed => format!("{status}: {}", v.note),
        _ if v.measure == "loo_error" => format!(
            "{status} at n = {} {} (leave-one-out error {:.2e}){}",
            v.n,
            v.unit,
            v.ratio,
            if v.note.is_empty() {
                String::new()
            } else {
                format!("; {}", v.note)
            }
        ),
        _ if v.ratio.is_nan() => format!("{status} at n = {} {}: {}", v.n, v.unit, v.note),
        _ => format!(
            "{status} at n = {} {} (largest {m} half-width {:.1} % of the largest {m}, {}){}",
            v.n,
            v.unit,
            100.0 * v.ratio,
            v.limiting_parameter,
            if v.note.is_empty() {
                String::new()
            } else {
                format!("; {}", v.note)
            },
            m = v.measure,
        ),
    }
}

/// The verdicts of the outputs not already shown in a ranking table (`tabled`), one line
/// each, then every rule the verdicts apply, once.
pub fn verdicts(verdicts: &[Verdict], tabled: &[&str]) -> String {
    let mut s = String::new();
    let rest: Vec<&Verdict> = verdicts
        .iter()
        .filter(|v| !tabled.contains(&v.output.as_str()))
        .collect();
    if !rest.is_empty() {
        let _ = writeln!(s, "convergence:");
        for v in &rest {
            for l in wrap(&format!("{:<10} {}", v.output, verdict_text(v)), 2, 13) {
                let _ = writeln!(s, "{l}");
            }
        }
    }
    let mut rules: Vec<&str> = Vec::new();
    for v in verdicts {
        if !v.rule.is_empty() && !rules.contains(&v.rule.as_str()) {
            rules.push(&v.rule);
        }
    }
    for r in rules {
        for l in wrap(&format!("convergence rule: {r}"), 0, 2) {
            let _ = writeln!(s, "{l}");
        }
    }
    s
}

/// A reason with the numbers it embeds replaced by `…`, so that rows failing for the same
/// cause group together.
pub fn reason_template(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    let mut token = String::new();
    let flush = |token: &mut String, out: &mut String| {
        let core = token.trim_end_matches(['.', ',', ';', ':']);
        if !core.is_empty()
            && core.parse::<f64>().is_ok()
            && core.chars().any(|c| c.is_ascii_digit())
        {
            out.push('…');
            out.push_str(&token[core.len()..]);
        } else {
            out.push_str(token);
        }
        token.clear();
    };
    for c in reason.chars() {
        if c.is_whitespace() || "()[]=,".contains(c) {
            flush(&mut token, &mut out);
            out.push(c);
        } else {
            token.push(c);
        }
    }
    flush(&mut token, &mut out);
    out
}

/// Failed rows by status, and within a status by reason (values removed), most frequent
/// first, with one example each. Empty when no row failed.
pub fn failures(status: &[String], reason: &[Option<String>]) -> String {
    // status -> template -> (count, first example)
    let mut groups: BTreeMap<&str, BTreeMap<String, (u64, &str)>> = BTreeMap::new();
    let mut total = 0u64;
    for (st, r) in status.iter().zip(reason) {
        if st == crate::runner::STATUS_OK {
            continue;
        }
        total += 1;
        let r = r.as_deref().unwrap_or("");
        let e = groups
            .entry(st.as_str())
            .or_default()
            .entry(reason_template(r))
            .or_insert((0, r));
        e.0 += 1;
    }
    if total == 0 {
        return String::new();
    }
    let mut s = String::new();
    let _ = writeln!(s, "failed rows: {total} of {}", status.len());
    for (st, g) in &groups {
        let n: u64 = g.values().map(|v| v.0).sum();
        let _ = writeln!(s, "  {st}: {n}");
        let mut g: Vec<(&String, &(u64, &str))> = g.iter().collect();
        g.sort_by(|a, b| b.1.0.cmp(&a.1.0).then(a.0.cmp(b.0)));
        for (template, (count, example)) in g.iter().take(8) {
            let _ = writeln!(s, "    {count:>8} × {}", clip(template, 84));
            if template.as_str() != *example {
                let _ = writeln!(s, "             e.g. {}", clip(example, 82));
            }
        }
        if g.len() > 8 {
            let _ = writeln!(
                s,
                "    ... {} more reasons (see `status` and `reason` in samples.parquet)",
                g.len() - 8
            );
        }
    }
    s
}

fn clip(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n - 1).collect();
        t.push('…');
        t
    }
}

/// At most this many rows of a grid or list design are printed as a table at the end of
/// a run; larger sweeps are left to samples.parquet.
pub const SWEEP_ROWS: usize = 60;

/// The rows of a small grid or list design as a table: the varied parameters' columns,
/// then the kept outputs' columns (`-` for a failed row, with its status at the end), at
/// most 100 columns wide (outputs that do not fit are named in a last line).
pub fn sweep(table: &crate::output::table::Table, inputs: &[String], outputs: &[String]) -> String {
    let mut s = String::new();
    let cols: Vec<&String> = inputs
        .iter()
        .chain(outputs)
        .filter(|c| table.has(c))
        .collect();
    let width = |c: &str| c.chars().count().max(10);
    let mut shown = Vec::new();
    let mut used = 0;
    for c in &cols {
        let w = width(c) + 1;
        if used + w > 100 {
            break;
        }
        used += w;
        shown.push(*c);
    }
    let header: Vec<String> = shown
        .iter()
        .map(|c| format!("{c:>w$}", w = width(c)))
        .collect();
    let _ = writeln!(s, "{}", header.join(" "));
    for i in 0..table.rows {
        let cells: Vec<String> = shown
            .iter()
            .map(|c| {
                let w = width(c);
                match table.num_at(c, i) {
                    Some(v) => format!("{:>w$}", sci(v)),
                    None => format!("{:>w$}", "-"),
                }
            })
            .collect();
        let status = table.str_at("status", i);
        let tail = if status.is_empty() || status == "ok" {
            String::new()
        } else {
            format!("  {status}")
        };
        let _ = writeln!(s, "{}{tail}", cells.join(" "));
    }
    if shown.len() < cols.len() {
        let rest: Vec<&str> = cols[shown.len()..].iter().map(|c| c.as_str()).collect();
        let _ = writeln!(s, "(also in samples.parquet: {})", rest.join(", "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_zero_prints_as_zero() {
        assert_eq!(sci(-0.0), "0");
        assert_eq!(sci(0.0), "0");
        assert_eq!(sci(-0.326), "-0.326");
        assert_eq!(sci(1.25), "1.25");
        assert_eq!(sci(7.17e-4), "7.17e-4");
    }
    use crate::runner::analyze::{Agreement, Convergence, Ranking};

    fn tidy(p: &str, m: &str, e: f64, lo: f64, hi: f64) -> Tidy {
        Tidy {
            output: "p".into(),
            parameter: p.into(),
            index: m.into(),
            estimate: e,
            ci_low: Some(lo),
            ci_high: Some(hi),
            n_used: 1024,
            method: String::new(),
            ci_method: "rqmc-student-t(8)".into(),
        }
    }

    fn rank(p: &str, m: &str, v: f64) -> Ranking {
        Ranking {
            output: "p".into(),
            parameter: p.into(),
            measure: m.into(),
            value: v,
            rank: 1,
        }
    }

    #[test]
    fn reasons_group_without_their_values() {
        let a = "a1 = -0.88 is outside the model's domain: θ_max = (a1 + a2·s)·θ_en = -0.0758637 must lie in (θ_ex, θ_en) = (-0.0349, 0.0873)";
        let b = "a1 = -0.5 is outside the model's domain: θ_max = (a1 + a2·s)·θ_en = -0.0426897 must lie in (θ_ex, θ_en) = (-0.0349, 0.0873)";
        assert_eq!(reason_template(a), reason_template(b));
        assert_eq!(
            reason_template("m = -0.1 is outside the model's domain: m must be > 0"),
            "m = … is outside the model's domain: m must be > …"
        );
        let st: Vec<String> = ["ok", "invalid_domain", "invalid_domain", "non_finite"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let r = vec![
            None,
            Some(a.to_string()),
            Some(b.to_string()),
            Some("output p is NaN".to_string()),
        ];
        let f = failures(&st, &r);
        assert!(f.starts_with("failed rows: 3 of 4\n"), "{f}");
        assert!(f.contains("  invalid_domain: 2\n"), "{f}");
        assert!(f.contains("       2 × a1 = … is outside"), "{f}");
        assert!(f.contains("e.g. a1 = -0.88"), "{f}");
        assert!(f.lines().all(|l| l.chars().count() <= 100), "{f}");
        assert_eq!(failures(&st[..1], &r[..1]), "");
    }

    #[test]
    fn rankings_order_by_st_mark_ties_and_fit_100_columns() {
        let res = GlobalResults {
            sobol: vec![
                tidy("h_g", "ST", 0.36, 0.33, 0.40),
                tidy("h_g", "S1", 0.35, 0.30, 0.40),
                tidy("theta_en", "ST", 0.30, 0.25, 0.35),
                tidy("theta_en", "S1", 0.18, 0.13, 0.22),
                tidy("n0", "ST", 0.14, 0.12, 0.16),
                tidy("n0", "S1", 0.09, 0.06, 0.12),
            ],
            rankings: ["h_g", "theta_en", "n0"]
                .iter()
                .flat_map(|p| {
                    [
                        rank(p, "spread_contribution", 4.2e-4),
                        rank(p, "elasticity", -8.99),
                    ]
                })
                .collect(),
            agreement: vec![Agreement {
                output: "p".into(),
                measure_a: "spread_contribution".into(),
                measure_b: "ST".into(),
                spearman: 0.99,
                kendall: 0.96,
                top3_overlap: 1.0,
            }],
            convergence: vec![Convergence {
                output: "p".into(),
                parameter: "h_g".into(),
                index: "ST".into(),
                n_base: 1024,
                estimate: 0.36,
                ci_low: 0.33,
                ci_high: 0.40,
                converged: false,
            }],
            ..GlobalResults::default()
        };
        let t = rankings(&res, "p", "p (m)");
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[0].starts_with("p (m): ranked by ST"), "{t}");
        assert!(
            lines[2].contains("   1 h_g        0.360 [0.330, 0.400]"),
            "{t}"
        );
        assert!(
            lines[3].starts_with("  2= theta_en"),
            "overlapping intervals tie: {t}"
        );
        assert!(lines[4].starts_with("   3 n0"), "{t}");
        assert!(t.contains("4.20e-4") && t.contains("-8.99"), "{t}");
        assert!(
            t.contains("agreement with ST (Spearman/Kendall): |df/dx|·σ_vary 0.99/0.96"),
            "{t}"
        );
        assert!(t.contains("NOT converged at N = 1024"), "{t}");
        assert!(t.lines().all(|l| l.chars().count() <= 100), "{t}");
    }

    #[test]
    fn verdicts_print_the_rule_and_fit_100_columns() {
        use crate::runner::analyze::{CONVERGENCE_RULE, Verdict, VerdictStatus};
        let v = Verdict {
            output: "F_tx".into(),
            measure: "ST".into(),
            rule: CONVERGENCE_RULE.into(),
            status: VerdictStatus::NotConverged,
            n: 1024,
            unit: "base rows",
            ratio: 0.134,
            limiting_parameter: "theta_en".into(),
            suggested_n: Some(4096),
            note:
                "half-width ∝ n^-0.85 over the nested subsets: about n = 4096 would meet the rule"
                    .into(),
        };
        let res = GlobalResults {
            verdicts: vec![v.clone()],
            ..GlobalResults::default()
        };
        let line = convergence_verdict(&res, "F_tx").unwrap();
        assert!(
            line.starts_with("NOT converged at n = 1024 base rows (largest ST half-width 13.4 %"),
            "{line}"
        );
        let t = verdicts(&[v], &[]);
        assert!(t.contains("about n = 4096 would meet"), "{t}");
        assert!(
            t.contains("convergence rule: every ST has a 95 % half-width"),
            "{t}"
        );
        assert!(t.lines().all(|l| l.chars().count() <= 100), "{t}");
    }
}
