//! What each calibration buys, in the figures the market quotes (issue 9, section 3): virtual
//! arms run the ISO 10360-12 and ASME B89.4.22 tests (virtual logs with noise), and the
//! figures are computed side by side with
//!
//! * the nominal model;
//! * the paper's six angles, found by the exact model method (`armcal::calib::model`) from the
//!   paper's two-point plan measured by a reference instrument in a turned frame (6 axes only:
//!   the paper's procedure and its six perpendicularity errors are defined for the 6-axis
//!   arm, `calib::plan` refuses a 7-axis machine, so the 7-axis column is "n/a"; where the
//!   model method refuses the six as implausible, as on the ROMER with errors in every
//!   parameter, the column says so and shows what the same six angles give when fitted
//!   anyway, by the identification restricted to `dalpha` on the same points);
//! * full identification from nests and calibrated lengths (every parameter);
//! * full identification from 200 reference-instrument points (a tracker in a turned and
//!   shifted frame);
//! * the true model (the noise floor: what the test logs' noise alone gives).
//!
//! Arms: the ROMER (`machines/romer-infinite-2.0.toml`) with an error in every parameter
//! (lengths 0.1 to 0.5 mm, angles 0.01 to 0.1 deg, the pattern of `tests/identify.rs`), the
//! ROMER with the paper's reported errors (`examples/truth/romer-paper-errors.toml`: only the
//! six perpendicularity errors), and the 7-axis arm (`machines/arm7-2.5m.toml`,
//! `examples/truth/arm7-errors.toml`).
//!
//! Asserted: each full identification beats the nominal model on every figure by a factor
//! [`FULL_GAIN`] and by more than [`NOISE_MARGIN`] noise floors, and comes near the floor; the
//! paper's six reach the floor where the errors are only the six angles; forced on an arm with
//! errors in every parameter, they stay [`SIX_SHORTFALL`] times above full identification.
//!
//! `cargo test -p armcal --test standards -- --nocapture` prints one Markdown table per
//! figure.

use armcal::calib::model::estimate_weighted;
use armcal::calib::plan::{plan, PlanOptions};
use armcal::calib::simulate::{simulate as simulate_plan, SimOptions};
use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{
    identify, Artefacts, IdentifyOptions, NoiseModel, ObsKind, Observation, ParamSelection,
};
use armcal::kinematics::{param_value, with_param};
use armcal::machine::{Machine, Pose};
use armcal::standards::simulate::{simulate_suite, TestSimOptions};
use armcal::standards::{evaluate, Figures, Suite};
use armcal_io::artefacts::{read_artefacts, without_positions};
use armcal_io::machine_toml::read_machine;
use std::path::{Path, PathBuf};

/// Noise of the identification data, the paper's measurements and the test logs: encoders,
/// arcsec; probing and instrument, mm.
const ENCODER_ARCSEC: f64 = 1.0;
const PROBING_MM: f64 = 0.002;

/// Full identification must beat the nominal model by this factor on every figure ...
const FULL_GAIN: f64 = 3.0;
/// ... and by more than this many times the noise floor (the true model's figure), so that
/// noise cannot explain the difference.
const NOISE_MARGIN: f64 = 5.0;
/// Full identification must come within this many noise floors (plus [`FLOOR_SLACK_MM`]) of
/// the true model.
const NEAR_FLOOR: f64 = 3.0;
/// The six angles cannot take up errors in lengths and offsets: forced past the model
/// method's refusal, they leave every figure at least this many times the full
/// identification's (or the noise floor's, if larger).
const SIX_SHORTFALL: f64 = 10.0;
/// Absolute slack for "near the floor", mm: the figures' own scatter between models (a few
/// micrometres at these noise levels).
const FLOOR_SLACK_MM: f64 = 0.005;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn machine(p: &str) -> Machine {
    read_machine(&root().join(p)).expect("shipped machine file")
}

/// The same geometry with every joint free over +-180 deg (for the virtual arm's inverse
/// kinematics only: forward kinematics, and so every figure, ignores joint ranges).
fn free(m: &Machine) -> Machine {
    m.modified(|links, _| {
        for l in links.iter_mut() {
            l.min_rad = -std::f64::consts::PI;
            l.max_rad = std::f64::consts::PI;
        }
    })
    .expect("valid")
}

/// An error in every parameter: lengths 0.1 to 0.5 mm, angles 0.01 to 0.1 deg, mixed signs
/// (the pattern of `tests/identify.rs`).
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

struct Case {
    label: &'static str,
    nominal: Machine,
    truth: Machine,
    artefacts: &'static str,
    /// Seeds: identification data, reference points, test logs, the paper's plan.
    seeds: [u64; 4],
    /// The paper's six apply (6 axes).
    six: bool,
    /// Free the virtual arm's joints (the ROMER's assumed ranges block many inverse
    /// kinematics starts; the 7-axis arm keeps its own, as the earlier table had it).
    free_joints: bool,
}

/// The paper's six angles: the model method's correction, or its refusal and what the same
/// six angles give with the plausibility limit lifted.
enum Six {
    Corrected(Machine),
    Refused { why: String, lifted: Machine },
}

/// The models of one case: nominal, the paper's six (None: n/a), full from nests, full from
/// the instrument, truth.
struct Models {
    nominal: Machine,
    six: Option<Six>,
    nests: Machine,
    instrument: Machine,
    truth: Machine,
}

fn models(c: &Case) -> (Models, Artefacts) {
    let art = read_artefacts(&root().join(c.artefacts))
        .expect("artefacts")
        .artefacts;
    let unknown = without_positions(&art);
    let free_truth = if c.free_joints {
        free(&c.truth)
    } else {
        c.truth.clone()
    };
    let data = simulate_artefacts(
        &free_truth,
        &art,
        &ArtefactSimOptions {
            postures: 30,
            encoder_noise_arcsec: ENCODER_ARCSEC,
            probing_noise_mm: PROBING_MM,
            seed: c.seeds[0],
            ..ArtefactSimOptions::default()
        },
    )
    .expect("identification data");
    let noise = NoiseModel {
        instrument_mm: PROBING_MM,
        encoder_arcsec: ENCODER_ARCSEC,
    };
    let opts = IdentifyOptions {
        noise: Some(noise),
        ..IdentifyOptions::all(c.nominal.dof())
    };
    let nests = identify(&c.nominal, &unknown, &data, &opts)
        .expect("identifies from nests")
        .machine;
    let points = simulate_artefacts(
        &free_truth,
        &Artefacts::default(),
        &ArtefactSimOptions {
            postures: 0,
            reference_points: 200,
            instrument_pose: Pose::from_deg([1500.0, -300.0, 200.0], [0.0, 0.0, 30.0]),
            encoder_noise_arcsec: ENCODER_ARCSEC,
            probing_noise_mm: PROBING_MM,
            seed: c.seeds[1],
        },
    )
    .expect("reference points");
    let instrument = identify(&c.nominal, &Artefacts::default(), &points, &opts)
        .expect("identifies from the instrument")
        .machine;
    let six = c.six.then(|| {
        let p = plan(&c.nominal, &PlanOptions::default()).expect("the paper's plan");
        let cal = simulate_plan(
            &p,
            &c.truth,
            &SimOptions {
                encoder_noise_arcsec: ENCODER_ARCSEC,
                instrument_noise_mm: PROBING_MM,
                instrument_pose: Pose::from_deg([1500.0, -300.0, 40.0], [8.0, -12.0, 150.0]),
                seed: c.seeds[3],
            },
        )
        .expect("the paper's measurements");
        let nm = armcal::calib::model::NoiseModel {
            instrument_mm: PROBING_MM,
            encoder_arcsec: ENCODER_ARCSEC,
        };
        match estimate_weighted(&c.nominal, &cal, Some(&nm)) {
            Ok(e) => Six::Corrected(e.corrected),
            Err(e) => {
                // the same six angles from the same points, by the identification (whose
                // plausibility limit is 5 mm RMS, not 1 mm): what the six would buy if the
                // refusal were overridden
                let points: Vec<Observation> = cal
                    .iter()
                    .map(|m| Observation {
                        kind: ObsKind::Point {
                            point_mm: m.point_mm,
                        },
                        joints_rad: m.joints_rad.to_vec(),
                    })
                    .collect();
                let lifted = identify(
                    &c.nominal,
                    &Artefacts::default(),
                    &points,
                    &IdentifyOptions {
                        params: ParamSelection::parse("dalpha", 6).expect("selection"),
                        ..opts.clone()
                    },
                )
                .expect("six angles with the limit lifted")
                .machine;
                Six::Refused {
                    why: e.to_string(),
                    lifted,
                }
            }
        }
    });
    (
        Models {
            nominal: c.nominal.clone(),
            six,
            nests,
            instrument,
            truth: c.truth.clone(),
        },
        art,
    )
}

/// Every figure by name, mm (the vendors' per-axis SPAT figures among them).
fn figures(f: &Figures) -> Vec<(&'static str, f64)> {
    f.headline()
}

fn describe(k: &str) -> &'static str {
    match k {
        "p_size_mm" => "P_Size (ISO 10360-12, signed, worst of 2 positions)",
        "p_form_mm" => "P_Form (ISO 10360-12)",
        "l_dia_mm" => "L_Dia (ISO 10360-12, largest centre distance)",
        "e_uni_mm" => "E_Uni (ISO 10360-12, signed, largest magnitude)",
        "spat_max_mm" => "SPAT radial max deviation (our reading, worst location)",
        "spat_2sigma_mm" => "SPAT radial 2 sigma (our reading, worst location)",
        "spat_per_coordinate_mm" => "SPAT (max - min)/2 per axis (the vendors' reading)",
        "spat_2sigma_per_coordinate_mm" => "SPAT 2 sigma per axis (the vendors' reading)",
        "effective_diameter_mm" => "effective diameter deviation (B89.4.22)",
        "volumetric_max_mm" => "volumetric max |error| (B89.4.22)",
        "volumetric_2sigma_mm" => "volumetric 2 sigma (B89.4.22)",
        _ => "",
    }
}

/// The paper's six column of one row.
enum SixValue {
    NotApplicable,
    Value(f64),
    /// Refused by the model method; the value with the limit lifted.
    Refused(f64),
}

/// One row per (case, figure): nominal, the paper's six, nests, instrument, truth.
type Row = (&'static str, &'static str, f64, SixValue, [f64; 3]);

#[test]
fn what_each_calibration_buys_side_by_side() {
    let romer = machine("machines/romer-infinite-2.0.toml");
    let cases = [
        Case {
            label: "ROMER, errors in every parameter",
            truth: with_errors(&romer),
            nominal: romer.clone(),
            artefacts: "examples/artefacts/romer-nests-truth.toml",
            seeds: [31, 32, 41, 33],
            six: true,
            free_joints: true,
        },
        Case {
            label: "ROMER, the paper's errors",
            truth: machine("examples/truth/romer-paper-errors.toml"),
            nominal: romer.clone(),
            artefacts: "examples/artefacts/romer-nests-truth.toml",
            seeds: [51, 52, 61, 53],
            six: true,
            free_joints: true,
        },
        Case {
            label: "7-axis arm, errors in every parameter",
            nominal: machine("machines/arm7-2.5m.toml"),
            truth: machine("examples/truth/arm7-errors.toml"),
            artefacts: "examples/artefacts/arm7-nests-truth.toml",
            // the seeds of the README's earlier 7-axis table
            seeds: [11, 12, 21, 13],
            six: false,
            free_joints: false,
        },
    ];
    let mut rows: Vec<Row> = Vec::new();
    for c in &cases {
        let (m, art) = models(c);
        if let Some(Six::Refused { why, .. }) = &m.six {
            println!(
                "{}: the model method refused the paper's six ({why}); the table shows the \
                 same six angles fitted with the limit lifted",
                c.label
            );
        }
        let sim = TestSimOptions {
            encoder_noise_arcsec: ENCODER_ARCSEC,
            probing_noise_mm: PROBING_MM,
            seed: c.seeds[2],
        };
        let free_truth = if c.free_joints {
            free(&c.truth)
        } else {
            c.truth.clone()
        };
        for suite in [Suite::Iso10360_12, Suite::B89_4_22] {
            let log = simulate_suite(&free_truth, &art, suite, &sim).expect("test log");
            let fig =
                |mm: &Machine| figures(&evaluate(mm, &art, &log, &suite.tests()).expect("figures"));
            let n = fig(&m.nominal);
            let six = m.six.as_ref().map(|s| match s {
                Six::Corrected(mm) => (false, fig(mm)),
                Six::Refused { lifted, .. } => (true, fig(lifted)),
            });
            let ne = fig(&m.nests);
            let ins = fig(&m.instrument);
            let t = fig(&m.truth);
            for (i, (k, vn)) in n.iter().enumerate() {
                let sv = match &six {
                    None => SixValue::NotApplicable,
                    Some((false, f)) => SixValue::Value(f[i].1),
                    Some((true, f)) => SixValue::Refused(f[i].1),
                };
                rows.push((c.label, k, *vn, sv, [ne[i].1, ins[i].1, t[i].1]));
            }
        }
    }
    println!(
        "\nTest logs with {ENCODER_ARCSEC} arcsec encoder and {PROBING_MM} mm probing noise; \
         identification data and the paper's measurements with the same noise. Figures in mm."
    );
    let mut names: Vec<&str> = Vec::new();
    for r in &rows {
        if !names.contains(&r.1) {
            names.push(r.1);
        }
    }
    for k in &names {
        println!("\n**{}** (`{k}`)\n", describe(k));
        println!(
            "| arm | nominal | paper's six (model method) | full: nests + lengths | full: reference instrument | true model (noise floor) |"
        );
        println!("|---|---:|---:|---:|---:|---:|");
        for r in rows.iter().filter(|r| r.1 == *k) {
            let six = match r.3 {
                SixValue::NotApplicable => "n/a (7 axes)".to_string(),
                SixValue::Value(v) => format!("{v:+.4}"),
                SixValue::Refused(v) => format!("refused ({v:+.4} if forced)"),
            };
            println!(
                "| {} | {:+.4} | {six} | {:+.4} | {:+.4} | {:+.4} |",
                r.0, r.2, r.4[0], r.4[1], r.4[2]
            );
        }
    }
    // the orderings that must hold
    for (label, k, vn, six, [vi, vr, vt]) in &rows {
        let floor = vt.abs();
        for (what, v) in [("nests + lengths", vi), ("reference instrument", vr)] {
            assert!(
                v.abs() * FULL_GAIN < vn.abs() && vn.abs() - v.abs() > NOISE_MARGIN * floor,
                "{label}, {k}: full identification ({what}) {v} does not beat the nominal {vn} \
                 by a margin noise cannot explain (floor {floor})"
            );
            assert!(
                v.abs() <= NEAR_FLOOR * floor + FLOOR_SLACK_MM,
                "{label}, {k}: full identification ({what}) {v} is not near the noise floor \
                 {floor}"
            );
        }
        if let SixValue::Refused(v6) = six {
            let full = vi.abs().max(vr.abs()).max(floor);
            assert!(
                v6.abs() > SIX_SHORTFALL * full,
                "{label}, {k}: the six angles, forced, {v6} come too near full identification \
                 {full}"
            );
        }
        if let (SixValue::Value(v6), true) = (six, label.contains("paper's errors")) {
            // the paper's errors are the six angles: the model method finds them all
            assert!(
                v6.abs() <= NEAR_FLOOR * floor + FLOOR_SLACK_MM,
                "{label}, {k}: the paper's six {v6} should reach the floor {floor}"
            );
        }
    }
}
