//! End-to-end tests of the run log: recorder -> file -> reader, and damaged files.

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use qc_stages::TickRecord;

use crate::codec::{CommandCodec, EstimateCodec, MeasCodec, PlantCodec};
use crate::synthetic::synthetic_meta;
use crate::writer::{Hooks, Sink, WriterState};
use crate::*;

/// A fresh private temporary folder (`tempfile`), removed when the test passes (kept when it
/// fails).
pub(super) struct TmpDir(Option<tempfile::TempDir>);
impl Drop for TmpDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            let _ = self.0.take().map(tempfile::TempDir::keep);
        }
    }
}
impl std::ops::Deref for TmpDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.as_ref().unwrap().path()
    }
}

pub(super) fn tmpdir(name: &str) -> TmpDir {
    TmpDir(Some(
        tempfile::Builder::new()
            .prefix(&format!("qc-mcap-{name}-"))
            .tempdir()
            .unwrap(),
    ))
}

/// A synthetic record with awkward values at some ticks.
pub(super) fn special_record(k: u64) -> TickRecord {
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

/// A ring asked for a fixed tick count says so in its log (a soak's log was told from others by
/// its mode's text, "bench soak"); a log without the key reads as None (above: synthetic_meta).
#[test]
fn mcap_log_fixed_ticks_round_trip() {
    let d = tmpdir("fixed");
    let path = d.join("run.mcap");
    let meta = RunMeta {
        fixed_ticks: Some(3),
        ..synthetic_meta(3)
    };
    let rec = Recorder::start(&path, &meta, 16).unwrap();
    let tx = rec.sender();
    for k in 0..3 {
        tx.send_tick(&special_record(k), [0; 4]).unwrap();
    }
    rec.finish(&serde_json::json!({})).unwrap();
    assert_eq!(read_run(&path).unwrap().meta.fixed_ticks, Some(3));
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
    let tmp = tmpdir("nodir");
    let p = tmp.join("qc-mcap-no-such-dir/x/run.mcap");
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
pub(super) fn crafted(path: &Path, n: u64, skip: Option<(usize, u64)>, dup: Option<(usize, u64)>) {
    let times = |topic, k| {
        if skip == Some((topic, k)) {
            0
        } else if dup == Some((topic, k)) {
            2
        } else {
            1
        }
    };
    crafted_by(path, n, times, clean_message);
}

/// Writes a log by hand: ticks 0..n, for each tick and topic `times(topic, tick)` messages
/// whose payload and log_time `message(topic, tick, buf)` gives.
fn crafted_by(
    path: &Path,
    n: u64,
    times: impl Fn(usize, u64) -> usize,
    message: impl Fn(usize, u64, &mut Vec<u8>) -> u64,
) {
    let mut st =
        WriterState::open(path, &synthetic_meta(n), Hooks::default().open, CHUNK_SIZE).unwrap();
    for k in 0..n {
        for topic in 0..4 {
            for _ in 0..times(topic, k) {
                st.buf.clear();
                let t = message(topic, k, &mut st.buf);
                st.write_buf(topic, k, t, t).unwrap();
            }
        }
    }
    st.next_tick = n;
    st.finish(&serde_json::json!({}), 0).unwrap();
}

/// The message of `topic` at tick `k` of a clean log (the special record's), at the tick's time.
fn clean_message(topic: usize, k: u64, buf: &mut Vec<u8>) -> u64 {
    let r = special_record(k);
    match topic {
        0 => PlantCodec::encode(k, &r.plant, buf),
        1 => MeasCodec::encode(k, &r.meas, buf),
        2 => EstimateCodec::encode(k, &r.est, buf),
        _ => CommandCodec::encode(k, &r.cmd, buf),
    }
    k * TICK_NS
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
    assert_eq!(
        stats.check_complete(),
        Err(IncompleteLog::OutOfOrder {
            problems: stats.problems.clone()
        })
    );
    assert_eq!(
        stats.check_complete().unwrap_err().to_string(),
        format!("ticks out of order: {}", stats.problems[0])
    );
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

/// `crafted`'s clean log of `n` ticks, with the /meas message of tick 5 written by `meas5`
/// (its payload and log_time).
fn crafted_meas5(path: &Path, n: u64, meas5: impl Fn(&mut Vec<u8>) -> u64) {
    crafted_by(
        path,
        n,
        |_, _| 1,
        |topic, k, buf| match (topic, k) {
            (1, 5) => meas5(buf),
            _ => clean_message(topic, k, buf),
        },
    );
}

/// A message that breaks the contract is a typed `LogError::Message`, read as the text it
/// replaced: the file, the chunk, the topic and its log_time, the reason.
#[test]
fn mcap_log_a_bad_message_is_a_typed_error_with_the_same_text() {
    let d = tmpdir("bad-message");
    let p = d.join("run.mcap");
    let prefix = format!("{}: not a valid qcbench log: chunk #", p.display());

    // Its log_time is not its tick's.
    crafted_meas5(&p, 10, |buf| {
        MeasCodec::encode(5, &special_record(5).meas, buf);
        5 * TICK_NS + 1
    });
    let e = read_run(&p).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(
            &e,
            LogError::Message {
                source: MessageError::Time {
                    topic: "/meas",
                    tick: 5,
                    log_time: 5_000_001
                },
                ..
            }
        ),
        "{e:?}"
    );
    assert!(text.starts_with(&prefix), "{text}");
    assert!(
        text.ends_with(": /meas message of tick 5 has log_time 5000001 (expected 5000000)"),
        "{text}"
    );

    // Its payload lacks a field (the codec's account of it).
    crafted_meas5(&p, 10, |buf| {
        buf.extend_from_slice(b"{\"tick\":5}");
        5 * TICK_NS
    });
    let e = read_run(&p).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(
            &e,
            LogError::Message {
                source: MessageError::Decode {
                    topic: "/meas",
                    log_time: 5_000_000,
                    source: DecodeError::Missing { field: "acc_u" }
                },
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        text.starts_with(&prefix)
            && text.ends_with(": /meas message at log_time 5000000: field `acc_u` is missing"),
        "{text}"
    );
    assert!(std::error::Error::source(&e).is_some(), "{e:?}");
}

/// The typed reasons read exactly as the texts they replaced (the old `format!`s).
#[test]
fn mcap_log_typed_reasons_read_as_before() {
    let field = "acc_s";
    let bits = 1.5f64.to_bits();
    assert_eq!(
        DecodeError::FiniteInNonfinite { field, bits }.to_string(),
        format!("nonfinite.{field} = {bits:016x} is a finite value")
    );
    assert_eq!(
        DecodeError::Missing { field }.to_string(),
        "field `acc_s` is missing"
    );
    assert_eq!(
        DecodeError::Both { field }.to_string(),
        "field `acc_s` is given both as a number and in `nonfinite`"
    );
    assert_eq!(
        MessageError::Encoding {
            topic: "/meas".into(),
            encoding: "cbor".into()
        }
        .to_string(),
        "channel /meas has message encoding `cbor`, expected `json`"
    );
    assert_eq!(
        MessageError::Time {
            topic: "/timing",
            tick: u64::MAX,
            log_time: 7
        }
        .to_string(),
        format!(
            "/timing message of tick {} has log_time 7 (expected {})",
            u64::MAX,
            u64::MAX
        )
    );
    assert_eq!(
        TickError::Missing {
            topic: "/plant",
            tick: 3,
            next: 5
        }
        .to_string(),
        "missing message on /plant at tick 3 (the next one is tick 5)"
    );
    assert_eq!(
        TickError::OutOfOrder {
            topic: "/plant",
            tick: 2,
            after: 3
        }
        .to_string(),
        "repeated or out-of-order message on /plant: tick 2 after tick 3"
    );
    let e = LogError::Ticks {
        path: "run.mcap".into(),
        source: TickError::Missing {
            topic: "/plant",
            tick: 3,
            next: 5,
        },
    };
    assert_eq!(
        e.to_string(),
        "run.mcap: not a valid qcbench log: missing message on /plant at tick 3 (the next one is tick 5)"
    );
    assert_eq!(
        IncompleteLog::OutOfOrder {
            problems: vec!["a".into(), "b".into()]
        }
        .to_string(),
        "ticks out of order: a; b"
    );
    assert_eq!(
        IncompleteLog::Count {
            topic: "/timing",
            messages: 3,
            ticks: 4
        }
        .to_string(),
        "/timing has 3 messages for 4 ticks"
    );
    assert_eq!(
        IncompleteLog::Summary.to_string(),
        "/summary does not have exactly one message"
    );
}
