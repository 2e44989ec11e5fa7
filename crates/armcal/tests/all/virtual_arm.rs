//! The virtual arm proves which estimator is right (issue #3, section 6).
//!
//! Truths are the shipped machine files with errors injected; the instrument's frame is
//! rotated and shifted against the arm's. Figures are printed with `--nocapture`.

use armcal::calib::plan::{plan, Plan, PlanOptions};
use armcal::calib::simulate::{simulate, SimOptions};
use armcal::calib::{model, paper};
use armcal::conventions::Real;
use armcal::machine::{Machine, Pose};
use armcal_io::machine_toml::read_machine;
use std::path::Path;

fn machine(file: &str) -> Machine {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../machines")
        .join(file);
    read_machine(&p).expect("shipped machine file parses")
}

/// The paper's reported results, injected as degrees (what the paper says they are).
fn paper_errors_rad() -> [Real; 6] {
    paper::published::PRINTED.map(Real::to_radians)
}

const MACHINES: [&str; 2] = ["romer-infinite-2.0.toml", "demo-2.5m.toml"];

fn rotated_instrument() -> Pose {
    Pose::from_deg([1500.0, 200.0, -100.0], [5.0, -10.0, 120.0])
}

fn default_plan(m: &Machine) -> Plan {
    plan(m, &PlanOptions::default()).expect("the default plan fits both machines")
}

/// The plan run noise-free on `truth`, seen from an instrument at `pose`.
fn noise_free(p: &Plan, truth: &Machine, pose: Pose) -> Vec<armcal::calib::Measurement> {
    let o = SimOptions {
        instrument_pose: pose,
        ..SimOptions::default()
    };
    simulate(p, truth, &o).expect("simulation of a valid plan")
}

#[test]
fn model_method_recovers_every_error_noise_free() {
    // mixed signs and sizes, so that nothing relies on all errors being positive
    let injected = [
        paper_errors_rad(),
        [4e-4, -7e-4, 1.2e-3, -3e-4, 9e-4, -1.5e-3],
    ];
    for file in MACHINES {
        let m = machine(file);
        let p = default_plan(&m);
        for da in injected {
            let truth = m.with_dalpha_rad(&da).unwrap();
            for pose in [Pose::IDENTITY, rotated_instrument()] {
                let data = noise_free(&p, &truth, pose);
                let est = model::estimate(&m, &data).unwrap();
                let worst = (0..6)
                    .map(|k| (est.delta_alpha_rad[k] - da[k]).abs())
                    .fold(0.0, Real::max);
                println!(
                    "{file}: worst |error| {worst:.2e} rad, condition {:.1}",
                    est.condition_number
                );
                // the bound; round-off alone is ~1e-16 rad
                assert!(worst < 1e-9, "{file}: {worst:e}");
                assert!(est.warnings.is_empty(), "{:?}", est.warnings);
            }
        }
    }
}

/// With noise the model method's errors must be consistent with its reported uncertainties:
/// over many seeds, the mean of z^2 = ((estimate - truth) / std)^2 is 1 for an honest std.
/// Checked unweighted and weighted by the (true) noise model.
#[test]
fn model_uncertainties_are_consistent_over_seeds() {
    let seeds = 120;
    let noise = model::NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 2.0,
    };
    for file in MACHINES {
        let m = machine(file);
        let truth = m.with_dalpha_rad(&paper_errors_rad()).unwrap();
        let p = default_plan(&m);
        for weights in [None, Some(&noise)] {
            let mut z2 = [0.0; 6];
            let mut spread = [0.0; 6];
            let mut reported = [0.0; 6];
            let mut chi2 = 0.0;
            for seed in 0..seeds {
                let data = simulate(
                    &p,
                    &truth,
                    &SimOptions {
                        instrument_pose: rotated_instrument(),
                        instrument_noise_mm: noise.instrument_mm,
                        encoder_noise_arcsec: noise.encoder_arcsec,
                        seed,
                    },
                )
                .unwrap();
                let est = model::estimate_weighted(&m, &data, weights).unwrap();
                chi2 += est.chi2_per_dof.unwrap_or(Real::NAN) / seeds as Real;
                for k in 0..6 {
                    let e = est.delta_alpha_rad[k] - truth.dalpha_rad()[k];
                    z2[k] += (e / est.delta_alpha_std_rad[k]).powi(2) / seeds as Real;
                    spread[k] += e * e / seeds as Real;
                    reported[k] += est.delta_alpha_std_rad[k] / seeds as Real;
                }
            }
            let label = if weights.is_some() {
                "weighted"
            } else {
                "unweighted"
            };
            println!("{file}, {label} (mean chi2/dof {chi2:.3}):");
            for k in 0..6 {
                println!(
                    "  da{}: observed spread {:.2} arcsec, mean reported std {:.2} arcsec, mean z^2 {:.2}",
                    k + 1,
                    armcal::conventions::rad_to_arcsec(spread[k].sqrt()),
                    armcal::conventions::rad_to_arcsec(reported[k]),
                    z2[k]
                );
                // mean of 120 chi^2(1) values has standard deviation sqrt(2/120) = 0.13; the
                // band [0.5, 1.6] is about 4 of them either way, yet rejects a std off by 40 %.
                assert!(
                    z2[k] > 0.5 && z2[k] < 1.6,
                    "{file} {label} da{}: {}",
                    k + 1,
                    z2[k]
                );
            }
            if weights.is_some() {
                // the true noise model describes the data: chi2/dof ~ 1 (120 x ~350 dof)
                assert!((chi2 - 1.0).abs() < 0.05, "{file}: chi2/dof {chi2}");
            }
        }
    }
}

/// The paper's method on the same data, noise free: its bias per error, and why.
///
/// In armcal's convention (the issue's: dalpha_k tilts Z_(k+1) at the end of link k):
/// * da1, da3, da5 (plane normals): the sweep of joint k+1 traces a plane normal to Z_(k+1);
///   turning joint k by 180 deg mirrors that normal, so the two planes meet at 2 |dalpha_k|:
///   the paper's value is exactly twice the error, without its sign.
/// * da6 (Eq. 4): turning joint 5 moves the tip off the joint-5 axis by both dalpha_6 (lever
///   b7) and dalpha_5 (lever L6 = hypot(a7, b7)), so Eq. 4 gives |dalpha_6 -/+ (L6/b7) dalpha_5|
///   (minus on the ROMER, plus on the demo arm, whose link 5 twists the other way).
/// * da4, da2 (Eq. 5, 6): a tilt dalpha_k turns everything beyond frame k+1's origin, so in
///   the two-point postures it moves the tip by dalpha_k times the distance from that origin to
///   the tip. Eq. 5's lever b5 + b7 is (to 1 %) that distance for the **elbow** (frames 3, 4),
///   where da3 acts: in 3.3 its term reads +1.009 da3 - 0.252 da4 (da4 acts at the wrist, lever
///   L6 = 178 mm, and X5 is X4 turned by joint 4's 186.3 deg zero offset, so a positive da4
///   moves the tip against a positive da3: an isolated da4 reads -0.25 x)
///   and no da5. Eq. 6's lever b3 + b5 + b7 is the distance from the **shoulder** (frame 2),
///   where da1 acts: in 3.5 its term reads -1.004 da1 + 0.491 da2 + 0.491 da3 - 0.123 da4.
///   `calib::paper::response` derives these by differences of the estimator, and
///   `eq5_and_eq6_terms_on_the_romer` checks them against the Jacobian. dY is read along the
///   instrument's Y, so the mixes change with how the instrument is turned
///   (`paper_terms_over_instrument_poses`).
#[test]
fn paper_method_bias_is_measured_and_explained() {
    for file in MACHINES {
        let m = machine(file);
        let p = default_plan(&m);
        let da = paper_errors_rad();
        let truth = m.with_dalpha_rad(&da).unwrap();
        for pose in [Pose::IDENTITY, rotated_instrument()] {
            let data = noise_free(&p, &truth, pose);
            let est = paper::estimate(&m, &data).unwrap().delta_alpha_rad;
            println!("{file} instrument t = {:?} mm:", pose.translation_mm);
            for k in 0..6 {
                println!(
                    "  da{}: truth {:.4} deg, paper {:.4} deg, bias {:+.4} deg ({:+.0} %)",
                    k + 1,
                    da[k].to_degrees(),
                    est[k].to_degrees(),
                    (est[k] - da[k]).to_degrees(),
                    100.0 * (est[k] / da[k] - 1.0)
                );
            }
            // normal angles: twice the error (second-order terms ~ dalpha^2 ~ 1e-6 relative)
            for k in [0, 2, 4] {
                assert!(
                    (est[k] / (2.0 * da[k].abs()) - 1.0).abs() < 1e-4,
                    "da{}",
                    k + 1
                );
            }
            // Eq. 4 mixes da5 in with lever ratio L6 / b7; whether the two tilts add or
            // subtract depends on the sign of link 5's twist (-90 deg on the ROMER, +90 on the
            // demo arm), so accept either sign but nothing else (2 % covers the second-order
            // terms and the wrist offsets along the joint-5 axis)
            let tip = m.probe().tip_mm;
            let l6 = (tip[0] * tip[0] + tip[2] * tip[2]).sqrt();
            let r = l6 / tip[2];
            let candidates = [(da[5] - r * da[4]).abs(), (da[5] + r * da[4]).abs()];
            assert!(
                candidates.iter().any(|c| (est[5] / c - 1.0).abs() < 2e-2),
                "da6: {} vs {candidates:?}",
                est[5]
            );
        }
    }
}

/// Geometry errors outside the six-error model (here arm 1 0.2 mm long and a 0.01 deg zero
/// offset on joint 3) cannot be absorbed: with a noise model the estimator says so through
/// chi2/dof and a warning, while the same noise with only perpendicularity errors does not.
#[test]
fn unmodelled_errors_are_flagged_by_the_noise_model() {
    let m = machine("romer-infinite-2.0.toml");
    let p = default_plan(&m);
    let noise = model::NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 2.0,
    };
    let sim = SimOptions {
        instrument_pose: rotated_instrument(),
        instrument_noise_mm: noise.instrument_mm,
        encoder_noise_arcsec: noise.encoder_arcsec,
        seed: 11,
    };
    let clean = m.with_dalpha_rad(&paper_errors_rad()).unwrap();
    let dirty = clean
        .modified(|links, _| {
            links[1].b_mm += 0.2;
            links[2].theta_offset_rad += 0.01_f64.to_radians();
        })
        .unwrap();
    let ok =
        model::estimate_weighted(&m, &simulate(&p, &clean, &sim).unwrap(), Some(&noise)).unwrap();
    let bad =
        model::estimate_weighted(&m, &simulate(&p, &dirty, &sim).unwrap(), Some(&noise)).unwrap();
    println!(
        "chi2/dof: six errors only {:.2}, with unmodelled errors {:.2} (residual RMS {:.4} vs {:.4} mm)",
        ok.chi2_per_dof.unwrap(),
        bad.chi2_per_dof.unwrap(),
        ok.residual_rms_mm,
        bad.residual_rms_mm
    );
    assert!(ok.warnings.is_empty(), "{:?}", ok.warnings);
    assert!(bad.chi2_per_dof.unwrap() > model::CHI2_WARNING);
    assert!(
        bad.warnings.iter().any(|w| w.contains("chi2/dof")),
        "{:?}",
        bad.warnings
    );
}

/// The paper's Eq. 5 and 6 read the instrument's Y (issue 8): over 100 random instrument poses
/// (`paper::random_instrument_poses(100, 1)`) each term's coefficients stay proportional to
/// the aligned instrument's (the motion read has one direction; only its projection on Y
/// changes), scaled by at most 1; the plane-normal angles and Eq. 4 do not change. With the
/// paper's errors injected, its da4 has the wrong sign from every pose: Eq. 5's term is at
/// most |1.009 da3 - 0.252 da4| = 0.0275 deg in size, less than the 2 |da5| = 0.0688 deg it
/// then subtracts.
#[test]
fn paper_terms_over_instrument_poses() {
    let m = machine("romer-infinite-2.0.toml");
    let p = default_plan(&m);
    let aligned = paper::response(&m, &p, Pose::IDENTITY).unwrap();
    let da = paper_errors_rad();
    let mut lo = [Real::INFINITY; 6];
    let mut hi = [Real::NEG_INFINITY; 6];
    for pose in paper::random_instrument_poses(100, 1) {
        let r = paper::response(&m, &p, pose).unwrap();
        for (got, base) in [
            (r.eq5_term, aligned.eq5_term),
            (r.eq6_term, aligned.eq6_term),
        ] {
            // the scale is the coefficient of the largest aligned entry
            let k = (0..6)
                .max_by(|a, b| base[*a].abs().total_cmp(&base[*b].abs()))
                .unwrap();
            let scale = got[k] / base[k];
            assert!(scale.abs() <= 1.0 + 1e-6, "scale {scale}");
            for j in 0..6 {
                // 1e-6: the differences' round-off (see paper::RESPONSE_STEP_RAD)
                assert!(
                    (got[j] - scale * base[j]).abs() < 1e-6,
                    "da{}: {got:?}",
                    j + 1
                );
            }
        }
        for i in [0, 2, 4, 5] {
            for j in 0..6 {
                assert!((r.isolated[i][j] - aligned.isolated[i][j]).abs() < 1e-6);
            }
        }
        let est = paper::estimate_noise_free(&m, &p, &da, pose)
            .unwrap()
            .delta_alpha_rad;
        assert!(est[3] < 0.0 && da[3] > 0.0, "da4 {est:?}");
        for k in 0..6 {
            let b = 100.0 * (est[k] / da[k] - 1.0);
            lo[k] = lo[k].min(b);
            hi[k] = hi[k].max(b);
        }
    }
    let named = paper::estimate_noise_free(&m, &p, &da, paper::turned_instrument())
        .unwrap()
        .delta_alpha_rad;
    let al = paper::estimate_noise_free(&m, &p, &da, Pose::IDENTITY)
        .unwrap()
        .delta_alpha_rad;
    for k in 0..6 {
        println!(
            "da{}: paper's error {:+.0} % aligned, {:+.0} % turned (t = {:?} mm, r = {:?} deg), \
             {:+.0} .. {:+.0} % over 100 random instrument poses",
            k + 1,
            100.0 * (al[k] / da[k] - 1.0),
            100.0 * (named[k] / da[k] - 1.0),
            paper::TURNED_TRANSLATION_MM,
            paper::TURNED_ROTATION_DEG,
            lo[k],
            hi[k]
        );
    }
}
