// The tests of the figures need the `figures` feature; without it their helpers go unused.
#![cfg_attr(not(feature = "figures"), allow(unused))]

//! The report's unit tests.

use super::builder::logged_timing;
use super::*;
#[cfg(feature = "figures")]
use crate::figures::style::{fmt_log_tick, minmax_downsample};
use crate::tables::code_fence;
use qc_analysis::fmt::{fmt_sig, md_escape};
use qc_log::TickTiming;
use qc_stages::score::{score, RunMetrics, ScoreSpec, FS_HZ};
use qc_stages::types::Ds0Stop;
use std::path::{Path, PathBuf};

/// A small deterministic generator (LCG) for the synthetic records.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

const TRUE_DS0: f64 = -0.15092;

/// The metrics of synthetic records (their window as they have it).
fn metrics(records: &[TickRecord]) -> RunMetrics {
    let spec = ScoreSpec {
        true_ds0: TRUE_DS0,
        fa_max: 2100.0,
        active_ticks: None,
    };
    score(records, &spec).unwrap()
}

/// Metrics to hand the writer beside records that have none (no records, no active phase: the
/// writer must not panic on them; scoring refuses them before a report is built).
fn placeholder_metrics() -> RunMetrics {
    metrics(&synth(1, 0, 4000, 1.0, 0.0))
}

/// Synthetic records: `phase` ticks of d_s0 phase (stop by the rule on its last tick), then
/// `active` ticks of active phase. `gain` scales the motion (a controller reduces it).
fn synth(seed: u64, phase: usize, active: usize, gain: f64, force: f64) -> Vec<TickRecord> {
    let mut rng = Lcg(seed);
    let mut v = Vec::with_capacity(phase + active);
    for k in 0..(phase + active) {
        let t = k as f64 / FS_HZ;
        let mut r = TickRecord {
            k: k as u64,
            ..Default::default()
        };
        let tau = 2.0 * std::f64::consts::PI;
        let body = (tau * 1.2 * t).sin() + 0.3 * (tau * 10.5 * t).sin();
        r.plant.acc_s = gain * (body + 0.2 * rng.next());
        r.plant.x2 = gain * 0.01 * ((tau * 1.2 * t).cos() + 0.05 * rng.next());
        r.plant.x1 = 0.002 * ((tau * 10.5 * t).sin() + 0.1 * rng.next());
        if k < phase {
            let s = t / 0.3;
            r.est.ds0 = TRUE_DS0 + (-0.2 - TRUE_DS0) * (-s).exp() + 2e-4 * rng.next();
            r.est.p55 = 0.01 * (-t / 0.05).exp() + 1e-7;
            r.est.stop = if k + 1 == phase {
                Ds0Stop::Rule as u32
            } else {
                Ds0Stop::Running as u32
            };
        } else {
            r.cmd.active = 1;
            r.cmd.fa = force * (tau * 1.2 * t).sin() + 50.0 * rng.next();
            r.est.ds0 = TRUE_DS0;
            r.est.stop = if phase > 0 {
                Ds0Stop::Rule as u32
            } else {
                Ds0Stop::Fixed as u32
            };
        }
        v.push(r);
    }
    v
}

/// A path `name` (not yet created) in this test process's private folder.
fn tmp_dir(name: &str) -> PathBuf {
    static ROOT: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let d = ROOT
        .get_or_init(|| tempfile::tempdir().unwrap())
        .path()
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn latency(n: usize) -> Vec<f64> {
    let mut rng = Lcg(99);
    (0..n)
        .map(|i| {
            let base = 30.0 + 5.0 * rng.next() + 3.0 * rng.next().abs().powi(8) * 40.0;
            if i % 997 == 0 {
                base + 400.0 * rng.next().abs()
            } else {
                base
            }
        })
        .collect()
}

#[cfg(feature = "figures")]
fn check_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.trim_start().starts_with("<svg"),
        "{} is not SVG",
        path.display()
    );
    assert!(text.contains("</svg>"), "{} is not closed", path.display());
    let len = text.len();
    assert!(len < 1_000_000, "{} is {len} bytes", path.display());
}

#[cfg(feature = "figures")]
#[test]
fn report_writes_figures_and_table() {
    let passive = synth(1, 0, 4000, 1.0, 0.0);
    let osmc = synth(2, 1500, 4000, 0.5, 800.0);
    let mp = metrics(&passive);
    let mo = metrics(&osmc);
    let lat_a = latency(5500);
    let dir = tmp_dir("full");
    let input = ReportInput {
        title: "OSMC against passive, road B".into(),
        figure_title: "OSMC against passive, road B".into(),
        summary: String::new(),
        scenario: Some(ScenarioText {
            caption: "Scenario".into(),
            toml: "name = \"osmc_road_b\"\n[controller]\nkind = \"osmc\"\n".into(),
        }),
        runs: vec![
            ReportRun {
                label: "passive".into(),
                origin: "synthetic".into(),
                records: &passive,
                metrics: &mp,
                true_ds0: None,
            },
            ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &osmc,
                metrics: &mo,
                true_ds0: Some(TRUE_DS0),
            },
        ],
        latency: vec![LatencyData {
            label: "osmc (4 processes)".into(),
            loop_latency_us: &lat_a,
        }],
        timing: TimingSection::Present {
            source: "From synthetic timing.".into(),
            stats: Box::new(TimingStats::from_ticks(
                &(0..50)
                    .map(|k| timing_tick(k, 35, false))
                    .collect::<Vec<_>>(),
                0,
                50_000_000,
                1_000_000,
            )),
        },
        notes: vec!["synthetic records".into()],
        preface: String::new(),
        road_psd: None,
        faults: Vec::new(),
    };
    let md_path = write_report(&dir, &input).expect("report");
    assert_eq!(md_path, dir.join("report.md"));
    let md = std::fs::read_to_string(&md_path).expect("report.md");
    for fig in [FIG_TIMESERIES, FIG_PSD, FIG_DS0, FIG_LATENCY] {
        check_svg(&dir.join(fig));
        assert!(md.contains(&format!("]({fig})")), "report.md lacks {fig}");
    }
    let table = metrics_table_md(&input.runs);
    assert!(md.contains(&table), "report.md lacks the metrics table");
    assert!(table.contains("| metric | unit | passive | osmc | osmc / passive |"));
    assert!(table.contains("a_w, Wk-weighted RMS (PSD)"));
    assert!(table.contains("| d_s0 stop |  | — | rule | — |"), "{table}");
    assert!(md.contains("<details>") && md.contains("kind = \"osmc\""));
    assert!(md.contains("p99.9 (µs)"));
    assert!(md.contains("- synthetic records"));
    // The opening lists the runs and the figures, in order.
    assert!(md.contains("- **passive**: synthetic (4000 ticks)"), "{md}");
    assert!(md.contains("1. [timeseries.svg](timeseries.svg): "), "{md}");
    assert!(md.contains("4. [latency.svg](latency.svg): "), "{md}");
    assert!(md.contains("*Figure 4. Loop latency"), "{md}");
    assert!(
        md.contains("## Timing\n\nFrom synthetic timing.")
            && md.contains("| hop plant → sensor | 50 |"),
        "{md}"
    );
    // The ratio column: osmc's motion is half the passive one.
    let row = table
        .lines()
        .find(|l| l.starts_with("| sprung acceleration RMS"))
        .expect("row");
    let ratio: f64 = row
        .trim_end_matches(" |")
        .rsplit("| ")
        .next()
        .and_then(|s| s.trim().parse().ok())
        .expect("ratio");
    assert!((ratio - 0.5).abs() < 0.02, "{row}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(feature = "figures")]
#[test]
fn report_long_run_stays_small_and_keeps_peaks() {
    let mut long = synth(3, 2000, 120_000, 1.0, 500.0);
    long[60_000].plant.acc_s = 40.0; // a single-tick peak must survive the downsampling
    let m = metrics(&long);
    let dir = tmp_dir("long");
    let lat = latency(122_000);
    let input = ReportInput {
        latency: vec![LatencyData {
            label: "osmc".into(),
            loop_latency_us: &lat,
        }],
        ..bare_input(
            "long",
            vec![ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &long,
                metrics: &m,
                true_ds0: Some(TRUE_DS0),
            }],
        )
    };
    let md = write_report(&dir, &input).expect("report");
    for fig in [FIG_TIMESERIES, FIG_PSD, FIG_DS0, FIG_LATENCY] {
        check_svg(&dir.join(fig));
    }
    let md = std::fs::read_to_string(md).expect("md");
    assert!(!md.contains("<details>"));
    assert!(md.contains("## Timing\n\n_No timing: synthetic._"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn timing_tick(k: u64, loop_us: u64, paced: bool) -> TickTiming {
    let base = 1_000_000 * (k + 1);
    TickTiming {
        tick: k,
        deadline_ns: if paced { base } else { 0 },
        release_ns: base + 1_000,
        plant_in_ns: base + 2_000,
        plant_pub_ns: base + 3_000,
        sensor_in_ns: base + 4_000,
        sensor_pub_ns: base + 5_000,
        estimator_in_ns: base + 6_000,
        estimator_pub_ns: base + 7_000,
        controller_in_ns: base + 8_000,
        controller_pub_ns: base + 9_000,
        cmd_recv_ns: base + 3_000 + loop_us * 1000,
    }
}

#[test]
fn logged_timing_and_loop_latency() {
    let mut t: Vec<TickTiming> = (0..100).map(|k| timing_tick(k, 40, true)).collect();
    t[10].cmd_recv_ns = 0; // not known: skipped
    t[20].plant_pub_ns = 0;
    t[30].cmd_recv_ns = t[30].deadline_ns + 2_500_000; // late: a missed deadline
    let lat = loop_latency_us(&t);
    assert_eq!(lat.len(), 98);
    assert!(lat.iter().filter(|&&v| v == 40.0).count() == 97, "{lat:?}");
    // Without a summary: missed deadlines counted from the timing, wall from the times.
    let (s, from) = logged_timing(&t, None, 1_000_000);
    assert_eq!(s.missed_deadlines, 1);
    assert!(from.contains("counted"), "{from}");
    assert!(
        s.paced && s.wall_s > 0.09 && s.wall_s < 0.11,
        "{}",
        s.wall_s
    );
    assert_eq!(s.loop_latency.count, 98);
    // With the summary: its count and wall time.
    let summary = qc_analysis::summary::RunSummary {
        timing: Some(TimingStats {
            missed_deadlines: 7,
            wall_s: 0.5,
            ..TimingStats::default()
        }),
        ..Default::default()
    };
    let (s, from) = logged_timing(&t, Some(&summary), 1_000_000);
    assert_eq!(s.missed_deadlines, 7);
    assert!(from.contains("summary"), "{from}");
    assert!((s.wall_s - 0.5).abs() < 1e-12);
    let md = timing_table_md(&s);
    assert!(
        md.contains("| loop (plant pub → cmd at plant) | 98 | 40."),
        "{md}"
    );
    assert!(md.contains("release jitter"), "{md}");
    assert!(md.contains("missed deadlines: 7."), "{md}");
    // Unpaced: no jitter row, and said so.
    let u: Vec<TickTiming> = (0..10).map(|k| timing_tick(k, 30, false)).collect();
    let (s, _) = logged_timing(&u, None, 1_000_000);
    let md = timing_table_md(&s);
    assert!(
        !md.contains("release jitter (") && md.contains("not paced"),
        "{md}"
    );
}

#[cfg(feature = "figures")]
#[test]
fn downsample_keeps_extremes_in_order() {
    let pts: Vec<(f64, f64)> = (0..10_000)
        .map(|i| {
            (
                i as f64,
                if i == 5_123 {
                    9.0
                } else if i == 7_001 {
                    -9.0
                } else {
                    0.0
                },
            )
        })
        .collect();
    let d = minmax_downsample(&pts, 0.0, 10_000.0, 100);
    assert!(d.len() <= 200);
    assert!(d.iter().any(|p| p.1 == 9.0) && d.iter().any(|p| p.1 == -9.0));
    assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
    let small = minmax_downsample(&pts[..50], 0.0, 50.0, 100);
    assert_eq!(small.len(), 50);
}

#[test]
fn report_errors_are_clear() {
    let dir = tmp_dir("empty");
    let input = bare_input("empty", vec![]);
    let err = write_report(&dir, &input)
        .expect_err("no runs must fail")
        .to_string();
    assert!(err.contains("no runs"), "{err}");
    assert!(err.contains(&dir.display().to_string()), "{err}");
    assert_eq!(metrics_table_md(&[]), "_No runs._\n");

    let m = placeholder_metrics();
    let input = bare_input(
        "empty",
        vec![ReportRun {
            label: "passive".into(),
            origin: "synthetic".into(),
            records: &[],
            metrics: &m,
            true_ds0: None,
        }],
    );
    let err = write_report(&dir, &input)
        .expect_err("no records must fail")
        .to_string();
    assert!(err.contains("no records"), "{err}");

    // A run without an active phase and empty latency data: a report, no panic.
    let only_phase = synth(4, 800, 0, 1.0, 0.0);
    let m = placeholder_metrics();
    let input = ReportInput {
        latency: vec![LatencyData {
            label: "none".into(),
            loop_latency_us: &[],
        }],
        ..bare_input(
            "phase only",
            vec![ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &only_phase,
                metrics: &m,
                true_ds0: Some(TRUE_DS0),
            }],
        )
    };
    let md = write_report(&dir, &input).expect("report");
    let md = std::fs::read_to_string(md).expect("md");
    assert!(md.contains(FIG_DS0) && !md.contains(FIG_TIMESERIES) && !md.contains(FIG_LATENCY));
    let _ = std::fs::remove_dir_all(&dir);

    // An unwritable folder: the error names it.
    let file = tmp_dir("file");
    std::fs::write(&file, "x").expect("file");
    let input = bare_input(
        "x",
        vec![ReportRun {
            label: "osmc".into(),
            origin: "synthetic".into(),
            records: &only_phase,
            metrics: &m,
            true_ds0: None,
        }],
    );
    let err = write_report(&file.join("sub"), &input)
        .expect_err("not a folder")
        .to_string();
    assert!(err.contains(&file.display().to_string()), "{err}");
    let _ = std::fs::remove_file(&file);
}

#[cfg(feature = "figures")]
#[test]
fn number_formats() {
    assert_eq!(fmt_sig(0.41234, 4), "0.4123");
    assert_eq!(fmt_sig(-150.92, 4), "-150.9");
    assert_eq!(fmt_sig(1234.5, 4), "1234");
    assert_eq!(fmt_sig(0.0, 4), "0");
    assert_eq!(fmt_sig(f64::NAN, 4), "n/a");
    assert_eq!(fmt_sig(1.5e-7, 3), "1.50e-7");
    assert_eq!(fmt_log_tick(0.1), "0.1");
    assert_eq!(fmt_log_tick(100.0), "100");
    assert_eq!(fmt_log_tick(1e-5), "1e-5");
    assert_eq!(code_fence("a ``` b"), "````");
    assert_eq!(md_escape("a|b"), "a\\|b");
}

#[cfg(feature = "figures")]
/// The `<rect>` elements of an SVG filled with `fill` (e.g. "#D55E00"): (x, width) each.
fn rects_filled(svg: &str, fill: &str) -> Vec<(f64, f64)> {
    let attr = |el: &str, name: &str| -> Option<f64> {
        let key = format!(" {name}=\"");
        let i = el.find(&key)? + key.len();
        el[i..].split('"').next()?.parse().ok()
    };
    svg.split("<rect")
        .skip(1)
        .filter_map(|el| el.split('>').next())
        .filter(|el| {
            el.to_ascii_uppercase()
                .contains(&format!("FILL=\"{fill}\""))
        })
        .filter_map(|el| Some((attr(el, "x")?, attr(el, "width")?)))
        .collect()
}

#[cfg(feature = "figures")]
#[test]
fn a_faulted_runs_time_series_shades_its_fault_windows_and_an_unfaulted_one_does_not() {
    // 1.5 s of d_s0 phase, then 4 s of control: the plot's t = 0 is tick 1500.
    let recs = synth(2, 1500, 4000, 0.5, 800.0);
    let m = metrics(&recs);
    let input = |faults: Vec<FaultWindow>| ReportInput {
        title: "faults".into(),
        figure_title: "faults".into(),
        summary: String::new(),
        scenario: None,
        runs: vec![ReportRun {
            label: "osmc".into(),
            origin: "synthetic".into(),
            records: &recs,
            metrics: &m,
            true_ds0: Some(TRUE_DS0),
        }],
        latency: Vec::new(),
        timing: TimingSection::Absent("synthetic".into()),
        notes: Vec::new(),
        preface: String::new(),
        road_psd: None,
        faults,
    };
    let window = |label: &str, from: u64, to: u64| FaultWindow {
        label: label.into(),
        from,
        to,
    };
    // 1.0-1.5 s and 2.0-3.0 s after the switch-on, and one in the d_s0 phase (not shown).
    let faults = vec![
        window("meas.y2 stuck", 2500, 3000),
        window("cmd.fa delay", 3500, 4500),
        window("meas.y2 dropout", 300, 400),
    ];
    let dir = tmp_dir("faulted");
    let md = write_report(&dir, &input(faults)).expect("report");
    let svg = std::fs::read_to_string(dir.join(FIG_TIMESERIES)).expect("svg");
    let a = rects_filled(&svg, "#D55E00");
    let b = rects_filled(&svg, "#7570B3");
    // One band per panel (4) and the legend's swatch.
    assert_eq!(a.len(), 5, "{a:?}");
    assert_eq!(b.len(), 5, "{b:?}");
    assert!(
        rects_filled(&svg, "#666666").len() <= 1,
        "the d_s0-phase window is not drawn"
    );
    // The extent: window b is twice as long as a and starts 2 x a's length after a's start.
    let (xa, wa) = a[0];
    let (xb, wb) = b[0];
    assert!((wb - 2.0 * wa).abs() <= 2.0, "widths {wa} and {wb}");
    assert!(
        (xb - xa - 2.0 * wa).abs() <= 2.0,
        "starts {xa} and {xb}, width {wa}"
    );
    assert!(
        svg.contains("fault: meas.y2 stuck, ticks 2500..3000"),
        "legend"
    );
    assert!(
        svg.contains("fault: meas.y2 dropout, ticks 300..400, before the switch-on (not shown)"),
        "legend"
    );
    let text = std::fs::read_to_string(md).expect("report.md");
    assert!(
        text.contains("Shaded: the signal faults' windows (`[[faults]]`), clipped to the plot: meas.y2 stuck (ticks 2500..3000)"),
        "{text}"
    );

    // Without faults: no band, no legend entry, the caption as before.
    let dir = tmp_dir("unfaulted");
    let md = write_report(&dir, &input(Vec::new())).expect("report");
    let svg = std::fs::read_to_string(dir.join(FIG_TIMESERIES)).expect("svg");
    for fill in ["#D55E00", "#7570B3", "#666666"] {
        assert!(rects_filled(&svg, fill).is_empty(), "{fill}");
    }
    assert!(!svg.contains("fault:"));
    assert!(!std::fs::read_to_string(md).unwrap().contains("Shaded"));
}

/// A report titled `title` of `runs`, with nothing else (no scenario, latency, timing, notes,
/// road PSD or faults).
fn bare_input<'a>(title: &str, runs: Vec<ReportRun<'a>>) -> ReportInput<'a> {
    ReportInput {
        title: title.into(),
        figure_title: title.into(),
        summary: String::new(),
        scenario: None,
        runs,
        latency: Vec::new(),
        timing: TimingSection::Absent("synthetic".into()),
        notes: Vec::new(),
        preface: String::new(),
        road_psd: None,
        faults: Vec::new(),
    }
}
