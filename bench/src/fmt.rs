//! Number and table formatting for every report: significant digits, a mean with its spread,
//! Markdown tables and their cells. A leaf: it imports nothing of the bench but the statistics'
//! [`Summary`].

use crate::stats::Summary;

/// `v` with `sig` significant digits (scientific notation for very large or small values).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), v);
    }
    let dec = (sig as i32 - 1 - mag).max(0) as usize;
    format!("{v:.dec$}")
}

/// A Markdown table cell's text: pipes escaped, line breaks flattened.
pub fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// "mean ± sd [lo, hi]" (4 significant digits; the sd to 2).
pub fn fmt_summary(s: &Summary) -> String {
    if s.n == 0 {
        return "n/a".into();
    }
    if s.n == 1 || s.sd == 0.0 {
        return format!("{} (n = {})", fmt_sig(s.mean, 4), s.n);
    }
    format!(
        "{} ± {} [{}, {}]",
        fmt_sig(s.mean, 4),
        fmt_sig(s.sd, 2),
        fmt_sig(s.ci95_lo, 4),
        fmt_sig(s.ci95_hi, 4)
    )
}

/// A Markdown table.
pub fn md_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("| {} |\n|", header.join(" | "));
    for _ in header {
        s.push_str("---|");
    }
    s.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|c| md_escape(c)).collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}
