//! `[[faults]]`: signal faults on the wire between stages (a sensor that sticks, an actuator at
//! half force, a late command). Not `[fault]` (`stages.rs`), which makes a stage process exit or
//! stall. The injector itself is `qc_stages::fault`; this module is the file's schema, its
//! validation, and the plan the injector is built from.

use crate::error::{Check, ScenarioError};
use crate::stages::StageOverrides;
use qc_stages::fault::{Channel, FaultKind, FaultPlan, SignalFault};
use serde::{Deserialize, Serialize};

/// The kinds, as the file names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalFaultKind {
    Stuck,
    Dropout,
    Bias,
    Drift,
    Scale,
    Noise,
    Delay,
    Spike,
}

impl SignalFaultKind {
    /// The kind's own parameter key, if it has one.
    fn parameter(self) -> Option<&'static str> {
        match self {
            SignalFaultKind::Stuck | SignalFaultKind::Dropout => None,
            SignalFaultKind::Bias => Some("bias"),
            SignalFaultKind::Drift => Some("rate"),
            SignalFaultKind::Scale => Some("gain"),
            SignalFaultKind::Noise => Some("sd"),
            SignalFaultKind::Delay => Some("ticks"),
            SignalFaultKind::Spike => Some("value"),
        }
    }
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalFaultCfg {
    /// `meas.y1`, `meas.y2`, `cmd.fa`, `estimate.x1` .. `estimate.x5`.
    pub channel: String,
    pub kind: SignalFaultKind,
    /// The window's first tick, in seconds (or `from_tick`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<f64>,
    /// The window's end (exclusive), in seconds (or `to_tick`; a spike defaults to one tick).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_tick: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_tick: Option<u64>,
    /// `bias`: added value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias: Option<f64>,
    /// `drift`: added value per second since the window's start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// `scale`: the factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// `noise`: the standard deviation of the added Gaussian noise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
    /// `delay`: how many ticks late.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u64>,
    /// `spike`: the value delivered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
}

impl SignalFaultCfg {
    /// The window in ticks, `from..to`, once validated.
    fn window(&self) -> (u64, u64) {
        let from = self
            .from_tick
            .unwrap_or_else(|| seconds_to_ticks(self.from.unwrap_or(0.0)));
        let to = match (self.to_tick, self.to) {
            (Some(t), _) => t,
            (None, Some(s)) => seconds_to_ticks(s),
            (None, None) => from + 1,
        };
        (from, to)
    }

    fn params(&self) -> [(&'static str, bool); 6] {
        [
            ("bias", self.bias.is_some()),
            ("rate", self.rate.is_some()),
            ("gain", self.gain.is_some()),
            ("sd", self.sd.is_some()),
            ("ticks", self.ticks.is_some()),
            ("value", self.value.is_some()),
        ]
    }

    /// The fault, once validated.
    pub fn fault(&self) -> SignalFault {
        let (from, to) = self.window();
        let f = |v: Option<f64>| v.unwrap_or(0.0);
        SignalFault {
            channel: Channel::from_name(&self.channel).unwrap_or(Channel::MeasY1),
            from,
            to,
            kind: match self.kind {
                SignalFaultKind::Stuck => FaultKind::Stuck,
                SignalFaultKind::Dropout => FaultKind::Dropout,
                SignalFaultKind::Bias => FaultKind::Bias(f(self.bias)),
                SignalFaultKind::Drift => FaultKind::Drift(f(self.rate)),
                SignalFaultKind::Scale => FaultKind::Scale(f(self.gain)),
                SignalFaultKind::Noise => FaultKind::Noise(f(self.sd)),
                SignalFaultKind::Delay => FaultKind::Delay(self.ticks.unwrap_or(1)),
                SignalFaultKind::Spike => FaultKind::Spike(f(self.value)),
            },
        }
    }
}

fn seconds_to_ticks(s: f64) -> u64 {
    (s * 1000.0).round() as u64
}

/// The signal faults of `[[faults]]`, with the seed of their noise streams.
pub fn fault_plan(faults: &[SignalFaultCfg], seed: u64) -> FaultPlan {
    FaultPlan {
        faults: faults.iter().map(SignalFaultCfg::fault).collect(),
        seed,
    }
}

/// Every entry: a known channel whose consumer injects it, one window inside the run, the
/// kind's parameter (and no other), a delay shorter than the run, no two windows of one channel
/// overlapping.
/// `max`: the run's ticks; `stages`: the scenario's `[stages]`.
pub(crate) fn validate_faults(
    faults: &[SignalFaultCfg],
    max: u64,
    stages: &StageOverrides,
    chk: Check,
) -> Result<(), ScenarioError> {
    for (i, f) in faults.iter().enumerate() {
        let key = |k: &str| format!("faults[{i}].{k}");
        let Some(channel) = Channel::from_name(&f.channel) else {
            let known: Vec<&str> = Channel::ALL.iter().map(|c| c.name()).collect();
            return chk.bad(
                &key("channel"),
                format!(
                    "unknown channel {:?}; one of {}",
                    f.channel,
                    known.join(", ")
                ),
            );
        };
        let consumer = channel.consumer();
        if stages.get(consumer).is_some_and(|c| c.fmu().is_none()) {
            return chk.bad(
                &key("channel"),
                format!(
                    "{} is injected by the {}, which stages.{} replaces by an external executable",
                    f.channel,
                    consumer.name(),
                    consumer.name()
                ),
            );
        }
        validate_window(f, max, i, chk)?;
        validate_parameter(f, max, i, chk)?;
    }
    validate_no_overlap(faults, chk)
}

fn validate_window(
    f: &SignalFaultCfg,
    max: u64,
    i: usize,
    chk: Check,
) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("faults[{i}].{k}");
    for (s, t, name) in [(f.from, f.from_tick, "from"), (f.to, f.to_tick, "to")] {
        if s.is_some() && t.is_some() {
            return chk.bad(
                &key(name),
                format!("give {name} (s) or {name}_tick, not both"),
            );
        }
        if let Some(v) = s {
            chk.non_negative(&[(&key(name), v)])?;
            chk.whole_ms(&key(name), v)?;
        }
    }
    if f.from.is_none() && f.from_tick.is_none() {
        return chk.bad(
            &key("from"),
            "missing: the window's start (from, s, or from_tick)".into(),
        );
    }
    if f.kind != SignalFaultKind::Spike && f.to.is_none() && f.to_tick.is_none() {
        return chk.bad(
            &key("to"),
            "missing: the window's end (to, s, or to_tick)".into(),
        );
    }
    let (from, to) = f.window();
    if to <= from {
        return chk.bad(
            &key("to"),
            format!("the window ends (tick {to}) before it starts (tick {from})"),
        );
    }
    if to > max {
        return chk.bad(
            &key("to"),
            format!("the window ends at tick {to}, outside the run's {max} ticks"),
        );
    }
    Ok(())
}

/// The largest magnitude a channel carries, in its unit, and what it is: an accelerometer's
/// full scale (100 g), the actuator's largest limit (`plant.fa_max`'s bound), a plant state's
/// divergence bound (`qc_stages::divergence::STATE_BOUND`: a kilometre, a kilometre per second).
/// A fault's value, bias, noise and drift per second stay within it, so that a fault is a
/// signal the consumer could meet, not a number that overflows it (`bias = 1e308` failed the
/// run later, blaming the estimator).
pub fn channel_range(c: Channel) -> (f64, &'static str) {
    match c {
        Channel::MeasY1 | Channel::MeasY2 => (1e3, "m/s^2, an accelerometer's full scale of 100 g"),
        Channel::CmdFa => (
            crate::plant::FA_MAX_BOUNDS.1,
            "N, the largest actuator limit",
        ),
        Channel::EstX1 | Channel::EstX2 | Channel::EstX3 | Channel::EstX4 | Channel::EstX5 => (
            qc_stages::divergence::STATE_BOUND,
            "m or m/s, where a plant state has diverged",
        ),
    }
}

/// The largest |gain| of a `scale` fault: a hundredfold (or its sign flipped).
pub const MAX_FAULT_GAIN: f64 = 100.0;

fn validate_parameter(
    f: &SignalFaultCfg,
    max: u64,
    i: usize,
    chk: Check,
) -> Result<(), ScenarioError> {
    validate_parameter_kind(f, max, i, chk)?;
    let key = |k: &str| format!("faults[{i}].{k}");
    let Some(channel) = Channel::from_name(&f.channel) else {
        return Ok(());
    };
    let (range, what) = channel_range(channel);
    for (name, v) in [
        ("bias", f.bias),
        ("rate", f.rate),
        ("value", f.value),
        ("sd", f.sd),
    ] {
        if let Some(v) = v {
            if v.abs() > range {
                return chk.bad(
                    &key(name),
                    format!(
                        "must be within +-{range:e} on {} ({what}; got {v:e})",
                        f.channel
                    ),
                );
            }
        }
    }
    if let Some(g) = f.gain {
        if g.abs() > MAX_FAULT_GAIN {
            return chk.bad(
                &key("gain"),
                format!("must be within +-{MAX_FAULT_GAIN} (a hundredfold; got {g:e})"),
            );
        }
    }
    Ok(())
}

fn validate_parameter_kind(
    f: &SignalFaultCfg,
    max: u64,
    i: usize,
    chk: Check,
) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("faults[{i}].{k}");
    let wanted = f.kind.parameter();
    for (name, given) in f.params() {
        if given && Some(name) != wanted {
            return chk.bad(
                &key(name),
                format!("is not a parameter of kind {:?}", kind_name(f.kind)),
            );
        }
        if !given && Some(name) == wanted {
            return chk.bad(
                &key(name),
                format!("missing: kind {:?} needs it", kind_name(f.kind)),
            );
        }
    }
    for (name, v) in [
        ("bias", f.bias),
        ("rate", f.rate),
        ("gain", f.gain),
        ("value", f.value),
    ] {
        if let Some(v) = v {
            chk.finite(&[(&key(name), v)])?;
        }
    }
    if let Some(sd) = f.sd {
        chk.positive(&[(&key("sd"), sd)])?;
    }
    if let Some(n) = f.ticks {
        if n == 0 || n >= max {
            return chk.bad(
                &key("ticks"),
                format!("the delay must be 1 tick or more and shorter than the run's {max} ticks (got {n})"),
            );
        }
    }
    Ok(())
}

fn kind_name(k: SignalFaultKind) -> &'static str {
    match k {
        SignalFaultKind::Stuck => "stuck",
        SignalFaultKind::Dropout => "dropout",
        SignalFaultKind::Bias => "bias",
        SignalFaultKind::Drift => "drift",
        SignalFaultKind::Scale => "scale",
        SignalFaultKind::Noise => "noise",
        SignalFaultKind::Delay => "delay",
        SignalFaultKind::Spike => "spike",
    }
}

fn validate_no_overlap(faults: &[SignalFaultCfg], chk: Check) -> Result<(), ScenarioError> {
    for (j, b) in faults.iter().enumerate() {
        let (b_from, b_to) = b.window();
        for (i, a) in faults[..j].iter().enumerate() {
            let (a_from, a_to) = a.window();
            if a.channel == b.channel && a_from < b_to && b_from < a_to {
                return chk.bad(
                    &format!("faults[{j}]"),
                    format!(
                        "its window (ticks {b_from}..{b_to}) overlaps faults[{i}] (ticks {a_from}..{a_to}) on channel {}",
                        b.channel
                    ),
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::test_util::err;

    const BASE: &str = "duration = 2.0\n";

    fn with(faults: &str) -> String {
        format!("{BASE}{faults}")
    }

    #[test]
    fn a_fault_reads_into_the_plan_and_round_trips() {
        let text = with(
            "[[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.5\nto = 1.0\n\
             [[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 5\nfrom_tick = 10\nto_tick = 20\n\
             [[faults]]\nchannel = \"estimate.x5\"\nkind = \"spike\"\nvalue = -0.1\nfrom = 1.2\n",
        );
        let scn = Scenario::from_toml_str(&text, "x.toml").unwrap();
        let plan = scn.fault_plan();
        assert_eq!(plan.seed, 1);
        assert_eq!(
            plan.faults,
            vec![
                SignalFault {
                    channel: Channel::MeasY2,
                    from: 500,
                    to: 1000,
                    kind: FaultKind::Stuck
                },
                SignalFault {
                    channel: Channel::CmdFa,
                    from: 10,
                    to: 20,
                    kind: FaultKind::Delay(5)
                },
                SignalFault {
                    channel: Channel::EstX5,
                    from: 1200,
                    to: 1201,
                    kind: FaultKind::Spike(-0.1)
                },
            ]
        );
        assert_eq!(
            Scenario::from_toml_str(&scn.to_toml_string(), "r").unwrap(),
            scn
        );
        // Without faults the resolved TOML has no trace of them (logs keep their bytes).
        let plain = Scenario::from_toml_str(BASE, "x.toml").unwrap();
        assert!(!plain.to_toml_string().contains("faults"));
    }

    /// Issue 35: extreme finite values passed, and the run failed later blaming the estimator.
    #[test]
    fn a_faults_values_stay_within_what_its_channel_carries() {
        for (fault, key) in [
            (
                "channel = \"meas.y2\"\nkind = \"bias\"\nbias = 1e308",
                "faults[0].bias",
            ),
            (
                "channel = \"cmd.fa\"\nkind = \"scale\"\ngain = 1e300",
                "faults[0].gain",
            ),
            (
                "channel = \"meas.y1\"\nkind = \"noise\"\nsd = 1e200",
                "faults[0].sd",
            ),
            (
                "channel = \"estimate.x2\"\nkind = \"drift\"\nrate = -1e9",
                "faults[0].rate",
            ),
            (
                "channel = \"cmd.fa\"\nkind = \"spike\"\nvalue = 1e7",
                "faults[0].value",
            ),
        ] {
            let e = err(
                &with(&format!("[[faults]]\n{fault}\nfrom = 0.5\nto = 1.0\n")),
                &[],
            );
            assert_eq!(e.key, key, "{e}");
            assert!(e.msg.contains("must be within"), "{e}");
        }
        // Within: a 5 g bias, the actuator at half force, a sign flip.
        for fault in [
            "channel = \"meas.y2\"\nkind = \"bias\"\nbias = 49.0",
            "channel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5",
            "channel = \"estimate.x4\"\nkind = \"scale\"\ngain = -1.0",
        ] {
            Scenario::from_toml_str(
                &with(&format!("[[faults]]\n{fault}\nfrom = 0.5\nto = 1.0\n")),
                "x",
            )
            .unwrap();
        }
    }

    #[test]
    fn bad_specs_name_the_key() {
        let cases = [
            (
                "[[faults]]\nchannel = \"meas.y3\"\nkind = \"stuck\"\nfrom = 0.5\nto = 1.0\n",
                "faults[0].channel",
                "unknown channel \"meas.y3\"",
            ),
            (
                "[[faults]]\nchannel = \"meas.y1\"\nkind = \"stuck\"\nfrom = 1.5\nto = 2.5\n",
                "faults[0].to",
                "outside the run's 2000 ticks",
            ),
            (
                "[[faults]]\nchannel = \"meas.y1\"\nkind = \"bias\"\nbias = 1.0\nfrom = 0.1\nto = 0.5\n\
                 [[faults]]\nchannel = \"meas.y1\"\nkind = \"stuck\"\nfrom = 0.4\nto = 0.6\n",
                "faults[1]",
                "overlaps faults[0]",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 2000\nfrom = 0.0\nto = 1.0\n",
                "faults[0].ticks",
                "shorter than the run's 2000 ticks",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\nfrom = 0.0\nto = 1.0\n",
                "faults[0].gain",
                "missing",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5\nsd = 1.0\nfrom = 0.0\nto = 1.0\n",
                "faults[0].sd",
                "not a parameter of kind \"scale\"",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"stuck\"\nfrom = 0.8\nto = 0.3\n",
                "faults[0].to",
                "before it starts",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"stuck\"\nto = 0.3\n",
                "faults[0].from",
                "missing",
            ),
            (
                "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"stuck\"\nfrom = 0.1\nfrom_tick = 3\nto = 0.3\n",
                "faults[0].from",
                "not both",
            ),
            (
                "[stages]\ncontroller = \"/bin/true\"\n[[faults]]\nchannel = \"estimate.x2\"\nkind = \"stuck\"\nfrom = 0.1\nto = 0.3\n",
                "faults[0].channel",
                "external executable",
            ),
        ];
        for (body, key, msg) in cases {
            let e = err(&with(body), &[]);
            assert_eq!(e.key, key, "{e}");
            assert!(e.msg.contains(msg), "{e}");
            assert!(e.to_string().starts_with("x.toml: faults["), "{e}");
        }
        let e = err(
            &with("[[faults]]\nchannel = \"cmd.fa\"\nkind = \"freeze\"\n"),
            &[],
        );
        assert_eq!(e.key, "faults[0].kind", "{e}");
    }
}
