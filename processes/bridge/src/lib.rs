//! qc-bridge: one stage of the ring on another host, joined to the local ring by Zenoh.
//!
//! Two halves, one program (docs/architecture.md, "A stage on another host"):
//!
//! - the **local half** (`qc-bridge stage ROLE --connect ENDPOINT`, started by the bench in the
//!   stage's place through `[stages]`) is the stage for the local ring: it runs the runtime's
//!   own stage loop ([`qc_runtime::stage::run_chain`]) with a [`local::RemoteStage`] whose step
//!   sends input k over Zenoh and waits for output k. Tick checks, the stop, fault injection,
//!   the bench's watchdog and missed deadlines are those of any stage.
//! - the **host half** (`qc-bridge host --stage ROLE --listen ENDPOINT`, on the remote
//!   machine) answers a session request that carries the stage's part of the run's scenario,
//!   starts its own stage (`bench stage ROLE`, or the program or FMU it was given) on its
//!   own iceoryx2 ring (its own run id, prefix and root: the two rings share no memory), and
//!   forwards each input into that ring and each output back.
//!
//! The link is Zenoh over TLS with a certificate on each side, from one CA (`qc-bridge certs`;
//! docs/security.md): a peer without one gets no link. The samples cross Zenoh as the bytes of their `#[repr(C)]` messages ([`protocol`]), so the
//! remote stage computes on exactly the bits the local one would: the physics is bit-identical
//! to the local run (tests/it/remote.rs).

pub mod certs;
pub mod echo;
pub mod emulate;
mod error;
pub mod host;
pub mod link;
pub mod local;
pub mod protocol;
pub mod wire_bytes;

pub use error::{
    BridgeError, DelayError, EchoError, HostError, OpenError, PingError, RequestError,
    SegmentsError, SessionError, SessionFailure, StageConfigError, ZenohError,
};
