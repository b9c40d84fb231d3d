use super::*;

fn opts(recorder: RecorderMode, pace: Pace) -> LatencyOptions {
    LatencyOptions {
        scenario: Scenario::default(),
        resolved: String::new(),
        vs: None,
        duration_s: 2.0,
        rounds: 2,
        pace,
        cpus: vec![0],
        fifo: false,
        spin_us: 0,
        idle_spin: false,
        watchdog: Duration::from_secs(1),
        recorder,
        live: false,
        out: None,
        load: vec![],
        platform: true,
        threshold_us: 500,
        stall_us: 100,
    }
}

fn ring(ring: Ring, loop_ns: u64, n: u64) -> RingResult {
    let timing = (0..n)
        .map(|k| {
            let base = 1_000_000 * (k + 1);
            TickTiming {
                tick: k,
                deadline_ns: base,
                release_ns: base + 500,
                plant_in_ns: base + 5_000,
                plant_pub_ns: base + 6_000,
                sensor_in_ns: base + 10_000,
                sensor_pub_ns: base + 11_000,
                estimator_in_ns: base + 15_000,
                estimator_pub_ns: base + 16_000,
                controller_in_ns: base + 20_000,
                controller_pub_ns: base + 21_000,
                cmd_recv_ns: base + 6_000 + loop_ns,
            }
        })
        .collect();
    RingResult {
        ring,
        timing,
        missed_deadlines: 0,
        missed_ticks: vec![],
        wall_ns: n * 1_000_000,
        recorder_blocked: 0,
        log_bytes: 0,
        live_received: 0,
        live_sent: 0,
        live_dropped: 0,
        warnings: vec![],
    }
}

fn run_of(results: Vec<RingResult>) -> LatencyRun {
    LatencyRun {
        results,
        platform: None,
        load: vec![],
        remote: None,
    }
}

#[test]
fn rounds_alternate_and_split_the_duration() {
    let o = opts(RecorderMode::Both, Pace::Realtime);
    assert_eq!(o.ticks_per_round(), 1000);
    assert_eq!(o.order(0)[0], Ring::Baseline);
    assert_eq!(*o.order(1).last().unwrap(), Ring::Baseline);
    assert_eq!(o.order(0).len(), 3);
    assert_eq!(o.rings()[2], Ring::Baseline);
}

#[test]
fn json_has_the_issue_keys_and_ratios() {
    let o = opts(RecorderMode::On, Pace::Realtime);
    let run = run_of(vec![
        ring(Ring::Bench { recorder: true }, 60_000, 1000),
        ring(Ring::Baseline, 40_000, 1000),
    ]);
    let j = to_json(&o, &run);
    for side in ["bench", "baseline"] {
        for (key, _, _) in QUANTITIES {
            let mut q = &j[side];
            for part in key.split('.') {
                q = &q[part];
            }
            for p in ["p50", "p90", "p99", "p999", "max"] {
                assert!(q[p].is_number(), "{side}.{key}.{p}: {j}");
            }
        }
        // One shape for timing: a ring is exactly `bench run --json`'s `timing` object.
        let run_shape = serde_json::to_value(run.results[0].stats()).unwrap();
        for k in run_shape.as_object().unwrap().keys() {
            assert!(j[side].get(k).is_some(), "{side} lacks {k}: {j}");
        }
        assert!(j[side]["stage"]["controller"]["p999"].is_number(), "{j}");
        assert_eq!(j[side]["ticks"], 1000);
        assert_eq!(j[side]["missed_deadlines"], 0);
        assert!(j[side]["ticks_per_s"].as_f64().unwrap() > 999.0);
    }
    let r = j["ratio"]["loop_latency"]["p50"].as_f64().unwrap();
    assert!((r - 1.5).abs() < 0.01, "{r}");
    let c = checks(&o, &run);
    assert!(!c[0].1, "1.5x is not within 1.2x: {c:?}");
    assert!(c[1].1, "60 us p99.9 is under 250: {c:?}");
    let t = table(&o, &run);
    assert!(t.contains("ratio rec on / baseline"), "{t}");
    assert!(t.contains("NOT met"), "{t}");
    let md = markdown_table(&run);
    assert!(
        md.contains("| loop (plant pub -> cmd at plant) | bench (recorder on) | 60.0 |"),
        "{md}"
    );
    // The layers: a platform thread woke 10 µs late every ms; the baseline's whole tick
    // (deadline -> cmd at the plant) is 6 µs + its 40 µs loop.
    let mut run = run;
    let mut p = PlatformRecord::default();
    for k in 1..=1000u64 {
        p.samples.push(qc_analysis::platform::PlatformSample {
            deadline_ns: k * 1_000_000,
            wake_ns: k * 1_000_000 + 10_000,
        });
    }
    run.platform = Some(p);
    let j = to_json(&o, &run);
    let near = |v: &Value, x: f64| (v.as_f64().unwrap() - x).abs() < 0.05;
    assert!(near(&j["platform"]["wake_latency"]["p50"], 10.0), "{j}");
    assert!(near(&j["baseline"]["tick_total"]["p50"], 46.0), "{j}");
    let r = j["ratio_baseline_platform"]["p50"].as_f64().unwrap();
    assert!((r - 4.6).abs() < 0.01, "{r}");
    assert_eq!(j["bench"]["attribution"]["misses"]["total"], 0, "{j}");
    let md = markdown_layers(&o, &run);
    assert!(
        md.contains("| platform (timer thread) | wake-up latency | 10.0 |"),
        "{md}"
    );
    assert!(
        md.contains("| *ratio baseline / platform* |  | *4.60* |"),
        "{md}"
    );
    let t = table(&o, &run);
    assert!(t.contains("per cause"), "{t}");
}

#[test]
fn a_vs_workload_is_a_third_ring_with_its_ratio() {
    let mut o = opts(RecorderMode::On, Pace::Realtime);
    let other = Scenario {
        name: "python_linear".into(),
        ..Scenario::default()
    };
    o.vs = Some((other, String::new()));
    assert_eq!(o.order(0).len(), 3);
    assert!(o.order(1).contains(&Ring::Vs));
    assert!(ring_records(&o, Ring::Vs));
    let run = run_of(vec![
        ring(Ring::Bench { recorder: true }, 60_000, 1000),
        ring(Ring::Vs, 80_000, 1000),
        ring(Ring::Baseline, 40_000, 1000),
    ]);
    let j = to_json(&o, &run);
    assert!(j["vs"]["loop_latency"]["p50"].is_number(), "{j}");
    let r = j["ratio_vs"]["loop_latency"]["p50"].as_f64().unwrap();
    assert!((r - 2.0).abs() < 0.01, "{r}");
    assert_eq!(j["settings"]["vs_scenario"], "python_linear");
    let t = table(&o, &run);
    assert!(t.contains("vs ring: scenario python_linear"), "{t}");
    assert!(t.contains("ratio vs / baseline"), "{t}");
    let md = markdown_table(&run);
    assert!(md.contains("| vs (--vs workload) | 80."), "{md}");
}

#[test]
fn the_live_ring_is_compared_with_the_same_ring_unwatched() {
    let mut o = opts(RecorderMode::On, Pace::Realtime);
    o.live = true;
    assert!(o.order(0).contains(&Ring::Live));
    assert!(ring_records(&o, Ring::Live));
    let mut live = ring(Ring::Live, 63_000, 1000);
    live.live_received = 5001;
    let run = run_of(vec![
        live,
        ring(Ring::Bench { recorder: true }, 60_000, 1000),
        ring(Ring::Baseline, 40_000, 1000),
    ]);
    let j = to_json(&o, &run);
    let r = j["ratio_live_on_off"]["loop_latency"]["p50"]
        .as_f64()
        .unwrap();
    assert!((r - 1.05).abs() < 0.01, "{r}");
    assert_eq!(j["bench_live"]["live_received"], 5001);
    let t = table(&o, &run);
    assert!(
        t.contains("[met] loop p50 with a live viewer within 1.1x of without: 1.05"),
        "{t}"
    );
    assert!(t.contains("bench (live viewer)"), "{t}");
    assert!(markdown_table(&run).contains("ratio live / baseline"));
}

#[test]
fn unrecorded_bench_is_reported_as_bench_and_max_pace_checks_throughput() {
    let o = opts(RecorderMode::Off, Pace::Max);
    let mut slow = ring(Ring::Bench { recorder: false }, 60_000, 1000);
    slow.wall_ns *= 2;
    let run = run_of(vec![slow, ring(Ring::Baseline, 40_000, 1000)]);
    let j = to_json(&o, &run);
    assert!(j["bench"]["loop_latency"]["p50"].is_number(), "{j}");
    assert!(j.get("bench_no_recorder").is_none());
    let c = checks(&o, &run);
    assert_eq!(c.len(), 1);
    assert!(!c[0].1, "0.5x throughput fails the 0.8x target: {c:?}");
}

fn bridged_vs() -> Scenario {
    Scenario::from_toml_str(
        r#"
name = "remote_controller"
[stages]
controller = ["target/release/qc-bridge", "stage", "controller", "--connect", "tls/127.0.0.1:7447", "--certs", "examples/remote/certs"]
"#,
        "test",
    )
    .unwrap()
}

#[test]
fn a_bridged_vs_stage_brings_the_bare_zenoh_ring_and_its_ratios() {
    let mut o = opts(RecorderMode::On, Pace::Realtime);
    // A --vs workload without qc-bridge has no Zenoh ring.
    o.vs = Some((Scenario::default(), String::new()));
    assert!(o.bridged().is_none());
    assert!(!o.order(0).contains(&Ring::Zenoh));
    o.vs = Some((bridged_vs(), String::new()));
    let b = o.bridged().unwrap();
    assert_eq!(
        (b.role, b.connect.as_str(), b.certs.as_str()),
        (
            qc_stages::StageName::Controller,
            "tls/127.0.0.1:7447",
            "examples/remote/certs"
        )
    );
    // The Zenoh ring runs in the ABBA rounds but holds no ticks of its own.
    assert_eq!(o.order(0).len(), 4);
    assert_eq!(o.order(0).last(), Some(&Ring::Zenoh));
    assert_eq!(o.order(1).first(), Some(&Ring::Zenoh));
    assert!(!o.rings().contains(&Ring::Zenoh));
    assert!(!ring_records(&o, Ring::Zenoh));
    let mut run = run_of(vec![
        ring(Ring::Bench { recorder: true }, 60_000, 1000),
        ring(Ring::Vs, 80_000, 1000),
        ring(Ring::Baseline, 40_000, 1000),
    ]);
    let mut rem = RemoteResult {
        stage: Some(b),
        zenoh_rtt_ns: vec![100_000; 1000],
        bridged_rtt_ns: vec![150_000; 1000],
        ..RemoteResult::default()
    };
    rem.zenoh_rtt_ns[999] = 400_000;
    rem.bridged_rtt_ns[999] = 700_000;
    rem.segments = vec![[1_000, 90_000, 500, 20_000, 1_000, 20_000, 0, 500]; 1000];
    run.remote = Some(rem);
    let t = table(&o, &run);
    assert!(t.contains("bare Zenoh ring (qc-bridge ping)"), "{t}");
    assert!(t.contains("ratio round trip / bare Zenoh"), "{t}");
    assert!(t.contains("host iceoryx2 hop -> stage"), "{t}");
    // No hold was emulated: its row is left out.
    assert!(!t.contains("emulated link delay"), "{t}");
    assert!(
        t.contains("[NOT met] bridged round trip p50 within 1.3x of bare Zenoh's: 150.0 / 100.0 us = 1.50x"),
        "{t}"
    );
    assert!(
        t.contains("[met] bridged round trip p99.9 within 2x of bare Zenoh's"),
        "{t}"
    );
    let j = to_json(&o, &run);
    let r = j["remote"]["ratio_bridged_zenoh"]["p50"].as_f64().unwrap();
    assert!((r - 1.5).abs() < 0.01, "{r}");
    assert_eq!(j["remote"]["stage"], "controller");
    assert!(j["remote"]["segments"]["zenoh"]["p50"].as_f64().unwrap() > 89.0);
    let md = markdown_remote(&run);
    assert!(
        md.contains("| *ratio round trip / bare Zenoh* | *1.50* |"),
        "{md}"
    );
}

#[test]
fn the_bridged_segments_join_the_rings_ticks() {
    let dir = qc_session::private_tmp::dir("qcbench-seg-").unwrap();
    let path = dir.path().join("s");
    // Ticks 0 and 1, and tick 5000 that the ring does not have (left out of the segments).
    let rows: [[u32; 8]; 3] = [
        [0, 800, 10, 100, 200, 100, 0, 10],
        [1, 900, 10, 100, 200, 100, 50, 10],
        [5000, 900, 10, 100, 200, 100, 0, 10],
    ];
    let bytes: Vec<u8> = rows
        .iter()
        .flat_map(|r| r.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    std::fs::write(&path, &bytes).unwrap();
    let timing = ring(Ring::Vs, 80_000, 10).timing; // the controller's in -> pub: 1000 ns
    let (rtt, seg) = read_segments(&path, qc_stages::StageName::Controller, &timing).unwrap();
    assert_eq!(rtt, vec![800, 900, 900]);
    assert_eq!(seg.len(), 2);
    assert_eq!(seg[0], [200, 380, 10, 100, 200, 100, 0, 10]);
    assert_eq!(seg[1], [100, 430, 10, 100, 200, 100, 50, 10]);
    std::fs::write(&path, &bytes[..31]).unwrap();
    let e = read_segments(&path, qc_stages::StageName::Controller, &timing).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: 31 bytes, not rows of 32", path.display())
    );
}
