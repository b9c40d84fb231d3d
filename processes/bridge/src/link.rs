//! The Zenoh side of both halves: a peer session that listens on or connects to exactly the
//! endpoint it is given (no multicast scouting: a bench run talks to its host and nothing else),
//! and the publisher settings of the samples.

use crate::BridgeError;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Sample;
use zenoh::{Config, Session, Wait};

/// How long a half waits for the other at start-up (the session, the first match).
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// A blocked wait wakes this often to look at the termination flags (and, on the host, the
/// stage process).
pub const WAIT_SLICE: Duration = Duration::from_millis(100);

/// Which way the session meets the other half.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The host: listen on the endpoint.
    Listen,
    /// The local half: connect to it.
    Connect,
}

/// The certificates of one side of the link: the certificate authority that both sides' pairs
/// come from, and this side's certificate and private key (PEM files; `qc-bridge certs` makes
/// them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tls {
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

/// The files of a `qc-bridge certs` folder.
pub const CA_FILE: &str = "ca.pem";
pub const HOST_CERT: &str = "host.pem";
pub const HOST_KEY: &str = "host.key";
pub const CLIENT_CERT: &str = "client.pem";
pub const CLIENT_KEY: &str = "client.key";

impl Tls {
    /// The files of `side` in the folder `dir` (`ca.pem`, and `host.pem` + `host.key` for the
    /// host, `client.pem` + `client.key` for the local half); an error names a missing one.
    pub fn in_dir(dir: &Path, side: Side) -> Result<Tls, BridgeError> {
        let (cert, key) = match side {
            Side::Listen => (HOST_CERT, HOST_KEY),
            Side::Connect => (CLIENT_CERT, CLIENT_KEY),
        };
        let tls = Tls {
            ca: dir.join(CA_FILE),
            cert: dir.join(cert),
            key: dir.join(key),
        };
        for f in [&tls.ca, &tls.cert, &tls.key] {
            if !f.is_file() {
                return Err(BridgeError::Certs(format!(
                    "--certs {}: {} is missing (`qc-bridge certs --out DIR` makes the CA and \
                     both pairs; docs/security.md)",
                    dir.display(),
                    f.display()
                )));
            }
        }
        Ok(tls)
    }
}

/// The one transport: TLS with a certificate on both sides.
pub const SCHEME: &str = "tls/";

/// The session's configuration: peer mode, the one endpoint, no scouting or gossip, TLS only
/// with mutual authentication (each side checks the other's certificate against the CA; the
/// local half also checks that the host's certificate names the address it connects to).
pub fn config(side: Side, endpoint: &str, tls: &Tls) -> Result<Config, BridgeError> {
    if !endpoint.starts_with(SCHEME) {
        return Err(BridgeError::Link(format!(
            "endpoint {endpoint:?}: the bridge speaks TLS only (tls/HOST:PORT), with a \
             certificate on each side (docs/security.md)"
        )));
    }
    let mut c = Config::default();
    let ep = serde_json_string(endpoint);
    let set = |c: &mut Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| BridgeError::Link(format!("Zenoh configuration {k} = {v}: {e}")))
    };
    let path = |p: &Path| serde_json_string(&p.to_string_lossy());
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(&mut c, "transport/link/protocols", "[\"tls\"]")?;
    set(
        &mut c,
        "transport/link/tls/root_ca_certificate",
        &path(&tls.ca),
    )?;
    set(&mut c, "transport/link/tls/enable_mtls", "true")?;
    match side {
        Side::Listen => {
            set(&mut c, "listen/endpoints", &format!("[{ep}]"))?;
            set(
                &mut c,
                "transport/link/tls/listen_certificate",
                &path(&tls.cert),
            )?;
            set(
                &mut c,
                "transport/link/tls/listen_private_key",
                &path(&tls.key),
            )?;
        }
        Side::Connect => {
            set(&mut c, "connect/endpoints", &format!("[{ep}]"))?;
            // Fail at start-up, within OPEN_TIMEOUT, when no link can be made (no host there,
            // or one side's certificate is refused), rather than retry in the background.
            set(
                &mut c,
                "connect/timeout_ms",
                &OPEN_TIMEOUT.as_millis().to_string(),
            )?;
            set(&mut c, "connect/exit_on_failure", "true")?;
            set(&mut c, "listen/endpoints", "[]")?;
            set(
                &mut c,
                "transport/link/tls/connect_certificate",
                &path(&tls.cert),
            )?;
            set(
                &mut c,
                "transport/link/tls/connect_private_key",
                &path(&tls.key),
            )?;
            set(&mut c, "transport/link/tls/verify_name_on_connect", "true")?;
        }
    }
    Ok(c)
}

/// A JSON string literal of `s` (endpoints are plain ASCII; quotes and backslashes escaped).
fn serde_json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for ch in s.chars() {
        if ch == '"' || ch == '\\' {
            out.push('\\');
        }
        out.push(ch);
    }
    out.push('"');
    out
}

/// Opens the session; the error names the endpoint.
pub fn open(side: Side, endpoint: &str, tls: &Tls) -> Result<Session, BridgeError> {
    let what = match side {
        Side::Listen => "listen on",
        Side::Connect => "connect to",
    };
    let hint = match side {
        Side::Listen => "",
        Side::Connect => {
            " (no qc-bridge host listens there, or the host refused this side's certificate, or \
             this side refused the host's: both pairs must come from one `qc-bridge certs`, and \
             the host's must name the address connected to)"
        }
    };
    zenoh::open(config(side, endpoint, tls)?)
        .wait()
        .map_err(|e| BridgeError::Link(format!("Zenoh: cannot {what} {endpoint}{hint}: {e}")))
}

/// The samples' publisher: no batching (each sample leaves at once), blocking instead of
/// dropping under congestion (the ring loses no sample), real-time priority.
pub fn publisher(
    session: &Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key.clone())
        .express(true)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .wait()
        .map_err(|e| BridgeError::Link(format!("Zenoh: cannot declare the publisher {key}: {e}")))
}

/// How a wait for a sample ended without one.
#[derive(Debug)]
pub enum NoSample<E> {
    /// Nothing came within the timeout.
    Timeout,
    /// The channel closed: Zenoh's error text.
    Closed(String),
    /// `check` said stop (the termination flags, the stage process died, ...).
    Stopped(E),
}

/// The one Zenoh wait loop of both halves: the next sample of `sub`, waking every
/// [`WAIT_SLICE`] to run `check` (an error there ends the wait), at most `timeout`. The hot path
/// is one blocking receive: a sample that is there, or arrives, is returned at once.
pub fn next_sample<E>(
    sub: &Subscriber<FifoChannelHandler<Sample>>,
    timeout: Duration,
    mut check: impl FnMut() -> Result<(), E>,
) -> Result<Sample, NoSample<E>> {
    let until = Instant::now() + timeout;
    loop {
        match sub.recv_deadline((Instant::now() + WAIT_SLICE).min(until)) {
            Ok(Some(s)) => return Ok(s),
            Ok(None) => {}
            Err(e) => return Err(NoSample::Closed(e.to_string())),
        }
        check().map_err(NoSample::Stopped)?;
        if Instant::now() >= until {
            return Err(NoSample::Timeout);
        }
    }
}

/// Waits until `publisher` has a matching subscriber (the other half's), at most
/// [`OPEN_TIMEOUT`]; the error names the key. Declarations travel asynchronously: the matching
/// listener's events say when the other half's subscriber has arrived.
pub fn wait_matched(publisher: &zenoh::pubsub::Publisher<'_>) -> Result<(), BridgeError> {
    let err = |e: zenoh::Error| {
        BridgeError::Link(format!(
            "Zenoh: matching status of {}: {e}",
            publisher.key_expr()
        ))
    };
    let listener = publisher.matching_listener().wait().map_err(err)?;
    if publisher.matching_status().wait().map_err(err)?.matching() {
        return Ok(());
    }
    let until = std::time::Instant::now() + OPEN_TIMEOUT;
    while let Ok(Some(status)) = listener.recv_deadline(until) {
        if status.matching() {
            return Ok(());
        }
    }
    Err(BridgeError::Link(format!(
        "Zenoh: nobody subscribed to {} within {} s",
        publisher.key_expr(),
        OPEN_TIMEOUT.as_secs()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tls() -> Tls {
        Tls {
            ca: "/c/ca.pem".into(),
            cert: "/c/client.pem".into(),
            key: "/c/client.key".into(),
        }
    }

    #[test]
    fn the_endpoint_is_the_only_one_and_it_is_tls_with_both_certificates() {
        let c = config(Side::Connect, "tls/127.0.0.1:7447", &tls()).unwrap();
        let j = format!("{c}");
        assert!(j.contains("tls/127.0.0.1:7447"), "{j}");
        for k in ["/c/ca.pem", "/c/client.pem", "\"enable_mtls\":true"] {
            assert!(j.contains(k), "{k}: {j}");
        }
        assert!(config(Side::Listen, "tls/[::1]:7447", &tls()).is_ok());
    }

    #[test]
    fn plain_tcp_is_refused() {
        let e = config(Side::Listen, "tcp/127.0.0.1:7447", &tls()).unwrap_err();
        assert!(matches!(e, BridgeError::Link(_)), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("TLS only"), "{e}");
    }
}
