//! JUnit XML, the test-result format that CI systems (GitHub Actions' test reporters, GitLab,
//! Jenkins) read: `<testsuites>` of `<testsuite>`s of `<testcase>`s, a failed check a
//! `<failure>`, a check that could not be made an `<error>`. `bench regress --junit` and
//! `bench study --junit` fill it ([`crate::regress::junit`], [`crate::study::junit`]); this
//! module only writes the XML, escaped.

use std::fmt::Write;

/// How one check ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Passed,
    /// The check was made and did not hold: `kind` is the verdict (the `type` attribute),
    /// `message` one line, `text` the details.
    Failure {
        kind: String,
        message: String,
        text: String,
    },
    /// The check could not be made (the run failed, or its value is not a finite number).
    Error {
        kind: String,
        message: String,
        text: String,
    },
}

/// One `<testcase>`.
#[derive(Debug, Clone)]
pub struct TestCase {
    /// The group a CI's test view files the case under (dotted, like a class name).
    pub classname: String,
    pub name: String,
    /// Seconds, or none (the attribute is left out).
    pub time: Option<f64>,
    pub outcome: Outcome,
    /// What the check read, for people (`<system-out>`; empty: left out).
    pub system_out: String,
}

/// One `<testsuite>`.
#[derive(Debug, Clone)]
pub struct Suite {
    pub name: String,
    pub time: Option<f64>,
    pub cases: Vec<TestCase>,
}

impl Suite {
    fn count(&self, f: impl Fn(&Outcome) -> bool) -> usize {
        self.cases.iter().filter(|c| f(&c.outcome)).count()
    }
    fn failures(&self) -> usize {
        self.count(|o| matches!(o, Outcome::Failure { .. }))
    }
    fn errors(&self) -> usize {
        self.count(|o| matches!(o, Outcome::Error { .. }))
    }
}

/// Escapes text for an XML attribute or element; drops the characters XML 1.0 cannot hold
/// (control characters other than tab, newline and carriage return).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

/// Escapes element text, keeping its line breaks as they are.
fn escape_text(s: &str) -> String {
    escape(s)
        .replace("&#10;", "\n")
        .replace("&#9;", "\t")
        .replace("&#13;", "")
}

fn time_attr(t: Option<f64>) -> String {
    match t {
        Some(t) if t.is_finite() && t >= 0.0 => format!(" time=\"{t:.3}\""),
        _ => String::new(),
    }
}

fn write_case(x: &mut String, c: &TestCase) {
    let _ = write!(
        x,
        "    <testcase classname=\"{}\" name=\"{}\"{}",
        escape(&c.classname),
        escape(&c.name),
        time_attr(c.time)
    );
    if c.outcome == Outcome::Passed && c.system_out.is_empty() {
        x.push_str("/>\n");
        return;
    }
    x.push_str(">\n");
    let (tag, kind, message, text) = match &c.outcome {
        Outcome::Passed => ("", "", "", ""),
        Outcome::Failure {
            kind,
            message,
            text,
        } => ("failure", kind.as_str(), message.as_str(), text.as_str()),
        Outcome::Error {
            kind,
            message,
            text,
        } => ("error", kind.as_str(), message.as_str(), text.as_str()),
    };
    if !tag.is_empty() {
        let _ = writeln!(
            x,
            "      <{tag} type=\"{}\" message=\"{}\">{}</{tag}>",
            escape(kind),
            escape(message),
            escape_text(text)
        );
    }
    if !c.system_out.is_empty() {
        let _ = writeln!(
            x,
            "      <system-out>{}</system-out>",
            escape_text(&c.system_out)
        );
    }
    x.push_str("    </testcase>\n");
}

/// The JUnit XML document of `suites`, named `name` (e.g. the command), `time` the whole run's
/// seconds.
pub fn document(name: &str, time: Option<f64>, suites: &[Suite]) -> String {
    let tests: usize = suites.iter().map(|s| s.cases.len()).sum();
    let failures: usize = suites.iter().map(Suite::failures).sum();
    let errors: usize = suites.iter().map(Suite::errors).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\"{}>",
        escape(name),
        time_attr(time)
    );
    for s in suites {
        let _ = writeln!(
            x,
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" skipped=\"0\"{}>",
            escape(&s.name),
            s.cases.len(),
            s.failures(),
            s.errors(),
            time_attr(s.time)
        );
        for c in &s.cases {
            write_case(&mut x, c);
        }
        x.push_str("  </testsuite>\n");
    }
    x.push_str("</testsuites>\n");
    x
}

/// A dotted class name from a file path: its folders and file stem joined by `.`, any `.`
/// inside a part made `_` (`scenarios/thesis/t7_1_spring.toml` -> `scenarios.thesis.t7_1_spring`),
/// so that a CI that splits class names at dots files the cases by folder, then by file.
pub fn classname_of_path(p: &std::path::Path) -> String {
    let stem = p.with_extension("");
    let parts: Vec<String> = stem
        .components()
        .filter_map(|c| match c {
            std::path::Component::Normal(s) => Some(s.to_string_lossy().replace('.', "_")),
            _ => None,
        })
        .collect();
    if parts.is_empty() {
        "scenario".into()
    } else {
        parts.join(".")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn text_is_escaped_and_control_characters_dropped() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>\u{1}e\n"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;e&#10;"
        );
        assert_eq!(escape_text("x <= 1\nnext"), "x &lt;= 1\nnext");
    }

    #[test]
    fn classnames_follow_folders_and_files() {
        assert_eq!(
            classname_of_path(Path::new("scenarios/thesis/t7_1_spring.toml")),
            "scenarios.thesis.t7_1_spring"
        );
        assert_eq!(classname_of_path(Path::new("./a.b/c.toml")), "a_b.c");
    }

    #[test]
    fn counts_and_outcomes_are_written() {
        let case = |name: &str, outcome| TestCase {
            classname: "s.f".into(),
            name: name.into(),
            time: Some(0.25),
            outcome,
            system_out: String::new(),
        };
        let suites = [Suite {
            name: "s/f.toml".into(),
            time: Some(1.0),
            cases: vec![
                case("ok", Outcome::Passed),
                case(
                    "bad",
                    Outcome::Failure {
                        kind: "FAIL".into(),
                        message: "value 2 outside <= 1".into(),
                        text: "value: 2\nband: <= 1".into(),
                    },
                ),
                case(
                    "broken",
                    Outcome::Error {
                        kind: "ERROR".into(),
                        message: "diverged".into(),
                        text: String::new(),
                    },
                ),
            ],
        }];
        let x = document("bench regress", Some(1.5), &suites);
        assert!(x.contains("<testsuites name=\"bench regress\" tests=\"3\" failures=\"1\" errors=\"1\" time=\"1.500\">"), "{x}");
        assert!(
            x.contains("<testcase classname=\"s.f\" name=\"ok\" time=\"0.250\"/>"),
            "{x}"
        );
        assert!(x.contains("<failure type=\"FAIL\" message=\"value 2 outside &lt;= 1\">value: 2\nband: &lt;= 1</failure>"), "{x}");
        assert!(
            x.contains("<error type=\"ERROR\" message=\"diverged\"></error>"),
            "{x}"
        );
        assert!(x.ends_with("</testsuites>\n"));
    }
}
