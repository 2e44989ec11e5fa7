//! The paper's procedure in the paper's own instrument (issue 8): the plan fitted into the
//! Brown & Sharpe Global Classic 9158's measuring volume, 900 x 1500 x 800 mm, checked with
//! the nominal model independently of the planner, and what the restriction costs.
//! `cargo test -p armcal --test volume -- --nocapture` prints the figures the README quotes.

use armcal::calib::design::{self, monte_carlo, predicted_std_rad};
use armcal::calib::model::{self, NoiseModel};
use armcal::calib::paper::{self, published};
use armcal::calib::plan::{plan, InstrumentVolume, Plan, PlanOptions};
use armcal::calib::simulate::{simulate, SimOptions};
use armcal::calib::volume::DEFAULT_MARGIN_MM;
use armcal::calib::{CalibError, Experiment};
use armcal::conventions::{rad_to_arcsec, Real};
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal_io::machine_toml::read_machine;
use std::path::Path;

fn romer() -> Machine {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../machines/romer-infinite-2.0.toml");
    read_machine(&p).expect("shipped machine file parses")
}

fn cmm() -> InstrumentVolume {
    InstrumentVolume::new(published::INSTRUMENT_VOLUME_MM, None, DEFAULT_MARGIN_MM).unwrap()
}

fn in_volume(m: &Machine, v: InstrumentVolume) -> Result<Plan, CalibError> {
    plan(
        m,
        &PlanOptions {
            volume: Some(v),
            ..PlanOptions::default()
        },
    )
}

/// The probe-ball centre of a pose in the volume's frame, computed here: the nominal model's
/// forward kinematics in the machine's own frame, then the base's place (axes parallel).
fn probe_in_volume(c: &Chain, v: &InstrumentVolume, q_deg: &[Real; 6]) -> [Real; 3] {
    let t = c.fk_deg(q_deg);
    [
        t[0] + v.base_mm[0],
        t[1] + v.base_mm[1],
        t[2] + v.base_mm[2],
    ]
}

const NOISE: NoiseModel = NoiseModel {
    instrument_mm: 0.005,
    encoder_arcsec: 2.0,
};

#[test]
fn every_planned_probe_position_lies_in_the_papers_cmm() {
    let m = romer();
    assert_eq!(*m.base(), armcal::machine::Pose::IDENTITY);
    let v = cmm();
    let p = in_volume(&m, v).unwrap();
    let c = Chain::new(&m);
    println!(
        "volume {:?} mm, base at {:?} mm, margin {} mm",
        v.size_mm, v.base_mm, v.margin_mm
    );
    assert_eq!(p.poses().count(), 120);
    for (e, post, q) in p.poses() {
        let t = probe_in_volume(&c, &v, &q);
        for i in 0..3 {
            assert!(
                t[i] >= v.margin_mm && t[i] <= v.size_mm[i] - v.margin_mm,
                "{e} {post:?} {q:?}: {t:?}"
            );
        }
        assert!(
            m.check_range(&q.map(Real::to_radians)).is_ok(),
            "{e} {q:?} out of range"
        );
    }
    // the geometric conditions: the nominal tip returns in the two-point experiments
    for e in &p.experiments {
        if e.experiment.is_sweep() {
            continue;
        }
        let a = c.fk_deg(&e.postures[0].joints_deg[0]);
        let b = c.fk_deg(&e.postures[1].joints_deg[0]);
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        // 1e-9 mm: round-off (the root of 3.5's fold is found to 1e-12 deg)
        assert!(d < 1e-9, "{}: A and B {d} mm apart", e.experiment);
    }
    for (e, lo, hi) in design::extents_mm(&m, &p, &v.pose()).unwrap() {
        let q = &p
            .experiments
            .iter()
            .find(|x| x.experiment == e)
            .unwrap()
            .postures[0];
        println!(
            "  {e} ({}): x {:.0}..{:.0}, y {:.0}..{:.0}, z {:.0}..{:.0} mm; first posture {:?}",
            e.section(),
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            q.joints_deg[0]
        );
    }
}

/// The paper's plan, as printed, does not fit: the probe leaves the volume (the da1 sweep
/// alone spans some 2.9 m).
#[test]
fn the_papers_plan_does_not_fit() {
    let m = romer();
    let v = cmm();
    let p = plan(&m, &PlanOptions::default()).unwrap();
    let ext = design::extents_mm(&m, &p, &v.pose()).unwrap();
    let mut outside = 0;
    let c = Chain::new(&m);
    for (_, _, q) in p.poses() {
        if v.clearance_mm(&probe_in_volume(&c, &v, &q)) < 0.0 {
            outside += 1;
        }
    }
    println!(
        "the paper's plan: {outside} of {} probe positions outside the volume",
        p.poses().count()
    );
    for (e, lo, hi) in &ext {
        println!(
            "  {e} ({}): spans {:.0} x {:.0} x {:.0} mm",
            e.section(),
            hi[0] - lo[0],
            hi[1] - lo[1],
            hi[2] - lo[2]
        );
    }
    let (_, lo, hi) = ext.iter().find(|x| x.0 == Experiment::Da1).unwrap();
    // the da1 sweep of the stretched arm over 76 deg: more than the volume's 1500 mm
    assert!(hi[0] - lo[0] > 1500.0);
    assert!(outside > 0);
}

/// The model method is as exact on the restricted plan as on the paper's, and the paper's
/// plane-normal readings still read 2 |da_k|: the postures keep the sections' conditions.
#[test]
fn the_restricted_plan_keeps_what_the_estimators_need() {
    let m = romer();
    let v = cmm();
    let p = in_volume(&m, v).unwrap();
    let da = [4e-4, -7e-4, 1.2e-3, -3e-4, 9e-4, -1.5e-3];
    let truth = m.with_dalpha_rad(&da).unwrap();
    let data = simulate(
        &p,
        &truth,
        &SimOptions {
            instrument_pose: v.pose(),
            ..SimOptions::default()
        },
    )
    .unwrap();
    let est = model::estimate(&m, &data).unwrap();
    for (k, (e, t)) in est.delta_alpha_rad.iter().zip(da).enumerate() {
        // noise-free: round-off only (the issue-3 bound)
        assert!((e - t).abs() < 1e-9, "da{}", k + 1);
    }
    let pe = paper::estimate(&m, &data).unwrap().delta_alpha_rad;
    for k in [0, 2, 4] {
        // second-order terms ~ dalpha^2 relative
        assert!(
            (pe[k] / (2.0 * da[k].abs()) - 1.0).abs() < 1e-4,
            "da{}",
            k + 1
        );
    }
}

/// What the restriction costs: levers per experiment, the paper's plane bounds, and the model
/// method's uncertainties, predicted and simulated (100 data sets each; the spread of a
/// standard deviation from 100 samples is about 7 %, so 30 % is four of them).
#[test]
fn what_the_volume_costs() {
    let m = romer();
    let v = cmm();
    let restricted = in_volume(&m, v).unwrap();
    let unrestricted = plan(&m, &PlanOptions::default()).unwrap();
    let cmp = design::compare(&m, &unrestricted, &restricted, &NOISE).unwrap();
    println!("levers, mm per rad: unrestricted -> in the volume (ratio)");
    for c in &cmp.experiments {
        let cells: Vec<String> = (0..6)
            .map(|k| {
                let (u, r) = (c.levers_unrestricted_mm[k], c.levers_restricted_mm[k]);
                if u > 1e-6 {
                    format!("da{} {u:.1} -> {r:.1} ({:.2})", k + 1, r / u)
                } else {
                    format!("da{} -", k + 1)
                }
            })
            .collect();
        let plane = match (c.plane_std_unrestricted_rad, c.plane_std_restricted_rad) {
            (Some(u), Some(r)) => format!(
                "; plane bound {:.2} -> {:.2} arcsec",
                rad_to_arcsec(u),
                rad_to_arcsec(r)
            ),
            _ => String::new(),
        };
        println!(
            "  {} ({}): {}{plane}",
            c.experiment,
            c.experiment.section(),
            cells.join(", ")
        );
        // the experiment's own error stays visible (at least a fifth of its lever)
        let k = c.experiment.index();
        assert!(c.levers_restricted_mm[k] > 0.2 * c.levers_unrestricted_mm[k]);
    }
    let truth = m
        .with_dalpha_rad(&published::PRINTED.map(Real::to_radians))
        .unwrap();
    let seeds = 100;
    let mc_u = monte_carlo(&m, &truth, &unrestricted, &NOISE, v.pose(), 1, seeds).unwrap();
    let mc_r = monte_carlo(&m, &truth, &restricted, &NOISE, v.pose(), 1, seeds).unwrap();
    println!(
        "model method, {} mm and {} arcsec, weighted: predicted (Monte Carlo, {seeds} data \
         sets) standard uncertainty, arcsec",
        NOISE.instrument_mm, NOISE.encoder_arcsec
    );
    for k in 0..6 {
        let (u, r) = (cmp.std_unrestricted_rad[k], cmp.std_restricted_rad[k]);
        println!(
            "  da{}: unrestricted {:.2} ({:.2}), in the volume {:.2} ({:.2}), ratio {:.2}",
            k + 1,
            rad_to_arcsec(u),
            rad_to_arcsec(mc_u.spread_rad[k]),
            rad_to_arcsec(r),
            rad_to_arcsec(mc_r.spread_rad[k]),
            r / u
        );
        for (pred, mc) in [(u, &mc_u), (r, &mc_r)] {
            let ratio = mc.spread_rad[k] / pred;
            assert!(
                (ratio - 1.0).abs() < 0.3,
                "da{}: spread / predicted {ratio}",
                k + 1
            );
        }
    }
    // the prediction is the model's own first-order covariance
    let again = predicted_std_rad(&m, &restricted, &NOISE).unwrap();
    assert_eq!(again, cmp.std_restricted_rad);
}

/// Impossible requests fail with the experiment named: a base in the middle of the 9158's
/// table cannot give 3.3 (the straight arm reaches 1462 mm from the shoulder; the farthest
/// point of the volume is 1090 mm away), and a 500 mm cube fits nothing.
#[test]
fn impossible_volumes_name_the_experiment() {
    let m = romer();
    let centre =
        InstrumentVolume::new([900.0, 1500.0, 800.0], Some([450.0, 750.0, 0.0]), 20.0).unwrap();
    match in_volume(&m, centre) {
        Err(CalibError::OutsideVolume { experiment, detail }) => {
            println!("base at the centre: {experiment}: {detail}");
            assert_eq!(experiment, Experiment::Da4);
            assert!(detail.contains("outside"), "{detail}");
        }
        other => panic!("expected da4 outside the volume, got {other:?}"),
    }
    let cube = InstrumentVolume::new([500.0; 3], Some([250.0, 250.0, 0.0]), 20.0).unwrap();
    let e = in_volume(&m, cube).unwrap_err();
    let text = e.to_string();
    assert!(text.starts_with("experiment da"), "{text}");
    assert!(text.contains("500 x 500 x 500 mm"), "{text}");
}
