//! The parameter registry: every model parameter's key, symbol, name, SI unit, physical
//! domain and group, and `ParamSet`, a complete assignment of values to a model's
//! parameters (loaded from `data/` by `study::sets`).
//!
//! The registry is pure data; it does no I/O. Units are SI everywhere in code; a value
//! published in another unit is converted when its file is read (see `study::sets`).

use std::fmt;

/// A `ParamSpec` literal: key, symbol, name, SI unit, domain, group (shared by the model
/// registries below).
macro_rules! p {
    ($key:literal, $sym:literal, $name:literal, $unit:literal, $dom:expr, $grp:ident) => {
        $crate::params::ParamSpec {
            key: $key,
            symbol: $sym,
            name: $name,
            unit: $unit,
            domain: $dom,
            group: $crate::params::Group::$grp,
        }
    };
}

pub mod paper;
pub mod rover;
pub mod wong;

/// The physical domain in which a model is defined for one parameter, on its own.
///
/// Constraints between parameters (e.g. θ_ex < θ_max < θ_en) are checked by the model,
/// which knows how they combine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    /// Any finite value.
    Real,
    /// x > 0.
    Positive,
    /// x ≥ 0.
    NonNegative,
    /// lo < x < hi.
    Open(f64, f64),
    /// lo ≤ x < hi.
    ClosedOpen(f64, f64),
    /// lo < x ≤ hi.
    OpenClosed(f64, f64),
    /// lo ≤ x ≤ hi.
    Closed(f64, f64),
    /// An integer x ≥ lo.
    IntegerAtLeast(i64),
}

impl Domain {
    /// Whether `x` lies in the domain (non-finite values never do).
    pub fn contains(&self, x: f64) -> bool {
        if !x.is_finite() {
            return false;
        }
        match *self {
            Domain::Real => true,
            Domain::Positive => x > 0.0,
            Domain::NonNegative => x >= 0.0,
            Domain::Open(lo, hi) => lo < x && x < hi,
            Domain::ClosedOpen(lo, hi) => lo <= x && x < hi,
            Domain::OpenClosed(lo, hi) => lo < x && x <= hi,
            Domain::Closed(lo, hi) => lo <= x && x <= hi,
            Domain::IntegerAtLeast(lo) => x.fract() == 0.0 && x >= lo as f64,
        }
    }

    /// Like `contains`, but an integer domain is relaxed to the reals (x ≥ lo): models are
    /// defined there too (finite differences step n_g by 1e-6; fractional grouser contact
    /// makes non-integer n_g meaningful). Data files and distributions use `contains`.
    pub fn contains_relaxed(&self, x: f64) -> bool {
        match *self {
            Domain::IntegerAtLeast(lo) => x.is_finite() && x >= lo as f64,
            _ => self.contains(x),
        }
    }

    /// The closure of the domain as an interval `(lo, hi)`, for checking distribution bounds.
    pub fn interval(&self) -> (f64, f64) {
        match *self {
            Domain::Real => (f64::NEG_INFINITY, f64::INFINITY),
            Domain::Positive | Domain::NonNegative => (0.0, f64::INFINITY),
            Domain::Open(lo, hi)
            | Domain::ClosedOpen(lo, hi)
            | Domain::OpenClosed(lo, hi)
            | Domain::Closed(lo, hi) => (lo, hi),
            Domain::IntegerAtLeast(lo) => (lo as f64, f64::INFINITY),
        }
    }

    /// Whether the lower end of the interval is excluded from the domain.
    pub fn lower_open(&self) -> bool {
        matches!(
            self,
            Domain::Positive | Domain::Open(..) | Domain::OpenClosed(..)
        )
    }

    /// Whether the upper end of the interval is excluded from the domain.
    pub fn upper_open(&self) -> bool {
        !matches!(self, Domain::OpenClosed(..) | Domain::Closed(..))
    }

    /// Whether only integers are allowed.
    pub fn is_integer(&self) -> bool {
        matches!(self, Domain::IntegerAtLeast(_))
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Domain::Real => write!(f, "any finite value"),
            Domain::Positive => write!(f, "> 0"),
            Domain::NonNegative => write!(f, ">= 0"),
            Domain::Open(lo, hi) => write!(f, "in ({lo}, {hi})"),
            Domain::ClosedOpen(lo, hi) => write!(f, "in [{lo}, {hi})"),
            Domain::OpenClosed(lo, hi) => write!(f, "in ({lo}, {hi}]"),
            Domain::Closed(lo, hi) => write!(f, "in [{lo}, {hi}]"),
            Domain::IntegerAtLeast(lo) => write!(f, "an integer >= {lo}"),
        }
    }
}

/// Which table of the paper (or which family) a parameter belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Rover design parameters (the paper's Table I).
    Rover,
    /// Environment and operating parameters (the paper's Table II).
    Environment,
    /// Inputs of an analytic test function.
    Test,
    /// Operating conditions of a traverse: drive commands and the initial state.
    Operation,
    /// Inputs of an external model, named by the study (`[inputs]`).
    External,
}

/// One parameter of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Stable machine key, used in study files, data files and column names (`theta_en`).
    pub key: &'static str,
    /// Symbol as printed in the paper (`θ_en`).
    pub symbol: &'static str,
    /// Human-readable name.
    pub name: &'static str,
    /// SI unit, `"1"` when dimensionless.
    pub unit: &'static str,
    /// The domain in which the model is defined.
    pub domain: Domain,
    /// Rover, environment or test input.
    pub group: Group,
}

impl ParamSpec {
    /// Column name carrying the unit, e.g. `w_w_m`, `rho_kg_m3`, `a1` (dimensionless).
    pub fn column(&self) -> String {
        column_name(self.key, self.unit)
    }
}

/// `key` plus a unit suffix (`/` and `^` dropped), or `key` alone for dimensionless values.
pub fn column_name(key: &str, unit: &str) -> String {
    if unit == "1" {
        return key.to_string();
    }
    let slug: String = unit
        .chars()
        .map(|c| match c {
            '/' | '·' | ' ' => '_',
            c => c,
        })
        .filter(|c| *c != '^')
        .collect();
    format!("{key}_{slug}")
}

/// A parameter registry: the ordered list of a model's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registry {
    pub specs: &'static [ParamSpec],
}

impl Registry {
    /// Position of `key` in the registry.
    pub fn index(&self, key: &str) -> Option<usize> {
        self.specs.iter().position(|p| p.key == key)
    }

    /// The spec for `key`.
    pub fn get(&self, key: &str) -> Option<&'static ParamSpec> {
        self.specs.iter().find(|p| p.key == key)
    }

    pub fn len(&self) -> usize {
        self.specs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Keys in order.
    pub fn keys(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.specs.iter().map(|p| p.key)
    }

    /// `did you mean `key`? ` for a close match of a misspelt key, or an empty string.
    pub fn did_you_mean(&self, key: &str) -> String {
        self.suggest(key)
            .map(|s| format!("did you mean `{s}`? "))
            .unwrap_or_default()
    }

    /// A close match for a misspelt key, for "did you mean" hints.
    pub fn suggest(&self, key: &str) -> Option<&'static str> {
        let lower = key.to_lowercase();
        self.specs
            .iter()
            .map(|p| (p.key, edit_distance(&lower, &p.key.to_lowercase())))
            .filter(|(_, d)| *d <= 2)
            .min_by_key(|(_, d)| *d)
            .map(|(k, _)| k)
    }
}

/// Levenshtein distance, for suggestions in error messages.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// A complete set of parameter values for one registry, in registry order, with optional
/// standard uncertainties (used by the local analysis for |∂f/∂x|·σ_x).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    pub registry: Registry,
    pub values: Vec<f64>,
    /// Standard uncertainty of each parameter, where the data file gives one.
    pub uncertainty: Vec<Option<f64>>,
    /// Where each value came from (file and set name), for reports.
    pub provenance: Vec<String>,
}

/// Why a set of values cannot be assembled into a `ParamSet`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetError {
    #[error(
        "parameter `{key}` is missing: add `{key} = <value>` (unit {unit}) to one of the set files"
    )]
    Missing {
        key: &'static str,
        unit: &'static str,
    },
    #[error("unknown parameter `{key}`{hint}: the model's parameters are {known}")]
    Unknown {
        key: String,
        hint: String,
        known: String,
    },
    #[error("parameter `{key}` is given twice ({first} and {second}): keep one")]
    Duplicate {
        key: String,
        first: String,
        second: String,
    },
    #[error("parameter `{key}` = {value} is outside its domain ({domain}): give a value {domain}")]
    OutOfDomain {
        key: &'static str,
        value: f64,
        domain: Domain,
    },
}

impl ParamSet {
    /// Assemble a set from `(key, value, uncertainty, provenance)` entries, requiring every
    /// registry parameter exactly once and nothing else.
    pub fn from_entries(
        registry: Registry,
        entries: &[(String, f64, Option<f64>, String)],
    ) -> Result<ParamSet, Vec<SetError>> {
        let n = registry.len();
        let mut values = vec![f64::NAN; n];
        let mut unc = vec![None; n];
        let mut prov: Vec<String> = vec![String::new(); n];
        let mut seen = vec![false; n];
        let mut errors = Vec::new();
        for (key, value, u, p) in entries {
            match registry.index(key) {
                None => errors.push(SetError::Unknown {
                    key: key.clone(),
                    hint: registry
                        .suggest(key)
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default(),
                    known: registry.keys().collect::<Vec<_>>().join(", "),
                }),
                Some(i) if seen[i] => errors.push(SetError::Duplicate {
                    key: key.clone(),
                    first: prov[i].clone(),
                    second: p.clone(),
                }),
                Some(i) => {
                    seen[i] = true;
                    values[i] = *value;
                    unc[i] = *u;
                    prov[i] = p.clone();
                    let spec = &registry.specs[i];
                    if !spec.domain.contains(*value) {
                        errors.push(SetError::OutOfDomain {
                            key: spec.key,
                            value: *value,
                            domain: spec.domain,
                        });
                    }
                }
            }
        }
        for (i, s) in seen.iter().enumerate() {
            if !s {
                let spec = &registry.specs[i];
                errors.push(SetError::Missing {
                    key: spec.key,
                    unit: spec.unit,
                });
            }
        }
        if errors.is_empty() {
            Ok(ParamSet {
                registry,
                values,
                uncertainty: unc,
                provenance: prov,
            })
        } else {
            Err(errors)
        }
    }

    /// Value of `key`; panics on an unknown key (a programming error, not user input).
    pub fn get(&self, key: &str) -> f64 {
        self.values[self.registry.index(key).expect("known parameter key")]
    }

    /// Set `key` to `value` (no domain check: the model checks when it evaluates).
    pub fn set(&mut self, key: &str, value: f64) {
        let i = self.registry.index(key).expect("known parameter key");
        self.values[i] = value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_carry_units() {
        assert_eq!(column_name("w_w", "m"), "w_w_m");
        assert_eq!(column_name("rho", "kg/m^3"), "rho_kg_m3");
        assert_eq!(column_name("g", "m/s^2"), "g_m_s2");
        assert_eq!(column_name("a1", "1"), "a1");
    }

    #[test]
    fn domains() {
        assert!(Domain::Positive.contains(1e-300));
        assert!(!Domain::Positive.contains(0.0));
        assert!(!Domain::Positive.contains(f64::NAN));
        assert!(Domain::Open(-1.0, 1.0).contains(0.99));
        assert!(!Domain::Open(-1.0, 1.0).contains(1.0));
        assert!(Domain::IntegerAtLeast(1).contains(24.0));
        assert!(!Domain::IntegerAtLeast(1).contains(2.5));
        assert!(!Domain::IntegerAtLeast(1).contains(0.0));
    }

    #[test]
    fn edit_distance_suggests() {
        assert_eq!(edit_distance("theta_en", "theta_en"), 0);
        assert_eq!(edit_distance("thta_en", "theta_en"), 1);
        assert_eq!(paper::REGISTRY.suggest("thetaen"), Some("theta_en"));
        assert_eq!(paper::REGISTRY.suggest("zzzzzzzz"), None);
    }

    #[test]
    fn set_requires_every_parameter_once() {
        let reg = paper::REGISTRY;
        let mut entries: Vec<_> = reg
            .specs
            .iter()
            .map(|p| (p.key.to_string(), 1.0, None, "t".to_string()))
            .collect();
        // n_g must be an integer >= 1 and the others accept 1.0 (|s| < 1 does not).
        let s = reg.index("s").unwrap();
        entries[s].1 = 0.1;
        assert!(ParamSet::from_entries(reg, &entries).is_ok());
        let mut missing = entries.clone();
        missing.remove(0);
        let e = ParamSet::from_entries(reg, &missing).unwrap_err();
        assert!(matches!(e[0], SetError::Missing { key: "w_w", .. }));
        let mut extra = entries.clone();
        extra.push(("thetaen".into(), 1.0, None, "t".into()));
        let e = ParamSet::from_entries(reg, &extra).unwrap_err();
        assert!(
            e[0].to_string().contains("did you mean `theta_en`"),
            "{}",
            e[0]
        );
        let mut dup = entries.clone();
        dup.push(("m".into(), 2.0, None, "u".into()));
        let e = ParamSet::from_entries(reg, &dup).unwrap_err();
        assert!(matches!(e[0], SetError::Duplicate { .. }));
    }
}
