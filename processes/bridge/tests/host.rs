//! What a `qc-bridge host` lets in, tried from this process with the bridge's own library:
//! a peer with no certificate gets no answer, a peer with the CA's client pair gets one; a
//! request for another stage or with the caller's `[stages]` is refused; a second request while
//! a session runs is refused as busy at once; every host answers `qc-bridge ping` (the bare
//! Zenoh ring), and holds each reply for its seeded delay under the test option
//! `--emulate-delay-us`. (The end-to-end runs are tests/it/remote.rs.)

use qc_bridge::link::{self, Side, Tls};
use qc_bridge::local::ask;
use qc_bridge::protocol::{self, OpenRequest};
use qc_stages::StageName;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn qc_bridge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_qc-bridge"))
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn certs(dir: &Path) -> PathBuf {
    let out = qc_bridge()
        .args(["certs", "--out"])
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.to_path_buf()
}

/// A host of the controller whose "bench" is `bench` (never a real stage here), and the lines
/// of its stderr as they come.
struct Host {
    child: Child,
    endpoint: String,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    _iox: tempfile::TempDir,
}

impl Host {
    fn start(certs: &Path, bench: &Path, sessions: Option<u64>) -> Host {
        Host::start_with(certs, bench, sessions, &[])
    }

    fn start_with(certs: &Path, bench: &Path, sessions: Option<u64>, extra: &[&str]) -> Host {
        let endpoint = format!("tls/127.0.0.1:{}", free_port());
        let iox = tempfile::Builder::new()
            .prefix("qcbh-")
            .tempdir_in("/tmp")
            .unwrap();
        let mut cmd = qc_bridge();
        cmd.args([
            "host",
            "--stage",
            "controller",
            "--listen",
            &endpoint,
            "--certs",
        ])
        .arg(certs)
        .arg("--bench")
        .arg(bench)
        .arg("--iox-base")
        .arg(iox.path())
        .args(extra)
        .stderr(Stdio::piped());
        if let Some(n) = sessions {
            cmd.args(["--sessions", &n.to_string()]);
        }
        let mut child = cmd.spawn().unwrap();
        let err = BufReader::new(child.stderr.take().unwrap());
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in err.lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let mut h = Host {
            child,
            endpoint,
            lines,
            seen: Vec::new(),
            _iox: iox,
        };
        h.wait_for("listening on");
        h
    }

    /// Waits (at most 15 s) for a line of the host's stderr that contains `pat`.
    fn wait_for(&mut self, pat: &str) {
        let until = Instant::now() + Duration::from_secs(15);
        while let Ok(l) = self
            .lines
            .recv_timeout(until.saturating_duration_since(Instant::now()))
        {
            let hit = l.contains(pat);
            self.seen.push(l);
            if hit {
                return;
            }
        }
        panic!("the host never said {pat:?}: {:?}", self.seen);
    }

    /// The last line seen that contains `pat`.
    fn line_with(&self, pat: &str) -> String {
        self.seen
            .iter()
            .rev()
            .find(|l| l.contains(pat))
            .cloned()
            .unwrap_or_default()
    }

    /// The host's stderr once it has ended (SIGKILL when `kill`, else by itself).
    fn end(mut self, kill: bool) -> String {
        if kill {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
        self.seen.extend(self.lines.iter());
        self.seen.join("\n")
    }
}

fn request(role: StageName, run_id: &str, scenario: &str) -> OpenRequest {
    OpenRequest {
        role,
        run_id: run_id.into(),
        input_timeout_ms: u64::MAX,
        scenario: scenario.into(),
    }
}

/// The answer to `req` from a session with `tls`, or why there was none.
fn ask_with(tls: &Tls, endpoint: &str, req: &OpenRequest) -> Result<String, String> {
    let session = link::open(Side::Connect, endpoint, tls)?;
    ask(&session, req, endpoint).map_err(|e| e.to_string())
}

#[test]
fn only_a_peer_with_a_certificate_of_the_hosts_ca_gets_an_answer() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let host = Host::start(&dir, Path::new("/bin/false"), None);
    // No client certificate: the host's CA only (this side would trust the host).
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{}\"]", host.endpoint)),
        ("listen/endpoints", "[]".into()),
        (
            "transport/link/tls/root_ca_certificate",
            format!("\"{}\"", dir.join("ca.pem").display()),
        ),
        ("connect/timeout_ms", "3000".into()),
        ("connect/exit_on_failure", "true".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    match zenoh::open(c).wait() {
        Err(_) => {} // no link: refused during the TLS handshake
        Ok(s) => {
            let replies = s
                .get(protocol::OPEN_KEY)
                .payload(request(StageName::Controller, "1-nocert", "").to_bytes())
                .timeout(Duration::from_secs(2))
                .wait()
                .unwrap();
            assert!(
                replies
                    .recv_timeout(Duration::from_secs(3))
                    .ok()
                    .flatten()
                    .is_none(),
                "a peer without a certificate got an answer"
            );
        }
    }
    // With the CA's client pair: an answer (a refusal: this host runs the controller).
    let tls = Tls::in_dir(&dir, Side::Connect).unwrap();
    let e = ask_with(
        &tls,
        &host.endpoint,
        &request(StageName::Sensor, "1-cert", ""),
    )
    .unwrap_err();
    assert!(
        e.contains("refused: this host runs the controller, not the sensor"),
        "{e}"
    );
    let err = host.end(true);
    assert!(!err.contains("1-nocert"), "{err}");
}

#[test]
fn the_callers_stages_table_is_refused_and_the_host_runs_its_own() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let host = Host::start(&dir, Path::new("/bin/false"), None);
    let tls = Tls::in_dir(&dir, Side::Connect).unwrap();
    let caller =
        "[controller]\nkind = \"osmc\"\n[stages]\ncontroller = { fmu = \"/any/file.fmu\" }\n";
    let e = ask_with(
        &tls,
        &host.endpoint,
        &request(StageName::Controller, "1-stages", caller),
    )
    .unwrap_err();
    assert!(
        e.contains("the request holds `stages`") && e.contains("runs its own stage"),
        "{e}"
    );
    host.end(true);
}

#[test]
fn a_second_request_while_a_session_runs_is_refused_as_busy_at_once() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    // A "stage" that never connects: the first session waits for it (bounded: 10 s).
    let stall = t.path().join("stall.sh");
    std::fs::write(&stall, "#!/bin/sh\nexec sleep 30\n").unwrap();
    std::fs::set_permissions(&stall, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    let mut host = Host::start(&dir, &stall, Some(1));
    let tls = Tls::in_dir(&dir, Side::Connect).unwrap();
    let part = "[controller]\nkind = \"osmc\"\n";
    // The first caller: its subscriber is declared before it asks, as the local half does.
    let first = {
        let (tls, ep) = (tls.clone(), host.endpoint.clone());
        std::thread::spawn(move || {
            let s = link::open(Side::Connect, &ep, &tls).unwrap();
            let _outputs = s
                .declare_subscriber(protocol::out_key("1-first"))
                .wait()
                .unwrap();
            ask(&s, &request(StageName::Controller, "1-first", part), &ep)
                .map_err(|e| e.to_string())
        })
    };
    host.wait_for("session controller (run 1-first");
    let t0 = Instant::now();
    let r = ask_with(
        &tls,
        &host.endpoint,
        &request(StageName::Controller, "1-second", part),
    );
    let took = t0.elapsed();
    assert!(matches!(&r, Err(e) if e.contains("refused: busy")), "{r:?}");
    // At once: the link's set-up and one round trip, not the first session's length.
    assert!(took < Duration::from_secs(3), "busy after {took:?}");
    // The first ends when its stage does not connect (bounded), the host after it.
    let r = first.join().unwrap();
    let failed = Instant::now();
    assert!(
        matches!(&r, Err(e) if e.contains("did not connect")),
        "{r:?}"
    );
    let err = host.end(false);
    // The failed session's stage is ended at once, not given the 10 s of a stopped one (the
    // host, which ends after its one session, refused every caller as busy meanwhile).
    let ended = failed.elapsed();
    assert!(
        ended < Duration::from_secs(5),
        "the host ended {ended:?} after the failure"
    );
    assert!(err.contains("refused a request: busy"), "{err}");
}

/// `qc-bridge ping` against `host`: its exit, stdout and round trips (ns).
fn ping(dir: &Path, host: &Host, out: &Path, count: u64, warmup: u64) -> (i32, String, Vec<u64>) {
    let o = qc_bridge()
        .args(["ping", "--connect", &host.endpoint, "--certs"])
        .arg(dir)
        .args([
            "--count",
            &count.to_string(),
            "--warmup",
            &warmup.to_string(),
        ])
        .args(["--period-us", "0", "--out"])
        .arg(out)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let rtts = std::fs::read(out)
        .unwrap_or_default()
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (o.status.code().unwrap_or(-1), text, rtts)
}

#[test]
fn the_bare_zenoh_ring_echoes_and_gives_every_round_trip() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let mut host = Host::start(&dir, Path::new("/bin/false"), None);
    let out = t.path().join("rtt");
    let (code, text, rtts) = ping(&dir, &host, &out, 50, 5);
    assert_eq!(code, 0, "{text}");
    assert_eq!(rtts.len(), 50, "{text}");
    // A round trip over TLS and loopback takes time, and less than the echo's timeout.
    assert!(
        rtts.iter().all(|&r| r > 1_000 && r < 10_000_000_000),
        "{rtts:?}"
    );
    assert!(
        text.contains("50 round trips of") && text.contains("p99.9"),
        "{text}"
    );
    // The host answered every ping, warm-up included, and saw the goodbye.
    host.wait_for("pings answered");
    let l = host.line_with("pings answered");
    assert!(l.contains("55 pings answered"), "{l}");
    host.end(true);
}

#[test]
fn the_emulated_delay_holds_each_reply_for_a_seeded_time_within_its_bounds() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let mut host = Host::start_with(
        &dir,
        Path::new("/bin/false"),
        None,
        &[
            "--emulate-delay-us",
            "300",
            "--emulate-jitter-us",
            "100",
            "--seed",
            "7",
        ],
    );
    assert!(
        host.line_with("listening on")
            .contains("TEST OPTION: each reply held 300 ± 100 µs (seed 7)"),
        "{:?}",
        host.seen
    );
    let out = t.path().join("rtt");
    let (code, text, rtts) = ping(&dir, &host, &out, 40, 0);
    assert_eq!(code, 0, "{text}");
    // On the pinging side's clock: no round trip is shorter than the shortest hold.
    assert!(rtts.iter().all(|&r| r >= 200_000), "{rtts:?}");
    // On the host's clock: 40 draws within 300 ± 100 µs, each held at least its draw.
    host.wait_for("emulated delay: ");
    let l = host.line_with("emulated delay: ");
    let nums: Vec<f64> = l
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|s| !s.is_empty() && s.contains('.'))
        .map(|s| s.parse().unwrap())
        .collect();
    assert!(l.contains("40 replies"), "{l}");
    let [drawn_lo, drawn_hi, held_lo, held_hi, _mean] = nums[..] else {
        panic!("{l}")
    };
    assert!(
        (200.0..=400.0).contains(&drawn_lo) && (200.0..=400.0).contains(&drawn_hi),
        "{l}"
    );
    assert!(drawn_hi > drawn_lo, "the draws vary: {l}");
    assert!(held_lo >= drawn_lo && held_hi >= drawn_hi, "{l}");
    host.end(true);
}

/// The bench beside this qc-bridge (`cargo test --workspace` builds both): the host's stages.
fn real_bench() -> PathBuf {
    let b = Path::new(env!("CARGO_BIN_EXE_qc-bridge")).with_file_name("bench");
    assert!(
        b.is_file(),
        "{} is missing: run the workspace's tests (cargo test --workspace), which build it",
        b.display()
    );
    b
}

/// A session with the host's real controller, driven from here as the local half would: the
/// subscriber of the outputs, the session's request, the publisher of the inputs.
struct Caller {
    outputs: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    inputs: zenoh::pubsub::Publisher<'static>,
    _session: zenoh::Session,
}

impl Caller {
    fn open(dir: &Path, host: &Host, run_id: &str, input_timeout_ms: u64) -> Caller {
        let tls = Tls::in_dir(dir, Side::Connect).unwrap();
        let session = link::open(Side::Connect, &host.endpoint, &tls).unwrap();
        let outputs = session
            .declare_subscriber(protocol::out_key(run_id))
            .wait()
            .unwrap();
        let mut req = request(
            StageName::Controller,
            run_id,
            "[controller]\nkind = \"osmc\"\n",
        );
        req.input_timeout_ms = input_timeout_ms;
        ask(&session, &req, &host.endpoint).unwrap();
        let inputs = link::publisher(&session, protocol::in_key(run_id)).unwrap();
        link::wait_matched(&inputs).unwrap();
        Caller {
            outputs,
            inputs,
            _session: session,
        }
    }

    fn send(&self, bytes: Vec<u8>) {
        self.inputs.put(bytes).wait().unwrap();
    }

    /// The next reply's bytes (at most 10 s).
    fn reply(&self) -> Vec<u8> {
        let s = self
            .outputs
            .recv_timeout(Duration::from_secs(10))
            .unwrap()
            .expect("a reply within 10 s");
        s.payload().to_bytes().into_owned()
    }
}

/// Estimate k of the estimation phase (the controller does not act yet: a zero command).
fn estimate(k: u64) -> qc_wire::EstimateMsg {
    let mut m = qc_wire::EstimateMsg::default();
    m.hdr.tick = k;
    m.body.window_std = -1.0;
    m
}

#[test]
fn a_session_forwards_each_input_to_the_stage_and_ends_naming_a_silent_local_half() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let host = Host::start(&dir, &real_bench(), Some(1));
    let caller = Caller::open(&dir, &host, "1-silent", 300);
    for k in 0..5 {
        caller.send(protocol::encode(&estimate(k)));
        let r = protocol::decode_reply::<qc_wire::CommandMsg>(&caller.reply()).unwrap();
        let protocol::Received::Message((cmd, times)) = r else {
            panic!("tick {k}: an error instead of the command")
        };
        assert_eq!(cmd.hdr.tick, k);
        assert_eq!(cmd.body.fa, 0.0, "tick {k}: the estimation phase");
        // The host's account: its receive, the ring's hops and the stage's step took time.
        assert!(
            times.ring_to_stage > 0 && times.stage_to_host > 0,
            "{times:?}"
        );
    }
    // Then nothing: the session ends at the input timeout, with the reason sent back.
    let t0 = Instant::now();
    let r = protocol::decode_reply::<qc_wire::CommandMsg>(&caller.reply()).unwrap();
    let protocol::Received::Error(e) = r else {
        panic!("a command after the inputs stopped")
    };
    assert!(
        e.contains("no input from the local half within 300 ms"),
        "{e}"
    );
    assert!(
        t0.elapsed() >= Duration::from_millis(250),
        "{:?}",
        t0.elapsed()
    );
    let err = host.end(false);
    assert!(
        err.contains("session controller (run 1-silent")
            && err.contains("no input from the local half"),
        "{err}"
    );
}

#[test]
fn a_malformed_input_ends_the_session_with_its_reason() {
    let t = tempfile::tempdir().unwrap();
    let dir = certs(&t.path().join("certs"));
    let host = Host::start(&dir, &real_bench(), Some(1));
    let caller = Caller::open(&dir, &host, "1-short", 5_000);
    caller.send(protocol::encode(&estimate(0)));
    assert!(matches!(
        protocol::decode_reply::<qc_wire::CommandMsg>(&caller.reply()).unwrap(),
        protocol::Received::Message(_)
    ));
    caller.send(vec![1, 2, 3]);
    let r = protocol::decode_reply::<qc_wire::CommandMsg>(&caller.reply()).unwrap();
    let protocol::Received::Error(e) = r else {
        panic!("a command for 3 bytes")
    };
    assert!(e.contains("of 3 bytes"), "{e}");
    let err = host.end(false);
    assert!(err.contains("of 3 bytes"), "{err}");
}
