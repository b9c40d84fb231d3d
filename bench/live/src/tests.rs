use super::client::spawn_viewer;
use super::*;
use qc_log::{synthetic_record, TickTiming};

fn meta() -> RunMeta {
    RunMeta {
        bench_version: "test".into(),
        scenario_name: "live-test".into(),
        scenario_given: String::new(),
        scenario_resolved: "seed = 3\n".into(),
        seed: 3,
        mode: "test".into(),
        fixed_ticks: None,
    }
}

fn timing(k: u64) -> TickTiming {
    TickTiming {
        tick: k,
        ..TickTiming::default()
    }
}

#[test]
fn a_viewer_gets_the_hello_and_every_message_of_the_log() {
    let srv = LiveServer::start("127.0.0.1:0", &meta(), &[]).unwrap();
    let viewer = spawn_viewer(srv.local_addr(), &[], 3).unwrap();
    assert!(srv.wait_for_viewer(|| false));
    let tx = srv.sender();
    for k in 0..500 {
        assert!(tx.send_tick_wait(&synthetic_record(k)));
        assert!(tx.send_timing_wait(&timing(k)));
    }
    let st = srv.finish(&serde_json::json!({"ticks": 500}));
    let got = viewer.join().unwrap().unwrap();
    assert_eq!(got.server_info["op"], "serverInfo");
    assert_eq!(got.server_info["metadata"]["seed"], "3");
    let topics: Vec<&str> = got
        .channels
        .iter()
        .map(|c| c["topic"].as_str().unwrap())
        .collect();
    assert_eq!(topics, qc_log::TOPICS);
    for c in &got.channels {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        assert!(c["schema"].as_str().unwrap().contains("\"properties\""));
    }
    for t in &topics[..5] {
        assert_eq!(got.counts.get(*t), Some(&500), "{t}");
    }
    assert_eq!(got.counts.get("/summary"), Some(&1));
    // The same bytes as the log's messages, at the log times.
    let mut buf = Vec::new();
    let r = synthetic_record(2);
    PlantCodec::encode(2, &r.plant, &mut buf);
    assert_eq!(got.first["/plant"][2], (2 * TICK_NS, buf.clone()));
    assert_eq!(st.viewers.len(), 1);
    assert_eq!(st.viewers[0].sent, 500 * 5 + 1);
    assert_eq!(st.viewers[0].dropped, 0);
    assert_eq!(st.handover_dropped, 0);
    assert_eq!(st.ticks, 500);
}

#[test]
fn a_viewer_that_never_reads_loses_messages_counted_and_blocks_nothing() {
    use std::io::{Read, Write};
    let srv = LiveServer::start("127.0.0.1:0", &meta(), &[]).unwrap();
    // A hand-made client: handshake, subscribe to /plant, then never read again.
    let mut s = std::net::TcpStream::connect(srv.local_addr()).unwrap();
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    assert!(String::from_utf8_lossy(&head).starts_with("HTTP/1.1 101"));
    let sub = br#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1}]}"#;
    let mut f = vec![0x81u8, 0x80 | sub.len() as u8, 0, 0, 0, 0];
    f.extend_from_slice(sub);
    s.write_all(&f).unwrap();
    assert!(srv.wait_for_viewer(|| false));
    let tx = srv.sender();
    let n = 60_000u64;
    for k in 0..n {
        assert!(tx.send_tick_wait(&synthetic_record(k)));
    }
    let st = srv.finish(&serde_json::json!({}));
    let v = &st.viewers[0];
    assert!(v.dropped > 0, "{v:?}");
    assert!(v.sent < n, "{v:?}");
    // /summary is not subscribed: every /plant message was either sent or dropped.
    assert_eq!(v.sent + v.dropped, n, "{v:?}");
    assert!(v.end.contains("not taken in time"), "{v:?}");
    drop(s);
}

/// Reads one server frame (unmasked; payload length in the 7-bit, 16-bit or 64-bit form):
/// (opcode, payload).
fn read_frame(s: &mut std::net::TcpStream) -> std::io::Result<(u8, Vec<u8>)> {
    use std::io::Read;
    let mut h = [0u8; 2];
    s.read_exact(&mut h)?;
    let len = match h[1] & 0x7f {
        126 => {
            let mut b = [0u8; 2];
            s.read_exact(&mut b)?;
            u16::from_be_bytes(b) as usize
        }
        127 => {
            let mut b = [0u8; 8];
            s.read_exact(&mut b)?;
            u64::from_be_bytes(b) as usize
        }
        n => n as usize,
    };
    let mut payload = vec![0u8; len];
    s.read_exact(&mut payload)?;
    Ok((h[0] & 0x0f, payload))
}

/// Issue #25: a status reply to a bad op was written but flushed only with the next data
/// frame, so a viewer subscribed to nothing never got it. It arrives at once now; and (issue
/// 35) a binary frame, which got no reply at all, gets one too.
#[test]
fn an_error_reply_is_sent_at_once() {
    for (opcode, bad) in [
        (0x81u8, &b"{not json"[..]),
        (0x82u8, &b"\x01\x02binary"[..]),
    ] {
        let reply = reply_to_frame(opcode, bad);
        assert!(reply.contains("bad client message"), "{reply}");
    }
}

/// Sends one masked frame of `opcode` to a new viewer connection and returns the status reply.
fn reply_to_frame(opcode: u8, bad: &[u8]) -> String {
    use std::io::{Read, Write};
    let srv = LiveServer::start("127.0.0.1:0", &meta(), &[]).unwrap();
    let mut s = std::net::TcpStream::connect(srv.local_addr()).unwrap();
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    assert!(String::from_utf8_lossy(&head).starts_with("HTTP/1.1 101"));
    // A masked frame (mask 0: the payload as is).
    let mut f = vec![opcode, 0x80 | bad.len() as u8, 0, 0, 0, 0];
    f.extend_from_slice(bad);
    s.write_all(&f).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let reply = loop {
        let (op, payload) = read_frame(&mut s).expect("the status reply within 5 s");
        let text = String::from_utf8_lossy(&payload).into_owned();
        if op == 1 && text.contains("\"status\"") {
            break text;
        }
    };
    let _ = srv.finish(&serde_json::json!({}));
    reply
}

#[test]
fn a_client_without_the_subprotocol_is_refused() {
    use std::io::{Read, Write};
    let srv = LiveServer::start("127.0.0.1:0", &meta(), &[]).unwrap();
    let mut s = std::net::TcpStream::connect(srv.local_addr()).unwrap();
    s.write_all(
        b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
          Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
    )
    .unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    assert!(out.starts_with("HTTP/1.1 400"), "{out}");
    assert!(out.contains(SUBPROTOCOL), "{out}");
    let st = srv.finish(&serde_json::json!({}));
    assert!(st.viewers[0].end.contains("handshake"), "{:?}", st.viewers);
}

#[test]
fn protocol_ops_parse_and_bad_ones_are_named() {
    use super::protocol::{parse_client, ClientOp};
    assert_eq!(
        parse_client(r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":3}]}"#).unwrap(),
        ClientOp::Subscribe(vec![(1, 3)])
    );
    assert_eq!(
        parse_client(r#"{"op":"unsubscribe","subscriptionIds":[1,2]}"#).unwrap(),
        ClientOp::Unsubscribe(vec![1, 2])
    );
    let err = |text: &str| parse_client(text).unwrap_err().to_string();
    assert!(err("{").starts_with("not JSON: "), "{}", err("{"));
    assert_eq!(
        err(r#"{"op":"subscribe"}"#),
        "subscribe: no \"subscriptions\" array"
    );
    assert_eq!(
        err(r#"{"op":"unsubscribe","subscriptionIds":[-1]}"#),
        "unsubscribe: subscriptionIds[] must be a 32-bit unsigned integer"
    );
}

/// The shipped Foxglove layout plots fields that exist: every path `/topic.field` names a
/// property of that topic's schema (or of the layout's own latency script's output).
#[test]
fn the_shipped_layout_plots_fields_of_the_served_schemas() {
    let text = include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../foxglove/qcbench.json"
    ));
    let layout: serde_json::Value = serde_json::from_str(text).unwrap();
    let schemas = super::protocol::schemas();
    let script = layout["userNodes"]["qcbench-latency"]["sourceCode"]
        .as_str()
        .unwrap();
    let mut n = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        assert!(text.contains(&format!("\"{id}\"")));
        for p in panel["paths"].as_array().unwrap() {
            let path = p["value"].as_str().unwrap();
            let (topic, field) = path.rsplit_once('.').unwrap();
            if let Some(i) = qc_log::TOPICS.iter().position(|t| *t == topic) {
                let schema: serde_json::Value = serde_json::from_str(&schemas[i].1).unwrap();
                assert!(
                    schema["properties"].get(field).is_some(),
                    "{id}: {path}: no field {field} in {}",
                    schemas[i].0
                );
            } else {
                assert_eq!(topic, "/studio_script/qcbench_latency", "{id}: {path}");
                assert!(script.contains(&format!("{field}:")), "{path}");
            }
            n += 1;
        }
    }
    assert!(n >= 10, "{n} plotted paths");
    for f in ["cmd_recv_ns", "plant_pub_ns", "release_ns", "deadline_ns"] {
        let s: serde_json::Value = serde_json::from_str(&schemas[4].1).unwrap();
        assert!(s["properties"].get(f).is_some(), "/timing lacks {f}");
    }
}

/// Issue 35: the live view's hand-over drops made its `/fault` channel diverge from the log's
/// (the mirrored injector missed the dropped ticks). From the first gap it sends none: what a
/// viewer gets is the log's events up to the gap.
#[test]
fn the_mirrored_faults_stop_at_the_first_dropped_tick() {
    use qc_stages::fault::{Channel, FaultKind, FaultPlan, SignalFault};
    let plan = FaultPlan {
        seed: 1,
        faults: vec![SignalFault {
            channel: Channel::MeasY2,
            from: 2,
            to: 30,
            kind: FaultKind::Delay(3),
        }],
    };
    let recs: Vec<TickRecord> = (0..30)
        .map(|k| {
            let mut r = qc_log::synthetic_record(k);
            r.meas.acc_s = k as f64;
            r
        })
        .collect();
    let mut whole = FaultLog::new(&plan);
    let want: Vec<Vec<_>> = recs.iter().map(|r| whole.events_of(r).to_vec()).collect();
    let mut m = super::MirroredFaults::new(FaultLog::new(&plan));
    for (k, r) in recs.iter().enumerate() {
        if (10..13).contains(&k) {
            continue; // dropped by the hand-over
        }
        let got = m.events_of(r).to_vec();
        if k < 10 {
            assert_eq!(got, want[k], "tick {k}");
        } else {
            assert!(got.is_empty(), "tick {k}: {got:?}");
        }
    }
    assert_eq!(m.gap_at(), Some(10));
    // A replay's next pass starts again, whole.
    m.restart();
    let mut again = FaultLog::new(&plan);
    for r in &recs[..5] {
        assert_eq!(m.events_of(r).to_vec(), again.events_of(r).to_vec());
    }
}
