//! `bench play`: a recorded log played into the live server at the speed of its log times (or
//! `--rate` times it), for Foxglove or Lichtblick, the way `ros2 bag play` feeds a viewer.

use crate::error::CliError;
use clap::Args;
#[cfg(feature = "live")]
use qc_rt as rt;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct PlayArgs {
    /// The run's log (MCAP).
    pub log: PathBuf,
    /// Playback speed: 1 plays at the log's own pace (one tick per millisecond), 10 ten
    /// times as fast, 0.5 at half speed.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Play the log again and again (log times keep increasing) until Ctrl-C.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Where to serve it (Foxglove WebSocket protocol; port 0 picks a free port, printed).
    #[arg(long, value_name = "ADDR", default_value = qc_log::handover::DEFAULT_LIVE_ADDR)]
    pub live: String,
    /// Start at once instead of waiting for a viewer to subscribe.
    #[arg(long)]
    pub no_wait: bool,
}

/// The slowest and the fastest playback (`--rate`): at 1e-3 a second of log takes 17 minutes;
/// a smaller rate made the due times overflow and wrap, and the log played at once.
pub const RATE_RANGE: (f64, f64) = (1e-3, 1e6);

/// `--rate` within [`RATE_RANGE`].
#[cfg_attr(not(feature = "live"), allow(dead_code))]
fn check_rate(rate: f64) -> Result<(), CliError> {
    let (lo, hi) = RATE_RANGE;
    if !(rate.is_finite() && (lo..=hi).contains(&rate)) {
        return Err(CliError::input(format!(
            "--rate {rate}: must be a number in [{lo}, {hi:e}]"
        )));
    }
    Ok(())
}

/// When a tick `dk` ticks after the pass's first is due, `rate` times the log's pace
/// (saturating: never wraps to the past).
#[cfg_attr(not(feature = "live"), allow(dead_code))]
fn due_ns(start: u64, dk: u64, tick_ns: u64, rate: f64) -> u64 {
    let after = dk as f64 * tick_ns as f64 / rate;
    start.saturating_add(if after >= u64::MAX as f64 {
        u64::MAX
    } else {
        after as u64
    })
}

/// Without the `live` feature the verb is refused (exit 2), naming it.
#[cfg(not(feature = "live"))]
pub fn execute(_: &PlayArgs) -> Result<(), CliError> {
    Err(CliError::not_built("bench play", "live"))
}

#[cfg(feature = "live")]
pub fn execute(a: &PlayArgs) -> Result<(), CliError> {
    check_rate(a.rate)?;
    let run = qc_analysis::log_analysis::read_log(&a.log, true)?;
    let term = rt::scoped_termination_flags().map_err(|e| CliError::run(e.to_string()))?;
    qc_session::check_live_addr(&a.live).map_err(|e| CliError::input(e.to_string()))?;
    let srv = qc_session::live::serve(&a.live, &run.meta, &[])
        .map_err(|e| CliError::run(e.to_string()))?;
    if !a.no_wait {
        eprintln!("bench: live: waiting for a viewer to subscribe (Ctrl-C to stop)");
        if !srv.wait_for_viewer(|| rt::termination_signal().is_some()) {
            let failed = qc_analysis::summary::RunSummary::failed("interrupted before playing");
            let st = srv.finish(&failed.to_value());
            for line in st.lines() {
                eprintln!("bench: {line}");
            }
            drop(term);
            eprintln!("bench: play: interrupted before playing");
            return Ok(());
        }
    }
    let tx = srv.sender();
    let n = run.records.len() as u64;
    let tick_ns = qc_log::TICK_NS;
    let bar = indicatif::ProgressBar::new(n);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} play {msg} [{bar:30}] {pos}/{len} ticks, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut pass = 0u64;
    let mut played = 0u64;
    let mut interrupted = false;
    'outer: loop {
        if pass > 0 && !tx.set_time_offset(pass * n * tick_ns) {
            break;
        }
        bar.set_message(format!(
            "{} at {}x{}",
            a.log.display(),
            a.rate,
            if a.looped {
                format!(", loop {}", pass + 1)
            } else {
                String::new()
            }
        ));
        bar.set_position(0);
        let start = rt::now_ns();
        for (i, rec) in run.records.iter().enumerate() {
            // Tick k is due (t_k - t_0) / rate after the start of the pass.
            let due = due_ns(start, rec.k - run.records[0].k, tick_ns, a.rate);
            while !rt::wait_until_ns(due, 0) {
                if rt::termination_signal().is_some() {
                    break;
                }
            }
            if rt::termination_signal().is_some() {
                interrupted = true;
                break 'outer;
            }
            if !tx.send_tick_wait(rec) {
                break 'outer;
            }
            if let Some(t) = run.timing.get(i) {
                tx.send_timing_wait(t);
            }
            played += 1;
            if i % 50 == 0 {
                bar.set_position(i as u64 + 1);
            }
        }
        bar.set_position(n);
        pass += 1;
        if !a.looped {
            break;
        }
    }
    bar.finish_and_clear();
    let summary = run.summary.clone().unwrap_or(serde_json::json!({}));
    let st = srv.finish(&summary);
    drop(term);
    eprintln!(
        "bench: play: {played} ticks of {} played{}",
        a.log.display(),
        if interrupted { " (interrupted)" } else { "" }
    );
    for line in st.lines() {
        eprintln!("bench: {line}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue #25: `--rate 1e-300` passed the check, the due times overflowed and wrapped, and
    /// the log played at once. Absurd rates are refused; due times never wrap.
    #[test]
    fn absurd_rates_are_refused_and_due_times_never_wrap() {
        for bad in [1e-300, 1e-4, 0.0, -1.0, f64::NAN, f64::INFINITY, 1e7] {
            let e = check_rate(bad).unwrap_err();
            assert_eq!(e.code, 2);
            assert!(e.msg.starts_with("--rate "), "{}", e.msg);
        }
        for ok in [1e-3, 0.5, 1.0, 10.0, 1e6] {
            check_rate(ok).unwrap();
        }
        let start = 1_000_000_000u64;
        assert_eq!(due_ns(start, 3, 1_000_000, 0.5), start + 6_000_000);
        assert_eq!(due_ns(start, 1 << 40, 1_000_000, 1e-300), u64::MAX);
        assert!(due_ns(start, 5, 1_000_000, 1e-3) >= start);
    }
}
