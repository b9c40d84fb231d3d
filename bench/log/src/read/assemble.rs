//! Reader, phase 3: the checked samples assembled into one record per tick.

use crate::TickTiming;
use qc_stages::TickRecord;

use super::decode::ChunkOut;

/// The first `n` ticks' records and timing (of a truncated file: the complete ticks only),
/// and the `/summary` message, straight from the per-chunk outputs (no intermediate copies).
pub(super) fn assemble(
    outs: &mut [ChunkOut],
    n: usize,
) -> (Vec<TickRecord>, Vec<TickTiming>, Option<serde_json::Value>) {
    let mut records = Vec::with_capacity(n);
    let mut plant = outs.iter().flat_map(|o| o.plant.iter());
    let mut meas = outs.iter().flat_map(|o| o.meas.iter());
    let mut est = outs.iter().flat_map(|o| o.est.iter());
    let mut cmd = outs.iter().flat_map(|o| o.cmd.iter());
    for k in 0..n as u64 {
        let (Some(p), Some(m), Some(e), Some(c)) =
            (plant.next(), meas.next(), est.next(), cmd.next())
        else {
            break;
        };
        records.push(TickRecord {
            k,
            plant: p.1,
            meas: m.1,
            est: e.1,
            cmd: c.1,
        });
    }
    let timing: Vec<TickTiming> = outs
        .iter()
        .flat_map(|o| o.timing.iter().copied())
        .take(n)
        .collect();
    let summary = outs.iter_mut().find_map(|o| o.summary.pop());
    (records, timing, summary)
}
