//! The `[design]` section: the sampling design of a study (`DesignSpec`) and how it is
//! built over the varied inputs.

use super::choice;
use super::diag::{Source, Table};
use crate::sampling::designs::{self, Design};
use std::ops::Range;

/// The design of a study.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignSpec {
    MonteCarlo {
        n: u64,
    },
    LatinHypercube {
        n: u64,
    },
    Sobol {
        n: u64,
    },
    Saltelli {
        n: u64,
        second_order: bool,
    },
    Grid {
        points: Vec<u64>,
    },
    Morris {
        trajectories: u32,
        levels: u32,
    },
    /// No sampled rows: only the local analysis at the base point.
    Local,
}

impl DesignSpec {
    pub fn kind(&self) -> &'static str {
        match self {
            DesignSpec::MonteCarlo { .. } => "monte-carlo",
            DesignSpec::LatinHypercube { .. } => "latin-hypercube",
            DesignSpec::Sobol { .. } => "sobol",
            DesignSpec::Saltelli { .. } => "saltelli",
            DesignSpec::Grid { .. } => "grid",
            DesignSpec::Morris { .. } => "morris",
            DesignSpec::Local => "local",
        }
    }

    /// Build the lazy design over `d` unit dimensions.
    pub fn build(&self, d: usize, seed: u64) -> Result<Box<dyn Design>, String> {
        let e = |e: designs::DesignError| e.to_string();
        Ok(match self {
            DesignSpec::MonteCarlo { n } => {
                Box::new(designs::MonteCarlo::new(*n, d, seed).map_err(e)?)
            }
            DesignSpec::LatinHypercube { n } => {
                Box::new(designs::LatinHypercube::new(*n, d, seed).map_err(e)?)
            }
            DesignSpec::Sobol { n } => Box::new(designs::SobolPoints::new(*n, d, seed).map_err(e)?),
            DesignSpec::Saltelli { n, second_order } => {
                Box::new(designs::SaltelliDesign::new(*n, d, *second_order, seed).map_err(e)?)
            }
            DesignSpec::Grid { points } => match points.as_slice() {
                [n] => Box::new(designs::Grid1::new(*n).map_err(e)?),
                [a, b] => Box::new(designs::Grid2::new(*a, *b).map_err(e)?),
                _ => return Err("a grid has one or two dimensions".into()),
            },
            DesignSpec::Morris {
                trajectories,
                levels,
            } => Box::new(designs::MorrisDesign::new(*trajectories, d, *levels, seed).map_err(e)?),
            DesignSpec::Local => Box::new(NoRows { d }),
        })
    }
}

/// The design of a `local` study: no sampled rows.
struct NoRows {
    d: usize,
}

impl Design for NoRows {
    fn len(&self) -> u64 {
        0
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn point(&self, _index: u64, _out: &mut [f64]) {}
    fn block(&self, _index: u64) -> designs::Block {
        designs::Block::Sample
    }
    fn name(&self) -> &'static str {
        "local"
    }
}

/// Parse `[design]` for `d` varied inputs (`vary_keys` keys under `[vary]`, valid or not).
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    d: usize,
    vary_keys: usize,
    seed: u64,
) -> DesignSpec {
    let mut design = DesignSpec::Local;
    match top.table(src, "design") {
        Some(mut t) => {
            let kinds = ["monte-carlo", "latin-hypercube", "sobol", "saltelli", "grid", "morris", "local"];
            let kind = choice(src, &mut t, "kind", &kinds);
            if kind.is_none() && t.table.get("kind").is_none() {
                src.error(t.span.clone(), "design.kind", "missing `kind`", format!("use one of: {}", kinds.join(", ")));
            }
            let n = t.unsigned(src, "n");
            let need_n = |src: &mut Source<'_>, n: &Option<(u64, Range<usize>)>, span: &Range<usize>| -> u64 {
                match n {
                    Some((0, s)) => {
                        src.error(s.clone(), "design.n", "n must be > 0", "give the number of samples (base rows for saltelli)");
                        0
                    }
                    Some((v, _)) => *v,
                    None => {
                        src.error(span.clone(), "design.n", "missing `n`", "give the number of samples, e.g. n = 1024");
                        0
                    }
                }
            };
            let mut known = vec!["kind"];
            if let Some((k, kspan)) = kind {
                let span = t.span.clone();
                design = match k.as_str() {
                    "monte-carlo" => DesignSpec::MonteCarlo { n: need_n(src, &n, &span) },
                    "latin-hypercube" => DesignSpec::LatinHypercube { n: need_n(src, &n, &span) },
                    "sobol" => DesignSpec::Sobol { n: need_n(src, &n, &span) },
                    "saltelli" => {
                        known.push("second_order");
                        let so = t.boolean(src, "second_order").map(|v| v.0).unwrap_or(false);
                        DesignSpec::Saltelli { n: need_n(src, &n, &span), second_order: so }
                    }
                    "grid" => {
                        known.push("points");
                        let pts_span = t.table.get("points").map(|v| v.span()).unwrap_or_else(|| kspan.clone());
                        let pts: Vec<u64> = t.numbers(src, "points").unwrap_or_default().iter().map(|(v, _)| *v as u64).collect();
                        if pts.len() != d || !(1..=2).contains(&d) {
                            src.error(pts_span.clone(), "design.points", format!("a grid needs one point count per varied parameter (1 or 2 of them); {d} varied, {} counts given", pts.len()), "vary one or two parameters and give points = [n] or [n1, n2]");
                        }
                        if pts.iter().any(|p| *p < 2) {
                            src.error(pts_span, "design.points", "each grid dimension needs at least 2 points", "give counts >= 2");
                        }
                        DesignSpec::Grid { points: pts }
                    }
                    "morris" => {
                        known.extend(["trajectories", "levels"]);
                        let r = t.unsigned(src, "trajectories").map(|v| v.0).unwrap_or(10);
                        let (levels, lspan) = t.unsigned(src, "levels").unwrap_or((4, kspan.clone()));
                        if levels < 2 || levels % 2 == 1 {
                            src.error(lspan, "design.levels", format!("levels must be an even number >= 2, got {levels}"), "use levels = 4");
                        }
                        DesignSpec::Morris { trajectories: r as u32, levels: levels as u32 }
                    }
                    _ => DesignSpec::Local,
                };
                if !matches!(design, DesignSpec::Local | DesignSpec::Grid { .. }) && vary_keys == 0 {
                    src.error(kspan.clone(), "design.kind", format!("a {k} design needs at least one varied parameter"), "add distributions under [vary], or use kind = \"local\"");
                }
                if matches!(design, DesignSpec::MonteCarlo { .. } | DesignSpec::LatinHypercube { .. } | DesignSpec::Sobol { .. } | DesignSpec::Saltelli { .. }) {
                    known.push("n");
                } else if n.is_some() {
                    src.error(kspan.clone(), "design.n", format!("`n` does not apply to a {k} design"), "remove it");
                }
                if d > 0 && src.diags.is_empty() {
                    if let Err(e) = design.build(d, seed) {
                        src.error(kspan, "design", format!("the design cannot be built: {e}"), "reduce n or the number of varied parameters");
                    }
                }
            }
            t.finish(src, &known);
        }
        None if top.table.get("calibration").is_some() => {}
        None => src.error(0..0, "design", "missing [design] section", "add [design] with kind = \"saltelli\" (or monte-carlo, latin-hypercube, sobol, grid, morris, local)"),
    }
    design
}
