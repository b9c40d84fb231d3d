//! A bridged stage in the `--vs` ring (qc-bridge, docs/remote.md): the bare Zenoh ring beside
//! it, and where the bridged round trip goes.
//!
//! When the `--vs` scenario's `[stages]` runs a stage through `qc-bridge stage ROLE --connect
//! ENDPOINT --certs DIR`, every round also runs the **bare Zenoh ring**, [`Ring::Zenoh`]: the
//! same program as `qc-bridge ping` against the same host, endpoint and certificates (the
//! host's echo answers from Zenoh's callback: no iceoryx2, no stage), one message of the
//! stage's input size per tick, its round trips read from the file it writes in the run's
//! folder. The bench itself never links Zenoh. The `--vs` ring's local half writes its
//! account of every round trip (qc_runtime::names::ENV_BRIDGE_SEGMENTS), which gives the
//! segments: the local half's own time, Zenoh both ways, and the host's parts on its clock.

use super::LatencyError;
use super::*;
use qc_runtime::names::{BRIDGE_SEGMENT_FIELDS, ENV_BRIDGE_SEGMENTS};
use qc_stages::StageName;
use std::process::Command;

/// A stage that the `--vs` scenario runs through qc-bridge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgedStage {
    pub role: StageName,
    /// The qc-bridge program as the scenario names it.
    pub program: String,
    pub connect: String,
    pub certs: String,
}

/// The `--vs` scenario's bridged stage, if it has one: an entry of `[stages]` whose program is
/// named `qc-bridge` and whose first argument is `stage`.
pub fn bridged_stage(scn: &Scenario) -> Option<BridgedStage> {
    for role in [
        StageName::Sensor,
        StageName::Estimator,
        StageName::Controller,
    ] {
        let Some(cmd) = scn.stages.get(role) else {
            continue;
        };
        let argv = cmd.argv();
        let is_bridge = argv.first().is_some_and(|p| {
            Path::new(p).file_name().and_then(|f| f.to_str()) == Some("qc-bridge")
        }) && argv.get(1).map(String::as_str) == Some("stage");
        if !is_bridge {
            continue;
        }
        let opt = |name: &str| {
            argv.iter()
                .position(|a| a == name)
                .and_then(|i| argv.get(i + 1))
                .cloned()
        };
        if let (Some(connect), Some(certs)) = (opt("--connect"), opt("--certs")) {
            return Some(BridgedStage {
                role,
                program: argv[0].clone(),
                connect,
                certs,
            });
        }
    }
    None
}

/// The ring order index of a stage (0 the bench, then plant, sensor, estimator, controller).
fn ring_index(role: StageName) -> usize {
    match role {
        StageName::Plant => 1,
        StageName::Sensor => 2,
        StageName::Estimator => 3,
        StageName::Controller => 4,
    }
}

/// One bridged tick's segments (ns): see [`SEGMENTS`].
pub type SegmentRow = [u64; SEGMENTS.len()];

/// The segments of a bridged tick, in the order of the round trip: (JSON key, label).
pub const SEGMENTS: [(&str, &str); 8] = [
    ("local", "local half (input -> sent, received -> published)"),
    ("zenoh", "Zenoh both ways (TLS, TCP, Zenoh's threads)"),
    ("host_rx", "host: sample received -> into its ring"),
    ("host_to_stage", "host iceoryx2 hop -> stage"),
    ("stage", "stage's step"),
    ("stage_to_host", "stage -> host iceoryx2 hop"),
    ("hold", "emulated link delay (test option)"),
    ("host_tx", "host: output -> handed to Zenoh"),
];

/// The bare Zenoh ring's round trips and the bridged ticks' segments, pooled over the rounds.
#[derive(Debug, Clone, Default)]
pub struct RemoteResult {
    pub stage: Option<BridgedStage>,
    /// `qc-bridge ping`'s round trips (ns).
    pub zenoh_rtt_ns: Vec<u64>,
    /// The `--vs` ring's bridged round trips (input sent -> output received, ns), as its local
    /// half measured them.
    pub bridged_rtt_ns: Vec<u64>,
    pub segments: Vec<SegmentRow>,
}

impl RemoteResult {
    pub fn zenoh(&self) -> Percentiles {
        Percentiles::from_ns(self.zenoh_rtt_ns.iter().copied())
    }
    pub fn bridged(&self) -> Percentiles {
        Percentiles::from_ns(self.bridged_rtt_ns.iter().copied())
    }
    pub fn segment(&self, i: usize) -> Percentiles {
        Percentiles::from_ns(self.segments.iter().map(|r| r[i]))
    }
}

/// Runs the bare Zenoh ring for one round: `qc-bridge ping` with the bridged stage's endpoint
/// and certificates, `ticks` round trips at the ring's pace, pinned where the bridged stage's
/// local half would be; returns the round trips (ns).
pub fn run_zenoh_ring(
    opts: &LatencyOptions,
    b: &BridgedStage,
    round: u32,
    ticks: u64,
    dir: &Path,
) -> Result<Vec<u64>, LatencyError> {
    let out = dir.join(format!("round{}-zenoh.rtt", round + 1));
    let mut cmd = Command::new(&b.program);
    cmd.args(["ping", "--connect", &b.connect, "--certs", &b.certs])
        .args(["--role", b.role.name(), "--count", &ticks.to_string()])
        .args([
            "--period-us",
            match opts.pace {
                Pace::Realtime => "1000",
                Pace::Max => "0",
            },
        ])
        .arg("--out")
        .arg(&out);
    let mp = MpOptions {
        cpus: opts.cpus.clone(),
        ..MpOptions::default()
    };
    if let Some(c) = mp.cpu_of(ring_index(b.role)) {
        cmd.args(["--cpu", &c.to_string()]);
    }
    let res = cmd
        .stdout(std::process::Stdio::null())
        .output()
        .map_err(|source| LatencyError::PingStart {
            program: b.program.clone(),
            source,
        })?;
    if !res.status.success() {
        let err = String::from_utf8_lossy(&res.stderr);
        return Err(LatencyError::Ping {
            program: b.program.clone(),
            status: res.status,
            message: err.trim().lines().last().unwrap_or("no message").into(),
        });
    }
    let bytes = std::fs::read(&out).map_err(|source| LatencyError::Read {
        path: out.clone(),
        source,
    })?;
    if bytes.len() % 8 != 0 || bytes.len() as u64 / 8 != ticks {
        return Err(LatencyError::RoundTrips {
            path: out,
            bytes: bytes.len(),
            ticks,
        });
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect())
}

/// The environment of the `--vs` ring's stages: where its local half writes its account.
pub fn segments_env(dir: &Path, round: u32) -> (PathBuf, (String, String)) {
    let path = dir.join(format!("round{}-vs.segments", round + 1));
    let kv = (
        ENV_BRIDGE_SEGMENTS.to_string(),
        path.to_string_lossy().into_owned(),
    );
    (path, kv)
}

/// One round's account of the bridged ticks, joined with the ring's timing of the same ticks:
/// (round trips, segments). The local half's own time is the stage's time (input complete ->
/// output published, the bench's clock) less the round trip.
pub fn read_segments(
    path: &Path,
    role: StageName,
    timing: &[TickTiming],
) -> Result<(Vec<u64>, Vec<SegmentRow>), LatencyError> {
    let bytes = std::fs::read(path).map_err(|source| LatencyError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let row_bytes = 4 * BRIDGE_SEGMENT_FIELDS;
    if bytes.len() % row_bytes != 0 {
        return Err(LatencyError::Segments {
            path: path.to_path_buf(),
            bytes: bytes.len(),
            row_bytes,
        });
    }
    let stage_ns = |t: &TickTiming| match role {
        StageName::Sensor => t.sensor_pub_ns.checked_sub(t.sensor_in_ns),
        StageName::Estimator => t.estimator_pub_ns.checked_sub(t.estimator_in_ns),
        _ => t.controller_pub_ns.checked_sub(t.controller_in_ns),
    };
    let by_tick: std::collections::HashMap<u64, u64> = timing
        .iter()
        .filter_map(|t| stage_ns(t).map(|s| (t.tick, s)))
        .collect();
    let (mut rtts, mut rows) = (Vec::new(), Vec::new());
    for c in bytes.chunks_exact(row_bytes) {
        let f: Vec<u64> = c
            .chunks_exact(4)
            .map(|x| u32::from_le_bytes(x.try_into().unwrap_or([0; 4])) as u64)
            .collect();
        let (tick, rtt, host) = (f[0], f[1], &f[2..8]);
        rtts.push(rtt);
        let Some(&stage) = by_tick.get(&tick) else {
            continue;
        };
        let host_total: u64 = host.iter().sum();
        rows.push([
            stage.saturating_sub(rtt),
            rtt.saturating_sub(host_total),
            host[0],
            host[1],
            host[2],
            host[3],
            host[4],
            host[5],
        ]);
    }
    Ok((rtts, rows))
}

/// The stage time of `role` in a ring's statistics.
fn stage_of(st: &TimingStats, role: StageName) -> Percentiles {
    match role {
        StageName::Sensor => st.stage.sensor,
        StageName::Estimator => st.stage.estimator,
        StageName::Plant => st.stage.plant,
        StageName::Controller => st.stage.controller,
    }
}

/// The round-trip rows: the bare Zenoh ring, the bridged stage's round trip (its local half's
/// clock) and its time in the ring, the same stage local and empty, and the ratios to bare
/// Zenoh. (label, percentiles or ratios as cells).
pub(super) fn round_trip_rows(run: &LatencyRun) -> Vec<(String, Vec<String>)> {
    let Some(rem) = &run.remote else {
        return Vec::new();
    };
    let Some(b) = &rem.stage else {
        return Vec::new();
    };
    let role = b.role.name();
    let cells = |p: &Percentiles| COLS.iter().map(|(_, f)| fmt_us(p, *f)).collect::<Vec<_>>();
    let ratios = |a: &Percentiles, z: &Percentiles| {
        COLS.iter()
            .map(|(_, f)| {
                fmt_ratio(
                    (a.count > 0 && z.count > 0)
                        .then(|| ratio(f(a), f(z)))
                        .flatten(),
                )
            })
            .collect::<Vec<_>>()
    };
    let z = rem.zenoh();
    let bridged = rem.bridged();
    let mut rows = vec![
        ("bare Zenoh ring (qc-bridge ping)".to_string(), cells(&z)),
        (
            format!("vs: {role} over Zenoh, round trip"),
            cells(&bridged),
        ),
    ];
    let stage_rows: Vec<(String, Percentiles)> = [
        (Ring::Vs, format!("vs: {role} over Zenoh, in -> pub")),
        (
            Ring::Bench { recorder: true },
            format!("bench: {role} local, in -> pub"),
        ),
        (
            Ring::Bench { recorder: false },
            format!("bench: {role} local, in -> pub"),
        ),
        (Ring::Baseline, format!("baseline: empty {role}, in -> pub")),
    ]
    .into_iter()
    .filter_map(|(r, l)| run.get(r).map(|x| (l, stage_of(&x.stats(), b.role))))
    .collect();
    for (l, p) in &stage_rows {
        rows.push((l.clone(), cells(p)));
    }
    rows.push((
        "ratio round trip / bare Zenoh".to_string(),
        ratios(&bridged, &z),
    ));
    if let Some((_, p)) = stage_rows.first() {
        rows.push(("ratio vs in -> pub / bare Zenoh".to_string(), ratios(p, &z)));
    }
    rows
}

/// The segment rows of the bridged round trip: (label, cells); the emulated hold only when it
/// was on.
pub(super) fn segment_rows(run: &LatencyRun) -> Vec<(&'static str, Vec<String>)> {
    let Some(rem) = &run.remote else {
        return Vec::new();
    };
    if rem.segments.is_empty() {
        return Vec::new();
    }
    let held = rem.segments.iter().any(|r| r[6] > 0);
    SEGMENTS
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 6 || held)
        .map(|(i, (_, label))| {
            let p = rem.segment(i);
            (*label, COLS.iter().map(|(_, f)| fmt_us(&p, *f)).collect())
        })
        .collect()
}

/// The targets of issue 29: the bridged round trip within 1.3x of bare Zenoh at p50 and 2x at
/// p99.9.
pub(super) fn remote_checks(run: &LatencyRun) -> Vec<(String, bool)> {
    let Some(rem) = &run.remote else {
        return Vec::new();
    };
    let (z, b) = (rem.zenoh(), rem.bridged());
    if z.count == 0 || b.count == 0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    if let Some(r) = ratio(b.p50, z.p50) {
        out.push((
            format!(
                "bridged round trip p50 within 1.3x of bare Zenoh's: {:.1} / {:.1} us = {r:.2}x",
                b.p50, z.p50
            ),
            r <= 1.3,
        ));
    }
    if let Some(r) = ratio(b.p999, z.p999) {
        out.push((
            format!(
                "bridged round trip p99.9 within 2x of bare Zenoh's: {:.1} / {:.1} us = {r:.2}x",
                b.p999, z.p999
            ),
            r <= 2.0,
        ));
    }
    out
}

/// `"remote"` in the JSON.
pub(super) fn remote_json(run: &LatencyRun) -> Option<Value> {
    let rem = run.remote.as_ref()?;
    let b = rem.stage.as_ref()?;
    let (z, bridged) = (rem.zenoh(), rem.bridged());
    let segments: Map<String, Value> = SEGMENTS
        .iter()
        .enumerate()
        .map(|(i, (k, _))| {
            (
                k.to_string(),
                serde_json::to_value(rem.segment(i)).unwrap_or(Value::Null),
            )
        })
        .collect();
    Some(json!({
        "stage": b.role.name(),
        "endpoint": b.connect,
        "zenoh_round_trip": serde_json::to_value(z).unwrap_or(Value::Null),
        "bridged_round_trip": serde_json::to_value(bridged).unwrap_or(Value::Null),
        "ratio_bridged_zenoh": ratio_json_pct(&bridged, &z),
        "segments": segments,
    }))
}
