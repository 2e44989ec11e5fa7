//! A calibrated machine written back into the URDF it was imported from: the original text
//! with only the `<origin>` attributes of the chain's joints rewritten.
//!
//! The new transforms are [`armcal::kinematics::urdf_export::calibrated_chain`]'s: each URDF
//! link frame keeps its place relative to the machine's frame, the joint axes and the joint
//! angles stay the URDF's, and a zero-offset change is a rotation about the joint axis at the
//! end of the joint's origin. What is written where:
//!
//! * **Moving joints** (revolute, continuous) of the path: their own `<origin>`. Fixed joints
//!   between two moving joints, or between the base link and the first one, keep theirs (the
//!   moving joint's origin absorbs the change: `origin' = (fixed ones)^-1 T'_j`).
//! * **The tool**: the probe point is the tip link's origin, so only the `xyz` of the last
//!   fixed joint (the one whose child is the tip link) changes; its `rpy` and the other fixed
//!   joints after the last moving joint are kept (the machine gives a point, no tool
//!   orientation). A tip link that is the child of the last moving joint cannot carry a
//!   changed point: refused.
//! * **The base pose** (frame 1 in the base link's frame): a change goes into the joint whose
//!   child is the base link (the robot's mount, `origin' = origin D`); when the base link is
//!   the file's root there is no such joint and the change is refused, naming the
//!   world-to-base mount as its place. The forward kinematics from the base link then equal the
//!   machine's with the nominal base pose, and from the mount's parent the machine's placed by
//!   the mount.
//!
//! An attribute is rewritten only when its transform changed by more than
//! [`KEEP_MM`] / [`KEEP_ROT`] (round-off of the recomputation is 1e-13 mm and 1e-15): an
//! unchanged joint keeps its text exactly. Everything else (other elements, comments,
//! whitespace, quotes, attribute order) is the original byte for byte: the edits are the
//! attribute values' byte spans of roxmltree, an attribute missing from an `<origin>` is
//! inserted after the tag's name, an `<origin>` missing from a joint before the joint's first
//! child element, with that element's indentation. Numbers are written in full precision:
//! `xyz` in metres by moving the decimal point of the shortest text of the millimetre value
//! (what the import reads back exactly), `rpy` in radians in shortest round-trip form.
//!
//! The exported text is read back before it is returned and its forward kinematics compared
//! with the machine's at random poses ([`SELF_CHECK_MM`]).

use crate::error::{echo, FormatError, Location};
use crate::machine_toml::parse_machine;
use crate::table::CsvOut;
use crate::urdf::{child, joint_origin, parse_document, read_chain, PathJointKind, Src};
use armcal::conventions::{rad_to_deg, Real};
use armcal::kinematics::urdf_chain::{chain_geometry, AxisJoint};
use armcal::kinematics::urdf_export::{calibrated_chain, rpy_of, ExportError};
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use nalgebra::{IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Vector3};
use roxmltree::Node;
use std::fmt::Write as _;
use std::path::Path;
use thiserror::Error;

/// A translation that changed by less than this (mm) is kept as written: each kept value is
/// off by at most this, so 7 joints and the tool stay far inside the 1e-9 mm of the export.
pub const KEEP_MM: Real = 2e-11;
/// A rotation that changed by less than this (Frobenius norm of the matrix difference, about
/// the angle in rad) is kept as written: 2e-14 rad at 1.5 m is 3e-11 mm.
pub const KEEP_ROT: Real = 2e-14;
/// A base pose change below this (mm, and rad) is no change: the machine file's degree text
/// gives the base angles back to the last bit, 1e-16 rad.
pub const BASE_TOLERANCE: Real = 1e-10;
/// The exported file's forward kinematics must equal the machine's to this (mm) at every
/// checked pose, else the export fails (a computation error, exit 1).
pub const SELF_CHECK_MM: Real = 1e-9;

/// Why a machine cannot be written back into a URDF.
#[derive(Debug, Error)]
pub enum UrdfExportError {
    /// Bad input: a file, or a machine that does not belong to the chain (exit 2).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// The computation failed (exit 1).
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The exported file does not reproduce the machine (exit 1; a bug).
    #[error("the exported URDF's forward kinematics differ from the machine's by {worst_mm:e} mm (more than {SELF_CHECK_MM:e} mm): not written (internal error)")]
    SelfCheck {
        /// The worst difference, mm.
        worst_mm: Real,
    },
}

/// What an origin belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OriginRole {
    /// A moving joint: machine link k (1-based).
    Link(usize),
    /// The fixed joint that carries the tool (its child is the tip link).
    Tool,
    /// The joint whose child is the base link: the robot's mount.
    Mount,
}

/// One joint origin the export rewrote.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginChange {
    /// The joint's name.
    pub joint: String,
    /// Its line in the original file.
    pub line: usize,
    /// Its role.
    pub role: OriginRole,
    /// `xyz` as in the original file (m; `0 0 0` if absent).
    pub old_xyz_m: String,
    /// `rpy` as in the original file (rad; `0 0 0` if absent).
    pub old_rpy_rad: String,
    /// `xyz` as in the exported file (m).
    pub new_xyz_m: String,
    /// `rpy` as in the exported file (rad).
    pub new_rpy_rad: String,
    /// The translation's change, mm.
    pub moved_mm: Real,
    /// The rotation's change, deg.
    pub turned_deg: Real,
}

/// The exported file and what changed.
#[derive(Debug, Clone)]
pub struct UrdfExport {
    /// The exported URDF text.
    pub text: String,
    /// The rewritten origins, base to tip (the mount first).
    pub changes: Vec<OriginChange>,
    /// The `<robot name>`.
    pub robot_name: String,
    /// The worst difference between the exported file's FK and the machine's over the
    /// checked poses, mm.
    pub check_mm: Real,
    /// The number of poses checked.
    pub check_poses: usize,
}

/// The machine name `armcal import urdf` gives the chain.
pub fn import_name(robot_name: &str, base: &str, tip: &str) -> String {
    if robot_name.is_empty() {
        format!("{base} -> {tip}")
    } else {
        format!("{robot_name}: {base} -> {tip}")
    }
}

/// Whether a machine name is the import's, or the import's with a suffix in parentheses
/// (what `identify` and `calibrate` append).
fn name_matches(machine: &str, imported: &str) -> bool {
    machine == imported
        || machine
            .strip_prefix(imported)
            .is_some_and(|rest| rest.starts_with(" (") && rest.ends_with(')'))
}

/// A millimetre value as metres, by moving the decimal point of its shortest text: the import
/// (`metres_to_mm`) reads it back as exactly the same double.
pub fn mm_to_metres_text(v_mm: Real) -> String {
    let v_mm = if v_mm.abs() < 1e-12 { 0.0 } else { v_mm };
    if v_mm == 0.0 {
        return "0".into();
    }
    // d.ddddde<exp>
    let e = format!("{:e}", v_mm.abs());
    let (mant, exp) = e.split_once('e').unwrap_or((&e, "0"));
    let exp: i32 = exp.parse().unwrap_or(0) - 3;
    let digits: String = mant.chars().filter(|c| c.is_ascii_digit()).collect();
    let n = digits.len() as i32;
    // value = 0.digits x 10^(exp + 1)
    let point = exp + 1;
    let body = if point <= 0 {
        format!("0.{}{}", "0".repeat((-point) as usize), digits)
    } else if point >= n {
        format!("{}{}", digits, "0".repeat((point - n) as usize))
    } else {
        format!(
            "{}.{}",
            &digits[..point as usize],
            &digits[point as usize..]
        )
    };
    if v_mm < 0.0 {
        format!("-{body}")
    } else {
        body
    }
}

/// An angle in radians for a file: shortest round-trip text, round-off zeros as `0`.
fn rad_text(v: Real) -> String {
    if v.abs() < 1e-15 {
        "0".into()
    } else {
        format!("{v}")
    }
}

fn xyz_text(t_mm: &Vector3<Real>) -> String {
    t_mm.iter()
        .map(|v| mm_to_metres_text(*v))
        .collect::<Vec<_>>()
        .join(" ")
}

fn rpy_text(r: &Matrix3<Real>) -> String {
    rpy_of(r).map(rad_text).join(" ")
}

/// One edit of the text: replace `start..end` by `with`.
struct Edit {
    start: usize,
    end: usize,
    with: String,
}

fn iso(r: Matrix3<Real>, t: Vector3<Real>) -> IsometryMatrix3<Real> {
    IsometryMatrix3::from_parts(Translation3::from(t), Rotation3::from_matrix_unchecked(r))
}

/// The rotation's change in degrees (the angle of `a^T b`).
fn angle_deg(a: &Matrix3<Real>, b: &Matrix3<Real>) -> Real {
    let d = a.transpose() * b;
    let c = ((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    rad_to_deg(c.acos())
}

/// Plan the edits that give joint `node` the origin `new` (old: `old`), writing only what
/// changed; `None` if nothing did.
fn origin_edits(
    text: &str,
    node: Node<'_, '_>,
    old: &IsometryMatrix3<Real>,
    new: &IsometryMatrix3<Real>,
    edits: &mut Vec<Edit>,
) -> Option<(String, String, String, String)> {
    let moved = (new.translation.vector - old.translation.vector).norm() > KEEP_MM;
    let turned = (new.rotation.matrix() - old.rotation.matrix()).norm() > KEEP_ROT;
    if !moved && !turned {
        return None;
    }
    let o = child(node, "origin");
    let old_attr = |a: &str| {
        o.and_then(|o| o.attribute(a))
            .map(|s| s.to_string())
            .unwrap_or_else(|| "0 0 0".into())
    };
    let (old_xyz, old_rpy) = (old_attr("xyz"), old_attr("rpy"));
    let new_xyz = if moved {
        xyz_text(&new.translation.vector)
    } else {
        old_xyz.clone()
    };
    let new_rpy = if turned {
        rpy_text(new.rotation.matrix())
    } else {
        old_rpy.clone()
    };
    let mut wanted: Vec<(&str, &str)> = Vec::new();
    if moved {
        wanted.push(("xyz", &new_xyz));
    }
    if turned {
        wanted.push(("rpy", &new_rpy));
    }
    match o {
        Some(o) => {
            // after `<origin` (or a prefixed name)
            let start = o.range().start;
            let name_end = text[start + 1..]
                .find(|c: char| c.is_whitespace() || c == '/' || c == '>')
                .map(|i| start + 1 + i)
                .unwrap_or(start + 1);
            for (a, v) in wanted {
                match o.attribute_node(a) {
                    Some(at) => {
                        let r = at.range_value();
                        edits.push(Edit {
                            start: r.start,
                            end: r.end,
                            with: v.to_string(),
                        });
                    }
                    None => edits.push(Edit {
                        start: name_end,
                        end: name_end,
                        with: format!(" {a}=\"{v}\""),
                    }),
                }
            }
        }
        None => {
            let attrs: String = wanted
                .iter()
                .map(|(a, v)| format!(" {a}=\"{v}\""))
                .collect();
            let el = format!("<origin{attrs}/>");
            // before the first child element, with its indentation
            let first = node.children().find(|c| c.is_element());
            match first {
                Some(c) => {
                    let at = c.range().start;
                    let indent = c
                        .prev_sibling()
                        .filter(|p| p.is_text())
                        .and_then(|p| p.text())
                        .filter(|t| t.trim().is_empty())
                        .unwrap_or("");
                    edits.push(Edit {
                        start: at,
                        end: at,
                        with: format!("{el}{indent}"),
                    });
                }
                None => {
                    // <joint .../> has no children: URDF requires parent and child, the
                    // import refused this already
                    let end = node.range().end;
                    edits.push(Edit {
                        start: end,
                        end,
                        with: el,
                    });
                }
            }
        }
    }
    Some((old_xyz, old_rpy, new_xyz, new_rpy))
}

/// A small deterministic generator for the self-check's poses (xorshift64*), in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> Real {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as Real / (1u64 << 53) as Real
    }
}

/// The chain's own product `T_1 Rot(a_1, q_1) ... T_N Rot(a_N, q_N) t` (mm).
pub fn chain_fk(joints: &[AxisJoint], tip_mm: &Vector3<Real>, q_rad: &[Real]) -> Vector3<Real> {
    let mut t = IsometryMatrix3::identity();
    for (j, q) in joints.iter().zip(q_rad) {
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(j.axis), *q);
        t = t * j.origin * iso(*r.matrix(), Vector3::zeros());
    }
    (t * Point3::from(*tip_mm)).coords
}

/// Write `machine` (from `machine_at`, for messages: its file and the line of its `name`)
/// back into the URDF text `text` of `urdf_path`, chain `base` -> `tip`; see the module
/// documentation.
pub fn export_urdf(
    urdf_path: &Path,
    text: &str,
    base: &str,
    tip: &str,
    machine: &Machine,
    machine_at: Location,
) -> Result<UrdfExport, UrdfExportError> {
    let doc = parse_document(urdf_path, text)?;
    let src = Src::new(urdf_path, &doc);
    let chain = read_chain(&src, base, tip)?;
    let imported = import_name(&chain.robot_name, base, tip);
    let moving: Vec<&str> = chain
        .path_joints
        .iter()
        .filter(|j| j.link.is_some())
        .map(|j| j.name.as_str())
        .collect();
    let not_this = format!(
        "not imported from this chain: `armcal import urdf {} --base {base} --tip {tip}` gives \
         the machine `{}` with {} joints ({})",
        crate::error::escape_path(urdf_path),
        imported,
        moving.len(),
        moving
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if machine.dof() != moving.len() {
        return Err(FormatError::invalid(
            machine_at,
            format!(
                "the machine `{}` has {} joints: {not_this}",
                echo(machine.name()),
                machine.dof()
            ),
        )
        .into());
    }
    if !name_matches(machine.name(), &imported) {
        return Err(FormatError::invalid(
            machine_at,
            format!(
                "the machine is named `{}`: {not_this}",
                echo(machine.name())
            ),
        )
        .into());
    }
    let cal = calibrated_chain(&chain.axis_joints, &chain.tip_mm, machine)?;

    let mut edits: Vec<Edit> = Vec::new();
    let mut changes: Vec<OriginChange> = Vec::new();
    let mut record = |node: Node<'_, '_>,
                      role: OriginRole,
                      old: &IsometryMatrix3<Real>,
                      new: &IsometryMatrix3<Real>,
                      edits: &mut Vec<Edit>| {
        if let Some((old_xyz, old_rpy, new_xyz, new_rpy)) =
            origin_edits(text, node, old, new, edits)
        {
            changes.push(OriginChange {
                joint: node.attribute("name").unwrap_or("").to_string(),
                line: src.line(node),
                role,
                old_xyz_m: old_xyz,
                old_rpy_rad: old_rpy,
                new_xyz_m: new_xyz,
                new_rpy_rad: new_rpy,
                moved_mm: (new.translation.vector - old.translation.vector).norm(),
                turned_deg: angle_deg(old.rotation.matrix(), new.rotation.matrix()),
            });
        }
    };

    // the base pose's change: into the mount, or refused
    let d = cal.base_change;
    let base_moved = d.translation.vector.norm() > BASE_TOLERANCE
        || (d.rotation.matrix() - Matrix3::identity()).norm() > BASE_TOLERANCE;
    if base_moved {
        let by = format!(
            "the machine's base pose differs from the URDF's by {:.6} mm and {:.6} deg",
            d.translation.vector.norm(),
            angle_deg(&Matrix3::identity(), d.rotation.matrix())
        );
        match chain.mount {
            None => {
                let link = doc
                    .root_element()
                    .children()
                    .find(|n| {
                        n.is_element()
                            && n.tag_name().name() == "link"
                            && n.attribute("name") == Some(base)
                    })
                    .unwrap_or_else(|| doc.root_element());
                return Err(FormatError::invalid(
                    src.at(link.range().start),
                    format!(
                        "{by}, and the base link `{base}` is this file's root: no joint of it \
                         places the robot, so the change cannot be written here. It is the \
                         robot's mount: put it into the world-to-base joint of the cell's \
                         description (e.g. the xacro's `<joint name=\"world_joint\" \
                         type=\"fixed\">` with `<parent link=\"world\"/>` and `<child \
                         link=\"{base}\"/>`), or identify with the base pose held"
                    ),
                )
                .into());
            }
            Some(mount) => {
                let name = mount.attribute("name").unwrap_or("");
                let old = joint_origin(&src, mount, name)?;
                let new = old * d;
                record(mount, OriginRole::Mount, &old, &new, &mut edits);
            }
        }
    }

    // the path's joints
    let mut pre = IsometryMatrix3::identity();
    let mut after_last: Vec<usize> = Vec::new();
    for (i, pj) in chain.path_joints.iter().enumerate() {
        let old = chain.origins[i];
        match pj.link {
            Some(k) => {
                let new = pre.inverse() * cal.origins[k - 1];
                record(
                    chain.elements[i],
                    OriginRole::Link(k),
                    &old,
                    &new,
                    &mut edits,
                );
                pre = IsometryMatrix3::identity();
                after_last.clear();
            }
            None => {
                debug_assert_eq!(pj.kind, PathJointKind::Fixed);
                pre *= old;
                after_last.push(i);
            }
        }
    }
    // the tool: the last fixed joint's xyz
    match after_last.split_last() {
        Some((&last, before)) => {
            let mut f = IsometryMatrix3::identity();
            for &i in before {
                f *= chain.origins[i];
            }
            let old = chain.origins[last];
            let t = (f.inverse() * Point3::from(cal.tip_mm)).coords;
            let new = iso(*old.rotation.matrix(), t);
            record(
                chain.elements[last],
                OriginRole::Tool,
                &old,
                &new,
                &mut edits,
            );
        }
        None => {
            if cal.tip_mm.norm() > KEEP_MM {
                let (i, _) = chain
                    .path_joints
                    .iter()
                    .enumerate()
                    .next_back()
                    .unwrap_or((0, &chain.path_joints[0]));
                return Err(FormatError::invalid(
                    src.at(chain.elements[i].range().start),
                    format!(
                        "the tip link `{tip}` is the child of the moving joint `{}`: the \
                         machine's probe point is {:.6} mm from its origin and no fixed joint \
                         carries it; add a fixed joint to a tool link and export to that",
                        chain.path_joints[i].name,
                        cal.tip_mm.norm()
                    ),
                )
                .into());
            }
        }
    }

    // apply back to front (edits never overlap: distinct attributes and elements)
    edits.sort_by_key(|e| (e.start, e.end));
    let mut out = text.to_string();
    for e in edits.iter().rev() {
        out.replace_range(e.start..e.end, &e.with);
    }

    // read back and compare
    let doc2 = parse_document(urdf_path, &out)?;
    let src2 = Src::new(urdf_path, &doc2);
    let back = read_chain(&src2, base, tip)?;
    // the forward kinematics from the base link: the machine with the nominal base pose
    let nominal_base = chain_geometry(&chain.axis_joints, &chain.tip_mm)
        .map_err(ExportError::from)?
        .base;
    let reference = machine
        .with_base(nominal_base)
        .unwrap_or_else(|_| machine.clone());
    let fk = Chain::new(&reference);
    let mut rng = Rng(0x5eed_0020);
    let check_poses = 200;
    let mut worst_mm: Real = 0.0;
    for _ in 0..check_poses {
        let q: Vec<Real> = (0..machine.dof())
            .map(|_| (rng.next() * 2.0 - 1.0) * std::f64::consts::PI)
            .collect();
        let a = Vector3::from(fk.fk(&q));
        let b = chain_fk(&back.axis_joints, &back.tip_mm, &q);
        let d = (a - b).norm();
        // f64::max would pass over a NaN
        worst_mm = if d.is_finite() {
            worst_mm.max(d)
        } else {
            Real::INFINITY
        };
    }
    if worst_mm.is_nan() || worst_mm > SELF_CHECK_MM {
        return Err(UrdfExportError::SelfCheck { worst_mm });
    }
    Ok(UrdfExport {
        text: out,
        changes,
        robot_name: chain.robot_name.clone(),
        check_mm: worst_mm,
        check_poses,
    })
}

/// The line of the machine file's `name` key (1 if not found), for messages.
fn name_line(text: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix("name")
                .is_some_and(|r| r.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
        .unwrap_or(1)
}

/// Read the machine file and the URDF file and export (see [`export_urdf`]).
pub fn export_urdf_files(
    machine_path: &Path,
    urdf_path: &Path,
    base: &str,
    tip: &str,
) -> Result<UrdfExport, UrdfExportError> {
    let mtext = crate::error::read_text(machine_path)?;
    let machine = parse_machine(machine_path, &mtext)?;
    let at = Location::file(machine_path).at_line(name_line(&mtext));
    let text = crate::error::read_text(urdf_path)?;
    export_urdf(urdf_path, &text, base, tip, &machine, at)
}

fn role_text(r: OriginRole) -> String {
    match r {
        OriginRole::Link(k) => format!("link {k}"),
        OriginRole::Tool => "tool".into(),
        OriginRole::Mount => "mount".into(),
    }
}

/// The change table as CSV: one row per rewritten origin, old and new values as written in
/// the files (m, rad).
pub fn changes_csv(changes: &[OriginChange]) -> Vec<u8> {
    let mut w = CsvOut::new(&[
        "joint",
        "line",
        "role",
        "old_x_m",
        "old_y_m",
        "old_z_m",
        "old_roll_rad",
        "old_pitch_rad",
        "old_yaw_rad",
        "new_x_m",
        "new_y_m",
        "new_z_m",
        "new_roll_rad",
        "new_pitch_rad",
        "new_yaw_rad",
        "moved_mm",
        "turned_deg",
    ]);
    for c in changes {
        let mut row: Vec<String> = vec![c.joint.clone(), c.line.to_string(), role_text(c.role)];
        for t in [&c.old_xyz_m, &c.old_rpy_rad, &c.new_xyz_m, &c.new_rpy_rad] {
            let mut parts: Vec<String> = t.split_whitespace().map(str::to_string).collect();
            parts.resize(3, String::new());
            row.extend(parts);
        }
        row.push(format!("{}", c.moved_mm));
        row.push(format!("{}", c.turned_deg));
        w.row_str(row.iter().map(String::as_str));
    }
    w.into_bytes()
}

/// The changes as `<origin>` elements to paste into a xacro, each under a comment naming the
/// joint and its old values.
pub fn changes_xacro(changes: &[OriginChange]) -> String {
    let mut s = String::new();
    for c in changes {
        let _ = writeln!(
            s,
            "<!-- joint {} ({}, line {}): was xyz=\"{}\" rpy=\"{}\"; moved {:.6} mm, turned {:.6} deg -->",
            crate::error::escape(&c.joint),
            role_text(c.role),
            c.line,
            c.old_xyz_m,
            c.old_rpy_rad,
            c.moved_mm,
            c.turned_deg
        );
        let _ = writeln!(
            s,
            "<origin xyz=\"{}\" rpy=\"{}\"/>",
            c.new_xyz_m, c.new_rpy_rad
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::urdf::metres_to_mm;

    #[test]
    fn metres_text_reads_back_exactly() {
        for v in [
            333.0,
            -82.5,
            0.07773732033005863,
            1e-9,
            123456.789,
            -0.000123,
            316.00000000001234,
            1e5,
            0.1 + 0.2,
        ] {
            let t = mm_to_metres_text(v);
            assert!(!t.contains('e'), "{t}");
            assert_eq!(metres_to_mm(&t), Some(v), "{v} -> {t}");
            // an ordinary float parser reads the same number in metres
            let m: f64 = t.parse().unwrap_or(f64::NAN);
            assert!((m * 1000.0 - v).abs() <= v.abs() * 1e-15, "{v} -> {t}");
        }
        assert_eq!(mm_to_metres_text(333.0), "0.333");
        assert_eq!(mm_to_metres_text(-1500.0), "-1.5");
        assert_eq!(mm_to_metres_text(2000.0), "2");
        assert_eq!(mm_to_metres_text(0.0), "0");
        assert_eq!(mm_to_metres_text(1e-13), "0");
    }

    #[test]
    fn names() {
        assert!(name_matches("panda: a -> b (identified)", "panda: a -> b"));
        assert!(name_matches("panda: a -> b", "panda: a -> b"));
        assert!(!name_matches("panda: a -> c", "panda: a -> b"));
        assert!(!name_matches("panda: a -> bb", "panda: a -> b"));
        assert_eq!(name_line("# x\n\nname = \"y\"\n"), 3);
    }
}
