//! Whether the plant's 0.1 ms RK4 step can integrate the scenario's car on its road at all
//! (`qc_stages::stiffness`): a car or a road whose stiffest eigenvalue is beyond RK4's stability
//! bound is refused up front, naming the key that makes it so, rather than run to a NaN.

use crate::error::{Check, ScenarioError};
use crate::plant::PlantCfg;
use crate::road::RoadCfg;
use qc_stages::stiffness::{stiffness_ratio, RK4_STABILITY_LIMIT};

/// |lambda h| of the plant and road as given.
fn ratio(p: &PlantCfg, r: &RoadCfg) -> f64 {
    stiffness_ratio(&p.car(), p.ds0(), r.alpha * r.speed)
}

/// The key to blame: the one whose default value alone brings |lambda h| down the most.
fn culprit(p: &PlantCfg, r: &RoadCfg) -> &'static str {
    let (dp, dr) = (PlantCfg::default(), RoadCfg::default());
    let mass_key = if p.ds0.is_some() {
        "plant.ds0"
    } else {
        "plant.load"
    };
    let candidates: [(&'static str, f64); 9] = [
        (
            "plant.mu",
            ratio(
                &PlantCfg {
                    mu: dp.mu,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "plant.k1s",
            ratio(
                &PlantCfg {
                    k1s: dp.k1s,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "plant.k2s",
            ratio(
                &PlantCfg {
                    k2s: dp.k2s,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "plant.dcs",
            ratio(
                &PlantCfg {
                    dcs: dp.dcs,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "plant.cbar",
            ratio(
                &PlantCfg {
                    cbar: dp.cbar,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "plant.kt",
            ratio(
                &PlantCfg {
                    kt: dp.kt,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            mass_key,
            ratio(
                &PlantCfg {
                    ds0: None,
                    load: None,
                    ..p.clone()
                },
                r,
            ),
        ),
        (
            "road.speed",
            ratio(
                p,
                &RoadCfg {
                    speed: dr.speed,
                    ..r.clone()
                },
            ),
        ),
        (
            "road.alpha",
            ratio(
                p,
                &RoadCfg {
                    alpha: dr.alpha,
                    ..r.clone()
                },
            ),
        ),
    ];
    let score = |v: f64| if v.is_finite() { v } else { f64::INFINITY };
    candidates
        .iter()
        .min_by(|a, b| score(a.1).total_cmp(&score(b.1)))
        .map_or("plant", |c| c.0)
}

/// The car and the road within RK4's stability bound at the plant's step.
pub(crate) fn validate_integrable(
    p: &PlantCfg,
    r: &RoadCfg,
    chk: Check,
) -> Result<(), ScenarioError> {
    let x = ratio(p, r);
    if x.is_finite() && x <= RK4_STABILITY_LIMIT {
        return Ok(());
    }
    chk.bad(
        culprit(p, r),
        format!(
            "the plant cannot be integrated: its stiffest eigenvalue gives |lambda h| = {x:.3e} with the 0.1 ms RK4 step, beyond RK4's stability bound {RK4_STABILITY_LIMIT} (a run would diverge)"
        ),
    )
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    fn error_of(set: &str) -> crate::ScenarioError {
        Scenario::from_toml_with_sets("duration = 1.0", &[set.to_string()], "s.toml").unwrap_err()
    }

    /// The probes of issue #25: each ran to the end with NaN metrics and exit 0; each is now a
    /// one-line error naming its key (since issue #35, by the key's physical bounds first; RK4's
    /// bound still refuses a car within them that it cannot integrate).
    #[test]
    fn cars_and_roads_that_rk4_cannot_integrate_are_refused_naming_the_key() {
        for (set, key) in [
            ("plant.mu=1e-3", "plant.mu"),
            ("road.speed=1e6", "road.speed"),
            ("road.alpha=1e10", "road.alpha"),
            ("plant.k1s=1e300", "plant.k1s"),
            ("plant.kt=1e12", "plant.kt"),
        ] {
            let e = error_of(set);
            assert_eq!(e.key, key, "{set}: {e}");
            assert!(e.msg.contains("must be within"), "{set}: {e}");
            assert!(!e.to_string().contains('\n'), "{e}");
        }
        // Each key within its bounds, the car as a whole not integrable: a 1 kg wheel on a
        // damper of 1e6 N s/m (a pole at 1e6 /s).
        let sets = ["plant.mu=1".to_string(), "plant.cbar=1e6".to_string()];
        let e = Scenario::from_toml_with_sets("duration = 1.0", &sets, "s.toml").unwrap_err();
        assert!(e.msg.contains("cannot be integrated"), "{e}");
        assert!(["plant.mu", "plant.cbar"].contains(&e.key.as_str()), "{e}");
        // The reference car at a motorway speed on a rough road is fine.
        let ok = [
            "road.speed=40",
            "road.class=E",
            "plant.load=full",
            "plant.kt=2e6",
            "plant.mu=30",
        ];
        let sets: Vec<String> = ok.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_with_sets("duration = 1.0", &sets, "s.toml").unwrap();
    }
}
