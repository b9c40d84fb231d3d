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
    assert!(!ok(&exit, Err("cannot write".into())));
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
