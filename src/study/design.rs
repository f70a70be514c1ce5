//! The `[design]` section: the sampling design of a study (`DesignSpec`) and how it is
//! built over the varied inputs.

use super::choice;
use super::diag::{Source, Table};
use crate::sampling::cross;
use crate::sampling::designs::{self, Design};
use crate::sampling::grid;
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
        /// Base rows in total (over all replicates).
        n: u64,
        second_order: bool,
        /// Where the base points come from.
        base: SaltelliBase,
        /// Independent scramblings of the Sobol' sequence, interleaved
        /// (`sampling::cross::ReplicatedSaltelli`); 1 = a single sequence. Always 1 on a
        /// Monte Carlo base.
        replicates: u32,
    },
    /// Full-factorial grid, `points[i]` levels for varied input i (first input slowest).
    Grid {
        points: Vec<u64>,
    },
    /// Explicit list of `n` points: row i takes value i of every input's `values` list.
    List {
        n: u64,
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

/// The base sequence of a Saltelli design, which decides the honest confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaltelliBase {
    /// Owen-scrambled Sobol' points: intervals from independent replicates (RQMC).
    Sobol,
    /// Independent Monte Carlo points: bootstrap intervals over base rows.
    MonteCarlo,
}

/// Default number of RQMC replicates of a Sobol'-based Saltelli design.
pub const DEFAULT_REPLICATES: u32 = 8;

impl DesignSpec {
    /// Rows of this design over `d` varied inputs (`None`: beyond u64).
    pub fn rows(&self, d: usize) -> Option<u64> {
        let d = d as u64;
        match self {
            DesignSpec::MonteCarlo { n }
            | DesignSpec::LatinHypercube { n }
            | DesignSpec::Sobol { n }
            | DesignSpec::List { n } => Some(*n),
            DesignSpec::Saltelli {
                n, second_order, ..
            } => {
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
            DesignSpec::List { .. } => "list",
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
            DesignSpec::Saltelli {
                n,
                second_order,
                base: SaltelliBase::Sobol,
                replicates,
            } if *replicates > 1 => Box::new(
                cross::ReplicatedSaltelli::new(*n, d, *second_order, seed, *replicates)
                    .map_err(e)?,
            ),
            DesignSpec::Saltelli {
                n,
                second_order,
                base: SaltelliBase::Sobol,
                ..
            } => Box::new(designs::SaltelliDesign::new(*n, d, *second_order, seed).map_err(e)?),
            DesignSpec::Saltelli {
                n,
                second_order,
                base: SaltelliBase::MonteCarlo,
                ..
            } => Box::new(cross::MonteCarloSaltelli::new(*n, d, *second_order, seed).map_err(e)?),
            DesignSpec::Grid { points } => {
                if points.len() != d {
                    return Err(format!(
                        "the grid has {} dimensions for {d} varied inputs",
                        points.len()
                    ));
                }
                Box::new(grid::GridN::new(points).map_err(e)?)
            }
            DesignSpec::List { n } => Box::new(grid::ListDesign::new(*n, d).map_err(e)?),
            DesignSpec::Morris {
                trajectories,
                levels,
            } => Box::new(designs::MorrisDesign::new(*trajectories, d, *levels, seed).map_err(e)?),
            DesignSpec::Local => Box::new(NoRows { d }),
        })
    }
}

/// The exact values of every input of a grid or list design: a `values` list is kept as
/// written; a uniform distribution gives levels in exact decimal arithmetic (0.1 is 0.1,
/// the bounds are the bounds, integers are integers); other distributions give the
/// quantiles of the grid coordinates. Sampled designs keep no levels.
pub(super) fn set_levels(design: &DesignSpec, inputs: &mut [super::Input]) {
    use crate::sampling::distributions::Distribution;
    match design {
        DesignSpec::Grid { points } => {
            for (inp, &n) in inputs.iter_mut().zip(points) {
                if inp.levels.is_some() {
                    continue;
                }
                let n = n as usize;
                inp.levels = Some(match inp.dist {
                    Distribution::Uniform { low, high } => grid::decimal_levels(low, high, n),
                    ref d => (0..n)
                        .map(|k| d.quantile(designs::grid_value(k as u64, n as u64)))
                        .collect(),
                });
            }
        }
        DesignSpec::List { .. } => {}
        _ => {
            for inp in inputs.iter_mut() {
                inp.levels = None;
            }
        }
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

/// Parse `[design]` for `d` varied inputs (`vary_keys` keys under `[vary]`, valid or not);
/// `lists[i]` is the length of input i's `values` list, if it has one.
pub(super) fn parse(
    src: &mut Source<'_>,
    top: &mut Table<'_, '_>,
    lists: &[Option<usize>],
    vary_keys: usize,
    seed: u64,
) -> DesignSpec {
    let d = lists.len();
    let mut design = DesignSpec::Local;
    match top.table(src, "design") {
        Some(mut t) => {
            let kinds = ["monte-carlo", "latin-hypercube", "sobol", "saltelli", "grid", "list", "morris", "local"];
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
                        known.extend(["second_order", "base", "replicates"]);
                        let so = t.boolean(src, "second_order").map(|v| v.0).unwrap_or(false);
                        let base = match choice(src, &mut t, "base", &["sobol", "monte-carlo"]) {
                            Some((b, _)) if b == "monte-carlo" => SaltelliBase::MonteCarlo,
                            _ => SaltelliBase::Sobol,
                        };
                        let nv = need_n(src, &n, &span);
                        let replicates = match (t.unsigned(src, "replicates"), base) {
                            (Some((r, rspan)), SaltelliBase::MonteCarlo) => {
                                if r != 1 {
                                    src.error(rspan, "design.replicates", "replicates apply to the Sobol' base: Monte Carlo base rows are already independent (their intervals come from the bootstrap)", "remove `replicates`, or use base = \"sobol\"");
                                }
                                1
                            }
                            (Some((r, rspan)), SaltelliBase::Sobol) => {
                                if r == 0 || r > 1024 {
                                    src.error(rspan, "design.replicates", format!("replicates must be between 1 and 1024, got {r}"), format!("use e.g. replicates = {DEFAULT_REPLICATES} (independent scramblings; 1 = a single sequence without intervals)"));
                                } else if nv > 0 && nv % r != 0 {
                                    src.error(rspan, "design.replicates", format!("n = {nv} base rows cannot be split into {r} equal replicates"), format!("make n a multiple of {r}, e.g. n = {}", (nv / r + 1) * r));
                                }
                                r.clamp(1, 1024) as u32
                            }
                            (None, SaltelliBase::Sobol) => {
                                if nv > 0 && nv % u64::from(DEFAULT_REPLICATES) != 0 {
                                    src.error(kspan.clone(), "design.n", format!("n = {nv} base rows cannot be split into the default {DEFAULT_REPLICATES} replicates (independent scramblings of the Sobol' sequence, which give the confidence intervals)"), format!("make n a multiple of {DEFAULT_REPLICATES} (a power of two keeps each replicate a net), or set `replicates`"));
                                }
                                DEFAULT_REPLICATES
                            }
                            (None, SaltelliBase::MonteCarlo) => 1,
                        };
                        DesignSpec::Saltelli { n: nv, second_order: so, base, replicates }
                    }
                    "grid" => {
                        known.push("points");
                        let pts_span = t.table.get("points").map(|v| v.span()).unwrap_or_else(|| kspan.clone());
                        let given: Option<Vec<u64>> = t.unsigneds(src, "points").map(|v| v.iter().map(|(x, _)| *x).collect());
                        // Without `points`, every input must bring its own `values` list.
                        let pts: Vec<u64> = match given {
                            Some(p) => p,
                            None => lists.iter().map(|l| l.unwrap_or(0) as u64).collect(),
                        };
                        if d == 0 {
                            // With entries under [vary], their own diagnostics say what is wrong.
                            if vary_keys == 0 {
                                src.error(pts_span.clone(), "design.points", "a grid needs at least one varied parameter", "add entries under [vary]");
                            }
                        } else if pts.len() != d {
                            src.error(pts_span.clone(), "design.points", format!("a grid needs one point count per varied parameter; {d} varied, {} counts given", pts.len()), format!("give {} in the order of [vary] (as written), or `values` lists under [vary]", if d == 1 { "points = [n]".to_string() } else { format!("points = [n1, ..., n{d}]") }));
                        } else if pts.contains(&0) {
                            src.error(pts_span.clone(), "design.points", "missing `points`", "give points = [n, ...] (one count per varied parameter), or `values = [...]` for every varied parameter");
                        }
                        for (i, (p, l)) in pts.iter().zip(lists).enumerate() {
                            if let Some(l) = l.filter(|l| *l as u64 != *p) {
                                src.error(pts_span.clone(), "design.points", format!("points[{i}] = {p}, but the {i}-th varied parameter lists {l} values"), "drop `points` (the lists give the counts), or make them agree");
                            }
                        }
                        if pts.contains(&1) {
                            src.error(pts_span, "design.points", "each grid dimension needs at least 2 points", "give counts >= 2");
                        }
                        DesignSpec::Grid { points: pts }
                    }
                    "list" => {
                        let n = lists.first().copied().flatten().unwrap_or(0);
                        if (d == 0 && vary_keys == 0) || (d > 0 && lists.iter().any(|l| *l != Some(n))) {
                            src.error(kspan.clone(), "design.kind", format!("a list design takes row i from value i of every varied parameter's `values` list; the lists' lengths are {}", lists.iter().map(|l| l.map_or("-".to_string(), |n| n.to_string())).collect::<Vec<_>>().join(", ")), "give every entry under [vary] a `values = [...]` list of the same length");
                        }
                        DesignSpec::List { n: n as u64 }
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
                if !matches!(design, DesignSpec::Grid { .. } | DesignSpec::List { .. }) && lists.iter().any(Option::is_some) {
                    src.error(kspan.clone(), "design.kind", format!("`values` lists under [vary] take exact values, which a {k} design does not: it samples distributions"), "use kind = \"grid\" (every combination) or kind = \"list\" (row i from value i of each list), or give distributions instead of `values`");
                }
                if !matches!(design, DesignSpec::Local | DesignSpec::Grid { .. } | DesignSpec::List { .. }) && vary_keys == 0 {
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
                if d > 0 && src.diags.is_empty()
                    && let Err(e) = design.build(d, seed) {
                        src.error(kspan, "design", format!("the design cannot be built: {e}"), "reduce n or the number of varied parameters");
                    }
            }
            t.finish(src, &known);
        }
        None if top.table.get("calibration").is_some() => {}
        None => src.error(0..0, "design", "missing [design] section", "add [design] with kind = \"saltelli\" (or monte-carlo, latin-hypercube, sobol, grid, list, morris, local)"),
    }
    design
}
