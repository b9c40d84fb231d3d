//! The rows the outputs share: the quantities, the layers (platform / baseline / bench), the
//! causes of the misses, the percentile and total rows.

use super::*;

/// The quantities of the table and the JSON: (JSON key, label, accessor).
/// The JSON keys are those of [`TimingStats`]' serialization (dots: nested objects).
pub(super) type Quantity = (&'static str, &'static str, fn(&TimingStats) -> Percentiles);

pub(super) const QUANTITIES: [Quantity; 7] = [
    ("loop_latency", "loop (plant pub -> cmd at plant)", |s| {
        s.loop_latency
    }),
    ("hops.release_to_plant", "hop release -> plant", |s| {
        s.hops.release_to_plant
    }),
    ("hops.plant_to_sensor", "hop plant -> sensor", |s| {
        s.hops.plant_to_sensor
    }),
    ("hops.sensor_to_estimator", "hop sensor -> estimator", |s| {
        s.hops.sensor_to_estimator
    }),
    (
        "hops.estimator_to_controller",
        "hop estimator -> controller",
        |s| s.hops.estimator_to_controller,
    ),
    ("hops.controller_to_plant", "hop controller -> plant", |s| {
        s.hops.controller_to_plant
    }),
    (
        "release_jitter",
        "release jitter (release - deadline)",
        |s| s.release_jitter,
    ),
];

/// Deadline -> command at the plant (the whole tick, release jitter included; from the release
/// when unpaced), percentiles in µs: the quantity compared with the platform's wake-up latency.
pub fn tick_total(r: &RingResult) -> Percentiles {
    Percentiles::from_ns(
        r.timing
            .iter()
            .filter_map(|t| qc_analysis::attribution::segments(t).map(|s| s.iter().sum::<u64>())),
    )
}

/// One row of the layers table: layer, quantity, p50..max cells, misses.
pub(super) struct LayerRow {
    pub(super) layer: String,
    pub(super) quantity: &'static str,
    pub(super) cells: Vec<String>,
    pub(super) misses: String,
}

/// The layers, each over the one below: the platform's wake-up latency, then per ring its tick
/// (deadline -> command at the plant), then the ratios baseline / platform and bench / baseline.
pub(super) fn layer_rows(run: &LatencyRun) -> Vec<LayerRow> {
    let cells = |p: &Percentiles| COLS.iter().map(|(_, f)| fmt_us(p, *f)).collect::<Vec<_>>();
    let ratios = |a: &Percentiles, b: &Percentiles| {
        COLS.iter()
            .map(|(_, f)| {
                fmt_ratio(
                    (a.count > 0 && b.count > 0)
                        .then(|| ratio(f(a), f(b)))
                        .flatten(),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut rows = Vec::new();
    let plat = run.platform.as_ref().map(|p| p.percentiles());
    if let (Some(p), Some(rec)) = (&plat, &run.platform) {
        rows.push(LayerRow {
            layer: "platform (timer thread)".into(),
            quantity: "wake-up latency",
            cells: cells(p),
            misses: format!("{} overruns", rec.overruns),
        });
    }
    let mut stats: Vec<(Ring, Percentiles, u64)> = run
        .results
        .iter()
        .map(|r| (r.ring, tick_total(r), r.missed_deadlines))
        .collect();
    stats.reverse(); // baseline first, then the bench rings: layer on layer
    for (ring, p, missed) in &stats {
        rows.push(LayerRow {
            layer: ring.label().into(),
            quantity: "deadline -> cmd at plant",
            cells: cells(p),
            misses: format!("{missed} missed"),
        });
    }
    let base = stats.iter().find(|x| x.0 == Ring::Baseline).map(|x| x.1);
    if let (Some(p), Some(b)) = (&plat, &base) {
        rows.push(LayerRow {
            layer: "ratio baseline / platform".into(),
            quantity: "",
            cells: ratios(b, p),
            misses: String::new(),
        });
    }
    if let Some(b) = &base {
        for (ring, p, _) in stats.iter().filter(|x| x.0 != Ring::Baseline) {
            rows.push(LayerRow {
                layer: format!("ratio {}", short(*ring)),
                quantity: "",
                cells: ratios(p, b),
                misses: String::new(),
            });
        }
    }
    rows
}

/// The per-cause lines: (ring label, misses summary, over-threshold summary).
pub(super) fn cause_rows(opts: &LatencyOptions, run: &LatencyRun) -> Vec<(String, String, String)> {
    run.results
        .iter()
        .map(|r| {
            let a = run.attribution(opts, r);
            (
                r.ring.label().to_string(),
                a.summary(true),
                a.summary(false),
            )
        })
        .collect()
}

pub(super) fn short(r: Ring) -> &'static str {
    match r {
        Ring::Baseline => "baseline",
        Ring::Bench { recorder: true } => "rec on / baseline",
        Ring::Bench { recorder: false } => "rec off / baseline",
        Ring::Vs => "vs / baseline",
        Ring::Live => "live / baseline",
        Ring::Zenoh => "zenoh / baseline",
    }
}

/// Every ring's statistics, in display order.
pub(super) fn ring_stats(run: &LatencyRun) -> Vec<(Ring, TimingStats)> {
    run.results.iter().map(|r| (r.ring, r.stats())).collect()
}

/// One row of the percentile table: the quantity (on its first row only), the ring or the
/// ratio it shows, and its five cells (p50, p90, p99, p99.9, max).
pub(super) struct PctRow {
    pub(super) quantity: &'static str,
    pub(super) what: String,
    pub(super) cells: Vec<String>,
}

/// The percentile rows shared by the text and the Markdown tables: per quantity, one row per
/// ring, then the ratio of each bench ring to the baseline.
pub(super) fn pct_rows(stats: &[(Ring, TimingStats)]) -> Vec<PctRow> {
    let base = stats
        .iter()
        .find(|(r, _)| *r == Ring::Baseline)
        .map(|x| &x.1);
    let mut rows = Vec::new();
    for (_, label, get) in QUANTITIES {
        if stats.iter().all(|(_, st)| get(st).count == 0) {
            continue;
        }
        for (i, (ring, st)) in stats.iter().enumerate() {
            let p = get(st);
            rows.push(PctRow {
                quantity: if i == 0 { label } else { "" },
                what: ring.label().to_string(),
                cells: COLS.iter().map(|(_, f)| fmt_us(&p, *f)).collect(),
            });
        }
        if let Some(b) = base {
            let q = get(b);
            for (ring, st) in stats.iter().filter(|(r, _)| *r != Ring::Baseline) {
                let p = get(st);
                rows.push(PctRow {
                    quantity: "",
                    what: format!("ratio {}", short(*ring)),
                    cells: COLS
                        .iter()
                        .map(|(_, f)| {
                            let r = (p.count > 0 && q.count > 0)
                                .then(|| ratio(f(&p), f(&q)))
                                .flatten();
                            fmt_ratio(r)
                        })
                        .collect(),
                });
            }
        }
    }
    rows
}

/// The totals: (name, one cell per ring); `unpaced` is shown for the deadlines of `--pace max`.
pub(super) fn total_rows(
    stats: &[(Ring, TimingStats)],
    unpaced: &str,
) -> Vec<(&'static str, Vec<String>)> {
    let cells = |f: &dyn Fn(&TimingStats) -> String| stats.iter().map(|(_, st)| f(st)).collect();
    vec![
        ("ticks", cells(&|st| st.ticks.to_string())),
        (
            "missed deadlines",
            cells(&|st| {
                if st.paced {
                    st.missed_deadlines.to_string()
                } else {
                    unpaced.to_string()
                }
            }),
        ),
        (
            "ticks per second",
            cells(&|st| format!("{:.0}", st.ticks_per_s)),
        ),
        (
            "real-time factor",
            cells(&|st| format!("{:.2}", st.realtime_factor)),
        ),
    ]
}
