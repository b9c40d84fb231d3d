//! The collector: assembles the samples of the plant, measurement, estimate and command topics
//! (the fifth, tick, is the scheduler's own release) into the run's preallocated records and
//! timing, checks that every topic delivers each tick once and in order, and streams every
//! completed tick to the recorder. The bench drains the three topics it is not woken by
//! (`ports::BenchPorts::drain`) after each release, while the ring works on the tick.

use super::MpError;
use qc_log::handover::LiveTx;
use qc_log::RecorderTx;
use qc_log::TickTiming;
use qc_stages::StageName;
use qc_stages::{Tick, TickRecord};
use qc_wire::{CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg, Topic, FLAG_STOP};

/// Per-topic receive state of the bench's collector (the preallocated records of the run).
pub(super) struct Collector {
    pub records: Vec<TickRecord>,
    pub timing: Vec<TickTiming>,
    /// Next expected tick per topic: plant, meas, estimate, command.
    pub next: [Tick; 4],
    /// The plant's stop message carries when command (last) reached it.
    pub stop_cmd_recv_ns: u64,
    pub plant_stopped: bool,
    pub meas_stopped: bool,
    pub est_stopped: bool,
    pub cmd_stopped: bool,
}

impl Collector {
    pub fn new(max_ticks: usize) -> Collector {
        Collector {
            records: vec![TickRecord::default(); max_ticks],
            timing: vec![TickTiming::default(); max_ticks],
            next: [0; 4],
            stop_cmd_recv_ns: 0,
            plant_stopped: false,
            meas_stopped: false,
            est_stopped: false,
            cmd_stopped: false,
        }
    }

    #[inline]
    fn slot(&self, idx: usize, topic: Topic, hdr: &Header) -> Result<usize, MpError> {
        let expected = self.next[idx];
        if hdr.tick != expected {
            let what = if hdr.tick < expected {
                "repeated or old tick"
            } else {
                "tick gap (lost samples)"
            };
            return Err(MpError::Protocol(format!(
                "bench: {what} on topic {}: expected tick {expected}, got tick {}",
                topic.name(),
                hdr.tick
            )));
        }
        if hdr.tick as usize >= self.records.len() {
            return Err(MpError::Protocol(format!(
                "bench: topic {} sent tick {} beyond the scenario's {} ticks",
                topic.name(),
                hdr.tick,
                self.records.len()
            )));
        }
        Ok(hdr.tick as usize)
    }

    #[inline]
    pub fn plant(&mut self, m: &PlantMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.plant_stopped = true;
            self.stop_cmd_recv_ns = m.hdr.cmd_recv_ns;
            return Ok(());
        }
        let i = self.slot(0, Topic::Plant, &m.hdr)?;
        self.records[i].k = m.hdr.tick;
        self.records[i].plant = m.body;
        let t = &mut self.timing[i];
        t.tick = m.hdr.tick;
        t.plant_in_ns = m.hdr.input_recv_ns;
        t.plant_pub_ns = m.hdr.publish_ns;
        if i > 0 {
            self.timing[i - 1].cmd_recv_ns = m.hdr.cmd_recv_ns;
        }
        self.next[0] += 1;
        Ok(())
    }

    #[inline]
    pub fn meas(&mut self, m: &MeasMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.meas_stopped = true;
            return Ok(());
        }
        let i = self.slot(1, Topic::Meas, &m.hdr)?;
        self.records[i].meas = m.body;
        self.timing[i].sensor_in_ns = m.hdr.input_recv_ns;
        self.timing[i].sensor_pub_ns = m.hdr.publish_ns;
        self.next[1] += 1;
        Ok(())
    }

    #[inline]
    pub fn est(&mut self, m: &EstimateMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.est_stopped = true;
            return Ok(());
        }
        let i = self.slot(2, Topic::Estimate, &m.hdr)?;
        self.records[i].est = m.body;
        self.timing[i].estimator_in_ns = m.hdr.input_recv_ns;
        self.timing[i].estimator_pub_ns = m.hdr.publish_ns;
        self.next[2] += 1;
        Ok(())
    }

    #[inline]
    pub fn cmd(&mut self, m: &CommandMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.cmd_stopped = true;
            return Ok(());
        }
        let i = self.slot(3, Topic::Command, &m.hdr)?;
        self.records[i].cmd = m.body;
        self.timing[i].controller_in_ns = m.hdr.input_recv_ns;
        self.timing[i].controller_pub_ns = m.hdr.publish_ns;
        self.next[3] += 1;
        Ok(())
    }

    /// Ticks whose four samples and whose timing are all in (the command's arrival at the plant,
    /// the end of the loop latency, comes with the plant's sample of the next tick).
    #[inline]
    pub fn complete(&self) -> u64 {
        self.next[0]
            .saturating_sub(1)
            .min(self.next[1])
            .min(self.next[2])
            .min(self.next[3])
    }

    /// Ticks whose four samples are in (timing possibly without its last end point).
    pub fn physics_complete(&self) -> u64 {
        self.next.iter().copied().min().unwrap_or(0)
    }
}

/// Streams completed ticks from the collector to the run's recorder and its live server, in
/// tick order, each once: the one per-tick hand-over of the control path.
pub(super) struct TickFeed<'a> {
    pub tx: Option<&'a RecorderTx>,
    pub live: Option<&'a LiveTx>,
    pub sent: u64,
}

impl TickFeed<'_> {
    /// Sends the ticks below `upto` not sent yet: a copy into the recorder's bounded channel
    /// per message (no allocation, no lock; blocks only when the recorder is seconds behind)
    /// and a copy into the live server's (never blocks: dropped and counted when full).
    #[inline]
    pub fn push(&mut self, c: &Collector, upto: u64) -> Result<(), MpError> {
        if self.tx.is_none() && self.live.is_none() {
            return Ok(());
        }
        while self.sent < upto {
            let i = self.sent as usize;
            let t = &c.timing[i];
            if let Some(tx) = self.tx {
                let pub_ns = [
                    t.plant_pub_ns,
                    t.sensor_pub_ns,
                    t.estimator_pub_ns,
                    t.controller_pub_ns,
                ];
                let err = |e: qc_log::LogError| MpError::Recorder(e.to_string());
                tx.send_tick(&c.records[i], pub_ns).map_err(err)?;
                tx.send_timing(t).map_err(err)?;
            }
            if let Some(live) = self.live {
                live.send_tick(&c.records[i]);
                live.send_timing(t);
            }
            self.sent += 1;
        }
        Ok(())
    }
}

/// The stage that should have produced tick `k` but did not, from what the bench received.
pub(super) fn stalled_stage(rec: &Collector, k: Tick) -> StageName {
    if rec.next[0] <= k {
        StageName::Plant
    } else if rec.next[1] <= k {
        StageName::Sensor
    } else if rec.next[2] <= k {
        StageName::Estimator
    } else {
        StageName::Controller
    }
}
