//! Issue 35, "Nothing wrong scores as right, part two": what the bench refuses so that a ride
//! that never happened, a damaged log or a planted file never passes for a good run. Each test
//! is a probe of the issue that exited 0 before.

use crate::common::{bench, iox_base, run_in_base, serial, tmpdir};
use std::path::Path;
use std::process::Stdio;

fn run(args: &[&str]) -> crate::common::BenchRun {
    let mut c = bench();
    c.args(args);
    run_in_base(c, &iox_base("trust"))
}

/// `bench export LOG --out OUT`.
fn export(log: &Path, out: &Path) -> crate::common::BenchRun {
    run(&[
        "export",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A car that stands still scores nothing: every physical input has physical bounds.
#[test]
fn physical_inputs_out_of_their_bounds_are_refused_naming_the_key() {
    for (set, key) in [
        ("road.speed=1e-300", "road.speed"),
        ("road.speed=0.1", "road.speed"),
        ("road.speed=1000", "road.speed"),
        ("road.alpha=1e-9", "road.alpha"),
        ("plant.mu=1e300", "plant.mu"),
        ("plant.kt=1", "plant.kt"),
        ("plant.k1s=1e-3", "plant.k1s"),
        ("plant.fa_max=1e300", "plant.fa_max"),
        ("controller.fa_max=0", "controller.fa_max"),
        ("sensor.r1=1e-300", "sensor.r1"),
        ("sensor.r2=1e300", "sensor.r2"),
        ("plant.ds0=-1e-9", "plant.ds0"),
    ] {
        let r = run(&[
            "run",
            "scenarios/osmc_road_b.toml",
            "--in-process",
            "--no-record",
            "--set",
            set,
        ]);
        assert_eq!(r.code, 2, "{set}: {}", r.stderr);
        assert!(
            r.stderr
                .contains(&format!("scenarios/osmc_road_b.toml: {key}: ")),
            "{set}: {}",
            r.stderr
        );
        assert_eq!(r.stderr.trim().lines().count(), 1, "{set}: {}", r.stderr);
    }
    // The slowest and fastest speeds that are allowed run.
    for speed in ["0.177", "100"] {
        let r = run(&[
            "run",
            "scenarios/passive_road_b.toml",
            "--in-process",
            "--no-record",
            "--set",
            &format!("road.speed={speed}"),
            "--set",
            "duration=1",
        ]);
        assert_eq!(r.code, 0, "road.speed={speed}: {}", r.stderr);
    }
}

/// A scored window too short for the PSD is an error naming it, for `bench run` (exit 1: the
/// run is what failed) and for `regress` (an ERROR row).
#[test]
fn a_window_too_short_for_the_psd_is_an_error() {
    let r = run(&[
        "run",
        "scenarios/passive_road_b.toml",
        "--in-process",
        "--no-record",
        "--set",
        "duration=0.2",
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("200 ticks") && r.stderr.contains("too short for the PSD"),
        "{}",
        r.stderr
    );
    let reports = tmpdir("trust-regress-short");
    let r = run(&[
        "regress",
        "scenarios/passive_road_b.toml",
        "--set",
        "duration=0.2",
        "--reports",
        reports.to_str().unwrap(),
        "--baseline",
        reports.join("none.json").to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1, "{}{}", r.stdout, r.stderr);
    let md = std::fs::read_to_string(reports.join("regress.md")).unwrap();
    assert!(
        md.contains("ERROR") && md.contains("too short for the PSD"),
        "{md}"
    );
}

/// Two runs into one `--out`: the second is refused while the first holds the folder (exit 2,
/// naming the folder and the first run's pid); the first's log stays whole. Both exited 0 and
/// left a log whose attachment CRC failed.
#[test]
fn a_run_folder_in_use_is_refused() {
    let _g = serial();
    let out = tmpdir("trust-lock");
    let base = iox_base("trust-lock");
    let mut first = bench()
        .args([
            "run",
            "scenarios/passive_road_b.toml",
            "--pace",
            "realtime",
            "--set",
            "duration=3",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("QCB_IOX_BASE", &base)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join(".qcbench.lock");
    let want = format!("pid {}", first.id());
    // The first run names itself in the lock file as soon as it holds the folder.
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.starts_with(&want)) {
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first run ended early"
        );
        std::thread::yield_now();
    }
    let resolved = std::fs::read_to_string(out.join("scenario.resolved.toml")).ok();
    let second = run(&[
        "run",
        "scenarios/osmc_road_b.toml",
        "--in-process",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(second.code, 2, "{}", second.stderr);
    assert!(
        second.stderr.contains(out.to_str().unwrap()) && second.stderr.contains(&want),
        "{}",
        second.stderr
    );
    assert!(first.wait().unwrap().success());
    if let Some(r) = resolved {
        assert_eq!(
            std::fs::read_to_string(out.join("scenario.resolved.toml")).unwrap(),
            r,
            "the second run overwrote the first's resolved scenario"
        );
    }
    let log = out.join("run.mcap");
    let s = run(&["score", log.to_str().unwrap()]);
    assert_eq!(s.code, 0, "{}", s.stderr);
    // Free again: a third run into the folder works.
    let third = run(&[
        "run",
        "scenarios/passive_road_b.toml",
        "--in-process",
        "--set",
        "duration=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(third.code, 0, "{}", third.stderr);
    let _ = Path::new(&out);
}

/// A faulted run keeps its faults after the run: `bench replay` re-applies them (it failed at
/// the fault window's first tick) and `bench export` writes its `/fault` messages (it wrote no
/// file for them); an export refuses a file as `--out` (exit 2, was 1) and a folder with
/// another run's export (it mixed them with exit 0).
#[test]
fn a_faulted_runs_replay_and_export_keep_its_faults() {
    let dir = tmpdir("trust-faulted");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (out, seed) in [(&a, "1"), (&b, "2")] {
        let r = run(&[
            "run",
            "scenarios/faults/y2_stuck_control.toml",
            "--in-process",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    let log = a.join("run.mcap");
    let r = run(&["replay", log.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("bit for bit"), "{}", r.stdout);
    let r = run(&[
        "replay",
        log.to_str().unwrap(),
        "--stages",
        "estimator,controller",
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    // The export, with the fault's messages.
    let exp = dir.join("export");
    let r = export(&log, &exp);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let faults = std::fs::read_to_string(exp.join("fault.csv")).unwrap();
    let lines: Vec<&str> = faults.lines().collect();
    assert_eq!(lines[0], "log_time_ns,tick,fault,channel,kind,before,after");
    assert!(lines.len() > 100, "{} rows", lines.len());
    assert!(lines[1].contains(",0,meas.y2,stuck,"), "{}", lines[1]);
    // The same log again into its folder: fine; another run's into it: refused.
    let r = export(&log, &exp);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let other = b.join("run.mcap");
    let r = export(&other, &exp);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("holds the export of another run"),
        "{}",
        r.stderr
    );
    // A file as --out.
    let file = dir.join("file.txt");
    std::fs::write(&file, "x").unwrap();
    let r = export(&log, &file);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    // A link planted in an export's folder is not written through.
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let planted = dir.join("planted");
    std::fs::create_dir(&planted).unwrap();
    std::os::unix::fs::symlink(&victim, planted.join("plant.csv")).unwrap();
    let r = export(&log, &planted);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
}

/// `bench export` of a failed run's log says it is one (it exited 0 without a word).
#[test]
fn the_export_of_a_failed_runs_log_warns() {
    let _g = serial();
    let dir = tmpdir("trust-failed-export");
    let out = dir.join("run");
    let r = run(&[
        "run",
        "scenarios/fault_estimator_exit.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("stage estimator (qc-estimator) exited with status 3 at tick 1000"),
        "the run failed for another reason: {}",
        r.stderr
    );
    let log = out.join("run.mcap");
    let r = run(&["export", log.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("warning") && r.stderr.contains("not a complete run"),
        "{}",
        r.stderr
    );
}

/// A FIFO as the scenario blocked for ever; a name with control characters reached the
/// terminal and split `regress.md`'s tables.
#[test]
fn non_regular_files_and_control_characters_are_refused() {
    let dir = tmpdir("trust-fifo");
    let fifo = dir.join("scn.toml");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo on a NUL-terminated path in a private folder.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let r = run(&["run", fifo.to_str().unwrap(), "--in-process", "--no-record"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("a FIFO, not a regular file"),
        "{}",
        r.stderr
    );
    // TOML's escapes of ESC [2J, ^A and a line break.
    for name in [r#""a\u001B[2Jb""#, r#""a\u0001b""#, r#""a\nb""#] {
        let f = dir.join("named.toml");
        std::fs::write(&f, format!("name = {name}\nduration = 1.0\n")).unwrap();
        let r = run(&["run", f.to_str().unwrap(), "--in-process", "--no-record"]);
        assert_eq!(r.code, 2, "{name:?}: {}", r.stderr);
        assert!(r.stderr.contains("control character"), "{}", r.stderr);
        assert!(
            !r.stderr.contains('\u{1b}') && !r.stderr.contains('\u{1}'),
            "{:?}",
            r.stderr
        );
    }
}
