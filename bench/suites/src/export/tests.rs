use std::collections::BTreeSet;

use super::*;
use qc_log::{
    synthetic_record, synthetic_timing, CommandCodec, EstimateCodec, MeasCodec, PlantCodec,
    TimingCodec,
};

fn run_of(n: u64) -> LoggedRun {
    LoggedRun {
        records: (0..n).map(synthetic_record).collect(),
        timing: (0..n).map(synthetic_timing).collect(),
        summary: Some(serde_json::json!({"metrics": {"accel_rms": 0.25}})),
        ..Default::default()
    }
}

/// Values that a CSV writer easily gets wrong: -0.0, subnormals, the extremes, NaN, +-inf.
fn awkward(run: &mut LoggedRun) {
    let vals = [
        -0.0,
        5e-324,
        -2.2250738585072014e-308,
        f64::MAX,
        f64::MIN_POSITIVE,
        0.1 + 0.2,
        1e-7,
        1e21,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for (r, v) in run.records.iter_mut().zip(vals) {
        r.plant.x2 = v;
        r.est.window_std = v;
    }
}

fn schema_fields(schema: &str) -> BTreeSet<String> {
    let v: serde_json::Value = serde_json::from_str(schema).unwrap();
    v["properties"]
        .as_object()
        .unwrap()
        .keys()
        .filter(|k| *k != "nonfinite")
        .cloned()
        .collect()
}

#[test]
fn every_table_has_exactly_its_schema_s_fields_after_log_time() {
    let tables = tables(&run_of(3));
    let schemas = [
        PlantCodec::schema(),
        MeasCodec::schema(),
        EstimateCodec::schema(),
        CommandCodec::schema(),
        TimingCodec::schema(),
    ];
    assert_eq!(tables.len(), 5);
    for (t, s) in tables.iter().zip(&schemas) {
        assert_eq!(t.columns[0].name, "log_time_ns");
        assert_eq!(t.columns[1].name, "tick");
        let names: BTreeSet<String> = t.columns[1..].iter().map(|c| c.name.into()).collect();
        assert_eq!(names, schema_fields(s), "{}", t.topic);
        assert!(t.columns.iter().all(|c| c.values.len() == 3));
        for c in &t.columns[1..] {
            assert!(
                !c.description.is_empty(),
                "{}.{} has no description",
                t.topic,
                c.name
            );
        }
    }
    let Values::U64(lt) = &tables[0].columns[0].values else {
        panic!("log_time_ns is not u64")
    };
    assert_eq!(lt, &[0, 1_000_000, 2_000_000]);
}

#[test]
fn units_come_from_the_schema_descriptions() {
    let t = tables(&run_of(1));
    let unit = |topic: usize, name: &str| {
        t[topic]
            .columns
            .iter()
            .find(|c| c.name == name)
            .unwrap()
            .unit
            .clone()
    };
    assert_eq!(unit(0, "x2"), "m");
    assert_eq!(unit(0, "acc_s"), "m/s^2");
    assert_eq!(unit(0, "fa_applied"), "N");
    assert_eq!(unit(0, "w"), "m/s");
    assert_eq!(unit(2, "p55"), "");
    assert_eq!(unit(2, "active"), "");
    assert_eq!(unit(3, "u"), "m/s^2");
    assert_eq!(unit(3, "ex_abs"), "");
    assert_eq!(unit(4, "release_ns"), "ns");
    assert_eq!(unit(0, "tick"), "");
    assert_eq!(unit_of("x", "no unit here (none)."), "");
    assert_eq!(unit_of("x", "a, b c."), "");
    assert_eq!(
        unit_of("x", "Speed, m/s. Left out when not finite, or so."),
        "m/s"
    );
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn csv_floats_parse_back_to_the_same_bits_and_nonfinite_are_spelt_out() {
    let mut run = run_of(20);
    awkward(&mut run);
    let dir = tempfile::tempdir().unwrap();
    let done = export(&run, dir.path(), Format::Csv).unwrap();
    assert_eq!(done.files.len(), 5);
    let (header, rows) = csv_rows(&dir.path().join("plant.csv"));
    assert_eq!(
        header,
        [
            "log_time_ns",
            "tick",
            "x1",
            "x2",
            "x3",
            "x4",
            "zr",
            "w",
            "acc_u",
            "acc_s",
            "fa_applied"
        ]
    );
    assert_eq!(rows.len(), 20);
    let x2 = header.iter().position(|h| h == "x2").unwrap();
    for (r, rec) in rows.iter().zip(&run.records) {
        let text = &r[x2];
        let v = rec.plant.x2;
        if v.is_nan() {
            assert_eq!(text, "NaN");
        } else if v.is_infinite() {
            assert_eq!(text, if v > 0.0 { "inf" } else { "-inf" });
        } else {
            assert_eq!(
                text.parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{text}"
            );
        }
        for (h, t) in header.iter().zip(r) {
            if h != "x2" && h != "log_time_ns" && h != "tick" {
                assert!(t.parse::<f64>().unwrap().is_finite(), "{h}: {t}");
            }
        }
    }
    let cols = std::fs::read_to_string(dir.path().join("columns.csv")).unwrap();
    assert!(
        cols.starts_with("file,column,type,unit,description\n"),
        "{cols}"
    );
    assert!(cols.contains("\nplant.csv,x2,float64,m,"), "{cols}");
    assert!(cols.contains("\nestimate.csv,active,uint32,,"), "{cols}");
    assert!(dir.path().join("summary.json").exists());
}

#[cfg(feature = "parquet")]
#[test]
fn a_run_without_timing_has_no_timing_file() {
    let mut run = run_of(4);
    run.timing.clear();
    run.summary = None;
    let dir = tempfile::tempdir().unwrap();
    let done = export(&run, dir.path(), Format::Parquet).unwrap();
    let names: Vec<String> = done
        .files
        .iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "plant.parquet",
            "meas.parquet",
            "estimate.parquet",
            "command.parquet"
        ]
    );
    // columns.csv and export.json (the log it is of), no summary.json.
    assert_eq!(done.sidecars.len(), 2);
}

#[cfg(feature = "parquet")]
#[test]
fn parquet_files_hold_every_value_bit_for_bit() {
    use ::parquet::file::reader::{FileReader, SerializedFileReader};
    use ::parquet::record::Field;
    let mut run = run_of(super::parquet::ROW_GROUP as u64 + 5);
    awkward(&mut run);
    let dir = tempfile::tempdir().unwrap();
    export(&run, dir.path(), Format::Parquet).unwrap();
    let f = std::fs::File::open(dir.path().join("plant.parquet")).unwrap();
    let reader = SerializedFileReader::new(f).unwrap();
    let md = reader.metadata();
    assert_eq!(md.num_row_groups(), 2);
    assert_eq!(md.file_metadata().num_rows() as usize, run.records.len());
    let kv = md.file_metadata().key_value_metadata().unwrap();
    let units = kv.iter().find(|k| k.key == "qcbench.units").unwrap();
    assert!(units.value.as_deref().unwrap().contains("\"x2\":\"m\""));
    for (row, rec) in reader.get_row_iter(None).unwrap().zip(&run.records) {
        let row = row.unwrap();
        let mut seen = 0;
        for (name, field) in row.get_column_iter() {
            match (name.as_str(), field) {
                ("tick", Field::ULong(k)) => assert_eq!(*k, rec.k),
                ("x2", Field::Double(v)) => assert_eq!(v.to_bits(), rec.plant.x2.to_bits()),
                ("acc_s", Field::Double(v)) => assert_eq!(v.to_bits(), rec.plant.acc_s.to_bits()),
                _ => continue,
            }
            seen += 1;
        }
        assert_eq!(seen, 3);
    }
}

/// A faulted run's `/fault` events are a table like any other: `fault.csv` (text as it is,
/// quoted only when it must be) and `fault.parquet` (STRING columns), listed in columns.csv.
#[test]
fn a_faulted_run_exports_its_fault_events() {
    let mut run = run_of(5);
    run.faults = Some(vec![
        qc_log::LoggedFault {
            tick: 2,
            fault: 0,
            channel: "meas.y2".into(),
            kind: "stuck".into(),
            before: 0.25,
            after: -1.5,
        },
        qc_log::LoggedFault {
            tick: 3,
            fault: 1,
            channel: "cmd.fa".into(),
            kind: "odd, \"quoted\"".into(),
            before: f64::NAN,
            after: 0.1 + 0.2,
        },
    ]);
    let dir = tempfile::tempdir().unwrap();
    let done = export(&run, dir.path(), Format::Csv).unwrap();
    assert_eq!(done.files.len(), 6);
    assert_eq!(done.files[5].1, 2);
    let text = std::fs::read_to_string(dir.path().join("fault.csv")).unwrap();
    assert_eq!(
        text,
        "log_time_ns,tick,fault,channel,kind,before,after\n\
         2000000,2,0,meas.y2,stuck,0.25,-1.5\n\
         3000000,3,1,cmd.fa,\"odd, \"\"quoted\"\"\",NaN,0.30000000000000004\n"
    );
    let cols = std::fs::read_to_string(dir.path().join("columns.csv")).unwrap();
    assert!(cols.contains("\nfault.csv,channel,string,,"), "{cols}");
    assert!(cols.contains("\nfault.csv,fault,uint64,,"), "{cols}");
    #[cfg(feature = "parquet")]
    {
        use ::parquet::file::reader::{FileReader, SerializedFileReader};
        use ::parquet::record::RowAccessor;
        let done = export(&run, dir.path(), Format::Parquet).unwrap();
        assert_eq!(done.files.len(), 6);
        let f = std::fs::File::open(dir.path().join("fault.parquet")).unwrap();
        let r = SerializedFileReader::new(f).unwrap();
        let schema = r.metadata().file_metadata().schema_descr().clone();
        let kind = schema.column(4);
        assert_eq!(kind.name(), "kind");
        assert_eq!(kind.physical_type(), ::parquet::basic::Type::BYTE_ARRAY);
        let rows: Vec<String> = r
            .get_row_iter(None)
            .unwrap()
            .map(|row| row.unwrap().get_string(4).unwrap().clone())
            .collect();
        assert_eq!(rows, ["stuck", "odd, \"quoted\""]);
    }
    // A run without signal faults writes no fault file.
    let plain = dir.path().join("plain");
    export(&run_of(5), &plain, Format::Csv).unwrap();
    assert!(!plain.join("fault.csv").exists());
}

/// Issue 35: an export never writes through a link planted in its folder, refuses a folder
/// that holds another run's export (it mixed the two with exit 0) and a `--out` that is a file.
#[test]
fn an_export_writes_no_link_and_mixes_no_runs() {
    let run = run_of(10);
    let base = tempfile::tempdir().unwrap();
    let dir = base.path().join("out");
    std::fs::create_dir(&dir).unwrap();
    let target = base.path().join("victim.txt");
    std::fs::write(&target, "precious").unwrap();
    std::os::unix::fs::symlink(&target, dir.join("plant.csv")).unwrap();
    let a = Path::new("/runs/a/run.mcap");
    // The planted link is no export (no export.json): refused, the target untouched.
    let e = export_log(&run, Some(a), &dir, Format::Csv).unwrap_err();
    assert!(
        matches!(e, ExportError::Refused(ref m) if m.contains("plant.csv")),
        "{e}"
    );
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious");
    // Into a new folder: written, then the same log again into it: replaced.
    let fresh = base.path().join("fresh");
    export_log(&run, Some(a), &fresh, Format::Csv).unwrap();
    // A link planted in it meanwhile is replaced, not written through.
    std::fs::remove_file(fresh.join("meas.csv")).unwrap();
    std::os::unix::fs::symlink(&target, fresh.join("meas.csv")).unwrap();
    export_log(&run, Some(a), &fresh, Format::Csv).unwrap();
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious");
    assert!(!std::fs::symlink_metadata(fresh.join("meas.csv"))
        .unwrap()
        .file_type()
        .is_symlink());
    // Another run's export into it: refused, naming the other run.
    let e = export_log(
        &run,
        Some(Path::new("/runs/b/run.mcap")),
        &fresh,
        Format::Csv,
    )
    .unwrap_err();
    assert!(
        matches!(e, ExportError::Refused(ref m) if m.contains("/runs/a/run.mcap")),
        "{e}"
    );
    // --out naming a file, or a link to a folder: refused.
    let file = base.path().join("file");
    std::fs::write(&file, "x").unwrap();
    assert!(matches!(
        export(&run, &file, Format::Csv),
        Err(ExportError::Refused(_))
    ));
    std::os::unix::fs::symlink(&fresh, base.path().join("link")).unwrap();
    assert!(matches!(
        export(&run, &base.path().join("link"), Format::Csv),
        Err(ExportError::Refused(_))
    ));
    // No staging folder is left beside the exports.
    let left: Vec<_> = std::fs::read_dir(base.path())
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".qcbench-export-")
        })
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
