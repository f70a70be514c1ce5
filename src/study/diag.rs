//! Diagnostics for TOML inputs (study files and parameter-set files): every problem with
//! file:line:column, the dotted key, what is wrong and what would fix it, collected so
//! that a file's problems are all reported at once; and a small walker over spanned TOML
//! tables that records which keys were read, so unknown keys are errors.

use std::borrow::Cow;
use std::collections::BTreeSet;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// One problem in an input file.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    pub file: PathBuf,
    pub line: usize,
    pub column: usize,
    /// Dotted key (`vary.w_w.sd`), or empty for file-level problems.
    pub key: String,
    pub message: String,
    /// What would fix it.
    pub help: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: ", self.file.display(), self.line, self.column)?;
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        write!(f, "{}", self.message)?;
        if !self.help.is_empty() {
            write!(f, "\n  help: {}", self.help)?;
        }
        Ok(())
    }
}

/// All problems found in one or more files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "error: {d}")?;
        }
        let n = self.0.len();
        write!(f, "\n{n} problem{} found", if n == 1 { "" } else { "s" })
    }
}

/// Collects diagnostics for one source file.
pub struct Source<'s> {
    pub file: PathBuf,
    pub text: &'s str,
    pub diags: Vec<Diagnostic>,
}

impl<'s> Source<'s> {
    pub fn new(file: &Path, text: &'s str) -> Source<'s> {
        Source {
            file: file.to_path_buf(),
            text,
            diags: Vec::new(),
        }
    }

    /// 1-based line and column of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map(|p| p + 1).unwrap_or(0);
        (line, before[line_start..].chars().count() + 1)
    }

    pub fn error(
        &mut self,
        span: Range<usize>,
        key: &str,
        message: impl Into<String>,
        help: impl Into<String>,
    ) {
        let (line, column) = self.line_col(span.start);
        self.diags.push(Diagnostic {
            file: self.file.clone(),
            line,
            column,
            key: key.to_string(),
            message: message.into(),
            help: help.into(),
        });
    }

    /// Parse the text into a spanned table, reporting syntax errors.
    pub fn parse(&mut self) -> Option<Spanned<DeTable<'s>>> {
        let (table, errors) = DeTable::parse_recoverable(self.text);
        let had_errors = !errors.is_empty();
        for e in errors {
            let span = e.span().unwrap_or(0..0);
            let msg = e.message().trim().to_string();
            self.error(
                span,
                "",
                format!("TOML syntax error: {msg}"),
                "fix the TOML syntax at this position",
            );
        }
        (!had_errors).then_some(table)
    }
}

/// A TOML value with its span and dotted path.
#[derive(Clone, Copy)]
pub struct Item<'a, 's> {
    pub path: &'a str,
    pub value: &'a Spanned<DeValue<'s>>,
}

/// The kind of a TOML value, for type errors.
pub fn kind(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a datetime",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// The value of a TOML integer, wide enough for every u64 and i64 (`None`: out of range
/// even for i128, or malformed).
pub fn integer(v: &DeValue<'_>) -> Option<i128> {
    let DeValue::Integer(i) = v else {
        return None;
    };
    let s: String = i.as_str().chars().filter(|c| *c != '_').collect();
    let (neg, digits) = match s.strip_prefix('-') {
        Some(d) => (true, d.to_string()),
        None => (false, s.trim_start_matches('+').to_string()),
    };
    let digits = digits
        .trim_start_matches("0x")
        .trim_start_matches("0o")
        .trim_start_matches("0b")
        .to_string();
    i128::from_str_radix(&digits, i.radix())
        .ok()
        .map(|v| if neg { -v } else { v })
}

/// Numeric value of an integer or float.
pub fn number(v: &DeValue<'_>) -> Option<f64> {
    match v {
        DeValue::Integer(_) => integer(v).map(|x| x as f64),
        DeValue::Float(f) => {
            let s: String = f.as_str().chars().filter(|c| *c != '_').collect();
            match s.as_str() {
                "inf" | "+inf" => Some(f64::INFINITY),
                "-inf" => Some(f64::NEG_INFINITY),
                "nan" | "+nan" | "-nan" => Some(f64::NAN),
                s => s.parse().ok(),
            }
        }
        _ => None,
    }
}

/// Why a TOML value is not a non-negative 64-bit integer (`Ok` if it is one).
pub fn as_unsigned(v: &DeValue<'_>) -> Result<u64, String> {
    match (v, integer(v), number(v)) {
        (DeValue::Integer(_), Some(x), _) if x < 0 => {
            Err(format!("expected a non-negative integer, found {x}"))
        }
        (DeValue::Integer(_), Some(x), _) => u64::try_from(x).map_err(|_| {
            format!("{x} is larger than the largest integer grouser reads, 18446744073709551615 (2^64 - 1)")
        }),
        (DeValue::Integer(_), None, _) => Err(
            "expected a non-negative integer, found an integer beyond 2^64".to_string(),
        ),
        (DeValue::Float(_), _, Some(x)) if x.is_finite() && x.fract() == 0.0 && x >= 0.0 => Err(
            format!(
                "expected a non-negative integer, found the float {x:e}: write it as an integer{}",
                if x < 1e20 { format!(", {}", x as u64) } else { String::new() }
            ),
        ),
        (_, _, Some(x)) => Err(format!("expected a non-negative integer, found {x}")),
        (other, _, None) => Err(format!(
            "expected a non-negative integer, found {}",
            kind(other)
        )),
    }
}

/// A table being read: records which keys were used, so that `finish` reports the rest.
pub struct Table<'a, 's> {
    pub path: String,
    pub span: Range<usize>,
    pub table: &'a DeTable<'s>,
    used: BTreeSet<String>,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

impl<'a, 's> Table<'a, 's> {
    pub fn new(path: &str, span: Range<usize>, table: &'a DeTable<'s>) -> Self {
        Table {
            path: path.to_string(),
            span,
            table,
            used: BTreeSet::new(),
        }
    }

    pub fn key_path(&self, key: &str) -> String {
        join(&self.path, key)
    }

    /// The raw value of `key`, marking it used.
    pub fn raw(&mut self, key: &str) -> Option<&'a Spanned<DeValue<'s>>> {
        let (k, v) = self.table.get_key_value(key)?;
        self.used.insert(k.get_ref().to_string());
        Some(v)
    }

    /// Keys in file order (the parsed table is sorted by key; the spans restore the order
    /// the user wrote, which is the order of `[vary]`'s inputs, `[derived]` and `fit.*`).
    pub fn keys(&self) -> Vec<(String, Range<usize>)> {
        let mut keys: Vec<(String, Range<usize>)> = self
            .table
            .iter()
            .map(|(k, _)| (k.get_ref().to_string(), k.span()))
            .collect();
        keys.sort_by_key(|(_, span)| (span.start, span.end));
        keys
    }

    pub fn mark_used(&mut self, key: &str) {
        self.used.insert(key.to_string());
    }

    /// A string value.
    pub fn string(&mut self, src: &mut Source<'_>, key: &str) -> Option<(String, Range<usize>)> {
        let v = self.raw(key)?;
        match v.get_ref() {
            DeValue::String(s) => Some((s.to_string(), v.span())),
            other => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected a string, found {}", kind(other)),
                    "quote the value",
                );
                None
            }
        }
    }

    /// A number (integer or float).
    pub fn number(&mut self, src: &mut Source<'_>, key: &str) -> Option<(f64, Range<usize>)> {
        let v = self.raw(key)?;
        match number(v.get_ref()) {
            Some(x) if x.is_finite() => Some((x, v.span())),
            Some(x) => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected a finite number, found {x}"),
                    "give a finite number",
                );
                None
            }
            None => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected a number, found {}", kind(v.get_ref())),
                    "give a number such as 0.5",
                );
                None
            }
        }
    }

    /// A non-negative integer (up to 2^64 - 1).
    pub fn unsigned(&mut self, src: &mut Source<'_>, key: &str) -> Option<(u64, Range<usize>)> {
        let v = self.raw(key)?;
        match as_unsigned(v.get_ref()) {
            Ok(x) => Some((x, v.span())),
            Err(msg) => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    msg,
                    "give a whole number such as 1024",
                );
                None
            }
        }
    }

    /// An array of non-negative integers.
    pub fn unsigneds(
        &mut self,
        src: &mut Source<'_>,
        key: &str,
    ) -> Option<Vec<(u64, Range<usize>)>> {
        let (arr, _) = self.array(src, key)?;
        let path = self.key_path(key);
        let mut out = Vec::new();
        for v in arr {
            match as_unsigned(v.get_ref()) {
                Ok(x) => out.push((x, v.span())),
                Err(msg) => src.error(v.span(), &path, msg, "give whole numbers such as 11"),
            }
        }
        Some(out)
    }

    pub fn boolean(&mut self, src: &mut Source<'_>, key: &str) -> Option<(bool, Range<usize>)> {
        let v = self.raw(key)?;
        match v.get_ref() {
            DeValue::Boolean(b) => Some((*b, v.span())),
            other => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected true or false, found {}", kind(other)),
                    "write true or false (unquoted)",
                );
                None
            }
        }
    }

    /// A sub-table.
    pub fn table(&mut self, src: &mut Source<'_>, key: &str) -> Option<Table<'a, 's>> {
        let v = self.raw(key)?;
        match v.get_ref() {
            DeValue::Table(t) => Some(Table::new(&self.key_path(key), v.span(), t)),
            other => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected a table, found {}", kind(other)),
                    format!(
                        "write a [{}] section or an inline table {{ ... }}",
                        self.key_path(key)
                    ),
                );
                None
            }
        }
    }

    /// An array of values.
    pub fn array(
        &mut self,
        src: &mut Source<'_>,
        key: &str,
    ) -> Option<(&'a [Spanned<DeValue<'s>>], Range<usize>)> {
        let v = self.raw(key)?;
        match v.get_ref() {
            DeValue::Array(a) => Some((&a[..], v.span())),
            other => {
                src.error(
                    v.span(),
                    &self.key_path(key),
                    format!("expected an array, found {}", kind(other)),
                    "write a list such as [\"a\", \"b\"]",
                );
                None
            }
        }
    }

    /// An array of strings.
    pub fn strings(
        &mut self,
        src: &mut Source<'_>,
        key: &str,
    ) -> Option<Vec<(String, Range<usize>)>> {
        let (arr, _) = self.array(src, key)?;
        let path = self.key_path(key);
        let mut out = Vec::new();
        for v in arr {
            match v.get_ref() {
                DeValue::String(s) => out.push((s.to_string(), v.span())),
                other => src.error(
                    v.span(),
                    &path,
                    format!("expected a string, found {}", kind(other)),
                    "quote each entry",
                ),
            }
        }
        Some(out)
    }

    /// An array of numbers.
    pub fn numbers(&mut self, src: &mut Source<'_>, key: &str) -> Option<Vec<(f64, Range<usize>)>> {
        let (arr, _) = self.array(src, key)?;
        let path = self.key_path(key);
        let mut out = Vec::new();
        for v in arr {
            match number(v.get_ref()) {
                Some(x) if x.is_finite() => out.push((x, v.span())),
                _ => src.error(
                    v.span(),
                    &path,
                    format!("expected a finite number, found {}", kind(v.get_ref())),
                    "give numbers only",
                ),
            }
        }
        Some(out)
    }

    /// Report keys that were not read. `known` lists the keys this table accepts, for
    /// "did you mean" hints.
    pub fn finish(&self, src: &mut Source<'_>, known: &[&str]) {
        for (k, v) in self.table.iter() {
            let name: Cow<'_, str> = Cow::Borrowed(k.get_ref().as_ref());
            if self.used.contains(name.as_ref()) {
                continue;
            }
            let _ = v;
            let hint = known
                .iter()
                .map(|c| {
                    (
                        *c,
                        crate::params::edit_distance(&name.to_lowercase(), &c.to_lowercase()),
                    )
                })
                .filter(|(_, d)| *d <= 2)
                .min_by_key(|(_, d)| *d)
                .map(|(c, _)| format!("did you mean `{c}`? "))
                .unwrap_or_default();
            let accepted = if known.is_empty() {
                String::new()
            } else {
                format!("accepted keys here: {}", known.join(", "))
            };
            src.error(
                k.span(),
                &join(&self.path, &name),
                format!("unknown key `{name}`"),
                format!("{hint}{accepted}"),
            );
        }
    }
}
