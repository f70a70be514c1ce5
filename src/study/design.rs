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

/// Without `max_rows`, a design may have at most this many rows: a safety limit that
/// catches a mistyped `n` before it starts a run of days.
pub const DEFAULT_MAX_ROWS: u64 = 1_000_000_000;
/// No design may have more rows than this, whatever `max_rows` says (2^40: the row
/// arithmetic, the chunk plan and the output files stay well within 64 bits).
pub const HARD_MAX_ROWS: u64 = 1 << 40;
/// The most Morris trajectories and grid levels.
pub const MAX_TRAJECTORIES: u64 = 1_000_000;
pub const MAX_LEVELS: u64 = 1_000;

impl DesignSpec {
    /// Rows of this design over `d` varied inputs (`None`: beyond u64).
    pub fn rows(&self, d: usize) -> Option<u64> {
        let d = d as u64;
        match self {
            DesignSpec::MonteCarlo { n }
            | DesignSpec::LatinHypercube { n }
            | DesignSpec::Sobol { n } => Some(*n),
            DesignSpec::Saltelli { n, second_order } => {
                let per = if *second_order {
                    d.checked_mul(2)?.checked_add(2)?
                } else {
                    d.checked_add(2)?
                };
                n.checked_mul(per)
            }
            DesignSpec::Grid { points } => points.iter().try_fold(1u64, |a, &p| a.checked_mul(p)),
            DesignSpec::Morris { trajectories, .. } => {
                u64::from(*trajectories).checked_mul(d.checked_add(1)?)
            }
            DesignSpec::Local => Some(0),
        }
    }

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
            let n_present = t.table.get("n").is_some();
            let n = t.unsigned(src, "n");
            let max_rows = t.unsigned(src, "max_rows");
            // A wrongly typed `n` was reported by `unsigned`: it is not also missing.
            let need_n = |src: &mut Source<'_>, n: &Option<(u64, Range<usize>)>, span: &Range<usize>| -> u64 {
                match n {
                    Some((0, s)) => {
                        src.error(s.clone(), "design.n", "n must be > 0", "give the number of samples (base rows for saltelli)");
                        0
                    }
                    Some((v, _)) => *v,
                    None if n_present => 0,
                    None => {
                        src.error(span.clone(), "design.n", "missing `n`", "give the number of samples, e.g. n = 1024");
                        0
                    }
                }
            };
            let mut known = vec!["kind", "max_rows"];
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
                        let pts: Vec<u64> = t.unsigneds(src, "points").unwrap_or_default().iter().map(|(v, _)| *v).collect();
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
                        let (r, rspan) = t.unsigned(src, "trajectories").unwrap_or((10, kspan.clone()));
                        if !(1..=MAX_TRAJECTORIES).contains(&r) {
                            src.error(rspan, "design.trajectories", format!("trajectories must be between 1 and {MAX_TRAJECTORIES}, got {r}"), "Morris screening usually needs 10 to 50 trajectories, e.g. trajectories = 20");
                        }
                        let (levels, lspan) = t.unsigned(src, "levels").unwrap_or((4, kspan.clone()));
                        if levels < 2 || levels % 2 == 1 || levels > MAX_LEVELS {
                            src.error(lspan, "design.levels", format!("levels must be an even number from 2 to {MAX_LEVELS}, got {levels}"), "use levels = 4");
                        }
                        DesignSpec::Morris { trajectories: r.min(MAX_TRAJECTORIES) as u32, levels: levels.min(MAX_LEVELS) as u32 }
                    }
                    _ => DesignSpec::Local,
                };
                if !matches!(design, DesignSpec::Local | DesignSpec::Grid { .. }) && vary_keys == 0 {
                    src.error(kspan.clone(), "design.kind", format!("a {k} design needs at least one varied parameter"), "add distributions under [vary], or use kind = \"local\"");
                }
                if matches!(design, DesignSpec::MonteCarlo { .. } | DesignSpec::LatinHypercube { .. } | DesignSpec::Sobol { .. } | DesignSpec::Saltelli { .. }) {
                    known.push("n");
                } else if n_present {
                    src.error(kspan.clone(), "design.n", format!("`n` does not apply to a {k} design"), "remove it");
                }
                let limit_span = n
                    .as_ref()
                    .map(|v| v.1.clone())
                    .or_else(|| ["points", "trajectories"].iter().find_map(|k| t.table.get(*k).map(|v| v.span())))
                    .unwrap_or_else(|| kspan.clone());
                let limit = match &max_rows {
                    Some((m, mspan)) if *m > HARD_MAX_ROWS => {
                        src.error(mspan.clone(), "design.max_rows", format!("max_rows = {m} is beyond the largest design grouser runs, {HARD_MAX_ROWS} rows (2^40)"), "split the study into several studies with other seeds");
                        HARD_MAX_ROWS
                    }
                    Some((m, _)) => *m,
                    None => DEFAULT_MAX_ROWS,
                };
                match design.rows(d.max(1)) {
                    Some(rows) if rows <= limit => {}
                    rows => {
                        let r = rows.map(|r| r.to_string()).unwrap_or_else(|| "more than 2^64".into());
                        let help = if max_rows.is_none() && rows.is_some_and(|r| r <= HARD_MAX_ROWS) {
                            format!("if you mean it, add max_rows = {r} under [design] (the default limit of {DEFAULT_MAX_ROWS} rows catches mistyped sizes)")
                        } else {
                            format!("reduce the design: at most {HARD_MAX_ROWS} rows (2^40) even with max_rows")
                        };
                        src.error(limit_span, "design", format!("this {k} design has {r} rows, more than the limit of {limit}"), help);
                    }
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
