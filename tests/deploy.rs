//! The batch-engine examples of deploy/ stay true: the GitHub Actions workflow parses as YAML
//! with a matrix of parts 1..=PARTS, the Slurm scripts' `--array` covers PARTS tasks, and every
//! `bench` command line in them parses with the bench's own command line (clap's `try_parse`),
//! runs `--partition K/PARTS` or `--merge`, and the merge runs the parts' very scenario paths and
//! options.

use clap::Parser;
use qc_bench::cli::{Cli, Cmd};

/// The bench command lines of a script or a workflow's `run:` text, with the variables
/// replaced by `vars` (every `$` must be replaced).
fn bench_lines(text: &str, vars: &[(&str, &str)]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for line in text.lines() {
        let l = line.trim();
        let Some(rest) = l
            .strip_prefix("./target/release/bench ")
            .or_else(|| l.strip_prefix("bench "))
        else {
            continue;
        };
        let mut s = rest.to_string();
        for (k, v) in vars {
            s = s.replace(k, v);
        }
        assert!(
            !s.contains('$'),
            "an unknown variable in `{l}` (after substitution: `{s}`)"
        );
        let mut words = vec!["bench".to_string()];
        words.extend(
            s.split_whitespace()
                .map(|w| w.trim_matches('"').to_string()),
        );
        out.push(words);
    }
    out
}

/// Parses a command line with the bench's CLI; returns the regress arguments.
fn regress_args(words: &[String]) -> qc_bench::cli::regress::RegressArgs {
    match Cli::try_parse_from(words) {
        Ok(Cli {
            cmd: Cmd::Regress(a),
        }) => a,
        Ok(other) => panic!("`{}` is not bench regress: {other:?}", words.join(" ")),
        Err(e) => panic!("`{}` does not parse: {e}", words.join(" ")),
    }
}

/// Checks a sweep's part and merge command lines: `part` for every k in 1..=parts has
/// `--partition k/parts`, the merge has `--merge`, and both run the same paths and options.
fn check_pair(part: &dyn Fn(usize) -> Vec<String>, merge: &[String], parts: usize) {
    let m = regress_args(merge);
    assert!(!m.merge.is_empty() && m.partition.is_none(), "{merge:?}");
    for k in 1..=parts {
        let words = part(k);
        let a = regress_args(&words);
        let p = a
            .partition
            .unwrap_or_else(|| panic!("{words:?}: no --partition"));
        assert_eq!((p.k, p.n), (k, parts), "{words:?}");
        assert_eq!(
            a.paths, m.paths,
            "the part and the merge run other scenarios"
        );
        assert_eq!(a.sets, m.sets);
        assert_eq!(a.seeds, m.seeds);
        // The merge reads the part files the parts write.
        let written = a.reports.join(p.file_name("regress"));
        let pattern = m.merge[0].display().to_string();
        let (pre, post) = pattern
            .split_once('*')
            .expect("the merge names the parts by a glob");
        let w = written.display().to_string();
        assert!(
            w.starts_with(pre) && w.ends_with(post),
            "the merge's `{pattern}` does not match the part's file {w}"
        );
    }
}

#[test]
fn the_github_actions_matrix_names_existing_commands_and_flags() {
    let text = std::fs::read_to_string("deploy/github-actions/regress-sweep.yml").unwrap();
    let y: serde_norway::Value = serde_norway::from_str(&text).expect("the workflow is YAML");
    let parts = y["env"]["PARTS"].as_u64().expect("env.PARTS") as usize;
    let matrix: Vec<u64> = y["jobs"]["part"]["strategy"]["matrix"]["part"]
        .as_sequence()
        .expect("jobs.part.strategy.matrix.part")
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(
        matrix,
        (1..=parts as u64).collect::<Vec<_>>(),
        "the matrix is parts 1..=PARTS"
    );
    assert_eq!(y["jobs"]["merge"]["needs"].as_str(), Some("part"));
    let runs = |job: &str| -> String {
        y["jobs"][job]["steps"]
            .as_sequence()
            .unwrap()
            .iter()
            .filter_map(|s| s["run"].as_str())
            .collect::<Vec<_>>()
            .join("\n")
    };
    let merge = bench_lines(&runs("merge"), &[("${{ inputs.seeds }}", "100")]);
    assert_eq!(merge.len(), 1, "one bench command in the merge job");
    let part_text = runs("part");
    let part = |k: usize| {
        let ks = k.to_string();
        let ps = parts.to_string();
        let l = bench_lines(
            &part_text,
            &[
                ("${{ inputs.seeds }}", "100"),
                ("${{ matrix.part }}", &ks),
                ("${{ env.PARTS }}", &ps),
            ],
        );
        assert_eq!(l.len(), 1, "one bench command in the part job");
        l[0].clone()
    };
    check_pair(&part, &merge[0], parts);
    // The workflow's default seed count is a valid --seeds.
    let seeds = y["on"]["workflow_dispatch"]["inputs"]["seeds"]["default"]
        .as_str()
        .unwrap();
    assert!(seeds.parse::<u64>().unwrap() >= 1);
}

#[test]
fn the_slurm_array_names_existing_commands_and_flags() {
    let part_text = std::fs::read_to_string("deploy/slurm/regress-part.sbatch").unwrap();
    let merge_text = std::fs::read_to_string("deploy/slurm/regress-merge.sbatch").unwrap();
    let submit = std::fs::read_to_string("deploy/slurm/submit.sh").unwrap();
    for t in [&part_text, &merge_text] {
        assert!(t.starts_with("#!/bin/bash\n"));
        // Every #SBATCH line is `#SBATCH --key=value` (sbatch ignores the rest silently).
        for l in t.lines().filter(|l| l.starts_with("#SBATCH")) {
            let opt = l
                .strip_prefix("#SBATCH --")
                .unwrap_or_else(|| panic!("`{l}`"));
            let (k, v) = opt.split_once('=').unwrap_or_else(|| panic!("`{l}`"));
            assert!(
                ["job-name", "array", "cpus-per-task", "time", "output"].contains(&k)
                    && !v.is_empty(),
                "`{l}`"
            );
        }
    }
    let array = part_text
        .lines()
        .find_map(|l| l.strip_prefix("#SBATCH --array="))
        .expect("an #SBATCH --array line");
    let (lo, hi) = array.split_once('-').unwrap();
    assert_eq!(lo, "0", "the tasks count from 0 (K = task + 1)");
    let tasks = hi.parse::<usize>().unwrap() + 1;
    let parts: usize = part_text
        .lines()
        .find_map(|l| l.strip_prefix("PARTS="))
        .expect("PARTS=")
        .parse()
        .unwrap();
    assert_eq!(
        tasks, parts,
        "--array=0-{hi} runs {tasks} tasks but PARTS={parts}"
    );
    assert!(part_text.contains("K=$((SLURM_ARRAY_TASK_ID + 1))"));
    let merge = bench_lines(&merge_text, &[("$SEEDS", "100")]);
    assert_eq!(merge.len(), 1);
    let part = |k: usize| {
        let p = format!("{k}/{parts}");
        let l = bench_lines(&part_text, &[("$SEEDS", "100"), ("$K/$PARTS", &p)]);
        assert_eq!(l.len(), 1);
        l[0].clone()
    };
    check_pair(&part, &merge[0], parts);
    // submit.sh submits both, the merge after every task succeeded.
    assert!(submit.contains("sbatch --parsable --export=ALL deploy/slurm/regress-part.sbatch"));
    assert!(submit
        .contains("--dependency=afterok:\"$jid\" --export=ALL deploy/slurm/regress-merge.sbatch"));
}
