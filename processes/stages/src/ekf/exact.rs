//! The exact estimator (`estimator.kind = "exact"`, docs/model.md sections 5.1 and 6.1): one filter
//! over the exact model (`exact_model`) for both phases. In the d_s0 phase d_s0 is a state with
//! no process noise; at the phase's end it is fixed at the value in use (variance 0) and the
//! same filter goes on estimating x1..x4 and the road's states for the controller.

use super::stop::Stopper;
use super::{end_phase, EkfStart, EstimatorConfig};
use crate::exact_model::{Belief, ExactModel, D};
use crate::road_stats::RoadStats;
use crate::types::{Ds0Stop, Estimate, Measurement, Tick};

#[derive(Debug, Clone)]
pub(super) struct ExactEstimator {
    cfg: EstimatorConfig,
    model: ExactModel,
    belief: Belief,
    in_phase: bool,
    stop: Stopper,
    /// The d_s0 in use in the active phase.
    ds0_used: f64,
    /// The next step starts from a prior: it updates without predicting.
    fresh: bool,
    how: Ds0Stop,
}

impl ExactEstimator {
    pub(super) fn new(cfg: EstimatorConfig) -> Self {
        let road = RoadStats::of(&cfg.road);
        let model = ExactModel::new(cfg.car, road, cfg.r1, cfg.r2, cfg.substeps);
        let belief = if cfg.ds0_phase {
            Belief::prior(&road, cfg.p0_states, cfg.x5_0, cfg.p0)
        } else {
            Belief::prior(&road, cfg.p0_states, cfg.assumed_ds0, 0.0)
        };
        ExactEstimator {
            model,
            belief,
            in_phase: cfg.ds0_phase,
            stop: cfg.stopper(),
            ds0_used: cfg.assumed_ds0,
            fresh: true,
            how: if cfg.ds0_phase {
                Ds0Stop::Running
            } else {
                Ds0Stop::Fixed
            },
            cfg,
        }
    }

    /// Estimate k from measurement k: predict (unless the belief is a fresh prior), update,
    /// then in the d_s0 phase apply the stop rule.
    pub(super) fn step(&mut self, k: Tick, m: &Measurement) -> Estimate {
        // A singular S cannot happen with R > 0; the belief would stay the prediction.
        let _ = self.model.step(&mut self.belief, k, m, !self.fresh);
        self.fresh = false;
        if self.in_phase {
            self.phase_estimate(k)
        } else {
            self.estimate(self.ds0_used, 0.0, -1.0, 1, self.how)
        }
    }

    /// The phase's estimate k; on its last tick the switch to the active phase.
    fn phase_estimate(&mut self, k: Tick) -> Estimate {
        let (ds0, p55) = (self.belief.x[D], self.belief.p[(D, D)]);
        let fired = self.stop.push(ds0, p55);
        let mut stop = Ds0Stop::Running;
        if fired || k + 1 >= self.cfg.max_ticks {
            (stop, self.ds0_used) = end_phase(&self.cfg, ds0, fired);
            self.how = stop;
        }
        let out = self.estimate(ds0, p55, self.stop.window_std(), 0, stop);
        if stop != Ds0Stop::Running {
            self.in_phase = false;
            self.start_active();
        }
        out
    }

    /// The active phase's start: the same belief with d_s0 fixed (handover), or the prior of a
    /// car in motion, x1..x4 = 0 with variance p0 (reset, as the thesis's filter restarts).
    fn start_active(&mut self) {
        match self.cfg.start {
            EkfStart::Handover => self.belief.fix_ds0(self.ds0_used),
            EkfStart::Reset => {
                self.belief = Belief::prior(self.model.road(), self.cfg.p0, self.ds0_used, 0.0);
                self.fresh = true;
            }
        }
    }

    fn estimate(
        &self,
        ds0: f64,
        p55: f64,
        window_std: f64,
        active: u32,
        stop: Ds0Stop,
    ) -> Estimate {
        let x = &self.belief.x;
        Estimate {
            x1: x[0],
            x2: x[1],
            x3: x[2],
            x4: x[3],
            ds0,
            p55,
            window_std,
            active,
            stop: stop as u32,
        }
    }
}
