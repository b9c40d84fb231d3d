use super::*;

/// The values a consumer sees of the ramp v_k = k + 1 on `cmd.fa` under `kind` over ticks
/// 3..6, and the ticks of the events.
fn seen(kind: FaultKind) -> (Vec<f64>, Vec<Tick>) {
    let plan = FaultPlan {
        faults: vec![SignalFault {
            channel: Channel::CmdFa,
            from: 3,
            to: 6,
            kind,
        }],
        seed: 7,
    };
    let mut inj = Injector::new(&plan);
    let mut ticks = Vec::new();
    let out = (0..8)
        .map(|k| {
            inj.apply(k, Channel::CmdFa, (k + 1) as f64, &mut |e| {
                assert_eq!((e.channel, e.before), (Channel::CmdFa, (k + 1) as f64));
                ticks.push(e.tick)
            })
        })
        .collect();
    (out, ticks)
}

#[test]
fn each_kind_changes_exactly_the_window_as_documented() {
    let window = vec![3, 4, 5];
    let cases: [(FaultKind, [f64; 8]); 7] = [
        (FaultKind::Stuck, [1., 2., 3., 3., 3., 3., 7., 8.]),
        (FaultKind::Dropout, [1., 2., 3., 3., 3., 3., 7., 8.]),
        (FaultKind::Bias(0.5), [1., 2., 3., 4.5, 5.5, 6.5, 7., 8.]),
        (FaultKind::Drift(1000.0), [1., 2., 3., 4., 6., 8., 7., 8.]),
        (FaultKind::Scale(0.5), [1., 2., 3., 2., 2.5, 3., 7., 8.]),
        (FaultKind::Delay(2), [1., 2., 3., 2., 3., 4., 7., 8.]),
        (FaultKind::Spike(-9.0), [1., 2., 3., -9., -9., -9., 7., 8.]),
    ];
    for (kind, want) in cases {
        let (out, ticks) = seen(kind);
        assert_eq!(out, want, "{}", kind.name());
        assert_eq!(ticks, window, "{}", kind.name());
    }
}

#[test]
fn noise_is_seeded_by_the_plan_and_stays_in_the_window() {
    let (a, _) = seen(FaultKind::Noise(0.1));
    let (b, _) = seen(FaultKind::Noise(0.1));
    assert_eq!(a, b);
    for k in [0usize, 1, 2, 6, 7] {
        assert_eq!(a[k], (k + 1) as f64);
    }
    for (k, v) in a.iter().enumerate().take(6).skip(3) {
        assert_ne!(*v, (k + 1) as f64);
        assert!((v - (k + 1) as f64).abs() < 1.0, "{v}");
    }
}

/// A delay longer than the samples so far gives the first sample.
#[test]
fn a_delay_from_tick_zero_holds_the_first_sample() {
    let plan = FaultPlan {
        faults: vec![SignalFault {
            channel: Channel::MeasY2,
            from: 0,
            to: 10,
            kind: FaultKind::Delay(3),
        }],
        seed: 1,
    };
    let mut inj = Injector::new(&plan);
    let out: Vec<f64> = (0..6)
        .map(|k| inj.apply_quiet(k, Channel::MeasY2, (k * 10) as f64))
        .collect();
    assert_eq!(out, [0., 0., 0., 0., 10., 20.]);
    // Another channel passes unchanged.
    assert_eq!(inj.apply_quiet(6, Channel::MeasY1, 1.25), 1.25);
}

/// Two faults on one channel act one after the other; a stuck value is the one delivered
/// before its window, whatever an earlier fault made of it.
#[test]
fn faults_in_sequence_on_one_channel() {
    let plan = FaultPlan {
        faults: vec![
            SignalFault {
                channel: Channel::EstX4,
                from: 1,
                to: 3,
                kind: FaultKind::Bias(100.0),
            },
            SignalFault {
                channel: Channel::EstX4,
                from: 3,
                to: 5,
                kind: FaultKind::Stuck,
            },
        ],
        seed: 1,
    };
    let mut inj = Injector::new(&plan);
    let mut faults = Vec::new();
    let out: Vec<f64> = (0..6)
        .map(|k| inj.apply(k, Channel::EstX4, k as f64, &mut |e| faults.push(e.fault)))
        .collect();
    assert_eq!(out, [0., 101., 102., 102., 102., 5.]);
    assert_eq!(faults, [0, 0, 1, 1]);
}

fn records(x2: impl Fn(u64) -> f64, n: u64) -> Vec<crate::TickRecord> {
    (0..n)
        .map(|k| {
            let mut r = crate::TickRecord {
                k,
                ..Default::default()
            };
            r.plant.x2 = x2(k);
            r
        })
        .collect()
}

fn plan_100_200() -> FaultPlan {
    FaultPlan {
        faults: vec![SignalFault {
            channel: Channel::MeasY2,
            from: 100,
            to: 200,
            kind: FaultKind::Stuck,
        }],
        seed: 1,
    }
}

/// The peak deflection is the window's; the recovery is the time from the window's end until
/// the deflection stays within 1 mm of the paired run's, and a run that does not come back by
/// its end is not recovered.
#[test]
fn robustness_measures_the_window_and_the_recovery() {
    let clean = records(|_| 0.001, 1000);
    // 20 mm off in the window, 5 mm off until tick 300, then back.
    let faulted = records(
        |k| match k {
            100..=199 => 0.021,
            200..=299 => 0.006,
            _ => 0.001,
        },
        1000,
    );
    let r = robustness(&faulted, &clean, &plan_100_200()).unwrap();
    assert!((r.fault_window_s - 0.1).abs() < 1e-12);
    assert!((r.fault_susp_defl_max_mm - 21.0).abs() < 1e-9);
    assert!((r.nofault_susp_defl_max_mm - 1.0).abs() < 1e-9);
    assert!((r.fault_recovery_s - 0.1).abs() < 1e-12);
    assert_eq!(r.fault_recovered, 1.0);
    let never = records(|k| if k >= 100 { 0.01 } else { 0.001 }, 1000);
    let r = robustness(&never, &clean, &plan_100_200()).unwrap();
    assert_eq!(r.fault_recovered, 0.0);
    assert!((r.fault_recovery_s - 0.8).abs() < 1e-12);
    // A run that ends inside the window has no robustness metrics.
    assert!(robustness(&faulted[..150], &clean, &plan_100_200()).is_none());
}
