//! `estimator.kind = "thesis"` keeps the thesis's two EKFs bit for bit: a few logged
//! values and a digest of every record of three thesis-estimator runs are pinned to the bits they
//! had before the estimator kinds existed (the d_s0 phase under tau2 and tau, the rule firing or
//! not, both starts, OSMC and IOSMC after it, a run without a phase). The bits are those of the
//! platform the bench is built on (x86_64 Linux, glibc's libm for atan). The run on the ISO road
//! was pinned again once, when the road's FFT became rustfft's scalar code (qc_stages::fft): the
//! road's heights changed in their last bits, the estimator did not (the thesis-road runs keep
//! their first pins).

use qc_scenario::{run_in_process, Scenario};
use qc_stages::TickRecord;

/// FNV-1a over the bits of every field of every record, in order.
fn digest(records: &[TickRecord]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: u64| {
        for b in v.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for r in records {
        let (p, m, e, c) = (&r.plant, &r.meas, &r.est, &r.cmd);
        for v in [
            p.x1,
            p.x2,
            p.x3,
            p.x4,
            p.zr,
            p.w,
            p.acc_u,
            p.acc_s,
            p.fa_applied,
        ] {
            eat(v.to_bits());
        }
        for v in [m.acc_u, m.acc_s, m.fa_applied] {
            eat(v.to_bits());
        }
        for v in [e.x1, e.x2, e.x3, e.x4, e.ds0, e.p55, e.window_std] {
            eat(v.to_bits());
        }
        for v in [c.fa, c.fa_raw, c.u, c.s, c.ex_abs] {
            eat(v.to_bits());
        }
        for v in [e.active, e.stop, c.active, c.saturated] {
            eat(u64::from(v));
        }
        eat(r.k);
    }
    h
}

fn run(text: &str) -> Vec<TickRecord> {
    run_in_process(&Scenario::from_toml_str(text, "pin").unwrap()).unwrap()
}

/// (tick, ds0, p55, window_std, x4 estimate, force) of a record, as bits.
fn pins(records: &[TickRecord], ticks: &[usize]) -> Vec<[u64; 6]> {
    ticks
        .iter()
        .map(|&k| {
            let r = &records[k];
            [
                r.k,
                r.est.ds0.to_bits(),
                r.est.p55.to_bits(),
                r.est.window_std.to_bits(),
                r.est.x4.to_bits(),
                r.cmd.fa.to_bits(),
            ]
        })
        .collect()
}

/// Table 7.2's case (thesis road B, tau2, the rule never fires) for the full load, then OSMC.
#[test]
fn the_thesis_phase_under_tau2_then_osmc_keeps_its_bits() {
    let recs = run(
        "seed = 3\nduration = 1.0\n[plant]\nload = \"full\"\n[road]\nform = \"thesis\"\n\
         [estimator]\nkind = \"thesis\"\nds0_phase = true\nmax_time = 2.0\n[controller]\nkind = \"osmc\"\n",
    );
    assert_eq!(recs.len(), 3000);
    assert_eq!(
        pins(&recs, &[0, 999, 1999, 2000, 2999]),
        [
            [
                0x0,
                0xbfc999999999999a,
                0x3f847ae147ae147b,
                0xbff0000000000000,
                0xbf08ffe3e09d0c1d,
                0x0
            ],
            [
                0x3e7,
                0xbfeb52ee4ce4ca42,
                0x3f313d916b3d9bd5,
                0xbff0000000000000,
                0x3f9a78667e63a796,
                0x0
            ],
            [
                0x7cf,
                0xbfd3a3fe34703474,
                0x3f10e039cf88a163,
                0xbff0000000000000,
                0x3f9889de08701f10,
                0x0
            ],
            [
                0x7d0,
                0xbfd3a3fe34703474,
                0x0,
                0xbff0000000000000,
                0x3f98b9f01bf45e47,
                0xc0a0680000000000
            ],
            [
                0xbb7,
                0xbfd3a3fe34703474,
                0x0,
                0xbff0000000000000,
                0xbf6da53a1aff2c67,
                0x4080453dee2b112a
            ],
        ]
    );
    assert_eq!(digest(&recs), 0xf364723ab58dc923);
}

/// tau with the rule firing (stop_std = 1e-4) on the ISO road, the reset start, then IOSMC.
/// Pinned again with the scalar FFT's road (the rule fires at the same tick).
#[test]
fn the_thesis_phase_under_tau_with_a_reset_then_iosmc_keeps_its_bits() {
    let recs = run("seed = 7\nduration = 1.0\n[plant]\nload = \"half\"\n\
         [estimator]\nkind = \"thesis\"\nds0_phase = true\nmax_time = 3.0\nnoise_form = \"tau\"\nstop_std = 1e-4\nstart = \"reset\"\n\
         [controller]\nkind = \"iosmc\"\n");
    // The rule fired at tick 930: the phase has 931 ticks, then 1000 active ones.
    assert_eq!(recs.len(), 1931);
    assert_eq!(
        pins(&recs, &[0, 500, 930, 931, 1930]),
        [
            [
                0x0,
                0xbfc999999999999a,
                0x3f847ae147ae147b,
                0xbff0000000000000,
                0x3ee55f47574d545f,
                0x0
            ],
            [
                0x1f4,
                0xbfc654a57802b1b4,
                0x3ef33f963d8a2885,
                0xbff0000000000000,
                0x3fadc35a3772825e,
                0x0
            ],
            [
                0x3a2,
                0xbfc61be0f9bde036,
                0x3ed31508e65f1ef9,
                0x3f199f5e89806c79,
                0xbfa122f8b9b2f656,
                0x0
            ],
            [
                0x3a3,
                0xbfc61be0f9bde036,
                0x0,
                0xbff0000000000000,
                0xbf21b7a123f450e9,
                0xc07426479f6e98ac
            ],
            [
                0x78a,
                0xbfc61be0f9bde036,
                0x0,
                0xbff0000000000000,
                0x3fb1ee8903f10484,
                0xc088843d943f2b48
            ],
        ]
    );
    assert_eq!(digest(&recs), 0x154b1aa50396bd76);
}

/// No phase: the 4-state EKF from tick 0 with an assumed load, OSMC.
#[test]
fn the_thesis_active_filter_without_a_phase_keeps_its_bits() {
    let recs = run("seed = 11\nduration = 2.0\n[road]\nform = \"thesis\"\n[estimator]\nkind = \"thesis\"\nassumed_load = \"half\"\n\
         [controller]\nkind = \"osmc\"\n");
    assert_eq!(
        pins(&recs, &[0, 1, 1000, 1999]),
        [
            [
                0x0,
                0xbfc6666666666666,
                0x0,
                0xbff0000000000000,
                0x3ef2d3b675ffd4a1,
                0xc061ea76553d1f42
            ],
            [
                0x1,
                0xbfc6666666666666,
                0x0,
                0xbff0000000000000,
                0x3f72569cf254bb5b,
                0xc083335ec38f378f
            ],
            [
                0x3e8,
                0xbfc6666666666666,
                0x0,
                0xbff0000000000000,
                0x3f6b9accc1d8515c,
                0xc0765aa17ae025ac
            ],
            [
                0x7cf,
                0xbfc6666666666666,
                0x0,
                0xbff0000000000000,
                0xbf8b61ac18538afa,
                0x40822ea12a94fe42
            ],
        ]
    );
    assert_eq!(digest(&recs), 0x1290489f89f9475d);
}
