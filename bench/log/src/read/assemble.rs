//! Reader, phase 3: the checked samples assembled, as one record per tick (the bench's form)
//! or as the typed columns of each topic ([`crate::columns`]).

use crate::codec::{CommandCodec, EstimateCodec, MeasCodec, PlantCodec, TimingCodec};
use crate::TickTiming;
use qc_stages::TickRecord;

use super::checks::Merged;
use super::decode::TIMING;

/// The first `n` ticks' records and timing (of a truncated file: the complete ticks only),
/// and the `/summary` message.
pub(super) fn records(
    m: &mut Merged,
    n: usize,
) -> (Vec<TickRecord>, Vec<TickTiming>, Option<serde_json::Value>) {
    let [p, me, e, c, t] = &m.samples;
    let n_rec = n.min(p.len()).min(me.len()).min(e.len()).min(c.len());
    let mut records = Vec::with_capacity(n_rec);
    for i in 0..n_rec {
        records.push(TickRecord {
            k: p.ticks[i],
            plant: PlantCodec::row(p, i),
            meas: MeasCodec::row(me, i),
            est: EstimateCodec::row(e, i),
            cmd: CommandCodec::row(c, i),
        });
    }
    let timing: Vec<TickTiming> = (0..n.min(t.len()))
        .map(|i| TimingCodec::row(&m.samples[TIMING], i))
        .collect();
    let summary = m.summary.pop().map(|s| s.value);
    (records, timing, summary)
}
