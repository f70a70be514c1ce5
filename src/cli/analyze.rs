//! `grouser analyze`: run a study's analyses on outputs produced by an external model
//! (Parquet, CSV or `.npy`), on grouser's design or on one made by another tool (SALib's
//! Saltelli sampler), into a folder of its own.

use super::common::{Fail, check_memory, check_out, load, lock_folder};
use super::exit;
use grouser::output;
use grouser::output::global::{DesignFile, OutputColumns};
use grouser::runner;
use grouser::study::{DesignSpec, Study};
use std::path::{Path, PathBuf};

/// The default output folder: `analyze-<outputs file stem>` inside the study's output, so
/// that analysing outputs never overwrites a run's tables (nor another analysis').
fn default_dir(study: &Study, outputs: &Path) -> PathBuf {
    let stem = outputs
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "outputs".into());
    study.output.join(format!("analyze-{stem}"))
}

/// A run's folder (it holds the run's manifest.txt) is not a place for an analysis of
/// other data: its sobol.parquet and rankings.parquet would be replaced next to the run's
/// own samples.parquet, dgsm.parquet and local.parquet, all with the same study metadata.
fn refuse_run_folder(dir: &Path, default: &Path) -> Result<(), Fail> {
    if dir.join("manifest.txt").exists() {
        return Err(Fail::input(format!(
            "--out {}: this is the output folder of a `grouser run` (it holds manifest.txt), and analysing other outputs there would overwrite the run's analysis tables beside its own samples; choose another folder, e.g. --out {} (the default)",
            dir.display(),
            default.display()
        )));
    }
    Ok(())
}

/// Whether `given` holds grouser's own design values (a CSV of them reads back exactly;
/// a tool that rounds to 15 significant digits still counts).
fn same_rows(given: &[Vec<f64>], ours: &[Vec<f64>]) -> bool {
    given.len() == ours.len()
        && given.iter().zip(ours).all(|(g, o)| {
            g.len() == o.len()
                && g.iter()
                    .zip(o)
                    .all(|(a, b)| (a - b).abs() <= 1e-14 * a.abs().max(b.abs()) + f64::MIN_POSITIVE)
        })
}

/// A design from another tool: check it fits what the study declares.
fn check_foreign(study: &Study, given: &[Vec<f64>], file: &Path) -> Result<(), Fail> {
    let names: Vec<String> = study
        .inputs
        .iter()
        .map(|i| study.registry.specs[i.param].key.to_string())
        .collect();
    let bad = |m: String| Fail::input(format!("--design {}: {m}", file.display()));
    match &study.design {
        DesignSpec::Saltelli {
            n, second_order, ..
        } => {
            let (group, n_groups) = match &study.groups {
                Some(g) => (g.of_input.clone(), g.len()),
                None => ((0..names.len()).collect(), names.len()),
            };
            grouser::sampling::foreign::check_saltelli_rows(
                given,
                &names,
                *n as usize,
                &group,
                n_groups,
                *second_order,
            )
            .map_err(bad)?;
        }
        DesignSpec::MonteCarlo { .. }
        | DesignSpec::LatinHypercube { .. }
        | DesignSpec::Sobol { .. }
            if study.correlation.is_none() => {}
        other => {
            return Err(bad(format!(
                "it is not grouser's design of this study, and a design from another tool is accepted for a saltelli design (SALib's row layout) or an independent random one (monte-carlo, latin-hypercube, sobol); this study's is {}{}",
                other.kind(),
                if study.correlation.is_some() {
                    " with correlated inputs"
                } else {
                    ""
                }
            )));
        }
    }
    for (inp, (col, name)) in study.inputs.iter().zip(given.iter().zip(&names)) {
        let (lo, hi) = inp.dist.support();
        if let Some(r) = col.iter().position(|v| *v < lo || *v > hi) {
            return Err(bad(format!(
                "row {r}: `{name}` = {} is outside the support [{lo}, {hi}] of its [vary] distribution ({}): the design does not sample this study's distributions",
                col[r],
                inp.dist.kind()
            )));
        }
    }
    Ok(())
}

pub(super) fn cmd_analyze(
    path: &Path,
    outputs: &Path,
    design_file: Option<PathBuf>,
    out: Option<PathBuf>,
) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let design = study
        .build_design()
        .map_err(|e| Fail::input(format!("{}: {e}", path.display())))?;
    let rows = design.len() as usize;
    let cols = (study.registry.len() + 8) as u64;
    check_memory(design.len(), cols, "the analyses").map_err(Fail::input)?;
    let kept: Vec<grouser::model::OutputSpec> =
        study.outputs.iter().map(|&k| model.outputs()[k]).collect();
    let mut ignore: Vec<String> = ["block", "status", "reason"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for p in study.registry.specs {
        ignore.push(p.key.to_string());
        ignore.push(p.column());
    }
    let got = output::global::read_external_outputs(
        outputs,
        rows,
        &OutputColumns {
            outputs: &kept,
            strict: study.model.is_external(),
            ignore: &ignore,
        },
    )
    .map_err(|e| Fail::input(format!("--outputs: {e}")))?;
    let mut md_extra = vec![
        (
            "grouser.analyzed_outputs".to_string(),
            outputs.display().to_string(),
        ),
        (
            "grouser.analyzed_outputs_sha256".to_string(),
            got.sha256.clone(),
        ),
    ];
    // Inputs are regenerated from the study (deterministic), unless the design comes from
    // another tool: then its rows are the inputs, once they are seen to fit the study.
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    let mut inputs: Vec<Vec<f64>> = study
        .inputs
        .iter()
        .map(|i| ch.params[i.param].clone())
        .collect();
    let mut foreign = false;
    if let Some(df) = &design_file {
        let read = output::global::read_design_file(df, &study)
            .map_err(|e| Fail::input(format!("--design: {e}")))?;
        let sha = match read {
            DesignFile::Grouser { sha256 } => sha256,
            DesignFile::Rows {
                inputs: given,
                sha256,
            } => {
                let n = given.first().map_or(0, |c| c.len());
                if n != rows && !matches!(study.design, DesignSpec::Saltelli { .. }) {
                    return Err(Fail::input(format!(
                        "--design {}: {n} rows, but the study's {} design has {rows}",
                        df.display(),
                        study.design.kind()
                    )));
                }
                if same_rows(&given, &inputs) {
                    eprintln!("note: {} holds this study's own design", df.display());
                } else {
                    check_foreign(&study, &given, df)?;
                    eprintln!(
                        "note: {} is not grouser's design of this study: its rows are analysed as a {} design (the layout was checked)",
                        df.display(),
                        study.design.kind()
                    );
                    inputs = given;
                    foreign = true;
                }
                sha256
            }
        };
        md_extra.push(("grouser.analyzed_design".into(), df.display().to_string()));
        md_extra.push(("grouser.analyzed_design_sha256".into(), sha));
        md_extra.push((
            "grouser.analyzed_design_source".into(),
            if foreign { "another tool" } else { "grouser" }.into(),
        ));
    }
    let cols = got.cols;
    let names = got.names;
    let valid: Vec<bool> = (0..rows)
        .map(|r| {
            (foreign || ch.status[r] == runner::STATUS_OK) && cols.iter().all(|c| c[r].is_finite())
        })
        .collect();
    let ev = grouser::runner::analyze::Evaluated {
        inputs,
        outputs: cols,
        valid,
    };
    let usable = ev.valid.iter().filter(|v| **v).count();
    if usable == 0 {
        return Err(Fail(
            exit::FAILED_SAMPLES,
            format!(
                "error: {}: no row has finite values in every output column (and a valid design row): nothing could be analysed",
                outputs.display()
            ),
        ));
    }
    let dir = out.unwrap_or_else(|| default_dir(&study, outputs));
    check_out(&dir, "the output folder")?;
    refuse_run_folder(&dir, &default_dir(&study, outputs))?;
    let res = grouser::runner::analyze::analyze(&study, None, &names, &ev, None);
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    let _lock = lock_folder(&dir)?;
    let mut md = output::study_metadata(&study, model.as_ref(), rows as u64);
    md.extend(md_extra);
    let files = output::global::write_global(&dir, &res, &md)?;
    let mut tabled: Vec<&str> = Vec::new();
    for n in &names {
        let t = output::summary::rankings(&res, n, n);
        if !t.is_empty() {
            println!("{t}");
            tabled.push(n);
        }
    }
    print!("{}", output::summary::verdicts(&res.verdicts, &tabled));
    println!(
        "analysed {} outputs of {rows} rows; wrote {} in {}",
        names.len(),
        files.join(", "),
        dir.display()
    );
    if files.is_empty() {
        eprintln!("error: no analysis produced a result: nothing was written");
        return Ok(exit::FAILED_SAMPLES);
    }
    Ok(exit::OK)
}
