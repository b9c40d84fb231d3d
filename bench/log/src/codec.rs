//! The sample codec: one flat JSON message per sample, `{"tick":k, <field>:<value>, ...}` in
//! the field order of the Rust struct, written and read by serde_json and described by a JSON
//! schema that schemars generates from the same message type (writer, reader and schema agree
//! by construction).
//!
//! Numbers: serde_json writes an f64 in the shortest text that parses back to the same bits
//! (ryu) and, with its `float_roundtrip` feature (enabled in the workspace), reads it back
//! correctly rounded, so every finite value, -0.0 and subnormals included, comes back bit for
//! bit. NaN and +-inf are not JSON numbers: such a field is left out of the message and its
//! IEEE-754 bits are given as 16 hex digits under the same name in the object `nonfinite`.

use std::borrow::Cow;
use std::fmt;

use crate::error::DecodeError;
use crate::read::SampleCols;
use crate::TickTiming;
use qc_stages::{Command, Estimate, Measurement, PlantSample};
use schemars::generate::SchemaSettings;
use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use serde_json::ser::Formatter as _;

/// The note on every f64 field's description (a macro so that `concat!` can use it).
macro_rules! nonfinite_note {
    () => {
        "Left out when not finite (NaN, +-inf): its exact IEEE-754 bits are then in `nonfinite`."
    };
}

const TICK_DOC: &str = "Tick number k; t_k = k x 1 ms (the message's log_time, in ns).";
const NONFINITE_DOC: &str = "Present only when some f64 field is NaN or +-inf: that field is \
    left out above and its IEEE-754 bits are given here as 16 hex digits (e.g. \
    7ff8000000000000 = NaN).";

/// The IEEE-754 bits of a non-finite f64, as JSON: a string of 16 hex digits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Bits(pub u64);

impl Serialize for Bits {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        let mut text = [0u8; 16];
        for (i, c) in text.iter_mut().enumerate() {
            *c = HEX[((self.0 >> ((15 - i) * 4)) & 0xf) as usize];
        }
        // Only ASCII hex digits above: the conversion cannot fail.
        s.serialize_str(std::str::from_utf8(&text).unwrap_or_default())
    }
}

impl<'de> Deserialize<'de> for Bits {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Bits, D::Error> {
        struct HexVisitor;
        impl Visitor<'_> for HexVisitor {
            type Value = Bits;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("16 hex digits (the IEEE-754 bits of a NaN or an infinity)")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Bits, E> {
                if s.len() != 16 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
                    return Err(E::custom(format!(
                        "nonfinite bits `{s}` are not 16 hex digits"
                    )));
                }
                u64::from_str_radix(s, 16).map(Bits).map_err(E::custom)
            }
        }
        d.deserialize_str(HexVisitor)
    }
}

// Hand-written because Bits has a hand-written encoding: its schema is one string pattern.
impl JsonSchema for Bits {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        "Bits".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        schemars::json_schema!({ "type": "string", "pattern": "^[0-9a-f]{16}$" })
    }
}

/// A present field deserializes to `Some` (a JSON `null` is an error, not a missing value).
fn some<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

/// For `skip_serializing_if`: the `nonfinite` object is written only when it has a member.
trait Empty {
    fn is_empty(&self) -> bool;
}

/// The schema text of a message type (JSON Schema draft 2020-12, subschemas inline: Foxglove's
/// parser follows no `$ref`).
fn schema_text<T: JsonSchema>() -> String {
    let mut settings = SchemaSettings::draft2020_12();
    settings.inline_subschemas = true;
    let schema = settings.into_generator().into_root_schema_for::<T>();
    serde_json::to_string(&schema).unwrap_or_default()
}

/// Serializes a message into `out` (appending).
pub(super) fn write_json<T: Serialize>(msg: &T, out: &mut Vec<u8>) {
    // Cannot fail: writes to a Vec do not fail, and the messages hold only numbers, strings
    // and objects with string keys.
    let _ = serde_json::to_writer(out, msg);
}

// The canonical bytes (what serde_json writes for an all-finite sample: no whitespace, fields
// in order) are also written and read by hand below, and anything else goes through serde:
// hand-written because serde_json takes ~1.6x as long to decode these messages and ~1.4x to
// encode them (measured on the 3M messages of `bench log-bench`), and the recorder and the
// reader spend most of their CPU here. Tests check both ways agree, byte for byte and bit
// for bit.

/// Appends `,"name":` then the number as serde_json formats it (itoa / shortest round-trip).
#[inline]
fn put_u64(out: &mut Vec<u8>, v: u64) {
    // Writes to a Vec cannot fail.
    let _ = serde_json::ser::CompactFormatter.write_u64(out, v);
}

#[inline]
fn put_f64(out: &mut Vec<u8>, v: f64) {
    debug_assert!(v.is_finite());
    let _ = serde_json::ser::CompactFormatter.write_f64(out, v);
}

/// Reads the canonical bytes; any departure returns None (the caller then asks serde).
struct Canonical<'a> {
    s: &'a [u8],
    i: usize,
}

impl<'a> Canonical<'a> {
    #[inline]
    fn new(s: &'a [u8]) -> Self {
        Canonical { s, i: 0 }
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

    /// Consumes the closing brace, which must end the text.
    #[inline]
    fn end(&mut self) -> Option<()> {
        self.lit(b"}")?;
        (self.i == self.s.len()).then_some(())
    }

    /// Plain digits, no leading zero, no fraction or exponent after them.
    #[inline]
    fn uint(&mut self) -> Option<u64> {
        let s = self.s;
        let mut i = self.i;
        let mut v: u64 = 0;
        match s.get(i) {
            Some(b'0') => i += 1,
            Some(b'1'..=b'9') => {
                while let Some(&c @ b'0'..=b'9') = s.get(i) {
                    v = v.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
                    i += 1;
                }
            }
            _ => return None,
        }
        if matches!(s.get(i), Some(b'.' | b'e' | b'E' | b'0'..=b'9')) {
            return None;
        }
        self.i = i;
        Some(v)
    }

    /// One number of the JSON grammar, as a finite f64, correctly rounded (Rust's parser).
    #[inline]
    fn f64(&mut self) -> Option<f64> {
        let s = self.s;
        let start = self.i;
        let mut i = start;
        let digits = |i: &mut usize| {
            let from = *i;
            while matches!(s.get(*i), Some(b'0'..=b'9')) {
                *i += 1;
            }
            *i > from
        };
        if s.get(i) == Some(&b'-') {
            i += 1;
        }
        match s.get(i) {
            Some(b'0') => i += 1,
            Some(b'1'..=b'9') => {
                digits(&mut i);
            }
            _ => return None,
        }
        if s.get(i) == Some(&b'.') {
            i += 1;
            if !digits(&mut i) {
                return None;
            }
        }
        if matches!(s.get(i), Some(b'e' | b'E')) {
            i += 1;
            if matches!(s.get(i), Some(b'+' | b'-')) {
                i += 1;
            }
            if !digits(&mut i) {
                return None;
            }
        }
        // SAFETY: s[start..i] holds only bytes matched above (`-`, `+`, `.`, `e`, `E`, digits),
        // all ASCII, so it is valid UTF-8. (Revalidating it costs ~10 % of the read time.)
        let text = unsafe { std::str::from_utf8_unchecked(&s[start..i]) };
        let v: f64 = text.parse().ok()?;
        self.i = i;
        v.is_finite().then_some(v)
    }
}

/// One codec per sample type, generated from one field table: the message struct (f64 fields
/// as `Option`, `None` when not finite), its `nonfinite` object, and the conversions.
macro_rules! sample_codec {
    (
        $codec:ident for $ty:ty, msg = $msg:ident, nonfinite = $nf:ident,
        name = $name:literal, desc = $desc:literal,
        floats { $($f:ident : $fd:literal,)* }
        ints($int:ty) { $($i:ident : $id:literal,)* }
    ) => {
        #[doc = concat!("The JSON message of `", stringify!($ty), "`.")]
        #[derive(Serialize, Deserialize, JsonSchema)]
        #[serde(deny_unknown_fields)]
        #[schemars(title = $name, description = $desc)]
        pub(super) struct $msg {
            #[schemars(description = TICK_DOC)]
            tick: u64,
            $(
                #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some")]
                #[schemars(with = "f64", description = concat!($fd, " ", nonfinite_note!()))]
                $f: Option<f64>,
            )*
            $(
                #[schemars(description = $id, range(max = <$int>::MAX))]
                $i: $int,
            )*
            #[serde(default, skip_serializing_if = "Empty::is_empty")]
            nonfinite: $nf,
        }

        #[doc = concat!("The `nonfinite` object of `", stringify!($msg), "`.")]
        #[derive(Default, Serialize, Deserialize, JsonSchema)]
        #[serde(deny_unknown_fields)]
        #[schemars(inline, description = NONFINITE_DOC)]
        pub(super) struct $nf {
            $(
                #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some")]
                #[schemars(
                    with = "Bits",
                    description = concat!("IEEE-754 bits of `", stringify!($f), "` when it is not finite.")
                )]
                $f: Option<Bits>,
            )*
        }

        impl Empty for $nf {
            fn is_empty(&self) -> bool {
                true $(&& self.$f.is_none())*
            }
        }

        pub struct $codec;

        impl $codec {
            pub const NAME: &'static str = $name;
            /// The f64 fields, in message order (after `tick`).
            pub const FLOATS: &'static [&'static str] = &[$(stringify!($f)),*];
            /// The integer fields, in message order (after the f64 fields).
            pub const INTS: &'static [&'static str] = &[$(stringify!($i)),*];

            /// Empty columns of this topic ([`SampleCols`]: `f64s` then `u32s`).
            pub(crate) fn cols() -> SampleCols {
                SampleCols::new(Self::FLOATS.len(), Self::INTS.len(), 0)
            }

            /// Appends sample `v` of tick `tick` to columns made by [`Self::cols`].
            #[inline]
            #[allow(unused_assignments, unused_mut, unused_variables)]
            pub(crate) fn push(c: &mut SampleCols, tick: u64, v: &$ty) {
                c.ticks.push(tick);
                let mut j = 0;
                $( c.f64s[j].push(v.$f); j += 1; )*
                let mut j = 0;
                $( c.u32s[j].push(u32::from(v.$i)); j += 1; )*
            }

            /// Row `i` of columns made by [`Self::cols`].
            #[inline]
            #[allow(unused_assignments, unused_mut, unused_variables)]
            pub(crate) fn row(c: &SampleCols, i: usize) -> $ty {
                let mut v = <$ty>::default();
                let mut j = 0;
                $( v.$f = c.f64s[j][i]; j += 1; )*
                let mut j = 0;
                $( v.$i = c.u32s[j][i]; j += 1; )*
                v
            }

            pub fn schema() -> String {
                schema_text::<$msg>()
            }

            /// Appends the message of sample `v` of tick `tick` to `out`.
            #[inline]
            pub fn encode(tick: u64, v: &$ty, out: &mut Vec<u8>) {
                if true $(&& v.$f.is_finite())* {
                    out.extend_from_slice(b"{\"tick\":");
                    put_u64(out, tick);
                    $(
                        out.extend_from_slice(concat!(",\"", stringify!($f), "\":").as_bytes());
                        put_f64(out, v.$f);
                    )*
                    $(
                        out.extend_from_slice(concat!(",\"", stringify!($i), "\":").as_bytes());
                        put_u64(out, u64::from(v.$i));
                    )*
                    out.push(b'}');
                } else {
                    Self::encode_serde(tick, v, out);
                }
            }

            /// [`Self::encode`] through serde (every sample; the only way for non-finite ones).
            pub(super) fn encode_serde(tick: u64, v: &$ty, out: &mut Vec<u8>) {
                let msg = $msg {
                    tick,
                    $($f: v.$f.is_finite().then_some(v.$f),)*
                    $($i: v.$i,)*
                    nonfinite: $nf {
                        $($f: (!v.$f.is_finite()).then_some(Bits(v.$f.to_bits())),)*
                    },
                };
                write_json(&msg, out);
            }

            /// Decodes one message: the canonical bytes directly, anything else through serde.
            #[inline]
            pub fn decode(bytes: &[u8]) -> Result<(u64, $ty), DecodeError> {
                match Self::decode_canonical(bytes) {
                    Some(r) => Ok(r),
                    None => Self::decode_serde(bytes),
                }
            }

            #[inline]
            fn decode_canonical(bytes: &[u8]) -> Option<(u64, $ty)> {
                let mut p = Canonical::new(bytes);
                p.lit(b"{\"tick\":")?;
                let tick = p.uint()?;
                #[allow(unused_mut)]
                let mut v = <$ty>::default();
                $(
                    p.lit(concat!(",\"", stringify!($f), "\":").as_bytes())?;
                    v.$f = p.f64()?;
                )*
                $(
                    p.lit(concat!(",\"", stringify!($i), "\":").as_bytes())?;
                    v.$i = <$int>::try_from(p.uint()?).ok()?;
                )*
                p.end()?;
                Some((tick, v))
            }

            /// Decodes one message through serde: every f64 field is either a number or in
            /// `nonfinite`.
            pub(super) fn decode_serde(bytes: &[u8]) -> Result<(u64, $ty), DecodeError> {
                let m: $msg = serde_json::from_slice(bytes)?;
                #[allow(unused_mut)]
                let mut v = <$ty>::default();
                $(
                    v.$f = match (m.$f, m.nonfinite.$f) {
                        (Some(x), None) => x,
                        (None, Some(Bits(bits))) => {
                            let x = f64::from_bits(bits);
                            if x.is_finite() {
                                return Err(DecodeError::FiniteInNonfinite {
                                    field: stringify!($f),
                                    bits,
                                });
                            }
                            x
                        }
                        (None, None) => {
                            return Err(DecodeError::Missing { field: stringify!($f) })
                        }
                        (Some(_), Some(_)) => {
                            return Err(DecodeError::Both { field: stringify!($f) })
                        }
                    };
                )*
                $(v.$i = m.$i;)*
                Ok((m.tick, v))
            }
        }
    };
}

sample_codec! {
    PlantCodec for PlantSample, msg = PlantMsg, nonfinite = PlantNonfinite,
    name = "qcbench.PlantSample",
    desc = "The plant's true sample k: the state at t_k, the true accelerations at t_k under the force held over [t_{k-1}, t_k], and that force.",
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
    MeasCodec for Measurement, msg = MeasMsg, nonfinite = MeasNonfinite,
    name = "qcbench.Measurement",
    desc = "The sensor stage's measurement k: noisy accelerations, plus the applied force that the actuator reports.",
    floats {
        acc_u: "Measured (noisy) unsprung acceleration, m/s^2.",
        acc_s: "Measured (noisy) sprung acceleration, m/s^2.",
        fa_applied: "Applied force reported by the actuator (Fa_{k-1}, passed through unchanged), N.",
    }
    ints(u32) {}
}

sample_codec! {
    EstimateCodec for Estimate, msg = EstimateMsg, nonfinite = EstimateNonfinite,
    name = "qcbench.Estimate",
    desc = "The estimator's output k.",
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
    CommandCodec for Command, msg = CommandMsg, nonfinite = CommandNonfinite,
    name = "qcbench.Command",
    desc = "The controller's command k: the force applied over [t_k, t_{k+1}].",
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

/// The JSON message of `TickTiming`: the same fields (all integers, so no `nonfinite`).
#[derive(Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "qcbench.TickTiming",
    description = "The timing of one tick as seen by the bench: CLOCK_MONOTONIC nanoseconds, 0 where not applicable (e.g. in-process runs). Not deterministic, unlike the physics."
)]
pub(super) struct TimingMsg {
    #[schemars(description = TICK_DOC)]
    tick: u64,
    /// Paced runs: the wall-clock deadline of tick k; 0 for --pace max.
    #[schemars(range(max = u64::MAX))]
    deadline_ns: u64,
    /// When the scheduler published tick k's release.
    #[schemars(range(max = u64::MAX))]
    release_ns: u64,
    /// Plant: inputs of tick k complete.
    #[schemars(range(max = u64::MAX))]
    plant_in_ns: u64,
    /// Plant: true sample k published.
    #[schemars(range(max = u64::MAX))]
    plant_pub_ns: u64,
    /// Sensor: inputs of tick k complete.
    #[schemars(range(max = u64::MAX))]
    sensor_in_ns: u64,
    /// Sensor: measurement k published.
    #[schemars(range(max = u64::MAX))]
    sensor_pub_ns: u64,
    /// Estimator: inputs of tick k complete.
    #[schemars(range(max = u64::MAX))]
    estimator_in_ns: u64,
    /// Estimator: estimate k published.
    #[schemars(range(max = u64::MAX))]
    estimator_pub_ns: u64,
    /// Controller: inputs of tick k complete.
    #[schemars(range(max = u64::MAX))]
    controller_in_ns: u64,
    /// Controller: command k published.
    #[schemars(range(max = u64::MAX))]
    controller_pub_ns: u64,
    /// When the plant received command k (for the last tick, when the scheduler received it).
    #[schemars(range(max = u64::MAX))]
    cmd_recv_ns: u64,
}

/// Calls `$m!` with the fields of `TickTiming` after `tick`.
macro_rules! timing_fields {
    ($m:ident ! ($($args:tt)*)) => {
        $m!($($args)* deadline_ns, release_ns, plant_in_ns, plant_pub_ns, sensor_in_ns,
            sensor_pub_ns, estimator_in_ns, estimator_pub_ns, controller_in_ns,
            controller_pub_ns, cmd_recv_ns)
    };
}

/// Field by field between `TickTiming` and its message (the wire crate stays serde-free).
macro_rules! copy_timing {
    ($from:expr, $to:ident; $($f:ident),*) => {
        $to { tick: $from.tick, $($f: $from.$f,)* }
    };
}

pub struct TimingCodec;

/// `$m!` with the field list of `TickTiming` after `tick`, as string names.
macro_rules! timing_names {
    ($($f:ident),*) => { &[$(stringify!($f)),*] };
}

impl TimingCodec {
    pub const NAME: &'static str = "qcbench.TickTiming";
    /// The fields after `tick`, all integers (u64), in message order.
    pub const INTS: &'static [&'static str] = timing_fields!(timing_names!());

    /// Empty columns of `/timing` ([`SampleCols`]: `u64s`).
    pub(crate) fn cols() -> SampleCols {
        SampleCols::new(0, 0, Self::INTS.len())
    }

    /// Appends `v` to columns made by [`Self::cols`].
    #[inline]
    pub(crate) fn push(c: &mut SampleCols, v: &TickTiming) {
        macro_rules! put {
            ($($f:ident),*) => {{
                let mut j = 0;
                $( c.u64s[j].push(v.$f); j += 1; )*
                let _ = j;
            }};
        }
        c.ticks.push(v.tick);
        timing_fields!(put!());
    }

    /// Row `i` of columns made by [`Self::cols`].
    #[inline]
    pub(crate) fn row(c: &SampleCols, i: usize) -> TickTiming {
        let mut t = TickTiming {
            tick: c.ticks[i],
            ..Default::default()
        };
        macro_rules! get {
            ($($f:ident),*) => {{
                let mut j = 0;
                $( t.$f = c.u64s[j][i]; j += 1; )*
                let _ = j;
            }};
        }
        timing_fields!(get!());
        t
    }

    pub fn schema() -> String {
        schema_text::<TimingMsg>()
    }

    /// Appends the message of `v` (`tick` is `v.tick`).
    #[inline]
    pub fn encode(tick: u64, v: &TickTiming, out: &mut Vec<u8>) {
        debug_assert_eq!(tick, v.tick);
        macro_rules! put {
            ($($f:ident),*) => {
                $(
                    out.extend_from_slice(concat!(",\"", stringify!($f), "\":").as_bytes());
                    put_u64(out, v.$f);
                )*
            };
        }
        out.extend_from_slice(b"{\"tick\":");
        put_u64(out, v.tick);
        timing_fields!(put!());
        out.push(b'}');
    }

    /// [`Self::encode`] through serde (the reference for the canonical encoder in the tests).
    #[cfg(test)]
    pub(super) fn encode_serde(v: &TickTiming, out: &mut Vec<u8>) {
        write_json(&timing_fields!(copy_timing!(v, TimingMsg;)), out);
    }

    /// Decodes one message: the canonical bytes directly, anything else through serde.
    #[inline]
    pub fn decode(bytes: &[u8]) -> Result<(u64, TickTiming), DecodeError> {
        match Self::decode_canonical(bytes) {
            Some(t) => Ok((t.tick, t)),
            None => Self::decode_serde(bytes),
        }
    }

    #[inline]
    fn decode_canonical(bytes: &[u8]) -> Option<TickTiming> {
        let mut p = Canonical::new(bytes);
        let mut t = TickTiming::default();
        macro_rules! get {
            ($($f:ident),*) => {
                $(
                    p.lit(concat!(",\"", stringify!($f), "\":").as_bytes())?;
                    t.$f = p.uint()?;
                )*
            };
        }
        p.lit(b"{\"tick\":")?;
        t.tick = p.uint()?;
        timing_fields!(get!());
        p.end()?;
        Some(t)
    }

    pub(super) fn decode_serde(bytes: &[u8]) -> Result<(u64, TickTiming), DecodeError> {
        let m: TimingMsg = serde_json::from_slice(bytes)?;
        Ok((m.tick, timing_fields!(copy_timing!(m, TickTiming;))))
    }
}

/// The `/summary` message: the run's summary object, free-form.
#[derive(JsonSchema)]
#[schemars(
    title = "qcbench.Summary",
    description = "The run's summary, written once at the end: metrics, timing percentiles, counts, as produced by the bench (free-form object; a non-object summary is wrapped as {\"value\": ...}). log_time = N x 1 ms for a run of N ticks.",
    extend("properties" = {})
)]
#[allow(dead_code)] // only its schema is used; the summary is read as a serde_json::Value
pub(super) struct SummaryMsg(serde_json::Map<String, serde_json::Value>);

pub const SUMMARY_NAME: &str = "qcbench.Summary";

pub fn summary_schema() -> String {
    schema_text::<SummaryMsg>()
}

/// Parses the `/summary` message (numbers exact: `float_roundtrip`).
pub(super) fn parse_summary(bytes: &[u8]) -> Result<serde_json::Value, serde_json::Error> {
    serde_json::from_slice(bytes)
}

#[cfg(test)]
#[path = "codec_tests.rs"]
mod tests;
