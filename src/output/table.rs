//! A result table read back as plain Rust columns (strings, floats, booleans) with its
//! key-value metadata, so that readers outside this module (the report) never see polars.

use super::{pl, read, read_metadata};
use polars_core::prelude::*;
use std::io;
use std::path::Path;

/// One column of a [`Table`].
#[derive(Debug, Clone, PartialEq)]
pub enum Col {
    Str(Vec<Option<String>>),
    /// Every numeric column, cast to float64 (nulls kept as `None`).
    Num(Vec<Option<f64>>),
    Bool(Vec<Option<bool>>),
}

/// A whole Parquet file as named columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    pub rows: usize,
    pub columns: Vec<(String, Col)>,
    pub metadata: Vec<(String, String)>,
}

impl Table {
    fn col(&self, name: &str) -> Option<&Col> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// Whether the table has a column of this name.
    pub fn has(&self, name: &str) -> bool {
        self.col(name).is_some()
    }

    /// A string column (`None` if absent or not strings).
    pub fn strs(&self, name: &str) -> Option<&[Option<String>]> {
        match self.col(name)? {
            Col::Str(v) => Some(v),
            _ => None,
        }
    }

    /// The string at `row` of column `name`, or "" when null or absent.
    pub fn str_at(&self, name: &str, row: usize) -> &str {
        self.strs(name)
            .and_then(|v| v.get(row))
            .and_then(|s| s.as_deref())
            .unwrap_or("")
    }

    /// A numeric column as floats (`None` if absent or not numeric).
    pub fn nums(&self, name: &str) -> Option<&[Option<f64>]> {
        match self.col(name)? {
            Col::Num(v) => Some(v),
            _ => None,
        }
    }

    /// The number at `row` of column `name`, `None` when null or absent.
    pub fn num_at(&self, name: &str, row: usize) -> Option<f64> {
        self.nums(name).and_then(|v| v.get(row).copied().flatten())
    }

    /// A boolean column.
    pub fn bools(&self, name: &str) -> Option<&[Option<bool>]> {
        match self.col(name)? {
            Col::Bool(v) => Some(v),
            _ => None,
        }
    }

    /// The value of metadata key `key`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Read a whole Parquet file as a [`Table`]: string and boolean columns as they are,
/// every numeric column cast to float64.
pub fn read_table(path: &Path) -> io::Result<Table> {
    let df = read(path)?;
    let metadata = read_metadata(path)?;
    let mut columns = Vec::with_capacity(df.width());
    for c in df.columns() {
        let name = c.name().to_string();
        let col = match c.dtype() {
            DataType::String => Col::Str(
                c.str()
                    .map_err(pl)?
                    .iter()
                    .map(|v| v.map(str::to_string))
                    .collect(),
            ),
            DataType::Boolean => Col::Bool(c.bool().map_err(pl)?.iter().collect()),
            t if t.is_primitive_numeric() => Col::Num(
                c.cast(&DataType::Float64)
                    .map_err(pl)?
                    .f64()
                    .map_err(pl)?
                    .iter()
                    .collect(),
            ),
            t => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!(
                        "{}: column `{name}` has type {t}, which a report cannot read",
                        path.display()
                    ),
                ));
            }
        };
        columns.push((name, col));
    }
    Ok(Table {
        rows: df.height(),
        columns,
        metadata,
    })
}
