//! URDF robot descriptions: a serial chain of revolute (and fixed) joints between two links
//! becomes an armcal machine, exactly.
//!
//! The file is parsed with `roxmltree` (line and column of every element and attribute, so
//! every error points at its place). From the `tip` link the tree is walked up to the `base`
//! link through the joints' `<parent>`/`<child>`; everything off that path is ignored (it is
//! not read beyond its joints' names, parents and children). On the path:
//!
//! * `revolute` joints become links, their `<limit lower upper>` (rad) the joint ranges; a
//!   revolute joint without `<limit>` is refused (URDF requires it), and so is a limit beyond
//!   the +-360 deg of a machine file ([`MAX_MACHINE_ANGLE_DEG`]), which the import writes;
//! * `continuous` joints become links with the range -180..180 deg;
//! * `fixed` joints are multiplied into the constant transform they sit in: the base pose
//!   (before the first moving joint), the link between two moving joints, or the probe tip
//!   (after the last one);
//! * `prismatic`, `floating` and `planar` joints, and joints with `<mimic>`, are refused with
//!   an error naming the joint;
//! * the path must hold six or seven moving joints.
//!
//! `<origin xyz rpy>` (default zero) is `Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll)`; `<axis xyz>`
//! (default `1 0 0`) is normalised; a zero axis is refused. Metres become millimetres by
//! moving the decimal point of the number as written (`0.333` -> `333`, exactly), radians
//! stay radians inside the library. The probe-ball centre is the `tip` link's origin; the
//! URDF says nothing of a ball diameter, so it is a parameter.
//!
//! The conversion itself is [`armcal::kinematics::urdf_chain`]: the joint angles of the
//! machine are the URDF's joint positions, unchanged, and its forward kinematics equals the
//! URDF chain's to round-off.

use crate::error::{echo_num, FormatError, LineIndex, Location};
use crate::limits::MAX_MACHINE_ANGLE_DEG;
use armcal::conventions::{rad_to_deg, Real};
use armcal::kinematics::urdf_chain::{chain_geometry, AxisJoint, ChainError};
use armcal::machine::{Machine, MachineError, MAX_JOINTS, MIN_JOINTS};
use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use roxmltree::{Document, Node};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What kind of joint a path joint is, as far as armcal is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathJointKind {
    /// `revolute`: a link with the URDF's limits.
    Revolute,
    /// `continuous`: a link with the range -180..180 deg.
    Continuous,
    /// `fixed`: folded into a constant transform.
    Fixed,
}

/// One joint on the path from the base link to the tip link.
#[derive(Debug, Clone, PartialEq)]
pub struct PathJoint {
    /// The joint's name.
    pub name: String,
    /// Its kind.
    pub kind: PathJointKind,
    /// The machine link it became (1-based), for moving joints.
    pub link: Option<usize>,
    /// Its line in the file.
    pub line: usize,
}

/// A URDF chain imported as a machine.
#[derive(Debug, Clone)]
pub struct UrdfImport {
    /// The machine: its joint angles are the URDF joint positions of the moving joints on
    /// the path, base to tip.
    pub machine: Machine,
    /// The `<robot name>`.
    pub robot_name: String,
    /// The base link.
    pub base_link: String,
    /// The tip link.
    pub tip_link: String,
    /// The joints of the path, base to tip.
    pub path_joints: Vec<PathJoint>,
    /// The file.
    pub path: PathBuf,
}

impl UrdfImport {
    /// The names of the moving joints, machine link 1 first.
    pub fn joint_names(&self) -> Vec<&str> {
        self.path_joints
            .iter()
            .filter(|j| j.link.is_some())
            .map(|j| j.name.as_str())
            .collect()
    }

    /// A header for the written machine file: where it came from and how to read it.
    pub fn header_comment(&self) -> String {
        let file = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string());
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Imported by `armcal import urdf` from {file} (robot `{}`), the chain from link \
             `{}` to link `{}`.",
            self.robot_name, self.base_link, self.tip_link
        );
        s.push_str(
            "An exact conversion (crates/armcal/src/kinematics/urdf_chain.rs): for the same \
             joint angles (the URDF's\njoint positions, here in degrees) the probe-ball centre \
             is the tip link's origin in the base link's\nframe, in mm. Frame k's Z is joint \
             k's axis; theta offsets and twists come from the URDF origins.\n\n",
        );
        for j in &self.path_joints {
            let what = match (j.kind, j.link) {
                (PathJointKind::Revolute, Some(k)) => format!("link {k} (revolute)"),
                (PathJointKind::Continuous, Some(k)) => {
                    format!("link {k} (continuous: range -180..180 deg)")
                }
                _ => "fixed, folded into the neighbouring transform".to_string(),
            };
            let _ = writeln!(s, "joint `{}` (line {}): {what}", j.name, j.line);
        }
        s.push_str(
            "\nball_diameter_mm: given on the command line (--ball-diameter-mm, 0 if not \
             given); URDF has no ball.",
        );
        s
    }
}

/// The text being parsed, for locations: line starts indexed once (roxmltree's
/// `text_pos_at` counts from the start of the text each time, which made a URDF of many
/// joints quadratic: issue 19, class 5).
pub(crate) struct Src<'a, 'input> {
    pub(crate) path: &'a Path,
    pub(crate) doc: &'a Document<'input>,
    pub(crate) index: LineIndex,
}

impl<'a, 'input> Src<'a, 'input> {
    /// The locations of a document parsed from `path`.
    pub(crate) fn new(path: &'a Path, doc: &'a Document<'input>) -> Self {
        let index = LineIndex::new(doc.input_text());
        Src { path, doc, index }
    }
    pub(crate) fn at(&self, pos: usize) -> Location {
        let (line, col) = self.index.line_col(self.doc.input_text(), pos);
        Location::file(self.path)
            .at_line(line)
            .at_column(col.to_string())
    }
    pub(crate) fn line(&self, node: Node<'_, '_>) -> usize {
        self.index.line(node.range().start)
    }
    pub(crate) fn err(&self, node: Node<'_, '_>, message: impl Into<String>) -> FormatError {
        FormatError::invalid(self.at(node.range().start), message)
    }
    /// An error at the value of attribute `attr` of `node` (or at the node).
    fn err_attr(&self, node: Node<'_, '_>, attr: &str, message: impl Into<String>) -> FormatError {
        let pos = node
            .attribute_node(attr)
            .map(|a| a.range_value().start)
            .unwrap_or(node.range().start);
        FormatError::invalid(self.at(pos), message)
    }
}

/// A joint element, read only as far as the walk needs.
struct JointEl<'a, 'input> {
    node: Node<'a, 'input>,
    name: &'a str,
    kind: &'a str,
    parent: &'a str,
    child: &'a str,
}

/// Parse a number written in metres as millimetres by moving its decimal point, so that
/// `0.333` becomes exactly the double nearest 333.
pub(crate) fn metres_to_mm(text: &str) -> Option<Real> {
    let (mantissa, exp) = match text.find(['e', 'E']) {
        Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()?),
        None => (text, 0),
    };
    let v: Real = format!("{mantissa}e{}", exp.checked_add(3)?).parse().ok()?;
    // reject what Rust parses but a number in a file is not (inf, nan)
    v.is_finite().then_some(v)
}

fn plain_number(text: &str) -> Option<Real> {
    let v: Real = text.parse().ok()?;
    v.is_finite().then_some(v)
}

/// Three whitespace-separated finite numbers of attribute `attr`, each turned by `conv`.
fn triple(
    src: &Src<'_, '_>,
    node: Node<'_, '_>,
    attr: &str,
    joint: &str,
    unit: &str,
    conv: fn(&str) -> Option<Real>,
) -> Result<Option<[Real; 3]>, FormatError> {
    let Some(text) = node.attribute(attr) else {
        return Ok(None);
    };
    let parts: Vec<&str> = text.split_whitespace().collect();
    let what = format!("joint `{joint}`: <{} {attr}>", node.tag_name().name());
    if parts.len() != 3 {
        return Err(src.err_attr(
            node,
            attr,
            format!("{what} must be three numbers ({unit}) separated by spaces, found `{text}`"),
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = conv(p).ok_or_else(|| {
            src.err_attr(
                node,
                attr,
                format!("{what}: `{p}` is not a finite number (in `{text}`)"),
            )
        })?;
    }
    Ok(Some(out))
}

/// The first child element called `tag`.
pub(crate) fn child<'a, 'input>(node: Node<'a, 'input>, tag: &str) -> Option<Node<'a, 'input>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

/// `<origin>` of a joint as an isometry (mm).
fn origin(src: &Src<'_, '_>, j: &JointEl<'_, '_>) -> Result<IsometryMatrix3<Real>, FormatError> {
    joint_origin(src, j.node, j.name)
}

/// `<origin>` of the joint element `node` called `name` as an isometry (mm).
pub(crate) fn joint_origin(
    src: &Src<'_, '_>,
    node: Node<'_, '_>,
    name: &str,
) -> Result<IsometryMatrix3<Real>, FormatError> {
    let Some(o) = child(node, "origin") else {
        return Ok(IsometryMatrix3::identity());
    };
    let xyz = triple(src, o, "xyz", name, "metres", metres_to_mm)?.unwrap_or([0.0; 3]);
    let [r, p, y] = triple(src, o, "rpy", name, "radians", plain_number)?.unwrap_or([0.0; 3]);
    // URDF: R = Rz(yaw) Ry(pitch) Rx(roll), from exact elementary matrices (a zero angle
    // gives an exact identity factor, a quarter turn exact zeros and ones but for cos)
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let rot = Rotation3::from_matrix_unchecked(rz * ry * rx);
    Ok(IsometryMatrix3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        rot,
    ))
}

/// A required attribute of an element.
fn required<'a>(
    src: &Src<'_, '_>,
    node: Node<'a, '_>,
    attr: &str,
    what: &str,
) -> Result<&'a str, FormatError> {
    node.attribute(attr)
        .ok_or_else(|| src.err(node, format!("{what} has no `{attr}` attribute")))
}

fn quoted_list(names: &[&str]) -> String {
    const MAX: usize = 12;
    let mut s: Vec<String> = names.iter().take(MAX).map(|n| format!("`{n}`")).collect();
    if names.len() > MAX {
        s.push(format!("and {} more", names.len() - MAX));
    }
    s.join(", ")
}

/// Parse a document, its syntax errors located.
pub(crate) fn parse_document<'input>(
    path: &Path,
    text: &'input str,
) -> Result<Document<'input>, FormatError> {
    Document::parse(text).map_err(|e| {
        let p = e.pos();
        let msg = e.to_string();
        // roxmltree ends its messages with " at ROW:COL"; the location says it already
        let suffix = format!(" at {}:{}", p.row, p.col);
        let msg = msg.strip_suffix(&suffix).unwrap_or(&msg).to_string();
        FormatError::invalid(
            Location::file(path)
                .at_line(p.row as usize)
                .at_column(p.col.to_string()),
            format!("not well-formed XML: {msg}"),
        )
    })
}

/// The chain from `base` to `tip` as read from the document, before its conversion.
pub(crate) struct ChainRead<'a, 'input> {
    /// The `<robot name>`.
    pub(crate) robot_name: String,
    /// The joints of the path, base to tip.
    pub(crate) path_joints: Vec<PathJoint>,
    /// Their elements, in the same order.
    pub(crate) elements: Vec<Node<'a, 'input>>,
    /// Their own `<origin>`s (mm), in the same order.
    pub(crate) origins: Vec<IsometryMatrix3<Real>>,
    /// The moving joints, fixed joints before each folded into its origin.
    pub(crate) axis_joints: Vec<AxisJoint>,
    /// The tip link's origin in the last moving joint's frame, mm.
    pub(crate) tip_mm: Vector3<Real>,
    /// The joint whose child is the base link (None: the base link is the root).
    pub(crate) mount: Option<Node<'a, 'input>>,
}

/// Walk the chain from `base` to `tip` (see the module documentation).
pub(crate) fn read_chain<'a, 'input>(
    src: &Src<'a, 'input>,
    base: &str,
    tip: &str,
) -> Result<ChainRead<'a, 'input>, FormatError> {
    let (path, doc) = (src.path, src.doc);
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(src.err(
            robot,
            format!(
                "the root element is <{}>: a URDF file has <robot>",
                robot.tag_name().name()
            ),
        ));
    }
    let robot_name = robot.attribute("name").unwrap_or("").to_string();

    // links and joints are the direct children of <robot> (a <transmission> has <joint>s too)
    // (the maps by name keep a file of many links and joints linear: issue 19, class 5)
    let mut links: Vec<(&str, Node<'_, '_>)> = Vec::new();
    let mut link_at: HashMap<&str, usize> = HashMap::new();
    let mut joints: Vec<JointEl<'_, '_>> = Vec::new();
    let mut joint_at: HashMap<&str, usize> = HashMap::new();
    for n in robot.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "link" => {
                let name = required(src, n, "name", "a <link>")?;
                if let Some((_, first)) = link_at.get(name).map(|i| &links[*i]) {
                    return Err(src.err(
                        n,
                        format!(
                            "link `{name}` is defined twice (first at line {})",
                            src.line(*first)
                        ),
                    ));
                }
                link_at.insert(name, links.len());
                links.push((name, n));
            }
            "joint" => {
                let name = required(src, n, "name", "a <joint>")?;
                let what = format!("joint `{name}`");
                if let Some(first) = joint_at.get(name).map(|i| &joints[*i]) {
                    return Err(src.err(
                        n,
                        format!(
                            "{what} is defined twice (first at line {})",
                            src.line(first.node)
                        ),
                    ));
                }
                let kind = required(src, n, "type", &what)?;
                let link_of = |tag: &str| -> Result<&str, FormatError> {
                    let c = child(n, tag)
                        .ok_or_else(|| src.err(n, format!("{what} has no <{tag}> element")))?;
                    required(src, c, "link", &format!("the <{tag}> of {what}"))
                };
                let parent = link_of("parent")?;
                let child_link = link_of("child")?;
                joint_at.insert(name, joints.len());
                joints.push(JointEl {
                    node: n,
                    name,
                    kind,
                    parent,
                    child: child_link,
                });
            }
            _ => {}
        }
    }
    let link_names: Vec<&str> = links.iter().map(|(n, _)| *n).collect();
    for (flag, name) in [("--base", base), ("--tip", tip)] {
        if !link_at.contains_key(name) {
            return Err(FormatError::invalid(
                Location::file(path),
                format!(
                    "{flag}: the file has no link named `{name}` (robot `{robot_name}` has \
                     the links {})",
                    quoted_list(&link_names)
                ),
            ));
        }
    }

    // walk up from the tip
    let mut path_rev: Vec<&JointEl<'_, '_>> = Vec::new();
    let mut visited: Vec<&str> = vec![tip];
    let mut on_way: HashSet<&str> = HashSet::from([tip]);
    // the joints of which each link is the child
    let mut parents_of: HashMap<&str, Vec<&JointEl<'_, '_>>> = HashMap::new();
    for j in &joints {
        parents_of.entry(j.child).or_default().push(j);
    }
    let mut cur = tip;
    while cur != base {
        let parents: &[&JointEl<'_, '_>] = parents_of.get(cur).map_or(&[], Vec::as_slice);
        match parents {
            [] => {
                let chain = visited
                    .iter()
                    .map(|l| format!("`{l}`"))
                    .collect::<Vec<_>>()
                    .join(" <- ");
                return Err(FormatError::invalid(
                    Location::file(path),
                    format!(
                        "link `{base}` (--base) is not on the way from link `{tip}` (--tip) \
                         to the root: going up from the tip, {chain} ends at the root link \
                         `{cur}`"
                    ),
                ));
            }
            [j] => {
                if on_way.contains(j.parent) {
                    return Err(src.err(
                        j.node,
                        format!(
                            "joint `{}` closes a loop: its parent link `{}` is already on the \
                             way up from `{tip}` (a URDF is a tree)",
                            j.name, j.parent
                        ),
                    ));
                }
                path_rev.push(j);
                visited.push(j.parent);
                on_way.insert(j.parent);
                cur = j.parent;
            }
            [a, b, ..] => {
                return Err(src.err(
                    b.node,
                    format!(
                        "link `{cur}` is the child of two joints, `{}` (line {}) and `{}`: a \
                         URDF is a tree",
                        a.name,
                        src.line(a.node),
                        b.name
                    ),
                ));
            }
        }
    }
    let path_joints_el: Vec<&JointEl<'_, '_>> = path_rev.into_iter().rev().collect();

    // the joints of the path, base to tip
    let mut axis_joints: Vec<AxisJoint> = Vec::new();
    let mut path_joints: Vec<PathJoint> = Vec::new();
    let mut pending = IsometryMatrix3::identity();
    let mut origins: Vec<IsometryMatrix3<Real>> = Vec::new();
    for j in &path_joints_el {
        let on_path = format!(
            "joint `{}` on the chain from `{base}` to `{tip}` is {}",
            j.name, j.kind
        );
        let kind = match j.kind {
            "revolute" => PathJointKind::Revolute,
            "continuous" => PathJointKind::Continuous,
            "fixed" => PathJointKind::Fixed,
            "prismatic" | "floating" | "planar" => {
                return Err(src.err_attr(
                    j.node,
                    "type",
                    format!(
                        "{on_path}: armcal models arms of revolute joints (revolute, continuous \
                         and fixed joints can be imported)"
                    ),
                ));
            }
            other => {
                return Err(src.err_attr(
                    j.node,
                    "type",
                    format!(
                        "joint `{}` has the unknown type `{other}` (URDF knows revolute, \
                         continuous, prismatic, fixed, floating, planar)",
                        j.name
                    ),
                ));
            }
        };
        let t = origin(src, j)?;
        origins.push(t);
        if kind == PathJointKind::Fixed {
            pending *= t;
            path_joints.push(PathJoint {
                name: j.name.to_string(),
                kind,
                link: None,
                line: src.line(j.node),
            });
            continue;
        }
        if let Some(m) = child(j.node, "mimic") {
            return Err(src.err(
                m,
                format!(
                    "joint `{}` on the chain from `{base}` to `{tip}` mimics joint `{}`: armcal \
                     needs every joint of the chain to move on its own",
                    j.name,
                    m.attribute("joint").unwrap_or("?")
                ),
            ));
        }
        let axis = match child(j.node, "axis") {
            Some(a) => triple(src, a, "xyz", j.name, "a direction", plain_number)?
                .map(Vector3::from)
                .unwrap_or_else(Vector3::x),
            None => Vector3::x(),
        };
        if axis.norm() == 0.0 {
            let a = child(j.node, "axis").unwrap_or(j.node);
            return Err(src.err_attr(a, "xyz", format!("joint `{}`: the axis is zero", j.name)));
        }
        let (min_rad, max_rad) = match kind {
            PathJointKind::Continuous => (-std::f64::consts::PI, std::f64::consts::PI),
            _ => {
                let l = child(j.node, "limit").ok_or_else(|| {
                    src.err(
                        j.node,
                        format!(
                            "revolute joint `{}` has no <limit lower=.. upper=..> (URDF \
                             requires it; a joint that turns without limits is `continuous`)",
                            j.name
                        ),
                    )
                })?;
                let lim = |attr: &str| -> Result<Real, FormatError> {
                    let Some(v) = l.attribute(attr) else {
                        return Ok(0.0);
                    };
                    let x = plain_number(v.trim()).ok_or_else(|| {
                        src.err_attr(
                            l,
                            attr,
                            format!(
                                "joint `{}`: <limit {attr}> `{v}` is not a finite number \
                                 (radians)",
                                j.name
                            ),
                        )
                    })?;
                    // the machine file the import writes holds the range in degrees, within
                    // +-360 (issue 10: a larger limit was imported, and its file refused)
                    if rad_to_deg(x).abs() > MAX_MACHINE_ANGLE_DEG {
                        return Err(src.err_attr(
                            l,
                            attr,
                            format!(
                                "joint `{}`: <limit {attr}> {} rad ({} deg) is beyond the \
                                 +-{MAX_MACHINE_ANGLE_DEG} deg of a joint range in a machine file",
                                j.name,
                                echo_num(x),
                                echo_num(rad_to_deg(x))
                            ),
                        ));
                    }
                    Ok(x)
                };
                let (lo, hi) = (lim("lower")?, lim("upper")?);
                if lo > hi {
                    return Err(src.err_attr(
                        l,
                        "lower",
                        format!(
                            "joint `{}`: <limit> lower = {lo} is greater than upper = {hi}",
                            j.name
                        ),
                    ));
                }
                (lo, hi)
            }
        };
        axis_joints.push(AxisJoint {
            origin: pending * t,
            axis,
            min_rad,
            max_rad,
        });
        pending = IsometryMatrix3::identity();
        path_joints.push(PathJoint {
            name: j.name.to_string(),
            kind,
            link: Some(axis_joints.len()),
            line: src.line(j.node),
        });
    }

    let n = axis_joints.len();
    if !(MIN_JOINTS..=MAX_JOINTS).contains(&n) {
        let names: Vec<&str> = path_joints
            .iter()
            .filter(|j| j.link.is_some())
            .map(|j| j.name.as_str())
            .collect();
        let listed = if names.is_empty() {
            String::new()
        } else {
            format!(" ({})", quoted_list(&names))
        };
        return Err(FormatError::invalid(
            Location::file(path),
            format!(
                "the chain from `{base}` to `{tip}` has {n} moving joint{}{listed}: an armcal \
                 machine has {MIN_JOINTS} or {MAX_JOINTS}",
                if n == 1 { "" } else { "s" }
            ),
        ));
    }

    let mount = joints.iter().find(|j| j.child == base).map(|j| j.node);
    Ok(ChainRead {
        robot_name,
        path_joints,
        elements: path_joints_el.iter().map(|j| j.node).collect(),
        origins,
        axis_joints,
        tip_mm: pending.translation.vector,
        mount,
    })
}

/// Import the chain from link `base` to link `tip` of a URDF document's text; `path` is
/// used in messages. `ball_diameter_mm` goes into the probe.
pub fn parse_urdf(
    path: &Path,
    text: &str,
    base: &str,
    tip: &str,
    ball_diameter_mm: Real,
) -> Result<UrdfImport, FormatError> {
    let doc = parse_document(path, text)?;
    let src = Src::new(path, &doc);
    let chain = read_chain(&src, base, tip)?;
    let ChainRead {
        robot_name,
        path_joints,
        elements,
        axis_joints,
        tip_mm,
        ..
    } = chain;
    let n = axis_joints.len();
    let joint_node = |k: usize| {
        // the element of machine link k (1-based)
        path_joints
            .iter()
            .position(|j| j.link == Some(k))
            .map(|i| elements[i])
    };
    let geo = chain_geometry(&axis_joints, &tip_mm).map_err(|e| match e {
        ChainError::BadAxis { joint, .. } => match joint_node(joint) {
            Some(node) => src.err(node, e.to_string()),
            None => FormatError::invalid(Location::file(path), e.to_string()),
        },
        other => FormatError::invalid(Location::file(path), other.to_string()),
    })?;
    let name = if robot_name.is_empty() {
        format!("{base} -> {tip}")
    } else {
        format!("{robot_name}: {base} -> {tip}")
    };
    let machine = geo.machine(name, ball_diameter_mm).map_err(|e| {
        let link = match &e {
            MachineError::InvertedRange { link, .. } => Some(*link),
            MachineError::NonFinite { what, .. } | MachineError::Implausible { what, .. } => what
                .strip_prefix("link ")
                .and_then(|r| r.split(' ').next())
                .and_then(|k| k.parse::<usize>().ok()),
            _ => None,
        };
        match link {
            Some(k) if (1..=n).contains(&k) => match joint_node(k) {
                Some(node) => {
                    let jn = node.attribute("name").unwrap_or("?");
                    src.err(node, format!("joint `{jn}` (machine link {k}): {e}"))
                }
                None => FormatError::invalid(Location::file(path), e.to_string()),
            },
            _ => FormatError::invalid(Location::file(path), e.to_string()),
        }
    })?;
    Ok(UrdfImport {
        machine,
        robot_name,
        base_link: base.to_string(),
        tip_link: tip.to_string(),
        path_joints,
        path: path.to_path_buf(),
    })
}

/// Read a URDF file and import the chain from link `base` to link `tip` (see
/// [`parse_urdf`]).
pub fn read_urdf(
    path: &Path,
    base: &str,
    tip: &str,
    ball_diameter_mm: Real,
) -> Result<UrdfImport, FormatError> {
    let text = crate::error::read_text(path)?;
    parse_urdf(path, &text, base, tip, ball_diameter_mm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_become_millimetres_exactly() {
        assert_eq!(metres_to_mm("0.333"), Some(333.0));
        assert_eq!(metres_to_mm("-0.0825"), Some(-82.5));
        assert_eq!(
            metres_to_mm("7.773732033005863e-05"),
            Some(0.07773732033005863)
        );
        assert_eq!(metres_to_mm("1E-3"), Some(1.0));
        assert_eq!(metres_to_mm("+2"), Some(2000.0));
        assert_eq!(metres_to_mm("0"), Some(0.0));
        assert_eq!(metres_to_mm("inf"), None);
        assert_eq!(metres_to_mm("nan"), None);
        assert_eq!(metres_to_mm("1e400"), None);
        assert_eq!(metres_to_mm("x"), None);
        assert_eq!(metres_to_mm("1e"), None);
        assert_eq!(metres_to_mm(""), None);
    }
}
