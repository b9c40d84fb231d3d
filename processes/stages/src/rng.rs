//! Seeded, portable random streams: one per stage, derived from the scenario seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The stream of each stage that draws random numbers.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum StreamId {
    Road = 1,
    Sensor = 2,
}

/// ChaCha8 keyed by the scenario seed, on the stage's own stream: the streams are independent
/// and the values are the same on every platform.
pub fn stream(seed: u64, id: StreamId) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(id as u64);
    r
}

/// The first stream number of the signal faults' noise (`[[faults]]` kind `noise`): fault i of
/// the scenario draws from stream `FAULT_STREAM_BASE + i`, apart from the road's and the sensor's.
pub const FAULT_STREAM_BASE: u64 = 1 << 32;

/// The noise stream of the scenario's signal fault number `index` (its place in `[[faults]]`).
pub fn fault_stream(seed: u64, index: usize) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(FAULT_STREAM_BASE + index as u64);
    r
}
