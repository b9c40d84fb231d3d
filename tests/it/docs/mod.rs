//! The documentation as the tests read it: the pages (README.md and docs/*.md), their fenced
//! blocks, and the marker that keeps a block out of `tests/it/readme.rs`'s runs.
//!
//! The pages' own checks are here too: every relative link resolves (`links`), and the
//! command-line reference of docs/cli.md is the bench's `--help` (`cli_help`).

pub mod cli_help;
pub mod links;

use std::path::{Path, PathBuf};

/// A line `<!-- not run by tests/it/readme.rs: REASON -->` just before a fenced `sh` block keeps
/// that block out of the runs (the REASON names the test that runs those commands instead).
pub const NOT_RUN: &str = "<!-- not run by tests/it/readme.rs:";

pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A page of the documentation: its path relative to the repository's root, and its text.
pub struct Page {
    pub path: PathBuf,
    pub text: String,
}

/// README.md, then docs/*.md in name order.
pub fn pages() -> Vec<Page> {
    let mut paths = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| PathBuf::from("docs").join(p.file_name().unwrap()))
        .collect();
    docs.sort();
    paths.extend(docs);
    paths
        .into_iter()
        .map(|path| {
            let text = std::fs::read_to_string(root().join(&path)).unwrap();
            Page { path, text }
        })
        .collect()
}

/// One fenced block of a page.
pub struct Block {
    /// The info string (`sh`, `toml`, empty, ...).
    pub info: String,
    pub lines: Vec<String>,
    /// The line before the opening fence is a [`NOT_RUN`] marker.
    pub not_run: bool,
}

/// The fenced blocks of a Markdown text, in order.
pub fn fenced_blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut cur: Option<Block> = None;
    let mut prev = "";
    for line in text.lines() {
        let trimmed = line.trim_start();
        if let Some(info) = trimmed.strip_prefix("```") {
            match cur.take() {
                Some(b) => out.push(b),
                None => {
                    cur = Some(Block {
                        info: info.trim().to_string(),
                        lines: Vec::new(),
                        not_run: prev.starts_with(NOT_RUN),
                    })
                }
            }
        } else if let Some(b) = cur.as_mut() {
            b.lines.push(line.to_string());
        }
        if !trimmed.is_empty() {
            prev = trimmed;
        }
    }
    out
}

/// A page's text without its fenced blocks (the prose, where links and inline code live).
pub fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            inside = !inside;
            out.push('\n');
            continue;
        }
        if !inside {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
}

/// Every [`NOT_RUN`] marker is followed by a fenced `sh` block: a marker left behind elsewhere
/// would say something about a block that does not exist.
#[test]
fn every_not_run_marker_is_on_a_shell_block() {
    for page in pages() {
        let lines: Vec<&str> = page.text.lines().map(str::trim).collect();
        for (i, l) in lines.iter().enumerate() {
            if !l.starts_with(NOT_RUN) {
                continue;
            }
            assert!(
                l.ends_with("-->") && l.len() > NOT_RUN.len() + 5,
                "{}:{}: the marker gives a reason and closes: {l}",
                page.path.display(),
                i + 1
            );
            let next = lines[i + 1..].iter().find(|x| !x.is_empty());
            assert_eq!(
                next,
                Some(&"```sh"),
                "{}:{}: a not-run marker must stand just before a ```sh block",
                page.path.display(),
                i + 1
            );
        }
    }
}
