//! The study's Markdown: number formats, tables, and the report itself (no dates, no machine
//! names: the same runs give the same bytes).

use super::claims::{Claim, Study};
use super::verdict::{Verdict, RULE_TEXT};
use crate::report::{fmt_sig, md_escape};
use crate::stats::Summary;

/// `v` to `sig` significant digits.
pub fn num(v: f64, sig: usize) -> String {
    fmt_sig(v, sig)
}

/// "mean ± sd [lo, hi]" (4 significant digits; the sd to 2).
pub fn fmt_summary(s: &Summary) -> String {
    if s.n == 0 {
        return "n/a".into();
    }
    if s.n == 1 || s.sd == 0.0 {
        return format!("{} (n = {})", num(s.mean, 4), s.n);
    }
    format!(
        "{} ± {} [{}, {}]",
        num(s.mean, 4),
        num(s.sd, 2),
        num(s.ci95_lo, 4),
        num(s.ci95_hi, 4)
    )
}

/// A Markdown table.
pub fn md_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("| {} |\n|", header.join(" | "));
    for _ in header {
        s.push_str("---|");
    }
    s.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|c| md_escape(c)).collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}

fn claim_rows(claims: &[&Claim], with_why: bool) -> Vec<Vec<String>> {
    claims
        .iter()
        .map(|c| {
            let mut r = vec![
                c.id.clone(),
                c.claim.clone(),
                c.thesis_text.clone(),
                c.bench_str(),
                c.verdict.md(),
            ];
            if with_why {
                r.push(c.why.clone());
            }
            r
        })
        .collect()
}

/// The summary table (the headline claims), as quoted in the repository's README.
pub fn summary_table(study: &Study) -> String {
    let claims: Vec<&Claim> = study
        .sections
        .iter()
        .flat_map(|s| s.claims.iter())
        .filter(|c| c.headline)
        .collect();
    md_table(
        &[
            "claim",
            "the thesis says",
            "thesis",
            "bench: mean ± sd [95 % CI]",
            "verdict",
        ],
        &claim_rows(&claims, false),
    )
}

/// "Of N claims: a hold, b hold in direction but not in size, c do not hold."
pub fn counts_line(study: &Study) -> String {
    let all: Vec<&Claim> = study
        .sections
        .iter()
        .flat_map(|s| s.claims.iter())
        .collect();
    let count = |v: Verdict| all.iter().filter(|c| c.verdict == v).count();
    format!(
        "Of {} claims: {} hold, {} hold in direction but not in size, {} do not hold.",
        all.len(),
        count(Verdict::Holds),
        count(Verdict::DirectionOnly),
        count(Verdict::DoesNotHold)
    )
}

/// The README's `study` block: the counts and the summary table, between its markers.
pub fn readme_block(study: &Study) -> String {
    format!(
        "<!-- study:begin -->\n{}\nThe summary, made by `bench study --readme README.md`:\n\n{}<!-- study:end -->",
        counts_line(study),
        summary_table(study)
    )
}

/// The whole report.
pub fn report(study: &Study, command: &str, seeds: &[u64]) -> String {
    let mut s = String::new();
    s.push_str("# Does the thesis hold? The bench's answer to chapter 7\n\n");
    s.push_str(&format!(
        "Written by `{command}` from the scenario files of `scenarios/thesis/` (every case run in process for seeds {}..={}, {} seeds; comparisons paired by seed: the same road and sensor noise). Regenerate it with the same command; the same model gives the same bytes. The thesis's numbers are claims to test, not targets: the bench follows docs/model.md, and where it disagrees the row says why.\n\n",
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0),
        seeds.len()
    ));
    s.push_str(&counts_line(study));
    s.push_str("\n\n## Summary\n\n");
    s.push_str(&summary_table(study));
    s.push_str("\n## The verdict rule\n\n");
    s.push_str(RULE_TEXT);
    s.push_str("\n\nValues are mean ± sample sd [95 % confidence interval of the mean] over the seeds; a share of seeds is the mean of a 0/1 value per seed (its interval is the same t interval, a rough one for shares near 0 or 1). A deterministic value shows (n = 1).\n");
    for sec in &study.sections {
        s.push_str(&format!("\n## {}\n\n{}\n\n", sec.title, sec.intro));
        let claims: Vec<&Claim> = sec.claims.iter().collect();
        s.push_str(&md_table(
            &[
                "claim",
                "the thesis says",
                "thesis",
                "bench: mean ± sd [95 % CI]",
                "verdict",
                "why",
            ],
            &claim_rows(&claims, true),
        ));
        for d in &sec.details {
            s.push('\n');
            s.push_str(d);
            s.push('\n');
        }
        for f in &sec.figures {
            s.push_str(&format!("\n![{}]({})\n\n*{}*\n", f.file, f.file, f.caption));
        }
    }
    s
}
