//! A logged run as one table of typed columns per topic, named, typed and described by the
//! log's own schemas (the codec's).

use crate::TickTiming;
use qc_stages::TickRecord;
use serde_json::Value;

use crate::{CommandCodec, EstimateCodec, LoggedRun, MeasCodec, PlantCodec, TimingCodec, TICK_NS};

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    F64(Vec<f64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::U64(v) => v.len(),
            Values::U32(v) => v.len(),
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
    fn new(schema: &str, ticks: &[u64]) -> Builder {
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
        b.push("tick", Values::U64(ticks.to_vec()));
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
    let mut p = Builder::new(&PlantCodec::schema(), &ticks);
    fields!(p, records, plant, F64; x1, x2, x3, x4, zr, w, acc_u, acc_s, fa_applied);
    let mut m = Builder::new(&MeasCodec::schema(), &ticks);
    fields!(m, records, meas, F64; acc_u, acc_s, fa_applied);
    let mut e = Builder::new(&EstimateCodec::schema(), &ticks);
    fields!(e, records, est, F64; x1, x2, x3, x4, ds0, p55, window_std);
    fields!(e, records, est, U32; active, stop);
    let mut c = Builder::new(&CommandCodec::schema(), &ticks);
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
    let mut b = Builder::new(&TimingCodec::schema(), &ticks);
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

/// The run's tables: the four physics topics, and `/timing` if the run recorded it.
pub fn tables(run: &LoggedRun) -> Vec<Table> {
    let mut out: Vec<Table> = record_tables(&run.records).into();
    if !run.timing.is_empty() {
        out.push(timing_table(&run.timing));
    }
    out
}
