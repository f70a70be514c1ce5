//! The report in a real browser: headless Chromium (Debian's package, installed by
//! `scripts/browser/chromium.sh` when missing) opens the report.html of fresh runs, takes a
//! screenshot, and dumps the DOM. The screenshot must not be blank (enough non-white
//! pixels, the figures' colours present), and the DOM must hold every expected figure with
//! its title and axis labels as rendered text. Installing Chromium needs root (or sudo) and
//! network, so the test is `#[ignore]`d in a plain `cargo test` (listed with the reason) and
//! run by the full suite (`cargo test --release -- --include-ignored`, `.ci/run`): there
//! nothing is skipped, and without a browser the test fails with the install script's output.

mod common;

use common::{BIN, TempDir, root};
use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn text(o: &Output) -> String {
    format!(
        "--- stdout\n{}\n--- stderr\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `grouser run STUDY --out DIR --report`.
fn run_with_report(study: &str, out: &Path, want: i32) {
    let o = Command::new(BIN)
        .arg("run")
        .arg(root().join(study))
        .arg("--out")
        .arg(out)
        .arg("--report")
        .stdin(Stdio::null())
        .output()
        .expect("run grouser");
    assert_eq!(o.status.code(), Some(want), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("report.html"),
        "the run names the report it wrote on stdout:\n{}",
        text(&o)
    );
}

/// Screenshot and DOM of `html` through scripts/browser/screenshot.sh.
fn browse(html: &Path, png: &Path, dom: &Path) -> String {
    let o = Command::new("bash")
        .arg(root().join("scripts/browser/screenshot.sh"))
        .arg(html)
        .arg(png)
        .arg(dom)
        .env("GROUSER_SHOT_SIZE", "1000,1800")
        .stdin(Stdio::null())
        .output()
        .expect("run screenshot.sh");
    assert!(
        o.status.success(),
        "headless Chromium could not open the report:\n{}",
        text(&o)
    );
    fs::read_to_string(dom).expect("read the DOM dump")
}

/// Pixels of a PNG as RGB triples.
fn pixels(png: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(png).unwrap()));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    let ch = info.color_type.samples();
    assert!(ch >= 3, "unexpected colour type {:?}", info.color_type);
    let px = buf[..info.buffer_size()]
        .chunks(ch)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, px)
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&apos;", "'")
        .replace("&nbsp;", "\u{a0}")
        .replace("&amp;", "&")
}

/// The texts of the `<text>` elements inside `<figure id="fig-ID">` of a DOM dump.
fn figure_texts(dom: &str, id: &str) -> Option<Vec<String>> {
    let start = dom.find(&format!("<figure id=\"fig-{id}\""))?;
    let end = start + dom[start..].find("</figure>")?;
    Some(
        dom[start..end]
            .split("<text")
            .skip(1)
            .filter_map(|t| Some(unescape(t[t.find('>')? + 1..t.find("</text>")?].trim())))
            .collect(),
    )
}

#[test]
#[ignore = "needs Chromium, or root and network to install it (scripts/browser/chromium.sh); the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn headless_chromium_renders_every_figure_with_its_title_and_axis_labels() {
    let tmp = TempDir::new("chromium");
    let cases = [
        (
            "report",
            "tests/studies/report.toml",
            0,
            vec![
                "sobol-p",
                "sobol-F_n",
                "convergence-p",
                "convergence-F_n",
                "tornado-p",
                "tornado-F_n",
                "ranks-p",
                "ranks-F_n",
            ],
        ),
        (
            "fig6",
            "studies/fig6-forces-vs-slip.toml",
            0,
            vec!["paper-fig6", "sweep-F_g"],
        ),
        (
            "rover",
            "tests/studies/rover-saltelli.toml",
            0,
            vec!["traverse", "sobol_t-x", "sobol_t-energy"],
        ),
    ];
    for (name, study, code, expected) in cases {
        let dir = tmp.0.join(name);
        run_with_report(study, &dir, code);
        let report = grouser::report::build(&dir).expect("report");
        let ids: Vec<&str> = report.figures.iter().map(|f| f.id.as_str()).collect();
        for e in &expected {
            assert!(ids.contains(e), "{name}: no figure {e} among {ids:?}");
        }
        let png = tmp.0.join(format!("{name}.png"));
        let dom = browse(
            &dir.join("report.html"),
            &png,
            &tmp.0.join(format!("{name}.dom.html")),
        );

        // Not blank: a white page with text only has < 1 % non-white pixels; figures
        // bring lines, bars and the palette's colours.
        let (w, h, px) = pixels(&png);
        assert_eq!((w, h), (1000, 1800), "{name}: screenshot size");
        let non_white = px.iter().filter(|p| p.iter().any(|&c| c < 235)).count();
        let share = non_white as f64 / px.len() as f64;
        assert!(
            share > 0.03,
            "{name}: only {:.2} % of the screenshot is not white",
            100.0 * share
        );
        // The first palette colour (Okabe-Ito blue, 0 114 178), as drawn at 85 % opacity
        // on white or fully: some pixels must be close to it.
        let blue = px
            .iter()
            .filter(|p| {
                (p[0] as i32) < 60
                    && (95..=150).contains(&(p[1] as i32))
                    && (160..=215).contains(&(p[2] as i32))
            })
            .count();
        assert!(
            blue > 200,
            "{name}: the figures' colours are missing from the screenshot ({blue} blue pixels)"
        );

        // The DOM holds every figure, with its title and axis labels as SVG text.
        for f in &report.figures {
            let texts = figure_texts(&dom, &f.id)
                .unwrap_or_else(|| panic!("{name}: the DOM has no figure fig-{}", f.id));
            for label in std::iter::once(&f.title).chain(&f.axis_labels) {
                assert!(
                    texts.contains(label),
                    "{name}: figure {} lacks `{label}` in the rendered DOM (texts: {texts:?})",
                    f.id
                );
            }
        }
        let n_fig = dom.matches("<figure id=\"fig-").count();
        assert_eq!(
            n_fig,
            report.figures.len(),
            "{name}: figure count in the DOM"
        );
        assert!(dom.contains("</svg>"), "{name}: inline SVG in the DOM");
    }
}
