//! The `[calibration]` section: fitting parameters to measured single-wheel data
//! (`CalibrationSpec`) and the trial selections it fits and validates on (`Selection`).

use super::diag::{self, Source, Table};
use super::model::ModelSpec;
use super::sets;
use crate::params::Registry;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Which measured trials a calibration (or a validation) uses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Selection {
    pub wheel: Option<String>,
    pub beta_deg: Option<f64>,
    pub vry_min_mm_s: Option<f64>,
    pub vry_max_mm_s: Option<f64>,
    /// Parameter values that replace the base values for these trials (from extra set
    /// files, e.g. another wheel's geometry).
    pub overrides: Vec<(usize, f64)>,
    /// How the selection is written, for reports.
    pub label: String,
}

/// The `[calibration]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSpec {
    pub data: PathBuf,
    pub select: Selection,
    pub sigma_dp: Option<f64>,
    pub sigma_z: Option<f64>,
    /// (parameter, low, high), SI; the start is the base value.
    pub fit: Vec<(usize, f64, f64)>,
    pub validate: Vec<Selection>,
    /// Leave each commanded rim speed (slip level) out in turn and predict it.
    pub hold_out_vry: bool,
    /// Gaussian priors `(parameter, mean, sd)` (SI) on fitted parameters: a fit regularised
    /// towards published values (`prior.a1 = [0.3, 0.1]`).
    pub priors: Vec<(usize, f64, f64)>,
    /// After the full fit, refit only the parameters the data determine (the others fixed
    /// at their start values): `refit = "identifiable"`.
    pub refit_identifiable: bool,
    /// The sinkage's zero is unknown (`free_offset = ["z"]`): fit z up to a constant offset.
    pub z_free_offset: bool,
}

/// Parse `[calibration]`, if present; it needs the wong-reece model.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    study_dir: &Path,
    hasher: &mut Sha256,
    model: &ModelSpec,
) -> Option<CalibrationSpec> {
    let mut calibration = None;
    if let Some(mut t) = top.table(src, "calibration") {
        calibration = parse_spec(src, &mut t, registry, study_dir, hasher);
        let model_name = match model {
            ModelSpec::WongReece(_) => "wong-reece",
            _ => "other",
        };
        if model_name != "wong-reece" {
            src.error(
                t.span.clone(),
                "calibration",
                "calibration against single-wheel data needs the wong-reece model",
                "set name = \"wong-reece\" under [model]",
            );
        }
        t.finish(
            src,
            &[
                "data",
                "select",
                "targets",
                "report",
                "fit",
                "validate",
                "hold_out",
                "prior",
                "refit",
                "free_offset",
            ],
        );
    }

    calibration
}

/// Parse one trial selection (`{ wheel = "grouser", beta_deg = 0.0, vry_min_mm_s = 10.0 }`).
fn parse_selection(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    registry: Registry,
    study_dir: &Path,
    hasher: &mut Sha256,
) -> Selection {
    let mut sel = Selection {
        wheel: t.string(src, "wheel").map(|v| v.0),
        beta_deg: t.number(src, "beta_deg").map(|v| v.0),
        vry_min_mm_s: t.number(src, "vry_min_mm_s").map(|v| v.0),
        vry_max_mm_s: t.number(src, "vry_max_mm_s").map(|v| v.0),
        overrides: Vec::new(),
        label: String::new(),
    };
    if let Some(files) = t.strings(src, "sets") {
        for (f, span) in files {
            let p = study_dir.join(&f);
            match super::read_text(&p, super::MAX_STUDY_BYTES) {
                Err(e) => src.error(
                    span,
                    &t.key_path("sets"),
                    format!("cannot read parameter set `{}`: {e}", p.display()),
                    "paths are relative to the study file's directory",
                ),
                Ok(text) => {
                    hasher.update(text.as_bytes());
                    match sets::parse_set(&p, &text, registry) {
                        Ok(set) => sel.overrides.extend(
                            set.values
                                .iter()
                                .filter_map(|v| registry.index(&v.key).map(|i| (i, v.value))),
                        ),
                        Err(d) => {
                            for x in d {
                                src.diags.push(x);
                            }
                        }
                    }
                }
            }
        }
    }
    t.finish(
        src,
        &["wheel", "beta_deg", "vry_min_mm_s", "vry_max_mm_s", "sets"],
    );
    let mut parts = Vec::new();
    if let Some(w) = &sel.wheel {
        parts.push(format!("wheel {w}"));
    }
    if let Some(b) = sel.beta_deg {
        parts.push(format!("β {b}°"));
    }
    if let Some(v) = sel.vry_min_mm_s {
        parts.push(format!("V_ry ≥ {v} mm/s"));
    }
    if let Some(v) = sel.vry_max_mm_s {
        parts.push(format!("V_ry ≤ {v} mm/s"));
    }
    sel.label = parts.join(", ");
    sel
}

fn parse_spec(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    registry: Registry,
    study_dir: &Path,
    hasher: &mut Sha256,
) -> Option<CalibrationSpec> {
    let data = match t.string(src, "data") {
        Some((d, span)) => {
            let p = study_dir.join(&d);
            match super::read_text(&p, super::MAX_DATA_BYTES) {
                Ok(text) => hasher.update(text.as_bytes()),
                Err(e) => src.error(
                    span,
                    "calibration.data",
                    format!("cannot read measurements `{}`: {e}", p.display()),
                    "paths are relative to the study file's directory",
                ),
            }
            p
        }
        None => {
            src.error(t.span.clone(), "calibration.data", "missing `data`", "name the measured single-wheel CSV, e.g. data = \"../data/measurements/pavlov-johnson-single-wheel.csv\"");
            PathBuf::new()
        }
    };
    let select = match t.table(src, "select") {
        Some(mut st) => parse_selection(src, &mut st, registry, study_dir, hasher),
        None => Selection::default(),
    };
    let (mut sigma_dp, mut sigma_z) = (None, None);
    if let Some(mut tt) = t.table(src, "targets") {
        for (key, slot) in [("DP", &mut sigma_dp), ("z", &mut sigma_z)] {
            if let Some((v, span)) = tt.number(src, key) {
                if v <= 0.0 {
                    src.error(
                        span,
                        &format!("calibration.targets.{key}"),
                        format!("the standard uncertainty must be > 0, got {v}"),
                        "give the measurement's standard uncertainty in SI units (N, m)",
                    );
                } else {
                    *slot = Some(v);
                }
            }
        }
        tt.finish(src, &["DP", "z"]);
    }
    if sigma_dp.is_none() && sigma_z.is_none() {
        src.error(
            t.span.clone(),
            "calibration.targets",
            "no calibration target",
            "give targets = { DP = 0.33 } (and/or z = 0.001)",
        );
    }
    let _ = t.strings(src, "report");
    let mut fit = Vec::new();
    if let Some(ft) = t.table(src, "fit") {
        for (key, kspan) in ft.keys() {
            let kp = format!("calibration.fit.{key}");
            let Some(pi) = registry.index(&key) else {
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!("{hint}fit parameters of the model"),
                );
                continue;
            };
            let mut ftab = Table::new("calibration.fit", ft.span.clone(), ft.table);
            match ftab.numbers(src, &key) {
                Some(v) if v.len() == 2 && v[0].0 < v[1].0 => fit.push((pi, v[0].0, v[1].0)),
                Some(_) => src.error(
                    kspan,
                    &kp,
                    "bounds must be [low, high] with low < high",
                    "write e.g. fit.phi = [0.44, 0.79]",
                ),
                None => {}
            }
        }
    }
    if fit.is_empty() {
        src.error(
            t.span.clone(),
            "calibration.fit",
            "no parameter to fit",
            "add e.g. fit.phi = [0.44, 0.79] (bounds in SI)",
        );
    }
    let mut validate = Vec::new();
    if let Some((arr, _)) = t.array(src, "validate") {
        for (i, v) in arr.iter().enumerate() {
            match v.get_ref() {
                toml::de::DeValue::Table(vt) => {
                    let mut vt = Table::new(&format!("calibration.validate[{i}]"), v.span(), vt);
                    validate.push(parse_selection(src, &mut vt, registry, study_dir, hasher));
                }
                other => src.error(
                    v.span(),
                    "calibration.validate",
                    format!("expected a table, found {}", diag::kind(other)),
                    "write validate = [{ wheel = \"smooth\", beta_deg = 0.0 }]",
                ),
            }
        }
    }
    let hold_out_vry = match t.string(src, "hold_out") {
        Some((h, _)) if h == "vry" => true,
        Some((h, span)) => {
            src.error(
                span,
                "calibration.hold_out",
                format!("`{h}` is not a valid choice"),
                "use \"vry\" (leave each slip level out in turn)",
            );
            false
        }
        None => false,
    };
    let mut priors = Vec::new();
    if let Some(pt) = t.table(src, "prior") {
        for (key, kspan) in pt.keys() {
            let kp = format!("calibration.prior.{key}");
            let Some(pi) = registry.index(&key) else {
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!("{hint}give priors on fitted parameters"),
                );
                continue;
            };
            if !fit.iter().any(|f| f.0 == pi) {
                src.error(
                    kspan.clone(),
                    &kp,
                    format!("`{key}` has a prior but is not fitted"),
                    format!("add fit.{key} = [low, high], or remove the prior"),
                );
            }
            let mut ptab = Table::new("calibration.prior", pt.span.clone(), pt.table);
            match ptab.numbers(src, &key) {
                Some(v) if v.len() == 2 && v[1].0 > 0.0 => priors.push((pi, v[0].0, v[1].0)),
                Some(_) => src.error(
                    kspan,
                    &kp,
                    "a prior is [mean, sd] with sd > 0 (SI units)",
                    "write e.g. prior.a1 = [0.3, 0.1] (a published value and its spread)",
                ),
                None => {}
            }
        }
    }
    let refit_identifiable = match t.string(src, "refit") {
        Some((r, _)) if r == "identifiable" => true,
        Some((r, span)) => {
            src.error(
                span,
                "calibration.refit",
                format!("`{r}` is not a valid choice"),
                "use \"identifiable\" (refit only the parameters the data determine)",
            );
            false
        }
        None => false,
    };
    let mut z_free_offset = false;
    if let Some(list) = t.strings(src, "free_offset") {
        for (k, span) in list {
            if k == "z" {
                z_free_offset = true;
            } else {
                src.error(span, "calibration.free_offset", format!("`{k}` cannot have a free offset"), "only the sinkage can: free_offset = [\"z\"] (its reference point is hand-set in the data)");
            }
        }
        if z_free_offset && sigma_z.is_none() {
            src.error(
                t.span.clone(),
                "calibration.free_offset",
                "a free sinkage offset needs the sinkage as a target",
                "add z = <sigma in m> to targets",
            );
        }
    }
    Some(CalibrationSpec {
        data,
        select,
        sigma_dp,
        sigma_z,
        fit,
        validate,
        hold_out_vry,
        priors,
        refit_identifiable,
        z_free_offset,
    })
}
