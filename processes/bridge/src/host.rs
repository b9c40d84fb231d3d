//! The host half: `qc-bridge host --listen ENDPOINT` on the machine where the stage runs. It
//! serves session requests one after the other. A session is one run of the local bench: the
//! host starts the real stage (`bench stage ROLE`) on a ring of its own (a fresh run id, prefix
//! and root under its own iceoryx2 base), publishes each input it receives into that ring as
//! the upstream stage would, and sends the stage's output back. The stop travels the same way;
//! the session ends when the stage has forwarded it and exited, and the host then cleans the
//! session's ring like the bench cleans a run.

use crate::link::{self, Side, OPEN_TIMEOUT};
use crate::protocol::{self, OpenRequest, Received};
use qc_runtime::hygiene;
use qc_runtime::names::{RunNames, ENV_IOX_BASE};
use qc_runtime::ports::{open_topic, Inbox, Outbox, TopicMsg, TopicServices, WaitEnd};
use qc_runtime::rt;
use qc_runtime::stage::{create_node, ENV_PARENT_PID};
use qc_stages::StageName;
use qc_wire::{CommandMsg, EstimateMsg, MeasMsg, PlantMsg, FLAG_STOP};
use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::Query;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// A blocked wait wakes this often to look at the termination flags and the stage process.
const WAIT_SLICE: Duration = Duration::from_millis(100);

/// The host's settings.
#[derive(Debug, Clone)]
pub struct HostOptions {
    pub listen: String,
    /// The program that runs a stage: `bench` (its verb `stage ROLE` and the stage options are
    /// appended).
    pub bench: PathBuf,
    /// The stage's CPU and SCHED_FIFO, on this host.
    pub cpu: Option<usize>,
    pub fifo: bool,
    /// The base directory of this host's iceoryx2 roots.
    pub iox_base: PathBuf,
    /// End after this many sessions (None: serve until SIGINT/SIGTERM).
    pub sessions: Option<u64>,
}

/// Serves sessions until SIGINT/SIGTERM (or `sessions` of them). A failed session is reported
/// (to stderr and to its local half) and the host goes on serving.
pub fn serve(opts: &HostOptions) -> Result<(), String> {
    rt::install_termination_flags()?;
    hygiene::quiet_iceoryx2_logging();
    let swept = hygiene::sweep_dead_runs(&opts.iox_base, "");
    if !swept.is_empty() {
        eprintln!(
            "qc-bridge: removed the rings of dead sessions: {}",
            swept.join(", ")
        );
    }
    let session = link::open(Side::Listen, &opts.listen)?;
    let queries = session
        .declare_queryable(protocol::OPEN_KEY)
        .wait()
        .map_err(|e| format!("Zenoh: cannot declare {}: {e}", protocol::OPEN_KEY))?;
    eprintln!("qc-bridge: host listening on {}", opts.listen);
    let mut served = 0u64;
    while opts.sessions.is_none_or(|n| served < n) {
        if rt::termination_signal().is_some() {
            break;
        }
        let Ok(Some(query)) = queries.recv_timeout(WAIT_SLICE) else {
            continue;
        };
        served += 1;
        match run_session(&session, query, opts) {
            Ok(s) => eprintln!("qc-bridge: session {s} ended"),
            Err(e) => eprintln!("qc-bridge: {e}"),
        }
    }
    Ok(())
}

/// One session, from its request to the stage's exit and the ring's cleanup.
fn run_session(session: &Session, query: Query, opts: &HostOptions) -> Result<String, String> {
    let bytes = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let req = match OpenRequest::parse(&bytes) {
        Ok(r) if r.role != StageName::Plant => r,
        Ok(_) => return Err(refuse(&query, "the plant cannot be remote".into())),
        Err(e) => return Err(refuse(&query, e)),
    };
    let names = RunNames::with_base(&RunNames::fresh_id(), opts.iox_base.clone())?;
    let label = format!(
        "{} (run {}, here {})",
        req.role.name(),
        req.run_id,
        names.run_id
    );
    hygiene::prepare_run_root(&names)?;
    let mut ring = match Ring::start(&req, &names, opts) {
        Ok(r) => r,
        Err(e) => {
            let _ = hygiene::finish_run(&names);
            return Err(refuse(&query, format!("session {label}: {e}")));
        }
    };
    let out = forward_role(session, query, &req, &names, &mut ring);
    ring.end();
    let _ = hygiene::finish_run(&names);
    out.map(|()| label.clone())
        .map_err(|e| format!("session {label}: {e}"))
}

/// Answers the request with a refusal; returns the reason.
fn refuse(query: &Query, why: String) -> String {
    let _ = query
        .reply(protocol::OPEN_KEY, format!("refused {why}"))
        .wait();
    why
}

/// The session's stage process and its scenario file.
struct Ring {
    child: Child,
    scenario: PathBuf,
    input_timeout: Duration,
}

impl Ring {
    fn start(req: &OpenRequest, names: &RunNames, opts: &HostOptions) -> Result<Ring, String> {
        let scenario = names.root.join("scenario.toml");
        std::fs::write(&scenario, &req.scenario)
            .map_err(|e| format!("cannot write {}: {e}", scenario.display()))?;
        let mut cmd = Command::new(&opts.bench);
        cmd.args([
            "stage",
            req.role.name(),
            "--run-id",
            &names.run_id,
            "--scenario",
        ])
        .arg(&scenario)
        .args(["--input-timeout-ms", &req.input_timeout_ms.to_string()])
        .env(ENV_PARENT_PID, std::process::id().to_string())
        .env(ENV_IOX_BASE, &opts.iox_base);
        if let Some(c) = opts.cpu {
            cmd.args(["--cpu", &c.to_string()]);
        }
        if opts.fifo {
            cmd.arg("--fifo");
        }
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {} stage: {e}", opts.bench.display()))?;
        Ok(Ring {
            child,
            scenario,
            input_timeout: Duration::from_millis(req.input_timeout_ms.max(1)),
        })
    }

    /// An error when the stage process has exited.
    fn check_alive(&mut self) -> Result<(), String> {
        match self.child.try_wait() {
            Ok(Some(status)) => Err(format!("the stage process exited ({status})")),
            Ok(None) => Ok(()),
            Err(e) => Err(format!("cannot wait for the stage process: {e}")),
        }
    }

    /// Waits for the stage to exit (it does after the stop), else terminates it.
    fn end(&mut self) {
        let until = Instant::now() + OPEN_TIMEOUT;
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = std::fs::remove_file(&self.scenario);
    }
}

fn forward_role(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
) -> Result<(), String> {
    match req.role {
        StageName::Sensor => forward::<PlantMsg, MeasMsg>(session, query, req, names, ring),
        StageName::Estimator => forward::<MeasMsg, EstimateMsg>(session, query, req, names, ring),
        _ => forward::<EstimateMsg, CommandMsg>(session, query, req, names, ring),
    }
}

/// The session's forwarding loop, as the upstream (`I`) and downstream (`O`) of the stage.
fn forward<I: TopicMsg, O: TopicMsg>(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
) -> Result<(), String> {
    let node = create_node(names, "qc-bridge-host")?;
    let (in_svc, out_svc) = (
        open_topic::<I>(&node, names)?,
        open_topic::<O>(&node, names)?,
    );
    let mut to_stage = Outbox::<I>::new(&in_svc)?;
    let from_stage = Inbox::<O>::new(&out_svc, true)?;
    let link = match HostLink::declare(session, &req.run_id) {
        Ok(l) => l,
        Err(e) => return Err(refuse(&query, e)),
    };
    if let Err(e) = wait_connected(&in_svc, &out_svc, ring) {
        return Err(refuse(&query, e));
    }
    query
        .reply(protocol::OPEN_KEY, format!("ready {}", names.run_id))
        .wait()
        .map_err(|e| format!("Zenoh: cannot answer the request: {e}"))?;
    // Dropping the query finalises the answer.
    drop(query);
    let mut step = || -> Result<bool, String> {
        let m: I = link.next_input(ring)?;
        to_stage.publish(m)?;
        let o = wait_output(&from_stage, ring)?;
        link.send(&protocol::encode(&o))?;
        Ok(o.header().flags & FLAG_STOP != 0)
    };
    let result = loop {
        match step() {
            Ok(false) => {}
            Ok(true) => break Ok(()),
            Err(e) => break Err(e),
        }
    };
    if let Err(e) = &result {
        let _ = link.send(&protocol::error_payload(e));
    }
    result
}

/// The session's Zenoh ports.
struct HostLink {
    inputs: Subscriber<FifoChannelHandler<Sample>>,
    outputs: Publisher<'static>,
}

impl HostLink {
    fn declare(session: &Session, run_id: &str) -> Result<HostLink, String> {
        let inputs = session
            .declare_subscriber(protocol::in_key(run_id))
            .wait()
            .map_err(|e| format!("Zenoh: cannot subscribe to the inputs: {e}"))?;
        let outputs = link::publisher(session, protocol::out_key(run_id))?;
        // The local half declared its subscriber before it asked.
        link::wait_matched(&outputs)?;
        Ok(HostLink { inputs, outputs })
    }

    fn send(&self, bytes: &[u8]) -> Result<(), String> {
        self.outputs
            .put(bytes.to_vec())
            .wait()
            .map_err(|e| format!("Zenoh: cannot send an output: {e}"))
    }

    /// The next input; an error when the stage died, on SIGINT/SIGTERM, or after the input
    /// timeout (the local half is gone).
    fn next_input<I: TopicMsg>(&self, ring: &mut Ring) -> Result<I, String> {
        let until = Instant::now() + ring.input_timeout;
        loop {
            match self
                .inputs
                .recv_deadline((Instant::now() + WAIT_SLICE).min(until))
            {
                Ok(Some(s)) => {
                    return match protocol::decode::<I>(&s.payload().to_bytes())? {
                        Received::Message(m) => Ok(m),
                        Received::Error(e) => Err(format!("the local half: {e}")),
                    }
                }
                Ok(None) => {}
                Err(e) => return Err(format!("Zenoh: the input channel closed: {e}")),
            }
            ring.check_alive()?;
            if let Some(sig) = rt::termination_signal() {
                return Err(format!("terminated by {}", rt::signal_name(sig)));
            }
            if Instant::now() >= until {
                return Err(format!(
                    "no input from the local half within {} ms",
                    ring.input_timeout.as_millis()
                ));
            }
        }
    }
}

/// Waits until the stage has connected its ports (its subscriber and listener on `I`, its
/// publisher and notifier on `O`), so that no sample is published before it can be received.
fn wait_connected<I: TopicMsg, O: TopicMsg>(
    in_svc: &TopicServices<I>,
    out_svc: &TopicServices<O>,
    ring: &mut Ring,
) -> Result<(), String> {
    let until = Instant::now() + OPEN_TIMEOUT;
    loop {
        let (i, o) = (in_svc.counts(), out_svc.counts());
        if i.subscribers >= 1 && i.listeners >= 1 && o.publishers >= 1 && o.notifiers >= 1 {
            return Ok(());
        }
        ring.check_alive()?;
        if Instant::now() > until {
            return Err(format!(
                "the stage did not connect within {} s",
                OPEN_TIMEOUT.as_secs()
            ));
        }
        // iceoryx2 has no event for a port's arrival: poll the counts, as the bench's own
        // start-up handshake does.
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The stage's output, waking on its notifier; an error when the stage died or stalled.
fn wait_output<O: TopicMsg>(inbox: &Inbox<O>, ring: &mut Ring) -> Result<O, String> {
    let until = Instant::now() + ring.input_timeout;
    loop {
        match inbox.wait(WAIT_SLICE)? {
            Ok(o) => return Ok(o),
            Err(WaitEnd::Timeout) | Err(WaitEnd::Interrupted) => {}
        }
        ring.check_alive()?;
        if Instant::now() >= until {
            return Err(format!(
                "the stage gave no output within {} ms",
                ring.input_timeout.as_millis()
            ));
        }
    }
}
