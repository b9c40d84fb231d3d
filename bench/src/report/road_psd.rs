//! Figure `road_psd.svg`: the road's spatial PSD Phi(Omega) measured from the plant's zr, for
//! both forms of the scenario's road class (`iso8608` and `thesis`) over the same seeds, as the
//! mean over seeds with its 10-90 % band, against the ISO 8608 class lines (docs/model.md section
//! 3). [`RoadPsd::of`] makes the data (plant-only runs, kilometres per seed); the study can draw
//! the same figure with [`write_road_psd_figure`].

use super::style::{
    color, draw_axes, draw_legend, fmt_log_tick, legend_dashed, legend_line, log_range, panel,
    titled, write_svg, Area, DrawResult, PanelLayout,
};
use plotters::prelude::*;
use qc_scenario::Scenario;
use qc_stages::road::{RoadClass, RoadForm, RoadModel};
use qc_stages::road_profile::{ISO_N_HI, ISO_N_LO};
use qc_stages::road_psd::{iso_phi, spatial_psd};
use qc_stages::score::FS_HZ;
use qc_stages::Stage;
use std::path::{Path, PathBuf};

/// The file of the figure inside a report's folder.
pub const FIG_ROAD_PSD: &str = "road_psd.svg";
/// Bands of n per octave in the figure.
const BANDS_PER_OCTAVE: f64 = 4.0;
/// The figure's range of n, cycles/m: the standard's band with an octave on each side.
const N_LO: f64 = ISO_N_LO / 2.0;
const N_HI: f64 = ISO_N_HI * 2.0;

/// One form's measured PSD: per band of n, (centre, 10 %, mean, 90 %) over the seeds.
pub struct FormPsd {
    pub label: String,
    pub bands: Vec<(f64, f64, f64, f64)>,
}

/// The figure's data: the class, the speed, the seeds and the record length, both forms.
pub struct RoadPsd {
    pub class: RoadClass,
    pub speed: f64,
    pub seeds: u64,
    pub length_m: f64,
    pub forms: Vec<FormPsd>,
}

impl RoadPsd {
    /// Both forms of `scn`'s road class at its speed, seeds 1..=`seeds`, each `length_m` long:
    /// the plant alone (Fa = 0) logs zr at 1 kHz. `None` for a road that is not a random road
    /// of a class (flat, a measured profile).
    pub fn of(scn: &Scenario, seeds: u64, length_m: f64) -> Option<RoadPsd> {
        if scn.road.model != RoadModel::Shaped || seeds == 0 {
            return None;
        }
        let ticks = (length_m / scn.road.speed * 1000.0).round() as u64;
        let forms = [(RoadForm::Iso8608, "iso8608"), (RoadForm::Thesis, "thesis")]
            .into_iter()
            .map(|(form, name)| {
                let per_seed: Vec<Vec<f64>> = (1..=seeds)
                    .map(|seed| {
                        let mut s = scn.clone();
                        s.seed = seed;
                        s.road.form = form;
                        let zr = plant_zr(&s, ticks);
                        band_means(&zr, s.road.speed)
                    })
                    .collect();
                FormPsd {
                    label: format!("road.form = \"{name}\""),
                    bands: quantile_bands(&per_seed),
                }
            })
            .collect();
        Some(RoadPsd {
            class: scn.road.class,
            speed: scn.road.speed,
            seeds,
            length_m,
            forms,
        })
    }
}

fn plant_zr(scn: &Scenario, ticks: u64) -> Vec<f64> {
    let mut plant = scn.plant_stage();
    (0..ticks).map(|k| plant.step(k, &0.0).zr).collect()
}

fn band_count() -> usize {
    ((N_HI / N_LO).log2() * BANDS_PER_OCTAVE).round() as usize
}

fn band_centre(b: usize) -> f64 {
    N_LO * 2f64.powf((b as f64 + 0.5) / BANDS_PER_OCTAVE)
}

/// The mean Phi of the periodogram's bins in each band of n (NaN for a band without a bin).
fn band_means(zr: &[f64], speed: f64) -> Vec<f64> {
    let (n, phi) = spatial_psd(zr, FS_HZ, speed);
    let nb = band_count();
    let mut acc = vec![(0.0, 0usize); nb];
    for (&n, &p) in n.iter().zip(&phi) {
        if !(N_LO..N_HI).contains(&n) || !p.is_finite() {
            continue;
        }
        let b = (((n / N_LO).log2() * BANDS_PER_OCTAVE).floor() as usize).min(nb - 1);
        acc[b].0 += p;
        acc[b].1 += 1;
    }
    acc.into_iter()
        .map(|(s, c)| if c == 0 { f64::NAN } else { s / c as f64 })
        .collect()
}

/// Per band, (centre, 10 %, mean, 90 %) over the seeds; bands without a value are left out.
fn quantile_bands(per_seed: &[Vec<f64>]) -> Vec<(f64, f64, f64, f64)> {
    (0..band_count())
        .filter_map(|b| {
            let mut v: Vec<f64> = per_seed
                .iter()
                .map(|s| s[b])
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_by(|a, b| a.total_cmp(b));
            let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            Some((band_centre(b), q(0.1), mean, q(0.9)))
        })
        .collect()
}

/// Draws the figure: the ISO lines of classes A-E over the standard's band (the scenario's class
/// bold), each form's mean (solid) and its 10-90 % band over seeds (shaded).
pub(crate) fn draw_road_psd(root: &Area, d: &RoadPsd) -> DrawResult {
    let root = titled(
        root,
        &format!(
            "Road spatial PSD, class {:?} at {} m/s: both forms against ISO 8608",
            d.class, d.speed
        ),
    )?;
    let classes = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
    ];
    let iso_values = classes
        .iter()
        .flat_map(|&c| [iso_phi(c, ISO_N_LO), iso_phi(c, ISO_N_HI)]);
    let measured = d
        .forms
        .iter()
        .flat_map(|f| f.bands.iter().flat_map(|b| [b.1, b.3]));
    let (y0, y1) = log_range(iso_values.chain(measured), 2.0, 9.0);
    let caption = format!(
        "Mean over seeds 1..={} (solid) and 10-90 % of seeds (shaded), {:.0} m each; ISO class lines A-E (black, class {:?} bold)",
        d.seeds, d.length_m, d.class
    );
    let layout = PanelLayout {
        top: 6,
        bottom: 6,
        x_labels: 48,
        y_labels: 90,
    };
    let mut chart = panel(&root, Some(&caption), layout)
        .build_cartesian_2d((N_LO * 0.98..N_HI * 1.02).log_scale(), (y0..y1).log_scale())?;
    draw_axes(
        &mut chart,
        "spatial frequency n (cycles/m)",
        "Φ(Ω) (m³ per rad/m)",
        fmt_log_tick,
        fmt_log_tick,
    )?;
    for &c in &classes {
        let line = [
            (ISO_N_LO, iso_phi(c, ISO_N_LO)),
            (ISO_N_HI, iso_phi(c, ISO_N_HI)),
        ];
        let width = if c == d.class { 3 } else { 1 };
        let s = chart.draw_series(LineSeries::new(line, BLACK.stroke_width(width)))?;
        if c == d.class {
            s.label(format!("ISO 8608 class {c:?}: Gd(Ω0) (Ω/Ω0)⁻²"))
                .legend(legend_line(BLACK, 3));
        }
    }
    for (i, f) in d.forms.iter().enumerate() {
        let c = color(i);
        let mut poly: Vec<(f64, f64)> = f.bands.iter().map(|b| (b.0, b.1)).collect();
        poly.extend(f.bands.iter().rev().map(|b| (b.0, b.3)));
        chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))?;
        chart
            .draw_series(LineSeries::new(
                f.bands.iter().map(|b| (b.0, b.2)),
                c.stroke_width(2),
            ))?
            .label(format!("{} (measured)", f.label))
            .legend(legend_line(c, 2));
    }
    // The band's edges, dashed.
    for n in [ISO_N_LO, ISO_N_HI] {
        let s = chart.draw_series(DashedLineSeries::new(
            [(n, y0), (n, y1)],
            5,
            4,
            BLACK.mix(0.4).stroke_width(1),
        ))?;
        if n == ISO_N_LO {
            s.label("the standard's band, 0.011-2.83 cycles/m")
                .legend(legend_dashed(BLACK, 1));
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

/// Writes the figure to `dir/file` (for the study); returns its path.
#[allow(dead_code)] // the study's ISO columns (issue #23 item 5) draw it
pub(crate) fn write_road_psd_figure(
    dir: &Path,
    file: &str,
    d: &RoadPsd,
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    write_svg(dir, file, (1200, 800), |root| draw_road_psd(root, d))
}
