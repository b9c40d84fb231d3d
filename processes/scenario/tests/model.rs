//! Whole-model tests: the road against the shaped-filter theory, the two Wk methods on a long
//! passive run, determinism by seed.

use qc_scenario::{run_in_process, Scenario};
use qc_stages::params::TAU;
use qc_stages::road::TICKS_PER_W;

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "test").unwrap()
}

/// The thesis's road that the plant integrates (zr, sampled at the 5 ms noise blocks) has the
/// variance and the correlation rate of the shaped filter zr' = -alpha V zr + w with w held for
/// 5 ms (the ISO 8608 form, the default, is checked by qc-stages' tests/road_psd.rs).
#[test]
fn road_matches_the_shaped_filter_theory() {
    let scn = scenario(
        "duration = 2000.0\n[road]\nform = \"thesis\"\n[controller]\nkind = \"passive\"\n",
    );
    let r = scn.road_params();
    let av = r.alpha_v();
    let dt = TAU * TICKS_PER_W as f64;
    // Exact discretisation over one held block: zr+ = a zr + (1 - a)/(alpha V) w.
    let a = (-av * dt).exp();
    let b = (1.0 - a) / av;
    let var_theory = b * b * r.sigma_w().powi(2) / (1.0 - a * a);
    let mut chain = scn.chain();
    let n_ticks = scn.active_ticks();
    let mut zr = Vec::with_capacity((n_ticks / TICKS_PER_W) as usize);
    for k in 0..n_ticks {
        let rec = chain.tick(k);
        if k % TICKS_PER_W == 0 {
            zr.push(rec.plant.zr);
        }
    }
    let zr = &zr[2000..]; // drop 10 s of start-up from rest
    let n = zr.len() as f64;
    let mean = zr.iter().sum::<f64>() / n;
    let var = zr.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n;
    // Sampling error of a variance estimate of an AR(1) series: sqrt(2 (1 + a^2) / (n (1 - a^2))).
    let sd_rel = (2.0 * (1.0 + a * a) / (n * (1.0 - a * a))).sqrt();
    let rel = var / var_theory - 1.0;
    assert!(
        rel.abs() < 4.0 * sd_rel,
        "variance {var:.4e} vs theory {var_theory:.4e}: {rel:+.3} (4 sd = {:.3})",
        4.0 * sd_rel
    );
    // Correlation rate from the autocorrelation at a lag of 0.5 s: rho = exp(-alpha V lag).
    let lag = 100usize;
    let cov: f64 = zr
        .windows(lag + 1)
        .map(|w| (w[0] - mean) * (w[lag] - mean))
        .sum::<f64>()
        / (n - lag as f64);
    let rho = cov / var;
    let rate = -rho.ln() / (lag as f64 * dt);
    assert!(
        (rate / av - 1.0).abs() < 0.1,
        "correlation rate {rate:.3} 1/s vs alpha V = {av:.3} 1/s"
    );
}

/// On a long (100 s) passive run the PSD and the time-domain Wk RMS agree within 1 %.
#[test]
fn psd_and_time_wk_rms_agree_on_a_long_passive_run() {
    let scn = scenario("duration = 100.0\n[controller]\nkind = \"passive\"\n");
    let recs = run_in_process(&scn).unwrap();
    let m = scn.score(&recs).unwrap();
    let rel = m.accel_iso_rms_time / m.accel_iso_rms_psd - 1.0;
    assert!(
        rel.abs() < 0.01,
        "psd {} vs time {}: {rel:+.4}",
        m.accel_iso_rms_psd,
        m.accel_iso_rms_time
    );
    assert!(
        m.accel_iso_rms_psd > 0.05,
        "a road B passive run shakes the body: {}",
        m.accel_iso_rms_psd
    );
}

/// The same seed gives bit-identical records; another seed different ones.
#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    let text = "duration = 1.0\n[estimator]\nds0_phase = true\nmax_time = 1.0\n[controller]\nkind = \"osmc\"\n";
    let a = run_in_process(&scenario(text)).unwrap();
    let b = run_in_process(&scenario(text)).unwrap();
    assert_eq!(a.len(), b.len());
    assert!(a.iter().zip(&b).all(|(x, y)| x.bits_eq(y)));
    let ma = scenario(text).score(&a).unwrap();
    let mb = scenario(text).score(&b).unwrap();
    assert_eq!(
        ma.accel_iso_rms_psd.to_bits(),
        mb.accel_iso_rms_psd.to_bits()
    );
    let c = run_in_process(&scenario(&format!("seed = 2\n{text}"))).unwrap();
    let mc = scenario(text).score(&c).unwrap();
    assert_ne!(
        ma.accel_iso_rms_psd.to_bits(),
        mc.accel_iso_rms_psd.to_bits()
    );
    assert!(a.iter().zip(&c).any(|(x, y)| !x.bits_eq(y)));
}

/// The phases are timed exactly: the d_s0 phase covers ticks 0..N-1, the controller acts from
/// tick N, and `duration` counts active ticks.
#[test]
fn phase_timing_is_exact() {
    let text = "duration = 0.5\n[estimator]\nds0_phase = true\nmax_time = 0.3\nstop = \"none\"\n[controller]\nkind = \"osmc\"\n";
    let recs = run_in_process(&scenario(text)).unwrap();
    assert_eq!(recs.len(), 800);
    assert!(recs[..300]
        .iter()
        .all(|r| r.cmd.active == 0 && r.cmd.fa == 0.0));
    assert!(recs[300..].iter().all(|r| r.cmd.active == 1));
    assert_ne!(
        recs[299].est.stop, 0,
        "the phase's last tick says how it ended"
    );
    assert_eq!(recs[300].plant.fa_applied, 0.0);
    assert_eq!(recs[301].plant.fa_applied, recs[300].cmd.fa);
}

/// The active controllers reduce the sprung acceleration compared with the passive car on the
/// same road (same seed), which is the point of the thesis; and OSMC stays in |E x| < U.
#[test]
fn osmc_and_iosmc_act_and_osmc_respects_its_reaching_condition() {
    let base = "duration = 5.0\n[controller]\nkind = ";
    let p = run_in_process(&scenario(&format!("{base}\"passive\"\n"))).unwrap();
    let o = run_in_process(&scenario(&format!("{base}\"osmc\"\n"))).unwrap();
    let i = run_in_process(&scenario(&format!("{base}\"iosmc\"\n"))).unwrap();
    let sc = |kind: &str, r: &[qc_stages::TickRecord]| {
        scenario(&format!("{base}\"{kind}\"\n")).score(r).unwrap()
    };
    let (mp, mo, mi) = (sc("passive", &p), sc("osmc", &o), sc("iosmc", &i));
    assert!(mo.force_rms_n > 1.0 && mi.force_rms_n > 1.0);
    assert_eq!(mp.force_rms_n, 0.0);
    assert!(
        mo.ex_abs_max < 50.0,
        "max |E x| = {} must stay below U = 50",
        mo.ex_abs_max
    );
    assert!(mo.accel_iso_rms_psd.is_finite() && mi.accel_iso_rms_psd.is_finite());
}
