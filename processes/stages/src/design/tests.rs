//! The design's unit tests: the open loop, the CARE residual (also recomputed with plain
//! arrays), invalid inputs, and the IOSMC's eigenvalues.

use super::analysis::controllability_rank;
use super::*;
use crate::params::{DS0_FULL, DS0_HALF, DS0_UNLOADED};
use nalgebra::{Matrix3, Vector4};

const G_IOSMC: [f64; 5] = [-11371139.0, -52782.0, 82786.0, -63479.0, -47881.0];

fn loads() -> [f64; 3] {
    let p = CarParams::default();
    [p.ms(DS0_UNLOADED), p.ms(DS0_HALF), p.ms(DS0_FULL)]
}

fn near(l: [f64; 2], re: f64, im: f64, tol: f64) -> bool {
    (l[0] - re).abs() <= tol && (l[1] - im).abs() <= tol
}

#[test]
fn open_loop_eigenvalues_and_rank() {
    let p = CarParams::default();
    for ms in loads() {
        let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
        let ev = d.open_loop_eigenvalues;
        let w = (p.kt / p.mu).sqrt();
        assert!((w - 63.6396).abs() < 1e-3);
        let zeros = ev.iter().filter(|l| l[0].hypot(l[1]) < 1e-6).count();
        assert_eq!(zeros, 2, "{ev:?}");
        assert!(ev.iter().any(|l| near(*l, 0.0, 63.6396, 1e-3)), "{ev:?}");
        assert!(ev.iter().any(|l| near(*l, 0.0, -63.6396, 1e-3)), "{ev:?}");
        assert_eq!(d.controllability_rank, 4);
    }
    // And an uncontrollable pair is detected: B = 0.
    let (a, _) = linear_ab(&p, 1000.0);
    assert_eq!(controllability_rank(&a, &Vector4::zeros()), 0);
    let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
    assert!(controllability_rank(&a, &e) < 4);
}

#[test]
fn care_residual_small_and_sliding_stable() {
    let p = CarParams::default();
    let half_d2 = [DEFAULT_DELTA[0], DEFAULT_DELTA[1] / 2.0, DEFAULT_DELTA[2]];
    let half_d3 = [DEFAULT_DELTA[0], DEFAULT_DELTA[1], DEFAULT_DELTA[2] / 2.0];
    for ms in loads() {
        for delta in [DEFAULT_DELTA, half_d2, half_d3] {
            let d = design_osmc(&p, ms, delta).unwrap();
            assert!(
                d.care_residual < 1e-9,
                "ms {ms} delta {delta:?}: {}",
                d.care_residual
            );
            for l in d.sliding_eigenvalues {
                assert!(
                    l[0] < 0.0,
                    "ms {ms} delta {delta:?}: {:?}",
                    d.sliding_eigenvalues
                );
            }
            assert!((d.cb - 1.0).abs() < 1e-12, "{}", d.cb);
            // P symmetric positive definite.
            let pm = Matrix3::from_fn(|i, j| d.p[i][j]);
            assert!((pm - pm.transpose()).norm() <= 1e-12 * pm.norm());
            assert!(pm.symmetric_eigenvalues().iter().all(|&l| l > 0.0));
        }
    }
}

type M4 = [[f64; 4]; 4];

fn mul4(x: &M4, y: &M4) -> M4 {
    let mut z = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                z[i][j] += x[i][k] * y[k][j];
            }
        }
    }
    z
}

/// The linearised car and its regular form, in plain arrays.
struct Plain {
    a: M4,
    bvec: [f64; 4],
    n: M4,
    ni: M4,
    an: M4,
    qn: M4,
}

fn plain_regular_form(p: &CarParams, ms: f64) -> Plain {
    let r = ms / p.mu;
    let a = [
        [0.0, 0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0, -1.0],
        [p.kt / p.mu, 0.0, 0.0, 0.0],
        [0.0; 4],
    ];
    let bvec = [0.0, 0.0, -r, 1.0];
    let mut n = [[0.0; 4]; 4];
    let mut ni = [[0.0; 4]; 4];
    for i in 0..4 {
        n[i][i] = 1.0;
        ni[i][i] = 1.0;
    }
    n[2][3] = r;
    ni[2][3] = -r;
    let an = mul4(&mul4(&n, &a), &ni);
    let mut q = [[0.0; 4]; 4];
    q[0][0] = DEFAULT_DELTA[0];
    q[1][1] = DEFAULT_DELTA[1];
    q[3][3] = DEFAULT_DELTA[2];
    let mut nit = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            nit[i][j] = ni[j][i];
        }
    }
    let qn = mul4(&mul4(&nit, &q), &ni);
    Plain {
        a,
        bvec,
        n,
        ni,
        an,
        qn,
    }
}

/// Res = P AN11 + AN11^T P - P AN12 AN12^T P / QN22 + QN11: (max |Res|, the largest term, P AN12).
fn plain_care_residual(pp: &[[f64; 3]; 3], an: &M4, qn: &M4) -> (f64, f64, [f64; 3]) {
    let mut pb = [0.0; 3]; // P AN12
    for i in 0..3 {
        for k in 0..3 {
            pb[i] += pp[i][k] * an[k][3];
        }
    }
    let mut res = 0.0f64;
    let mut scale = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let mut pa = 0.0;
            let mut atp = 0.0;
            for k in 0..3 {
                pa += pp[i][k] * an[k][j];
                atp += an[k][i] * pp[k][j];
            }
            let quad = pb[i] * pb[j] / qn[3][3];
            let v = pa + atp - quad + qn[i][j];
            res = res.max(v.abs());
            scale = scale
                .max(pa.abs())
                .max(atp.abs())
                .max(quad.abs())
                .max(qn[i][j].abs());
        }
    }
    (res, scale, pb)
}

/// S0 = AN12^T P / QN22 and C = [S0, 1] N, C B = 1 and E = C A / C B, against the design's.
fn check_surface(d: &OsmcDesign, m: &Plain, pb: &[f64; 3]) {
    let qn = &m.qn;
    let s0 = [pb[0] / qn[3][3], pb[1] / qn[3][3], pb[2] / qn[3][3]];
    let srow = [s0[0], s0[1], s0[2], 1.0];
    for (j, (s_mine, s_theirs)) in s0.iter().zip(d.s0).enumerate() {
        assert!(
            (s_mine - s_theirs).abs() <= 1e-9 * s_mine.abs().max(1.0),
            "S0[{j}]"
        );
    }
    for (j, c_theirs) in d.c.iter().enumerate() {
        let cj: f64 = (0..4).map(|k| srow[k] * m.n[k][j]).sum();
        assert!((cj - c_theirs).abs() <= 1e-9 * cj.abs().max(1.0), "C[{j}]");
    }
    let cb: f64 = (0..4).map(|k| d.c[k] * m.bvec[k]).sum();
    assert!((cb - 1.0).abs() < 1e-12, "C B = {cb}");
    for (j, e_theirs) in d.e.iter().enumerate() {
        let ej: f64 = (0..4).map(|k| d.c[k] * m.a[k][j]).sum::<f64>() / cb;
        assert!((ej - e_theirs).abs() <= 1e-9 * ej.abs().max(1.0), "E[{j}]");
    }
}

/// Recomputes AN, QN and the CARE residual from scratch with plain arrays.
#[test]
fn independent_residual_and_surface() {
    let p = CarParams::default();
    for ms in loads() {
        let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
        let m = plain_regular_form(&p, ms);
        // N N^-1 = I.
        let id = mul4(&m.n, &m.ni);
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert_eq!(*v, if i == j { 1.0 } else { 0.0 });
            }
        }
        let (res, scale, pb) = plain_care_residual(&d.p, &m.an, &m.qn);
        assert!(
            res <= 1e-10 * scale,
            "ms {ms}: max |Res| = {res:e}, scale {scale:e}"
        );
        check_surface(&d, &m, &pb);
    }
}

#[test]
fn surface_depends_on_ms() {
    let p = CarParams::default();
    let [m0, _, m2] = loads();
    let d0 = design_osmc(&p, m0, DEFAULT_DELTA).unwrap();
    let d2 = design_osmc(&p, m2, DEFAULT_DELTA).unwrap();
    assert!((d0.c[3] - d2.c[3]).abs() > 1e-6 * d0.c[3].abs());
    assert_eq!(d0.ms, m0);
}

#[test]
fn invalid_inputs_are_rejected() {
    let p = CarParams::default();
    let ms = p.ms(DS0_UNLOADED);
    let bad_deltas = [
        [f64::NAN, 1.0, 1.0],
        [1.0, -1.0, 1.0],
        [1.0, 1.0, 0.0],
        [1.0, 1.0, -5.0],
        [1.0, 1.0, f64::INFINITY],
    ];
    for delta in bad_deltas {
        assert!(
            matches!(
                design_osmc(&p, ms, delta),
                Err(DesignError::InvalidInput(_))
            ),
            "{delta:?}"
        );
    }
    for m in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
        assert!(matches!(
            design_osmc(&p, m, DEFAULT_DELTA),
            Err(DesignError::InvalidInput(_))
        ));
    }
    let mut bad = p;
    bad.mu = 0.0;
    assert!(matches!(
        design_osmc(&bad, ms, DEFAULT_DELTA),
        Err(DesignError::InvalidInput(_))
    ));
    bad = p;
    bad.kt = f64::NAN;
    assert!(matches!(
        design_osmc(&bad, ms, DEFAULT_DELTA),
        Err(DesignError::InvalidInput(_))
    ));
    // Degenerate but valid: no state weight at all (d1 = d2 = 0) leaves the oscillator
    // undetectable (imaginary-axis Hamiltonian eigenvalues): an error, not a panic.
    let r = design_osmc(&p, ms, [0.0, 0.0, 1.0]);
    assert!(
        matches!(
            r,
            Err(DesignError::NoStabilizingSolution(_)) | Err(DesignError::ResidualTooLarge(_))
        ),
        "{r:?}"
    );
    println!("d1 = d2 = 0: {r:?}");
    assert!(!format!("{}", r.unwrap_err()).is_empty());
    // Extreme weights: still no panic.
    for delta in [
        [1e-300, 1e-300, 1e300],
        [1e300, 1e300, 1e-300],
        [1e-3, 0.0, 1e12],
    ] {
        let _ = design_osmc(&p, ms, delta);
    }
    let nan = iosmc_closed_loop_eigenvalues(&p, f64::NAN, G_IOSMC, 1.0, 0.001);
    assert!(nan.iter().flatten().all(|v| v.is_nan()));
}

/// Tolerance 0.1 on each of re and im (and 0.01 on the reaching mode).
#[test]
fn iosmc_unloaded_matches_spec() {
    let p = CarParams::default();
    let ms = p.ms(DS0_UNLOADED);
    assert!((ms - 1241.96).abs() < 0.01);
    let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
    let expect = [(-18.4, 66.2), (-18.4, -66.2), (-4.5, 5.0), (-4.5, -5.0)];
    for (re, im) in expect {
        assert!(
            ev.iter().any(|l| near(*l, re, im, 0.1)),
            "{re}{im:+}i not in {ev:?}"
        );
    }
    assert!(ev.iter().any(|l| near(*l, -1.005, 0.0, 0.01)), "{ev:?}");
    assert!(ev.iter().all(|l| l[0] < 0.0));
}

/// "G implies ms = 1250.1 kg": the mass at which the reaching mode is exactly -lambda_a = -1
/// (found by bisection; tolerance 0.1 kg).
#[test]
fn iosmc_gain_implies_ms() {
    let p = CarParams::default();
    let reaching = |ms: f64| {
        let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
        // The real eigenvalue closest to -1.
        ev.iter()
            .filter(|l| l[1] == 0.0)
            .map(|l| l[0])
            .fold(f64::NAN, |acc, x| {
                if acc.is_nan() || (x + 1.0).abs() < (acc + 1.0).abs() {
                    x
                } else {
                    acc
                }
            })
    };
    let (mut lo, mut hi) = (1200.0, 1300.0);
    assert!(reaching(lo) < -1.0 && reaching(hi) > -1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if reaching(mid) < -1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    println!("reaching mode = -1 at ms = {lo:.4}");
    assert!((lo - 1250.1).abs() < 0.1, "{lo}");
}

/// Tolerance 0.05 on re and im.
#[test]
fn iosmc_full_load_has_unstable_pair() {
    let p = CarParams::default();
    let ev = iosmc_closed_loop_eigenvalues(&p, p.ms(DS0_FULL), G_IOSMC, 1.0, 0.001);
    assert!(ev.iter().any(|l| near(*l, 0.40, 6.89, 0.05)), "{ev:?}");
    assert!(ev.iter().any(|l| near(*l, 0.40, -6.89, 0.05)), "{ev:?}");
}

/// Prints the designs (run with --nocapture).
#[test]
fn print_designs() {
    let p = CarParams::default();
    for ds0 in [DS0_UNLOADED, -0.1519, DS0_HALF, DS0_FULL] {
        let ms = p.ms(ds0);
        let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
        println!("ds0 = {ds0}, ms = {ms:.6}");
        println!("  C  = {:?}", d.c);
        println!("  S0 = {:?}", d.s0);
        println!("  P  = {:?}", d.p);
        println!("  sliding eigenvalues = {:?}", d.sliding_eigenvalues);
        println!("  open-loop eigenvalues = {:?}", d.open_loop_eigenvalues);
        println!(
            "  CARE residual = {:e}, rank = {}, CB = {}",
            d.care_residual, d.controllability_rank, d.cb
        );
        println!("  E = {:?}", d.e);
        let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
        println!("  IOSMC eigenvalues = {ev:?}");
        assert!(d.care_residual < 1e-9);
    }
}
