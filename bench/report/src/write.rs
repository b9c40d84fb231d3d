//! Writing a report: [`write_report`] draws the figures that the runs allow (with the
//! `figures` feature: `crate::figures::report`), then composes `report.md` around the ones that
//! were drawn.

use crate::series::{latency_stats, LatencyStats, RunSeries};
use crate::tables::{code_fence, latency_table_md, metrics_table_md, timing_table_md};
use crate::{Figure, ReportInput, TimingSection};
use qc_analysis::fmt::md_escape;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What was drawn, for the text.
struct Drawn {
    figures: Vec<Figure>,
    any_active: bool,
    latency: Vec<LatencyStats>,
}

/// What a report says in place of its figures when the bench was built without them.
pub const FIGURES_NOT_BUILT: &str =
    "Figures: not drawn (this bench was built without the `figures` feature).";

/// Writes DIR/report.md and DIR/*.svg; returns the path of report.md. Errors name the path.
pub fn write_report(dir: &Path, input: &ReportInput) -> Result<PathBuf, String> {
    if input.runs.is_empty() {
        return Err(format!(
            "report {}: no runs to report (at least one run is needed)",
            dir.display()
        ));
    }
    if input.runs.iter().all(|r| r.records.is_empty()) {
        return Err(format!(
            "report {}: every run has no records (nothing to plot)",
            dir.display()
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    // The figures first: the text lists the ones that were drawn.
    let series: Vec<RunSeries> = input.runs.iter().map(RunSeries::new).collect();
    let latency = latency_stats(&input.latency);
    #[cfg(feature = "figures")]
    let figures = crate::figures::report::draw_report_figures(dir, input, &series, &latency)?;
    #[cfg(not(feature = "figures"))]
    let figures = Vec::new();
    let drawn = Drawn {
        figures,
        any_active: series.iter().any(|s| !s.t.is_empty()),
        latency,
    };
    let md = markdown(input, &drawn);
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(path)
}

/// The text of report.md: title, summary, runs, the figure list, the scenario, the metrics,
/// the figures, the loop latency, the timing and the notes.
fn markdown(input: &ReportInput, drawn: &Drawn) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", input.title.trim());
    if !input.summary.trim().is_empty() {
        let _ = writeln!(md, "{}\n", input.summary.trim());
    }
    if !input.preface.trim().is_empty() {
        let _ = writeln!(md, "{}\n", input.preface.trim());
    }
    md.push_str("Runs:\n\n");
    for r in &input.runs {
        let _ = writeln!(
            md,
            "- **{}**: {} ({} ticks)",
            md_escape(&r.label),
            r.origin.trim(),
            r.records.len()
        );
    }
    md.push('\n');
    if !cfg!(feature = "figures") {
        let _ = writeln!(md, "{FIGURES_NOT_BUILT}\n");
    } else if drawn.figures.is_empty() {
        md.push_str("Figures: none (no run has an active phase, a d_s0 phase or latency).\n\n");
    } else {
        md.push_str("Figures:\n\n");
        for (i, f) in drawn.figures.iter().enumerate() {
            let _ = writeln!(md, "{}. [{}]({}): {}", i + 1, f.file, f.file, f.what);
        }
        md.push('\n');
    }
    if let Some(sc) = &input.scenario {
        let fence = code_fence(&sc.toml);
        let _ = writeln!(
            md,
            "<details>\n<summary>{}</summary>\n\n{fence}toml\n{}\n{fence}\n\n</details>\n",
            md_escape(&sc.caption),
            sc.toml.trim_end()
        );
    }
    md.push_str("## Metrics\n\n");
    md.push_str(&metrics_table_md(&input.runs));
    md.push('\n');
    if !drawn.figures.is_empty() {
        md.push_str("## Figures\n\n");
        for (i, f) in drawn.figures.iter().enumerate() {
            let file = f.file;
            let _ = writeln!(
                md,
                "![{file}]({file})\n\n*Figure {}. {}*\n",
                i + 1,
                f.caption
            );
        }
    }
    if !drawn.any_active && cfg!(feature = "figures") {
        md.push_str("_No run has an active phase: no time-series or PSD figure._\n\n");
    }
    if !drawn.latency.is_empty() {
        md.push_str("## Loop latency\n\n");
        md.push_str(&latency_table_md(&drawn.latency));
        md.push('\n');
    }
    md.push_str("## Timing\n\n");
    match &input.timing {
        TimingSection::Absent(why) => {
            let _ = writeln!(md, "_No timing: {}._\n", why.trim().trim_end_matches('.'));
        }
        TimingSection::Present { source, stats } => {
            let _ = writeln!(md, "{}\n", source.trim());
            md.push_str(&timing_table_md(stats));
            md.push('\n');
        }
    }
    if !input.notes.is_empty() {
        md.push_str("## Notes\n\n");
        for n in &input.notes {
            let _ = writeln!(md, "- {}", n.trim());
        }
        md.push('\n');
    }
    md
}
