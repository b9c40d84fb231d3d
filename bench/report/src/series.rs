//! The series a report's tables and figures are made of, computed from the runs: a run's active
//! phase as columns, its d_s0 phase, the band-averaged PSD of its sprung acceleration, and the
//! sorted loop latency of a ring. (Drawing them is [`crate::figures`]'s.)

use crate::{LatencyData, ReportRun};
use qc_stages::metrics::{one_sided_psd, wk_gain};
use qc_stages::score::FS_HZ;
use qc_stages::types::{Ds0Stop, TickRecord};

/// A run's active phase as columns (time from switch-on in s; accelerations, mm and N).
pub struct RunSeries {
    /// The first active tick (t = 0).
    pub k0: u64,
    pub t: Vec<f64>,
    pub acc_s: Vec<f64>,
    pub x2_mm: Vec<f64>,
    pub x1_mm: Vec<f64>,
    pub fa: Vec<f64>,
}

impl RunSeries {
    pub fn new(run: &ReportRun) -> Self {
        let recs = run.records;
        let start = recs
            .iter()
            .position(|r| r.cmd.active != 0)
            .unwrap_or(recs.len());
        let active = &recs[start..];
        let k0 = active.first().map(|r| r.k).unwrap_or(0);
        RunSeries {
            k0,
            t: active
                .iter()
                .map(|r| (r.k as f64 - k0 as f64) / FS_HZ)
                .collect(),
            acc_s: active.iter().map(|r| r.plant.acc_s).collect(),
            x2_mm: active.iter().map(|r| r.plant.x2 * 1000.0).collect(),
            x1_mm: active.iter().map(|r| r.plant.x1 * 1000.0).collect(),
            fa: active.iter().map(|r| r.cmd.fa).collect(),
        }
    }
}

pub const PSD_F_LO: f64 = 0.1;
pub const PSD_F_HI: f64 = 100.0;
const PSD_BANDS_PER_DECADE: f64 = 20.0;

/// `(f, S, |Wk|^2 S)` band-averaged over log-spaced bands between 0.1 and 100 Hz.
pub fn psd_bands(x: &[f64]) -> Vec<(f64, f64, f64)> {
    let (freqs, psd) = one_sided_psd(x, FS_HZ);
    let nb = ((PSD_F_HI / PSD_F_LO).log10() * PSD_BANDS_PER_DECADE).round() as usize;
    let mut acc = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); nb];
    for (&f, &s) in freqs.iter().zip(&psd) {
        if !(PSD_F_LO..PSD_F_HI).contains(&f) || !s.is_finite() {
            continue;
        }
        let b = (((f / PSD_F_LO).log10() * PSD_BANDS_PER_DECADE).floor() as usize).min(nb - 1);
        let w2 = wk_gain(f).powi(2);
        let a = &mut acc[b];
        a.0 += f;
        a.1 += s;
        a.2 += w2 * s;
        a.3 += 1;
    }
    acc.into_iter()
        .filter(|a| a.3 > 0)
        .map(|(f, s, ws, n)| (f / n as f64, s / n as f64, ws / n as f64))
        .collect()
}

/// A run's d_s0 phase: the ticks before the switch-on whose `est.stop` is a phase value.
pub struct Ds0Phase {
    /// Time since the run's first tick, s.
    pub t: Vec<f64>,
    pub ds0_mm: Vec<f64>,
    pub p55: Vec<f64>,
    /// (time of the end of the phase (its length, s), estimate there (mm), P55 there, how).
    pub stop: Option<(f64, f64, f64, Ds0Stop)>,
}

impl Ds0Phase {
    pub fn of(records: &[TickRecord]) -> Option<Ds0Phase> {
        let k0 = records.first()?.k;
        let mut ph = Ds0Phase {
            t: Vec::new(),
            ds0_mm: Vec::new(),
            p55: Vec::new(),
            stop: None,
        };
        for r in records.iter().take_while(|r| r.cmd.active == 0) {
            let how = match Ds0Stop::from_u32(r.est.stop) {
                Some(Ds0Stop::Fixed) | None => continue,
                Some(h) => h,
            };
            let t = (r.k - k0) as f64 / FS_HZ;
            ph.t.push(t);
            ph.ds0_mm.push(r.est.ds0 * 1000.0);
            ph.p55.push(r.est.p55);
            if how != Ds0Stop::Running && ph.stop.is_none() {
                ph.stop = Some((t + 1.0 / FS_HZ, r.est.ds0 * 1000.0, r.est.p55, how));
            }
        }
        (!ph.t.is_empty()).then_some(ph)
    }
}

/// The loop latency of one series: its sorted values and the quantiles the figure marks.
pub struct LatencyStats {
    pub label: String,
    /// Finite values, sorted.
    pub sorted: Vec<f64>,
    pub n: usize,
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}
impl LatencyStats {
    pub fn of(label: &str, values: &[f64]) -> Option<LatencyStats> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if sorted.is_empty() {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let n = sorted.len();
            let idx = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
            sorted[idx]
        };
        Some(LatencyStats {
            label: label.to_string(),
            n: sorted.len(),
            p50: q(0.5),
            p99: q(0.99),
            p999: q(0.999),
            max: *sorted.last().unwrap_or(&0.0),
            sorted,
        })
    }

    /// Bin edges: log-spaced when the tail is long (max > 20 p50 and all values positive).
    pub fn edges(&self) -> (bool, Vec<f64>) {
        let min = self.sorted[0];
        let max = self.max;
        let log = min > 0.0 && self.p50 > 0.0 && max > 20.0 * self.p50;
        if log {
            // max > 20 min, so [lo, hi] holds at least one power of ten (a labelled tick).
            let lo = min / 1.25;
            let hi = max * 1.05;
            let per_decade = 30.0;
            let nb = (((hi / lo).log10() * per_decade).ceil() as usize).max(1);
            let edges = (0..=nb)
                .map(|i| lo * 10f64.powf(i as f64 / per_decade))
                .collect();
            (true, edges)
        } else {
            let (lo, hi) = if max > min {
                (min, max + (max - min) * 1e-9)
            } else {
                (min - 0.5, max + 0.5)
            };
            let nb = 120;
            let w = (hi - lo) / nb as f64;
            (false, (0..=nb).map(|i| lo + w * i as f64).collect())
        }
    }

    pub fn counts(&self, edges: &[f64]) -> Vec<u64> {
        let mut counts = vec![0u64; edges.len().saturating_sub(1)];
        let mut b = 0;
        for &v in &self.sorted {
            while b + 1 < counts.len() && v >= edges[b + 1] {
                b += 1;
            }
            if let Some(c) = counts.get_mut(b) {
                *c += 1;
            }
        }
        counts
    }
}

/// The latency statistics of every series that has a value.
pub fn latency_stats(data: &[LatencyData]) -> Vec<LatencyStats> {
    data.iter()
        .filter_map(|l| LatencyStats::of(&l.label, l.loop_latency_us))
        .collect()
}
