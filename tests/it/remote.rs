//! A stage on another host (qc-bridge, docs/architecture.md "A stage on another host"): two
//! hosts emulated on this machine, each with its own iceoryx2 base (the two rings share no
//! memory: other prefixes, other roots), joined only by Zenoh over TLS (a certificate on each
//! side, from `qc-bridge certs`): across a veth pair into a network namespace of its own when
//! this machine lets the test create one (root and `ip`), else over loopback (the test says
//! which).
//!
//! - the controller on the "remote" side gives the local run's physics bit for bit
//!   (`bench compare`), and both sides clean up after themselves;
//! - no host at the endpoint, and a host whose stage cannot start, are errors that name the
//!   stage and the endpoint, with a non-zero exit;
//! - a local half whose certificate is not from the host's CA gets no link and no session.
//!   (A peer with no certificate at all, the caller's `[stages]` refused and the busy answer:
//!   processes/bridge/tests/host.rs.)

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use crate::common::{assert_clean, bench, iox_base, run_in_base, serial, tmpdir, BenchRun};

/// The qc-bridge executable, which cargo builds beside the bench (`cargo test --workspace`).
fn qc_bridge() -> PathBuf {
    let p = Path::new(env!("CARGO_BIN_EXE_bench")).with_file_name("qc-bridge");
    assert!(
        p.is_file(),
        "{} is missing: it is built by `cargo test --release --workspace` (or `cargo build \
         --release -p qc-bridge`)",
        p.display()
    );
    p
}

/// A loopback port that is free now (the host binds it a moment later).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A CA and its two pairs in `dir` (`qc-bridge certs`), the host's naming `host_names`.
fn certs(dir: &Path, host_names: &[&str]) -> PathBuf {
    let mut cmd = Command::new(qc_bridge());
    cmd.arg("certs").arg("--out").arg(dir);
    for n in host_names {
        cmd.args(["--host-name", n]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.to_path_buf()
}

/// The scenario (2 s of road B, OSMC), with the controller bridged to `endpoint` (and the
/// local half's certificates in `certs`) when given.
fn scenario(dir: &Path, name: &str, remote: Option<(&str, &Path)>) -> PathBuf {
    let mut text = std::fs::read_to_string("scenarios/osmc_road_b.toml")
        .unwrap()
        .replace("duration = 10.0", "duration = 2.0");
    assert!(text.contains("duration = 2.0"), "{text}");
    if let Some((ep, certs)) = remote {
        text.push_str(&format!(
            "\n[stages]\ncontroller = [{:?}, \"stage\", \"controller\", \"--connect\", {ep:?}, \"--certs\", {:?}]\n",
            qc_bridge().display().to_string(),
            certs.display().to_string()
        ));
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// A network namespace joined to this one by a veth pair (10.<a>.<b>.1 here, .2 there), removed
/// on drop; None where it cannot be made (not root, no `ip`).
struct Netns {
    name: String,
    remote_addr: String,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

impl Netns {
    fn create() -> Option<Netns> {
        let pid = std::process::id();
        let name = format!("qcbt{pid}");
        if !ip(&["netns", "add", &name]) {
            return None;
        }
        let net = format!("10.{}.{}", 200 + (pid >> 8) % 50, pid % 256);
        let ns = Netns {
            name: name.clone(),
            remote_addr: format!("{net}.2"),
        };
        let (a, b) = (format!("qcb{pid}a"), format!("qcb{pid}b"));
        let here = format!("{net}.1/30");
        let there = format!("{net}.2/30");
        let ok = ip(&[
            "link", "add", &a, "type", "veth", "peer", "name", &b, "netns", &name,
        ]) && ip(&["addr", "add", &here, "dev", &a])
            && ip(&["link", "set", &a, "up"])
            && ip(&["-n", &name, "addr", "add", &there, "dev", &b])
            && ip(&["-n", &name, "link", "set", &b, "up"])
            && ip(&["-n", &name, "link", "set", "lo", "up"]);
        // On failure the drop removes what was made.
        ok.then_some(ns)
    }
}

impl Drop for Netns {
    /// Deleting the namespace deletes the veth pair with it.
    fn drop(&mut self) {
        ip(&["netns", "del", &self.name]);
    }
}

/// A host of the controller on `endpoint` with its own iceoryx2 base and the certificates in
/// `certs`, serving one session.
fn start_host(endpoint: &str, certs: &Path, base: &Path, bench_exe: &Path) -> Child {
    start_host_in(None, endpoint, certs, base, bench_exe)
}

/// The same, inside the network namespace `netns` when given.
fn start_host_in(
    netns: Option<&Netns>,
    endpoint: &str,
    certs: &Path,
    base: &Path,
    bench_exe: &Path,
) -> Child {
    let mut cmd = match netns {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", &ns.name]).arg(qc_bridge());
            c
        }
        None => Command::new(qc_bridge()),
    };
    cmd.args([
        "host",
        "--stage",
        "controller",
        "--listen",
        endpoint,
        "--sessions",
        "1",
        "--iox-base",
    ])
    .arg(base)
    .arg("--certs")
    .arg(certs)
    .arg("--bench")
    .arg(bench_exe)
    .stderr(Stdio::piped())
    .spawn()
    .unwrap()
}

/// Waits for the host to end (it serves one session) and returns its stderr.
fn host_log(mut host: Child) -> (i32, String) {
    let mut err = String::new();
    host.stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (host.wait().unwrap().code().unwrap_or(-1), err)
}

fn run_logged(scn: &Path, out: &Path, base: &Path) -> BenchRun {
    let mut cmd = bench();
    cmd.arg("run").arg(scn).arg("--out").arg(out);
    run_in_base(cmd, base)
}

#[test]
fn a_remote_controller_over_zenoh_is_bit_identical_to_the_local_one() {
    let _g = serial();
    let dir = tmpdir("remote");
    let netns = Netns::create();
    let endpoint = match &netns {
        Some(ns) => format!("tls/{}:7447", ns.remote_addr),
        None => format!("tls/127.0.0.1:{}", free_port()),
    };
    let addr = netns
        .as_ref()
        .map_or("127.0.0.1", |ns| ns.remote_addr.as_str());
    let certs = certs(&dir.join("certs"), &[addr]);
    match &netns {
        Some(ns) => eprintln!(
            "two hosts: namespace {} over a veth pair, {endpoint}",
            ns.name
        ),
        None => eprintln!("two hosts: loopback, {endpoint} (no network namespace here)"),
    }
    let (local_base, host_base) = (iox_base("rloc"), iox_base("rhost"));
    let bench_exe = Path::new(env!("CARGO_BIN_EXE_bench"));
    let host = start_host_in(netns.as_ref(), &endpoint, &certs, &host_base, bench_exe);

    let remote = run_logged(
        &scenario(&dir, "remote", Some((&endpoint, &certs))),
        &dir.join("remote"),
        &local_base,
    );
    let (host_code, host_err) = host_log(host);
    assert_eq!(remote.code, 0, "{}\nhost: {host_err}", remote.stderr);
    assert_eq!(host_code, 0, "{host_err}");
    assert!(host_err.contains("session controller"), "{host_err}");
    assert_clean(&remote, &local_base);
    // The host's ring was its own, and it is gone: nothing under its base.
    let mut left = Vec::new();
    if let Ok(rd) = std::fs::read_dir(&host_base) {
        left.extend(rd.flatten().map(|e| e.path()));
    }
    assert!(left.is_empty(), "the host left {left:?}");
    let _ = std::fs::remove_dir_all(&host_base);

    let local = run_logged(
        &scenario(&dir, "local", None),
        &dir.join("local"),
        &local_base,
    );
    assert_eq!(local.code, 0, "{}", local.stderr);
    assert_clean(&local, &local_base);
    let out = bench()
        .arg("compare")
        .arg(dir.join("local/run.mcap"))
        .arg(dir.join("remote/run.mcap"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("physics: identical, bit for bit ("), "{text}");
}

#[test]
fn no_host_at_the_endpoint_is_an_error_naming_it() {
    let _g = serial();
    let dir = tmpdir("remote-nohost");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let certs = certs(&dir.join("certs"), &["127.0.0.1"]);
    let base = iox_base("rnone");
    let r = run_logged(
        &scenario(&dir, "remote", Some((&endpoint, &certs))),
        &dir.join("out"),
        &base,
    );
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains(&format!("cannot connect to {endpoint}"))
            && r.stderr.contains("stage controller"),
        "{}",
        r.stderr
    );
    assert_clean(&r, &base);
}

#[test]
fn a_host_whose_stage_cannot_start_refuses_and_the_bench_says_why() {
    let _g = serial();
    let dir = tmpdir("remote-refused");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let certs = certs(&dir.join("certs"), &["127.0.0.1"]);
    let (base, host_base) = (iox_base("rref"), iox_base("rrefh"));
    // `false` for the bench: the host's stage process exits at once with status 1.
    let host = start_host(&endpoint, &certs, &host_base, Path::new("/bin/false"));
    let r = run_logged(
        &scenario(&dir, "remote", Some((&endpoint, &certs))),
        &dir.join("out"),
        &base,
    );
    let (host_code, host_err) = host_log(host);
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr
            .contains(&format!("the host at {endpoint} refused"))
            && r.stderr
                .contains("the stage process exited (exit status: 1)"),
        "{}",
        r.stderr
    );
    assert_eq!(host_code, 0, "{host_err}");
    assert_clean(&r, &base);
    let _ = std::fs::remove_dir_all(&host_base);
}

#[test]
fn a_local_half_whose_certificate_is_not_from_the_hosts_ca_gets_no_session() {
    let _g = serial();
    let dir = tmpdir("remote-otherca");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let host_certs = certs(&dir.join("host-ca"), &["127.0.0.1"]);
    // Another CA's client pair, with the host's CA (so that this side trusts the host: only
    // the host's check of this side's certificate can refuse it).
    let other = certs(&dir.join("other-ca"), &["127.0.0.1"]);
    let mixed = dir.join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    std::fs::copy(host_certs.join("ca.pem"), mixed.join("ca.pem")).unwrap();
    for f in ["client.pem", "client.key"] {
        std::fs::copy(other.join(f), mixed.join(f)).unwrap();
    }
    let (base, host_base) = (iox_base("rca"), iox_base("rcah"));
    let mut host = start_host(
        &endpoint,
        &host_certs,
        &host_base,
        Path::new(env!("CARGO_BIN_EXE_bench")),
    );
    let r = run_logged(
        &scenario(&dir, "remote", Some((&endpoint, &mixed))),
        &dir.join("out"),
        &base,
    );
    // The host served nothing: it is still waiting for its one session.
    let still_serving = host.try_wait().unwrap().is_none();
    let _ = host.kill();
    let (_, host_err) = host_log(host);
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains(&format!("cannot connect to {endpoint}"))
            && r.stderr.contains("stage controller"),
        "{}",
        r.stderr
    );
    assert!(still_serving, "{host_err}");
    assert!(!host_err.contains("session"), "{host_err}");
    assert_clean(&r, &base);
    let _ = std::fs::remove_dir_all(&host_base);
}
