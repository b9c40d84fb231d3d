//! Figure `road_psd.svg`: the road's measured spatial PSD ([`crate::road_psd::RoadPsd`]) for
//! both forms of the scenario's road class, mean over seeds with its 10-90 % band, against the
//! ISO 8608 class lines; the study can draw the same figure with [`write_road_psd_figure`].

use super::style::{
    color, draw_axes, draw_legend, fmt_log_tick, legend_dashed, legend_line, log_range, panel,
    titled, write_svg, Area, DrawResult, PanelLayout,
};
use crate::road_psd::{RoadPsd, N_HI, N_LO};
use plotters::prelude::*;
use qc_stages::road::RoadClass;
use qc_stages::road_profile::{ISO_N_HI, ISO_N_LO};
use qc_stages::road_psd::iso_phi;
use std::path::{Path, PathBuf};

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
) -> Result<PathBuf, crate::ReportError> {
    std::fs::create_dir_all(dir).map_err(crate::ReportError::create(dir))?;
    write_svg(dir, file, (1200, 800), |root| draw_road_psd(root, d))
}
