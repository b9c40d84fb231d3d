//! The bare Zenoh ring: `qc-bridge ping` on the bench's side and an echo on every host, over the
//! same session configuration and transport as the bridge ([`crate::link`]: mutual TLS over
//! TCP, the same publisher settings), with messages of the bridged stage's size and nothing
//! else: no iceoryx2, no stage. It is Zenoh's own floor for the bridge's
//! round trip, as the ring of empty stages is iceoryx2's for the bench (`bench latency --vs`
//! runs it in the rounds of the other rings).
//!
//! The echo is Zenoh's own ping-pong: the host answers each ping from the subscriber's callback
//! (Zenoh's receiving thread) with the same bytes. `qc-bridge ping` sends one message per period
//! and waits for its answer with a blocking receive, as the local half does, and writes every
//! round trip (ns, little-endian u64) to a file.

use crate::emulate::{EmulatedDelay, HoldStats};
use crate::error::{EchoError, PingError, ZenohError};
use crate::link::{self, NoSample, Side, Tls, OPEN_TIMEOUT, WAIT_SLICE};
use crate::protocol;
use qc_runtime::rt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::{Session, Wait};

/// An echo whose ping has been silent this long is dropped.
const ECHO_IDLE: Duration = Duration::from_secs(30);
/// At most this many echoes at once (one per `qc-bridge ping`); more are refused.
pub(crate) const MAX_ECHOES: usize = 4;

/// The host's echo service: its thread, stopped with [`EchoService::stop`].
pub struct EchoService {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

impl EchoService {
    pub fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.join();
    }
}

/// One ping's echo: its subscriber (the callback answers) and its counters.
struct Echo {
    id: String,
    _sub: zenoh::pubsub::Subscriber<()>,
    done: Arc<AtomicBool>,
    last_ns: Arc<AtomicU64>,
    pings: Arc<AtomicU64>,
    holds: Arc<HoldStats>,
}

/// Starts the host's echo service on `session`: each request on [`protocol::ECHO_KEY`] gets an
/// echo of its own keys, answered from Zenoh's callback (held by `delay` when the test option
/// is on), until its ping says goodbye (an empty message) or falls silent.
pub fn serve(
    session: &Session,
    delay: Option<Arc<EmulatedDelay>>,
) -> Result<EchoService, ZenohError> {
    let queries = session
        .declare_queryable(protocol::ECHO_KEY)
        .wait()
        .map_err(|source| ZenohError::Declare {
            key: protocol::ECHO_KEY,
            source,
        })?;
    let stop = Arc::new(AtomicBool::new(false));
    let (session, stop2) = (session.clone(), stop.clone());
    let thread = std::thread::spawn(move || {
        let mut echoes: Vec<Echo> = Vec::new();
        while !stop2.load(Ordering::Relaxed) && rt::termination_signal().is_none() {
            echoes.retain(|e| {
                let idle = rt::now_ns().saturating_sub(e.last_ns.load(Ordering::Relaxed));
                let over = e.done.load(Ordering::Relaxed) || idle > ECHO_IDLE.as_nanos() as u64;
                if over {
                    eprintln!(
                        "qc-bridge: echo {} ended: {} pings answered{}",
                        e.id,
                        e.pings.load(Ordering::Relaxed),
                        delay
                            .as_ref()
                            .map(|_| format!("; {}", e.holds.summary()))
                            .unwrap_or_default()
                    );
                }
                !over
            });
            let Ok(Some(query)) = queries.recv_timeout(WAIT_SLICE) else {
                continue;
            };
            let id = query
                .payload()
                .map(|p| String::from_utf8_lossy(&p.to_bytes()).into_owned())
                .unwrap_or_default();
            let opened = if echoes.len() >= MAX_ECHOES {
                Err(EchoError::Full)
            } else {
                open_echo(&session, &id, delay.clone())
            };
            let answer = match opened {
                Ok(e) => {
                    echoes.push(e);
                    "ready".to_string()
                }
                Err(e) => {
                    eprintln!("qc-bridge: refused an echo: {e}");
                    format!("refused {e}")
                }
            };
            let _ = query.reply(protocol::ECHO_KEY, answer).wait();
        }
        for e in &echoes {
            eprintln!(
                "qc-bridge: echo {} ended with the host: {} pings answered",
                e.id,
                e.pings.load(Ordering::Relaxed)
            );
        }
    });
    Ok(EchoService { stop, thread })
}

fn open_echo(
    session: &Session,
    id: &str,
    delay: Option<Arc<EmulatedDelay>>,
) -> Result<Echo, EchoError> {
    qc_runtime::names::validate_run_id(id).map_err(EchoError::Id)?;
    let publisher = link::publisher(session, protocol::pong_key(id))?;
    // The ping declared its subscriber before it asked.
    link::wait_matched(&publisher)?;
    let done = Arc::new(AtomicBool::new(false));
    let last_ns = Arc::new(AtomicU64::new(rt::now_ns()));
    let pings = Arc::new(AtomicU64::new(0));
    let holds = Arc::new(HoldStats::default());
    let (d2, l2, p2, h2) = (done.clone(), last_ns.clone(), pings.clone(), holds.clone());
    let sub = session
        .declare_subscriber(protocol::ping_key(id))
        .callback(move |sample| {
            if sample.payload().is_empty() {
                d2.store(true, Ordering::Relaxed);
                return;
            }
            let ready = Instant::now();
            if let Some(d) = &delay {
                d.hold(ready, &h2);
            }
            let _ = publisher.put(sample.payload().clone()).wait();
            p2.fetch_add(1, Ordering::Relaxed);
            l2.store(rt::now_ns(), Ordering::Relaxed);
        })
        .wait()
        .map_err(ZenohError::call("cannot subscribe to the pings"))?;
    Ok(Echo {
        id: id.to_string(),
        _sub: sub,
        done,
        last_ns,
        pings,
        holds,
    })
}

/// `qc-bridge ping`'s settings.
#[derive(Debug, Clone)]
pub struct PingOptions {
    pub connect: String,
    pub tls: Tls,
    /// The size of each message (bytes).
    pub bytes: usize,
    /// Round trips measured, after `warmup` unmeasured ones.
    pub count: u64,
    pub warmup: u64,
    /// One ping per period (None: back to back).
    pub period: Option<Duration>,
    /// Pin the pinging thread here once the session is open (Zenoh's threads stay off it, as
    /// the local half's).
    pub cpu: Option<usize>,
    /// The file of the round trips (ns, little-endian u64 each).
    pub out: PathBuf,
}

/// Runs the pings; returns the round trips (ns), also written to `out`.
pub fn ping(o: &PingOptions) -> Result<Vec<u64>, PingError> {
    if o.bytes < 8 {
        return Err(PingError::Bytes { bytes: o.bytes });
    }
    let session = link::open(Side::Connect, &o.connect, &o.tls)?;
    // A run id's alphabet and length (at most 18): p<pid>-<6 digits of the clock>.
    let id = format!("p{}-{}", std::process::id(), rt::now_ns() % 1_000_000);
    let pongs = session
        .declare_subscriber(protocol::pong_key(&id))
        .wait()
        .map_err(ZenohError::call("cannot subscribe to the answers"))?;
    let pings = link::publisher(&session, protocol::ping_key(&id))?;
    let replies = session
        .get(protocol::ECHO_KEY)
        .payload(id.clone())
        .timeout(OPEN_TIMEOUT)
        .wait()
        .map_err(ZenohError::call("the echo request failed"))?;
    let none = || PingError::NoHost {
        connect: o.connect.clone(),
    };
    let reply = replies
        .recv_deadline(Instant::now() + OPEN_TIMEOUT * 2)
        .map_err(|_| none())?
        .ok_or_else(none)?;
    let text = match reply.result() {
        Ok(s) => String::from_utf8_lossy(&s.payload().to_bytes()).into_owned(),
        Err(e) => String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
    };
    if text != "ready" {
        return Err(PingError::Answered {
            connect: o.connect.clone(),
            answer: text,
        });
    }
    link::wait_matched(&pings)?;
    if let Some(c) = o.cpu {
        rt::pin_to_cpu(c)?;
    }
    let total = o.warmup + o.count;
    let mut rtts = Vec::with_capacity(o.count as usize);
    let mut msg = vec![0u8; o.bytes];
    let period_ns = o.period.map(|p| p.as_nanos() as u64);
    let mut release = rt::now_ns();
    for i in 0..total {
        if let Some(p) = period_ns {
            release += p;
            rt::sleep_until_ns(release);
        }
        msg[..8].copy_from_slice(&i.to_le_bytes());
        let t0 = rt::now_ns();
        pings
            .put(msg.clone())
            .wait()
            .map_err(|source| PingError::Send { ping: i, source })?;
        let s = link::next_sample(&pongs, OPEN_TIMEOUT, || {
            rt::termination_signal().map_or(Ok(()), |signal| Err(PingError::Terminated { signal }))
        })
        .map_err(|e| match e {
            NoSample::Stopped(e) => e,
            NoSample::Closed(e) => PingError::Closed(e),
            NoSample::Timeout => PingError::NoAnswer {
                ping: i,
                secs: OPEN_TIMEOUT.as_secs(),
                connect: o.connect.clone(),
            },
        })?;
        let t1 = rt::now_ns();
        let b = s.payload().to_bytes();
        if b.len() != o.bytes || b[..8] != i.to_le_bytes() {
            return Err(PingError::NotEcho {
                ping: i,
                len: b.len(),
            });
        }
        if i >= o.warmup {
            rtts.push(t1 - t0);
        }
    }
    let _ = pings.put(Vec::<u8>::new()).wait();
    drop(pings);
    let _ = session.close().wait();
    let bytes: Vec<u8> = rtts.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(&o.out, bytes).map_err(|source| PingError::Out {
        path: o.out.clone(),
        source,
    })?;
    Ok(rtts)
}
