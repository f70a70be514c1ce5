//! Groups of factors and the grouped Saltelli design: the cross blocks move a whole group
//! at once, so that the Saltelli estimators give the Sobol' indices of groups (Jacques,
//! Lavergne & Devictor, RESS 91, 2006; SALib's `groups`).
//!
//! Row layout per base point `j` (SALib's `saltelli.sample` with groups, `G` groups):
//! `A_j, AB_0 .. AB_{G-1}, [BA_0 .. BA_{G-1}], B_j` (`2G + 2` rows with second order,
//! `G + 2` without). `AB_g` is `A_j` with the columns of group `g` taken from `B_j`;
//! `BA_g` is `B_j` with the columns of group `g` from `A_j`. The base points are those of
//! [`SaltelliDesign`] (the same `A_j` and `B_j` for the same seed).

use super::designs::{Block, Design, SaltelliDesign};

/// A partition of the varied inputs into named groups.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Groups {
    /// Group names, in order.
    pub names: Vec<String>,
    /// The group of each input.
    pub of_input: Vec<usize>,
}

impl Groups {
    /// Groups from one label per input; groups are numbered by first appearance (as SALib
    /// numbers them).
    pub fn from_labels(labels: &[String]) -> Groups {
        let mut names: Vec<String> = Vec::new();
        let of_input = labels
            .iter()
            .map(|l| match names.iter().position(|n| n == l) {
                Some(g) => g,
                None => {
                    names.push(l.clone());
                    names.len() - 1
                }
            })
            .collect();
        Groups { names, of_input }
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The inputs of group `g`.
    pub fn members(&self, g: usize) -> Vec<usize> {
        (0..self.of_input.len())
            .filter(|&i| self.of_input[i] == g)
            .collect()
    }
}

/// The Saltelli design with grouped cross blocks (see the module documentation).
#[derive(Debug, Clone)]
pub struct GroupedSaltelli {
    base: SaltelliDesign,
    groups: Groups,
    second_order: bool,
}

impl GroupedSaltelli {
    /// `n` base rows over `groups.of_input.len()` inputs; errors as [`SaltelliDesign::new`].
    pub fn new(n: u64, groups: Groups, second_order: bool, seed: u64) -> Result<Self, String> {
        let base = SaltelliDesign::new(n, groups.of_input.len(), false, seed)
            .map_err(|e| e.to_string())?;
        Ok(GroupedSaltelli {
            base,
            groups,
            second_order,
        })
    }

    /// Rows per base point: `G + 2`, or `2G + 2` with second order.
    pub fn rows_per_base(&self) -> u64 {
        let g = self.groups.len() as u64;
        if self.second_order { 2 * g + 2 } else { g + 2 }
    }
}

impl Design for GroupedSaltelli {
    fn len(&self) -> u64 {
        self.base.base_rows() * self.rows_per_base()
    }
    fn dim(&self) -> usize {
        self.groups.of_input.len()
    }
    fn point(&self, index: u64, out: &mut [f64]) {
        assert!(
            index < self.len(),
            "grouped saltelli: row {index} out of range"
        );
        let j = index / self.rows_per_base();
        let block = self.block(index);
        let d = self.dim();
        let mut a = vec![0.0; d];
        let mut b = vec![0.0; d];
        self.base.point(self.base.index_of(j, Block::A), &mut a);
        self.base.point(self.base.index_of(j, Block::B), &mut b);
        for (c, x) in out.iter_mut().enumerate() {
            let in_g = |g: u32| self.groups.of_input[c] == g as usize;
            let from_b = match block {
                Block::A => false,
                Block::B => true,
                Block::AB(g) => in_g(g),
                Block::BA(g) => !in_g(g),
                _ => unreachable!("saltelli rows are A, B, AB or BA"),
            };
            *x = if from_b { b[c] } else { a[c] };
        }
    }
    fn block(&self, index: u64) -> Block {
        let step = self.rows_per_base();
        let k = index % step;
        let g = self.groups.len() as u64;
        if k == 0 {
            Block::A
        } else if k == step - 1 {
            Block::B
        } else if k <= g {
            Block::AB((k - 1) as u32)
        } else {
            Block::BA((k - 1 - g) as u32)
        }
    }
    fn name(&self) -> &'static str {
        "saltelli"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_number_by_first_appearance() {
        let g = Groups::from_labels(&["b".into(), "a".into(), "b".into(), "c".into()]);
        assert_eq!(g.names, vec!["b", "a", "c"]);
        assert_eq!(g.of_input, vec![0, 1, 0, 2]);
        assert_eq!(g.members(0), vec![0, 2]);
    }

    #[test]
    fn cross_blocks_move_whole_groups() {
        let groups = Groups::from_labels(&["s".into(), "w".into(), "s".into()]);
        let gd = GroupedSaltelli::new(8, groups, true, 3).unwrap();
        let plain = SaltelliDesign::new(8, 3, false, 3).unwrap();
        assert_eq!(gd.len(), 8 * 6);
        let (mut x, mut a, mut b) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
        for j in 0..8 {
            plain.point(plain.index_of(j, Block::A), &mut a);
            plain.point(plain.index_of(j, Block::B), &mut b);
            gd.point(j * 6, &mut x);
            assert_eq!(x, a);
            gd.point(j * 6 + 5, &mut x);
            assert_eq!(x, b);
            gd.point(j * 6 + 1, &mut x); // AB_0: s (inputs 0 and 2) from B
            assert_eq!(x, vec![b[0], a[1], b[2]]);
            gd.point(j * 6 + 2, &mut x); // AB_1: w from B
            assert_eq!(x, vec![a[0], b[1], a[2]]);
            gd.point(j * 6 + 3, &mut x); // BA_0: B with s from A
            assert_eq!(x, vec![a[0], b[1], a[2]]);
            assert_eq!(gd.block(j * 6 + 4), Block::BA(1));
        }
    }
}
