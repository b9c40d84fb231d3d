//! CSV: a header of the column names, then one line per tick. Integers in decimal, floats in
//! the shortest text that parses back to the same bits (serde_json's, as in the log), `NaN`,
//! `inf` and `-inf` for the non-finite ones; `\n` line ends, nothing quoted (no value has a
//! comma). `columns.csv` lists every column with its type, unit and description.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use serde_json::ser::{CompactFormatter, Formatter};

use qc_log::columns::{Table, Values};
use qc_log::LoggedFault;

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

/// The columns of `fault.*`: name, type, unit, description.
pub(super) const FAULT_COLUMNS: [(&str, &str, &str, &str); 7] = [
    (
        "log_time_ns",
        "uint64",
        "ns",
        "Log time of the tick, t_k = k x 1 ms",
    ),
    (
        "tick",
        "uint64",
        "",
        "The tick at which the consumer met the faulted sample",
    ),
    (
        "fault",
        "uint64",
        "",
        "The fault's index in the scenario's [[faults]]",
    ),
    (
        "channel",
        "string",
        "",
        "The faulted channel (meas.y1, cmd.fa, estimate.x2, ...)",
    ),
    (
        "kind",
        "string",
        "",
        "The fault's kind (stuck, dropout, bias, ...)",
    ),
    ("before", "float64", "", "The producer's value"),
    ("after", "float64", "", "What the consumer saw"),
];

/// `fault.csv`: the `/fault` messages, one line each (channel and kind as text).
pub(super) fn write_faults(faults: &[LoggedFault], path: &Path) -> io::Result<()> {
    let mut w = BufWriter::new(File::create(path)?);
    let names: Vec<&str> = FAULT_COLUMNS.iter().map(|c| c.0).collect();
    writeln!(w, "{}", names.join(","))?;
    let mut line = Vec::with_capacity(256);
    for f in faults {
        line.clear();
        let _ = CompactFormatter.write_u64(&mut line, f.tick * 1_000_000);
        line.push(b',');
        let _ = CompactFormatter.write_u64(&mut line, f.tick);
        line.push(b',');
        let _ = CompactFormatter.write_u64(&mut line, f.fault as u64);
        line.extend_from_slice(format!(",{},{},", field(&f.channel), field(&f.kind)).as_bytes());
        put(&mut line, &Values::F64(vec![f.before]), 0);
        line.push(b',');
        put(&mut line, &Values::F64(vec![f.after]), 0);
        line.push(b'\n');
        w.write_all(&line)?;
    }
    w.flush()
}

/// `columns.csv`: file, column, type, unit, description of every column of every table (and of
/// `fault.*` when the export has it).
pub(super) fn write_columns(
    tables: &[Table],
    faults: bool,
    ext: &str,
    path: &Path,
) -> io::Result<()> {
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
    if faults {
        for (name, ty, unit, desc) in FAULT_COLUMNS {
            writeln!(w, "fault.{ext},{name},{ty},{},{}", field(unit), field(desc))?;
        }
    }
    w.flush()
}
