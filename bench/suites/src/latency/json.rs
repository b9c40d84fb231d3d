//! `bench latency --json`: every ring in the shape of `bench run --json`'s `timing`, the ratios,
//! the platform, the load and the settings.

use super::*;

/// A ring in the JSON: the shape of `bench run --json`'s `timing` ([`TimingStats`]: `loop_latency`,
/// `hops.*`, `stage.*`, `release_jitter`, each `{count, p50, p90, p99, p999, max}` in µs), plus
/// the ring's own counters.
pub(super) fn ring_json(r: &RingResult) -> Value {
    let mut v = serde_json::to_value(r.stats()).unwrap_or(Value::Null);
    if let Value::Object(o) = &mut v {
        if matches!(r.ring, Ring::Bench { recorder: true })
            || (matches!(r.ring, Ring::Vs | Ring::Live) && r.log_bytes > 0)
        {
            o.insert("recorder_blocked".into(), json!(r.recorder_blocked));
            o.insert("log_bytes".into(), json!(r.log_bytes));
        }
        if r.ring == Ring::Live {
            o.insert("live_received".into(), json!(r.live_received));
            o.insert("live_sent".into(), json!(r.live_sent));
            o.insert("live_dropped".into(), json!(r.live_dropped));
        }
        o.insert(
            "tick_total".into(),
            serde_json::to_value(tick_total(r)).unwrap_or(Value::Null),
        );
    }
    v
}

pub(super) fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0 && a.is_finite() && b.is_finite()).then(|| a / b)
}

/// `a / b` in the same shape as [`ring_json`]: every percentile object becomes the ratios of
/// its percentiles (null where either side was not measured), and `ticks_per_s` its ratio.
pub(super) fn ratio_json(a: &TimingStats, b: &TimingStats) -> Value {
    fn walk(a: &Value, b: &Value) -> Value {
        match (a, b) {
            (Value::Object(pa), Value::Object(pb)) if pa.contains_key("p50") => {
                let mut o = Map::new();
                for k in ["p50", "p90", "p99", "p999", "max"] {
                    let r = match (pa[k].as_f64(), pb[k].as_f64()) {
                        (Some(x), Some(y)) => ratio(x, y),
                        _ => None,
                    };
                    o.insert(k.into(), json!(r));
                }
                Value::Object(o)
            }
            (Value::Object(pa), Value::Object(pb)) => Value::Object(
                pa.iter()
                    .filter(|(k, v)| v.is_object() || k.as_str() == "ticks_per_s")
                    .map(|(k, v)| (k.clone(), walk(v, &pb[k])))
                    .collect(),
            ),
            _ => json!(a.as_f64().zip(b.as_f64()).and_then(|(x, y)| ratio(x, y))),
        }
    }
    walk(
        &serde_json::to_value(a).unwrap_or(Value::Null),
        &serde_json::to_value(b).unwrap_or(Value::Null),
    )
}

/// `a / b` of two percentile objects (null where not measured).
pub(super) fn ratio_json_pct(a: &Percentiles, b: &Percentiles) -> Value {
    let mut o = Map::new();
    for (k, f) in COLS {
        let key = if k == "p99.9" { "p999" } else { k };
        let r = (a.count > 0 && b.count > 0)
            .then(|| ratio(f(a), f(b)))
            .flatten();
        o.insert(key.into(), json!(r));
    }
    Value::Object(o)
}

/// The settings, as printed and as stored in the JSON.
pub fn settings_json(opts: &LatencyOptions) -> Value {
    json!({
        "scenario": opts.scenario.name,
        "duration_s": opts.duration_s,
        "rounds": opts.rounds,
        "ticks_per_round": opts.ticks_per_round(),
        "pace": opts.pace.name(),
        "cpus": opts.cpus,
        "fifo": opts.fifo,
        "spin_us": opts.spin_us,
        "idle_spin": opts.idle_spin,
        "recorder": match opts.recorder {
            RecorderMode::On => "on", RecorderMode::Off => "off", RecorderMode::Both => "both",
        },
        "vs_scenario": opts.vs.as_ref().map(|(s, _)| s.name.clone()),
        "live": opts.live,
        "load": opts.load.iter().map(|l| l.to_string()).collect::<Vec<_>>(),
        "platform": opts.platform,
        "threshold_us": opts.threshold_us,
        "stall_us": opts.stall_us,
    })
}

/// `{"bench": {...}, "baseline": {...}, ["bench_no_recorder": {...},] "ratio": {...},
/// "settings": {...}}`; "bench" is the recorded bench ring when there is one.
pub fn to_json(opts: &LatencyOptions, run: &LatencyRun) -> Value {
    let mut o = Map::new();
    for r in &run.results {
        let mut v = ring_json(r);
        v["attribution"] = json!(run.attribution(opts, r).to_summary());
        o.insert(r.ring.key().into(), v);
    }
    // `bench` is always present: without the recorder it is the unrecorded ring.
    if !o.contains_key("bench") {
        if let Some(v) = o.remove("bench_no_recorder") {
            o.insert("bench".into(), v);
        }
    }
    let base = run.get(Ring::Baseline).map(|r| r.stats());
    if let (Some(b), Some(main)) = (&base, main_bench(run)) {
        o.insert("ratio".into(), ratio_json(&main.stats(), b));
    }
    if let (Some(b), Some(vs)) = (&base, run.get(Ring::Vs)) {
        o.insert("ratio_vs".into(), ratio_json(&vs.stats(), b));
    }
    if let (Some(on), Some(off)) = (
        run.get(Ring::Bench { recorder: true }),
        run.get(Ring::Bench { recorder: false }),
    ) {
        o.insert(
            "ratio_recorder_on_off".into(),
            ratio_json(&on.stats(), &off.stats()),
        );
    }
    if let (Some(live), Some(unwatched)) = (run.get(Ring::Live), unwatched_bench(opts, run)) {
        o.insert(
            "ratio_live_on_off".into(),
            ratio_json(&live.stats(), &unwatched.stats()),
        );
    }
    if let Some(v) = remote_json(run) {
        o.insert("remote".into(), v);
    }
    if let Some(p) = &run.platform {
        let wake = p.percentiles();
        o.insert(
            "platform".into(),
            json!({
                "wake_latency": serde_json::to_value(wake).unwrap_or(Value::Null),
                "samples": p.samples.len(), "overruns": p.overruns, "dropped": p.dropped,
                "cpu": opts.cpus.first(), "fifo": opts.fifo,
            }),
        );
        if let Some(b) = run.get(Ring::Baseline) {
            let t = tick_total(b);
            o.insert("ratio_baseline_platform".into(), ratio_json_pct(&t, &wake));
        }
    }
    if !opts.load.is_empty() {
        o.insert(
            "load".into(),
            json!({
                "workers": qc_session::load::workers(&run.load),
                "placement": qc_session::load::placement(&opts.cpus),
            }),
        );
    }
    o.insert("settings".into(), settings_json(opts));
    Value::Object(o)
}

/// The bench ring the headline compares with the baseline: the recorded one if any.
pub(super) fn main_bench(run: &LatencyRun) -> Option<&RingResult> {
    run.get(Ring::Bench { recorder: true })
        .or_else(|| run.get(Ring::Bench { recorder: false }))
}

/// The bench ring the live ring is compared with: recorded as the live ring is, unwatched.
pub(super) fn unwatched_bench<'a>(
    opts: &LatencyOptions,
    run: &'a LatencyRun,
) -> Option<&'a RingResult> {
    run.get(Ring::Bench {
        recorder: opts.recorder != RecorderMode::Off,
    })
}
