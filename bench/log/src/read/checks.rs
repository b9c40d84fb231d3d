//! Reader, phase 2: the checks. The decoded work items are merged in file order (channels
//! against their schemas), the end of the stream tells a cut file from a damaged one, the
//! counts must agree with the summary statistics, the metadata must be a qcbench run's, and
//! each topic must hold exactly one message per tick, ticks 0..N.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::McapError;

use super::decode::{classify_for, decode_message, expected_schema, ChunkOut, Kind, WorkError};
use super::scan::{Scanned, TopLevel};
use crate::error::{content, corrupt, LogError};
use crate::format::{RunMeta, LOG_FORMAT, PHYSICS_TOPICS, SUMMARY_TOPIC, TIMING_TOPIC};

/// The work items' outputs in file order, and what was learnt about the channels.
pub(super) struct Merged {
    pub(super) outs: Vec<ChunkOut>,
    /// channel id -> (topic, kind)
    pub(super) kinds: HashMap<u16, (String, Kind)>,
    /// Messages on topics this reader does not know.
    pub(super) other: BTreeMap<String, u64>,
    pub(super) timing_skipped: u64,
}

/// Merges the work results in file order; checks each channel's schema and that every message
/// refers to a channel defined before it.
pub(super) fn merge(path: &Path, sc: &mut Scanned, skip_timing: bool) -> Result<Merged, LogError> {
    let mut m = Merged {
        outs: Vec::with_capacity(sc.results.len()),
        kinds: HashMap::new(),
        other: BTreeMap::new(),
        timing_skipped: 0,
    };
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    for (i, r) in std::mem::take(&mut sc.results).into_iter().enumerate() {
        let label = &sc.labels[i];
        let mut out = match r {
            Some(Ok(o)) => o,
            Some(Err(WorkError::Corrupt(e))) => return Err(corrupt(path, format!("{label}: {e}"))),
            Some(Err(WorkError::Content(e))) => return Err(content(path, format!("{label}: {e}"))),
            None => {
                return Err(LogError::Internal {
                    path: path.to_path_buf(),
                    detail: format!("{label} was not decoded"),
                })
            }
        };
        for (id, name, enc) in out.schemas.drain(..) {
            schemas.insert(id, (name, enc));
        }
        for c in out.channels.drain(..) {
            check_schema(path, &c.topic, c.schema_id, &schemas)?;
            let kind = classify_for(&c.topic, &c.encoding, skip_timing);
            m.kinds.insert(c.id, (c.topic, kind));
        }
        if let Some(id) = out.used.iter().find(|id| !m.kinds.contains_key(id)) {
            return Err(content(
                path,
                format!(
                    "{label}: a message refers to channel {id}, which is not defined before it"
                ),
            ));
        }
        let deferred = std::mem::take(&mut out.deferred);
        m.take_counts(&mut out);
        m.outs.push(out);
        // Messages from the first one whose channel the worker had not seen yet (its channel
        // record is in a chunk decoded later): decode them now, after the chunk's others, which
        // keeps file order.
        if !deferred.is_empty() {
            let mut tmp = ChunkOut::default();
            for (h, payload) in deferred {
                let Some((_, kind)) = m.kinds.get(&h.channel_id) else {
                    return Err(content(
                        path,
                        format!(
                            "{label}: a message refers to channel {}, which is not defined before it",
                            h.channel_id
                        ),
                    ));
                };
                decode_message(kind, h, &payload, &mut tmp)
                    .map_err(|e| content(path, format!("{label}: {e}")))?;
            }
            m.take_counts(&mut tmp);
            m.outs.push(tmp);
        }
    }
    Ok(m)
}

impl Merged {
    fn take_counts(&mut self, out: &mut ChunkOut) {
        for (t, n) in std::mem::take(&mut out.other) {
            *self.other.entry(t).or_default() += n;
        }
        self.timing_skipped += out.timing_skipped;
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
                sc.top.records,
                sc.labels.len()
            ),
        ));
    }
    Ok(true)
}

/// Messages per topic.
pub(super) struct Tally {
    /// Decoded messages of the four physics topics.
    pub(super) lens: [usize; 4],
    pub(super) timing_decoded: usize,
    /// `/timing` messages counted, not decoded (skip_timing).
    pub(super) timing_skipped: u64,
    pub(super) summaries: usize,
    /// Per topic, every topic in the file.
    pub(super) counts: BTreeMap<String, u64>,
}

/// Counts the messages per topic and checks them against the summary statistics (intact files).
pub(super) fn tally(
    path: &Path,
    sc: &Scanned,
    m: &Merged,
    warnings: &mut Vec<String>,
) -> Result<Tally, LogError> {
    let count = |f: fn(&ChunkOut) -> usize| m.outs.iter().map(f).sum::<usize>();
    let lens = [
        count(|o| o.plant.len()),
        count(|o| o.meas.len()),
        count(|o| o.est.len()),
        count(|o| o.cmd.len()),
    ];
    let timing_decoded = count(|o| o.timing.len());
    let summaries = count(|o| o.summary.len());
    // /timing chunks were skipped: take the count from the (CRC-checked) statistics
    let timing_skipped = if sc.skipped_chunks > 0 {
        sc.timing_total
    } else {
        m.timing_skipped
    };
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for (t, n) in PHYSICS_TOPICS.iter().zip(lens) {
        counts.insert(t.to_string(), n as u64);
    }
    counts.insert(TIMING_TOPIC.into(), timing_decoded as u64 + timing_skipped);
    counts.insert(SUMMARY_TOPIC.into(), summaries as u64);
    for (t, n) in &m.other {
        counts.insert(t.clone(), *n);
        // `/fault` is known: the signal faults' events, recomputed from the samples (the
        // physics does not need them).
        if t != crate::FAULT_TOPIC {
            warnings.push(format!("{n} message(s) on unknown topic {t} ignored"));
        }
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
        timing_decoded,
        timing_skipped,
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
    })
}

/// Exactly one message per topic per tick, ticks 0..N; returns N, the complete ticks (of a
/// truncated file: those that every physics topic holds).
pub(super) fn ticks(
    path: &Path,
    outs: &[ChunkOut],
    t: &Tally,
    truncated: bool,
) -> Result<usize, LogError> {
    let c = |r: Result<(), String>| r.map_err(|e| content(path, e));
    c(contiguous(
        "/plant",
        outs.iter().flat_map(|o| o.plant.iter().map(|x| x.0)),
    ))?;
    c(contiguous(
        "/meas",
        outs.iter().flat_map(|o| o.meas.iter().map(|x| x.0)),
    ))?;
    c(contiguous(
        "/estimate",
        outs.iter().flat_map(|o| o.est.iter().map(|x| x.0)),
    ))?;
    c(contiguous(
        "/command",
        outs.iter().flat_map(|o| o.cmd.iter().map(|x| x.0)),
    ))?;
    c(contiguous(
        "/timing",
        outs.iter().flat_map(|o| o.timing.iter().map(|x| x.tick)),
    ))?;
    let lens = &t.lens;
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
    let timing_n = t.timing_decoded + t.timing_skipped as usize;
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

/// The ticks of one topic are 0, 1, 2, ...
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

/// The warnings of a truncated file, or of one without a summary.
pub(super) fn end_warnings(
    sc: &Scanned,
    t: &Tally,
    n: usize,
    truncated: bool,
    warnings: &mut Vec<String>,
) {
    let max = *t.lens.iter().max().unwrap_or(&0);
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
