//! `bench play`: a recorded log played into the live server at the speed of its log times (or
//! `--rate` times it), for Foxglove or Lichtblick, the way `ros2 bag play` feeds a viewer.

use crate::error::CliError;
use clap::Args;
use qc_runtime::rt;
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
    #[arg(long, value_name = "ADDR", default_value = crate::live::DEFAULT_ADDR)]
    pub live: String,
    /// Start at once instead of waiting for a viewer to subscribe.
    #[arg(long)]
    pub no_wait: bool,
}

pub fn execute(a: &PlayArgs) -> Result<(), CliError> {
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 1e6) {
        return Err(CliError::input(format!(
            "--rate {}: must be a number in (0, 1e6]",
            a.rate
        )));
    }
    let run = crate::logcmd::read_log(&a.log, true).map_err(CliError::input)?;
    let term = rt::scoped_termination_flags().map_err(CliError::run)?;
    let srv = super::run::start_live(&a.live, &run.meta, &[], false)?;
    if !a.no_wait {
        eprintln!("bench: live: waiting for a viewer to subscribe (Ctrl-C to stop)");
        if !srv.wait_for_viewer(|| rt::termination_signal().is_some()) {
            let st = srv.finish(&serde_json::json!({"error": "interrupted before playing"}));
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
    let tick_ns = crate::mcap_log::TICK_NS;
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
            let due = start + ((rec.k - run.records[0].k) as f64 * tick_ns as f64 / a.rate) as u64;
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
