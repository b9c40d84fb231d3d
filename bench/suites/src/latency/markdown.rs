//! The Markdown report (`reports/latency.md`), its histogram, and the README's latency block.

use super::LatencyError;
use super::*;
use qc_analysis::fmt::{md_table, md_table_head, Align};

/// The Markdown table (for reports/latency.md and the README).
pub fn markdown_table(run: &LatencyRun) -> String {
    let stats = ring_stats(run);
    let mut s = String::new();
    let mut cols = vec![("quantity (µs)", Align::Left), ("ring", Align::Left)];
    for q in ["p50", "p90", "p99", "p99.9", "max"] {
        cols.push((q, Align::Right));
    }
    s.push_str(&md_table_head(&cols));
    for row in pct_rows(&stats) {
        let italic = row.what.starts_with("ratio");
        let cell = |c: &str| {
            if italic {
                format!("*{c}*")
            } else {
                c.to_string()
            }
        };
        let _ = write!(s, "| {} | {} |", row.quantity, cell(&row.what));
        for c in &row.cells {
            let _ = write!(s, " {} |", cell(c));
        }
        s.push('\n');
    }
    s.push('\n');
    let mut cols = vec![("", Align::Left)];
    cols.extend(stats.iter().map(|(r, _)| (r.label(), Align::Right)));
    s.push_str(&md_table_head(&cols));
    for (name, cells) in total_rows(&stats, "not paced") {
        let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
    }
    s
}

/// A bridged `--vs` stage: the round-trip table (bare Zenoh, bridged, local, empty, ratios)
/// and the segments of the bridged round trip; empty without one.
pub fn markdown_remote(run: &LatencyRun) -> String {
    let rows = round_trip_rows(run);
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::new();
    let head = |s: &mut String, title: &str| {
        let _ = writeln!(
            s,
            "| {title} | p50 | p90 | p99 | p99.9 | max |\n|---|--:|--:|--:|--:|--:|"
        );
    };
    let row = |s: &mut String, label: &str, cells: &[String]| {
        let italic = label.starts_with("ratio");
        let c = |x: &str| {
            if italic {
                format!("*{x}*")
            } else {
                x.to_string()
            }
        };
        let _ = write!(s, "| {} |", c(label));
        for x in cells {
            let _ = write!(s, " {} |", c(x));
        }
        s.push('\n');
    };
    head(&mut s, "remote stage round trip (µs)");
    for (l, cells) in &rows {
        row(&mut s, l, cells);
    }
    let seg = segment_rows(run);
    if !seg.is_empty() {
        s.push('\n');
        head(&mut s, "where the bridged round trip goes (µs)");
        for (l, cells) in &seg {
            row(&mut s, l, cells);
        }
    }
    s
}

/// The Markdown layers table (platform / baseline / bench) and the per-cause counts.
pub fn markdown_layers(opts: &LatencyOptions, run: &LatencyRun) -> String {
    let mut s = String::new();
    let mut cols = vec![("layer (µs)", Align::Left), ("quantity", Align::Left)];
    for q in ["p50", "p90", "p99", "p99.9", "max", "misses"] {
        cols.push((q, Align::Right));
    }
    s.push_str(&md_table_head(&cols));
    for row in layer_rows(run) {
        let italic = row.layer.starts_with("ratio");
        let cell = |c: &str| {
            if italic && !c.is_empty() {
                format!("*{c}*")
            } else {
                c.to_string()
            }
        };
        let _ = write!(s, "| {} | {} |", cell(&row.layer), row.quantity);
        for c in &row.cells {
            let _ = write!(s, " {} |", cell(c));
        }
        let _ = writeln!(s, " {} |", row.misses);
    }
    let over = format!("ticks over {} µs, per cause", opts.threshold_us);
    s.push('\n');
    s.push_str(&md_table(
        &["ring", "missed deadlines, per cause", &over],
        &[],
    ));
    for (label, m, o) in cause_rows(opts, run) {
        let _ = writeln!(s, "| {label} | {m} | {o} |");
    }
    s
}

/// Writes `path` (Markdown) and the histogram beside it (`<stem>_loop.svg`); returns the
/// figure's path.
pub fn write_report(
    path: &Path,
    command: &str,
    opts: &LatencyOptions,
    run: &LatencyRun,
) -> Result<Option<PathBuf>, LatencyError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("latency");
    let fig_name = format!("{stem}_loop.svg");
    let series: Vec<(String, Vec<f64>)> = run
        .results
        .iter()
        .map(|r| {
            (
                r.ring.label().to_string(),
                qc_report::loop_latency_us(&r.timing),
            )
        })
        .collect();
    let data: Vec<LatencyData> = series
        .iter()
        .map(|(l, v)| LatencyData {
            label: l.clone(),
            loop_latency_us: v,
        })
        .collect();
    #[cfg(feature = "figures")]
    let fig = qc_report::figures::report::write_latency_figure(dir, &fig_name, &data)?;
    #[cfg(not(feature = "figures"))]
    let fig: Option<PathBuf> = {
        let _ = (&data, &fig_name, dir);
        None
    };
    let mut md = String::new();
    md.push_str("# Loop latency and jitter: the bench against the bare-transport baseline\n\n");
    let _ = writeln!(md, "Generated by `{command}`.\n");
    let _ = writeln!(md, "- machine: {}", qc_session::platform::machine());
    let _ = writeln!(
        md,
        "- the baseline is the same ring of five processes and channels with empty stages \
         (`--empty`: no math, default message bodies): iceoryx2's transport and the wake-ups alone"
    );
    let _ = writeln!(
        md,
        "- rings run in alternating rounds (ABBA), pooled per ring; settings: `{}`\n",
        settings_json(opts)
    );
    if !opts.load.is_empty() {
        let _ = writeln!(
            md,
            "- load: {} ({})\n",
            qc_session::load::intensity_text(&run.load),
            qc_session::load::placement(&opts.cpus)
        );
    }
    md.push_str(&markdown_table(run));
    md.push('\n');
    let remote = markdown_remote(run);
    if !remote.is_empty() {
        md.push_str(&remote);
        md.push('\n');
    }
    md.push_str(&layers_intro(opts));
    md.push_str(&markdown_layers(opts, run));
    md.push('\n');
    let tl_name = format!("{stem}_misses.svg");
    let atts: Vec<(Ring, Attribution)> = run
        .results
        .iter()
        .map(|r| (r.ring, run.attribution(opts, r)))
        .collect();
    let panels: Vec<(String, &[TickTiming], &Attribution)> = run
        .results
        .iter()
        .zip(&atts)
        .map(|(r, (_, a))| (r.ring.label().to_string(), r.timing.as_slice(), a))
        .collect();
    #[cfg(feature = "figures")]
    {
        qc_report::figures::timeline::write_timeline(&dir.join(&tl_name), &panels)?;
        let _ = writeln!(
            md,
            "![misses by cause]({tl_name})\n\n*Every missed deadline (filled) and every tick over {} µs \
             (hollow) at its time in the ring's pooled ticks, by cause; one panel per ring.*\n",
            opts.threshold_us
        );
    }
    #[cfg(not(feature = "figures"))]
    {
        let _ = (&panels, &tl_name);
        let _ = writeln!(md, "{}\n", qc_report::FIGURES_NOT_BUILT);
    }
    let checks = checks(opts, run);
    if !checks.is_empty() {
        md.push_str("Targets:\n\n");
        for (text, met) in checks {
            let _ = writeln!(md, "- {}: {text}", if met { "met" } else { "**not met**" });
        }
        md.push('\n');
    }
    if fig.is_some() {
        let _ = writeln!(
            md,
            "![loop latency]({fig_name})\n\n*Loop latency per tick (plant publishes sample k -> \
             command k reaches the plant), one panel per ring: histogram with log-scaled counts, \
             p50, p99 and p99.9 marked.*\n"
        );
    }
    std::fs::write(path, md).map_err(|source| LatencyError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(fig)
}

pub(super) fn layers_intro(opts: &LatencyOptions) -> String {
    format!(
        "Layers, measured in the same rounds: the platform is a timer thread (absolute 1 ms \
         sleeps, cyclictest-like) on {} at {} through every round; each ring's quantity is its \
         whole tick, deadline -> command at the plant. A miss is attributed to a platform stall \
         when the timer thread woke more than {} µs late in the tick's window, else to the \
         segment (release jitter, a hop, a stage's compute) furthest above its median.\n\n",
        opts.cpus
            .first()
            .map_or("an unpinned CPU".to_string(), |c| format!("cpu{c}")),
        if opts.fifo {
            "SCHED_FIFO 40 (the stages' priority)"
        } else {
            "normal priority (as the ring)"
        },
        opts.stall_us
    )
}

/// The README's latency block (between `<!-- latency:begin -->` and `<!-- latency:end -->`).
pub fn readme_block(command: &str, opts: &LatencyOptions, run: &LatencyRun) -> String {
    format!(
        "<!-- latency:begin -->\n<!-- generated by `bench latency` with `--readme`; do not edit by hand -->\n`{command}` on {}:\n\n{}\n{}<!-- latency:end -->",
        qc_session::platform::machine(),
        markdown_table(run),
        markdown_layers(opts, run)
    )
}
