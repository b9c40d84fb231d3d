//! The step loop allocates nothing: a counting global allocator around a whole run of the four
//! stages (the thesis's filters: OSMC with the d_s0 phase, and IOSMC), after start-up; with signal faults of every kind
//! on the wires too (their state is allocated when the chain is built); with the exact estimator
//! (its d_s0 phase, its sd rule and its active phase) on both road forms.

use qc_scenario::Scenario;

// Counted per thread: the test harness's own threads may allocate while the loop runs.
#[global_allocator]
static GLOBAL: qc_alloc_count::Counting = qc_alloc_count::Counting;

fn allocs() -> u64 {
    qc_alloc_count::thread_allocations().expect("the counting allocator is installed")
}

#[test]
fn the_step_loop_does_not_allocate() {
    const FAULTS: &str = "\
[[faults]]\nchannel = \"meas.y1\"\nkind = \"noise\"\nsd = 0.5\nfrom = 0.2\nto = 0.6\n\
[[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.3\nto = 0.5\n\
[[faults]]\nchannel = \"estimate.x2\"\nkind = \"delay\"\nticks = 5\nfrom = 0.4\nto = 1.4\n\
[[faults]]\nchannel = \"estimate.x4\"\nkind = \"dropout\"\nfrom = 0.7\nto = 0.8\n\
[[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5\nfrom = 0.2\nto = 1.5\n";
    const EXACT: &str = "kind = \"exact\"\nstop_rel_sd = 1e-9\n";
    const THESIS_ROAD: &str = "[road]\nform = \"thesis\"\n";
    const THESIS: &str = "kind = \"thesis\"\n";
    for (kind, estimator, more) in [
        ("osmc", THESIS, ""),
        ("iosmc", THESIS, ""),
        ("passive", THESIS, ""),
        ("osmc", THESIS, FAULTS),
        ("osmc", EXACT, ""),
        ("osmc", EXACT, THESIS_ROAD),
    ] {
        let text = format!("duration = 1.0\n[estimator]\nds0_phase = true\nmax_time = 1.0\n{estimator}[controller]\nkind = \"{kind}\"\n{more}");
        let scn = Scenario::from_toml_str(&text, "t").unwrap();
        let mut chain = scn.chain();
        let mut end = scn.run_end();
        let mut sum = 0.0;
        let before = allocs();
        let mut k = 0;
        loop {
            let r = chain.tick(k);
            sum += r.plant.acc_s;
            if end.is_last(k, r.cmd.active) {
                break;
            }
            k += 1;
        }
        let after = allocs();
        assert!(sum.is_finite());
        assert_eq!(k + 1, 2000);
        assert_eq!(
            after - before,
            0,
            "{kind}: {} allocations in the step loop",
            after - before
        );
    }
}
