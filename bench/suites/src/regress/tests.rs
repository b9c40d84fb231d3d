use super::*;

use qc_scenario::StageName;

fn died(stage: StageName, status: &str, tick: u64) -> FaultOutcome {
    Ok(Some(MpError::StageDied {
        stage,
        status: status.into(),
        tick,
    }))
}

fn watchdog(stage: StageName, tick: u64, stopped: bool) -> FaultOutcome {
    Ok(Some(MpError::Watchdog {
        stage,
        tick,
        waited: Duration::from_millis(201),
        stopped,
    }))
}

#[test]
fn a_fault_case_passes_only_when_the_run_fails_as_the_fault_says() {
    let exit = FaultCfg {
        stage: StageName::Estimator,
        tick: 1000,
        kind: FaultKind::Exit,
    };
    let ok = |f: &FaultCfg, o: FaultOutcome| fault_verdict(f, &o).1;
    assert!(ok(
        &exit,
        died(StageName::Estimator, "exited with status 3", 1000)
    ));
    let (observed, _) = fault_verdict(
        &exit,
        &died(StageName::Estimator, "exited with status 3", 1000),
    );
    assert!(
        observed.contains("estimator") && observed.contains("1000"),
        "{observed}"
    );
    // Another stage, another tick, another status, a watchdog, a success: FAIL.
    assert!(!ok(
        &exit,
        died(StageName::Plant, "exited with status 3", 1000)
    ));
    assert!(!ok(
        &exit,
        died(StageName::Estimator, "exited with status 3", 999)
    ));
    assert!(!ok(
        &exit,
        died(StageName::Estimator, "exited with status 1", 1000)
    ));
    assert!(!ok(
        &exit,
        died(StageName::Estimator, "was killed by SIGKILL", 1000)
    ));
    assert!(!ok(&exit, watchdog(StageName::Estimator, 1000, false)));
    assert!(!ok(&exit, Ok(None)));
    let unwritable = FaultStartError::Write {
        path: "scenario.resolved.toml".into(),
        source: std::io::Error::from(std::io::ErrorKind::PermissionDenied),
    };
    let (observed, passed) = fault_verdict(&exit, &Err(unwritable));
    assert!(!passed);
    assert!(
        observed.starts_with("could not run: scenario.resolved.toml: cannot write: "),
        "{observed}"
    );
    assert_eq!(
        fault_verdict(&exit, &Ok(None)).0,
        "the run completed without error"
    );

    let stall = FaultCfg {
        stage: StageName::Controller,
        tick: 1500,
        kind: FaultKind::Stall,
    };
    assert!(ok(&stall, watchdog(StageName::Controller, 1500, false)));
    assert!(!ok(&stall, watchdog(StageName::Estimator, 1500, false)));
    assert!(!ok(&stall, watchdog(StageName::Controller, 1501, false)));
    // A SIGSTOPped process is not the injected stall.
    assert!(!ok(&stall, watchdog(StageName::Controller, 1500, true)));
    assert!(!ok(
        &stall,
        died(StageName::Controller, "exited with status 3", 1500)
    ));
    assert!(!ok(&stall, Ok(None)));
}

fn row(scenario: &str, metric: &str, verdict: &str) -> Row {
    Row {
        scenario: scenario.into(),
        metric: metric.into(),
        value: 1.5,
        observed: None,
        band: "<= 1".into(),
        verdict: verdict.into(),
        note: "a note".into(),
        seconds: 0.5,
    }
}

#[test]
fn the_step_summary_is_the_report_or_only_its_failed_checks_within_the_limit() {
    let report = Path::new("reports/regress.md");
    let mut rows: Vec<Row> = (0..200)
        .map(|i| row("ok_case", &format!("m{i}"), "ok"))
        .collect();
    rows.push(row("bad_case", "force_rms_n (mean)", "FAIL"));
    rows.push(row("drifting", "force_rms_n (baseline)", "DRIFT"));
    let whole = markdown(&rows, &[], "in-process");
    // It fits: the report itself.
    assert_eq!(
        step_summary(&rows, &[], "in-process", report, whole.len()),
        whole
    );
    // Too large: the verdict line and the failed rows only, within the limit.
    let limit = whole.len() / 2;
    let s = step_summary(&rows, &[], "in-process", report, limit);
    assert!(s.len() <= limit, "{} > {limit}", s.len());
    assert!(s.contains("202 checks, **2 FAILED**"), "{s}");
    assert!(
        s.contains("| bad_case | force_rms_n (mean) | 1.5000 | <= 1 | FAIL |"),
        "{s}"
    );
    assert!(s.contains("| drifting |"), "{s}");
    assert!(!s.contains("| ok_case |"), "{s}");
    assert!(s.contains("reports/regress.md"), "{s}");
    assert!(!s.contains("left out"), "{s}");
    // Too large even for the failed rows: as many as fit, and how many were left out.
    let many: Vec<Row> = (0..200)
        .map(|i| row("bad", &format!("m{i}"), "FAIL"))
        .collect();
    let s = step_summary(&many, &[], "in-process", report, 4000);
    assert!(s.len() <= 4000, "{}", s.len());
    let shown = s.lines().filter(|l| l.starts_with("| bad |")).count();
    assert!(shown > 5, "{s}");
    assert!(
        s.contains(&format!("{} more failed checks are left out", 200 - shown)),
        "{s}"
    );
}

#[test]
fn the_junit_rows_fail_with_value_band_and_note_and_error_without_a_value() {
    let mut no_value = row("broken", "accel_iso_rms_psd (mean)", "FAIL");
    no_value.value = f64::NAN;
    let mut run_error = row("broken", "run (seed 2)", "ERROR");
    run_error.value = f64::NAN;
    let mut fault = row("fault_case", "fault", "FAIL");
    fault.observed = Some("the run completed without error".into());
    let mut not_started = row("fault_case", "fault (seed 2)", "FAIL");
    not_started.observed = Some("could not run: cannot write".into());
    let rows = vec![
        row("good", "force_rms_n (mean)", "ok"),
        row("good", "baseline", "new"),
        row("bad", "force_rms_n (mean)", "FAIL"),
        row("bad", "force_rms_n (baseline)", "DRIFT"),
        no_value,
        run_error,
        fault,
        not_started,
    ];
    let o = Outcome {
        rows,
        results: Vec::new(),
    };
    let x = junit::document(&o);
    let count = |n: &str| x.matches(n).count();
    assert_eq!(count("<testcase "), 8, "{x}");
    assert_eq!(count("<failure "), 3, "{x}");
    assert_eq!(count("<error "), 3, "{x}");
    assert!(x.contains("<failure type=\"FAIL\" message=\"1.5000 outside the band &lt;= 1\">value: 1.5000\nband: &lt;= 1\nverdict: FAIL\nnote: a note</failure>"), "{x}");
    assert!(x.contains("<failure type=\"DRIFT\""), "{x}");
    assert!(x.contains("<error type=\"no finite value\""), "{x}");
    assert!(x.contains("<error type=\"run failed\""), "{x}");
    assert!(x.contains("<error type=\"could not run\""), "{x}");
    assert!(
        x.contains("message=\"observed: the run completed without error; expected: &lt;= 1\""),
        "{x}"
    );
    assert!(
        x.contains("name=\"good: force_rms_n (mean)\" time=\"0.500\""),
        "{x}"
    );
}

/// A synthetic fault case: `y2 stuck` over ticks 300..800 with a 60 mm `each` band, OSMC, seeds
/// 1..=3, the faulted deflection of seed `k` in `defl[k]`, the paired one 20 mm, the control
/// phase beginning at tick `switch_on[k]`.
fn fault_case(defl: [f64; 3], switch_on: [u64; 3]) -> CaseResult {
    let text = r#"
name = "synthetic_stuck"
description = "y2 stuck in the d_s0 phase"
duration = 3.0
[controller]
kind = "osmc"
[[faults]]
channel = "meas.y2"
kind = "stuck"
from_tick = 300
to_tick = 800
[[bands]]
metric = "fault_susp_defl_max_mm"
stat = "each"
max = 60.0
"#;
    let scenario = Scenario::from_toml_str(text, "synthetic.toml").expect("a valid scenario");
    let runs = (0..3)
        .map(|k| {
            let v = json!({
                "active_start_tick": switch_on[k],
                "fault_susp_defl_max_mm": defl[k], "nofault_susp_defl_max_mm": 20.0,
                "fault_saturation_fraction": 0.0, "nofault_saturation_fraction": 0.0,
                "fault_accel_w_rms": 0.5, "nofault_accel_w_rms": 0.4,
                "fault_est_err_x2_rms_mm": 1.0, "nofault_est_err_x2_rms_mm": 1.0,
                "after_accel_w_rms": 0.3, "nofault_after_accel_w_rms": 0.3,
                "fault_recovery_s": 0.25 * (k + 1) as f64, "fault_recovered": if k == 2 { 0.0 } else { 1.0 },
            });
            match v {
                Value::Object(o) => Ok(o),
                _ => unreachable!(),
            }
        })
        .collect();
    three_seed_case("synthetic.toml", "controller.kind=osmc", scenario, runs)
}

/// A case of `scenario` (from `file`, labelled `label`) on seeds 1..=3 whose runs gave `runs`.
fn three_seed_case(
    file: &str,
    label: &str,
    scenario: Scenario,
    runs: Vec<Result<Map<String, Value>, String>>,
) -> CaseResult {
    CaseResult {
        case: Case {
            file: PathBuf::from(file),
            name: scenario.name.clone(),
            label: label.into(),
            sets: Vec::new(),
            scenario,
            seeds: vec![1, 2, 3],
        },
        runs,
        faults: Vec::new(),
        seconds: vec![0.0; 3],
    }
}

#[test]
fn the_robustness_page_verdicts_follow_from_the_numbers() {
    use super::robustness::*;
    // Every seed under the band, the window (300..800) before every switch-on: it survives.
    let good = fault_case([30.0, 40.0, 50.0], [1300, 1400, 1500]);
    let page = robustness_page(
        std::slice::from_ref(&good),
        "bench regress x --robustness y",
    )
    .expect("a page");
    assert!(
        page.contains("| synthetic_stuck | meas.y2 stuck | in the d_s0 phase | survives: 1 band held, 3 seeds |"),
        "{page}"
    );
    assert!(
        page.contains("**OSMC** survives 1 of 1 fault cases with bands (all of them)."),
        "{page}"
    );
    assert!(
        page.contains("held on every seed (3 of 3; values 30.00 to 50.00)"),
        "{page}"
    );
    assert!(page.contains("in the d_s0 phase on every seed (3 of 3) (the control phase began at 1.300 s to 1.500 s)"), "{page}");
    // The paired differences per seed (faulted - no fault) and their mean: +10, +20, +30 -> 20.
    assert!(
        page.contains("1: 10.0, 2: 20.0, 3: 30.0 | 20.00 ± 10 ["),
        "{page}"
    );
    assert!(
        page.contains("higher with the fault (interval above 0)"),
        "{page}"
    );
    // Seed 3 did not recover; seeds 1 and 2 did, after 0.25 s and 0.5 s.
    assert!(page.contains("recovered on 2 of 3 seeds"), "{page}");
    assert!(
        page.contains("not recovered by the run's end on seed 3"),
        "{page}"
    );

    // The band fails on seed 2 only, and the window crosses seed 3's switch-on (tick 700).
    let bad = fault_case([30.0, 61.0, 50.0], [1300, 1400, 700]);
    let page = robustness_page(std::slice::from_ref(&bad), "cmd").expect("a page");
    assert!(
        page.contains("**fails**: `fault_susp_defl_max_mm` <= 60 (every seed) failed on seed 2"),
        "{page}"
    );
    assert!(
        page.contains("failed on 1 of 3 seeds: seed 2 (61.00)"),
        "{page}"
    );
    assert!(
        page.contains(
            "**OSMC** survives 0 of 1 fault cases with bands; it fails `synthetic_stuck`."
        ),
        "{page}"
    );
    assert!(
        page.contains("in the d_s0 phase on seed 1 and 2, across the switch-on on seed 3"),
        "{page}"
    );
    // The page and bench regress's own verdict agree: a FAIL row for seed 2, none for the others.
    let rows = evaluate(std::slice::from_ref(&bad), &Baseline::default());
    let failed: Vec<&str> = rows
        .iter()
        .filter(|r| r.failed())
        .map(|r| r.metric.as_str())
        .collect();
    assert_eq!(failed, ["fault_susp_defl_max_mm (seed 2)"]);

    // A value that is not a number fails its seed, never passes.
    let mut nan = fault_case([30.0, 40.0, 50.0], [1300, 1400, 1500]);
    if let Ok(m) = &mut nan.runs[0] {
        m.insert("fault_susp_defl_max_mm".into(), Value::Null);
    }
    let page = robustness_page(std::slice::from_ref(&nan), "cmd").expect("a page");
    assert!(
        page.contains("seed 1 (no finite `fault_susp_defl_max_mm`)"),
        "{page}"
    );
    assert!(page.contains("no finite value on seed 1"), "{page}");

    // No case with signal faults: no page.
    let mut plain = good.clone();
    plain.case.scenario.faults.clear();
    assert!(robustness_page(&[plain], "cmd").is_none());
}

/// A case `name` of seeds 1..=3 whose run of seed k gives `accel_w_rms` = `values[k]` (None:
/// the run failed), with the bands of `bands` (TOML).
fn seeded_case(name: &str, values: [Option<f64>; 3], bands: &str) -> CaseResult {
    let text = format!("name = \"{name}\"\nduration = 1.0\n{bands}");
    let scenario = Scenario::from_toml_str(&text, "seeded.toml").expect("a valid scenario");
    let runs = values
        .iter()
        .map(|v| match v {
            Some(x) => match json!({ "accel_w_rms": x }) {
                Value::Object(o) => Ok(o),
                _ => unreachable!(),
            },
            None => Err("the run failed".to_string()),
        })
        .collect();
    three_seed_case(&format!("{name}.toml"), "", scenario, runs)
}

#[test]
fn a_failed_seed_never_shifts_the_labels_or_the_pairs_of_the_others() {
    let each = "[[bands]]\nmetric = \"accel_w_rms\"\nmax = 10.0\nstat = \"each\"\n";
    let ratio_each = "[[bands]]\nmetric = \"accel_w_rms\"\nmax = 10.0\nstat = \"each\"\n\
                      relative_to = \"reference\"\n";
    let ratio_mean =
        "[[bands]]\nmetric = \"accel_w_rms\"\nmax = 10.0\nrelative_to = \"reference\"\n";
    // Seed 1 of the case failed; seed 2 of the reference failed.
    let own = [None, Some(4.0), Some(9.0)];
    let reference = seeded_case("reference", [Some(1.0), None, Some(3.0)], "");
    let results = [
        seeded_case("plain", own, each),
        seeded_case("paired", own, ratio_each),
        seeded_case("mean", own, ratio_mean),
        reference,
    ];
    let rows = evaluate(&results, &Baseline::default());
    let row = |scenario: &str, metric: &str| {
        rows.iter()
            .find(|r| r.scenario == scenario && r.metric == metric)
            .unwrap_or_else(|| panic!("no row {scenario} / {metric}: {rows:#?}"))
    };
    // Each seed's row carries its own seed: 4.0 is seed 2's value, 9.0 seed 3's.
    assert_eq!(row("plain", "accel_w_rms (seed 2)").value, 4.0);
    assert_eq!(row("plain", "accel_w_rms (seed 3)").value, 9.0);
    assert!(!rows.iter().any(|r| r.metric == "accel_w_rms (seed 1)"));
    // Ratios pair by seed: seed 3 is 9 / 3; seed 2 has no reference value and fails the band.
    assert_eq!(row("paired", "accel_w_rms (ratio, seed 3)").value, 3.0);
    let s2 = row("paired", "accel_w_rms (ratio, seed 2)");
    assert!(s2.value.is_nan() && s2.failed(), "{s2:?}");
    assert!(
        s2.note.contains("seed 2: `reference` gave no"),
        "{}",
        s2.note
    );
    // The mean ratio is over the seeds both gave (seed 3 only): 9 / 3, and says so.
    let m = row("mean", "accel_w_rms (mean ratio)");
    assert_eq!(m.value, 3.0);
    assert!(m.note.contains("paired over 1 of 3 seeds"), "{}", m.note);
}

/// Issue 35: a one-case run printed `-0x real time per core`.
#[test]
fn the_throughput_line_has_no_rate_it_cannot_measure() {
    for (runs, cpu, simulated) in [(0, 0.0, 0.0), (1, 0.0, 3.0), (0, -0.0, 0.0), (1, 1e-9, 0.0)] {
        let line = Throughput {
            runs,
            cpu,
            wall: 0.0,
            workers: 1,
            simulated,
        }
        .line();
        assert!(line.ends_with("too little to measure a rate"), "{line}");
        assert!(
            !line.contains("-0x") && !line.contains("NaN") && !line.contains("inf"),
            "{line}"
        );
    }
    let ok = Throughput {
        runs: 10,
        cpu: 2.0,
        wall: 1.0,
        workers: 2,
        simulated: 100.0,
    }
    .line();
    assert!(
        ok.ends_with("5.0 runs/s per core, 50x real time per core"),
        "{ok}"
    );
}
