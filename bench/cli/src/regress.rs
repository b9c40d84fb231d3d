//! `bench regress`: the scenario library against its bands and the committed baseline.

use crate::error::CliError;
use clap::Args;
use qc_analysis::output::*;
use qc_suites::partition::{self, PartFile, Partition};
use qc_suites::regress;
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
    /// Run every scenario on seeds 1..=N instead of its own seeds (a suite becomes a study).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: Option<u64>,
    /// Run only part K of N of the jobs (the (case, seed) pairs, round robin) and write
    /// REPORTS/regress.part-K-of-N.json instead of the reports; `--merge` combines the parts.
    #[arg(long, value_name = "K/N", conflicts_with_all = ["merge", "update_baseline"])]
    pub partition: Option<Partition>,
    /// Run nothing: combine the part files of `--partition 1/N` .. `N/N` (made with the same
    /// paths, --set and --seeds) into the reports the whole run writes, byte for byte.
    #[arg(long, value_name = "PARTS", num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// Also write the verdicts as JUnit XML to this file (one testcase per check, a suite per
    /// scenario file), for a CI's test view. With GITHUB_STEP_SUMMARY set (GitHub Actions),
    /// the Markdown table is appended there in any case.
    #[arg(long, value_name = "FILE", conflicts_with = "partition")]
    pub junit: Option<PathBuf>,
    /// Also write the robustness page of the cases with signal faults (`[[faults]]`) to this
    /// Markdown file: per fault case and controller, whether every band held on every seed,
    /// the faulted and paired (same seed, no fault) metrics, their per-seed differences, the
    /// recovery and the phase each fault's window fell in (e.g. reports/faults/robustness.md).
    #[arg(long, value_name = "FILE", conflicts_with = "partition")]
    pub robustness: Option<PathBuf>,
}

pub fn execute(a: &RegressArgs) -> Result<(), CliError> {
    let paths = if a.paths.is_empty() {
        vec![PathBuf::from("scenarios")]
    } else {
        a.paths.clone()
    };
    let files = regress::discover(&paths)?;
    let mut cases = Vec::new();
    for f in &files {
        cases.extend(regress::expand(f, &a.sets)?);
    }
    if let Some(n) = a.seeds {
        for c in &mut cases {
            c.seeds = (1..=n).collect();
        }
    }
    if let Some(file) = &a.robustness {
        if !cases.iter().any(|c| !c.scenario.faults.is_empty()) {
            return Err(CliError::input(format!(
                "--robustness {}: no scenario of {} has signal faults ([[faults]])",
                file.display(),
                paths
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let jobs = regress::jobs_of(&cases);
    let fp = partition::fingerprint(&regress::describe(&cases));
    let baseline_path = a
        .baseline
        .clone()
        .unwrap_or_else(|| a.reports.join("baseline.json"));
    let baseline = read_baseline(&baseline_path)?;
    let mode = if cases.iter().any(|c| c.scenario.fault.is_some()) {
        "in-process; fault cases multi-process"
    } else {
        "in-process"
    };
    let pb = crate::progress::Bar::new("regress {bar:40} {pos}/{len} runs {elapsed}");
    let run = |c: &regress::Case, seed| regress::run_case_in_process(&c.scenario, seed);
    let run_fault = |c: &regress::Case, seed| regress::run_fault_case(&c.scenario, seed);
    let mut throughput = None;
    let results = if let Some(part) = a.partition {
        let share = part.share(jobs.len());
        let (results, t) = regress::run_jobs(&cases, &jobs, &share, &run, &run_fault, &pb);
        let file = PartFile::new(
            "regress",
            fp,
            jobs.len(),
            part,
            share.into_iter().zip(results).collect(),
        );
        return write_part(&a.reports, part, &file, jobs.len(), &t);
    } else if !a.merge.is_empty() {
        partition::merge(&a.merge, "regress", &fp, jobs.len())?
    } else {
        let all: Vec<usize> = (0..jobs.len()).collect();
        let (results, t) = regress::run_jobs(&cases, &jobs, &all, &run, &run_fault, &pb);
        throughput = Some(t);
        results
    };
    let outcome = regress::assemble(cases, &jobs, results, &baseline);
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
    publish_for_ci(a, &outcome, mode, &md)?;
    if let Some(file) = &a.robustness {
        write_robustness(a, &paths, &outcome, file)?;
    }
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
        if let Some(t) = throughput {
            eprintln!("{}", t.line());
        }
    } else {
        print_outcome(&outcome, failed, &md, &js, throughput.as_ref());
    }
    if failed > 0 && !a.update_baseline {
        return Err(CliError::run(format!(
            "{failed} regression check(s) failed (see {})",
            md.display()
        )));
    }
    Ok(())
}

/// The JUnit file (`--junit`) and, under GitHub Actions, the step summary.
fn publish_for_ci(
    a: &RegressArgs,
    outcome: &regress::Outcome,
    mode: &str,
    md: &std::path::Path,
) -> Result<(), CliError> {
    if let Some(file) = &a.junit {
        write_file_and_folder(file, &regress::junit::document(outcome))?;
    }
    if let Some(summary) = std::env::var_os("GITHUB_STEP_SUMMARY").filter(|p| !p.is_empty()) {
        let text = regress::step_summary(
            &outcome.rows,
            &outcome.results,
            mode,
            md,
            regress::STEP_SUMMARY_LIMIT,
        );
        append_file(std::path::Path::new(&summary), &text)?;
    }
    Ok(())
}

/// `--robustness FILE`: the page of the cases with signal faults.
fn write_robustness(
    a: &RegressArgs,
    paths: &[PathBuf],
    outcome: &regress::Outcome,
    file: &std::path::Path,
) -> Result<(), CliError> {
    let mut command = String::from("bench regress");
    for p in paths {
        command.push_str(&format!(" {}", p.display()));
    }
    for s in &a.sets {
        command.push_str(&format!(" --set {s}"));
    }
    if let Some(n) = a.seeds {
        command.push_str(&format!(" --seeds {n}"));
    }
    command.push_str(&format!(" --robustness {}", file.display()));
    let page =
        regress::robustness::robustness_page(&outcome.results, &command).ok_or_else(|| {
            CliError::input(format!(
                "--robustness {}: no case of this run has signal faults ([[faults]])",
                file.display()
            ))
        })?;
    Ok(write_file_and_folder(file, &page)?)
}

/// The committed baseline (none yet: an empty one, every case "new").
fn read_baseline(path: &std::path::Path) -> Result<regress::Baseline, CliError> {
    match std::fs::read_to_string(path) {
        Ok(t) => serde_json::from_str(&t)
            .map_err(|e| CliError::input(format!("{}: not a baseline file: {e}", path.display()))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(regress::Baseline::default()),
        Err(e) => Err(CliError::input(format!(
            "{}: cannot read: {e}",
            path.display()
        ))),
    }
}

/// `--partition K/N`: writes the part file into the reports folder and says so.
fn write_part(
    reports: &std::path::Path,
    part: Partition,
    file: &PartFile<regress::JobResult>,
    jobs: usize,
    t: &regress::Throughput,
) -> Result<(), CliError> {
    std::fs::create_dir_all(reports)
        .map_err(|e| CliError::run(format!("{}: cannot create: {e}", reports.display())))?;
    let path = reports.join(part.file_name("regress"));
    write_file(&path, &file.to_text()?)?;
    println!(
        "part {part}: {} of {jobs} runs. Written: {} (combine the parts with --merge)",
        file.results.len(),
        path.display()
    );
    println!("{}", t.line());
    Ok(())
}

/// The table, the one-line verdict and the throughput, for a terminal.
fn print_outcome(
    outcome: &regress::Outcome,
    failed: usize,
    md: &std::path::Path,
    js: &std::path::Path,
    throughput: Option<&regress::Throughput>,
) {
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
    if let Some(t) = throughput {
        println!("{}", t.line());
    }
}
