//! Parameter-set files in `data/` (rover and soil reference sets): reading them, with units
//! as published converted to SI by code, provenance kept per value, and every problem
//! reported with file:line:column.
//!
//! ```toml
//! [set]
//! name = "khm"
//! models = ["paper-2023", "rover"]   # or model = "paper-2023"
//! source = "Hopkins & Zhu 2023, Table I"
//!
//! [values]
//! w_w = { value = 0.00762, unit = "m", note = "..." }
//! phi = { value = 30, unit = "deg", sd = 1 }
//! ```
//!
//! A set that serves several models lists them under `models`; a value that belongs to
//! one of the listed models but not to the model being loaded (e.g. the rover's inertia
//! when the paper's single-wheel model reads the file) is skipped, not an error. Keys that
//! belong to none of them are errors, as always.

use super::diag::{Diagnostic, Source, Table};
use crate::params::Registry;
use crate::params::wong::{SoilForm, form_of_registry};
use std::path::Path;

/// A unit a file may use: its tag, the SI unit it converts to, and the factor.
struct Unit {
    tag: &'static str,
    si: &'static str,
    factor: f64,
}

const UNITS: &[Unit] = &[
    Unit {
        tag: "1",
        si: "1",
        factor: 1.0,
    },
    Unit {
        tag: "m",
        si: "m",
        factor: 1.0,
    },
    Unit {
        tag: "cm",
        si: "m",
        factor: 1e-2,
    },
    Unit {
        tag: "mm",
        si: "m",
        factor: 1e-3,
    },
    Unit {
        tag: "in",
        si: "m",
        factor: 0.0254,
    },
    Unit {
        tag: "kg",
        si: "kg",
        factor: 1.0,
    },
    Unit {
        tag: "g",
        si: "kg",
        factor: 1e-3,
    },
    Unit {
        tag: "lb",
        si: "kg",
        factor: 0.453_592_37,
    },
    Unit {
        tag: "rad",
        si: "rad",
        factor: 1.0,
    },
    Unit {
        tag: "deg",
        si: "rad",
        factor: std::f64::consts::PI / 180.0,
    },
    Unit {
        tag: "Pa",
        si: "Pa",
        factor: 1.0,
    },
    Unit {
        tag: "kPa",
        si: "Pa",
        factor: 1e3,
    },
    Unit {
        tag: "MPa",
        si: "Pa",
        factor: 1e6,
    },
    Unit {
        tag: "psi",
        si: "Pa",
        factor: 6_894.757_293_168,
    },
    Unit {
        tag: "m/s^2",
        si: "m/s^2",
        factor: 1.0,
    },
    Unit {
        tag: "kg/m^3",
        si: "kg/m^3",
        factor: 1.0,
    },
    Unit {
        tag: "g/cm^3",
        si: "kg/m^3",
        factor: 1e3,
    },
    Unit {
        tag: "s",
        si: "s",
        factor: 1.0,
    },
    Unit {
        tag: "N",
        si: "N",
        factor: 1.0,
    },
    Unit {
        tag: "m/s",
        si: "m/s",
        factor: 1.0,
    },
    Unit {
        tag: "rad/s",
        si: "rad/s",
        factor: 1.0,
    },
    // Added for the wong-reece presets and measurements.
    Unit {
        tag: "rpm",
        si: "rad/s",
        factor: std::f64::consts::PI / 30.0,
    },
    Unit {
        tag: "mm/s",
        si: "m/s",
        factor: 1e-3,
    },
    Unit {
        tag: "kN",
        si: "N",
        factor: 1e3,
    },
    Unit {
        tag: "lbf",
        si: "N",
        factor: 4.448_221_615_260_5,
    },
    Unit {
        tag: "lb/in^2",
        si: "Pa",
        factor: 6_894.757_293_168,
    },
    // Pressure-sinkage moduli. Bekker's k_c and k_phi carry n in their units; a factor of
    // 1e3 converts kN to N whatever n is. Inch-pound Bekker moduli would need n to convert
    // and are not accepted.
    Unit {
        tag: "N/m^(n+1)",
        si: "N/m^(n+1)",
        factor: 1.0,
    },
    Unit {
        tag: "kN/m^(n+1)",
        si: "N/m^(n+1)",
        factor: 1e3,
    },
    Unit {
        tag: "N/m^(n+2)",
        si: "N/m^(n+2)",
        factor: 1.0,
    },
    Unit {
        tag: "kN/m^(n+2)",
        si: "N/m^(n+2)",
        factor: 1e3,
    },
    Unit {
        tag: "Pa/m",
        si: "Pa/m",
        factor: 1.0,
    },
    Unit {
        tag: "kPa/m",
        si: "Pa/m",
        factor: 1e3,
    },
    Unit {
        tag: "N/m^3",
        si: "Pa/m",
        factor: 1.0,
    },
    Unit {
        tag: "kg·m^2",
        si: "kg·m^2",
        factor: 1.0,
    },
    Unit {
        tag: "g·cm^2",
        si: "kg·m^2",
        factor: 1e-7,
    },
    Unit {
        tag: "N·m",
        si: "N·m",
        factor: 1.0,
    },
    Unit {
        tag: "N·mm",
        si: "N·m",
        factor: 1e-3,
    },
    Unit {
        tag: "kN/m^3",
        si: "Pa/m",
        factor: 1e3,
    },
    Unit {
        tag: "lb/in^3",
        si: "Pa/m",
        factor: 4.448_221_615_260_5 / (0.0254 * 0.0254 * 0.0254),
    },
];

/// Convert `value` given in unit `tag` to the SI unit `si`. Err lists the accepted tags.
pub fn to_si(value: f64, tag: &str, si: &str) -> Result<f64, String> {
    match UNITS.iter().find(|u| u.tag == tag && u.si == si) {
        Some(u) => Ok(value * u.factor),
        None => Err(UNITS
            .iter()
            .filter(|u| u.si == si)
            .map(|u| u.tag)
            .collect::<Vec<_>>()
            .join(", ")),
    }
}

/// One value read from a set file, converted to SI.
#[derive(Debug, Clone, PartialEq)]
pub struct SetValue {
    pub key: String,
    pub value: f64,
    pub sd: Option<f64>,
    /// `file:line` and set name, for reports.
    pub provenance: String,
    /// Byte span of the key, for diagnostics about the value later.
    pub line: usize,
}

/// A parsed set file.
#[derive(Debug, Clone, PartialEq)]
pub struct SetFile {
    pub name: String,
    /// The models the set serves (`model = ...` or `models = [...]`), comma-separated.
    pub model: String,
    /// A rover set's wheel count (`wheels = 4` under `[set]`), if it declares one.
    pub wheels: Option<u64>,
    pub source: String,
    pub values: Vec<SetValue>,
    /// The pressure-sinkage form the set is written in (`form = "bekker"`, `"reece"` or
    /// `"reece-k"` under `[set]`), if it declares one.
    pub form: Option<SoilForm>,
}

/// The single soil form of several parameter sets, or an error naming two sets that mix
/// forms (sets without a `form` tag are compatible with any).
pub fn combined_form(sets: &[SetFile]) -> Result<Option<SoilForm>, String> {
    let mut found: Option<(SoilForm, &str)> = None;
    for s in sets {
        if let Some(f) = s.form {
            match found {
                Some((g, other)) if g != f => {
                    return Err(format!(
                        "parameter sets mix soil forms: `{other}` is {} form, `{}` is {} form: use sets of one form (the model's `form` option)",
                        g.tag(),
                        s.name,
                        f.tag()
                    ));
                }
                None => found = Some((f, &s.name)),
                _ => {}
            }
        }
    }
    Ok(found.map(|f| f.0))
}

/// The models a set file may name.
const SET_MODELS: &[&str] = &["paper-2023", "wong-reece", "rover"];

/// Every parameter key a model can have (over all its option combinations).
fn model_keys(model: &str) -> Option<Vec<&'static str>> {
    use crate::params::wong::{SinkageInput, SlipInput, registry};
    match model {
        "paper-2023" => Some(crate::params::paper::REGISTRY.keys().collect()),
        "wong-reece" => {
            let mut keys = Vec::new();
            for f in SoilForm::ALL {
                for s in [SlipInput::Ratio, SlipInput::Kinematic] {
                    for k in [SinkageInput::EntryAngle, SinkageInput::Load] {
                        keys.extend(registry(f, s, k).keys());
                    }
                }
            }
            Some(keys)
        }
        "rover" => Some(crate::params::rover::all_keys()),
        _ => None,
    }
}

/// Read a set file's text for `registry`. Unknown parameters and units that do not fit
/// are diagnostics; completeness is checked when the sets of a study are combined.
pub fn parse_set(path: &Path, text: &str, registry: Registry) -> Result<SetFile, Vec<Diagnostic>> {
    let mut src = Source::new(path, text);
    let Some(root) = src.parse() else {
        return Err(src.diags);
    };
    let mut top = Table::new("", root.span(), root.get_ref());
    let mut name = String::new();
    let mut model = String::new();
    let mut source = String::new();
    let mut form: Option<(SoilForm, std::ops::Range<usize>)> = None;
    let mut wheels = None;
    // Keys of the other models a multi-model set serves: skipped, not unknown.
    let mut foreign: Vec<&'static str> = Vec::new();
    let model_form = form_of_registry(registry);
    if let Some(mut set) = top.table(&mut src, "set") {
        name = set
            .string(&mut src, "name")
            .map(|v| v.0)
            .unwrap_or_default();
        source = set
            .string(&mut src, "source")
            .map(|v| v.0)
            .unwrap_or_default();
        let _ = set.string(&mut src, "description");
        let _ = set.string(&mut src, "kind");
        if let Some((f, span)) = set.string(&mut src, "form") {
            match SoilForm::from_tag(&f) {
                Some(f) => form = Some((f, span)),
                None => src.error(
                    span,
                    "set.form",
                    format!("unknown soil form `{f}`"),
                    "use \"bekker\" (p = (k_c/b + k_phi)·z^n), \"reece\" (p = (c·K_c + ρ·g·b·K_phi)·(z/b)^n) or \"reece-k\" (p = (k1 + k2·b)·(z/b)^n)",
                ),
            }
        }
        let mut listed: Vec<(String, std::ops::Range<usize>)> = Vec::new();
        if let Some((m, span)) = set.string(&mut src, "model") {
            listed.push((m, span));
        }
        if let Some(ms) = set.strings(&mut src, "models") {
            listed.extend(ms);
        }
        for (m, span) in &listed {
            match model_keys(m) {
                Some(keys) => foreign.extend(keys),
                None => src.error(
                    span.clone(),
                    "set.model",
                    format!("unknown model `{m}`"),
                    format!("use one of: {}", SET_MODELS.join(", ")),
                ),
            }
        }
        model = listed
            .iter()
            .map(|m| m.0.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        if let Some((w, span)) = set.unsigned(&mut src, "wheels") {
            if crate::model::rover::WHEEL_COUNTS.contains(&(w as usize)) {
                wheels = Some(w);
            } else {
                src.error(
                    span,
                    "set.wheels",
                    format!("a rover has 1, 2, 4 or 6 wheels, not {w}"),
                    "give the rover's wheel count",
                );
            }
        }
        set.finish(
            &mut src,
            &[
                "name",
                "source",
                "description",
                "kind",
                "model",
                "models",
                "form",
                "wheels",
            ],
        );
        if let (Some((f, span)), Some(mf)) = (&form, model_form)
            && *f != mf
        {
            src.error(
                    span.clone(),
                    "set.form",
                    format!("this set is written in the {} form but the model uses the {} form: mixing forms is an error", f.tag(), mf.tag()),
                    format!("load {} sets, or set the model's form option to \"{}\"", mf.tag(), f.tag()),
                );
        }
    } else {
        src.error(
            0..0,
            "set",
            "missing [set] section",
            "add [set] with name, model and source",
        );
    }
    let mut values = Vec::new();
    if let Some(mut vals) = top.table(&mut src, "values") {
        for (key, kspan) in vals.keys() {
            let path_key = vals.key_path(&key);
            if let Some(kf) = SoilForm::of_key(&key) {
                let tag = form.as_ref().map(|f| f.0);
                let conflict = match (tag, model_form) {
                    (Some(t), _) if t != kf => Some((t, "this set is")),
                    (_, Some(m)) if m != kf => Some((m, "the model uses the")),
                    _ => None,
                };
                if let Some((df, whose)) = conflict {
                    src.error(
                        kspan,
                        &path_key,
                        format!("`{key}` is a {}-form modulus, but {whose} {} form: mixing forms is an error", kf.tag(), df.tag()),
                        format!("give the {} moduli {} instead", df.tag(), df.modulus_keys().join(" and ")),
                    );
                    vals.mark_used(&key);
                    continue;
                }
            }
            if registry.get(&key).is_none() && foreign.contains(&key.as_str()) {
                vals.mark_used(&key);
                continue;
            }
            let Some(spec) = registry.get(&key) else {
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &path_key,
                    format!("unknown parameter `{key}`"),
                    format!(
                        "{hint}the model's parameters are {}",
                        registry.keys().collect::<Vec<_>>().join(", ")
                    ),
                );
                vals.mark_used(&key);
                continue;
            };
            let Some(mut entry) = vals.table(&mut src, &key) else {
                continue;
            };
            let v = entry.number(&mut src, "value");
            let unit = entry.string(&mut src, "unit");
            let sd = entry.number(&mut src, "sd");
            let _ = entry.string(&mut src, "note");
            entry.finish(&mut src, &["value", "unit", "sd", "note"]);
            let Some((v, vspan)) = v else {
                src.error(
                    kspan,
                    &path_key,
                    "missing `value`",
                    "write { value = ..., unit = \"...\" }",
                );
                continue;
            };
            let Some((unit, uspan)) = unit else {
                src.error(
                    kspan,
                    &path_key,
                    "missing `unit`",
                    format!(
                        "state the unit the value is given in (SI: \"{}\")",
                        spec.unit
                    ),
                );
                continue;
            };
            let si = match to_si(v, &unit, spec.unit) {
                Ok(x) => x,
                Err(accepted) => {
                    src.error(
                        uspan,
                        &format!("{path_key}.unit"),
                        format!(
                            "unit `{unit}` does not fit {} (SI unit {})",
                            spec.symbol, spec.unit
                        ),
                        format!("use one of: {accepted}"),
                    );
                    continue;
                }
            };
            let sd_si = match sd {
                Some((s, sspan)) if s <= 0.0 => {
                    src.error(
                        sspan,
                        &format!("{path_key}.sd"),
                        format!("sd must be > 0, got {s}"),
                        "give a positive standard uncertainty, or remove `sd`",
                    );
                    None
                }
                Some((s, _)) => to_si(s, &unit, spec.unit).ok(),
                None => None,
            };
            if !spec.domain.contains(si) {
                src.error(
                    vspan,
                    &format!("{path_key}.value"),
                    format!(
                        "{} = {si} {} is outside its domain ({})",
                        spec.symbol, spec.unit, spec.domain
                    ),
                    format!("give a value {}", spec.domain),
                );
                continue;
            }
            let (line, _) = src.line_col(kspan.start);
            values.push(SetValue {
                key,
                value: si,
                sd: sd_si,
                provenance: format!("{}:{line} ({name})", path.display()),
                line,
            });
        }
        vals.finish(&mut src, &[]);
    } else {
        src.error(
            0..0,
            "values",
            "missing [values] section",
            "add [values] with one entry per parameter",
        );
    }
    top.finish(&mut src, &["set", "values"]);
    src.diags.sort_by_key(|d| (d.line, d.column));
    if src.diags.is_empty() {
        Ok(SetFile {
            name,
            model,
            wheels,
            source,
            values,
            form: form.map(|f| f.0),
        })
    } else {
        Err(src.diags)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::paper::REGISTRY;

    #[test]
    fn converts_units_and_reports_wrong_ones() {
        assert_eq!(
            to_si(30.0, "deg", "rad").unwrap(),
            30.0 * std::f64::consts::PI / 180.0
        );
        assert_eq!(to_si(0.2, "kPa", "Pa").unwrap(), 200.0);
        assert!(to_si(1.0, "kPa", "m").unwrap_err().contains("mm"));
        let text = "[set]\nname = \"x\"\nmodel = \"paper-2023\"\n[values]\nw_w = { value = 7.62, unit = \"kPa\" }\nthta_en = { value = 1, unit = \"rad\" }\n";
        let e = parse_set(Path::new("x.toml"), text, REGISTRY).unwrap_err();
        assert_eq!(e.len(), 2, "{e:?}");
        assert_eq!((e[0].line, e[0].key.as_str()), (5, "values.w_w.unit"));
        assert!(e[0].help.contains("mm"));
        assert_eq!(e[1].line, 6);
        assert!(e[1].help.contains("did you mean `theta_en`"));
    }

    #[test]
    fn wong_soil_forms_are_recorded_and_not_mixed() {
        use crate::params::wong::{SinkageInput, SlipInput, SoilForm, registry};
        let bekker = registry(SoilForm::Bekker, SlipInput::Ratio, SinkageInput::Load);
        let reece = registry(SoilForm::Reece, SlipInput::Ratio, SinkageInput::Load);
        let text = "[set]\nname = \"b\"\nmodel = \"wong-reece\"\nform = \"bekker\"\n[values]\nk_c = { value = 0.99, unit = \"kN/m^(n+1)\" }\nk_phi = { value = 1528.43, unit = \"kN/m^(n+2)\" }\n";
        let set = parse_set(Path::new("b.toml"), text, bekker).unwrap();
        assert_eq!(set.form, Some(SoilForm::Bekker));
        assert_eq!(set.values[0].value, 990.0);
        // The same set for a Reece-form model: the tag and both moduli are errors.
        let e = parse_set(Path::new("b.toml"), text, reece).unwrap_err();
        assert!(e[0].message.contains("mixing forms"), "{e:?}");
        assert!(
            e.iter()
                .any(|d| d.key == "values.k_phi" && d.help.contains("K_c and K_phi")),
            "{e:?}"
        );
        // A Reece modulus inside a Bekker-tagged set.
        let mixed = text
            .replace("k_phi = ", "K_phi = ")
            .replace("kN/m^(n+2)", "1");
        let e = parse_set(Path::new("m.toml"), &mixed, bekker).unwrap_err();
        assert!(
            e.iter()
                .any(|d| d.key == "values.K_phi" && d.message.contains("mixing forms")),
            "{e:?}"
        );
        // Unknown tag, wrong unit for a Bekker modulus.
        let bad = text
            .replace("form = \"bekker\"", "form = \"bekkr\"")
            .replace("kN/m^(n+1)", "kPa");
        let e = parse_set(Path::new("x.toml"), &bad, bekker).unwrap_err();
        assert!(e.iter().any(|d| d.key == "set.form"), "{e:?}");
        assert!(
            e.iter()
                .any(|d| d.key == "values.k_c.unit" && d.help.contains("kN/m^(n+1)")),
            "{e:?}"
        );
        // Two sets of different forms.
        let mut other = set.clone();
        other.name = "r".into();
        other.form = Some(SoilForm::Reece);
        assert!(
            combined_form(&[set.clone(), other])
                .unwrap_err()
                .contains("mix soil forms")
        );
        assert_eq!(combined_form(&[set]).unwrap(), Some(SoilForm::Bekker));
    }
}
