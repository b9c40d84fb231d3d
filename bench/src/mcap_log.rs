//! The run log: every sample of a run in one MCAP file, written on the recorder's own thread,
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
//!
//! Each sample message is a flat JSON object `{"tick":k, <field>:<value>, ...}` in the field
//! order of the Rust struct. `log_time` is the simulated time t_k = k x 1 ms in ns;
//! `publish_time` is the sender's CLOCK_MONOTONIC publish time when known (multi-process runs),
//! else t_k; `sequence` is k (mod 2^32).
//!
//! # Numbers
//! f64 fields are written in the shortest text that parses back to the same bits (serde_json's
//! float formatter) and read back with Rust's correctly rounded parser, so every finite
//! value, -0.0 and subnormals included, comes back bit for bit. (serde_json's own parser is not
//! used for samples: without its `float_roundtrip` feature it may be one ulp off.)
//! NaN and +-inf are not JSON numbers: such a field is left out of the message and its exact
//! IEEE-754 bits are given, as 16 hex digits, under the same name in the object `nonfinite`,
//! e.g. `{"tick":7,"x1":0.1,...,"nonfinite":{"window_std":"7ff8000000000000"}}`. The schema
//! lists the f64 fields as `"type": "number"` (not required) and `nonfinite` with one string
//! property per f64 field, so the file stays valid for a JSON-Schema validator and Foxglove
//! shows a gap where a value is not finite. (A `null` with `"type": ["number", "null"]` would be
//! the other choice, but Foxglove's jsonschema parser rejects type arrays.) The reader restores
//! the bits exactly.
//!
//! # Checks when reading ([`read_run`])
//! Exactly one message per topic per tick, ticks 0..N contiguous on the four physics topics (and
//! on `/timing` if present); a missing or repeated message is an error naming the topic and
//! tick. A truncated file gives its readable prefix (whole chunks, whole ticks) with a warning;
//! a damaged file (CRC mismatch, undecodable chunk, bad record) and a file that is not MCAP give
//! an error naming the file. No input makes the reader panic.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{self, Receiver, Sender, TryRecvError, TrySendError};
use mcap::records::{op, MessageHeader, Metadata};
use mcap::sans_io::{
    LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent, SummaryReader,
    SummaryReaderOptions,
};
use mcap::{Attachment, Compression, McapError, WriteOptions, Writer};
use qc_stages::{Command, Estimate, Measurement, PlantSample, TickRecord};
use qc_wire::TickTiming;
use serde::{Deserialize, Serialize};
use serde_json::ser::Formatter as _;

/// Version of the log layout described above; written to the `qcbench` metadata.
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
/// The summary topic (one message, written by [`Recorder::finish`]).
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

const NONFINITE_NOTE: &str =
    "Left out when not finite (NaN, +-inf): its exact IEEE-754 bits are then in `nonfinite`.";
const SCENARIO_GIVEN: &str = "scenario.toml";
const SCENARIO_RESOLVED: &str = "scenario.resolved.toml";
/// Largest chunk (compressed or not) the reader accepts; ours are ~1 MiB. It bounds what a
/// damaged chunk header can make the reader allocate.
const CHUNK_LIMIT: usize = 256 << 20;
const READ_BLOCK: usize = 1 << 20;

// ---------------------------------------------------------------------------------------------
// Errors

/// Everything that can go wrong writing or reading a run log. Every variant names the file.
#[derive(Debug)]
pub enum LogError {
    /// Creating, writing, reading or seeking the file failed.
    Io {
        path: PathBuf,
        what: String,
        source: io::Error,
    },
    /// The MCAP layer failed while writing (usually an I/O error underneath).
    Mcap {
        path: PathBuf,
        what: String,
        source: McapError,
    },
    /// The file is not an MCAP file.
    NotMcap { path: PathBuf, detail: String },
    /// The file is a cut MCAP file with nothing usable in it (it ends before the run's metadata).
    Truncated { path: PathBuf, detail: String },
    /// The file is damaged: a CRC mismatch, a chunk that does not decompress, a bad record.
    Corrupt { path: PathBuf, detail: String },
    /// The file is a readable MCAP file but breaks the qcbench log contract (a missing or
    /// repeated message, a field that does not decode, a wrong schema, no qcbench metadata).
    Content { path: PathBuf, detail: String },
    /// The recorder's writer thread stopped (failed earlier, or the recorder is closed); the
    /// first error is repeated here and returned in full by [`Recorder::finish`].
    Writer { path: PathBuf, detail: String },
    /// Samples were handed to a [`RecorderTx`] after [`Recorder::finish`] had closed the log.
    LateSamples { path: PathBuf, count: u64 },
    /// A bug: the reader or writer panicked. Reported instead of unwinding into the caller.
    Internal { path: PathBuf, detail: String },
}

impl LogError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            LogError::Io { path, .. }
            | LogError::Mcap { path, .. }
            | LogError::NotMcap { path, .. }
            | LogError::Truncated { path, .. }
            | LogError::Corrupt { path, .. }
            | LogError::Content { path, .. }
            | LogError::Writer { path, .. }
            | LogError::LateSamples { path, .. }
            | LogError::Internal { path, .. } => path,
        }
    }
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path().display();
        match self {
            LogError::Io { what, source, .. } => write!(f, "{p}: {what}: {source}"),
            LogError::Mcap { what, source, .. } => match source {
                McapError::Io(e) => write!(f, "{p}: {what}: {e}"),
                e => write!(f, "{p}: {what}: {e}"),
            },
            LogError::NotMcap { detail, .. } => write!(f, "{p}: not an MCAP file: {detail}"),
            LogError::Truncated { detail, .. } => write!(f, "{p}: truncated: {detail}"),
            LogError::Corrupt { detail, .. } => write!(f, "{p}: damaged MCAP file: {detail}"),
            LogError::Content { detail, .. } => write!(f, "{p}: not a valid qcbench log: {detail}"),
            LogError::Writer { detail, .. } => write!(f, "{p}: recorder stopped: {detail}"),
            LogError::LateSamples { count, .. } => write!(
                f,
                "{p}: {count} sample(s) were sent after finish() closed the log and are not in it"
            ),
            LogError::Internal { detail, .. } => write!(f, "{p}: internal error: {detail}"),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LogError::Io { source, .. } => Some(source),
            LogError::Mcap { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn io_err(path: &Path, what: impl Into<String>) -> impl FnOnce(io::Error) -> LogError + '_ {
    let what = what.into();
    move |source| LogError::Io {
        path: path.to_path_buf(),
        what,
        source,
    }
}

fn mcap_err(path: &Path, what: impl Into<String>) -> impl FnOnce(McapError) -> LogError + '_ {
    let what = what.into();
    move |source| LogError::Mcap {
        path: path.to_path_buf(),
        what,
        source,
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_string()
    }
}

// ---------------------------------------------------------------------------------------------
// Run metadata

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
}

// ---------------------------------------------------------------------------------------------
// JSON text: writing

fn put_u64(out: &mut Vec<u8>, v: u64) {
    // itoa via serde_json's formatter; writing to a Vec cannot fail.
    let _ = serde_json::ser::CompactFormatter.write_u64(out, v);
}

/// Shortest round-trip text of a finite f64 (ryu, as serde_json writes it).
fn put_f64(out: &mut Vec<u8>, v: f64) {
    debug_assert!(v.is_finite());
    let _ = serde_json::ser::CompactFormatter.write_f64(out, v);
}

fn put_hex16(out: &mut Vec<u8>, bits: u64) {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    for i in (0..16).rev() {
        out.push(HEX[((bits >> (i * 4)) & 0xf) as usize]);
    }
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".to_string())
}

/// The jsonschema text of one sample type: properties in struct order, every field described.
fn schema_text(
    name: &str,
    desc: &str,
    tick_desc: &str,
    floats: &[(&str, &str)],
    ints: &[(&str, &str, u64)],
) -> String {
    let mut s = String::new();
    s.push_str("{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\"");
    s.push_str(&format!(
        ",\"title\":{},\"description\":{}",
        json_str(name),
        json_str(desc)
    ));
    s.push_str(",\"type\":\"object\",\"properties\":{");
    s.push_str(&format!(
        "\"tick\":{{\"type\":\"integer\",\"minimum\":0,\"description\":{}}}",
        json_str(tick_desc)
    ));
    for (f, d) in floats {
        s.push_str(&format!(
            ",{}:{{\"type\":\"number\",\"description\":{}}}",
            json_str(f),
            json_str(&format!("{d} {NONFINITE_NOTE}"))
        ));
    }
    for (f, d, max) in ints {
        s.push_str(&format!(
            ",{}:{{\"type\":\"integer\",\"minimum\":0,\"maximum\":{max},\"description\":{}}}",
            json_str(f),
            json_str(d)
        ));
    }
    if !floats.is_empty() {
        s.push_str(",\"nonfinite\":{\"type\":\"object\",\"description\":");
        s.push_str(&json_str(
            "Present only when some f64 field is NaN or +-inf: that field is left out above and \
             its IEEE-754 bits are given here as 16 hex digits (e.g. 7ff8000000000000 = NaN).",
        ));
        s.push_str(",\"properties\":{");
        for (i, (f, _)) in floats.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            s.push_str(&format!(
                "{}:{{\"type\":\"string\",\"pattern\":\"^[0-9a-f]{{16}}$\",\"description\":{}}}",
                json_str(f),
                json_str(&format!("IEEE-754 bits of `{f}` when it is not finite."))
            ));
        }
        s.push_str("},\"additionalProperties\":false}");
    }
    s.push_str("},\"required\":[\"tick\"");
    for (f, _, _) in ints {
        s.push_str(&format!(",{}", json_str(f)));
    }
    s.push_str("],\"additionalProperties\":false}");
    s
}

fn summary_schema() -> String {
    format!(
        "{{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":\"qcbench.Summary\",\
         \"description\":{},\"type\":\"object\",\"properties\":{{}},\"additionalProperties\":true}}",
        json_str(
            "The run's summary, written once at the end: metrics, timing percentiles, counts, as \
             produced by the bench (free-form object; a non-object summary is wrapped as \
             {\"value\": ...}). log_time = N x 1 ms for a run of N ticks."
        )
    )
}

// ---------------------------------------------------------------------------------------------
// JSON text: reading (an exact, allocation-light parser for our flat messages, and a general
// one for the summary)

struct Json<'a> {
    s: &'a [u8],
    i: usize,
}

const MAX_DEPTH: usize = 128;

impl<'a> Json<'a> {
    fn new(s: &'a [u8]) -> Self {
        Json { s, i: 0 }
    }

    fn err<T>(&self, what: &str) -> Result<T, String> {
        Err(format!("{what} at byte {} of the message", self.i))
    }

    #[inline]
    fn ws(&mut self) {
        while let Some(&c) = self.s.get(self.i) {
            if matches!(c, b' ' | b'\n' | b'\r' | b'\t') {
                self.i += 1;
            } else {
                break;
            }
        }
    }

    #[inline]
    fn eat(&mut self, c: u8) -> Result<(), String> {
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            Ok(())
        } else {
            self.err(&format!("expected `{}`", c as char))
        }
    }

    /// Consumes `lit` if the text continues with it.
    #[inline]
    fn lit(&mut self, lit: &[u8]) -> Option<()> {
        if self.s.get(self.i..self.i + lit.len()) == Some(lit) {
            self.i += lit.len();
            Some(())
        } else {
            None
        }
    }

    fn end(&mut self) -> Result<(), String> {
        self.ws();
        if self.i == self.s.len() {
            Ok(())
        } else {
            self.err("unexpected text after the object")
        }
    }

    /// Calls `f` for each member of an object, positioned at the member's value.
    #[inline]
    fn object(
        &mut self,
        mut f: impl FnMut(&mut Self, Cow<'a, [u8]>) -> Result<(), String>,
    ) -> Result<(), String> {
        self.ws();
        self.eat(b'{')?;
        self.ws();
        if self.s.get(self.i) == Some(&b'}') {
            self.i += 1;
            return Ok(());
        }
        loop {
            self.ws();
            let key = self.key()?;
            self.ws();
            self.eat(b':')?;
            self.ws();
            f(self, key)?;
            self.ws();
            match self.s.get(self.i) {
                Some(b',') => self.i += 1,
                Some(b'}') => {
                    self.i += 1;
                    return Ok(());
                }
                _ => return self.err("expected `,` or `}`"),
            }
        }
    }

    /// An object key as bytes. Keys are only compared with our (ASCII) field names, so the
    /// fast path (no escapes) skips UTF-8 validation; [`Json::value`] validates its keys.
    #[inline]
    fn key(&mut self) -> Result<Cow<'a, [u8]>, String> {
        let s = self.s;
        if s.get(self.i) != Some(&b'"') {
            return self.err("expected a key");
        }
        let start = self.i + 1;
        let mut i = start;
        while let Some(&c) = s.get(i) {
            match c {
                b'"' => {
                    self.i = i + 1;
                    return Ok(Cow::Borrowed(&s[start..i]));
                }
                b'\\' | 0..=0x1f => break,
                _ => i += 1,
            }
        }
        Ok(Cow::Owned(self.string()?.into_owned().into_bytes()))
    }

    fn string(&mut self) -> Result<Cow<'a, str>, String> {
        self.eat(b'"')?;
        let start = self.i;
        // Fast path: no escapes.
        while let Some(&c) = self.s.get(self.i) {
            match c {
                b'"' => {
                    let raw = &self.s[start..self.i];
                    self.i += 1;
                    return std::str::from_utf8(raw)
                        .map(Cow::Borrowed)
                        .map_err(|_| "invalid UTF-8 in a string".to_string());
                }
                b'\\' => break,
                0..=0x1f => return self.err("control character in a string"),
                _ => self.i += 1,
            }
        }
        let mut buf: Vec<u8> = self.s[start..self.i].to_vec();
        loop {
            let Some(&c) = self.s.get(self.i) else {
                return self.err("unterminated string");
            };
            self.i += 1;
            match c {
                b'"' => {
                    return String::from_utf8(buf)
                        .map(Cow::Owned)
                        .map_err(|_| "invalid UTF-8 in a string".to_string())
                }
                b'\\' => {
                    let Some(&e) = self.s.get(self.i) else {
                        return self.err("unterminated escape");
                    };
                    self.i += 1;
                    match e {
                        b'"' => buf.push(b'"'),
                        b'\\' => buf.push(b'\\'),
                        b'/' => buf.push(b'/'),
                        b'b' => buf.push(8),
                        b'f' => buf.push(12),
                        b'n' => buf.push(b'\n'),
                        b'r' => buf.push(b'\r'),
                        b't' => buf.push(b'\t'),
                        b'u' => {
                            let mut cp = self.hex4()?;
                            if (0xd800..0xdc00).contains(&cp) {
                                if self.s.get(self.i) != Some(&b'\\')
                                    || self.s.get(self.i + 1) != Some(&b'u')
                                {
                                    return self.err("unpaired surrogate");
                                }
                                self.i += 2;
                                let lo = self.hex4()?;
                                if !(0xdc00..0xe000).contains(&lo) {
                                    return self.err("unpaired surrogate");
                                }
                                cp = 0x10000 + ((cp - 0xd800) << 10) + (lo - 0xdc00);
                            }
                            let Some(ch) = char::from_u32(cp) else {
                                return self.err("invalid \\u escape");
                            };
                            let mut tmp = [0u8; 4];
                            buf.extend_from_slice(ch.encode_utf8(&mut tmp).as_bytes());
                        }
                        _ => return self.err("invalid escape"),
                    }
                }
                0..=0x1f => return self.err("control character in a string"),
                c => buf.push(c),
            }
        }
    }

    fn hex4(&mut self) -> Result<u32, String> {
        let Some(h) = self.s.get(self.i..self.i + 4) else {
            return self.err("short \\u escape");
        };
        let h = std::str::from_utf8(h).map_err(|_| "invalid \\u escape".to_string())?;
        let v = u32::from_str_radix(h, 16).map_err(|_| "invalid \\u escape".to_string())?;
        self.i += 4;
        Ok(v)
    }

    /// Scans one JSON number (strict grammar) and returns its text and whether it is an integer.
    #[inline]
    fn number(&mut self) -> Result<(&'a str, bool), String> {
        let s = self.s;
        let start = self.i;
        let mut i = self.i;
        if s.get(i) == Some(&b'-') {
            i += 1;
        }
        match s.get(i) {
            Some(b'0') => i += 1,
            Some(b'1'..=b'9') => {
                while matches!(s.get(i), Some(b'0'..=b'9')) {
                    i += 1;
                }
            }
            _ => {
                self.i = i;
                return if matches!(s.get(i), Some(b'n')) && s[i..].starts_with(b"null") {
                    self.err("null where a number is expected")
                } else {
                    self.err("expected a number")
                };
            }
        }
        let mut int = true;
        if s.get(i) == Some(&b'.') {
            int = false;
            i += 1;
            if !matches!(s.get(i), Some(b'0'..=b'9')) {
                self.i = i;
                return self.err("bad number");
            }
            while matches!(s.get(i), Some(b'0'..=b'9')) {
                i += 1;
            }
        }
        if matches!(s.get(i), Some(b'e' | b'E')) {
            int = false;
            i += 1;
            if matches!(s.get(i), Some(b'+' | b'-')) {
                i += 1;
            }
            if !matches!(s.get(i), Some(b'0'..=b'9')) {
                self.i = i;
                return self.err("bad number");
            }
            while matches!(s.get(i), Some(b'0'..=b'9')) {
                i += 1;
            }
        }
        self.i = i;
        // SAFETY: s[start..i] holds only bytes matched above (`-`, `+`, `.`, `e`, `E`, digits),
        // all ASCII, so it is valid UTF-8. (Revalidating it was 15 % of the read time.)
        let text = unsafe { std::str::from_utf8_unchecked(&s[start..i]) };
        Ok((text, int))
    }

    /// A number as f64, correctly rounded (so the shortest round-trip text gives the same bits).
    #[inline]
    fn f64(&mut self) -> Result<f64, String> {
        let (text, _) = self.number()?;
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("number {text} is out of the f64 range")),
        }
    }

    #[inline]
    fn uint(&mut self) -> Result<u64, String> {
        // Fast path: plain digits (what we write), accumulated while scanning.
        let s = self.s;
        let mut i = self.i;
        let mut v: u64 = 0;
        match s.get(i) {
            Some(b'0') => i += 1,
            Some(b'1'..=b'9') => {
                while let Some(&c @ b'0'..=b'9') = s.get(i) {
                    match v
                        .checked_mul(10)
                        .and_then(|x| x.checked_add(u64::from(c - b'0')))
                    {
                        Some(x) => v = x,
                        None => return self.uint_slow(),
                    }
                    i += 1;
                }
            }
            _ => return self.uint_slow(),
        }
        if matches!(s.get(i), Some(b'.' | b'e' | b'E' | b'0'..=b'9')) {
            return self.uint_slow();
        }
        self.i = i;
        Ok(v)
    }

    #[cold]
    fn uint_slow(&mut self) -> Result<u64, String> {
        let (text, int) = self.number()?;
        if !int || text.starts_with('-') {
            return Err(format!("expected an unsigned integer, found {text}"));
        }
        text.parse::<u64>()
            .map_err(|_| format!("integer {text} is out of range"))
    }

    #[inline]
    fn uint_as<T: TryFrom<u64>>(&mut self) -> Result<T, String> {
        let v = self.uint()?;
        T::try_from(v).map_err(|_| format!("integer {v} is out of range"))
    }

    fn hex_bits(&mut self) -> Result<u64, String> {
        let s = self.string()?;
        if s.len() != 16 {
            return Err(format!("nonfinite bits `{s}` are not 16 hex digits"));
        }
        u64::from_str_radix(&s, 16).map_err(|_| format!("nonfinite bits `{s}` are not hex"))
    }

    /// Any JSON value, numbers exact (integers as u64/i64 when they fit, else correctly
    /// rounded f64).
    fn value(&mut self, depth: usize) -> Result<serde_json::Value, String> {
        use serde_json::Value;
        if depth > MAX_DEPTH {
            return self.err("nesting too deep");
        }
        self.ws();
        match self.s.get(self.i) {
            Some(b'{') => {
                let mut map = serde_json::Map::new();
                self.object(|p, k| {
                    let k = String::from_utf8(k.into_owned())
                        .map_err(|_| "invalid UTF-8 in a key".to_string())?;
                    let v = p.value(depth + 1)?;
                    map.insert(k, v);
                    Ok(())
                })?;
                Ok(Value::Object(map))
            }
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                self.ws();
                if self.s.get(self.i) == Some(&b']') {
                    self.i += 1;
                    return Ok(Value::Array(items));
                }
                loop {
                    items.push(self.value(depth + 1)?);
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b']') => {
                            self.i += 1;
                            return Ok(Value::Array(items));
                        }
                        _ => return self.err("expected `,` or `]`"),
                    }
                }
            }
            Some(b'"') => Ok(Value::String(self.string()?.into_owned())),
            Some(b't') if self.s[self.i..].starts_with(b"true") => {
                self.i += 4;
                Ok(Value::Bool(true))
            }
            Some(b'f') if self.s[self.i..].starts_with(b"false") => {
                self.i += 5;
                Ok(Value::Bool(false))
            }
            Some(b'n') if self.s[self.i..].starts_with(b"null") => {
                self.i += 4;
                Ok(Value::Null)
            }
            _ => {
                let (text, int) = self.number()?;
                if int {
                    if let Ok(u) = text.parse::<u64>() {
                        return Ok(Value::from(u));
                    }
                    if let Ok(i) = text.parse::<i64>() {
                        return Ok(Value::from(i));
                    }
                }
                let v: f64 = text.parse().map_err(|_| format!("bad number {text}"))?;
                serde_json::Number::from_f64(v)
                    .map(Value::Number)
                    .ok_or_else(|| format!("number {text} is out of the f64 range"))
            }
        }
    }
}

/// Parses a complete JSON document (exact numbers).
fn parse_json_value(bytes: &[u8]) -> Result<serde_json::Value, String> {
    let mut p = Json::new(bytes);
    let v = p.value(0)?;
    p.end()?;
    Ok(v)
}

// ---------------------------------------------------------------------------------------------
// Codecs: one per sample type, generated from one field table (schema, writer and reader agree
// by construction).

macro_rules! sample_codec {
    (
        $codec:ident for $ty:ty, name = $name:literal, desc = $desc:literal, tick = $tickd:literal,
        floats { $($f:ident : $fd:literal,)* }
        ints($int:ty) { $($i:ident : $id:literal,)* }
    ) => {
        struct $codec;

        impl $codec {
            const NAME: &'static str = $name;

            fn schema() -> String {
                schema_text(
                    $name,
                    $desc,
                    $tickd,
                    &[$((stringify!($f), $fd)),*],
                    &[$((stringify!($i), $id, <$int>::MAX as u64)),*],
                )
            }

            #[inline]
            #[allow(unused_mut, unused_assignments, unused_variables)]
            fn encode(tick: u64, v: &$ty, out: &mut Vec<u8>) {
                out.extend_from_slice(b"{\"tick\":");
                put_u64(out, tick);
                $(
                    if v.$f.is_finite() {
                        out.extend_from_slice(concat!(",\"", stringify!($f), "\":").as_bytes());
                        put_f64(out, v.$f);
                    }
                )*
                $(
                    out.extend_from_slice(concat!(",\"", stringify!($i), "\":").as_bytes());
                    put_u64(out, u64::from(v.$i));
                )*
                let nonfinite: &[bool] = &[$(!v.$f.is_finite()),*];
                if nonfinite.iter().any(|&b| b) {
                    out.extend_from_slice(b",\"nonfinite\":{");
                    let mut first = true;
                    $(
                        if !v.$f.is_finite() {
                            if !first {
                                out.push(b',');
                            }
                            first = false;
                            out.extend_from_slice(concat!("\"", stringify!($f), "\":\"").as_bytes());
                            put_hex16(out, v.$f.to_bits());
                            out.push(b'"');
                        }
                    )*
                    out.push(b'}');
                }
                out.push(b'}');
            }

            /// Decodes one message: the fast path reads exactly what [`Self::encode`] writes
            /// for finite values (fields in order, no whitespace); anything else (a non-finite
            /// field, other formatting, an error) goes through the general parser.
            #[inline]
            fn decode(bytes: &[u8]) -> Result<(u64, $ty), String> {
                match Self::decode_fast(bytes) {
                    Some(r) => Ok(r),
                    None => Self::decode_general(bytes),
                }
            }

            #[inline]
            #[allow(unused_mut)]
            fn decode_fast(bytes: &[u8]) -> Option<(u64, $ty)> {
                let mut p = Json::new(bytes);
                p.lit(b"{\"tick\":")?;
                let tick = p.uint().ok()?;
                let mut v = <$ty>::default();
                $(
                    p.lit(concat!(",\"", stringify!($f), "\":").as_bytes())?;
                    v.$f = p.f64().ok()?;
                )*
                $(
                    p.lit(concat!(",\"", stringify!($i), "\":").as_bytes())?;
                    v.$i = p.uint_as::<$int>().ok()?;
                )*
                (p.i + 1 == bytes.len() && bytes[p.i] == b'}').then_some((tick, v))
            }

            #[allow(unused_mut, unused_variables, unreachable_code, non_snake_case)]
            fn decode_general(bytes: &[u8]) -> Result<(u64, $ty), String> {
                #[derive(Default)]
                #[allow(non_snake_case)]
                struct Seen { tick: bool, nonfinite: bool, $($f: bool,)* $($i: bool,)* }
                #[derive(Default)]
                #[allow(non_snake_case)]
                struct SeenNf { $($f: bool,)* }
                let mut v = <$ty>::default();
                let mut tick = 0u64;
                let mut seen = Seen::default();
                let mut nf = SeenNf::default();
                let mut p = Json::new(bytes);
                p.object(|p, key| {
                    match &*key {
                        b"tick" => {
                            if seen.tick { return Err("field `tick` given twice".into()); }
                            seen.tick = true;
                            tick = p.uint()?;
                        }
                        $(
                            k if k == stringify!($f).as_bytes() => {
                                if seen.$f {
                                    return Err(concat!("field `", stringify!($f), "` given twice").into());
                                }
                                seen.$f = true;
                                v.$f = p.f64().map_err(|e| format!("field `{}`: {e}", stringify!($f)))?;
                            }
                        )*
                        $(
                            k if k == stringify!($i).as_bytes() => {
                                if seen.$i {
                                    return Err(concat!("field `", stringify!($i), "` given twice").into());
                                }
                                seen.$i = true;
                                v.$i = p.uint_as::<$int>().map_err(|e| format!("field `{}`: {e}", stringify!($i)))?;
                            }
                        )*
                        b"nonfinite" => {
                            if seen.nonfinite { return Err("field `nonfinite` given twice".into()); }
                            seen.nonfinite = true;
                            p.object(|p, k| {
                                match &*k {
                                    $(
                                        k if k == stringify!($f).as_bytes() => {
                                            if nf.$f {
                                                return Err(concat!("nonfinite.", stringify!($f), " given twice").into());
                                            }
                                            nf.$f = true;
                                            let bits = p.hex_bits()?;
                                            let x = f64::from_bits(bits);
                                            if x.is_finite() {
                                                return Err(format!(
                                                    "nonfinite.{} = {bits:016x} is a finite value",
                                                    stringify!($f)
                                                ));
                                            }
                                            v.$f = x;
                                        }
                                    )*
                                    other => return Err(format!("unknown field `nonfinite.{}`", String::from_utf8_lossy(other))),
                                }
                                Ok(())
                            })?;
                        }
                        other => return Err(format!("unknown field `{}`", String::from_utf8_lossy(other))),
                    }
                    Ok(())
                })?;
                p.end()?;
                if !seen.tick {
                    return Err("field `tick` is missing".into());
                }
                $(
                    match (seen.$f, nf.$f) {
                        (true, false) | (false, true) => {}
                        (false, false) => return Err(concat!("field `", stringify!($f), "` is missing").into()),
                        (true, true) => return Err(concat!(
                            "field `", stringify!($f), "` is given both as a number and in `nonfinite`"
                        ).into()),
                    }
                )*
                $(
                    if !seen.$i {
                        return Err(concat!("field `", stringify!($i), "` is missing").into());
                    }
                )*
                Ok((tick, v))
            }
        }
    };
}

sample_codec! {
    PlantCodec for PlantSample, name = "qcbench.PlantSample",
    desc = "The plant's true sample k: the state at t_k, the true accelerations at t_k under the force held over [t_{k-1}, t_k], and that force.",
    tick = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).",
    floats {
        x1: "Tyre deflection zr - zu, m.",
        x2: "Suspension deflection zu - zs from static equilibrium, m.",
        x3: "Unsprung velocity, m/s.",
        x4: "Sprung velocity, m/s.",
        zr: "Road height, m.",
        w: "The road's white-noise input held over the last interval, m/s.",
        acc_u: "True unsprung acceleration x3', m/s^2.",
        acc_s: "True sprung acceleration x4', m/s^2.",
        fa_applied: "Actuator force held over [t_{k-1}, t_k] (Fa_{k-1}), N.",
    }
    ints(u32) {}
}

sample_codec! {
    MeasCodec for Measurement, name = "qcbench.Measurement",
    desc = "The sensor stage's measurement k: noisy accelerations, plus the applied force that the actuator reports.",
    tick = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).",
    floats {
        acc_u: "Measured (noisy) unsprung acceleration, m/s^2.",
        acc_s: "Measured (noisy) sprung acceleration, m/s^2.",
        fa_applied: "Applied force reported by the actuator (Fa_{k-1}, passed through unchanged), N.",
    }
    ints(u32) {}
}

sample_codec! {
    EstimateCodec for Estimate, name = "qcbench.Estimate",
    desc = "The estimator's output k.",
    tick = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).",
    floats {
        x1: "Estimated tyre deflection x1, m.",
        x2: "Estimated suspension deflection x2, m.",
        x3: "Estimated unsprung velocity x3, m/s.",
        x4: "Estimated sprung velocity x4, m/s.",
        ds0: "The d_s0 phase's current estimate (x5), or the d_s0 in use in the active phase, m.",
        p55: "P55 of the 5-state EKF (0 in the active phase).",
        window_std: "Sample standard deviation of the stop rule's window (-1 while not full).",
    }
    ints(u32) {
        active: "1 when this tick belongs to the active phase (the controller acts), else 0.",
        stop: "How the d_s0 phase ended (Ds0Stop): 0 running, 1 rule, 2 max_time, 3 rejected, 4 fixed.",
    }
}

sample_codec! {
    CommandCodec for Command, name = "qcbench.Command",
    desc = "The controller's command k: the force applied over [t_k, t_{k+1}].",
    tick = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).",
    floats {
        fa: "Commanded force after saturation, N.",
        fa_raw: "Commanded force before saturation, N.",
        u: "The controller's virtual input u (commanded sprung acceleration), m/s^2.",
        s: "Sliding variable S (OSMC) or the IOSMC's Ua; 0 for passive.",
        ex_abs: "|E x_hat| (OSMC, sec 5.7); 0 otherwise.",
    }
    ints(u32) {
        active: "1 when the controller acted this tick (active phase), else 0.",
        saturated: "1 when the force was saturated, else 0.",
    }
}

sample_codec! {
    TimingCodec for TickTiming, name = "qcbench.TickTiming",
    desc = "The timing of one tick as seen by the bench: CLOCK_MONOTONIC nanoseconds, 0 where not applicable (e.g. in-process runs). Not deterministic, unlike the physics.",
    tick = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).",
    floats {}
    ints(u64) {
        deadline_ns: "Paced runs: the wall-clock deadline of tick k; 0 for --pace max.",
        release_ns: "When the scheduler published tick k's release.",
        plant_in_ns: "Plant: inputs of tick k complete.",
        plant_pub_ns: "Plant: true sample k published.",
        sensor_in_ns: "Sensor: inputs of tick k complete.",
        sensor_pub_ns: "Sensor: measurement k published.",
        estimator_in_ns: "Estimator: inputs of tick k complete.",
        estimator_pub_ns: "Estimator: estimate k published.",
        controller_in_ns: "Controller: inputs of tick k complete.",
        controller_pub_ns: "Controller: command k published.",
        cmd_recv_ns: "When the plant received command k (for the last tick, when the scheduler received it).",
    }
}

// ---------------------------------------------------------------------------------------------
// The writer (runs on the recorder thread; also used directly by tests to craft files)

/// What the writer writes to: a file, or in tests a file that fails on purpose.
trait Sink: Write + Seek + Send {
    fn sync(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Sink for File {
    fn sync(&mut self) -> io::Result<()> {
        self.sync_data()
    }
}

type OpenSink = Box<dyn FnOnce(&Path) -> io::Result<Box<dyn Sink>> + Send>;

/// Knobs for tests; production uses the defaults.
struct Hooks {
    open: OpenSink,
    /// Sleep after each message (a deliberately slow consumer).
    per_message_delay: Duration,
    chunk_size: u64,
    /// CPUs the writer thread is pinned to (empty: inherited).
    cpus: Vec<usize>,
}

impl Default for Hooks {
    fn default() -> Self {
        Hooks {
            open: Box::new(|p: &Path| Ok(Box::new(File::create(p)?) as Box<dyn Sink>)),
            per_message_delay: Duration::ZERO,
            chunk_size: CHUNK_SIZE,
            cpus: Vec::new(),
        }
    }
}

/// Per-run counters of the recorder.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RecordStats {
    pub path: PathBuf,
    /// Tick records written (one message on each physics topic per tick record).
    pub ticks: u64,
    /// Timing records written.
    pub timing_ticks: u64,
    /// Messages written per topic (all six topics listed).
    pub messages: BTreeMap<String, u64>,
    /// Uncompressed JSON payload bytes per topic.
    pub payload_bytes: BTreeMap<String, u64>,
    /// Size of the finished file.
    pub file_bytes: u64,
    /// MCAP chunks written.
    pub chunks: u32,
    /// How often a sender found the channel full and had to wait (back-pressure events).
    pub sender_blocked: u64,
    /// Ticks handed over out of order (not 0, 1, 2, ...): the first few, then a count. The file
    /// holds what was sent; [`read_run`] rejects such a log.
    pub problems: Vec<String>,
}

impl RecordStats {
    /// The end-of-run check: one message per topic per tick on the physics topics, the same
    /// number on `/timing` (or none), one `/summary`, and no tick handed over out of order.
    pub fn check_complete(&self) -> Result<(), String> {
        if !self.problems.is_empty() {
            return Err(format!("ticks out of order: {}", self.problems.join("; ")));
        }
        for t in PHYSICS_TOPICS {
            let n = self.messages.get(t).copied().unwrap_or(0);
            if n != self.ticks {
                return Err(format!("{t} has {n} messages for {} ticks", self.ticks));
            }
        }
        if self.timing_ticks != 0 && self.timing_ticks != self.ticks {
            return Err(format!(
                "{TIMING_TOPIC} has {} messages for {} ticks",
                self.timing_ticks, self.ticks
            ));
        }
        if self.messages.get(SUMMARY_TOPIC).copied().unwrap_or(0) != 1 {
            return Err(format!("{SUMMARY_TOPIC} does not have exactly one message"));
        }
        Ok(())
    }
}

const MAX_PROBLEMS: usize = 16;

struct WriterState {
    path: PathBuf,
    w: Option<Writer<BufWriter<Box<dyn Sink>>>>,
    ch: [u16; 6],
    buf: Vec<u8>,
    counts: [u64; 6],
    bytes: [u64; 6],
    next_tick: u64,
    next_timing: u64,
    problems: Vec<String>,
    problem_count: u64,
    /// Chunks are closed by us, not by mcap, so that physics and timing go to separate chunks
    /// (a reader that needs only the physics skips the timing chunks without decompressing
    /// them): physics payload bytes in the open chunk, and the timing held back meanwhile.
    chunk_size: u64,
    group_bytes: u64,
    pending_timing: Vec<TickTiming>,
}

/// Timing records held back at most before a chunk group is closed anyway.
const MAX_PENDING_TIMING: usize = 8192;

impl WriterState {
    fn open(
        path: &Path,
        meta: &RunMeta,
        hooks_open: OpenSink,
        chunk_size: u64,
    ) -> Result<Self, LogError> {
        let sink = hooks_open(path).map_err(io_err(path, "creating the log file"))?;
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(COMPRESSION_LEVEL)
            .compression_threads(COMPRESSION_THREADS)
            .chunk_size(None)
            .library(format!(
                "qcbench/{} {}",
                meta.bench_version,
                mcap::LIBRARY_IDENTIFIER
            ));
        let mut w = opts
            .create(BufWriter::with_capacity(256 << 10, sink))
            .map_err(mcap_err(path, "writing the MCAP header"))?;
        let schemas = [
            (PlantCodec::NAME, PlantCodec::schema()),
            (MeasCodec::NAME, MeasCodec::schema()),
            (EstimateCodec::NAME, EstimateCodec::schema()),
            (CommandCodec::NAME, CommandCodec::schema()),
            (TimingCodec::NAME, TimingCodec::schema()),
            ("qcbench.Summary", summary_schema()),
        ];
        let mut ch = [0u16; 6];
        for (i, (name, text)) in schemas.iter().enumerate() {
            let sid = w
                .add_schema(name, "jsonschema", text.as_bytes())
                .map_err(mcap_err(path, format!("writing schema {name}")))?;
            ch[i] = w
                .add_channel(sid, TOPICS[i], "json", &BTreeMap::new())
                .map_err(mcap_err(path, format!("writing channel {}", TOPICS[i])))?;
        }
        for (name, text) in [
            (SCENARIO_GIVEN, &meta.scenario_given),
            (SCENARIO_RESOLVED, &meta.scenario_resolved),
        ] {
            w.attach(&Attachment {
                log_time: 0,
                create_time: 0,
                name: name.to_string(),
                media_type: "application/toml".to_string(),
                data: Cow::Borrowed(text.as_bytes()),
            })
            .map_err(mcap_err(path, format!("writing attachment {name}")))?;
        }
        let mut md = BTreeMap::new();
        md.insert("bench_version".to_string(), meta.bench_version.clone());
        md.insert("scenario_name".to_string(), meta.scenario_name.clone());
        md.insert("seed".to_string(), meta.seed.to_string());
        md.insert("mode".to_string(), meta.mode.clone());
        md.insert("log_format".to_string(), LOG_FORMAT.to_string());
        md.insert("tick_ns".to_string(), TICK_NS.to_string());
        md.insert(
            "nonfinite".to_string(),
            "NaN/inf f64 fields are left out of the message; their IEEE-754 bits are in the object `nonfinite` as 16 hex digits".to_string(),
        );
        w.write_metadata(&Metadata {
            name: "qcbench".to_string(),
            metadata: md,
        })
        .map_err(mcap_err(path, "writing the qcbench metadata"))?;
        // Put the start of the file on disk now: a run that dies early still leaves its metadata.
        w.flush()
            .map_err(mcap_err(path, "flushing the log header"))?;
        Ok(WriterState {
            path: path.to_path_buf(),
            w: Some(w),
            ch,
            buf: Vec::with_capacity(1024),
            counts: [0; 6],
            bytes: [0; 6],
            next_tick: 0,
            next_timing: 0,
            problems: Vec::new(),
            problem_count: 0,
            chunk_size,
            group_bytes: 0,
            pending_timing: Vec::with_capacity(MAX_PENDING_TIMING),
        })
    }

    /// Closes the open physics chunk, then writes the held-back timing as its own chunk.
    fn close_group(&mut self) -> Result<(), LogError> {
        let Some(w) = self.w.as_mut() else {
            return Ok(());
        };
        if self.group_bytes > 0 {
            w.flush().map_err(mcap_err(&self.path, "closing a chunk"))?;
            self.group_bytes = 0;
        }
        if !self.pending_timing.is_empty() {
            let pending = std::mem::take(&mut self.pending_timing);
            for tt in &pending {
                let k = tt.tick;
                let t = k.saturating_mul(TICK_NS);
                self.buf.clear();
                TimingCodec::encode(k, tt, &mut self.buf);
                self.write_buf(4, k, t, t)?;
            }
            self.pending_timing = pending;
            self.pending_timing.clear();
            if let Some(w) = self.w.as_mut() {
                w.flush().map_err(mcap_err(&self.path, "closing a chunk"))?;
            }
        }
        Ok(())
    }

    fn problem(&mut self, p: String) {
        self.problem_count += 1;
        if self.problems.len() < MAX_PROBLEMS {
            self.problems.push(p);
        }
    }

    /// Writes `self.buf` as one message of topic `t`.
    fn write_buf(
        &mut self,
        t: usize,
        tick: u64,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), LogError> {
        let header = MessageHeader {
            channel_id: self.ch[t],
            sequence: tick as u32,
            log_time,
            publish_time,
        };
        let Some(w) = self.w.as_mut() else {
            return Err(LogError::Writer {
                path: self.path.clone(),
                detail: "log already closed".into(),
            });
        };
        w.write_to_known_channel(&header, &self.buf)
            .map_err(mcap_err(
                &self.path,
                format!("writing {} tick {tick}", TOPICS[t]),
            ))?;
        self.counts[t] += 1;
        self.bytes[t] += self.buf.len() as u64;
        if t < 4 {
            self.group_bytes += self.buf.len() as u64;
        }
        Ok(())
    }

    fn write_tick(&mut self, rec: &TickRecord, pub_ns: [u64; 4]) -> Result<(), LogError> {
        let k = rec.k;
        if k != self.next_tick {
            self.problem(format!(
                "tick {k} recorded where tick {} was expected",
                self.next_tick
            ));
        }
        self.next_tick = k.wrapping_add(1);
        let t = k.saturating_mul(TICK_NS);
        let pt = |i: usize| if pub_ns[i] != 0 { pub_ns[i] } else { t };
        self.buf.clear();
        PlantCodec::encode(k, &rec.plant, &mut self.buf);
        self.write_buf(0, k, t, pt(0))?;
        self.buf.clear();
        MeasCodec::encode(k, &rec.meas, &mut self.buf);
        self.write_buf(1, k, t, pt(1))?;
        self.buf.clear();
        EstimateCodec::encode(k, &rec.est, &mut self.buf);
        self.write_buf(2, k, t, pt(2))?;
        self.buf.clear();
        CommandCodec::encode(k, &rec.cmd, &mut self.buf);
        self.write_buf(3, k, t, pt(3))?;
        if self.group_bytes >= self.chunk_size {
            self.close_group()?;
        }
        Ok(())
    }

    fn write_timing(&mut self, tt: &TickTiming) -> Result<(), LogError> {
        let k = tt.tick;
        if k != self.next_timing {
            self.problem(format!(
                "timing of tick {k} recorded where tick {} was expected",
                self.next_timing
            ));
        }
        self.next_timing = k.wrapping_add(1);
        self.pending_timing.push(*tt);
        if self.pending_timing.len() >= MAX_PENDING_TIMING {
            self.close_group()?;
        }
        Ok(())
    }

    fn counts_map(&self, v: &[u64; 6]) -> BTreeMap<String, u64> {
        TOPICS
            .iter()
            .zip(v.iter())
            .map(|(t, n)| (t.to_string(), *n))
            .collect()
    }

    /// Writes the summary message and metadata, finishes the MCAP file and syncs it.
    fn finish(
        &mut self,
        summary: &serde_json::Value,
        sender_blocked: u64,
    ) -> Result<RecordStats, LogError> {
        self.close_group()?;
        let path = self.path.clone();
        let ticks = self.counts[0];
        let t_end = self.next_tick.saturating_mul(TICK_NS);
        self.buf.clear();
        let body = if summary.is_object() {
            Cow::Borrowed(summary)
        } else {
            Cow::Owned(serde_json::json!({ "value": summary }))
        };
        serde_json::to_writer(&mut self.buf, &*body).map_err(|e| LogError::Writer {
            path: path.clone(),
            detail: format!("encoding the summary: {e}"),
        })?;
        let summary_len = self.buf.len();
        self.write_buf(5, self.next_tick, t_end, t_end)?;
        if self.problem_count > self.problems.len() as u64 {
            let more = self.problem_count - self.problems.len() as u64;
            self.problems.push(format!("... and {more} more"));
        }
        let mut md = BTreeMap::new();
        md.insert(
            "json".to_string(),
            String::from_utf8_lossy(&self.buf[..summary_len]).into_owned(),
        );
        md.insert("ticks".to_string(), ticks.to_string());
        md.insert("timing_ticks".to_string(), self.counts[4].to_string());
        md.insert("sender_blocked".to_string(), sender_blocked.to_string());
        for (i, t) in TOPICS.iter().enumerate() {
            md.insert(format!("messages{t}"), self.counts[i].to_string());
        }
        md.insert("problems".to_string(), self.problems.join("; "));
        let mut w = self.w.take().ok_or_else(|| LogError::Writer {
            path: path.clone(),
            detail: "log already closed".into(),
        })?;
        w.write_metadata(&Metadata {
            name: "summary".to_string(),
            metadata: md,
        })
        .map_err(mcap_err(&path, "writing the summary metadata"))?;
        let summary = w
            .finish()
            .map_err(mcap_err(&path, "writing the MCAP summary section"))?;
        let bw = w.into_inner();
        let mut sink = bw.into_inner().map_err(|e| LogError::Io {
            path: path.clone(),
            what: "flushing the log file".into(),
            source: e.into_error(),
        })?;
        sink.sync().map_err(io_err(&path, "syncing the log file"))?;
        let file_bytes = sink
            .seek(SeekFrom::End(0))
            .map_err(io_err(&path, "sizing the log file"))?;
        Ok(RecordStats {
            path,
            ticks,
            timing_ticks: self.counts[4],
            messages: self.counts_map(&self.counts),
            payload_bytes: self.counts_map(&self.bytes),
            file_bytes,
            chunks: summary.stats.map(|s| s.chunk_count).unwrap_or(0),
            sender_blocked,
            problems: self.problems.clone(),
        })
    }

    /// Closes the current chunk and leaves the file without its summary section (it then reads
    /// as truncated, with all it holds). Used when the recorder is dropped without finish() and
    /// after a write error (where it is best effort).
    fn abandon(&mut self) {
        let _ = self.close_group();
        if let Some(mut w) = self.w.take() {
            let _ = w.flush();
            let mut bw = w.into_inner();
            let _ = bw.flush();
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The recorder

// The tick variant is ~250 bytes; boxing it would allocate on the control path.
#[allow(clippy::large_enum_variant)]
enum Msg {
    Tick(TickRecord, [u64; 4]),
    Timing(TickTiming),
    Finish(serde_json::Value),
    Abort,
}

struct Shared {
    path: PathBuf,
    blocked: AtomicU64,
    /// Samples accepted by senders (incremented before the send, undone if it fails).
    accepted: AtomicU64,
    /// The writer thread's first error, set before it drops the receiver.
    failure: Mutex<Option<String>>,
}

/// Records one run to one MCAP file on its own thread. See the module docs for the layout.
pub struct Recorder {
    tx: Sender<Msg>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(RecordStats, u64), LogError>>>,
}

/// A cheap, clonable handle to hand samples to the recorder from the control path: it copies
/// the plain sample structs into a bounded channel (no allocation, no serialisation). The
/// writer thread polls the channel (it never sleeps inside `recv`), so a send finds no waiting
/// receiver to wake: it is a few atomic operations, with no lock and no system call. When the
/// channel is full the send blocks until the recorder has made room (back-pressure, counted in
/// [`RecordStats::sender_blocked`]); it never drops a sample.
#[derive(Clone)]
pub struct RecorderTx {
    tx: Sender<Msg>,
    shared: Arc<Shared>,
}

impl fmt::Debug for RecorderTx {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RecorderTx")
            .field("path", &self.shared.path)
            .finish_non_exhaustive()
    }
}

/// How long the writer thread sleeps when the channel is empty. At 1 kHz that is a batch of
/// about 5 ticks per wake-up; the channel (`RECORDER_CAPACITY` in logcmd) holds seconds.
const POLL_INTERVAL: Duration = Duration::from_millis(5);

impl Recorder {
    /// Creates the file at `path`, writes the header, schemas, channels, attachments and the
    /// `qcbench` metadata (all on the recorder thread) and returns once that is done (or failed).
    /// `capacity` is the bounded channel's size in samples (at least 1).
    pub fn start(path: &Path, meta: &RunMeta, capacity: usize) -> Result<Recorder, LogError> {
        Self::start_with(path, meta, capacity, Hooks::default())
    }

    /// As [`Recorder::start`], with the writer thread pinned to `cpus` (the multi-process bench
    /// keeps JSON encoding and compression off the cores of the ring). An empty list leaves the
    /// thread where it is.
    pub fn start_on(
        path: &Path,
        meta: &RunMeta,
        capacity: usize,
        cpus: &[usize],
    ) -> Result<Recorder, LogError> {
        let hooks = Hooks {
            cpus: cpus.to_vec(),
            ..Hooks::default()
        };
        Self::start_with(path, meta, capacity, hooks)
    }

    fn start_with(
        path: &Path,
        meta: &RunMeta,
        capacity: usize,
        hooks: Hooks,
    ) -> Result<Recorder, LogError> {
        let (tx, rx) = channel::bounded::<Msg>(capacity.max(1));
        let (init_tx, init_rx) = channel::bounded::<Result<(), LogError>>(1);
        let shared = Arc::new(Shared {
            path: path.to_path_buf(),
            blocked: AtomicU64::new(0),
            accepted: AtomicU64::new(0),
            failure: Mutex::new(None),
        });
        let thread_shared = shared.clone();
        let meta = meta.clone();
        let thread = std::thread::Builder::new()
            .name("qc-recorder".into())
            .spawn(move || writer_thread(rx, init_tx, thread_shared, meta, hooks))
            .map_err(io_err(path, "spawning the recorder thread"))?;
        match init_rx.recv() {
            Ok(Ok(())) => Ok(Recorder {
                tx,
                shared,
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let detail = match thread.join() {
                    Err(p) => format!(
                        "the recorder thread panicked while starting: {}",
                        panic_text(&*p)
                    ),
                    Ok(Err(e)) => e.to_string(),
                    Ok(Ok(_)) => "the recorder thread ended while starting".into(),
                };
                Err(LogError::Internal {
                    path: path.to_path_buf(),
                    detail,
                })
            }
        }
    }

    /// The log file's path.
    pub fn path(&self) -> &Path {
        &self.shared.path
    }

    /// A handle for the control path.
    pub fn sender(&self) -> RecorderTx {
        RecorderTx {
            tx: self.tx.clone(),
            shared: self.shared.clone(),
        }
    }

    /// Closes the log: everything sent before this call is written, then a `/summary` message
    /// (`summary` as given; a non-object is wrapped as `{"value": ...}`), a `summary` metadata
    /// record and the MCAP summary section; the file is synced and the thread joined. Returns
    /// the writer's first error if it failed at any point.
    pub fn finish(mut self, summary: &serde_json::Value) -> Result<RecordStats, LogError> {
        // If the writer already stopped, the send fails and the join below returns its error.
        let _ = self.tx.send(Msg::Finish(summary.clone()));
        let thread = self.thread.take().expect("finish() consumes the recorder");
        let (mut stats, received) = join_writer(thread, &self.shared.path)?;
        stats.sender_blocked = self.shared.blocked.load(Ordering::SeqCst);
        let accepted = self.shared.accepted.load(Ordering::SeqCst);
        if accepted > received {
            return Err(LogError::LateSamples {
                path: self.shared.path.clone(),
                count: accepted - received,
            });
        }
        Ok(stats)
    }
}

fn join_writer(
    thread: JoinHandle<Result<(RecordStats, u64), LogError>>,
    path: &Path,
) -> Result<(RecordStats, u64), LogError> {
    match thread.join() {
        Ok(r) => r,
        Err(p) => Err(LogError::Internal {
            path: path.to_path_buf(),
            detail: format!("the recorder thread panicked: {}", panic_text(&*p)),
        }),
    }
}

impl Drop for Recorder {
    /// Dropped without [`Recorder::finish`] (e.g. a failed run): what was sent is written, the
    /// last chunk is closed, and the file is left without its summary section, so that
    /// [`read_run`] reads it as truncated with every sample it holds.
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            let _ = self.tx.send(Msg::Abort);
            let _ = thread.join();
        }
    }
}

impl RecorderTx {
    #[inline]
    fn send(&self, msg: Msg) -> Result<(), LogError> {
        self.shared.accepted.fetch_add(1, Ordering::SeqCst);
        let sent = match self.tx.try_send(msg) {
            Ok(()) => return Ok(()),
            Err(TrySendError::Full(msg)) => {
                self.shared.blocked.fetch_add(1, Ordering::Relaxed);
                self.tx.send(msg).is_ok()
            }
            Err(TrySendError::Disconnected(_)) => false,
        };
        if sent {
            Ok(())
        } else {
            self.shared.accepted.fetch_sub(1, Ordering::SeqCst);
            Err(self.stopped_error())
        }
    }

    #[cold]
    fn stopped_error(&self) -> LogError {
        let failure = self
            .shared
            .failure
            .lock()
            .map(|f| f.clone())
            .unwrap_or_default();
        LogError::Writer {
            path: self.shared.path.clone(),
            detail: failure.unwrap_or_else(|| {
                "the log is closed (finish() was called or the recorder was dropped)".into()
            }),
        }
    }

    /// Hands tick k's four samples to the recorder. `pub_ns` are the CLOCK_MONOTONIC publish
    /// times of /plant, /meas, /estimate, /command (0 = unknown: t_k is used).
    #[inline]
    pub fn send_tick(&self, rec: &TickRecord, pub_ns: [u64; 4]) -> Result<(), LogError> {
        self.send(Msg::Tick(*rec, pub_ns))
    }

    /// Hands tick k's timing to the recorder.
    #[inline]
    pub fn send_timing(&self, t: &TickTiming) -> Result<(), LogError> {
        self.send(Msg::Timing(*t))
    }

    /// Back-pressure events so far.
    pub fn blocked_count(&self) -> u64 {
        self.shared.blocked.load(Ordering::Relaxed)
    }
}

fn writer_thread(
    rx: Receiver<Msg>,
    init_tx: Sender<Result<(), LogError>>,
    shared: Arc<Shared>,
    meta: RunMeta,
    hooks: Hooks,
) -> Result<(RecordStats, u64), LogError> {
    let path = shared.path.clone();
    let delay = hooks.per_message_delay;
    if !hooks.cpus.is_empty() {
        // Best effort: a refused pinning leaves the thread where the scheduler puts it.
        let _ = qc_runtime::rt::pin_to_cpus(&hooks.cpus);
    }
    let mut st = match WriterState::open(&path, &meta, hooks.open, hooks.chunk_size) {
        Ok(st) => {
            let _ = init_tx.send(Ok(()));
            st
        }
        Err(e) => {
            let detail = e.to_string();
            let _ = init_tx.send(Err(e));
            return Err(LogError::Writer { path, detail });
        }
    };
    drop(init_tx);
    let mut received = 0u64;
    let fail = |st: &mut WriterState, rx: Receiver<Msg>, e: LogError| {
        if let Ok(mut f) = shared.failure.lock() {
            *f = Some(e.to_string());
        }
        // Senders see the disconnection (and the failure above) from now on.
        drop(rx);
        st.abandon();
        Err(e)
    };
    loop {
        // Poll rather than block in recv(): a blocked receiver registers with the channel's
        // waker, and every send would then lock it and wake this thread (a system call and a
        // wake-up per sample on the control path).
        let msg = match rx.try_recv() {
            Ok(m) => m,
            Err(TryRecvError::Empty) => {
                std::thread::sleep(POLL_INTERVAL);
                continue;
            }
            Err(TryRecvError::Disconnected) => Msg::Abort,
        };
        let r = match msg {
            Msg::Tick(rec, pub_ns) => {
                received += 1;
                st.write_tick(&rec, pub_ns)
            }
            Msg::Timing(t) => {
                received += 1;
                st.write_timing(&t)
            }
            Msg::Finish(summary) => {
                drop(rx);
                let blocked = shared.blocked.load(Ordering::SeqCst);
                return match st.finish(&summary, blocked) {
                    Ok(stats) => Ok((stats, received)),
                    Err(e) => {
                        if let Ok(mut f) = shared.failure.lock() {
                            *f = Some(e.to_string());
                        }
                        st.abandon();
                        Err(e)
                    }
                };
            }
            Msg::Abort => {
                drop(rx);
                st.abandon();
                return Err(LogError::Writer {
                    path,
                    detail:
                        "the recorder was dropped without finish(); the file has no summary section"
                            .into(),
                });
            }
        };
        if let Err(e) = r {
            return fail(&mut st, rx, e);
        }
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The reader

/// A run read back from its log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoggedRun {
    pub meta: RunMeta,
    /// One per tick, k = 0..N, assembled from the four physics topics.
    pub records: Vec<TickRecord>,
    /// One per tick when the run recorded timing (else empty).
    pub timing: Vec<TickTiming>,
    /// The `/summary` message.
    pub summary: Option<serde_json::Value>,
    /// Messages read per topic (every topic in the file, before any cut to whole ticks).
    pub counts: BTreeMap<String, u64>,
    /// Anything odd that did not prevent reading, e.g. a truncated file.
    pub warnings: Vec<String>,
    /// The file was not a complete MCAP file; `records` is its readable prefix.
    pub truncated: bool,
    /// Chunks not decompressed (`/timing`-only chunks with `ReadOptions::skip_timing`).
    pub skipped_chunks: usize,
    pub file_bytes: u64,
}

/// Options of [`read_run_with`].
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Decoding threads (chunks are decompressed and parsed in parallel); None = one per core.
    pub threads: Option<usize>,
    /// Do not decode `/timing` (e.g. to score a run from its physics alone): its messages are
    /// only counted, `LoggedRun::timing` stays empty and only the count is checked.
    pub skip_timing: bool,
}

/// Reads a run log: metadata, attachments, every sample (bit-exact), timing and summary, and
/// checks that it holds exactly one message per topic per tick. See the module docs.
pub fn read_run(path: &Path) -> Result<LoggedRun, LogError> {
    read_run_with(path, &ReadOptions::default())
}

/// [`read_run`] with options.
pub fn read_run_with(path: &Path, opts: &ReadOptions) -> Result<LoggedRun, LogError> {
    match catch_unwind(AssertUnwindSafe(|| read_run_inner(path, opts))) {
        Ok(r) => r,
        Err(p) => Err(LogError::Internal {
            path: path.to_path_buf(),
            detail: format!("the reader panicked: {}", panic_text(&*p)),
        }),
    }
}

#[derive(Clone, Debug)]
enum Kind {
    Plant,
    Meas,
    Estimate,
    Command,
    Timing,
    Summary,
    Other(String),
    Bad(String),
    /// Counted, not decoded (`ReadOptions::skip_timing`).
    Skipped,
}

fn classify_for(topic: &str, encoding: &str, skip_timing: bool) -> Kind {
    match classify(topic, encoding) {
        Kind::Timing if skip_timing => Kind::Skipped,
        k => k,
    }
}

fn classify(topic: &str, encoding: &str) -> Kind {
    let known = match topic {
        "/plant" => Kind::Plant,
        "/meas" => Kind::Meas,
        "/estimate" => Kind::Estimate,
        "/command" => Kind::Command,
        "/timing" => Kind::Timing,
        "/summary" => Kind::Summary,
        other => return Kind::Other(other.to_string()),
    };
    if encoding != "json" {
        return Kind::Bad(format!(
            "channel {topic} has message encoding `{encoding}`, expected `json`"
        ));
    }
    known
}

fn expected_schema(topic: &str) -> Option<&'static str> {
    Some(match topic {
        "/plant" => PlantCodec::NAME,
        "/meas" => MeasCodec::NAME,
        "/estimate" => EstimateCodec::NAME,
        "/command" => CommandCodec::NAME,
        "/timing" => TimingCodec::NAME,
        "/summary" => "qcbench.Summary",
        _ => return None,
    })
}

struct ChannelDef {
    id: u16,
    schema_id: u16,
    topic: String,
    encoding: String,
}

#[derive(Clone, Copy)]
struct MsgHead {
    channel_id: u16,
    log_time: u64,
}

#[derive(Default)]
struct ChunkOut {
    channels: Vec<ChannelDef>,
    schemas: Vec<(u16, String, String)>,
    used: Vec<u16>,
    plant: Vec<(u64, PlantSample)>,
    meas: Vec<(u64, Measurement)>,
    est: Vec<(u64, Estimate)>,
    cmd: Vec<(u64, Command)>,
    timing: Vec<TickTiming>,
    summary: Vec<serde_json::Value>,
    other: BTreeMap<String, u64>,
    timing_skipped: u64,
    deferred: Vec<(MsgHead, Vec<u8>)>,
}

enum WorkError {
    Corrupt(String),
    Content(String),
}

fn check_time(topic: &str, tick: u64, h: MsgHead) -> Result<(), String> {
    if tick.checked_mul(TICK_NS) != Some(h.log_time) {
        return Err(format!(
            "{topic} message of tick {tick} has log_time {} (expected {})",
            h.log_time,
            tick.saturating_mul(TICK_NS)
        ));
    }
    Ok(())
}

fn decode_message(
    kind: &Kind,
    h: MsgHead,
    payload: &[u8],
    out: &mut ChunkOut,
) -> Result<(), String> {
    let ctx = |topic: &str, e: String| format!("{topic} message at log_time {}: {e}", h.log_time);
    match kind {
        Kind::Plant => {
            let (t, v) = PlantCodec::decode(payload).map_err(|e| ctx("/plant", e))?;
            check_time("/plant", t, h)?;
            out.plant.push((t, v));
        }
        Kind::Meas => {
            let (t, v) = MeasCodec::decode(payload).map_err(|e| ctx("/meas", e))?;
            check_time("/meas", t, h)?;
            out.meas.push((t, v));
        }
        Kind::Estimate => {
            let (t, v) = EstimateCodec::decode(payload).map_err(|e| ctx("/estimate", e))?;
            check_time("/estimate", t, h)?;
            out.est.push((t, v));
        }
        Kind::Command => {
            let (t, v) = CommandCodec::decode(payload).map_err(|e| ctx("/command", e))?;
            check_time("/command", t, h)?;
            out.cmd.push((t, v));
        }
        Kind::Timing => {
            let (t, mut v) = TimingCodec::decode(payload).map_err(|e| ctx("/timing", e))?;
            check_time("/timing", t, h)?;
            v.tick = t;
            out.timing.push(v);
        }
        Kind::Summary => {
            let v = parse_json_value(payload).map_err(|e| ctx("/summary", e))?;
            out.summary.push(v);
        }
        Kind::Other(topic) => *out.other.entry(topic.clone()).or_default() += 1,
        Kind::Skipped => out.timing_skipped += 1,
        Kind::Bad(reason) => return Err(reason.clone()),
    }
    Ok(())
}

fn parse_msg_head(data: &[u8]) -> Option<(MsgHead, &[u8])> {
    // channel_id u16, sequence u32, log_time u64, publish_time u64 (little-endian), then data.
    let head = data.get(..22)?;
    let channel_id = u16::from_le_bytes([head[0], head[1]]);
    let log_time = u64::from_le_bytes(head[6..14].try_into().ok()?);
    Some((
        MsgHead {
            channel_id,
            log_time,
        },
        &data[22..],
    ))
}

/// Decodes one work item: raw MCAP records (one chunk record, or loose records of an unchunked
/// file) without magic. Runs on a worker thread.
fn decode_work(
    bytes: &[u8],
    defs: &Mutex<HashMap<u16, Kind>>,
    skip_timing: bool,
) -> Result<ChunkOut, WorkError> {
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(CHUNK_LIMIT),
    );
    let mut out = ChunkOut::default();
    let mut local: Vec<(u16, Kind)> = Vec::new();
    let mut fed = false;
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| WorkError::Corrupt(e.to_string()))? {
            LinearReadEvent::ReadRequest(_) => {
                if fed {
                    r.notify_read(0);
                } else {
                    r.insert(bytes.len()).copy_from_slice(bytes);
                    r.notify_read(bytes.len());
                    fed = true;
                }
            }
            LinearReadEvent::Record { opcode, data } => match opcode {
                op::MESSAGE => {
                    let Some((h, payload)) = parse_msg_head(data) else {
                        return Err(WorkError::Corrupt("short message record".into()));
                    };
                    if !out.used.contains(&h.channel_id) {
                        out.used.push(h.channel_id);
                    }
                    if !out.deferred.is_empty() {
                        // keep file order: once one message waits, all later ones wait too
                        out.deferred.push((h, payload.to_vec()));
                        continue;
                    }
                    let kind = match local.iter().find(|(id, _)| *id == h.channel_id) {
                        Some((_, k)) => Some(k.clone()),
                        None => {
                            let k = defs.lock().ok().and_then(|d| d.get(&h.channel_id).cloned());
                            if let Some(k) = &k {
                                local.push((h.channel_id, k.clone()));
                            }
                            k
                        }
                    };
                    match kind {
                        Some(k) => {
                            decode_message(&k, h, payload, &mut out).map_err(WorkError::Content)?
                        }
                        None => out.deferred.push((h, payload.to_vec())),
                    }
                }
                op::CHANNEL | op::SCHEMA => match mcap::parse_record(opcode, data) {
                    Ok(mcap::records::Record::Channel(c)) => {
                        let kind = classify_for(&c.topic, &c.message_encoding, skip_timing);
                        if let Ok(mut d) = defs.lock() {
                            d.insert(c.id, kind.clone());
                        }
                        local.retain(|(id, _)| *id != c.id);
                        local.push((c.id, kind));
                        out.channels.push(ChannelDef {
                            id: c.id,
                            schema_id: c.schema_id,
                            topic: c.topic,
                            encoding: c.message_encoding,
                        });
                    }
                    Ok(mcap::records::Record::Schema { header, .. }) => {
                        out.schemas.push((header.id, header.name, header.encoding));
                    }
                    Ok(_) => {}
                    Err(e) => {
                        return Err(WorkError::Corrupt(format!(
                            "bad channel or schema record: {e}"
                        )))
                    }
                },
                _ => {}
            },
        }
    }
    Ok(out)
}

struct Work {
    idx: usize,
    bytes: Vec<u8>,
}

fn record_bytes(opcode: u8, data: &[u8], into: &mut Vec<u8>) {
    into.push(opcode);
    into.extend_from_slice(&(data.len() as u64).to_le_bytes());
    into.extend_from_slice(data);
}

fn read_retry(f: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match f.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            r => return r,
        }
    }
}

fn read_up_to(f: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match read_retry(f, &mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Checks the first bytes; returns (file length, whether the file ends with the MCAP magic).
fn open_mcap(path: &Path) -> Result<(File, u64, bool), LogError> {
    let mut file = File::open(path).map_err(io_err(path, "opening the log"))?;
    let len = file
        .metadata()
        .map_err(io_err(path, "reading the file size"))?
        .len();
    let mut head = [0u8; 8];
    let n = read_up_to(&mut file, &mut head).map_err(io_err(path, "reading the log"))?;
    let magic = mcap::MAGIC;
    if n == 0 {
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            detail: "the file is empty".into(),
        });
    }
    if head[..n] != magic[..n] {
        let shown: String = head[..n]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<Vec<_>>()
            .join(" ");
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            detail: format!("it does not start with the MCAP magic bytes (it starts with {shown})"),
        });
    }
    if n < 8 {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: format!("the file ends at byte {n}, inside the MCAP magic: nothing to read"),
        });
    }
    let mut intact = false;
    if len >= 16 {
        let mut tail = [0u8; 8];
        file.seek(SeekFrom::End(-8))
            .map_err(io_err(path, "seeking in the log"))?;
        let k = read_up_to(&mut file, &mut tail).map_err(io_err(path, "reading the log"))?;
        intact = k == 8 && tail[..] == magic[..];
    }
    file.seek(SeekFrom::Start(0))
        .map_err(io_err(path, "seeking in the log"))?;
    Ok((file, len, intact))
}

#[derive(Default)]
struct TopLevel {
    qcbench: Option<BTreeMap<String, String>>,
    summary_md: Option<BTreeMap<String, String>>,
    given: Option<String>,
    resolved: Option<String>,
    stats: Option<mcap::records::Statistics>,
    data_end: bool,
    records: u64,
}

fn read_run_inner(path: &Path, opts: &ReadOptions) -> Result<LoggedRun, LogError> {
    let (mut file, len, intact) = open_mcap(path)?;
    let corrupt = |detail: String| LogError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let content = |detail: String| LogError::Content {
        path: path.to_path_buf(),
        detail,
    };
    let threads = opts
        .threads
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .clamp(1, 64);
    let limit = usize::try_from(len).unwrap_or(usize::MAX).max(64);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(limit),
    );
    // Physics only: chunks of /timing alone (known from the chunk index) are not decoded.
    let (skip_sigs, timing_total) = if opts.skip_timing && intact {
        let r = timing_only_chunks(&mut file, len, path);
        file.seek(SeekFrom::Start(0))
            .map_err(io_err(path, "seeking in the log"))?;
        r
    } else {
        (Vec::new(), 0)
    };
    let mut skipped_chunks = 0usize;
    let defs: Mutex<HashMap<u16, Kind>> = Mutex::new(HashMap::new());
    let mut top = TopLevel::default();
    let mut labels: Vec<String> = Vec::new();
    let mut stream_error: Option<McapError> = None;
    let mut top_error: Option<LogError> = None;
    let mut results: Vec<Option<Result<ChunkOut, WorkError>>> = Vec::new();

    std::thread::scope(|s| {
        let (work_tx, work_rx) = channel::bounded::<Work>(threads * 2);
        let (res_tx, res_rx) = channel::unbounded::<(usize, Result<ChunkOut, WorkError>)>();
        for _ in 0..threads {
            let work_rx = work_rx.clone();
            let res_tx = res_tx.clone();
            let defs = &defs;
            let skip_timing = opts.skip_timing;
            s.spawn(move || {
                for w in work_rx {
                    let r = catch_unwind(AssertUnwindSafe(|| {
                        decode_work(&w.bytes, defs, skip_timing)
                    }))
                    .unwrap_or_else(|p| {
                        Err(WorkError::Corrupt(format!(
                            "internal error (panic) decoding it: {}",
                            panic_text(&*p)
                        )))
                    });
                    if res_tx.send((w.idx, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(work_rx);
        drop(res_tx);

        let mut loose: Vec<u8> = Vec::new();
        let send_work = |bytes: Vec<u8>, label: String, labels: &mut Vec<String>| -> bool {
            let idx = labels.len();
            labels.push(label);
            work_tx.send(Work { idx, bytes }).is_ok()
        };
        let mut chunk_no = 0usize;
        'read: loop {
            let Some(ev) = reader.next_event() else { break };
            match ev {
                Err(e) => {
                    stream_error = Some(e);
                    break;
                }
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let buf = reader.insert(need.max(READ_BLOCK));
                    match read_retry(&mut file, buf) {
                        Ok(n) => reader.notify_read(n),
                        Err(e) => {
                            top_error = Some(LogError::Io {
                                path: path.to_path_buf(),
                                what: "reading the log".into(),
                                source: e,
                            });
                            break;
                        }
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    top.records += 1;
                    match opcode {
                        op::CHUNK => {
                            if !loose.is_empty() {
                                let label = format!("unchunked records before chunk #{chunk_no}");
                                if !send_work(std::mem::take(&mut loose), label, &mut labels) {
                                    break 'read;
                                }
                            }
                            let label = match mcap::parse_record(opcode, data) {
                                Ok(mcap::records::Record::Chunk { header, .. })
                                    if skip_sigs.get(chunk_no).and_then(|s| s.as_ref())
                                        == Some(&ChunkSig {
                                            start: header.message_start_time,
                                            end: header.message_end_time,
                                            compressed: header.compressed_size,
                                            uncompressed: header.uncompressed_size,
                                            compression: header.compression.clone(),
                                        }) =>
                                {
                                    chunk_no += 1;
                                    skipped_chunks += 1;
                                    continue 'read;
                                }
                                Ok(mcap::records::Record::Chunk { header, .. }) => format!(
                                    "chunk #{chunk_no} (log times {}..={} ns, ticks {}..={})",
                                    header.message_start_time,
                                    header.message_end_time,
                                    header.message_start_time / TICK_NS,
                                    header.message_end_time / TICK_NS
                                ),
                                Ok(_) => format!("chunk #{chunk_no}"),
                                Err(e) => {
                                    top_error = Some(corrupt(format!(
                                        "chunk #{chunk_no}: bad chunk header: {e}"
                                    )));
                                    break 'read;
                                }
                            };
                            chunk_no += 1;
                            let mut bytes = Vec::with_capacity(data.len() + 9);
                            record_bytes(opcode, data, &mut bytes);
                            if !send_work(bytes, label, &mut labels) {
                                break 'read;
                            }
                        }
                        op::MESSAGE | op::SCHEMA | op::CHANNEL if !top.data_end => {
                            record_bytes(opcode, data, &mut loose);
                            if loose.len() > READ_BLOCK {
                                let label = format!("unchunked records before chunk #{chunk_no}");
                                if !send_work(std::mem::take(&mut loose), label, &mut labels) {
                                    break 'read;
                                }
                            }
                        }
                        op::METADATA | op::ATTACHMENT | op::STATISTICS => {
                            match mcap::parse_record(opcode, data) {
                                Ok(mcap::records::Record::Metadata(m)) => match m.name.as_str() {
                                    "qcbench" => top.qcbench = Some(m.metadata),
                                    "summary" => top.summary_md = Some(m.metadata),
                                    _ => {}
                                },
                                Ok(mcap::records::Record::Attachment { header, data, .. }) => {
                                    let text = String::from_utf8_lossy(&data).into_owned();
                                    match header.name.as_str() {
                                        SCENARIO_GIVEN => top.given = Some(text),
                                        SCENARIO_RESOLVED => top.resolved = Some(text),
                                        _ => {}
                                    }
                                }
                                Ok(mcap::records::Record::Statistics(st)) => top.stats = Some(st),
                                Ok(_) => {}
                                Err(e) => {
                                    top_error = Some(corrupt(format!("bad record (opcode {opcode:#04x}) after chunk #{chunk_no}: {e}")));
                                    break 'read;
                                }
                            }
                        }
                        op::DATA_END => top.data_end = true,
                        _ => {}
                    }
                }
            }
        }
        if top_error.is_none() && !loose.is_empty() {
            let label = format!("unchunked records after chunk #{chunk_no}");
            send_work(std::mem::take(&mut loose), label, &mut labels);
        }
        drop(work_tx);
        results.resize_with(labels.len(), || None);
        for (idx, r) in res_rx {
            if let Some(slot) = results.get_mut(idx) {
                *slot = Some(r);
            }
        }
    });
    if let Some(e) = top_error {
        return Err(e);
    }

    let mut warnings = Vec::new();
    // Merge the work results in file order.
    let mut kinds: HashMap<u16, (String, Kind)> = HashMap::new();
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    // Per-chunk outputs in file order; the samples are assembled straight from them (no
    // intermediate copies: this part runs on one thread).
    let mut outs: Vec<ChunkOut> = Vec::with_capacity(results.len());
    let mut other: BTreeMap<String, u64> = BTreeMap::new();
    let mut timing_skipped = 0u64;
    for (i, r) in results.into_iter().enumerate() {
        let label = &labels[i];
        let out = match r {
            Some(Ok(o)) => o,
            Some(Err(WorkError::Corrupt(e))) => return Err(corrupt(format!("{label}: {e}"))),
            Some(Err(WorkError::Content(e))) => return Err(content(format!("{label}: {e}"))),
            None => {
                return Err(LogError::Internal {
                    path: path.to_path_buf(),
                    detail: format!("{label} was not decoded"),
                })
            }
        };
        let mut out = out;
        for (id, name, enc) in out.schemas.drain(..) {
            schemas.insert(id, (name, enc));
        }
        for c in out.channels.drain(..) {
            if let Some(expected) = expected_schema(&c.topic) {
                match schemas.get(&c.schema_id) {
                    Some((name, enc)) if name == expected && enc == "jsonschema" => {}
                    Some((name, enc)) => {
                        return Err(content(format!(
                            "channel {} has schema `{name}` ({enc}), expected `{expected}` (jsonschema)",
                            c.topic
                        )))
                    }
                    None => return Err(content(format!("channel {} refers to schema {} which is not defined before it", c.topic, c.schema_id))),
                }
            }
            let kind = classify_for(&c.topic, &c.encoding, opts.skip_timing);
            kinds.insert(c.id, (c.topic, kind));
        }
        if let Some(id) = out.used.iter().find(|id| !kinds.contains_key(id)) {
            return Err(content(format!(
                "{label}: a message refers to channel {id}, which is not defined before it"
            )));
        }
        for (t, n) in std::mem::take(&mut out.other) {
            *other.entry(t).or_default() += n;
        }
        timing_skipped += out.timing_skipped;
        let deferred = std::mem::take(&mut out.deferred);
        outs.push(out);
        // Messages from the first one whose channel the worker had not seen yet (its channel
        // record is in a chunk decoded later): decode them now, after the chunk's others, which
        // keeps file order.
        if !deferred.is_empty() {
            let mut tmp = ChunkOut::default();
            for (h, payload) in deferred {
                let Some((_, kind)) = kinds.get(&h.channel_id) else {
                    return Err(content(format!(
                        "{label}: a message refers to channel {}, which is not defined before it",
                        h.channel_id
                    )));
                };
                decode_message(kind, h, &payload, &mut tmp)
                    .map_err(|e| content(format!("{label}: {e}")))?;
            }
            for (t, n) in std::mem::take(&mut tmp.other) {
                *other.entry(t).or_default() += n;
            }
            timing_skipped += tmp.timing_skipped;
            outs.push(tmp);
        }
    }

    // How the stream ended (after the chunks: a damaged chunk is the more useful error).
    let mut truncated = false;
    if let Some(e) = stream_error {
        // A cut file ends inside a record (UnexpectedEof), or has a record claiming more bytes
        // than the file holds (RecordTooLarge; the placeholder length u64::MAX of a chunk that
        // was being written when the writer stopped is one).
        let cut_like = matches!(
            e,
            McapError::UnexpectedEof | McapError::RecordTooLarge { .. }
        );
        if intact || !cut_like {
            return Err(corrupt(format!(
                "{e} (after {} records, {} chunks)",
                top.records,
                labels.len()
            )));
        }
        truncated = true;
    } else if !intact {
        // The linear reader checks the end magic, so this does not happen; be safe anyway.
        truncated = true;
    }

    // Counts per topic.
    let count = |f: fn(&ChunkOut) -> usize| outs.iter().map(f).sum::<usize>();
    let lens = [
        count(|o| o.plant.len()),
        count(|o| o.meas.len()),
        count(|o| o.est.len()),
        count(|o| o.cmd.len()),
    ];
    let timing_decoded = count(|o| o.timing.len());
    let summaries = count(|o| o.summary.len());
    if skipped_chunks > 0 {
        // /timing chunks were skipped: take the count from the (CRC-checked) statistics
        timing_skipped = timing_total;
    }
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for (t, n) in PHYSICS_TOPICS.iter().zip(lens) {
        counts.insert(t.to_string(), n as u64);
    }
    counts.insert(TIMING_TOPIC.into(), timing_decoded as u64 + timing_skipped);
    counts.insert(SUMMARY_TOPIC.into(), summaries as u64);
    for (t, n) in &other {
        counts.insert(t.clone(), *n);
        warnings.push(format!("{n} message(s) on unknown topic {t} ignored"));
    }

    // The summary statistics (intact files) must agree with what the data section holds.
    if let Some(st) = &top.stats {
        for (id, n) in &st.channel_message_counts {
            if let Some((topic, _)) = kinds.get(id) {
                let have = counts.get(topic).copied().unwrap_or(0);
                if have != *n {
                    return Err(corrupt(format!(
                        "the summary statistics count {n} messages on {topic} but the data section holds {have}"
                    )));
                }
            }
        }
    }

    // Metadata.
    let Some(md) = top.qcbench.take() else {
        return Err(if truncated {
            LogError::Truncated {
                path: path.to_path_buf(),
                detail: format!(
                    "the file ends at byte {len}, before the run's metadata: nothing to read"
                ),
            }
        } else {
            content("no `qcbench` metadata record (not a qcbench run log)".into())
        });
    };
    let get = |k: &str| md.get(k).cloned();
    if let Some(f) = get("log_format") {
        if f != LOG_FORMAT.to_string() {
            return Err(content(format!(
                "log format {f} is not supported (this reader reads format {LOG_FORMAT})"
            )));
        }
    }
    let seed = match get("seed") {
        Some(s) => s
            .parse::<u64>()
            .map_err(|_| content(format!("metadata seed `{s}` is not a u64")))?,
        None => {
            warnings.push("the qcbench metadata has no seed".into());
            0
        }
    };
    if top.given.is_none() || top.resolved.is_none() {
        warnings.push("the scenario attachments are missing".into());
    }
    let meta = RunMeta {
        bench_version: get("bench_version").unwrap_or_default(),
        scenario_name: get("scenario_name").unwrap_or_default(),
        scenario_given: top.given.take().unwrap_or_default(),
        scenario_resolved: top.resolved.take().unwrap_or_default(),
        seed,
        mode: get("mode").unwrap_or_default(),
    };

    // Exactly one message per topic per tick, ticks 0..N.
    fn contiguous(topic: &str, ticks: impl Iterator<Item = u64>) -> Result<(), String> {
        for (i, t) in ticks.enumerate() {
            let i = i as u64;
            if t != i {
                return Err(if t > i {
                    format!("missing message on {topic} at tick {i} (the next one is tick {t})")
                } else {
                    format!(
                        "repeated or out-of-order message on {topic}: tick {t} after tick {}",
                        i - 1
                    )
                });
            }
        }
        Ok(())
    }
    contiguous(
        "/plant",
        outs.iter().flat_map(|o| o.plant.iter().map(|x| x.0)),
    )
    .map_err(content)?;
    contiguous(
        "/meas",
        outs.iter().flat_map(|o| o.meas.iter().map(|x| x.0)),
    )
    .map_err(content)?;
    contiguous(
        "/estimate",
        outs.iter().flat_map(|o| o.est.iter().map(|x| x.0)),
    )
    .map_err(content)?;
    contiguous(
        "/command",
        outs.iter().flat_map(|o| o.cmd.iter().map(|x| x.0)),
    )
    .map_err(content)?;
    contiguous(
        "/timing",
        outs.iter().flat_map(|o| o.timing.iter().map(|x| x.tick)),
    )
    .map_err(content)?;
    let n = *lens.iter().min().unwrap_or(&0);
    let max = *lens.iter().max().unwrap_or(&0);
    if n != max && !truncated {
        let i = lens.iter().position(|&l| l == n).unwrap_or(0);
        return Err(content(format!(
            "missing message on {} at tick {n} ({} has {max} ticks, {} has {n})",
            PHYSICS_TOPICS[i],
            PHYSICS_TOPICS[lens.iter().position(|&l| l == max).unwrap_or(0)],
            PHYSICS_TOPICS[i]
        )));
    }
    let timing_n = timing_decoded + timing_skipped as usize;
    // (A truncated file may have less timing than physics: the timing chunk of the last
    // group may be lost.)
    if timing_n != 0 && timing_n != n && !truncated {
        return Err(content(if timing_n < n {
            format!("missing message on /timing at tick {timing_n} ({n} ticks of physics)")
        } else {
            format!("/timing has {timing_n} messages for {n} ticks of physics")
        }));
    }
    if summaries > 1 {
        return Err(content(format!(
            "{summaries} messages on /summary (expected one)"
        )));
    }
    if truncated {
        let what = if top.data_end {
            "all data is present, the summary section is incomplete"
        } else {
            "the summary section is missing"
        };
        warnings.push(format!(
            "file truncated at byte {len} (not a complete MCAP file): read {n} complete ticks; {what}"
        ));
        if max > n {
            warnings.push(format!("the incomplete last tick {n} was left out"));
        }
    } else if summaries == 0 {
        warnings.push("the log has no /summary message".into());
    }

    // Assemble (timing of the complete ticks only, for a truncated file).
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
    Ok(LoggedRun {
        meta,
        records,
        timing,
        summary,
        counts,
        warnings,
        truncated,
        skipped_chunks,
        file_bytes: len,
    })
}

// ---------------------------------------------------------------------------------------------
// The MCAP summary, cheaply

/// One channel of [`McapSummary`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelSummary {
    pub id: u16,
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub messages: u64,
}

/// The MCAP summary section of a file (read from its end, without reading the data).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct McapSummary {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub messages: u64,
    pub channels: Vec<ChannelSummary>,
    pub chunks: u32,
    pub attachments: u32,
    pub metadata: u32,
    pub start_ns: u64,
    pub end_ns: u64,
    pub compression: Vec<String>,
    pub compressed_bytes: u64,
    pub uncompressed_bytes: u64,
}

impl fmt::Display for McapSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "file:        {}", self.path.display())?;
        writeln!(
            f,
            "size:        {} bytes ({:.2} MiB)",
            self.file_bytes,
            self.file_bytes as f64 / 1048576.0
        )?;
        writeln!(
            f,
            "time:        {:.3} s .. {:.3} s ({:.3} s)",
            self.start_ns as f64 * 1e-9,
            self.end_ns as f64 * 1e-9,
            self.end_ns.saturating_sub(self.start_ns) as f64 * 1e-9
        )?;
        writeln!(f, "messages:    {}", self.messages)?;
        let ratio = if self.compressed_bytes > 0 {
            self.uncompressed_bytes as f64 / self.compressed_bytes as f64
        } else {
            0.0
        };
        writeln!(
            f,
            "chunks:      {} ({}; {} -> {} bytes, {ratio:.2}x)",
            self.chunks,
            self.compression.join(", "),
            self.uncompressed_bytes,
            self.compressed_bytes
        )?;
        writeln!(f, "attachments: {}", self.attachments)?;
        writeln!(f, "metadata:    {}", self.metadata)?;
        writeln!(f, "channels:")?;
        for c in &self.channels {
            writeln!(
                f,
                "  ({}) {:<10} {:>9} msgs  {} [{}]",
                c.id, c.topic, c.messages, c.schema, c.message_encoding
            )?;
        }
        Ok(())
    }
}

/// The summary section of an intact file (seeks from its end).
fn read_summary_section(
    file: &mut File,
    len: u64,
    path: &Path,
) -> Result<Option<mcap::Summary>, LogError> {
    let mut r =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(len));
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| LogError::Corrupt {
            path: path.to_path_buf(),
            detail: format!("reading the summary section: {e}"),
        })? {
            SummaryReadEvent::ReadRequest(n) => {
                let k = read_retry(file, r.insert(n)).map_err(io_err(path, "reading the log"))?;
                r.notify_read(k);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(io_err(path, "seeking in the log"))?;
                r.notify_seeked(pos);
            }
        }
    }
    Ok(r.finish())
}

/// What identifies a chunk in both its index and its header.
#[derive(PartialEq)]
struct ChunkSig {
    start: u64,
    end: u64,
    compressed: u64,
    uncompressed: u64,
    compression: String,
}

/// For `skip_timing` on an intact file: per chunk (in file order), the signature of the chunks
/// that hold only `/timing` messages, and the number of `/timing` messages in the file.
fn timing_only_chunks(file: &mut File, len: u64, path: &Path) -> (Vec<Option<ChunkSig>>, u64) {
    let Ok(Some(s)) = read_summary_section(file, len, path) else {
        return (Vec::new(), 0);
    };
    let timing: BTreeSet<u16> = s
        .channels
        .values()
        .filter(|c| c.topic == TIMING_TOPIC)
        .map(|c| c.id)
        .collect();
    let total = s
        .stats
        .as_ref()
        .map(|st| {
            st.channel_message_counts
                .iter()
                .filter(|(id, _)| timing.contains(id))
                .map(|(_, n)| *n)
                .sum()
        })
        .unwrap_or(0);
    let mut idx: Vec<&mcap::records::ChunkIndex> = s.chunk_indexes.iter().collect();
    idx.sort_by_key(|c| c.chunk_start_offset);
    let sigs = idx
        .iter()
        .map(|c| {
            let only_timing = !c.message_index_offsets.is_empty()
                && c.message_index_offsets.keys().all(|id| timing.contains(id));
            only_timing.then(|| ChunkSig {
                start: c.message_start_time,
                end: c.message_end_time,
                compressed: c.compressed_size,
                uncompressed: c.uncompressed_size,
                compression: c.compression.clone(),
            })
        })
        .collect();
    (sigs, total)
}

/// Reads only the summary section (footer, statistics, channels, chunk indexes) of an MCAP
/// file: its channels, message counts and size. Fails on a file without a summary section
/// (a truncated or unfinished log: [`read_run`] reads its readable prefix).
pub fn summary_counts(path: &Path) -> Result<McapSummary, LogError> {
    let (mut file, len, intact) = open_mcap(path)?;
    if !intact {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: "the file does not end with the MCAP magic: it has no summary section (read_run reads its readable prefix)".into(),
        });
    }
    let Some(s) = read_summary_section(&mut file, len, path)? else {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: "the file has no summary section".into(),
        });
    };
    let stats = s.stats.clone().unwrap_or_default();
    let mut channels: Vec<ChannelSummary> = s
        .channels
        .values()
        .map(|c| ChannelSummary {
            id: c.id,
            topic: c.topic.clone(),
            schema: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            messages: stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0),
        })
        .collect();
    channels.sort_by_key(|c| c.id);
    let compression: BTreeSet<String> = s
        .chunk_indexes
        .iter()
        .map(|c| {
            if c.compression.is_empty() {
                "none".to_string()
            } else {
                c.compression.clone()
            }
        })
        .collect();
    Ok(McapSummary {
        path: path.to_path_buf(),
        file_bytes: len,
        messages: stats.message_count,
        channels,
        chunks: stats.chunk_count,
        attachments: stats.attachment_count,
        metadata: stats.metadata_count,
        start_ns: stats.message_start_time,
        end_ns: stats.message_end_time,
        compression: compression.into_iter().collect(),
        compressed_bytes: s.chunk_indexes.iter().map(|c| c.compressed_size).sum(),
        uncompressed_bytes: s.chunk_indexes.iter().map(|c| c.uncompressed_size).sum(),
    })
}

// ---------------------------------------------------------------------------------------------
// Synthetic runs (tests and the benchmark)

/// A made-up but realistic-looking tick record (full-precision values, smooth signals plus
/// noise), deterministic in k. For tests and benchmarks only.
pub fn synthetic_record(k: u64) -> TickRecord {
    // splitmix64 noise in [-1, 1)
    let noise = |salt: u64| {
        let mut z = k
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(salt.wrapping_mul(0xbf58_476d_1ce4_e5b9));
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let t = k as f64 * 1e-3;
    let zr = 0.02 * (1.3 * t).sin() + 0.003 * (7.1 * t).sin() + 1e-4 * noise(1);
    let x1 = 1e-3 * (9.7 * t).sin() + 1e-5 * noise(2);
    let x2 = -0.01 * (1.7 * t).cos() + 1e-4 * noise(3);
    let x3 = 0.05 * (9.7 * t).cos() + 1e-3 * noise(4);
    let x4 = 0.02 * (1.7 * t).sin() + 1e-4 * noise(5);
    let acc_u = 3.0 * (9.7 * t).sin() + 0.1 * noise(6);
    let acc_s = 0.4 * (1.7 * t).cos() + 0.01 * noise(7);
    let active = u32::from(k >= 2000);
    let fa_raw = if active == 1 {
        800.0 * (1.7 * t).sin() + 20.0 * noise(8)
    } else {
        0.0
    };
    let fa = fa_raw.clamp(-600.0, 600.0);
    let fa_prev = if k == 0 { 0.0 } else { fa };
    TickRecord {
        k,
        plant: PlantSample {
            x1,
            x2,
            x3,
            x4,
            zr,
            w: 0.1 * noise(9),
            acc_u,
            acc_s,
            fa_applied: fa_prev,
        },
        meas: Measurement {
            acc_u: acc_u + 0.05 * noise(10),
            acc_s: acc_s + 0.05 * noise(11),
            fa_applied: fa_prev,
        },
        est: Estimate {
            x1: x1 + 1e-6 * noise(12),
            x2: x2 + 1e-5 * noise(13),
            x3: x3 + 1e-4 * noise(14),
            x4: x4 + 1e-5 * noise(15),
            ds0: 0.052 + 1e-4 * noise(16),
            p55: if active == 1 { 0.0 } else { 1e-6 / (1.0 + t) },
            window_std: if k < 100 {
                -1.0
            } else {
                1e-5 * (1.0 + noise(17))
            },
            active,
            stop: if active == 1 { 1 } else { 0 },
        },
        cmd: Command {
            fa,
            fa_raw,
            u: if active == 1 {
                -0.4 * (1.7 * t).cos() + 0.01 * noise(18)
            } else {
                0.0
            },
            s: if active == 1 { 0.01 * noise(19) } else { 0.0 },
            ex_abs: if active == 1 {
                0.001 * (1.0 + noise(20))
            } else {
                0.0
            },
            active,
            saturated: u32::from(fa != fa_raw),
        },
    }
}

/// Made-up timing of tick k (CLOCK_MONOTONIC-like values, ~20 us per hop with jitter).
pub fn synthetic_timing(k: u64) -> TickTiming {
    let base = 1_234_567_890_123_456u64 + k * TICK_NS;
    let j = |salt: u64| (k.wrapping_mul(2_654_435_761).wrapping_add(salt * 40_503) >> 3) % 9_000;
    let mut t = TickTiming {
        tick: k,
        deadline_ns: base,
        release_ns: base + 2_000 + j(1),
        ..Default::default()
    };
    t.plant_in_ns = t.release_ns + 3_000 + j(2);
    t.plant_pub_ns = t.plant_in_ns + 25_000 + j(3);
    t.sensor_in_ns = t.plant_pub_ns + 4_000 + j(4);
    t.sensor_pub_ns = t.sensor_in_ns + 2_000 + j(5);
    t.estimator_in_ns = t.sensor_pub_ns + 4_000 + j(6);
    t.estimator_pub_ns = t.estimator_in_ns + 15_000 + j(7);
    t.controller_in_ns = t.estimator_pub_ns + 4_000 + j(8);
    t.controller_pub_ns = t.controller_in_ns + 3_000 + j(9);
    t.cmd_recv_ns = t.controller_pub_ns + 4_000 + j(10);
    t
}

fn synthetic_meta(ticks: u64) -> RunMeta {
    RunMeta {
        bench_version: env!("CARGO_PKG_VERSION").to_string(),
        scenario_name: "synthetic".into(),
        scenario_given: format!(
            "name = \"synthetic\"\nduration_s = {}\n",
            ticks as f64 / 1000.0
        ),
        scenario_resolved: format!(
            "name = \"synthetic\"\nduration_s = {}\nseed = 7\n",
            ticks as f64 / 1000.0
        ),
        seed: 7,
        mode: "synthetic".into(),
    }
}

/// Figures of [`bench_log`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchFigures {
    pub path: PathBuf,
    pub ticks: u64,
    pub file_bytes: u64,
    pub payload_bytes: u64,
    pub messages: u64,
    /// start() .. finish() returned, sending every tick as fast as possible.
    pub write_s: f64,
    /// A full read_run (decompress, parse, check, assemble), wall clock.
    pub read_s: f64,
    /// CPU time (all threads) of that read_run: the work, whatever else runs on the machine.
    pub read_cpu_s: f64,
    /// read_run with `skip_timing` (physics only, what scoring needs): wall and CPU time.
    pub read_physics_s: f64,
    pub read_physics_cpu_s: f64,
    pub read_threads: usize,
    /// CPU time of the whole process during the write (the recorder thread, mostly).
    pub write_cpu_s: f64,
    /// summary_counts().
    pub summary_s: f64,
    pub sender_blocked: u64,
}

impl fmt::Display for BenchFigures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "mcap log benchmark: {} ticks ({:.0} s at 1 kHz), {} messages",
            self.ticks,
            self.ticks as f64 / 1000.0,
            self.messages
        )?;
        writeln!(
            f,
            "  size:  {:.1} MiB on disk ({:.1} MiB of JSON, {:.1} bytes/tick)",
            self.file_bytes as f64 / 1048576.0,
            self.payload_bytes as f64 / 1048576.0,
            self.file_bytes as f64 / self.ticks.max(1) as f64
        )?;
        writeln!(
            f,
            "  write: {:.3} s wall, {:.3} s CPU ({:.2} us CPU/tick; sender blocked {} times)",
            self.write_s,
            self.write_cpu_s,
            self.write_cpu_s * 1e6 / self.ticks.max(1) as f64,
            self.sender_blocked
        )?;
        writeln!(
            f,
            "  read:  {:.3} s wall, {:.3} s CPU, {} decoding threads (read_run: every topic, checked)",
            self.read_s, self.read_cpu_s, self.read_threads
        )?;
        writeln!(
            f,
            "  read physics only: {:.3} s wall, {:.3} s CPU (skip_timing: what scoring needs)",
            self.read_physics_s, self.read_physics_cpu_s
        )?;
        writeln!(f, "  summary: {:.4} s (summary_counts)", self.summary_s)?;
        write!(f, "  file:  {}", self.path.display())
    }
}

/// CPU time of this process (all threads), seconds.
fn process_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_PROCESS_CPUTIME_ID is always supported.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Writes a synthetic run of `ticks` ticks (with timing) to `dir/mcap-bench.mcap` through the
/// recorder, reads it back with [`read_run`], checks it bit for bit, and reports size and times.
pub fn bench_log(ticks: u64, dir: &Path) -> Result<BenchFigures, LogError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir, "creating the benchmark folder"))?;
    let path = dir.join("mcap-bench.mcap");
    let meta = synthetic_meta(ticks);
    let records: Vec<TickRecord> = (0..ticks).map(synthetic_record).collect();
    let timing: Vec<TickTiming> = (0..ticks).map(synthetic_timing).collect();
    let (cpu0, t0) = (process_cpu_s(), Instant::now());
    let rec = Recorder::start(&path, &meta, 4096)?;
    let tx = rec.sender();
    for (r, t) in records.iter().zip(&timing) {
        tx.send_tick(
            r,
            [
                t.plant_pub_ns,
                t.sensor_pub_ns,
                t.estimator_pub_ns,
                t.controller_pub_ns,
            ],
        )?;
        tx.send_timing(t)?;
    }
    drop(tx);
    let stats = rec.finish(&serde_json::json!({ "synthetic": true, "ticks": ticks }))?;
    let write_s = t0.elapsed().as_secs_f64();
    let read_threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let write_cpu_s = process_cpu_s() - cpu0;
    let (c1, t1) = (process_cpu_s(), Instant::now());
    let run = read_run(&path)?;
    let read_s = t1.elapsed().as_secs_f64();
    let read_cpu_s = process_cpu_s() - c1;
    let (c3, t3) = (process_cpu_s(), Instant::now());
    let physics = read_run_with(
        &path,
        &ReadOptions {
            threads: None,
            skip_timing: true,
        },
    )?;
    let read_physics_s = t3.elapsed().as_secs_f64();
    let read_physics_cpu_s = process_cpu_s() - c3;
    drop(physics);
    let t2 = Instant::now();
    let summary = summary_counts(&path)?;
    let summary_s = t2.elapsed().as_secs_f64();
    let same = run.records.len() == records.len()
        && run.records.iter().zip(&records).all(|(a, b)| a.bits_eq(b))
        && run.timing == timing;
    if !same {
        return Err(LogError::Content {
            path,
            detail: "benchmark: the log read back differs from what was written".into(),
        });
    }
    Ok(BenchFigures {
        path,
        ticks,
        file_bytes: stats.file_bytes,
        payload_bytes: stats.payload_bytes.values().sum(),
        messages: summary.messages,
        write_s,
        write_cpu_s,
        read_s,
        read_cpu_s,
        read_physics_s,
        read_physics_cpu_s,
        read_threads,
        summary_s,
        sender_blocked: stats.sender_blocked,
    })
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh temporary folder, removed when the test passes (kept when it fails).
    struct TmpDir(PathBuf);
    impl Drop for TmpDir {
        fn drop(&mut self) {
            if !std::thread::panicking() {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }
    impl std::ops::Deref for TmpDir {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    fn tmpdir(name: &str) -> TmpDir {
        let d = std::env::temp_dir().join(format!("qc-mcap-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TmpDir(d)
    }

    /// A synthetic record with awkward values at some ticks.
    fn special_record(k: u64) -> TickRecord {
        let mut r = synthetic_record(k);
        match k {
            3 => r.plant.w = -0.0,
            5 => r.est.window_std = f64::NAN,
            7 => r.est.window_std = f64::from_bits(0x7ff8_dead_beef_0001), // NaN with payload
            8 => r.cmd.s = f64::NEG_INFINITY,
            9 => {
                r.plant.zr = f64::INFINITY;
                r.plant.x1 = f64::from_bits(0xfff0_0000_0000_0001); // signalling negative NaN
            }
            10 => r.meas.acc_u = f64::from_bits(1), // smallest subnormal
            11 => r.cmd.fa = f64::MAX,
            12 => r.cmd.fa_raw = f64::MIN_POSITIVE,
            13 => r.est.ds0 = -f64::MAX,
            14 => r.plant.x2 = 0.1 + 0.2,
            15 => r.est.stop = u32::MAX,
            _ => {}
        }
        r
    }

    fn write_run(path: &Path, n: u64, with_timing: bool) -> RecordStats {
        let meta = synthetic_meta(n);
        let rec = Recorder::start(path, &meta, 256).unwrap();
        let tx = rec.sender();
        for k in 0..n {
            let pub_ns = if k % 2 == 0 {
                [0; 4]
            } else {
                [k + 1, k + 2, k + 3, k + 4]
            };
            tx.send_tick(&special_record(k), pub_ns).unwrap();
            if with_timing {
                tx.send_timing(&synthetic_timing(k)).unwrap();
            }
        }
        rec.finish(
            &serde_json::json!({"metric": 0.1 + 0.2, "n": n, "nested": {"a": [1, -2, 3.5e-300]}}),
        )
        .unwrap()
    }

    fn assert_prefix(run: &LoggedRun, n: usize) {
        assert!(run.records.len() <= n);
        for (k, r) in run.records.iter().enumerate() {
            let want = special_record(k as u64);
            assert!(
                r.bits_eq(&want),
                "tick {k}: {:?}",
                r.first_difference(&want)
            );
        }
    }

    #[test]
    fn mcap_log_round_trip_is_bit_exact() {
        let d = tmpdir("roundtrip");
        let path = d.join("run.mcap");
        let n = 2000;
        let stats = write_run(&path, n, true);
        assert_eq!(stats.ticks, n);
        stats.check_complete().unwrap();
        for t in PHYSICS_TOPICS.iter().chain([&TIMING_TOPIC]) {
            assert_eq!(stats.messages[*t], n, "{t}");
        }
        let run = read_run(&path).unwrap();
        assert!(run.warnings.is_empty(), "{:?}", run.warnings);
        assert!(!run.truncated);
        assert_eq!(run.meta, synthetic_meta(n));
        assert_eq!(run.records.len(), n as usize);
        assert_prefix(&run, n as usize);
        // spot-check the awkward values came back with their exact bits
        assert_eq!(run.records[3].plant.w.to_bits(), (-0.0f64).to_bits());
        assert_eq!(
            run.records[7].est.window_std.to_bits(),
            0x7ff8_dead_beef_0001
        );
        assert_eq!(run.records[9].plant.x1.to_bits(), 0xfff0_0000_0000_0001);
        assert_eq!(run.records[10].meas.acc_u.to_bits(), 1);
        assert_eq!(run.timing, (0..n).map(synthetic_timing).collect::<Vec<_>>());
        for t in PHYSICS_TOPICS.iter().chain([&TIMING_TOPIC]) {
            assert_eq!(run.counts[*t], n, "{t}");
        }
        assert_eq!(run.counts["/summary"], 1);
        let s = run.summary.unwrap();
        assert_eq!(
            s["metric"].as_f64().unwrap().to_bits(),
            (0.1f64 + 0.2).to_bits()
        );
        assert_eq!(
            s["nested"]["a"][2].as_f64().unwrap().to_bits(),
            3.5e-300f64.to_bits()
        );
        // single-threaded decoding gives the same result
        let run1 = read_run_with(
            &path,
            &ReadOptions {
                threads: Some(1),
                skip_timing: false,
            },
        )
        .unwrap();
        assert_eq!(run1.records.len(), n as usize);
        assert!(run1
            .records
            .iter()
            .zip(&run.records)
            .all(|(a, b)| a.bits_eq(b)));
        assert_eq!(run1.timing, run.timing);
        let opts = ReadOptions {
            threads: None,
            skip_timing: true,
        };
        let run2 = read_run_with(&path, &opts).unwrap();
        assert!(run2.timing.is_empty());
        assert!(run2.skipped_chunks >= 1, "{}", run2.skipped_chunks);
        assert_eq!(run.skipped_chunks, 0);
        assert_eq!(run2.counts, run.counts);
        assert!(run2
            .records
            .iter()
            .zip(&run.records)
            .all(|(a, b)| a.bits_eq(b)));

        let sum = summary_counts(&path).unwrap();
        assert_eq!(sum.file_bytes, stats.file_bytes);
        assert_eq!(sum.channels.len(), 6);
        for c in &sum.channels {
            let want = if c.topic == "/summary" { 1 } else { n };
            assert_eq!(c.messages, want, "{}", c.topic);
        }
        assert_eq!(sum.compression, vec!["zstd".to_string()]);
        let text = sum.to_string();
        assert!(text.contains("/plant") && text.contains("2000"), "{text}");
    }

    #[test]
    fn mcap_log_without_timing() {
        let d = tmpdir("notiming");
        let path = d.join("run.mcap");
        let stats = write_run(&path, 50, false);
        stats.check_complete().unwrap();
        let run = read_run(&path).unwrap();
        assert_eq!(run.records.len(), 50);
        assert!(run.timing.is_empty());
        assert!(run.warnings.is_empty(), "{:?}", run.warnings);
    }

    #[test]
    fn mcap_log_f64_text_round_trips_exactly() {
        // Random bit patterns (all exponents), through our writer and reader.
        let mut x = 0x1234_5678_9abc_def0u64;
        let mut buf = Vec::new();
        let mut checked = 0;
        for i in 0..300_000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let bits = if i % 3 == 0 {
                x
            } else {
                (x & 0x800f_ffff_ffff_ffff) | ((0x3c0 + (x >> 52) % 0x80) << 52)
            };
            let v = f64::from_bits(bits);
            let rec = Measurement {
                acc_u: v,
                acc_s: -v,
                fa_applied: 0.0,
            };
            buf.clear();
            MeasCodec::encode(i, &rec, &mut buf);
            let (t, back) = MeasCodec::decode(&buf).unwrap();
            assert_eq!(t, i);
            assert_eq!(
                back.acc_u.to_bits(),
                v.to_bits(),
                "{}",
                String::from_utf8_lossy(&buf)
            );
            assert_eq!(
                back.acc_s.to_bits(),
                (-v).to_bits(),
                "{}",
                String::from_utf8_lossy(&buf)
            );
            if v.is_finite() {
                checked += 1;
            }
        }
        assert!(checked > 250_000);
    }

    #[test]
    fn mcap_log_messages_are_plain_json_matching_the_schema() {
        let r = special_record(9);
        let mut buf = Vec::new();
        PlantCodec::encode(9, &r.plant, &mut buf);
        let v: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["tick"], 9);
        assert!(v.get("zr").is_none() && v.get("x1").is_none());
        assert_eq!(v["nonfinite"]["zr"], "7ff0000000000000");
        assert_eq!(v["nonfinite"]["x1"], "fff0000000000001");
        // every schema is valid JSON, lists every field, and the fields we write
        for (schema, sample) in [
            (
                PlantCodec::schema(),
                serde_json::from_slice::<serde_json::Value>(&buf).unwrap(),
            ),
            (EstimateCodec::schema(), {
                let mut b = Vec::new();
                EstimateCodec::encode(1, &special_record(5).est, &mut b);
                serde_json::from_slice(&b).unwrap()
            }),
            (TimingCodec::schema(), {
                let mut b = Vec::new();
                TimingCodec::encode(1, &synthetic_timing(1), &mut b);
                serde_json::from_slice(&b).unwrap()
            }),
        ] {
            let s: serde_json::Value = serde_json::from_str(&schema).unwrap();
            let props = s["properties"].as_object().unwrap();
            for (k, _) in sample.as_object().unwrap() {
                assert!(props.contains_key(k), "{k} not in {schema}");
            }
            for (k, p) in props {
                assert!(p["description"].is_string() || k == "nonfinite", "{k}");
            }
        }
        // decode rejects what it must
        for bad in [
            &b"{\"tick\":1,\"acc_u\":1.0,\"acc_s\":2.0}"[..],
            b"{\"tick\":1,\"acc_u\":1.0,\"acc_s\":2.0,\"fa_applied\":3,\"extra\":1}",
            b"{\"tick\":1,\"acc_u\":1.0,\"acc_u\":1.0,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":1,\"acc_u\":null,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":1,\"acc_u\":1e400,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":-1,\"acc_u\":1,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":1,\"acc_u\":1,\"acc_s\":2.0,\"fa_applied\":3,\"nonfinite\":{\"acc_u\":\"3ff0000000000000\"}}",
            b"{\"tick\":1,\"acc_s\":2.0,\"fa_applied\":3,\"nonfinite\":{\"acc_u\":\"7ff8\"}}",
            b"{\"tick\":1,\"acc_u\":01,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":1,\"acc_u\":1.,\"acc_s\":2.0,\"fa_applied\":3}",
            b"{\"tick\":1,\"acc_u\":1,\"acc_s\":2.0,\"fa_applied\":3} x",
            b"{\"tick\":1,\"acc_u\":1,\"acc_s\":2.0,\"fa_applied\":3",
            b"",
            b"[]",
        ] {
            assert!(MeasCodec::decode(bad).is_err(), "{}", String::from_utf8_lossy(bad));
        }
        // whitespace and escaped keys are fine
        let ok = b" { \"tick\" : 2 , \"acc_\\u0075\" : -0.0 ,\"acc_s\":1E2, \"fa_applied\":0 } ";
        let (t, m) = MeasCodec::decode(ok).unwrap();
        assert_eq!(t, 2);
        assert_eq!(m.acc_u.to_bits(), (-0.0f64).to_bits());
        assert_eq!(m.acc_s, 100.0);
    }

    #[test]
    fn mcap_log_truncated_files_give_their_prefix() {
        let d = tmpdir("trunc");
        let path = d.join("run.mcap");
        let n = 2000u64;
        // small chunks, so that cuts fall between and inside many chunks
        let meta = synthetic_meta(n);
        let hooks = Hooks {
            chunk_size: 32 << 10,
            ..Hooks::default()
        };
        let rec = Recorder::start_with(&path, &meta, 64, hooks).unwrap();
        let tx = rec.sender();
        for k in 0..n {
            tx.send_tick(&special_record(k), [0; 4]).unwrap();
            tx.send_timing(&synthetic_timing(k)).unwrap();
        }
        let stats = rec.finish(&serde_json::json!({})).unwrap();
        assert!(stats.chunks > 10, "{}", stats.chunks);
        let full = std::fs::read(&path).unwrap();
        let len = full.len();
        let summary = summary_counts(&path).unwrap();
        let footer_at = len - 8 - 29; // footer record (1 + 8 + 20 bytes) + magic
        let mut cuts: Vec<usize> = vec![
            0,
            1,
            5,
            8,
            9,
            20,
            100,
            400,
            footer_at - 1,
            footer_at,
            footer_at + 5,
            len - 8,
            len - 1,
        ];
        cuts.extend((1..60).map(|i| i * len / 60));
        let mut prefixes = 0;
        let mut last_ticks = 0;
        cuts.sort();
        for cut in cuts {
            let p = d.join("cut.mcap");
            std::fs::write(&p, &full[..cut]).unwrap();
            match read_run(&p) {
                Ok(run) => {
                    assert!(run.truncated, "cut {cut}");
                    assert!(
                        run.warnings.iter().any(|w| w.contains("truncated")),
                        "cut {cut}: {:?}",
                        run.warnings
                    );
                    assert_prefix(&run, n as usize);
                    assert!(run.timing.len() <= run.records.len());
                    assert!(
                        run.records.len() >= last_ticks,
                        "cut {cut}: fewer ticks than a shorter cut"
                    );
                    last_ticks = run.records.len();
                    assert_eq!(run.meta, meta);
                    prefixes += 1;
                    if cut >= footer_at {
                        assert_eq!(
                            run.records.len(),
                            n as usize,
                            "cut {cut} in the summary section"
                        );
                    }
                }
                Err(e) => {
                    assert!(cut < 400 || cut < len / 60, "cut {cut}: {e}");
                    assert!(
                        matches!(e, LogError::Truncated { .. } | LogError::NotMcap { .. }),
                        "cut {cut}: {e}"
                    );
                    assert!(e.to_string().contains("cut.mcap"), "{e}");
                }
            }
            assert!(summary_counts(&p).is_err() || cut == len);
        }
        assert!(prefixes > 50);
        assert_eq!(summary.messages, 5 * n + 1);
    }

    #[test]
    fn mcap_log_corrupt_chunk_is_an_error_naming_the_file() {
        let d = tmpdir("corrupt");
        let path = d.join("run.mcap");
        let n = 800u64;
        let meta = synthetic_meta(n);
        let hooks = Hooks {
            chunk_size: 64 << 10,
            ..Hooks::default()
        };
        let rec = Recorder::start_with(&path, &meta, 64, hooks).unwrap();
        let tx = rec.sender();
        for k in 0..n {
            tx.send_tick(&special_record(k), [0; 4]).unwrap();
        }
        rec.finish(&serde_json::json!({})).unwrap();
        let full = std::fs::read(&path).unwrap();
        // A byte in the middle of the compressed data of a message chunk.
        let data = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&data).unwrap().unwrap();
        let ci = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
        let at = (ci.chunk_start_offset + ci.chunk_length / 2) as usize;
        let p = d.join("bad.mcap");
        let mut bad = full.clone();
        bad[at] ^= 0x55;
        std::fs::write(&p, &bad).unwrap();
        let e = read_run(&p).unwrap_err();
        assert!(matches!(e, LogError::Corrupt { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("bad.mcap") && text.contains("chunk #"),
            "{text}"
        );

        // Flip bytes all over the file: never a panic, and never silently wrong samples.
        let step = (full.len() / 300).max(1);
        let mut errors = 0;
        for at in (0..full.len()).step_by(step) {
            {
                let mask: u8 = if (at / step).is_multiple_of(2) {
                    0x01
                } else {
                    0xff
                };
                let mut bad = full.clone();
                bad[at] ^= mask;
                std::fs::write(&p, &bad).unwrap();
                match read_run(&p) {
                    Ok(run) => {
                        // damage outside what the samples depend on (e.g. an index): the
                        // samples that are there are still exact
                        assert_prefix(&run, n as usize);
                    }
                    Err(e) => {
                        assert!(!matches!(e, LogError::Internal { .. }), "byte {at}: {e}");
                        assert!(e.to_string().contains("bad.mcap"), "{e}");
                        errors += 1;
                    }
                }
                let _ = summary_counts(&p);
            }
        }
        assert!(errors > 50, "{errors}");
    }

    #[test]
    fn mcap_log_not_mcap_is_a_clear_error() {
        let d = tmpdir("notmcap");
        let cases: [(&str, &[u8]); 4] = [
            ("empty.mcap", b""),
            ("text.mcap", b"[scenario]\nname = \"x\"\n"),
            ("zeros.mcap", &[0u8; 4096]),
            (
                "almost.mcap",
                b"\x89MCAP0\r\x0a\x07\x00\x00\x00\x00\x00\x00\x00\x00garbage garbage garbage",
            ),
        ];
        for (name, bytes) in cases {
            let p = d.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = read_run(&p).unwrap_err();
            assert!(e.to_string().contains(name), "{e}");
            assert!(!matches!(e, LogError::Internal { .. }), "{e}");
            if name != "almost.mcap" {
                assert!(matches!(e, LogError::NotMcap { .. }), "{e}");
            }
            assert!(summary_counts(&p).is_err());
        }
        let e = read_run(&d.join("missing.mcap")).unwrap_err();
        assert!(
            matches!(e, LogError::Io { .. }) && e.to_string().contains("missing.mcap"),
            "{e}"
        );
    }

    #[test]
    fn mcap_log_slow_recorder_applies_back_pressure_and_loses_nothing() {
        let d = tmpdir("slow");
        let path = d.join("run.mcap");
        let n = 600u64;
        let hooks = Hooks {
            per_message_delay: Duration::from_micros(200),
            ..Hooks::default()
        };
        let rec = Recorder::start_with(&path, &synthetic_meta(n), 16, hooks).unwrap();
        let tx = rec.sender();
        for k in 0..n {
            tx.send_tick(&special_record(k), [0; 4]).unwrap();
            tx.send_timing(&synthetic_timing(k)).unwrap();
        }
        let blocked_seen = tx.blocked_count();
        drop(tx);
        let stats = rec.finish(&serde_json::json!({})).unwrap();
        assert!(
            stats.sender_blocked > 0 && stats.sender_blocked >= blocked_seen,
            "{stats:?}"
        );
        // the sender outran a consumer of 200 us per message: it had to wait again and again
        assert!(stats.sender_blocked > n / 10, "{}", stats.sender_blocked);
        stats.check_complete().unwrap();
        let run = read_run(&path).unwrap();
        assert_eq!(run.records.len(), n as usize);
        assert_eq!(run.timing.len(), n as usize);
        assert_prefix(&run, n as usize);
    }

    /// A file that fails (like a full disk) after `budget` bytes.
    struct FailingFile {
        f: File,
        budget: u64,
    }
    impl Write for FailingFile {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.budget < buf.len() as u64 {
                return Err(io::Error::new(
                    io::ErrorKind::StorageFull,
                    "no space left on device (test)",
                ));
            }
            self.budget -= buf.len() as u64;
            self.f.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            self.f.flush()
        }
    }
    impl Seek for FailingFile {
        fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
            self.f.seek(pos)
        }
    }
    impl Sink for FailingFile {}

    #[test]
    fn mcap_log_write_error_surfaces_at_send_and_finish() {
        let d = tmpdir("fail");
        let path = d.join("run.mcap");
        let hooks = Hooks {
            open: Box::new(|p: &Path| {
                Ok(Box::new(FailingFile {
                    f: File::create(p)?,
                    budget: 400_000,
                }) as Box<dyn Sink>)
            }),
            chunk_size: 64 << 10,
            ..Hooks::default()
        };
        let rec = Recorder::start_with(&path, &synthetic_meta(0), 64, hooks).unwrap();
        let tx = rec.sender();
        let mut err = None;
        let mut sent = 0u64;
        for k in 0..10_000_000u64 {
            if let Err(e) = tx.send_tick(&special_record(k), [0; 4]) {
                err = Some(e);
                break;
            }
            sent += 1;
        }
        let e = err.expect("the write error must reach the sender");
        assert!(matches!(e, LogError::Writer { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("run.mcap") && text.contains("no space left"),
            "{text}"
        );
        // sticky
        assert!(tx.send_tick(&special_record(sent), [0; 4]).is_err());
        let e = rec.finish(&serde_json::json!({})).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("run.mcap") && text.contains("no space left"),
            "{text}"
        );
        // what was written before the failure is readable
        let run = read_run(&path).unwrap();
        assert!(run.truncated);
        assert!(!run.records.is_empty() && (run.records.len() as u64) < sent);
        assert_prefix(&run, sent as usize);
    }

    #[test]
    fn mcap_log_start_errors_name_the_file() {
        let p = std::env::temp_dir().join("qc-mcap-no-such-dir/x/run.mcap");
        let e = Recorder::start(&p, &RunMeta::default(), 16).err().unwrap();
        assert!(matches!(e, LogError::Io { .. }), "{e}");
        assert!(
            e.to_string().contains("qc-mcap-no-such-dir/x/run.mcap"),
            "{e}"
        );
    }

    #[test]
    fn mcap_log_dropped_recorder_leaves_a_readable_prefix() {
        let d = tmpdir("drop");
        let path = d.join("run.mcap");
        {
            let rec = Recorder::start(&path, &synthetic_meta(0), 64).unwrap();
            let tx = rec.sender();
            for k in 0..777 {
                tx.send_tick(&special_record(k), [0; 4]).unwrap();
            }
            drop(rec);
            assert!(tx.send_tick(&special_record(777), [0; 4]).is_err());
        }
        let run = read_run(&path).unwrap();
        assert!(run.truncated);
        assert_eq!(run.records.len(), 777);
        assert_prefix(&run, 777);
    }

    /// Writes a log by hand: ticks 0..n, leaving out `skip` = (topic index, tick), repeating
    /// `dup`.
    fn crafted(path: &Path, n: u64, skip: Option<(usize, u64)>, dup: Option<(usize, u64)>) {
        let mut st =
            WriterState::open(path, &synthetic_meta(n), Hooks::default().open, CHUNK_SIZE).unwrap();
        for k in 0..n {
            let r = special_record(k);
            let t = k * TICK_NS;
            for topic in 0..4 {
                let times = if skip == Some((topic, k)) {
                    0
                } else if dup == Some((topic, k)) {
                    2
                } else {
                    1
                };
                for _ in 0..times {
                    st.buf.clear();
                    match topic {
                        0 => PlantCodec::encode(k, &r.plant, &mut st.buf),
                        1 => MeasCodec::encode(k, &r.meas, &mut st.buf),
                        2 => EstimateCodec::encode(k, &r.est, &mut st.buf),
                        _ => CommandCodec::encode(k, &r.cmd, &mut st.buf),
                    }
                    st.write_buf(topic, k, t, t).unwrap();
                }
            }
        }
        st.next_tick = n;
        st.finish(&serde_json::json!({}), 0).unwrap();
    }

    #[test]
    fn mcap_log_missing_or_repeated_message_is_an_error_naming_topic_and_tick() {
        let d = tmpdir("missing");
        let p = d.join("run.mcap");
        crafted(&p, 100, None, None);
        assert_eq!(read_run(&p).unwrap().records.len(), 100);

        crafted(&p, 100, Some((1, 42)), None);
        let e = read_run(&p).unwrap_err().to_string();
        assert!(
            e.contains("/meas") && e.contains("tick 42") && e.contains("run.mcap"),
            "{e}"
        );

        crafted(&p, 100, Some((3, 99)), None);
        let e = read_run(&p).unwrap_err().to_string();
        assert!(e.contains("/command") && e.contains("tick 99"), "{e}");

        crafted(&p, 100, None, Some((2, 17)));
        let e = read_run(&p).unwrap_err().to_string();
        assert!(e.contains("/estimate") && e.contains("tick 17"), "{e}");
    }

    #[test]
    fn mcap_log_out_of_order_ticks_are_reported_by_the_recorder() {
        let d = tmpdir("order");
        let path = d.join("run.mcap");
        let rec = Recorder::start(&path, &synthetic_meta(0), 16).unwrap();
        let tx = rec.sender();
        for k in [0u64, 1, 3] {
            tx.send_tick(&special_record(k), [0; 4]).unwrap();
        }
        let stats = rec.finish(&serde_json::json!(null)).unwrap();
        assert_eq!(stats.problems.len(), 1, "{:?}", stats.problems);
        assert!(stats.check_complete().is_err());
        let e = read_run(&path).unwrap_err().to_string();
        assert!(e.contains("tick 2"), "{e}");
    }

    /// Writes the fixture that `tests/check_mcap.sh` hands to the independent Python reader,
    /// to `$QCBENCH_MCAP_FIXTURE` when set (else to a temporary file, and only checks it).
    #[test]
    fn mcap_log_fixture_for_independent_reader() {
        let d = tmpdir("fixture");
        let path = match std::env::var_os("QCBENCH_MCAP_FIXTURE") {
            Some(p) => PathBuf::from(p),
            None => d.join("fixture.mcap"),
        };
        let stats = write_run(&path, 2000, true);
        stats.check_complete().unwrap();
        assert_eq!(read_run(&path).unwrap().records.len(), 2000);
    }
}
