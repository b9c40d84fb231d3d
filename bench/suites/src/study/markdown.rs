//! The study's Markdown: its tables and the report itself (no dates, no machine
//! names: the same runs give the same bytes).

use super::claims::{Claim, Study};
use super::verdict::{Verdict, RULE_TEXT};
use qc_analysis::fmt::md_table;

/// Whether any of the claims is answered under both readings of the estimator.
fn any_alt(claims: &[&Claim]) -> bool {
    claims.iter().any(|c| c.alt.is_some())
}

/// The header of a claim table: with the `tau` columns when `dual`, with the why when `with_why`.
fn claim_header(dual: bool, with_why: bool) -> Vec<&'static str> {
    let mut h = vec!["claim", "the thesis says", "thesis", "tolerance"];
    if dual {
        h.extend([
            "bench, tau2: mean ± sd [95 % CI]",
            "verdict, tau2",
            "bench, tau",
            "verdict, tau",
        ]);
    } else {
        h.extend(["bench: mean ± sd [95 % CI]", "verdict"]);
    }
    if with_why {
        h.push("why");
    }
    h
}

/// A claim's why under both readings: one text when they agree, else both, named.
fn why_text(c: &Claim) -> String {
    match &c.alt {
        Some(a) if a.why != c.why => format!("tau2: {} tau: {}", c.why, a.why),
        _ => c.why.clone(),
    }
}

fn claim_rows(claims: &[&Claim], with_why: bool, dual: bool) -> Vec<Vec<String>> {
    claims
        .iter()
        .map(|c| {
            let mut r = vec![
                c.id.clone(),
                c.claim.clone(),
                c.thesis_text.clone(),
                c.rule.tolerance(),
                c.bench_str(),
                c.verdict.md(),
            ];
            if dual {
                match &c.alt {
                    Some(a) => r.extend([a.bench_str(), a.verdict.md()]),
                    None => r.extend(["the same (no estimator)".to_string(), c.verdict.md()]),
                }
            }
            if with_why {
                r.push(why_text(c));
            }
            r
        })
        .collect()
}

fn all_claims(study: &Study) -> Vec<&Claim> {
    study
        .sections
        .iter()
        .flat_map(|s| s.claims.iter())
        .collect()
}

/// The summary table (the headline claims), as quoted in the repository's README.
pub fn summary_table(study: &Study) -> String {
    let claims: Vec<&Claim> = all_claims(study)
        .into_iter()
        .filter(|c| c.headline)
        .collect();
    let dual = any_alt(&claims);
    md_table(
        &claim_header(dual, false),
        &claim_rows(&claims, false, dual),
    )
}

/// "a hold, b hold in direction but not in size, c do not hold" of `verdicts`.
fn tally(verdicts: &[Verdict]) -> String {
    let count = |v: Verdict| verdicts.iter().filter(|&&x| x == v).count();
    format!(
        "{} hold, {} hold in direction but not in size, {} do not hold",
        count(Verdict::Holds),
        count(Verdict::DirectionOnly),
        count(Verdict::DoesNotHold)
    )
}

/// The counts of the verdicts under both readings of the estimator.
pub fn counts_line(study: &Study) -> String {
    let all = all_claims(study);
    let printed: Vec<Verdict> = all.iter().map(|c| c.verdict).collect();
    let alt: Vec<Verdict> = all.iter().map(|c| c.alt_verdict()).collect();
    let n_alt = all.iter().filter(|c| c.alt.is_some()).count();
    if n_alt == 0 {
        return format!("Of {} claims: {}.", all.len(), tally(&printed));
    }
    format!(
        "Of {} claims ({n_alt} of them depend on the estimator and are answered under both readings of its process noise, docs/model.md section 5): with `noise_form = \"tau2\"` (the thesis's W Q Wᵀ as printed) {}; with `noise_form = \"tau\"` (τ Q) {}.",
        all.len(),
        tally(&printed),
        tally(&alt)
    )
}

/// The claims whose verdict changes from `tau2` to `tau`, in a sentence.
pub fn flips_line(study: &Study) -> String {
    let flips: Vec<String> = all_claims(study)
        .into_iter()
        .filter(|c| c.alt_verdict() != c.verdict)
        .map(|c| {
            format!(
                "{} ({} → {})",
                c.id,
                c.verdict.as_str(),
                c.alt_verdict().as_str()
            )
        })
        .collect();
    if flips.is_empty() {
        "No verdict changes from `tau2` to `tau`.".into()
    } else {
        format!(
            "The verdicts that change from `tau2` to `tau` ({}): {}.",
            flips.len(),
            flips.join("; ")
        )
    }
}

/// The README's `study` block: the counts, the verdicts that flip with the estimator's reading
/// and the summary table, between its markers.
pub fn readme_block(study: &Study) -> String {
    format!(
        "<!-- study:begin -->\n{}\n\n{}\n\nThe summary, made by `bench study --readme README.md`:\n\n{}<!-- study:end -->",
        counts_line(study),
        flips_line(study),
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
    s.push_str("\n\n");
    s.push_str(&flips_line(study));
    s.push_str("\n\n## Summary\n\n");
    s.push_str(&summary_table(study));
    s.push_str("\n## The verdict rule\n\n");
    s.push_str(RULE_TEXT);
    s.push_str("\n\nValues are mean ± sample sd [95 % confidence interval of the mean] over the seeds; a share of seeds is the mean of a 0/1 value per seed (its interval is the same t interval, a rough one for shares near 0 or 1). A deterministic value shows (n = 1).\n");
    for sec in &study.sections {
        s.push_str(&format!("\n## {}\n\n{}\n\n", sec.title, sec.intro));
        let claims: Vec<&Claim> = sec.claims.iter().collect();
        if !claims.is_empty() {
            let dual = any_alt(&claims);
            s.push_str(&md_table(
                &claim_header(dual, true),
                &claim_rows(&claims, true, dual),
            ));
        }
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
