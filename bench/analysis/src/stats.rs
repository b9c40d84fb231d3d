//! Statistics over seeds: a claim about a controller is a mean over seeds with its spread and
//! a confidence interval, paired by seed when two cases are compared (the same road and the
//! same sensor noise in both, so the per-seed ratio cancels most of the road's variation).

use serde::Serialize;

/// Mean, sample standard deviation and the two-sided 95 % confidence interval of the mean
/// (Student's t with n - 1 degrees of freedom) of a set of values, one per seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n - 1); 0 for one value.
    pub sd: f64,
    pub ci95_lo: f64,
    pub ci95_hi: f64,
    pub min: f64,
    pub median: f64,
    pub max: f64,
}

impl Summary {
    /// The summary of `values` (NaN everywhere for an empty slice).
    pub fn of(values: &[f64]) -> Summary {
        let n = values.len();
        if n == 0 {
            return Summary {
                n,
                mean: f64::NAN,
                sd: f64::NAN,
                ci95_lo: f64::NAN,
                ci95_hi: f64::NAN,
                min: f64::NAN,
                median: f64::NAN,
                max: f64::NAN,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let half = if n > 1 {
            t95(n - 1) * sd / (n as f64).sqrt()
        } else {
            f64::NAN
        };
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        Summary {
            n,
            mean,
            sd,
            ci95_lo: mean - half,
            ci95_hi: mean + half,
            min: sorted[0],
            median: median_of_sorted(&sorted),
            max: sorted[n - 1],
        }
    }

    /// Whether the 95 % interval lies wholly below (`Some(true)`) or above (`Some(false)`)
    /// `x`, or contains it (`None`).
    pub fn below(&self, x: f64) -> Option<bool> {
        if self.ci95_hi < x {
            Some(true)
        } else if self.ci95_lo > x {
            Some(false)
        } else {
            None
        }
    }
}

/// The per-seed ratios `b[i] / a[i]` of two paired runs (same seed at the same index).
pub fn paired_ratios(a: &[f64], b: &[f64]) -> Vec<f64> {
    assert_eq!(
        a.len(),
        b.len(),
        "paired samples need one value per seed in both"
    );
    a.iter().zip(b).map(|(x, y)| y / x).collect()
}

/// The summary of the paired ratios `b / a`.
pub fn paired_ratio(a: &[f64], b: &[f64]) -> Summary {
    Summary::of(&paired_ratios(a, b))
}

/// The index of the median of `values` (the lower median for an even count; ties by index):
/// the rule by which a report picks the one seed it shows as an illustration.
pub fn median_index(values: &[f64]) -> Option<usize> {
    if values.is_empty() {
        return None;
    }
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&i, &j| values[i].total_cmp(&values[j]).then(i.cmp(&j)));
    Some(idx[(values.len() - 1) / 2])
}

fn median_of_sorted(s: &[f64]) -> f64 {
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The 0.975 quantile of Student's t distribution with `df` degrees of freedom (exact table to
/// 30, then the Cornish-Fisher expansion, which is within 1e-4 there).
pub fn t95(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => TABLE[df - 1],
        _ => {
            let z = 1.959_964_f64;
            let v = df as f64;
            z + (z.powi(3) + z) / (4.0 * v)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_values() {
        let s = Summary::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let half = 3.182 * s.sd / 2.0;
        assert!((s.ci95_hi - (2.5 + half)).abs() < 1e-12);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.below(10.0), Some(true));
        assert_eq!(s.below(-10.0), Some(false));
        assert_eq!(s.below(2.5), None);
    }

    #[test]
    fn t_quantile_is_continuous_past_the_table() {
        assert!((t95(30) - t95(31)).abs() < 0.003);
        assert!((t95(1000) - 1.962).abs() < 1e-3);
    }

    #[test]
    fn paired_ratio_and_median_index() {
        let r = paired_ratio(&[2.0, 4.0, 5.0], &[1.0, 1.0, 5.0]);
        assert!((r.mean - (0.5 + 0.25 + 1.0) / 3.0).abs() < 1e-15);
        assert_eq!(median_index(&[3.0, 1.0, 2.0]), Some(2));
        assert_eq!(median_index(&[4.0, 1.0, 3.0, 2.0]), Some(3));
        assert_eq!(median_index(&[]), None);
    }
}
