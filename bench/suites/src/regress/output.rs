//! The outputs of `bench regress`: the text table, `reports/regress.md` and the JSON summary.

use super::*;
use qc_analysis::fmt::{md_table_head, Align};

pub(super) fn fmt_value(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

/// The verdict table for people.
pub fn table(rows: &[Row]) -> String {
    let hdr = ["scenario", "metric", "value", "band", "verdict"];
    let cells: Vec<[String; 5]> = rows
        .iter()
        .map(|r| {
            [
                r.scenario.clone(),
                r.metric.clone(),
                r.observed.clone().unwrap_or_else(|| fmt_value(r.value)),
                r.band.clone(),
                r.verdict.clone(),
            ]
        })
        .collect();
    let mut w = hdr.map(str::len);
    for c in &cells {
        for i in 0..5 {
            w[i] = w[i].max(c[i].chars().count());
        }
    }
    let mut s = String::new();
    let line = |s: &mut String, c: [&str; 5]| {
        s.push_str(&format!(
            "{:<a$}  {:<b$}  {:>c$}  {:<d$}  {}\n",
            c[0],
            c[1],
            c[2],
            c[3],
            c[4],
            a = w[0],
            b = w[1],
            c = w[2],
            d = w[3]
        ));
    };
    line(&mut s, hdr);
    for c in &cells {
        line(&mut s, [&c[0], &c[1], &c[2], &c[3], &c[4]]);
    }
    s
}

/// The first lines of the Markdown report: its title and the run's verdict.
fn markdown_headline(rows: &[Row], results: &[CaseResult], mode: &str) -> String {
    let failed = rows.iter().filter(|r| r.failed()).count();
    format!(
        "# Regression run\n\nWritten by `bench regress` ({mode}). {} scenario cases, {} runs, {} checks, **{}**.\n\n",
        results.len(),
        results
            .iter()
            .map(|r| r.runs.len() + r.faults.len())
            .sum::<usize>(),
        rows.len(),
        if failed == 0 { "all passed".to_string() } else { format!("{failed} FAILED") }
    )
}

/// The header of the Markdown verdict table.
fn markdown_table_header() -> String {
    md_table_head(&[
        ("scenario", Align::Left),
        ("metric", Align::Left),
        ("value", Align::Right),
        ("band", Align::Left),
        ("verdict", Align::Left),
        ("note", Align::Left),
    ])
}

/// One row of the Markdown verdict table.
fn markdown_row(r: &Row) -> String {
    format!(
        "| {} | {} | {} | {} | {} | {} |\n",
        r.scenario,
        r.metric,
        r.observed
            .as_ref()
            .map(|o| o.replace('|', "\\|"))
            .unwrap_or_else(|| fmt_value(r.value)),
        r.band.replace('|', "\\|"),
        r.verdict,
        r.note.replace('|', "\\|")
    )
}

/// The Markdown report of a regression run.
pub fn markdown(rows: &[Row], results: &[CaseResult], mode: &str) -> String {
    let mut s = markdown_headline(rows, results, mode);
    s.push_str(&markdown_table_header());
    for r in rows {
        s.push_str(&markdown_row(r));
    }
    s.push_str("\n## Mean metrics per case\n\n");
    let mut cols = vec![("case", Align::Left), ("seeds", Align::Left)];
    for m in [
        "Wk RMS psd (m/s^2)",
        "Wk RMS time",
        "susp. defl. RMS (mm)",
        "tyre defl. RMS (mm)",
        "force RMS (N)",
        "saturation",
    ] {
        cols.push((m, Align::Right));
    }
    s.push_str(&md_table_head(&cols));
    for r in results.iter().filter(|r| r.case.scenario.fault.is_none()) {
        let m = |k: &str| r.mean(k).map(fmt_value).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.case.id(),
            r.case.seeds.len(),
            m("accel_iso_rms_psd"),
            m("accel_iso_rms_time"),
            m("susp_defl_rms_mm"),
            m("tyre_defl_rms_mm"),
            m("force_rms_n"),
            m("saturation_fraction")
        ));
    }
    s
}

/// The JSON summary.
pub fn summary_json(o: &Outcome, mode: &str) -> Value {
    let failed = o.rows.iter().filter(|r| r.failed()).count();
    let cases: Vec<Value> = o
        .results
        .iter()
        .map(|r| {
            let mut mean = Map::new();
            for k in BASELINE_METRICS {
                if let Some(v) = r.mean(k) {
                    mean.insert(k.into(), json!(v));
                }
            }
            let mut c = json!({"case": r.case.id(), "file": r.case.file.display().to_string(), "seeds": r.case.seeds, "mean": mean,
                   "errors": r.runs.iter().filter(|x| x.is_err()).count()});
            if let Some(f) = &r.case.scenario.fault {
                let runs: Vec<Value> = r
                    .faults
                    .iter()
                    .map(|fr| json!({"seed": fr.seed, "observed": fr.observed, "passed": fr.passed}))
                    .collect();
                c["fault"] = json!({"stage": f.stage.name(), "kind": f.kind.as_str(), "tick": f.tick,
                                    "expected": fault_expectation(f), "runs": runs});
            }
            c
        })
        .collect();
    json!({"mode": mode, "passed": failed == 0, "failed": failed, "checks": o.rows.len(), "rows": o.rows, "cases": cases})
}

/// What GitHub Actions shows of a job's step summary at most (1 MiB per step; more is dropped
/// whole with an error).
pub const STEP_SUMMARY_LIMIT: usize = 1 << 20;

/// The Markdown that `bench regress` appends to `$GITHUB_STEP_SUMMARY`: the report
/// ([`markdown`]) when it fits in `limit` bytes; else its verdict line and the table of the
/// checks that failed (as many as fit), with how many rows were left out and where the whole
/// table is.
pub fn step_summary(
    rows: &[Row],
    results: &[CaseResult],
    mode: &str,
    full_report: &Path,
    limit: usize,
) -> String {
    let whole = markdown(rows, results, mode);
    if whole.len() <= limit {
        return whole;
    }
    let failed: Vec<&Row> = rows.iter().filter(|r| r.failed()).collect();
    let mut s = markdown_headline(rows, results, mode);
    s.push_str(&format!(
        "A step summary holds {} KiB: this table has only the checks that failed; the whole table is `{}`.\n\n",
        limit / 1024,
        full_report.display()
    ));
    s.push_str(&markdown_table_header());
    let mut shown = 0;
    for r in &failed {
        let line = markdown_row(r);
        // Room for the closing line.
        if s.len() + line.len() + 200 > limit {
            break;
        }
        s.push_str(&line);
        shown += 1;
    }
    if shown < failed.len() {
        s.push_str(&format!(
            "\n{} more failed checks are left out (see `{}`).\n",
            failed.len() - shown,
            full_report.display()
        ));
    }
    s
}
