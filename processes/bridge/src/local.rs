//! The local half: the stage process the bench starts in a stage's place
//! (`qc-bridge stage ROLE --connect ENDPOINT` + the bench's stage options). It is a stage like
//! any other for the local ring: the runtime's own loop ([`run_chain`]) with a [`RemoteStage`],
//! whose step is one exchange with the host: input k out, output k back.

use crate::error::{OpenError, SegmentsError, ZenohError};
use crate::link::{self, NoSample, Side, Tls, OPEN_TIMEOUT};
use crate::protocol::{self, OpenRequest, Received};
use crate::wire_bytes::WireBytes;
use qc_runtime::names::{BRIDGE_SEGMENT_FIELDS, ENV_BRIDGE_SEGMENTS};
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
    /// `bench latency`'s account of every round trip ([`Segments`]), when it asked for one.
    segments: Option<Segments>,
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
    ) -> Result<Self, OpenError> {
        let text =
            std::fs::read_to_string(&args.scenario).map_err(|source| OpenError::ReadScenario {
                path: args.scenario.clone(),
                source,
            })?;
        let scenario = protocol::role_part(role, &text)?;
        // Every tick of the run is kept (the stop's tick too): the run's bound of ticks.
        let ticks =
            qc_scenario::Scenario::from_toml_str(&text, &args.scenario.display().to_string())
                .map(|s| s.max_ticks() as usize + 1)?;
        let session = link::open(Side::Connect, endpoint, tls)?;
        // Both directions are declared before the request, so the host finds this half's
        // subscriber when it answers.
        let outputs = session
            .declare_subscriber(protocol::out_key(&args.run_id))
            .wait()
            .map_err(ZenohError::call("cannot subscribe to the outputs"))?;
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
            segments: Segments::from_env(ticks),
            _session: session,
        })
    }

    /// Sends `m` and waits for the host's answer of the same tick.
    fn exchange<I: WireBytes, O: WireBytes>(&mut self, m: &I) -> Result<O, StageError> {
        let tick = m.header().tick;
        let t0 = rt::now_ns();
        self.inputs
            .put(protocol::encode(m))
            .wait()
            .map_err(|e| self.fail(format!("tick {tick}: cannot send the input: {e}")))?;
        let sample = link::next_sample(&self.outputs, self.timeout, || {
            rt::termination_signal().map_or(Ok(()), |sig| Err(StageError::Terminated(sig)))
        })
        .map_err(|e| match e {
            NoSample::Stopped(e) => e,
            NoSample::Closed(e) => self.fail(format!("the output channel closed: {e}")),
            NoSample::Timeout => self.fail(format!(
                "no output for tick {tick} within {} ms",
                self.timeout.as_millis()
            )),
        })?;
        let t1 = rt::now_ns();
        let bytes = sample.payload().to_bytes();
        match protocol::decode_reply::<O>(&bytes).map_err(|e| self.fail(e.to_string()))? {
            Received::Message((o, times)) => {
                if let Some(s) = &mut self.segments {
                    s.record(tick, t1.saturating_sub(t0), &times);
                }
                Ok(o)
            }
            Received::Error(text) => Err(self.fail(text)),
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

/// Every round trip's account ([`qc_runtime::names::ENV_BRIDGE_SEGMENTS`]): the round trip on
/// this side's clock and the host's segments on its own, kept in memory (allocated before the
/// run for every tick of it: the scenario's bound of ticks) and written when the stage ends.
struct Segments {
    path: std::path::PathBuf,
    rows: Vec<[u32; BRIDGE_SEGMENT_FIELDS]>,
}

impl Segments {
    /// For a run of at most `ticks` ticks (it kept 131,072, about two minutes, and no more).
    fn from_env(ticks: usize) -> Option<Segments> {
        let path = std::env::var_os(ENV_BRIDGE_SEGMENTS)?;
        Some(Segments::with_capacity(path.into(), ticks))
    }

    fn with_capacity(path: std::path::PathBuf, ticks: usize) -> Segments {
        Segments {
            path,
            rows: Vec::with_capacity(ticks),
        }
    }

    /// Keeps the tick's account; no allocation within the run's ticks (the hot loop's rule).
    fn record(&mut self, tick: Tick, rtt_ns: u64, t: &protocol::HostTimes) {
        if self.rows.len() < self.rows.capacity() {
            self.rows.push([
                tick.min(u32::MAX as u64) as u32,
                rtt_ns.min(u32::MAX as u64) as u32,
                t.rx_to_ring,
                t.ring_to_stage,
                t.stage,
                t.stage_to_host,
                t.hold,
                t.to_send,
            ]);
        }
    }

    fn write(&self) -> Result<(), SegmentsError> {
        let bytes: Vec<u8> = self
            .rows
            .iter()
            .flat_map(|r| r.iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        std::fs::write(&self.path, bytes).map_err(|source| SegmentsError {
            path: self.path.clone(),
            source,
        })
    }
}

/// The session request, and the host's answer: its run id, or why it refused.
pub fn ask(session: &Session, req: &OpenRequest, endpoint: &str) -> Result<String, OpenError> {
    let replies = session
        .get(protocol::OPEN_KEY)
        .payload(req.to_bytes())
        .timeout(ASK_TIMEOUT)
        .wait()
        .map_err(ZenohError::call("the session request failed"))?;
    let none = || OpenError::NoHost {
        endpoint: endpoint.to_string(),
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
        Some(("refused", why)) => Err(OpenError::Refused {
            endpoint: endpoint.to_string(),
            why: why.to_string(),
        }),
        _ => Err(OpenError::Answered {
            endpoint: endpoint.to_string(),
            answer: text.clone(),
        }),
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
        if let Some(s) = &mut self.link.segments {
            // The stop's own exchange is not a tick.
            s.rows.pop();
            s.write().map_err(|e| StageError::Other(e.to_string()))?;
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
    let tls = Tls::in_dir(certs, Side::Connect).map_err(|e| StageError::Other(e.to_string()))?;
    let tls = &tls;
    let (env, link) = set_up_stage(role, args, |_| {
        RemoteLink::open(endpoint, tls, role, args).map_err(|e| StageError::Other(e.to_string()))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 35: the local half kept 131,072 ticks' timing and no more; a run of 10 minutes
    /// keeps every tick's.
    #[test]
    fn every_tick_of_a_long_run_is_kept() {
        let ticks = 600_001;
        let mut s = Segments::with_capacity("unused".into(), ticks);
        let t = protocol::HostTimes::default();
        for k in 0..ticks as u64 {
            s.record(k, 1000, &t);
        }
        assert_eq!(s.rows.len(), ticks);
        assert_eq!(s.rows[ticks - 1][0], (ticks - 1) as u32);
    }
}
