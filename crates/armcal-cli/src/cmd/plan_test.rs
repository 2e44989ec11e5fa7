//! `armcal plan-test`: the ISO 10360-12 / ASME B89.4.22 tests as an operator's procedure
//! (Markdown), from the same placements `armcal simulate-test` simulates
//! (`armcal::standards::layout`), and the nominal machine's postures that reach every point
//! (CSV in the test log's columns).

use super::{name, shown};
use crate::args::PlanTestArgs;
use crate::term::Term;
use armcal::conventions::{rad_to_deg, Real};
use armcal::identify::{Artefacts, TargetKind};
use armcal::kinematics::Chain;
use armcal::standards::layout::{layout, Contact, Layout, Placement, CENTRE_REACH_FRACTION};
use armcal::standards::simulate::{procedure_postures, END_STOP_CLEARANCE_DEG};
use armcal::standards::{Suite, TestKind, TestRow};
use armcal_io::artefacts::read_artefacts;
use armcal_io::machine_toml::read_machine;
use armcal_io::output::{ensure_finite, Outputs};
use armcal_io::test_log::test_log_to_csv;
use std::fmt::Write as _;

/// `(x, y, z)` to 0.1 mm, without a `-0.0`.
fn v3(p: [Real; 3]) -> String {
    let c = |v: Real| if v.abs() < 0.05 { 0.0 } else { v };
    format!("({:.1}, {:.1}, {:.1})", c(p[0]), c(p[1]), c(p[2]))
}

/// Azimuth (from +X towards +Y) and elevation (above the XY plane) of a direction, deg.
fn az_el_deg(u: [Real; 3]) -> (Real, Real) {
    let az = rad_to_deg(u[1].atan2(u[0]));
    let el = rad_to_deg(u[2].atan2(u[0].hypot(u[1])));
    (if az.abs() < 5e-10 { 0.0 } else { az }, el)
}

fn joints_deg(q: &[Real]) -> String {
    let v: Vec<String> = q.iter().map(|a| format!("{:.1}", rad_to_deg(*a))).collect();
    v.join(", ")
}

fn title(k: TestKind) -> &'static str {
    match k {
        TestKind::PSize => "P_Size.Sph.1x25 / P_Form.Sph.1x25::Tact.AArm",
        TestKind::LDia => "L_Dia.5x5:Art:Tact.AArm",
        TestKind::EUni => "E_Uni:Tact.AArm",
        TestKind::Spat => "single-point articulation test (SPAT)",
        TestKind::EffectiveDiameter => "effective diameter",
        TestKind::Volumetric => "volumetric performance (ball bar)",
    }
}

fn posture_rule(p: &Placement) -> &'static str {
    match (&p.contact, p.test) {
        (Contact::Seat { .. }, TestKind::Spat) => {
            "a fresh posture for every seating: sweep the elbow and the wrist through their \
             range between seatings (elbow up and down, wrist turned), the ball kept in the nest"
        }
        (Contact::Seat { .. }, _) => "one seating, any comfortable posture",
        (Contact::Touch { follow: true, .. }, TestKind::LDia) => {
            "one articulation: keep this posture family (elbow and wrist as in the first \
             point) for all its points; take a clearly different family for each articulation"
        }
        (Contact::Touch { follow: true, .. }, _) => "keep one posture for all the points",
        (Contact::Touch { follow: false, .. }, _) => {
            "a fresh posture for every point (move the elbow and wrist between points)"
        }
    }
}

fn target_line(a: &Artefacts, t: usize) -> String {
    match a.targets.get(t) {
        Some(tg) => match tg.kind {
            TargetKind::Sphere { diameter_mm } => {
                format!(
                    "sphere `{}` (calibrated diameter {diameter_mm} mm)",
                    name(&tg.name)
                )
            }
            TargetKind::Nest => format!("nest `{}`", name(&tg.name)),
        },
        None => format!("target #{t}"),
    }
}

fn target_name(a: &Artefacts, t: usize) -> String {
    a.targets
        .get(t)
        .map_or_else(|| format!("#{t}"), |tg| name(&tg.name))
}

/// The procedure as Markdown; `rows` are [`procedure_postures`]' (one per point, the
/// layout's order); `base_z_mm` the height of the base's mounting face in the arm's frame.
#[allow(clippy::too_many_arguments)]
pub fn procedure(
    machine_name: &str,
    [machine_file, artefacts_file]: [&str; 2],
    a: &Artefacts,
    lay: &Layout,
    rows: &[TestRow],
    chain: &Chain,
    dof: usize,
    base_z_mm: Real,
) -> String {
    let mut out = String::new();
    let std_name = match lay.suite {
        Suite::Iso10360_12 => "ISO 10360-12",
        Suite::B89_4_22 => "ASME B89.4.22",
    };
    let total: usize = lay.placements.iter().map(Placement::rows).sum();
    let _ = writeln!(
        out,
        "# {std_name} test procedure for `{}`\n\n\
         Written by `armcal plan-test {}` from the machine {machine_file} and the artefacts \
         {artefacts_file}.\n",
        name(machine_name),
        lay.suite.code()
    );
    let _ = writeln!(
        out,
        "## Conventions\n\n\
         * Positions are probe-ball centres and artefact centres in mm, in the arm's \
           reference frame (the machine file's base frame: Z along joint 1, X forward).\n\
         * A bar's orientation is the direction from its first end to its second, as azimuth \
           (deg, from +X towards +Y about Z) and elevation (deg above the XY plane).\n\
         * Postures are encoder readings in degrees (theta1..theta{dof}) that reach the point \
           on the nominal machine (inverse kinematics); any posture that puts the ball there \
           in the same manner will do.\n\
         * The placements are derived from the arm's size (`armcal::standards::layout`): \
           R = {:.1} mm, shoulder {} mm, volume centre C = shoulder + {CENTRE_REACH_FRACTION} R \
           along +X = {} mm. Positions in the artefacts file are not used. \
           `armcal simulate-test {} --machine <this machine> ...` simulates exactly these \
           placements.\n\
         * A touched sphere's points are listed for one turn of the pattern about the \
           sphere's vertical axis; any turn will do (the simulator turns it at random).\n",
        lay.reach_mm,
        v3(lay.shoulder_mm),
        v3(lay.centre_mm),
        lay.suite.code()
    );
    // the lowest and the farthest placement: how to mount the arm
    let lowest = lay
        .placements
        .iter()
        .map(|p| p.centre_mm[2])
        .fold(Real::INFINITY, Real::min);
    let farthest = lay
        .placements
        .iter()
        .map(|p| {
            (0..3)
                .map(|k| (p.centre_mm[k] - lay.shoulder_mm[k]).powi(2))
                .sum::<Real>()
                .sqrt()
        })
        .fold(0.0, Real::max);
    let mounting = if lowest < base_z_mm {
        format!(
            ": {:.0} mm below the base's mounting face, so mount the arm on a stand or a \
             raised plate at least that high above the surface the artefacts stand on (plus \
             the height of the artefacts' own stands), or at a table's edge with the \
             artefacts below it",
            base_z_mm - lowest
        )
    } else {
        ", above the base's mounting face: the arm may stand on the same table".to_string()
    };
    let _ = writeln!(
        out,
        "## Before you start\n\n\
         1. **Warm-up.** Switch the arm on and leave it powered, in the room where it will \
            be tested, for the time its maker states (at least 30 minutes), the artefacts \
            beside it; record the temperature of the room and of the artefacts at the start \
            and at the end.\n\
         2. **Mounting check.** Mount the arm's base on a rigid stand or plate, bolted or \
            clamped as its maker prescribes; push on the base while the probe rests in a \
            nest: the reading must not move. The lowest placement is at Z = {lowest:.0} mm \
            in the arm's frame{mounting}.\n\
         3. **Probe qualification.** Fit the probe the machine file describes and qualify it \
            with the maker's procedure (on the test sphere or a cone); record the ball's \
            diameter it reports.\n\
         4. **Reach and stops.** Every placement lies within {:.2} R ({farthest:.0} mm) of \
            the shoulder, inside the arm's reach; every posture listed keeps each joint at \
            least {END_STOP_CLEARANCE_DEG} deg from its end stops (an arm at a hard stop \
            loses a degree of freedom and measures badly): choose your own postures the \
            same way.\n",
        farthest / lay.reach_mm
    );
    if !lay.notes.is_empty() {
        let _ = writeln!(out, "## Notes on this layout\n");
        for n in &lay.notes {
            let _ = writeln!(out, "* {n}");
        }
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "## The log\n\n\
         Record one CSV row per point, {total} rows in all, with the columns\n\n\
         ```\ntest,position,articulation,target,{}\n```\n\n\
         with the values each step's *Record* line gives, then run \
         `armcal test {} --machine M.toml --log log.csv --artefacts A.toml`.\n",
        armcal_io::poses::angle_columns(dof).join(","),
        lay.suite.code()
    );
    let mut step = 0;
    let mut item = 0;
    let mut row = 0;
    let mut last: Option<(TestKind, u32, u32)> = None;
    for p in &lay.placements {
        let n = p.rows();
        let these = rows.get(row..row + n).unwrap_or(&[]);
        row += n;
        let key = (p.test, p.position, p.articulation);
        // the two ends of one length measurement are one step
        let same_step = p.on_length.is_some_and(|o| o.end == 1) && last == Some(key);
        last = Some(key);
        if !same_step {
            step += 1;
            item = 0;
            let what = match (p.test, p.location, p.on_length) {
                (TestKind::Spat, Some(loc), _) => {
                    let d_mm = (0..3)
                        .map(|k| (p.centre_mm[k] - lay.shoulder_mm[k]).powi(2))
                        .sum::<Real>()
                        .sqrt();
                    format!(
                        "location {} ({loc} reach, {:.2} R = {d_mm:.1} mm in front of the \
                         shoulder)",
                        p.position,
                        d_mm / lay.reach_mm
                    )
                }
                (TestKind::LDia, ..) => {
                    format!("position {}, articulation {}", p.position, p.articulation)
                }
                (_, _, Some(o)) => {
                    let l = &a.lengths[o.length];
                    let (az, el) = az_el_deg(o.direction);
                    format!(
                        "position {}, repeat {}: length `{}`-`{}` ({} mm) along {} \
                         (azimuth {az:.1} deg, elevation {el:.1} deg), middle at {} mm",
                        p.position,
                        p.articulation,
                        target_name(a, l.between[0]),
                        target_name(a, l.between[1]),
                        l.length_mm,
                        o.orientation,
                        v3(o.middle_mm)
                    )
                }
                _ => format!("position {}", p.position),
            };
            let _ = writeln!(out, "## Step {step}. {}: {what}\n", title(p.test));
        }
        let end = p
            .on_length
            .map(|o| format!(" (end {} of the bar)", o.end + 1))
            .unwrap_or_default();
        item += 3;
        let _ = writeln!(
            out,
            "{}. Place {}{end} with its centre at {} mm.",
            item - 2,
            target_line(a, p.target),
            v3(p.centre_mm)
        );
        match &p.contact {
            Contact::Seat { postures } => {
                let _ = writeln!(
                    out,
                    "{}. Seat the probe ball in it {postures} time(s); posture: {}.",
                    item - 1,
                    posture_rule(p)
                );
            }
            Contact::Touch {
                radius_mm,
                directions,
                ..
            } => {
                let _ = writeln!(
                    out,
                    "{}. Probe {} points, one along each direction below (the ball centre \
                     {radius_mm:.4} mm from the sphere's centre); posture: {}.",
                    item - 1,
                    directions.len(),
                    posture_rule(p)
                );
            }
        }
        let _ = writeln!(
            out,
            "{item}. Record {n} row(s): `test={}, position={}, articulation={}, target={}`.\n",
            p.test.code(),
            p.position,
            p.articulation,
            target_name(a, p.target)
        );
        let _ = writeln!(
            out,
            "| point | azimuth_deg | elevation_deg | ball centre (mm) | posture (deg) |\n\
             |---:|---:|---:|---|---|"
        );
        for (i, r) in these.iter().enumerate() {
            let (az, el) = match &p.contact {
                Contact::Touch { directions, .. } => {
                    directions.get(i).map_or(("-".into(), "-".into()), |u| {
                        let (az, el) = az_el_deg(*u);
                        (format!("{az:.1}"), format!("{el:.1}"))
                    })
                }
                Contact::Seat { .. } => ("-".into(), "-".into()),
            };
            let _ = writeln!(
                out,
                "| {} | {az} | {el} | {} | {} |",
                i + 1,
                v3(chain.fk(&r.joints_rad)),
                joints_deg(&r.joints_rad)
            );
        }
        out.push('\n');
    }
    out
}

pub fn run(a: PlanTestArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--artefacts", &a.artefacts);
    let text_slot = outs.output("--output", &a.output)?;
    let poses_slot = outs.optional("--poses", a.poses.as_deref())?;
    let m = read_machine(&a.machine)?;
    let art = read_artefacts(&a.artefacts)?;
    let suite = a.suite.suite();
    let ctx = || {
        format!(
            "cannot plan the {} tests for `{}` with {}",
            suite.code(),
            name(m.name()),
            shown(&a.artefacts)
        )
    };
    let lay =
        layout(&m, &art.artefacts, suite).map_err(|e| anyhow::Error::new(e).context(ctx()))?;
    let rows =
        procedure_postures(&m, &lay, a.seed).map_err(|e| anyhow::Error::new(e).context(ctx()))?;
    ensure_finite(
        &a.output,
        "a planned joint angle",
        rows.iter().flat_map(|r| r.joints_rad.iter().copied()),
    )?;
    let chain = Chain::new(&m);
    let text = procedure(
        m.name(),
        [&shown(&a.machine), &shown(&a.artefacts)],
        &art.artefacts,
        &lay,
        &rows,
        &chain,
        m.dof(),
        m.base().translation_mm[2],
    );
    outs.set(text_slot, text.into_bytes());
    if let (Some(p), Some(slot)) = (&a.poses, poses_slot) {
        let comment = format!(
            "armcal plan-test {}: the nominal machine `{}`'s postures reaching every point of \
             the procedure (noise-free; seed {})",
            suite.code(),
            name(m.name()),
            a.seed
        );
        outs.set(slot, test_log_to_csv(p, &rows, &art.artefacts, &comment)?);
    }
    outs.commit()?;
    let counts: Vec<String> = suite
        .tests()
        .iter()
        .filter_map(|k| {
            let n = rows.iter().filter(|r| r.test == *k).count();
            (n > 0).then(|| format!("{n} {}", k.code()))
        })
        .collect();
    t.line(format!(
        "armcal plan-test {}: {} placements, {} points ({}) -> {}",
        suite.code(),
        lay.placements.len(),
        rows.len(),
        counts.join(", "),
        shown(&a.output)
    ));
    if let Some(p) = &a.poses {
        t.line(format!("postures -> {}", shown(p)));
    }
    Ok(())
}
