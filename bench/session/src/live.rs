//! The live server as a session attachment: served on an address for viewers (`bench run
//! --live`), or on a free loopback port with one viewer of the session's own that reads every
//! channel (`bench latency --live`: the cost of watching a run).

#[cfg(feature = "live")]
pub use served::{serve, LiveAttachment};
#[cfg(not(feature = "live"))]
pub use unbuilt::LiveAttachment;

/// How a session's run is served live.
#[derive(Debug, Clone)]
pub enum LiveSpec {
    /// On `addr`; with `wait`, the run starts once a viewer has subscribed.
    Serve { addr: String, wait: bool },
    /// On a free loopback port, to one viewer of the session's own.
    LoopbackViewer,
}

/// Why a run with `--live-wait` ended before its first tick.
pub const LIVE_WAIT_INTERRUPTED: &str =
    "interrupted while waiting for a live viewer (--live-wait): no tick ran";

/// Why a run could not be served live, or its own viewer did not read it to the end.
#[derive(Debug, thiserror::Error)]
pub enum LiveAttachError {
    /// `--live ADDR` is not an address HOST:PORT.
    #[error("--live {addr}: expected an address HOST:PORT such as 127.0.0.1:8765")]
    BadAddr { addr: String },
    /// The live server did not start.
    #[cfg(feature = "live")]
    #[error(transparent)]
    Server(#[from] qc_live::LiveError),
    /// The session's own viewer did not connect or read to the end.
    #[cfg(feature = "live")]
    #[error(transparent)]
    Viewer(#[from] qc_live::ViewerError),
    #[error("the live viewer panicked")]
    ViewerPanicked,
    /// Ctrl-C could not be caught for the wait (`--live-wait`).
    #[error(transparent)]
    Signals(#[from] qc_rt::RtError),
    /// Ctrl-C ended the wait (`--live-wait`).
    #[error("{LIVE_WAIT_INTERRUPTED}")]
    WaitInterrupted,
    /// A bench built without the live view.
    #[error("{LIVE_NOT_BUILT}")]
    NotBuilt,
}

/// Checks that `addr` is an address HOST:PORT (bad input, before anything starts).
pub fn check_live_addr(addr: &str) -> Result<(), LiveAttachError> {
    use std::net::ToSocketAddrs;
    if addr
        .to_socket_addrs()
        .map(|mut a| a.next().is_none())
        .unwrap_or(true)
    {
        return Err(LiveAttachError::BadAddr { addr: addr.into() });
    }
    Ok(())
}

/// What a session of a bench built without the live view says when asked for one (the verbs
/// refuse `--live` before, naming the feature; this is the session's own guard).
pub const LIVE_NOT_BUILT: &str =
    "this bench was built without the live view: rebuild it with the `live` feature";

#[cfg(feature = "live")]
mod served {
    use super::{LiveAttachError, LiveSpec};
    use qc_live::client::{spawn_viewer, Received};
    use qc_live::{LiveError, LiveServer, LiveStats, ViewerError};
    use qc_log::handover::LiveTx;
    use qc_log::RunMeta;
    use serde_json::{json, Value};
    use std::thread::JoinHandle;

    /// Starts the live server on `addr` (its thread on `cpus`) and says where on stderr.
    pub fn serve(addr: &str, meta: &RunMeta, cpus: &[usize]) -> Result<LiveServer, LiveError> {
        let srv = LiveServer::start(addr, meta, cpus)?;
        eprintln!(
            "bench: live: serving ws://{} ({}; in Foxglove: Open connection > Foxglove WebSocket)",
            srv.local_addr(),
            qc_live::SUBPROTOCOL
        );
        Ok(srv)
    }

    /// A started live server, and the session's own viewer if it has one.
    pub struct LiveAttachment {
        server: LiveServer,
        viewer: Option<JoinHandle<Result<Received, ViewerError>>>,
    }

    impl LiveAttachment {
        pub fn start(
            spec: &LiveSpec,
            meta: &RunMeta,
            cpus: &[usize],
        ) -> Result<Self, LiveAttachError> {
            match spec {
                LiveSpec::Serve { addr, wait } => {
                    let server = serve(addr, meta, cpus)?;
                    if *wait {
                        if let Err(reason) = wait_for_a_viewer(&server) {
                            server.finish(&json!({ "error": reason.to_string() }));
                            return Err(reason);
                        }
                    }
                    Ok(LiveAttachment {
                        server,
                        viewer: None,
                    })
                }
                LiveSpec::LoopbackViewer => {
                    let server = LiveServer::start("127.0.0.1:0", meta, cpus)?;
                    let viewer = spawn_viewer(server.local_addr(), cpus, 0)?;
                    server.wait_for_viewer(|| false);
                    Ok(LiveAttachment {
                        server,
                        viewer: Some(viewer),
                    })
                }
            }
        }

        pub fn sender(&self) -> LiveTx {
            self.server.sender()
        }

        /// Closes the server with `summary`; its figures go to stderr for viewers of the user's.
        /// Returns them and, with the session's own viewer, the messages it received.
        pub fn finish(self, summary: &Value) -> Result<(LiveStats, Option<u64>), LiveAttachError> {
            let own_viewer = self.viewer.is_some();
            let stats = self.server.finish(summary);
            if !own_viewer {
                for line in stats.lines() {
                    eprintln!("bench: {line}");
                }
            }
            let received = match self.viewer {
                None => None,
                Some(v) => {
                    let got = v.join().map_err(|_| LiveAttachError::ViewerPanicked)??;
                    Some(got.counts.values().sum())
                }
            };
            Ok((stats, received))
        }

        /// Closes the server with `failed` (`{"error": ...}`) as its summary.
        pub fn abort(self, failed: &Value) {
            let _ = self.finish(failed);
        }
    }

    /// Waits until a viewer subscribes; Ctrl-C from the moment the bench says it waits ends the
    /// wait, and the server is then closed with the reason.
    fn wait_for_a_viewer(server: &LiveServer) -> Result<(), LiveAttachError> {
        let term = qc_rt::scoped_termination_flags()?;
        eprintln!("bench: live: waiting for a viewer to subscribe");
        let viewer = server.wait_for_viewer(|| qc_rt::termination_signal().is_some());
        drop(term);
        if viewer {
            Ok(())
        } else {
            Err(LiveAttachError::WaitInterrupted)
        }
    }
}

/// A bench built without the live view has no live attachment: the type has no value, so
/// every path that would serve a run is unreachable, and starting one is refused.
#[cfg(not(feature = "live"))]
mod unbuilt {
    use super::{LiveAttachError, LiveSpec};
    use qc_log::handover::{LiveStats, LiveTx};
    use qc_log::RunMeta;
    use serde_json::Value;

    pub enum LiveAttachment {}

    impl LiveAttachment {
        pub fn start(_: &LiveSpec, _: &RunMeta, _: &[usize]) -> Result<Self, LiveAttachError> {
            Err(LiveAttachError::NotBuilt)
        }

        pub fn sender(&self) -> LiveTx {
            match *self {}
        }

        pub fn finish(self, _: &Value) -> Result<(LiveStats, Option<u64>), LiveAttachError> {
            match self {}
        }

        pub fn abort(self, _: &Value) {
            match self {}
        }
    }
}
