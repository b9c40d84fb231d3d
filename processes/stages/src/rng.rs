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
