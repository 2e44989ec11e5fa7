//! Full identification on virtual arms with known truth (issue 7, section 6): the ROMER
//! (6 axes) and the 7-axis arm CMM, with errors in every parameter (lengths 0.1 to 0.5 mm,
//! angles 0.01 to 0.1 deg), from each data kind alone and mixed.
//!
//! * Noise-free: the identified model predicts the true arm's probe-ball centre to round-off
//!   (up to the rigid placement the data cannot see), the free unknowns are independent
//!   (well-conditioned), and every unknown named unidentifiable really is invisible: moving it
//!   together with the combination the result names leaves the data unchanged. Together these
//!   say that the named set is the true one.
//! * With noise, over 100 seeds: the errors' spread agrees with the reported uncertainties
//!   (mean z^2 per parameter within [0.6, 1.5]); Monte Carlo agrees with the covariance.
//!
//! `cargo test -p armcal --test identify -- --nocapture` prints the figures.

use armcal::calib::model::rigid_alignment;
use armcal::identify::model::Unknown;
use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{
    identify, Artefacts, Identification, IdentifyError, IdentifyOptions, Length, NoiseModel,
    ObsKind, Observation, ParamSelection, PriorOptions, Target, TargetKind,
};
use armcal::kinematics::{param_value, with_param, Chain, Param};
use armcal::machine::{Machine, Pose};
use armcal_io::machine_toml::read_machine;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn machine(file: &str) -> Machine {
    read_machine(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../machines")
            .join(file),
    )
    .expect("shipped machine file")
}

/// The ROMER geometry with every joint free over +-180 deg: these tests are about what data
/// can see, not about the paper's joint ranges (which `plan` must respect).
fn romer() -> Machine {
    machine("romer-infinite-2.0.toml")
        .modified(|links, _| {
            for l in links.iter_mut() {
                l.min_rad = -std::f64::consts::PI;
                l.max_rad = std::f64::consts::PI;
            }
        })
        .expect("valid")
}

fn arm7() -> Machine {
    machine("arm7-2.5m.toml")
}

/// The machine with an error in every parameter: lengths 0.1 to 0.5 mm, angles 0.01 to
/// 0.1 deg, mixed signs, in a fixed pattern.
fn with_errors(m: &Machine) -> Machine {
    let mut out = m.clone();
    for (i, p) in ParamSelection::all(m.dof()).params().iter().enumerate() {
        let v = param_value(&out, *p);
        let d = if p.is_angle() {
            (0.01 + 0.015 * (i % 7) as f64).to_radians()
        } else {
            0.1 + 0.05 * (i % 9) as f64
        };
        let s = if i % 3 == 0 { -1.0 } else { 1.0 };
        out = with_param(&out, *p, v + s * d).expect("valid");
    }
    out
}

/// Within reach of both arms (1.1 to 1.3 m from the shoulder) in many postures.
const NESTS: [[f64; 3]; 3] = [
    [1000.0, 200.0, 300.0],
    [800.0, -650.0, 150.0],
    [1050.0, 300.0, 650.0],
];
const SPHERES: [[f64; 3]; 2] = [[1050.0, -200.0, 450.0], [900.0, 500.0, 250.0]];

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (Vector3::from(a) - Vector3::from(b)).norm()
}

/// What a data set holds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Three nests and two calibrated lengths between them.
    Nests,
    /// Two calibrated spheres.
    Spheres,
    /// A reference instrument in a turned and shifted frame.
    Points,
    /// All of the above.
    Mixed,
}

/// Artefacts with the true positions (for the simulation) and without (for identification).
fn artefacts(kind: Kind) -> (Artefacts, Artefacts) {
    let mut targets = Vec::new();
    let mut lengths = Vec::new();
    if matches!(kind, Kind::Nests | Kind::Mixed) {
        for (i, p) in NESTS.iter().enumerate() {
            targets.push(Target {
                name: format!("nest{i}"),
                kind: TargetKind::Nest,
                position_mm: Some(*p),
            });
        }
        for (a, b) in [(0, 1), (1, 2)] {
            lengths.push(Length {
                between: [a, b],
                length_mm: dist(NESTS[a], NESTS[b]),
                std_mm: 0.001,
            });
        }
    }
    if matches!(kind, Kind::Spheres | Kind::Mixed) {
        for (i, p) in SPHERES.iter().enumerate() {
            targets.push(Target {
                name: format!("sphere{i}"),
                kind: TargetKind::Sphere {
                    diameter_mm: 25.0 + 5.0 * i as f64,
                },
                position_mm: Some(*p),
            });
        }
    }
    let truth = Artefacts {
        targets,
        lengths,
        instrument_is_base: false,
    };
    let mut unknown = truth.clone();
    for t in unknown.targets.iter_mut() {
        t.position_mm = None;
    }
    (truth, unknown)
}

fn instrument_pose() -> Pose {
    Pose::from_deg([1500.0, -300.0, 40.0], [8.0, -12.0, 150.0])
}

fn simulate(
    truth: &Machine,
    kind: Kind,
    postures: usize,
    noise: Option<NoiseModel>,
    seed: u64,
) -> Vec<Observation> {
    let (art, _) = artefacts(kind);
    let opts = ArtefactSimOptions {
        postures,
        reference_points: if matches!(kind, Kind::Points | Kind::Mixed) {
            3 * postures
        } else {
            0
        },
        instrument_pose: instrument_pose(),
        encoder_noise_arcsec: noise.map_or(0.0, |n| n.encoder_arcsec),
        probing_noise_mm: noise.map_or(0.0, |n| n.instrument_mm),
        seed,
    };
    simulate_artefacts(truth, &art, &opts).expect("simulation")
}

/// Random postures across the joint ranges.
fn random_postures(m: &Machine, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            m.links()
                .iter()
                .map(|l| rng.random_range(l.min_rad.max(-3.0)..=l.max_rad.min(3.0)))
                .collect()
        })
        .collect()
}

/// Largest distance between the identified and the true probe-ball centre over random
/// postures, after the best rigid placement of one onto the other (the data of nests,
/// spheres or an instrument in an unknown frame carry no absolute frame), mm.
fn prediction_error_mm(identified: &Machine, truth: &Machine) -> f64 {
    let (ci, ct) = (Chain::new(identified), Chain::new(truth));
    let qs = random_postures(truth, 300, 99);
    let a: Vec<Vector3<f64>> = qs.iter().map(|q| Vector3::from(ci.fk(q))).collect();
    let b: Vec<Vector3<f64>> = qs.iter().map(|q| Vector3::from(ct.fk(q))).collect();
    let (r, t) = rigid_alignment(&a, &b).expect("alignment");
    a.iter()
        .zip(&b)
        .map(|(p, q)| (r * p + t - q).norm())
        .fold(0.0, f64::max)
}

/// Moving each held machine unknown by `h` and its partners by `-k_i h` (`J_h = sum k_i J_i`,
/// so the two cancel) changes no nest residual to first order: the largest change, relative
/// to what a visible change of the same size does.
fn held_invisibility(id: &Identification, data: &[Observation]) -> f64 {
    let m = &id.machine;
    let chain = Chain::new(m);
    let base: Vec<Vector3<f64>> = data
        .iter()
        .map(|o| Vector3::from(chain.fk(&o.joints_rad)))
        .collect();
    let mut worst: f64 = 0.0;
    for held in &id.held {
        let Unknown::Machine(p) = held.unknown else {
            continue;
        };
        if held.partners.iter().any(|(u, _)| {
            matches!(
                u,
                Unknown::InstrumentTranslation(_) | Unknown::InstrumentRotation(_)
            )
        }) {
            continue;
        }
        let h = if p.is_angle() { 1e-5 } else { 1e-3 };
        let mut moved = with_param(m, p, param_value(m, p) + h).expect("valid");
        let mut centre_shift = vec![Vector3::zeros(); 16];
        for (u, k) in &held.partners {
            match u {
                Unknown::Machine(q) => {
                    moved = with_param(&moved, *q, param_value(&moved, *q) - k * h).expect("valid")
                }
                Unknown::TargetCentre { target, axis } => centre_shift[*target][*axis] -= k * h,
                _ => {}
            }
        }
        // the same size of change on a visible parameter moves points by about h x lever
        let lever = if p.is_angle() { 1000.0 } else { 1.0 };
        let c2 = Chain::new(&moved);
        for (o, p0) in data.iter().zip(&base) {
            let d = Vector3::from(c2.fk(&o.joints_rad)) - p0;
            let expect = match o.kind {
                // the residual p - c is unchanged when p moves as the nest's centre does
                ObsKind::Nest { target } => centre_shift[target],
                _ => continue,
            };
            worst = worst.max((d - expect).norm() / (h * lever));
        }
    }
    worst
}

/// The names of the held machine parameters.
/// What the data do not see: the unknowns held by an exact gauge, and those the data leave
/// to the prior (the selection's held combinations).
fn held_names(id: &Identification) -> Vec<String> {
    id.params
        .iter()
        .filter(|p| p.held || id.held.iter().any(|h| h.unknown == p.unknown))
        .map(|p| p.name.clone())
        .collect()
}

#[test]
fn noise_free_every_kind_six_and_seven_axes() {
    for nominal in [romer(), arm7()] {
        let truth = with_errors(&nominal);
        for kind in [Kind::Nests, Kind::Spheres, Kind::Points, Kind::Mixed] {
            let data = simulate(&truth, kind, 24, None, 5);
            let (_, unknown) = artefacts(kind);
            let id = identify(
                &nominal,
                &unknown,
                &data,
                &IdentifyOptions::all(nominal.dof()),
            )
            .unwrap_or_else(|e| panic!("{} {kind:?}: {e}", nominal.name()));
            let err = prediction_error_mm(&id.machine, &truth);
            let free = id
                .params
                .iter()
                .filter(|p| !p.held && p.unknown.is_machine())
                .count();
            println!(
                "{:>28} {kind:>7?}: {:>4} rows, {free:>2} machine parameters free, {:>2} held, \
                 residual RMS {:.1e} mm, prediction error {err:.1e} mm, condition number \
                 {:.0}",
                nominal.name(),
                data.len(),
                held_names(&id).len(),
                id.residual_rms_mm,
                id.condition_number
            );
            // the simulator's inverse kinematics stops within 1e-9 mm: the data are exact to
            // that, and a well-conditioned problem keeps it within a few hundred times
            assert!(
                id.residual_rms_mm < 1e-7,
                "{kind:?}: {}",
                id.residual_rms_mm
            );
            // 1e-8 of a metre-sized arm
            assert!(
                err < 1e-5,
                "{} {kind:?}: prediction error {err} mm",
                nominal.name()
            );
            // the condition number is the data's own over what they see (weakly seen
            // parameters included: their prior keeps the posterior well-posed)
            assert!(id.condition_number.is_finite(), "{kind:?}");
            // and what is named is really invisible. The combinations are worked out where the
            // unknowns were last chosen, which may be one solver step (about a millimetre on a
            // metre) from the end: their coefficients are good to about 1e-3, and so is the
            // cancellation; a visible change of the same size moves the data by about 1.
            let inv = held_invisibility(&id, &data);
            assert!(
                inv < 1e-2,
                "{} {kind:?}: a held combination moves the data ({inv})",
                nominal.name()
            );
            // what every kind must leave unseen
            let held = held_names(&id);
            let has = |n: &str| held.iter().any(|h| h == n);
            for k in 2..=nominal.dof() {
                // with alpha = -90 deg, b_(k-1) and d_k slide along the same line
                if nominal.links()[k - 2].alpha_rad.abs() > 1.0 {
                    assert!(
                        has(&format!("d_{k}_mm")),
                        "{kind:?}: d_{k} should be held: {held:?}"
                    );
                }
            }
            if kind != Kind::Points {
                // no instrument: the base pose is invisible
                for b in [
                    "base_tx_mm",
                    "base_ty_mm",
                    "base_tz_mm",
                    "base_rx_rad",
                    "base_ry_rad",
                    "base_rz_rad",
                ] {
                    assert!(has(b), "{kind:?}: {b} should be held: {held:?}");
                }
            }
            assert!(!id.unidentifiable.is_empty());
        }
    }
}

/// Nests alone, without a calibrated length: the overall scale is invisible and said so.
#[test]
fn nests_without_a_length_leave_the_scale_unseen() {
    let nominal = arm7();
    let truth = with_errors(&nominal);
    let data = simulate(&truth, Kind::Nests, 20, None, 3);
    let (_, mut unknown) = artefacts(Kind::Nests);
    unknown.lengths.clear();
    let id = identify(&nominal, &unknown, &data, &IdentifyOptions::all(7)).expect("identify");
    assert!(
        id.unidentifiable
            .iter()
            .any(|w| w.contains("overall scale")),
        "{:#?}",
        id.unidentifiable
    );
    // only the scale is held beyond the rigid placement: one length, and the data (exact to
    // the simulator's 1e-9 mm) are fitted to round-off
    let gauge: Vec<&str> = id
        .params
        .iter()
        .filter(|p| p.held && p.unknown.is_machine())
        .map(|p| p.name.as_str())
        .filter(|n| !n.starts_with("base_") && *n != "theta_offset_1_rad" && *n != "d_1_mm")
        .collect();
    assert_eq!(gauge.len(), 1, "{gauge:?}");
    assert!(id.residual_rms_mm < 1e-7, "{}", id.residual_rms_mm);
    // the scale aside, the arm is found: the identified arm scaled to the truth's size
    // predicts the truth's points to round-off
    let held = gauge[0];
    let p = id.params.iter().find(|p| p.name == held).expect("held");
    let true_value = param_value(&truth, machine_param(&p.unknown));
    let k = true_value / p.value;
    let scaled = scale_lengths(&id.machine, k);
    let err = prediction_error_mm(&scaled, &truth);
    assert!(err < 1e-5, "{held}: {err} mm");
}

/// The machine parameter of an unknown.
fn machine_param(u: &Unknown) -> Param {
    match u {
        Unknown::Machine(p) => *p,
        _ => panic!("not a machine parameter"),
    }
}

/// Every length of a machine multiplied by `k` (the overall scale).
fn scale_lengths(m: &Machine, k: f64) -> Machine {
    let mut out = m.clone();
    for p in ParamSelection::all(m.dof()).params() {
        if !p.is_angle() {
            out = with_param(&out, *p, param_value(m, *p) * k).expect("valid");
        }
    }
    out
}

/// Issue 18, item 2: the same noise-free data from 25 starts perturbed by up to ten times the
/// typical errors (lengths 1 to 5 mm, angles 0.1 to 1 deg) give the same held set, the same
/// words (their numbers aside) and the same predictions to 1e-6 mm, and no perfect fit is
/// refused. On the ROMER and the 7-axis arm.
#[test]
fn the_gauge_and_the_predictions_do_not_depend_on_the_start() {
    // the words without their numbers (coefficients differ in their last digits)
    let strip = |w: &String| -> String {
        let s: String = w
            .chars()
            .filter(|c| !c.is_ascii_digit() && *c != '.' && *c != '-' && *c != '+')
            .collect();
        s.split_whitespace().collect::<Vec<_>>().join(" ")
    };
    for nominal in [romer(), arm7()] {
        let truth = with_errors(&nominal);
        let data = simulate(&truth, Kind::Nests, 24, None, 17);
        let (_, unknown) = artefacts(Kind::Nests);
        let mut first: Option<(Vec<String>, Vec<String>, Machine)> = None;
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        for start in 0..25 {
            let mut m = nominal.clone();
            for p in ParamSelection::all(nominal.dof()).params() {
                let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                let d = if p.is_angle() {
                    rng.random_range(0.1..1.0_f64).to_radians()
                } else {
                    rng.random_range(1.0..5.0)
                };
                m = with_param(&m, *p, param_value(&m, *p) + sign * d).expect("valid");
            }
            let id = identify(&m, &unknown, &data, &IdentifyOptions::all(nominal.dof()))
                .unwrap_or_else(|e| panic!("{} start {start}: {e}", nominal.name()));
            let err = prediction_error_mm(&id.machine, &truth);
            assert!(err < 1e-6, "{} start {start}: {err} mm", nominal.name());
            let held = held_names(&id);
            let words: Vec<String> = id.unidentifiable.iter().map(strip).collect();
            match &first {
                None => first = Some((held, words, id.machine.clone())),
                Some((h0, w0, m0)) => {
                    assert_eq!(&held, h0, "{} start {start}", nominal.name());
                    assert_eq!(&words, w0, "{} start {start}", nominal.name());
                    // the two identified arms predict the same points
                    let e = prediction_error_mm(&id.machine, m0);
                    assert!(e < 1e-6, "{} start {start}: {e} mm apart", nominal.name());
                }
            }
        }
    }
}

/// Issue 18, item 1: a parameter the data do not see stays at nominal with its prior's
/// uncertainty, and one they see well does not move measurably with its prior (a tolerance
/// ten times tighter or looser changes it by far less than its uncertainty).
#[test]
fn the_prior_decides_only_what_the_data_do_not_see() {
    let nominal = arm7();
    let truth = with_errors(&nominal);
    let noise = NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 0.0,
    };
    let data = simulate(&truth, Kind::Nests, 24, Some(noise), 23);
    let (_, unknown) = artefacts(Kind::Nests);
    let with_scale = |s: f64| IdentifyOptions {
        prior: PriorOptions {
            scale: s,
            estimate_scale: false,
            ..PriorOptions::default()
        },
        ..IdentifyOptions::all(7)
    };
    let id = identify(&nominal, &unknown, &data, &with_scale(1.0)).expect("identify");
    // unseen: a pair of parameters the data see only as a combination `x_p + k x_h` (two
    // offsets along one line). The posterior mode splits the combination's change by the
    // prior variances, `dh = k tol_h^2 / tol_p^2 dp`, and the std of `h` is that of the split,
    // `tol_h tol_p / sqrt(tol_p^2 + k^2 tol_h^2)` (the data fix the sum to micrometres)
    let report = |u: &Unknown| id.params.iter().find(|p| p.unknown == *u).expect("param");
    let mut pairs = 0;
    // how often an unknown enters a combination (as held or partner): a pair whose members
    // enter no other is isolated
    let count = |u: &Unknown| {
        id.held
            .iter()
            .filter(|h| h.unknown == *u || h.named_partners().iter().any(|(p, _)| p == u))
            .count()
    };
    for h in &id.held {
        let named = h.named_partners();
        let [(pu, k)] = named.as_slice() else {
            continue;
        };
        if !(h.unknown.is_machine() && pu.is_machine()) || count(&h.unknown) != 1 || count(pu) != 1
        {
            continue;
        }
        let (rh, rp) = (report(&h.unknown), report(pu));
        let (th, tp) = (rh.prior_std.expect("prior"), rp.prior_std.expect("prior"));
        let (dh, dp) = (rh.value - rh.nominal, rp.value - rp.nominal);
        let want = k * th * th / (tp * tp) * dp;
        assert!(
            (dh - want).abs() < 0.02 * want.abs() + 1e-4,
            "{} {dh} vs {want} ({} {dp})",
            rh.name,
            rp.name
        );
        let s_want = th * tp / (tp * tp + k * k * th * th).sqrt();
        let s = rh.std.expect("free");
        assert!(
            (s - s_want).abs() < 0.02 * s_want,
            "{}: std {s} vs {s_want}",
            rh.name
        );
        pairs += 1;
    }
    assert!(pairs >= 3, "{pairs} pairs: {:#?}", id.held);
    // a parameter the data see well: a prior ten times tighter or looser moves it by less
    // than a tenth of its uncertainty
    let tight = identify(&nominal, &unknown, &data, &with_scale(0.1)).expect("tight");
    let loose = identify(&nominal, &unknown, &data, &with_scale(10.0)).expect("loose");
    for name in ["a_2_mm", "dalpha_3_rad", "theta_offset_4_rad"] {
        let get = |i: &Identification| {
            i.params
                .iter()
                .find(|p| p.name == name)
                .map(|p| (p.value, p.std.unwrap_or(f64::NAN)))
                .expect("param")
        };
        let (v, s) = get(&id);
        for other in [&tight, &loose] {
            let (w, _) = get(other);
            assert!((w - v).abs() < 0.1 * s, "{name}: {v} vs {w} (std {s})");
        }
        // and it is seen: its uncertainty is far below its prior's
        let t = id
            .params
            .iter()
            .find(|p| p.name == name)
            .and_then(|p| p.prior_std)
            .expect("prior");
        assert!(s < 0.1 * t, "{name}: std {s} prior {t}");
    }
}

/// A joint that never moves leaves its zero offset unseen, and the warning says so.
#[test]
fn a_joint_that_never_moves_is_named() {
    let nominal = romer();
    let truth = with_errors(&nominal);
    let mut data = simulate(&truth, Kind::Points, 20, None, 8);
    // the instrument's readings stay valid if joint 6 is recorded at its true value and kept
    // there: re-simulate the points with joint 6 fixed at 10 deg
    let placed = truth.with_base(instrument_pose()).expect("valid");
    let c = Chain::new(&placed);
    for o in data.iter_mut() {
        o.joints_rad[5] = 10f64.to_radians();
        let p = c.fk(&o.joints_rad);
        o.kind = ObsKind::Point { point_mm: p };
    }
    let (_, unknown) = artefacts(Kind::Points);
    let id = identify(&nominal, &unknown, &data, &IdentifyOptions::all(6)).expect("identify");
    assert!(
        id.warnings
            .iter()
            .any(|w| w.contains("joint 6 moves only 0.00 deg")),
        "{:#?}",
        id.warnings
    );
}

/// With noise, over 100 seeds: the spread of the identified parameters about the noise-free
/// identification (the truth as the data can see it) agrees with the reported standard
/// uncertainties, weighted by the noise model.
#[test]
fn uncertainties_are_honest_over_seeds() {
    let noise = NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 2.0,
    };
    for nominal in [romer(), arm7()] {
        let truth = with_errors(&nominal);
        let kind = Kind::Mixed;
        let (_, unknown) = artefacts(kind);
        let reference = identify(
            &nominal,
            &unknown,
            &simulate(&truth, kind, 12, None, 1),
            &IdentifyOptions::all(nominal.dof()),
        )
        .expect("noise-free");
        let opts = IdentifyOptions {
            noise: Some(noise),
            ..IdentifyOptions::all(nominal.dof())
        };
        let n_seeds = 100;
        let mut z2 = vec![0.0; reference.params.len()];
        let mut chi2 = 0.0;
        for seed in 0..n_seeds {
            let data = simulate(&truth, kind, 12, Some(noise), 1000 + seed);
            let id = identify(&nominal, &unknown, &data, &opts).expect("noisy");
            chi2 += id.chi2_per_dof.unwrap_or(f64::NAN) / n_seeds as f64;
            for (k, (p, r)) in id.params.iter().zip(&reference.params).enumerate() {
                assert_eq!(p.name, r.name);
                assert_eq!(
                    p.held, r.held,
                    "{}: the held set changed with the noise",
                    p.name
                );
                if let Some(s) = p.std {
                    z2[k] += ((p.value - r.value) / s).powi(2) / n_seeds as f64;
                }
            }
        }
        // the parameters the data see (their uncertainty at most half their prior's): for
        // those the spread about the truth the data see is the reported one; a parameter the
        // data barely see reports its prior's tolerance, and its estimate does not move with
        // the noise (tested apart, with the truth drawn from the prior)
        let free: Vec<(String, f64)> = reference
            .params
            .iter()
            .zip(&z2)
            .filter(|(p, _)| {
                let in_combination = reference.held.iter().any(|h| {
                    h.unknown == p.unknown
                        || h.named_partners().iter().any(|(u, _)| *u == p.unknown)
                });
                !p.held
                    && p.unknown.is_machine()
                    && !in_combination
                    && match (p.std, p.prior_std) {
                        (Some(s), Some(t)) => s < 0.5 * t,
                        _ => true,
                    }
            })
            .map(|(p, z)| (p.name.clone(), *z))
            .collect();
        let (lo, hi) = free
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(a, b), (_, z)| {
                (a.min(*z), b.max(*z))
            });
        println!(
            "{}: mean z^2 over {n_seeds} seeds of {} free machine parameters: {lo:.2} .. {hi:.2}; \
             mean chi2/dof {chi2:.3}",
            nominal.name(),
            free.len()
        );
        // the band; the mean of 100 chi-square(1) draws has a spread of 0.14
        for (name, z) in &free {
            assert!(
                (0.6..=1.5).contains(z),
                "{}: {name} mean z^2 = {z}",
                nominal.name()
            );
        }
        assert!((chi2 - 1.0).abs() < 0.1, "chi2/dof {chi2}");
    }
}

/// Monte Carlo (GUM S1) agrees with the covariance when the problem is linear over the noise.
#[test]
fn monte_carlo_agrees_with_covariance() {
    let nominal = arm7();
    let truth = with_errors(&nominal);
    let noise = NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 2.0,
    };
    let data = simulate(&truth, Kind::Mixed, 12, Some(noise), 77);
    let (_, unknown) = artefacts(Kind::Mixed);
    let opts = IdentifyOptions {
        noise: Some(noise),
        monte_carlo: 300,
        seed: 5,
        ..IdentifyOptions::all(7)
    };
    let id = identify(&nominal, &unknown, &data, &opts).expect("identify");
    let mut worst: f64 = 0.0;
    for p in id.params.iter().filter(|p| !p.held) {
        let (mc, lo, hi) = p.monte_carlo.expect("Monte Carlo ran");
        let s = p.std.expect("free");
        worst = worst.max((mc / s - 1.0).abs());
        // the 95 % interval brackets the estimate
        assert!(
            lo < p.value && p.value < hi,
            "{}: {lo} {} {hi}",
            p.name,
            p.value
        );
    }
    println!("Monte Carlo (300 trials) vs covariance: worst relative difference of the standard uncertainties {worst:.3}");
    // 300 trials estimate a standard deviation to about 4 %; 20 % is the flag
    assert!(worst < 0.2, "{worst}");
    assert!(!id
        .warnings
        .iter()
        .any(|w| w.contains("Monte Carlo disagree")));
    assert!(
        id.point_std_mm > 0.0 && id.point_std_mm < 0.05,
        "{}",
        id.point_std_mm
    );
    assert!(
        id.length_500_std_mm > 0.0 && id.length_500_std_mm < 0.05,
        "{}",
        id.length_500_std_mm
    );
}

#[test]
fn bad_data_is_a_clear_error() {
    let nominal = arm7();
    let truth = with_errors(&nominal);
    let (_, unknown) = artefacts(Kind::Nests);
    let data = simulate(&truth, Kind::Nests, 10, None, 2);
    let opts = IdentifyOptions::all(7);
    // a joint vector of the wrong length
    let mut short = data.clone();
    short[3].joints_rad.pop();
    match identify(&nominal, &unknown, &short, &opts) {
        Err(IdentifyError::BadData(m)) => {
            assert!(m.contains("row 4") && m.contains("6 joint angles"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    // a nest row naming a sphere
    let (_, mixed) = artefacts(Kind::Mixed);
    let mut wrong = data.clone();
    wrong[0].kind = ObsKind::Nest { target: 3 };
    match identify(&nominal, &mixed, &wrong, &opts) {
        Err(IdentifyError::BadData(m)) => {
            assert!(m.contains("sphere0") && m.contains("is a sphere"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    // one row for a nest of unknown position
    let one: Vec<Observation> = data
        .iter()
        .filter(|o| o.kind != ObsKind::Nest { target: 2 })
        .cloned()
        .chain(
            data.iter()
                .find(|o| o.kind == ObsKind::Nest { target: 2 })
                .cloned(),
        )
        .collect();
    match identify(&nominal, &unknown, &one, &opts) {
        Err(IdentifyError::BadData(m)) => {
            assert!(
                m.contains("nest2") && m.contains("1 distinct posture"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
    // garbage: random postures labelled as seatings in the nests
    let mut garbage = data.clone();
    for (o, q) in garbage
        .iter_mut()
        .zip(random_postures(&nominal, data.len(), 4))
    {
        o.joints_rad = q;
    }
    match identify(&nominal, &unknown, &garbage, &opts) {
        Err(
            IdentifyError::Implausible { .. }
            | IdentifyError::NotConverged { .. }
            | IdentifyError::NothingIdentifiable(_),
        ) => {}
        other => panic!("garbage accepted: {:?}", other.map(|i| i.residual_rms_mm)),
    }
    // Monte Carlo without a noise model
    let mc = IdentifyOptions {
        monte_carlo: 10,
        ..IdentifyOptions::all(7)
    };
    assert!(matches!(
        identify(&nominal, &unknown, &data, &mc),
        Err(IdentifyError::InvalidOption(_))
    ));
}

/// Against the paper's six errors (issue 7, section 6): on the simulated ROMER with errors in
/// every parameter, the standard-sphere error and the spread of a nest's centre seen by (a)
/// the nominal model, (b) the paper's six angles found by the exact model method from the
/// paper's procedure, (c) full identification from three nests and two calibrated lengths.
/// Means over 10 seeds (seed k: data seed 300 + k, sphere seed 400 + k, nest seed 500 + k).
#[test]
fn paper_six_against_full_identification_on_the_romer() {
    use armcal::calib::model::estimate_weighted;
    use armcal::calib::plan::{plan, PlanOptions};
    use armcal::calib::simulate::{simulate as simulate_plan, SimOptions};
    use armcal::calib::verify::{simulate_sphere, verify, SphereSimOptions};
    let nominal = machine("romer-infinite-2.0.toml");
    let truth = with_errors(&nominal);
    let enc = 2.0;
    let probe = 0.005;
    let noise = NoiseModel {
        instrument_mm: probe,
        encoder_arcsec: enc,
    };
    let seeds = 10;
    // [model][sphere error %, nest spread mm]
    let mut sums = [[0.0; 2]; 3];
    let free_nominal = romer();
    let free_truth = with_errors(&free_nominal);
    for k in 0..seeds {
        // (b) the paper's procedure, solved exactly for its six angles
        let p = plan(&nominal, &PlanOptions::default()).expect("plan");
        let cal = simulate_plan(
            &p,
            &truth,
            &SimOptions {
                encoder_noise_arcsec: enc,
                instrument_noise_mm: probe,
                instrument_pose: instrument_pose(),
                seed: 300 + k,
            },
        )
        .expect("simulate");
        let six = estimate_weighted(&nominal, &cal, None)
            .map(|e| e.corrected)
            // with every parameter wrong the six-error fit can be refused as implausible:
            // then the paper's correction is no correction at all
            .unwrap_or_else(|_| nominal.clone());
        // (c) full identification from nests and lengths
        let (_, unknown) = artefacts(Kind::Nests);
        let data = simulate(&free_truth, Kind::Nests, 30, Some(noise), 300 + k);
        let full = identify(
            &nominal,
            &unknown,
            &data,
            &IdentifyOptions {
                noise: Some(noise),
                ..IdentifyOptions::all(6)
            },
        )
        .expect("identify")
        .machine;
        // the verification: a 15.8754 mm sphere with 25 points, and a new nest
        let sphere = simulate_sphere(
            &truth,
            &SphereSimOptions {
                n_points: 25,
                encoder_noise_arcsec: enc,
                seed: 400 + k,
                ..SphereSimOptions::default()
            },
        )
        .expect("sphere");
        let nest = Artefacts {
            targets: vec![Target {
                name: "check".into(),
                kind: TargetKind::Nest,
                position_mm: Some([950.0, -300.0, 500.0]),
            }],
            lengths: vec![],
            instrument_is_base: false,
        };
        let seat = simulate_artefacts(
            &free_truth,
            &nest,
            &ArtefactSimOptions {
                postures: 30,
                encoder_noise_arcsec: enc,
                probing_noise_mm: probe,
                seed: 500 + k,
                ..ArtefactSimOptions::default()
            },
        )
        .expect("nest");
        for (i, m) in [&nominal, &six, &full].into_iter().enumerate() {
            let v = verify(m, None, &sphere, 15.8754).expect("fit");
            sums[i][0] += v.nominal.relative_error_pct / seeds as f64;
            let c = Chain::new(m);
            let pts: Vec<Vector3<f64>> = seat
                .iter()
                .map(|o| Vector3::from(c.fk(&o.joints_rad)))
                .collect();
            let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
            let rms = (pts.iter().map(|p| (p - mean).norm_squared()).sum::<f64>()
                / pts.len() as f64)
                .sqrt();
            sums[i][1] += rms / seeds as f64;
        }
    }
    println!("| model | sphere diameter error (%) | nest spread (mm RMS) |");
    println!("|---|---|---|");
    for (name, s) in [
        "(a) nominal",
        "(b) the paper's six (model method)",
        "(c) full identification (nests + lengths)",
    ]
    .iter()
    .zip(&sums)
    {
        println!("| {name} | {:.3} | {:.4} |", s[0], s[1]);
    }
    // full identification leaves only the noise: far better than either
    assert!(
        sums[2][1] < sums[0][1] / 10.0 && sums[2][1] < sums[1][1] / 10.0,
        "{sums:?}"
    );
    assert!(
        sums[2][0] < sums[0][0] && sums[2][0] < sums[1][0],
        "{sums:?}"
    );
}

/// Robust to a poor start: errors ten times larger (lengths 1 to 5 mm, angles 0.1 to 1 deg,
/// which put the nominal ball 30 mm off, twice a sphere's radius) are still found from the
/// nominal start with mixed data (the spheres join after the other rows have been solved).
#[test]
fn a_poor_start_still_converges() {
    let nominal = arm7();
    let mut truth = nominal.clone();
    for (i, p) in ParamSelection::all(7).params().iter().enumerate() {
        let v = param_value(&truth, *p);
        let d = if p.is_angle() {
            (0.1 + 0.15 * (i % 7) as f64).to_radians()
        } else {
            1.0 + 0.5 * (i % 9) as f64
        };
        let s = if i % 2 == 0 { -1.0 } else { 1.0 };
        truth = with_param(&truth, *p, v + s * d).expect("valid");
    }
    let data = simulate(&truth, Kind::Mixed, 20, None, 21);
    let (_, unknown) = artefacts(Kind::Mixed);
    let id = identify(&nominal, &unknown, &data, &IdentifyOptions::all(7)).expect("identify");
    let err = prediction_error_mm(&id.machine, &truth);
    println!(
        "poor start: {} iterations ({}), residual RMS {:.1e} mm, prediction error {err:.1e} mm",
        id.solver.iterations, id.solver.reason, id.residual_rms_mm
    );
    assert!(err < 1e-5, "{err}");
}

/// Issue 18, item 3: without any noise option the noise is estimated from the residuals and
/// the reported uncertainties hold: over 100 seeds (probing noise 10 um, nests and two
/// calibrated lengths), the observed spread of each parameter the data see over its mean
/// reported standard uncertainty lies in [0.8, 1.25] (the sample std of 100 draws is good to
/// about 7 %: the band is three of those), and the estimated noise is the simulated one to
/// 5 %.
#[test]
fn uncertainties_are_honest_without_any_noise_option() {
    let probing_mm = 0.01;
    let noise = NoiseModel {
        instrument_mm: probing_mm,
        encoder_arcsec: 0.0,
    };
    for nominal in [romer(), arm7()] {
        let truth = with_errors(&nominal);
        let (_, unknown) = artefacts(Kind::Nests);
        let opts = IdentifyOptions::all(nominal.dof());
        let n_seeds = 100;
        let mut values: Vec<Vec<f64>> = Vec::new();
        let mut stds: Vec<Vec<f64>> = Vec::new();
        let mut sigma = 0.0;
        let mut reference: Option<Identification> = None;
        for seed in 0..n_seeds {
            let data = simulate(&truth, Kind::Nests, 24, Some(noise), 5000 + seed);
            let id = identify(&nominal, &unknown, &data, &opts).expect("noisy");
            let nest = id
                .noise
                .kinds
                .iter()
                .find(|k| k.kind == armcal::identify::DataKind::Nest)
                .and_then(|k| k.sigma_mm)
                .expect("estimated");
            sigma += nest / n_seeds as f64;
            values.push(id.params.iter().map(|p| p.value).collect());
            stds.push(
                id.params
                    .iter()
                    .map(|p| p.std.unwrap_or(f64::NAN))
                    .collect(),
            );
            reference.get_or_insert(id);
        }
        let reference = reference.expect("one run");
        assert!(
            (sigma / probing_mm - 1.0).abs() < 0.05,
            "{}: estimated noise {sigma} mm for {probing_mm} mm",
            nominal.name()
        );
        let mut checked = 0;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for (k, p) in reference.params.iter().enumerate() {
            let in_combination = reference.held.iter().any(|h| {
                h.unknown == p.unknown || h.named_partners().iter().any(|(u, _)| *u == p.unknown)
            });
            let seen = match (p.std, p.prior_std) {
                (Some(s), Some(t)) => s < 0.5 * t,
                (Some(_), None) => true,
                _ => false,
            };
            if p.held || !p.unknown.is_machine() || in_combination || !seen {
                continue;
            }
            let v: Vec<f64> = values.iter().map(|x| x[k]).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let spread =
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
            let reported = stds.iter().map(|s| s[k]).sum::<f64>() / stds.len() as f64;
            let ratio = spread / reported;
            lo = lo.min(ratio);
            hi = hi.max(ratio);
            assert!(
                (0.8..=1.25).contains(&ratio),
                "{}: {} observed spread / reported std = {ratio}",
                nominal.name(),
                p.name
            );
            checked += 1;
        }
        println!(
            "{}: no noise option, {n_seeds} seeds: estimated noise {sigma:.5} mm (simulated \
             {probing_mm}); observed spread / reported std of {checked} parameters {lo:.2} .. \
             {hi:.2}",
            nominal.name()
        );
        assert!(checked >= 10, "{checked}");
    }
}

/// Issue 18, item 4: a mislabelled row (the ball in one nest, labelled another) and a 5 mm
/// outlier are refused with the row named (and the better nest said); `robust` down-weights
/// them and the result matches the clean data's; ten copies of the rows count as the
/// distinct postures they are.
#[test]
fn bad_rows_are_found_and_named() {
    let nominal = arm7();
    let truth = with_errors(&nominal);
    let noise = NoiseModel {
        instrument_mm: 0.01,
        encoder_arcsec: 0.0,
    };
    let data = simulate(&truth, Kind::Nests, 24, Some(noise), 31);
    let (_, unknown) = artefacts(Kind::Nests);
    let opts = IdentifyOptions::all(7);
    let clean = identify(&nominal, &unknown, &data, &opts).expect("clean data pass");
    // the first row of nest 1, labelled nest 0
    let i1 = data
        .iter()
        .position(|o| o.kind == ObsKind::Nest { target: 1 })
        .expect("nest 1");
    let mut mislabelled = data.clone();
    mislabelled[i1].kind = ObsKind::Nest { target: 0 };
    match identify(&nominal, &unknown, &mislabelled, &opts) {
        Err(IdentifyError::BadRows(rows)) => {
            assert_eq!(rows.len(), 1, "{rows:?}");
            assert_eq!(rows[0].index, i1);
            assert_eq!(rows[0].better_target, Some(1), "{rows:?}");
            assert!(
                rows[0]
                    .better_mm
                    .is_some_and(|d| d < rows[0].residual_mm / 10.0),
                "{rows:?}"
            );
        }
        other => panic!("a mislabelled row passed: {other:?}"),
    }
    // a 5 mm outlier: one posture's joint 2 off by as much as moves the ball 5 mm
    let mut outlier = data.clone();
    let i5 = 10;
    outlier[i5].joints_rad[1] += 5.0 / 1000.0;
    match identify(&nominal, &unknown, &outlier, &opts) {
        Err(IdentifyError::BadRows(rows)) => {
            assert_eq!(rows.iter().map(|r| r.index).collect::<Vec<_>>(), vec![i5]);
            assert!(rows[0].standardized > 7.0, "{rows:?}");
        }
        other => panic!("an outlier passed: {other:?}"),
    }
    // robust: down-weighted, and the rest decides
    let robust = IdentifyOptions {
        robust: true,
        ..IdentifyOptions::all(7)
    };
    let id = identify(&nominal, &unknown, &outlier, &robust).expect("robust");
    assert!(
        id.down_weighted
            .iter()
            .any(|w| w.index == i5 && w.sigma > 7.0),
        "{:#?}",
        id.down_weighted
    );
    assert!(id.warnings.iter().any(|w| w.contains("down-weighted")));
    let err = prediction_error_mm(&id.machine, &clean.machine);
    // the clean identification's point uncertainty is about 0.01 mm: the outlier, with its
    // weight bounded at Huber's constant, moves the arm by far less than a millimetre
    assert!(err < 0.1, "robust result {err} mm from the clean one");
    // the same rows ten times: the distinct postures are counted once each
    let mut repeated = Vec::new();
    let few: Vec<Observation> = data
        .iter()
        .filter(|o| matches!(o.kind, ObsKind::Nest { target } if target < 3))
        .take(3)
        .cloned()
        .chain(data.iter().skip(24).take(30).cloned())
        .collect();
    for _ in 0..10 {
        repeated.extend(few.iter().cloned());
    }
    let id = identify(&nominal, &unknown, &repeated, &opts);
    match id {
        Ok(id) => {
            assert!(
                id.warnings
                    .iter()
                    .any(|w| w.contains("repeat an earlier posture")
                        || w.contains("distinct postures")),
                "{:#?}",
                id.warnings
            )
        }
        Err(IdentifyError::BadData(m)) => assert!(m.contains("distinct posture"), "{m}"),
        Err(other) => panic!("{other:?}"),
    }
}

/// Issue 18, item 4: a length of `std_mm = 1e-12` converges, or is refused as not converged
/// with a reason that is not empty.
#[test]
fn a_length_of_tiny_uncertainty_converges_or_says_why() {
    let nominal = romer();
    let truth = with_errors(&nominal);
    let data = simulate(&truth, Kind::Nests, 20, None, 41);
    let (_, mut unknown) = artefacts(Kind::Nests);
    for l in unknown.lengths.iter_mut() {
        l.std_mm = 1e-12;
    }
    match identify(&nominal, &unknown, &data, &IdentifyOptions::all(6)) {
        Ok(id) => {
            assert!(id.solver.converged);
            let err = prediction_error_mm(&id.machine, &truth);
            assert!(
                err < 1e-5,
                "{err} mm, residual {} mm, {} ({} iterations)",
                id.residual_rms_mm,
                id.solver.reason,
                id.solver.iterations
            );
        }
        Err(e @ IdentifyError::NotConverged { .. }) => {
            let m = e.to_string();
            assert!(!m.trim_end().ends_with("()"), "{m}");
        }
        Err(other) => panic!("{other}"),
    }
}
