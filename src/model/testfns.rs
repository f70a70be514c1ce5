//! Analytic test functions as models (Ishigami, Sobol' G-function, linear), so that the
//! runner and the global analyses can be checked end to end against exact indices
//! (`docs/sensitivity-benchmarks.md`).

use super::{Invalid, Model, OutputSpec, check_finite};
use crate::params::{Domain, Group, ParamSpec, Registry};

macro_rules! t {
    ($key:literal) => {
        ParamSpec {
            key: $key,
            symbol: $key,
            name: $key,
            unit: "1",
            domain: Domain::Real,
            group: Group::Test,
        }
    };
}

static X3: [ParamSpec; 3] = [t!("x1"), t!("x2"), t!("x3")];
static X6: [ParamSpec; 6] = [t!("x1"), t!("x2"), t!("x3"), t!("x4"), t!("x5"), t!("x6")];
static X5: [ParamSpec; 5] = [t!("x1"), t!("x2"), t!("x3"), t!("x4"), t!("x5")];
static Y: [OutputSpec; 1] = [OutputSpec {
    key: "y",
    unit: "1",
    description: "test function value",
}];

/// Ishigami: f = sin x1 + a sin² x2 + b x3⁴ sin x1 (a = 7, b = 0.1).
#[derive(Debug, Clone)]
pub struct Ishigami {
    pub a: f64,
    pub b: f64,
}

impl Default for Ishigami {
    fn default() -> Self {
        Ishigami { a: 7.0, b: 0.1 }
    }
}

impl Model for Ishigami {
    fn name(&self) -> &'static str {
        "ishigami"
    }
    fn registry(&self) -> Registry {
        Registry { specs: &X3 }
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        &Y
    }
    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        out[0] = x[0].sin() + self.a * x[1].sin().powi(2) + self.b * x[2].powi(4) * x[0].sin();
        check_finite(&Y, out)
    }
    fn derivative(&self, x: &[f64], k: usize, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        out[0] = match k {
            0 => x[0].cos() * (1.0 + self.b * x[2].powi(4)),
            1 => 2.0 * self.a * x[1].sin() * x[1].cos(),
            _ => 4.0 * self.b * x[2].powi(3) * x[0].sin(),
        };
        Some(check_finite(&Y, out))
    }
}

/// Sobol' G-function: g = Π (|4x_i − 2| + a_i)/(1 + a_i), six inputs.
#[derive(Debug, Clone)]
pub struct GFunction {
    pub a: [f64; 6],
}

impl Default for GFunction {
    fn default() -> Self {
        GFunction {
            a: [78.0, 12.0, 0.5, 2.0, 97.0, 33.0],
        }
    }
}

impl Model for GFunction {
    fn name(&self) -> &'static str {
        "g-function"
    }
    fn registry(&self) -> Registry {
        Registry { specs: &X6 }
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        &Y
    }
    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        out[0] = x
            .iter()
            .zip(&self.a)
            .map(|(x, a)| ((4.0 * x - 2.0).abs() + a) / (1.0 + a))
            .product();
        check_finite(&Y, out)
    }
}

/// Linear model y = Σ w_i x_i, five inputs.
#[derive(Debug, Clone)]
pub struct Linear {
    pub w: [f64; 5],
}

impl Default for Linear {
    fn default() -> Self {
        Linear { w: [1.0; 5] }
    }
}

impl Model for Linear {
    fn name(&self) -> &'static str {
        "linear"
    }
    fn registry(&self) -> Registry {
        Registry { specs: &X5 }
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        &Y
    }
    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        out[0] = x.iter().zip(&self.w).map(|(x, w)| x * w).sum();
        check_finite(&Y, out)
    }
    fn derivative(&self, _x: &[f64], k: usize, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        out[0] = self.w[k];
        Some(Ok(()))
    }
}
