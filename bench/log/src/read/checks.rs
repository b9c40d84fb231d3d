//! Reader, phase 2: the checks. The decoded work items are merged in file order (channels
//! against their schemas), the end of the stream tells a cut file from a damaged one, the
//! counts must agree with the summary statistics, the metadata must be a qcbench run's, and
//! each topic must hold exactly one message per tick, ticks 0..N.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::McapError;

use super::cols::{FaultCols, SampleCols};
use super::decode::{
    classify_for, decode_message, empty_samples, expected_schema, ChannelDef, ChunkOut, Filter,
    Kind, SummaryMsg, WorkError, FAULT, SAMPLE_TOPICS, TIMING,
};
use super::scan::{Scanned, TopLevel};
use crate::error::{content, corrupt, LogError, MessageError, TickError};
use crate::fault_log::FAULT_TOPIC;
use crate::format::{
    RunMeta, FIXED_TICKS, LOG_FORMAT, PHYSICS_TOPICS, SUMMARY_TOPIC, TIMING_TOPIC,
};

/// The work items' outputs merged in file order, and what was learnt about the channels.
pub(super) struct Merged {
    /// The decoded messages of the four physics topics and `/timing` (by topic index).
    pub(super) samples: [SampleCols; 5],
    pub(super) fault: FaultCols,
    pub(super) summary: Vec<SummaryMsg>,
    /// Messages of each sample topic counted, not decoded.
    pub(super) counted: [u64; 6],
    /// channel id -> (topic, kind)
    pub(super) kinds: HashMap<u16, (String, Kind)>,
    /// Messages on topics this reader does not know.
    pub(super) other: BTreeMap<String, u64>,
    /// Work items merged.
    pub(super) items: usize,
}

impl Merged {
    /// The log defines a channel of sample topic `i`.
    pub(super) fn has_channel(&self, i: usize) -> bool {
        self.kinds
            .values()
            .any(|(t, _)| t.as_str() == super::decode::SAMPLE_TOPICS[i])
    }
}

/// Merges the work items' outputs as they come, in file order: checks each channel's schema
/// and that every message refers to a channel defined before it, and moves the decoded samples
/// onto the run's columns (so a chunk's own columns are given back as soon as it is merged).
pub(super) struct Merger<'a> {
    path: &'a Path,
    filter: Filter,
    m: Merged,
    schemas: HashMap<u16, (String, String)>,
    error: Option<LogError>,
}

impl<'a> Merger<'a> {
    pub(super) fn new(path: &'a Path, filter: Filter) -> Merger<'a> {
        Merger {
            path,
            filter,
            m: Merged {
                samples: empty_samples(),
                fault: FaultCols::default(),
                summary: Vec::new(),
                counted: [0; 6],
                kinds: HashMap::new(),
                other: BTreeMap::new(),
                items: 0,
            },
            schemas: HashMap::new(),
            error: None,
        }
    }

    /// Channels and schemas known before the data (from the summary section, when only some
    /// chunks are read).
    pub(super) fn define(
        &mut self,
        schemas: impl IntoIterator<Item = (u16, String, String)>,
        channels: impl IntoIterator<Item = ChannelDef>,
    ) -> Result<(), LogError> {
        for (id, name, enc) in schemas {
            self.schemas.insert(id, (name, enc));
        }
        for c in channels {
            check_schema(self.path, &c.topic, c.schema_id, &self.schemas)?;
            let kind = classify_for(&c.topic, &c.encoding, &self.filter);
            self.m.kinds.insert(c.id, (c.topic, kind));
        }
        Ok(())
    }

    /// The channel kinds known so far (for the workers).
    pub(super) fn kinds(&self) -> HashMap<u16, Kind> {
        self.m
            .kinds
            .iter()
            .map(|(id, (_, k))| (*id, k.clone()))
            .collect()
    }

    /// The next work item in file order (None: it was never decoded). After the first error,
    /// the rest is ignored.
    pub(super) fn push(&mut self, label: &str, r: Option<Result<ChunkOut, WorkError>>) {
        if self.error.is_none() {
            if let Err(e) = self.push_inner(label, r) {
                self.error = Some(e);
            }
        }
    }

    fn push_inner(
        &mut self,
        label: &str,
        r: Option<Result<ChunkOut, WorkError>>,
    ) -> Result<(), LogError> {
        let path = self.path;
        let mut out = match r {
            Some(Ok(o)) => o,
            Some(Err(WorkError::Corrupt(e))) => return Err(corrupt(path, format!("{label}: {e}"))),
            Some(Err(WorkError::Content(e))) => return Err(message(path, label, e)),
            None => {
                return Err(LogError::Internal {
                    path: path.to_path_buf(),
                    detail: format!("{label} was not decoded"),
                })
            }
        };
        self.m.items += 1;
        for (id, name, enc) in out.schemas.drain(..) {
            self.schemas.insert(id, (name, enc));
        }
        for c in out.channels.drain(..) {
            check_schema(path, &c.topic, c.schema_id, &self.schemas)?;
            let kind = classify_for(&c.topic, &c.encoding, &self.filter);
            self.m.kinds.insert(c.id, (c.topic, kind));
        }
        if let Some(id) = out.used.iter().find(|id| !self.m.kinds.contains_key(id)) {
            return Err(content(
                path,
                format!(
                    "{label}: a message refers to channel {id}, which is not defined before it"
                ),
            ));
        }
        let deferred = std::mem::take(&mut out.deferred);
        self.take(&mut out);
        // Messages from the first one whose channel the worker had not seen yet (its channel
        // record is in a chunk decoded later): decode them now, after the chunk's others, which
        // keeps file order.
        if !deferred.is_empty() {
            let mut tmp = ChunkOut::default();
            for (h, payload) in deferred {
                let Some((_, kind)) = self.m.kinds.get(&h.channel_id) else {
                    return Err(content(
                        path,
                        format!(
                            "{label}: a message refers to channel {}, which is not defined before it",
                            h.channel_id
                        ),
                    ));
                };
                decode_message(kind, h, &payload, &self.filter, &mut tmp)
                    .map_err(|e| message(path, label, e))?;
            }
            self.take(&mut tmp);
        }
        Ok(())
    }

    fn take(&mut self, out: &mut ChunkOut) {
        for (a, b) in self.m.samples.iter_mut().zip(&mut out.samples) {
            a.append(b);
        }
        self.m.fault.append(&mut out.fault);
        self.m.summary.append(&mut out.summary);
        for (t, n) in std::mem::take(&mut out.other) {
            *self.m.other.entry(t).or_default() += n;
        }
        for (a, b) in self.m.counted.iter_mut().zip(out.counted) {
            *a += b;
        }
    }

    /// What was merged, or the first error.
    pub(super) fn finish(self) -> Result<Merged, LogError> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.m),
        }
    }
}

/// A channel of a known topic must use that topic's schema, defined before it.
fn check_schema(
    path: &Path,
    topic: &str,
    schema_id: u16,
    schemas: &HashMap<u16, (String, String)>,
) -> Result<(), LogError> {
    let Some(expected) = expected_schema(topic) else {
        return Ok(());
    };
    match schemas.get(&schema_id) {
        Some((name, enc)) if name == expected && enc == "jsonschema" => Ok(()),
        Some((name, enc)) => Err(content(
            path,
            format!(
                "channel {topic} has schema `{name}` ({enc}), expected `{expected}` (jsonschema)"
            ),
        )),
        None => Err(content(
            path,
            format!("channel {topic} refers to schema {schema_id} which is not defined before it"),
        )),
    }
}

/// How the stream ended: Ok(true) for a cut file (its prefix is read), an error for a damaged
/// one. Checked after the chunks: a damaged chunk is the more useful error.
pub(super) fn truncated(path: &Path, sc: &mut Scanned) -> Result<bool, LogError> {
    let Some(e) = sc.stream_error.take() else {
        // The linear reader checks the end magic, so `!intact` does not happen here; be safe.
        return Ok(!sc.intact);
    };
    // A cut file ends inside a record (UnexpectedEof), or has a record claiming more bytes
    // than the file holds (RecordTooLarge; the placeholder length u64::MAX of a chunk that
    // was being written when the writer stopped is one).
    let cut_like = matches!(
        e,
        McapError::UnexpectedEof | McapError::RecordTooLarge { .. }
    );
    if sc.intact || !cut_like {
        return Err(corrupt(
            path,
            format!(
                "{e} (after {} records, {} chunks)",
                sc.top.records, sc.items
            ),
        ));
    }
    Ok(true)
}

/// Messages per topic.
pub(super) struct Tally {
    /// Messages of each sample topic (the four physics topics, `/timing`, `/fault`) in the
    /// file, decoded or not (of a partial read: by the summary statistics).
    pub(super) lens: [usize; 6],
    pub(super) summaries: usize,
    /// Per topic, every topic in the file.
    pub(super) counts: BTreeMap<String, u64>,
}

/// Counts the messages per topic and checks them against the summary statistics (intact files,
/// read whole).
pub(super) fn tally(
    path: &Path,
    sc: &Scanned,
    m: &Merged,
    warnings: &mut Vec<String>,
) -> Result<Tally, LogError> {
    let mut lens = [0usize; 6];
    for (i, l) in lens.iter_mut().enumerate().take(5) {
        *l = m.samples[i].len() + m.counted[i] as usize;
    }
    lens[FAULT] = m.fault.len() + m.counted[FAULT] as usize;
    // /timing chunks were skipped: take the count from the (CRC-checked) statistics
    if sc.skipped_chunks > 0 && !sc.partial {
        lens[TIMING] = sc.timing_total as usize;
    }
    let summaries = m.summary.len();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    if sc.partial {
        // Only some chunks were read: the counts are the (CRC-checked) statistics'.
        let st = sc.top.stats.as_ref();
        for (id, (topic, _)) in &m.kinds {
            let n = st
                .and_then(|s| s.channel_message_counts.get(id))
                .copied()
                .unwrap_or(0);
            *counts.entry(topic.clone()).or_default() += n;
        }
        for (i, t) in SAMPLE_TOPICS.iter().enumerate() {
            lens[i] = counts.get(*t).copied().unwrap_or(0) as usize;
        }
        counts.entry(TIMING_TOPIC.into()).or_default();
        counts.entry(SUMMARY_TOPIC.into()).or_default();
        for t in PHYSICS_TOPICS {
            counts.entry(t.into()).or_default();
        }
        return Ok(Tally {
            lens,
            summaries,
            counts,
        });
    }
    for (t, n) in PHYSICS_TOPICS.iter().zip(lens) {
        counts.insert(t.to_string(), n as u64);
    }
    counts.insert(TIMING_TOPIC.into(), lens[TIMING] as u64);
    counts.insert(SUMMARY_TOPIC.into(), summaries as u64);
    if m.has_channel(FAULT) {
        counts.insert(FAULT_TOPIC.into(), lens[FAULT] as u64);
    }
    for (t, n) in &m.other {
        counts.insert(t.clone(), *n);
        warnings.push(format!("{n} message(s) on unknown topic {t} ignored"));
    }
    // The summary statistics (intact files) must agree with what the data section holds.
    if let Some(st) = &sc.top.stats {
        for (id, n) in &st.channel_message_counts {
            if let Some((topic, _)) = m.kinds.get(id) {
                let have = counts.get(topic).copied().unwrap_or(0);
                if have != *n {
                    return Err(corrupt(path, format!(
                        "the summary statistics count {n} messages on {topic} but the data section holds {have}"
                    )));
                }
            }
        }
    }
    Ok(Tally {
        lens,
        summaries,
        counts,
    })
}

/// The run's metadata and attachments (a file without them is not a qcbench run log).
pub(super) fn run_meta(
    path: &Path,
    top: &mut TopLevel,
    truncated: bool,
    len: u64,
    warnings: &mut Vec<String>,
) -> Result<RunMeta, LogError> {
    let Some(md) = top.qcbench.take() else {
        return Err(if truncated {
            LogError::Truncated {
                path: path.to_path_buf(),
                detail: format!(
                    "the file ends at byte {len}, before the run's metadata: nothing to read"
                ),
            }
        } else {
            content(
                path,
                "no `qcbench` metadata record (not a qcbench run log)".into(),
            )
        });
    };
    let get = |k: &str| md.get(k).cloned();
    if let Some(f) = get("log_format") {
        if f != LOG_FORMAT.to_string() {
            return Err(content(
                path,
                format!("log format {f} is not supported (this reader reads format {LOG_FORMAT})"),
            ));
        }
    }
    let seed = match get("seed") {
        Some(s) => s
            .parse::<u64>()
            .map_err(|_| content(path, format!("metadata seed `{s}` is not a u64")))?,
        None => {
            warnings.push("the qcbench metadata has no seed".into());
            0
        }
    };
    let fixed_ticks = match get(FIXED_TICKS) {
        Some(s) => Some(
            s.parse::<u64>()
                .map_err(|_| content(path, format!("metadata {FIXED_TICKS} `{s}` is not a u64")))?,
        ),
        None => None,
    };
    if top.given.is_none() || top.resolved.is_none() {
        warnings.push("the scenario attachments are missing".into());
    }
    Ok(RunMeta {
        bench_version: get("bench_version").unwrap_or_default(),
        scenario_name: get("scenario_name").unwrap_or_default(),
        scenario_given: top.given.take().unwrap_or_default(),
        scenario_resolved: top.resolved.take().unwrap_or_default(),
        seed,
        mode: get("mode").unwrap_or_default(),
        fixed_ticks,
    })
}

/// Exactly one message per topic per tick, ticks 0..N (of a read of the ticks `range`: the
/// decoded ones are exactly those of the range); returns N, the complete ticks (of a truncated
/// file: those that every physics topic holds).
pub(super) fn ticks(
    path: &Path,
    m: &Merged,
    t: &Tally,
    truncated: bool,
    filter: &Filter,
) -> Result<usize, LogError> {
    let range = filter.ticks;
    for (i, topic) in SAMPLE_TOPICS.iter().enumerate().take(5) {
        let ticks = &m.samples[i].ticks;
        contiguous(topic, range.from, ticks.iter().copied()).map_err(|source| LogError::Ticks {
            path: path.to_path_buf(),
            source,
        })?;
        // The range's last ticks must be there too (those of the file, when it is cut).
        let total = t.lens[i] as u64;
        let want = range.to.min(total).saturating_sub(range.from.min(total));
        let have = ticks.len() as u64;
        if filter.topics[i] && have < want && !truncated {
            return Err(content(
                path,
                format!(
                    "missing message on {topic} at tick {} ({} has {total} messages)",
                    range.from + have,
                    topic
                ),
            ));
        }
    }
    let lens = &t.lens[..4];
    let n = *lens.iter().min().unwrap_or(&0);
    let max = *lens.iter().max().unwrap_or(&0);
    if n != max && !truncated {
        let i = lens.iter().position(|&l| l == n).unwrap_or(0);
        return Err(content(
            path,
            format!(
                "missing message on {} at tick {n} ({} has {max} ticks, {} has {n})",
                PHYSICS_TOPICS[i],
                PHYSICS_TOPICS[lens.iter().position(|&l| l == max).unwrap_or(0)],
                PHYSICS_TOPICS[i]
            ),
        ));
    }
    let timing_n = t.lens[TIMING];
    // (A truncated file may have less timing than physics: the timing chunk of the last
    // group may be lost.)
    if timing_n != 0 && timing_n != n && !truncated {
        return Err(content(
            path,
            if timing_n < n {
                format!("missing message on /timing at tick {timing_n} ({n} ticks of physics)")
            } else {
                format!("/timing has {timing_n} messages for {n} ticks of physics")
            },
        ));
    }
    if t.summaries > 1 {
        return Err(content(
            path,
            format!("{} messages on /summary (expected one)", t.summaries),
        ));
    }
    Ok(n)
}

/// The ticks of one topic are `from`, `from + 1`, ...
fn contiguous(
    topic: &'static str,
    from: u64,
    ticks: impl Iterator<Item = u64>,
) -> Result<(), TickError> {
    for (i, t) in ticks.enumerate() {
        let i = from + i as u64;
        if t != i {
            return Err(if t > i {
                TickError::Missing {
                    topic,
                    tick: i,
                    next: t,
                }
            } else {
                TickError::OutOfOrder {
                    topic,
                    tick: t,
                    after: i - 1,
                }
            });
        }
    }
    Ok(())
}

/// A message of the work item `label` that breaks the log contract.
fn message(path: &Path, label: &str, source: MessageError) -> LogError {
    LogError::Message {
        path: path.to_path_buf(),
        at: label.to_string(),
        source,
    }
}

/// The warnings of a truncated file, or of one without a summary.
pub(super) fn end_warnings(
    sc: &Scanned,
    t: &Tally,
    n: usize,
    truncated: bool,
    warnings: &mut Vec<String>,
) {
    let max = *t.lens[..4].iter().max().unwrap_or(&0);
    if truncated {
        let what = if sc.top.data_end {
            "all data is present, the summary section is incomplete"
        } else {
            "the summary section is missing"
        };
        warnings.push(format!(
            "file truncated at byte {} (not a complete MCAP file): read {n} complete ticks; {what}",
            sc.len
        ));
        if max > n {
            warnings.push(format!("the incomplete last tick {n} was left out"));
        }
    } else if t.summaries == 0 {
        warnings.push("the log has no /summary message".into());
    }
}
