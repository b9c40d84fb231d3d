//! The live server with a real client of the Foxglove WebSocket protocol (`tests/live_client.py`,
//! PyPI `websockets`, independent of the bench's code): a short realtime run served with
//! `--live` on a free loopback port (port 0, the bench prints the one it got) is received
//! complete and equal to its log; a viewer that never reads does not slow the ring, the run
//! gives the same physics as in process and a complete log, and the viewer's losses are
//! counted for it; `bench play` serves a log's messages at its log times.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::mpsc;

use crate::common::{assert_clean, iox_base, serial, tmpdir, BenchRun};

const SCENARIO: &str = "scenarios/osmc_road_b.toml";
/// 1 s of d_s0 phase that ends at its time limit (the scenario's stop rule, which fires earlier
/// on most seeds, is set out of reach so the length is fixed) and 2 s active: 3000 ticks, 3 s
/// of realtime.
const SHORT: [&str; 6] = [
    "--set",
    "duration=2.0",
    "--set",
    "estimator.max_time=1.0",
    "--set",
    "estimator.stop=\"none\"",
];

fn client() -> Command {
    let mut c = Command::new("python3");
    c.arg("tests/live_client.py");
    c
}

/// Reads the bench's stderr until it says where it serves; the rest of stderr is collected on
/// a thread (so the bench never blocks on a full pipe) and returned by the receiver.
fn served_addr(stderr: ChildStderr) -> (String, mpsc::Receiver<String>) {
    let (addr_tx, addr_rx) = mpsc::channel();
    let (all_tx, all_rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut all = String::new();
        let mut addr_tx = Some(addr_tx);
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.split("live: serving ws://").nth(1) {
                if let Some(tx) = addr_tx.take() {
                    let _ = tx.send(rest.split_whitespace().next().unwrap_or("").to_string());
                }
            }
            all.push_str(&line);
            all.push('\n');
        }
        drop(addr_tx);
        let _ = all_tx.send(all);
    });
    let addr = addr_rx
        .recv()
        .unwrap_or_else(|_| panic!("the bench did not say where it serves: {:?}", all_rx.recv()));
    (addr, all_rx)
}

/// The short realtime run (`--json`, logged to `out`) served on a free loopback port, waiting
/// for a viewer: the bench, the address it serves, its stderr to come.
fn start_served_run(out: &Path, base: &Path) -> (Bench, String, mpsc::Receiver<String>) {
    let mut args = vec!["run", SCENARIO, "--pace", "realtime", "--json"];
    args.extend_from_slice(&SHORT);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    args.extend_from_slice(&["--live", "127.0.0.1:0", "--live-wait"]);
    let mut bench = start_bench(&args, base);
    let (addr, stderr) = served_addr(bench.stderr.take().unwrap());
    (bench, addr, stderr)
}

/// A bench process of a test, killed and reaped when the test ends before it was waited for (a
/// failed assertion), so that a run waiting for a viewer that never came is not left behind.
struct Bench(Child);

impl std::ops::Deref for Bench {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Bench {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Bench {
    fn drop(&mut self) {
        // Nothing happens to a child that has been waited for (std keeps its status).
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn start_bench(args: &[&str], base: &Path) -> Bench {
    Bench(
        crate::common::bench()
            .args(args)
            .env("QCB_IOX_BASE", base)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

fn finish_bench(mut child: Bench, stderr: mpsc::Receiver<String>) -> BenchRun {
    let pid = child.id();
    let mut stdout = String::new();
    std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    let st = child.wait().unwrap();
    BenchRun {
        code: st.code().unwrap_or(-1),
        stdout,
        stderr: stderr.recv().unwrap_or_default(),
        pid,
        took: std::time::Duration::ZERO,
    }
}

/// The independent client receiving what is served on `addr` into `got`, once it has
/// subscribed.
fn start_viewer(addr: &str, got: &Path) -> Child {
    let mut viewer = client()
        .args(["receive", &format!("ws://{addr}"), got.to_str().unwrap()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(&mut viewer, "subscribed");
    viewer
}

/// The independent client receives the whole run served on `addr` into `got`; the run and the
/// client succeed and the run leaves nothing behind.
fn receive_whole_run(
    bench: Bench,
    addr: &str,
    stderr: mpsc::Receiver<String>,
    got: &Path,
    base: &Path,
) -> BenchRun {
    let mut viewer = start_viewer(addr, got);
    let r = finish_bench(bench, stderr);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(viewer.wait().unwrap().success(), "the client failed");
    assert_clean(&r, base);
    r
}

/// The independent client's check of what a viewer received (`got`) against the log: it must
/// pass; returns its report.
fn check_received(got: &Path, log: &Path, extra: &[&str]) -> String {
    let check = client()
        .args(["check", got.to_str().unwrap(), log.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&check.stdout).into_owned();
    assert!(
        check.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    text
}

fn wait_line(child: &mut Child, want: &str) {
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line.trim(), want, "the client said {line:?}");
}

#[test]
fn a_viewer_receives_every_channel_of_a_realtime_run_equal_to_its_log() {
    let _g = serial();
    let dir = tmpdir("live-recv");
    let base = iox_base("lv1");
    let out = dir.join("run");
    let (bench, addr, stderr) = start_served_run(&out, &base);
    eprintln!("live server on {addr}");
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
    let got = dir.join("received.json");
    let r = receive_whole_run(bench, &addr, stderr, &got, &base);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(j["ticks"], 3000);
    let v = &j["live"]["viewers"][0];
    eprintln!("bench's count for the viewer: {v}");
    assert_eq!(j["live"]["handover_dropped"], 0);
    let log = out.join("run.mcap");
    let text = check_received(&got, &log, &[]);
    eprintln!("{text}");
    for t in [
        "/plant",
        "/meas",
        "/estimate",
        "/command",
        "/timing",
        "/summary",
    ] {
        assert!(text.contains(&format!("{t}: received")), "{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_viewer_that_never_reads_changes_nothing_but_its_own_count() {
    let _g = serial();
    let dir = tmpdir("live-stall");
    let base = iox_base("lv2");
    let out = dir.join("run");
    let (bench, addr, stderr) = start_served_run(&out, &base);
    let (host, port) = addr.rsplit_once(':').unwrap();
    let mut stall = client()
        .args(["stall", host, port])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_line(&mut stall, "subscribed");
    let r = finish_bench(bench, stderr);
    // The client has not read a byte since it subscribed; now let it go.
    stall.stdin.take().unwrap().write_all(b"").unwrap();
    assert!(stall.wait().unwrap().success());
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_clean(&r, &base);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(j["ticks"], 3000);
    // The viewer fell behind and lost messages, counted for it; the ring did not wait for it.
    let v = &j["live"]["viewers"][0];
    eprintln!("bench's count for the stalled viewer: {v}");
    assert!(v["dropped"].as_u64().unwrap() > 1000, "{v}");
    assert!(v["sent"].as_u64().unwrap() < 6 * 3000, "{v}");
    assert!(r.stderr.contains("dropped"), "{}", r.stderr);
    // The log is complete (the independent reader) ...
    let log = out.join("run.mcap");
    let chk = Command::new("python3")
        .args([
            "tests/check_mcap.py",
            log.to_str().unwrap(),
            "--ticks",
            "3000",
        ])
        .output()
        .unwrap();
    assert!(
        chk.status.success(),
        "{}{}",
        String::from_utf8_lossy(&chk.stdout),
        String::from_utf8_lossy(&chk.stderr)
    );
    // ... and holds the same physics as the same scenario run in process.
    let inproc = dir.join("inproc");
    let mut a = vec!["run", SCENARIO, "--in-process", "--json"];
    a.extend_from_slice(&SHORT);
    a.extend_from_slice(&["--out", inproc.to_str().unwrap()]);
    let o = crate::common::bench().args(&a).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cmp = crate::common::bench()
        .args([
            "compare",
            log.to_str().unwrap(),
            inproc.join("run.mcap").to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        cmp.status.success(),
        "{}",
        String::from_utf8_lossy(&cmp.stderr)
    );
    let c: serde_json::Value = serde_json::from_slice(&cmp.stdout).unwrap();
    assert!(c["first_physics_difference"].is_null(), "{c}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A short run with two signal faults whose windows overlap (two `/fault` messages a tick):
/// no d_s0 phase, 0.5 s of control (the shortest scored window is 0.422 s), 500 ticks.
const FAULTED: &str = r#"name = "live_faults"
duration = 0.5
[controller]
kind = "osmc"
[[faults]]
channel = "meas.y2"
kind = "stuck"
from_tick = 150
to_tick = 250
[[faults]]
channel = "cmd.fa"
kind = "scale"
gain = 0.5
from_tick = 200
to_tick = 300
"#;

#[test]
fn a_faulted_runs_viewer_gets_the_fault_channel_equal_to_its_log() {
    let _g = serial();
    let dir = tmpdir("live-fault");
    let base = iox_base("lvf");
    let scn = dir.join("faulted.toml");
    std::fs::write(&scn, FAULTED).unwrap();
    let out = dir.join("run");
    let args = [
        "run",
        scn.to_str().unwrap(),
        "--pace",
        "realtime",
        "--json",
        "--out",
        out.to_str().unwrap(),
        "--live",
        "127.0.0.1:0",
        "--live-wait",
    ];
    let mut bench = start_bench(&args, &base);
    let (addr, stderr) = served_addr(bench.stderr.take().unwrap());
    let got = dir.join("received.json");
    let r = receive_whole_run(bench, &addr, stderr, &got, &base);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(j["ticks"], 500);
    assert_eq!(j["live"]["handover_dropped"], 0);
    // The advertised channels are the log's, /fault (id 7) among them, and every message of
    // every channel came, with the log's bytes at the log's times.
    let received: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&got).unwrap()).unwrap();
    let fault = received["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/fault")
        .expect("/fault advertised");
    assert_eq!(fault["id"], 7);
    let log = out.join("run.mcap");
    let text = check_received(&got, &log, &["--min-fraction", "1.0"]);
    // y2 stuck for 100 ticks (the first sample of the window may equal the held one) and the
    // command halved for 100 ticks (where it is not 0).
    let n: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("/fault: received "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no /fault line: {text}"));
    assert!((100..=200).contains(&n), "{n} /fault messages: {text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn play_serves_a_log_at_its_log_times_to_a_real_client() {
    let dir = tmpdir("live-play");
    let out = dir.join("run");
    let mut a = vec!["run", SCENARIO, "--in-process", "--json"];
    a.extend_from_slice(&SHORT);
    a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = crate::common::bench().args(&a).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = out.join("run.mcap");
    // 3000 ticks at 4x: 0.75 s of playback.
    let mut play = Bench(
        crate::common::bench()
            .args([
                "play",
                log.to_str().unwrap(),
                "--rate",
                "4",
                "--live",
                "127.0.0.1:0",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let (addr, stderr) = served_addr(play.stderr.take().unwrap());
    let got = dir.join("received.json");
    let mut viewer = start_viewer(&addr, &got);
    let t0 = std::time::Instant::now();
    let st = play.wait().unwrap();
    let took = t0.elapsed();
    let err = stderr.recv().unwrap_or_default();
    assert!(st.success(), "{err}");
    assert!(viewer.wait().unwrap().success());
    assert!(err.contains("play: 3000 ticks"), "{err}");
    // Paced by the log times: 3 s of log at 4x is not played in much less than 0.75 s.
    assert!(took.as_secs_f64() > 0.7, "played in {took:?}");
    check_received(&got, &log, &["--min-fraction", "1.0"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn live_input_errors_are_named() {
    let o = crate::common::bench()
        .args(["run", SCENARIO, "--in-process", "--live"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--live serves a multi-process run"));
    let o = crate::common::bench()
        .args(["play", "/nonexistent/run.mcap"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/run.mcap"));
    let o = crate::common::bench()
        .args(["play", "Cargo.toml", "--rate", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--rate 0"));
}

/// Ctrl-C while `--live-wait` waits for a viewer: exit 1 with the reason, and the log is closed
/// (a valid MCAP file whose summary says why no tick ran), not left as a bare header.
#[test]
fn ctrl_c_while_waiting_for_a_viewer_closes_the_log_and_says_why() {
    let _g = serial();
    let base = iox_base("lwait");
    let out = tmpdir("live-wait");
    let mut args = vec![
        "run",
        SCENARIO,
        "--live",
        "127.0.0.1:0",
        "--live-wait",
        "--out",
    ];
    let out_s = out.to_str().unwrap().to_string();
    args.push(&out_s);
    let mut child = start_bench(&args, &base);
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = String::new();
    for line in lines.by_ref().map_while(Result::ok) {
        seen.push_str(&line);
        seen.push('\n');
        if line.contains("waiting for a viewer") {
            break;
        }
    }
    assert!(seen.contains("waiting for a viewer"), "{seen}");
    // SAFETY: a signal to the child we started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let code = child.wait().unwrap().code();
    let stderr = format!("{seen}{}", rest.join("\n"));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("interrupted while waiting for a live viewer"),
        "{stderr}"
    );
    let info = crate::common::bench()
        .arg("info")
        .arg(out.join("run.mcap"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&info.stderr)
    );
    assert!(text.contains("/summary"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&base);
}
