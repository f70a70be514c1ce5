//! The `[outputs]` section: which of the model's outputs a study keeps.

use super::diag::{Source, Table};
use crate::model::OutputSpec;

/// Parse `[outputs]`: indices into `model_outputs` (all of them by default).
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    model_outputs: &[OutputSpec],
) -> Vec<usize> {
    let mut outputs: Vec<usize> = (0..model_outputs.len()).collect();
    if let Some(mut t) = top.table(src, "outputs") {
        if let Some(keep) = t.strings(src, "keep") {
            outputs.clear();
            for (k, span) in keep {
                match model_outputs.iter().position(|o| o.key == k) {
                    Some(i) if !outputs.contains(&i) => outputs.push(i),
                    Some(_) => src.error(
                        span,
                        "outputs.keep",
                        format!("output `{k}` listed twice"),
                        "list each output once",
                    ),
                    None => src.error(
                        span,
                        "outputs.keep",
                        format!("unknown output `{k}`"),
                        format!(
                            "the model's outputs are {}",
                            model_outputs
                                .iter()
                                .map(|o| o.key)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ),
                }
            }
            if outputs.is_empty() {
                src.error(
                    t.span.clone(),
                    "outputs.keep",
                    "no outputs to keep",
                    "list at least one output, e.g. keep = [\"p\"]",
                );
            }
        }
        t.finish(src, &["keep"]);
    }
    outputs
}
