//! Progress of a long computation (a sweep's runs, a search's evaluations), for the command
//! line to show: the suites report it through [`Progress`] and know nothing of how it is
//! shown (qc-cli draws a progress bar; a test or a library user passes [`Quiet`]).

/// What a long computation reports as it goes. Every method has a silent default.
pub trait Progress: Send + Sync {
    /// `total` steps are to come.
    fn start(&self, _total: u64) {}
    /// One step is done.
    fn step(&self) {}
    /// `done` of the total steps are done.
    fn position(&self, _done: u64) {}
    /// A short line on the state of the work (e.g. the best cost so far).
    fn note(&self, _text: &str) {}
    /// The work is over.
    fn done(&self) {}
    /// The work failed: what was shown stays.
    fn failed(&self) {}
    /// Whether anybody watches (a caller may then skip the work of reporting).
    fn watched(&self) -> bool {
        false
    }
}

/// Progress that nobody watches.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {}
