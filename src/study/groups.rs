//! The `[groups]` section: factors grouped for Sobol' indices (SALib's `groups`). Each
//! group names varied inputs; an input named in no group is a group of its own. With
//! groups, a saltelli design moves a whole group at once in its cross blocks (`AB_g`,
//! `BA_g`), and the Sobol' indices are those of the groups.
//!
//! ```toml
//! [groups]
//! soil = ["c", "phi", "k_c", "k_phi"]
//! wheel = ["w_w", "r_w"]
//! ```

use super::design::DesignSpec;
use super::diag::{Source, Table};
use super::vary::Input;
use crate::params::Registry;
use crate::sampling::grouped::Groups;

/// Parse `[groups]` against the varied inputs. Groups are ordered as SALib orders them:
/// by the first varied input (in [vary] order) that belongs to each.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    registry: Registry,
    inputs: &[Input],
    design: &DesignSpec,
) -> Option<Groups> {
    let mut t = top.table(src, "groups")?;
    let mut of_input: Vec<Option<String>> = vec![None; inputs.len()];
    for (name, kspan) in t.keys() {
        let path = format!("groups.{name}");
        let Some(members) = t.strings(src, &name) else {
            continue;
        };
        if members.is_empty() {
            src.error(
                kspan.clone(),
                &path,
                format!("group `{name}` is empty"),
                "list the varied inputs it groups, or remove it",
            );
        }
        for (m, mspan) in members {
            let Some(pi) = registry.index(&m) else {
                src.error(
                    mspan,
                    &path,
                    format!("unknown parameter `{m}`"),
                    format!("{}group varied inputs only", registry.did_you_mean(&m)),
                );
                continue;
            };
            let Some(i) = inputs.iter().position(|x| x.param == pi) else {
                src.error(
                    mspan,
                    &path,
                    format!("`{m}` is not varied"),
                    "group inputs that have a distribution under [vary]",
                );
                continue;
            };
            match &of_input[i] {
                Some(g) => src.error(
                    mspan,
                    &path,
                    format!("`{m}` is already in group `{g}`"),
                    "put each input in one group",
                ),
                None => of_input[i] = Some(name.clone()),
            }
        }
    }
    if !matches!(design, DesignSpec::Saltelli { .. }) {
        src.error(
            t.span.clone(),
            "groups",
            format!("groups shape a saltelli design (Sobol' indices of groups); this study's design is {}", design.kind()),
            "set kind = \"saltelli\" under [design], or remove [groups]",
        );
    }
    let names: Vec<String> = of_input
        .iter()
        .enumerate()
        .map(|(i, g)| {
            g.clone()
                .unwrap_or_else(|| registry.specs[inputs[i].param].key.to_string())
        })
        .collect();
    let groups = Groups::from_labels(&names);
    if groups.len() < 2 && !inputs.is_empty() {
        src.error(t.span.clone(), "groups", "all varied inputs are in one group: its first-order and total indices are 1 by definition", "split the inputs into at least two groups");
    }
    Some(groups)
}
