//! `bench tune`: a two-parameter toy case with a known optimum (the linear controller's force
//! RMS is 0 exactly at zero gains), the determinism of the search, the held-out report and the
//! errors of bad arguments.

use crate::common::{bench, tmpdir};
use std::path::Path;

const TOY: &str = r#"
name = "tune_toy"
duration = 0.5

[road]
class = "B"

[controller]
kind = "linear"

[controller.linear]
k = [0.0, 6000.0, 0.0, 900.0]
"#;

const RANGE_K1: f64 = 40000.0; // k[1] in -20000..20000
const RANGE_K3: f64 = 6000.0; // k[3] in -3000..3000

fn toy(dir: &Path) -> std::path::PathBuf {
    let f = dir.join("toy.toml");
    std::fs::write(&f, TOY).unwrap();
    f
}

const TOY_ARGS: [&str; 12] = [
    "--param",
    "controller.linear.k[1]=-20000..20000",
    "--param",
    "controller.linear.k[3]=-3000..3000",
    "--objective",
    "force_rms_n",
    "--train-seeds",
    "1..2",
    "--test-seeds",
    "3..5",
    "--budget",
    "60",
];

fn tune(file: &Path, out: &Path, args: &[&str]) -> std::process::Output {
    bench()
        .arg("tune")
        .arg(file)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The toy's arguments with the flag `flag`'s value replaced (or the pair added).
fn toy_args_with<'a>(flag: &'a str, value: &'a str) -> Vec<&'a str> {
    let mut v: Vec<&str> = TOY_ARGS.to_vec();
    match v.iter().position(|a| *a == flag) {
        Some(i) if flag != "--param" => v[i + 1] = value,
        _ => v.extend([flag, value]),
    }
    v
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn finds_the_known_optimum_deterministically_and_proves_it_on_held_out_seeds() {
    let dir = tmpdir("tune-toy");
    let file = toy(&dir);
    let a = dir.join("out");
    let mut first = Vec::new();
    for pass in 0..2 {
        let o = tune(&file, &a, &TOY_ARGS);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // The same arguments give the same search, point for point, and the same files.
        let files: Vec<String> = ["tune.json", "tune.md", "tuned.toml", "convergence.svg"]
            .iter()
            .map(|f| std::fs::read_to_string(a.join(f)).unwrap())
            .collect();
        if pass == 0 {
            first = files;
        } else {
            assert!(
                first == files,
                "a second search with the same arguments differs"
            );
        }
    }
    let ja = json(&a.join("tune.json"));
    // The optimum: force RMS 0 at k = 0. Stated tolerance: each gain within 1 % of its range,
    // and the force RMS under 1 % of the start's.
    let k1 = ja["tuned"]["params"]["controller.linear.k[1]"]
        .as_f64()
        .unwrap();
    let k3 = ja["tuned"]["params"]["controller.linear.k[3]"]
        .as_f64()
        .unwrap();
    assert!(k1.abs() < 0.01 * RANGE_K1, "k[1] = {k1}");
    assert!(k3.abs() < 0.01 * RANGE_K3, "k[3] = {k3}");
    let start = ja["start"]["objective"].as_f64().unwrap();
    let tuned = ja["tuned"]["objective"].as_f64().unwrap();
    assert!(start > 0.0 && tuned < 0.01 * start, "{start} -> {tuned}");
    // Held out: the tuned gains beat the start on every test seed, and the report says so.
    assert_eq!(ja["held_out"]["verdict"], "Holds");
    assert!(ja["held_out"]["ratio"]["ci95_hi"].as_f64().unwrap() < 1.0);
    let md = std::fs::read_to_string(a.join("tune.md")).unwrap();
    assert!(md.contains("The gain holds on the held-out seeds"), "{md}");
    assert!(a.join("convergence.svg").exists());
    // bench run takes the tuned scenario as it is, and gets the tuned objective on seed 1.
    let run = crate::common::json_of({
        let mut c = bench();
        c.args(["run", "--in-process", "--json"])
            .arg(a.join("tuned.toml"));
        c
    });
    let force = run["force_rms_n"]
        .as_f64()
        .or(run["metrics"]["force_rms_n"].as_f64());
    assert!(force.unwrap() < 0.01 * start, "{run}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_are_one_line_errors_with_exit_2() {
    let dir = tmpdir("tune-errors");
    let file = toy(&dir);
    let out = dir.join("out");
    let cases = [
        ("--param", "controller.nope=0..1", "nope"),
        ("--param", "estimator.max_time=0..5", "estimator.max_time"),
        ("--objective", "comfort", "not a metric"),
        ("--test-seeds", "2..4", "overlap"),
        ("--budget", "0", "--budget 0"),
        ("--constraint", "accel_rms<1", "--constraint"),
        // Issue 35: did nothing, failed mid-search with exit 1, or showed LO = NaN.
        ("--param", "seed=1..100", "cannot be tuned"),
        ("--param", "duration=0.5..2", "cannot be tuned"),
        (
            "--param",
            "controller.osmc.U=-1e308..1e308",
            "wider than a finite number",
        ),
    ];
    for (flag, value, needle) in cases {
        let extra = toy_args_with(flag, value);
        let o = tune(&file, &out, &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
