//! Tests of the sample codec: bit-exact round trips, the schema, and the canonical path
//! against serde.

use super::*;
use crate::tests::special_record;
use crate::{synthetic_record, synthetic_timing};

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

/// Every f64 of a sample, finite or not, comes back with its exact bits.
#[test]
fn mcap_log_codec_round_trips_every_f64_bit_for_bit() {
    let values = [
        0.1 + 0.2,
        -0.0,
        0.0,
        f64::from_bits(1),                      // smallest subnormal
        -f64::from_bits(0x000f_ffff_ffff_ffff), // largest subnormal, negative
        f64::MIN_POSITIVE,
        f64::MAX,
        -f64::MAX,
        f64::EPSILON,
        1.0 / 3.0,
        123456789012345680000.0,
        5e-324,
        f64::NAN,
        -f64::NAN,
        f64::from_bits(0x7ff8_dead_beef_0001), // NaN with a payload
        f64::from_bits(0xfff0_0000_0000_0001), // signalling negative NaN
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut buf = Vec::new();
    for (i, &v) in values.iter().enumerate() {
        let w = values[(i + 1) % values.len()];
        let plant = PlantSample {
            x1: v,
            x2: w,
            x3: -v,
            x4: v * 0.5,
            zr: w,
            w: v,
            acc_u: -w,
            acc_s: v,
            fa_applied: w,
        };
        buf.clear();
        PlantCodec::encode(i as u64, &plant, &mut buf);
        let text = String::from_utf8_lossy(&buf).into_owned();
        let (t, back) = PlantCodec::decode(&buf).unwrap();
        assert_eq!(t, i as u64);
        let pairs = [
            (back.x1, plant.x1),
            (back.x2, plant.x2),
            (back.x3, plant.x3),
            (back.x4, plant.x4),
            (back.zr, plant.zr),
            (back.w, plant.w),
            (back.acc_u, plant.acc_u),
            (back.acc_s, plant.acc_s),
            (back.fa_applied, plant.fa_applied),
        ];
        for (j, (a, b)) in pairs.iter().enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "field {j} of {text}");
        }
        // a non-finite value is not a JSON number: it is in `nonfinite`, as its bits
        let json: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        if !v.is_finite() {
            assert!(json.get("x1").is_none(), "{text}");
            assert_eq!(
                json["nonfinite"]["x1"],
                format!("{:016x}", v.to_bits()),
                "{text}"
            );
        } else if w.is_finite() {
            assert!(json.get("nonfinite").is_none(), "{text}");
        }
    }
    // a whole record of awkward values, through all four codecs
    for k in 0..20 {
        let r = special_record(k);
        buf.clear();
        EstimateCodec::encode(k, &r.est, &mut buf);
        let (_, e) = EstimateCodec::decode(&buf).unwrap();
        buf.clear();
        CommandCodec::encode(k, &r.cmd, &mut buf);
        let (_, c) = CommandCodec::decode(&buf).unwrap();
        buf.clear();
        MeasCodec::encode(k, &r.meas, &mut buf);
        let (_, m) = MeasCodec::decode(&buf).unwrap();
        buf.clear();
        PlantCodec::encode(k, &r.plant, &mut buf);
        let (_, p) = PlantCodec::decode(&buf).unwrap();
        let back = qc_stages::TickRecord {
            k,
            plant: p,
            meas: m,
            est: e,
            cmd: c,
        };
        assert!(
            back.bits_eq(&r),
            "tick {k}: {:?}",
            back.first_difference(&r)
        );
    }
    // timing: all integers, every u64 value
    let mut t = synthetic_timing(3);
    t.cmd_recv_ns = u64::MAX;
    buf.clear();
    TimingCodec::encode(3, &t, &mut buf);
    assert_eq!(TimingCodec::decode(&buf).unwrap(), (3, t));
}

/// The hand-written canonical path writes exactly what serde_json writes, and reads what
/// serde reads (values bit for bit), for finite and non-finite samples alike.
#[test]
fn mcap_log_codec_canonical_path_agrees_with_serde() {
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    let mut canonical = 0;
    for k in 0..3000u64 {
        let r = if k < 20 {
            special_record(k)
        } else {
            synthetic_record(k)
        };
        macro_rules! check {
            ($codec:ident, $v:expr) => {
                fast.clear();
                slow.clear();
                $codec::encode(k, &$v, &mut fast);
                $codec::encode_serde(k, &$v, &mut slow);
                assert_eq!(
                    String::from_utf8_lossy(&fast),
                    String::from_utf8_lossy(&slow),
                    "tick {k}"
                );
                let a = $codec::decode(&fast).unwrap();
                let b = $codec::decode_serde(&fast).unwrap();
                assert_eq!(a.0, b.0);
                // compared by their exact bits: the serde encoding is one-to-one
                let bits = |v: &_| {
                    let mut text = Vec::new();
                    $codec::encode_serde(k, v, &mut text);
                    text
                };
                assert_eq!(bits(&a.1), bits(&b.1), "tick {k}");
                assert_eq!(bits(&a.1), bits(&$v), "tick {k}");
                canonical += usize::from($codec::decode_canonical(&fast).is_some());
            };
        }
        check!(PlantCodec, r.plant);
        check!(MeasCodec, r.meas);
        check!(EstimateCodec, r.est);
        check!(CommandCodec, r.cmd);
        let t = synthetic_timing(k);
        fast.clear();
        slow.clear();
        TimingCodec::encode(k, &t, &mut fast);
        TimingCodec::encode_serde(&t, &mut slow);
        assert_eq!(fast, slow, "tick {k}");
        assert_eq!(
            TimingCodec::decode(&fast).unwrap(),
            TimingCodec::decode_serde(&fast).unwrap()
        );
        assert!(TimingCodec::decode_canonical(&fast).is_some());
    }
    // every finite sample takes the canonical path
    assert!(canonical > 4 * 2990, "{canonical}");
}
