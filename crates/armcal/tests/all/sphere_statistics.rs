//! The standard-sphere comparison of the paper's section 4.2, as statistics over seeds
//! (issue 8): means with their standard errors, for three independent sets of seeds, with the
//! instrument aligned with the arm and turned. `cargo test -p armcal --test sphere_statistics
//! -- --nocapture` prints the figures the README quotes.
//!
//! **Protocol.** Truth: the shipped ROMER file with the paper's reported errors injected (taken
//! as the degrees it labels them). For set s = 0, 1, 2 and seed i = 0..20: calibration seed
//! `c = 20 s + i` (the default plan simulated with 5 um instrument noise per axis and 2 arcsec
//! encoder noise, ChaCha8 seed c, instrument aligned = identity pose, or turned =
//! `paper::turned_instrument()`), calibrated by the model method (unweighted) and by the
//! paper's method; then 4 points on the 15.8754 mm sphere at (1300, 0, 0) mm probed by the true
//! arm with 2 arcsec encoder noise (`simulate_sphere`, seed `1000 + c`, postures within +-30 deg
//! of a reference), fitted with the nominal model and with each correction. Per data set the
//! figure is |relative diameter error| in percent; a set's mean over its 20 data sets is
//! quoted with its standard error (sample standard deviation / sqrt(20)), and the paper's
//! improvement as the mean of the paired difference nominal - paper, with its standard error.
//!
//! Only robust facts are asserted: the model method's correction helps by far more than its
//! standard error; the paper's correction does not (its mean improvement is below three
//! standard errors in every set and both instruments).

use armcal::calib::plan::{plan, PlanOptions};
use armcal::calib::simulate::{simulate, SimOptions};
use armcal::calib::verify::{simulate_sphere, verify, SphereSimOptions, PAPER_SPHERE_DIAMETER_MM};
use armcal::calib::{model, paper};
use armcal::conventions::Real;
use armcal::machine::{Machine, Pose};
use armcal_io::machine_toml::read_machine;
use std::path::Path;

const SETS: u64 = 3;
const SEEDS_PER_SET: u64 = 20;
const INSTRUMENT_NOISE_MM: Real = 0.005;
const ENCODER_NOISE_ARCSEC: Real = 2.0;
const SPHERE_SEED_OFFSET: u64 = 1000;

fn romer() -> Machine {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../machines/romer-infinite-2.0.toml");
    read_machine(&p).expect("shipped machine file parses")
}

/// Mean and standard error of the mean.
fn mean_se(v: &[Real]) -> (Real, Real) {
    let n = v.len() as Real;
    let m = v.iter().sum::<Real>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<Real>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Per data set: |relative error| in percent with the nominal, model-corrected and
/// paper-corrected machine.
fn one(m: &Machine, truth: &Machine, pose: Pose, c: u64) -> [Real; 3] {
    let p = plan(m, &PlanOptions::default()).expect("default plan");
    let data = simulate(
        &p,
        truth,
        &SimOptions {
            instrument_pose: pose,
            instrument_noise_mm: INSTRUMENT_NOISE_MM,
            encoder_noise_arcsec: ENCODER_NOISE_ARCSEC,
            seed: c,
        },
    )
    .expect("simulation");
    let model_m = model::estimate(m, &data).expect("model").corrected;
    let paper_m = m
        .with_dalpha_rad(&paper::estimate(m, &data).expect("paper").delta_alpha_rad)
        .expect("paper machine");
    let q = simulate_sphere(
        truth,
        &SphereSimOptions {
            n_points: 4,
            encoder_noise_arcsec: ENCODER_NOISE_ARCSEC,
            seed: SPHERE_SEED_OFFSET + c,
            ..SphereSimOptions::default()
        },
    )
    .expect("sphere");
    let a = verify(m, Some(&model_m), &q, PAPER_SPHERE_DIAMETER_MM).expect("fit");
    let b = verify(m, Some(&paper_m), &q, PAPER_SPHERE_DIAMETER_MM).expect("fit");
    [
        a.nominal.relative_error_pct,
        a.corrected.expect("corrected").relative_error_pct,
        b.corrected.expect("corrected").relative_error_pct,
    ]
}

#[test]
fn sphere_comparison_over_seed_sets() {
    let m = romer();
    let truth = m
        .with_dalpha_rad(&paper::published::PRINTED.map(Real::to_radians))
        .unwrap();
    println!(
        "standard sphere {PAPER_SPHERE_DIAMETER_MM} mm, 4 points; {SETS} sets x {SEEDS_PER_SET} \
         seeds (calibration seed c = 20 s + i, sphere seed {SPHERE_SEED_OFFSET} + c); \
         {INSTRUMENT_NOISE_MM} mm, {ENCODER_NOISE_ARCSEC} arcsec; mean |relative error| % +- \
         standard error"
    );
    for (label, pose) in [
        ("aligned", Pose::IDENTITY),
        ("turned", paper::turned_instrument()),
    ] {
        let mut all: Vec<[Real; 3]> = Vec::new();
        for s in 0..SETS {
            let rows: Vec<[Real; 3]> = (0..SEEDS_PER_SET)
                .map(|i| one(&m, &truth, pose, SEEDS_PER_SET * s + i))
                .collect();
            all.extend(&rows);
            let col = |k: usize| rows.iter().map(|r| r[k]).collect::<Vec<_>>();
            let (nom, nom_se) = mean_se(&col(0));
            let (mdl, mdl_se) = mean_se(&col(1));
            let (pap, pap_se) = mean_se(&col(2));
            let gain_paper: Vec<Real> = rows.iter().map(|r| r[0] - r[2]).collect();
            let gain_model: Vec<Real> = rows.iter().map(|r| r[0] - r[1]).collect();
            let (gp, gp_se) = mean_se(&gain_paper);
            let (gm, gm_se) = mean_se(&gain_model);
            println!(
                "  {label:7} set {s} (c = {}..{}): nominal {nom:.2} +- {nom_se:.2}, model \
                 {mdl:.3} +- {mdl_se:.3}, paper {pap:.2} +- {pap_se:.2}; paper's improvement \
                 {gp:+.2} +- {gp_se:.2} ({:+.1} SE), model's {gm:+.2} +- {gm_se:.2}",
                SEEDS_PER_SET * s,
                SEEDS_PER_SET * s + SEEDS_PER_SET - 1,
                gp / gp_se
            );
            // the model method's correction helps, far beyond its standard error
            assert!(
                gm > 5.0 * gm_se,
                "{label} set {s}: model gain {gm} +- {gm_se}"
            );
            // the paper's does not: its mean improvement is below three standard errors
            // (it may be worse; it is never significantly better)
            assert!(
                gp < 3.0 * gp_se,
                "{label} set {s}: paper gain {gp} +- {gp_se}"
            );
        }
        let col = |k: usize| all.iter().map(|r| r[k]).collect::<Vec<_>>();
        let (nom, nom_se) = mean_se(&col(0));
        let (mdl, mdl_se) = mean_se(&col(1));
        let (pap, pap_se) = mean_se(&col(2));
        let (gp, gp_se) = mean_se(&all.iter().map(|r| r[0] - r[2]).collect::<Vec<_>>());
        println!(
            "  {label:7} all {} data sets: nominal {nom:.2} +- {nom_se:.2}, model {mdl:.3} +- \
             {mdl_se:.3}, paper {pap:.2} +- {pap_se:.2}; paper's improvement {gp:+.2} +- \
             {gp_se:.2} ({:+.1} SE)",
            all.len(),
            gp / gp_se
        );
        assert!(
            gp < 3.0 * gp_se,
            "{label} pooled: paper gain {gp} +- {gp_se}"
        );
    }
}

/// Noise-free, the model method's correction reproduces the sphere exactly (to the IK's
/// round-off, 1e-6 mm), whatever the instrument's pose; the nominal model does not.
#[test]
fn model_correction_is_exact_noise_free() {
    let m = romer();
    let truth = m
        .with_dalpha_rad(&paper::published::PRINTED.map(Real::to_radians))
        .unwrap();
    let p = plan(&m, &PlanOptions::default()).unwrap();
    for c in 0..SEEDS_PER_SET {
        let data = simulate(
            &p,
            &truth,
            &SimOptions {
                instrument_pose: paper::turned_instrument(),
                seed: c,
                ..SimOptions::default()
            },
        )
        .unwrap();
        let corrected = model::estimate(&m, &data).unwrap().corrected;
        let q = simulate_sphere(
            &truth,
            &SphereSimOptions {
                seed: SPHERE_SEED_OFFSET + c,
                ..SphereSimOptions::default()
            },
        )
        .unwrap();
        let r = verify(&m, Some(&corrected), &q, PAPER_SPHERE_DIAMETER_MM).unwrap();
        let e = r.corrected.unwrap().error_mm;
        assert!(e.abs() < 1e-6, "seed {c}: {e} mm");
        assert!(
            r.nominal.error_mm.abs() > 1e-4,
            "seed {c}: {}",
            r.nominal.error_mm
        );
    }
}
