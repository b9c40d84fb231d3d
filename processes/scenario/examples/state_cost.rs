//! What the estimated states cost OSMC's comfort (docs/model.md section 6.1): for each estimator,
//! the share of OSMC's comfort gain (passive a_w - a_w with the true states) that the estimated
//! states give back, paired by seed: (a_w estimated - a_w true) / (a_w passive - a_w true), with
//! a_w = `accel_iso_rms_psd` and the true states `estimator.states = "plant"` of the same
//! estimator (so the same d_s0). Beside it the RMS errors of the estimated x1..x4 under OSMC,
//! and those of the exact filter without the road's states (road-free: w renewed white every
//! tick), re-run on the exact filter's records (the same measurements and forces; errors only,
//! since its estimates do not drive the car).
//!
//! `cargo run --release -p qc-scenario --example state_cost -- SCENARIO.toml [--seeds N]` with
//! `scenarios/thesis/t7_3_true_states.toml` (thesis road B, d_s0 known) or
//! `scenarios/osmc_road_b.toml` (ISO road B, after the d_s0 phase). Prints a Markdown table.

use qc_scenario::{run_in_process, Scenario};
use qc_stages::exact_model::{Belief, ExactModel};
use qc_stages::road_stats::RoadStats;
use qc_stages::types::TickRecord;

/// The estimators compared: a name and the keys that select it. The last two separate the
/// start's prior from the filter: the thesis's filter started at rest (P0 = 1e-8 on x1..x4; the
/// scenarios without a d_s0 phase only) and the exact filter started with the thesis's P0.
const VARIANTS: [(&str, &[&str]); 5] = [
    ("thesis tau2", &["estimator.noise_form=\"tau2\""]),
    ("thesis tau", &["estimator.noise_form=\"tau\""]),
    ("exact", &["estimator.kind=\"exact\""]),
    (
        "thesis tau2, P0 = 1e-8",
        &["estimator.noise_form=\"tau2\"", "estimator.p0=1e-8"],
    ),
    (
        "exact, p0_states = 0.01",
        &["estimator.kind=\"exact\"", "estimator.p0_states=0.01"],
    ),
];

fn main() {
    let (file, seeds) = args();
    let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{file}: {e}"));
    println!("{file}, seeds 1-{seeds}: the share of OSMC's comfort gain that the estimated states cost, paired by seed (mean [95 % CI], median), and the RMS errors of the estimates under OSMC after the first 0.5 s of the active phase.\n");
    println!("| estimator | a_w passive | a_w true states | a_w estimated | cost of the estimates, % | median | RMS error x1, x2 (mm) | x3, x4 (mm/s) |");
    println!("|---|---|---|---|---|---|---|---|");
    let phase = Scenario::from_toml_str(&text, &file)
        .expect("scenario")
        .estimator
        .ds0_phase;
    for (name, sets) in VARIANTS {
        if phase && sets.contains(&"estimator.p0=1e-8") {
            continue; // p0 is also x5's prior variance: it would pin the d_s0 phase
        }
        let rows: Vec<Row> = (1..=seeds).map(|s| row(&text, s, sets)).collect();
        print_row(name, &rows);
        if name == "exact" {
            let free: Vec<[f64; 4]> = rows.iter().map(|r| r.road_free_sq_err).collect();
            let e = |i: usize| {
                1e3 * (free.iter().map(|r| r[i]).sum::<f64>() / free.len() as f64).sqrt()
            };
            println!("| exact, road-free, re-run on the exact filter's records | | | | | | {:.4}, {:.4} | {:.2}, {:.2} |", e(0), e(1), e(2), e(3));
        }
    }
}

fn print_row(name: &str, rows: &[Row]) {
    let cost: Vec<f64> = rows.iter().map(Row::cost).collect();
    let (m, ci) = mean_ci(&cost);
    let avg = |f: fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
    let e =
        |i: usize| 1e3 * (rows.iter().map(|r| r.sq_err[i]).sum::<f64>() / rows.len() as f64).sqrt();
    println!(
        "| {name} | {:.4} | {:.4} | {:.4} | {m:.1} [{:.1}, {:.1}] | {:.1} | {:.4}, {:.4} | {:.2}, {:.2} |",
        avg(|r| r.passive),
        avg(|r| r.truth),
        avg(|r| r.estimated),
        m - ci,
        m + ci,
        median(&cost),
        e(0),
        e(1),
        e(2),
        e(3)
    );
}

fn args() -> (String, u64) {
    let a: Vec<String> = std::env::args().skip(1).collect();
    match a.as_slice() {
        [f] => (f.clone(), 20),
        [f, flag, n] if flag == "--seeds" => (f.clone(), n.parse().expect("--seeds N")),
        _ => panic!("usage: state_cost SCENARIO.toml [--seeds N]"),
    }
}

/// One seed of one estimator: a_w passive, with the true states, with the estimates; the
/// mean squared errors of the estimated x1..x4.
struct Row {
    passive: f64,
    truth: f64,
    estimated: f64,
    sq_err: [f64; 4],
    road_free_sq_err: [f64; 4],
}

impl Row {
    fn cost(&self) -> f64 {
        (self.estimated - self.truth) / (self.passive - self.truth) * 100.0
    }
}

fn row(text: &str, seed: u64, sets: &[&str]) -> Row {
    let run = |extra: &[&str]| {
        let mut s = vec![format!("seed={seed}")];
        s.extend(sets.iter().chain(extra).map(|x| x.to_string()));
        let scn = Scenario::from_toml_with_sets(text, &s, "scenario").expect("scenario");
        let recs = run_in_process(&scn).expect("a finite run");
        let aw = scn.score(&recs).expect("metrics").accel_iso_rms_psd;
        (aw, recs, scn)
    };
    let (passive, ..) = run(&["controller.kind=\"passive\"", "estimator.states=\"ekf\""]);
    let (truth, ..) = run(&["controller.kind=\"osmc\"", "estimator.states=\"plant\""]);
    let (estimated, recs, scn) = run(&["controller.kind=\"osmc\"", "estimator.states=\"ekf\""]);
    Row {
        passive,
        truth,
        estimated,
        sq_err: state_errors(&recs),
        road_free_sq_err: state_errors(&road_free(&recs, &scn)),
    }
}

/// The records with the estimates replaced by the road-free exact filter's, run over their
/// measurements with d_s0 fixed from tick 0 at the value the run's active phase used.
fn road_free(recs: &[TickRecord], scn: &Scenario) -> Vec<TickRecord> {
    let c = scn.estimator_config();
    let road = RoadStats::of(&c.road);
    let white = RoadStats {
        alpha_v: 0.0,
        block: 1,
        phi: 0.0,
        sigma_w: road.sigma_w * (road.block as f64).sqrt(),
        zr_var: 0.0,
    };
    let model = ExactModel::new(c.car, white, c.r1, c.r2, c.substeps);
    let ds0 = recs
        .iter()
        .find(|r| r.est.active == 1)
        .expect("an active phase")
        .est
        .ds0;
    let mut b = Belief::prior(&white, c.p0_states, ds0, 0.0);
    let mut out = recs.to_vec();
    for (k, r) in out.iter_mut().enumerate() {
        model.step(&mut b, k as u64, &r.meas, k > 0).expect("R > 0");
        (r.est.x1, r.est.x2, r.est.x3, r.est.x4) = (b.x[0], b.x[1], b.x[2], b.x[3]);
    }
    out
}

/// Mean squared errors of the estimated x1..x4 over the active phase after its first 500 ticks.
fn state_errors(recs: &[TickRecord]) -> [f64; 4] {
    let active: Vec<&TickRecord> = recs
        .iter()
        .filter(|r| r.cmd.active == 1)
        .skip(500)
        .collect();
    let n = active.len() as f64;
    let sq = |f: fn(&TickRecord) -> f64| active.iter().map(|r| f(r).powi(2)).sum::<f64>() / n;
    [
        sq(|r| r.est.x1 - r.plant.x1),
        sq(|r| r.est.x2 - r.plant.x2),
        sq(|r| r.est.x3 - r.plant.x3),
        sq(|r| r.est.x4 - r.plant.x4),
    ]
}

/// Mean and the half-width of its 95 % t-interval (t of 19 degrees of freedom for 20 seeds,
/// from the Cornish-Fisher expansion otherwise).
fn mean_ci(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let (z, df) = (1.959_964f64, n - 1.0);
    let t = z
        + (z.powi(3) + z) / (4.0 * df)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * df * df);
    (m, t * sd / n.sqrt())
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}
