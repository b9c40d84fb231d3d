//! Why a half of the bridge failed, by what it concerns.

/// A failure of the bridge's contract, links or certificates. The messages are those the halves
/// print.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// The other half spoke the bridge's contract wrongly: a request or a reply that does not
    /// parse, another protocol or version, a message of the wrong length.
    #[error("{0}")]
    Contract(String),
    /// The scenario part of a request: not TOML, or keys the host does not take.
    #[error("{0}")]
    Scenario(String),
    /// The Zenoh link over TLS: configured, opened, declared, matched.
    #[error("{0}")]
    Link(String),
    /// The certificates: made or written (`qc-bridge certs`), or found for a link.
    #[error("{0}")]
    Certs(String),
}

/// For the callers that still return their errors as text.
impl From<BridgeError> for String {
    fn from(e: BridgeError) -> String {
        e.to_string()
    }
}

/// A Zenoh call of a half that failed: what it tried, and Zenoh's error.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// Declaring a queryable on `key`.
    #[error("Zenoh: cannot declare {key}: {source}")]
    Declare {
        key: &'static str,
        source: zenoh::Error,
    },
    /// Anything else: `what` says what (e.g. "cannot send an output").
    #[error("Zenoh: {what}: {source}")]
    Call {
        what: &'static str,
        source: zenoh::Error,
    },
}

impl ZenohError {
    /// The error of the call `what`, for `map_err`.
    pub(crate) fn call(what: &'static str) -> impl FnOnce(zenoh::Error) -> ZenohError {
        move |source| ZenohError::Call { what, source }
    }
}

/// `--emulate-delay-us` / `--emulate-jitter-us` out of range (the message names the option).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DelayError {
    #[error(
        "--emulate-delay-us {delay_us}: expected 1 to {} µs",
        crate::emulate::MAX_DELAY_US
    )]
    Delay { delay_us: u64 },
    #[error(
        "--emulate-jitter-us {jitter_us}: at most --emulate-delay-us ({delay_us}); a delay \
         cannot be negative"
    )]
    Jitter { jitter_us: u64, delay_us: u64 },
}

/// Why the host refused a ping's echo (the text is sent back as `refused {..}`).
#[derive(Debug, thiserror::Error)]
pub enum EchoError {
    /// The ping's id is not a run id.
    #[error("echo id: {0}")]
    Id(#[source] qc_runtime::RuntimeError),
    #[error("{} echoes run already", crate::echo::MAX_ECHOES)]
    Full,
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
}

/// Why `qc-bridge ping` failed.
#[derive(Debug, thiserror::Error)]
pub enum PingError {
    #[error("--bytes {bytes}: at least 8")]
    Bytes { bytes: usize },
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    #[error(transparent)]
    Rt(#[from] qc_runtime::rt::RtError),
    #[error("no qc-bridge host answered the echo at {connect}")]
    NoHost { connect: String },
    /// The host's answer was not `ready` (its text, as it came).
    #[error("the host at {connect} answered the echo: {answer}")]
    Answered { connect: String, answer: String },
    #[error("Zenoh: cannot send ping {ping}: {source}")]
    Send { ping: u64, source: zenoh::Error },
    #[error("terminated by {}", qc_runtime::rt::signal_name(*signal))]
    Terminated { signal: i32 },
    /// The answers' channel closed (Zenoh's error text).
    #[error("Zenoh: the answers' channel closed: {0}")]
    Closed(String),
    #[error("no answer to ping {ping} within {secs} s from {connect}")]
    NoAnswer {
        ping: u64,
        secs: u64,
        connect: String,
    },
    #[error("ping {ping}: the answer is not its echo ({len} bytes)")]
    NotEcho { ping: u64, len: usize },
    /// Writing the round trips.
    #[error("--out {}: {source}", path.display())]
    Out {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

/// Why the local half could not open its session with the host.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("cannot read the scenario {}: {source}", path.display())]
    ReadScenario {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Scenario(#[from] qc_scenario::ScenarioError),
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// No host answered the request.
    #[error(
        "no qc-bridge host answered at {endpoint} (is `qc-bridge host --listen {endpoint}` \
         running there?)"
    )]
    NoHost { endpoint: String },
    /// The host refused: its reason, as it sent it.
    #[error("the host at {endpoint} refused: {why}")]
    Refused { endpoint: String, why: String },
    /// The host's answer is neither `ready` nor `refused` (its text, as it came).
    #[error("the host at {endpoint} answered {answer:?}")]
    Answered { endpoint: String, answer: String },
}

/// The local half could not write `bench latency`'s account of the round trips.
#[derive(Debug, thiserror::Error)]
#[error("{} {}: {source}", qc_runtime::names::ENV_BRIDGE_SEGMENTS, path.display())]
pub struct SegmentsError {
    pub path: std::path::PathBuf,
    pub source: std::io::Error,
}

/// Why the host does not serve (its options, its link).
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error(transparent)]
    Rt(#[from] qc_runtime::rt::RtError),
    #[error("the plant cannot be remote: bridge the sensor, the estimator or the controller")]
    PlantRemote,
    #[error("--stage-config: {0}")]
    StageConfig(#[source] StageConfigError),
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
}

/// Why the host's own `[stages]` table (`--stage-config`) is not one.
#[derive(Debug, thiserror::Error)]
pub enum StageConfigError {
    #[error("not TOML: {0}")]
    NotToml(#[source] toml::de::Error),
    #[error("it holds one table, [stages], and nothing else")]
    NotOnlyStages,
    #[error("[stages] names `{key}`: this host runs the {role} only")]
    OtherStage { key: String, role: &'static str },
    #[error(transparent)]
    Scenario(#[from] qc_scenario::ScenarioError),
}

/// Why a session of the host failed: the request refused (the text is sent back to the local
/// half as `refused {..}`), the session's ring not named, or the session itself.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The request: not the contract, another role, a scenario part the host does not take.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// The session's ring: its names, its root.
    #[error(transparent)]
    Runtime(#[from] qc_runtime::RuntimeError),
    /// The session `label` (the role, the caller's run and the host's) failed.
    #[error("session {label}: {source}")]
    Failed {
        label: String,
        source: SessionFailure,
    },
}

/// Why the host refused a session request.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error("this host runs the {host}, not the {asked}")]
    OtherRole {
        host: &'static str,
        asked: &'static str,
    },
    #[error(transparent)]
    Scenario(#[from] qc_scenario::ScenarioError),
}

/// What went wrong in a session after its request was accepted: its stage, its ports, the link,
/// a step.
#[derive(Debug, thiserror::Error)]
pub enum SessionFailure {
    #[error("cannot create the session's private folder: {0}")]
    Folder(#[source] std::io::Error),
    #[error("cannot write {}: {source}", path.display())]
    WriteScenario {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// The stage's program (`what`) did not start.
    #[error("cannot start {what}: {source}")]
    Spawn {
        what: String,
        source: std::io::Error,
    },
    #[error("the stage process exited ({0})")]
    StageExited(std::process::ExitStatus),
    #[error("cannot wait for the stage process: {0}")]
    StageWait(#[source] std::io::Error),
    #[error("the stage did not connect within {secs} s")]
    NotConnected { secs: u64 },
    /// The session's ports (iceoryx2), a publish or a receive of a step.
    #[error(transparent)]
    Runtime(#[from] qc_runtime::RuntimeError),
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The local half sent its error (its text, as it came).
    #[error("the local half: {0}")]
    LocalHalf(String),
    #[error("the forwarding ended without a reason")]
    NoReason,
    #[error("terminated by {}", qc_runtime::rt::signal_name(*signal))]
    Terminated { signal: i32 },
    #[error("no input from the local half within {ms} ms")]
    Silent { ms: u128 },
    #[error("a step panicked")]
    StepPanicked,
    #[error("the session ended while the stage stepped")]
    Ended,
    #[error("the stage gave no output within {ms} ms")]
    NoOutput { ms: u128 },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zenoh(text: &str) -> zenoh::Error {
        text.into()
    }

    /// The typed errors read exactly as the texts they replaced (the old `format!`s): the host
    /// sends some of them to the local half, whose messages and tests read them.
    #[test]
    fn the_typed_errors_read_as_before() {
        let cases: Vec<(String, &str)> = vec![
            (
                ZenohError::Declare {
                    key: "qcb/open",
                    source: zenoh("no"),
                }
                .to_string(),
                "Zenoh: cannot declare qcb/open: no",
            ),
            (
                SessionFailure::Zenoh(ZenohError::Call {
                    what: "cannot send an output",
                    source: zenoh("down"),
                })
                .to_string(),
                "Zenoh: cannot send an output: down",
            ),
            (
                SessionError::Failed {
                    label: "controller (run 1-a, here 1-b)".into(),
                    source: SessionFailure::NotConnected { secs: 10 },
                }
                .to_string(),
                "session controller (run 1-a, here 1-b): the stage did not connect within 10 s",
            ),
            (
                SessionFailure::Terminated {
                    signal: libc::SIGTERM,
                }
                .to_string(),
                "terminated by SIGTERM",
            ),
            (
                SessionFailure::Silent { ms: 300 }.to_string(),
                "no input from the local half within 300 ms",
            ),
            (
                SessionFailure::NoOutput { ms: 20 }.to_string(),
                "the stage gave no output within 20 ms",
            ),
            (
                SessionFailure::LocalHalf("tick 3: gone".into()).to_string(),
                "the local half: tick 3: gone",
            ),
            (
                RequestError::OtherRole {
                    host: "controller",
                    asked: "sensor",
                }
                .to_string(),
                "this host runs the controller, not the sensor",
            ),
            (
                HostError::StageConfig(StageConfigError::OtherStage {
                    key: "sensor".into(),
                    role: "controller",
                })
                .to_string(),
                "--stage-config: [stages] names `sensor`: this host runs the controller only",
            ),
            (
                HostError::StageConfig(StageConfigError::NotOnlyStages).to_string(),
                "--stage-config: it holds one table, [stages], and nothing else",
            ),
            (
                OpenError::NoHost {
                    endpoint: "tls/h:1".into(),
                }
                .to_string(),
                "no qc-bridge host answered at tls/h:1 (is `qc-bridge host --listen tls/h:1` running there?)",
            ),
            (
                OpenError::Refused {
                    endpoint: "tls/h:1".into(),
                    why: "busy: later".into(),
                }
                .to_string(),
                "the host at tls/h:1 refused: busy: later",
            ),
            (
                OpenError::Answered {
                    endpoint: "tls/h:1".into(),
                    answer: "what".into(),
                }
                .to_string(),
                "the host at tls/h:1 answered \"what\"",
            ),
            (EchoError::Full.to_string(), "4 echoes run already"),
            (
                PingError::NoAnswer {
                    ping: 7,
                    secs: 10,
                    connect: "tls/h:1".into(),
                }
                .to_string(),
                "no answer to ping 7 within 10 s from tls/h:1",
            ),
            (
                PingError::NotEcho { ping: 7, len: 3 }.to_string(),
                "ping 7: the answer is not its echo (3 bytes)",
            ),
            (
                PingError::Send {
                    ping: 7,
                    source: zenoh("x"),
                }
                .to_string(),
                "Zenoh: cannot send ping 7: x",
            ),
            (
                SegmentsError {
                    path: "/tmp/s.bin".into(),
                    source: std::io::Error::from(std::io::ErrorKind::NotFound),
                }
                .to_string(),
                "QCB_BRIDGE_SEGMENTS /tmp/s.bin: entity not found",
            ),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
    }
}
