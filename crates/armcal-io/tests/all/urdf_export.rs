//! `armcal export urdf` (issue 20): a changed machine written back into its URDF. Round trips
//! on the real Panda and Kinova of `shared/realdata/mukca` and on random 6- and 7-joint
//! chains with fixed joints between; the exported text differs from the original only in the
//! rewritten `<origin>` attributes; comments, odd formatting and extra elements are kept;
//! refusals are named and located.

use crate::urdf::{mukca, ref_chain, ref_fk, Rng};
use armcal::conventions::deg_to_rad;
use armcal::kinematics::Chain;
use armcal::machine::{Machine, Pose};
use armcal_io::dh_table::{dh_csv, dh_json};
use armcal_io::urdf::parse_urdf;
use armcal_io::urdf_export::{
    changes_csv, changes_xacro, export_urdf, OriginRole, UrdfExport, UrdfExportError,
};
use armcal_io::Location;
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::Path;

/// The issue's bound on the round trip, mm.
const ROUND_TRIP_MM: f64 = 1e-9;

/// Every parameter changed by about what a calibration finds (lengths up to 1 mm, angles up
/// to 0.5 deg, the probe up to 1 mm).
fn perturb(m: &Machine, seed: u64) -> Machine {
    let mut g = Rng(seed);
    let mut r = |s: f64| (2.0 * g.next() - 1.0) * s;
    let mut shifts = Vec::new();
    for _ in 0..m.dof() {
        shifts.push([
            deg_to_rad(r(0.5)),
            r(1.0),
            r(1.0),
            r(1.0),
            deg_to_rad(r(0.2)),
        ]);
    }
    let tip = [r(1.0), r(1.0), r(1.0)];
    m.modified(|links, probe| {
        for (l, s) in links.iter_mut().zip(&shifts) {
            l.theta_offset_rad += s[0];
            l.d_mm += s[1];
            l.b_mm += s[2];
            l.a_mm += s[3];
            l.dalpha_rad += s[4];
        }
        for (p, t) in probe.tip_mm.iter_mut().zip(tip) {
            *p += t;
        }
    })
    .unwrap()
    .with_name(format!("{} (identified)", m.name()))
}

fn at() -> Location {
    Location::file("identified.toml").at_line(1)
}

/// The worst distance between the machine's FK and `other`'s over 500 random poses, mm.
fn fk_gap(a: &Machine, b: &Machine, seed: u64) -> f64 {
    let (ca, cb) = (Chain::new(a), Chain::new(b));
    let mut g = Rng(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let q = g.pose(a.dof());
        worst = worst.max((Vector3::from(ca.fk(&q)) - Vector3::from(cb.fk(&q))).norm());
    }
    worst
}

/// The worst distance between the machine's FK and the exported text's own URDF product
/// (read straight from the XML by the test's reference, not by armcal's import), mm.
fn urdf_gap(m: &Machine, text: &str, base: &str, tip: &str, seed: u64) -> f64 {
    let chain = ref_chain(text, base, tip);
    let c = Chain::new(m);
    let mut g = Rng(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let q = g.pose(m.dof());
        worst = worst.max((Vector3::from(c.fk(&q)) - ref_fk(&chain, &q)).norm());
    }
    worst
}

/// The exported text with every rewritten origin attribute put back as it was (inserted
/// attributes and elements removed): must be the original, byte for byte.
fn restored(original: &str, exported: &UrdfExport) -> String {
    let odoc = roxmltree::Document::parse(original).unwrap();
    let edoc = roxmltree::Document::parse(&exported.text).unwrap();
    fn joint<'a, 'i>(d: &'a roxmltree::Document<'i>, name: &str) -> roxmltree::Node<'a, 'i> {
        d.descendants()
            .find(|n| n.has_tag_name("joint") && n.attribute("name") == Some(name))
            .unwrap()
    }
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    for c in &exported.changes {
        let find = |d| joint(d, &c.joint);
        let (oj, ej) = (find(&odoc), find(&edoc));
        let oo = oj.children().find(|n| n.has_tag_name("origin"));
        let eo = ej.children().find(|n| n.has_tag_name("origin")).unwrap();
        match oo {
            None => {
                // the inserted element and the indentation after it
                let mut end = eo.range().end;
                if let Some(t) = eo.next_sibling().filter(|t| t.is_text()) {
                    end = t.range().end;
                }
                edits.push((eo.range().start..end, String::new()));
            }
            Some(oo) => {
                for a in ["xyz", "rpy"] {
                    let ea = eo.attribute_node(a);
                    match (oo.attribute(a), ea) {
                        (Some(v), Some(ea)) => edits.push((ea.range_value(), v.to_string())),
                        (None, Some(ea)) => {
                            let r = ea.range();
                            edits.push((r.start - 1..r.end, String::new()));
                        }
                        (_, None) => {}
                    }
                }
            }
        }
    }
    edits.sort_by_key(|e| e.0.start);
    let mut s = exported.text.clone();
    for (r, w) in edits.iter().rev() {
        s.replace_range(r.clone(), w);
    }
    s
}

/// Export `m` into `text`, check the round trip and the text, and return the export.
fn round_trip(name: &str, text: &str, base: &str, tip: &str, m: &Machine) -> UrdfExport {
    let p = Path::new(name);
    let e = export_urdf(p, text, base, tip, m, at()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let back = parse_urdf(p, &e.text, base, tip, m.probe().ball_diameter_mm)
        .unwrap_or_else(|e| panic!("{name}: exported file: {e}"));
    let gap = fk_gap(m, &back.machine, 20);
    let direct = urdf_gap(m, &e.text, base, tip, 21);
    println!(
        "urdf_export {name}: {} origins rewritten; re-imported FK vs identified {gap:.3e} mm, \
         the exported URDF's own product vs identified {direct:.3e} mm (500 poses each)",
        e.changes.len()
    );
    assert!(gap < ROUND_TRIP_MM, "{name}: {gap}");
    assert!(direct < ROUND_TRIP_MM, "{name}: {direct}");
    assert_eq!(
        restored(text, &e),
        text,
        "{name}: more than the origins changed"
    );
    e
}

// ---------------------------------------------------------------- real robots

#[test]
fn panda_round_trip_and_diff() {
    let Some(d) = mukca() else { return };
    let path = d.join("urdf/panda.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let (base, tip) = ("panda_link0", "ball_link");
    let nominal = parse_urdf(&path, &text, base, tip, 0.0).unwrap().machine;
    // the nominal machine gives back the file unchanged
    let same = export_urdf(&path, &text, base, tip, &nominal, at()).unwrap();
    assert!(same.changes.is_empty(), "{:?}", same.changes);
    assert_eq!(same.text, text);
    let m = perturb(&nominal, 7);
    let e = round_trip("panda.urdf", &text, base, tip, &m);
    // the seven joints and the tool (ball_joint's xyz): nothing else
    let names: Vec<&str> = e.changes.iter().map(|c| c.joint.as_str()).collect();
    assert_eq!(
        names,
        [
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7",
            "ball_joint"
        ]
    );
    assert_eq!(e.changes[7].role, OriginRole::Tool);
    assert_eq!(e.changes[7].new_rpy_rad, e.changes[7].old_rpy_rad);
    // line by line: the same number of lines, the differing ones are <origin> lines
    let (a, b): (Vec<&str>, Vec<&str>) = (text.lines().collect(), e.text.lines().collect());
    assert_eq!(a.len(), b.len());
    let differing: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
    assert_eq!(differing.len(), 8);
    for &i in &differing {
        assert!(
            b[i].trim_start().starts_with("<origin"),
            "line {}: {}",
            i + 1,
            b[i]
        );
    }
    // the change table and the xacro form
    let csv = String::from_utf8(changes_csv(&e.changes)).unwrap();
    assert_eq!(csv.lines().count(), 9);
    assert!(csv.starts_with("joint,line,role,old_x_m,old_y_m,old_z_m,old_roll_rad"));
    let x = changes_xacro(&e.changes);
    assert_eq!(x.matches("<origin xyz=").count(), 8);
}

#[test]
fn kinova_round_trip() {
    let Some(d) = mukca() else { return };
    let path = d.join("urdf/gen3lite.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let (base, tip) = ("kinova_base_link", "ball_link");
    let nominal = parse_urdf(&path, &text, base, tip, 0.0).unwrap().machine;
    for seed in [1, 2, 3] {
        let m = perturb(&nominal, seed);
        let e = round_trip("gen3lite.urdf", &text, base, tip, &m);
        assert!(e.changes.iter().any(|c| c.role == OriginRole::Tool));
    }
}

// ---------------------------------------------------------------- random chains

/// A random URDF chain of `n` moving joints, with 0 to 2 fixed joints before each and 1 or 2
/// after the last (the tool); some origins left out, some without `rpy`, comments and extra
/// elements between.
fn random_urdf(g: &mut Rng, n: usize) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<!-- a random chain -->\n<robot name=\"r\">\n  <link name=\"l0\"/>\n");
    let mut link = 0;
    let mut joint = |s: &mut String, g: &mut Rng, moving: bool| {
        let mut r = |x: f64| (2.0 * g.next() - 1.0) * x;
        let parent = link;
        link += 1;
        let kind = if moving {
            if r(1.0) > 0.0 {
                "revolute"
            } else {
                "continuous"
            }
        } else {
            "fixed"
        };
        let _ = writeln!(
            s,
            "  <link name=\"l{link}\"><inertial><mass value=\"1\"/></inertial></link>"
        );
        let _ = writeln!(s, "  <joint name=\"j{link}\" type=\"{kind}\">");
        let style = r(1.0);
        if style > -0.6 {
            let xyz = format!("{} {} {}", r(0.3), r(0.3), r(0.3));
            if style > 0.0 {
                let _ = writeln!(
                    s,
                    "    <origin xyz=\"{xyz}\" rpy=\"{} {} {}\"/>",
                    r(3.1),
                    r(1.5),
                    r(3.1)
                );
            } else {
                let _ = writeln!(s, "    <origin xyz='{xyz}' />");
            }
        }
        let _ = writeln!(
            s,
            "    <parent link=\"l{parent}\"/>\n    <child link=\"l{link}\"/>"
        );
        if moving {
            let _ = writeln!(s, "    <axis xyz=\"{} {} {}\"/>", r(1.0), r(1.0), r(1.0));
            let _ = writeln!(
                s,
                "    <limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/>"
            );
        }
        s.push_str("  </joint>\n  <!-- next -->\n");
    };
    for _ in 0..n {
        let fixed = (g.next() * 3.0).floor() as usize;
        for _ in 0..fixed {
            joint(&mut s, g, false);
        }
        joint(&mut s, g, true);
    }
    let tool = 1 + (g.next() * 2.0).floor() as usize;
    for _ in 0..tool {
        joint(&mut s, g, false);
    }
    let _ = writeln!(
        s,
        "  <gazebo reference=\"l1\"><material>Gazebo/Grey</material></gazebo>\n</robot>"
    );
    let _ = writeln!(s, "<!-- tip is l{link} -->");
    s
}

#[test]
fn random_chains_with_fixed_joints_between() {
    let mut g = Rng(2020);
    let mut worst_inserted = 0;
    for trial in 0..40 {
        let n = 6 + trial % 2;
        let text = random_urdf(&mut g, n);
        let tip = text
            .rsplit("tip is ")
            .next()
            .and_then(|t| t.split_whitespace().next())
            .unwrap()
            .to_string();
        let p = Path::new("random.urdf");
        let nominal = parse_urdf(p, &text, "l0", &tip, 0.0).unwrap().machine;
        let same = export_urdf(p, &text, "l0", &tip, &nominal, at()).unwrap();
        assert_eq!(
            same.text, text,
            "trial {trial}: the nominal machine changed the file"
        );
        let m = perturb(&nominal, 100 + trial as u64);
        let e = round_trip(&format!("random-{trial}.urdf"), &text, "l0", &tip, &m);
        // every moving joint and the tool changed, nothing else
        let links = e
            .changes
            .iter()
            .filter(|c| matches!(c.role, OriginRole::Link(_)))
            .count();
        assert_eq!(links, n);
        assert_eq!(e.changes.len(), n + 1);
        worst_inserted = worst_inserted.max(e.text.len() - text.len());
    }
    assert!(worst_inserted > 0);
}

// ---------------------------------------------------------------- formatting kept

const ODD: &str = r#"<?xml version='1.0' encoding='utf-8'?>
<!-- odd formatting: single quotes, tabs, attributes over lines, no origins -->
<robot name='odd'   xmlns:xacro="http://www.ros.org/wiki/xacro">
	<link name="base"/>
	<joint name="j1" type="revolute"><parent link="base"/><child link="a1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
	<link name="a1"><visual><geometry><mesh filename="package://x/a1.dae"/></geometry></visual></link>
	<joint
	    type="revolute"
	    name="j2">
		<origin
		   rpy = '1.5707963267948966 0 0'/>
		<parent link="a1"/>
		<child link="a2"/>
		<axis xyz="0 0 1"/>
		<limit lower="-3" upper="3"/>
		<dynamics damping="0.1"/>
	</joint>
	<link name="a2"/>
	<joint name="j3" type="revolute">
		<origin xyz="0 0 0.3" rpy="-1.5707963267948966 0 0"/>   <!-- elbow -->
		<parent link="a2"/><child link="a3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/>
	</joint>
	<link name="a3"/>
	<joint name="j4" type="revolute">
		<origin xyz="0 0 0.25" rpy="1.5707963267948966 0 0"/>
		<parent link="a3"/><child link="a4"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/>
	</joint>
	<link name="a4"/>
	<joint name="j5" type="revolute">
		<origin xyz="0 0.1 0" rpy="-1.5707963267948966 0 0"/>
		<parent link="a4"/><child link="a5"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/>
	</joint>
	<link name="a5"/>
	<joint name="j6" type="revolute">
		<origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
		<parent link="a5"/><child link="a6"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/>
	</joint>
	<link name="a6"/>
	<joint name="tool" type="fixed"><parent link="a6"/><child link="tip"/></joint>
	<link name="tip"/>
	<transmission name="t1"><type>transmission_interface/SimpleTransmission</type><joint name="j1"><hardwareInterface>x</hardwareInterface></joint></transmission>
	<gazebo reference="a1"><selfCollide>true</selfCollide></gazebo>
</robot>
<!-- trailing comment -->
"#;

#[test]
fn comments_odd_formatting_and_extra_elements_are_kept() {
    let p = Path::new("odd.urdf");
    let nominal = parse_urdf(p, ODD, "base", "tip", 0.0).unwrap().machine;
    let m = perturb(&nominal, 3);
    let e = round_trip("odd.urdf", ODD, "base", "tip", &m);
    // j1 got an <origin> element before its first child, j2 an xyz attribute, the tool
    // (no origin) an element
    assert!(e
        .text
        .contains("<joint name=\"j1\" type=\"revolute\"><origin rpy=\""));
    assert!(e.text.contains("\t\t<origin xyz=\"") && e.text.contains("\n\t\t   rpy = '"));
    assert!(e
        .text
        .contains("<joint name=\"tool\" type=\"fixed\"><origin xyz=\""));
    for kept in [
        "<!-- odd formatting: single quotes, tabs, attributes over lines, no origins -->",
        "<!-- elbow -->",
        "<!-- trailing comment -->",
        "<dynamics damping=\"0.1\"/>",
        "<transmission name=\"t1\">",
        "<gazebo reference=\"a1\"><selfCollide>true</selfCollide></gazebo>",
        "<mesh filename=\"package://x/a1.dae\"/>",
        "rpy = '",
    ] {
        assert!(e.text.contains(kept), "lost: {kept}");
    }
}

// ---------------------------------------------------------------- refusals

fn refusal(r: Result<UrdfExport, UrdfExportError>) -> (String, Location) {
    match r {
        Ok(_) => panic!("not refused"),
        Err(UrdfExportError::Format(f)) => {
            let loc = f.location().cloned().unwrap_or_default();
            (f.to_string(), loc)
        }
        Err(other) => panic!("not a bad-input error: {other}"),
    }
}

#[test]
fn a_machine_of_another_chain_is_refused_with_its_place() {
    let p = Path::new("odd.urdf");
    let nominal = parse_urdf(p, ODD, "base", "tip", 0.0).unwrap().machine;
    // another name
    let other = nominal.with_name("romer");
    let (msg, loc) = refusal(export_urdf(p, ODD, "base", "tip", &other, at()));
    assert!(msg.contains("identified.toml, line 1"), "{msg}");
    assert!(msg.contains("the machine is named `romer`"), "{msg}");
    assert!(msg.contains("`odd: base -> tip`"), "{msg}");
    assert_eq!(loc.line, Some(1));
    // another joint count: a 7-axis machine for this 6-joint chain
    let seven = armcal_io::machine_toml::read_machine(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../machines/arm7-2.5m.toml"),
    )
    .unwrap()
    .with_name("odd: base -> tip");
    let (msg, _) = refusal(export_urdf(p, ODD, "base", "tip", &seven, at()));
    assert!(msg.contains("has 7 joints"), "{msg}");
    assert!(msg.contains("with 6 joints (`j1`, `j2`"), "{msg}");
    // another chain of the same file: the name says it
    let (msg, _) = refusal(export_urdf(p, ODD, "a1", "tip", &nominal, at()));
    assert!(
        msg.contains("has 6 joints") || msg.contains("moving joint"),
        "{msg}"
    );
}

#[test]
fn a_base_change_goes_to_the_mount_or_is_refused_at_the_root() {
    let p = Path::new("odd.urdf");
    let nominal = parse_urdf(p, ODD, "base", "tip", 0.0).unwrap().machine;
    let mut b = *nominal.base();
    b.translation_mm[0] += 0.5;
    b.rotation_rad[2] += 0.001;
    let moved = perturb(&nominal, 4).with_base(b).unwrap();
    let (msg, loc) = refusal(export_urdf(p, ODD, "base", "tip", &moved, at()));
    assert!(msg.contains("odd.urdf, line 4, column 2"), "{msg}");
    assert!(msg.contains("is this file's root"), "{msg}");
    assert!(msg.contains("world-to-base"), "{msg}");
    assert_eq!(loc.line, Some(4));
    // the same arm under a mount: the change goes into the mount joint
    let mounted = ODD.replace(
        "\t<link name=\"base\"/>",
        "\t<link name=\"world\"/>\n\t<joint name=\"mount\" type=\"fixed\"><origin xyz=\"1 2 0\" rpy=\"0 0 0.5\"/><parent link=\"world\"/><child link=\"base\"/></joint>\n\t<link name=\"base\"/>",
    );
    let e = export_urdf(p, &mounted, "base", "tip", &moved, at()).unwrap();
    assert_eq!(e.changes[0].role, OriginRole::Mount);
    assert_eq!(e.changes[0].joint, "mount");
    // from the base link: the machine with its nominal base; from the world: the machine
    // placed by the (new) mount
    let nominal_base = moved.with_base(*nominal.base()).unwrap();
    let gap = urdf_gap(&nominal_base, &e.text, "base", "tip", 5);
    assert!(gap < ROUND_TRIP_MM, "{gap}");
    let world = parse_urdf(p, &mounted, "world", "tip", 0.0)
        .unwrap()
        .machine;
    let old_mount_then_moved = {
        // world <- base: the old mount; then the identified base pose
        let w = world.base().isometry() * nominal.base().isometry().inverse();
        let b2 = w * moved.base().isometry();
        let r = b2.rotation.to_rotation_matrix();
        moved
            .with_base(Pose::from_matrix(r.matrix(), &b2.translation.vector))
            .unwrap()
    };
    let gap = urdf_gap(&old_mount_then_moved, &e.text, "world", "tip", 6);
    assert!(gap < 1e-8, "{gap}");
}

#[test]
fn a_probe_point_without_a_tool_joint_is_refused() {
    // the tip link is the child of the last moving joint
    let text = ODD.replace(
        "<joint name=\"tool\" type=\"fixed\"><parent link=\"a6\"/><child link=\"tip\"/></joint>",
        "",
    );
    let p = Path::new("notool.urdf");
    let nominal = parse_urdf(p, &text, "base", "a6", 0.0).unwrap().machine;
    let m = perturb(&nominal, 8);
    let (msg, loc) = refusal(export_urdf(p, &text, "base", "a6", &m, at()));
    assert!(
        msg.contains("is the child of the moving joint `j6`"),
        "{msg}"
    );
    assert!(loc.line.is_some());
    // without a probe change it is fine
    let no_tip = m
        .modified(|links, probe| {
            probe.tip_mm = [0.0; 3];
            let last = links.len() - 1;
            (links[last].a_mm, links[last].b_mm, links[last].d_mm) = (0.0, 0.0, 0.0);
        })
        .unwrap();
    assert!(export_urdf(p, &text, "base", "a6", &no_tip, at()).is_ok());
}

#[test]
fn dh_table_has_units_in_its_columns() {
    let p = Path::new("odd.urdf");
    let m = parse_urdf(p, ODD, "base", "tip", 0.0).unwrap().machine;
    let csv = String::from_utf8(dh_csv(&m)).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("link,theta_offset_deg,d_mm,b_mm,a_mm,alpha_deg,dalpha_deg,alpha_total_deg,min_deg,max_deg")
    );
    assert_eq!(lines.count(), 6);
    let j: serde_json::Value = serde_json::from_str(&dh_json(&m)).unwrap();
    assert_eq!(j["links"].as_array().map(|a| a.len()), Some(6));
    assert_eq!(j["links"][2]["d_mm"].as_f64(), Some(m.links()[2].d_mm));
    assert!(j["probe"]["tip_mm"].is_array() && j["base"]["rotation_deg"].is_array());
}
