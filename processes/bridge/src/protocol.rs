//! What crosses Zenoh: the key expressions of a session, the session request and its answer,
//! and the samples as the bytes of their wire messages.
//!
//! - `qcbench/bridge/open` (a query): the local half asks a host to start a session. The
//!   request is one line `qcbench-bridge <PROTOCOL> <version> <role> <run id> <input timeout ms>`
//!   followed by the run's resolved scenario (TOML). The answer is `ready <host run id>` or
//!   `refused <reason>`.
//! - `qcbench/bridge/<run id>/in`: the local half publishes input k (tick k, or the stop);
//! - `qcbench/bridge/<run id>/out`: the host publishes output k, or `error <text>` when its side
//!   failed (the local half ends with that text).

use qc_runtime::ports::TopicMsg;
use qc_stages::StageName;

/// The version of this protocol; both halves must speak the same.
pub const PROTOCOL: u32 = 1;
/// The bridge's version (a host refuses another one: the wire layouts could differ).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The key of the session requests.
pub const OPEN_KEY: &str = "qcbench/bridge/open";
/// An error from the host, in place of an output.
const ERROR_PREFIX: &[u8] = b"error ";

/// The inputs of a session.
pub fn in_key(run_id: &str) -> String {
    format!("qcbench/bridge/{run_id}/in")
}

/// The outputs of a session.
pub fn out_key(run_id: &str) -> String {
    format!("qcbench/bridge/{run_id}/out")
}

/// The bytes of a wire message (its `#[repr(C)]` layout: header, then body).
pub fn encode<M: TopicMsg>(m: &M) -> Vec<u8> {
    // SAFETY: every wire message is #[repr(C)] of u64, f64 and u32 fields with explicit padding
    // fields (qc-wire's header, the bodies of qc-stages::types), so all its bytes are
    // initialised; the slice lives no longer than `m`.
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
pub fn decode<M: TopicMsg>(bytes: &[u8]) -> Result<Received<M>, String> {
    if let Some(text) = bytes.strip_prefix(ERROR_PREFIX) {
        return Ok(Received::Error(String::from_utf8_lossy(text).into_owned()));
    }
    if bytes.len() != std::mem::size_of::<M>() {
        return Err(format!(
            "a {} message of {} bytes (expected {}): the two halves do not speak the same contract",
            M::TOPIC.name(),
            bytes.len(),
            std::mem::size_of::<M>()
        ));
    }
    // SAFETY: the length is the message's; every bit pattern is a valid message (plain
    // integers and floats); read_unaligned because Zenoh's buffer has no alignment guarantee.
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
    pub fn parse(bytes: &[u8]) -> Result<OpenRequest, String> {
        let text =
            std::str::from_utf8(bytes).map_err(|_| "the request is not UTF-8".to_string())?;
        let (line, scenario) = text.split_once('\n').unwrap_or((text, ""));
        let f: Vec<&str> = line.split(' ').collect();
        if f.len() != 6 || f[0] != "qcbench-bridge" {
            return Err(format!("not a qcbench bridge request: {line:?}"));
        }
        if f[1] != PROTOCOL.to_string() || f[2] != VERSION {
            return Err(format!(
                "the local half speaks protocol {} of qc-bridge {}, this host protocol {PROTOCOL} of {VERSION}",
                f[1], f[2]
            ));
        }
        let role: StageName = f[3].parse()?;
        qc_runtime::names::validate_run_id(f[4])?;
        let input_timeout_ms = f[5]
            .parse()
            .map_err(|_| format!("bad input timeout {:?}", f[5]))?;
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
        assert!(e.contains("estimate") && e.contains("bytes"), "{e}");
        assert_eq!(
            decode::<EstimateMsg>(&error_payload("the stage died")).unwrap(),
            Received::Error("the stage died".into())
        );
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
        let e = OpenRequest::parse(other.as_bytes()).unwrap_err();
        assert!(e.contains("0.0.9"), "{e}");
        assert!(OpenRequest::parse(b"hello").is_err());
    }
}
