//! Tabular file formats chosen by extension (`.parquet`, `.csv`, `.npy`): decoding a file's
//! bytes into named numeric columns and encoding columns back, for the files users bring
//! (an external model's outputs, a design made by another tool, a data column) and the
//! designs `grouser sample` writes. CSV and Parquet through polars, NumPy's `.npy` through
//! npyz. No file system access: callers read and write the bytes (study files through
//! `study::read_bytes`, outputs atomically through `output::files`).

use polars_core::prelude::*;
use polars_io::prelude::*;
use std::io::Cursor;
use std::path::Path;

/// A table file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Parquet,
    Csv,
    /// NumPy `.npy`: a 1-D or 2-D numeric array, columns by position.
    Npy,
}

impl Format {
    /// The format of `path`, from its extension (case-insensitive); `Err` names the file and
    /// the extensions grouser reads.
    pub fn of(path: &Path) -> Result<Format, String> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "parquet" | "pq" => Ok(Format::Parquet),
            "csv" => Ok(Format::Csv),
            "npy" => Ok(Format::Npy),
            _ => Err(format!(
                "{}: cannot tell the format from {}: name the file *.parquet, *.csv or *.npy",
                path.display(),
                if ext.is_empty() {
                    "a name without extension".to_string()
                } else {
                    format!("the extension `.{ext}`")
                }
            )),
        }
    }
}

/// A 2-D array of f64 in row-major order, as `.npy` holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Array2 {
    pub rows: usize,
    pub cols: usize,
    /// `rows * cols` values, row by row.
    pub data: Vec<f64>,
    /// Whether the file held a 1-D array (one column).
    pub one_d: bool,
}

impl Array2 {
    /// Column `j` as a vector.
    pub fn column(&self, j: usize) -> Vec<f64> {
        (0..self.rows)
            .map(|i| self.data[i * self.cols + j])
            .collect()
    }
}

/// Decode a `.npy` file: a 1-D array (one column) or a 2-D array of float64, float32,
/// int64 or int32 (integers beyond 2^53 refused), C or Fortran order.
pub fn decode_npy(bytes: &[u8]) -> Result<Array2, String> {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| format!("not a NumPy .npy file: {e}"))?;
    let shape: Vec<u64> = npy.shape().to_vec();
    let (rows, cols, one_d) = match shape[..] {
        [n] => (n as usize, 1, true),
        [n, k] => (n as usize, k as usize, false),
        _ => {
            return Err(format!(
                "the array has shape {shape:?}: grouser reads 1-D (one column) or 2-D (rows x columns) arrays"
            ));
        }
    };
    let order = npy.order();
    let ty = match npy.dtype() {
        npyz::DType::Plain(t) => t.to_string(),
        other => {
            return Err(format!(
                "the array's dtype is {}: save a plain numeric array (e.g. np.save(f, x.astype(np.float64)))",
                other.descr()
            ));
        }
    };
    let flat: Vec<f64> = match ty.trim_start_matches(['<', '>', '|', '=']) {
        "f8" => npy.into_vec::<f64>().map_err(|e| e.to_string())?,
        "f4" => npy
            .into_vec::<f32>()
            .map_err(|e| e.to_string())?
            .into_iter()
            .map(f64::from)
            .collect(),
        "i4" => npy
            .into_vec::<i32>()
            .map_err(|e| e.to_string())?
            .into_iter()
            .map(f64::from)
            .collect(),
        "i8" => {
            let v = npy.into_vec::<i64>().map_err(|e| e.to_string())?;
            if let Some(x) = v.iter().find(|x| x.unsigned_abs() > 1u64 << 53) {
                return Err(format!(
                    "the int64 array holds {x}, beyond 2^53, which f64 cannot represent exactly: save it as float64"
                ));
            }
            v.into_iter().map(|x| x as f64).collect()
        }
        _ => {
            return Err(format!(
                "the array's dtype is `{ty}`: grouser reads float64, float32, int64 and int32 arrays"
            ));
        }
    };
    if flat.len() != rows * cols {
        return Err(format!(
            "the array holds {} values for shape {shape:?}: the file is truncated",
            flat.len()
        ));
    }
    let data = match order {
        npyz::Order::C => flat,
        npyz::Order::Fortran => {
            let mut d = vec![0.0; rows * cols];
            for j in 0..cols {
                for i in 0..rows {
                    d[i * cols + j] = flat[j * rows + i];
                }
            }
            d
        }
    };
    Ok(Array2 {
        rows,
        cols,
        data,
        one_d,
    })
}

/// Encode a 2-D float64 array (`rows * cols` values, row by row) as `.npy` (C order).
pub fn encode_npy(rows: usize, cols: usize, data: &[f64]) -> Vec<u8> {
    use npyz::WriterBuilder;
    let mut out = Vec::new();
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&[rows as u64, cols as u64])
        .writer(&mut out)
        .begin_nd()
        .expect("writing .npy into memory cannot fail");
    w.extend(data.iter().copied())
        .expect("writing .npy into memory cannot fail");
    w.finish().expect("writing .npy into memory cannot fail");
    out
}

/// Decode a CSV file with a header line (comma-separated; lines starting with `#` are
/// comments; every column's type is inferred from all its rows).
pub fn decode_csv(bytes: Vec<u8>) -> Result<DataFrame, String> {
    CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(None)
        .map_parse_options(|o| o.with_comment_prefix(Some("#")))
        .into_reader_with_file_handle(Cursor::new(bytes))
        .finish()
        .map_err(|e| format!("not a readable CSV file: {e}"))
}

/// Encode a frame as CSV with a header line; floats are written with the shortest
/// representation that reads back to the same f64.
pub fn encode_csv(df: &mut DataFrame) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    CsvWriter::new(&mut out)
        .include_header(true)
        .finish(df)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// Decode a Parquet file.
pub fn decode_parquet(bytes: Vec<u8>) -> Result<DataFrame, String> {
    ParquetReader::new(Cursor::new(bytes))
        .finish()
        .map_err(|e| format!("not a readable Parquet file: {e}"))
}

/// One numeric column of a CSV or Parquet file, as f64 (nulls refused).
pub fn column_of(path: &Path, bytes: Vec<u8>, column: &str) -> Result<Vec<f64>, String> {
    let df = match Format::of(path)? {
        Format::Csv => decode_csv(bytes),
        Format::Parquet => decode_parquet(bytes),
        Format::Npy => {
            return Err(format!(
                "{}: a data column is read from a CSV or Parquet file, by name: save the values with a header",
                path.display()
            ));
        }
    }
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let c = df.column(column).map_err(|_| {
        format!(
            "{} has no column `{column}`: its columns are {}",
            path.display(),
            names.join(", ")
        )
    })?;
    if !c.dtype().is_primitive_numeric() {
        return Err(format!(
            "{}: column `{column}` is {}, not numbers",
            path.display(),
            c.dtype()
        ));
    }
    let f = c.cast(&DataType::Float64).map_err(|e| e.to_string())?;
    let v: Vec<Option<f64>> = f.f64().map_err(|e| e.to_string())?.iter().collect();
    if let Some(i) = v.iter().position(|x| x.is_none()) {
        return Err(format!(
            "{}: column `{column}` has an empty value in data row {}: remove the row or fill it",
            path.display(),
            i + 1
        ));
    }
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_by_extension() {
        assert_eq!(Format::of(Path::new("a/b.PARQUET")), Ok(Format::Parquet));
        assert_eq!(Format::of(Path::new("b.csv")), Ok(Format::Csv));
        assert_eq!(Format::of(Path::new("b.npy")), Ok(Format::Npy));
        let e = Format::of(Path::new("out/y.txt")).unwrap_err();
        assert!(e.starts_with("out/y.txt: cannot tell the format from the extension `.txt`"));
        let e = Format::of(Path::new("y")).unwrap_err();
        assert!(e.contains("a name without extension"), "{e}");
    }

    #[test]
    fn npy_round_trips_exactly() {
        let data: Vec<f64> = (0..12).map(|i| (i as f64).sqrt() * 1e-7 + 0.1).collect();
        let bytes = encode_npy(4, 3, &data);
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        let a = decode_npy(&bytes).unwrap();
        assert_eq!((a.rows, a.cols, a.one_d), (4, 3, false));
        assert_eq!(a.data, data);
        assert_eq!(a.column(1), vec![data[1], data[4], data[7], data[10]]);
        assert!(
            decode_npy(b"not npy")
                .unwrap_err()
                .starts_with("not a NumPy")
        );
        assert!(decode_npy(&bytes[..bytes.len() - 8]).is_err());
    }

    #[test]
    fn csv_round_trips_floats_exactly() {
        let x = vec![
            0.1,
            1.0 / 3.0,
            -2.5e-300,
            6.02214076e23,
            std::f64::consts::PI,
        ];
        let mut df = DataFrame::new(
            x.len(),
            vec![
                Column::new("sample".into(), (0u64..5).collect::<Vec<_>>()),
                Column::new("x".into(), x.clone()),
            ],
        )
        .unwrap();
        let bytes = encode_csv(&mut df).unwrap();
        let back = decode_csv(bytes.clone()).unwrap();
        let got: Vec<f64> = back
            .column("x")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        assert_eq!(got, x, "{}", String::from_utf8_lossy(&bytes));
        let p = Path::new("d.csv");
        assert_eq!(column_of(p, bytes.clone(), "x").unwrap(), x);
        let e = column_of(p, bytes, "y").unwrap_err();
        assert!(
            e.contains("no column `y`: its columns are sample, x"),
            "{e}"
        );
        let e = column_of(p, b"a,b\n1,\n2,3\n".to_vec(), "b").unwrap_err();
        assert!(e.contains("empty value in data row 1"), "{e}");
    }
}
