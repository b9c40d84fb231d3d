//! The batch-engine examples of deploy/ stay true: the GitHub Actions workflow parses as YAML
//! with a matrix of parts 1..=PARTS, the Slurm scripts' `--array` covers PARTS tasks, and every
//! `bench` command line in them parses with the bench's own command line (clap's `try_parse`),
//! runs `--partition K/PARTS` or `--merge`, and the merge runs the parts' very scenario paths and
//! options; the workflow passes actionlint and publishes the merge's JUnit file; the scripts
//! pass shellcheck. (tests/it/slurm.rs runs the Slurm scripts on a real single-node Slurm.)

use clap::Parser;
use qc_cli::{Cli, Cmd};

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
fn regress_args(words: &[String]) -> qc_cli::regress::RegressArgs {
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
    assert_eq!(
        y["env"]["SEEDS"].as_str(),
        Some("${{ inputs.seeds }}"),
        "the seeds reach the scripts as $SEEDS"
    );
    let merge = bench_lines(&runs("merge"), &[("$SEEDS", "100")]);
    assert_eq!(merge.len(), 1, "one bench command in the merge job");
    let part_text = runs("part");
    let part = |k: usize| {
        let ks = k.to_string();
        let ps = parts.to_string();
        let l = bench_lines(
            &part_text,
            &[
                ("$SEEDS", "100"),
                ("${{ matrix.part }}", &ks),
                ("${{ env.PARTS }}", &ps),
            ],
        );
        assert_eq!(l.len(), 1, "one bench command in the part job");
        l[0].clone()
    };
    check_pair(&part, &merge[0], parts);
    // The merge writes JUnit results, and a test-report step that runs whatever happened
    // before it publishes exactly that file.
    let junit = regress_args(&merge[0])
        .junit
        .expect("the merge writes --junit");
    let report = y["jobs"]["merge"]["steps"]
        .as_sequence()
        .unwrap()
        .iter()
        .find(|s| {
            s["uses"]
                .as_str()
                .is_some_and(|u| u.starts_with("mikepenz/action-junit-report@"))
        })
        .expect("a test-report step in the merge job");
    assert_eq!(report["if"].as_str(), Some("always()"));
    assert_eq!(
        report["with"]["report_paths"].as_str(),
        Some(junit.display().to_string().as_str())
    );
    assert_eq!(
        y["jobs"]["merge"]["permissions"]["checks"].as_str(),
        Some("write"),
        "the report step needs checks: write"
    );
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
        .find_map(|l| l.strip_prefix("PARTS=\"${PARTS:-"))
        .and_then(|l| l.strip_suffix("}\""))
        .expect("PARTS=\"${PARTS:-N}\"")
        .parse()
        .unwrap();
    assert_eq!(
        tasks, parts,
        "--array=0-{hi} runs {tasks} tasks but PARTS={parts}"
    );
    assert!(part_text.contains("K=$((SLURM_ARRAY_TASK_ID + 1))"));
    let vars = [("$SEEDS", "100"), ("$SCENARIOS", "scenarios/")];
    let merge = bench_lines(&merge_text, &vars);
    assert_eq!(merge.len(), 1);
    assert!(
        regress_args(&merge[0]).junit.is_some(),
        "the merge writes --junit"
    );
    let part = |k: usize| {
        let p = format!("{k}/{parts}");
        let mut v = vars.to_vec();
        v.push(("$K/$PARTS", &p));
        let l = bench_lines(&part_text, &v);
        assert_eq!(l.len(), 1);
        l[0].clone()
    };
    check_pair(&part, &merge[0], parts);
    // submit.sh submits both, PARTS tasks, the merge after every task succeeded.
    assert!(submit.contains("export PARTS=\"${PARTS:-8}\""));
    assert!(submit.contains(
        "sbatch --parsable --array=0-$((PARTS - 1)) --export=ALL deploy/slurm/regress-part.sbatch"
    ));
    assert!(submit
        .contains("--dependency=afterok:\"$jid\" --export=ALL deploy/slurm/regress-merge.sbatch"));
}

/// A tool that tests/requirements.txt installs into Python's scripts folder (pip's `bin`).
fn python_tool(name: &str) -> std::path::PathBuf {
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import sysconfig; print(sysconfig.get_path('scripts'))",
        ])
        .output()
        .expect("python3 runs");
    let dir = String::from_utf8(out.stdout).unwrap();
    let path = std::path::Path::new(dir.trim()).join(name);
    assert!(
        path.is_file(),
        "{}: not installed (python3 -m pip install -r tests/requirements.txt)",
        path.display()
    );
    path
}

#[test]
fn the_workflow_passes_actionlint_and_the_scripts_pass_shellcheck() {
    let shellcheck = python_tool("shellcheck");
    let o = std::process::Command::new(python_tool("actionlint"))
        .arg(format!("-shellcheck={}", shellcheck.display()))
        .arg("deploy/github-actions/regress-sweep.yml")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "actionlint:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let scripts = [
        "deploy/slurm/submit.sh",
        "deploy/slurm/local-cluster.sh",
        "deploy/slurm/regress-part.sbatch",
        "deploy/slurm/regress-merge.sbatch",
        ".ci/run",
    ];
    let o = std::process::Command::new(&shellcheck)
        .args(scripts)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "shellcheck:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}
