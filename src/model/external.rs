//! An external model: one that grouser does not evaluate. The study names its inputs
//! (with units and domains, `[inputs]`) and its outputs (`[model] outputs`); `grouser
//! sample` writes the design for it and `grouser analyze` reads what it computed.
//!
//! The names come from the study file, while registries and output lists are `'static`
//! (the built-in models' are constants): `External::new` interns the strings and leaks one
//! registry per study load (a few hundred bytes; studies are loaded once per process,
//! or a few thousand times by the fuzz test).

use super::{Invalid, Model, OutputSpec};
use crate::params::{Domain, Group, ParamSpec, Registry};
use std::collections::HashSet;
use std::sync::Mutex;

/// One input of an external model, as the study declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalInput {
    pub key: String,
    pub unit: String,
    pub domain: Domain,
    pub description: String,
}

/// One output of an external model, as the study declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalOutput {
    pub key: String,
    pub unit: String,
    pub description: String,
}

/// The external model of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct External {
    registry: Registry,
    outputs: &'static [OutputSpec],
    description: String,
}

fn intern(s: &str) -> &'static str {
    static SEEN: Mutex<Option<HashSet<&'static str>>> = Mutex::new(None);
    let mut g = SEEN.lock().unwrap_or_else(|e| e.into_inner());
    let set = g.get_or_insert_with(HashSet::new);
    if let Some(&k) = set.get(s) {
        return k;
    }
    let k: &'static str = Box::leak(s.to_string().into_boxed_str());
    set.insert(k);
    k
}

impl External {
    pub fn new(inputs: &[ExternalInput], outputs: &[ExternalOutput], description: &str) -> Self {
        let specs: Vec<ParamSpec> = inputs
            .iter()
            .map(|i| ParamSpec {
                key: intern(&i.key),
                symbol: intern(&i.key),
                name: intern(if i.description.is_empty() {
                    &i.key
                } else {
                    &i.description
                }),
                unit: intern(&i.unit),
                domain: i.domain,
                group: Group::External,
            })
            .collect();
        let outs: Vec<OutputSpec> = outputs
            .iter()
            .map(|o| OutputSpec {
                key: intern(&o.key),
                unit: intern(&o.unit),
                description: intern(&o.description),
            })
            .collect();
        External {
            registry: Registry {
                specs: Box::leak(specs.into_boxed_slice()),
            },
            outputs: Box::leak(outs.into_boxed_slice()),
            description: description.to_string(),
        }
    }
}

impl Model for External {
    fn name(&self) -> &'static str {
        "external"
    }
    fn registry(&self) -> Registry {
        self.registry
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        self.outputs
    }
    /// Never called by grouser's commands (`run`, `local` and `calibrate` refuse an
    /// external model first); a library caller gets a typed error, not a panic.
    fn evaluate(&self, _x: &[f64], _out: &mut [f64]) -> Result<(), Invalid> {
        Err(Invalid::Domain {
            key: "model",
            value: f64::NAN,
            requirement: "an external model is evaluated outside grouser (grouser sample, then grouser analyze)".into(),
        })
    }
    fn describe_options(&self) -> String {
        self.description.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_units_and_domains_come_from_the_study() {
        let m = External::new(
            &[ExternalInput {
                key: "width".into(),
                unit: "m".into(),
                domain: Domain::Positive,
                description: "wheel width".into(),
            }],
            &[ExternalOutput {
                key: "dp".into(),
                unit: "N".into(),
                description: String::new(),
            }],
            "my wheel code",
        );
        assert_eq!(m.registry().specs[0].column(), "width_m");
        assert_eq!(m.registry().specs[0].name, "wheel width");
        assert_eq!(m.outputs()[0].column(), "dp_N");
        assert!(m.evaluate(&[0.1], &mut [0.0]).is_err());
        // Interned: the same name is one allocation.
        assert!(std::ptr::eq(intern("width"), m.registry().specs[0].key));
    }
}
