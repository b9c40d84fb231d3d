//! The wire contract of qcbench: one `#[repr(C)]` `ZeroCopySend` message type per topic, each
//! carrying its tick number and the sender's CLOCK_MONOTONIC publish time, and the names of the
//! iceoryx2 services. An executable built elsewhere that uses these layouts and names can take
//! the place of any stage (see docs/remote.md, "The wire contract").

use iceoryx2::prelude::ZeroCopySend;
pub use qc_stages::{Command, Estimate, Measurement, PlantSample};

/// Version of the contract; a stage checks it in the start-up handshake.
pub const WIRE_VERSION: u32 = 1;

/// Header flag: the run is over; the receiver forwards the flag downstream and exits.
pub const FLAG_STOP: u32 = 1;

/// The header of every message. Times are CLOCK_MONOTONIC nanoseconds of the sender's clock
/// (all processes share the machine's monotonic clock), 0 where not applicable.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("qcbench::Header")]
pub struct Header {
    /// Tick number k.
    pub tick: u64,
    /// When the sender published this message.
    pub publish_ns: u64,
    /// When the sender had received the (last) input of tick k that it waited for.
    pub input_recv_ns: u64,
    /// Plant only: when it received command k-1 (the loop latency's end point of tick k-1).
    pub cmd_recv_ns: u64,
    /// FLAG_* bits.
    pub flags: u32,
    pub _pad: u32,
}

/// Scheduler -> plant: tick k is released.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("qcbench::TickMsg")]
pub struct TickMsg {
    pub hdr: Header,
    /// The wall-clock deadline of tick k (paced runs), or 0 (`--pace max`).
    pub deadline_ns: u64,
}

macro_rules! topic_msg {
    ($name:ident, $body:ty, $tn:literal) => {
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
        #[type_name($tn)]
        pub struct $name {
            pub hdr: Header,
            pub body: $body,
        }
    };
}

topic_msg!(PlantMsg, PlantSample, "qcbench::PlantMsg");
topic_msg!(MeasMsg, Measurement, "qcbench::MeasMsg");
topic_msg!(EstimateMsg, Estimate, "qcbench::EstimateMsg");
topic_msg!(CommandMsg, Command, "qcbench::CommandMsg");

/// The topics, in ring order. Each is one publish-subscribe service and one event service of
/// the same name, under the run's prefix: `{prefix}/{topic}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    Tick,
    Plant,
    Meas,
    Estimate,
    Command,
}

impl Topic {
    pub const ALL: [Topic; 5] = [
        Topic::Tick,
        Topic::Plant,
        Topic::Meas,
        Topic::Estimate,
        Topic::Command,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Topic::Tick => "tick",
            Topic::Plant => "plant",
            Topic::Meas => "meas",
            Topic::Estimate => "estimate",
            Topic::Command => "command",
        }
    }
    /// The iceoryx2 service name of this topic for a run.
    pub fn service_name(self, run_prefix: &str) -> String {
        format!("{run_prefix}/{}", self.name())
    }
}
