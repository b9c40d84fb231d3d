//! The evidence for the a_w cross-check's tolerance (`qc_stages::metrics::aw_methods_tolerance`,
//! docs/model.md section 8): every case of every scenario under the given folders (as `bench
//! regress` expands them; stage-fault scenarios are skipped, they have no metrics), run in
//! process over seeds 1..=N, and for each run the relative difference of the two a_w against
//! the tolerance of its window. Prints the worst run of each scenario and the worst of all.
//!
//! `cargo run --release -p qc-suites --example aw_tolerance -- scenarios/ examples/ 50`

use qc_scenario::run_in_process;
use qc_stages::metrics::aw_methods_tolerance;
use qc_suites::regress::{discover, expand};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = match args.last().and_then(|a| a.parse().ok()) {
        Some(n) => {
            args.pop();
            n
        }
        None => 20,
    };
    let paths: Vec<PathBuf> = args.iter().map(PathBuf::from).collect();
    let files = discover(&paths).map_err(|e| e.to_string())?;
    let (mut worst, mut runs) = (0.0f64, 0usize);
    let mut worst_at = String::new();
    for file in files {
        let cases = expand(&file, &[]).map_err(|e| e.to_string())?;
        let mut file_worst = (0.0f64, String::new());
        for case in cases {
            let scn0 = &case.scenario;
            if scn0.fault.is_some() {
                continue;
            }
            // Python or FMU scenarios run the same Rust twin in process.
            let recs_of = |seed: u64| {
                let scn = qc_scenario::Scenario {
                    seed,
                    ..scn0.clone()
                };
                run_in_process(&scn).map(|r| (scn, r))
            };
            let work: Vec<u64> = (1..=seeds).collect();
            let out: Vec<_> = std::thread::scope(|s| {
                let chunks: Vec<_> = work
                    .chunks(work.len().div_ceil(2).max(1))
                    .map(|c| {
                        s.spawn(move || c.iter().map(|&k| (k, recs_of(k))).collect::<Vec<_>>())
                    })
                    .collect();
                chunks.into_iter().flat_map(|h| h.join().unwrap()).collect()
            });
            for (seed, r) in out {
                let Ok((scn, recs)) = r else { continue };
                let start = recs
                    .iter()
                    .position(|r| r.cmd.active != 0)
                    .unwrap_or(recs.len());
                let n = recs.len() - start;
                let acc: Vec<f64> = recs.iter().map(|r| r.plant.acc_s).collect();
                let psd = qc_stages::metrics::wk_rms_psd(&acc[start..], 1000.0);
                let time = qc_stages::metrics::wk_rms_time(&acc, start, 1000.0);
                let rel = (psd - time).abs() / psd.max(time);
                let tol = aw_methods_tolerance(n);
                let used = rel / tol;
                runs += 1;
                let at = format!(
                    "{} seed {seed}: {n} ticks, psd {psd:.5} time {time:.5}, |diff| {rel:.4} of tol {tol:.4} ({:.1} %)",
                    case.id(),
                    used * 100.0
                );
                if used > file_worst.0 {
                    file_worst = (used, at.clone());
                }
                if used > worst {
                    worst = used;
                    worst_at = at;
                }
                let _ = scn;
            }
        }
        if !file_worst.1.is_empty() {
            println!("{}", file_worst.1);
        }
    }
    println!(
        "{runs} runs; the worst used {:.1} % of its tolerance: {worst_at}",
        worst * 100.0
    );
    Ok(())
}
