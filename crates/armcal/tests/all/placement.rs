//! Where to put the artefacts (issue 22): `propose_placement` on the virtual ROMER and the
//! 7-axis arm with the shipped artefacts without positions. The proposal's targets are in
//! reach (a design finds most of its candidate postures there), every calibrated length
//! keeps its two targets that length apart, and the chosen layout's predicted figure is the
//! lowest of those scored. A bar with one end given is placed from that end.
//!
//! Figures: `cargo test -p armcal --test all placement -- --nocapture`.

use armcal::identify::design::{design, DesignOptions, Stop, Task};
use armcal::identify::placement::{propose_placement, PlacementOptions, Proposal};
use armcal::identify::Artefacts;
use armcal::machine::Machine;
use armcal_io::artefacts::{read_artefacts, without_positions};
use armcal_io::machine_toml::read_machine;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn machine(file: &str) -> Machine {
    read_machine(&root().join(file)).expect("shipped machine file")
}

fn artefacts(file: &str) -> Artefacts {
    read_artefacts(&root().join(file))
        .expect("shipped artefacts")
        .artefacts
}

/// A calibrated length's two targets are placed along a unit direction times the length:
/// the distance is off by round-off of a few ulps of 1e3 mm (1e-13 mm); 1e-6 mm is the
/// brief's bound and far below anything a bar's certificate states.
const LENGTH_TOL_MM: f64 = 1e-6;

/// Candidates per target of the scoring design in the tests (the command's default is 300).
const SCORE_POOL: usize = 200;

/// Postures of the scoring design.
const SCORE_POSTURES: usize = 30;

fn options(task: Task, layouts: usize) -> PlacementOptions {
    PlacementOptions {
        layouts,
        design: DesignOptions {
            stop: Stop::Postures(SCORE_POSTURES),
            task,
            pool_per_target: SCORE_POOL,
            seed: 1,
            ..DesignOptions::default()
        },
    }
}

fn check_lengths(p: &Proposal) {
    for l in &p.artefacts.lengths {
        let a = Vector3::from(p.artefacts.targets[l.between[0]].position_mm.unwrap());
        let b = Vector3::from(p.artefacts.targets[l.between[1]].position_mm.unwrap());
        let off = ((a - b).norm() - l.length_mm).abs();
        assert!(off <= LENGTH_TOL_MM, "{} mm off", off);
    }
}

#[test]
fn the_proposal_is_in_reach_keeps_the_lengths_and_is_the_best_scored() {
    for (name, m, a, truth) in [
        (
            "ROMER",
            "machines/romer-infinite-2.0.toml",
            "examples/artefacts/romer-nests.toml",
            "examples/artefacts/romer-nests-truth.toml",
        ),
        (
            "7-axis",
            "machines/arm7-2.5m.toml",
            "examples/artefacts/arm7-nests.toml",
            "examples/artefacts/arm7-nests-truth.toml",
        ),
    ] {
        let m = machine(m);
        let a = artefacts(a);
        assert!(a.targets.iter().all(|t| t.position_mm.is_none()));
        let opts = options(Task::Point, 6);
        let p = propose_placement(&m, &a, &opts).expect("a proposal");
        for l in &p.layouts {
            println!(
                "{name}: {:<30} {:>12} drawn in {}x {}",
                l.name,
                l.figure_mm.map_or("-".into(), |f| format!("{f:.4e} mm")),
                l.drawn_in,
                l.refused.as_deref().unwrap_or("")
            );
        }
        // the hand-made placement of the shipped simulation file, scored the same way
        let hand = design(&m, &artefacts(truth), &[], &opts.design).expect("design");
        println!(
            "{name}: chosen `{}`; the shipped placement {:.4e} mm",
            p.layouts[p.chosen].name,
            hand.curve_mm.last().unwrap()
        );
        for w in &p.why {
            println!("  {w}");
        }
        let scored: Vec<f64> = p.layouts.iter().filter_map(|l| l.figure_mm).collect();
        assert!(scored.len() >= 2, "{name}: fewer than two layouts scored");
        let best = p.layouts[p.chosen].figure_mm.expect("the chosen is scored");
        for f in &scored {
            assert!(best <= *f, "{name}: chosen {best} above {f}");
        }
        assert_eq!(p.artefacts, p.layouts[p.chosen].artefacts);
        assert_eq!(p.artefacts.targets.len(), a.targets.len());
        assert_eq!(p.artefacts.lengths, a.lengths);
        check_lengths(&p);
        for l in p.layouts.iter().filter(|l| l.figure_mm.is_some()) {
            check_lengths(&Proposal {
                artefacts: l.artefacts.clone(),
                ..p.clone()
            });
        }
        // in reach: a design at the proposal finds most of the candidates it asks for (the
        // design itself refuses below 5 %), and its figure is the score's
        let d = design(&m, &p.artefacts, &[], &opts.design).expect("design at the proposal");
        for (t, n) in d.pool_sizes.iter().enumerate() {
            assert!(
                *n * 2 >= SCORE_POOL,
                "{name}: `{}` found {n} of {SCORE_POOL}",
                p.artefacts.targets[t].name
            );
        }
        assert_eq!(d.curve_mm.last().copied(), Some(best));
        let sh = Vector3::from(p.shoulder_mm);
        for t in &p.artefacts.targets {
            let r = (Vector3::from(t.position_mm.unwrap()) - sh).norm();
            assert!(
                r < p.reach_mm,
                "{name}: `{}` {r} mm from the shoulder",
                t.name
            );
        }
        assert!(p.why.iter().any(|w| w.contains("best of")), "{:?}", p.why);
        assert!(
            p.why
                .iter()
                .any(|w| w.contains("600 mm between `hole_0` and `hole_1`")),
            "{:?}",
            p.why
        );
    }
}

/// A bar with one end's position given: the given end stays, the other is placed the
/// length from it; the targets not on the bar are placed too.
#[test]
fn a_bar_with_one_end_given_is_placed_from_it() {
    let m = machine("machines/romer-infinite-2.0.toml");
    let truth = artefacts("examples/artefacts/romer-nests-truth.toml");
    let mut a = without_positions(&truth);
    a.targets[0].position_mm = truth.targets[0].position_mm;
    let p = propose_placement(&m, &a, &options(Task::Length { length_mm: 500.0 }, 3))
        .expect("a proposal");
    assert_eq!(
        p.artefacts.targets[0].position_mm,
        truth.targets[0].position_mm
    );
    assert!(p.artefacts.targets.iter().all(|t| t.position_mm.is_some()));
    check_lengths(&p);
}

/// No layouts, lengths in a loop, a bar longer than the arm spans, and a chain of lengths
/// with some of its targets given are refused with words.
#[test]
fn bad_placement_requests_are_refused() {
    let m = machine("machines/romer-infinite-2.0.toml");
    let a = artefacts("examples/artefacts/romer-nests.toml");
    let e = propose_placement(&m, &a, &options(Task::Point, 0)).unwrap_err();
    assert!(e.to_string().contains("layouts"), "{e}");
    let mut looped = a.clone();
    let mut l = looped.lengths[0];
    l.between = [1, 2];
    looped.lengths.push(l);
    l.between = [2, 0];
    looped.lengths.push(l);
    let e = propose_placement(&m, &looped, &options(Task::Point, 1)).unwrap_err();
    assert!(e.to_string().contains("loop"), "{e}");
    // a bar longer than the arm can span
    let mut long = a.clone();
    long.lengths[0].length_mm = 5_000.0;
    let e = propose_placement(&m, &long, &options(Task::Point, 1)).unwrap_err();
    assert!(e.to_string().contains("longer than 1.5 times"), "{e}");
    // two ends of a chain given, a third target on it not: the directions cannot be chosen
    let truth = artefacts("examples/artefacts/romer-nests-truth.toml");
    let mut chain = without_positions(&truth);
    let mut l = chain.lengths[0];
    l.between = [1, 4];
    chain.lengths.push(l);
    chain.targets[0].position_mm = truth.targets[0].position_mm;
    chain.targets[1].position_mm = truth.targets[1].position_mm;
    let e = propose_placement(&m, &chain, &options(Task::Point, 1)).unwrap_err();
    assert!(e.to_string().contains("some positions given"), "{e}");
}

/// The placement's prediction against identifications, on both arms: for the chosen
/// layout, for `compact` (all artefacts together) and for the shipped simulation file's
/// hand-made placement, 30 postures designed for a 500 mm length (300
/// candidates per target), data simulated at them on a truth with an error in every
/// parameter (5 um probing, 2 arcsec encoders: the design's noise) over 40 seeds,
/// identified with that noise stated (centres unknown), and the observed RMS error of a
/// 500 mm length over 200 held-out working-volume pairs. The prediction holds at both
/// placements (observed over predicted within [0.8, 1.25], the bound of the design's own
/// test; measured 0.89 to 1.06: at 30 postures a few parameters are still seen mostly
/// through the prior, whose tolerance is wider than the truth's errors, so the observed
/// may fall below the predicted); the chosen placement measures clearly better than the
/// compact one (by 27 to 28 %, as predicted), and no worse than the hand-made one beyond
/// [`SHIPPED_TOL`] (measured: 27 % better on the ROMER, 2 % worse on the 7-axis arm).
/// The chosen placement's observed length error over the shipped placement's, at most: the
/// hand-made placements of the shipped files were chosen with care, and 40 seeds cannot
/// tell apart figures within about 10 % (observed over predicted ranges 0.89 to 1.06 over
/// the placements here, so a predicted lead smaller than that may not show).
const SHIPPED_TOL: f64 = 1.1;

#[test]
fn the_chosen_placement_measures_better_than_compact_and_shipped() {
    for (name, m, a, shipped) in [
        (
            "ROMER",
            "machines/romer-infinite-2.0.toml",
            "examples/artefacts/romer-nests.toml",
            "examples/artefacts/romer-nests-truth.toml",
        ),
        (
            "7-axis",
            "machines/arm7-2.5m.toml",
            "examples/artefacts/arm7-nests.toml",
            "examples/artefacts/arm7-nests-truth.toml",
        ),
    ] {
        measured_at_placements(name, m, a, shipped);
    }
}

fn measured_at_placements(name: &str, m: &str, a: &str, shipped: &str) {
    use armcal::identify::simulate::{simulate_at_postures, ArtefactSimOptions};
    use armcal::identify::{identify, IdentifyOptions, NoiseModel, PriorOptions};
    use armcal::kinematics::Chain;
    const SEEDS: u64 = 40;
    const POSTURES: usize = 30;
    let m = machine(m);
    let a = artefacts(a);
    let shipped = artefacts(shipped);
    let truth = super::design::with_errors(&m);
    let task = Task::Length { length_mm: 500.0 };
    let mut opts = options(task, 5);
    opts.design.stop = Stop::Postures(POSTURES);
    opts.design.pool_per_target = 300;
    let p = propose_placement(&m, &a, &opts).expect("a proposal");
    let compact = p
        .layouts
        .iter()
        .find(|l| l.name == "compact")
        .expect("the compact layout");
    assert_ne!(p.layouts[p.chosen].name, "compact");
    let id_opts = IdentifyOptions {
        noise: Some(NoiseModel {
            instrument_mm: 0.005,
            encoder_arcsec: 2.0,
        }),
        prior: PriorOptions {
            estimate_scale: false,
            ..PriorOptions::default()
        },
        ..IdentifyOptions::all(m.dof())
    };
    // held-out pairs: random postures clear of the stops, the second 500 mm away
    let tc = Chain::new(&truth);
    let pairs = super::design::held_out_pairs(&m, &truth, 200, 500.0, 99);
    let mut observed = Vec::new();
    for (what, placed) in [
        (p.layouts[p.chosen].name.as_str(), &p.artefacts),
        ("compact", &compact.artefacts),
        ("shipped", &shipped),
    ] {
        let d = design(&m, placed, &[], &opts.design).expect("design");
        let predicted = d.curve_mm[POSTURES];
        let id_art = without_positions(placed);
        let mut ss = 0.0;
        let mut count = 0usize;
        for seed in 0..SEEDS {
            let sim_opts = ArtefactSimOptions {
                encoder_noise_arcsec: 2.0,
                probing_noise_mm: 0.005,
                seed: 2000 + seed,
                ..ArtefactSimOptions::default()
            };
            let data = simulate_at_postures(&truth, placed, &d.postures, &sim_opts).expect("sim");
            let r = identify(&m, &id_art, &data, &id_opts).expect("identify");
            let ic = Chain::new(&r.machine);
            for (qa, qb) in &pairs {
                let li = (Vector3::from(ic.fk(qa)) - Vector3::from(ic.fk(qb))).norm();
                let lt = (Vector3::from(tc.fk(qa)) - Vector3::from(tc.fk(qb))).norm();
                ss += (li - lt).powi(2);
                count += 1;
            }
        }
        let obs = (ss / count as f64).sqrt();
        let ratio = obs / predicted;
        println!(
            "{name} {what}: 500 mm length after {POSTURES} designed postures, predicted \
             {predicted:.4e} mm, observed {obs:.4e} mm over {SEEDS} seeds: ratio {ratio:.3}"
        );
        assert!((0.8..=1.25).contains(&ratio), "{name} {what}: {ratio}");
        observed.push(obs);
    }
    assert!(observed[0] < observed[1], "{name}: {observed:?}");
    assert!(
        observed[0] <= SHIPPED_TOL * observed[2],
        "{name}: {observed:?}"
    );
}
