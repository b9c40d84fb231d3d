//! The exact estimator (`estimator.kind = "exact"`, docs/model.md sections 5.1-5.3) on Table 7.2's
//! case: no bias where the thesis's filter has one, the maximum-likelihood fit's accuracy, its sd
//! rule firing, and the hand-over of a fixed d_s0 to the active phase. Measured facts with their
//! margins, on fixed seeds (no timing).

use qc_scenario::{run_in_process, Scenario};
use qc_stages::ml::{ds0_bound, FitModel};
use qc_stages::types::{Ds0Stop, TickRecord};

const T72: &str = "duration = 0.2\n[road]\nform = \"thesis\"\nclass = \"B\"\n\
                   [estimator]\nds0_phase = true\nmax_time = 5.0\n[controller]\nkind = \"passive\"\n";

fn scenario(text: &str, sets: &[String]) -> Scenario {
    Scenario::from_toml_with_sets(text, sets, "test").unwrap()
}

fn sets(seed: u64, extra: &[&str]) -> Vec<String> {
    let mut s = vec![format!("seed={seed}")];
    s.extend(extra.iter().map(|x| x.to_string()));
    s
}

/// The relative error (%) of the estimate at the window's last tick.
fn end_error(scn: &Scenario, recs: &[TickRecord]) -> f64 {
    let truth = scn.plant.ds0();
    let end = &recs[scn.phase_max_ticks() as usize - 1].est;
    (end.ds0 - truth) / truth.abs() * 100.0
}

/// Seeds 1-10, the unloaded car, the rule off: the thesis's tau filter is biased by +0.9 %
/// (docs/model.md section 5.4), the exact filter is not, and on every seed the thesis's error
/// exceeds the exact filter's by about that bias (the same measurements).
#[test]
fn the_exact_filter_has_no_bias_where_the_thesis_filter_has_one() {
    let (mut exact, mut thesis) = (Vec::new(), Vec::new());
    for seed in 1..=10 {
        let run = |extra: &[&str]| {
            let scn = scenario(T72, &sets(seed, extra));
            end_error(&scn, &run_in_process(&scn).unwrap())
        };
        exact.push(run(&[
            "estimator.kind=\"exact\"",
            "estimator.stop=\"none\"",
        ]));
        thesis.push(run(&[
            "estimator.kind=\"thesis\"",
            "estimator.noise_form=\"tau\"",
            "estimator.stop=\"none\"",
        ]));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let diff: Vec<f64> = thesis.iter().zip(&exact).map(|(t, e)| t - e).collect();
    // Over 10 seeds the mean of an unbiased error of sd 0.6 % has an sd of 0.19 %.
    assert!(
        mean(&exact).abs() < 0.4,
        "exact: mean error {:.3} %",
        mean(&exact)
    );
    assert!(
        mean(&thesis) > 0.6,
        "thesis tau: mean error {:.3} %",
        mean(&thesis)
    );
    assert!(
        diff.iter().all(|d| (0.4..1.5).contains(d)),
        "thesis - exact per seed: {diff:?}"
    );
}

/// The exact filter reaches the information bound: on a 2 s window its estimate is the
/// maximum-likelihood fit's to a small fraction of the fit's sd, and its sqrt(P55) is the fit's
/// sd within 20 %.
#[test]
fn the_exact_filter_tracks_the_maximum_likelihood_fit() {
    for seed in [1, 2, 3] {
        let scn = scenario(
            T72,
            &sets(
                seed,
                &[
                    "estimator.kind=\"exact\"",
                    "estimator.stop=\"none\"",
                    "estimator.max_time=2.0",
                ],
            ),
        );
        let recs = run_in_process(&scn).unwrap();
        let meas: Vec<_> = recs[..2000].iter().map(|r| r.meas).collect();
        let fit = FitModel::of(&scn.estimator_config(), 1);
        let f = ds0_bound(&meas, &fit, [-0.33, -0.07], &[1000, 2000]).unwrap();
        let est = &recs[1999].est;
        assert!(
            (est.ds0 - f.ds0).abs() < 0.3 * f.sd,
            "seed {seed}: filter {} vs fit {} (sd {})",
            est.ds0,
            f.ds0,
            f.sd
        );
        let ratio = est.p55.sqrt() / f.sd;
        assert!(
            (0.8..1.2).contains(&ratio),
            "seed {seed}: sqrt(P55) / sd = {ratio}"
        );
        // The sd after 2000 ticks is the window's; after 1000 it is larger (less road seen).
        assert_eq!(f.sd_at[1], Some(f.sd));
        assert!(f.sd_at[0].unwrap() > 1.2 * f.sd, "{:?}", f.sd_at);
    }
}

/// With its own rule (sd < 1 % of |x5| for 50 ticks) the exact filter stops before 5 s, hands
/// the estimate over as a fixed d_s0 and goes on estimating the states.
#[test]
fn the_sd_rule_fires_and_the_active_phase_keeps_the_estimate() {
    for seed in [1, 2, 3, 4] {
        let scn = scenario(T72, &sets(seed, &["estimator.kind=\"exact\""]));
        let recs = run_in_process(&scn).unwrap();
        let last = recs
            .iter()
            .position(|r| r.est.stop != Ds0Stop::Running as u32)
            .unwrap();
        let end = recs[last].est;
        assert_eq!(end.stop, Ds0Stop::Rule as u32, "seed {seed}");
        assert!(last < 4000, "seed {seed}: the rule fired at tick {last}");
        assert!(end.p55.sqrt() < 0.01 * end.ds0.abs());
        assert!(recs[last - 50].est.p55.sqrt() >= 0.01 * recs[last - 50].est.ds0.abs());
        assert_eq!(end.window_std, -1.0);
        let active = &recs[last + 1..];
        assert_eq!(active.len(), 200);
        for r in active {
            assert_eq!((r.est.active, r.est.stop), (1, Ds0Stop::Rule as u32));
            assert_eq!((r.est.ds0, r.est.p55), (end.ds0, 0.0));
        }
        // The states go on being estimated: the body velocity follows the plant's.
        let rms = |f: &dyn Fn(&TickRecord) -> f64| {
            (active.iter().map(|r| f(r).powi(2)).sum::<f64>() / active.len() as f64).sqrt()
        };
        let err = rms(&|r| r.est.x4 - r.plant.x4);
        assert!(
            err < 0.2 * rms(&|r| r.plant.x4),
            "seed {seed}: x4 error {err}"
        );
    }
}

/// The reset start and the start without a phase run, and hold the d_s0 they should.
#[test]
fn the_reset_start_and_the_start_without_a_phase() {
    let scn = scenario(
        T72,
        &sets(
            5,
            &["estimator.kind=\"exact\"", "estimator.start=\"reset\""],
        ),
    );
    let recs = run_in_process(&scn).unwrap();
    let last = recs.iter().position(|r| r.est.active == 1).unwrap() - 1;
    let first = &recs[last + 1];
    // A fresh prior: its first step is an update from x = 0.
    assert!(first.est.x1.is_finite() && first.est.ds0 == recs[last].est.ds0);
    let scn = scenario(
        "duration = 1.0\n[estimator]\nkind = \"exact\"\nassumed_load = \"half\"\n[controller]\nkind = \"osmc\"\n",
        &[],
    );
    let recs = run_in_process(&scn).unwrap();
    assert_eq!(recs.len(), 1000);
    assert!(recs
        .iter()
        .all(|r| r.est.ds0 == -0.175 && r.est.active == 1));
    assert!(recs.iter().all(|r| r.est.stop == Ds0Stop::Fixed as u32));
}
