//! The report's figures, each drawn from the tidy tables of a run directory: Sobol' bars,
//! local tornado, local-versus-global rank scatter, convergence, the paper's sweeps and the
//! calibration. Every function takes tables and returns chart descriptions; none computes
//! an analysis (the run did that).

use super::plot::{Axis, Chart, Legend, Mark, Panel, Ticks, fmt_num};
use super::{Figure, RunMeta};
use crate::output::table::Table;
use std::collections::BTreeMap;

const W: u32 = 900;
const H: u32 = 460;

fn figure(id: String, section: &'static str, chart: Chart, caption: String) -> Figure {
    let mut axis_labels = Vec::new();
    for p in &chart.panels {
        for l in [&p.x.label, &p.y.label] {
            if !axis_labels.contains(l) {
                axis_labels.push(l.clone());
            }
        }
    }
    Figure {
        id,
        section,
        title: chart.title.clone(),
        axis_labels,
        caption,
        chart,
        svg: String::new(),
    }
}

/// How a run's Sobol' intervals were made, as the end of a caption's "of X" clause (from
/// the table's `grouser.sobol_intervals` metadata): ` with their 95 % replicated-RQMC
/// (...) intervals`, ` with their 95 % bootstrap (...) intervals`, or ` (without
/// confidence intervals: ...)`. `noun` is what the intervals are drawn as (`confidence
/// intervals`, `bands`).
fn with_intervals(t: &Table, noun: &str) -> String {
    let inner = |m: &str, head: &str| m.trim_start_matches(head).trim_end_matches(')').to_string();
    match t.meta("grouser.sobol_intervals") {
        Some(m) if m.starts_with("rqmc-student-t(") => format!(
            " with their 95 % replicated-RQMC {noun} (Student t over {} independent scramblings of the Sobol' sequence)",
            inner(m, "rqmc-student-t(")
        ),
        Some(m) if m.starts_with("bootstrap-percentile(") => format!(
            " with their 95 % bootstrap {noun} (percentile, {} resamples of the Monte Carlo base rows)",
            inner(m, "bootstrap-percentile(")
        ),
        Some("none") => {
            " (without confidence intervals: a single scrambled Sobol' sequence has no independent replicate to measure its error)".into()
        }
        // Tables written before the metadata existed: the bootstrap was the only method.
        _ => format!(" with their 95 % bootstrap {noun}"),
    }
}

/// Distinct values of a string column, in order of first appearance.
fn distinct<'a>(t: &'a Table, col: &str, keep: impl Fn(usize) -> bool) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    if let Some(v) = t.strs(col) {
        for (i, s) in v.iter().enumerate() {
            let s = s.as_deref().unwrap_or("");
            if keep(i) && !out.contains(&s) {
                out.push(s);
            }
        }
    }
    out
}

/// (estimate, ci_low, ci_high, n_used) of one tidy row.
type Est = (f64, Option<f64>, Option<f64>, Option<f64>);

/// Rows of a tidy table for one output and measure: parameter -> estimate.
fn tidy_rows(t: &Table, output: &str, measure: &str) -> BTreeMap<String, Est> {
    let mut m = BTreeMap::new();
    for i in 0..t.rows {
        if t.str_at("output", i) == output && t.str_at("measure", i) == measure {
            m.insert(
                t.str_at("parameter", i).to_string(),
                (
                    t.num_at("estimate", i).unwrap_or(f64::NAN),
                    t.num_at("ci_low", i),
                    t.num_at("ci_high", i),
                    t.num_at("n_used", i),
                ),
            );
        }
    }
    m
}

/// Sobol' S1 and ST bars with their confidence intervals, one figure per output, parameters
/// ordered by ST.
pub fn sobol_bars(sobol: &Table, meta: &RunMeta) -> Vec<Figure> {
    let mut figs = Vec::new();
    for out in distinct(sobol, "output", |_| true) {
        let s1 = tidy_rows(sobol, out, "S1");
        let st = tidy_rows(sobol, out, "ST");
        if st.is_empty() && s1.is_empty() {
            continue;
        }
        let mut params: Vec<&String> = st.keys().chain(s1.keys()).collect();
        params.sort();
        params.dedup();
        let val = |m: &BTreeMap<String, Est>, p: &str| m.get(p).map(|r| r.0).unwrap_or(f64::NAN);
        params.sort_by(|a, b| {
            val(&st, b)
                .total_cmp(&val(&st, a))
                .then(val(&s1, b).total_cmp(&val(&s1, a)))
                .then(a.cmp(b))
        });
        let mut marks = Vec::new();
        let mut ys = vec![0.0];
        for (series, (name, rows, off)) in [("S1", &s1, -0.2), ("ST", &st, 0.2)].iter().enumerate()
        {
            let mut first = true;
            for (i, p) in params.iter().enumerate() {
                let Some(&(e, lo, hi, _)) = rows.get(p.as_str()) else {
                    continue;
                };
                let x = i as f64 + off;
                marks.push(Mark::Rect {
                    from: (x - 0.18, 0.0),
                    to: (x + 0.18, e),
                    color: series,
                    label: first.then(|| name.to_string()),
                });
                first = false;
                ys.push(e);
                if let (Some(lo), Some(hi)) = (lo, hi) {
                    marks.push(Mark::Whisker {
                        vertical: true,
                        at: x,
                        lo,
                        hi,
                    });
                    ys.extend([lo, hi]);
                }
            }
        }
        let n = st.values().chain(s1.values()).find_map(|r| r.3);
        let title = format!("Sobol' indices of {}", meta.output_label(out));
        let chart = Chart {
            title: title.clone(),
            panels: vec![Panel {
                title: String::new(),
                x: Axis::categories(
                    "parameter",
                    params.iter().map(|p| meta.param_label(p)).collect(),
                ),
                y: Axis::numeric(
                    &format!("share of the variance of {out}"),
                    ys.iter().copied(),
                    &[0.0],
                ),
                marks,
                legend: Legend::UpperRight,
            }],
            width: W,
            height: H,
        };
        let caption = format!(
            "First-order (S1, Saltelli 2010) and total (ST, Jansen 1999) Sobol' indices of {out}{}{}, parameters ordered by ST. ST − S1 is the share of variance from interactions.",
            with_intervals(sobol, "confidence intervals"),
            n.map(|n| format!(" from N = {} base rows", n as u64))
                .unwrap_or_default()
        );
        figs.push(figure(
            format!("sobol-{}", slug(out)),
            "Global sensitivity",
            chart,
            caption,
        ));
    }
    figs
}

/// A horizontal bar panel sorted by |value| (largest at the top), with optional ± spread.
fn tornado_panel(title: &str, label: &str, rows: &[(String, f64, Option<f64>)]) -> Panel {
    let mut rows: Vec<&(String, f64, Option<f64>)> =
        rows.iter().filter(|r| r.1.is_finite()).collect();
    rows.sort_by(|a, b| a.1.abs().total_cmp(&b.1.abs()).then(b.0.cmp(&a.0)));
    let mut marks = Vec::new();
    let mut xs = vec![0.0];
    for (i, (_, v, sd)) in rows.iter().enumerate() {
        let y = i as f64;
        marks.push(Mark::Rect {
            from: (0.0, y - 0.35),
            to: (*v, y + 0.35),
            color: if *v >= 0.0 { 0 } else { 1 },
            label: None,
        });
        xs.push(*v);
        if let Some(sd) = sd.filter(|s| s.is_finite() && *s > 0.0) {
            marks.push(Mark::Whisker {
                vertical: false,
                at: y,
                lo: v - sd,
                hi: v + sd,
            });
            xs.extend([v - sd, v + sd]);
        }
    }
    Panel {
        title: title.into(),
        x: Axis::numeric(label, xs, &[0.0]),
        y: Axis::categories("parameter", rows.iter().map(|r| r.0.clone()).collect()),
        marks,
        legend: Legend::UpperRight,
    }
}

/// Local sensitivities at the base point as tornado charts: elasticities and uncertainty
/// contributions |∂f/∂x|·σ, with the spread of the paper's Eq. 17 loop as error bars.
pub fn tornado(local: &Table, meta: &RunMeta) -> Vec<Figure> {
    let mut figs = Vec::new();
    let outputs: Vec<&str> = distinct(local, "output", |_| true)
        .into_iter()
        .filter(|o| meta.is_kept(o))
        .collect();
    for out in outputs {
        let mut el = Vec::new();
        let mut uc = Vec::new();
        let mut any_eq17 = false;
        for i in (0..local.rows).filter(|&i| local.str_at("output", i) == out) {
            let p = meta.param_label(local.str_at("parameter", i));
            let (x, f) = (local.num_at("x", i), local.num_at("f", i));
            let sd = local.num_at("eq17_sd", i);
            any_eq17 |= sd.is_some();
            if let Some(e) = local.num_at("elasticity", i).filter(|e| *e != 0.0) {
                let sd_el = match (sd, x, f) {
                    (Some(sd), Some(x), Some(f)) if f != 0.0 => Some(sd * (x / f).abs()),
                    _ => None,
                };
                el.push((p.clone(), e, sd_el));
            }
            if let Some(u) = local
                .num_at("uncertainty_contribution", i)
                .filter(|u| *u != 0.0)
            {
                let sd_u = sd.zip(local.num_at("sigma", i)).map(|(a, s)| a * s);
                uc.push((p, u, sd_u));
            }
        }
        if el.is_empty() && uc.is_empty() {
            continue;
        }
        let mut panels = vec![tornado_panel(
            "elasticity",
            &format!("elasticity (∂{out}/∂x)·(x/{out})"),
            &el,
        )];
        if !uc.is_empty() {
            panels.push(tornado_panel(
                "uncertainty contribution",
                &format!("|∂{out}/∂x|·σ_x ({})", meta.output_unit(out)),
                &uc,
            ));
        }
        let n_rows = el.len().max(uc.len());
        let chart = Chart {
            title: format!(
                "Local sensitivity of {} at the base point",
                meta.output_label(out)
            ),
            panels,
            width: W,
            height: (140 + 22 * n_rows as u32).max(H),
        };
        let caption = format!(
            "Elasticities and uncertainty contributions |∂{out}/∂x|·σ_x (the output's spread if x alone varied by its stated uncertainty σ_x) at the base point, largest at the top; orange bars are negative. {}",
            if any_eq17 {
                "Error bars: ± one standard deviation of the derivative over the paper's Eq. 17 step-size loop."
            } else {
                "No Eq. 17 loop was run for this output, so there are no error bars."
            }
        );
        figs.push(figure(
            format!("tornado-{}", slug(out)),
            "Local sensitivity",
            chart,
            caption,
        ));
    }
    figs
}

/// Local-versus-global rank scatter per output, with Spearman's ρ and Kendall's τ-b from
/// `agreement.parquet`.
pub fn rank_scatter(rankings: &Table, agreement: Option<&Table>, meta: &RunMeta) -> Vec<Figure> {
    let mut figs = Vec::new();
    for out in distinct(rankings, "output", |_| true) {
        let ranks = |measure: &str| -> BTreeMap<String, f64> {
            (0..rankings.rows)
                .filter(|&i| {
                    rankings.str_at("output", i) == out && rankings.str_at("measure", i) == measure
                })
                .filter_map(|i| {
                    Some((
                        rankings.str_at("parameter", i).to_string(),
                        rankings.num_at("rank", i)?,
                    ))
                })
                .collect()
        };
        let (gname, global) = match ["ST", "mu_star"]
            .iter()
            .map(|m| (*m, ranks(m)))
            .find(|(_, r)| !r.is_empty())
        {
            Some(g) => g,
            None => continue,
        };
        let local: Vec<(&str, BTreeMap<String, f64>)> = ["spread_contribution", "elasticity"]
            .iter()
            .map(|m| (*m, ranks(m)))
            .filter(|(_, r)| !r.is_empty())
            .collect();
        if local.is_empty() {
            continue;
        }
        let d = global.len();
        let mut marks = vec![Mark::Line {
            pts: vec![(0.5, 0.5), (d as f64 + 0.5, d as f64 + 0.5)],
            color: 7,
            dashed: true,
            label: Some("same rank".into()),
        }];
        for (k, (m, r)) in local.iter().enumerate() {
            let stat = agreement
                .and_then(|a| {
                    (0..a.rows)
                        .find(|&i| {
                            a.str_at("output", i) == out
                                && a.str_at("measure_a", i) == *m
                                && a.str_at("measure_b", i) == gname
                        })
                        .map(|i| {
                            format!(
                                ": Spearman {}, Kendall {}",
                                a.num_at("spearman", i)
                                    .map(|v| format!("{v:.2}"))
                                    .unwrap_or("-".into()),
                                a.num_at("kendall", i)
                                    .map(|v| format!("{v:.2}"))
                                    .unwrap_or("-".into())
                            )
                        })
                })
                .unwrap_or_default();
            let pts: Vec<(f64, f64)> = global
                .iter()
                .filter_map(|(p, g)| Some((*r.get(p)?, *g)))
                .collect();
            marks.push(Mark::Points {
                pts,
                color: k,
                filled: k == 0,
                label: Some(format!("{}{stat}", m.replace('_', " "))),
            });
        }
        // Parameter names next to the first local measure's points.
        if let Some((_, r)) = local.first() {
            for (p, g) in &global {
                if let Some(x) = r.get(p) {
                    marks.push(Mark::Label {
                        at: (x + 0.12, g + 0.12),
                        text: meta.param_label(p),
                    });
                }
            }
        }
        let axis = |label: &str| Axis {
            label: label.into(),
            min: 0.5,
            max: d as f64 + 0.8,
            ticks: (1..=d).map(|k| k as f64).collect(),
            kind: Ticks::Number,
        };
        let chart = Chart {
            title: format!("Local versus global ranking of {}", meta.output_label(out)),
            panels: vec![Panel {
                title: String::new(),
                x: axis("local rank (1 = most influential)"),
                y: axis(&format!("global rank by {gname} (1 = most influential)")),
                marks,
                legend: Legend::LowerRight,
            }],
            width: W,
            height: 560,
        };
        let caption = format!(
            "Each point is a varied parameter: its rank by a local measure at the base point against its rank by {gname} over the whole distribution. Points on the dashed diagonal rank the same; Spearman's ρ and Kendall's τ-b measure the agreement."
        );
        figs.push(figure(
            format!("ranks-{}", slug(out)),
            "Local versus global",
            chart,
            caption,
        ));
    }
    figs
}

/// Convergence per output: ST against N with its confidence band, and the largest CI
/// half-width against the rule's threshold (10 % of the largest ST).
pub fn convergence(conv: &Table, meta: &RunMeta) -> Vec<Figure> {
    let rule = conv
        .meta("grouser.convergence_rule")
        .unwrap_or("")
        .to_string();
    let mut figs = Vec::new();
    for out in distinct(conv, "output", |_| true) {
        // parameter -> [(N, estimate, low, high)], for ST and for S1
        let mut series: BTreeMap<String, Vec<(f64, f64, f64, f64)>> = BTreeMap::new();
        let mut first: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        let mut converged: BTreeMap<u64, bool> = BTreeMap::new();
        for i in 0..conv.rows {
            if conv.str_at("output", i) != out {
                continue;
            }
            let n = conv.num_at("n_base", i).unwrap_or(f64::NAN);
            if conv.str_at("measure", i) == "S1" {
                first
                    .entry(conv.str_at("parameter", i).to_string())
                    .or_default()
                    .push((n, conv.num_at("estimate", i).unwrap_or(f64::NAN)));
                continue;
            }
            if conv.str_at("measure", i) != "ST" {
                continue;
            }
            series
                .entry(conv.str_at("parameter", i).to_string())
                .or_default()
                .push((
                    n,
                    conv.num_at("estimate", i).unwrap_or(f64::NAN),
                    conv.num_at("ci_low", i).unwrap_or(f64::NAN),
                    conv.num_at("ci_high", i).unwrap_or(f64::NAN),
                ));
            if let Some(c) = conv.bools("converged").and_then(|b| b[i]) {
                converged.insert(n as u64, c);
            }
        }
        if series.is_empty() {
            continue;
        }
        for v in series.values_mut() {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        for v in first.values_mut() {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        // The parameters by final ST, at most eight (one colour each).
        let mut params: Vec<&String> = series.keys().collect();
        let last = |p: &String| series[p].last().map(|r| r.1).unwrap_or(f64::NAN);
        params.sort_by(|a, b| last(b).total_cmp(&last(a)).then(a.cmp(b)));
        let shown: Vec<&String> = params.iter().copied().take(8).collect();
        let ns: Vec<f64> = {
            let mut n: Vec<f64> = series.values().flatten().map(|r| r.0).collect();
            n.sort_by(f64::total_cmp);
            n.dedup();
            n
        };
        let mut marks = Vec::new();
        let mut ys = vec![0.0];
        for (k, p) in shown.iter().enumerate() {
            let s = &series[*p];
            marks.push(Mark::Band {
                x: s.iter().map(|r| r.0.log2()).collect(),
                lo: s.iter().map(|r| r.2).collect(),
                hi: s.iter().map(|r| r.3).collect(),
                color: k,
            });
            ys.extend(s.iter().flat_map(|r| [r.1, r.2, r.3]));
        }
        for (k, p) in shown.iter().enumerate() {
            let s = &series[*p];
            marks.push(Mark::Line {
                pts: s.iter().map(|r| (r.0.log2(), r.1)).collect(),
                color: k,
                dashed: false,
                label: Some(meta.param_label(p)),
            });
        }
        // S1 of the same parameters, dashed in the same colour (its band would hide ST's).
        for (k, p) in shown.iter().enumerate() {
            if let Some(s) = first.get(*p) {
                ys.extend(s.iter().map(|r| r.1));
                marks.push(Mark::Line {
                    pts: s.iter().map(|r| (r.0.log2(), r.1)).collect(),
                    color: k,
                    dashed: true,
                    label: None,
                });
            }
        }
        let left = Panel {
            title: if first.is_empty() {
                "ST with its confidence band".into()
            } else {
                "ST (solid, with its confidence band) and S1 (dashed)".into()
            },
            x: Axis::pow2("N (base rows)", &ns),
            y: Axis::numeric(
                &if first.is_empty() {
                    format!("ST of {out}")
                } else {
                    format!("ST and S1 of {out}")
                },
                ys,
                &[0.0],
            ),
            marks,
            legend: Legend::UpperRight,
        };
        // Largest half-width and the threshold at each N (over all parameters).
        let mut hw = Vec::new();
        let mut thr = Vec::new();
        for &n in &ns {
            let at: Vec<&(f64, f64, f64, f64)> =
                series.values().flatten().filter(|r| r.0 == n).collect();
            let max_hw = at
                .iter()
                .map(|r| (r.3 - r.2) / 2.0)
                .fold(f64::NEG_INFINITY, f64::max);
            let max_st = at.iter().map(|r| r.1).fold(0.0f64, f64::max);
            hw.push((n.log2(), max_hw));
            thr.push((n.log2(), 0.1 * max_st));
        }
        let ok: Vec<(f64, f64)> = hw
            .iter()
            .zip(&ns)
            .filter(|(_, n)| converged.get(&(**n as u64)).copied().unwrap_or(false))
            .map(|(p, _)| *p)
            .collect();
        let mut rmarks = vec![
            Mark::Line {
                pts: hw.clone(),
                color: 0,
                dashed: false,
                label: Some("largest 95 % half-width of ST".into()),
            },
            Mark::Line {
                pts: thr.clone(),
                color: 1,
                dashed: true,
                label: Some("threshold: 10 % of the largest ST".into()),
            },
        ];
        if !ok.is_empty() {
            rmarks.push(Mark::Points {
                pts: ok.clone(),
                color: 2,
                filled: true,
                label: Some("rule met".into()),
            });
        }
        let right = Panel {
            title: "the convergence rule".into(),
            x: Axis::pow2("N (base rows)", &ns),
            y: Axis::numeric("half-width", hw.iter().chain(&thr).map(|p| p.1), &[0.0]),
            marks: rmarks,
            legend: Legend::UpperRight,
        };
        let verdict = match converged.iter().find(|(_, c)| **c) {
            Some((n, _)) => format!("The rule is first met at N = {n}."),
            None => format!(
                "The rule is not met at any N up to {}: more base rows are needed.",
                ns.last().map(|n| *n as u64).unwrap_or(0)
            ),
        };
        let chart = Chart {
            title: format!(
                "Convergence of the Sobol' indices of {}",
                meta.output_label(out)
            ),
            panels: vec![left, right],
            width: W,
            height: H,
        };
        let more = if params.len() > shown.len() {
            format!(
                " The {} parameters with the smallest ST are not drawn.",
                params.len() - shown.len()
            )
        } else {
            String::new()
        };
        figs.push(figure(
            format!("convergence-{}", slug(out)),
            "Convergence",
            chart,
            format!(
                "Total indices of {out} on nested subsets of the Sobol' design (N base rows){}{}, and the rule: {rule}. {verdict}{more}",
                with_intervals(conv, "bands"),
                if first.is_empty() {
                    ""
                } else {
                    ", with the first-order indices dashed in the same colours"
                }
            ),
        ));
    }
    figs
}

/// One entry of the paper's figure table (data/paper/figures.toml).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct PaperFigure {
    pub number: u32,
    pub study: String,
    pub outputs: Vec<String>,
    pub caption: String,
    #[serde(default)]
    pub lines_of: Option<String>,
    #[serde(default)]
    pub reference_line: bool,
}

#[derive(serde::Deserialize)]
struct PaperFigures {
    figure: Vec<PaperFigure>,
}

/// The paper's figures, from the bundled table.
pub fn paper_figures() -> Vec<PaperFigure> {
    let text = include_str!("../../data/paper/figures.toml");
    toml::from_str::<PaperFigures>(text)
        .map(|f| f.figure)
        .unwrap_or_default()
}

/// Line plots of a grid sweep (samples.parquet of a `grid` design): each kept output
/// against the swept parameter, or, on a 2-D grid, against the second parameter with one
/// line per level of the first. A sweep that reproduces one of the paper's figures draws
/// the paper's outputs first, with the paper's caption.
pub fn sweeps(samples: &Table, meta: &RunMeta) -> Vec<Figure> {
    let varied = meta.varied();
    if varied.is_empty() || varied.len() > 2 {
        return Vec::new();
    }
    let ok: Vec<bool> = (0..samples.rows)
        .map(|i| samples.str_at("status", i) == "ok")
        .collect();
    let n_failed = ok.iter().filter(|o| !**o).count();
    let col = |key: &str| -> Vec<f64> {
        samples
            .nums(&meta.param_column(key))
            .map(|v| v.iter().map(|x| x.unwrap_or(f64::NAN)).collect())
            .unwrap_or_default()
    };
    let paper = paper_figures()
        .into_iter()
        .find(|f| f.study == meta.study_name());
    let kept = meta.kept_outputs();
    let mut order: Vec<String> = Vec::new();
    if let Some(p) = &paper {
        order.extend(p.outputs.iter().filter(|o| kept.contains(o)).cloned());
    }
    for o in &kept {
        if !order.contains(o) {
            order.push(o.clone());
        }
    }
    let (xkey, lines_key) = match varied.as_slice() {
        [a] => (a.clone(), None),
        [a, b] => {
            let lines = paper
                .as_ref()
                .and_then(|p| p.lines_of.clone())
                .filter(|l| l == a || l == b)
                .unwrap_or_else(|| a.clone());
            let x = if &lines == a { b.clone() } else { a.clone() };
            (x, Some(lines))
        }
        _ => return Vec::new(),
    };
    let xs = col(&xkey);
    let levels = lines_key.as_ref().map(|k| col(k));
    let xlabel = meta.param_axis_label(&xkey);
    let base_x = meta.base_value(&xkey);
    let panel_for = |out: &str| -> Option<Panel> {
        let ocol = meta.output_column(out);
        let y: Vec<f64> = samples
            .nums(&ocol)?
            .iter()
            .zip(&ok)
            .map(|(v, ok)| if *ok { v.unwrap_or(f64::NAN) } else { f64::NAN })
            .collect();
        let mut marks = Vec::new();
        match &levels {
            None => {
                let mut pts: Vec<(f64, f64)> = xs.iter().copied().zip(y.iter().copied()).collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                marks.push(Mark::Line {
                    pts,
                    color: 0,
                    dashed: false,
                    label: None,
                });
            }
            Some(lv) => {
                let mut distinct_lv: Vec<f64> =
                    lv.iter().copied().filter(|v| v.is_finite()).collect();
                distinct_lv.sort_by(f64::total_cmp);
                distinct_lv.dedup();
                let pick: Vec<f64> = if distinct_lv.len() <= 6 {
                    distinct_lv.clone()
                } else {
                    (0..6)
                        .map(|k| distinct_lv[k * (distinct_lv.len() - 1) / 5])
                        .collect()
                };
                let lk = lines_key.as_deref().unwrap_or("");
                for (c, level) in pick.iter().enumerate() {
                    let mut pts: Vec<(f64, f64)> = (0..xs.len())
                        .filter(|&i| lv[i] == *level)
                        .map(|i| (xs[i], y[i]))
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    marks.push(Mark::Line {
                        pts,
                        color: c,
                        dashed: false,
                        label: Some(format!("{} = {}", meta.param_label(lk), fmt_num(*level))),
                    });
                }
            }
        }
        if let (Some(b), true) = (base_x, paper.as_ref().is_some_and(|p| p.reference_line)) {
            marks.push(Mark::Rule {
                vertical: true,
                at: b,
                label: Some(format!(
                    "reference {} = {}",
                    meta.param_label(&xkey),
                    fmt_num(b)
                )),
            });
        }
        Some(Panel {
            title: out.to_string(),
            x: Axis::numeric(&xlabel, xs.iter().copied(), &[]),
            y: Axis::numeric(&meta.output_label(out), y.iter().copied(), &[]),
            marks,
            legend: Legend::UpperRight,
        })
    };
    let mut figs = Vec::new();
    let failed_note = if n_failed > 0 {
        format!(
            " {n_failed} of {} grid points failed (outside the model's domain; see the `status` and `reason` columns) and are gaps in the curve.",
            samples.rows
        )
    } else {
        String::new()
    };
    if let Some(p) = &paper {
        let panels: Vec<Panel> = p
            .outputs
            .iter()
            .filter(|o| kept.contains(o))
            .filter_map(|o| panel_for(o))
            .collect();
        if !panels.is_empty() {
            let title = format!(
                "Fig. {}: {} versus {}",
                p.number,
                p.outputs.join(" and "),
                meta.param_label(&xkey)
            );
            let chart = Chart {
                title,
                panels,
                width: W,
                height: H,
            };
            figs.push(figure(
                format!("paper-fig{}", p.number),
                "The paper's figures",
                chart,
                format!(
                    "Hopkins & Zhu (2023), Fig. {}: “{}” Redrawn by grouser from this run (study {}).{failed_note}",
                    p.number,
                    p.caption,
                    meta.study_name()
                ),
            ));
        }
    }
    for out in order
        .iter()
        .filter(|o| !paper.as_ref().is_some_and(|p| p.outputs.contains(o)))
    {
        if let Some(mut panel) = panel_for(out) {
            panel.title = String::new();
            let chart = Chart {
                title: format!(
                    "{} versus {}",
                    meta.output_label(out),
                    meta.param_label(&xkey)
                ),
                panels: vec![panel],
                width: W,
                height: H,
            };
            figs.push(figure(
                format!("sweep-{}", slug(out)),
                "Sweeps",
                chart,
                format!(
                    "{} along the grid of study {}, every other parameter at its base value.{failed_note}",
                    meta.output_label(out),
                    meta.study_name()
                ),
            ));
        }
    }
    figs
}

/// Calibration: measured drawbar pull against slip with the fitted model, held-out trials
/// marked, and the residuals (`calibration-residuals.parquet`, with
/// `calibration-curve.parquet` for the fitted curve when present).
pub fn calibration(res: &Table, curve: Option<&Table>, meta: &RunMeta) -> Vec<Figure> {
    let Some(slip) = res.nums("slip") else {
        return Vec::new();
    };
    let mut figs = Vec::new();
    let outputs = distinct(res, "output", |_| true);
    for col in outputs {
        let key = meta.output_key_of_column(col);
        let out = key.as_str();
        let rows: Vec<usize> = (0..res.rows)
            .filter(|&i| res.str_at("output", i) == col)
            .collect();
        let sets = distinct(res, "set", |i| res.str_at("output", i) == col);
        let mut left = Vec::new();
        let mut right = vec![Mark::Rule {
            vertical: false,
            at: 0.0,
            label: None,
        }];
        let (mut ys, mut es, mut xs) = (Vec::new(), Vec::new(), Vec::new());
        let (mut validations, mut legend_names) = (0, Vec::new());
        if let Some(c) = curve {
            let pts: Vec<(f64, f64)> = (0..c.rows)
                .filter(|&i| c.str_at("output", i) == col)
                .filter_map(|i| Some((c.num_at("slip", i)?, c.num_at("model", i)?)))
                .collect();
            ys.extend(pts.iter().map(|p| p.1));
            let label = (0..c.rows)
                .find(|&i| c.str_at("output", i) == col)
                .map(|i| format!("model, {}", c.str_at("set", i)))
                .unwrap_or_else(|| "fitted model".into());
            left.push(Mark::Line {
                pts,
                color: 0,
                dashed: false,
                label: Some(label),
            });
        }
        for (k, set) in sets.iter().enumerate() {
            let held = set.starts_with("held-out") || set.starts_with("validate");
            let idx: Vec<usize> = rows
                .iter()
                .copied()
                .filter(|&i| res.str_at("set", i) == *set)
                .collect();
            let pts: Vec<(f64, f64)> = idx
                .iter()
                .filter_map(|&i| Some((slip[i]?, res.num_at("measured", i)?)))
                .collect();
            let err: Vec<(f64, f64)> = idx
                .iter()
                .filter_map(|&i| Some((slip[i]?, res.num_at("error", i)?)))
                .collect();
            xs.extend(pts.iter().map(|p| p.0));
            ys.extend(pts.iter().map(|p| p.1));
            es.extend(err.iter().map(|p| p.1));
            // Short legend entries; the caption spells the sets out.
            let label = if *set == "fit" {
                "fitted trials".to_string()
            } else if set.starts_with("validate") {
                validations += 1;
                format!("validation set {validations}")
            } else {
                set.to_string()
            };
            legend_names.push(format!("{label}: {set}"));
            left.push(Mark::Points {
                pts,
                color: k + 1,
                filled: !held,
                label: Some(label.clone()),
            });
            right.push(Mark::Points {
                pts: err,
                color: k + 1,
                filled: !held,
                label: None,
            });
        }
        let unit = meta.output_unit(out);
        let name = match out {
            "DP" => "drawbar pull".to_string(),
            "z" => "sinkage".to_string(),
            o => o.to_string(),
        };
        let chart = Chart {
            title: format!("Calibration: {name} against slip"),
            panels: vec![
                Panel {
                    title: "measured and fitted".into(),
                    x: Axis::numeric("slip ratio s", xs.iter().copied(), &[]),
                    y: Axis::numeric(&meta.output_label(out), ys, &[]),
                    marks: left,
                    legend: Legend::LowerRight,
                },
                Panel {
                    title: "residuals (model − measured)".into(),
                    x: Axis::numeric("slip ratio s", xs.iter().copied(), &[]),
                    y: Axis::numeric(&format!("residual ({unit})"), es, &[0.0]),
                    marks: right,
                    legend: Legend::LowerRight,
                },
            ],
            width: W,
            height: H,
        };
        figs.push(figure(
            format!("calibration-{}", slug(out)),
            "Calibration",
            chart,
            format!(
                "Measured {name} of the single-wheel trials against their slip, the model at the fitted parameters, and the residuals. Filled markers are the trials the fit used; open markers are held out (validation sets, and each slip level predicted by a fit without it). Sets: {}. Study {}.",
                legend_names.join("; "),
                meta.study_name()
            ),
        ));
    }
    figs
}

/// A file-name-safe form of a key.
pub fn slug(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The q-quantile of sorted finite values (linear interpolation between order statistics,
/// Hyndman & Fan's type 7, numpy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let (i, f) = (h.floor() as usize, h - h.floor());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + f * (next - sorted[i]),
        None => sorted[i],
    }
}

/// Columns of `trajectories.parquet` drawn as fan charts, in order: (column, key, label).
const FAN_COLUMNS: [(&str, &str, &str); 4] = [
    ("x_m", "x", "x (m)"),
    ("slip_mean", "slip_mean", "mean slip ratio"),
    ("sinkage_max_m", "sinkage_max", "largest sinkage (m)"),
    ("energy_J", "energy", "drive work (J)"),
];

/// Fan charts of a traverse (`trajectories.parquet`): for x(t) and the mean slip s(t)
/// (and the sinkage and drive work where recorded) the median over the samples at each
/// record time with its 25–75 % and 5–95 % bands. One figure, `traverse`.
pub fn traverse_fans(traj: &Table, meta: &RunMeta) -> Vec<Figure> {
    let Some(ts) = traj.nums("t_s") else {
        return Vec::new();
    };
    let mut times: Vec<f64> = ts.iter().flatten().copied().collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let samples = traj
        .nums("sample")
        .map(|s| {
            let mut v: Vec<u64> = s.iter().flatten().map(|&x| x as u64).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        })
        .unwrap_or(0);
    if times.len() < 2 {
        return Vec::new();
    }
    let mut panels = Vec::new();
    for (col, _key, label) in FAN_COLUMNS {
        let Some(vals) = traj.nums(col) else { continue };
        // time -> finite values at that time
        let mut at: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for (t, v) in ts.iter().zip(vals) {
            if let (Some(t), Some(v)) = (t, v)
                && v.is_finite()
            {
                at.entry(t.to_bits()).or_default().push(*v);
            }
        }
        let mut rows: Vec<(f64, [f64; 5])> = at
            .into_iter()
            .map(|(t, mut v)| {
                v.sort_by(f64::total_cmp);
                (
                    f64::from_bits(t),
                    [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| quantile(&v, q)),
                )
            })
            .collect();
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let x: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let band = |lo: usize, hi: usize, color: usize| Mark::Band {
            x: x.clone(),
            lo: rows.iter().map(|r| r.1[lo]).collect(),
            hi: rows.iter().map(|r| r.1[hi]).collect(),
            color,
        };
        let marks = vec![
            band(0, 4, 0),
            band(1, 3, 0),
            Mark::Line {
                pts: rows.iter().map(|r| (r.0, r.1[2])).collect(),
                color: 0,
                dashed: false,
                label: Some("median".into()),
            },
        ];
        let ys: Vec<f64> = rows.iter().flat_map(|r| r.1).collect();
        panels.push(Panel {
            title: label.to_string(),
            x: Axis::numeric("t (s)", x.iter().copied(), &[]),
            y: Axis::numeric(label, ys, &[]),
            marks,
            legend: Legend::UpperLeft,
        });
        if panels.len() == 2 {
            break;
        }
    }
    if panels.is_empty() {
        return Vec::new();
    }
    let shown: Vec<String> = panels.iter().map(|p| p.title.clone()).collect();
    let chart = Chart {
        title: format!("Traverse of {}: {}", meta.study_name(), shown.join(" and ")),
        width: W,
        height: H,
        panels,
    };
    vec![figure(
        "traverse".into(),
        "Traverse",
        chart,
        format!(
            "{} along the traverse over {samples} samples (trajectories.parquet, {} record times): the median (line), the 25–75 % band (dark) and the 5–95 % band (light) at each record time. Failed samples are left out.",
            shown.join(" and "),
            times.len()
        ),
    )]
}

/// (t, estimate, ci_low, ci_high) of one index at one record time.
type Span4 = (f64, f64, f64, f64);

/// Sobol' indices along the trajectory (`sobol_t.parquet`): S1(t) and ST(t) of each
/// output for its (at most six) most influential parameters at the last record time, with
/// their confidence bands. One figure per output, `sobol_t-OUTPUT`.
pub fn sobol_along(st: &Table, meta: &RunMeta) -> Vec<Figure> {
    let mut figs = Vec::new();
    for out in distinct(st, "output", |_| true) {
        // (measure, parameter) -> [(t, estimate, low, high)]
        let mut series: BTreeMap<(String, String), Vec<Span4>> = BTreeMap::new();
        for i in 0..st.rows {
            if st.str_at("output", i) != out {
                continue;
            }
            let Some(t) = st.num_at("t_s", i) else {
                continue;
            };
            series
                .entry((
                    st.str_at("measure", i).to_string(),
                    st.str_at("parameter", i).to_string(),
                ))
                .or_default()
                .push((
                    t,
                    st.num_at("estimate", i).unwrap_or(f64::NAN),
                    st.num_at("ci_low", i).unwrap_or(f64::NAN),
                    st.num_at("ci_high", i).unwrap_or(f64::NAN),
                ));
        }
        for v in series.values_mut() {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        // Parameters by ST at the last time (NaN last), at most six.
        let last_st = |p: &str| {
            series
                .get(&("ST".to_string(), p.to_string()))
                .and_then(|s| s.last())
                .map(|r| r.1)
                .filter(|v| v.is_finite())
                .unwrap_or(f64::NEG_INFINITY)
        };
        let mut params: Vec<String> = series.keys().map(|(_, p)| p.clone()).collect();
        params.sort();
        params.dedup();
        params.sort_by(|a, b| last_st(b).total_cmp(&last_st(a)).then(a.cmp(b)));
        params.truncate(6);
        let mut panels = Vec::new();
        for measure in ["S1", "ST"] {
            let mut marks = Vec::new();
            let mut xs = Vec::new();
            let mut ys = vec![0.0];
            for (k, p) in params.iter().enumerate() {
                if let Some(s) = series.get(&(measure.to_string(), p.clone())) {
                    let finite: Vec<&Span4> = s
                        .iter()
                        .filter(|r| r.2.is_finite() && r.3.is_finite())
                        .collect();
                    marks.push(Mark::Band {
                        x: finite.iter().map(|r| r.0).collect(),
                        lo: finite.iter().map(|r| r.2).collect(),
                        hi: finite.iter().map(|r| r.3).collect(),
                        color: k,
                    });
                    xs.extend(s.iter().map(|r| r.0));
                    ys.extend(s.iter().flat_map(|r| [r.1, r.2, r.3]));
                }
            }
            for (k, p) in params.iter().enumerate() {
                if let Some(s) = series.get(&(measure.to_string(), p.clone())) {
                    marks.push(Mark::Line {
                        pts: s.iter().map(|r| (r.0, r.1)).collect(),
                        color: k,
                        dashed: false,
                        label: Some(meta.param_label(p)),
                    });
                }
            }
            if marks.is_empty() {
                continue;
            }
            panels.push(Panel {
                title: format!("{measure}(t)"),
                x: Axis::numeric("t (s)", xs, &[]),
                y: Axis::numeric(&format!("{measure} of {out}"), ys, &[0.0]),
                marks,
                legend: Legend::UpperLeft,
            });
        }
        if panels.is_empty() {
            continue;
        }
        let chart = Chart {
            title: format!("Sobol' indices of {} along the traverse", out),
            width: W,
            height: H,
            panels,
        };
        figs.push(figure(
            format!("sobol_t-{out}"),
            "Along the traverse",
            chart,
            format!(
                "First-order (S1) and total (ST) Sobol' indices of {} at each record time (sobol_t.parquet) with their 95 % confidence bands, for the {} parameters with the largest ST at the end. Where the outputs do not vary across samples at a time (at t = 0, from rest) the indices are undefined and not drawn.",
                meta.output_label(out),
                params.len()
            ),
        ));
    }
    figs
}
