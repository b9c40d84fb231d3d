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
