//! CSV: a header of the column names, then one line per tick. Integers in decimal, floats in
//! the shortest text that parses back to the same bits (serde_json's, as in the log), `NaN`,
//! `inf` and `-inf` for the non-finite ones; text (`/fault`'s `channel` and `kind`) as it is,
//! quoted only when it holds a comma, a quote or a line break; `\n` line ends. `columns.csv`
//! lists every column with its type, unit and description.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use serde_json::ser::{CompactFormatter, Formatter};

use qc_log::columns::{Table, Values};

/// Appends the CSV text of value `i` of a column.
fn put(out: &mut Vec<u8>, v: &Values, i: usize) {
    // Writes into a Vec cannot fail.
    let _ = match v {
        Values::F64(x) => match x[i] {
            f if f.is_finite() => CompactFormatter.write_f64(out, f),
            f if f.is_nan() => out.write_all(b"NaN"),
            f if f > 0.0 => out.write_all(b"inf"),
            _ => out.write_all(b"-inf"),
        },
        Values::U64(x) => CompactFormatter.write_u64(out, x[i]),
        Values::U32(x) => CompactFormatter.write_u32(out, x[i]),
        Values::Str(x) => out.write_all(field(&x[i]).as_bytes()),
    };
}

pub(super) fn write_table(t: &Table, path: &Path) -> io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 20, File::create(path)?);
    let names: Vec<&str> = t.columns.iter().map(|c| c.name).collect();
    writeln!(w, "{}", names.join(","))?;
    let mut line = Vec::with_capacity(512);
    for i in 0..t.rows() {
        line.clear();
        for (j, c) in t.columns.iter().enumerate() {
            if j > 0 {
                line.push(b',');
            }
            put(&mut line, &c.values, i);
        }
        line.push(b'\n');
        w.write_all(&line)?;
    }
    w.flush()
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (as Python's csv).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `columns.csv`: file, column, type, unit, description of every column of every table.
pub(super) fn write_columns(tables: &[Table], ext: &str, path: &Path) -> io::Result<()> {
    let mut w = BufWriter::new(File::create(path)?);
    writeln!(w, "file,column,type,unit,description")?;
    for t in tables {
        for c in &t.columns {
            writeln!(
                w,
                "{}.{ext},{},{},{},{}",
                t.stem(),
                c.name,
                c.values.type_name(),
                field(&c.unit),
                field(&c.description)
            )?;
        }
    }
    w.flush()
}
