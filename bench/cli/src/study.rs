//! `bench study [DIR]`: the thesis's chapter 7, reproduced or refuted (the work is
//! `qc_suites::study`'s).

use crate::error::CliError;
use clap::Args;
use qc_analysis::output::{update_readme, write_file, write_file_and_folder};
use qc_suites::partition::{self, PartFile, Partition};
use qc_suites::study::{cases, claims, junit, markdown, DEFAULT_DIR, DEFAULT_OUT};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// The study's scenario folder (its *.toml files).
    #[arg(default_value = DEFAULT_DIR)]
    pub dir: PathBuf,
    /// Seeds 1..=N for every case (default: the files' own [sweep] seeds).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Where the report and its figures go.
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Also replace the study block of this README (between `<!-- study:begin -->` and
    /// `<!-- study:end -->`) with the counts and the summary table.
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Run only part K of N of the jobs (the (case, seed) pairs, round robin) and write
    /// OUT/study.part-K-of-N.json instead of the report; `--merge` combines the parts.
    #[arg(long, value_name = "K/N", conflicts_with = "merge")]
    pub partition: Option<Partition>,
    /// Run nothing: combine the part files of `--partition 1/N` .. `N/N` (made with the same
    /// folder and --seeds) into the report the whole study writes, byte for byte.
    #[arg(long, value_name = "PARTS", num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// Also write the claims as JUnit XML to this file (one testcase per claim, grouped by the
    /// report's sections; a claim that does not hold is a failure), for a CI's test view.
    #[arg(long, value_name = "FILE", conflicts_with = "partition")]
    pub junit: Option<PathBuf>,
}

/// The command line that makes this report (as the report names it; a merged report names the
/// unpartitioned command, whose bytes it has).
fn command_line(a: &StudyArgs) -> String {
    let mut c = "bench study".to_string();
    if a.dir != std::path::Path::new(DEFAULT_DIR) {
        c.push_str(&format!(" {}", a.dir.display()));
    }
    if let Some(n) = a.seeds {
        c.push_str(&format!(" --seeds {n}"));
    }
    if a.out != std::path::Path::new(DEFAULT_OUT) {
        c.push_str(&format!(" --out {}", a.out.display()));
    }
    c
}

/// Runs the study and writes the report.
pub fn execute(a: &StudyArgs) -> Result<(), CliError> {
    let plan = cases::plan(&a.dir, a.seeds)?;
    let fp = partition::fingerprint(&plan.describe());
    let n = plan.jobs.len();
    let results = if let Some(part) = a.partition {
        let share = part.share(n);
        let results = cases::run_jobs(&plan, &share)?;
        let file = PartFile::new(
            "study",
            fp,
            n,
            part,
            share.into_iter().zip(results).collect(),
        );
        std::fs::create_dir_all(&a.out)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", a.out.display())))?;
        let path = a.out.join(part.file_name("study"));
        write_file(&path, &file.to_text()?)?;
        println!(
            "part {part}: {} of {n} runs. Written: {} (combine the parts with --merge)",
            file.results.len(),
            path.display()
        );
        return Ok(());
    } else if !a.merge.is_empty() {
        partition::merge(&a.merge, "study", &fp, n)?
    } else {
        cases::run_jobs(&plan, &(0..n).collect::<Vec<_>>())?
    };
    let runs = cases::assemble(plan, results);
    let study = claims::build(&runs)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| CliError::run(format!("{}: cannot create: {e}", a.out.display())))?;
    #[cfg(feature = "figures")]
    qc_report::figures::study::write_all(&a.out, &study.figs)
        .map_err(|e| CliError::run(e.to_string()))?;
    let md = markdown::report(&study, &command_line(a), &runs.seeds);
    let path = a.out.join("README.md");
    write_file(&path, &md)?;
    if let Some(readme) = &a.readme {
        update_readme(readme, "study", &markdown::readme_block(&study))?;
    }
    if let Some(file) = &a.junit {
        write_file_and_folder(file, &junit::document(&study, runs.seconds()))?;
    }
    print!("{}", markdown::summary_table(&study));
    println!(
        "{} cases x {} seeds. Written: {}",
        runs.cases.len(),
        runs.seeds.len(),
        path.display()
    );
    Ok(())
}
