//! Where a run's physics stops being a number: a stage's output that is not finite, or a plant
//! state that has diverged. Every stage checks what it receives before it steps (the plant the
//! force of command k-1, the sensor the plant's sample k, ...), so a bad value is named at the
//! tick it first appears, with the stage whose output it is. The in-process chain
//! (`runner::Chain::try_tick`), the stage processes (`qc_runtime::stage`) and the bench's scan of
//! what it received (`first_in`) make the same checks in the same order, so the same run fails
//! with the same error at the same tick in one process and in four.

use crate::stage_name::StageName;
use crate::types::{Command, Estimate, Measurement, PlantSample, Tick, TickRecord};

/// Beyond this magnitude a plant state (x1..x4, zr: m and m/s) has diverged. A quarter car on a
/// road moves centimetres at metres per second; a kilometre or a kilometre per second is a
/// simulation that no longer integrates.
pub const STATE_BOUND: f64 = 1e3;

/// What is wrong with the value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// NaN or infinite.
    NonFinite,
    /// Finite, but beyond [`STATE_BOUND`] (plant states only).
    Diverged,
}

/// The first bad value of a run: at which tick, in which stage's output, which field. Two are
/// equal when their values have the same bits (a NaN equals itself).
#[derive(Debug, Clone, Copy)]
pub struct Divergence {
    /// The tick at which the receiving stage rejected it (for the controller's force: the tick
    /// at which it reaches the plant, one after the command's own tick).
    pub tick: Tick,
    /// The stage whose output holds the value.
    pub stage: StageName,
    /// The field of that output ("x3", "fa").
    pub field: &'static str,
    pub value: f64,
    pub fault: Fault,
}

impl PartialEq for Divergence {
    fn eq(&self, o: &Self) -> bool {
        (self.tick, self.stage, self.field, self.fault) == (o.tick, o.stage, o.field, o.fault)
            && self.value.to_bits() == o.value.to_bits()
    }
}

impl Eq for Divergence {}

impl Divergence {
    /// The ticks of the run that were complete before it (their records are the run's log).
    pub fn ticks_completed(&self) -> u64 {
        self.tick
    }
}

/// The topic of a stage's output, as the log names it.
fn topic(stage: StageName) -> &'static str {
    match stage {
        StageName::Plant => "plant",
        StageName::Sensor => "meas",
        StageName::Estimator => "estimate",
        StageName::Controller => "command",
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.fault {
            Fault::NonFinite => "is not a finite number".to_string(),
            Fault::Diverged => format!("has diverged (beyond +-{STATE_BOUND})"),
        };
        match (self.stage, self.field) {
            (StageName::Controller, "fa") => write!(
                f,
                "tick {}: the plant rejects the force of command {} from the controller: {}.{} = {} {what}",
                self.tick,
                self.tick.saturating_sub(1),
                topic(self.stage),
                self.field,
                self.value
            ),
            (s, _) => write!(
                f,
                "tick {}: the {s}'s output {}.{} = {} {what}",
                self.tick,
                topic(s),
                self.field,
                self.value
            ),
        }
    }
}

impl std::error::Error for Divergence {}

#[inline]
fn non_finite(
    tick: Tick,
    stage: StageName,
    fields: &[(&'static str, f64)],
) -> Result<(), Divergence> {
    for &(field, value) in fields {
        if !value.is_finite() {
            return Err(Divergence {
                tick,
                stage,
                field,
                value,
                fault: Fault::NonFinite,
            });
        }
    }
    Ok(())
}

/// An output that the receiving stage checks before it steps.
pub trait Checked {
    /// The stage whose output this is.
    const STAGE: StageName;
    /// `Err` naming the first bad field of this output of tick `k`.
    fn check(&self, k: Tick) -> Result<(), Divergence>;
}

/// The plant sample's every float finite.
#[inline]
fn plant_finite(k: Tick, s: &PlantSample) -> Result<(), Divergence> {
    non_finite(
        k,
        StageName::Plant,
        &[
            ("x1", s.x1),
            ("x2", s.x2),
            ("x3", s.x3),
            ("x4", s.x4),
            ("zr", s.zr),
            ("w", s.w),
            ("acc_u", s.acc_u),
            ("acc_s", s.acc_s),
            ("fa_applied", s.fa_applied),
        ],
    )
}

impl Checked for PlantSample {
    const STAGE: StageName = StageName::Plant;
    #[inline]
    fn check(&self, k: Tick) -> Result<(), Divergence> {
        let s = self;
        plant_finite(k, s)?;
        for (field, value) in [
            ("x1", s.x1),
            ("x2", s.x2),
            ("x3", s.x3),
            ("x4", s.x4),
            ("zr", s.zr),
        ] {
            if value.abs() > STATE_BOUND {
                return Err(Divergence {
                    tick: k,
                    stage: StageName::Plant,
                    field,
                    value,
                    fault: Fault::Diverged,
                });
            }
        }
        Ok(())
    }
}

impl Checked for Measurement {
    const STAGE: StageName = StageName::Sensor;
    #[inline]
    fn check(&self, k: Tick) -> Result<(), Divergence> {
        non_finite(
            k,
            StageName::Sensor,
            &[
                ("acc_u", self.acc_u),
                ("acc_s", self.acc_s),
                ("fa_applied", self.fa_applied),
            ],
        )
    }
}

impl Checked for Estimate {
    const STAGE: StageName = StageName::Estimator;
    #[inline]
    fn check(&self, k: Tick) -> Result<(), Divergence> {
        let e = self;
        non_finite(
            k,
            StageName::Estimator,
            &[
                ("x1", e.x1),
                ("x2", e.x2),
                ("x3", e.x3),
                ("x4", e.x4),
                ("ds0", e.ds0),
                ("p55", e.p55),
                ("window_std", e.window_std),
            ],
        )
    }
}

/// The plant's check of the force of command `k - 1`, which reaches it at tick `k` (the only
/// field of a command that enters the physics).
#[inline]
pub fn check_force(k: Tick, fa: f64) -> Result<(), Divergence> {
    non_finite(k, StageName::Controller, &[("fa", fa)])
}

/// Command `k`'s every float (what the scoring of a log checks besides the force): the force
/// as the plant checks it at tick k+1, the others at tick k.
pub fn check_command(k: Tick, c: &Command) -> Result<(), Divergence> {
    check_force(k + 1, c.fa)?;
    non_finite(
        k,
        StageName::Controller,
        &[
            ("fa_raw", c.fa_raw),
            ("u", c.u),
            ("s", c.s),
            ("ex_abs", c.ex_abs),
        ],
    )
}

/// The plant's check of command `k - 1` when it receives it at tick `k` (k >= 1): its force,
/// and its every other float (a NaN sliding variable S, the flag of a failed OSMC design, ends
/// the run at the tick it appears instead of at the scoring). The force is named at tick k, as
/// [`check_force`] names it; the others at the command's own tick k-1.
#[inline]
pub fn check_command_received(k: Tick, c: &Command) -> Result<(), Divergence> {
    check_command(k.saturating_sub(1), c)
}

/// The first bad value among records received in part: `received` is how many samples of each
/// topic (plant, meas, estimate, command) arrived. The checks of the stages, in their order:
/// at tick k the force of command k-1, then plant k, meas k, estimate k. `None` when everything
/// received is fine (a command not followed by a tick is checked at tick k+1 all the same).
pub fn first_in(records: &[TickRecord], received: [u64; 4]) -> Option<Divergence> {
    let last = received.iter().copied().max().unwrap_or(0) as usize;
    for k in 0..=last.min(records.len()) {
        let kk = k as u64;
        if k > 0 && kk - 1 < received[3] {
            if let Err(d) = check_command_received(kk, &records[k - 1].cmd) {
                return Some(d);
            }
        }
        let Some(r) = records.get(k) else { break };
        let checks = [
            (received[0], r.plant.check(kk)),
            (received[1], r.meas.check(kk)),
            (received[2], r.est.check(kk)),
        ];
        for (n, c) in checks {
            if kk < n {
                if let Err(d) = c {
                    return Some(d);
                }
            }
        }
    }
    None
}

/// The first non-finite value anywhere in complete records (the scoring's check: every float
/// a metric could read, commands included), in the stages' order.
pub fn first_non_finite(records: &[TickRecord]) -> Option<Divergence> {
    records.iter().find_map(|r| {
        plant_finite(r.k, &r.plant)
            .and_then(|()| r.meas.check(r.k))
            .and_then(|()| r.est.check(r.k))
            .and_then(|()| check_command(r.k, &r.cmd))
            .err()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn records(n: usize) -> Vec<TickRecord> {
        (0..n)
            .map(|k| TickRecord {
                k: k as u64,
                ..TickRecord::default()
            })
            .collect()
    }

    #[test]
    fn the_first_bad_value_is_found_in_the_stages_order() {
        let mut r = records(10);
        assert_eq!(first_in(&r, [10; 4]), None);
        r[6].meas.acc_s = f64::INFINITY;
        r[4].cmd.fa = f64::NAN;
        let d = first_in(&r, [10; 4]).unwrap();
        assert_eq!((d.tick, d.stage, d.field), (5, StageName::Controller, "fa"));
        assert!(d.to_string().starts_with(
            "tick 5: the plant rejects the force of command 4 from the controller: command.fa = NaN"
        ));
        r[4].cmd.fa = 0.0;
        let d = first_in(&r, [10; 4]).unwrap();
        assert_eq!((d.tick, d.stage, d.field), (6, StageName::Sensor, "acc_s"));
        // Not received: not checked.
        assert_eq!(first_in(&r, [10, 6, 6, 6]), None);
    }

    #[test]
    fn a_finite_state_beyond_the_bound_has_diverged() {
        let mut r = records(3);
        r[2].plant.x2 = 2e3;
        let d = first_in(&r, [3; 4]).unwrap();
        assert_eq!((d.tick, d.field, d.fault), (2, "x2", Fault::Diverged));
        assert!(d
            .to_string()
            .contains("the plant's output plant.x2 = 2000 has diverged"));
        // The scoring's check is about non-finite values only, commands' every float included.
        assert_eq!(first_non_finite(&r), None);
        r[1].cmd.ex_abs = f64::NAN;
        assert_eq!(first_non_finite(&r).unwrap().field, "ex_abs");
    }

    /// Issue 35: a NaN S (a failed OSMC design's flag, `estimate.x5` scaled by 0) ends the
    /// run where it appears: the plant, which receives the whole command, checks every float
    /// of it, and so does the bench's scan of what it received.
    #[test]
    fn a_commands_every_float_is_checked_where_the_plant_receives_it() {
        let mut r = records(10);
        r[5].cmd.s = f64::NAN;
        let d = first_in(&r, [10; 4]).unwrap();
        assert_eq!((d.tick, d.stage, d.field), (5, StageName::Controller, "s"));
        assert!(d
            .to_string()
            .starts_with("tick 5: the controller's output command.s = NaN"));
        assert_eq!(check_command_received(6, &r[5].cmd), Err(d));
        // The force keeps its tick (received at 6) and its wording.
        r[5].cmd.s = 0.0;
        r[5].cmd.fa = f64::INFINITY;
        let d = check_command_received(6, &r[5].cmd).unwrap_err();
        assert_eq!((d.tick, d.field), (6, "fa"));
    }
}
