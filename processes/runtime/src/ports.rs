//! The ports of one topic: an [`Outbox`] (publisher + notifier) and an [`Inbox`] (subscriber +
//! listener), with the run's quality of service. Every topic is one publish-subscribe service
//! and one event service of the same name (`Topic::service_name`).
//!
//! No lost samples: safe overflow is off and the publisher's back-pressure strategy is
//! `RetryUntilDelivered`, so a full subscriber buffer blocks the sender instead of dropping the
//! oldest sample. The ring is lockstep (at most one tick in flight), so a buffer of
//! [`BUFFER`] samples is never full in normal operation; a back-pressure handler turns a blocked
//! send into an error after [`BACKPRESSURE_TIMEOUT`] (a stalled receiver), so nothing hangs for
//! ever. On top of that every receiver checks the tick numbers: a gap or a repeat is an error.
//!
//! Every type here is generic over the iceoryx2 service variant `S`, `ipc::Service` by default:
//! its ports are neither Send nor Sync, so they are created in the thread that uses them. The
//! bridge's host uses `ipc_threadsafe::Service` (the same shared memory and sockets, ports
//! behind a mutex) to publish from Zenoh's receiving callback ([`open_topic_in`]).

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::Service;
use qc_wire::{CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg, TickMsg, Topic};
use std::fmt::Debug;
use std::mem::MaybeUninit;
use std::time::Duration;

use crate::error::RuntimeError;
use crate::names::RunNames;

/// Subscriber buffer (samples) of every topic; the service's maximum too.
pub const BUFFER: usize = 16;
/// Publisher/subscriber slots per service: the ring needs 1 publisher and at most 2 subscribers
/// (next stage + bench); the slack covers the ports of a dead process until they are cleaned.
pub const MAX_SUBSCRIBERS: usize = 4;
pub const MAX_PUBLISHERS: usize = 2;
pub const MAX_LISTENERS: usize = 4;
pub const MAX_NOTIFIERS: usize = 2;
/// A send blocked by a full receiver buffer fails after this long.
pub const BACKPRESSURE_TIMEOUT: Duration = Duration::from_secs(2);

/// A message of a topic: a header and a body.
pub trait TopicMsg: Copy + Debug + ZeroCopySend + Default + 'static {
    type Body: Copy;
    const TOPIC: Topic;
    fn header(&self) -> &Header;
    fn body(&self) -> Self::Body;
    fn make(hdr: Header, body: Self::Body) -> Self;
}

macro_rules! topic_impl {
    ($msg:ty, $body:ty, $topic:expr) => {
        impl TopicMsg for $msg {
            type Body = $body;
            const TOPIC: Topic = $topic;
            #[inline]
            fn header(&self) -> &Header {
                &self.hdr
            }
            #[inline]
            fn body(&self) -> $body {
                self.body
            }
            #[inline]
            fn make(hdr: Header, body: $body) -> Self {
                Self { hdr, body }
            }
        }
    };
}

topic_impl!(PlantMsg, qc_wire::PlantSample, Topic::Plant);
topic_impl!(MeasMsg, qc_wire::Measurement, Topic::Meas);
topic_impl!(EstimateMsg, qc_wire::Estimate, Topic::Estimate);
topic_impl!(CommandMsg, qc_wire::Command, Topic::Command);

impl TopicMsg for TickMsg {
    /// The deadline of the tick (0 for `--pace max`).
    type Body = u64;
    const TOPIC: Topic = Topic::Tick;
    #[inline]
    fn header(&self) -> &Header {
        &self.hdr
    }
    #[inline]
    fn body(&self) -> u64 {
        self.deadline_ns
    }
    #[inline]
    fn make(hdr: Header, deadline_ns: u64) -> Self {
        TickMsg { hdr, deadline_ns }
    }
}

/// The two services of a topic, opened (or created) with the run's QoS.
pub struct TopicServices<M: TopicMsg, S: Service = ipc::Service> {
    pub pubsub: PubSubFactory<S, M, ()>,
    pub event: EventFactory<S>,
}

/// Opens or creates the services of topic `M::TOPIC` of the run.
pub fn open_topic<M: TopicMsg>(
    node: &Node<ipc::Service>,
    names: &RunNames,
) -> Result<TopicServices<M>, RuntimeError> {
    open_topic_in::<M, ipc::Service>(node, names)
}

/// [`open_topic`] on a node of any service variant `S`.
pub fn open_topic_in<M: TopicMsg, S: Service>(
    node: &Node<S>,
    names: &RunNames,
) -> Result<TopicServices<M, S>, RuntimeError> {
    let name = names.service_name(M::TOPIC)?;
    let pubsub = node
        .service_builder(&name)
        .publish_subscribe::<M>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .open_or_create()
        .map_err(|e| {
            RuntimeError::port(
                M::TOPIC.name(),
                format!("cannot open the publish-subscribe service {name}: {e:?}"),
            )
        })?;
    let event = node
        .service_builder(&name)
        .event()
        .max_listeners(MAX_LISTENERS)
        .max_notifiers(MAX_NOTIFIERS)
        .open_or_create()
        .map_err(|e| {
            RuntimeError::port(
                M::TOPIC.name(),
                format!("cannot open the event service {name}: {e:?}"),
            )
        })?;
    Ok(TopicServices { pubsub, event })
}

/// Publisher + notifier of a topic.
///
/// iceoryx2 0.10 allocates one small `Rc` on the heap for every sample it loans
/// (`ChunkMutSharedState`, in `Publisher::loan_uninit`; every send path goes through it). The
/// outbox therefore loans the sample for the next message right after a publish, off the
/// latency-critical path (input -> step -> publish), and counts these loans so that the
/// allocation check can tell them from anything else.
pub struct Outbox<M: TopicMsg, S: Service = ipc::Service> {
    spare: Option<SampleMutUninit<S, MaybeUninit<M>, ()>>,
    publisher: Publisher<S, M, ()>,
    notifier: Notifier<S>,
    loans: u64,
}

impl<M: TopicMsg, S: Service> Outbox<M, S> {
    pub fn new(svc: &TopicServices<M, S>) -> Result<Self, RuntimeError> {
        let topic = M::TOPIC.name();
        let publisher = svc
            .pubsub
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(|info: &iceoryx2::port::BackpressureInfo| {
                if info.elapsed_time > BACKPRESSURE_TIMEOUT {
                    BackpressureAction::DiscardDataAndFail
                } else {
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(|e| {
                RuntimeError::port(topic, format!("cannot create the publisher: {e:?}"))
            })?;
        let notifier =
            svc.event.notifier_builder().create().map_err(|e| {
                RuntimeError::port(topic, format!("cannot create the notifier: {e:?}"))
            })?;
        let mut out = Outbox {
            spare: None,
            publisher,
            notifier,
            loans: 0,
        };
        out.preloan()?;
        Ok(out)
    }

    fn preloan(&mut self) -> Result<(), RuntimeError> {
        let s = self
            .publisher
            .loan_uninit()
            .map_err(|e| RuntimeError::port(M::TOPIC.name(), format!("loan failed: {e:?}")))?;
        self.spare = Some(s);
        self.loans += 1;
        Ok(())
    }

    /// Samples loaned so far (one iceoryx2 heap allocation each).
    pub fn loans(&self) -> u64 {
        self.loans
    }

    /// Publishes `msg` and wakes the listeners, then loans the sample for the next message.
    #[inline]
    pub fn publish(&mut self, msg: M) -> Result<(), RuntimeError> {
        let sample = match self.spare.take() {
            Some(s) => s,
            None => {
                self.preloan()?;
                self.spare
                    .take()
                    .ok_or_else(|| RuntimeError::port(M::TOPIC.name(), "no sample"))?
            }
        };
        sample.write_payload(msg).send().map_err(|e| {
            RuntimeError::port(
                M::TOPIC.name(),
                format!("send of tick {} failed: {e:?}", msg.header().tick),
            )
        })?;
        self.notifier.notify().map_err(|e| {
            RuntimeError::port(
                M::TOPIC.name(),
                format!("notify of tick {} failed: {e:?}", msg.header().tick),
            )
        })?;
        self.preloan()
    }
}

/// Why [`Inbox::wait`] returned without a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitEnd {
    /// The slice of time given to this call is over (the caller looks at its flags and may wait
    /// again).
    Timeout,
    /// A signal interrupted the wait.
    Interrupted,
}

/// Held while a listener is made. iceoryx2 0.10 binds a listener's unix socket under a umask
/// of its own (`UnixDatagramReceiver::bind`: `umask(!permission)`, then the old mask back), and
/// the umask belongs to the whole process: two threads binding at once could leave the process
/// with the temporary mask (0177) for good, and everything it made after without its execute
/// bits. Listeners are made at start-up only, so the lock never meets the hot loop.
static LISTENER_BIND: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Subscriber + listener of a topic.
pub struct Inbox<M: TopicMsg, S: Service = ipc::Service> {
    subscriber: Subscriber<S, M, ()>,
    listener: Option<Listener<S>>,
}

impl<M: TopicMsg, S: Service> Inbox<M, S> {
    /// A subscriber that is woken by the topic's notifier (`with_listener`), or one that is only
    /// drained (the bench's recorder subscribers).
    pub fn new(svc: &TopicServices<M, S>, with_listener: bool) -> Result<Self, RuntimeError> {
        let topic = M::TOPIC.name();
        let subscriber = svc
            .pubsub
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| {
                RuntimeError::port(topic, format!("cannot create the subscriber: {e:?}"))
            })?;
        let listener = if with_listener {
            let _one_at_a_time = LISTENER_BIND.lock().unwrap_or_else(|e| e.into_inner());
            Some(svc.event.listener_builder().create().map_err(|e| {
                RuntimeError::port(topic, format!("cannot create the listener: {e:?}"))
            })?)
        } else {
            None
        };
        Ok(Inbox {
            subscriber,
            listener,
        })
    }

    /// The next message, if one is there (never blocks).
    #[inline]
    pub fn try_recv(&self) -> Result<Option<M>, RuntimeError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(RuntimeError::port(
                M::TOPIC.name(),
                format!("receive failed: {e:?}"),
            )),
        }
    }

    /// The next message; if none is there, sleeps on the listener (an event wake-up, no polling)
    /// for at most `slice`. Notifications are drained before the subscriber is read, so a
    /// notification is never lost between the two.
    #[inline]
    pub fn wait(&self, slice: Duration) -> Result<Result<M, WaitEnd>, RuntimeError> {
        if let Some(m) = self.try_recv()? {
            return Ok(Ok(m));
        }
        let Some(listener) = &self.listener else {
            return Err(RuntimeError::port(
                M::TOPIC.name(),
                "wait on an inbox without a listener",
            ));
        };
        match listener.timed_wait(|_| {}, slice) {
            Ok(_) => {}
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                return match self.try_recv()? {
                    Some(m) => Ok(Ok(m)),
                    None => Ok(Err(WaitEnd::Interrupted)),
                };
            }
            Err(e) => {
                return Err(RuntimeError::port(
                    M::TOPIC.name(),
                    format!("listener wait failed: {e:?}"),
                ))
            }
        }
        match self.try_recv()? {
            Some(m) => Ok(Ok(m)),
            None => Ok(Err(WaitEnd::Timeout)),
        }
    }
}

/// The counts of the ports of one topic (for the start-up handshake).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PortCounts {
    pub publishers: usize,
    pub subscribers: usize,
    pub notifiers: usize,
    pub listeners: usize,
}

impl<M: TopicMsg, S: Service> TopicServices<M, S> {
    pub fn counts(&self) -> PortCounts {
        let ps = self.pubsub.dynamic_config();
        let ev = self.event.dynamic_config();
        PortCounts {
            publishers: ps.number_of_publishers(),
            subscribers: ps.number_of_subscribers(),
            notifiers: ev.number_of_notifiers(),
            listeners: ev.number_of_listeners(),
        }
    }
}

/// The ports every topic must have once the ring is connected: (publishers, subscribers,
/// notifiers, listeners). The bench subscribes to every topic it does not publish and listens on
/// the command topic only.
pub fn expected_counts(topic: Topic) -> PortCounts {
    match topic {
        Topic::Tick => PortCounts {
            publishers: 1,
            subscribers: 1,
            notifiers: 1,
            listeners: 1,
        },
        Topic::Plant | Topic::Meas | Topic::Estimate => PortCounts {
            publishers: 1,
            subscribers: 2,
            notifiers: 1,
            listeners: 1,
        },
        Topic::Command => PortCounts {
            publishers: 1,
            subscribers: 2,
            notifiers: 1,
            listeners: 2,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hygiene;
    use crate::stage::create_node;

    fn umask_now() -> libc::mode_t {
        // SAFETY: umask only swaps the process's mask; the second call puts it back.
        unsafe {
            let m = libc::umask(0o022);
            libc::umask(m);
            m
        }
    }

    /// iceoryx2 binds a listener's socket under a process-wide umask of its own and puts the
    /// old one back after: two threads creating listeners at once could leave the process
    /// with the first one's temporary mask for good (a suite run in one order saw its later
    /// folders made 0600 and its scripts without their execute bit). Listeners are made one at
    /// a time, and the process's umask is what it was.
    #[test]
    fn listeners_made_from_many_threads_leave_the_umask_as_it_was() {
        let base = tempfile::Builder::new()
            .prefix("qcbu-")
            .tempdir_in("/tmp")
            .unwrap();
        let names = RunNames::with_base("umask", base.path().to_path_buf()).unwrap();
        hygiene::prepare_run_root(&names).unwrap();
        let node = create_node(&names, "qc-umask-test").unwrap();
        let svc = open_topic::<TickMsg>(&node, &names).unwrap();
        drop(node);
        let before = umask_now();
        std::thread::scope(|s| {
            for _ in 0..MAX_LISTENERS {
                s.spawn(|| {
                    let node = create_node(&names, "qc-umask-test").unwrap();
                    let svc = open_topic::<TickMsg>(&node, &names).unwrap();
                    for _ in 0..50 {
                        drop(Inbox::new(&svc, true).unwrap());
                    }
                });
            }
        });
        drop(svc);
        assert_eq!(umask_now(), before, "the process's umask changed");
        let _ = hygiene::finish_run(&names);
    }
}
