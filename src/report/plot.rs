//! A small declarative chart description (panels, axes, marks) rendered to SVG text with
//! plotters' SVG backend. Everything is drawn on float axes with explicit tick positions,
//! so the output depends only on the data: the same tables give byte-identical SVG.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Okabe & Ito's colour-blind-safe palette (2008), blue first.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

const GREY: RGBColor = RGBColor(120, 120, 120);
const FONT: &str = "sans-serif";

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// How an axis labels its ticks.
#[derive(Debug, Clone, PartialEq)]
pub enum Ticks {
    /// Numbers, formatted with up to four significant digits.
    Number,
    /// Category names at the integer positions 0, 1, 2, ...
    Categories(Vec<String>),
    /// The axis holds log2(N); ticks print N.
    Pow2,
}

/// One axis: its label, range and tick positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub label: String,
    pub min: f64,
    pub max: f64,
    pub ticks: Vec<f64>,
    pub kind: Ticks,
}

impl Axis {
    /// A numeric axis covering `values` (non-finite ones ignored) with a 5 % margin, or
    /// `[0, 1]` when there is nothing to cover. `include` values (e.g. 0) are always inside.
    pub fn numeric(label: &str, values: impl IntoIterator<Item = f64>, include: &[f64]) -> Axis {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.into_iter().chain(include.iter().copied()) {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
            let pad = if hi == 0.0 { 1.0 } else { 0.1 * hi.abs() };
            (lo, hi) = (lo - pad, hi + pad);
        } else {
            // A 5 % margin, except at an included bound (0 for bars and indices).
            let pad = 0.05 * (hi - lo);
            if !include.contains(&lo) {
                lo -= pad;
            }
            if !include.contains(&hi) {
                hi += pad;
            }
        }
        Axis {
            label: label.into(),
            min: lo,
            max: hi,
            ticks: nice_ticks(lo, hi, 6),
            kind: Ticks::Number,
        }
    }

    /// A categorical axis: names at 0..n, range [-0.6, n - 0.4].
    pub fn categories(label: &str, names: Vec<String>) -> Axis {
        let n = names.len().max(1) as f64;
        Axis {
            label: label.into(),
            min: -0.6,
            max: n - 0.4,
            ticks: (0..names.len()).map(|i| i as f64).collect(),
            kind: Ticks::Categories(names),
        }
    }

    /// A log2 axis for sample sizes `ns` (the values plotted must be log2(N)).
    pub fn pow2(label: &str, ns: &[f64]) -> Axis {
        let l: Vec<f64> = ns.iter().map(|n| n.log2()).collect();
        let lo = l.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let mut ticks: Vec<f64> = (lo.ceil() as i64..=hi.floor() as i64)
            .map(|k| k as f64)
            .collect();
        ticks.dedup();
        Axis {
            label: label.into(),
            min: lo - 0.3,
            max: hi + 0.3,
            ticks,
            kind: Ticks::Pow2,
        }
    }

    fn format(&self, v: f64) -> String {
        match &self.kind {
            Ticks::Number => fmt_num(v),
            Ticks::Categories(names) => {
                let i = v.round();
                if (v - i).abs() < 1e-9 && i >= 0.0 && (i as usize) < names.len() {
                    names[i as usize].clone()
                } else {
                    String::new()
                }
            }
            Ticks::Pow2 => format!("{}", 2f64.powf(v).round()),
        }
    }
}

/// About `n` round tick values covering [lo, hi] (steps of 1, 2 or 5 times a power of ten).
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            // Print 0.30000000000000004 as 0.3: round to the step's decimals.
            let dec = (-step.log10().floor()).max(0.0) as i32 + 1;
            let p = 10f64.powi(dec);
            if p.is_finite() {
                (v * p).round() / p
            } else {
                v
            }
        })
        .collect()
}

/// A number with up to four significant digits, in scientific notation when it is very
/// large or small; the same value always gives the same text.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_nan() {
            "NaN".into()
        } else {
            format!("{}", v.abs() * v.signum())
        };
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        // 1.50e-4 -> 1.5e-4
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        return format!("{m}e{e}");
    }
    let digits = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Something drawn in a panel, in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Mark {
    /// A polyline; NaN points break it.
    Line {
        pts: Vec<(f64, f64)>,
        color: usize,
        dashed: bool,
        label: Option<String>,
    },
    /// Markers (`filled` circles, or open circles).
    Points {
        pts: Vec<(f64, f64)>,
        color: usize,
        filled: bool,
        label: Option<String>,
    },
    /// A shaded band between `lo` and `hi` over `x`.
    Band {
        x: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
        color: usize,
    },
    /// A filled rectangle between two corners.
    Rect {
        from: (f64, f64),
        to: (f64, f64),
        color: usize,
        label: Option<String>,
    },
    /// An error bar with end caps: vertical at x = `at` from `lo` to `hi`, or horizontal
    /// at y = `at`.
    Whisker {
        vertical: bool,
        at: f64,
        lo: f64,
        hi: f64,
    },
    /// A reference line across the panel: vertical at x = `at`, or horizontal at y.
    Rule {
        vertical: bool,
        at: f64,
        label: Option<String>,
    },
    /// A short text next to a data point.
    Label { at: (f64, f64), text: String },
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Legend {
    #[default]
    UpperRight,
    LowerRight,
    UpperLeft,
}

/// One chart area with its axes and marks.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub marks: Vec<Mark>,
    pub legend: Legend,
}

/// A figure: a title and one or more panels side by side.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    pub title: String,
    pub panels: Vec<Panel>,
    pub width: u32,
    pub height: u32,
}

/// A float axis whose ticks are exactly the given positions.
#[derive(Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        if self.hi == self.lo {
            return (limit.0 + limit.1) / 2;
        }
        let t = ((v - self.lo) / (self.hi - self.lo)).clamp(-10.0, 10.0);
        limit.0 + ((limit.1 - limit.0) as f64 * t + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, _hint: Hint) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn ticked(a: &Axis) -> Ticked {
    Ticked {
        lo: a.min,
        hi: a.max,
        ticks: a.ticks.clone(),
    }
}

type Coord = Cartesian2d<Ticked, Ticked>;

fn draw_err<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing failed: {e:?}")
}

/// Render `chart` as an SVG document.
pub fn render(chart: &Chart) -> Result<String, String> {
    let mut buf = String::new();
    {
        let root =
            SVGBackend::with_string(&mut buf, (chart.width, chart.height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let area = root
            .titled(&chart.title, (FONT, 20).into_font().color(&BLACK))
            .map_err(draw_err)?;
        let areas = area.split_evenly((1, chart.panels.len().max(1)));
        for (panel, a) in chart.panels.iter().zip(areas.iter()) {
            draw_panel(a, panel)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

fn label_area(axis: &Axis) -> u32 {
    match &axis.kind {
        Ticks::Categories(names) => {
            let longest = names.iter().map(|n| n.chars().count()).max().unwrap_or(1);
            (longest as u32 * 8 + 20).clamp(40, 160)
        }
        _ => 60,
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> Result<(), String> {
    let mut builder = ChartBuilder::on(area);
    if !p.title.is_empty() {
        builder.caption(&p.title, (FONT, 16).into_font());
    }
    let mut chart: ChartContext<DB, Coord> = builder
        .margin(12)
        .x_label_area_size(if matches!(p.x.kind, Ticks::Categories(_)) {
            50
        } else {
            45
        })
        .y_label_area_size(label_area(&p.y))
        .build_cartesian_2d(ticked(&p.x), ticked(&p.y))
        .map_err(draw_err)?;
    let xf = |v: &f64| p.x.format(*v);
    let yf = |v: &f64| p.y.format(*v);
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(230, 230, 230))
        .x_desc(p.x.label.as_str())
        .y_desc(p.y.label.as_str())
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .draw()
        .map_err(draw_err)?;
    let mut legend = false;
    let (xr, yr) = ((p.x.min, p.x.max), (p.y.min, p.y.max));
    for m in &p.marks {
        match m {
            Mark::Band {
                x,
                lo,
                hi,
                color: c,
            } => {
                let mut poly: Vec<(f64, f64)> = x
                    .iter()
                    .zip(hi)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (*a, *b))
                    .collect();
                poly.extend(
                    x.iter()
                        .zip(lo)
                        .rev()
                        .filter(|(a, b)| a.is_finite() && b.is_finite())
                        .map(|(a, b)| (*a, *b)),
                );
                if poly.len() >= 3 {
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly,
                            color(*c).mix(0.18).filled(),
                        )))
                        .map_err(draw_err)?;
                }
            }
            Mark::Rect {
                from,
                to,
                color: c,
                label,
            } => {
                let col = color(*c);
                let s = chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [*from, *to],
                        col.mix(0.85).filled(),
                    )))
                    .map_err(draw_err)?;
                if let Some(l) = label {
                    legend = true;
                    s.label(l.as_str()).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.filled())
                    });
                }
            }
            Mark::Line {
                pts,
                color: c,
                dashed,
                label,
            } => {
                let col = color(*c);
                let style = col.stroke_width(2);
                for (i, seg) in pts
                    .split(|(a, b)| !a.is_finite() || !b.is_finite())
                    .filter(|s| !s.is_empty())
                    .enumerate()
                {
                    let s = if *dashed {
                        chart
                            .draw_series(DashedLineSeries::new(seg.to_vec(), 6, 4, style))
                            .map_err(draw_err)?
                    } else {
                        chart
                            .draw_series(LineSeries::new(seg.to_vec(), style))
                            .map_err(draw_err)?
                    };
                    if let (0, Some(l)) = (i, label) {
                        legend = true;
                        s.label(l.as_str()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2))
                        });
                    }
                }
            }
            Mark::Points {
                pts,
                color: c,
                filled,
                label,
            } => {
                let col = color(*c);
                let style = if *filled {
                    col.filled()
                } else {
                    col.stroke_width(2)
                };
                let s = chart
                    .draw_series(
                        pts.iter()
                            .filter(|(a, b)| a.is_finite() && b.is_finite())
                            .map(|&pt| Circle::new(pt, 4, style)),
                    )
                    .map_err(draw_err)?;
                if let Some(l) = label {
                    legend = true;
                    s.label(l.as_str())
                        .legend(move |(x, y)| Circle::new((x + 7, y), 4, style));
                }
            }
            Mark::Whisker {
                vertical,
                at,
                lo,
                hi,
            } => {
                if !(lo.is_finite() && hi.is_finite() && at.is_finite()) {
                    continue;
                }
                let cap = if *vertical {
                    0.12 * (xr.1 - xr.0) / (p.x.ticks.len().max(4) as f64)
                } else {
                    0.12 * (yr.1 - yr.0) / (p.y.ticks.len().max(4) as f64)
                };
                let lines: Vec<Vec<(f64, f64)>> = if *vertical {
                    vec![
                        vec![(*at, *lo), (*at, *hi)],
                        vec![(at - cap, *lo), (at + cap, *lo)],
                        vec![(at - cap, *hi), (at + cap, *hi)],
                    ]
                } else {
                    vec![
                        vec![(*lo, *at), (*hi, *at)],
                        vec![(*lo, at - cap), (*lo, at + cap)],
                        vec![(*hi, at - cap), (*hi, at + cap)],
                    ]
                };
                chart
                    .draw_series(
                        lines
                            .into_iter()
                            .map(|l| PathElement::new(l, BLACK.stroke_width(1))),
                    )
                    .map_err(draw_err)?;
            }
            Mark::Rule {
                vertical,
                at,
                label,
            } => {
                let pts = if *vertical {
                    vec![(*at, yr.0), (*at, yr.1)]
                } else {
                    vec![(xr.0, *at), (xr.1, *at)]
                };
                let s = chart
                    .draw_series(DashedLineSeries::new(pts, 5, 4, GREY.stroke_width(1)))
                    .map_err(draw_err)?;
                if let Some(l) = label {
                    legend = true;
                    s.label(l.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], GREY.stroke_width(1))
                    });
                }
            }
            Mark::Label { at, text } => {
                let style =
                    TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Left, VPos::Bottom));
                chart
                    .draw_series(std::iter::once(Text::new(text.clone(), *at, style)))
                    .map_err(draw_err)?;
            }
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(match p.legend {
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            })
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font((FONT, 13))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(nice_ticks(-0.03, 0.95, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8]);
        let t = nice_ticks(1450.0, 1850.0, 6);
        assert_eq!(t, vec![1500.0, 1600.0, 1700.0, 1800.0]);
        assert_eq!(nice_ticks(1.0, 1.0, 5), vec![1.0]);
    }

    #[test]
    fn numbers_print_short_and_stable() {
        assert_eq!(fmt_num(0.1), "0.1");
        assert_eq!(fmt_num(0.30000000000000004), "0.3");
        assert_eq!(fmt_num(1234.6), "1235");
        assert_eq!(fmt_num(-2.5), "-2.5");
        assert_eq!(fmt_num(1.5e-4), "1.5e-4");
        assert_eq!(fmt_num(2.0e6), "2e6");
        assert_eq!(fmt_num(0.0), "0");
    }

    #[test]
    fn the_same_chart_renders_the_same_bytes_with_its_texts() {
        let chart = Chart {
            title: "A title".into(),
            panels: vec![Panel {
                title: String::new(),
                x: Axis::numeric("x label", [0.0, 1.0], &[]),
                y: Axis::numeric("y label", [0.0, 2.0], &[0.0]),
                marks: vec![
                    Mark::Line {
                        pts: vec![(0.0, 0.0), (0.5, f64::NAN), (1.0, 2.0), (0.2, 1.0)],
                        color: 0,
                        dashed: false,
                        label: Some("series <a&b>".into()),
                    },
                    Mark::Whisker {
                        vertical: true,
                        at: 0.5,
                        lo: 0.5,
                        hi: 1.5,
                    },
                ],
                legend: Legend::default(),
            }],
            width: 600,
            height: 400,
        };
        let a = render(&chart).unwrap();
        let b = render(&chart).unwrap();
        assert_eq!(a, b);
        assert!(a.starts_with("<svg"), "{}", &a[..80]);
        for t in [
            ">\nA title\n<",
            ">\nx label\n<",
            ">\ny label\n<",
            "series &lt;a&amp;b&gt;",
        ] {
            assert!(a.contains(t), "{t} missing");
        }
    }
}
