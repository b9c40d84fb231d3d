//! The log's format constants (topics, chunking, compression) and the run's metadata.

use serde::{Deserialize, Serialize};

/// Version of the log layout described in the module docs; written to the `qcbench` metadata.
pub const LOG_FORMAT: u32 = 1;
/// Simulated time per tick: t_k = k x TICK_NS.
pub const TICK_NS: u64 = 1_000_000;
/// Target uncompressed chunk size: about one second of a 1 kHz run.
pub const CHUNK_SIZE: u64 = 1 << 20;
/// zstd level. Level 1 gives smaller files than the default (3) on these JSON samples (36 vs
/// 42 MB per 100 s of a run) and costs less CPU to write and to read.
pub const COMPRESSION_LEVEL: u32 = 1;
/// zstd worker threads: 0 = compress on the recorder thread itself (one thread, no pool).
/// The recorder produces about 1 MB/s of JSON; encoding, compressing and writing it costs the
/// recorder thread ~10 us of CPU per tick (measured), ~1 % of a core at 1 kHz.
pub const COMPRESSION_THREADS: u32 = 0;
/// The four physics topics, in tick order.
pub const PHYSICS_TOPICS: [&str; 4] = ["/plant", "/meas", "/estimate", "/command"];
/// The timing topic.
pub const TIMING_TOPIC: &str = "/timing";
/// The summary topic (one message, written by [`Recorder::finish`](crate::Recorder::finish)).
pub const SUMMARY_TOPIC: &str = "/summary";
/// All six topics, in channel-id order (channel ids 1..=6 in files this module writes).
pub const TOPICS: [&str; 6] = [
    "/plant",
    "/meas",
    "/estimate",
    "/command",
    "/timing",
    "/summary",
];

/// Name of the attachment with the scenario as given.
pub(super) const SCENARIO_GIVEN: &str = "scenario.toml";
/// Name of the attachment with the scenario after `--set`.
pub(super) const SCENARIO_RESOLVED: &str = "scenario.resolved.toml";
/// The `qcbench` metadata key of [`RunMeta::fixed_ticks`] (absent: None).
pub(super) const FIXED_TICKS: &str = "fixed_ticks";
/// Largest chunk (compressed or not) the reader accepts; ours are ~1 MiB. It bounds what a
/// damaged chunk header can make the reader allocate.
pub(super) const CHUNK_LIMIT: usize = 256 << 20;
/// How much the reader asks of the file at a time.
pub(super) const READ_BLOCK: usize = 1 << 20;

/// What the log says about the run, besides the samples.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RunMeta {
    pub bench_version: String,
    pub scenario_name: String,
    /// The scenario TOML text as given.
    pub scenario_given: String,
    /// The scenario TOML text after `--set`.
    pub scenario_resolved: String,
    pub seed: u64,
    /// "in-process" | "multi-process ...".
    pub mode: String,
    /// The ring was asked for exactly this many ticks (`bench soak`, `bench latency`) instead of
    /// the scenario's own end: such a log is scored over the ticks it holds. None: the run
    /// ends as its scenario says (and logs made before this field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_ticks: Option<u64>,
}
