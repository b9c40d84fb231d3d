//! The `/fault` channel: every sample a signal fault (`[[faults]]`) changed, one message per
//! (tick, channel). Recomputed on the writer's thread from the samples the producers published
//! and the run's resolved scenario, by the same injector (`qc_stages::fault::Injector`) that the
//! consumers ran, so the events are those of the run bit for bit, in-process or across
//! processes, and the stages send nothing more. A run without signal faults has no `/fault`
//! channel (its log keeps its bytes).

use qc_scenario::Scenario;
use qc_stages::fault::{FaultEvent, FaultPlan, Injector};
use qc_stages::TickRecord;
use serde::Serialize;

use crate::format::RunMeta;

/// The topic.
pub const FAULT_TOPIC: &str = "/fault";
/// The schema's name.
pub const FAULT_SCHEMA_NAME: &str = "qcbench.FaultEvent";
/// The schema (jsonschema).
pub const FAULT_SCHEMA: &str = r#"{"$schema":"http://json-schema.org/draft-07/schema#","title":"qcbench.FaultEvent","description":"A sample that a signal fault changed: at tick, fault number `fault` of the scenario's [[faults]] (kind on channel) turned before (the producer's value) into after (what the consumer saw)","type":"object","properties":{"tick":{"type":"integer"},"fault":{"type":"integer"},"channel":{"type":"string"},"kind":{"type":"string"},"before":{"type":"number"},"after":{"type":"number"}},"required":["tick","fault","channel","kind"]}"#;

/// One `/fault` message.
#[derive(Serialize)]
struct FaultMessage {
    tick: u64,
    fault: usize,
    channel: &'static str,
    kind: &'static str,
    before: f64,
    after: f64,
}

/// The signal faults of the run whose log this is: those of its resolved scenario (already
/// validated by the bench that wrote it; a text that does not parse has none).
pub fn plan_of(meta: &RunMeta) -> FaultPlan {
    Scenario::from_toml_str(&meta.scenario_resolved, "scenario.resolved.toml")
        .map(|s| s.fault_plan())
        .unwrap_or_default()
}

/// The injector mirrored on the writer's thread (and the live server's), and the tick's events.
pub struct FaultLog {
    plan: FaultPlan,
    injector: Injector,
    events: Vec<FaultEvent>,
}

impl FaultLog {
    pub fn new(plan: &FaultPlan) -> Self {
        FaultLog {
            plan: plan.clone(),
            injector: Injector::new(plan),
            events: Vec::with_capacity(16),
        }
    }

    /// Starts over from tick 0 (a replay's next pass, `bench play --loop`).
    pub fn restart(&mut self) {
        self.injector = Injector::new(&self.plan);
    }

    /// The events of tick `rec.k`, in the order the consumers met them.
    pub fn events_of(&mut self, rec: &TickRecord) -> &[FaultEvent] {
        self.events.clear();
        let events = &mut self.events;
        self.injector.record_events(rec, &mut |e| events.push(*e));
        &self.events
    }
}

/// Appends the JSON of `e` to `out`.
pub fn encode(e: &FaultEvent, out: &mut Vec<u8>) {
    let m = FaultMessage {
        tick: e.tick,
        fault: e.fault,
        channel: e.channel.name(),
        kind: e.kind.name(),
        before: e.before,
        after: e.after,
    };
    // Writing plain numbers and strings into a Vec cannot fail.
    let _ = serde_json::to_writer(out, &m);
}

/// One `/fault` message as read back.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct LoggedFault {
    pub tick: u64,
    pub fault: usize,
    pub channel: String,
    pub kind: String,
    pub before: f64,
    pub after: f64,
}

/// One `/fault` message as the reader decodes it: a number that was not finite (written as
/// JSON `null`) reads as NaN.
pub(crate) struct FaultRow {
    pub(crate) tick: u64,
    pub(crate) fault: u64,
    pub(crate) channel: String,
    pub(crate) kind: String,
    pub(crate) before: f64,
    pub(crate) after: f64,
}

/// Decodes one `/fault` message (unknown fields are refused, as for the other topics).
pub(crate) fn decode(bytes: &[u8]) -> Result<FaultRow, crate::DecodeError> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Msg {
        tick: u64,
        fault: u64,
        channel: String,
        kind: String,
        before: Option<f64>,
        after: Option<f64>,
    }
    let m: Msg = serde_json::from_slice(bytes)?;
    Ok(FaultRow {
        tick: m.tick,
        fault: m.fault,
        channel: m.channel,
        kind: m.kind,
        before: m.before.unwrap_or(f64::NAN),
        after: m.after.unwrap_or(f64::NAN),
    })
}

/// The `/fault` messages of a finished log, in file order (none for a run without signal
/// faults). For the report's fault windows and for checks; the physics reader ignores them.
pub fn read_fault_events(path: &std::path::Path) -> Result<Vec<LoggedFault>, crate::LogError> {
    let bytes = std::fs::read(path).map_err(crate::error::io_err(path, "reading the log"))?;
    let mut out = Vec::new();
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(crate::error::mcap_err(path, "reading the log's messages"))?;
    for m in stream {
        let m = m.map_err(crate::error::mcap_err(path, "reading the log's messages"))?;
        if m.channel.topic != FAULT_TOPIC {
            continue;
        }
        let e: LoggedFault =
            serde_json::from_slice(&m.data).map_err(|e| crate::LogError::Writer {
                path: path.to_path_buf(),
                detail: format!("a {FAULT_TOPIC} message does not decode: {e}"),
            })?;
        out.push(e);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{read_run, Recorder};

    /// A faulted run's log holds one `/fault` message per faulted sample, each with the
    /// producer's value (the logged sample) and what the consumer saw; the physics reads
    /// as before, without a warning. A run without faults has no `/fault` channel.
    #[test]
    fn a_faulted_run_logs_every_injected_sample() {
        let text = "duration = 0.5\n[controller]\nkind = \"osmc\"\n\
            [[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.1\nto = 0.15\n\
            [[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5\nfrom_tick = 200\nto_tick = 210\n";
        let scn = Scenario::from_toml_str(text, "f.toml").unwrap();
        let records = qc_scenario::run_in_process(&scn).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let meta = crate::meta::run_meta(&scn, text, &scn.to_toml_string(), "in-process");
        let rec = Recorder::start(&path, &meta, 64).unwrap();
        for r in &records {
            rec.sender().send_tick(r, [0; 4]).unwrap();
        }
        let stats = rec.finish(&serde_json::json!({})).unwrap();
        assert_eq!(stats.messages.get(FAULT_TOPIC), Some(&60));
        let events = read_fault_events(&path).unwrap();
        assert_eq!(events.len(), 60);
        let stuck = &events[0];
        assert_eq!((stuck.tick, stuck.channel.as_str()), (100, "meas.y2"));
        assert_eq!(stuck.kind, "stuck");
        for e in events.iter().filter(|e| e.channel == "meas.y2") {
            assert_eq!(e.before, records[e.tick as usize].meas.acc_s);
            assert_eq!(e.after, records[99].meas.acc_s);
        }
        let scaled: Vec<&LoggedFault> = events.iter().filter(|e| e.channel == "cmd.fa").collect();
        assert_eq!(scaled.len(), 10);
        for e in scaled {
            assert_eq!(e.before, records[e.tick as usize].cmd.fa);
            assert_eq!(e.after, 0.5 * e.before);
            // The plant applied the halved force over the next tick.
            assert_eq!(records[e.tick as usize + 1].plant.fa_applied, e.after);
        }
        let run = read_run(&path).unwrap();
        assert_eq!(run.records.len(), records.len());
        assert!(run.warnings.is_empty(), "{:?}", run.warnings);

        let plain = Scenario::from_toml_str("duration = 0.1\n", "p.toml").unwrap();
        let path = dir.path().join("plain.mcap");
        let meta = crate::meta::run_meta(&plain, "", &plain.to_toml_string(), "in-process");
        let rec = Recorder::start(&path, &meta, 64).unwrap();
        for r in &qc_scenario::run_in_process(&plain).unwrap() {
            rec.sender().send_tick(r, [0; 4]).unwrap();
        }
        let stats = rec.finish(&serde_json::json!({})).unwrap();
        assert_eq!(stats.messages.get(FAULT_TOPIC), None);
        assert!(crate::summary_counts(&path)
            .unwrap()
            .channels
            .iter()
            .all(|c| c.topic != FAULT_TOPIC));
    }
}
