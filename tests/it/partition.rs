//! Partitioned sweeps: `bench regress --partition K/N` in three separate processes, merged by
//! `bench regress --merge`, writes the very bytes of the unpartitioned run (reports/regress.json
//! and regress.md), and the JUnit results of the whole run but for their timings; a missing,
//! duplicated or foreign part is a clear error (exit status 2).

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::tmpdir;

/// `bench regress scenarios/ --seeds 2` (every case of the library, the fault cases too, on two
/// seeds: a few seconds) with `extra` arguments, writing into `reports`.
fn regress(reports: &Path, extra: &[&str]) -> Output {
    crate::common::bench()
        .args(["regress", "scenarios", "--seeds", "2", "--baseline"])
        .arg("reports/baseline.json")
        .arg("--reports")
        .arg(reports)
        .args(extra)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

/// A JUnit document without its timings (` time="..."`), which differ from run to run.
fn without_times(xml: &str) -> String {
    let mut out = String::new();
    let mut rest = xml;
    while let Some(i) = rest.find(" time=\"") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 7..];
        rest = &after[after.find('"').map_or(after.len(), |j| j + 1)..];
    }
    out.push_str(rest);
    out
}

#[test]
fn three_parts_merge_to_the_bytes_of_the_whole_run_and_bad_parts_are_refused() {
    let whole = tmpdir("part-whole");
    // (Some bands of the library do not hold over two seeds: the whole run may fail its checks;
    // the merge must then fail them alike.)
    let whole_junit = whole.join("regress.junit.xml");
    let o = regress(&whole, &["--junit", whole_junit.to_str().unwrap()]);
    let whole_code = o.status.code();
    assert!(matches!(whole_code, Some(0 | 1)), "{}", text(&o));
    assert!(text(&o).contains("runs/s per core"), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("regress.json")).unwrap())
            .unwrap();
    // --seeds 2 overrides every scenario's seeds.
    for c in json["cases"].as_array().unwrap() {
        assert_eq!(c["seeds"], serde_json::json!([1, 2]), "{}", c["case"]);
    }

    // Three parts, each its own process, each writing only its part file.
    let parts_dir = tmpdir("part-parts");
    let mut parts: Vec<PathBuf> = Vec::new();
    let mut counts = 0;
    for k in 1..=3 {
        let child = crate::common::bench()
            .args(["regress", "scenarios", "--seeds", "2", "--reports"])
            .arg(&parts_dir)
            .args(["--partition", &format!("{k}/3")])
            .spawn()
            .unwrap();
        let pid = child.id();
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "part {k}");
        crate::common::assert_no_shm_of(pid);
        let p = parts_dir.join(format!("regress.part-{k}-of-3.json"));
        let part: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        counts += part["results"].as_array().unwrap().len();
        parts.push(p);
    }
    assert!(
        !parts_dir.join("regress.json").exists(),
        "a part writes no report"
    );
    let runs: usize = json["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["seeds"].as_array().unwrap().len())
        .sum();
    assert_eq!(counts, runs, "the parts together hold every run once");

    // The merge, parts in any order: the same bytes as the whole run.
    let merged = tmpdir("part-merged");
    let order = [&parts[2], &parts[0], &parts[1]];
    let merged_junit = merged.join("regress.junit.xml");
    let mut args: Vec<&str> = vec!["--junit", merged_junit.to_str().unwrap(), "--merge"];
    args.extend(order.iter().map(|p| p.to_str().unwrap()));
    let o = regress(&merged, &args);
    assert_eq!(o.status.code(), whole_code, "{}", text(&o));
    for f in ["regress.json", "regress.md"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(merged.join(f)).unwrap();
        assert!(
            a == b,
            "{f}: the merged report differs from the whole run's"
        );
    }
    let (a, b) = (
        std::fs::read_to_string(&whole_junit).unwrap(),
        std::fs::read_to_string(&merged_junit).unwrap(),
    );
    assert!(a.contains(" time=\"") && b.contains(" time=\""), "timings");
    assert!(
        without_times(&a) == without_times(&b),
        "the merged JUnit file differs from the whole run's beyond its timings"
    );

    // Bad sets of parts: clear errors that name the problem, exit status 2, no report.
    let bad = tmpdir("part-bad");
    let p = |i: usize| parts[i].to_str().unwrap();
    let cases: [(&[&str], &str); 3] = [
        (&["--merge", p(0), p(1)], "part(s) 3/3 missing"),
        (&["--merge", p(0), p(1), p(1)], "are both part 2/3"),
        // Another scenario set: the parts ran seeds 1..=2 of the library, this run --set
        // road.speed=25.0 too.
        (
            &["--set", "road.speed=25.0", "--merge", p(0), p(1), p(2)],
            "a part of another run",
        ),
    ];
    for (args, needle) in cases {
        let o = regress(&bad, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(needle), "{args:?}: {}", text(&o));
        assert!(!bad.join("regress.json").exists());
    }
    // A part written by another bench version.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&parts[2]).unwrap()).unwrap();
    v["bench_version"] = serde_json::json!("0.0.0-other");
    let other = bad.join("other-version.json");
    std::fs::write(&other, v.to_string()).unwrap();
    let o = regress(&bad, &["--merge", p(0), p(1), other.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("bench 0.0.0-other"), "{}", text(&o));
    // --partition with a bad value, and with --update-baseline.
    let o = regress(&bad, &["--partition", "4/3"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = regress(&bad, &["--partition", "1/3", "--update-baseline"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));

    for d in [whole, parts_dir, merged, bad] {
        let _ = std::fs::remove_dir_all(d);
    }
}
