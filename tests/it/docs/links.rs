//! Every relative link of README.md and docs/*.md points at a file or folder that exists, and a
//! link to a heading of a Markdown page (`page.md#anchor`, `#anchor`) at a heading that exists
//! (GitHub's anchors: the heading's text, lower case, punctuation dropped, spaces as `-`).

use super::{pages, prose, root};
use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

/// The targets of the Markdown links and images of a text (`[text](target)`, `![alt](target)`),
/// outside code blocks and inline code, with a title (`"..."`) left out.
pub fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, part) in prose(text).split('`').enumerate() {
        if i % 2 == 1 {
            continue; // inline code
        }
        let mut rest = part;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            out.push(target.to_string());
            rest = &after[end..];
        }
    }
    out
}

/// GitHub's anchor of a heading's text.
pub fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a page's headings (a repeated heading gets `-1`, `-2`, ... as on GitHub).
pub fn anchors(text: &str) -> HashSet<String> {
    let mut out = HashSet::new();
    for line in prose(text).lines() {
        let t = line.trim_start_matches('#');
        if t.len() == line.len() || !t.starts_with(' ') {
            continue;
        }
        let a = anchor(t);
        let mut name = a.clone();
        let mut n = 0;
        while out.contains(&name) {
            n += 1;
            name = format!("{a}-{n}");
        }
        out.insert(name);
    }
    out
}

/// `a/b/../c` as `a/c` (the file need not exist).
fn normal(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// What is wrong with one link of the page at `page` (relative to the root), if anything.
fn broken(page: &Path, target: &str) -> Option<String> {
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (file, frag) = target.split_once('#').unwrap_or((target, ""));
    let rel = if file.is_empty() {
        page.to_path_buf()
    } else {
        normal(&page.parent().unwrap().join(file))
    };
    if !root().join(&rel).exists() {
        return Some(format!("{target}: {} does not exist", rel.display()));
    }
    if frag.is_empty() || rel.extension().is_none_or(|x| x != "md") {
        return None;
    }
    let text = std::fs::read_to_string(root().join(&rel)).unwrap();
    (!anchors(&text).contains(frag))
        .then(|| format!("{target}: {} has no heading #{frag}", rel.display()))
}

#[test]
fn every_relative_link_of_the_documentation_resolves() {
    let mut bad = Vec::new();
    let mut checked = 0;
    for page in pages() {
        for target in link_targets(&page.text) {
            checked += 1;
            if let Some(why) = broken(&page.path, &target) {
                bad.push(format!("{}: {why}", page.path.display()));
            }
        }
    }
    assert!(checked > 50, "only {checked} links found");
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

#[test]
fn the_link_reader_finds_links_and_anchors_as_github_does() {
    let text = "# The wire contract (for a controller)\n\nSee [a](docs/x.md#y) and `[no](z)`.\n\n```\n[no](w)\n```\n![fig](r/f.svg \"t\")\n## A\n## A\n";
    assert_eq!(link_targets(text), ["docs/x.md#y", "r/f.svg"]);
    let a = anchors(text);
    for want in ["the-wire-contract-for-a-controller", "a", "a-1"] {
        assert!(a.contains(want), "{want} not in {a:?}");
    }
    assert_eq!(
        anchor("Latency: the settings that reach the floor"),
        "latency-the-settings-that-reach-the-floor"
    );
    assert_eq!(
        anchor("Every flag (`bench VERB --help`)"),
        "every-flag-bench-verb---help"
    );
}
