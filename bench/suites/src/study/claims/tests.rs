//! Every claim's why against its row, over studies built from made-up runs of the study's real
//! cases: each case gets its own level and each seed its own scatter, so that across the runs
//! the intervals fall on every side of their references and bounds. A why typed by hand ("lies
//! within ±1 %", "rises") contradicts some of these rows; a why built from the numbers never does.

use super::*;
use crate::study::cases::{assemble, plan, Run, StudyRuns, WindowFit, DS0, DS0_EXACT};
use qc_stages::score::RunMetrics;
use std::path::Path;

/// A small deterministic generator (splitmix64), uniform in [0, 1).
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    fn in_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn series(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.in_range(-1.0, 1.0)).collect()
    }
}

/// One made-up run: the case's level `level` scattered by a few % per seed.
fn fake_run(seed: u64, level: f64, ds0_case: bool, rng: &mut Mix) -> Run {
    let mut v = |scale: f64| scale * level * rng.in_range(0.97, 1.03);
    let m = RunMetrics {
        accel_iso_rms_psd: v(0.3),
        accel_iso_rms_time: v(0.3),
        accel_rms: v(0.45),
        comfort: String::new(),
        susp_defl_rms_mm: v(5.0),
        susp_defl_max_mm: v(15.0),
        tyre_defl_rms_mm: v(1.8),
        tyre_defl_max_mm: v(7.0),
        force_rms_n: v(300.0),
        saturation_fraction: 0.0,
        ex_abs_max: 0.0,
        ticks: 1024,
        active_ticks: 1024,
        active_start_tick: 0,
        ds0_used: -0.15 * v(1.0),
        ds0_estimate: ds0_case.then(|| -0.15 * v(1.0)),
        ds0_error_pct: ds0_case.then(|| 10.0 * (level - 1.0) + v(1.0) - level),
        ds0_stop_time_s: ds0_case.then_some(5.0),
        ds0_stop: ds0_case.then(|| "max_time".to_string()),
    };
    let fit = ds0_case.then(|| WindowFit {
        ds0: -0.15 * v(1.0),
        sd: 1e-3 * v(1.0),
        sd_at: vec![Some(3e-3 * v(1.0)), Some(2e-3 * v(1.0)), None],
        euler_ds0: -0.15 * v(1.0),
        euler_sd: 1e-3 * v(1.0),
    });
    Run {
        seed,
        m,
        acc: rng.series(1024),
        zr: rng.series(1024),
        ds0: if ds0_case {
            rng.series(200)
        } else {
            Vec::new()
        },
        p55: if ds0_case {
            vec![1e-6; 200]
        } else {
            Vec::new()
        },
        seconds: 0.0,
        window: 0,
        fit,
    }
}

/// The study's cases with made-up runs; `salt` picks the levels.
fn fake_study(salt: u64) -> StudyRuns {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/thesis");
    let p = plan(&dir, Some(5)).expect("the study's scenario folder");
    let mut rng = Mix(salt);
    let levels: Vec<f64> = p.cases.iter().map(|_| rng.in_range(0.6, 1.6)).collect();
    let results = p
        .jobs
        .iter()
        .map(|&(i, seed)| {
            fake_run(
                seed,
                levels[i],
                [DS0, DS0_EXACT].contains(&p.cases[i].name.as_str()),
                &mut rng,
            )
        })
        .collect();
    assemble(p, results)
}

#[test]
fn no_why_contradicts_its_row() {
    let mut checked = 0;
    for salt in 0..12 {
        let study = build(&fake_study(salt)).expect("the study builds");
        for c in study.sections.iter().flat_map(|s| &s.claims) {
            if let Some(e) = contradiction(c) {
                panic!("salt {salt}: {e}");
            }
            checked += 1;
        }
    }
    assert!(checked > 12 * 60, "{checked} claims checked");
}

#[test]
fn the_estimator_dependent_claims_have_both_readings() {
    let study = build(&fake_study(1)).unwrap();
    let claims: Vec<&Claim> = study.sections.iter().flat_map(|s| &s.claims).collect();
    // Table 7.2's claims against the information bound do not depend on the estimator.
    let with_alt = |prefix: &str| {
        claims
            .iter()
            .filter(|c| c.id.starts_with(prefix) && !c.id.starts_with("7.2 bound"))
            .all(|c| c.alt.is_some())
    };
    for prefix in ["7.2 ", "7.3 ", "7.4 ", "7.5 conclusion", "combined"] {
        assert!(with_alt(prefix), "{prefix} claims without the tau reading");
    }
    assert!(claims
        .iter()
        .filter(|c| {
            ["7.1", "7.2 bound", "7.5/", "7.7"]
                .iter()
                .any(|p| c.id.starts_with(p))
        })
        .all(|c| c.alt.is_none()));
}

#[test]
fn a_typed_why_is_caught_on_a_built_row() {
    // The text the report used to print beside 7.1 B's interval whatever it was.
    let typed = "The whole interval of the paired change lies within ±1 %.";
    let caught = (0..12).any(|salt| {
        let mut study = build(&fake_study(salt)).unwrap();
        let c = study
            .sections
            .iter_mut()
            .flat_map(|s| s.claims.iter_mut())
            .find(|c| c.id == "7.1 B: |change| < 1 %")
            .unwrap();
        c.why = typed.into();
        contradiction(c).is_some()
    });
    assert!(caught, "no made-up study had 7.1 B's change outside ±1 %");
}
