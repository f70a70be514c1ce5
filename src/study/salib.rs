//! SALib interchange: a SALib ProblemSpec (the `problem` dict of SALib, saved as JSON:
//! `names`, `bounds`, `dists`, `groups`, `outputs`) imported as a study file, and a
//! study's problem exported as one.
//!
//! Distributions map one to one where SALib has them (`SALib.util._nonuniform_scale_samples`,
//! SALib 1.6): `unif [low, high]` = uniform, `logunif [low, high]` = log-uniform,
//! `triang [low, high, peak fraction]` = triangular (mode = low + fraction (high - low);
//! the two-value `[high, fraction]` form starts at 0), `norm [mean, sd]` = normal,
//! `truncnorm [low, high, mean, sd]` = truncated-normal, `lognorm [mu, sigma]` (ln space) =
//! lognormal, `weibull [shape, scale]` (a location of 0) = weibull. SALib has no beta,
//! discrete or empirical distribution and no units: values are exported in SI, and an
//! imported study says in a comment to give each input its SI unit.

use super::Study;
use crate::sampling::distributions::Distribution;
use serde_json::{Value, json};

/// Options of an imported study.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The study's name (default: the ProblemSpec file's stem).
    pub name: String,
    /// Saltelli base rows.
    pub n: u64,
    pub second_order: bool,
    pub seed: u64,
    /// Where the study says the ProblemSpec came from.
    pub source: String,
}

fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A float as TOML writes it (shortest repr that reads back exactly).
fn num(x: f64) -> String {
    toml::Value::Float(x).to_string()
}

fn bounds_of(v: &Value, name: &str) -> Result<Vec<f64>, String> {
    let a = v
        .as_array()
        .ok_or_else(|| format!("the bounds of `{name}` are not a list: give e.g. [0.0, 1.0]"))?;
    a.iter()
        .map(|x| {
            x.as_f64()
                .filter(|f| f.is_finite())
                .ok_or_else(|| format!("a bound of `{name}` is {x}: give finite numbers"))
        })
        .collect()
}

/// The `[vary]` entry for SALib's distribution `dist` with `bounds`.
fn vary_entry(name: &str, dist: &str, b: &[f64]) -> Result<String, String> {
    let want = |k: usize, form: &str| -> Result<(), String> {
        if b.len() == k {
            Ok(())
        } else {
            Err(format!(
                "`{name}` is {dist} with {} bound(s): SALib's {dist} takes {form}",
                b.len()
            ))
        }
    };
    Ok(match dist {
        "unif" => {
            want(2, "[low, high]")?;
            format!(
                "{{ dist = \"uniform\", low = {}, high = {} }}",
                num(b[0]),
                num(b[1])
            )
        }
        "logunif" => {
            want(2, "[low, high]")?;
            format!(
                "{{ dist = \"log-uniform\", low = {}, high = {} }}",
                num(b[0]),
                num(b[1])
            )
        }
        "triang" => {
            let (lo, hi, c) = match b.len() {
                3 => (b[0], b[1], b[2]),
                2 => (0.0, b[0], b[1]),
                _ => {
                    return want(3, "[low, high, peak as a fraction of the width]")
                        .map(|_| String::new());
                }
            };
            format!(
                "{{ dist = \"triangular\", low = {}, mode = {}, high = {} }}",
                num(lo),
                num(lo + c * (hi - lo)),
                num(hi)
            )
        }
        "norm" => {
            want(2, "[mean, sd]")?;
            format!(
                "{{ dist = \"normal\", mean = {}, sd = {} }}",
                num(b[0]),
                num(b[1])
            )
        }
        "truncnorm" => {
            want(4, "[low, high, mean, sd]")?;
            format!(
                "{{ dist = \"truncated-normal\", mean = {}, sd = {}, low = {}, high = {} }}",
                num(b[2]),
                num(b[3]),
                num(b[0]),
                num(b[1])
            )
        }
        "lognorm" => {
            want(2, "[mu, sigma] of ln X")?;
            format!(
                "{{ dist = \"lognormal\", mu = {}, sigma = {} }}",
                num(b[0]),
                num(b[1])
            )
        }
        "weibull" => {
            if !(b.len() == 2 || (b.len() == 3 && b[2] == 0.0)) {
                return Err(format!(
                    "`{name}` is weibull with bounds {b:?}: grouser's Weibull has no location, give [shape, scale] (or a location of 0)"
                ));
            }
            format!(
                "{{ dist = \"weibull\", shape = {}, scale = {} }}",
                num(b[0]),
                num(b[1])
            )
        }
        other => {
            return Err(format!(
                "`{name}` has the distribution `{other}`: SALib's distributions are unif, logunif, triang, norm, truncnorm, lognorm and weibull"
            ));
        }
    })
}

/// A study file (TOML text) for the SALib ProblemSpec `json`: an external model with the
/// problem's inputs and outputs, their distributions, groups, and a saltelli design with
/// Sobol' indices. `Err` says what in the ProblemSpec is wrong.
pub fn import_problem(json: &str, o: &ImportOptions) -> Result<String, String> {
    let p: Value =
        serde_json::from_str(json).map_err(|e| format!("not a JSON ProblemSpec: {e}"))?;
    let p = p
        .as_object()
        .ok_or("a ProblemSpec is a JSON object with `names` and `bounds`")?;
    for k in p.keys() {
        if !["num_vars", "names", "bounds", "dists", "groups", "outputs"].contains(&k.as_str()) {
            return Err(format!(
                "unknown key `{k}`: a ProblemSpec has num_vars, names, bounds, dists, groups, outputs (save the problem before sampling or analysing)"
            ));
        }
    }
    let strings = |k: &str| -> Result<Option<Vec<String>>, String> {
        match p.get(k) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::Array(a)) => a
                .iter()
                .map(|v| {
                    v.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| format!("`{k}` holds {v}: give a list of strings"))
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
            Some(v) => Err(format!("`{k}` is {v}: give a list of strings")),
        }
    };
    let names = strings("names")?.ok_or("missing `names`")?;
    if names.is_empty() {
        return Err("`names` is empty".into());
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(format!("`{n}` is named twice in `names`"));
        }
    }
    if let Some(nv) = p.get("num_vars")
        && nv.as_u64() != Some(names.len() as u64)
    {
        return Err(format!(
            "num_vars is {nv}, but `names` has {} entries",
            names.len()
        ));
    }
    let bounds = p
        .get("bounds")
        .and_then(Value::as_array)
        .ok_or("missing `bounds` (a list of [low, high] per input)")?;
    if bounds.len() != names.len() {
        return Err(format!(
            "`bounds` has {} entries for {} names",
            bounds.len(),
            names.len()
        ));
    }
    let dists = strings("dists")?.unwrap_or_else(|| vec!["unif".into(); names.len()]);
    if dists.len() != names.len() {
        return Err(format!(
            "`dists` has {} entries for {} names",
            dists.len(),
            names.len()
        ));
    }
    let groups = strings("groups")?;
    if let Some(g) = &groups
        && g.len() != names.len()
    {
        return Err(format!(
            "`groups` has {} entries for {} names",
            g.len(),
            names.len()
        ));
    }
    let outputs = strings("outputs")?.unwrap_or_else(|| vec!["Y".into()]);
    let mut t = String::new();
    t.push_str(&format!(
        "# Imported from the SALib ProblemSpec {} by `grouser salib import`.\n# SALib has no units: give each input and output its SI unit below.\n\n",
        o.source
    ));
    t.push_str(&format!(
        "[study]\nname = {}\nseed = {}\n\n",
        toml_str(&o.name),
        o.seed
    ));
    t.push_str("[model]\nname = \"external\"\noutputs = { ");
    t.push_str(
        &outputs
            .iter()
            .map(|k| format!("{} = \"1\"", toml_str(k)))
            .collect::<Vec<_>>()
            .join(", "),
    );
    t.push_str(" }\n\n[inputs]\n");
    for n in &names {
        t.push_str(&format!("{} = {{ unit = \"1\" }}\n", toml_str(n)));
    }
    t.push_str("\n[vary]\n");
    for ((n, b), d) in names.iter().zip(bounds).zip(&dists) {
        let b = bounds_of(b, n)?;
        t.push_str(&format!("{} = {}\n", toml_str(n), vary_entry(n, d, &b)?));
    }
    if let Some(g) = &groups {
        t.push_str("\n[groups]\n");
        let mut seen: Vec<&String> = Vec::new();
        for label in g {
            if seen.contains(&label) {
                continue;
            }
            seen.push(label);
            let members: Vec<String> = names
                .iter()
                .zip(g)
                .filter(|(_, l)| *l == label)
                .map(|(n, _)| toml_str(n))
                .collect();
            t.push_str(&format!("{} = [{}]\n", toml_str(label), members.join(", ")));
        }
    }
    t.push_str(&format!(
        "\n# SALib's Saltelli sampler writes this layout: `grouser analyze --design X.npy` reads its rows.\n[design]\nkind = \"saltelli\"\nn = {}\nsecond_order = {}\nreplicates = 1   # one sequence, as SALib samples it\n\n[analysis]\nsobol = {{}}\n",
        o.n, o.second_order
    ));
    Ok(t)
}

/// SALib's name and bounds of a distribution (`Err`: SALib has no such distribution).
fn salib_dist(d: &Distribution) -> Result<(&'static str, Vec<f64>), &'static str> {
    Ok(match d {
        Distribution::Uniform { low, high } => ("unif", vec![*low, *high]),
        Distribution::LogUniform { low, high } => ("logunif", vec![*low, *high]),
        Distribution::Triangular { low, mode, high } => {
            ("triang", vec![*low, *high, (mode - low) / (high - low)])
        }
        Distribution::Normal { mean, sd } => ("norm", vec![*mean, *sd]),
        Distribution::TruncatedNormal {
            mean,
            sd,
            low,
            high,
        } => ("truncnorm", vec![*low, *high, *mean, *sd]),
        Distribution::LogNormal { mu, sigma } => ("lognorm", vec![*mu, *sigma]),
        Distribution::Weibull { shape, scale } => ("weibull", vec![*shape, *scale]),
        Distribution::Beta { .. } => return Err("beta"),
        Distribution::DiscreteUniform { .. } => return Err("discrete-uniform"),
        Distribution::Empirical(_) => return Err("empirical"),
        Distribution::Constant { .. } => return Err("constant"),
    })
}

/// The SALib ProblemSpec of a study's varied inputs (in SI units), as pretty JSON.
pub fn export_problem(study: &Study) -> Result<String, String> {
    if study.correlation.is_some() {
        return Err("the study correlates inputs ([correlation]), which a SALib ProblemSpec cannot express: remove [correlation] to export".into());
    }
    let mut names = Vec::new();
    let mut bounds = Vec::new();
    let mut dists = Vec::new();
    for i in &study.inputs {
        let key = study.registry.specs[i.param].key;
        let (d, b) = salib_dist(&i.dist).map_err(|kind| {
            format!("`{key}` is {kind}, which SALib does not have: SALib's distributions are unif, logunif, triang, norm, truncnorm, lognorm and weibull")
        })?;
        names.push(key);
        bounds.push(b);
        dists.push(d);
    }
    let model = study.model.build();
    let outputs: Vec<&str> = study
        .outputs
        .iter()
        .map(|&k| model.outputs()[k].key)
        .collect();
    let mut p = json!({
        "num_vars": names.len(),
        "names": names,
        "bounds": bounds,
        "dists": dists,
        "outputs": outputs,
    });
    if let Some(g) = &study.groups {
        let labels: Vec<&str> = g.of_input.iter().map(|&k| g.names[k].as_str()).collect();
        p["groups"] = json!(labels);
    }
    serde_json::to_string_pretty(&p)
        .map(|s| s + "\n")
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn opts() -> ImportOptions {
        ImportOptions {
            name: "imported".into(),
            n: 64,
            second_order: true,
            seed: 3,
            source: "problem.json".into(),
        }
    }

    #[test]
    fn a_problem_spec_becomes_a_valid_study_and_back() {
        let json = r#"{
            "num_vars": 5,
            "names": ["x1", "x2", "x3", "k", "w"],
            "bounds": [[-3.14, 3.14], [1.0, 3.0, 0.25], [0.5, 0.1], [10.0, 1000.0], [1.5, 2.0]],
            "dists": ["unif", "triang", "norm", "logunif", "weibull"],
            "groups": ["a", "b", "a", "c", "c"],
            "outputs": ["Y", "Z"]
        }"#;
        let text = import_problem(json, &opts()).unwrap();
        let s = super::super::parse(Path::new("imported.toml"), &text)
            .unwrap_or_else(|d| panic!("{text}\n{:?}", d));
        assert_eq!(s.inputs.len(), 5);
        assert_eq!(
            s.inputs[1].dist,
            Distribution::Triangular {
                low: 1.0,
                mode: 1.5,
                high: 3.0
            }
        );
        let g = s.groups.as_ref().unwrap();
        assert_eq!(g.names, vec!["a", "b", "c"]);
        assert_eq!(g.of_input, vec![0, 1, 0, 2, 2]);
        let back: Value = serde_json::from_str(&export_problem(&s).unwrap()).unwrap();
        let orig: Value = serde_json::from_str(json).unwrap();
        for k in ["num_vars", "names", "dists", "groups", "outputs"] {
            assert_eq!(back[k], orig[k], "{k}");
        }
        assert_eq!(back["bounds"][0], orig["bounds"][0]);
        assert_eq!(back["bounds"][1], json!([1.0, 3.0, 0.25]));
    }

    #[test]
    fn bad_problem_specs_say_what_is_wrong() {
        let cases = [
            (
                r#"{"names": ["a"], "bounds": [[0, 1]], "dists": ["gamma"]}"#,
                "`a` has the distribution `gamma`",
            ),
            (
                r#"{"names": ["a", "b"], "bounds": [[0, 1]]}"#,
                "`bounds` has 1 entries for 2 names",
            ),
            (
                r#"{"num_vars": 3, "names": ["a"], "bounds": [[0, 1]]}"#,
                "num_vars is 3",
            ),
            (
                r#"{"names": ["a"], "bounds": [[0, 1, 2]], "dists": ["norm"]}"#,
                "`a` is norm with 3 bound(s)",
            ),
            (
                r#"{"names": ["a"], "bounds": [[0, 1]], "sample": []}"#,
                "unknown key `sample`",
            ),
            ("[1, 2]", "a ProblemSpec is a JSON object"),
            ("{", "not a JSON ProblemSpec"),
        ];
        for (json, want) in cases {
            let e = import_problem(json, &opts()).unwrap_err();
            assert!(e.contains(want), "{json}: {e}");
        }
    }
}
