//! The `[derived]` section: parameters computed from others (`expr.rs`), checked by one
//! evaluation at the base point.

use super::diag::{Source, Table};
use super::expr;
use super::vary::Input;
use crate::params::{ParamSet, Registry};

/// Parse `[derived]`, in dependency order.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    base: Option<&ParamSet>,
    inputs: &[Input],
    constants: &[(usize, f64)],
) -> Vec<expr::Derived> {
    let mut derived: Vec<expr::Derived> = Vec::new();
    if let Some(mut t) = top.table(src, "derived") {
        let mut raw = Vec::new();
        for (key, kspan) in t.keys() {
            let kp = format!("derived.{key}");
            let Some(pi) = registry.index(&key) else {
                t.mark_used(&key);
                let hint = registry.did_you_mean(&key);
                src.error(
                    kspan,
                    &kp,
                    format!("unknown parameter `{key}`"),
                    format!("{hint}a derived parameter must be one of the model's parameters"),
                );
                continue;
            };
            let Some((e, espan)) = t.string(src, &key) else {
                continue;
            };
            if inputs.iter().any(|i| i.param == pi) || constants.iter().any(|c| c.0 == pi) {
                src.error(
                    kspan,
                    &kp,
                    format!("`{key}` is both varied and derived"),
                    "remove it from [vary] or from [derived]",
                );
                continue;
            }
            raw.push((pi, e, espan));
        }
        match expr::compile_all(registry, &raw) {
            Ok(d) => {
                // evalexpr accepts some incomplete expressions ("w_w +"): evaluate each
                // once at the base point so that they fail here, not in every row.
                if let Some(b) = base {
                    let mut x = b.values.clone();
                    for (pi, v) in constants {
                        x[*pi] = *v;
                    }
                    for dv in &d {
                        match dv.eval(registry, &x) {
                            Ok(v) => x[dv.param] = v,
                            Err(e) => {
                                let span = raw
                                    .iter()
                                    .find(|r| r.0 == dv.param)
                                    .map(|r| r.2.clone())
                                    .unwrap_or(0..0);
                                src.error(span, &format!("derived.{}", registry.specs[dv.param].key), format!("the expression cannot be evaluated at the base point: {e}"), "write a complete arithmetic expression over parameter keys, e.g. \"2.0 + 4 * 0.06925 * w_w / 0.00762\"");
                            }
                        }
                    }
                }
                derived = d
            }
            Err(errs) => {
                for (span, key, msg, help) in errs {
                    src.error(span, &key, msg, help);
                }
            }
        }
    }
    derived
}
