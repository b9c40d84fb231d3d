//! `examples/inprocess.rs` (the library used without the CLI) prints the same metrics as
//! `bench run --in-process --json` for the same scenario, bit for bit.

#[path = "../../examples/inprocess.rs"]
mod inprocess;

use crate::common::bench;

#[test]
fn example_prints_the_metrics_of_bench_run_in_process() {
    let scn = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/osmc_road_b.toml");
    let printed = inprocess::report(&inprocess::run(scn).unwrap());

    let mut cmd = bench();
    cmd.args(["run", scn, "--in-process", "--json", "--no-record"]);
    let json = crate::common::json_of(cmd);
    let json = json.as_object().unwrap();

    let mut compared = 0;
    for line in printed.lines() {
        let (key, value) = line.split_once(' ').unwrap();
        let want = json
            .get(key)
            .unwrap_or_else(|| panic!("bench's JSON has no {key}"));
        match want {
            serde_json::Value::String(s) => assert_eq!(value, s, "{key}"),
            v => {
                let w = v.as_f64().unwrap();
                let got: f64 = value.parse().unwrap();
                assert_eq!(got.to_bits(), w.to_bits(), "{key}: {got} against {w}");
            }
        }
        compared += 1;
    }
    // Every metric of bench's JSON is printed (the rest names the run: mode, scenario, seed).
    let extra: Vec<&String> = json
        .keys()
        .filter(|k| !["mode", "scenario", "seed", "log"].contains(&k.as_str()))
        .filter(|k| {
            !printed
                .lines()
                .any(|l| l.split(' ').next() == Some(k.as_str()))
        })
        .collect();
    assert!(extra.is_empty(), "not printed by the example: {extra:?}");
    assert_eq!(compared, 19, "{printed}");
}
