//! Benchmark: a 10 s in-process OSMC run (after a 5 s d_s0 phase: 15,000 ticks), and the
//! allocations made inside the step loop (counted by a wrapping global allocator).
//!
//! `cargo bench -p qc-scenario --bench inprocess` prints the median and spread over repeated runs,
//! measured side by side in one invocation with a passive run of the same length and with the
//! same OSMC run on the exact estimator (`estimator.kind = "exact"`, its rule off: the whole 5 s
//! phase, as the thesis's filter runs it).

use qc_scenario::Scenario;
use qc_stages::TickRecord;
use std::time::Instant;

#[global_allocator]
static GLOBAL: qc_alloc_count::Counting = qc_alloc_count::Counting;

fn allocs() -> u64 {
    qc_alloc_count::allocations().expect("the counting allocator is installed")
}

/// One run: returns (seconds in the step loop, allocations in the step loop, ticks).
fn run(scn: &Scenario, out: &mut Vec<TickRecord>) -> (f64, u64, u64) {
    out.clear();
    let mut chain = scn.chain();
    let mut end = scn.run_end();
    let a0 = allocs();
    let t0 = Instant::now();
    let mut k = 0;
    loop {
        let r = chain.tick(k);
        out.push(r);
        if end.is_last(k, r.cmd.active) {
            break;
        }
        k += 1;
    }
    let dt = t0.elapsed().as_secs_f64();
    (dt, allocs() - a0, k + 1)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let osmc = Scenario::from_toml_str(
        "duration = 10.0\n[estimator]\nds0_phase = true\nmax_time = 5.0\n[controller]\nkind = \"osmc\"\n",
        "bench",
    )
    .expect("scenario");
    let exact = Scenario::from_toml_str(
        "duration = 10.0\n[estimator]\nkind = \"exact\"\nstop = \"none\"\nds0_phase = true\nmax_time = 5.0\n[controller]\nkind = \"osmc\"\n",
        "bench",
    )
    .expect("scenario");
    let passive = Scenario::from_toml_str(
        "duration = 15.0\n[controller]\nkind = \"passive\"\n",
        "bench",
    )
    .expect("scenario");
    let mut out = Vec::with_capacity(osmc.max_ticks().max(passive.max_ticks()) as usize);
    let reps = 21;
    let (mut t_osmc, mut t_pass, mut t_exact) = (Vec::new(), Vec::new(), Vec::new());
    let (mut allocs, mut ticks) = (0, 0);
    for _ in 0..reps {
        let (t, a, n) = run(&osmc, &mut out);
        t_osmc.push(t);
        allocs += a;
        ticks = n;
        let (t, a, _) = run(&passive, &mut out);
        t_pass.push(t);
        allocs += a;
        let (t, a, _) = run(&exact, &mut out);
        t_exact.push(t);
        allocs += a;
    }
    let (lo, hi) = (
        t_osmc.iter().cloned().fold(f64::INFINITY, f64::min),
        t_osmc.iter().cloned().fold(0.0, f64::max),
    );
    let mo = median(&mut t_osmc);
    let mp = median(&mut t_pass);
    let me = median(&mut t_exact);
    println!("in-process run, {reps} repetitions each, side by side:");
    println!("  OSMC, 5 s d_s0 phase + 10 s active ({ticks} ticks): median {:.2} ms (min {:.2}, max {:.2}), {:.0}x real time", mo * 1e3, lo * 1e3, hi * 1e3, 15.0 / mo);
    println!(
        "  passive, 15 s ({ticks} ticks):                      median {:.2} ms, {:.0}x real time",
        mp * 1e3,
        15.0 / mp
    );
    println!(
        "  OSMC, exact estimator ({ticks} ticks):              median {:.2} ms, {:.0}x real time",
        me * 1e3,
        15.0 / me
    );
    println!("  ratio OSMC / passive: {:.2}", mo / mp);
    println!("  ratio OSMC exact / OSMC thesis: {:.2}", me / mo);
    println!("  per tick (OSMC): {:.2} us", mo / ticks as f64 * 1e6);
    println!(
        "  allocations inside the step loops (all {} runs): {allocs}",
        3 * reps
    );
    println!(
        "  target: a 10 s OSMC run under 50 ms (200x real time): {}",
        if mo < 0.05 { "met" } else { "NOT met" }
    );
}
