//! The README and the pages of `docs/` are what a new user reads and types: every command line
//! they show is run here, and the way a user meets the bench (a copied binary, the CI script) is
//! checked. `docs/` (the module) reads the pages and checks their links and the generated
//! command-line reference.
//!
//! - Every fenced `sh` block's lines, in README.md and docs/*.md, are run as written
//!   (`cargo run --release --` becomes the bench binary; the test command is checked against
//!   `.ci/run`, not run), with long durations shortened: `--duration S` over 2 s -> 0.4 s,
//!   `--set duration=X` -> 1 s, and a realtime `bench run` gets `--set duration=0.5`; a path
//!   under `/tmp/` is put in the page's sandbox. A block whose previous line is
//!   `<!-- not run by tests/it/readme.rs: REASON -->` is not run (REASON names the test that
//!   runs it: a Python venv, a C compiler, a host that serves until stopped).
//! - Every line of the command synopsis (the fenced block of `bench ...` lines in docs/cli.md)
//!   is expanded with every optional group included (the first alternative of `a|b`) and its
//!   placeholders replaced by real values (SCENARIO, RUN.mcap, DIR, N, ...), and run.
//! - Every inline `` `bench VERB ARGS` `` with arguments, in any page but the contributor's
//!   docs/architecture.md, is expanded the same way and must parse (a run may fail by design,
//!   e.g. a fault scenario, but clap must accept it).
//!
//! The commands run in a sandbox folder holding copies of `scenarios/`, `reports/`, `docs/` and
//! the README, so nothing is written into the checkout.

use crate::common::{bench, tmpdir};
use crate::docs::{fenced_blocks, pages, root, Page};
use std::path::{Path, PathBuf};
use std::process::Command;

const CI_RUN: &str = include_str!("../../.ci/run");
/// The page with the command synopsis.
const CLI_PAGE: &str = "docs/cli.md";

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// A folder with copies of the repository's scenarios, reports, docs and README.
fn sandbox(tag: &str) -> PathBuf {
    let dir = tmpdir(tag);
    for d in ["scenarios", "reports", "docs"] {
        copy_dir(&root().join(d), &dir.join(d));
    }
    std::fs::copy(root().join("README.md"), dir.join("README.md")).unwrap();
    dir
}

/// The lines of a page's fenced `sh` blocks that run (comments and blank lines left out).
fn shell_commands(page: &Page) -> Vec<String> {
    fenced_blocks(&page.text)
        .into_iter()
        .filter(|b| b.info == "sh" && !b.not_run)
        .flat_map(|b| b.lines)
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect()
}

fn readme() -> Page {
    pages()
        .into_iter()
        .next()
        .expect("README.md is the first page")
}

/// The synopsis: the fenced block of docs/cli.md (no info string) whose lines start with
/// `bench `; an indented line continues the one above.
fn synopsis() -> Vec<String> {
    let text = std::fs::read_to_string(root().join(CLI_PAGE)).unwrap();
    let block = fenced_blocks(&text)
        .into_iter()
        .find(|b| {
            b.info.is_empty() && b.lines.iter().filter(|l| l.starts_with("bench ")).count() > 3
        })
        .expect("docs/cli.md has a command synopsis block");
    let mut out: Vec<String> = Vec::new();
    for l in block.lines {
        if l.starts_with("bench ") {
            out.push(l.trim().to_string());
        } else if !l.trim().is_empty() {
            let last = out.last_mut().expect("a continuation line after a command");
            last.push(' ');
            last.push_str(l.trim());
        }
    }
    out
}

/// The page whose inline spans are not commands to type: docs/architecture.md is for a
/// contributor and names partial command lines (`bench run --live`, `bench stage ROLE ...`)
/// beside the code that serves them.
const PARTIAL_SPANS: &str = "docs/architecture.md";

/// The inline `` `bench VERB ...` `` spans that have arguments, in the prose of every page but
/// [`PARTIAL_SPANS`].
fn inline_invocations() -> Vec<String> {
    let mut out = Vec::new();
    for page in pages()
        .into_iter()
        .filter(|p| p.path != Path::new(PARTIAL_SPANS))
    {
        for (i, part) in crate::docs::prose(&page.text).split('`').enumerate() {
            if i % 2 == 1 && part.starts_with("bench ") && part.split_whitespace().count() > 2 {
                out.push(part.to_string());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// Expands a synopsis line: optional groups included with their first alternative, `a|b`
/// values by their first, `...` dropped.
fn expand(line: &str) -> Vec<String> {
    let mut tokens = Vec::new();
    let chars: Vec<char> = line.chars().collect();
    expand_seq(&chars, &mut 0, &mut tokens);
    tokens
}

fn expand_seq(c: &[char], i: &mut usize, out: &mut Vec<String>) {
    let mut word = String::new();
    let mut skipping = false; // after a top-level `|` inside a group: the other alternatives
    let flush = |word: &mut String, out: &mut Vec<String>, skipping: bool| {
        if !word.is_empty() && !skipping && word != "..." {
            let first = word.split('|').next().unwrap_or("").to_string();
            if !first.is_empty() {
                out.push(first);
            }
        }
        word.clear();
    };
    while *i < c.len() {
        let ch = c[*i];
        *i += 1;
        match ch {
            '[' => {
                flush(&mut word, out, skipping);
                let mut inner = Vec::new();
                expand_seq(c, i, &mut inner);
                if !skipping {
                    out.extend(inner);
                }
            }
            ']' => {
                flush(&mut word, out, skipping);
                return;
            }
            c if c.is_whitespace() => flush(&mut word, out, skipping),
            '|' if word.is_empty() => skipping = true,
            _ => word.push(ch),
        }
    }
    flush(&mut word, out, skipping);
}

/// Real values for the synopsis's placeholders.
struct Values {
    dir: PathBuf,
    scenario: String,
    log: String,
}

impl Values {
    fn substitute(&self, verb: &str, tokens: &[String]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for (n, t) in tokens.iter().enumerate() {
            let prev = if n > 0 { tokens[n - 1].as_str() } else { "" };
            let fresh = |name: &str| {
                self.dir
                    .join(format!("{verb}-{n}-{name}"))
                    .display()
                    .to_string()
            };
            let v = match t.as_str() {
                "SCENARIO" => self.scenario.clone(),
                "RUN.mcap" | "A.mcap" | "B.mcap" | "DIR/run.mcap" => self.log.clone(),
                "DIR" if prev.starts_with("--") => fresh("out"),
                "DIR" if verb == "study" => "scenarios/thesis".into(),
                "DIR" => "scenarios/passive_road_b.toml".into(),
                "FILE" => fresh("file.md"),
                "M" => "-0.15092".into(),
                "D1,D2,D3" => "35689,27862,10000".into(),
                "S" => "0.4".into(),
                "X" => "50".into(),
                "ADDR" => "127.0.0.1:0".into(),
                "D" => "2s".into(),
                "KIND:N" => "cpu:1".into(),
                "K/N" => "1/1".into(),
                "SEEDS" | "\"$SEEDS\"" => "2".into(),
                "K/8" => "1/8".into(),
                "SCENARIOS" => "scenarios/passive_road_b.toml".into(),
                "key=value" if verb == "regress" => "road.speed=20.0".into(),
                "key=value" => "duration=0.5".into(),
                "N" => match prev {
                    "--seeds" | "--rounds" => "2",
                    "--seed" => "3",
                    "--ticks" => "2000",
                    "--spin-us" => "100",
                    "--watchdog-ms" => "2000",
                    "--rss-bound-kib" => "65536",
                    _ => "1",
                }
                .into(),
                "--stages" if tokens.get(n + 1).is_none_or(|x| x.starts_with("--")) => {
                    out.push("--stages".into());
                    "estimator,controller".into()
                }
                _ => t.clone(),
            };
            out.push(v);
        }
        out
    }
}

/// A literal command's paths under `/tmp/` put in the sandbox `dir`, so that a page can name
/// the path a user would type without the test writing outside its own folder.
fn sandboxed(dir: &Path, args: Vec<String>) -> Vec<String> {
    args.into_iter()
        .map(|a| match a.strip_prefix("/tmp/") {
            Some(rest) => dir.join("tmp").join(rest).display().to_string(),
            None => a,
        })
        .collect()
}

/// A `--duration` value in seconds (`90`, `90s`, `10m`, `1h`), if it reads as one.
fn seconds(v: &str) -> Option<f64> {
    let (num, unit) = match v.strip_suffix(['s', 'm', 'h']) {
        Some(n) => (n, &v[n.len()..]),
        None => (v, "s"),
    };
    let scale = match unit {
        "m" => 60.0,
        "h" => 3600.0,
        _ => 1.0,
    };
    num.parse::<f64>().ok().map(|x| x * scale)
}

/// Shortens a literal command: long durations (over 2 s) to test length.
fn shorten(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut it = args.iter().peekable();
    while let Some(a) = it.next() {
        out.push(a.clone());
        if a == "--duration" {
            let v = it.next().cloned().unwrap_or_default();
            let short = seconds(&v).is_some_and(|s| s <= 2.0);
            out.push(if short { v } else { "0.4".into() });
        } else if a == "--set" && it.peek().is_some_and(|v| v.starts_with("duration=")) {
            it.next();
            out.push("duration=1".into());
        }
    }
    // A verb whose default duration is long (`bench soak`: an hour) gets a test length when
    // the line names none.
    let timed = out.first().is_some_and(|v| v == "soak" || v == "latency");
    if timed && !out.iter().any(|a| a == "--duration") {
        out.extend(["--duration".into(), "0.4".into()]);
    }
    let realtime = out
        .windows(2)
        .any(|w| w[0] == "--pace" && w[1] == "realtime");
    if out.first().is_some_and(|v| v == "run") && realtime {
        out.extend(["--set".into(), "duration=0.5".into()]);
    }
    out
}

fn run_in(dir: &Path, args: &[String]) -> std::process::Output {
    bench().args(args).current_dir(dir).output().unwrap()
}

fn describe(args: &[String], out: &std::process::Output) -> String {
    format!(
        "`bench {}` exited with {:?}\nstdout: {}\nstderr: {}",
        args.join(" "),
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn values(sb: &Path) -> Values {
    let scenario = sb.join("short.toml");
    std::fs::write(
        &scenario,
        "name = \"short\"\nduration = 0.5\n[estimator]\nds0_phase = true\nmax_time = 0.5\n[controller]\nkind = \"osmc\"\n",
    )
    .unwrap();
    let logdir = sb.join("log");
    let args: Vec<String> = [
        "run",
        scenario.to_str().unwrap(),
        "--out",
        logdir.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    let out = run_in(sb, &args);
    assert!(out.status.success(), "{}", describe(&args, &out));
    Values {
        dir: sb.to_path_buf(),
        scenario: scenario.display().to_string(),
        log: logdir.join("run.mcap").display().to_string(),
    }
}

/// The bench's first command as the README gives it.
fn first_command() -> String {
    shell_commands(&readme())
        .into_iter()
        .find(|c| c.starts_with("cargo run"))
        .expect("the README's first command is a `cargo run`")
}

fn test_command() -> String {
    shell_commands(&readme())
        .into_iter()
        .find(|c| c.contains("cargo test"))
        .expect("the README gives the test command")
}

#[test]
fn ci_runs_the_readmes_first_command_and_its_test_command_exactly() {
    let ci: Vec<&str> = CI_RUN.lines().map(str::trim).collect();
    let first = first_command();
    let test = test_command();
    let at = |c: &str| ci.iter().position(|l| *l == c);
    let f = at(&first).unwrap_or_else(|| panic!(".ci/run does not run `{first}`"));
    let t = at(&test).unwrap_or_else(|| panic!(".ci/run does not run `{test}`"));
    assert!(
        f < t,
        ".ci/run must run the first command before the tests build the rest"
    );
}

/// Runs the shell lines of one page in a sandbox of its own; returns how many ran.
fn run_shell_lines_of(page: &Page, tag: &str) -> usize {
    let sb = sandbox(tag);
    let test = test_command();
    let mut ran = 0;
    for line in shell_commands(page) {
        if line == test {
            continue; // this is the command that runs these tests; .ci/run runs it
        }
        let Some(rest) = ["cargo run --release -- ", "bench ", "target/release/bench "]
            .iter()
            .find_map(|p| line.strip_prefix(p))
        else {
            panic!(
                "{}: shell line is not a bench command: {line}\n(a block that must not run here \
                 gets the line `{} REASON -->` before it)",
                page.path.display(),
                crate::docs::NOT_RUN
            );
        };
        let rest = rest.split(" #").next().unwrap_or(rest);
        let words = rest.split_whitespace().map(String::from).collect();
        let args = shorten(&sandboxed(&sb, words));
        let out = run_in(&sb, &args);
        assert!(
            out.status.success(),
            "{}: {}",
            page.path.display(),
            describe(&args, &out)
        );
        ran += 1;
    }
    ran
}

#[test]
fn every_shell_command_of_the_readme_runs() {
    let ran = run_shell_lines_of(&readme(), "readme-sh");
    assert!(ran >= 3, "only {ran} README shell commands found");
}

#[test]
fn every_shell_command_of_the_docs_pages_runs() {
    let mut ran = Vec::new();
    for (n, page) in pages().iter().enumerate().skip(1) {
        ran.push((
            page.path.clone(),
            run_shell_lines_of(page, &format!("docs-sh-{n}")),
        ));
    }
    let total: usize = ran.iter().map(|r| r.1).sum();
    assert!(total >= 10, "only {total} shell commands in docs/: {ran:?}");
    for page in [
        "docs/cli.md",
        "docs/logs.md",
        "docs/latency.md",
        "docs/live.md",
    ] {
        assert!(
            ran.iter().any(|(p, n)| p == Path::new(page) && *n > 0),
            "{page} ran no command: {ran:?}"
        );
    }
}

#[test]
fn every_synopsis_line_of_the_cli_page_runs() {
    let sb = sandbox("readme-syn");
    let vals = values(&sb);
    let lines = synopsis();
    assert!(lines.len() >= 10, "synopsis has {} lines", lines.len());
    for line in lines {
        let tokens = expand(&line);
        assert_eq!(tokens[0], "bench", "{line}");
        let verb = tokens[1].clone();
        let args = vals.substitute(&verb, &tokens[1..]);
        let out = run_in(&sb, &args);
        assert!(
            out.status.success(),
            "synopsis `{line}`:\n{}",
            describe(&args, &out)
        );
    }
}

/// Every inline bench invocation of the pages parses: clap accepts it, with its placeholders
/// replaced by real values. It is parsed in this process by the bench's own command-line
/// definition (what the binary parses its arguments with), not run: running each one (a study,
/// a soak, ...) took four minutes and checked nothing more than that it parsed.
#[test]
fn every_inline_invocation_of_the_documentation_parses() {
    use clap::Parser;
    let sb = sandbox("readme-inline");
    let vals = values(&sb);
    let spans = inline_invocations();
    assert!(spans.len() >= 5, "{spans:?}");
    let mut refused = Vec::new();
    for span in spans {
        let tokens = expand(&span);
        let verb = tokens[1].clone();
        let args = shorten(&sandboxed(&sb, vals.substitute(&verb, &tokens[1..])));
        let argv = std::iter::once("bench".to_string()).chain(args.clone());
        if let Err(e) = qc_cli::Cli::try_parse_from(argv) {
            let shown = matches!(
                e.kind(),
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
            );
            if !shown {
                refused.push(format!("`{span}` (as `bench {}`): {e}", args.join(" ")));
            }
        }
    }
    assert!(refused.is_empty(), "do not parse:\n{}", refused.join("\n"));
}

#[test]
fn synopsis_expansion_takes_every_group_and_the_first_alternative() {
    assert_eq!(
        expand("bench run SCENARIO [--pace max|realtime] [--out DIR | --no-record] [--set key=value ...]"),
        ["bench", "run", "SCENARIO", "--pace", "max", "--out", "DIR", "--set", "key=value"]
    );
    assert_eq!(
        expand("bench regress [DIR|FILE ...]"),
        ["bench", "regress", "DIR"]
    );
}

/// A `bench` binary copied alone into an empty folder runs the multi-process bench: it starts
/// the stage processes from its own executable.
#[test]
fn the_bench_binary_copied_alone_runs_the_multiprocess_bench() {
    let dir = tmpdir("solo");
    let exe = dir.join("bench");
    std::fs::copy(env!("CARGO_BIN_EXE_bench"), &exe).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        "duration = 1.0\n[controller]\nkind = \"osmc\"\n",
    )
    .unwrap();
    let out = Command::new(&exe)
        .args(["run", "s.toml", "--no-record", "--json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "copied bench failed: {err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["ticks"], 1000, "{v}");
    assert!(
        v["timing"].is_object(),
        "a multi-process run has timing: {v}"
    );
    // Only the bench binary is in the folder (plus the scenario): nothing else was needed.
    let files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
}

/// The end-to-end tests are one binary (`tests/it/main.rs`; the root package has
/// `autotests = false`): a file beside it that main.rs does not declare, or a suite left in
/// tests/, is never compiled or run. tests/temp_paths.rs was such a file once.
#[test]
fn every_suite_is_a_module_of_the_one_test_binary() {
    let main = std::fs::read_to_string("tests/it/main.rs").unwrap()
        + &std::fs::read_to_string("tests/it/slow.rs").unwrap();
    let mut stray = Vec::new();
    for e in std::fs::read_dir("tests/it").unwrap() {
        let path = e.unwrap().path();
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let declared = main.lines().any(|l| {
            let l = l.trim();
            l == format!("mod {stem};") || l == format!("#[path = \"{stem}.rs\"]")
        });
        let module = path.is_dir() || path.extension().is_some_and(|x| x == "rs");
        if module && stem != "main" && stem != "slow" && !declared {
            stray.push(path);
        }
    }
    for e in std::fs::read_dir("tests").unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "rs") {
            stray.push(path);
        }
    }
    assert!(
        stray.is_empty(),
        "not modules of tests/it/main.rs: {stray:?}"
    );
}
