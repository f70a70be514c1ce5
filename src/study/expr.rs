//! Derived parameters: expressions over other parameters (e.g. the paper's own coupling,
//! wider wheels are heavier: `m = "2.0 + 4 * 0.06925 * w_w / 0.00762"`), compiled once with
//! evalexpr, ordered by their dependencies, and evaluated per sample after sampling.
//!
//! Every number literal is read as a real (so `1/2` is 0.5, not integer division); the
//! functions are evalexpr's `math::` family (`math::sqrt(w_w)`, `math::pow(x, 2)`).

use crate::params::Registry;
use evalexpr::{ContextWithMutableVariables, DefaultNumericTypes, HashMapContext, Node, Value};
use std::ops::Range;

/// A compiled derived parameter.
#[derive(Debug, Clone)]
pub struct Derived {
    /// Registry position of the derived parameter.
    pub param: usize,
    /// The expression as written.
    pub expr: String,
    /// Registry positions of the parameters it reads.
    pub deps: Vec<usize>,
    node: Node<DefaultNumericTypes>,
}

impl PartialEq for Derived {
    fn eq(&self, other: &Self) -> bool {
        self.param == other.param && self.expr == other.expr
    }
}

/// Rewrite integer literals as reals: `2 + 1/2` → `2.0 + 1.0/2.0`.
fn realify(expr: &str) -> String {
    let chars: Vec<char> = expr.chars().collect();
    let mut out = String::with_capacity(expr.len() + 8);
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let prev_ident =
            i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_' || chars[i - 1] == '.');
        if c.is_ascii_digit() && !prev_ident {
            let start = i;
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
            let lit: String = chars[start..i].iter().collect();
            out.push_str(&lit);
            let next = chars.get(i).copied();
            if !matches!(next, Some('.') | Some('e') | Some('E')) {
                out.push_str(".0");
            }
            continue;
        }
        out.push(c);
        i += 1;
    }
    out
}

impl Derived {
    /// Evaluate with the current parameter vector.
    pub fn eval(&self, registry: Registry, x: &[f64]) -> Result<f64, String> {
        let mut ctx = HashMapContext::<DefaultNumericTypes>::new();
        for &d in &self.deps {
            ctx.set_value(registry.specs[d].key.to_string(), Value::Float(x[d]))
                .map_err(|e| e.to_string())?;
        }
        let v = self.node.eval_number_with_context(&ctx).map_err(|e| {
            format!(
                "derived `{}` = \"{}\": {e}",
                registry.specs[self.param].key, self.expr
            )
        })?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!(
                "derived `{}` = \"{}\" is not finite ({v})",
                registry.specs[self.param].key, self.expr
            ))
        }
    }
}

/// A diagnostic: span, key, message, help.
pub type ExprError = (Range<usize>, String, String, String);

/// The longest derived expression (characters). Parsing and evaluating recurse over the
/// expression tree, so its size is bounded before it is parsed; real couplings are a few
/// dozen characters.
pub const MAX_EXPR_LEN: usize = 1000;
/// The deepest nesting of parentheses in a derived expression.
pub const MAX_EXPR_PARENS: usize = 32;
/// The deepest expression tree (operators nested in operators) after parsing.
pub const MAX_EXPR_DEPTH: usize = 1000;

/// Why an expression is too large to compile, if it is.
fn too_large(e: &str) -> Option<String> {
    let len = e.chars().count();
    if len > MAX_EXPR_LEN {
        return Some(format!(
            "the expression is {len} characters long; at most {MAX_EXPR_LEN} are allowed"
        ));
    }
    let (mut depth, mut max) = (0usize, 0usize);
    for c in e.chars() {
        match c {
            '(' => {
                depth += 1;
                max = max.max(depth);
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    (max > MAX_EXPR_PARENS).then(|| {
        format!("parentheses are nested {max} deep; at most {MAX_EXPR_PARENS} levels are allowed")
    })
}

/// Depth of an expression tree, without recursion.
fn tree_depth(node: &Node<DefaultNumericTypes>) -> usize {
    let mut max = 0;
    let mut stack = vec![(node, 1usize)];
    while let Some((n, d)) = stack.pop() {
        max = max.max(d);
        stack.extend(n.children().iter().map(|c| (c, d + 1)));
    }
    max
}

/// Compile `(param, expression, span)` entries and order them so that every derived
/// parameter is evaluated after the derived parameters it reads. Cycles are errors.
pub fn compile_all(
    registry: Registry,
    raw: &[(usize, String, Range<usize>)],
) -> Result<Vec<Derived>, Vec<ExprError>> {
    let mut errors = Vec::new();
    let mut compiled = Vec::new();
    for (param, e, span) in raw {
        let key = format!("derived.{}", registry.specs[*param].key);
        let size_help = "split it into several derived parameters, each a short expression";
        if let Some(why) = too_large(e) {
            errors.push((span.clone(), key, why, size_help.into()));
            continue;
        }
        let node = match evalexpr::build_operator_tree::<DefaultNumericTypes>(&realify(e)) {
            Ok(n) if tree_depth(&n) > MAX_EXPR_DEPTH => {
                errors.push((
                    span.clone(),
                    key,
                    format!(
                        "the expression nests {} operators deep; at most {MAX_EXPR_DEPTH} are allowed",
                        tree_depth(&n)
                    ),
                    size_help.into(),
                ));
                continue;
            }
            Ok(n) => n,
            Err(err) => {
                errors.push((span.clone(), key, format!("cannot parse expression \"{e}\": {err}"), "write an arithmetic expression over parameter keys, e.g. \"2.0 + 4 * 0.06925 * w_w / 0.00762\"".into()));
                continue;
            }
        };
        let mut deps = Vec::new();
        let mut ok = true;
        for id in node.iter_read_variable_identifiers() {
            match registry.index(id) {
                Some(i) if i == *param => {
                    errors.push((
                        span.clone(),
                        key.clone(),
                        format!("`{id}` is defined in terms of itself"),
                        "derive it from other parameters".into(),
                    ));
                    ok = false;
                }
                Some(i) => {
                    if !deps.contains(&i) {
                        deps.push(i);
                    }
                }
                None => {
                    let hint = registry.did_you_mean(id);
                    errors.push((
                        span.clone(),
                        key.clone(),
                        format!("unknown parameter `{id}` in expression \"{e}\""),
                        format!("{hint}use parameter keys such as w_w, m, theta_en"),
                    ));
                    ok = false;
                }
            }
        }
        if ok {
            compiled.push((
                Derived {
                    param: *param,
                    expr: e.clone(),
                    deps,
                    node,
                },
                span.clone(),
            ));
        }
    }
    // Topological order among derived parameters.
    let mut ordered: Vec<Derived> = Vec::new();
    let mut pending = compiled;
    while !pending.is_empty() {
        let derived_params: Vec<usize> = pending.iter().map(|(d, _)| d.param).collect();
        let ready = pending.iter().position(|(d, _)| {
            d.deps
                .iter()
                .all(|p| !derived_params.contains(p) || ordered.iter().any(|o| o.param == *p))
        });
        match ready {
            Some(i) => ordered.push(pending.remove(i).0),
            None => {
                for (d, span) in &pending {
                    errors.push((
                        span.clone(),
                        format!("derived.{}", registry.specs[d.param].key),
                        "derived parameters depend on each other in a cycle".into(),
                        "break the cycle: derive each from sampled or base parameters".into(),
                    ));
                }
                break;
            }
        }
    }
    if errors.is_empty() {
        Ok(ordered)
    } else {
        Err(errors)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::paper::REFERENCE;
    use crate::params::paper::{REGISTRY, idx};

    #[test]
    fn integer_literals_are_real() {
        assert_eq!(realify("1/2 + w_w*3"), "1.0/2.0 + w_w*3.0");
        assert_eq!(realify("2.5e3 + n1"), "2.5e3 + n1");
        let d = compile_all(REGISTRY, &[(idx::M, "1/2".into(), 0..1)]).unwrap();
        assert_eq!(d[0].eval(REGISTRY, &REFERENCE).unwrap(), 0.5);
    }

    #[test]
    fn wider_wheels_are_heavier() {
        let d = compile_all(
            REGISTRY,
            &[(idx::M, "2.0 + 4 * 0.06925 * w_w / 0.00762".into(), 0..1)],
        )
        .unwrap();
        let m = d[0].eval(REGISTRY, &REFERENCE).unwrap();
        assert!((m - 2.277).abs() < 1e-12);
        assert_eq!(d[0].deps, vec![idx::W_W]);
    }

    #[test]
    fn the_largest_allowed_expressions_evaluate_on_a_small_stack() {
        // The worst shapes within the limits, evaluated on a thread with a 1 MiB stack
        // (a sixteenth of the runner's workers' stacks).
        let flat = "w_w+".repeat((MAX_EXPR_LEN - 3) / 4) + "w_w";
        let unary = "-".repeat(MAX_EXPR_LEN - 3) + "w_w";
        let parens = "(".repeat(MAX_EXPR_PARENS) + "w_w" + &")".repeat(MAX_EXPR_PARENS);
        let mixed = "(-w_w*".repeat(MAX_EXPR_PARENS) + "1" + &")".repeat(MAX_EXPR_PARENS);
        for e in [flat, unary, parens, mixed] {
            assert!(e.chars().count() <= MAX_EXPR_LEN);
            std::thread::Builder::new()
                .stack_size(1 << 20)
                .spawn(move || {
                    let d = compile_all(REGISTRY, &[(idx::M, e.clone(), 0..1)])
                        .unwrap_or_else(|err| panic!("{e}: {err:?}"));
                    d[0].eval(REGISTRY, &REFERENCE).unwrap();
                })
                .unwrap()
                .join()
                .unwrap();
        }
    }

    #[test]
    fn oversized_expressions_are_refused_before_parsing() {
        for (e, what) in [
            ("1+".repeat(16_666) + "1", "characters long"),
            (
                "(".repeat(100_000) + "1" + &")".repeat(100_000),
                "characters long",
            ),
            ("(".repeat(40) + "1" + &")".repeat(40), "nested 40 deep"),
        ] {
            let err = compile_all(REGISTRY, &[(idx::M, e, 0..1)]).unwrap_err();
            assert!(err[0].2.contains(what), "{:?}", err[0]);
            assert!(err[0].3.contains("split it"), "{:?}", err[0]);
        }
    }

    #[test]
    fn cycles_and_unknowns_are_errors() {
        let e = compile_all(
            REGISTRY,
            &[
                (idx::M, "h_g * 2".into(), 0..1),
                (idx::H_G, "m / 2".into(), 2..3),
            ],
        )
        .unwrap_err();
        assert_eq!(e.len(), 2);
        assert!(e[0].2.contains("cycle"));
        let e = compile_all(REGISTRY, &[(idx::M, "ww * 2".into(), 0..1)]).unwrap_err();
        assert!(e[0].3.contains("did you mean `w_w`"), "{:?}", e[0]);
    }
}
