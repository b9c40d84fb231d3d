//! qc-log, the run log: every sample of a run in one MCAP file, written on the recorder's own thread,
//! and read back (bit for bit) for scoring, replay and comparison.
//!
//! # File layout
//! - MCAP header (library `qcbench/<version> mcap-rust/0.26.0`), then one zstd chunk with the six
//!   schemas and channels, two attachments, `scenario.toml` (the scenario as given) and
//!   `scenario.resolved.toml` (after `--set`), and a metadata record `qcbench` (bench version,
//!   scenario name, seed, mode, log format, tick length).
//! - The samples, in zstd (level 1) chunks: a chunk of the four physics topics for about
//!   [`CHUNK_SIZE`] bytes of JSON (~1.6 s of a run), then a chunk with the `/timing` of the same
//!   ticks, and so on. Each chunk is closed (and so readable after a crash) before the next one
//!   starts; timing in chunks of its own lets a reader that needs only the physics (scoring,
//!   [`ReadOptions::skip_timing`]) skip them without decompressing them.
//! - At [`Recorder::finish`]: one message on `/summary`, a metadata record `summary` and the MCAP
//!   summary section (statistics, chunk indexes, schemas and channels repeated).
//!
//! # Channels
//! One channel per topic, message encoding `json`, schema encoding `jsonschema`:
//!
//! | topic       | schema                 | one message per | fields (after `tick`)              |
//! |-------------|------------------------|-----------------|------------------------------------|
//! | `/plant`    | `qcbench.PlantSample`  | tick            | x1 x2 x3 x4 zr w acc_u acc_s fa_applied |
//! | `/meas`     | `qcbench.Measurement`  | tick            | acc_u acc_s fa_applied             |
//! | `/estimate` | `qcbench.Estimate`     | tick            | x1 x2 x3 x4 ds0 p55 window_std active stop |
//! | `/command`  | `qcbench.Command`      | tick            | fa fa_raw u s ex_abs active saturated |
//! | `/timing`   | `qcbench.TickTiming`   | tick (if sent)  | deadline_ns release_ns ... cmd_recv_ns |
//! | `/summary`  | `qcbench.Summary`      | run             | the run's summary object as given  |
//! | `/fault`    | `qcbench.FaultEvent`   | faulted sample  | fault channel kind before after (only with `[[faults]]`) |
//!
//! Each sample message is a flat JSON object `{"tick":k, <field>:<value>, ...}` in the field
//! order of the Rust struct. `log_time` is the simulated time t_k = k x 1 ms in ns;
//! `publish_time` is the sender's CLOCK_MONOTONIC publish time when known (multi-process runs),
//! else t_k; `sequence` is k (mod 2^32).
//!
//! # Numbers
//! The messages are written and read by serde_json ([`codec`]). An f64 field is written in the
//! shortest text that parses back to the same bits (ryu) and read back correctly rounded
//! (serde_json's `float_roundtrip` feature, enabled in the workspace), so every finite value,
//! -0.0 and subnormals included, comes back bit for bit.
//! NaN and +-inf are not JSON numbers: such a field is left out of the message and its exact
//! IEEE-754 bits are given, as 16 hex digits, under the same name in the object `nonfinite`,
//! e.g. `{"tick":7,"x1":0.1,...,"nonfinite":{"window_std":"7ff8000000000000"}}`. The schema
//! (generated from the message types by schemars) lists the f64 fields as `"type": "number"`
//! (not required) and `nonfinite` with one string property per f64 field, so the file stays
//! valid for a JSON-Schema validator and Foxglove shows a gap where a value is not finite. (A
//! `null` with `"type": ["number", "null"]` would be the other choice, but Foxglove's
//! jsonschema parser rejects type arrays.) The reader restores the bits exactly.
//!
//! # Checks when reading ([`read_run`])
//! Exactly one message per topic per tick, ticks 0..N contiguous on the four physics topics (and
//! on `/timing` if present); a missing or repeated message is an error naming the topic and
//! tick. A truncated file gives its readable prefix (whole chunks, whole ticks) with a warning;
//! a damaged file (CRC mismatch, undecodable chunk, bad record) and a file that is not MCAP give
//! an error naming the file. No input makes the reader panic.
//!
//! # Where things are
//! - [`format`]: the format constants (topics, chunking, compression) and [`RunMeta`];
//!   [`error`]: [`LogError`], with the typed reasons it carries ([`MessageError`], [`TickError`]).
//! - [`codec`]: the sample messages (serde + schemars) and their schemas.
//! - [`writer`]: the MCAP file of one run; [`recorder`]: the thread that owns it, fed from
//!   the control path.
//! - `open`: opening an MCAP file (its magic bytes) and reading its summary section.
//! - [`read`]: the reader in its phases (scan and decode, checks, assembly).
//! - [`info`]: the summary section, for `bench info`.
//! - [`synthetic`]: made-up runs for tests and `bench log-bench`.

mod codec;
pub mod columns;
mod error;
pub mod fault_log;
mod format;
pub mod handover;
mod info;
mod meta;
mod open;
mod read;
mod recorder;
mod synthetic;
mod tick_timing;
mod writer;

#[cfg(test)]
mod tests;

/// The message encoders and schemas, shared with the live server (the same JSON as the log).
pub use codec::{
    summary_schema, CommandCodec, EstimateCodec, MeasCodec, PlantCodec, TimingCodec, SUMMARY_NAME,
};
pub use columns::{read_columns, ColumnRun, Selection};
pub use error::{DecodeError, IncompleteLog, LogError, MessageError, TickError};
pub use fault_log::{read_fault_events, LoggedFault, FAULT_TOPIC};
pub use format::{
    RunMeta, CHUNK_SIZE, COMPRESSION_LEVEL, COMPRESSION_THREADS, LOG_FORMAT, PHYSICS_TOPICS,
    SUMMARY_TOPIC, TICK_NS, TIMING_TOPIC, TOPICS,
};
pub use info::{summary_counts, ChannelSummary, McapSummary};
pub use meta::run_meta;
pub use read::{read_run, read_run_with, LoggedRun, ReadOptions};
pub use recorder::{Recorder, RecorderTx};
pub use synthetic::{bench_log, synthetic_record, synthetic_timing, BenchFigures};
pub use tick_timing::{missed_deadline, TickTiming, DEFAULT_THRESHOLD_US};
pub use writer::RecordStats;
