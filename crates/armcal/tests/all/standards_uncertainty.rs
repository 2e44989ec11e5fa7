//! The standards' uncertainties are the measurement's, not the model's error (issue 21).
//!
//! * With the true model of the virtual 7-axis arm and the demo's noise (1 arcsec encoders,
//!   2 um probing, stated in the spec's `[uncertainty]`), every figure's reported standard
//!   uncertainty agrees within a factor [`SPREAD_FACTOR`] with the figure's standard
//!   deviation over [`SEEDS`] simulated logs, and the figures pass the demo's limits.
//! * With the nominal model (errors of millimetres), the figures far beyond their limits FAIL
//!   (they were "not decidable" when the uncertainty came from the residuals' scatter).
//! * Repeated seatings in one posture measure the noise from the log, the same with the wrong
//!   model as with the true one.

use armcal::calib::simulate::Noise;
use armcal::machine::Machine;
use armcal::standards::simulate::{simulate_suite, TestSimOptions};
use armcal::standards::uncertainty::{decide, uncertainties, Decision, StatedNoise};
use armcal::standards::{evaluate, Suite, TestKind, TestRow, FIGURE_NAMES};
use armcal_io::artefacts::{read_artefacts, ArtefactsFile};
use armcal_io::machine_toml::read_machine;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The demo's test-log noise.
const ENCODER_ARCSEC: f64 = 1.0;
const PROBING_MM: f64 = 0.002;
/// Simulated logs per figure's spread.
const SEEDS: u64 = 16;
/// Reported u against the observed spread over seeds: within this factor either way (the
/// spread of 16 values is itself uncertain by about 18 %).
const SPREAD_FACTOR: f64 = 1.5;
/// A figure this many times its limit is a gross error the test must FAIL.
const GROSS: f64 = 3.0;
/// The log's repeatability against the noise put in: within this fraction (270 degrees of
/// freedom give about 4 %; the encoders' effect varies with the posture).
const REPEAT_TOL: f64 = 0.15;

/// The demo's limits (examples/demo.sh), mm. P_Form's is 40 um: the noise alone gives the
/// true model 23 +- 3 um, and a limit of 30 um leaves no room for its U of about 8 um (the
/// decision rule's conformance zone is the limit minus U).
fn limits() -> BTreeMap<&'static str, f64> {
    [
        ("p_size_mm", 0.02),
        ("p_form_mm", 0.04),
        ("l_dia_mm", 0.03),
        ("e_uni_mm", 0.05),
        ("spat_max_mm", 0.03),
        ("spat_2sigma_mm", 0.04),
        ("spat_per_coordinate_mm", 0.03),
        ("spat_2sigma_per_coordinate_mm", 0.03),
        ("effective_diameter_mm", 0.02),
        ("volumetric_max_mm", 0.05),
        ("volumetric_2sigma_mm", 0.05),
    ]
    .into_iter()
    .collect()
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn machine(p: &str) -> Machine {
    read_machine(&root().join(p)).expect("shipped machine file")
}

fn artefacts() -> ArtefactsFile {
    read_artefacts(&root().join("examples/artefacts/arm7-nests.toml")).expect("artefacts")
}

const STATED: StatedNoise = StatedNoise {
    probing_mm: PROBING_MM,
    encoder_arcsec: ENCODER_ARCSEC,
};

/// Both suites' rows of the true arm, placed for the nominal machine as the demo does.
fn rows(truth: &Machine, nominal: &Machine, art: &ArtefactsFile, seed: u64) -> Vec<TestRow> {
    let o = TestSimOptions {
        encoder_noise_arcsec: ENCODER_ARCSEC,
        probing_noise_mm: PROBING_MM,
        seed,
    };
    let mut r = Vec::new();
    for s in Suite::ALL {
        let lay = armcal::standards::layout::layout(nominal, &art.artefacts, s).expect("layout");
        r.extend(armcal::standards::simulate::simulate_layout(truth, &lay, &o).expect("sim"));
    }
    r
}

#[test]
fn with_the_true_model_u_is_the_figures_spread_over_seeds_and_the_figures_pass() {
    let truth = machine("examples/truth/arm7-errors.toml");
    let nominal = machine("machines/arm7-2.5m.toml");
    let art = artefacts();
    let lim = limits();
    let mut vals: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut us: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut passes: BTreeMap<&str, usize> = BTreeMap::new();
    for seed in 1..=SEEDS {
        let r = rows(&truth, &nominal, &art, seed);
        let f = evaluate(&truth, &art.artefacts, &r, &TestKind::ALL).expect("figures");
        let u = uncertainties(&f, &art.artefacts, &art.diameter_std_mm, Some(&STATED));
        for (k, v) in f.headline() {
            let uk = u.get(k).expect("every figure has a u").u_mm;
            // the signed figures are decided by their magnitude, and u is that of |figure|
            let signed = matches!(k, "p_size_mm" | "e_uni_mm" | "effective_diameter_mm");
            vals.entry(k)
                .or_default()
                .push(if signed { v.abs() } else { v });
            us.entry(k).or_default().push(uk);
            if decide(v, uk, lim[k]) == Decision::Pass {
                *passes.entry(k).or_default() += 1;
            }
        }
    }
    println!(
        "| figure | mean figure um | sd over {SEEDS} seeds um | mean u um | u / sd | passes |"
    );
    println!("|---|---|---|---|---|---|");
    let mut bad = Vec::new();
    for k in FIGURE_NAMES {
        let v = &vals[k];
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt();
        let u = us[k].iter().sum::<f64>() / n;
        let ratio = u / sd;
        let p = passes.get(k).copied().unwrap_or(0);
        println!(
            "| {k} | {:.2} | {:.2} | {:.2} | {ratio:.2} | {p}/{SEEDS} |",
            m * 1e3,
            sd * 1e3,
            u * 1e3
        );
        if !(1.0 / SPREAD_FACTOR..=SPREAD_FACTOR).contains(&ratio) {
            bad.push(format!("{k}: u/sd = {ratio:.2}"));
        }
        // the true model passes: on every seed but at most one
        if p + 1 < SEEDS as usize {
            bad.push(format!("{k}: passes on {p} of {SEEDS} seeds"));
        }
    }
    assert!(bad.is_empty(), "{bad:?}");
}

#[test]
fn with_the_nominal_model_the_gross_figures_fail() {
    let truth = machine("examples/truth/arm7-errors.toml");
    let nominal = machine("machines/arm7-2.5m.toml");
    let art = artefacts();
    let lim = limits();
    let r = rows(&truth, &nominal, &art, 2);
    let f = evaluate(&nominal, &art.artefacts, &r, &TestKind::ALL).expect("figures");
    let u = uncertainties(&f, &art.artefacts, &art.diameter_std_mm, Some(&STATED));
    let mut gross = 0;
    for (k, v) in f.headline() {
        let uk = u[k].u_mm;
        let d = decide(v, uk, lim[k]);
        println!(
            "{k}: {:+.1} um, U = {:.1} um, limit {:.0} um: {}",
            v * 1e3,
            2.0 * uk * 1e3,
            lim[k] * 1e3,
            d.word()
        );
        if v.abs() > GROSS * lim[k] {
            gross += 1;
            assert_eq!(d, Decision::Fail, "{k} = {v} mm +- {uk} mm");
        }
    }
    // the arm's errors are millimetres: most figures are gross
    assert!(gross >= 8, "{gross} gross figures");
}

/// Each SPAT seating repeated three more times in the same posture (encoder noise only):
/// the log measures the noise, with the true model and with the wrong one alike.
#[test]
fn repeated_seatings_measure_the_noise_without_the_model_error() {
    let truth = machine("examples/truth/arm7-errors.toml");
    let nominal = machine("machines/arm7-2.5m.toml");
    let art = artefacts();
    let o = TestSimOptions::default();
    let base: Vec<TestRow> = simulate_suite(&truth, &art.artefacts, Suite::B89_4_22, &o)
        .expect("sim")
        .into_iter()
        .filter(|r| r.test == TestKind::Spat)
        .collect();
    let mut noise = Noise::new(7, ENCODER_ARCSEC, 0.0);
    let mut rows = Vec::new();
    for r in &base {
        for _ in 0..4 {
            rows.push(TestRow {
                joints_rad: noise.encoders(&r.joints_rad),
                ..r.clone()
            });
        }
    }
    let stated = StatedNoise {
        probing_mm: 0.0,
        encoder_arcsec: ENCODER_ARCSEC,
    };
    let mut sig = Vec::new();
    for m in [&truth, &nominal] {
        let f = evaluate(m, &art.artefacts, &rows, &[TestKind::Spat]).expect("spat");
        let rep = f.noise.repeat.clone().expect("repeats found");
        assert_eq!(rep.seatings, rows.len());
        assert_eq!(rep.dof, 3 * 3 * base.len());
        // what the encoders' noise gives at these postures
        let g = f.noise.encoder_gain_mm2_per_rad2[&TestKind::Spat];
        let want = (ENCODER_ARCSEC / 3600.0).to_radians() * g.sqrt();
        assert!(
            (rep.sigma_mm / want - 1.0).abs() < REPEAT_TOL,
            "{} vs {want}",
            rep.sigma_mm
        );
        let u = uncertainties(&f, &art.artefacts, &[], Some(&stated));
        assert!(u["spat_max_mm"].basis.contains("measured by the log"));
        sig.push(rep.sigma_mm);
    }
    assert!((sig[0] / sig[1] - 1.0).abs() < REPEAT_TOL, "{sig:?}");
}

/// Without repeated seatings and without a stated noise, the arm's noise is not counted, and
/// the basis says so.
#[test]
fn an_unknown_noise_is_said() {
    let truth = machine("examples/truth/arm7-errors.toml");
    let art = artefacts();
    let r = simulate_suite(
        &truth,
        &art.artefacts,
        Suite::B89_4_22,
        &TestSimOptions::default(),
    )
    .expect("sim");
    let f = evaluate(&truth, &art.artefacts, &r, &TestKind::ALL).expect("figures");
    let u = uncertainties(&f, &art.artefacts, &art.diameter_std_mm, None);
    assert!(
        u["spat_max_mm"].basis.contains("NOT counted"),
        "{}",
        u["spat_max_mm"].basis
    );
    assert!(u["spat_max_mm"].u_mm == 0.0);
    // the lengths' calibration is still counted
    assert!(u["volumetric_max_mm"].u_mm > 0.0);
}
