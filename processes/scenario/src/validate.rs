//! [`Scenario::validate`]: the validation function of each section in file order, then the checks
//! across sections, which need the whole scenario (a fault happens within the run, OSMC has a
//! sliding surface for the plant and the estimator's d_s0), in this one place.

use crate::controller::{validate_controller, ControllerKind};
use crate::error::{Check, ScenarioError};
use crate::estimator::validate_estimator;
use crate::faults::validate_faults;
use crate::integrable::validate_integrable;
use crate::plant::validate_plant;
use crate::road::validate_road;
use crate::scenario::Scenario;
use crate::sensor::validate_sensor;
use crate::stages::validate_stages;
use crate::sweep::{validate_bands, validate_sweep};

impl Scenario {
    /// Checks every value that the types do not: finite, positive, in range, and what one section
    /// implies for another (a d_s0 gives a sprung mass on the plant's spring, a fault happens
    /// within the run, OSMC has a sliding surface). The first failing key is the error.
    pub fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let chk = Check { origin };
        validate_run(self.duration, chk)?;
        validate_name("name", &self.name, chk)?;
        validate_plant(&self.plant, chk)?;
        validate_road(&self.road, chk)?;
        validate_integrable(&self.plant, &self.road, chk)?;
        validate_sensor(&self.sensor, chk)?;
        validate_estimator(&self.estimator, &self.plant, chk)?;
        validate_controller(&self.controller, chk)?;
        validate_sliding_surface(self, chk)?;
        validate_stages(&self.stages, chk)?;
        validate_sweep(&self.sweep, chk)?;
        validate_bands(&self.bands, chk)?;
        validate_fault(self, chk)?;
        validate_faults(&self.faults, self.max_ticks(), &self.stages, chk)
    }
}

/// The top-level keys: `duration` > 0 and a whole number of milliseconds. (A duration too short
/// for the PSD's a_w is refused where a run is scored, `qc_stages::score`: a run that only
/// estimates d_s0 need not be scored.)
fn validate_run(duration: f64, chk: Check) -> Result<(), ScenarioError> {
    chk.positive(&[("duration", duration)])?;
    chk.whole_ms("duration", duration)
}

/// A scenario's name is printed on terminals and in the Markdown tables of `bench regress`: a
/// control character in it (ESC, ^A, a line break) would reach the terminal or split a table's
/// row, so it is refused (`key` is `name`, or the file whose stem gives the name).
pub(crate) fn validate_name(key: &str, name: &str, chk: Check) -> Result<(), ScenarioError> {
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return chk.bad(
            key,
            format!(
                "holds the control character {:?}: a name is printed on terminals and in Markdown tables",
                c
            ),
        );
    }
    Ok(())
}

/// The same check for a name that comes from elsewhere (a file's stem), as one error.
pub fn check_name(origin: &str, key: &str, name: &str) -> Result<(), ScenarioError> {
    validate_name(key, name, Check { origin })
}

/// With `kind = "osmc"`: a sliding surface for the d_s0 the controller starts with and for the
/// fallback d_s0 (it needs the plant and the estimator, validated before).
fn validate_sliding_surface(scn: &Scenario, chk: Check) -> Result<(), ScenarioError> {
    if scn.controller.kind != ControllerKind::Osmc {
        return Ok(());
    }
    let ctrl = scn.controller_stage();
    for ds0 in [scn.assumed_ds0(), scn.estimator.fallback_ds0] {
        if let Err(e) = ctrl.check_design(ds0) {
            return chk.bad(
                "controller.osmc",
                format!("no sliding surface for ds0 = {ds0}: {e}"),
            );
        }
    }
    Ok(())
}

/// `[fault]`: its tick is a tick of the run, its stage is one of the bench's own (not replaced
/// by an executable in `[stages]`; an FMU runs in the bench's own stage loop, which injects the
/// fault), and the scenario has no bands (it fails by design).
fn validate_fault(scn: &Scenario, chk: Check) -> Result<(), ScenarioError> {
    let Some(f) = &scn.fault else {
        return Ok(());
    };
    let max = scn.max_ticks();
    if f.tick >= max {
        return chk.bad(
            "fault.tick",
            format!(
                "must be a tick of the run, below the scenario's {max} ticks (got {}); the fault would never happen",
                f.tick
            ),
        );
    }
    if scn.stages.get(f.stage).is_some_and(|c| c.fmu().is_none()) {
        return chk.bad(
            "fault.stage",
            format!(
                "the {} is replaced by stages.{}, an external executable that cannot inject the fault",
                f.stage.name(),
                f.stage.name()
            ),
        );
    }
    if !scn.bands.is_empty() {
        return chk.bad(
            "bands",
            "a scenario with [fault] fails by design and has no metrics: it cannot have bands"
                .into(),
        );
    }
    Ok(())
}
