//! `bench design`: the OSMC sliding surface (and the IOSMC check) for a load.

use crate::error::CliError;
use clap::Args;
use qc_scenario::IosmcCfg;
use qc_stages::design::{design_osmc, iosmc_closed_loop_eigenvalues, DEFAULT_DELTA};
use qc_stages::params::{CarParams, DS0_UNLOADED};
use serde_json::json;

#[derive(Args, Debug)]
pub struct DesignArgs {
    /// Static deflection d_s0 in m (the sprung mass is ms(d_s0) = -(k1s d + k2s d^3)/g).
    #[arg(long, default_value_t = DS0_UNLOADED, allow_hyphen_values = true)]
    pub ds0: f64,
    /// Weights d1,d2,d3 of Q = diag(d1, d2, 0, d3).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "D1,D2,D3",
        allow_hyphen_values = true
    )]
    pub delta: Option<Vec<f64>>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn fmt_eigs(e: &[[f64; 2]]) -> String {
    e.iter()
        .map(|[re, im]| {
            if *im == 0.0 {
                format!("{re:.4}")
            } else {
                format!("{re:.4}{:+.4}i", im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn execute(a: &DesignArgs) -> Result<(), CliError> {
    let car = CarParams::default();
    let delta = match &a.delta {
        Some(d) if d.len() == 3 => [d[0], d[1], d[2]],
        Some(d) => {
            return Err(CliError::input(format!(
                "--delta: expected 3 values, got {}",
                d.len()
            )))
        }
        None => DEFAULT_DELTA,
    };
    if !(a.ds0.is_finite() && a.ds0 < 0.0 && car.ms(a.ds0) > 0.0) {
        return Err(CliError::input(format!(
            "--ds0: must be a static deflection < 0 (got {})",
            a.ds0
        )));
    }
    let ms = car.ms(a.ds0);
    let d = design_osmc(&car, ms, delta)
        .map_err(|e| CliError::input(format!("design for ds0 = {}: {e}", a.ds0)))?;
    let io = IosmcCfg::default();
    let iosmc = iosmc_closed_loop_eigenvalues(&car, ms, io.g, io.a, io.b);
    if a.json {
        let v = json!({
            "ds0": a.ds0, "ms": ms, "delta": delta, "C": d.c, "S0": d.s0, "P": d.p,
            "sliding_eigenvalues": d.sliding_eigenvalues, "care_residual": d.care_residual,
            "open_loop_eigenvalues": d.open_loop_eigenvalues,
            "controllability_rank": d.controllability_rank, "CB": d.cb, "E": d.e,
            "iosmc_closed_loop_eigenvalues": iosmc,
        });
        println!("{v}");
    } else {
        println!(
            "OSMC design for ds0 = {} m (ms = {:.3} kg), delta = {:?}",
            a.ds0, ms, delta
        );
        println!(
            "  sliding surface C     = [{:.6}, {:.6}, {:.6}, {:.6}]",
            d.c[0], d.c[1], d.c[2], d.c[3]
        );
        println!(
            "  S0                    = [{:.6}, {:.6}, {:.6}]",
            d.s0[0], d.s0[1], d.s0[2]
        );
        println!(
            "  sliding eigenvalues   = {}",
            fmt_eigs(&d.sliding_eigenvalues)
        );
        println!("  CARE residual (rel.)  = {:.3e}", d.care_residual);
        println!(
            "  open-loop eigenvalues = {}",
            fmt_eigs(&d.open_loop_eigenvalues)
        );
        println!("  controllability rank  = {}", d.controllability_rank);
        println!("  C B                   = {:.15}", d.cb);
        println!(
            "  E = (CB)^-1 C A       = [{:.4}, {:.4}, {:.4}, {:.4}]",
            d.e[0], d.e[1], d.e[2], d.e[3]
        );
        println!(
            "IOSMC (fixed G) linearised closed loop for this ms: {}",
            fmt_eigs(&iosmc)
        );
        if iosmc.iter().any(|e| e[0] > 0.0) {
            println!("  WARNING: the IOSMC's fixed G gives an UNSTABLE linear closed loop for ms = {ms:.1} kg");
        }
    }
    Ok(())
}
