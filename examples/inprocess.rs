//! The library without the CLI: load a scenario file, build its four stages (plant, sensor,
//! estimator, controller) and run them tick by tick in this process, then score the run and
//! print its metrics. The same numbers as `bench run SCENARIO --in-process --json`
//! (`tests/it/example.rs` checks it).
//!
//! ```sh
//! cargo run --release --example inprocess -- scenarios/osmc_road_b.toml
//! ```

use qc_scenario::Scenario;
use qc_stages::score::RunMetrics;

/// Loads the scenario file at `path`, runs it in process and scores it.
pub fn run(path: &str) -> Result<RunMetrics, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
    let scn = Scenario::from_toml_str(&text, path).map_err(|e| e.to_string())?;
    // The four stages in one chain (`scn.chain()`: docs/architecture.md, "One tick"), stepped
    // tick by tick until the run ends (the active phase reaches `duration`, or the scenario's
    // tick bound), each tick's record handed to the closure. `Chain::tick` steps one tick
    // when a program wants the loop itself.
    let mut records = Vec::with_capacity(scn.max_ticks() as usize);
    // A run whose physics stops being a number (a stage's output not finite, a plant state
    // diverged) ends with that value named: the tick, the stage, the field.
    qc_scenario::run_with(&scn, |rec| records.push(*rec)).map_err(|d| d.to_string())?;
    // The metrics of docs/model.md section 8, from the 1 kHz records alone.
    scn.score(&records).map_err(|e| e.to_string())
}

/// The metrics as printed: one `name value` line each, under their JSON names.
pub fn report(m: &RunMetrics) -> String {
    let mut lines = vec![
        ("accel_iso_rms_psd", m.accel_iso_rms_psd.to_string()),
        ("accel_iso_rms_time", m.accel_iso_rms_time.to_string()),
        ("accel_rms", m.accel_rms.to_string()),
        ("comfort", m.comfort.clone()),
        ("susp_defl_rms_mm", m.susp_defl_rms_mm.to_string()),
        ("susp_defl_max_mm", m.susp_defl_max_mm.to_string()),
        ("tyre_defl_rms_mm", m.tyre_defl_rms_mm.to_string()),
        ("tyre_defl_max_mm", m.tyre_defl_max_mm.to_string()),
        ("force_rms_n", m.force_rms_n.to_string()),
        ("saturation_fraction", m.saturation_fraction.to_string()),
        ("ex_abs_max", m.ex_abs_max.to_string()),
        ("ticks", m.ticks.to_string()),
        ("active_ticks", m.active_ticks.to_string()),
        ("active_start_tick", m.active_start_tick.to_string()),
        ("ds0_used", m.ds0_used.to_string()),
    ];
    // The d_s0 phase's results, when it ran.
    let phase = [
        ("ds0_estimate", m.ds0_estimate.map(|v| v.to_string())),
        ("ds0_error_pct", m.ds0_error_pct.map(|v| v.to_string())),
        ("ds0_stop_time_s", m.ds0_stop_time_s.map(|v| v.to_string())),
        ("ds0_stop", m.ds0_stop.clone()),
    ];
    lines.extend(phase.into_iter().filter_map(|(k, v)| Some((k, v?))));
    lines.iter().map(|(k, v)| format!("{k} {v}\n")).collect()
}

#[allow(dead_code)] // tests/it/example.rs includes this file for `run` and `report`
fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: inprocess SCENARIO.toml");
        std::process::exit(2);
    };
    match run(&path) {
        Ok(m) => print!("{}", report(&m)),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
