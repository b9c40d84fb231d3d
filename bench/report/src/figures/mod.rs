//! Every figure of the bench, drawn with plotters' SVG backend in one house style
//! ([`style`]): the report's ([`report`] and one module per figure), the latency timeline of
//! misses ([`timeline`]), and those of the soak, the study and tune. Built with the `figures`
//! feature only; the data each figure draws is computed outside (in this crate's [`crate::series`]
//! and [`crate::road_psd`], or by the suite that owns it), so a bench built without figures
//! computes and reports the same numbers.

pub mod ds0;
pub mod latency;
pub mod psd;
pub mod report;
pub mod road_psd;
pub mod soak;
pub mod study;
pub mod style;
pub mod timeline;
pub mod timeseries;
pub mod tune;
