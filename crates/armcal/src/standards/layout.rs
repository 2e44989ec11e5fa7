//! Where the standards' tests put their artefacts, derived from the arm's size: the one
//! generator of placements that both the virtual arm ([`super::simulate`]) and the operator's
//! procedure (`armcal plan-test`) use, so what is simulated is what the procedure prescribes.
//!
//! `R` is the arm's size (`|(a, b, d)|` of links 2..N plus the probe's length), the shoulder
//! the base origin raised by link 1's `d`, and the volume centre `C` lies `0.55 R` in front of
//! the shoulder (+X of the arm's reference frame). The placements (our choice within the
//! standards' rules; `docs/standards.md` marks them as our reading):
//!
//! * `p_size`: the first sphere at 2 positions (`C + (-0.1, -0.2, 0) R`,
//!   `C + (0.1, 0.25, 0.1) R`), 25 points over the upper hemisphere down to the equator
//!   ([`hemisphere_directions`]: the pole, 4 at 67.5, 8 at 45, 4 at 22.5 and 8 at 0 deg
//!   elevation), a fresh posture per point;
//! * `l_dia`: the first sphere at `C`, 5 articulations of 5 points (the pole and 4 at 30 deg
//!   elevation); an articulation keeps one posture from point to point;
//! * `e_uni`: every length at 7 orientations (X, Y, Z with their middles moved off `C` by
//!   [`E_UNI_OFFSETS`], and the 4 upper body diagonals through `C`), 3 repeats, positions
//!   numbered on over the lengths; a note when the lengths are fewer than 5 or the longest
//!   is under 66 % of the arm's range `2 R`; a nest end one seating, a
//!   sphere end 5 points in one posture;
//! * `spat`: the first nest at near, middle and far reach (`0.3, 0.5, 0.7 R` in front of the
//!   shoulder), 10 postures each;
//! * `effective_diameter`: the first sphere at `C`, the same 25 points, a fresh posture per
//!   point;
//! * `volumetric`: the first length at 20 placements: 4 centres about `C`
//!   (`C + (0, -0.15, 0) R`, `C + (0, 0.15, 0) R`, `C + (-0.1, 0, 0.1) R`,
//!   `C + (0.1, 0, -0.1) R`), 5 orientations each (X, Y, Z and the first two diagonals).
//!
//! A touched sphere's directions are given about the sphere's vertical; the pattern may be
//! turned about the vertical by any angle (the simulator draws that angle at random per
//! contact, the standards do not fix it).

use super::{StandardsError, Suite, TestKind};
use crate::conventions::{deg_to_rad, Real};
use crate::identify::{Artefacts, TargetKind};
use crate::machine::Machine;
use nalgebra::Vector3;

/// The arm's size `R`, mm, and its shoulder point, mm: see the module documentation.
pub fn reach_and_shoulder(m: &Machine) -> (Real, Vector3<Real>) {
    let links = m.links();
    let mut r: Real = links
        .iter()
        .skip(1)
        .map(|l| (l.a_mm * l.a_mm + l.b_mm * l.b_mm + l.d_mm * l.d_mm).sqrt())
        .sum();
    r += Vector3::from(m.probe().tip_mm).norm();
    let d1 = links.first().map_or(0.0, |l| l.d_mm);
    let shoulder = Vector3::from(m.base().translation_mm) + Vector3::new(0.0, 0.0, d1);
    (r, shoulder)
}

/// Fraction of `R` in front of the shoulder where the volume centre `C` lies.
pub const CENTRE_REACH_FRACTION: Real = 0.55;
/// SPAT locations: fractions of `R` in front of the shoulder (near, middle, far).
pub const SPAT_REACH_FRACTIONS: [Real; 3] = [0.3, 0.5, 0.7];
/// SPAT: postures per location.
pub const SPAT_POSTURES: usize = 10;
/// P_Size and effective diameter: points per sphere position.
pub const SPHERE_POINTS: usize = 25;
/// L_Dia: articulations, and points per articulation.
pub const L_DIA_ARTICULATIONS: u32 = 5;
/// E_Uni: repeats of every placement.
pub const E_UNI_REPEATS: u32 = 3;
/// P_Size sphere positions, offsets from `C` in units of `R`.
pub const P_SIZE_OFFSETS: [[Real; 3]; 2] = [[-0.1, -0.2, 0.0], [0.1, 0.25, 0.1]];
/// Volumetric centres, offsets from `C` in units of `R`.
pub const VOLUMETRIC_OFFSETS: [[Real; 3]; 4] = [
    [0.0, -0.15, 0.0],
    [0.0, 0.15, 0.0],
    [-0.1, 0.0, 0.1],
    [0.1, 0.0, -0.1],
];
/// Volumetric: orientations per centre (the first of [`orientations`]).
pub const VOLUMETRIC_ORIENTATIONS: usize = 5;

/// How the probe meets the target at a placement.
#[derive(Debug, Clone, PartialEq)]
pub enum Contact {
    /// Seat the ball in the nest `postures` times, each in a fresh posture.
    Seat {
        /// Seatings.
        postures: usize,
    },
    /// Touch the sphere: one point per direction (unit vectors from the sphere's centre, about
    /// its vertical), the ball centre at `radius_mm` from the centre.
    Touch {
        /// `(calibrated + ball) / 2`, mm.
        radius_mm: Real,
        /// Directions, unit vectors.
        directions: Vec<[Real; 3]>,
        /// Keep one posture from point to point (one articulation); else a fresh posture per
        /// point.
        follow: bool,
    },
}

/// Where a placement sits on a calibrated length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnLength {
    /// Index of the length in [`Artefacts::lengths`].
    pub length: usize,
    /// 0: the first end of `between` (at `middle - L/2 u`), 1: the second (`middle + L/2 u`).
    pub end: usize,
    /// The bar's direction, a unit vector from the first end to the second.
    pub direction: [Real; 3],
    /// The bar's middle, mm.
    pub middle_mm: [Real; 3],
    /// Name of the orientation (`+X`, `+X+Y+Z`, ...).
    pub orientation: &'static str,
}

/// One placement: the rows of one target at one place.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The test (the log's `test`).
    pub test: TestKind,
    /// The log's `position`.
    pub position: u32,
    /// The log's `articulation` (the posture family or the repeat).
    pub articulation: u32,
    /// Index of the target in [`Artefacts::targets`] (the log's `target`).
    pub target: usize,
    /// The nest's or the sphere's centre, mm, in the arm's reference frame.
    pub centre_mm: [Real; 3],
    /// How the probe meets it.
    pub contact: Contact,
    /// For `e_uni` and `volumetric`: the length's end.
    pub on_length: Option<OnLength>,
    /// For `spat`: `near`, `middle` or `far`.
    pub location: Option<&'static str>,
}

impl Placement {
    /// Rows the placement writes.
    pub fn rows(&self) -> usize {
        match &self.contact {
            Contact::Seat { postures } => *postures,
            Contact::Touch { directions, .. } => directions.len(),
        }
    }
}

/// The layout of a suite's tests: the arm's size and every placement in the order the rows
/// are written.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The suite.
    pub suite: Suite,
    /// The arm's size `R`, mm.
    pub reach_mm: Real,
    /// The shoulder, mm.
    pub shoulder_mm: [Real; 3],
    /// The volume centre `C`, mm.
    pub centre_mm: [Real; 3],
    /// The placements.
    pub placements: Vec<Placement>,
    /// What the layout could not do as the standards' analogues ask (too few or too short
    /// lengths for the arm's range), in words; the procedure prints them.
    pub notes: Vec<String>,
}

/// E_Uni: the middle of each of the 7 orientations, offsets from `C` in units of `R`: the
/// axis-parallel ones moved off the centre into the volume, the 4 body diagonals through it
/// (the ISO 10360-2 analogue spreads its 7 positions through the volume) **[reading]**.
pub const E_UNI_OFFSETS: [[Real; 3]; 7] = [
    [0.0, -0.15, -0.1],
    [0.1, 0.0, 0.1],
    [-0.1, 0.15, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
];

/// The ISO 10360-2 analogue asks for 5 calibrated lengths, ...
pub const E_UNI_LENGTHS_WANTED: usize = 5;
/// ... the longest at least this fraction of the measuring range (for an arm: its diameter
/// `2 R`).
pub const E_UNI_LONGEST_FRACTION: Real = 0.66;

/// The rings of [`hemisphere_directions`]: (elevation above the equator, deg; points;
/// azimuth of the first point, deg). 1 + 4 + 8 + 4 + 8 = 25 points, each ring turned by
/// 22.5 deg against the one above it.
pub const HEMISPHERE_RINGS: [(Real, usize, Real); 5] = [
    (90.0, 1, 0.0),
    (67.5, 4, 0.0),
    (45.0, 8, 22.5),
    (22.5, 4, 45.0),
    (0.0, 8, 67.5),
];

/// P_Size / P_Form's (and the effective diameter's) 25 directions over the upper hemisphere
/// down to the equator, as the public descriptions of the sphere tests place them (the
/// ISO 10360-5 pattern: the pole, then rings at 22.5, 45, 67.5 and 90 deg from it,
/// [`HEMISPHERE_RINGS`]); unit vectors about the sphere's vertical.
pub fn hemisphere_directions() -> Vec<[Real; 3]> {
    let mut v = Vec::with_capacity(SPHERE_POINTS);
    for (el_deg, n, az0_deg) in HEMISPHERE_RINGS {
        let e = deg_to_rad(el_deg);
        for k in 0..n {
            let az = deg_to_rad(az0_deg + 360.0 * k as Real / n as Real);
            v.push([e.cos() * az.cos(), e.cos() * az.sin(), e.sin()]);
        }
    }
    v
}

/// L_Dia's (and a sphere end's) 5 directions: the pole and 4 at 30 deg elevation.
pub fn five_directions() -> Vec<[Real; 3]> {
    let e = deg_to_rad(30.0);
    let mut v = vec![[0.0, 0.0, 1.0]];
    for k in 0..4 {
        let az = deg_to_rad(90.0 * k as Real);
        v.push([e.cos() * az.cos(), e.cos() * az.sin(), e.sin()]);
    }
    v
}

/// The 7 orientations of a length: X, Y, Z and the 4 upper body diagonals, with their names.
pub fn orientations() -> Vec<(&'static str, Vector3<Real>)> {
    let s = 1.0 / 3f64.sqrt();
    vec![
        ("+X", Vector3::x()),
        ("+Y", Vector3::y()),
        ("+Z", Vector3::z()),
        ("+X+Y+Z", Vector3::new(s, s, s)),
        ("+X-Y+Z", Vector3::new(s, -s, s)),
        ("-X+Y+Z", Vector3::new(-s, s, s)),
        ("-X-Y+Z", Vector3::new(-s, -s, s)),
    ]
}

/// The placements of `suite`'s tests for an arm of `m`'s size and the artefacts: see the
/// module documentation. Tests whose artefact is missing are left out (an error if none is
/// left).
///
/// # Errors
/// [`StandardsError::InvalidOption`] when the artefacts have none of the spheres, nests or
/// lengths the suite's tests need.
pub fn layout(m: &Machine, artefacts: &Artefacts, suite: Suite) -> Result<Layout, StandardsError> {
    let (r, shoulder) = reach_and_shoulder(m);
    let c = shoulder + Vector3::new(CENTRE_REACH_FRACTION * r, 0.0, 0.0);
    let ball = m.probe().ball_diameter_mm;
    let radius = |t: usize| match artefacts.targets[t].kind {
        TargetKind::Sphere { diameter_mm } => Some(0.5 * (diameter_mm + ball)),
        TargetKind::Nest => None,
    };
    let sphere = (0..artefacts.targets.len()).find_map(|i| radius(i).map(|rho| (i, rho)));
    let nest = artefacts
        .targets
        .iter()
        .position(|t| t.kind == TargetKind::Nest);
    let mut out = Vec::new();
    let mut notes = Vec::new();
    // a length's end: a nest seated once, a sphere touched at 5 points in one posture
    let end_contact = |t: usize| match radius(t) {
        None => Contact::Seat { postures: 1 },
        Some(rho) => Contact::Touch {
            radius_mm: rho,
            directions: five_directions(),
            follow: true,
        },
    };
    #[allow(clippy::too_many_arguments)]
    let length_ends = |out: &mut Vec<Placement>,
                       test: TestKind,
                       pos: u32,
                       rep: u32,
                       l: usize,
                       middle: Vector3<Real>,
                       name: &'static str,
                       u: Vector3<Real>| {
        let len = &artefacts.lengths[l];
        let h = u * (0.5 * len.length_mm);
        for (end, (t, at)) in [(len.between[0], middle - h), (len.between[1], middle + h)]
            .into_iter()
            .enumerate()
        {
            out.push(Placement {
                test,
                position: pos,
                articulation: rep,
                target: t,
                centre_mm: at.into(),
                contact: end_contact(t),
                on_length: Some(OnLength {
                    length: l,
                    end,
                    direction: u.into(),
                    middle_mm: middle.into(),
                    orientation: name,
                }),
                location: None,
            });
        }
    };
    match suite {
        Suite::Iso10360_12 => {
            if let Some((t, rho)) = sphere {
                for (pos, off) in P_SIZE_OFFSETS.iter().enumerate() {
                    out.push(Placement {
                        test: TestKind::PSize,
                        position: pos as u32 + 1,
                        articulation: 1,
                        target: t,
                        centre_mm: (c + Vector3::from(*off) * r).into(),
                        contact: Contact::Touch {
                            radius_mm: rho,
                            directions: hemisphere_directions(),
                            follow: false,
                        },
                        on_length: None,
                        location: None,
                    });
                }
                for art in 1..=L_DIA_ARTICULATIONS {
                    out.push(Placement {
                        test: TestKind::LDia,
                        position: 1,
                        articulation: art,
                        target: t,
                        centre_mm: c.into(),
                        contact: Contact::Touch {
                            radius_mm: rho,
                            directions: five_directions(),
                            follow: true,
                        },
                        on_length: None,
                        location: None,
                    });
                }
            }
            let mut pos = 0;
            for l in 0..artefacts.lengths.len() {
                for ((name, u), off) in orientations().into_iter().zip(E_UNI_OFFSETS) {
                    pos += 1;
                    let middle = c + Vector3::from(off) * r;
                    for rep in 1..=E_UNI_REPEATS {
                        length_ends(&mut out, TestKind::EUni, pos, rep, l, middle, name, u);
                    }
                }
            }
            let n = artefacts.lengths.len();
            if n > 0 && n < E_UNI_LENGTHS_WANTED {
                notes.push(format!(
                    "E_Uni: the artefacts have {n} calibrated length(s); the ISO 10360-2 \
                     analogue measures {E_UNI_LENGTHS_WANTED} lengths spread over the range"
                ));
            }
            let longest = artefacts
                .lengths
                .iter()
                .map(|l| l.length_mm)
                .fold(0.0, Real::max);
            if n > 0 && longest < E_UNI_LONGEST_FRACTION * 2.0 * r {
                notes.push(format!(
                    "E_Uni: the longest calibrated length, {longest} mm, is {:.0} % of the \
                     arm's measuring range 2 R = {:.0} mm; the ISO 10360-2 analogue asks for \
                     at least {:.0} % ({:.0} mm), so the test says little of the arm's far \
                     reach",
                    100.0 * longest / (2.0 * r),
                    2.0 * r,
                    100.0 * E_UNI_LONGEST_FRACTION,
                    E_UNI_LONGEST_FRACTION * 2.0 * r
                ));
            }
        }
        Suite::B89_4_22 => {
            if let Some(t) = nest {
                for (pos, (f, name)) in SPAT_REACH_FRACTIONS
                    .iter()
                    .zip(["near", "middle", "far"])
                    .enumerate()
                {
                    out.push(Placement {
                        test: TestKind::Spat,
                        position: pos as u32 + 1,
                        articulation: 1,
                        target: t,
                        centre_mm: (shoulder + Vector3::new(f * r, 0.0, 0.0)).into(),
                        contact: Contact::Seat {
                            postures: SPAT_POSTURES,
                        },
                        on_length: None,
                        location: Some(name),
                    });
                }
            }
            if let Some((t, rho)) = sphere {
                out.push(Placement {
                    test: TestKind::EffectiveDiameter,
                    position: 1,
                    articulation: 1,
                    target: t,
                    centre_mm: c.into(),
                    contact: Contact::Touch {
                        radius_mm: rho,
                        directions: hemisphere_directions(),
                        follow: false,
                    },
                    on_length: None,
                    location: None,
                });
            }
            if !artefacts.lengths.is_empty() {
                let mut pos = 0;
                for off in VOLUMETRIC_OFFSETS {
                    for (name, u) in orientations().into_iter().take(VOLUMETRIC_ORIENTATIONS) {
                        pos += 1;
                        let middle = c + Vector3::from(off) * r;
                        length_ends(&mut out, TestKind::Volumetric, pos, 1, 0, middle, name, u);
                    }
                }
            }
        }
    }
    if out.is_empty() {
        return Err(StandardsError::InvalidOption(format!(
            "nothing to place for {}: the artefacts have none of the spheres, nests or \
             lengths its tests need",
            suite.code()
        )));
    }
    Ok(Layout {
        suite,
        reach_mm: r,
        shoulder_mm: shoulder.into(),
        centre_mm: c.into(),
        placements: out,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{Length, Target};
    use crate::test_machines::arm7_like;

    fn artefacts() -> Artefacts {
        let nest = |n: &str| Target {
            name: n.into(),
            kind: TargetKind::Nest,
            position_mm: None,
        };
        Artefacts {
            targets: vec![
                nest("a"),
                nest("b"),
                Target {
                    name: "s".into(),
                    kind: TargetKind::Sphere { diameter_mm: 25.0 },
                    position_mm: None,
                },
            ],
            lengths: vec![Length {
                between: [0, 1],
                length_mm: 600.0,
                std_mm: 0.001,
            }],
            instrument_is_base: false,
        }
    }

    /// Closed-form geometry of a unit-vector direction, round-off.
    const UNIT_TOL: Real = 1e-12;

    #[test]
    fn the_layout_is_the_documented_one() {
        let m = arm7_like();
        let a = artefacts();
        let iso = layout(&m, &a, Suite::Iso10360_12).expect("iso");
        let count = |l: &Layout, k: TestKind| -> usize {
            l.placements
                .iter()
                .filter(|p| p.test == k)
                .map(Placement::rows)
                .sum()
        };
        assert_eq!(count(&iso, TestKind::PSize), 2 * 25);
        // P_Size / P_Form and the effective diameter: the pole, then rings at 67.5, 45, 22.5
        // and 0 deg elevation (down to the equator) of 4, 8, 4, 8 points, as
        // docs/standards.md states
        let b89 = layout(&m, &a, Suite::B89_4_22).expect("b89");
        for p in iso
            .placements
            .iter()
            .chain(&b89.placements)
            .filter(|p| matches!(p.test, TestKind::PSize | TestKind::EffectiveDiameter))
        {
            let Contact::Touch {
                directions, follow, ..
            } = &p.contact
            else {
                panic!("a sphere test seats")
            };
            assert!(!follow, "a fresh posture per point");
            let mut by_el: std::collections::BTreeMap<i64, usize> = Default::default();
            for d in directions {
                assert!((Vector3::from(*d).norm() - 1.0).abs() < UNIT_TOL);
                let el = crate::conventions::rad_to_deg(d[2].clamp(-1.0, 1.0).asin());
                *by_el.entry((el * 10.0).round() as i64).or_default() += 1;
            }
            let want: std::collections::BTreeMap<i64, usize> =
                [(0, 8), (225, 4), (450, 8), (675, 4), (900, 1)].into();
            assert_eq!(by_el, want, "{:?}", p.test);
        }
        assert_eq!(count(&iso, TestKind::LDia), 5 * 5);
        // 7 orientations x 3 repeats x 2 seated ends
        assert_eq!(count(&iso, TestKind::EUni), 7 * 3 * 2);
        for p in &iso.placements {
            if let Some(o) = p.on_length {
                let u = Vector3::from(o.direction);
                assert!((u.norm() - 1.0).abs() < UNIT_TOL);
                let half = if o.end == 0 { -300.0 } else { 300.0 };
                let want = Vector3::from(o.middle_mm) + u * half;
                assert!((want - Vector3::from(p.centre_mm)).norm() < 1e-9);
            }
        }
        assert_eq!(count(&b89, TestKind::Spat), 3 * 10);
        assert_eq!(count(&b89, TestKind::EffectiveDiameter), 25);
        assert_eq!(count(&b89, TestKind::Volumetric), 20 * 2);
        let locs: Vec<_> = b89.placements.iter().filter_map(|p| p.location).collect();
        assert_eq!(locs, ["near", "middle", "far"]);
        // no artefact: nothing to place
        let e = layout(&m, &Artefacts::default(), Suite::B89_4_22).unwrap_err();
        assert!(e.to_string().contains("nothing to place"), "{e}");
    }
}
