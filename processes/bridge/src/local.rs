//! The local half: the stage process the bench starts in a stage's place
//! (`qc-bridge stage ROLE --connect ENDPOINT` + the bench's stage options). It is a stage like
//! any other for the local ring: the runtime's own loop ([`run_chain`]) with a [`RemoteStage`],
//! whose step is one exchange with the host: input k out, output k back.

use crate::link::{self, Side, Tls, OPEN_TIMEOUT};
use crate::protocol::{self, OpenRequest, Received};
use crate::wire_bytes::WireBytes;
use qc_runtime::rt;
use qc_runtime::stage::{run_chain, set_up_stage, StageEnv, StageError, TryStage};
use qc_runtime::StageArgs;
use qc_stages::{StageName, Tick};
use qc_wire::{CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg, FLAG_STOP};
use std::marker::PhantomData;
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// A blocked wait for an output wakes this often to look at the termination flags.
const WAIT_SLICE: Duration = Duration::from_millis(100);
/// How long the host may take to answer a session request (it starts the remote stage).
const ASK_TIMEOUT: Duration = Duration::from_secs(15);

/// The Zenoh side of a session, open and matched with the host.
pub struct RemoteLink {
    endpoint: String,
    role: StageName,
    /// The host's own run (its iceoryx2 ring), for messages.
    pub host_run: String,
    inputs: Publisher<'static>,
    outputs: Subscriber<FifoChannelHandler<Sample>>,
    timeout: Duration,
    // Last: the publisher and subscriber above are undeclared before the session closes.
    _session: Session,
}

impl RemoteLink {
    /// Connects to the host at `endpoint` (TLS, with this side's certificate) and asks it for a
    /// session running `role` with the stage's part of this run's scenario; returns when the
    /// host's stage is up and both directions are matched.
    pub fn open(
        endpoint: &str,
        tls: &Tls,
        role: StageName,
        args: &StageArgs,
    ) -> Result<Self, String> {
        let text = std::fs::read_to_string(&args.scenario)
            .map_err(|e| format!("cannot read the scenario {}: {e}", args.scenario.display()))?;
        let scenario = protocol::role_part(role, &text)?;
        let session = link::open(Side::Connect, endpoint, tls)?;
        // Both directions are declared before the request, so the host finds this half's
        // subscriber when it answers.
        let outputs = session
            .declare_subscriber(protocol::out_key(&args.run_id))
            .wait()
            .map_err(|e| format!("Zenoh: cannot subscribe to the outputs: {e}"))?;
        let inputs = link::publisher(&session, protocol::in_key(&args.run_id))?;
        let req = OpenRequest {
            role,
            run_id: args.run_id.clone(),
            input_timeout_ms: args.input_timeout_ms,
            scenario,
        };
        let host_run = ask(&session, &req, endpoint)?;
        link::wait_matched(&inputs)?;
        Ok(RemoteLink {
            endpoint: endpoint.to_string(),
            role,
            host_run,
            inputs,
            outputs,
            timeout: args.input_timeout(),
            _session: session,
        })
    }

    /// Sends `m` and waits for the host's answer of the same tick.
    fn exchange<I: WireBytes, O: WireBytes>(&self, m: &I) -> Result<O, StageError> {
        let tick = m.header().tick;
        self.inputs
            .put(protocol::encode(m))
            .wait()
            .map_err(|e| self.fail(format!("tick {tick}: cannot send the input: {e}")))?;
        let until = Instant::now() + self.timeout;
        loop {
            let slice = (Instant::now() + WAIT_SLICE).min(until);
            match self.outputs.recv_deadline(slice) {
                Ok(Some(sample)) => {
                    let bytes = sample.payload().to_bytes();
                    return match protocol::decode::<O>(&bytes).map_err(|e| self.fail(e))? {
                        Received::Message(o) => Ok(o),
                        Received::Error(text) => Err(self.fail(text)),
                    };
                }
                Ok(None) => {}
                Err(e) => return Err(self.fail(format!("the output channel closed: {e}"))),
            }
            if let Some(sig) = rt::termination_signal() {
                return Err(StageError::Terminated(sig));
            }
            if Instant::now() >= until {
                return Err(self.fail(format!(
                    "no output for tick {tick} within {} ms",
                    self.timeout.as_millis()
                )));
            }
        }
    }

    /// An error of this session, naming the remote stage and where it runs.
    fn fail(&self, what: String) -> StageError {
        StageError::Other(format!(
            "remote {} at {} (host run {}): {what}",
            self.role.name(),
            self.endpoint,
            self.host_run
        ))
    }
}

/// The session request, and the host's answer: its run id, or why it refused.
pub fn ask(session: &Session, req: &OpenRequest, endpoint: &str) -> Result<String, String> {
    let replies = session
        .get(protocol::OPEN_KEY)
        .payload(req.to_bytes())
        .timeout(ASK_TIMEOUT)
        .wait()
        .map_err(|e| format!("Zenoh: the session request failed: {e}"))?;
    let none = || {
        format!(
            "no qc-bridge host answered at {endpoint} (is `qc-bridge host --listen {endpoint}` \
             running there?)"
        )
    };
    let reply = replies
        .recv_deadline(Instant::now() + ASK_TIMEOUT + OPEN_TIMEOUT)
        .map_err(|_| none())?
        .ok_or_else(none)?;
    let text = match reply.result() {
        Ok(sample) => String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned(),
        Err(e) => format!(
            "refused {}",
            String::from_utf8_lossy(&e.payload().to_bytes())
        ),
    };
    match text.split_once(' ') {
        Some(("ready", id)) => Ok(id.to_string()),
        Some(("refused", why)) => Err(format!("the host at {endpoint} refused: {why}")),
        _ => Err(format!("the host at {endpoint} answered {text:?}")),
    }
}

/// A stage whose step is one exchange with the host: input `I` out, output `O` back.
pub struct RemoteStage<I, O> {
    link: RemoteLink,
    _m: PhantomData<fn(I) -> O>,
}

impl<I, O> RemoteStage<I, O> {
    pub fn new(link: RemoteLink) -> Self {
        RemoteStage {
            link,
            _m: PhantomData,
        }
    }
}

fn header(tick: Tick, flags: u32) -> Header {
    Header {
        tick,
        flags,
        ..Header::default()
    }
}

impl<I: WireBytes, O: WireBytes> TryStage for RemoteStage<I, O> {
    type Input = I::Body;
    type Output = O::Body;

    fn try_step(&mut self, k: Tick, input: &I::Body) -> Result<O::Body, StageError> {
        let o: O = self.link.exchange(&I::make(header(k, 0), *input))?;
        let h = *o.header();
        if h.flags & FLAG_STOP != 0 || h.tick != k {
            return Err(self.link.fail(format!(
                "sent tick {k}, got {} tick {}",
                if h.flags & FLAG_STOP != 0 {
                    "a stop at"
                } else {
                    ""
                },
                h.tick
            )));
        }
        Ok(o.body())
    }

    /// Forwards the stop and waits for the remote stage's own stop: it has ended cleanly.
    fn finish(&mut self, ticks: Tick) -> Result<(), StageError> {
        let stop = I::make(header(ticks, FLAG_STOP), I::default().body());
        let o: O = self.link.exchange(&stop)?;
        let h = *o.header();
        if h.flags & FLAG_STOP == 0 || h.tick != ticks {
            return Err(self.link.fail(format!(
                "sent the stop after {ticks} ticks, got tick {} (flags {:#x})",
                h.tick, h.flags
            )));
        }
        Ok(())
    }
}

/// The local half's whole stage process: the runtime's set-up with the link opened before the
/// process is pinned (Zenoh's threads stay off the ring's CPU), then the stage loop.
pub fn run(
    role: StageName,
    args: &StageArgs,
    endpoint: &str,
    certs: &std::path::Path,
) -> Result<u64, StageError> {
    if role == StageName::Plant {
        return Err(StageError::Other(
            "the plant cannot be remote: it has two inputs (the release and the command); \
             bridge the sensor, the estimator or the controller"
                .into(),
        ));
    }
    let tls = Tls::in_dir(certs, Side::Connect).map_err(StageError::Other)?;
    let tls = &tls;
    let (env, link) = set_up_stage(role, args, |_| {
        RemoteLink::open(endpoint, tls, role, args).map_err(StageError::Other)
    })?;
    let StageEnv {
        names, node, ctx, ..
    } = env;
    match role {
        StageName::Sensor => run_chain::<RemoteStage<PlantMsg, MeasMsg>, PlantMsg, MeasMsg>(
            &mut RemoteStage::new(link),
            &node,
            &names,
            &ctx,
        ),
        StageName::Estimator => {
            run_chain::<RemoteStage<MeasMsg, EstimateMsg>, MeasMsg, EstimateMsg>(
                &mut RemoteStage::new(link),
                &node,
                &names,
                &ctx,
            )
        }
        _ => run_chain::<RemoteStage<EstimateMsg, CommandMsg>, EstimateMsg, CommandMsg>(
            &mut RemoteStage::new(link),
            &node,
            &names,
            &ctx,
        ),
    }
}
