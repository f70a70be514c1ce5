//! Local-analysis results as `local.parquet` (one row per parameter and output) and as
//! ranked terminal tables in the style of the paper's Tables III–IV.

use crate::analysis::local::LocalResult;
use crate::model::{Model, Smoothness};
use polars_core::prelude::*;
use std::fmt::Write as _;
use std::io;
use std::path::Path;

fn smooth_label(s: &Smoothness) -> (&'static str, Option<String>) {
    match s {
        Smoothness::Smooth => ("smooth", None),
        Smoothness::StepOnly(r) => ("step", Some((*r).to_string())),
        Smoothness::Kink(r) => ("kink", Some((*r).to_string())),
    }
}

/// Write `local.parquet`.
pub fn write_local(
    path: &Path,
    model: &dyn Model,
    r: &LocalResult,
    metadata: Vec<(String, String)>,
) -> io::Result<()> {
    let specs = model.registry().specs;
    let outs = model.outputs();
    let rows = &r.rows;
    let s = |f: &dyn Fn(&crate::analysis::local::LocalRow) -> String| {
        rows.iter().map(f).collect::<Vec<String>>()
    };
    let o = |f: &dyn Fn(&crate::analysis::local::LocalRow) -> Option<f64>| {
        rows.iter().map(f).collect::<Vec<Option<f64>>>()
    };
    let cols = vec![
        Column::new("parameter".into(), s(&|x| specs[x.param].key.to_string())),
        Column::new("symbol".into(), s(&|x| specs[x.param].symbol.to_string())),
        Column::new("unit".into(), s(&|x| specs[x.param].unit.to_string())),
        Column::new("output".into(), s(&|x| outs[x.output].key.to_string())),
        Column::new(
            "output_unit".into(),
            s(&|x| outs[x.output].unit.to_string()),
        ),
        Column::new("x".into(), o(&|x| Some(x.x))),
        Column::new("f".into(), o(&|x| Some(x.f))),
        Column::new("derivative_ad".into(), o(&|x| x.ad)),
        Column::new(
            "derivative_fd".into(),
            o(&|x| x.fd.is_finite().then_some(x.fd)),
        ),
        Column::new("fd_step".into(), o(&|x| Some(x.fd_step))),
        Column::new(
            "fd_stencil".into(),
            s(&|x| x.fd_stencil.label().to_string()),
        ),
        Column::new("eq17_mean".into(), o(&|x| x.eq17.as_ref().map(|e| e.mean))),
        Column::new("eq17_sd".into(), o(&|x| x.eq17.as_ref().map(|e| e.sd))),
        Column::new(
            "eq17_final_step".into(),
            o(&|x| x.eq17.as_ref().map(|e| e.final_step)),
        ),
        Column::new(
            "eq17_stencil".into(),
            rows.iter()
                .map(|x| x.eq17.as_ref().map(|e| e.stencil.label().to_string()))
                .collect::<Vec<Option<String>>>(),
        ),
        Column::new(
            "eq17_loop".into(),
            rows.iter()
                .map(|x| x.eq17.as_ref().map(|_| r.eq17_loop.label().to_string()))
                .collect::<Vec<Option<String>>>(),
        ),
        Column::new("elasticity".into(), o(&|x| x.elasticity)),
        Column::new("sigma".into(), o(&|x| x.sigma)),
        Column::new("uncertainty_contribution".into(), o(&|x| x.uncertainty)),
        Column::new("fosm_share".into(), o(&|x| x.fosm_share)),
        Column::new(
            "smoothness".into(),
            s(&|x| smooth_label(&x.smoothness).0.to_string()),
        ),
        Column::new(
            "note".into(),
            rows.iter()
                .map(|x| smooth_label(&x.smoothness).1)
                .collect::<Vec<Option<String>>>(),
        ),
    ];
    super::write_columns(path, rows.len(), cols, metadata)
}

/// A ranked table for one output, largest |derivative| first, with Eq. 17 (where the study
/// asked for it), elasticity and uncertainty contribution.
pub fn render_local(model: &dyn Model, r: &LocalResult, output: usize) -> String {
    let specs = model.registry().specs;
    let o = model.outputs()[output];
    // Largest |∂f/∂x| first (ties by key), as the paper's Tables III-IV rank.
    let mut idx: Vec<usize> = (0..specs.len()).collect();
    idx.sort_by(|&a, &b| {
        let (da, db) = (r.row(a, output).derivative(), r.row(b, output).derivative());
        db.abs()
            .total_cmp(&da.abs())
            .then(specs[a].key.cmp(specs[b].key))
    });
    let with_eq17 = idx.iter().any(|&k| r.row(k, output).eq17.is_some());
    let pw = specs
        .iter()
        .map(|s| s.key.chars().count())
        .max()
        .unwrap_or(9)
        .max(9);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "∂{}/∂x at the base point ({} = {:.4e} {}), largest |∂{}/∂x| first",
        o.key, o.key, r.values[output], o.unit, o.key
    );
    let eq17_head = if with_eq17 {
        format!(" {:>11} {:>10}", "Eq. 17", "Eq. 17 sd")
    } else {
        String::new()
    };
    let mut legend = String::from("σ_data: the data files' sd (not the [vary] spread)");
    if with_eq17 {
        legend = format!(
            "Eq. 17: the {} loop (analysis.local.eq17: guarded, printed or printed-secant); {legend}",
            r.eq17_loop.label()
        );
    }
    for l in super::summary::wrap(&legend, 0, 2) {
        let _ = writeln!(s, "{l}");
    }
    let _ = writeln!(
        s,
        "{:<pw$} {:>11}{eq17_head} {:>10} {:>14} {:>8}  note",
        "parameter", "exact (AD)", "elasticity", "|∂f/∂x|·σ_data", "stencil"
    );
    for k in idx {
        let row = r.row(k, output);
        let e17 = row.eq17.as_ref();
        let note = match &row.smoothness {
            Smoothness::Smooth => String::new(),
            Smoothness::StepOnly(_) => "step function: 0 is not a sensitivity".into(),
            Smoothness::Kink(m) => format!("kink: {m}"),
        };
        let eq17_cells = if with_eq17 {
            format!(
                " {:>11} {:>10}",
                e17.map(|e| format!("{:.3e}", e.mean))
                    .unwrap_or_else(|| "-".into()),
                e17.map(|e| format!("{:.2e}", e.sd))
                    .unwrap_or_else(|| "-".into())
            )
        } else {
            String::new()
        };
        let line = format!(
            "{:<pw$} {:>11.3e}{eq17_cells} {:>10} {:>14} {:>8}",
            specs[k].key,
            row.derivative(),
            row.elasticity
                .map(|e| format!("{e:.3}"))
                .unwrap_or_else(|| "-".into()),
            row.uncertainty
                .map(|u| format!("{u:.2e}"))
                .unwrap_or_else(|| "-".into()),
            row.fd_stencil.label(),
        );
        // A note that does not fit the 100 columns goes on lines of its own below the row.
        if note.is_empty() {
            let _ = writeln!(s, "{line}");
        } else if line.chars().count() + 2 + note.chars().count() <= 100 {
            let _ = writeln!(s, "{line}  {note}");
        } else {
            let _ = writeln!(s, "{line}");
            for l in super::summary::wrap(&note, 4, 4) {
                let _ = writeln!(s, "{l}");
            }
        }
    }
    s
}
