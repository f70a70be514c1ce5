//! The `[model]` section of a `rover` study: the contact model and its soil form, the
//! wheel layout, how slip, angles, the vertical direction and the drive are handled, the
//! integrator, the traverse's length, its events (`[model.events]`) and the wheel model's
//! own options (`[model.wheel]`). docs/rover.md documents every key.

use super::choice;
use super::diag::{Source, Table};
use super::model::{paper_options, wong_options};
use crate::model::paper::{PaperOptions, Projection};
use crate::model::rover::integrate::{MAX_STEPS, Method};
use crate::model::rover::{
    ContactOptions, DEFAULT_CONTACT_NODES, DEFAULT_DT, DEFAULT_METHOD, RoverOptions, WHEEL_COUNTS,
};
use crate::model::wong_reece::WongReeceOptions;
use crate::params::rover::{AngleMode, ContactKind, DriveKind, SlipMode, Variant, Vertical};
use crate::params::wong::SoilForm;

const KEYS: &[&str] = &[
    "name",
    "contact",
    "form",
    "wheels",
    "slip",
    "angles",
    "vertical",
    "drive",
    "t_end",
    "integrator",
    "dt",
    "rtol",
    "atol",
    "h_max",
    "events",
    "wheel",
];

/// A positive, finite number option, with its diagnostic.
fn positive(
    src: &mut Source<'_>,
    t: &mut Table<'_, '_>,
    key: &str,
    what: &str,
    example: &str,
) -> Option<f64> {
    let (v, span) = t.number(src, key)?;
    if v > 0.0 {
        Some(v)
    } else {
        let path = t.key_path(key);
        src.error(
            span,
            &path,
            format!("{key} must be > 0, got {v}"),
            format!("give {what}, e.g. {key} = {example}"),
        );
        None
    }
}

/// Parse the options of a `rover` model from its `[model]` table.
pub(super) fn parse(src: &mut Source<'_>, t: &mut Table<'_, '_>) -> RoverOptions {
    let contact = match choice(src, t, "contact", &["wong-reece", "paper-2023"]) {
        Some((c, _)) if c == "paper-2023" => {
            if let Some(v) = t.raw("form") {
                src.error(
                    v.span(),
                    "model.form",
                    "`form` chooses the soil form of the wong-reece contact; the paper's contact is Reece-form",
                    "remove it, or set contact = \"wong-reece\"",
                );
            }
            ContactKind::Paper
        }
        _ => {
            let form = choice(src, t, "form", &["bekker", "reece", "reece-k"])
                .and_then(|(f, _)| SoilForm::from_tag(&f))
                .unwrap_or(SoilForm::Reece);
            ContactKind::WongReece(form)
        }
    };
    let slip = match choice(src, t, "slip", &["kinematic", "fixed"]) {
        Some((v, _)) if v == "fixed" => SlipMode::Fixed,
        _ => SlipMode::Kinematic,
    };
    let vertical = match choice(src, t, "vertical", &["dynamic", "frozen"]) {
        Some((v, _)) if v == "frozen" => Vertical::Frozen,
        _ => Vertical::Dynamic,
    };
    let angles = match choice(src, t, "angles", &["sinkage", "fixed"]) {
        Some((v, span)) if v == "fixed" => {
            if contact != ContactKind::Paper || vertical != Vertical::Frozen {
                src.error(
                    span,
                    "model.angles",
                    "fixed entry and exit angles need the paper's contact with the vertical motion frozen (fixed angles say nothing about the load a wheel carries)",
                    "set contact = \"paper-2023\" and vertical = \"frozen\", or angles = \"sinkage\"",
                );
            }
            AngleMode::Fixed
        }
        _ => AngleMode::Sinkage,
    };
    let drive = match choice(src, t, "drive", &["speed", "motor"]) {
        Some((v, _)) if v == "motor" => DriveKind::Motor,
        _ => DriveKind::Speed,
    };
    let variant = Variant {
        contact,
        slip,
        angles,
        vertical,
        drive,
    };
    let mut o = RoverOptions::new(variant);
    if let Some((w, span)) = t.unsigned(src, "wheels") {
        if !WHEEL_COUNTS.contains(&(w as usize)) {
            src.error(
                span,
                "model.wheels",
                format!("a rover has 1, 2, 4 or 6 wheels, not {w}"),
                "give wheels = 4 (two axles) or 6 (three axles)",
            );
        } else if w <= 2 && vertical == Vertical::Dynamic {
            src.error(
                span,
                "model.wheels",
                format!("a {w}-wheel chassis has no static pitch stability: its vertical motion must be frozen"),
                "set vertical = \"frozen\", or use 4 or 6 wheels",
            );
        } else {
            o.wheels = w as usize;
        }
    }
    if let Some(v) = positive(src, t, "t_end", "the traverse's length in s", "10.0") {
        o.t_end = v;
    }
    let adaptive =
        !matches!(choice(src, t, "integrator", &["rk4", "dopri5"]), Some((v, _)) if v == "rk4");
    if adaptive {
        if let Some(v) = t.raw("dt") {
            src.error(
                v.span(),
                "model.dt",
                "`dt` is the fixed step of rk4; dopri5 chooses its own steps",
                "remove it, or set rtol/atol/h_max",
            );
        }
        let Method::Dopri5 {
            mut rtol,
            mut atol,
            h_max: default_h_max,
            h_init,
        } = DEFAULT_METHOD
        else {
            unreachable!("the default method is adaptive")
        };
        if let Some((v, span)) = t.number(src, "rtol") {
            if v > 0.0 && v < 0.1 {
                rtol = v;
            } else {
                src.error(
                    span,
                    "model.rtol",
                    format!("rtol must be in (0, 0.1), got {v}"),
                    "use e.g. rtol = 1e-6",
                );
            }
        }
        if let Some(v) = positive(src, t, "atol", "an absolute tolerance", "1e-9") {
            atol = v;
        }
        let h_max =
            positive(src, t, "h_max", "the largest step in s", "0.1").unwrap_or(default_h_max);
        if o.t_end / h_max > MAX_STEPS as f64 {
            src.error(
                t.span.clone(),
                "model.t_end",
                format!(
                    "t_end / h_max = {:.3e}: a traverse may take at most {MAX_STEPS} steps",
                    o.t_end / h_max
                ),
                "shorten t_end or raise h_max",
            );
        }
        o.method = Method::Dopri5 {
            rtol,
            atol,
            h_max,
            h_init,
        };
    } else {
        for k in ["rtol", "atol", "h_max"] {
            if let Some(v) = t.raw(k) {
                src.error(
                    v.span(),
                    &format!("model.{k}"),
                    format!("`{k}` is a setting of the adaptive integrator"),
                    "set integrator = \"dopri5\", or remove it",
                );
            }
        }
        let dt = positive(src, t, "dt", "the fixed step in s", "0.005").unwrap_or(DEFAULT_DT);
        if o.t_end / dt > MAX_STEPS as f64 {
            src.error(
                t.span.clone(),
                "model.dt",
                format!(
                    "t_end / dt = {:.3e} steps, more than the {MAX_STEPS} a traverse may take",
                    o.t_end / dt
                ),
                "raise dt or shorten t_end",
            );
        }
        o.method = Method::Rk4 { dt };
    }
    if let Some(mut e) = t.table(src, "events") {
        let ev = &mut o.events;
        if let Some((v, span)) = e.number(src, "stuck_speed") {
            if v >= 0.0 {
                ev.stuck_speed = v;
            } else {
                src.error(
                    span,
                    "model.events.stuck_speed",
                    format!("stuck_speed must be >= 0 m/s, got {v}"),
                    "use e.g. 0.01",
                );
            }
        }
        if let Some((v, span)) = e.number(src, "stuck_slip") {
            if v > 0.0 && v <= 1.0 {
                ev.stuck_slip = v;
            } else {
                src.error(
                    span,
                    "model.events.stuck_slip",
                    format!("stuck_slip must be in (0, 1], got {v}"),
                    "use e.g. 0.9",
                );
            }
        }
        if let Some(v) = positive(src, &mut e, "stuck_time", "a time in s", "1.0") {
            ev.stuck_time = v;
        }
        for (key, slot) in [
            ("tip_roll", &mut ev.tip_roll),
            ("tip_pitch", &mut ev.tip_pitch),
        ] {
            if let Some((v, span)) = e.number(src, key) {
                if v > 0.0 && v <= std::f64::consts::PI {
                    *slot = v;
                } else {
                    src.error(
                        span,
                        &format!("model.events.{key}"),
                        format!("{key} must be in (0, π] rad, got {v}"),
                        "use e.g. 1.0 (57°)",
                    );
                }
            }
        }
        if let Some(v) = positive(src, &mut e, "target_distance", "a distance in m", "0.5") {
            ev.target_distance = v;
        }
        if let Some((v, _)) = e.boolean(src, "stop_at_target") {
            ev.stop_at_target = v;
        }
        e.finish(
            src,
            &[
                "stuck_speed",
                "stuck_slip",
                "stuck_time",
                "tip_roll",
                "tip_pitch",
                "target_distance",
                "stop_at_target",
            ],
        );
    }
    if let Some(mut w) = t.table(src, "wheel") {
        match contact {
            ContactKind::Paper => {
                for k in ["wheels", "time"] {
                    if let Some(v) = w.raw(k) {
                        src.error(
                            v.span(),
                            &format!("model.wheel.{k}"),
                            format!("`{k}` is set by the rover, not by its wheel model"),
                            if k == "wheels" {
                                "use wheels under [model]"
                            } else {
                                "use t_end under [model]"
                            },
                        );
                    }
                }
                let span = w.span.clone();
                let p = paper_options(src, &mut w, PaperOptions::best_supported());
                if slip == SlipMode::Kinematic && p.projection == Projection::None {
                    src.error(
                        span,
                        "model.wheel.projection",
                        "the literal reading (projection = \"none\") adds the whole normal force to the drawbar pull: a rover driven by it accelerates by itself and the traverse runs away",
                        "use preset = \"best-supported\" (the default for a rover) or projection = \"sin-theta-max\"; the literal reading suits slip = \"fixed\", as in the paper",
                    );
                }
                o.contact = ContactOptions::Paper(p);
                w.finish(
                    src,
                    &[
                        "preset",
                        "projection",
                        "shear_displacement",
                        "grouser_cohesion",
                        "grouser_count",
                        "weights",
                        "nodes",
                        "grouser_angle",
                        "wheels",
                        "time",
                    ],
                );
            }
            ContactKind::WongReece(form) => {
                for k in ["form", "slip", "sinkage", "max_entry_angle"] {
                    if let Some(v) = w.raw(k) {
                        src.error(
                            v.span(),
                            &format!("model.wheel.{k}"),
                            format!("`{k}` is set by the rover (the wheel's slip and sinkage come from its motion)"),
                            "remove it (the soil form is `form` under [model])",
                        );
                    }
                }
                let nodes_given = w.raw("nodes").is_some();
                let opts = wong_options(src, &mut w);
                let nodes = if nodes_given {
                    opts.nodes
                } else {
                    DEFAULT_CONTACT_NODES
                };
                o.contact = ContactOptions::WongReece(WongReeceOptions {
                    form,
                    nodes,
                    ..opts
                });
                w.finish(
                    src,
                    &[
                        "grouser_thrust",
                        "sidewall",
                        "nodes",
                        "form",
                        "slip",
                        "sinkage",
                        "max_entry_angle",
                    ],
                );
            }
        }
    }
    t.finish(src, KEYS);
    o
}

/// A rover set that declares its wheel count (`wheels = 4` under `[set]`) sets the model's
/// wheel count when `[model]` gives none; a different count under `[model]` is an error.
pub(super) fn reconcile_wheels(
    src: &mut Source<'_>,
    top: &Table<'_, '_>,
    model: &mut super::ModelSpec,
    declared: &[(u64, std::ops::Range<usize>, String)],
) {
    let super::ModelSpec::Rover(o) = model else {
        return;
    };
    let explicit = match top.table.get("model").map(|v| v.get_ref()) {
        Some(toml::de::DeValue::Table(t)) => t.get("wheels").is_some(),
        _ => false,
    };
    for (w, span, file) in declared {
        let w = *w as usize;
        if explicit && w != o.wheels {
            src.error(
                span.clone(),
                "base.sets",
                format!(
                    "`{file}` describes a {w}-wheel rover, but [model] sets wheels = {}",
                    o.wheels
                ),
                "remove `wheels` under [model] to use the set's layout, or load a set for that rover",
            );
        } else if !explicit {
            o.wheels = w;
        }
    }
}
