//! `bench report`: a Markdown report with figures for a scenario (one seed or many) or a log.

use crate::common::*;
use crate::error::CliError;
use clap::Args;
use qc_analysis::output::*;
use qc_analysis::scenario_file;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A scenario file (.toml) or a run's log (.mcap).
    pub target: PathBuf,
    /// Output folder (default: reports/NAME for a scenario, LOGDIR/report for a log).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key (scenario targets only: a log is reported as recorded), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Also replace the results block of this README (between the
    /// `<!-- results:begin -->` and `<!-- results:end -->` markers).
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Scenario targets: run seeds 1..=N (with the passive twin, paired by seed) and report
    /// each metric as mean ± sd with the paired ratio and its 95 % interval; the figures show
    /// the median seed (of the paired a_w ratio).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..=10_000))]
    pub seeds: Option<u64>,
    /// Log targets: accept the report of an incomplete run (a run that ended in an error, a
    /// truncated log) and exit 0; without it the report is written and the bench exits 1.
    #[arg(long)]
    pub partial: bool,
}

pub fn execute(a: &ReportArgs) -> Result<(), CliError> {
    use qc_report::{log_report, metrics_table_md, scenario_report, write_report};
    let is_log = a.target.extension().is_some_and(|x| x == "mcap");
    let mut incomplete: Option<(String, usize)> = None;
    let (report, default_dir) = if is_log {
        for (given, what) in [
            (!a.sets.is_empty(), "--set"),
            (a.seeds.is_some(), "--seeds"),
        ] {
            if given {
                return Err(CliError::input(format!(
                    "{}: {what} applies to scenario targets; a log is reported as it was recorded",
                    a.target.display()
                )));
            }
        }
        let (report, why) = log_report(&a.target).map_err(|e| match e {
            qc_report::ReportError::Log(e) => CliError::input(e.to_string()),
            e => CliError::run(e.to_string()),
        })?;
        incomplete = why.map(|w| (w, report.runs.last().map_or(0, |r| r.records.len())));
        let dir = a
            .target
            .parent()
            .unwrap_or(std::path::Path::new(""))
            .join("report");
        (report, dir)
    } else {
        let loaded = scenario_file::load(&a.target, &a.sets)?;
        // The report runs in process.
        no_fault_in_process(
            &loaded.scenario,
            &loaded.origin,
            "bench report runs in process: use bench run (without --in-process)",
        )?;
        let dir = PathBuf::from("reports").join(&loaded.scenario.name);
        match a.seeds {
            None => (
                scenario_report(&a.target, &loaded, &a.sets)
                    .map_err(|e| CliError::run(e.to_string()))?,
                dir,
            ),
            Some(n) => (seeds_report(a, &loaded, n)?, dir),
        }
    };
    let input = report.input();
    let table = metrics_table_md(&input.runs);
    let dir = a.out.clone().unwrap_or(default_dir);
    let md = write_report(&dir, &input).map_err(|e| CliError::run(e.to_string()))?;
    println!("report: {}", md.display());
    if let Some(readme) = &a.readme {
        let block = readme_block(&dir, &report.preface, &table, &input.title);
        update_readme(readme, "results", &block)?;
        println!("readme: {} (results block replaced)", readme.display());
    }
    match incomplete {
        Some((why, ticks)) => {
            crate::score::incomplete_verdict(&a.target, Some(&why), ticks, a.partial)
        }
        None => Ok(()),
    }
}

/// `bench report SCENARIO --seeds N`: the scenario and its passive twin over seeds 1..=N, then
/// the single-seed report of the median seed below it.
pub fn seeds_report(
    a: &ReportArgs,
    loaded: &scenario_file::Loaded,
    n: u64,
) -> Result<qc_report::Report, CliError> {
    if loaded.scenario.controller.kind == qc_scenario::ControllerKind::Passive {
        return Err(CliError::input(format!(
            "{}: --seeds compares a controller with its passive twin; this scenario is passive",
            loaded.origin
        )));
    }
    let study =
        qc_analysis::seeds::run(&loaded.scenario, n).map_err(|e| CliError::run(e.to_string()))?;
    let mut sets = a.sets.clone();
    sets.push(format!("seed={}", study.median_seed));
    let median = scenario_file::load(&a.target, &sets)?;
    let mut report = qc_report::scenario_report(&a.target, &median, &sets)
        .map_err(|e| CliError::run(e.to_string()))?;
    report.title = format!(
        "{}: {} vs passive over seeds 1..={n} (in-process)",
        study.name, study.label
    );
    report.preface = format!(
        "### Over {n} seeds\n\n{}\n### Seed {} (the median seed), as an illustration",
        study.markdown(),
        study.median_seed
    );
    let seeds_note = format!(" --seeds {n}");
    for note in &mut report.notes {
        *note = note.replacen("`.", &format!("{seeds_note}`."), 1);
    }
    Ok(report)
}

/// The README's generated results block for a report folder.
pub fn readme_block(
    report_dir: &std::path::Path,
    preface: &str,
    table: &str,
    title: &str,
) -> String {
    let fig = report_dir.join(qc_report::FIG_TIMESERIES);
    let psd = report_dir.join(qc_report::FIG_PSD);
    let preface = if preface.trim().is_empty() {
        String::new()
    } else {
        format!("{}\n\n", preface.trim())
    };
    format!(
        "<!-- results:begin -->\n<!-- generated by `bench report`; do not edit by hand -->\n**{title}**\n\n{preface}{table}\n![time series]({})\n\n![PSD]({})\n<!-- results:end -->",
        fig.display(),
        psd.display()
    )
}
