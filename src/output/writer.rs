//! Parquet files written row group by row group: `TableWriter` (polars' page encoding
//! column by column, with constant columns' pages reused and plain doubles' min/max
//! statistics from one vectorised pass) and `Columns`, the arrays of one row group.

use super::arrow_schema_pairs;
use super::files::{TempFile, io_at};
use polars_arrow::array::{Array, DictionaryArray, PrimitiveArray, Utf8ViewArray};
use polars_arrow::bitmap::Bitmap;
use polars_arrow::datatypes::{ArrowDataType, ArrowSchema, IntegerType};

use polars_core::prelude::PolarsError;
use polars_core::prelude::{DataType, PlSmallStr, Schema, SchemaExt};
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::page::{DataPage, DataPageHeader};
use polars_parquet::write::{
    CompressionOptions, Compressor, DynIter, DynStreamingIterator, Encoding,
    FallibleStreamingIterator, FileWriter, KeyValue, Page, StatisticsOptions, Version,
    WriteOptions, array_to_columns,
};
use std::borrow::Cow;
use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One Parquet file written row group by row group through polars' Parquet writer, with
/// the encoding of every column chosen per row group by the caller.
pub(crate) struct TableWriter {
    file: FileWriter<TempFile>,
    schema: Arc<ArrowSchema>,
    options: WriteOptions,
    kv: Option<Vec<KeyValue>>,
    path: PathBuf,
    /// The encoded pages of the constant columns, by (column, value, rows): every full
    /// row group of a constant column has the same pages, so its array is built and
    /// polars encodes it once (its keys, their runs and statistics); later row groups
    /// get copies and never build theirs.
    constant_pages: HashMap<(usize, Constant, usize), Vec<Page>>,
}

impl TableWriter {
    /// A writer of `columns` (name and polars type, in order) into a temporary file for
    /// `path`. `metadata`: the key-value metadata (with the `ARROW:schema` entry carrying
    /// it, see `arrow_schema_pairs`), or `None` for polars' own schema entry only.
    /// `checkpoint`: a chunk file, hashed as it is written (`TempFile::create`) for its
    /// commit record and without column statistics (nothing reads a chunk's; the final
    /// files keep min/max and null counts per page).
    pub(crate) fn create(
        path: &Path,
        columns: &[(String, DataType)],
        metadata: Option<Vec<(String, String)>>,
        checkpoint: bool,
    ) -> io::Result<Self> {
        let schema = Schema::from_iter(
            columns
                .iter()
                .map(|(n, t)| (PlSmallStr::from(n.as_str()), t.clone())),
        );
        let kv = match metadata {
            Some(md) => Some(
                arrow_schema_pairs(&schema, md)?
                    .into_iter()
                    .map(|(key, value)| KeyValue {
                        key,
                        value: Some(value),
                    })
                    .collect(),
            ),
            None => None,
        };
        let arrow = schema.to_arrow(polars_core::prelude::CompatLevel::newest());
        let options = WriteOptions {
            statistics: if checkpoint {
                StatisticsOptions::empty()
            } else {
                StatisticsOptions::default()
            },
            version: Version::V1,
            compression: CompressionOptions::Uncompressed,
            data_page_size: None,
        };
        let tmp = if checkpoint {
            TempFile::create(path)?
        } else {
            TempFile::create_unhashed(path)?
        };
        let file = FileWriter::try_new(tmp, arrow.clone(), options)
            .map_err(|e| io_at("write", path, e))?;
        Ok(TableWriter {
            file,
            schema: Arc::new(arrow),
            options,
            kv,
            path: path.to_path_buf(),
            constant_pages: HashMap::new(),
        })
    }

    /// Write one row group of `rows` rows: one array and one encoding per column (what
    /// polars' `row_group_iter` does, with the constant columns' pages reused).
    pub(crate) fn write(&mut self, rows: usize, cols: Columns) -> io::Result<()> {
        // `RecordBatchT::try_new`'s checks, for the columns that are arrays already.
        if cols.slots.len() != self.schema.len() {
            return Err(self.error("RecordBatch requires an equal number of fields and arrays"));
        }
        if cols.slots.iter().any(|s| match s {
            Slot::Array(a) => a.len() != rows,
            Slot::Constant(_) => false,
        }) {
            return Err(
                self.error("RecordBatch requires all its arrays to have an equal number of rows")
            );
        }
        let fields = self.file.parquet_schema().fields().to_vec();
        let options = self.options;
        let mut columns = Vec::with_capacity(fields.len());
        for (i, ((slot, type_), encoding)) in cols
            .slots
            .into_iter()
            .zip(fields)
            .zip(&cols.encodings)
            .enumerate()
        {
            // polars' pages of one column (with options `o`).
            let encode = |array: Box<dyn Array>, o: WriteOptions| -> io::Result<Vec<Page>> {
                let error = |e: PolarsError| io_at("write", &self.path, e);
                let mut leaves =
                    array_to_columns(array, type_.clone(), o, encoding).map_err(error)?;
                assert_eq!(leaves.len(), 1, "flat columns: one leaf each");
                let leaf = leaves.pop().expect("one leaf");
                leaf.collect::<Result<Vec<Page>, _>>().map_err(error)
            };
            let pages = match slot {
                Slot::Constant(c) => match self.constant_pages.entry((i, c, rows)) {
                    Entry::Occupied(e) => e.get().iter().map(copy_page).collect(),
                    Entry::Vacant(e) => {
                        let array = e.key().1.array(rows);
                        e.insert(encode(array, options)?)
                            .iter()
                            .map(copy_page)
                            .collect()
                    }
                },
                Slot::Array(array) => {
                    // A plain double column without nulls or NaN: its min/max statistics
                    // from `min_max` (vectorised) instead of polars' scalar pass, the same
                    // bytes.
                    let range = (options.statistics.min_value && options.statistics.max_value)
                        .then(|| array.as_any().downcast_ref::<PrimitiveArray<f64>>())
                        .flatten()
                        .filter(|a| a.validity().is_none() && *encoding == [Encoding::Plain])
                        .and_then(|a| min_max(a.values()));
                    match range {
                        Some((lo, hi)) => {
                            let mut o = options;
                            o.statistics.min_value = false;
                            o.statistics.max_value = false;
                            let pages = encode(array.clone(), o)?;
                            match <[Page; 1]>::try_from(pages).map(|[p]| with_min_max(p, lo, hi)) {
                                Ok(Some(page)) => vec![page],
                                // More than one page, or not the page expected: polars' way.
                                _ => encode(array, options)?,
                            }
                        }
                        None => encode(array, options)?,
                    }
                }
            };
            let pages = DynIter::new(pages.into_iter().map(Ok));
            let compressed = Compressor::new(pages, options.compression, vec![])
                .map_err(|e| PolarsError::ComputeError(e.to_string().into()));
            columns.push(Ok(DynStreamingIterator::new(compressed)));
        }
        let r = self
            .file
            .write(rows as u64, DynIter::new(columns.into_iter()));
        r.map_err(|e| self.error(e))
    }

    fn error(&self, e: impl std::fmt::Display) -> io::Error {
        io_at("write", &self.path, e)
    }

    /// Write the footer; the temporary file, to be fsynced and renamed by the caller.
    pub(crate) fn end(mut self) -> io::Result<TempFile> {
        let kv = self.kv.take();
        if let Err(e) = self.file.end(kv) {
            return Err(self.error(e));
        }
        Ok(self.file.into_inner())
    }

    /// `end`, then fsync and rename into place.
    pub(super) fn commit(self) -> io::Result<()> {
        self.end()?.commit().map(|_| ())
    }
}

/// The least and greatest of `v` as the Parquet statistics give them (a zero as −0.0 and
/// +0.0), or `None` when `v` is empty or holds a NaN. Eight running lanes, so that the
/// pass vectorises (polars' own min/max of a page is a scalar chain).
fn min_max(v: &[f64]) -> Option<(f64, f64)> {
    let (mut lo, mut hi, mut nan) = ([f64::INFINITY; 8], [f64::NEG_INFINITY; 8], [false; 8]);
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            lo[l] = if c[l] < lo[l] { c[l] } else { lo[l] };
            hi[l] = if c[l] > hi[l] { c[l] } else { hi[l] };
            nan[l] |= c[l].is_nan();
        }
    }
    let rest = chunks.remainder();
    if v.is_empty() || nan.contains(&true) || rest.iter().any(|x| x.is_nan()) {
        return None;
    }
    let lo = rest.iter().chain(&lo).fold(f64::INFINITY, |m, &x| m.min(x));
    let hi = rest
        .iter()
        .chain(&hi)
        .fold(f64::NEG_INFINITY, |m, &x| m.max(x));
    Some((
        if lo == 0.0 { -0.0 } else { lo },
        if hi == 0.0 { 0.0 } else { hi },
    ))
}

/// `page` (a data page whose statistics hold no min/max) with `lo` and `hi` as its min
/// and max, as polars would have written them; `None` for any other page.
fn with_min_max(page: Page, lo: f64, hi: f64) -> Option<Page> {
    let Page::Data(mut d) = page else { return None };
    let mut header = d.header().clone();
    let DataPageHeader::V1(h) = &mut header else {
        return None;
    };
    let st = h.statistics.as_mut()?;
    if st.min_value.is_some() || st.max_value.is_some() {
        return None;
    }
    st.min_value = Some(lo.to_le_bytes().to_vec());
    st.max_value = Some(hi.to_le_bytes().to_vec());
    let rows = d.num_rows()?;
    let buffer = std::mem::take(d.buffer_mut());
    Some(Page::Data(DataPage::new(
        header,
        CowBuffer::Owned(buffer),
        d.descriptor.clone(),
        rows,
    )))
}

/// A copy of an encoded page (`Page` is not `Clone`; its two kinds are).
fn copy_page(p: &Page) -> Page {
    match p {
        Page::Data(d) => Page::Data(d.clone()),
        Page::Dict(d) => Page::Dict(d.clone()),
    }
}

/// A dictionary array of `keys` into `values` (nulls where a key is `None`).
pub(super) fn dict_str(keys: Vec<Option<u32>>, values: &[&str]) -> Box<dyn Array> {
    let keys = PrimitiveArray::<u32>::from(keys);
    let values = Utf8ViewArray::from_slice_values(values).boxed();
    let dtype = ArrowDataType::Dictionary(
        IntegerType::UInt32,
        Box::new(ArrowDataType::Utf8View),
        false,
    );
    DictionaryArray::<u32>::try_new(dtype, keys, values)
        .expect("keys index the values")
        .boxed()
}

pub(super) fn dict_f64(keys: Vec<u32>, values: Vec<f64>) -> Box<dyn Array> {
    let keys = PrimitiveArray::<u32>::from_vec(keys);
    let values = PrimitiveArray::<f64>::from_vec(values).boxed();
    let dtype =
        ArrowDataType::Dictionary(IntegerType::UInt32, Box::new(ArrowDataType::Float64), false);
    DictionaryArray::<u32>::try_new(dtype, keys, values)
        .expect("keys index the values")
        .boxed()
}

/// Labels to dictionary keys, first seen first.
#[derive(Default)]
struct Labels {
    index: HashMap<String, u32>,
    values: Vec<String>,
}

impl Labels {
    fn key(&mut self, s: &str) -> u32 {
        if let Some(&k) = self.index.get(s) {
            return k;
        }
        let k = self.values.len() as u32;
        self.values.push(s.to_string());
        self.index.insert(s.to_string(), k);
        k
    }

    fn array(&self, keys: Vec<Option<u32>>) -> Box<dyn Array> {
        let v: Vec<&str> = self.values.iter().map(String::as_str).collect();
        dict_str(keys, &v)
    }
}

/// A column of one row group holding one value in every row, built into its array only
/// when the writer has not encoded the same column before (`TableWriter::write`).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) enum Constant {
    /// A double (its bits): a one-entry dictionary.
    F64(u64),
    /// A label, or null in every row: a string dictionary of that label (none for nulls).
    Label(Option<String>),
}

impl Constant {
    /// The array of `rows` rows: the array the eager columns would hold
    /// (`Columns::f64s` of equal values, `Columns::labels` of equal labels).
    fn array(&self, rows: usize) -> Box<dyn Array> {
        match self {
            Constant::F64(bits) => dict_f64(vec![0; rows], vec![f64::from_bits(*bits)]),
            Constant::Label(Some(s)) => dict_str(vec![Some(0); rows], &[s]),
            Constant::Label(None) => dict_str(vec![None; rows], &[]),
        }
    }
}

/// One column of a row group: its array, or the value of a constant column.
enum Slot {
    Array(Box<dyn Array>),
    Constant(Constant),
}

/// The arrays and encodings of one row group, column by column.
#[derive(Default)]
pub(crate) struct Columns {
    slots: Vec<Slot>,
    encodings: Vec<Vec<Encoding>>,
}

impl Columns {
    pub(super) fn push(&mut self, a: Box<dyn Array>, e: Encoding) {
        self.slots.push(Slot::Array(a));
        self.encodings.push(vec![e]);
    }

    /// Consecutive sample ids, delta-encoded (a few bytes per page).
    pub(super) fn ids(&mut self, ids: Vec<u64>) {
        self.push(
            PrimitiveArray::<u64>::from_vec(ids).boxed(),
            Encoding::DeltaBinaryPacked,
        );
    }

    /// A column of one value: a one-entry dictionary.
    pub(super) fn constant(&mut self, v: f64) {
        self.slots.push(Slot::Constant(Constant::F64(v.to_bits())));
        self.encodings.push(vec![Encoding::RleDictionary]);
    }

    /// A column of one label in every row (`None`: null in every row), as `labels` would
    /// write it.
    pub(super) fn constant_label(&mut self, s: Option<&str>) {
        self.slots
            .push(Slot::Constant(Constant::Label(s.map(str::to_string))));
        self.encodings.push(vec![Encoding::RleDictionary]);
    }

    /// Doubles: plain, or a one-entry dictionary when every value is the same (an output
    /// the varied inputs do not move; found at the first differing value otherwise).
    /// An owned column becomes the array without a copy.
    pub(super) fn f64s(&mut self, v: Cow<[f64]>) {
        match v.first() {
            Some(&f) if v.iter().all(|x| x.to_bits() == f.to_bits()) => self.constant(f),
            _ => self.push(
                PrimitiveArray::<f64>::from_vec(v.into_owned()).boxed(),
                Encoding::Plain,
            ),
        }
    }

    /// Doubles with nulls where `valid` (the rows that did not fail) is unset; a
    /// one-entry dictionary when no row failed and every value is the same.
    pub(super) fn opt_f64s(&mut self, v: Cow<[f64]>, valid: Option<&Bitmap>) {
        if valid.is_none() {
            return self.f64s(v);
        }
        let values = v.into_owned().into();
        let array = PrimitiveArray::<f64>::new(ArrowDataType::Float64, values, valid.cloned());
        self.push(array.boxed(), Encoding::Plain);
    }

    /// Labels (`None`: null) as a string dictionary of the labels in order of first
    /// appearance; a column of one label (or of nulls only) goes as `constant_label`.
    pub(super) fn labels<'s>(&mut self, v: impl Iterator<Item = Option<&'s str>> + Clone) {
        // The same `&'static str` label in every row is the common case: its pointer
        // first, the bytes only where the pointers differ.
        let same = |a: Option<&str>, b: Option<&str>| match (a, b) {
            (Some(a), Some(b)) => std::ptr::eq(a, b) || a == b,
            (a, b) => a.is_none() && b.is_none(),
        };
        let mut all = v.clone();
        if let Some(first) = all.next()
            && all.all(|s| same(s, first))
        {
            return self.constant_label(first);
        }
        self.push(label_array(v), Encoding::RleDictionary);
    }

    /// Every column as its array, with its encodings (for polars' own writer, in tests).
    #[cfg(test)]
    fn into_arrays(self, rows: usize) -> (Vec<Box<dyn Array>>, Vec<Vec<Encoding>>) {
        let arrays = (self.slots.into_iter())
            .map(|s| match s {
                Slot::Array(a) => a,
                Slot::Constant(c) => c.array(rows),
            })
            .collect();
        (arrays, self.encodings)
    }
}

/// Labels (`None`: null) as a string dictionary of the labels in order of first
/// appearance.
fn label_array<'s>(v: impl Iterator<Item = Option<&'s str>>) -> Box<dyn Array> {
    let mut l = Labels::default();
    // Runs of one label (most rows are "ok") skip the map.
    let mut last: Option<(&str, u32)> = None;
    let keys = v
        .map(|s| {
            let s = s?;
            match last {
                Some((ls, k)) if ls == s => Some(k),
                _ => {
                    let k = l.key(s);
                    last = Some((s, k));
                    Some(k)
                }
            }
        })
        .collect();
    l.array(keys)
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars_arrow::record_batch::RecordBatchT;
    use polars_parquet::write::row_group_iter;

    #[test]
    fn min_max_is_the_parquet_statistic_or_none() {
        assert_eq!(min_max(&[]), None);
        assert_eq!(min_max(&[1.0, f64::NAN, 2.0]), None);
        // A NaN in the eight lanes or in the tail.
        let mut v: Vec<f64> = (0..19).map(f64::from).collect();
        v[3] = f64::NAN;
        assert_eq!(min_max(&v), None);
        v[3] = 3.0;
        v[17] = f64::NAN;
        assert_eq!(min_max(&v), None);
        v[17] = -4.5;
        assert_eq!(min_max(&v), Some((-4.5, 18.0)));
        let (lo, hi) = min_max(&[0.0, -0.0, 0.0]).unwrap();
        assert!(lo == 0.0 && lo.is_sign_negative() && hi == 0.0 && hi.is_sign_positive());
        assert_eq!(
            min_max(&[f64::INFINITY, -1.0, f64::NEG_INFINITY]),
            Some((f64::NEG_INFINITY, f64::INFINITY))
        );
    }

    /// One row group of the test tables: double columns (each `(values, constant)`) and
    /// label columns.
    struct Group {
        doubles: Vec<(Vec<f64>, bool)>,
        labels: Vec<Vec<Option<&'static str>>>,
    }

    /// The bytes `TableWriter` writes for `groups` row groups against those of polars' own
    /// `row_group_iter`, which encodes every page and computes its statistics itself, from
    /// arrays built eagerly (a label column always through `label_array`).
    fn both_ways(groups: &[Group]) -> (Vec<u8>, Vec<u8>) {
        let dir = std::env::temp_dir().join(format!("grouser-assembly-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let g0 = &groups[0];
        let names: Vec<(String, DataType)> = (0..g0.doubles.len())
            .map(|j| (format!("c{j}"), DataType::Float64))
            .chain((0..g0.labels.len()).map(|j| (format!("l{j}"), DataType::String)))
            .collect();
        let doubles = |g: &Group| {
            let mut c = Columns::default();
            for (v, constant) in &g.doubles {
                if *constant {
                    c.constant(v[0]);
                } else {
                    c.f64s(Cow::Borrowed(v));
                }
            }
            c
        };
        let rows = |g: &Group| g.doubles[0].0.len();
        let path = dir.join("ours.parquet");
        let mut w = TableWriter::create(&path, &names, None, false).unwrap();
        for g in groups {
            let mut c = doubles(g);
            for l in &g.labels {
                c.labels(l.iter().copied());
            }
            w.write(rows(g), c).unwrap();
        }
        w.end().unwrap().commit().unwrap();
        let ours = std::fs::read(&path).unwrap();

        let schema = Schema::from_iter(
            names
                .iter()
                .map(|(n, t)| (PlSmallStr::from(n.as_str()), t.clone())),
        );
        let arrow = schema.to_arrow(polars_core::prelude::CompatLevel::newest());
        let options = WriteOptions {
            statistics: StatisticsOptions::default(),
            version: Version::V1,
            compression: CompressionOptions::Uncompressed,
            data_page_size: None,
        };
        let mut f = FileWriter::try_new(Vec::new(), arrow.clone(), options).unwrap();
        let arrow = Arc::new(arrow);
        for g in groups {
            let mut c = doubles(g);
            for l in &g.labels {
                c.push(label_array(l.iter().copied()), Encoding::RleDictionary);
            }
            let (arrays, encodings) = c.into_arrays(rows(g));
            let batch = RecordBatchT::try_new(rows(g), arrow.clone(), arrays).unwrap();
            let fields = f.parquet_schema().fields().to_vec();
            let rg = row_group_iter(batch, encodings.into(), fields, options);
            f.write(rows(g) as u64, rg).unwrap();
        }
        f.end(None).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        (ours, f.into_inner())
    }

    #[test]
    fn reused_pages_and_vectorised_statistics_give_polars_bytes() {
        let n = 1003; // not a multiple of the eight lanes
        let mixed: Vec<f64> = (0..n)
            .map(|i| match i % 7 {
                0 => -0.0,
                1 => 0.0,
                2 => f64::INFINITY,
                3 => -(i as f64) * 1e-3,
                _ => (i as f64).sin() * 1e300,
            })
            .collect();
        let zeros: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 0.0 } else { -0.0 })
            .collect();
        let mut with_nan = mixed.clone();
        with_nan[500] = f64::NAN;
        let mixed_labels: Vec<Option<&str>> = (0..n)
            .map(|i| match i % 5 {
                0 => None,
                1 | 2 => Some("ok"),
                _ => Some("non_finite"),
            })
            .collect();
        let group = |k: usize| Group {
            doubles: vec![
                (mixed.iter().map(|x| x + k as f64).collect(), false),
                (zeros.clone(), false),
                (with_nan.clone(), false),
                (vec![0.25; n], true),
                (vec![-0.0; n], true),
            ],
            // One label, nulls only, and a mix: the first two become constant columns
            // whose pages later row groups reuse; the second row group's first column
            // holds another label, so its pages are encoded anew.
            labels: vec![
                vec![Some(if k == 1 { "derived_error" } else { "ok" }); n],
                vec![None; n],
                mixed_labels.clone(),
            ],
        };
        // Row groups with the constant columns' pages reused, and a shorter one.
        let mut last = group(2);
        for (v, _) in &mut last.doubles {
            v.truncate(17);
        }
        for l in &mut last.labels {
            l.truncate(17);
        }
        let (ours, polars) = both_ways(&[group(0), group(1), group(0), last]);
        assert!(ours == polars, "the files differ");
    }
}
