//! The `[outputs]` section: which of the model's outputs a study keeps.

use super::diag::{Source, Table};
use crate::model::OutputSpec;
use crate::params::Registry;

/// Whether output `o` would share its name with a parameter of `registry` (e.g.
/// `wong-reece`'s `W` when the load is an input, `theta_en` when the entry angle is, `s`
/// with the slip ratio as input). Such an output only echoes its input, and its column in
/// `samples.parquet` would collide with the parameter's.
pub fn echoes_input(o: &OutputSpec, registry: Registry) -> bool {
    registry.index(o.key).is_some()
}

/// The outputs a study keeps when `[outputs]` does not say: every output of the model
/// except those that echo an input ([`echoes_input`]).
pub fn default_outputs(model_outputs: &[OutputSpec], registry: Registry) -> Vec<usize> {
    (0..model_outputs.len())
        .filter(|&i| !echoes_input(&model_outputs[i], registry))
        .collect()
}

/// Parse `[outputs]`: indices into `model_outputs` ([`default_outputs`] by default).
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    model_outputs: &[OutputSpec],
    registry: Registry,
) -> Vec<usize> {
    let mut outputs = default_outputs(model_outputs, registry);
    if let Some(mut t) = top.table(src, "outputs") {
        if let Some(keep) = t.strings(src, "keep") {
            outputs.clear();
            for (k, span) in keep {
                match model_outputs.iter().position(|o| o.key == k) {
                    Some(i) if echoes_input(&model_outputs[i], registry) => src.error(
                        span,
                        "outputs.keep",
                        format!(
                            "`{k}` is an input of this model configuration (a parameter), so the output `{k}` only repeats it and cannot have its own column"
                        ),
                        format!(
                            "drop `{k}` from keep (samples.parquet has the parameter's column `{}`)",
                            model_outputs[i].column()
                        ),
                    ),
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
