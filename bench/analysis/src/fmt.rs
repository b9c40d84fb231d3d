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

/// How a Markdown table's column is aligned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Text: `---`.
    Left,
    /// Numbers: `--:`.
    Right,
}

/// A Markdown table, every column left-aligned.
pub fn md_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let cols: Vec<(&str, Align)> = header.iter().map(|h| (*h, Align::Left)).collect();
    md_table_aligned(&cols, rows)
}

/// A Markdown table with each column's alignment; the cells are escaped ([`md_escape`]), the
/// header is written as given.
pub fn md_table_aligned(header: &[(&str, Align)], rows: &[Vec<String>]) -> String {
    let mut s = md_table_head(header);
    for r in rows {
        let cells: Vec<String> = r.iter().map(|c| md_escape(c)).collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}

/// A Markdown table's header and separator rows (for tables whose rows are written as they
/// are computed).
pub fn md_table_head(header: &[(&str, Align)]) -> String {
    let names: Vec<&str> = header.iter().map(|(h, _)| *h).collect();
    let mut s = format!("| {} |\n|", names.join(" | "));
    for (_, a) in header {
        s.push_str(match a {
            Align::Left => "---|",
            Align::Right => "--:|",
        });
    }
    s.push('\n');
    s
}
