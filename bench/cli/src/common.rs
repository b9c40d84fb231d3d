//! Helpers shared by the verbs: metrics as JSON and as a table, the checks of options that
//! several verbs take.

use crate::error::CliError;
use qc_scenario::Scenario;
use qc_stages::score::RunMetrics;
use serde_json::{Map, Value};

/// A scenario's `[fault]` is injected into a stage process: an in-process run cannot honour it.
pub fn no_fault_in_process(scn: &Scenario, origin: &str, hint: &str) -> Result<(), CliError> {
    match &scn.fault {
        None => Ok(()),
        Some(f) => Err(CliError::input(format!(
            "{origin}: fault: faults are injected into the stage processes ({f}); {hint}"
        ))),
    }
}

/// The metrics of one run as a JSON object (the documented keys), with run facts.
pub fn metrics_json(m: &RunMetrics) -> Map<String, Value> {
    match serde_json::to_value(m) {
        Ok(Value::Object(o)) => o,
        _ => Map::new(),
    }
}

pub fn print_metrics_table(title: &str, rows: &[(String, String)]) {
    println!("{title}");
    let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
}

pub fn value_str(v: &Value) -> String {
    match v {
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 && x.abs() < 1e15 {
                format!("{x}")
            } else {
                format!("{x:.6}")
            }
        }
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The CPUs of a ring (`--cpus`): empty is unpinned.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CpuList(pub Vec<usize>);

/// `--cpus` in every verb (a clap value parser): `none` (unpinned) or CPU numbers `0` / `0,1`.
/// Whether they exist is [`check_cpus`]'s to say.
pub fn cpu_list(text: &str) -> Result<CpuList, String> {
    if text == "none" {
        return Ok(CpuList::default());
    }
    text.split(',')
        .map(|c| c.trim().parse::<usize>())
        .collect::<Result<Vec<_>, _>>()
        .map(CpuList)
        .map_err(|_| format!("--cpus {text:?}: expected CPU numbers like 0 or 0,1, or none"))
}

/// CPUs given on the command line must be ones this process may use.
pub fn check_cpus(cpus: &[usize]) -> Result<(), CliError> {
    let allowed = qc_runtime::rt::allowed_cpus();
    match cpus.iter().find(|c| !allowed.contains(c)) {
        Some(c) => Err(CliError::input(format!(
            "--cpus: cpu {c} is not available (this process may use {allowed:?})"
        ))),
        None => Ok(()),
    }
}

/// `--load KIND[:N]` values (repeatable), or a usage error naming the bad one.
pub fn parse_loads(v: &[String]) -> Result<Vec<qc_session::load::LoadSpec>, CliError> {
    v.iter()
        .map(|s| s.parse().map_err(CliError::input))
        .collect()
}

pub fn print_metrics(title: &str, m: &RunMetrics, json_out: bool, extra: &[(&str, Value)]) {
    let mut obj = metrics_json(m);
    if json_out {
        for (k, v) in extra {
            obj.insert((*k).to_string(), v.clone());
        }
        println!("{}", Value::Object(obj));
    } else {
        let rows: Vec<(String, String)> =
            obj.iter().map(|(k, v)| (k.clone(), value_str(v))).collect();
        print_metrics_table(title, &rows);
    }
}
