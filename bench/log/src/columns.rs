//! A logged run as one table of typed columns per topic, named, typed and described by the
//! log's own schemas (the codec's): from a [`LoggedRun`] ([`tables`], for `bench export`), or
//! read straight into columns ([`read_columns`], for the Python package: the decoded values move
//! into the columns without a copy, and a [`Selection`] of topics and ticks reads only the
//! chunks that hold them).
//!
//! # A selective read
//! A [`Selection`] of topics and ticks `[from, to)` decodes only those messages. On an intact
//! file it reads only the chunks that hold a selected topic in the selected ticks (the summary
//! section's chunk indexes say which; the physics topics share chunks, `/timing` has chunks of
//! its own), and the `/summary` message's chunk, after checking the summary section's CRC. The
//! checks are the bench's, on what is read: each chunk's CRC, the schemas, one message per
//! selected topic per tick of the range (the file's message counts, from the CRC-checked
//! statistics, say how many ticks the log holds), the metadata. What a selective read does
//! not read, it does not check: the data section's CRC and the counts of the chunks it skipped
//! (a full read checks both). A file without a summary section (a truncated log) is read
//! through, decoding only the selection.

use std::collections::BTreeMap;
use std::path::Path;

use crate::fault_log::{LoggedFault, FAULT_SCHEMA, FAULT_TOPIC};
use crate::read::{read_decoded, FaultCols, Filter, SampleCols, TickRange, SAMPLE_TOPICS};
use crate::{LogError, ReadOptions, RunMeta, TickTiming};
use qc_stages::TickRecord;
use serde_json::Value;

use crate::{CommandCodec, EstimateCodec, LoggedRun, MeasCodec, PlantCodec, TimingCodec, TICK_NS};

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    F64(Vec<f64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    /// Text (the `/fault` topic's `channel` and `kind`).
    Str(Vec<String>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::U64(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::Str(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The numpy name of the type (`columns.csv`'s `type`).
    pub fn type_name(&self) -> &'static str {
        match self {
            Values::F64(_) => "float64",
            Values::U64(_) => "uint64",
            Values::U32(_) => "uint32",
            Values::Str(_) => "string",
        }
    }

    /// Bytes of the values (of text: its UTF-8 bytes).
    pub fn bytes(&self) -> usize {
        match self {
            Values::F64(v) => 8 * v.len(),
            Values::U64(v) => 8 * v.len(),
            Values::U32(v) => 4 * v.len(),
            Values::Str(v) => v.iter().map(String::len).sum(),
        }
    }
}

/// One column: its name, unit ("" if none), description and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: &'static str,
    pub unit: String,
    pub description: String,
    pub values: Values,
}

/// One topic's columns, all of the same length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub topic: &'static str,
    pub columns: Vec<Column>,
}

impl Table {
    /// The file name without its extension (`/plant` -> `plant`).
    pub fn stem(&self) -> &'static str {
        self.topic.trim_start_matches('/')
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }
}

/// The unit of a field: `ns` for a name ending in `_ns`, else the last word of the first
/// sentence of its description, after its last comma (`"Sprung velocity, m/s. Left out
/// when..."` -> `m/s`), else "".
pub fn unit_of(name: &str, description: &str) -> String {
    if name.ends_with("_ns") {
        return "ns".into();
    }
    let first = description
        .find(". ")
        .map_or(description, |i| &description[..i + 1]);
    let Some(body) = first.strip_suffix('.') else {
        return String::new();
    };
    let Some(i) = body.rfind(',') else {
        return String::new();
    };
    let unit = body[i + 1..].trim_start();
    let ok_char = |c: char| c.is_ascii_alphanumeric() || "/^*.-".contains(c);
    let first_alpha = unit.chars().next().is_some_and(|c| c.is_ascii_alphabetic());
    if first_alpha && unit.len() <= 12 && unit.chars().all(ok_char) {
        unit.to_string()
    } else {
        String::new()
    }
}

/// Builds the columns of a topic from its schema (descriptions, units) and its values.
struct Builder {
    props: Value,
    columns: Vec<Column>,
}

impl Builder {
    fn new(schema: &str, ticks: Vec<u64>) -> Builder {
        let props = serde_json::from_str::<Value>(schema)
            .ok()
            .and_then(|s| s.get("properties").cloned())
            .unwrap_or(Value::Null);
        let mut b = Builder {
            props,
            columns: Vec::new(),
        };
        let log_time = ticks.iter().map(|k| k * TICK_NS).collect();
        b.columns.push(Column {
            name: "log_time_ns",
            unit: "ns".into(),
            description: "The message's log time: the simulated time t_k = k x 1 ms, ns.".into(),
            values: Values::U64(log_time),
        });
        b.push("tick", Values::U64(ticks));
        b
    }

    fn push(&mut self, name: &'static str, values: Values) {
        let description = self.props[name]["description"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        self.columns.push(Column {
            name,
            unit: unit_of(name, &description),
            description,
            values,
        });
    }

    /// A column whose description is given here (the `/fault` schema has none).
    fn push_described(&mut self, name: &'static str, description: &str, values: Values) {
        self.columns.push(Column {
            name,
            unit: unit_of(name, description),
            description: description.to_string(),
            values,
        });
    }

    fn done(self, topic: &'static str) -> Table {
        Table {
            topic,
            columns: self.columns,
        }
    }
}

/// `$b.push` of each field `$f` of `$part` of every record, as `$variant`.
macro_rules! fields {
    ($b:ident, $rows:expr, $part:ident, $variant:ident; $($f:ident),* $(,)?) => {
        $( $b.push(stringify!($f), Values::$variant($rows.iter().map(|r| r.$part.$f).collect())); )*
    };
}

fn record_tables(records: &[TickRecord]) -> [Table; 4] {
    let ticks: Vec<u64> = records.iter().map(|r| r.k).collect();
    let mut p = Builder::new(&PlantCodec::schema(), ticks.clone());
    fields!(p, records, plant, F64; x1, x2, x3, x4, zr, w, acc_u, acc_s, fa_applied);
    let mut m = Builder::new(&MeasCodec::schema(), ticks.clone());
    fields!(m, records, meas, F64; acc_u, acc_s, fa_applied);
    let mut e = Builder::new(&EstimateCodec::schema(), ticks.clone());
    fields!(e, records, est, F64; x1, x2, x3, x4, ds0, p55, window_std);
    fields!(e, records, est, U32; active, stop);
    let mut c = Builder::new(&CommandCodec::schema(), ticks);
    fields!(c, records, cmd, F64; fa, fa_raw, u, s, ex_abs);
    fields!(c, records, cmd, U32; active, saturated);
    [
        p.done("/plant"),
        m.done("/meas"),
        e.done("/estimate"),
        c.done("/command"),
    ]
}

fn timing_table(timing: &[TickTiming]) -> Table {
    let ticks: Vec<u64> = timing.iter().map(|t| t.tick).collect();
    let mut b = Builder::new(&TimingCodec::schema(), ticks);
    macro_rules! timing {
        ($($f:ident),*) => { $( b.push(stringify!($f), Values::U64(timing.iter().map(|t| t.$f).collect())); )* };
    }
    timing!(
        deadline_ns,
        release_ns,
        plant_in_ns,
        plant_pub_ns,
        sensor_in_ns,
        sensor_pub_ns,
        estimator_in_ns,
        estimator_pub_ns,
        controller_in_ns,
        controller_pub_ns,
        cmd_recv_ns
    );
    b.done("/timing")
}

/// The `/fault` table: `log_time_ns`, `tick`, then the message's fields (`fault`, the number of
/// the scenario's `[[faults]]` entry; `channel` and `kind` as text; `before` and `after`, a
/// number that was not finite reads as NaN).
fn fault_table(
    ticks: Vec<u64>,
    fault: Vec<u64>,
    channel: Vec<String>,
    kind: Vec<String>,
    before: Vec<f64>,
    after: Vec<f64>,
) -> Table {
    let mut b = Builder::new(FAULT_SCHEMA, ticks);
    b.push_described(
        "fault",
        "The fault's index in the scenario's [[faults]] (from 0).",
        Values::U64(fault),
    );
    b.push_described(
        "channel",
        "The faulted channel: meas.y1 or meas.y2 (the measurements), cmd.fa or estimate.x1 to x5.",
        Values::Str(channel),
    );
    b.push_described(
        "kind",
        "The fault's kind: stuck, dropout, bias, drift, scale, noise, delay or spike.",
        Values::Str(kind),
    );
    b.push_described(
        "before",
        "The producer's value (NaN when it was not finite).",
        Values::F64(before),
    );
    b.push_described(
        "after",
        "What the consumer saw (NaN when it was not finite).",
        Values::F64(after),
    );
    b.done(FAULT_TOPIC)
}

fn fault_table_of(f: &[LoggedFault]) -> Table {
    fault_table(
        f.iter().map(|e| e.tick).collect(),
        f.iter().map(|e| e.fault as u64).collect(),
        f.iter().map(|e| e.channel.clone()).collect(),
        f.iter().map(|e| e.kind.clone()).collect(),
        f.iter().map(|e| e.before).collect(),
        f.iter().map(|e| e.after).collect(),
    )
}

/// The run's tables: the four physics topics, `/timing` if the run recorded it, and `/fault`
/// if the log has the channel (a run with signal faults).
pub fn tables(run: &LoggedRun) -> Vec<Table> {
    let mut out: Vec<Table> = record_tables(&run.records).into();
    if !run.timing.is_empty() {
        out.push(timing_table(&run.timing));
    }
    if let Some(f) = &run.faults {
        out.push(fault_table_of(f));
    }
    out
}

/// The sample topics a log may hold, in table order.
pub const SAMPLE_TOPIC_NAMES: [&str; 6] = SAMPLE_TOPICS;

/// What [`read_columns`] decodes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Some of [`SAMPLE_TOPIC_NAMES`]; None: every one.
    pub topics: Option<Vec<String>>,
    /// The ticks `[from, to)`; None: every tick.
    pub ticks: Option<(u64, u64)>,
}

impl Selection {
    fn filter(&self, path: &Path) -> Result<Filter, LogError> {
        let mut f = Filter::all(false);
        if let Some(ts) = &self.topics {
            f.topics = [false; 6];
            for t in ts {
                let Some(i) = SAMPLE_TOPICS.iter().position(|s| s == t) else {
                    return Err(LogError::Content {
                        path: path.to_path_buf(),
                        detail: format!(
                            "no topic {t} in a qcbench log (its sample topics: {})",
                            SAMPLE_TOPICS.join(", ")
                        ),
                    });
                };
                f.topics[i] = true;
            }
        }
        if let Some((from, to)) = self.ticks {
            f.ticks = TickRange { from, to };
        }
        Ok(f)
    }
}

/// A run read into columns ([`read_columns`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnRun {
    pub meta: RunMeta,
    /// The `qcbench` metadata record, every key as written.
    pub metadata: BTreeMap<String, String>,
    /// The selected topics the log has a channel of, in [`SAMPLE_TOPIC_NAMES`] order (an
    /// in-process run's `/timing` has no rows; `/fault` only for a run with signal faults), each
    /// cut to the complete ticks and to the selected ones.
    pub tables: Vec<Table>,
    /// The `/summary` message, parsed and as written.
    pub summary: Option<Value>,
    pub summary_text: Option<String>,
    /// Messages per topic in the file (of a selective read of an intact file: by its summary
    /// statistics).
    pub counts: BTreeMap<String, u64>,
    pub warnings: Vec<String>,
    pub truncated: bool,
    /// The complete ticks of the log (whatever the selection).
    pub ticks: usize,
    pub file_bytes: u64,
    /// Only some chunks were read, through the chunk indexes.
    pub partial: bool,
    /// Chunks (and runs of loose records) decoded, and chunks not read.
    pub chunks_read: usize,
    pub chunks_skipped: usize,
}

impl ColumnRun {
    /// Bytes of every column's values.
    pub fn column_bytes(&self) -> usize {
        self.tables
            .iter()
            .flat_map(|t| &t.columns)
            .map(|c| c.values.bytes())
            .sum()
    }
}

/// The columns of one sample topic (index into [`SAMPLE_TOPICS`], not `/fault`).
fn sample_table(i: usize, c: SampleCols) -> Table {
    let SampleCols {
        ticks,
        f64s,
        u32s,
        u64s,
    } = c;
    let (schema, floats, ints): (String, &[&'static str], &[&'static str]) = match i {
        0 => (PlantCodec::schema(), PlantCodec::FLOATS, PlantCodec::INTS),
        1 => (MeasCodec::schema(), MeasCodec::FLOATS, MeasCodec::INTS),
        2 => (
            EstimateCodec::schema(),
            EstimateCodec::FLOATS,
            EstimateCodec::INTS,
        ),
        3 => (
            CommandCodec::schema(),
            CommandCodec::FLOATS,
            CommandCodec::INTS,
        ),
        _ => (TimingCodec::schema(), &[], TimingCodec::INTS),
    };
    let mut b = Builder::new(&schema, ticks);
    for (name, v) in floats.iter().zip(f64s) {
        b.push(name, Values::F64(v));
    }
    for (name, v) in ints.iter().zip(u32s) {
        b.push(name, Values::U32(v));
    }
    for (name, v) in ints.iter().zip(u64s) {
        b.push(name, Values::U64(v));
    }
    b.done(SAMPLE_TOPICS[i])
}

/// Reads a run log into columns: the selected topics and ticks, with the bench's checks (see
/// the module docs). The values are those of [`read_run`](crate::read_run) bit for bit.
pub fn read_columns(
    path: &Path,
    sel: &Selection,
    opts: &ReadOptions,
) -> Result<ColumnRun, LogError> {
    let filter = sel.filter(path)?;
    let d = read_decoded(path, opts, &filter)?;
    let mut tables = Vec::new();
    for (i, c) in d.samples.into_iter().enumerate() {
        if filter.topics[i] && d.has_channel[i] {
            tables.push(sample_table(i, c));
        }
    }
    if let Some(f) = d.fault {
        if filter.topics[5] {
            let FaultCols {
                ticks,
                fault,
                channel,
                kind,
                before,
                after,
            } = f;
            tables.push(fault_table(ticks, fault, channel, kind, before, after));
        }
    }
    Ok(ColumnRun {
        meta: d.meta,
        metadata: d.metadata,
        tables,
        summary: d.summary,
        summary_text: d.summary_text,
        counts: d.counts,
        warnings: d.warnings,
        truncated: d.truncated,
        ticks: d.ticks,
        file_bytes: d.file_bytes,
        partial: d.partial,
        chunks_read: d.chunks_read,
        chunks_skipped: d.chunks_skipped,
    })
}

#[cfg(test)]
#[path = "columns_tests.rs"]
mod tests;
