//! `bench study --junit FILE`: the study's claims as JUnit XML. One `<testsuite>` per section
//! of the report (a thesis table or the combined run), one `<testcase>` per claim, named by the
//! claim's handle (`7.3 a_w OSMC/passive`), class name `study.` and the section's slug. A
//! claim that **holds** passes; one that holds only in direction or does not hold is a
//! `<failure>` of that type, with the thesis's value, the bench's and the reason; a claim whose
//! bench value is not a finite number is an `<error>`. The whole document's time is the wall
//! time of the study's runs (a claim reads many runs, so claims carry no time of their own).

use super::claims::{Claim, Study};
use super::verdict::Verdict;
use qc_analysis::junit::{self, Outcome, Suite, TestCase};

/// A section title as a class-name part: lower case, runs of anything else than a letter or a
/// digit made one `_` ("Table 7.3: the suspensions" -> "table_7_3_the_suspensions").
fn slug(title: &str) -> String {
    let mut s = String::new();
    for c in title.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('_') {
            s.push('_');
        }
    }
    s.trim_matches('_').to_string()
}

fn outcome_of(c: &Claim) -> Outcome {
    let text = format!(
        "claim: {}\nthesis: {}\nbench: {}\nverdict: {}\nwhy: {}",
        c.claim,
        c.thesis_text,
        c.bench_str(),
        c.verdict.as_str(),
        c.why
    );
    if !c.bench.mean.is_finite() {
        return Outcome::Error {
            kind: "no finite value".into(),
            message: format!(
                "{}: the bench has no finite value ({})",
                c.id,
                c.bench_str()
            ),
            text,
        };
    }
    match c.verdict {
        Verdict::Holds => Outcome::Passed,
        v => Outcome::Failure {
            kind: v.as_str().into(),
            message: format!(
                "{}: thesis {}, bench {}: {}",
                c.id,
                c.thesis_text,
                c.bench_str(),
                v.as_str()
            ),
            text,
        },
    }
}

/// The suites of a study: one per section, in the report's order.
pub fn suites(study: &Study) -> Vec<Suite> {
    study
        .sections
        .iter()
        .map(|s| Suite {
            name: s.title.clone(),
            time: None,
            cases: s
                .claims
                .iter()
                .map(|c| TestCase {
                    classname: format!("study.{}", slug(&s.title)),
                    name: c.id.clone(),
                    time: None,
                    outcome: outcome_of(c),
                    system_out: format!(
                        "claim: {}\nthesis: {}\nbench: {}\nverdict: {}",
                        c.claim,
                        c.thesis_text,
                        c.bench_str(),
                        c.verdict.as_str()
                    ),
                })
                .collect(),
        })
        .collect()
}

/// The JUnit XML of a study whose runs took `seconds` of wall time.
pub fn document(study: &Study, seconds: f64) -> String {
    junit::document("bench study", Some(seconds), &suites(study))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_titles_become_class_name_parts() {
        assert_eq!(
            slug("Table 7.3: the suspensions"),
            "table_7_3_the_suspensions"
        );
        assert_eq!(slug("Tables 7.5-7.7"), "tables_7_5_7_7");
    }
}
