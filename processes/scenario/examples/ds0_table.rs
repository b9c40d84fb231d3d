//! The d_s0 estimators on Table 7.2's case against the information bound (docs/model.md section
//! 5.4): `scenarios/thesis/t7_2_ds0.toml` (thesis road B, the passive car, a 5 s phase from
//! x5 = -0.2 m), seeds 1-20 (or `--seeds N`), each load. For every seed and load the
//! maximum-likelihood fit of the window's measurements (`qc_stages::ml::ds0_bound`, the exact
//! model with the plant's 0.1 ms RK4 steps), the estimate at the window's end with the stop rule
//! off, and the phase with its rule on, for the exact filter and the thesis's under tau and tau2.
//!
//! `cargo run --release -p qc-scenario --example ds0_table [-- --seeds N]` prints the tables
//! (Markdown); `--stop-rel-sd X` sets the exact filter's sd rule, and `--set KEY=VALUE` (repeated)
//! overrides a key of every run, e.g. `--set 'road.form="iso8608"'`. Every figure is over the
//! seeds: a mean with its 95 % t-interval, a spread, a count.

use qc_scenario::{run_in_process, Scenario};
use qc_stages::ekf::EstimatorConfig;
use qc_stages::exact_model::{Belief, ExactModel, D};
use qc_stages::ml::{ds0_bound, Ds0Fit, FitModel};
use qc_stages::params::ds0_for_ms;
use qc_stages::road_stats::RoadStats;
use qc_stages::types::{Ds0Stop, Estimate, Measurement, TickRecord};

const LOADS: [&str; 3] = ["unloaded", "half", "full"];
/// The times at which the bound is reported, s: the thesis's stop times (Table 7.2), the window.
const TIMES: [f64; 4] = [0.853, 1.333, 2.085, 5.0];
/// The plant's own discretisation for the fit: 10 RK4 sub-steps per tick.
const FIT_SUBSTEPS: u32 = 10;

/// An estimator of the comparison: its name and the keys that select it.
struct Kind {
    name: &'static str,
    sets: &'static [&'static str],
}

const KINDS: [Kind; 3] = [
    Kind {
        name: "exact",
        sets: &["estimator.kind=\"exact\""],
    },
    Kind {
        name: "thesis tau",
        sets: &["estimator.noise_form=\"tau\""],
    },
    Kind {
        name: "thesis tau2",
        sets: &["estimator.noise_form=\"tau2\""],
    },
];

/// One seed's outcome for one estimator: at the window's end (rule off) the relative error (%),
/// err^2/P55 and whether the estimate was rejected (ms outside `ms_range`); with the rule on,
/// whether it fired, the stop time (s), the error there (%), whether it was rejected, and the
/// ML fit's error over the same ticks (%).
#[derive(Clone, Copy)]
struct Outcome {
    err: f64,
    z: f64,
    rejected: bool,
    fired: bool,
    stop_s: f64,
    stop_err: f64,
    stop_rejected: bool,
    stop_ml_err: f64,
    /// The sample sd of the window's last 100 estimates (the window rule's statistic), m.
    window_sd: f64,
}

/// One seed's maximum-likelihood fit: error (%), its bound sd (% of |d_s0|) at each of TIMES.
struct Bound {
    err: f64,
    sd: f64,
    truth_abs: f64,
    sd_at: Vec<Option<f64>>,
}

fn main() {
    let (seeds, rel_sd, sets) = args();
    let seeds = seeds as usize;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/thesis/t7_2_ds0.toml"
    );
    let text = std::fs::read_to_string(path).expect("scenarios/thesis/t7_2_ds0.toml");
    let mut bounds: Vec<Vec<Bound>> = Vec::new();
    let mut free: Vec<Vec<(f64, f64)>> = Vec::new(); // [load][seed]
    let mut outcomes: Vec<Vec<Vec<Outcome>>> = Vec::new(); // [kind][load][seed]
    outcomes.resize_with(KINDS.len(), || vec![Vec::new(); LOADS.len()]);
    for (li, load) in LOADS.iter().enumerate() {
        let (mut per_seed, mut free_seed) = (Vec::new(), Vec::new());
        for seed in 1..=seeds {
            let mut base = vec![format!("plant.load=\"{load}\""), format!("seed={seed}")];
            base.extend(sets.iter().cloned());
            let window = Window::of(&text, &base);
            let bound = window.bound();
            for (ki, kind) in KINDS.iter().enumerate() {
                outcomes[ki][li].push(outcome(&text, &base, kind, &window, &bound, rel_sd));
            }
            per_seed.push(bound);
            free_seed.push(window.road_free());
        }
        bounds.push(per_seed);
        free.push(free_seed);
    }
    print_end_table(seeds, &bounds, &free, &outcomes);
    print_stop_table(seeds, &outcomes);
    print_bound_table(&bounds);
    print_window_table(&bounds, &outcomes);
}

/// `--seeds N` (default 20), `--stop-rel-sd X` (the sd rule; default the scenario's) and any
/// number of `--set KEY=VALUE` (applied to every run).
fn args() -> (u64, Option<f64>, Vec<String>) {
    let (mut seeds, mut rel_sd, mut sets) = (20, None, Vec::new());
    let args: Vec<String> = std::env::args().skip(1).collect();
    for pair in args.chunks(2) {
        match pair {
            [flag, n] if flag == "--seeds" => seeds = n.parse().expect("--seeds N: a whole number"),
            [flag, x] if flag == "--stop-rel-sd" => {
                rel_sd = Some(x.parse().expect("--stop-rel-sd X: a number"))
            }
            [flag, kv] if flag == "--set" => sets.push(kv.clone()),
            _ => panic!("usage: ds0_table [--seeds N] [--stop-rel-sd X] [--set KEY=VALUE ...]"),
        }
    }
    (seeds, rel_sd, sets)
}

fn scenario(text: &str, base: &[String], extra: &[&str]) -> Scenario {
    let mut sets = base.to_vec();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Scenario::from_toml_with_sets(text, &sets, "t7_2_ds0.toml").expect("scenario")
}

fn run(scn: &Scenario) -> Vec<TickRecord> {
    run_in_process(scn).expect("a finite run")
}

/// The relative error of a d_s0, %.
fn pct(ds0: f64, truth: f64) -> f64 {
    (ds0 - truth) / truth.abs() * 100.0
}

/// The phase's window of one (load, seed): its measurements (the same for every estimator: the
/// car is passive) and what an estimator knows besides them.
struct Window {
    meas: Vec<Measurement>,
    truth: f64,
    cfg: EstimatorConfig,
    fit: FitModel,
    bracket: [f64; 2],
}

impl Window {
    fn of(text: &str, base: &[String]) -> Window {
        let scn = scenario(text, base, &["estimator.stop=\"none\""]);
        let n = scn.phase_max_ticks() as usize;
        let meas = run(&scn)[..n].iter().map(|r| r.meas).collect();
        let cfg = scn.estimator_config();
        let [ms_lo, ms_hi] = scn.estimator.ms_range;
        Window {
            meas,
            truth: scn.plant.ds0(),
            cfg,
            fit: FitModel::of(&cfg, FIT_SUBSTEPS),
            bracket: [ds0_for_ms(&cfg.car, ms_hi), ds0_for_ms(&cfg.car, ms_lo)],
        }
    }

    /// The maximum-likelihood fit of the first `ticks` measurements, with the sd after each of
    /// `prefix` ticks.
    fn fit(&self, ticks: usize, prefix: &[usize]) -> Ds0Fit {
        ds0_bound(&self.meas[..ticks], &self.fit, self.bracket, prefix).expect("a fit")
    }

    /// The exact filter with the road left out of its state (road-free): the road input w
    /// renewed white every tick, with the thesis road's density at low frequency (w held 5 ticks
    /// with variance sigma_w^2 has sigma_w^2 5 tau / pi per rad/s: 5 sigma_w^2 held for one
    /// tick) and no zr. (error %, err^2/P55) at the window's end, the rule off.
    fn road_free(&self) -> (f64, f64) {
        let road = RoadStats::of(&self.cfg.road);
        let white = RoadStats {
            alpha_v: 0.0,
            block: 1,
            phi: 0.0,
            sigma_w: road.sigma_w * (road.block as f64).sqrt(),
            zr_var: 0.0,
        };
        let c = &self.cfg;
        let model = ExactModel::new(c.car, white, c.r1, c.r2, c.substeps);
        let mut b = Belief::prior(&white, c.p0_states, c.x5_0, c.p0);
        for (k, m) in self.meas.iter().enumerate() {
            model.step(&mut b, k as u64, m, k > 0).expect("R > 0");
        }
        let (d, p55) = (b.x[D], b.p[(D, D)]);
        (pct(d, self.truth), (d - self.truth).powi(2) / p55)
    }

    /// The whole window's fit and its bound at TIMES.
    fn bound(&self) -> Bound {
        let prefix: Vec<usize> = TIMES
            .iter()
            .map(|t| (t * 1000.0).round() as usize)
            .collect();
        let f = self.fit(self.meas.len(), &prefix);
        let rel = |sd: f64| sd / self.truth.abs() * 100.0;
        Bound {
            err: pct(f.ds0, self.truth),
            sd: rel(f.sd),
            truth_abs: self.truth.abs(),
            sd_at: f.sd_at.iter().map(|s| s.map(rel)).collect(),
        }
    }
}

/// The estimator's phase with the rule off (the window's last estimate) and on (the estimate
/// of the phase's last tick, against the ML fit of the same ticks).
fn outcome(
    text: &str,
    base: &[String],
    kind: &Kind,
    window: &Window,
    bound: &Bound,
    rel_sd: Option<f64>,
) -> Outcome {
    let mut off = kind.sets.to_vec();
    off.push("estimator.stop=\"none\"");
    let scn = scenario(text, base, &off);
    let truth = scn.plant.ds0();
    let n = scn.phase_max_ticks() as usize;
    let recs = run(&scn);
    let end = &recs[n - 1].est;
    let last_100: Vec<f64> = recs[n - 100..n].iter().map(|r| r.est.ds0).collect();
    let rel = rel_sd.map(|x| format!("estimator.stop_rel_sd={x}"));
    let mut on = kind.sets.to_vec();
    on.extend(rel.as_deref());
    let on = run(&scenario(text, base, &on));
    let last = on
        .iter()
        .position(|r| r.est.stop != Ds0Stop::Running as u32)
        .expect("the phase ends");
    let stop = &on[last].est;
    let stop_ml_err = if last + 1 == window.meas.len() {
        bound.err
    } else {
        pct(window.fit(last + 1, &[]).ds0, truth)
    };
    let rejected = |e: &Estimate| e.stop == Ds0Stop::Rejected as u32;
    Outcome {
        err: pct(end.ds0, truth),
        z: (end.ds0 - truth).powi(2) / end.p55,
        rejected: rejected(end),
        fired: stop.stop == Ds0Stop::Rule as u32,
        stop_s: (last + 1) as f64 / 1000.0,
        stop_err: pct(stop.ds0, truth),
        stop_rejected: rejected(stop),
        stop_ml_err,
        window_sd: stat(&last_100).sd,
    }
}

/// Mean, sample sd and the half-width of the 95 % t-interval of the mean.
struct Stat {
    mean: f64,
    sd: f64,
    ci: f64,
}

fn stat(v: &[f64]) -> Stat {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    Stat {
        mean,
        sd,
        ci: t975(n - 1.0) * sd / n.sqrt(),
    }
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (Cornish-Fisher expansion
/// about the normal's 1.959964; within 1e-3 for df >= 5).
fn t975(df: f64) -> f64 {
    let z: f64 = 1.959_964;
    z + (z.powi(3) + z) / (4.0 * df)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * df * df)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * df.powi(3))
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

fn mean_abs(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64
}

fn share(k: usize, n: usize) -> String {
    format!("{k}/{n} ({:.0} %)", 100.0 * k as f64 / n as f64)
}

fn within_1(v: &[f64]) -> String {
    share(v.iter().filter(|x| x.abs() < 1.0).count(), v.len())
}

fn min_max(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    (lo, v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// The rows of a table: each load alone, then all three.
const GROUPS: [(&str, &[usize]); 4] = [
    ("unloaded", &[0]),
    ("half", &[1]),
    ("full", &[2]),
    ("all", &[0, 1, 2]),
];

/// The bias over the seeds of the loads `loads`, with its 95 % interval: for several loads the
/// interval is that of the per-seed means over the loads (the loads share each seed's road and
/// sensor noise, so their errors are not independent). `err(load, seed)` is None where the
/// estimate was rejected.
fn bias(loads: &[usize], seeds: usize, err: impl Fn(usize, usize) -> Option<f64>) -> String {
    let per_seed: Vec<f64> = (0..seeds)
        .filter_map(|s| {
            let v: Vec<f64> = loads.iter().filter_map(|&l| err(l, s)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect();
    let st = stat(&per_seed);
    format!(
        "{:+.3} [{:+.3}, {:+.3}]",
        st.mean,
        st.mean - st.ci,
        st.mean + st.ci
    )
}

/// The values of `f` over the accepted outcomes of `loads`.
fn accepted(
    o: &[Vec<Outcome>],
    loads: &[usize],
    ok: impl Fn(&Outcome) -> bool,
    f: impl Fn(&Outcome) -> f64,
) -> Vec<f64> {
    loads
        .iter()
        .flat_map(|&l| o[l].iter().filter(|x| ok(x)).map(&f))
        .collect()
}

/// At the window's end, the stop rule off.
fn print_end_table(
    seeds: usize,
    bounds: &[Vec<Bound>],
    free: &[Vec<(f64, f64)>],
    outcomes: &[Vec<Vec<Outcome>>],
) {
    println!("Table 7.2's case, seeds 1-{seeds}: the d_s0 estimate at the end of the 5 s window, the stop rule off. Error = (estimate - true) / |true|, %, over the accepted estimates (a rejected one, ms outside ms_range, is counted apart). The 95 % interval of the bias of all loads is that of the per-seed means over the loads (the loads share each seed's road and noise).\n");
    println!("| estimator | load | bias [95 % CI] | sd | mean abs | / ML's | within 1 % | rejected | median err²/P55 | mean err²/P55 |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let ml = |loads: &[usize]| -> Vec<f64> {
        loads
            .iter()
            .flat_map(|&l| bounds[l].iter().map(|b| b.err))
            .collect()
    };
    for (name, loads) in GROUPS {
        let e = ml(loads);
        let z: Vec<f64> = loads
            .iter()
            .flat_map(|&l| bounds[l].iter().map(|b| (b.err / b.sd).powi(2)))
            .collect();
        let b = bias(loads, seeds, |l, s| Some(bounds[l][s].err));
        println!(
            "| ML fit | {name} | {b} | {:.3} | {:.3} | 1 | {} | 0 | {:.3} | {:.3} |",
            stat(&e).sd,
            mean_abs(&e),
            within_1(&e),
            median(&z),
            mean(&z)
        );
    }
    for (ki, kind) in KINDS.iter().enumerate() {
        let o = &outcomes[ki];
        for (name, loads) in GROUPS {
            let e = accepted(o, loads, |x| !x.rejected, |x| x.err);
            let z = accepted(o, loads, |x| !x.rejected, |x| x.z);
            let rej = loads
                .iter()
                .map(|&l| o[l].iter().filter(|x| x.rejected).count())
                .sum::<usize>();
            let b = bias(loads, seeds, |l, s| {
                (!o[l][s].rejected).then_some(o[l][s].err)
            });
            let ratio = mean_abs(&e) / mean_abs(&ml(loads));
            println!(
                "| {} | {name} | {b} | {:.3} | {:.3} | {ratio:.2} | {} | {rej} | {:.3} | {:.3} |",
                kind.name,
                stat(&e).sd,
                mean_abs(&e),
                within_1(&e),
                median(&z),
                mean(&z)
            );
        }
    }
    for (name, loads) in GROUPS {
        let e: Vec<f64> = loads
            .iter()
            .flat_map(|&l| free[l].iter().map(|x| x.0))
            .collect();
        let z: Vec<f64> = loads
            .iter()
            .flat_map(|&l| free[l].iter().map(|x| x.1))
            .collect();
        let b = bias(loads, seeds, |l, s| Some(free[l][s].0));
        let ratio = mean_abs(&e) / mean_abs(&ml(loads));
        println!("| exact, road-free | {name} | {b} | {:.3} | {:.3} | {ratio:.2} | {} | 0 | {:.3} | {:.3} |", stat(&e).sd, mean_abs(&e), within_1(&e), median(&z), mean(&z));
    }
    println!("\nAn honest P55 makes err²/P55 a chi-square with 1 degree of freedom: mean 1, median 0.455 (for the ML fit: err²/sd²).\n");
}

/// With each estimator's own rule on, at the phase's last tick, against the ML fit of the same
/// ticks.
fn print_stop_table(seeds: usize, outcomes: &[Vec<Vec<Outcome>>]) {
    println!("With each estimator's own stop rule on (exact: the sd rule; thesis: the window rule), the phase's last estimate, and the ML fit of the same ticks:\n");
    println!("| estimator | load | fired | stop time s, median [min, max] | error at the stop: bias [95 % CI] | mean abs | within 1 % | rejected | ML fit of the same ticks: bias | its mean abs |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (ki, kind) in KINDS.iter().enumerate() {
        let o = &outcomes[ki];
        for (name, loads) in GROUPS {
            let all = accepted(o, loads, |_| true, |x| x.stop_s);
            let fired = accepted(o, loads, |x| x.fired, |x| x.stop_s).len();
            let e = accepted(o, loads, |x| !x.stop_rejected, |x| x.stop_err);
            let ml = accepted(o, loads, |_| true, |x| x.stop_ml_err);
            let rej = all.len() - accepted(o, loads, |x| !x.stop_rejected, |x| x.stop_s).len();
            let b = bias(loads, seeds, |l, s| {
                (!o[l][s].stop_rejected).then_some(o[l][s].stop_err)
            });
            let (lo, hi) = min_max(&all);
            let ml_b = bias(loads, seeds, |l, s| Some(o[l][s].stop_ml_err));
            println!("| {} | {name} | {} | {:.3} [{lo:.3}, {hi:.3}] | {b} | {:.3} | {} | {rej} | {ml_b} | {:.3} |", kind.name, share(fired, all.len()), median(&all), mean_abs(&e), within_1(&e), mean_abs(&ml));
        }
    }
    println!();
}

/// The bound over time.
fn print_bound_table(bounds: &[Vec<Bound>]) {
    println!("The information bound: the ML fit's sd (1/sqrt of the observed information, % of |d_s0|) after t seconds, from the curvature at the window's maximum; mean [min, max] over the seeds, beside the spread of the ML estimates at 5 s:\n");
    let head: Vec<String> = TIMES.iter().map(|t| format!("t = {t} s")).collect();
    println!(
        "| load | {} | sd of the ML errors at 5 s |",
        head.join(" | ")
    );
    println!("|---|{}---|", "---|".repeat(TIMES.len()));
    for (li, load) in LOADS.iter().enumerate() {
        let cells: Vec<String> = (0..TIMES.len())
            .map(|ti| {
                let v: Vec<f64> = bounds[li].iter().filter_map(|b| b.sd_at[ti]).collect();
                let missing = bounds[li].len() - v.len();
                let (lo, hi) = min_max(&v);
                let note = if missing > 0 {
                    format!(" ({missing} not concave)")
                } else {
                    String::new()
                };
                format!("{:.3} [{lo:.3}, {hi:.3}]{note}", mean(&v))
            })
            .collect();
        let e: Vec<f64> = bounds[li].iter().map(|b| b.err).collect();
        println!("| {load} | {} | {:.3} |", cells.join(" | "), stat(&e).sd);
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Why the window rule cannot fire near the bound: the sample sd of the last 100 estimates at
/// 5 s, against that of an efficient estimator (a martingale whose variance falls as 1/t: over a
/// window of D seconds at t its path has a sample sd of about sd(t) sqrt(D / (6 t))).
fn print_window_table(bounds: &[Vec<Bound>], outcomes: &[Vec<Vec<Outcome>>]) {
    let (d, t): (f64, f64) = (0.1, 5.0);
    println!("\nThe window rule's statistic at 5 s (the sample sd of the last 100 estimates; the rule needs < 1e-6 m), median over the seeds, m, against an efficient estimator's sd(5 s) sqrt(0.1 / 30):\n");
    let names: Vec<&str> = KINDS.iter().map(|k| k.name).collect();
    println!("| load | efficient estimator | {} |", names.join(" | "));
    println!("|---|---|{}", "---|".repeat(KINDS.len()));
    for (li, load) in LOADS.iter().enumerate() {
        let eff: Vec<f64> = bounds[li]
            .iter()
            .map(|b| b.sd / 100.0 * b.truth_abs * (d / (6.0 * t)).sqrt())
            .collect();
        let cells: Vec<String> = outcomes
            .iter()
            .map(|o| {
                format!(
                    "{:.2e}",
                    median(&o[li].iter().map(|x| x.window_sd).collect::<Vec<_>>())
                )
            })
            .collect();
        println!("| {load} | {:.2e} | {} |", median(&eff), cells.join(" | "));
    }
}
