//! `NAME.npz`: a figure's tidy table as NumPy arrays, one per column (docs/figures.md, "Files";
//! docs/decisions.md, "NumPy files").
//!
//! The table is the one `NAME.csv` holds (its header and cells, [`crate::experiment::Table`]).
//! Each column becomes one 1-D array named after it, in the CSV's order, typed by what its cells
//! hold, as `pandas.read_csv` types them:
//! - `int64` ([`Column::Int`]) if every cell is an integer (`-20`, `500`);
//! - else `float64` ([`Column::Float`]) if every cell is a number or empty (an empty cell, "not
//!   applicable or singular", is NaN); a number is the value the CSV's text parses to, so it is
//!   the computed `f64` bit for bit (the CSVs print the shortest representation that round-trips);
//! - else text: `<U{w}` ([`Column::Text`]), `w` the longest cell in characters (at least 1).
//!
//! The archive is a zip of `COLUMN.npy` members, stored (no compression), with fixed timestamps
//! (1980-01-01 00:00) and no extra fields, so equal tables give equal bytes: threads, shards and
//! resumes never change a byte of an `.npz`, as they never change one of a CSV.

use std::io::{Cursor, Write};
use std::path::Path;

use nfloc::NflocError;

use crate::ExperimentError;

/// One column of a table, typed.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Every cell an integer: `int64`.
    Int(Vec<i64>),
    /// Every cell a number or empty (NaN): `float64`.
    Float(Vec<f64>),
    /// Anything else: `<U{w}`.
    Text(Vec<String>),
}

impl Column {
    /// The NumPy type string of the column's array (`<i8`, `<f8`, `<U{w}`).
    pub fn descr(&self) -> String {
        match self {
            Column::Int(_) => "<i8".into(),
            Column::Float(_) => "<f8".into(),
            Column::Text(v) => format!("<U{}", text_width(v)),
        }
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        match self {
            Column::Int(v) => v.len(),
            Column::Float(v) => v.len(),
            Column::Text(v) => v.len(),
        }
    }

    /// Whether the column has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The width of a `<U{w}` array of `cells`: the longest cell in Unicode scalar values, at least 1
/// (NumPy has no `<U0` arrays that hold anything).
pub fn text_width(cells: &[String]) -> usize {
    cells.iter().map(|s| s.chars().count()).max().unwrap_or(0).max(1)
}

/// An integer cell: an optional sign and ASCII digits that fit `i64` (what `pandas.read_csv`
/// reads as an integer; `1e3`, `1.0` and `inf` are numbers but not integers).
fn int_cell(s: &str) -> Option<i64> {
    let digits = s.strip_prefix(['-', '+']).unwrap_or(s);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// A number cell (`-20`, `1.5e-3`, `inf`, `NaN`), or `NaN` for an empty cell.
fn float_cell(s: &str) -> Option<f64> {
    if s.is_empty() { Some(f64::NAN) } else { s.parse().ok() }
}

/// Types the cells of one column (the rule of the module documentation).
pub fn column(cells: &[&str]) -> Column {
    if let Some(v) = cells.iter().map(|s| int_cell(s)).collect::<Option<Vec<i64>>>() {
        return Column::Int(v);
    }
    if let Some(v) = cells.iter().map(|s| float_cell(s)).collect::<Option<Vec<f64>>>() {
        return Column::Float(v);
    }
    Column::Text(cells.iter().map(|s| (*s).to_string()).collect())
}

/// The typed columns of a table: `(name, column)` in the header's order. A record shorter than
/// the header has empty cells at its end.
pub fn columns(header: &[&str], records: &[Vec<String>]) -> Vec<(String, Column)> {
    header
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let cells: Vec<&str> = records.iter().map(|r| r.get(j).map_or("", String::as_str)).collect();
            ((*name).to_string(), column(&cells))
        })
        .collect()
}

/// The typed columns of a figure's `NAME.csv` (what its `NAME.npz` holds).
///
/// # Errors
/// [`ExperimentError::Table`] if the file cannot be read or is not a CSV table.
pub fn read_columns(csv_path: &Path) -> Result<Vec<(String, Column)>, ExperimentError> {
    let bad = |e: csv::Error| ExperimentError::Table {
        path: csv_path.display().to_string(),
        message: e.to_string(),
    };
    let mut r = csv::Reader::from_path(csv_path).map_err(bad)?;
    let header: Vec<String> = r.headers().map_err(bad)?.iter().map(str::to_string).collect();
    let records: Vec<Vec<String>> = r
        .records()
        .map(|rec| rec.map(|rec| rec.iter().map(str::to_string).collect()).map_err(bad))
        .collect::<Result<_, _>>()?;
    let names: Vec<&str> = header.iter().map(String::as_str).collect();
    Ok(columns(&names, &records))
}

fn output_err(e: impl std::fmt::Display) -> NflocError {
    NflocError::Output(format!("npz: {e}"))
}

/// One `.npy` file (format 1.0, C order, 1-D) of `rows` with type string `descr`, by npyz.
fn npy<T: npyz::Serialize + ?Sized>(
    descr: &str,
    len: usize,
    rows: impl Iterator<Item = impl std::borrow::Borrow<T>>,
) -> Result<Vec<u8>, NflocError> {
    use npyz::WriterBuilder;
    let type_str: npyz::TypeStr = descr.parse().map_err(output_err)?;
    let mut buf = Vec::new();
    let mut w = npyz::WriteOptions::<T>::new()
        .dtype(npyz::DType::Plain(type_str))
        .shape(&[len as u64])
        .writer(&mut buf)
        .begin_nd()
        .map_err(output_err)?;
    for r in rows {
        w.push(r.borrow()).map_err(output_err)?;
    }
    w.finish().map_err(output_err)?;
    Ok(buf)
}

/// The `.npy` bytes of one column.
pub fn npy_bytes(col: &Column) -> Result<Vec<u8>, NflocError> {
    let d = col.descr();
    match col {
        Column::Int(v) => npy::<i64>(&d, v.len(), v.iter()),
        Column::Float(v) => npy::<f64>(&d, v.len(), v.iter()),
        Column::Text(v) => npy::<str>(&d, v.len(), v.iter().map(String::as_str)),
    }
}

/// The bytes of an `.npz` holding `cols` (member `NAME.npy` per column, in order): stored, with
/// the fixed timestamp 1980-01-01 00:00, so equal columns give equal bytes.
///
/// # Errors
/// [`NflocError::Output`] if two columns share a name or the archive cannot be formed.
pub fn npz_bytes(cols: &[(String, Column)]) -> Result<Vec<u8>, NflocError> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644)
        .large_file(false);
    for (name, col) in cols {
        zip.start_file(format!("{name}.npy"), options).map_err(output_err)?;
        zip.write_all(&npy_bytes(col)?).map_err(output_err)?;
    }
    Ok(zip.finish().map_err(output_err)?.into_inner())
}

/// Writes `path` with the `.npz` of a table's header and records, atomically
/// (`nfloc::design::write_atomic_bytes`).
pub fn write_npz(path: &Path, header: &[&str], records: &[Vec<String>]) -> Result<(), NflocError> {
    nfloc::design::write_atomic_bytes(path, &npz_bytes(&columns(header, records))?)
}

#[cfg(test)]
mod tests {
    use std::io::Read;

    use super::*;

    /// Reads an `.npz` back with the crates (zip, then npyz): `(member name, type string, column)`.
    fn read_back(bytes: &[u8]) -> Vec<(String, String, Column)> {
        let mut z = zip::ZipArchive::new(Cursor::new(bytes)).expect("a zip archive");
        let mut out = Vec::new();
        for i in 0..z.len() {
            let mut f = z.by_index(i).expect("member");
            let name = f.name().expect("a member name").to_string();
            assert_eq!(f.compression(), zip::CompressionMethod::Stored);
            let mut data = Vec::new();
            f.read_to_end(&mut data).unwrap();
            let npy = npyz::NpyFile::new(&data[..]).expect("an npy file");
            let descr = npy.dtype().descr().trim_matches('\'').to_string();
            assert_eq!(npy.shape().len(), 1, "1-D");
            let n = npy.shape()[0] as usize;
            let col = match &descr[..2] {
                "<i" => Column::Int(npy.into_vec::<i64>().unwrap()),
                "<f" => Column::Float(npy.into_vec::<f64>().unwrap()),
                _ => Column::Text(npy.into_vec::<String>().unwrap()),
            };
            assert_eq!(col.len(), n);
            out.push((name, descr, col));
        }
        out
    }

    fn same_bits(a: &Column, b: &Column) -> bool {
        match (a, b) {
            (Column::Float(x), Column::Float(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())
            }
            _ => a == b,
        }
    }

    #[test]
    fn cells_are_typed_as_pandas_reads_them() {
        assert_eq!(column(&["-20", "0", "+3", "500"]), Column::Int(vec![-20, 0, 3, 500]));
        // A float or an empty cell makes the column float64 (empty = NaN).
        let c = column(&["1", "2.5", ""]);
        let Column::Float(v) = &c else { panic!("{c:?}") };
        assert_eq!(&v[..2], &[1.0, 2.5]);
        assert!(v[2].is_nan());
        assert!(matches!(column(&["1e3", "inf", "NaN"]), Column::Float(_)));
        assert!(matches!(column(&["1", ""]), Column::Float(_)));
        // Beyond i64: a number, not an integer.
        assert_eq!(column(&["9223372036854775808"]), Column::Float(vec![2f64.powi(63)]));
        assert_eq!(column(&["Optimal", "1"]), Column::Text(vec!["Optimal".into(), "1".into()]));
        assert_eq!(column(&["-", "+"]), Column::Text(vec!["-".into(), "+".into()]));
        assert_eq!(Column::Text(vec!["CRB-O".into(), "Δθ".into()]).descr(), "<U5");
        assert_eq!(Column::Text(vec![String::new()]).descr(), "<U1");
    }

    /// A table written, then read back by the crates, equals the values of its CSV cells,
    /// floats bit for bit (the parse of the CSV's text), in the CSV's column order.
    #[test]
    fn an_npz_round_trips_to_the_csv_values() {
        let header = ["x", "scheme", "trials", "rmse_m", "peb_conditional_m", "note"];
        let vals = [0.1 + 0.2, 1.0 / 3.0, 2.5e-7, f64::MIN_POSITIVE, 1e300, -0.0];
        let mut records = Vec::new();
        for (i, v) in vals.iter().enumerate() {
            records.push(vec![
                format!("{}", -20.0 + 10.0 * i as f64),
                ["Optimal", "Phase-only", "CRB-O2"][i % 3].to_string(),
                (20 * i).to_string(),
                format!("{v:e}"),
                if i == 2 { String::new() } else { format!("{:e}", v * 7.0) },
                ["a", "ünïcödé text", "x,y"][i % 3].to_string(),
            ]);
        }
        let bytes = npz_bytes(&columns(&header, &records)).unwrap();
        let back = read_back(&bytes);
        let names: Vec<&str> = back.iter().map(|(n, _, _)| n.strip_suffix(".npy").unwrap()).collect();
        assert_eq!(names, header);
        let descrs: Vec<&str> = back.iter().map(|(_, d, _)| d.as_str()).collect();
        assert_eq!(descrs, ["<i8", "<U10", "<i8", "<f8", "<f8", "<U12"]);
        // Against the cells, parsed independently of `column`.
        for (j, (_, _, col)) in back.iter().enumerate() {
            let cells: Vec<&str> = records.iter().map(|r| r[j].as_str()).collect();
            let want = match col {
                Column::Int(_) => Column::Int(cells.iter().map(|c| c.parse().unwrap()).collect()),
                Column::Float(_) => Column::Float(
                    cells.iter().map(|c| if c.is_empty() { f64::NAN } else { c.parse().unwrap() }).collect(),
                ),
                Column::Text(_) => Column::Text(cells.iter().map(|c| (*c).to_string()).collect()),
            };
            assert!(same_bits(col, &want), "column {}: {col:?} != {want:?}", header[j]);
        }
        // The floats are the computed values themselves (the CSV's `{:e}` round-trips).
        let Column::Float(rmse) = &back[3].2 else { panic!() };
        for (a, b) in rmse.iter().zip(vals) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        // Deterministic: the same table gives the same bytes.
        assert_eq!(bytes, npz_bytes(&columns(&header, &records)).unwrap());
    }

    #[test]
    fn an_empty_table_and_duplicate_names() {
        let bytes = npz_bytes(&columns(&["a", "b"], &[])).unwrap();
        let back = read_back(&bytes);
        assert_eq!(back.len(), 2);
        assert!(back.iter().all(|(_, _, c)| c.is_empty()));
        // Two columns of one name cannot both be members: an error, not a panic.
        assert!(npz_bytes(&columns(&["a", "a"], &[vec!["1".into(), "2".into()]])).is_err());
    }
}
