//! The suites' progress ([`qc_analysis::progress::Progress`]) as a progress bar on stderr.

use qc_analysis::progress::Progress;

/// A progress bar on stderr (indicatif draws nothing when stderr is not a terminal).
pub struct Bar(indicatif::ProgressBar);

impl Bar {
    /// A bar drawn with `template` (indicatif's; `{pos}`, `{len}`, `{msg}`, ...).
    pub fn new(template: &str) -> Bar {
        Bar::styled(indicatif::ProgressBar::new(0), template)
    }

    /// A bar that draws nothing.
    pub fn hidden() -> Bar {
        Bar(indicatif::ProgressBar::hidden())
    }

    fn styled(bar: indicatif::ProgressBar, template: &str) -> Bar {
        bar.set_style(
            indicatif::ProgressStyle::with_template(template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Bar(bar)
    }
}

impl Progress for Bar {
    fn start(&self, total: u64) {
        self.0.set_length(total);
    }
    fn step(&self) {
        self.0.inc(1);
    }
    fn position(&self, done: u64) {
        self.0.set_position(done);
    }
    fn note(&self, text: &str) {
        self.0.set_message(text.to_string());
    }
    fn done(&self) {
        self.0.finish_and_clear();
    }
    fn failed(&self) {
        self.0.abandon();
    }
    fn watched(&self) -> bool {
        !self.0.is_hidden()
    }
}
