//! What crosses Zenoh: the key expressions of a session, the session request and its answer,
//! and the samples as the bytes of their wire messages.
//!
//! - `qcbench/bridge/open` (a query): the local half asks a host to start a session. The
//!   request is one line `qcbench-bridge <PROTOCOL> <version> <role> <run id> <input timeout ms>`
//!   followed by the stage's part of the run's scenario ([`role_part`]: its own sections and the
//!   model data they need, never `[stages]`, `[fault]` or anything else), at most
//!   [`MAX_REQUEST_BYTES`]. The answer is `ready <host run id>` or `refused <reason>`
//!   (`refused busy: ...` at once while the host serves another session).
//! - `qcbench/bridge/<run id>/in`: the local half publishes input k (tick k, or the stop);
//! - `qcbench/bridge/<run id>/out`: the host publishes output k followed by its own timing of
//!   the tick ([`HostTimes`], 24 bytes), or `error <text>` when its side failed (the local half
//!   ends with that text).
//! - `qcbench/bridge/echo` (a query, `<echo id>`) and `qcbench/bridge/echo/<echo id>/ping`,
//!   `.../pong`: the bare ring of `qc-bridge ping` ([`crate::echo`]): every host answers each
//!   ping with its bytes, from Zenoh's own callback, and nothing else.

use crate::wire_bytes::WireBytes;
use crate::BridgeError;
use qc_stages::StageName;

/// The version of this protocol; both halves must speak the same.
pub const PROTOCOL: u32 = 2;
/// The bridge's version (a host refuses another one: the wire layouts could differ).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The key of the session requests.
pub const OPEN_KEY: &str = "qcbench/bridge/open";
/// An error from the host, in place of an output.
const ERROR_PREFIX: &[u8] = b"error ";
/// The largest session request a host reads (a stage's part of a scenario is a few KiB).
pub const MAX_REQUEST_BYTES: usize = 64 << 10;
/// The longest input timeout a host grants a caller: a caller asking for more gets this.
pub const MAX_INPUT_TIMEOUT_MS: u64 = 60_000;
/// The beginning of the host's answer while it serves another session.
pub const BUSY: &str = "busy";

/// The top-level keys of a scenario that a stage's part may hold: the scenario's identity and
/// seed (every random stream derives from it), and the sections the stage is built from
/// (qc-scenario's `sensor_stage`, `estimator_config`, `controller_stage`). Never `[stages]`
/// (a program or an FMU to run), `[fault]`, `[road]`, `[sweep]` or the bands.
pub fn role_keys(role: StageName) -> &'static [&'static str] {
    match role {
        StageName::Sensor => &["name", "description", "seed", "duration", "sensor"],
        StageName::Estimator => &[
            "name",
            "description",
            "seed",
            "duration",
            "plant",
            "sensor",
            "estimator",
        ],
        _ => &[
            "name",
            "description",
            "seed",
            "duration",
            "plant",
            "controller",
        ],
    }
}

/// The part of the scenario `toml` (the run's resolved scenario) that the host of `role` needs.
pub fn role_part(role: StageName, toml_text: &str) -> Result<String, BridgeError> {
    let mut t: toml::Table = toml_text
        .parse()
        .map_err(|e| BridgeError::Scenario(format!("the scenario is not TOML: {e}")))?;
    let keep = role_keys(role);
    t.retain(|k, _| keep.contains(&k));
    toml::to_string(&t)
        .map_err(|e| BridgeError::Scenario(format!("cannot write the {} part: {e}", role.name())))
}

/// Checks that a caller's scenario text holds only the keys of `role`'s part; the error names
/// the first other key (a `[stages]` table, for instance: the host runs its own stage).
pub fn check_role_part(role: StageName, toml_text: &str) -> Result<toml::Table, BridgeError> {
    let t: toml::Table = toml_text
        .parse()
        .map_err(|e| BridgeError::Scenario(format!("the scenario part is not TOML: {e}")))?;
    let keep = role_keys(role);
    if let Some(k) = t.keys().find(|k| !keep.contains(&k.as_str())) {
        return Err(BridgeError::Scenario(format!(
            "the request holds `{k}`: a host takes only {} of a caller's scenario for the {} \
             (it runs its own stage, named when it was started)",
            keep.join(", "),
            role.name()
        )));
    }
    Ok(t)
}

/// The inputs of a session.
pub fn in_key(run_id: &str) -> String {
    format!("qcbench/bridge/{run_id}/in")
}

/// The outputs of a session.
pub fn out_key(run_id: &str) -> String {
    format!("qcbench/bridge/{run_id}/out")
}

/// The key of the echo requests (`qc-bridge ping`).
pub const ECHO_KEY: &str = "qcbench/bridge/echo";

/// The pings of an echo.
pub fn ping_key(echo_id: &str) -> String {
    format!("qcbench/bridge/echo/{echo_id}/ping")
}

/// The answers of an echo.
pub fn pong_key(echo_id: &str) -> String {
    format!("qcbench/bridge/echo/{echo_id}/pong")
}

/// The host's timing of one tick, on its own clock (ns, saturated at u32::MAX), sent after the
/// output: where the host's part of the round trip went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HostTimes {
    /// The input's sample received (in Zenoh's receiving callback) -> published into the host's
    /// iceoryx2 ring.
    pub rx_to_ring: u32,
    /// Published -> the stage had it (the stage's input-complete time): the iceoryx2 hop.
    pub ring_to_stage: u32,
    /// The stage's step (input complete -> output published).
    pub stage: u32,
    /// The stage published -> the host had the output: the iceoryx2 hop back.
    pub stage_to_host: u32,
    /// The emulated link delay the reply was held for (0 without `--emulate-delay-us`).
    pub hold: u32,
    /// The rest of the host's time until it hands the output to Zenoh.
    pub to_send: u32,
}

impl HostTimes {
    pub const BYTES: usize = 24;

    pub fn total_ns(&self) -> u64 {
        self.fields().iter().map(|&x| x as u64).sum()
    }

    fn fields(&self) -> [u32; 6] {
        [
            self.rx_to_ring,
            self.ring_to_stage,
            self.stage,
            self.stage_to_host,
            self.hold,
            self.to_send,
        ]
    }

    pub fn to_bytes(&self) -> [u8; Self::BYTES] {
        let mut out = [0u8; Self::BYTES];
        for (i, f) in self.fields().iter().enumerate() {
            out[4 * i..4 * i + 4].copy_from_slice(&f.to_le_bytes());
        }
        out
    }

    pub fn from_bytes(b: &[u8; Self::BYTES]) -> HostTimes {
        let f = |i: usize| u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
        HostTimes {
            rx_to_ring: f(0),
            ring_to_stage: f(1),
            stage: f(2),
            stage_to_host: f(3),
            hold: f(4),
            to_send: f(5),
        }
    }
}

/// A duration in ns as a [`HostTimes`] field (saturated; 0 when `later` < `earlier`).
pub fn span_ns(later: u64, earlier: u64) -> u32 {
    later.saturating_sub(earlier).min(u32::MAX as u64) as u32
}

/// An output and the host's timing of its tick: the reply's bytes.
pub fn encode_reply<M: WireBytes>(m: &M, t: &HostTimes) -> Vec<u8> {
    let mut out = Vec::with_capacity(std::mem::size_of::<M>() + HostTimes::BYTES);
    out.extend_from_slice(&encode(m));
    out.extend_from_slice(&t.to_bytes());
    out
}

/// An output and the host's timing from a reply's bytes, or the host's error text.
pub fn decode_reply<M: WireBytes>(bytes: &[u8]) -> Result<Received<(M, HostTimes)>, BridgeError> {
    let n = std::mem::size_of::<M>();
    if bytes.len() == n + HostTimes::BYTES {
        let times: &[u8; HostTimes::BYTES] = bytes[n..]
            .try_into()
            .map_err(|_| BridgeError::Contract("internal: a reply's times".into()))?;
        return Ok(match decode::<M>(&bytes[..n])? {
            Received::Message(m) => Received::Message((m, HostTimes::from_bytes(times))),
            Received::Error(e) => Received::Error(e),
        });
    }
    Ok(match decode::<M>(bytes)? {
        // A bare message without the host's timing: another protocol.
        Received::Message(_) => {
            return Err(BridgeError::Contract(format!(
            "a {} reply of {} bytes (expected {}): the two halves do not speak the same contract",
            M::TOPIC.name(),
            bytes.len(),
            n + HostTimes::BYTES
        )))
        }
        Received::Error(e) => Received::Error(e),
    })
}

/// The bytes of a wire message (its `#[repr(C)]` layout: header, then body).
pub fn encode<M: WireBytes>(m: &M) -> Vec<u8> {
    // SAFETY: a WireBytes type has no padding (its layout is checked at compile time), so all
    // its bytes are initialised; the slice lives no longer than `m`.
    let bytes = unsafe {
        std::slice::from_raw_parts((m as *const M).cast::<u8>(), std::mem::size_of::<M>())
    };
    bytes.to_vec()
}

/// What the host sent in place of an output.
#[derive(Debug, Clone, PartialEq)]
pub enum Received<M> {
    Message(M),
    /// The host's side failed: its reason.
    Error(String),
}

/// A message from its bytes, or the host's error text; anything else is an error naming the
/// topic and the length.
pub fn decode<M: WireBytes>(bytes: &[u8]) -> Result<Received<M>, BridgeError> {
    if let Some(text) = bytes.strip_prefix(ERROR_PREFIX) {
        return Ok(Received::Error(String::from_utf8_lossy(text).into_owned()));
    }
    if bytes.len() != std::mem::size_of::<M>() {
        return Err(BridgeError::Contract(format!(
            "a {} message of {} bytes (expected {}): the two halves do not speak the same contract",
            M::TOPIC.name(),
            bytes.len(),
            std::mem::size_of::<M>()
        )));
    }
    // SAFETY: the length is the message's; every bit pattern is a valid WireBytes message
    // (plain integers and floats, checked at compile time); read_unaligned because Zenoh's buffer has no alignment guarantee.
    Ok(Received::Message(unsafe {
        std::ptr::read_unaligned(bytes.as_ptr().cast::<M>())
    }))
}

/// The payload of an error in place of an output.
pub fn error_payload(text: &str) -> Vec<u8> {
    [ERROR_PREFIX, text.as_bytes()].concat()
}

/// A session request.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenRequest {
    pub role: StageName,
    pub run_id: String,
    pub input_timeout_ms: u64,
    /// The run's resolved scenario (TOML).
    pub scenario: String,
}

impl OpenRequest {
    pub fn to_bytes(&self) -> Vec<u8> {
        format!(
            "qcbench-bridge {PROTOCOL} {VERSION} {} {} {}\n{}",
            self.role.name(),
            self.run_id,
            self.input_timeout_ms,
            self.scenario
        )
        .into_bytes()
    }

    /// Parses a request; the error says what is wrong with it (another protocol or version, a
    /// role that cannot be bridged).
    pub fn parse(bytes: &[u8]) -> Result<OpenRequest, BridgeError> {
        if bytes.len() > MAX_REQUEST_BYTES {
            return Err(BridgeError::Contract(format!(
                "a request of {} bytes (at most {MAX_REQUEST_BYTES})",
                bytes.len()
            )));
        }
        let text = std::str::from_utf8(bytes)
            .map_err(|_| BridgeError::Contract("the request is not UTF-8".into()))?;
        let (line, scenario) = text.split_once('\n').unwrap_or((text, ""));
        let f: Vec<&str> = line.split(' ').collect();
        if f.len() != 6 || f[0] != "qcbench-bridge" {
            return Err(BridgeError::Contract(format!(
                "not a qcbench bridge request: {line:?}"
            )));
        }
        if f[1] != PROTOCOL.to_string() || f[2] != VERSION {
            return Err(BridgeError::Contract(format!(
                "the local half speaks protocol {} of qc-bridge {}, this host protocol {PROTOCOL} of {VERSION}",
                f[1], f[2]
            )));
        }
        let role: StageName = f[3]
            .parse()
            .map_err(|e: qc_stages::UnknownStage| BridgeError::Contract(e.to_string()))?;
        qc_runtime::names::validate_run_id(f[4])
            .map_err(|e| BridgeError::Contract(e.to_string()))?;
        let input_timeout_ms = f[5]
            .parse()
            .map_err(|_| BridgeError::Contract(format!("bad input timeout {:?}", f[5])))?;
        Ok(OpenRequest {
            role,
            run_id: f[4].to_string(),
            input_timeout_ms,
            scenario: scenario.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qc_wire::{EstimateMsg, Header};

    #[test]
    fn a_message_survives_its_bytes_bit_for_bit() {
        let mut m = EstimateMsg {
            hdr: Header {
                tick: 42,
                flags: 1,
                ..Header::default()
            },
            ..EstimateMsg::default()
        };
        m.body.x3 = -0.1234567890123;
        m.body.ds0 = f64::from_bits(0x7ff8_0000_0000_0001);
        m.body.stop = 3;
        let b = encode(&m);
        assert_eq!(b.len(), std::mem::size_of::<EstimateMsg>());
        let Received::Message(back) = decode::<EstimateMsg>(&b).unwrap() else {
            panic!("not a message")
        };
        assert_eq!(encode(&back), b);
        assert_eq!(back.hdr.tick, 42);
        // A wrong length is an error naming the topic; an error payload is the host's text.
        let e = decode::<EstimateMsg>(&b[1..]).unwrap_err();
        assert!(matches!(e, BridgeError::Contract(_)), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("estimate") && e.contains("bytes"), "{e}");
        assert_eq!(
            decode::<EstimateMsg>(&error_payload("the stage died")).unwrap(),
            Received::Error("the stage died".into())
        );
    }

    #[test]
    fn a_reply_carries_the_output_and_the_hosts_timing() {
        let m = EstimateMsg {
            hdr: Header {
                tick: 7,
                ..Header::default()
            },
            ..EstimateMsg::default()
        };
        let t = HostTimes {
            rx_to_ring: 1,
            ring_to_stage: 20_000,
            stage: 3,
            stage_to_host: u32::MAX,
            hold: 5,
            to_send: 6,
        };
        let b = encode_reply(&m, &t);
        let Received::Message((back, times)) = decode_reply::<EstimateMsg>(&b).unwrap() else {
            panic!("not a message")
        };
        assert_eq!((encode(&back), times), (encode(&m), t));
        assert_eq!(t.total_ns(), 20_015 + u32::MAX as u64);
        // A bare message (the old protocol) is refused, naming the length; errors pass.
        let e = decode_reply::<EstimateMsg>(&encode(&m))
            .unwrap_err()
            .to_string();
        assert!(e.contains("reply of"), "{e}");
        assert_eq!(
            decode_reply::<EstimateMsg>(&error_payload("x")).unwrap(),
            Received::Error("x".into())
        );
        assert_eq!(span_ns(5, 9), 0);
        assert_eq!(span_ns(u64::MAX, 0), u32::MAX);
    }

    #[test]
    fn requests_round_trip_and_bad_ones_say_why() {
        let r = OpenRequest {
            role: StageName::Controller,
            run_id: "123-abc".into(),
            input_timeout_ms: 30_000,
            scenario: "[plant]\nms = 300.0\n".into(),
        };
        assert_eq!(OpenRequest::parse(&r.to_bytes()).unwrap(), r);
        let other = String::from_utf8(r.to_bytes())
            .unwrap()
            .replacen(VERSION, "0.0.9", 1);
        let e = OpenRequest::parse(other.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("0.0.9"), "{e}");
        assert!(OpenRequest::parse(b"hello").is_err());
        let huge = vec![b'#'; MAX_REQUEST_BYTES + 1];
        assert!(OpenRequest::parse(&huge)
            .unwrap_err()
            .to_string()
            .contains("at most"));
    }

    const CALLER: &str = "seed = 3\nduration = 2.0\n[plant]\nms = 300.0\n[road]\nclass = \"B\"\n\
        [controller]\nkind = \"osmc\"\n[estimator]\nds0_phase = true\n\
        [fault]\nstage = \"controller\"\ntick = 3\nkind = \"exit\"\n\
        [stages]\ncontroller = { fmu = \"/any/file.fmu\" }\n";

    #[test]
    fn the_local_half_sends_only_the_stages_part_and_the_host_refuses_more() {
        let part = role_part(StageName::Controller, CALLER).unwrap();
        let t = check_role_part(StageName::Controller, &part).unwrap();
        let keys: Vec<&str> = t.keys().map(String::as_str).collect();
        assert_eq!(keys, ["controller", "duration", "plant", "seed"], "{part}");
        assert!(!part.contains("/any/file.fmu"), "{part}");
        // A caller that sends its [stages] (an FMU path of the host's disk) is refused.
        let e = check_role_part(StageName::Controller, CALLER).unwrap_err();
        assert!(matches!(e, BridgeError::Scenario(_)), "{e:?}");
        let e = e.to_string();
        // The first key it does not take is named (the table's keys in order: `estimator`).
        assert!(
            ["estimator", "fault", "road", "stages"]
                .iter()
                .any(|k| e.contains(&format!("holds `{k}`"))),
            "{e}"
        );
        let e = check_role_part(
            StageName::Controller,
            "[stages]\ncontroller = { fmu = \"/any/file.fmu\" }\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("holds `stages`") && e.contains("runs its own stage"),
            "{e}"
        );
        let sensor = role_part(StageName::Sensor, CALLER).unwrap();
        assert!(
            !sensor.contains("plant") && sensor.contains("seed"),
            "{sensor}"
        );
    }
}
