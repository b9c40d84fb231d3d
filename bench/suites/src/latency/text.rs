//! The text table that `bench latency` prints, and the targets it checks.

use super::*;

pub(super) fn fmt_us(p: &Percentiles, f: fn(&Percentiles) -> f64) -> String {
    if p.count == 0 {
        "-".into()
    } else {
        format!("{:.1}", f(p))
    }
}

pub(super) fn fmt_ratio(x: Option<f64>) -> String {
    x.map_or("-".into(), |r| format!("{r:.2}"))
}

/// A column of the tables: (header, accessor).
pub(super) type Column = (&'static str, fn(&Percentiles) -> f64);

pub(super) const COLS: [Column; 5] = [
    ("p50", |p| p.p50),
    ("p90", |p| p.p90),
    ("p99", |p| p.p99),
    ("p99.9", |p| p.p999),
    ("max", |p| p.max),
];

/// The checks of the targets, as (text, met).
pub fn checks(opts: &LatencyOptions, run: &LatencyRun) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let (Some(b), Some(m)) = (run.get(Ring::Baseline), main_bench(run)) else {
        return out;
    };
    let (bs, ms) = (b.stats(), m.stats());
    match opts.pace {
        Pace::Realtime => {
            if let Some(r) = ratio(ms.loop_latency.p50, bs.loop_latency.p50) {
                out.push((
                    format!("loop p50 within 1.2x of the baseline's: {r:.2}x"),
                    r <= 1.2,
                ));
            }
            out.push((
                format!("loop p99.9 under 250 us: {:.1} us", ms.loop_latency.p999),
                ms.loop_latency.p999 < 250.0,
            ));
            out.push((
                format!(
                    "missed deadlines{}: {} of {} ticks",
                    if opts.fifo {
                        " (SCHED_FIFO: target 0)"
                    } else {
                        ""
                    },
                    ms.missed_deadlines,
                    ms.ticks
                ),
                ms.missed_deadlines == 0,
            ));
        }
        Pace::Max => {
            if let Some(r) = ratio(ms.ticks_per_s, bs.ticks_per_s) {
                out.push((
                    format!(
                        "ticks per second at least 0.8x the baseline's: {:.0} / {:.0} = {r:.2}x",
                        ms.ticks_per_s, bs.ticks_per_s
                    ),
                    r >= 0.8,
                ));
            }
        }
    }
    if let (Some(on), Some(off)) = (
        run.get(Ring::Bench { recorder: true }),
        run.get(Ring::Bench { recorder: false }),
    ) {
        if let Some(r) = ratio(on.stats().loop_latency.p50, off.stats().loop_latency.p50) {
            out.push((
                format!("recorder adds under 10 % to the loop p50: on/off = {r:.3}"),
                r < 1.10,
            ));
        }
    }
    out.extend(remote_checks(run));
    if let (Some(live), Some(unwatched)) = (run.get(Ring::Live), unwatched_bench(opts, run)) {
        if let Some(r) = ratio(
            live.stats().loop_latency.p50,
            unwatched.stats().loop_latency.p50,
        ) {
            out.push((
                format!("loop p50 with a live viewer within 1.1x of without: {r:.3}x"),
                r <= 1.10,
            ));
        }
    }
    out
}

/// The table for people.
pub fn table(opts: &LatencyOptions, run: &LatencyRun) -> String {
    let mut s = String::new();
    table_header(&mut s, opts, run);
    table_percentiles(&mut s, run);
    s.push('\n');
    table_remote(&mut s, run);
    table_layers(&mut s, opts, run);
    table_targets(&mut s, opts, run);
    s
}

/// Column widths of the text table: the quantity, the ring.
const LW: usize = 38;
const RW: usize = 24;

/// The settings, the rings' scenarios and the load.
fn table_header(s: &mut String, opts: &LatencyOptions, run: &LatencyRun) {
    let set = settings_json(opts);
    let _ = writeln!(
        *s,
        "bench latency: {} ticks per ring ({} round(s) of {}), pace {}, cpus {}, fifo {}, spin {} us, idle spin {}, recorder {}",
        opts.ticks_per_round() * opts.rounds as u64,
        opts.rounds,
        opts.ticks_per_round(),
        set["pace"].as_str().unwrap_or(""),
        if opts.cpus.is_empty() { "unpinned".to_string() } else { format!("{:?}", opts.cpus) },
        if opts.fifo { "on" } else { "off" },
        opts.spin_us,
        if opts.idle_spin { "on" } else { "off" },
        set["recorder"].as_str().unwrap_or(""),
    );
    if let Some((vs, _)) = &opts.vs {
        let _ = writeln!(
            *s,
            "bench ring: scenario {}; vs ring: scenario {}",
            opts.scenario.name, vs.name
        );
    }
    if !opts.load.is_empty() {
        let _ = writeln!(
            *s,
            "load: {} ({})",
            qc_session::load::intensity_text(&run.load),
            qc_session::load::placement(&opts.cpus)
        );
    }
}

/// Every quantity per ring, the totals and the recorder's and viewer's counters.
fn table_percentiles(s: &mut String, run: &LatencyRun) {
    let (lw, rw) = (LW, RW);
    let stats = ring_stats(run);
    let base = stats
        .iter()
        .find(|(r, _)| *r == Ring::Baseline)
        .map(|x| &x.1);
    let _ = write!(*s, "{:<lw$} {:<rw$}", "latency, us", "");
    for (c, _) in COLS {
        let _ = write!(*s, " {c:>9}");
    }
    s.push('\n');
    for row in pct_rows(&stats) {
        let _ = write!(*s, "{:<lw$} {:<rw$}", row.quantity, row.what);
        for c in &row.cells {
            let _ = write!(*s, " {c:>9}");
        }
        s.push('\n');
    }
    s.push('\n');
    let _ = write!(*s, "{:<lw$}", "");
    for (ring, _) in &stats {
        let _ = write!(*s, " {:>24}", ring.label());
    }
    s.push('\n');
    for (name, cells) in total_rows(&stats, "- (not paced)") {
        let _ = write!(*s, "{name:<lw$}");
        for c in cells {
            let _ = write!(*s, " {c:>24}");
        }
        s.push('\n');
    }
    if let (Some(b), Some(m)) = (base, main_bench(run)) {
        let _ = writeln!(
            *s,
            "{:<lw$} {:>24}",
            "ticks per second, bench / baseline",
            fmt_ratio(ratio(m.stats().ticks_per_s, b.ticks_per_s))
        );
    }
    for r in &run.results {
        if matches!(r.ring, Ring::Bench { recorder: true }) {
            let _ = writeln!(
                *s,
                "recorder: {:.1} MiB of MCAP, sender blocked {} times",
                r.log_bytes as f64 / (1 << 20) as f64,
                r.recorder_blocked
            );
        }
        if r.ring == Ring::Live {
            let _ = writeln!(
                *s,
                "live: the viewer received {} messages; the server sent it {}, dropped {}",
                r.live_received, r.live_sent, r.live_dropped
            );
        }
    }
}

/// A bridged `--vs` stage: its round trip beside the bare Zenoh ring's, and its segments.
fn table_remote(s: &mut String, run: &LatencyRun) {
    let (lw, rw) = (LW, RW);
    let rows = round_trip_rows(run);
    if rows.is_empty() {
        return;
    }
    let header = |s: &mut String, title: &str| {
        let _ = write!(*s, "{:<w$}", title, w = lw + rw + 1);
        for (c, _) in COLS {
            let _ = write!(*s, " {c:>9}");
        }
        s.push('\n');
    };
    header(s, "remote stage round trip, us");
    for (label, cells) in rows {
        let _ = write!(*s, "{:<w$}", label, w = lw + rw + 1);
        for c in &cells {
            let _ = write!(*s, " {c:>9}");
        }
        s.push('\n');
    }
    let seg = segment_rows(run);
    if !seg.is_empty() {
        s.push('\n');
        header(s, "where the bridged round trip goes, us");
        for (label, cells) in seg {
            let _ = write!(*s, "{:<w$}", label, w = lw + rw + 1);
            for c in &cells {
                let _ = write!(*s, " {c:>9}");
            }
            s.push('\n');
        }
        s.push_str(
            "(each segment's own percentiles; Zenoh both ways = the round trip less the host's \
             parts, on two clocks)\n",
        );
    }
    s.push('\n');
}

/// The layers (platform, baseline, bench) and the misses per cause.
fn table_layers(s: &mut String, opts: &LatencyOptions, run: &LatencyRun) {
    let (lw, rw) = (LW, RW);
    let _ = write!(*s, "{:<lw$} {:<rw$}", "layers, us", "");
    for (c, _) in COLS {
        let _ = write!(*s, " {c:>9}");
    }
    s.push_str("  misses\n");
    for row in layer_rows(run) {
        let _ = write!(*s, "{:<lw$} {:<rw$}", row.layer, row.quantity);
        for c in &row.cells {
            let _ = write!(*s, " {c:>9}");
        }
        let _ = writeln!(*s, "  {}", row.misses);
    }
    if let Some(p) = &run.platform {
        if p.dropped > 0 {
            let _ = writeln!(
                *s,
                "platform: {} wake-ups not kept (buffer full)",
                p.dropped
            );
        }
    }
    let _ = writeln!(
        *s,
        "\nper cause (a platform stall: the timer thread woke more than {} us late in the tick's window; \
         else the segment furthest above its median):",
        opts.stall_us
    );
    for (label, m, o) in cause_rows(opts, run) {
        let _ = writeln!(
            *s,
            "  {label}: missed {m}; over {} us {o}",
            opts.threshold_us
        );
    }
}

/// The targets, met or not.
fn table_targets(s: &mut String, opts: &LatencyOptions, run: &LatencyRun) {
    let checks = checks(opts, run);
    if !checks.is_empty() {
        s.push_str("targets:\n");
        for (text, met) in checks {
            let _ = writeln!(*s, "  [{}] {text}", if met { "met" } else { "NOT met" });
        }
    }
}
