//! Designs made by other tools, checked against the layout a study declares before their
//! rows are analysed: SALib's Saltelli sampler (`SALib.sample.saltelli.sample` and
//! `SALib.sample.sobol.sample`, with or without groups) writes the same row layout as
//! grouser's saltelli design (see [`super::designs::SaltelliDesign`] and
//! [`super::grouped`]), so its rows can be analysed as they are, once the cross-matrix
//! structure is seen to hold exactly.

/// Check that `cols` (one column per input, all of one length) follow the Saltelli
/// layout: `n` base points of `2G + 2` (second order) or `G + 2` rows, `A, AB_g.., [BA_g..],
/// B`, where `AB_g` is `A` with group `g`'s columns from `B` and `BA_g` the converse
/// (`group[i]` is input `i`'s group, `G` groups; one group per input when ungrouped).
/// The columns are copied by the sampler, so equality is exact. `Err` names the first row
/// and column that break it.
pub fn check_saltelli_rows(
    cols: &[Vec<f64>],
    names: &[String],
    n: usize,
    group: &[usize],
    n_groups: usize,
    second_order: bool,
) -> Result<(), String> {
    let step = if second_order {
        2 * n_groups + 2
    } else {
        n_groups + 2
    };
    let rows = cols.first().map_or(0, |c| c.len());
    if rows != n * step {
        return Err(format!(
            "{rows} rows, but a saltelli design of n = {n} base rows over {n_groups} {} has n·({}) = {} rows{}",
            if n_groups == group.len() {
                "inputs"
            } else {
                "groups"
            },
            if second_order { "2D + 2" } else { "D + 2" },
            n * step,
            if rows.is_multiple_of(step) {
                format!(": set n = {} under [design]", rows / step)
            } else {
                String::new()
            }
        ));
    }
    for j in 0..n {
        let at = |k: usize, c: usize| cols[c][j * step + k];
        for k in 1..step - 1 {
            let (block, g, from_b_if_in) = if k <= n_groups {
                ("AB", k - 1, true)
            } else {
                ("BA", k - 1 - n_groups, false)
            };
            for (c, name) in names.iter().enumerate() {
                let in_g = group[c] == g;
                let from_b = if from_b_if_in { in_g } else { !in_g };
                let (src, want) = if from_b {
                    ("B", at(step - 1, c))
                } else {
                    ("A", at(0, c))
                };
                let got = at(k, c);
                if got != want && !(got.is_nan() && want.is_nan()) {
                    return Err(format!(
                        "row {} (base point {j}, block {block}_{g}) breaks the saltelli layout: `{name}` is {got}, but it must equal the {src} row's {want} (rows per base point: A, AB_0..AB_{}, {}B)",
                        j * step + k,
                        n_groups - 1,
                        if second_order {
                            format!("BA_0..BA_{}, ", n_groups - 1)
                        } else {
                            String::new()
                        }
                    ));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::designs::{Design, SaltelliDesign};

    fn columns(design: &dyn Design) -> Vec<Vec<f64>> {
        let d = design.dim();
        let mut cols = vec![Vec::new(); d];
        let mut x = vec![0.0; d];
        for i in 0..design.len() {
            design.point(i, &mut x);
            for (c, v) in cols.iter_mut().zip(&x) {
                c.push(*v);
            }
        }
        cols
    }

    #[test]
    fn grouser_designs_pass_and_a_changed_value_is_named() {
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        for so in [false, true] {
            let cols = columns(&SaltelliDesign::new(16, 3, so, 2).unwrap());
            check_saltelli_rows(&cols, &names, 16, &[0, 1, 2], 3, so).unwrap();
            let e = check_saltelli_rows(&cols, &names, 8, &[0, 1, 2], 3, so).unwrap_err();
            assert!(e.contains("set n = 16"), "{e}");
            let mut bad = cols.clone();
            bad[2][1] += 1e-12; // row 1 is AB_0 of base point 0: `c` must equal A's
            let e = check_saltelli_rows(&bad, &names, 16, &[0, 1, 2], 3, so).unwrap_err();
            assert!(e.starts_with("row 1 (base point 0, block AB_0)"), "{e}");
            assert!(e.contains("`c`") && e.contains("the A row's"), "{e}");
        }
        // Grouped: a and c move together.
        let g =
            crate::sampling::grouped::Groups::from_labels(&["s".into(), "w".into(), "s".into()]);
        let gd = crate::sampling::grouped::GroupedSaltelli::new(8, g, true, 4).unwrap();
        let cols = columns(&gd);
        check_saltelli_rows(&cols, &names, 8, &[0, 1, 0], 2, true).unwrap();
        assert!(check_saltelli_rows(&cols, &names, 8, &[0, 1, 2], 3, true).is_err());
    }
}
