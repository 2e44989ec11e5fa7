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

/// No layouts, or lengths in a loop, are refused with words.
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
}
