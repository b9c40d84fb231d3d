//! The non-linear quarter car of docs/model.md section 2, integrated by classical RK4 at 0.1 ms sub-steps
//! with the actuator force held over each 1 ms interval (zero-order hold). The road is the
//! thesis's shaped noise (zr integrated as a fifth state) or a profile (zr set to the profile's
//! height at the end of each sub-step, its slope over the sub-step driving x1).

use crate::params::{CarParams, PLANT_SUBSTEPS, TAU};
use crate::road::{RoadParams, RoadSource, TICKS_PER_W};
use crate::types::{PlantSample, Stage, Tick};
use nalgebra::SVector;

/// [x1, x2, x3, x4, zr].
pub type PlantState = SVector<f64, 5>;

/// The plant stage. Input of tick k: Fa_{k-1} (0 at k = 0). Output: the true sample k.
#[derive(Debug, Clone)]
pub struct Plant {
    car: CarParams,
    /// True static deflection and the sprung mass it implies.
    ds0: f64,
    ms: f64,
    /// alpha V of the thesis's filter; 0 on a profile road (zr' is then the profile's slope).
    alpha_v: f64,
    /// Fs(ds0), the spring force at equilibrium (a constant of the run, computed once).
    fs0: f64,
    road: RoadSource,
    x: PlantState,
    /// The road input of the last interval: the held noise w (thesis form), or the profile's
    /// slope zr' over the last sub-step (m/s).
    w: f64,
    /// The actuator's limit, N: the plant applies the commanded force clamped to +-fa_max,
    /// whatever the controller sends (infinite unless [`Plant::with_actuator_limit`]).
    fa_max: f64,
}

impl Plant {
    pub fn new(car: CarParams, ds0: f64, road: &RoadParams, source: impl Into<RoadSource>) -> Self {
        let source = source.into();
        let alpha_v = match source {
            RoadSource::Noise(_) => road.alpha_v(),
            RoadSource::Profile(_) => 0.0,
        };
        Plant {
            car,
            ds0,
            ms: car.ms(ds0),
            alpha_v,
            fs0: car.fs(ds0),
            road: source,
            x: PlantState::zeros(),
            w: 0.0,
            fa_max: f64::INFINITY,
        }
    }

    /// The plant with an actuator that applies at most `fa_max` (N) either way: a command
    /// beyond it is applied as +-fa_max (`PlantSample::fa_applied`). A force within the limit is
    /// applied bit for bit (`f64::clamp`), so a law that saturates at the same limit sees no
    /// difference.
    pub fn with_actuator_limit(mut self, fa_max: f64) -> Self {
        self.fa_max = fa_max;
        self
    }

    /// The actuator's limit, N.
    pub fn actuator_limit(&self) -> f64 {
        self.fa_max
    }

    pub fn ms(&self) -> f64 {
        self.ms
    }

    pub fn state(&self) -> &PlantState {
        &self.x
    }

    /// State derivative with the force `fa` and the road noise `w` held.
    #[inline]
    pub fn deriv(&self, s: &PlantState, fa: f64, w: f64) -> PlantState {
        PlantState::from(self.deriv_a(&[s[0], s[1], s[2], s[3], s[4]], fa, w))
    }

    /// [`Self::deriv`] on a plain array (the RK4 loop's form: the same operations in the same
    /// order, so the same bits, without the matrix machinery).
    #[inline(always)]
    fn deriv_a(&self, s: &[f64; 5], fa: f64, w: f64) -> [f64; 5] {
        let [x1, x2, x3, x4, zr] = *s;
        let zr_dot = -self.alpha_v * zr + w;
        let (a3, a4) = self.accels(x1, x2, x3, x4, fa);
        [zr_dot - x3, x3 - x4, a3, a4, zr_dot]
    }

    /// (x3', x4') of docs/model.md section 2. The suspension force is
    /// `CarParams::susp_force` with Fs(ds0) taken from `fs0` (the same value, computed once).
    #[inline(always)]
    fn accels(&self, x1: f64, x2: f64, x3: f64, x4: f64, fa: f64) -> (f64, f64) {
        let c = &self.car;
        let f = c.fs(self.ds0 - x2) - self.fs0 + c.fd(x4 - x3);
        ((c.kt * x1 + f - fa) / c.mu, (-f + fa) / self.ms)
    }

    fn sample(&self, fa: f64) -> PlantSample {
        let s = &self.x;
        let (acc_u, acc_s) = self.accels(s[0], s[1], s[2], s[3], fa);
        PlantSample {
            x1: s[0],
            x2: s[1],
            x3: s[2],
            x4: s[3],
            zr: s[4],
            w: self.w,
            acc_u,
            acc_s,
            fa_applied: fa,
        }
    }
}

impl Stage for Plant {
    type Input = f64;
    type Output = PlantSample;

    /// Tick 0 reports the initial state (static equilibrium, at rest). Tick k >= 1 integrates
    /// [t_{k-1}, t_k] with Fa_{k-1} held; on the thesis's road a new noise value starts every
    /// 5 ms, on a profile road each sub-step follows the profile.
    fn step(&mut self, k: Tick, fa: &f64) -> PlantSample {
        let fa = fa.clamp(-self.fa_max, self.fa_max);
        if k > 0 {
            let h = TAU / PLANT_SUBSTEPS as f64;
            let mut x = [self.x[0], self.x[1], self.x[2], self.x[3], self.x[4]];
            match &mut self.road {
                RoadSource::Noise(noise) => {
                    if (k - 1).is_multiple_of(TICKS_PER_W) {
                        self.w = noise.next_w();
                    }
                    let w = self.w;
                    for _ in 0..PLANT_SUBSTEPS {
                        x = self.rk4_substep(&x, fa, w, h);
                    }
                }
                RoadSource::Profile(_) => {
                    for _ in 0..PLANT_SUBSTEPS {
                        let (z1, slope) = match &mut self.road {
                            RoadSource::Profile(p) => p.next_substep(h),
                            RoadSource::Noise(_) => unreachable!("matched above"),
                        };
                        x = self.rk4_substep(&x, fa, slope, h);
                        x[4] = z1;
                        self.w = slope;
                    }
                }
            }
            self.x = PlantState::from(x);
        }
        self.sample(fa)
    }
}

impl Plant {
    /// One classical RK4 sub-step of length `h` on plain arrays, element by element exactly as
    /// the vector form x + (k1 + 2 k2 + 2 k3 + k4) h/6 evaluates it (left to right, no fused
    /// operations), with `w` held over the sub-step.
    #[inline(always)]
    fn rk4_substep(&self, x: &[f64; 5], fa: f64, w: f64, h: f64) -> [f64; 5] {
        let (h2, h6) = (0.5 * h, h / 6.0);
        let axpy = |x: &[f64; 5], k: &[f64; 5], a: f64| -> [f64; 5] {
            std::array::from_fn(|i| x[i] + k[i] * a)
        };
        let k1 = self.deriv_a(x, fa, w);
        let k2 = self.deriv_a(&axpy(x, &k1, h2), fa, w);
        let k3 = self.deriv_a(&axpy(x, &k2, h2), fa, w);
        let k4 = self.deriv_a(&axpy(x, &k3, h), fa, w);
        std::array::from_fn(|i| x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * h6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DS0_UNLOADED;
    use crate::rng::{stream, StreamId};
    use crate::road::{RoadClass, RoadForm, RoadModel, RoadNoise};

    fn flat() -> RoadParams {
        RoadParams {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Flat,
            form: RoadForm::Thesis,
        }
    }

    #[test]
    fn plant_at_rest_stays_at_rest_on_a_flat_road() {
        let r = flat();
        let mut p = Plant::new(
            CarParams::default(),
            DS0_UNLOADED,
            &r,
            RoadNoise::new(&r, stream(1, StreamId::Road)),
        );
        for k in 0..5000 {
            let s = p.step(k, &0.0);
            for v in [s.x1, s.x2, s.x3, s.x4, s.zr, s.acc_u, s.acc_s] {
                assert!(v.abs() < 1e-12, "tick {k}: {s:?}");
            }
        }
    }

    #[test]
    fn a_constant_force_settles_at_the_static_solution() {
        // With Fa held, the body rises until the spring takes up the difference:
        // Fs(ds0 - x2) - Fs(ds0) = Fa and kt x1 = 0: check the final state against the statics.
        let r = flat();
        let car = CarParams::default();
        let mut p = Plant::new(
            car,
            DS0_UNLOADED,
            &r,
            RoadNoise::new(&r, stream(1, StreamId::Road)),
        );
        let fa = 500.0;
        let mut s = p.step(0, &0.0);
        for k in 1..20_000 {
            s = p.step(k, &fa);
        }
        let spring = car.fs(DS0_UNLOADED - s.x2) - car.fs(DS0_UNLOADED);
        assert!((spring - fa).abs() < 1e-3, "spring {spring} vs Fa {fa}");
        assert!((car.kt * s.x1).abs() < 1e-3);
        assert!(s.acc_s.abs() < 1e-6);
    }

    #[test]
    fn the_actuator_applies_at_most_its_limit() {
        let r = flat();
        let mk = || {
            Plant::new(
                CarParams::default(),
                DS0_UNLOADED,
                &r,
                RoadNoise::new(&r, stream(1, StreamId::Road)),
            )
            .with_actuator_limit(2100.0)
        };
        let mut p = mk();
        p.step(0, &0.0);
        assert_eq!(p.step(1, &60_000.0).fa_applied, 2100.0);
        assert_eq!(p.step(2, &-1e300).fa_applied, -2100.0);
        // Within the limit: the very bits (a saturating law at the same limit is unchanged).
        for f in [1234.5678, -2100.0, 2100.0, -0.0, 0.0] {
            assert_eq!(p.step(3, &f).fa_applied.to_bits(), f.to_bits());
        }
        // 60 kN clamped moves the car exactly as 2100 N does.
        let (mut a, mut b) = (mk(), mk());
        for k in 0..200 {
            let (sa, sb) = (a.step(k, &60_000.0), b.step(k, &2100.0));
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"), "tick {k}");
        }
    }

    #[test]
    fn the_plant_is_seed_deterministic() {
        let r = RoadParams {
            model: RoadModel::Shaped,
            ..flat()
        };
        let run = |seed| {
            let mut p = Plant::new(
                CarParams::default(),
                DS0_UNLOADED,
                &r,
                RoadNoise::new(&r, stream(seed, StreamId::Road)),
            );
            (0..2000)
                .map(|k| p.step(k, &0.0).acc_s.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
