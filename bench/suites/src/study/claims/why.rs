//! The facts a "why" states about its row's numbers, built from those numbers (never typed), and
//! [`contradiction`], which reads a why back against its row: the unit test over every claim
//! fails when a why says "lies within" while the interval reaches outside, "rises" while the
//! ratio lies below its reference, and so on.
//!
//! The phrases the builders write and the checker reads: "lies within ±B" / "lies within [A, B]"
//! / "reaches outside ±B" / "reaches outside [A, B]" (the whole 95 % interval against a bound),
//! "lies above R" / "lies below R" / "touches R" (the whole interval against a number), and the
//! verbs "rises" / "raises" / "falls" / "lowers" (the row's mean against its rule's
//! reference). A why that speaks of another number than its row's says so with a value, never
//! with these phrases.

use super::types::{Claim, Reading};
use crate::study::verdict::Rule;
use qc_analysis::fmt::fmt_sig;
use qc_analysis::stats::Summary;

/// The interval of a summary (a single value is its own interval).
fn interval(s: &Summary) -> (f64, f64) {
    if s.ci95_lo.is_finite() && s.ci95_hi.is_finite() {
        (s.ci95_lo, s.ci95_hi)
    } else {
        (s.mean, s.mean)
    }
}

/// Where the whole 95 % interval of `s` lies against `r`: "the whole 95 % interval lies below
/// R" / "lies above R" / "the 95 % interval touches R".
pub(super) fn side(s: &Summary, r: f64) -> String {
    let (lo, hi) = interval(s);
    let rs = fmt_sig(r, 4);
    if hi < r {
        format!("the whole 95 % interval lies below {rs}")
    } else if lo > r {
        format!("the whole 95 % interval lies above {rs}")
    } else {
        format!("the 95 % interval touches {rs}")
    }
}

/// The row's effect against its reference `r` in a verb: "rises" / "falls" when the whole
/// interval is on one side, else "does not move clearly".
pub(super) fn moves(s: &Summary, r: f64) -> &'static str {
    let (lo, hi) = interval(s);
    if lo > r {
        "rises"
    } else if hi < r {
        "falls"
    } else {
        "does not move clearly"
    }
}

/// The whole 95 % interval of `s` against the symmetric bound ±b: "lies within ±b" or
/// "reaches outside ±b (its far end: X)".
pub(super) fn within_sym(s: &Summary, b: f64, unit: &str) -> String {
    let (lo, hi) = interval(s);
    let bs = fmt_sig(b, 3);
    if lo >= -b && hi <= b {
        format!(
            "the whole 95 % interval [{}, {}] lies within ±{bs}{unit}",
            fmt_sig(lo, 4),
            fmt_sig(hi, 4)
        )
    } else {
        let far = if lo.abs() > hi.abs() { lo } else { hi };
        format!(
            "the 95 % interval [{}, {}] reaches outside ±{bs}{unit} (its far end: {}{unit})",
            fmt_sig(lo, 4),
            fmt_sig(hi, 4),
            fmt_sig(far, 4)
        )
    }
}

/// A number at the start of `t` (after spaces): "1", "-0.25", "1.5e-3"; a sentence's full stop
/// is not part of it.
fn leading_number(t: &str) -> Option<f64> {
    let t = t.trim_start();
    let end = t
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e' || c == '+'))
        .map_or(t.len(), |(i, _)| i);
    t[..end].trim_end_matches('.').parse().ok()
}

/// Every number that follows `phrase` in `why`.
fn after<'a>(why: &'a str, phrase: &'a str) -> impl Iterator<Item = Option<f64>> + 'a {
    why.match_indices(phrase)
        .map(move |(i, _)| leading_number(&why[i + phrase.len()..]))
}

/// Whether `why` has `word` as a whole word.
fn has_word(why: &str, word: &str) -> bool {
    why.match_indices(word).any(|(i, _)| {
        let before = why[..i].chars().last();
        let after = why[i + word.len()..].chars().next();
        !before.is_some_and(char::is_alphanumeric) && !after.is_some_and(char::is_alphanumeric)
    })
}

/// The reference a rule measures an effect from (a ratio's 1, a change's 0), if it has one.
fn reference(rule: &Rule) -> Option<f64> {
    match *rule {
        Rule::Effect { reference } | Rule::Direction { reference, .. } => Some(reference),
        _ => None,
    }
}

/// What in `why` contradicts the row `r` judged by `rule`, if anything.
fn contradicts(why: &str, r: &Reading, rule: &Rule) -> Option<String> {
    if r.bench_text.is_some() || r.bench.n == 0 {
        return None;
    }
    let (lo, hi) = interval(&r.bench);
    let bad = |what: &str| Some(format!("says `{what}` but the interval is [{lo}, {hi}]"));
    for b in after(why, "lies within ±").flatten() {
        if !(lo >= -b && hi <= b) {
            return bad(&format!("lies within ±{b}"));
        }
    }
    for b in after(why, "reaches outside ±").flatten() {
        if lo >= -b && hi <= b {
            return bad(&format!("reaches outside ±{b}"));
        }
    }
    for x in after(why, "lies above ").flatten() {
        if lo <= x {
            return bad(&format!("lies above {x}"));
        }
    }
    for x in after(why, "lies below ").flatten() {
        if hi >= x {
            return bad(&format!("lies below {x}"));
        }
    }
    for x in after(why, "touches ").flatten() {
        if lo > x || hi < x {
            return bad(&format!("touches {x}"));
        }
    }
    let up = ["rises", "raises"].iter().find(|w| has_word(why, w));
    let down = ["falls", "lowers"].iter().find(|w| has_word(why, w));
    if up.is_some() || down.is_some() {
        let Some(rf) = reference(rule) else {
            return Some("says the row rises or falls, but its rule has no reference".into());
        };
        if let Some(w) = up.filter(|_| lo <= rf) {
            return bad(&format!("{w} (from {rf})"));
        }
        if let Some(w) = down.filter(|_| hi >= rf) {
            return bad(&format!("{w} (from {rf})"));
        }
    }
    None
}

/// What in a claim's whys (under every reading) contradicts its row, if anything, with the
/// claim's id.
pub fn contradiction(c: &Claim) -> Option<String> {
    c.readings().iter().find_map(|r| {
        contradicts(&r.why, r, &c.rule).map(|e| format!("{}: the why \"{}\" {e}", c.id, r.why))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn claim(values: &[f64], rule: Rule, why: &str) -> Claim {
        Claim::new("id", "claim", "t", 1.0, Summary::of(values), rule, why)
    }
    const RATIO: Rule = Rule::Effect { reference: 1.0 };

    #[test]
    fn within_is_read_against_the_interval() {
        let change = [-1.4, -1.2, -1.3, -1.1];
        let within = Rule::Within { lo: -1.0, hi: 1.0 };
        let c = claim(&change, within, "The whole interval lies within ±1 %.");
        assert!(contradiction(&c).is_some(), "the interval is outside ±1");
        let built = within_sym(&c.bench, 1.0, " %");
        assert!(built.contains("reaches outside ±1.00 %"), "{built}");
        assert!(contradiction(&claim(&change, within, &built)).is_none());
        let small = [-0.2, 0.1, 0.0, -0.1];
        let built = within_sym(&Summary::of(&small), 1.0, " %");
        assert!(built.contains("lies within ±1.00 %"), "{built}");
        assert!(contradiction(&claim(&small, within, &built)).is_none());
        assert!(contradiction(&claim(&small, within, "It reaches outside ±1 %.")).is_some());
    }

    #[test]
    fn rises_and_falls_are_read_against_the_reference() {
        let below = [0.92, 0.93, 0.94, 0.93];
        assert!(contradiction(&claim(&below, RATIO, "a_w rises with the lighter load.")).is_some());
        assert!(contradiction(&claim(&below, RATIO, "a_w falls.")).is_none());
        assert!(contradiction(&claim(&below, RATIO, "It lowers a_w.")).is_none());
        let above = [1.1, 1.2, 1.15, 1.12];
        assert!(contradiction(&claim(&above, RATIO, "OSMC lowers a_w.")).is_some());
        assert!(contradiction(&claim(&above, RATIO, "a_w raises.")).is_none());
        let level = Rule::Level;
        assert!(contradiction(&claim(&above, level, "It rises.")).is_some());
        // "rises" inside another word is not the verb.
        assert!(contradiction(&claim(&below, RATIO, "enterprises")).is_none());
    }

    #[test]
    fn sides_are_read_against_their_number() {
        let below = Summary::of(&[0.92, 0.93, 0.94, 0.93]);
        assert_eq!(moves(&below, 1.0), "falls");
        let s = side(&below, 1.0);
        assert!(s.ends_with("lies below 1.000"), "{s}");
        let c = claim(&[0.92, 0.93, 0.94, 0.93], RATIO, &format!("{s}."));
        assert!(contradiction(&c).is_none());
        for wrong in ["It lies above 1.", "It touches 1.", "It lies below 0.9."] {
            let c = claim(&[0.92, 0.93, 0.94, 0.93], RATIO, wrong);
            assert!(contradiction(&c).is_some(), "{wrong}");
        }
        let across = Summary::of(&[0.9, 1.1, 1.0, 0.95]);
        assert_eq!(side(&across, 1.0), "the 95 % interval touches 1.000");
        assert_eq!(moves(&across, 1.0), "does not move clearly");
    }

    #[test]
    fn the_alternative_reading_is_read_too() {
        let mut c = claim(&[0.92, 0.93, 0.94, 0.93], RATIO, "a_w falls.");
        let mut alt = claim(&[1.1, 1.2, 1.15, 1.12], RATIO, "a_w falls.").reading();
        c.alt = Some(alt.clone());
        assert!(contradiction(&c).is_some());
        alt.why = "a_w rises.".into();
        c.alt = Some(alt);
        assert!(contradiction(&c).is_none());
    }
}
