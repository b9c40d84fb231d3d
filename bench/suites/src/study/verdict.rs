//! The verdict rule: how a thesis value and the bench's summary over seeds become **holds**,
//! **holds in direction, not in size** or **does not hold**. The rule is stated in the report
//! by [`RULE_TEXT`]; the unit tests below pin every branch.

use qc_analysis::stats::Summary;

/// What kind of statement a claim is, and so how it is judged. A thesis value outside the
/// bench's 95 % interval never holds: no tolerance widens the interval (the digits of a
/// deterministic number, which has no interval over seeds, are its printed precision).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// An effect against a reference (a ratio against 1, a change against 0): the thesis's
    /// value says the direction (its side of the reference) and the size (its value).
    Effect { reference: f64 },
    /// A direction without a printed size: the value lies above (or below) the reference.
    Direction { reference: f64, above: bool },
    /// An absolute level: holds when the thesis's value is in the bench's 95 % interval.
    Level,
    /// A bound: holds when the whole 95 % interval lies in [lo, hi].
    Within { lo: f64, hi: f64 },
    /// A deterministic number printed to some digits: holds when the bench's value is within one
    /// unit of the last printed digit (`half_unit` is half of it), widened by the caller by what
    /// the rounding of the thesis's own inputs can move (e.g. its d̂s0 printed to 0.1 mm).
    Digits { half_unit: f64 },
}

impl Rule {
    /// What the rule asks of the bench's numbers for **holds**, in a few words (printed beside
    /// every verdict).
    pub fn tolerance(&self) -> String {
        use qc_analysis::fmt::fmt_sig;
        match *self {
            Rule::Effect { reference } => format!(
                "thesis in the 95 % CI (direction: the CI on its side of {})",
                fmt_sig(reference, 4)
            ),
            Rule::Direction { reference, above } => format!(
                "the 95 % CI {} {}",
                if above { "above" } else { "below" },
                fmt_sig(reference, 4)
            ),
            Rule::Level => "thesis in the 95 % CI".into(),
            Rule::Within { lo, hi } if lo == -hi => {
                format!("the 95 % CI within ±{}", fmt_sig(hi, 3))
            }
            Rule::Within { lo, hi } => format!(
                "the 95 % CI within [{}, {}]",
                fmt_sig(lo, 4),
                fmt_sig(hi, 4)
            ),
            Rule::Digits { half_unit } => format!(
                "within ±{:.1e} (direction: within {} %)",
                2.0 * half_unit,
                fmt_sig(DIGITS_NEAR * 100.0, 1)
            ),
        }
    }
}

/// The three verdicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    Holds,
    DirectionOnly,
    DoesNotHold,
}

impl Verdict {
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DirectionOnly => "holds in direction, not in size",
            Verdict::DoesNotHold => "does not hold",
        }
    }
    /// The verdict in bold, for the tables.
    pub fn md(self) -> String {
        format!("**{}**", self.as_str())
    }
}

/// A deterministic number that misses the printed digits but is within this relative distance
/// of the thesis's value holds in direction (the same sign and nearly the same value).
pub const DIGITS_NEAR: f64 = 0.05;

/// The rule in words, for the report.
pub const RULE_TEXT: &str = "\
Each claim is judged from the bench's mean and its 95 % confidence interval (Student's t over \
the seeds; per-seed paired ratios or differences where two cases are compared):

- **effect** (a ratio against 1, a change against 0): **holds** when the thesis's value is inside \
the 95 % interval (which then lies on the thesis's side of the reference); **holds in direction, \
not in size** when the whole interval lies on the thesis's side of the reference but the thesis's \
value is outside it; **does not hold** when the interval touches the reference or lies on the \
other side;
- **direction** (no printed size): **holds** when the whole interval lies on the stated side, \
else **does not hold**;
- **level** (an absolute value, a share of seeds): **holds** when the thesis's value is inside the \
interval, else **does not hold**;
- **bound**: **holds** when the whole interval lies within the bound, else **does not hold**;
- **digits** (a deterministic design number): **holds** when the bench's value is within one unit \
of the thesis's last printed digit plus how far the bench's own value moves when the thesis's \
inputs move within their printed rounding (Table 7.7: its d̂s0, printed to 0.1 mm, ± 0.05 mm), \
**holds in direction, not in size** when it is within 5 % of it, else **does not hold**.

A thesis value outside the bench's 95 % interval never holds: no tolerance widens the interval. \
Each row prints its rule's tolerance (the column *tolerance*).";

/// The interval of a summary; a single value (n = 1, or no spread) is its own interval.
fn interval(s: &Summary) -> (f64, f64) {
    if s.ci95_lo.is_finite() && s.ci95_hi.is_finite() {
        (s.ci95_lo, s.ci95_hi)
    } else {
        (s.mean, s.mean)
    }
}

/// Judges the bench's `s` against the thesis's value `thesis` by `rule`.
pub fn verdict(rule: &Rule, thesis: f64, s: &Summary) -> Verdict {
    let (lo, hi) = interval(s);
    if !(s.mean.is_finite() && lo.is_finite() && hi.is_finite()) {
        return Verdict::DoesNotHold;
    }
    let inside = thesis >= lo && thesis <= hi;
    match *rule {
        Rule::Effect { reference } => {
            let above = thesis > reference;
            let side = if above {
                lo > reference
            } else {
                hi < reference
            };
            if !side || thesis == reference {
                return Verdict::DoesNotHold;
            }
            if inside {
                Verdict::Holds
            } else {
                Verdict::DirectionOnly
            }
        }
        Rule::Direction { reference, above } => {
            if (above && lo > reference) || (!above && hi < reference) {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            }
        }
        Rule::Level => {
            if inside {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            }
        }
        Rule::Within { lo: a, hi: b } => {
            if lo >= a && hi <= b {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            }
        }
        Rule::Digits { half_unit } => {
            let d = (s.mean - thesis).abs();
            if d <= 2.0 * half_unit * (1.0 + 1e-9) {
                Verdict::Holds
            } else if d <= DIGITS_NEAR * thesis.abs() {
                Verdict::DirectionOnly
            } else {
                Verdict::DoesNotHold
            }
        }
    }
}

/// Half a unit of the last digit of a number printed as `printed` ("0.05157" -> 5e-6).
pub fn half_unit_of(printed: &str) -> f64 {
    let decimals = printed
        .split_once('.')
        .map(|(_, d)| d.trim_end_matches(|c: char| !c.is_ascii_digit()).len())
        .unwrap_or(0);
    0.5 * 10f64.powi(-(decimals as i32))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(values: &[f64]) -> Summary {
        Summary::of(values)
    }

    #[test]
    fn effect_needs_the_side_and_then_the_size() {
        let r = Rule::Effect { reference: 1.0 };
        // Bench 0.80 +- small, thesis 0.796: holds.
        let b = s(&[0.79, 0.80, 0.81, 0.80]);
        assert_eq!(verdict(&r, 0.796, &b), Verdict::Holds);
        // Bench 0.95 (effect -0.05) against the thesis's -0.20: a quarter of the size.
        let b = s(&[0.94, 0.95, 0.96, 0.95]);
        assert_eq!(verdict(&r, 0.796, &b), Verdict::DirectionOnly);
        // The thesis outside the interval never holds, however near in size (once the rule
        // held anything between half and twice the thesis's effect).
        let b = s(&[0.899, 0.9, 0.901]);
        assert_eq!(verdict(&r, 0.8, &b), Verdict::DirectionOnly);
        let b = s(&[0.579, 0.58, 0.581]);
        assert_eq!(verdict(&r, 0.8, &b), Verdict::DirectionOnly);
        // The interval touching 1: no effect shown.
        let b = s(&[0.9, 1.05, 0.95, 1.0]);
        assert_eq!(verdict(&r, 0.796, &b), Verdict::DoesNotHold);
        // The other side.
        let b = s(&[1.1, 1.2, 1.15]);
        assert_eq!(verdict(&r, 0.796, &b), Verdict::DoesNotHold);
        // A change against 0 above it.
        let r0 = Rule::Effect { reference: 0.0 };
        let b = s(&[2.5, 2.6, 2.7]);
        assert_eq!(verdict(&r0, 2.67, &b), Verdict::Holds);
        assert_eq!(verdict(&r0, 2.9, &b), Verdict::DirectionOnly);
        assert_eq!(verdict(&r0, 10.0, &b), Verdict::DirectionOnly);
        assert_eq!(verdict(&r0, -1.0, &b), Verdict::DoesNotHold);
        // Every seed equal (no spread): the value is its own interval.
        let b = s(&[0.5, 0.5, 0.5]);
        assert_eq!(verdict(&r, 0.5, &b), Verdict::Holds);
    }

    /// Table 7.2 full under tau: the thesis's -0.05 % against the bench's +0.88 % [0.49, 1.27]
    /// held while a level held anything within 1 percentage point of the mean. A thesis value
    /// outside the interval never holds, by any rule that has an interval.
    #[test]
    fn a_thesis_value_outside_the_interval_never_holds() {
        let tau_full = s(&[0.2, 0.9, 1.8, 0.1, 1.4, 0.5, 1.3, 0.85]);
        assert!(tau_full.ci95_lo > -0.05 && (tau_full.mean + 0.05).abs() < 1.0);
        assert_eq!(
            verdict(&Rule::Level, -0.05, &tau_full),
            Verdict::DoesNotHold
        );
        for (rule, thesis) in [
            (Rule::Level, 0.0),
            (Rule::Level, 2.0),
            (Rule::Effect { reference: 0.0 }, 0.3),
            (Rule::Effect { reference: 0.0 }, 1.5),
            (Rule::Effect { reference: 2.0 }, 1.5),
        ] {
            let v = verdict(&rule, thesis, &tau_full);
            assert_ne!(v, Verdict::Holds, "{rule:?} thesis {thesis}");
        }
        assert_eq!(verdict(&Rule::Level, 0.8, &tau_full), Verdict::Holds);
        assert_eq!(
            verdict(&Rule::Effect { reference: 0.0 }, 0.8, &tau_full),
            Verdict::Holds
        );
    }

    #[test]
    fn direction_level_bound_and_digits() {
        let b = s(&[1.1, 1.2, 1.15]);
        let up = Rule::Direction {
            reference: 1.0,
            above: true,
        };
        let down = Rule::Direction {
            reference: 1.0,
            above: false,
        };
        assert_eq!(verdict(&up, f64::NAN, &b), Verdict::Holds);
        assert_eq!(verdict(&down, f64::NAN, &b), Verdict::DoesNotHold);

        let lv = Rule::Level;
        assert_eq!(verdict(&lv, 1.15, &b), Verdict::Holds); // inside the interval
        assert_eq!(verdict(&lv, 2.0, &b), Verdict::DoesNotHold);
        let tight = s(&[1.0, 1.0, 1.0]);
        assert_eq!(verdict(&lv, 1.0, &tight), Verdict::Holds);
        assert_eq!(verdict(&lv, 1.009, &tight), Verdict::DoesNotHold);

        let w = Rule::Within { lo: -1.0, hi: 1.0 };
        assert_eq!(
            verdict(&w, f64::NAN, &s(&[-0.5, -0.6, -0.4])),
            Verdict::Holds
        );
        assert_eq!(
            verdict(&w, f64::NAN, &s(&[-0.9, -1.2, -0.95])),
            Verdict::DoesNotHold
        );

        let d = Rule::Digits {
            half_unit: half_unit_of("-1.6838"),
        };
        assert!((half_unit_of("-1.6838") - 5e-5).abs() < 1e-15);
        assert!((half_unit_of("0.05157") - 5e-6).abs() < 1e-16);
        assert_eq!(half_unit_of("33"), 0.5);
        assert_eq!(verdict(&d, -1.6838, &s(&[-1.68384])), Verdict::Holds);
        assert_eq!(verdict(&d, -1.6838, &s(&[-1.68389])), Verdict::Holds);
        assert_eq!(
            verdict(&d, -1.6838, &s(&[-1.68392])),
            Verdict::DirectionOnly
        );
        assert_eq!(verdict(&d, -1.6838, &s(&[-1.70])), Verdict::DirectionOnly);
        assert_eq!(verdict(&d, -1.6838, &s(&[-2.0])), Verdict::DoesNotHold);
        // Every rule states its tolerance.
        assert_eq!(lv.tolerance(), "thesis in the 95 % CI");
        assert_eq!(w.tolerance(), "the 95 % CI within ±1.00");
        assert_eq!(d.tolerance(), "within ±1.0e-4 (direction: within 5 %)");
        // No value: never holds.
        assert_eq!(verdict(&lv, 1.0, &s(&[])), Verdict::DoesNotHold);
        assert!(Verdict::Holds < Verdict::DirectionOnly);
    }
}
