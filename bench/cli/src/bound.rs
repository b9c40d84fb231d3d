//! `bench bound LOG... [--json]`: each log's d_s0 estimate against the maximum-likelihood fit of
//! its window and the information bound (the work is `qc_analysis::bound`'s).

use crate::error::CliError;
use clap::Args;
use qc_analysis::bound::{
    bound_logs, honest_mean_range, BoundError, LogBound, ScoreOver, HONEST_RANGE_MIN_N,
};
use qc_analysis::fmt::{fmt_sig, md_table};
use serde_json::json;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct BoundArgs {
    /// Run logs with a d_s0 phase (one per seed, of one case, for the figures over the seeds).
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl From<BoundError> for CliError {
    fn from(e: BoundError) -> Self {
        match e {
            BoundError::Unreadable(a) => a.into(),
            e if e.is_input() => CliError::input(e.to_string()),
            e => CliError::run(e.to_string()),
        }
    }
}

fn signed(x: f64) -> String {
    if x.is_finite() && x >= 0.0 {
        format!("+{}", fmt_sig(x, 3))
    } else {
        fmt_sig(x, 3)
    }
}

fn row(b: &LogBound) -> Vec<String> {
    let s = b.scored();
    vec![
        b.log.clone(),
        b.scenario.clone(),
        b.seed.to_string(),
        b.estimator.clone(),
        format!("{:.3}", b.window_ticks as f64 / 1000.0),
        format!("{:.2}", b.true_ds0 * 1e3),
        format!("{:.2}", b.estimate * 1e3),
        signed(s.err_pct),
        b.stop.clone(),
        format!("{:.2}", b.ml_ds0 * 1e3),
        signed(s.ml_err_pct),
        fmt_sig(s.sd_pct, 3),
        signed(s.err_pct / s.sd_pct),
        s.z55.map_or("-".into(), |z| fmt_sig(z, 3)),
    ]
}

/// The figures over the logs, one per line.
fn over_lines(o: &ScoreOver) -> Vec<String> {
    let n = o.windows - o.rejected;
    let e = &o.err;
    let bias = if e.n > 1 {
        format!(
            "{} % [95 % CI {}, {}], sd {} %",
            signed(e.mean),
            signed(e.ci95_lo),
            signed(e.ci95_hi),
            fmt_sig(e.sd, 2)
        )
    } else {
        format!("{} % (one estimate: no interval)", signed(e.mean))
    };
    let mut lines = vec![
        format!("bias (mean error)   {bias}"),
        format!(
            "mean |error|        {} %, the ML fit's {} % over the same windows ({}x)",
            fmt_sig(o.mean_abs, 3),
            fmt_sig(o.ml_mean_abs, 3),
            fmt_sig(o.mean_abs / o.ml_mean_abs, 3)
        ),
        format!("within 1 %          {} of {n}", o.within_1),
    ];
    match &o.z55 {
        Some(z) => {
            let range = match honest_mean_range(z.n) {
                Some((lo, hi)) => format!(
                    "within [{}, {}] for {} windows",
                    fmt_sig(lo, 3),
                    fmt_sig(hi, 3),
                    z.n
                ),
                None => format!("no 95 % range below {HONEST_RANGE_MIN_N} windows"),
            };
            lines.push(format!(
                "err²/P55            mean {}, median {} over {} estimates: an honest P55 gives a mean of 1, {range} (the mean is the test: E[err²/P55] = 1 needs only that P55 is the error's variance; the median's 0.455 assumes a normal error and scatters more)",
                fmt_sig(z.mean, 3),
                fmt_sig(z.median, 3),
                z.n,
            ));
        }
        None => lines.push("err²/P55            - (the estimator logs no P55)".into()),
    }
    lines.push(format!(
        "efficiency          {} (the bound's variance {} %² over the mean squared error {} %²; 1 is an unbiased estimator at the bound)",
        fmt_sig(o.efficiency, 3),
        fmt_sig(o.bound_var, 3),
        fmt_sig(o.mse, 3)
    ));
    if o.rejected > 0 {
        lines.push(format!(
            "rejected            {} of {} estimates (replaced by the fallback; left out above)",
            o.rejected, o.windows
        ));
    }
    lines
}

pub fn execute(a: &BoundArgs) -> Result<(), CliError> {
    let bounds = bound_logs(&a.logs)?;
    let scored: Vec<_> = bounds.iter().map(LogBound::scored).collect();
    let over = ScoreOver::of(&scored);
    if a.json {
        let logs: Vec<_> = bounds
            .iter()
            .zip(&scored)
            .map(|(b, s)| json!({"log": b, "scored": s}))
            .collect();
        let range = over
            .and_then(|o| o.z55)
            .and_then(|z| honest_mean_range(z.n));
        println!(
            "{}",
            json!({"logs": logs, "over": over, "honest_mean_z55_range": range})
        );
        return Ok(());
    }
    println!(
        "d_s0 at the end of each log's d_s0 phase against the maximum-likelihood fit of the same window and its information bound (docs/model.md section 5.2); errors in % of |true d_s0|, err/sd against the bound's sd:\n"
    );
    let rows: Vec<Vec<String>> = bounds.iter().map(row).collect();
    print!(
        "{}",
        md_table(
            &[
                "log",
                "scenario",
                "seed",
                "estimator",
                "window s",
                "true d_s0 mm",
                "estimate mm",
                "error %",
                "stop",
                "ML fit mm",
                "ML error %",
                "bound sd %",
                "err/sd",
                "err²/P55"
            ],
            &rows
        )
    );
    match over {
        Some(o) => {
            println!(
                "\nOver the {} logs (seeds; the accepted estimates):",
                o.windows
            );
            for l in over_lines(&o) {
                println!("  {l}");
            }
        }
        None => println!("\nNo accepted estimate: nothing over the logs."),
    }
    Ok(())
}
