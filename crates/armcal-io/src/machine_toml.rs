//! Machine files (TOML): the arm's geometry as a person or a tool writes it.
//!
//! ```toml
//! name = "my arm"
//! [base]                      # optional; identity by default
//! translation_mm = [0, 0, 0]  # frame 1 in the reference frame, mm
//! rotation_deg = [0, 0, 0]    # [rx, ry, rz]: R = RotZ(rz) * RotY(ry) * RotX(rx)
//!
//! [[link]]                    # exactly six, joint 1 first
//! theta_offset_deg = 0
//! d_mm = 150
//! b_mm = 0
//! a_mm = 0
//! alpha_deg = -90
//! dalpha_deg = 0              # optional, default 0
//! min_deg = -180
//! max_deg = 180
//! sweep_deg = [-60, 60]       # optional: the span the two-point procedure sweeps this
//!                             # joint over (inside [min_deg, max_deg]); default: the range
//!                             # less the plan's margin
//! # ... five more [[link]] tables
//!
//! [probe]
//! tip_mm = [25.962, 0, 176.484] # probe-ball centre in frame 7
//! ball_diameter_mm = 6
//! ```
//!
//! See [`armcal::conventions`] for what the numbers mean (the link transform
//! `L_k = RotZ(theta_k + theta0_k) TransZ(d_k) TransY(b_k) TransX(a_k) RotX(alpha_k + dalpha_k)`).
//! Lengths are millimetres, angles degrees; integers are accepted where numbers are expected.
//!
//! Every error names the file, the 1-based line and column, the key and, inside a `[[link]]`
//! table, the link number. Unknown keys are rejected (a misspelt `dalpha_deg` must not
//! silently become 0), and so are `nan` and `inf`, which TOML allows. Lengths must lie
//! within +-[`MAX_LENGTH_MM`] (100 m) and angles within +-[`MAX_MACHINE_ANGLE_DEG`]: a
//! length of 1e308 mm would make forward kinematics overflow to NaN.
//!
//! [`machine_to_toml`] writes the same format; numbers use the shortest form that reads back
//! to the same double, so a written file parses back to the machine it came from (up to the
//! last bit of the degree/radian conversion) and writing that machine again gives the same
//! text.

use crate::error::{echo, write_atomic, FormatError, LineIndex, Location};
use crate::limits::{MAX_LENGTH_MM, MAX_MACHINE_ANGLE_DEG};
use armcal::conventions::{rad_to_deg, Real};
use armcal::identify::PriorOptions;
use armcal::kinematics::Param;
use armcal::machine::{Link, Machine, MachineError, Pose, Probe, MAX_JOINTS, MIN_JOINTS};
use serde::de::IgnoredAny;
use serde::Deserialize;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::Path;
use toml::{Spanned, Value};

/// The keys of a `[[link]]` table, in file order.
const LINK_KEYS: [&str; 8] = [
    "theta_offset_deg",
    "d_mm",
    "b_mm",
    "a_mm",
    "alpha_deg",
    "dalpha_deg",
    "min_deg",
    "max_deg",
];

/// One value with its byte span; its type is checked by hand so that the message can name
/// the key and the link.
type Field = Option<Spanned<Value>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a machine file (keys `name`, [base], [[link]], [probe], [prior])")]
struct RawFile {
    name: Field,
    base: Option<Spanned<RawBase>>,
    link: Option<Spanned<Vec<Spanned<RawLink>>>>,
    probe: Option<Spanned<RawProbe>>,
    /// The identification's prior: read by [`parse_prior`].
    #[allow(dead_code)]
    prior: Option<Spanned<IgnoredAny>>,
}

/// The keys of a `[prior]` table, with the unit of each.
const PRIOR_KEYS: [(&str, &str); 6] = [
    ("link_length_mm", "mm"),
    ("zero_offset_deg", "deg"),
    ("twist_deg", "deg"),
    ("tip_mm", "mm"),
    ("base_mm", "mm"),
    ("base_deg", "deg"),
];

/// Only the `[prior]` table of a machine file.
#[derive(Deserialize)]
struct PriorOnly {
    prior: Option<Spanned<toml::Table>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a [base] table with `translation_mm` and `rotation_deg`")]
struct RawBase {
    translation_mm: Field,
    rotation_deg: Field,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a [[link]] table")]
struct RawLink {
    theta_offset_deg: Field,
    d_mm: Field,
    b_mm: Field,
    a_mm: Field,
    alpha_deg: Field,
    dalpha_deg: Field,
    min_deg: Field,
    max_deg: Field,
    /// Optional: the span the two-point procedure sweeps this joint over, `[lo, hi]` deg.
    sweep_deg: Field,
}

impl RawLink {
    fn fields(&self) -> [(&'static str, &Field); 8] {
        [
            (LINK_KEYS[0], &self.theta_offset_deg),
            (LINK_KEYS[1], &self.d_mm),
            (LINK_KEYS[2], &self.b_mm),
            (LINK_KEYS[3], &self.a_mm),
            (LINK_KEYS[4], &self.alpha_deg),
            (LINK_KEYS[5], &self.dalpha_deg),
            (LINK_KEYS[6], &self.min_deg),
            (LINK_KEYS[7], &self.max_deg),
        ]
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a [probe] table with `tip_mm` and `ball_diameter_mm`")]
struct RawProbe {
    tip_mm: Field,
    ball_diameter_mm: Field,
}

/// Only the outline of a file (where its tables are), read leniently to give syntax and
/// unknown-key errors a context.
#[derive(Deserialize)]
struct Outline {
    base: Option<Spanned<IgnoredAny>>,
    link: Option<Vec<Spanned<IgnoredAny>>>,
    probe: Option<Spanned<IgnoredAny>>,
}

/// The text being parsed, for turning byte offsets into lines and columns (through a
/// [`LineIndex`] made on first use, so that many locations cost a binary search each).
pub(crate) struct Src<'a> {
    pub(crate) path: &'a Path,
    pub(crate) text: &'a str,
    index: std::cell::OnceCell<LineIndex>,
}

impl<'a> Src<'a> {
    pub(crate) fn new(path: &'a Path, text: &'a str) -> Self {
        Src {
            path,
            text,
            index: std::cell::OnceCell::new(),
        }
    }

    fn index(&self) -> &LineIndex {
        self.index.get_or_init(|| LineIndex::new(self.text))
    }

    /// 1-based line and column (in characters) of byte `offset`.
    pub(crate) fn line_col(&self, offset: usize) -> (usize, usize) {
        self.index().line_col(self.text, offset)
    }

    pub(crate) fn line(&self, offset: usize) -> usize {
        self.line_col(offset).0
    }

    pub(crate) fn loc(&self, offset: usize) -> Location {
        let (line, col) = self.line_col(offset);
        Location::file(self.path)
            .at_line(line)
            .at_column(col.to_string())
    }

    pub(crate) fn err(&self, span: &Range<usize>, message: impl Into<String>) -> FormatError {
        FormatError::invalid(self.loc(span.start), message)
    }

    pub(crate) fn err_file(&self, message: impl Into<String>) -> FormatError {
        FormatError::invalid(Location::file(self.path), message)
    }

    /// The text of the line holding `offset`, trimmed, escaped and shortened for a message.
    pub(crate) fn line_text(&self, offset: usize) -> String {
        let line = self.line(offset);
        echo(self.index().line_text(self.text, line).trim())
    }
}

/// Which part of the file a value belongs to, for messages.
#[derive(Clone, Copy)]
enum Part {
    Base,
    Link(usize),
    Probe,
}

impl Part {
    /// `key` described for a person: "`d_mm` of link 3".
    fn key(self, key: &str) -> String {
        match self {
            Part::Base => format!("`{key}` in [base]"),
            Part::Link(n) => format!("`{key}` of link {n}"),
            Part::Probe => format!("`{key}` in [probe]"),
        }
    }
    /// The name `MachineError` uses for this key (e.g. "link 3 d_mm").
    fn machine_name(self, key: &str) -> String {
        match self {
            Part::Base => format!("base {key}"),
            Part::Link(n) => format!("link {n} {key}"),
            Part::Probe => format!("probe {key}"),
        }
    }
}

/// Parses values and remembers where each key was, so that a [`MachineError`] raised later
/// can be pointed at its line.
struct Reader<'a> {
    src: Src<'a>,
    /// `MachineError` names ("link 3 min_deg", "base translation_mm[0]") and their spans.
    spans: Vec<(String, Range<usize>)>,
}

pub(crate) fn article(type_str: &str) -> &'static str {
    match type_str {
        "integer" | "array" => "an",
        _ => "a",
    }
}

impl Reader<'_> {
    /// A finite number (TOML integer or float).
    fn number(&mut self, part: Part, key: &str, f: &Spanned<Value>) -> Result<Real, FormatError> {
        self.spans.push((part.machine_name(key), f.span()));
        self.to_number(part, key, f.get_ref(), &f.span())
    }

    fn to_number(
        &self,
        part: Part,
        key: &str,
        v: &Value,
        span: &Range<usize>,
    ) -> Result<Real, FormatError> {
        let x = match v {
            Value::Integer(i) => *i as Real,
            Value::Float(x) => *x,
            other => {
                let t = other.type_str();
                return Err(self.src.err(
                    span,
                    format!(
                        "{} must be a number, found {} {t} (`{}`)",
                        part.key(key),
                        article(t),
                        self.src.line_text(span.start)
                    ),
                ));
            }
        };
        if !x.is_finite() {
            return Err(self.src.err(
                span,
                format!(
                    "{} is {}: a machine file needs finite numbers (TOML allows nan and inf, \
                     armcal does not)",
                    part.key(key),
                    fmt_num(x)
                ),
            ));
        }
        let (limit, unit) = if key.contains("_mm") {
            (MAX_LENGTH_MM, "mm")
        } else {
            (MAX_MACHINE_ANGLE_DEG, "deg")
        };
        if x.abs() > limit {
            return Err(self.src.err(
                span,
                format!(
                    "{} is {x:?} {unit}, beyond the limit of +-{limit} {unit} for a machine file",
                    part.key(key),
                ),
            ));
        }
        Ok(x)
    }

    /// A required number.
    fn required(
        &mut self,
        part: Part,
        key: &str,
        f: &Field,
        table_span: &Range<usize>,
    ) -> Result<Real, FormatError> {
        match f {
            Some(f) => self.number(part, key, f),
            None => Err(self.missing(part, key, table_span)),
        }
    }

    fn missing(&self, part: Part, key: &str, table_span: &Range<usize>) -> FormatError {
        let line = self.src.line(table_span.start);
        let table = match part {
            Part::Base => format!("the [base] table (line {line})"),
            Part::Link(n) => format!("link {n} (the [[link]] table at line {line})"),
            Part::Probe => format!("the [probe] table (line {line})"),
        };
        self.src.err(table_span, format!("{table} has no `{key}`"))
    }

    /// An array of exactly three finite numbers.
    fn vec3(
        &mut self,
        part: Part,
        key: &str,
        f: &Spanned<Value>,
    ) -> Result<[Real; 3], FormatError> {
        let span = f.span();
        for i in 0..3 {
            self.spans
                .push((format!("{}[{i}]", part.machine_name(key)), span.clone()));
        }
        let items = match f.get_ref() {
            Value::Array(a) => a,
            other => {
                let t = other.type_str();
                return Err(self.src.err(
                    &span,
                    format!(
                        "{} must be an array of three numbers [x, y, z], found {} {t} (`{}`)",
                        part.key(key),
                        article(t),
                        self.src.line_text(span.start)
                    ),
                ));
            }
        };
        if items.len() != 3 {
            return Err(self.src.err(
                &span,
                format!(
                    "{} must be an array of three numbers [x, y, z], found {} value{}",
                    part.key(key),
                    items.len(),
                    if items.len() == 1 { "" } else { "s" }
                ),
            ));
        }
        let mut out = [0.0; 3];
        for (i, (o, v)) in out.iter_mut().zip(items).enumerate() {
            *o = self.to_number(part, &format!("{key}[{i}]"), v, &span)?;
        }
        Ok(out)
    }

    /// An array of exactly two finite numbers `[lo, hi]` (a span).
    fn pair(
        &mut self,
        part: Part,
        key: &str,
        f: &Spanned<Value>,
    ) -> Result<[Real; 2], FormatError> {
        let span = f.span();
        self.spans.push((part.machine_name(key), span.clone()));
        let items = match f.get_ref() {
            Value::Array(a) if a.len() == 2 => a,
            other => {
                return Err(self.src.err(
                    &span,
                    format!(
                        "{} must be an array of two numbers [lower, upper] (deg), found `{}`",
                        part.key(key),
                        echo(&other.to_string())
                    ),
                ))
            }
        };
        Ok([
            self.to_number(part, &format!("{key}[0]"), &items[0], &span)?,
            self.to_number(part, &format!("{key}[1]"), &items[1], &span)?,
        ])
    }

    /// The line of the key `MachineError` calls `name`, if known.
    fn span_of(&self, name: &str) -> Option<&Range<usize>> {
        self.spans.iter().find(|(n, _)| n == name).map(|(_, s)| s)
    }

    /// Point a `MachineError` at the line of the offending key.
    fn machine_error(&self, e: MachineError) -> FormatError {
        let name = match &e {
            MachineError::NonFinite { what, .. } => what.clone(),
            MachineError::InvertedRange { link, .. } => format!("link {link} min_deg"),
            MachineError::NegativeBall(_) => "probe ball_diameter_mm".to_string(),
            MachineError::Implausible { what, .. } => what.clone(),
            MachineError::JointCount(_) | MachineError::SweepCount { .. } => String::new(),
            MachineError::SweepOutsideRange { link, .. } => format!("link {link} sweep_deg"),
        };
        match self.span_of(&name) {
            Some(span) => self.src.err(span, e.to_string()),
            None => self.src.err_file(e.to_string()),
        }
    }
}

/// A serde/TOML error's message for a person (`unknown field` said as `unknown key`) and
/// where it is; `Err` holds the file-level error when the parser gave no place.
pub(crate) fn toml_message(
    src: &Src<'_>,
    e: &toml::de::Error,
) -> Result<(String, Range<usize>), FormatError> {
    let mut message = e.message().trim().replace('\n', ": ");
    if let Some(rest) = message.strip_prefix("unknown field") {
        message = format!("unknown key{rest}");
    }
    match e.span() {
        Some(span) => Ok((message, span)),
        None => Err(src.err_file(message)),
    }
}

/// Turn a serde/TOML error into a located one, naming the table it happened in.
fn toml_error(src: &Src<'_>, e: &toml::de::Error) -> FormatError {
    let (message, span) = match toml_message(src, e) {
        Ok(m) => m,
        Err(located) => return located,
    };
    let offset = span.start;
    let context = toml::from_str::<Outline>(src.text)
        .ok()
        .and_then(|o| {
            let inside = |s: &Range<usize>| s.start <= offset && offset < s.end.max(s.start + 1);
            if let Some(n) = o
                .link
                .as_ref()
                .and_then(|links| links.iter().position(|l| inside(&l.span())))
            {
                return Some(format!("in link {}: ", n + 1));
            }
            if o.base.as_ref().is_some_and(|b| inside(&b.span())) {
                return Some("in [base]: ".to_string());
            }
            if o.probe.as_ref().is_some_and(|p| inside(&p.span())) {
                return Some("in [probe]: ".to_string());
            }
            None
        })
        .unwrap_or_default();
    let text = src.line_text(offset);
    let mut msg = format!("{context}{message} (at `{text}`)");
    if text == "[link]" {
        msg.push_str("; links are an array of tables: write [[link]] once per joint");
    }
    src.err(&span, msg)
}

/// Parse a machine file's text; `path` is used only in messages.
pub fn parse_machine(path: &Path, text: &str) -> Result<Machine, FormatError> {
    let src = Src::new(path, text);
    let raw: RawFile = toml::from_str(text).map_err(|e| toml_error(&src, &e))?;
    let mut r = Reader {
        src,
        spans: Vec::new(),
    };

    let name = match &raw.name {
        Some(n) => match n.get_ref() {
            Value::String(s) => s.clone(),
            other => {
                let t = other.type_str();
                return Err(r.src.err(
                    &n.span(),
                    format!(
                        "`name` must be a string (name = \"...\"), found {} {t}",
                        article(t)
                    ),
                ));
            }
        },
        None => {
            return Err(r
                .src
                .err_file("the file has no `name` (write name = \"...\" at the top)"))
        }
    };

    let base = match &raw.base {
        None => Pose::IDENTITY,
        Some(b) => {
            let b = b.get_ref();
            let t = match &b.translation_mm {
                Some(f) => r.vec3(Part::Base, "translation_mm", f)?,
                None => [0.0; 3],
            };
            let rot = match &b.rotation_deg {
                Some(f) => r.vec3(Part::Base, "rotation_deg", f)?,
                None => [0.0; 3],
            };
            Pose::from_deg(t, rot)
        }
    };

    let links_raw = match &raw.link {
        Some(l) => l.get_ref().as_slice(),
        None => &[],
    };
    let n_links = links_raw.len();
    let needed = "a machine needs six or seven, joint 1 first";
    if n_links == 0 {
        return Err(r
            .src
            .err_file(format!("the file has no [[link]] tables: {needed}")));
    }
    if n_links < MIN_JOINTS {
        let last = &links_raw[n_links - 1].span();
        return Err(r.src.err(
            last,
            format!(
                "found {n_links} [[link]] table{} (the last at line {}): {needed}",
                if n_links == 1 { "" } else { "s" },
                r.src.line(last.start)
            ),
        ));
    }
    if n_links > MAX_JOINTS {
        let extra = &links_raw[MAX_JOINTS].span();
        return Err(r.src.err(
            extra,
            format!(
                "found {n_links} [[link]] tables: {needed}; table {} starts at line {}",
                MAX_JOINTS + 1,
                r.src.line(extra.start)
            ),
        ));
    }

    let mut links = vec![Link::from_deg(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0); n_links];
    let mut sweeps: Vec<Option<[Real; 2]>> = vec![None; n_links];
    for (k, raw_link) in links_raw.iter().enumerate() {
        if let Some(f) = &raw_link.get_ref().sweep_deg {
            sweeps[k] = Some(r.pair(Part::Link(k + 1), "sweep_deg", f)?);
        }
    }
    for (k, (out, raw_link)) in links.iter_mut().zip(links_raw).enumerate() {
        let part = Part::Link(k + 1);
        let span = raw_link.span();
        let l = raw_link.get_ref();
        let mut v = [0.0; 8];
        for (slot, (key, f)) in v.iter_mut().zip(l.fields()) {
            *slot = if key == "dalpha_deg" && f.is_none() {
                0.0
            } else {
                r.required(part, key, f, &span)?
            };
        }
        let [theta0, d, b, a, alpha, dalpha, min, max] = v;
        if min > max {
            let at = l.min_deg.as_ref().map(|f| f.span()).unwrap_or(span);
            return Err(r.src.err(
                &at,
                format!(
                    "link {}: min_deg ({}) is greater than max_deg ({}): the joint range is empty",
                    k + 1,
                    show(min),
                    show(max)
                ),
            ));
        }
        *out = Link::from_deg(theta0, d, b, a, alpha, dalpha, min, max);
    }

    let probe = match &raw.probe {
        None => {
            return Err(r.src.err_file(
                "the file has no [probe] table (with tip_mm = [x, y, z] and ball_diameter_mm)",
            ))
        }
        Some(p) => {
            let span = p.span();
            let p = p.get_ref();
            let tip_mm = match &p.tip_mm {
                Some(f) => r.vec3(Part::Probe, "tip_mm", f)?,
                None => return Err(r.missing(Part::Probe, "tip_mm", &span)),
            };
            let ball = r.required(Part::Probe, "ball_diameter_mm", &p.ball_diameter_mm, &span)?;
            if ball < 0.0 {
                let at = p
                    .ball_diameter_mm
                    .as_ref()
                    .map(|f| f.span())
                    .unwrap_or(span);
                return Err(r.src.err(
                    &at,
                    format!(
                        "`ball_diameter_mm` in [probe] must be >= 0, got {}",
                        show(ball)
                    ),
                ));
            }
            Probe {
                tip_mm,
                ball_diameter_mm: ball,
            }
        }
    };

    let m = Machine::new(name, base, links, probe).map_err(|e| r.machine_error(e))?;
    if sweeps.iter().all(Option::is_none) {
        return Ok(m);
    }
    m.with_sweeps_deg(&sweeps).map_err(|e| r.machine_error(e))
}

/// The identification's prior of a machine file: its optional `[prior]` table,
///
/// ```toml
/// [prior]                  # tolerances (one standard deviation) about the nominal values
/// link_length_mm = 1.0     # d, b, a
/// zero_offset_deg = 0.5
/// twist_deg = 0.2          # dalpha
/// tip_mm = 2.0             # the probe vector
/// base_mm = 100.0
/// base_deg = 10.0
/// [prior.params]           # single parameters, mm or deg, by their result names
/// b_4 = 5.0
/// dalpha_2 = 0.05
/// ```
///
/// every key optional (the defaults of [`PriorOptions::default`] for the rest), every value a
/// positive number (at most 1000 mm or 180 deg); `None` without the table. Errors name the
/// file, line and column, and the key.
pub fn parse_prior(
    path: &Path,
    text: &str,
    dof: usize,
) -> Result<Option<PriorOptions>, FormatError> {
    let src = Src::new(path, text);
    let raw: PriorOnly = toml::from_str(text).map_err(|e| toml_error(&src, &e))?;
    let Some(table) = raw.prior else {
        return Ok(None);
    };
    let span = table.span();
    let mut p = PriorOptions::default();
    // the table's own keys have no spans of their own here: errors point at the first line
    // from the table on that sets the key (`key =`, `key=`)
    let key_at = |key: &str| -> Range<usize> {
        let mut at = span.start;
        for line in text[span.start..].split_inclusive('\n') {
            let t = line.trim_start();
            let rest = t.strip_prefix(key).map(str::trim_start);
            if rest.is_some_and(|r| r.starts_with('=')) {
                let k = at + (line.len() - t.len());
                return k..k + key.len();
            }
            at += line.len();
        }
        span.clone()
    };
    let positive = |key: &str, v: &Value, limit: f64, unit: &str| -> Result<f64, FormatError> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            other => {
                return Err(src.err(
                    &key_at(key),
                    format!(
                        "[prior] `{key}` must be a number of {unit}, found a {}",
                        other.type_str()
                    ),
                ))
            }
        };
        if !(x.is_finite() && x > 0.0 && x <= limit) {
            return Err(src.err(
                &key_at(key),
                format!(
                    "[prior] `{key}` must be a positive number of {unit}, at most {limit} (got {})",
                    echo(&x.to_string())
                ),
            ));
        }
        Ok(x)
    };
    for (key, v) in table.get_ref() {
        if key == "params" {
            let Value::Table(params) = v else {
                return Err(src.err(
                    &key_at("params"),
                    "[prior] `params` must be a table: [prior.params] with NAME = TOL lines",
                ));
            };
            for (name, tol) in params {
                let param = Param::from_name(name, dof).ok_or_else(|| {
                    src.err(
                        &key_at(name),
                        format!(
                            "[prior.params] `{}`: no such parameter on a {dof}-joint machine \
                             (names as in the result: b_4, dalpha_2, theta_offset_3, tip_x, base_tz)",
                            echo(name)
                        ),
                    )
                })?;
                let (limit, unit) = if param.is_angle() {
                    (180.0, "deg")
                } else {
                    (1000.0, "mm")
                };
                let t = positive(name, tol, limit, unit)?;
                p.overrides.push((param, t));
            }
            continue;
        }
        let Some((_, unit)) = PRIOR_KEYS.iter().find(|(k, _)| k == key) else {
            return Err(src.err(
                &key_at(key),
                format!(
                    "[prior] has no key `{}` (the keys: {}, and a [prior.params] table)",
                    echo(key),
                    PRIOR_KEYS
                        .iter()
                        .map(|(k, _)| *k)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        let limit = if *unit == "deg" { 180.0 } else { 1000.0 };
        let x = positive(key, v, limit, unit)?;
        match key.as_str() {
            "link_length_mm" => p.link_length_mm = x,
            "zero_offset_deg" => p.zero_offset_deg = x,
            "twist_deg" => p.twist_deg = x,
            "tip_mm" => p.tip_mm = x,
            "base_mm" => p.base_mm = x,
            _ => p.base_deg = x,
        }
    }
    Ok(Some(p))
}

/// Read a machine file's `[prior]` table ([`parse_prior`]).
pub fn read_prior(path: &Path, dof: usize) -> Result<Option<PriorOptions>, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_prior(path, &text, dof)
}

/// Read and parse a machine file.
pub fn read_machine(path: &Path) -> Result<Machine, FormatError> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let (line, col) = Src::new(
            path,
            std::str::from_utf8(&e.as_bytes()[..e.utf8_error().valid_up_to()]).unwrap_or(""),
        )
        .line_col(usize::MAX);
        FormatError::invalid(
            Location::file(path)
                .at_line(line)
                .at_column(col.to_string()),
            "the file is not valid UTF-8 text",
        )
    })?;
    parse_machine(path, &text)
}

/// A number as TOML: the shortest text that reads back to the same double, always with a
/// decimal point (or exponent) so that TOML reads it as a float whatever its size.
pub(crate) fn fmt_num(v: Real) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{v}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        s + ".0"
    }
}

/// A number for a message: as written in a file, without a forced `.0`.
fn show(v: Real) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        fmt_num(v)
    }
}

/// The double `k` steps (ulps) away from `x` in the total order of doubles, if finite.
fn ulp_step(x: Real, k: i64) -> Option<Real> {
    // order-preserving map of the bit patterns onto i64 (its own inverse)
    let flip = |i: i64| if i < 0 { i ^ i64::MAX } else { i };
    let j = flip(x.to_bits() as i64).checked_add(k)?;
    let y = Real::from_bits(flip(j) as u64);
    y.is_finite().then_some(y)
}

/// An angle (rad) as the degree value a machine file gets.
///
/// `rad_to_deg` followed by `deg_to_rad` does not always give back the same double, so the
/// value written is chosen among the doubles next to `rad_to_deg(rad)`: one that reads back
/// to exactly `rad` if there is one (almost always), else one that reads back to the nearest
/// double reachable; among several, the shortest text, then the smallest value. The choice
/// depends only on the value read back, so writing a file, reading it and writing it again
/// gives the same text.
fn deg_text(rad: Real) -> String {
    let x0 = rad_to_deg(rad);
    if !x0.is_finite() {
        return fmt_num(x0);
    }
    let back = |x: Real| armcal::conventions::deg_to_rad(x);
    let window: Vec<Real> = (-8..=8).filter_map(|k| ulp_step(x0, k)).collect();
    // the radian value the file will read back as: `rad` itself if reachable
    let target = if window.iter().any(|&x| back(x).to_bits() == rad.to_bits()) {
        rad
    } else {
        window
            .iter()
            .map(|&x| back(x))
            .min_by(|a, b| {
                let da = (a - rad).abs();
                let db = (b - rad).abs();
                da.total_cmp(&db).then(a.total_cmp(b))
            })
            .unwrap_or(rad)
    };
    let best = window
        .iter()
        .filter(|&&x| back(x).to_bits() == target.to_bits())
        .map(|&x| (fmt_num(x), x))
        .min_by(|(sa, a), (sb, b)| sa.len().cmp(&sb.len()).then(a.total_cmp(b)));
    match best {
        Some((s, _)) => s,
        None => fmt_num(x0),
    }
}

fn fmt_vec3(v: &[Real; 3]) -> String {
    format!("[{}, {}, {}]", fmt_num(v[0]), fmt_num(v[1]), fmt_num(v[2]))
}

/// A TOML basic string.
pub(crate) fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A machine as a machine file. `header_comment` (any number of lines, may be empty) is
/// written first as `#` comments. The text parses back with [`parse_machine`] to the same
/// machine (angles within the last bit of the degree/radian conversion).
pub fn machine_to_toml(m: &Machine, header_comment: &str) -> String {
    let mut s = String::new();
    for line in header_comment.lines() {
        // control characters are not allowed in TOML comments
        let clean: String = line
            .chars()
            .map(|c| if c.is_control() && c != '\t' { ' ' } else { c })
            .collect();
        let clean = clean.trim_end();
        if clean.is_empty() {
            s.push_str("#\n");
        } else {
            let _ = writeln!(s, "# {clean}");
        }
    }
    if !s.is_empty() {
        s.push('\n');
    }
    let _ = writeln!(s, "name = {}", toml_string(m.name()));
    let b = m.base();
    s.push_str("\n[base]\n");
    let _ = writeln!(s, "translation_mm = {}", fmt_vec3(&b.translation_mm));
    let [rx, ry, rz] = b.rotation_rad;
    let _ = writeln!(
        s,
        "rotation_deg = [{}, {}, {}]",
        deg_text(rx),
        deg_text(ry),
        deg_text(rz)
    );
    for (k, l) in m.links().iter().enumerate() {
        let _ = writeln!(s, "\n[[link]] # joint {}", k + 1);
        let values = [
            deg_text(l.theta_offset_rad),
            fmt_num(l.d_mm),
            fmt_num(l.b_mm),
            fmt_num(l.a_mm),
            deg_text(l.alpha_rad),
            deg_text(l.dalpha_rad),
            deg_text(l.min_rad),
            deg_text(l.max_rad),
        ];
        for (key, v) in LINK_KEYS.iter().zip(values) {
            let _ = writeln!(s, "{key} = {v}");
        }
        if let Some([lo, hi]) = m.sweep_rad(k + 1) {
            let _ = writeln!(s, "sweep_deg = [{}, {}]", deg_text(lo), deg_text(hi));
        }
    }
    let p = m.probe();
    s.push_str("\n[probe]\n");
    let _ = writeln!(s, "tip_mm = {}", fmt_vec3(&p.tip_mm));
    let _ = writeln!(s, "ball_diameter_mm = {}", fmt_num(p.ball_diameter_mm));
    s
}

/// Write a machine file atomically (see [`machine_to_toml`]).
pub fn write_machine(path: &Path, m: &Machine, header_comment: &str) -> Result<(), FormatError> {
    write_atomic(path, machine_to_toml(m, header_comment).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &str = "arm.toml";

    /// A valid file; line numbers below refer to it.
    fn good() -> String {
        let mut s = String::from("# test arm\nname = \"test arm\"\n\n[base]\ntranslation_mm = [1, 2, 3]\nrotation_deg = [0, 0, 30]\n");
        // [base] on lines 4-6; link k (1-based) header at line 8 + 10 (k - 1)
        for k in 1..=6 {
            let _ = write!(
                s,
                "\n[[link]]\ntheta_offset_deg = {}\nd_mm = {}\nb_mm = {}\na_mm = 0\nalpha_deg = -90\ndalpha_deg = 0.01\nmin_deg = -180\nmax_deg = 180.5\n",
                10 * k,
                if k == 1 { 150 } else { 0 },
                100 * k
            );
        }
        // probe: header at line 68, tip_mm line 69, ball_diameter_mm line 70
        s.push_str("\n[probe]\ntip_mm = [25.962, 0, 176.484]\nball_diameter_mm = 6\n");
        s
    }

    /// The 1-based line of link k's `key` in `good()`.
    fn link_line(k: usize, key: &str) -> usize {
        let pos = LINK_KEYS.iter().position(|x| *x == key).unwrap();
        8 + 10 * (k - 1) + 1 + pos
    }

    /// The `[prior]` table: kinds, single parameters by name, and located refusals.
    #[test]
    fn prior_table_is_read_with_its_places() {
        let base = "name = \"a\"\n";
        let p = parse_prior(Path::new("m.toml"), base, 6).unwrap();
        assert!(p.is_none());
        let text = format!(
            "{base}[prior]\nlink_length_mm = 0.5\ntwist_deg = 0.05\n[prior.params]\nb_4 = 5\ndalpha_2_rad = 0.01\n"
        );
        let p = parse_prior(Path::new("m.toml"), &text, 6).unwrap().unwrap();
        assert_eq!(p.link_length_mm, 0.5);
        assert_eq!(p.twist_deg, 0.05);
        assert_eq!(p.zero_offset_deg, PriorOptions::default().zero_offset_deg);
        assert_eq!(
            p.tolerance(Param::Link(3, armcal::kinematics::LinkParam::B)),
            5.0
        );
        assert_eq!(p.overrides.len(), 2);
        for (bad, line, what) in [
            ("[prior]\nlink_length_mm = -1\n", 3, "positive"),
            ("[prior]\nlength_mm = 1\n", 3, "no key"),
            ("[prior]\n[prior.params]\nb_9 = 1\n", 4, "no such parameter"),
            ("[prior]\ntwist_deg = \"x\"\n", 3, "number"),
        ] {
            let e = parse_prior(Path::new("m.toml"), &format!("{base}{bad}"), 6).unwrap_err();
            let m = e.to_string();
            assert!(
                m.contains(what) && m.contains(&format!("line {line}")),
                "{m}"
            );
        }
    }

    fn err(text: &str) -> (String, Location) {
        let e = parse_machine(Path::new(P), text).unwrap_err();
        let loc = e.location().cloned().unwrap();
        (e.to_string(), loc)
    }

    fn replace_line(text: &str, line: usize, new: &str) -> String {
        let mut v: Vec<&str> = text.lines().collect();
        v[line - 1] = new;
        v.join("\n") + "\n"
    }

    #[test]
    fn parses_good_file() {
        let m = parse_machine(Path::new(P), &good()).unwrap();
        assert_eq!(m.name(), "test arm");
        assert_eq!(m.base().translation_mm, [1.0, 2.0, 3.0]);
        assert!((m.base().rotation_deg()[2] - 30.0).abs() < 1e-12);
        let l = &m.links()[2];
        assert_eq!(l.b_mm, 300.0);
        assert!((rad_to_deg(l.theta_offset_rad) - 30.0).abs() < 1e-12);
        assert!((rad_to_deg(l.dalpha_rad) - 0.01).abs() < 1e-15);
        assert_eq!(m.links()[0].d_mm, 150.0);
        assert_eq!(m.probe().tip_mm, [25.962, 0.0, 176.484]);
        assert_eq!(m.probe().ball_diameter_mm, 6.0);
        assert_eq!(link_line(1, "theta_offset_deg"), 9);
        assert_eq!(
            good().lines().nth(link_line(3, "b_mm") - 1),
            Some("b_mm = 300")
        );
    }

    #[test]
    fn base_and_dalpha_are_optional() {
        let t = good();
        let t = t.replace(
            "[base]\ntranslation_mm = [1, 2, 3]\nrotation_deg = [0, 0, 30]\n",
            "",
        );
        let t = t.replace("dalpha_deg = 0.01\n", "");
        let m = parse_machine(Path::new(P), &t).unwrap();
        assert_eq!(*m.base(), Pose::IDENTITY);
        assert_eq!(m.dalpha_rad(), [0.0; 6]);
    }

    #[test]
    fn missing_and_extra_links() {
        let t = good();
        // drop link 6 (its header is line 58, ten lines each)
        let lines: Vec<&str> = t.lines().collect();
        let five = lines[..57].join("\n") + "\n" + &lines[67..].join("\n") + "\n";
        let (e, loc) = err(&five);
        assert!(e.contains("found 5 [[link]] tables"), "{e}");
        assert!(e.contains("six or seven"), "{e}");
        assert!(e.contains("line 48"), "{e}");
        assert_eq!(loc.line, Some(48));

        // a seventh link after the sixth is a 7-axis arm; an eighth is too many
        let seventh = "\n[[link]]\ntheta_offset_deg = 0\nd_mm = 0\nb_mm = 0\na_mm = 0\nalpha_deg = 0\nmin_deg = 0\nmax_deg = 0\n";
        let seven = lines[..67].join("\n") + "\n" + seventh + &lines[67..].join("\n") + "\n";
        assert_eq!(parse_machine(Path::new(P), &seven).unwrap().dof(), 7);
        let eight =
            lines[..67].join("\n") + "\n" + seventh + seventh + &lines[67..].join("\n") + "\n";
        let (e, loc) = err(&eight);
        assert!(e.contains("found 8 [[link]] tables"), "{e}");
        assert!(e.contains("line 78"), "{e}");
        assert_eq!(loc.line, Some(78));

        let none = "name = \"x\"\n[probe]\ntip_mm = [0, 0, 1]\nball_diameter_mm = 1\n";
        let e = parse_machine(Path::new(P), none).unwrap_err().to_string();
        assert!(e.contains("no [[link]] tables"), "{e}");

        // [link] instead of [[link]]
        let t = "name = \"x\"\n[link]\nd_mm = 1\n";
        let (e, loc) = err(t);
        assert!(e.contains("[[link]]") && e.contains("line 2"), "{e}");
        assert_eq!(loc.line, Some(2));
    }

    #[test]
    fn unknown_keys_are_named() {
        let t = good();
        let line = link_line(4, "dalpha_deg");
        let t2 = replace_line(&t, line, "dalpha = 0.01");
        let (e, loc) = err(&t2);
        assert!(e.contains("unknown key `dalpha`"), "{e}");
        assert!(e.contains("in link 4"), "{e}");
        assert!(e.contains(&format!("line {line}")), "{e}");
        assert_eq!(loc.line, Some(line));
        assert_eq!(loc.column.as_deref(), Some("1"));

        let t3 = replace_line(&t, 69, "tip = [0, 0, 1]");
        let (e, loc) = err(&t3);
        assert!(
            e.contains("unknown key `tip`") && e.contains("in [probe]"),
            "{e}"
        );
        assert_eq!(loc.line, Some(69));

        let t4 = format!("colour = \"red\"\n{t}");
        let (e, loc) = err(&t4);
        assert!(
            e.contains("unknown key `colour`") && e.contains("line 1"),
            "{e}"
        );
        assert_eq!(loc.line, Some(1));

        let t5 = t.replace("[base]", "[bsae]");
        let (e, loc) = err(&t5);
        assert!(
            e.contains("unknown key `bsae`") && e.contains("line 4"),
            "{e}"
        );
        assert_eq!(loc.line, Some(4));
    }

    #[test]
    fn missing_keys_are_named() {
        let t = good();
        let line = link_line(2, "a_mm");
        let lines: Vec<&str> = t.lines().collect();
        let t2 = lines[..line - 1].join("\n") + "\n" + &lines[line..].join("\n") + "\n";
        let (e, loc) = err(&t2);
        assert!(e.contains("link 2") && e.contains("no `a_mm`"), "{e}");
        assert!(e.contains("line 18"), "{e}");
        assert_eq!(loc.line, Some(18));

        let t3 = t.replace("ball_diameter_mm = 6\n", "");
        let (e, _) = err(&t3);
        assert!(
            e.contains("[probe]") && e.contains("no `ball_diameter_mm`"),
            "{e}"
        );

        let t4 = t.replace("name = \"test arm\"\n", "");
        let e = parse_machine(Path::new(P), &t4).unwrap_err().to_string();
        assert!(e.contains("no `name`"), "{e}");
    }

    #[test]
    fn missing_probe() {
        let t = good();
        let t = t.replace(
            "\n[probe]\ntip_mm = [25.962, 0, 176.484]\nball_diameter_mm = 6\n",
            "",
        );
        let e = parse_machine(Path::new(P), &t).unwrap_err().to_string();
        assert!(e.contains("no [probe] table"), "{e}");
        assert!(e.starts_with("arm.toml"), "{e}");
    }

    #[test]
    fn wrong_types_are_named() {
        let t = good();
        let line = link_line(5, "d_mm");
        let (e, loc) = err(&replace_line(&t, line, "d_mm = \"150\""));
        assert!(e.contains("`d_mm` of link 5 must be a number"), "{e}");
        assert!(e.contains("found a string"), "{e}");
        assert!(e.contains(&format!("line {line}")), "{e}");
        assert_eq!(loc.line, Some(line));
        assert_eq!(loc.column.as_deref(), Some("8"));

        let (e, loc) = err(&replace_line(&t, 69, "tip_mm = [25.962, 0]"));
        assert!(
            e.contains("`tip_mm` in [probe]") && e.contains("found 2 values"),
            "{e}"
        );
        assert_eq!(loc.line, Some(69));

        let (e, loc) = err(&replace_line(&t, 69, "tip_mm = 3"));
        assert!(e.contains("`tip_mm` in [probe] must be an array"), "{e}");
        assert_eq!(loc.line, Some(69));

        let (e, loc) = err(&replace_line(&t, 5, "translation_mm = [1, true, 3]"));
        assert!(
            e.contains("`translation_mm[1]` in [base] must be a number"),
            "{e}"
        );
        assert_eq!(loc.line, Some(5));

        let (e, loc) = err(&replace_line(&t, 2, "name = 7"));
        assert!(e.contains("`name` must be a string"), "{e}");
        assert_eq!(loc.line, Some(2));

        let (e, loc) = err(&t.replace("[base]\n", "base = 3\n[oops]\n"));
        assert!(e.contains("line 4") && e.contains("base = 3"), "{e}");
        assert_eq!(loc.line, Some(4));

        // a syntax error
        let (e, loc) = err(&replace_line(&t, 30, "b_mm = = 3"));
        assert_eq!(loc.line, Some(30), "{e}");
        assert!(e.contains("b_mm = = 3"), "{e}");
    }

    #[test]
    fn non_finite_numbers_are_rejected() {
        let t = good();
        for (bad, shown) in [("nan", "nan"), ("inf", "inf"), ("-inf", "-inf")] {
            let line = link_line(3, "alpha_deg");
            let (e, loc) = err(&replace_line(&t, line, &format!("alpha_deg = {bad}")));
            assert!(
                e.contains(&format!("`alpha_deg` of link 3 is {shown}")),
                "{e}"
            );
            assert!(e.contains("finite"), "{e}");
            assert_eq!(loc.line, Some(line), "{e}");
        }
        let (e, loc) = err(&replace_line(&t, 69, "tip_mm = [0, nan, 1]"));
        assert!(e.contains("`tip_mm[1]` in [probe] is nan"), "{e}");
        assert_eq!(loc.line, Some(69));
        let (e, loc) = err(&replace_line(&t, 6, "rotation_deg = [0, inf, 1]"));
        assert!(e.contains("`rotation_deg[1]` in [base] is inf"), "{e}");
        assert_eq!(loc.line, Some(6));
    }

    #[test]
    fn inverted_range_names_link_and_line() {
        let t = good();
        let line = link_line(6, "min_deg");
        let (e, loc) = err(&replace_line(&t, line, "min_deg = 200"));
        assert!(
            e.contains("link 6: min_deg (200) is greater than max_deg (180.5)"),
            "{e}"
        );
        assert!(e.contains(&format!("line {line}")), "{e}");
        assert_eq!(loc.line, Some(line));
    }

    /// `sweep_deg` (issue 8): optional, two numbers inside the joint's range, located when
    /// wrong, and written back.
    #[test]
    fn sweep_spans_are_read_checked_and_written() {
        let t = good();
        let line = link_line(2, "max_deg");
        let with = |v: &str| replace_line(&t, line, &format!("max_deg = 180.5\nsweep_deg = {v}"));
        let m = parse_machine(Path::new(P), &with("[18.54, 94.68]")).unwrap();
        let s = m.sweep_deg(2).unwrap();
        assert!((s[0] - 18.54).abs() < 1e-12 && (s[1] - 94.68).abs() < 1e-12);
        assert_eq!(m.sweep_deg(1), None);
        // carried through copies and written back
        let m2 = m.with_dalpha_rad(&[1e-3; 6]).unwrap();
        assert_eq!(m2.sweep_rad(2), m.sweep_rad(2));
        let text = machine_to_toml(&m, "");
        assert!(text.contains("sweep_deg = [18.54, 94.68]"), "{text}");
        assert_eq!(parse_machine(Path::new(P), &text).unwrap(), m);
        // the span must lie inside the range [-180, 180.5], lower end first: the error names
        // the link, the key's line and the range
        for bad in ["[-200, 10]", "[50, 10]"] {
            let (e, loc) = err(&with(bad));
            assert!(e.contains("link 2: sweep_deg"), "{e}");
            assert!(e.contains("[-180, 180.5]"), "{e}");
            assert_eq!(loc.line, Some(line + 1), "{e}");
        }
        for bad in ["[1, 2, 3]", "5", "[\"a\", 2]"] {
            let (e, loc) = err(&with(bad));
            assert!(
                e.contains("`sweep_deg` of link 2") || e.contains("`sweep_deg[0]` of link 2"),
                "{bad}: {e}"
            );
            assert_eq!(loc.line, Some(line + 1), "{e}");
        }
        let (e, _) = err(&with("[nan, 2]"));
        assert!(e.contains("finite"), "{e}");
    }

    #[test]
    fn negative_ball() {
        let t = good();
        let (e, loc) = err(&replace_line(&t, 70, "ball_diameter_mm = -6"));
        assert!(
            e.contains("`ball_diameter_mm` in [probe] must be >= 0, got -6"),
            "{e}"
        );
        assert!(e.contains("line 70"), "{e}");
        assert_eq!(loc.line, Some(70));
    }

    #[test]
    fn machine_errors_are_located() {
        let text = good();
        let mut r = Reader {
            src: Src::new(Path::new(P), &text),
            spans: Vec::new(),
        };
        // re-read to collect the spans the way parse_machine does
        let raw: RawFile = toml::from_str(&text).unwrap();
        let links = raw.link.unwrap();
        for (k, l) in links.get_ref().iter().enumerate() {
            for (key, f) in l.get_ref().fields() {
                r.number(Part::Link(k + 1), key, f.as_ref().unwrap())
                    .unwrap();
            }
        }
        let p = raw.probe.unwrap();
        r.number(
            Part::Probe,
            "ball_diameter_mm",
            p.get_ref().ball_diameter_mm.as_ref().unwrap(),
        )
        .unwrap();
        let e = r.machine_error(MachineError::InvertedRange {
            link: 2,
            min_deg: 1.0,
            max_deg: 0.0,
        });
        assert_eq!(e.location().unwrap().line, Some(link_line(2, "min_deg")));
        let e = r.machine_error(MachineError::NonFinite {
            what: "link 4 b_mm".into(),
            value: Real::NAN,
        });
        assert_eq!(e.location().unwrap().line, Some(link_line(4, "b_mm")));
        assert!(e.to_string().contains("link 4 b_mm"), "{e}");
        let e = r.machine_error(MachineError::NegativeBall(-1.0));
        assert_eq!(e.location().unwrap().line, Some(70));
    }

    fn assert_close(a: &Machine, b: &Machine) {
        let close = |x: Real, y: Real| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
        assert_eq!(a.name(), b.name());
        for i in 0..3 {
            assert!(close(
                a.base().translation_mm[i],
                b.base().translation_mm[i]
            ));
            assert!(close(a.base().rotation_rad[i], b.base().rotation_rad[i]));
            assert!(close(a.probe().tip_mm[i], b.probe().tip_mm[i]));
        }
        assert!(close(
            a.probe().ball_diameter_mm,
            b.probe().ball_diameter_mm
        ));
        for (x, y) in a.links().iter().zip(b.links()) {
            for (u, v) in [
                (x.theta_offset_rad, y.theta_offset_rad),
                (x.d_mm, y.d_mm),
                (x.b_mm, y.b_mm),
                (x.a_mm, y.a_mm),
                (x.alpha_rad, y.alpha_rad),
                (x.dalpha_rad, y.dalpha_rad),
                (x.min_rad, y.min_rad),
                (x.max_rad, y.max_rad),
            ] {
                assert!(close(u, v), "{u} vs {v}");
            }
        }
    }

    /// A machine with awkward numbers: thirds, tiny perpendicularity errors, huge and negative
    /// values, a name that needs escaping.
    fn awkward() -> Machine {
        let mut links = [Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0); 6];
        for (k, l) in links.iter_mut().enumerate() {
            let x = (k as Real + 1.0) / 3.0;
            l.theta_offset_rad = x * 0.7;
            l.d_mm = -x * 1e3;
            l.b_mm = x * 4e4; // large, but within MAX_LENGTH_MM
            l.a_mm = 1e-7 / x;
            l.alpha_rad = -std::f64::consts::FRAC_PI_2 + x * 1e-3;
            l.dalpha_rad = x * 4.2e-6;
            l.min_rad = -x;
            l.max_rad = x;
        }
        let probe = Probe {
            tip_mm: [25.962, -0.0, 176.484],
            ball_diameter_mm: 6.0,
        };
        let base = Pose {
            translation_mm: [0.1 + 0.2, -1e-30, 12345.678],
            rotation_rad: [0.3, -1.2, 3.1],
        };
        Machine::new("arm \"7\" \\ é\tx", base, links, probe).unwrap()
    }

    #[test]
    fn round_trip() {
        let good_m = parse_machine(Path::new(P), &good()).unwrap();
        for m in [awkward(), good_m] {
            let t1 = machine_to_toml(&m, "written by a test\n\nsecond line\r\nbell \u{7}");
            assert!(
                t1.starts_with("# written by a test\n#\n# second line\n# bell\n\n"),
                "{t1}"
            );
            let m1 = parse_machine(Path::new(P), &t1).unwrap_or_else(|e| panic!("{e}\n{t1}"));
            assert_close(&m, &m1);
            // lengths are bit-for-bit
            assert_eq!(m.links()[3].b_mm.to_bits(), m1.links()[3].b_mm.to_bits());
            let t2 = machine_to_toml(&m1, "written by a test\n\nsecond line\r\nbell \u{7}");
            assert_eq!(t1, t2);
            let m2 = parse_machine(Path::new(P), &t2).unwrap();
            assert_eq!(m1, m2);
        }
        let t = machine_to_toml(&awkward(), "");
        assert!(t.starts_with("name = "), "{t}");
    }

    #[test]
    fn degree_text_is_stable() {
        // writing, reading and writing again never changes the text of an angle, and the
        // value read back is the value written whenever a degree double can express it
        let mut x: Real = 0.123;
        let (mut n, mut exact) = (0, 0);
        for _ in 0..20000 {
            x = (x * 3.9 * (1.0 - x)).clamp(1e-9, 1.0 - 1e-9); // logistic map: varied values
            for v in [x * 7.0 - 3.5, x * 1e-5, (x - 0.5) * 720.0, -x * 1e-300] {
                let s = deg_text(v);
                let back = armcal::conventions::deg_to_rad(s.parse::<Real>().unwrap());
                assert!((back - v).abs() <= 2.0 * Real::EPSILON * v.abs(), "{v} {s}");
                assert_eq!(deg_text(back), s, "{v}");
                n += 1;
                exact += usize::from(back.to_bits() == v.to_bits());
            }
        }
        assert!(exact * 10 > n * 8, "{exact} of {n}");
        assert_eq!(deg_text(0.0), "0.0");
        assert_eq!(deg_text(-std::f64::consts::FRAC_PI_2), "-90.0");
        assert_eq!(deg_text(armcal::conventions::deg_to_rad(0.1)), "0.1");
        assert_eq!(ulp_step(1.0, 1), Some(1.0 + Real::EPSILON));
        assert_eq!(ulp_step(0.0, -1), Some(-0.0));
        assert_eq!(ulp_step(Real::MAX, 1), None);
    }

    #[test]
    fn number_format() {
        assert_eq!(fmt_num(150.0), "150.0");
        assert_eq!(fmt_num(-0.0), "-0.0");
        assert_eq!(fmt_num(0.1), "0.1");
        assert_eq!(fmt_num(1e21).parse::<f64>().unwrap(), 1e21);
        assert_eq!(toml_string("a\"b\\c\u{1}"), "\"a\\\"b\\\\c\\u0001\"");
    }

    #[test]
    fn read_and_write_files() {
        let dir = std::env::temp_dir().join(format!("armcal-io-mt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.toml");
        let m = awkward();
        write_machine(&path, &m, "header").unwrap();
        let back = read_machine(&path).unwrap();
        assert_close(&m, &back);
        let e = read_machine(&dir.join("missing.toml")).unwrap_err();
        assert!(matches!(e, FormatError::Io { .. }));
        std::fs::write(&path, b"name = \"x\"\n\xff\n").unwrap();
        let e = read_machine(&path).unwrap_err();
        assert!(e.to_string().contains("UTF-8"), "{e}");
        assert_eq!(e.location().unwrap().line, Some(2));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn lengths_and_angles_are_bounded() {
        let t = good().replacen("b_mm = 300", "b_mm = 1e308", 1);
        let (e, loc) = err(&t);
        assert_eq!(loc.line, Some(link_line(3, "b_mm")));
        assert!(
            e.contains("`b_mm` of link 3 is 1e308 mm, beyond the limit of +-100000 mm"),
            "{e}"
        );
        let t = good().replacen(
            "tip_mm = [25.962, 0, 176.484]",
            "tip_mm = [25.962, -2e5, 1]",
            1,
        );
        let (e, _) = err(&t);
        assert!(
            e.contains("`tip_mm[1]` in [probe]") && e.contains("-200000.0 mm"),
            "{e}"
        );
        let t = good().replacen("max_deg = 180.5", "max_deg = 720", 1);
        let (e, loc) = err(&t);
        assert_eq!(loc.line, Some(link_line(1, "max_deg")));
        assert!(
            e.contains("720.0 deg, beyond the limit of +-360 deg"),
            "{e}"
        );
        // a byte-order mark is accepted
        let m = parse_machine(Path::new(P), &format!("\u{feff}{}", good())).unwrap();
        assert_eq!(m.name(), "test arm");
    }
}
