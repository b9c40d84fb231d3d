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
use crate::error::{
    HostError, RequestError, SessionError, SessionFailure, StageConfigError, ZenohError,
};
use crate::link::{self, Side, Tls, OPEN_TIMEOUT, WAIT_SLICE};
use crate::protocol::{self, OpenRequest, Received, BUSY, MAX_INPUT_TIMEOUT_MS};
use crate::protocol::{span_ns, HostTimes};
use crate::wire_bytes::WireBytes;
use qc_runtime::hygiene;
use qc_runtime::names::{RunNames, ENV_IOX_BASE};
use qc_runtime::ports::{open_topic_in, Inbox, Outbox, TopicMsg, TopicServices};
use qc_runtime::rt;
use qc_runtime::stage::ENV_STAGE_TMP;
use qc_runtime::stage::{create_node_in, ENV_PARENT_PID};
use qc_scenario::Scenario;
use qc_stages::StageName;
use qc_wire::{CommandMsg, EstimateMsg, MeasMsg, PlantMsg, FLAG_STOP};
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::pubsub::Publisher;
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
    /// How long a step polls for the stage's output before it sleeps on its notifier
    /// (`--poll-us`; zero: it sleeps at once).
    pub poll: Duration,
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
pub fn serve(opts: &HostOptions) -> Result<(), HostError> {
    rt::install_termination_flags()?;
    hygiene::quiet_iceoryx2_logging();
    if opts.role == StageName::Plant {
        return Err(HostError::PlantRemote);
    }
    if let Some(own) = &opts.stage_config {
        check_stage_config(opts.role, own).map_err(HostError::StageConfig)?;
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
        .map_err(|source| ZenohError::Declare {
            key: protocol::OPEN_KEY,
            source,
        })?;
    let echo = crate::echo::serve(&session, opts.delay.clone())?;
    eprintln!(
        "qc-bridge: host of the {} listening on {} (TLS, client certificates of {}){}{}",
        opts.role.name(),
        opts.listen,
        opts.tls.ca.display(),
        if opts.poll.is_zero() {
            String::new()
        } else {
            format!(
                "; each step polls {} µs for its output",
                opts.poll.as_micros()
            )
        },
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
pub fn check_stage_config(role: StageName, text: &str) -> Result<(), StageConfigError> {
    let t: toml::Table = text.parse().map_err(StageConfigError::NotToml)?;
    let stages = match t.get("stages") {
        Some(toml::Value::Table(s)) if t.len() == 1 => s,
        _ => return Err(StageConfigError::NotOnlyStages),
    };
    if let Some(k) = stages.keys().find(|k| k.as_str() != role.name()) {
        return Err(StageConfigError::OtherStage {
            key: k.clone(),
            role: role.name(),
        });
    }
    Scenario::from_toml_str(text, "--stage-config")?;
    Ok(())
}

/// The scenario the host's stage runs: the caller's part (only the stage's own keys, checked)
/// and this host's own `[stages]` table; parsed, so that a bad one is refused before anything
/// starts.
fn host_scenario(
    opts: &HostOptions,
    caller_part: &str,
) -> Result<(String, Scenario), RequestError> {
    protocol::check_role_part(opts.role, caller_part)?;
    let mut text = caller_part.to_string();
    if let Some(own) = &opts.stage_config {
        text.push('\n');
        text.push_str(own);
    }
    let scn = Scenario::from_toml_str(&text, "the session's scenario")?;
    Ok((text, scn))
}

/// The request, checked: the host's role, the stage's part of a scenario, a bounded timeout.
fn accept(
    bytes: &[u8],
    opts: &HostOptions,
) -> Result<(OpenRequest, String, Scenario), RequestError> {
    let mut req = OpenRequest::parse(bytes)?;
    if req.role != opts.role {
        return Err(RequestError::OtherRole {
            host: opts.role.name(),
            asked: req.role.name(),
        });
    }
    req.input_timeout_ms = req.input_timeout_ms.clamp(1, MAX_INPUT_TIMEOUT_MS);
    let (text, scn) = host_scenario(opts, &req.scenario)?;
    Ok((req, text, scn))
}

/// How long the stage of a failed session has to end after its SIGTERM before it is killed.
const FAILED_STAGE_GRACE: Duration = Duration::from_secs(1);

/// One session, from its request to the stage's exit and the ring's cleanup.
fn run_session(
    session: &Session,
    query: Query,
    opts: &HostOptions,
) -> Result<String, SessionError> {
    let bytes = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let (req, text, scn) = match accept(&bytes, opts) {
        Ok(r) => r,
        Err(e) => return Err(refuse(&query, e).into()),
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
            return Err(refuse(&query, SessionError::Failed { label, source: e }));
        }
    };
    let holds = Arc::new(HoldStats::default());
    let out = forward_role(session, query, &req, &names, &mut ring, opts, holds.clone());
    if opts.delay.is_some() {
        eprintln!("qc-bridge: session {label}: {}", holds.summary());
    }
    // A failed session's stage was kept for 10 s more, the host refusing every caller as busy.
    ring.end(out.is_ok());
    let _ = hygiene::finish_run(&names);
    match out {
        Ok(()) => Ok(label),
        Err(source) => Err(SessionError::Failed { label, source }),
    }
}

/// Answers the request with a refusal; returns the reason.
fn refuse<E: std::fmt::Display>(query: &Query, why: E) -> E {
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
    ) -> Result<Ring, SessionFailure> {
        let folder = tempfile::Builder::new()
            .prefix("qcb-session-")
            // Owner only, whatever the umask (tempfile's own default follows the umask).
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
            .tempdir()
            .map_err(SessionFailure::Folder)?;
        let scenario = folder.path().join("scenario.toml");
        std::fs::write(&scenario, text).map_err(|source| SessionFailure::WriteScenario {
            path: scenario.clone(),
            source,
        })?;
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
            .map_err(|source| SessionFailure::Spawn { what, source })?;
        Ok(Ring {
            child,
            _folder: folder,
            input_timeout: Duration::from_millis(req.input_timeout_ms),
        })
    }

    /// An error when the stage process has exited.
    fn check_alive(&mut self) -> Result<(), SessionFailure> {
        match self.child.try_wait() {
            Ok(Some(status)) => Err(SessionFailure::StageExited(status)),
            Ok(None) => Ok(()),
            Err(e) => Err(SessionFailure::StageWait(e)),
        }
    }

    /// Ends the stage: after the stop (`stopped`) it exits by itself, and is given
    /// [`OPEN_TIMEOUT`] to; after a failed session (a stage that never connected, a silent
    /// local half) it is asked to end at once (SIGTERM: its clean end) and given
    /// [`FAILED_STAGE_GRACE`]. Either way a stage still running then is killed. The folder goes
    /// when the ring drops, after the stage has been reaped.
    fn end(&mut self, stopped: bool) {
        let grace = if stopped {
            OPEN_TIMEOUT
        } else {
            // SAFETY: signals our own child, which has not been reaped (its pid is ours).
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
            FAILED_STAGE_GRACE
        };
        let until = Instant::now() + grace;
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

/// What a session's step needs beside its ports: the emulated hold of its replies
/// (`--emulate-delay-us`) and its counts, and how long it polls for the stage's output.
#[derive(Clone)]
struct StepOptions {
    delay: Option<Arc<EmulatedDelay>>,
    stats: Arc<HoldStats>,
    poll: Duration,
    input_timeout: Duration,
}

fn forward_role(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
    opts: &HostOptions,
    stats: Arc<HoldStats>,
) -> Result<(), SessionFailure> {
    let step = StepOptions {
        delay: opts.delay.clone(),
        stats,
        poll: opts.poll,
        input_timeout: ring.input_timeout,
    };
    match req.role {
        StageName::Sensor => forward::<PlantMsg, MeasMsg>(session, query, req, names, ring, step),
        StageName::Estimator => {
            forward::<MeasMsg, EstimateMsg>(session, query, req, names, ring, step)
        }
        _ => forward::<EstimateMsg, CommandMsg>(session, query, req, names, ring, step),
    }
}

/// The iceoryx2 variant of the host's ports into its session ring: the ring's shared memory and
/// sockets, with ports that may be used from Zenoh's receiving thread ([`Forwarder`]).
type Shared = iceoryx2::service::ipc_threadsafe::Service;

/// The session: the stage's ports, the Zenoh ports, then the forwarding. Each tick is one step
/// of the [`Forwarder`] in Zenoh's receiving callback; this thread watches the stage, the
/// termination flags and the local half's silence until the stop has gone back or a step
/// failed.
fn forward<I: WireBytes, O: WireBytes>(
    session: &Session,
    query: Query,
    req: &OpenRequest,
    names: &RunNames,
    ring: &mut Ring,
    step: StepOptions,
) -> Result<(), SessionFailure> {
    let node = create_node_in::<Shared>(names, "qc-bridge-host")?;
    let (in_svc, out_svc) = (
        open_topic_in::<I, Shared>(&node, names)?,
        open_topic_in::<O, Shared>(&node, names)?,
    );
    let ports = StagePorts {
        to_stage: Outbox::new(&in_svc)?,
        from_stage: Inbox::new(&out_svc, true)?,
    };
    let outputs = match link::publisher(session, protocol::out_key(&req.run_id)) {
        Ok(p) => p,
        Err(e) => return Err(refuse(&query, e).into()),
    };
    let (events, ended) = std::sync::mpsc::channel();
    let fwd = Arc::new(Forwarder {
        ports: Mutex::new(ports),
        outputs,
        step,
        watch: Watch::default(),
        events,
    });
    let fwd2 = fwd.clone();
    let inputs = session
        .declare_subscriber(protocol::in_key(&req.run_id))
        .callback(move |sample| fwd2.on_sample(&sample))
        .wait()
        .map_err(|source| {
            refuse(
                &query,
                ZenohError::Call {
                    what: "cannot subscribe to the inputs",
                    source,
                },
            )
        })?;
    // The local half declared its subscriber before it asked.
    if let Err(e) = link::wait_matched(&fwd.outputs) {
        return Err(refuse(&query, e).into());
    }
    if let Err(e) = wait_connected(&in_svc, &out_svc, ring) {
        return Err(refuse(&query, e));
    }
    query
        .reply(protocol::OPEN_KEY, format!("ready {}", names.run_id))
        .wait()
        .map_err(ZenohError::call("cannot answer the request"))?;
    // Dropping the query finalises the answer.
    drop(query);
    let result = supervise(&fwd, &ended, ring);
    // No step starts after this, and a step that waits sees the flag at its next slice.
    fwd.watch.abort.store(true, Ordering::Release);
    drop(inputs);
    if let Err(e) = &result {
        let _ = fwd.send(protocol::error_payload(&e.to_string()));
    }
    result
}

/// How a session's steps ended (sent once by the callback).
enum StepsEnd {
    /// The stop went back.
    Stopped,
    Failed(SessionFailure),
}

/// Until the steps end: the stage process, the termination flags and the local half's silence
/// (no input within the input timeout while no step runs), every [`WAIT_SLICE`].
fn supervise<I: WireBytes, O: WireBytes>(
    fwd: &Forwarder<I, O>,
    ended: &std::sync::mpsc::Receiver<StepsEnd>,
    ring: &mut Ring,
) -> Result<(), SessionFailure> {
    let timeout_ns = ring.input_timeout.as_nanos() as u64;
    fwd.watch.last_ns.store(rt::now_ns(), Ordering::Release);
    loop {
        match ended.recv_timeout(WAIT_SLICE) {
            Ok(StepsEnd::Stopped) => return Ok(()),
            Ok(StepsEnd::Failed(e)) => return Err(e),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(SessionFailure::NoReason)
            }
        }
        ring.check_alive()?;
        if let Some(signal) = rt::termination_signal() {
            return Err(SessionFailure::Terminated { signal });
        }
        let idle = rt::now_ns().saturating_sub(fwd.watch.last_ns.load(Ordering::Acquire));
        if !fwd.watch.busy.load(Ordering::Acquire) && idle >= timeout_ns {
            return Err(SessionFailure::Silent {
                ms: ring.input_timeout.as_millis(),
            });
        }
    }
}

/// The host's two ports into its session ring.
struct StagePorts<I: WireBytes, O: WireBytes> {
    to_stage: Outbox<I, Shared>,
    from_stage: Inbox<O, Shared>,
}

/// What the session's thread and the steps tell each other.
#[derive(Default)]
struct Watch {
    /// A step is under way (its own wait bounds the stage's silence).
    busy: AtomicBool,
    /// The end of the latest step (ns), for the local half's silence.
    last_ns: AtomicU64,
    /// The session ends: no further step, and a waiting one gives up.
    abort: AtomicBool,
}

/// One tick's forwarding, run by Zenoh's receiving callback where the input arrives: decode,
/// publish into the ring, wait for the stage's output (polling it for `--poll-us`, then
/// sleeping on its notifier), hold it (the test option), send it back with the host's timing.
/// No thread hand-over on the host: that, and the wake-up of a forwarding thread, were the
/// bridge's largest costs over a bare Zenoh echo, which answers from the same callback. Only
/// the callback steps (one input at a time: the ring is lockstep), so the ports' mutex is never
/// contended; it is there because Zenoh's callbacks must be `Sync`.
struct Forwarder<I: WireBytes, O: WireBytes> {
    ports: Mutex<StagePorts<I, O>>,
    outputs: Publisher<'static>,
    step: StepOptions,
    watch: Watch,
    events: std::sync::mpsc::Sender<StepsEnd>,
}

impl<I: WireBytes, O: WireBytes> Forwarder<I, O> {
    fn on_sample(&self, sample: &Sample) {
        if self.watch.abort.load(Ordering::Acquire) {
            return;
        }
        self.watch.busy.store(true, Ordering::Release);
        let t_rx = rt::now_ns();
        let stepped = match protocol::decode::<I>(&sample.payload().to_bytes()) {
            Ok(Received::Message(m)) => self.step(m, t_rx),
            Ok(Received::Error(e)) => Err(SessionFailure::LocalHalf(e)),
            Err(e) => Err(e.into()),
        };
        self.watch.last_ns.store(rt::now_ns(), Ordering::Release);
        self.watch.busy.store(false, Ordering::Release);
        let end = match stepped {
            Ok(false) => return,
            Ok(true) => StepsEnd::Stopped,
            Err(e) => StepsEnd::Failed(e),
        };
        self.watch.abort.store(true, Ordering::Release);
        let _ = self.events.send(end);
    }

    /// Input `m` into the ring and its output back; true when it was the stop.
    fn step(&self, m: I, t_rx: u64) -> Result<bool, SessionFailure> {
        let mut ports = self
            .ports
            .lock()
            .map_err(|_| SessionFailure::StepPanicked)?;
        let t_pub = rt::now_ns();
        ports.to_stage.publish(m)?;
        let o = self.wait_output(&ports.from_stage, t_pub)?;
        let t_out = rt::now_ns();
        let mut hold = 0;
        if let Some(d) = &self.step.delay {
            d.hold(Instant::now(), &self.step.stats);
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
        self.send(protocol::encode_reply(&o, &times))?;
        Ok(h.flags & FLAG_STOP != 0)
    }

    /// The stage's output of the input published at `t_pub`: polled until `--poll-us` has
    /// passed, then waited for on its notifier, at most the input timeout; an error when the
    /// session ends meanwhile (the stage died, a signal).
    fn wait_output(&self, inbox: &Inbox<O, Shared>, t_pub: u64) -> Result<O, SessionFailure> {
        let poll_until = t_pub + self.step.poll.as_nanos() as u64;
        while rt::now_ns() < poll_until {
            if let Some(o) = inbox.try_recv()? {
                return Ok(o);
            }
            std::hint::spin_loop();
        }
        let until = t_pub + self.step.input_timeout.as_nanos() as u64;
        loop {
            if let Ok(o) = inbox.wait(WAIT_SLICE)? {
                return Ok(o);
            }
            if self.watch.abort.load(Ordering::Acquire) {
                return Err(SessionFailure::Ended);
            }
            if rt::now_ns() >= until {
                return Err(SessionFailure::NoOutput {
                    ms: self.step.input_timeout.as_millis(),
                });
            }
        }
    }

    fn send(&self, bytes: Vec<u8>) -> Result<(), SessionFailure> {
        self.outputs.put(bytes).wait().map_err(|source| {
            SessionFailure::Zenoh(ZenohError::Call {
                what: "cannot send an output",
                source,
            })
        })
    }
}

/// Waits until the stage has connected its ports (its subscriber and listener on `I`, its
/// publisher and notifier on `O`), so that no sample is published before it can be received.
fn wait_connected<I: TopicMsg, O: TopicMsg>(
    in_svc: &TopicServices<I, Shared>,
    out_svc: &TopicServices<O, Shared>,
    ring: &mut Ring,
) -> Result<(), SessionFailure> {
    let until = Instant::now() + OPEN_TIMEOUT;
    loop {
        let (i, o) = (in_svc.counts(), out_svc.counts());
        if i.subscribers >= 1 && i.listeners >= 1 && o.publishers >= 1 && o.notifiers >= 1 {
            return Ok(());
        }
        ring.check_alive()?;
        if Instant::now() > until {
            return Err(SessionFailure::NotConnected {
                secs: OPEN_TIMEOUT.as_secs(),
            });
        }
        // iceoryx2 has no event for a port's arrival: poll the counts, as the bench's own
        // start-up handshake does.
        std::thread::sleep(Duration::from_millis(1));
    }
}
