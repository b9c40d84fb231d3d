//! The host half: `qc-bridge host --stage ROLE --listen tls/ADDR:PORT --certs DIR` on the
//! machine where the stage runs. Only a peer whose certificate comes from the host's CA gets a
//! link (mutual TLS, [`crate::link`]). It serves one session at a time (a request meanwhile is
//! refused as busy at once). A session is one run of the local bench: the caller sends only
//! the stage's part of its scenario ([`protocol::role_part`]; anything else is refused), the
//! host adds its own `[stages]` table (`--stage-config`: a program or an FMU of this machine,
//! never the caller's), bounds the caller's input timeout, and starts its stage on a ring of
//! its own (a fresh run id, prefix
//! and root under its own iceoryx2 base), publishes each input it receives into that ring as
//! the upstream stage would, and sends the stage's output back. The stop travels the same way;
//! the session ends when the stage has forwarded it and exited, and the host then cleans the
//! session's ring like the bench cleans a run.

use crate::emulate::{EmulatedDelay, HoldStats};
use crate::link::{self, NoSample, Side, Tls, OPEN_TIMEOUT, WAIT_SLICE};
use crate::protocol::{self, OpenRequest, Received, BUSY, MAX_INPUT_TIMEOUT_MS};
use crate::protocol::{span_ns, HostTimes};
use crate::wire_bytes::WireBytes;
use qc_runtime::fmu::ENV_STAGE_TMP;
use qc_runtime::hygiene;
use qc_runtime::names::{RunNames, ENV_IOX_BASE};
use qc_runtime::ports::{open_topic, Inbox, Outbox, TopicMsg, TopicServices, WaitEnd};
use qc_runtime::rt;
use qc_runtime::stage::{create_node, ENV_PARENT_PID};
use qc_scenario::Scenario;
use qc_stages::StageName;
use qc_wire::{CommandMsg, EstimateMsg, MeasMsg, PlantMsg, FLAG_STOP};
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::Query;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// The host's settings.
#[derive(Debug, Clone)]
pub struct HostOptions {
    pub listen: String,
    /// This host's certificate, its key and the CA its callers' certificates must come from.
    pub tls: Tls,
    /// The one stage this host runs (named at start; a request for another is refused).
    pub role: StageName,
    /// This host's own `[stages]` table for the stage (TOML; e.g. an FMU of this machine), from
    /// `--stage-config`; None: the bench's built-in stage.
    pub stage_config: Option<String>,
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
    /// `--emulate-delay-us`: hold each reply (a session's outputs, the echoes) for a seeded
    /// delay, a test option standing in for a slower link ([`crate::emulate`]).
    pub delay: Option<Arc<EmulatedDelay>>,
}

/// Serves sessions until SIGINT/SIGTERM (or `sessions` of them), one at a time: a request that
/// comes while a session runs is refused at once as busy. A failed session is reported (to
/// stderr and to its local half) and the host goes on serving.
pub fn serve(opts: &HostOptions) -> Result<(), String> {
    rt::install_termination_flags()?;
    hygiene::quiet_iceoryx2_logging();
    if opts.role == StageName::Plant {
        return Err(
            "the plant cannot be remote: bridge the sensor, the estimator or the controller".into(),
        );
    }
    if let Some(own) = &opts.stage_config {
        check_stage_config(opts.role, own).map_err(|e| format!("--stage-config: {e}"))?;
    }
    let swept = hygiene::sweep_dead_runs(&opts.iox_base, "");
    if !swept.is_empty() {
        eprintln!(
            "qc-bridge: removed the rings of dead sessions: {}",
            swept.join(", ")
        );
    }
    let session = link::open(Side::Listen, &opts.listen, &opts.tls)?;
    let queries = session
        .declare_queryable(protocol::OPEN_KEY)
        .wait()
        .map_err(|e| format!("Zenoh: cannot declare {}: {e}", protocol::OPEN_KEY))?;
    let echo = crate::echo::serve(&session, opts.delay.clone())?;
    eprintln!(
        "qc-bridge: host of the {} listening on {} (TLS, client certificates of {}){}",
        opts.role.name(),
        opts.listen,
        opts.tls.ca.display(),
        opts.delay
            .as_ref()
            .map(|d| format!("; TEST OPTION: each reply held {}", d.describe()))
            .unwrap_or_default()
    );
    let mut served = 0u64;
    let mut current: Option<JoinHandle<()>> = None;
    loop {
        if current.as_ref().is_some_and(JoinHandle::is_finished) {
            let _ = current.take().map(JoinHandle::join);
        }
        let all_served = opts.sessions.is_some_and(|n| served >= n);
        if (all_served && current.is_none()) || rt::termination_signal().is_some() {
            break;
        }
        let Ok(Some(query)) = queries.recv_timeout(WAIT_SLICE) else {
            continue;
        };
        if current.is_some() || all_served {
            let why = refuse(
                &query,
                format!("{BUSY}: this host serves another session; try again when it has ended"),
            );
            eprintln!("qc-bridge: refused a request: {why}");
            continue;
        }
        served += 1;
        let (session, opts) = (session.clone(), opts.clone());
        current = Some(std::thread::spawn(move || {
            match run_session(&session, query, &opts) {
                Ok(s) => eprintln!("qc-bridge: session {s} ended"),
                Err(e) => eprintln!("qc-bridge: {e}"),
            }
        }));
    }
    // On SIGINT/SIGTERM the session sees the flag too and ends (its stage with it).
    if let Some(h) = current {
        let _ = h.join();
    }
    echo.stop();
    Ok(())
}

/// This host's own table: `[stages]` with at most the entry of its role, and a valid one.
pub fn check_stage_config(role: StageName, text: &str) -> Result<(), String> {
    let t: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
    let stages = match t.get("stages") {
        Some(toml::Value::Table(s)) if t.len() == 1 => s,
        _ => return Err("it holds one table, [stages], and nothing else".into()),
    };
    if let Some(k) = stages.keys().find(|k| k.as_str() != role.name()) {
        return Err(format!(
            "[stages] names `{k}`: this host runs the {} only",
            role.name()
        ));
    }
    Scenario::from_toml_str(text, "--stage-config").map_err(|e| e.to_string())?;
    Ok(())
}

/// The scenario the host's stage runs: the caller's part (only the stage's own keys, checked)
/// and this host's own `[stages]` table; parsed, so that a bad one is refused before anything
/// starts.
fn host_scenario(opts: &HostOptions, caller_part: &str) -> Result<(String, Scenario), String> {
    protocol::check_role_part(opts.role, caller_part)?;
    let mut text = caller_part.to_string();
    if let Some(own) = &opts.stage_config {
        text.push('\n');
        text.push_str(own);
    }
    let scn =
        Scenario::from_toml_str(&text, "the session's scenario").map_err(|e| e.to_string())?;
    Ok((text, scn))
}

/// The request, checked: the host's role, the stage's part of a scenario, a bounded timeout.
fn accept(bytes: &[u8], opts: &HostOptions) -> Result<(OpenRequest, String, Scenario), String> {
    let mut req = OpenRequest::parse(bytes)?;
    if req.role != opts.role {
        return Err(format!(
            "this host runs the {}, not the {}",
            opts.role.name(),
            req.role.name()
        ));
    }
    req.input_timeout_ms = req.input_timeout_ms.clamp(1, MAX_INPUT_TIMEOUT_MS);
    let (text, scn) = host_scenario(opts, &req.scenario)?;
    Ok((req, text, scn))
}

/// One session, from its request to the stage's exit and the ring's cleanup.
fn run_session(session: &Session, query: Query, opts: &HostOptions) -> Result<String, String> {
    let bytes = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let (req, text, scn) = match accept(&bytes, opts) {
        Ok(r) => r,
        Err(e) => return Err(refuse(&query, e)),
    };
    let names = RunNames::with_base(&RunNames::fresh_id(), opts.iox_base.clone())?;
    let label = format!(
        "{} (run {}, here {})",
        req.role.name(),
        req.run_id,
        names.run_id
    );
    eprintln!(
        "qc-bridge: session {label} starting (input timeout {} ms)",
        req.input_timeout_ms
    );
    hygiene::prepare_run_root(&names)?;
    let mut ring = match Ring::start(&req, &text, &scn, &names, opts) {
        Ok(r) => r,
        Err(e) => {
            let _ = hygiene::finish_run(&names);
            return Err(refuse(&query, format!("session {label}: {e}")));
        }
    };
    let holds = HoldStats::default();
    let out = forward_role(session, query, &req, &names, &mut ring, opts, &holds);
    if opts.delay.is_some() {
        eprintln!("qc-bridge: session {label}: {}", holds.summary());
    }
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

/// The session's stage process, and its private folder (the scenario file, the stage's
/// temporary folders: 0700, an unpredictable name, removed when the session ends).
struct Ring {
    child: Child,
    _folder: tempfile::TempDir,
    input_timeout: Duration,
}

impl Ring {
    fn start(
        req: &OpenRequest,
        text: &str,
        scn: &Scenario,
        names: &RunNames,
        opts: &HostOptions,
    ) -> Result<Ring, String> {
        let folder = tempfile::Builder::new()
            .prefix("qcb-session-")
            // Owner only, whatever the umask (tempfile's own default follows the umask).
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
            .tempdir()
            .map_err(|e| format!("cannot create the session's private folder: {e}"))?;
        let scenario = folder.path().join("scenario.toml");
        std::fs::write(&scenario, text)
            .map_err(|e| format!("cannot write {}: {e}", scenario.display()))?;
        // This host's own program for the stage when its table names one, else the bench's
        // stage (which loads this host's FMU when the table names one).
        let (mut cmd, what) = match scn.stages.get(req.role).filter(|c| c.fmu().is_none()) {
            Some(own) => {
                let argv = own.argv();
                let mut c = Command::new(&argv[0]);
                c.args(&argv[1..]);
                (c, argv[0].clone())
            }
            None => {
                let mut c = Command::new(&opts.bench);
                c.args(["stage", req.role.name()]);
                (c, format!("{} stage", opts.bench.display()))
            }
        };
        cmd.args(["--run-id", &names.run_id, "--scenario"])
            .arg(&scenario)
            .args(["--input-timeout-ms", &req.input_timeout_ms.to_string()])
            .env(ENV_PARENT_PID, std::process::id().to_string())
            .env(ENV_IOX_BASE, &opts.iox_base)
            .env(ENV_STAGE_TMP, folder.path());
        if let Some(c) = opts.cpu {
            cmd.args(["--cpu", &c.to_string()]);
        }
        if opts.fifo {
            cmd.arg("--fifo");
        }
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {what}: {e}"))?;
        Ok(Ring {
            child,
            _folder: folder,
            input_timeout: Duration::from_millis(req.input_timeout_ms),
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

    /// Waits for the stage to exit (it does after the stop), else terminates it. The folder
    /// goes when the ring drops, after the stage has been reaped.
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
    }
}

/// Where a session's forwarding loop holds its replies (`--emulate-delay-us`) and counts them.
struct Holds<'a> {
    delay: Option<&'a EmulatedDelay>,
    stats: &'a HoldStats,
}

fn forward_role(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
    opts: &HostOptions,
    stats: &HoldStats,
) -> Result<(), String> {
    let holds = Holds {
        delay: opts.delay.as_deref(),
        stats,
    };
    match req.role {
        StageName::Sensor => forward::<PlantMsg, MeasMsg>(session, query, req, names, ring, &holds),
        StageName::Estimator => {
            forward::<MeasMsg, EstimateMsg>(session, query, req, names, ring, &holds)
        }
        _ => forward::<EstimateMsg, CommandMsg>(session, query, req, names, ring, &holds),
    }
}

/// The session's forwarding loop, as the upstream (`I`) and downstream (`O`) of the stage.
fn forward<I: WireBytes, O: WireBytes>(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
    holds: &Holds<'_>,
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
    // Per tick, on this host's clock: the input's sample received, published into the ring,
    // the output back, held (the test option), handed to Zenoh: sent after the output
    // (HostTimes) for the local half's account of the round trip.
    let mut step = || -> Result<bool, String> {
        let (m, t_rx): (I, u64) = link.next_input(ring)?;
        let t_pub = rt::now_ns();
        to_stage.publish(m)?;
        let o = wait_output(&from_stage, ring)?;
        let t_out = rt::now_ns();
        let mut hold = 0;
        if let Some(d) = holds.delay {
            d.hold(Instant::now(), holds.stats);
            hold = span_ns(rt::now_ns(), t_out);
        }
        let h = *o.header();
        let t_send = rt::now_ns();
        let times = HostTimes {
            rx_to_ring: span_ns(t_pub, t_rx),
            ring_to_stage: span_ns(h.input_recv_ns, t_pub),
            stage: span_ns(h.publish_ns, h.input_recv_ns),
            stage_to_host: span_ns(t_out, h.publish_ns),
            hold,
            to_send: span_ns(t_send, t_out).saturating_sub(hold),
        };
        link.send(protocol::encode_reply(&o, &times))?;
        Ok(h.flags & FLAG_STOP != 0)
    };
    let result = loop {
        match step() {
            Ok(false) => {}
            Ok(true) => break Ok(()),
            Err(e) => break Err(e),
        }
    };
    if let Err(e) = &result {
        let _ = link.send(protocol::error_payload(e));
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

    fn send(&self, bytes: Vec<u8>) -> Result<(), String> {
        self.outputs
            .put(bytes)
            .wait()
            .map_err(|e| format!("Zenoh: cannot send an output: {e}"))
    }

    /// The next input and when its sample was received (ns); an error when the stage died, on
    /// SIGINT/SIGTERM, or after the input timeout (the local half is gone).
    fn next_input<I: WireBytes>(&self, ring: &mut Ring) -> Result<(I, u64), String> {
        let sample = link::next_sample(&self.inputs, ring.input_timeout, || {
            ring.check_alive()?;
            rt::termination_signal().map_or(Ok(()), |sig| {
                Err(format!("terminated by {}", rt::signal_name(sig)))
            })
        })
        .map_err(|e| match e {
            NoSample::Stopped(e) => e,
            NoSample::Closed(e) => format!("Zenoh: the input channel closed: {e}"),
            NoSample::Timeout => format!(
                "no input from the local half within {} ms",
                ring.input_timeout.as_millis()
            ),
        })?;
        let t_rx = rt::now_ns();
        match protocol::decode::<I>(&sample.payload().to_bytes())? {
            Received::Message(m) => Ok((m, t_rx)),
            Received::Error(e) => Err(format!("the local half: {e}")),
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
