//! The self-contained `report.html`: a header describing the run, a table of contents, and
//! every figure's SVG inline with its title and caption. No script, no external resource;
//! the page depends only on the tables, so the same run gives the same bytes.

use super::{Report, RunMeta};
use std::fmt::Write as _;

/// Escape text for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

const STYLE: &str = "body{font-family:sans-serif;max-width:960px;margin:2em auto;padding:0 1em;color:#222;background:#fff}\
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
.meta{color:#555}.meta td{padding:0 1em 0 0;vertical-align:top}.meta td:first-child{white-space:nowrap}\
figure{margin:1.5em 0;padding:.5em;border:1px solid #e4e4e4}figure svg{max-width:100%;height:auto;display:block}\
figcaption{font-size:.92em;color:#333;margin-top:.4em;line-height:1.4}nav li{margin:.1em 0}.note{color:#8a5a00}";

/// The whole page.
pub fn page(r: &Report, meta: &RunMeta) -> String {
    let mut h = String::new();
    let title = format!("grouser report: {}", r.study);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(&title),
        esc(&title)
    );
    let desc = meta.text(&["study", "description"]);
    if !desc.is_empty() {
        let _ = writeln!(h, "<p>{}</p>", esc(desc));
    }
    let rows = [
        ("study", meta.study_name().to_string()),
        ("study hash", meta.text(&["study", "hash"]).to_string()),
        (
            "seed",
            meta.get(&["study", "seed"])
                .map(|v| v.to_string())
                .unwrap_or_default(),
        ),
        ("model", meta.text(&["model", "name"]).to_string()),
        (
            "model options",
            meta.text(&["model", "description"]).to_string(),
        ),
        (
            "design",
            format!(
                "{}, {} rows",
                meta.text(&["design", "kind"]),
                meta.get(&["design", "rows"])
                    .map(|v| v.to_string())
                    .unwrap_or_default()
            ),
        ),
        ("varied", meta.varied().join(", ")),
        ("outputs", meta.kept_outputs().join(", ")),
        ("tables drawn", r.tables.join(", ")),
        (
            "written by",
            format!("grouser {}", meta.text(&["grouser_version"])),
        ),
    ];
    h.push_str("<table class=\"meta\">\n");
    for (k, v) in rows.iter().filter(|(_, v)| !v.is_empty()) {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(k), esc(v));
    }
    h.push_str("</table>\n");
    for n in &r.notes {
        let _ = writeln!(h, "<p class=\"note\">{}</p>", esc(n));
    }
    // Sections in the order of their first figure.
    let mut sections: Vec<&str> = Vec::new();
    for f in &r.figures {
        if !sections.contains(&f.section) {
            sections.push(f.section);
        }
    }
    h.push_str("<nav>\n<ul>\n");
    for s in &sections {
        let links: Vec<String> = r
            .figures
            .iter()
            .filter(|f| f.section == *s)
            .map(|f| {
                let short = f.id.split_once('-').map_or(f.id.as_str(), |(_, b)| b);
                format!(
                    "<a href=\"#fig-{}\" title=\"{}\">{}</a>",
                    esc(&f.id),
                    esc(&f.title),
                    esc(short)
                )
            })
            .collect();
        let _ = writeln!(
            h,
            "<li><a href=\"#{}\">{}</a>: {}</li>",
            anchor(s),
            esc(s),
            links.join(", ")
        );
    }
    h.push_str("</ul>\n</nav>\n");
    for s in &sections {
        let _ = writeln!(h, "<section id=\"{}\">\n<h2>{}</h2>", anchor(s), esc(s));
        for f in r.figures.iter().filter(|f| f.section == *s) {
            let _ = writeln!(
                h,
                "<figure id=\"fig-{}\" data-title=\"{}\" data-axes=\"{}\">\n{}\n<figcaption>{}</figcaption>\n</figure>",
                esc(&f.id),
                esc(&f.title),
                esc(&f.axis_labels.join(" | ")),
                svg_body(&f.svg),
                esc(&f.caption)
            );
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

/// The SVG element without an XML declaration (none is written by plotters, but a file
/// edited by hand might have one).
fn svg_body(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

fn anchor(section: &str) -> String {
    section
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}
