//! `read_columns`: the same values as `read_run`, bit for bit; a selection reads only the
//! chunks that hold it and checks what it reads; `/fault` is a topic; the summary's CRC.

use std::path::Path;

use super::*;
use crate::recorder::Recorder;
use crate::synthetic::synthetic_meta;
use crate::tests::{special_record, tmpdir};
use crate::writer::Hooks;
use crate::{read_run, synthetic_timing, ReadOptions, TICK_NS};

/// A run of `n` ticks with timing, in chunks of about 16 KiB of JSON (about 25 ticks each).
fn small_chunk_run(path: &Path, n: u64) {
    let hooks = Hooks {
        chunk_size: 16 << 10,
        ..Hooks::default()
    };
    let rec = Recorder::start_with(path, &synthetic_meta(n), 256, hooks).unwrap();
    let tx = rec.sender();
    for k in 0..n {
        tx.send_tick(&special_record(k), [k + 1, k + 2, k + 3, k + 4])
            .unwrap();
        tx.send_timing(&synthetic_timing(k)).unwrap();
    }
    drop(tx);
    rec.finish(&serde_json::json!({"metrics": {"x": 0.1 + 0.2}}))
        .unwrap();
}

fn all() -> ReadOptions {
    ReadOptions::default()
}

fn table<'a>(r: &'a ColumnRun, topic: &str) -> &'a Table {
    r.tables.iter().find(|t| t.topic == topic).unwrap()
}

/// Every value of `a`'s rows `from..from + b.rows()` equals `b`'s, bit for bit.
fn assert_rows_equal(a: &Table, b: &Table, from: usize) {
    assert_eq!(a.topic, b.topic);
    let names = |t: &Table| t.columns.iter().map(|c| c.name).collect::<Vec<_>>();
    assert_eq!(names(a), names(b));
    for (x, y) in a.columns.iter().zip(&b.columns) {
        let rows = from..from + y.values.len();
        let same = match (&x.values, &y.values) {
            (Values::F64(x), Values::F64(y)) => x[rows]
                .iter()
                .zip(y)
                .all(|(p, q)| p.to_bits() == q.to_bits()),
            (Values::U64(x), Values::U64(y)) => x[rows] == y[..],
            (Values::U32(x), Values::U32(y)) => x[rows] == y[..],
            (Values::Str(x), Values::Str(y)) => x[rows] == y[..],
            _ => false,
        };
        assert!(same, "{} {} differs", a.topic, x.name);
        assert_eq!((&x.unit, &x.description), (&y.unit, &y.description));
    }
}

#[test]
fn read_columns_gives_read_run_s_values_bit_for_bit() {
    let d = tmpdir("columns");
    let path = d.join("run.mcap");
    small_chunk_run(&path, 400);
    let run = read_run(&path).unwrap();
    let want = tables(&run);
    let got = read_columns(&path, &Selection::default(), &all()).unwrap();
    assert!(!got.partial && !got.truncated && got.warnings.is_empty());
    assert_eq!(got.ticks, 400);
    assert_eq!(got.tables.len(), 5);
    for (a, b) in want.iter().zip(&got.tables) {
        assert_rows_equal(a, b, 0);
    }
    assert_eq!(got.summary, run.summary);
    assert_eq!(
        got.summary_text.as_deref(),
        Some(r#"{"metrics":{"x":0.30000000000000004}}"#)
    );
    assert_eq!(got.counts, run.counts);
    assert_eq!(got.metadata["log_format"], "1");
    assert_eq!(got.meta, run.meta);
    // The NaN with a payload of tick 7 came back with its payload.
    let Values::F64(ws) = &table(&got, "/estimate").columns[8].values else {
        panic!()
    };
    assert_eq!(ws[7].to_bits(), 0x7ff8_dead_beef_0001);
    assert_eq!(
        got.column_bytes(),
        400 * (11 * 8 + 5 * 8 + (9 * 8 + 2 * 4) + (7 * 8 + 2 * 4) + 13 * 8)
    );
}

#[test]
fn a_selection_reads_only_the_chunks_that_hold_it() {
    let d = tmpdir("select");
    let path = d.join("run.mcap");
    small_chunk_run(&path, 1000);
    let full = read_columns(&path, &Selection::default(), &all()).unwrap();
    let chunks = crate::summary_counts(&path).unwrap().chunks as usize;
    assert!(chunks > 40, "{chunks} chunks");

    // One topic over 20 ticks in the middle: a chunk or two of physics and the summary's.
    let sel = Selection {
        topics: Some(vec!["/command".into()]),
        ticks: Some((500, 520)),
    };
    let part = read_columns(&path, &sel, &all()).unwrap();
    assert!(part.partial);
    assert!(part.chunks_read <= 3, "read {} chunks", part.chunks_read);
    assert_eq!(part.chunks_read + part.chunks_skipped, chunks);
    assert_eq!(part.tables.len(), 1);
    assert_eq!(part.tables[0].rows(), 20);
    assert_rows_equal(table(&full, "/command"), &part.tables[0], 500);
    let Values::U64(ticks) = &part.tables[0].columns[1].values else {
        panic!()
    };
    assert_eq!(ticks[0], 500);
    // What the whole read knows, the partial one knows too.
    assert_eq!(part.ticks, 1000);
    assert_eq!(part.counts, full.counts);
    assert_eq!((&part.meta, &part.summary), (&full.meta, &full.summary));
    assert!(part.warnings.is_empty(), "{:?}", part.warnings);

    // /timing lives in chunks of its own: a read of it skips every physics chunk.
    let sel = Selection {
        topics: Some(vec!["/timing".into()]),
        ticks: None,
    };
    let timing = read_columns(&path, &sel, &all()).unwrap();
    assert_rows_equal(table(&full, "/timing"), &timing.tables[0], 0);
    // (the header's chunk, half of the others, the summary's)
    assert!(
        timing.chunks_read <= chunks / 2 + 2,
        "{}",
        timing.chunks_read
    );

    // A range past the end is cut to the log's ticks; an empty one reads nothing.
    let sel = Selection {
        topics: None,
        ticks: Some((990, 5000)),
    };
    let tail = read_columns(&path, &sel, &all()).unwrap();
    for (t, f) in tail.tables.iter().zip(&full.tables) {
        assert_eq!(t.rows(), 10);
        assert_rows_equal(f, t, 990);
    }
    let sel = Selection {
        topics: None,
        ticks: Some((3000, 4000)),
    };
    assert!(read_columns(&path, &sel, &all())
        .unwrap()
        .tables
        .iter()
        .all(|t| t.rows() == 0));

    let sel = Selection {
        topics: Some(vec!["/nope".into()]),
        ticks: None,
    };
    let e = read_columns(&path, &sel, &all()).unwrap_err().to_string();
    assert!(e.contains("no topic /nope") && e.contains("/plant"), "{e}");
}

#[test]
fn a_selection_of_a_truncated_log_gives_its_prefix() {
    let d = tmpdir("select-cut");
    let path = d.join("run.mcap");
    small_chunk_run(&path, 600);
    let bytes = std::fs::read(&path).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let full = read_columns(&cut, &Selection::default(), &all()).unwrap();
    assert!(full.truncated && !full.partial);
    let n = full.ticks;
    assert!(n > 100 && n < 600, "{n}");
    assert_eq!(read_run(&cut).unwrap().records.len(), n);
    let sel = Selection {
        topics: Some(vec!["/plant".into()]),
        ticks: Some((50, 100_000)),
    };
    let part = read_columns(&cut, &sel, &all()).unwrap();
    assert!(part.truncated && !part.partial);
    assert_eq!(part.ticks, n);
    assert_eq!(part.tables[0].rows(), n - 50);
    assert_rows_equal(table(&full, "/plant"), &part.tables[0], 50);
    assert_eq!(part.warnings, full.warnings);
}

#[test]
fn a_selection_checks_what_it_reads() {
    let d = tmpdir("select-bad");
    let path = d.join("run.mcap");
    crate::tests::crafted(&path, 100, Some((1, 42)), None);
    let sel = |topic: &str| Selection {
        topics: Some(vec![topic.into()]),
        ticks: Some((40, 45)),
    };
    let e = read_columns(&path, &sel("/meas"), &all())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing message on /meas at tick 42") && e.contains("run.mcap"),
        "{e}"
    );
    // The counts of the file (its statistics) disagree across the physics topics too.
    let e = read_columns(&path, &sel("/plant"), &all())
        .unwrap_err()
        .to_string();
    assert!(e.contains("/meas has 99"), "{e}");
}

/// The footer's summary CRC covers the summary section: a byte flipped in it is a damaged file
/// for the whole read and the selective one alike (and `bench info`'s).
#[test]
fn a_damaged_summary_section_is_a_damaged_file() {
    let d = tmpdir("summary-crc");
    let path = d.join("run.mcap");
    small_chunk_run(&path, 200);
    let mut bytes = std::fs::read(&path).unwrap();
    // The footer: opcode, length, summary_start (u64), summary_offset_start, crc, magic.
    let footer = bytes.len() - 8 - 29;
    let start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    // A byte of a channel record's topic in the summary section (its text: no UTF-8 error may
    // show through).
    let at = start + find(&bytes[start..], b"/estimate").unwrap() + 2;
    bytes[at] = 0xff;
    let bad = d.join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let sel = Selection {
        topics: Some(vec!["/plant".into()]),
        ticks: Some((0, 10)),
    };
    for e in [
        read_columns(&bad, &sel, &all()).unwrap_err(),
        read_columns(&bad, &Selection::default(), &all()).unwrap_err(),
        read_run(&bad).unwrap_err(),
    ] {
        let text = e.to_string();
        assert!(matches!(e, LogError::Corrupt { .. }), "{text}");
        assert!(text.contains("bad.mcap: damaged MCAP file"), "{text}");
        assert!(!text.to_lowercase().contains("utf-8"), "{text}");
    }
    // The CRC in the footer itself.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[footer + 25] ^= 0x01;
    std::fs::write(&bad, &bytes).unwrap();
    let e = read_columns(&bad, &sel, &all()).unwrap_err().to_string();
    assert!(e.contains("CRC"), "{e}");
    assert!(read_run(&bad).is_err());
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// `/fault` is a topic: its events as columns, the same in the whole read and in `read_run`.
#[test]
fn the_fault_topic_is_read_as_columns() {
    let text = "duration = 0.5\n[controller]\nkind = \"osmc\"\n\
        [[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.1\nto = 0.15\n";
    let scn = qc_scenario::Scenario::from_toml_str(text, "f.toml").unwrap();
    let records = qc_scenario::run_in_process(&scn).unwrap();
    let d = tmpdir("fault");
    let path = d.join("run.mcap");
    let meta = crate::meta::run_meta(&scn, text, &scn.to_toml_string(), "in-process");
    let rec = Recorder::start(&path, &meta, 64).unwrap();
    for r in &records {
        rec.sender().send_tick(r, [0; 4]).unwrap();
    }
    rec.finish(&serde_json::json!({})).unwrap();
    let run = read_run(&path).unwrap();
    let events = run.faults.clone().unwrap();
    assert_eq!(events, crate::read_fault_events(&path).unwrap());
    assert_eq!(events.len(), 50);
    let cols = read_columns(&path, &Selection::default(), &all()).unwrap();
    assert!(cols.warnings.is_empty(), "{:?}", cols.warnings);
    assert_eq!(cols.counts["/fault"], 50);
    let f = table(&cols, "/fault");
    assert_eq!(f, &tables(&run)[4]);
    let names: Vec<&str> = f.columns.iter().map(|c| c.name).collect();
    assert_eq!(
        names,
        [
            "log_time_ns",
            "tick",
            "fault",
            "channel",
            "kind",
            "before",
            "after"
        ]
    );
    let Values::Str(ch) = &f.columns[3].values else {
        panic!()
    };
    assert!(ch.iter().all(|c| c == "meas.y2"));
    let Values::U64(lt) = &f.columns[0].values else {
        panic!()
    };
    assert_eq!(lt[0], 100 * TICK_NS);
    // Only /fault: the physics chunks that hold it.
    let sel = Selection {
        topics: Some(vec!["/fault".into()]),
        ticks: Some((120, 130)),
    };
    let part = read_columns(&path, &sel, &all()).unwrap();
    assert!(part.partial);
    assert_eq!(part.tables.len(), 1);
    assert_eq!(part.tables[0].rows(), 10);
    assert_rows_equal(f, &part.tables[0], 20);
}
