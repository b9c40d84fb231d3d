//! Tables 7.5-7.7: the sliding-surface eigenvalues of the OSMC design and the gain change of a
//! wrong d̂s0 (deterministic: no runs).

use super::types::{Claim, Section};
use crate::study::verdict::{half_unit_of, verdict, Rule, Verdict};
use qc_analysis::fmt::{fmt_sig, md_table};
use qc_analysis::stats::Summary;
use qc_stages::design::{design_osmc, DEFAULT_DELTA};
use qc_stages::params::CarParams;

/// The section of Tables 7.5-7.7.
pub(super) fn section() -> Section {
    let car = CarParams::default();
    let mut sec = Section {
        title: "Tables 7.5-7.7: sliding-surface eigenvalues and the gain change".into(),
        intro: "Deterministic: the OSMC design of `bench design` (`design_osmc`) for the d̂s0 the thesis's controller held (its estimates -0.1519 and -0.2001 m), with the printed weights; and the change of the effective gain U ms_hat / ms of eq 7.2 for the thesis's estimates d̂s0 (columns) on the real loads (rows), in %. `bench design --ds0 D --delta D1,D2,D3` prints the same eigenvalues.".into(),
        ..Default::default()
    };
    eigenvalue_claims(&car, &mut sec);
    gain_change_claims(&car, &mut sec);
    sec
}

/// The bench's sliding-motion eigenvalues for the weights delta and the design's d̂s0: (the real
/// eigenvalue, the pair's real part, its |imaginary part|) and their text.
fn design_eigenvalues(car: &CarParams, delta: [f64; 3], ds0: f64) -> ([f64; 3], String) {
    match design_osmc(car, car.ms(ds0), delta) {
        Ok(des) => {
            let e = des.sliding_eigenvalues;
            let real = e
                .iter()
                .find(|x| x[1] == 0.0)
                .copied()
                .unwrap_or([f64::NAN, 0.0]);
            let pair = e
                .iter()
                .find(|x| x[1] != 0.0)
                .copied()
                .unwrap_or([f64::NAN, f64::NAN]);
            let v = [real[0], pair[0], pair[1].abs()];
            (v, format!("{:.4}, {:.4} ± {:.4}i", v[0], v[1], v[2]))
        }
        Err(e) => ([f64::NAN; 3], format!("design failed: {e}")),
    }
}

/// The worst verdict of the three printed numbers against the bench's.
fn worst_verdict(printed: &[&str; 3], bench: &[f64; 3]) -> Verdict {
    let mut worst = Verdict::Holds;
    for (k, p) in printed.iter().enumerate() {
        let t: f64 = p.parse().unwrap_or(f64::NAN);
        let v = verdict(
            &Rule::Digits {
                half_unit: half_unit_of(p),
            },
            t,
            &Summary::of(&[bench[k]]),
        );
        worst = worst.max(v);
    }
    worst
}

/// Tables 7.5 and 7.6: the eigenvalues of four designs.
fn eigenvalue_claims(car: &CarParams, sec: &mut Section) {
    let d = DEFAULT_DELTA;
    let designs: [(&str, [f64; 3], f64, [&str; 3]); 4] = [
        (
            "δ as printed, d̂s0 = -0.1519",
            d,
            -0.1519,
            ["-1.6838", "-15.7499", "61.3728"],
        ),
        (
            "δ3 / 2, d̂s0 = -0.1519",
            [d[0], d[1], d[2] / 2.0],
            -0.1519,
            ["-2.4030", "-22.2621", "59.0151"],
        ),
        (
            "δ as printed, d̂s0 = -0.2001",
            d,
            -0.2001,
            ["-1.6888", "-20.8871", "59.7216"],
        ),
        (
            "δ2 / 2, d̂s0 = -0.2001",
            [d[0], d[1] / 2.0, d[2]],
            -0.2001,
            ["-1.18715", "-18.4616", "60.7105"],
        ),
    ];
    let mut rows = Vec::new();
    for (label, delta, ds0, printed) in designs {
        let (bench, text) = design_eigenvalues(car, delta, ds0);
        let worst = worst_verdict(&printed, &bench);
        let thesis_text = format!("{}, {} ± {}i", printed[0], printed[1], printed[2]);
        rows.push(vec![
            label.to_string(),
            thesis_text.clone(),
            text.clone(),
            worst.md(),
        ]);
        let mut c = Claim::new(
            format!("7.5/7.6 {label}"),
            format!("sliding-motion eigenvalues for {label}"),
            thesis_text,
            printed[0].parse().unwrap_or(f64::NAN),
            Summary::of(&[bench[0]]),
            Rule::Digits { half_unit: half_unit_of(printed[0]) },
            "Worst of the three printed numbers (the real eigenvalue, the real and imaginary part of the pair).",
        );
        c.verdict = worst;
        c.bench_text = Some(text);
        c.headline = true;
        sec.claims.push(c);
    }
    sec.details.push(format!(
        "**Tables 7.5 and 7.6** (Table 7.5's third row is Table 7.6's first, and Table 7.6's third is Table 7.5's first):\n\n{}",
        md_table(&["design", "thesis", "bench", "verdict"], &rows)
    ));
}

/// Table 7.7: the gain change of the thesis's estimates on the real loads.
fn gain_change_claims(car: &CarParams, sec: &mut Section) {
    let real = [-0.15092, -0.175, -0.2];
    let hat = [-0.1519, -0.1762, -0.2001];
    let t77 = [
        ["0.6747", "17.1491", "33.5120"],
        ["-13.4590", "0.7024", "14.7682"],
        ["-24.5561", "-12.2105", "0.05157"],
    ];
    let names = ["unloaded", "half", "full"];
    let mut rows = Vec::new();
    for r in 0..3 {
        let mut row = vec![names[r].to_string()];
        for a in 0..3 {
            let b = gain_change(car, hat[a], real[r]);
            let shift = input_rounding_shift(car, hat[a], real[r]);
            let t: f64 = t77[r][a].parse().unwrap_or(f64::NAN);
            let c = Claim::new(
                format!("7.7 real {}, design {}", names[r], names[a]),
                format!("gain change {} %", t77[r][a]),
                format!("{} %", t77[r][a]),
                t,
                Summary::of(&[b]),
                Rule::Digits { half_unit: half_unit_of(t77[r][a]) + shift / 2.0 },
                format!("100 (ms(d̂s0) / ms(d_s0) - 1), eq 7.2. The thesis's d̂s0 is printed to 0.1 mm: over d̂s0 ± 0.05 mm this cell moves by up to {} percentage points, which the tolerance includes.", fmt_sig(shift, 2)),
            );
            row.push(format!(
                "{} ({}) {}",
                fmt_sig(b, 5),
                t77[r][a],
                c.verdict.md()
            ));
            let quoted = (r == 2 && a == 0) || (r == 0 && a == 2);
            sec.claims.push(c.headline_if(quoted));
        }
        rows.push(row);
    }
    sec.details.push(format!(
        "**Table 7.7**, the bench's gain change in % (the thesis's in parentheses) and the verdict; rows: the real load, columns: the thesis's estimate the controller holds:\n\n{}",
        md_table(&["real \\ design", "d̂s0 = -0.1519", "-0.1762", "-0.2001"], &rows)
    ));
    sec.details.push(unloaded_row_note(car, &hat, &t77[0]));
}

/// The gain change of eq 7.2 in %: a controller holding `hat` on a car whose d_s0 is `real`.
fn gain_change(car: &CarParams, hat: f64, real: f64) -> f64 {
    100.0 * (car.ms(hat) / car.ms(real) - 1.0)
}

/// How far the gain change moves when `hat` moves within the rounding of its print (0.1 mm, so
/// ± 0.05 mm): the thesis computed its cell from the unrounded estimate, which the bench does not
/// know, so a cell can differ from the bench's by this much with both right.
fn input_rounding_shift(car: &CarParams, hat: f64, real: f64) -> f64 {
    let b = gain_change(car, hat, real);
    [hat - 5e-5, hat + 5e-5]
        .iter()
        .map(|h| (gain_change(car, *h, real) - b).abs())
        .fold(0.0, f64::max)
}

/// The unloaded row's pattern: its cells differ from the thesis's alike in every column, which a
/// rounding of the estimates (one per column) cannot do; the real unloaded d_s0 that gives the
/// thesis's middle cell (found by bisection) says which input differs.
fn unloaded_row_note(car: &CarParams, hat: &[f64; 3], printed: &[&str; 3]) -> String {
    let target: f64 = printed[1].parse().unwrap_or(f64::NAN);
    let (mut lo, mut hi) = (-0.16, -0.14);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        // The gain change falls as the real d_s0 goes down (a heavier car).
        if gain_change(car, hat[1], mid) > target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let real = 0.5 * (lo + hi);
    let cells: Vec<String> = hat
        .iter()
        .map(|h| fmt_sig(gain_change(car, *h, real), 6))
        .collect();
    format!(
        "The unloaded row differs from the thesis's by about the same amount in every column, while the half and full rows agree to about 0.001 points: not the rounding of the estimates (one per column), but the real unloaded d_s0: the thesis's row is the bench's with d_s0 = {} m (the model's -0.15092 m rounded to 0.1 mm): {} (the thesis: {}).",
        fmt_sig(real, 4),
        cells.join(" / "),
        printed.join(" / ")
    )
}
