//! The `[model]` section: which model a study runs (`ModelSpec`, `MODEL_NAMES`) and each
//! model's options.

use super::choice;
use super::diag::{Source, Table};
use crate::model::Model;
use crate::model::external::External;
use crate::model::paper::{GrouserCount, PaperModel, PaperOptions, Projection, ShearDisplacement};
use crate::model::rover::{RoverModel, RoverOptions};
use crate::model::testfns::{GFunction, Ishigami, Linear};
use crate::model::wong_reece::{Sidewall, WongReeceModel, WongReeceOptions};
use crate::params::wong::{SinkageInput, SlipInput, SoilForm};

/// The model a study runs, with its options.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSpec {
    Paper(PaperOptions),
    WongReece(WongReeceOptions),
    Rover(RoverOptions),
    Ishigami,
    GFunction,
    Linear,
    /// A model evaluated outside grouser, with the inputs and outputs the study names.
    External(External),
}

pub const MODEL_NAMES: &[&str] = &[
    "paper-2023",
    "wong-reece",
    "rover",
    "ishigami",
    "g-function",
    "linear",
    "external",
];

impl ModelSpec {
    pub fn build(&self) -> Box<dyn Model> {
        match self {
            ModelSpec::Paper(o) => Box::new(PaperModel::new(o.clone())),
            ModelSpec::WongReece(o) => Box::new(WongReeceModel::new(o.clone())),
            ModelSpec::Rover(o) => Box::new(RoverModel::new(o.clone())),
            ModelSpec::Ishigami => Box::new(Ishigami::default()),
            ModelSpec::GFunction => Box::new(GFunction::default()),
            ModelSpec::Linear => Box::new(Linear::default()),
            ModelSpec::External(e) => Box::new(e.clone()),
        }
    }

    /// Whether grouser cannot evaluate the model itself (`run`, `local`, `calibrate`).
    pub fn is_external(&self) -> bool {
        matches!(self, ModelSpec::External(_))
    }
}

/// Parse `[model]` (and `[inputs]`, for an external model, whose nominal input values go
/// to `nominal`); a missing section is reported and the default paper model returned.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    nominal: &mut Vec<(usize, f64)>,
) -> ModelSpec {
    let mut model = ModelSpec::Paper(PaperOptions::default());
    match top.table(src, "model") {
        Some(mut t) => {
            let mname = choice(src, &mut t, "name", MODEL_NAMES).map(|v| v.0);
            if mname.is_none() && t.table.get("name").is_none() {
                src.error(
                    t.span.clone(),
                    "model.name",
                    "missing `name`",
                    format!(
                        "add `name = \"paper-2023\"` (models: {})",
                        MODEL_NAMES.join(", ")
                    ),
                );
            }
            let paper_keys = [
                "preset",
                "projection",
                "shear_displacement",
                "grouser_cohesion",
                "grouser_count",
                "wheels",
                "weights",
                "time",
                "nodes",
                "grouser_angle",
            ];
            match mname.as_deref() {
                Some("paper-2023") | None => {
                    model = ModelSpec::Paper(paper_options(src, &mut t, PaperOptions::default()));
                    let mut known = vec!["name"];
                    known.extend(paper_keys);
                    t.finish(src, &known);
                }
                Some("wong-reece") => {
                    let o = wong_options(src, &mut t);
                    for k in paper_keys {
                        if let Some(v) = t.raw(k) {
                            src.error(
                                v.span(),
                                &format!("model.{k}"),
                                format!("`{k}` is an option of paper-2023, not of wong-reece"),
                                "remove it",
                            );
                        }
                    }
                    model = ModelSpec::WongReece(o);
                    t.finish(
                        src,
                        &[
                            "name",
                            "form",
                            "slip",
                            "sinkage",
                            "grouser_thrust",
                            "sidewall",
                            "nodes",
                            "max_entry_angle",
                        ],
                    );
                }
                Some("rover") => {
                    model = ModelSpec::Rover(super::rover::parse(src, &mut t));
                }
                Some("external") => {
                    let (e, values) = super::inputs::parse_external(src, top, &mut t);
                    *nominal = values;
                    for k in paper_keys {
                        if let Some(v) = t.raw(k) {
                            src.error(
                                v.span(),
                                &format!("model.{k}"),
                                format!("`{k}` is an option of paper-2023, not of external"),
                                "remove it",
                            );
                        }
                    }
                    model = ModelSpec::External(e);
                    t.finish(src, &["name", "description", "outputs"]);
                }
                Some(other) => {
                    model = match other {
                        "ishigami" => ModelSpec::Ishigami,
                        "g-function" => ModelSpec::GFunction,
                        _ => ModelSpec::Linear,
                    };
                    for k in paper_keys {
                        if let Some(v) = t.raw(k) {
                            src.error(
                                v.span(),
                                &format!("model.{k}"),
                                format!("`{k}` is an option of paper-2023, not of {other}"),
                                "remove it",
                            );
                        }
                    }
                    t.finish(src, &["name"]);
                }
            }
        }
        None => src.error(
            0..0,
            "model",
            "missing [model] section",
            "add [model] with name = \"paper-2023\"",
        ),
    }
    model
}

/// The options of `paper-2023` in a table (`[model]`, or a rover's `[model.wheel]`),
/// starting from `start` where the table says nothing.
pub(super) fn paper_options(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    start: PaperOptions,
) -> PaperOptions {
    let mut o = start;
    // A rover's `[model.wheel]`: the calibrated preset describes the paper's single wheel.
    let rover = t.key_path("preset").starts_with("model.wheel.");
    if let Some((p, span)) = choice(
        src,
        t,
        "preset",
        &["literal", "best-supported", "paper-calibrated"],
    ) {
        o = match p.as_str() {
            "literal" => PaperOptions::literal(),
            "best-supported" => PaperOptions::best_supported(),
            _ if rover => {
                src.error(
                    span,
                    &t.key_path("preset"),
                    "preset = \"paper-calibrated\" is the single wheel of the paper's tables: its three force weights were fitted at one wheel and absorb the paper's unstated wheel count, so they do not describe one wheel of a rover",
                    "use preset = \"best-supported\" (the default for a rover)",
                );
                PaperOptions::best_supported()
            }
            _ => crate::analysis::reproduction::paper_calibrated(),
        };
        if p == "paper-calibrated" && !rover {
            // The weights were fitted for exactly these choices at one wheel.
            for k in [
                "projection",
                "shear_displacement",
                "grouser_cohesion",
                "grouser_count",
                "wheels",
                "weights",
                "grouser_angle",
            ] {
                if let Some(v) = t.table.get(k) {
                    src.error(
                        v.span(),
                        &t.key_path(k),
                        format!("`{k}` cannot be changed under preset = \"paper-calibrated\": its three force weights were fitted to the paper's tables for the best-supported choices at one wheel (they absorb the unstated wheel count), and would not fit another model"),
                        "remove it, or use preset = \"best-supported\" and set the options (and weights) yourself",
                    );
                }
            }
        }
    }
    if let Some((v, _)) = choice(src, t, "projection", &["none", "sin-theta-max"]) {
        o.projection = if v == "none" {
            Projection::None
        } else {
            Projection::SinThetaMax
        };
    }
    if let Some((v, _)) = choice(src, t, "shear_displacement", &["printed", "slip-factor"]) {
        o.shear_displacement = if v == "printed" {
            ShearDisplacement::Printed
        } else {
            ShearDisplacement::SlipFactor
        };
    }
    if let Some((v, _)) = t.boolean(src, "grouser_cohesion") {
        o.grouser_cohesion = v;
    }
    if let Some((v, _)) = choice(src, t, "grouser_count", &["ceil", "fractional"]) {
        o.grouser_count = if v == "ceil" {
            GrouserCount::Ceil
        } else {
            GrouserCount::Fractional
        };
    }
    if let Some((v, span)) = t.unsigned(src, "wheels") {
        if v == 0 || v > 64 {
            src.error(
                span,
                "model.wheels",
                format!("wheels must be between 1 and 64, got {v}"),
                "give the number of identical wheels, e.g. 4",
            );
        } else {
            o.wheels = v as u32;
        }
    }
    if let Some((v, span)) = t.number(src, "time") {
        if v <= 0.0 {
            src.error(
                span,
                "model.time",
                format!("time must be > 0 s, got {v}"),
                "give the propagation time T in seconds, e.g. 1.0",
            );
        } else {
            o.time = v;
        }
    }
    if let Some(n) = nodes_option(src, t, crate::model::paper::DEFAULT_NODES, 2e-8) {
        o.nodes = n;
    }
    if let Some((v, _)) = t.number(src, "grouser_angle") {
        o.grouser_angle = v;
    }
    if let Some(mut w) = t.table(src, "weights") {
        for (k, slot) in [
            ("normal", &mut o.weights.normal),
            ("shear", &mut o.weights.shear),
            ("grouser", &mut o.weights.grouser),
        ] {
            if let Some((v, _)) = w.number(src, k) {
                *slot = v;
            }
        }
        w.finish(src, &["normal", "shear", "grouser"]);
    }
    o
}

/// The options of `wong-reece` in a table (`[model]`, or a rover's `[model.wheel]`).
pub(super) fn wong_options(src: &mut Source<'_>, t: &mut Table<'_, '_>) -> WongReeceOptions {
    let mut o = WongReeceOptions::default();
    if let Some((v, _)) = choice(src, t, "form", &["bekker", "reece", "reece-k"]) {
        o.form = SoilForm::from_tag(&v).unwrap_or(SoilForm::Reece);
    }
    if let Some((v, _)) = choice(src, t, "slip", &["ratio", "kinematic"]) {
        o.slip = if v == "ratio" {
            SlipInput::Ratio
        } else {
            SlipInput::Kinematic
        };
    }
    if let Some((v, _)) = choice(src, t, "sinkage", &["entry-angle", "load"]) {
        o.sinkage = if v == "load" {
            SinkageInput::Load
        } else {
            SinkageInput::EntryAngle
        };
    }
    if let Some((v, _)) = t.boolean(src, "grouser_thrust") {
        o.grouser_thrust = v;
    }
    if let Some((v, _)) = choice(src, t, "sidewall", &["off", "sin-beta", "ishigami"]) {
        o.sidewall = match v.as_str() {
            "off" => Sidewall::Off,
            "ishigami" => Sidewall::Ishigami,
            _ => Sidewall::SinBeta,
        };
    }
    if let Some(n) = nodes_option(src, t, crate::model::wong_reece::DEFAULT_NODES, 1e-9) {
        o.nodes = n;
    }
    if let Some((v, span)) = t.number(src, "max_entry_angle") {
        if !(v > 0.0 && v <= std::f64::consts::FRAC_PI_2) {
            src.error(
                span,
                "model.max_entry_angle",
                format!("max_entry_angle must be in (0, π/2], got {v}"),
                "give an angle in rad, e.g. 1.0",
            );
        } else {
            o.max_entry_angle = v;
        }
    }
    o
}

/// The `nodes` option of a wheel model (2 to 1000 Gauss-Legendre nodes per region).
fn nodes_option(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    default: usize,
    accuracy: f64,
) -> Option<usize> {
    let (v, span) = t.unsigned(src, "nodes")?;
    if (2..=1000).contains(&v) {
        Some(v as usize)
    } else {
        src.error(
            span,
            "model.nodes",
            format!("nodes must be between 2 and 1000, got {v}"),
            format!("the default {default} is within {accuracy:e} of a converged reference"),
        );
        None
    }
}
