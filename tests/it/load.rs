//! Latency under a standard load, the platform ring, per-miss attribution and the soak, end to
//! end (issue 17). The figures are not asserted (a benchmark prints them); what is asserted is
//! that the load ran and was measured, the platform thread sampled every ring's rounds, every
//! miss was attributed, and the soak found its resources flat and its log complete.

use crate::common::{assert_clean, bench, iox_base, run_in_base, serial, tmpdir};

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn latency_under_load_reports_the_load_the_platform_and_the_causes() {
    let _g = serial();
    let base = iox_base("lload");
    let mut cmd = bench();
    cmd.current_dir(env!("CARGO_MANIFEST_DIR")).args([
        "latency",
        "--duration",
        "1",
        "--rounds",
        "2",
        "--pace",
        "realtime",
        "--recorder",
        "off",
        "--load",
        "cpu:1",
        "--load",
        "mem:1",
        "--load",
        "io:1",
        "--json",
        "--no-report",
    ]);
    let r = run_in_base(cmd, &base);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_clean(&r, &base);
    let j = json(&r.stdout);
    let w = j["load"]["workers"].as_array().unwrap();
    assert_eq!(w.len(), 3, "{j}");
    for (x, kind) in w.iter().zip(["cpu", "mem", "io"]) {
        assert_eq!(x["kind"], kind, "{j}");
        assert_eq!(x["workers"], 1);
        assert!(x["ops"].as_u64().unwrap() > 0, "{kind} did no work: {j}");
        assert!(x["ops_per_s"].as_f64().unwrap() > 0.0);
        assert!(
            x["seconds"].as_f64().unwrap() >= 1.0,
            "ran through both rings: {j}"
        );
    }
    assert!(j["load"]["placement"]
        .as_str()
        .unwrap()
        .contains("ring on CPUs [0]"));
    // The platform thread woke through every round of both rings (2 x 1 s of ticks at least).
    assert!(j["platform"]["samples"].as_u64().unwrap() >= 2000, "{j}");
    assert!(j["platform"]["wake_latency"]["p50"].as_f64().unwrap() > 0.0);
    assert!(
        j["ratio_baseline_platform"]["p50"].as_f64().unwrap() > 0.0,
        "{j}"
    );
    for ring in ["bench", "baseline"] {
        let a = &j[ring]["attribution"];
        // Every missed deadline is attributed to one cause.
        assert_eq!(
            a["misses"]["total"], j[ring]["missed_deadlines"],
            "{ring}: {j}"
        );
        let sum: u64 = a["misses"]["causes"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(sum, a["misses"]["total"].as_u64().unwrap());
        assert!(j[ring]["tick_total"]["p50"].as_f64().unwrap() > 0.0);
    }
    // No worker outlives the benchmark: their pids are gone (they ended on stdin's EOF).
    assert!(crate::common::stage_processes_of(r.pid).is_empty());
}

#[test]
fn bench_run_under_load_and_bad_loads() {
    let _g = serial();
    let base = iox_base("rload");
    let mut cmd = bench();
    cmd.current_dir(env!("CARGO_MANIFEST_DIR")).args([
        "run",
        "scenarios/latency.toml",
        "--pace",
        "realtime",
        "--set",
        "duration=1",
        "--load",
        "cpu:2",
        "--no-record",
        "--json",
    ]);
    let r = run_in_base(cmd, &base);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_clean(&r, &base);
    let j = json(&r.stdout);
    assert_eq!(j["load"]["workers"][0]["workers"], 2, "{j}");
    assert!(j["load"]["workers"][0]["ops_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(
        j["attribution"]["misses"]["total"], j["timing"]["missed_deadlines"],
        "{j}"
    );
    assert!(j["timing"]["loop_latency"]["p999"].is_number(), "{j}");
    for args in [
        &["latency", "--load", "disk", "--no-report"][..],
        &["latency", "--load", "cpu:0", "--no-report"],
        &[
            "run",
            "scenarios/latency.toml",
            "--load",
            "cpu:x",
            "--no-record",
        ],
        &[
            "run",
            "scenarios/latency.toml",
            "--in-process",
            "--load",
            "cpu",
            "--no-record",
        ],
    ] {
        let out = bench()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("--load"), "names the option: {err}");
    }
}

/// The CI soak: 20 s of realtime ticks with the recorder, resources sampled every 2 s. It
/// fails on any growth beyond the bounds (file descriptors and /dev/shm: none; resident
/// memory: 1 MiB) or any sample lost in the log.
#[test]
fn a_short_soak_is_flat_and_loses_nothing() {
    let _g = serial();
    let base = iox_base("soak");
    let out = tmpdir("soak");
    let mut cmd = bench();
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "soak",
            "--duration",
            "20s",
            "--sample-s",
            "2",
            "--bucket-s",
            "5",
            "--json",
        ])
        .arg("--out")
        .arg(&out);
    let r = run_in_base(cmd, &base);
    assert_eq!(r.code, 0, "{}\n{}", r.stderr, r.stdout);
    assert_clean(&r, &base);
    let j = json(&r.stdout);
    assert_eq!(j["ticks"], 20_000, "{j}");
    assert_eq!(j["log_ticks"], 20_000);
    assert_eq!(j["log_timing"], 20_000);
    assert!(j["failures"].as_array().unwrap().is_empty(), "{j}");
    assert!(j["resources"].as_array().unwrap().len() >= 10, "{j}");
    // Five processes sampled: the bench and its four stages.
    assert_eq!(j["resources"][3]["processes"], 5, "{j}");
    assert!(j["resources"][3]["shm_bytes"].as_u64().unwrap() > 0, "{j}");
    for g in j["growth"].as_array().unwrap() {
        assert_eq!(g["ok"], true, "{g}");
    }
    assert_eq!(j["per_bucket"].as_array().unwrap().len(), 4, "{j}");
    assert_eq!(j["attribution"]["misses"]["total"], j["missed_deadlines"]);
    let md = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(md.contains("Verdict: flat, nothing lost."), "{md}");
    assert!(out.join("soak_latency.svg").exists());
    assert!(
        !out.join("soak.mcap").exists(),
        "the log is removed without --keep-log"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// A soak's log keeps the platform thread's stalls: `bench report` of the log attributes every
/// flagged tick to the same causes, in the same counts, as the soak did (thresholds of 1 µs, so
/// that every tick is flagged and some are platform stalls).
#[test]
fn the_report_of_a_soak_log_attributes_as_the_soak_did() {
    let _g = serial();
    let base = iox_base("soaklog");
    let out = tmpdir("soaklog");
    let mut cmd = bench();
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["soak", "--duration", "5s", "--sample-s", "1"])
        .args([
            "--threshold-us",
            "1",
            "--stall-us",
            "1",
            "--keep-log",
            "--json",
        ])
        .arg("--out")
        .arg(&out);
    let r = run_in_base(cmd, &base);
    assert_eq!(r.code, 0, "{}\n{}", r.stderr, r.stdout);
    assert_clean(&r, &base);
    let j = json(&r.stdout);
    let over = &j["attribution"]["over_threshold"];
    assert_eq!(over["total"], 5000, "{j}");
    let causes = over["causes"].as_object().unwrap();
    assert!(causes.contains_key("platform stall"), "{j}");
    let rep = out.join("report");
    let o = bench()
        .arg("report")
        .arg(out.join("soak.mcap"))
        .arg("--out")
        .arg(&rep)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    let line = md
        .lines()
        .find(|l| l.contains("kept in the log's /summary"))
        .unwrap_or_else(|| panic!("no attribution with the platform's stalls: {md}"));
    assert!(
        line.contains("ticks over 1 µs (deadline -> command at the plant) 5000: "),
        "{line}"
    );
    for (cause, n) in causes {
        assert!(
            line.contains(&format!(" {n} {cause}")),
            "{cause} {n}: {line}"
        );
    }
    // `bench score` scores the soak's log as what it ran, as the report does (it refused it: the
    // soak's 5000 ticks are not the scenario's duration).
    let o = bench()
        .args(["score", "--json"])
        .arg(out.join("soak.mcap"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(j["ticks"], 5000, "{j}");
    let _ = std::fs::remove_dir_all(&out);
}
