//! The jobs of a run (its (case, seed) pairs), running them with the throughput they reach, and
//! assembling their results into the outcome (also what `--merge` does with the parts).

use super::*;
use qc_analysis::progress::Progress;

/// Everything a regression run produced.
pub struct Outcome {
    pub rows: Vec<Row>,
    pub results: Vec<CaseResult>,
}

/// How one seed of a case is run: its metrics as a JSON object, or why it gave none.
pub type RunFn = dyn Fn(&Case, u64) -> Result<Map<String, Value>, RunError> + Sync;

/// How one seed of a fault case is run (across the stage processes): how the run ended.
pub type FaultFn = dyn Fn(&Case, u64) -> FaultOutcome + Sync;

/// The jobs of a run: every (case index, seed), the cases in order, each case's seeds in order.
/// `--partition K/N` shares this list out ([`crate::partition`]).
pub fn jobs_of(cases: &[Case]) -> Vec<(usize, u64)> {
    cases
        .iter()
        .enumerate()
        .flat_map(|(i, c)| c.seeds.iter().map(move |&s| (i, s)))
        .collect()
}

/// What one job produced: a seed's metrics (or the error of its run, as the text the reports
/// show: a part file carries it to the merge), or how a fault case's seed ended.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobOutcome {
    Run(Result<Map<String, Value>, String>),
    Fault { observed: String, passed: bool },
}

/// One job's outcome and the wall time it took, s (for the JUnit results' timings; no report
/// shows it, so the reports stay the same bytes from run to run). This is what a part file
/// carries.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobResult {
    pub outcome: JobOutcome,
    pub seconds: f64,
}

/// Runs `f` and returns its value with the wall time it took, s.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t0 = std::time::Instant::now();
    let v = f();
    (v, t0.elapsed().as_secs_f64())
}

/// The description of a run that its part files must share (their fingerprint): every case's
/// id, file and seeds and the scenario as resolved (so `--set`, `--seeds` and the files' text
/// all count).
pub fn describe(cases: &[Case]) -> String {
    let mut s = String::new();
    for c in cases {
        s.push_str(&format!(
            "case {}\nfile {}\nseeds {:?}\n{}\n",
            c.id(),
            c.file.display(),
            c.seeds,
            c.scenario.to_toml_string()
        ));
    }
    s
}

/// How fast the in-process runs went: `runs` seeds in `cpu` seconds of the process's CPU time
/// (`wall` seconds of wall time on `workers` threads). Per core is per CPU second, so the figure
/// holds on a machine shared with other work too.
#[derive(Debug, Clone, Copy)]
pub struct Throughput {
    pub runs: usize,
    pub cpu: f64,
    pub wall: f64,
    pub workers: usize,
    /// Simulated seconds over those runs (ticks x 1 ms).
    pub simulated: f64,
}

impl Throughput {
    /// Runs per CPU second.
    pub fn per_core(&self) -> f64 {
        self.runs as f64 / self.cpu
    }
    /// One line for people. Rates only over a measurable time and simulated seconds (a run of
    /// one fault case has no in-process runs: it said `-0x real time per core`).
    pub fn line(&self) -> String {
        let head = format!(
            "throughput: {} in-process runs in {:.2} s of CPU ({:.2} s wall on {} thread(s))",
            self.runs, self.cpu, self.wall, self.workers
        );
        let rate = self.simulated / self.cpu;
        if self.runs == 0 || !(self.cpu > 0.0 && rate.is_finite() && rate > 0.0) {
            return format!("{head}: too little to measure a rate");
        }
        format!(
            "{head}: {:.1} runs/s per core, {rate:.0}x real time per core",
            self.per_core()
        )
    }
}

/// Runs the jobs `selected` (indices into `jobs`): the in-process ones on all cores with `run`,
/// then the fault cases one at a time with `run_fault` (each spawns four processes). Returns
/// their results in the order of `selected`, and the throughput of the in-process runs.
pub fn run_jobs(
    cases: &[Case],
    jobs: &[(usize, u64)],
    selected: &[usize],
    run: &RunFn,
    run_fault: &FaultFn,
    progress: &dyn Progress,
) -> (Vec<JobResult>, Throughput) {
    let is_fault = |j: usize| cases[jobs[j].0].scenario.fault.is_some();
    let plain: Vec<usize> = selected.iter().copied().filter(|&j| !is_fault(j)).collect();
    let faults: Vec<usize> = selected.iter().copied().filter(|&j| is_fault(j)).collect();
    progress.start(selected.len() as u64);
    let (t0, c0) = (std::time::Instant::now(), qc_rt::process_cpu_seconds());
    let out = parallel_map(&plain, |&j| {
        let (i, seed) = jobs[j];
        let r = timed(|| run(&cases[i], seed).map_err(|e| e.to_string()));
        progress.step();
        r
    });
    let throughput = Throughput {
        runs: plain.len(),
        cpu: qc_rt::process_cpu_seconds() - c0,
        wall: t0.elapsed().as_secs_f64(),
        workers: qc_analysis::parallel::workers(plain.len()),
        simulated: out
            .iter()
            .filter_map(|(r, _)| r.as_ref().ok())
            .filter_map(|m| m.get("ticks").and_then(Value::as_f64))
            .sum::<f64>()
            * qc_stages::params::TAU,
    };
    let mut by_job: BTreeMap<usize, JobResult> = plain
        .iter()
        .zip(out)
        .map(|(&j, (r, seconds))| {
            let outcome = JobOutcome::Run(r);
            (j, JobResult { outcome, seconds })
        })
        .collect();
    for &j in &faults {
        let (i, seed) = jobs[j];
        let (outcome, seconds) = timed(|| run_fault(&cases[i], seed));
        let (observed, passed) = match &cases[i].scenario.fault {
            Some(f) => fault_verdict(f, &outcome),
            None => unreachable!("a fault job's case has [fault]"),
        };
        let outcome = JobOutcome::Fault { observed, passed };
        by_job.insert(j, JobResult { outcome, seconds });
        progress.step();
    }
    progress.done();
    let results = selected.iter().filter_map(|j| by_job.remove(j)).collect();
    (results, throughput)
}

/// The outcome of a run from every job's result (`results[j]` is job `jobs[j]`'s): the cases'
/// results and the evaluated rows.
pub fn assemble(
    cases: Vec<Case>,
    jobs: &[(usize, u64)],
    results: Vec<JobResult>,
    baseline: &Baseline,
) -> Outcome {
    let mut results_by_case: Vec<CaseResult> = cases
        .into_iter()
        .map(|c| CaseResult {
            case: c,
            runs: Vec::new(),
            faults: Vec::new(),
            seconds: Vec::new(),
        })
        .collect();
    for (&(i, seed), r) in jobs.iter().zip(results) {
        let case = &mut results_by_case[i];
        case.seconds.push(r.seconds);
        match r.outcome {
            JobOutcome::Run(r) => case.runs.push(r),
            JobOutcome::Fault { observed, passed } => case.faults.push(FaultRun {
                seed,
                observed,
                passed,
            }),
        }
    }
    let rows = evaluate(&results_by_case, baseline);
    Outcome {
        rows,
        results: results_by_case,
    }
}

/// Runs every job of the cases and evaluates them (the unpartitioned run).
pub fn run_all(
    cases: Vec<Case>,
    baseline: &Baseline,
    run: &RunFn,
    run_fault: &FaultFn,
    progress: &dyn Progress,
) -> (Outcome, Throughput) {
    let jobs = jobs_of(&cases);
    let all: Vec<usize> = (0..jobs.len()).collect();
    let (results, t) = run_jobs(&cases, &jobs, &all, run, run_fault, progress);
    (assemble(cases, &jobs, results, baseline), t)
}
