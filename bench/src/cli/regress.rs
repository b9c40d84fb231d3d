//! `bench regress`: the scenario library against its bands and the committed baseline.

use crate::error::CliError;
use crate::output::*;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RegressArgs {
    /// Scenario folders or files (default: scenarios/).
    pub paths: Vec<PathBuf>,
    /// Run the stages in this process (the default, and the only mode for now; fault cases
    /// always run across the stage processes).
    #[arg(long)]
    pub in_process: bool,
    /// Override a key in every scenario (e.g. --set duration=2), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Where the reports and the baseline live.
    #[arg(long, default_value = "reports")]
    pub reports: PathBuf,
    /// The baseline file (default: REPORTS/baseline.json).
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    /// Rewrite the baseline from this run (on purpose: review the diff before committing).
    #[arg(long)]
    pub update_baseline: bool,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn execute(a: &RegressArgs) -> Result<(), CliError> {
    use crate::regress;
    let paths = if a.paths.is_empty() {
        vec![PathBuf::from("scenarios")]
    } else {
        a.paths.clone()
    };
    let files = regress::discover(&paths).map_err(CliError::input)?;
    let mut cases = Vec::new();
    for f in &files {
        cases.extend(regress::expand(f, &a.sets)?);
    }
    let baseline_path = a
        .baseline
        .clone()
        .unwrap_or_else(|| a.reports.join("baseline.json"));
    let baseline: regress::Baseline = match std::fs::read_to_string(&baseline_path) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| {
            CliError::input(format!(
                "{}: not a baseline file: {e}",
                baseline_path.display()
            ))
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => regress::Baseline::default(),
        Err(e) => {
            return Err(CliError::input(format!(
                "{}: cannot read: {e}",
                baseline_path.display()
            )))
        }
    };
    let mode = if cases.iter().any(|c| c.scenario.fault.is_some()) {
        "in-process; fault cases multi-process"
    } else {
        "in-process"
    };
    let pb = indicatif::ProgressBar::new(0);
    pb.set_style(
        indicatif::ProgressStyle::with_template("regress {bar:40} {pos}/{len} runs {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let outcome = regress::run_all(
        cases,
        &baseline,
        &|c, seed| regress::run_case_in_process(&c.scenario, seed),
        &|c, seed| regress::run_fault_case(&c.scenario, seed),
        &pb,
    );
    let failed = outcome.rows.iter().filter(|r| r.failed()).count();
    std::fs::create_dir_all(&a.reports)
        .map_err(|e| CliError::run(format!("{}: cannot create: {e}", a.reports.display())))?;
    let md = a.reports.join("regress.md");
    let js = a.reports.join("regress.json");
    let summary = regress::summary_json(&outcome, mode);
    write_file(
        &md,
        &regress::markdown(&outcome.rows, &outcome.results, mode),
    )?;
    write_file(&js, &format!("{:#}\n", summary))?;
    if a.update_baseline {
        let b = regress::baseline_of(&outcome.results);
        write_file(
            &baseline_path,
            &format!("{:#}\n", serde_json::to_value(&b).unwrap_or_default()),
        )?;
        eprintln!(
            "bench: baseline rewritten: {} ({} cases)",
            baseline_path.display(),
            b.cases.len()
        );
    }
    if a.json {
        println!("{summary}");
    } else {
        print!("{}", regress::table(&outcome.rows));
        println!(
            "{} cases, {} checks: {}. Written: {}, {}",
            outcome.results.len(),
            outcome.rows.len(),
            if failed == 0 {
                "all passed".to_string()
            } else {
                format!("{failed} FAILED")
            },
            md.display(),
            js.display()
        );
    }
    if failed > 0 && !a.update_baseline {
        return Err(CliError::run(format!(
            "{failed} regression check(s) failed (see {})",
            md.display()
        )));
    }
    Ok(())
}
