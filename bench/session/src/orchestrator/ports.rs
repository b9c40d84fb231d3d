//! The bench's side of the transport: the five topics' services, the bench's ports on them
//! (it publishes `tick` and subscribes to the other four), and the start-up handshake that
//! waits until every port of every stage is connected.

use super::children::{describe, Children};
use super::collector::Collector;
use super::MpError;
use iceoryx2::prelude::{ipc, Node};
use qc_runtime::names::RunNames;
use qc_runtime::ports::{expected_counts, open_topic, Inbox, Outbox, TopicServices};
use qc_runtime::rt;
use qc_runtime::stage::create_node;
use qc_stages::StageName;
use qc_wire::{CommandMsg, EstimateMsg, MeasMsg, PlantMsg, TickMsg, Topic};
use std::time::{Duration, Instant};

/// The bench's ports. Declared after the services they come from, dropped before the node.
pub(super) struct BenchPorts {
    pub tick_out: Outbox<TickMsg>,
    plant_in: Inbox<PlantMsg>,
    meas_in: Inbox<MeasMsg>,
    est_in: Inbox<EstimateMsg>,
    pub cmd_in: Inbox<CommandMsg>,
}

impl BenchPorts {
    /// Drains the recorder subscribers (never blocks).
    #[inline]
    pub fn drain(&self, rec: &mut Collector) -> Result<(), MpError> {
        let p = |e: qc_runtime::RuntimeError| MpError::Protocol(format!("bench: {e}"));
        while let Some(m) = self.plant_in.try_recv().map_err(p)? {
            rec.plant(&m)?;
        }
        while let Some(m) = self.meas_in.try_recv().map_err(p)? {
            rec.meas(&m)?;
        }
        while let Some(m) = self.est_in.try_recv().map_err(p)? {
            rec.est(&m)?;
        }
        Ok(())
    }
}

pub(super) struct Services {
    tick: TopicServices<TickMsg>,
    plant: TopicServices<PlantMsg>,
    meas: TopicServices<MeasMsg>,
    est: TopicServices<EstimateMsg>,
    cmd: TopicServices<CommandMsg>,
}

impl Services {
    fn missing(&self) -> Option<String> {
        let mut missing = Vec::new();
        let mut check = |topic: Topic, c: qc_runtime::ports::PortCounts| {
            let e = expected_counts(topic);
            if c != e {
                missing.push(format!(
                    "{}: {}/{} publishers, {}/{} subscribers, {}/{} notifiers, {}/{} listeners",
                    topic.name(),
                    c.publishers,
                    e.publishers,
                    c.subscribers,
                    e.subscribers,
                    c.notifiers,
                    e.notifiers,
                    c.listeners,
                    e.listeners
                ));
            }
        };
        check(Topic::Tick, self.tick.counts());
        check(Topic::Plant, self.plant.counts());
        check(Topic::Meas, self.meas.counts());
        check(Topic::Estimate, self.est.counts());
        check(Topic::Command, self.cmd.counts());
        (!missing.is_empty()).then(|| missing.join("; "))
    }

    /// The stages that have not opened their output ports (a stage opens its inputs first,
    /// then its output), as `stage controller did not connect; ` (empty when all did).
    fn unconnected_stages(&self) -> String {
        let outputs = [
            (StageName::Plant, self.plant.counts()),
            (StageName::Sensor, self.meas.counts()),
            (StageName::Estimator, self.est.counts()),
            (StageName::Controller, self.cmd.counts()),
        ];
        outputs
            .iter()
            .filter(|(_, c)| c.publishers == 0 || c.notifiers == 0)
            .map(|(r, _)| format!("stage {r} did not connect; "))
            .collect()
    }
}

/// The bench's node, services and ports. The fields drop in their order: the ports before the
/// services they come from, the services before the node.
pub(super) struct Transport {
    pub ports: BenchPorts,
    pub svc: Services,
    _node: Node<ipc::Service>,
}

impl Transport {
    /// Creates the bench's node and opens the five topics and the bench's ports on them.
    pub fn open(names: &RunNames) -> Result<Transport, MpError> {
        let setup = |e: qc_runtime::RuntimeError| MpError::Setup(e.to_string());
        let node = create_node(names, "qc-bench").map_err(setup)?;
        qc_runtime::hygiene::restrict_global_mgmt(names).map_err(setup)?;
        let svc = Services {
            tick: open_topic::<TickMsg>(&node, names).map_err(setup)?,
            plant: open_topic::<PlantMsg>(&node, names).map_err(setup)?,
            meas: open_topic::<MeasMsg>(&node, names).map_err(setup)?,
            est: open_topic::<EstimateMsg>(&node, names).map_err(setup)?,
            cmd: open_topic::<CommandMsg>(&node, names).map_err(setup)?,
        };
        let ports = BenchPorts {
            tick_out: Outbox::new(&svc.tick).map_err(setup)?,
            plant_in: Inbox::new(&svc.plant, false).map_err(setup)?,
            meas_in: Inbox::new(&svc.meas, false).map_err(setup)?,
            est_in: Inbox::new(&svc.est, false).map_err(setup)?,
            cmd_in: Inbox::new(&svc.cmd, true).map_err(setup)?,
        };
        Ok(Transport {
            ports,
            svc,
            _node: node,
        })
    }
}

/// The handshake: waits until every port of every topic is connected before tick 0 (history
/// is 0: a sample sent before its subscriber exists would be lost). Fails naming a stage that
/// died, a termination signal, or the ports missing at `timeout`.
pub(super) fn connect(
    svc: &Services,
    children: &mut Children,
    timeout: Duration,
) -> Result<(), MpError> {
    let t_connect = Instant::now();
    while let Some(missing) = svc.missing() {
        if let Some((role, st)) = children.first_exited() {
            return Err(MpError::StageDied {
                stage: role,
                status: format!("{} during start-up", describe(&st)),
                tick: 0,
            });
        }
        if let Some(sig) = rt::termination_signal() {
            return Err(MpError::Interrupted {
                signal: sig,
                ticks: 0,
            });
        }
        if t_connect.elapsed() > timeout {
            let named = svc.unconnected_stages();
            return Err(MpError::Connect {
                missing: format!("{named}{missing}"),
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}
