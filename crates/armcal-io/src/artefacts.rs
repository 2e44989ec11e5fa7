//! Artefacts files (TOML): the nests, spheres and calibrated lengths that identification
//! data refer to (`armcal identify --artefacts`, `armcal simulate-artefacts --artefacts`).
//!
//! ```toml
//! [[nest]]                        # a cone seat, socket or kinematic nest
//! name = "hole_0"
//! position_mm = [800, 200, 100]   # optional: the centre in the arm's reference frame
//!
//! [[sphere]]                      # a calibrated sphere
//! name = "s1"
//! diameter_mm = 25.0
//! diameter_std_mm = 0.0005        # optional: the calibration's standard uncertainty
//! position_mm = [900, -100, 200]  # optional
//!
//! [[length]]                      # a calibrated distance between two target centres
//! between = ["hole_0", "hole_1"]
//! length_mm = 50.0
//! std_mm = 0.001                  # its standard uncertainty (the weight of the length)
//!
//! [instrument]                    # optional
//! frame = "base"                  # the instrument frame is the arm's reference frame
//! ```
//!
//! **Positions given are held known**: a target with `position_mm` is not solved for (its
//! centre is taken as exact), one without is an unknown of the identification. A simulation
//! (`armcal simulate-artefacts`) needs every position (the true centres); for an
//! identification give only the positions that were really measured, which is usually none
//! (`examples/artefacts/*-truth.toml` are the simulation files, the others the same
//! artefacts without positions).
//!
//! Nests and spheres share one namespace of names. Without `[instrument]` the reference
//! instrument's pose (of `point` rows) is unknown and solved for.
//!
//! Every error names the file, the 1-based line and column: unknown keys, a missing or
//! duplicate name, a length between undefined targets or between a target and itself,
//! a diameter, length or standard uncertainty that is not a positive number, `nan` and `inf`
//! (which TOML allows), numbers beyond [`MAX_LENGTH_MM`], and a `frame` other than `base`.
//! [`artefacts_to_toml`] writes the same format (shortest round-trip numbers), and the text
//! reads back to the same artefacts.

use crate::error::{echo, echo_num, escape, FormatError, Location};
use crate::limits::MAX_LENGTH_MM;
use crate::machine_toml::{article, fmt_num, toml_message, toml_string, Src};
use armcal::conventions::Real;
use armcal::identify::{Artefacts, Length, Target, TargetKind};
use serde::de::IgnoredAny;
use serde::Deserialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::{Spanned, Value};

/// The only `frame` an `[instrument]` table may name.
pub const INSTRUMENT_FRAME_BASE: &str = "base";

type Field = Option<Spanned<Value>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "an artefacts file ([[nest]], [[sphere]], [[length]], [instrument])")]
struct RawFile {
    nest: Option<Vec<Spanned<RawNest>>>,
    sphere: Option<Vec<Spanned<RawSphere>>>,
    length: Option<Vec<Spanned<RawLength>>>,
    instrument: Option<Spanned<RawInstrument>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a [[nest]] table with `name` and optionally `position_mm`")]
struct RawNest {
    name: Field,
    position_mm: Field,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(
    expecting = "a [[sphere]] table with `name`, `diameter_mm` and optionally `diameter_std_mm`, `position_mm`"
)]
struct RawSphere {
    name: Field,
    diameter_mm: Field,
    diameter_std_mm: Field,
    position_mm: Field,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "a [[length]] table with `between`, `length_mm` and `std_mm`")]
struct RawLength {
    between: Field,
    length_mm: Field,
    std_mm: Field,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(expecting = "an [instrument] table with `frame`")]
struct RawInstrument {
    frame: Field,
}

/// Where the tables are, read leniently, to give syntax and unknown-key errors a context.
#[derive(Deserialize)]
struct Outline {
    nest: Option<Vec<Spanned<IgnoredAny>>>,
    sphere: Option<Vec<Spanned<IgnoredAny>>>,
    length: Option<Vec<Spanned<IgnoredAny>>>,
    instrument: Option<Spanned<IgnoredAny>>,
}

/// An artefacts file as read: the library's [`Artefacts`] and where each part was, for
/// messages.
#[derive(Debug, Clone, PartialEq)]
pub struct ArtefactsFile {
    /// The file.
    pub path: PathBuf,
    /// The artefacts (targets in file order: nests first, then spheres).
    pub artefacts: Artefacts,
    /// 1-based line of each target's table, in the order of [`Artefacts::targets`].
    pub target_lines: Vec<usize>,
    /// 1-based line of each `[[length]]` table, in the order of [`Artefacts::lengths`].
    pub length_lines: Vec<usize>,
    /// A sphere's `diameter_std_mm` (its calibration's standard uncertainty), in the order of
    /// [`Artefacts::targets`] (`None` for nests and where not given).
    pub diameter_std_mm: Vec<Option<Real>>,
}

impl ArtefactsFile {
    /// Check that every target has a `position_mm` (a simulation needs the true centres).
    ///
    /// # Errors
    /// [`FormatError::Invalid`] naming the first target without one and its line.
    pub fn require_positions(&self) -> Result<(), FormatError> {
        for (t, line) in self.artefacts.targets.iter().zip(&self.target_lines) {
            if t.position_mm.is_none() {
                return Err(FormatError::invalid(
                    Location::file(&self.path).at_line(*line),
                    format!(
                        "{} `{}` has no position_mm: a simulation needs the true centre of \
                         every nest and sphere (position_mm = [x, y, z] in the arm's \
                         reference frame)",
                        kind_word(&t.kind),
                        echo(&t.name)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The names of the targets, escaped and listed for a message (at most 12, then "...").
    pub fn names_for_message(&self, kind: Option<&TargetKind>) -> String {
        list_names(&self.artefacts, kind)
    }
}

/// `nest` or `sphere`.
pub fn kind_word(k: &TargetKind) -> &'static str {
    match k {
        TargetKind::Nest => "nest",
        TargetKind::Sphere { .. } => "sphere",
    }
}

/// Names of the targets (of one kind, if given) for a message.
pub(crate) fn list_names(a: &Artefacts, kind: Option<&TargetKind>) -> String {
    const MAX: usize = 12;
    let names: Vec<String> = a
        .targets
        .iter()
        .filter(|t| match kind {
            Some(k) => kind_word(k) == kind_word(&t.kind),
            None => true,
        })
        .map(|t| echo(&t.name))
        .collect();
    if names.is_empty() {
        return "none".into();
    }
    let mut s = names
        .iter()
        .take(MAX)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > MAX {
        let _ = write!(s, ", ... ({} in all)", names.len());
    }
    s
}

struct Reader<'a> {
    src: Src<'a>,
}

impl Reader<'_> {
    fn number(&self, what: &str, v: &Value, span: &Range<usize>) -> Result<Real, FormatError> {
        let x = match v {
            Value::Integer(i) => *i as Real,
            Value::Float(x) => *x,
            other => {
                let t = other.type_str();
                return Err(self.src.err(
                    span,
                    format!(
                        "{what} must be a number, found {} {t} (`{}`)",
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
                    "{what} is {}: an artefacts file needs finite numbers (TOML allows nan and \
                     inf, armcal does not)",
                    fmt_num(x)
                ),
            ));
        }
        if x.abs() > MAX_LENGTH_MM {
            return Err(self.src.err(
                span,
                format!("{what} is {x:?} mm, beyond the limit of +-{MAX_LENGTH_MM} mm"),
            ));
        }
        Ok(x)
    }

    /// A required number > 0.
    fn positive(
        &self,
        table: &str,
        key: &str,
        f: &Field,
        table_span: &Range<usize>,
    ) -> Result<Real, FormatError> {
        let what = format!("`{key}` of {table}");
        let Some(f) = f else {
            return Err(self.src.err(table_span, format!("{table} has no `{key}`")));
        };
        let v = self.number(&what, f.get_ref(), &f.span())?;
        if v <= 0.0 {
            return Err(self.src.err(
                &f.span(),
                format!(
                    "{what} must be a positive number of mm, got {}",
                    echo_num(v)
                ),
            ));
        }
        Ok(v)
    }

    fn position(&self, table: &str, f: &Field) -> Result<Option<[Real; 3]>, FormatError> {
        let Some(f) = f else { return Ok(None) };
        let span = f.span();
        let what = format!("`position_mm` of {table}");
        let items = match f.get_ref() {
            Value::Array(a) if a.len() == 3 => a,
            Value::Array(a) => {
                return Err(self.src.err(
                    &span,
                    format!(
                        "{what} must be an array of three numbers [x, y, z], found {} value{}",
                        a.len(),
                        if a.len() == 1 { "" } else { "s" }
                    ),
                ))
            }
            other => {
                let t = other.type_str();
                return Err(self.src.err(
                    &span,
                    format!(
                        "{what} must be an array of three numbers [x, y, z], found {} {t}",
                        article(t)
                    ),
                ));
            }
        };
        let mut out = [0.0; 3];
        for (i, (o, v)) in out.iter_mut().zip(items).enumerate() {
            *o = self.number(&format!("{what}[{i}]"), v, &span)?;
        }
        Ok(Some(out))
    }

    fn name(
        &self,
        table: &str,
        f: &Field,
        table_span: &Range<usize>,
    ) -> Result<String, FormatError> {
        let Some(f) = f else {
            return Err(self.src.err(
                table_span,
                format!("{table} has no `name` (write name = \"...\")"),
            ));
        };
        let span = f.span();
        let s = match f.get_ref() {
            Value::String(s) => s.clone(),
            other => {
                let t = other.type_str();
                return Err(self.src.err(
                    &span,
                    format!(
                        "`name` of {table} must be a string (name = \"...\"), found {} {t}",
                        article(t)
                    ),
                ));
            }
        };
        check_name(&s).map_err(|why| self.src.err(&span, format!("`name` of {table} {why}")))?;
        Ok(s)
    }
}

/// Whether a target name can be written in a data file's `target` column and read back.
fn check_name(s: &str) -> Result<(), String> {
    if s.trim().is_empty() {
        return Err("is empty".into());
    }
    if s.trim() != s {
        return Err(format!(
            "`{}` begins or ends with blanks, which a data file's `target` column cannot hold",
            echo(s)
        ));
    }
    if s.chars().any(char::is_control) {
        return Err(format!(
            "`{}` holds a control character, which a data file cannot hold",
            echo(s)
        ));
    }
    Ok(())
}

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
            let within = |v: &Option<Vec<Spanned<IgnoredAny>>>, what: &str| {
                v.as_ref()
                    .and_then(|v| v.iter().position(|t| inside(&t.span())))
                    .map(|n| format!("in {what} table {}: ", n + 1))
            };
            within(&o.nest, "[[nest]]")
                .or_else(|| within(&o.sphere, "[[sphere]]"))
                .or_else(|| within(&o.length, "[[length]]"))
                .or_else(|| {
                    o.instrument
                        .as_ref()
                        .filter(|i| inside(&i.span()))
                        .map(|_| "in [instrument]: ".to_string())
                })
        })
        .unwrap_or_default();
    let text = src.line_text(offset);
    let mut msg = format!("{context}{message} (at `{text}`)");
    if matches!(text.as_str(), "[nest]" | "[sphere]" | "[length]") {
        msg.push_str(
            "; write [[nest]], [[sphere]] and [[length]] (arrays of tables), once per item",
        );
    }
    src.err(&span, msg)
}

/// Parse an artefacts file's text; `path` is used in messages.
pub fn parse_artefacts(path: &Path, text: &str) -> Result<ArtefactsFile, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let src = Src::new(path, text);
    let raw: RawFile = toml::from_str(text).map_err(|e| toml_error(&src, &e))?;
    let r = Reader { src };
    let mut targets: Vec<Target> = Vec::new();
    let mut target_lines: Vec<usize> = Vec::new();
    let mut target_spans: Vec<Range<usize>> = Vec::new();
    // each name's target, so that a file of many targets is read in linear time
    let mut index_of: HashMap<String, usize> = HashMap::new();
    let mut add = |r: &Reader<'_>,
                   name: String,
                   name_span: Range<usize>,
                   table_span: Range<usize>,
                   kind: TargetKind,
                   position_mm: Option<[Real; 3]>|
     -> Result<(), FormatError> {
        if let Some(&i) = index_of.get(&name) {
            return Err(r.src.err(
                &name_span,
                format!(
                    "the name `{}` is already used by the {} at line {} (nests and spheres \
                     share one set of names)",
                    echo(&name),
                    kind_word(&targets[i].kind),
                    target_lines[i]
                ),
            ));
        }
        index_of.insert(name.clone(), targets.len());
        target_lines.push(r.src.line(table_span.start));
        target_spans.push(table_span);
        targets.push(Target {
            name,
            kind,
            position_mm,
        });
        Ok(())
    };
    let mut diameter_std_mm: Vec<Option<Real>> = vec![None; raw.nest.iter().flatten().count()];
    for (i, n) in raw.nest.iter().flatten().enumerate() {
        let table = format!("[[nest]] table {}", i + 1);
        let span = n.span();
        let n = n.get_ref();
        let name = r.name(&table, &n.name, &span)?;
        let table = format!("nest `{}`", echo(&name));
        let pos = r.position(&table, &n.position_mm)?;
        let name_span = n.name.as_ref().map_or(span.clone(), |f| f.span());
        add(&r, name, name_span, span, TargetKind::Nest, pos)?;
    }
    for (i, s) in raw.sphere.iter().flatten().enumerate() {
        let table = format!("[[sphere]] table {}", i + 1);
        let span = s.span();
        let s = s.get_ref();
        let name = r.name(&table, &s.name, &span)?;
        let table = format!("sphere `{}`", echo(&name));
        let diameter_mm = r.positive(&table, "diameter_mm", &s.diameter_mm, &span)?;
        diameter_std_mm.push(match &s.diameter_std_mm {
            Some(_) => Some(r.positive(&table, "diameter_std_mm", &s.diameter_std_mm, &span)?),
            None => None,
        });
        let pos = r.position(&table, &s.position_mm)?;
        let name_span = s.name.as_ref().map_or(span.clone(), |f| f.span());
        add(
            &r,
            name,
            name_span,
            span,
            TargetKind::Sphere { diameter_mm },
            pos,
        )?;
    }
    let mut lengths = Vec::new();
    let mut length_lines = Vec::new();
    for (i, l) in raw.length.iter().flatten().enumerate() {
        let table = format!("[[length]] table {}", i + 1);
        let span = l.span();
        let l = l.get_ref();
        let Some(b) = &l.between else {
            return Err(r.src.err(
                &span,
                format!("{table} has no `between` (between = [\"name1\", \"name2\"])"),
            ));
        };
        let bspan = b.span();
        let names: Vec<&str> = match b.get_ref() {
            Value::Array(a) if a.len() == 2 => a.iter().filter_map(Value::as_str).collect(),
            _ => Vec::new(),
        };
        if names.len() != 2 {
            return Err(r.src.err(
                &bspan,
                format!(
                    "`between` of {table} must name two targets (between = [\"name1\", \
                     \"name2\"]), found `{}`",
                    r.src.line_text(bspan.start)
                ),
            ));
        }
        let mut between = [0usize; 2];
        for (slot, n) in between.iter_mut().zip(&names) {
            *slot = index_of.get(*n).copied().ok_or_else(|| {
                r.src.err(
                    &bspan,
                    format!(
                        "{table}: no nest or sphere is named `{}` (the file defines: {})",
                        echo(n),
                        list_names(
                            &Artefacts {
                                targets: targets.clone(),
                                ..Artefacts::default()
                            },
                            None
                        )
                    ),
                )
            })?;
        }
        if between[0] == between[1] {
            return Err(r.src.err(
                &bspan,
                format!(
                    "{table} is between `{}` and itself: a calibrated length joins two \
                     different targets",
                    echo(names[0])
                ),
            ));
        }
        let table = format!("the length {}-{}", escape(names[0]), escape(names[1]));
        let length_mm = r.positive(&table, "length_mm", &l.length_mm, &span)?;
        let std_mm = r.positive(&table, "std_mm", &l.std_mm, &span)?;
        lengths.push(Length {
            between,
            length_mm,
            std_mm,
        });
        length_lines.push(r.src.line(span.start));
    }
    let instrument_is_base = match &raw.instrument {
        None => false,
        Some(i) => {
            let span = i.span();
            let Some(f) = &i.get_ref().frame else {
                return Err(r.src.err(
                    &span,
                    "the [instrument] table has no `frame` (frame = \"base\": the instrument \
                     frame is the arm's reference frame; leave out [instrument] when its pose \
                     is unknown)",
                ));
            };
            match f.get_ref() {
                Value::String(s) if s == INSTRUMENT_FRAME_BASE => true,
                other => {
                    let shown = match other {
                        Value::String(s) => format!("\"{}\"", echo(s)),
                        o => o.type_str().to_string(),
                    };
                    return Err(r.src.err(
                        &f.span(),
                        format!(
                            "`frame` of [instrument] must be \"base\" (the instrument frame is \
                             the arm's reference frame), found {shown}; leave out \
                             [instrument] when the instrument's pose is unknown: it is then \
                             solved for"
                        ),
                    ));
                }
            }
        }
    };
    Ok(ArtefactsFile {
        path: path.to_path_buf(),
        artefacts: Artefacts {
            targets,
            lengths,
            instrument_is_base,
        },
        target_lines,
        length_lines,
        diameter_std_mm,
    })
}

/// Read and parse an artefacts file.
pub fn read_artefacts(path: &Path) -> Result<ArtefactsFile, FormatError> {
    let text = crate::error::read_text(path)?;
    parse_artefacts(path, &text)
}

fn vec3(v: &[Real; 3]) -> String {
    format!("[{}, {}, {}]", fmt_num(v[0]), fmt_num(v[1]), fmt_num(v[2]))
}

/// Artefacts as an artefacts file; `header_comment` (any number of lines) is written first as
/// `#` comments. Reads back with [`parse_artefacts`] to the same artefacts (numbers are
/// written in their shortest round-trip form).
pub fn artefacts_to_toml(a: &Artefacts, header_comment: &str) -> String {
    artefacts_to_toml_with(a, &[], header_comment)
}

/// [`artefacts_to_toml`] with the spheres' `diameter_std_mm` (in the order of
/// [`Artefacts::targets`], as [`ArtefactsFile::diameter_std_mm`]; a missing entry or `None`
/// writes none), so that a file read and written again keeps them.
pub fn artefacts_to_toml_with(
    a: &Artefacts,
    diameter_std_mm: &[Option<Real>],
    header_comment: &str,
) -> String {
    let mut s = String::new();
    for line in header_comment.lines() {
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
    let mut first = true;
    let mut sep = |s: &mut String| {
        if !first || !s.is_empty() {
            s.push('\n');
        }
        first = false;
    };
    for kind_nest in [true, false] {
        for (i, t) in a.targets.iter().enumerate() {
            let is_nest = matches!(t.kind, TargetKind::Nest);
            if is_nest != kind_nest {
                continue;
            }
            sep(&mut s);
            let _ = writeln!(s, "[[{}]]", kind_word(&t.kind));
            let _ = writeln!(s, "name = {}", toml_string(&t.name));
            if let TargetKind::Sphere { diameter_mm } = t.kind {
                let _ = writeln!(s, "diameter_mm = {}", fmt_num(diameter_mm));
                if let Some(Some(u)) = diameter_std_mm.get(i) {
                    let _ = writeln!(s, "diameter_std_mm = {}", fmt_num(*u));
                }
            }
            if let Some(p) = &t.position_mm {
                let _ = writeln!(s, "position_mm = {}", vec3(p));
            }
        }
    }
    for l in &a.lengths {
        sep(&mut s);
        let name = |i: usize| a.targets.get(i).map_or("", |t| t.name.as_str());
        let _ = writeln!(s, "[[length]]");
        let _ = writeln!(
            s,
            "between = [{}, {}]",
            toml_string(name(l.between[0])),
            toml_string(name(l.between[1]))
        );
        let _ = writeln!(s, "length_mm = {}", fmt_num(l.length_mm));
        let _ = writeln!(s, "std_mm = {}", fmt_num(l.std_mm));
    }
    if a.instrument_is_base {
        sep(&mut s);
        let _ = writeln!(s, "[instrument]");
        let _ = writeln!(s, "frame = \"{INSTRUMENT_FRAME_BASE}\"");
    }
    s
}

/// The same artefacts with every target's position removed (the file an identification uses:
/// the centres are unknowns). Lengths and the instrument frame are kept.
pub fn without_positions(a: &Artefacts) -> Artefacts {
    let mut out = a.clone();
    for t in &mut out.targets {
        t.position_mm = None;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &str = "art.toml";

    fn good() -> &'static str {
        "# artefacts\n\
         [[nest]]\n\
         name = \"hole_0\"\n\
         position_mm = [800, 200, 100.5]\n\
         \n\
         [[nest]]\n\
         name = \"hole_1\"\n\
         \n\
         [[sphere]]\n\
         name = \"s1\"\n\
         diameter_mm = 25.0\n\
         position_mm = [900, -100, 200]\n\
         \n\
         [[length]]\n\
         between = [\"hole_0\", \"hole_1\"]\n\
         length_mm = 50.0\n\
         std_mm = 0.001\n\
         \n\
         [instrument]\n\
         frame = \"base\"\n"
    }

    fn parse(text: &str) -> Result<ArtefactsFile, FormatError> {
        parse_artefacts(Path::new(P), text)
    }

    fn err(text: &str) -> (String, Location) {
        let e = parse(text).unwrap_err();
        (e.to_string(), e.location().cloned().unwrap_or_default())
    }

    /// `good()` with line `line` (1-based) replaced by `new`.
    fn replace_line(line: usize, new: &str) -> String {
        let mut v: Vec<&str> = good().lines().collect();
        v[line - 1] = new;
        v.join("\n") + "\n"
    }

    #[test]
    fn parses_good_file() {
        let f = parse(good()).unwrap();
        let a = &f.artefacts;
        assert_eq!(a.targets.len(), 3);
        assert_eq!(a.targets[0].name, "hole_0");
        assert_eq!(a.targets[0].position_mm, Some([800.0, 200.0, 100.5]));
        assert_eq!(a.targets[1].position_mm, None);
        assert_eq!(a.targets[2].kind, TargetKind::Sphere { diameter_mm: 25.0 });
        assert_eq!(a.lengths.len(), 1);
        assert_eq!(a.lengths[0].between, [0, 1]);
        assert_eq!(a.lengths[0].std_mm, 0.001);
        assert!(a.instrument_is_base);
        assert_eq!(f.target_lines, vec![2, 6, 9]);
        assert_eq!(f.length_lines, vec![14]);
        // an empty file: no targets, the instrument pose unknown
        let e = parse("").unwrap();
        assert!(e.artefacts.targets.is_empty() && !e.artefacts.instrument_is_base);
        // a byte-order mark and CRLF
        let crlf = format!("\u{feff}{}", good().replace('\n', "\r\n"));
        assert_eq!(parse(&crlf).unwrap().artefacts, f.artefacts);
    }

    /// A sphere's `diameter_std_mm` survives a read and a write with
    /// [`artefacts_to_toml_with`] (the plain writer has none to write).
    #[test]
    fn round_trip_keeps_the_diameter_std() {
        let text = good().replace(
            "diameter_mm = 25.0\n",
            "diameter_mm = 25.0\ndiameter_std_mm = 0.0005\n",
        );
        let f = parse(&text).unwrap();
        assert_eq!(f.diameter_std_mm, vec![None, None, Some(0.0005)]);
        let back = parse(&artefacts_to_toml_with(
            &f.artefacts,
            &f.diameter_std_mm,
            "",
        ))
        .unwrap();
        assert_eq!(back.artefacts, f.artefacts);
        assert_eq!(back.diameter_std_mm, f.diameter_std_mm);
        let plain = parse(&artefacts_to_toml(&f.artefacts, "")).unwrap();
        assert_eq!(plain.diameter_std_mm, vec![None, None, None]);
    }

    #[test]
    fn round_trip() {
        let f = parse(good()).unwrap();
        let mut a = f.artefacts.clone();
        a.targets[0].position_mm = Some([1.0 / 3.0, -2e-9, 1e5]);
        a.lengths[0].length_mm = 0.1 + 0.2;
        a.targets[1].name = "quote \" and \\ µ".into();
        let text = artefacts_to_toml(&a, "written by a test\n\nsecond line");
        let back = parse(&text).unwrap();
        assert_eq!(back.artefacts, a);
        assert_eq!(
            artefacts_to_toml(&back.artefacts, "written by a test\n\nsecond line"),
            text
        );
        assert!(
            text.starts_with("# written by a test\n#\n# second line\n"),
            "{text}"
        );
        let plain = without_positions(&a);
        assert!(plain.targets.iter().all(|t| t.position_mm.is_none()));
        assert_eq!(
            parse(&artefacts_to_toml(&plain, "")).unwrap().artefacts,
            plain
        );
        let e = parse(&artefacts_to_toml(&plain, ""))
            .unwrap()
            .require_positions();
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("nest `hole_0` has no position_mm"));
        assert!(f
            .require_positions()
            .unwrap_err()
            .to_string()
            .contains("line 6"));
    }

    #[test]
    fn unknown_keys_and_tables_are_located() {
        let (e, loc) = err(&replace_line(11, "diam_mm = 25.0"));
        assert_eq!(loc.line, Some(11), "{e}");
        assert!(
            e.contains("unknown key `diam_mm`") && e.contains("[[sphere]] table 1"),
            "{e}"
        );
        let (e, loc) = err(&replace_line(20, "frame = \"base\"\nextra = 1"));
        assert_eq!(loc.line, Some(21), "{e}");
        assert!(
            e.contains("unknown key `extra`") && e.contains("[instrument]"),
            "{e}"
        );
        let (e, loc) = err("[[cone]]\nname = \"x\"\n");
        assert_eq!(loc.line, Some(1), "{e}");
        assert!(e.contains("unknown key `cone`"), "{e}");
        let (e, _) = err("[nest]\nname = \"x\"\n");
        assert!(e.contains("[[nest]]"), "{e}");
        let (e, loc) = err("[[nest]]\nname = \"x\n");
        assert_eq!(loc.line, Some(2), "{e}");
    }

    #[test]
    fn names_are_required_unique_and_usable() {
        let (e, loc) = err(&replace_line(7, "position_mm = [1, 2, 3]"));
        assert!(e.contains("[[nest]] table 2 has no `name`"), "{e}");
        assert_eq!(loc.line, Some(6));
        let (e, loc) = err(&replace_line(10, "name = \"hole_1\""));
        assert_eq!(loc.line, Some(10), "{e}");
        assert!(
            e.contains("`hole_1` is already used by the nest at line 6")
                && e.contains("share one set of names"),
            "{e}"
        );
        let (e, _) = err(&replace_line(3, "name = \"\""));
        assert!(e.contains("`name` of [[nest]] table 1 is empty"), "{e}");
        let (e, _) = err(&replace_line(3, "name = \" a\""));
        assert!(e.contains("blanks"), "{e}");
        let (e, _) = err(&replace_line(3, "name = \"a\\u001b[31m\""));
        assert!(
            e.contains("control character") && !e.contains('\u{1b}'),
            "{e}"
        );
        let (e, _) = err(&replace_line(3, "name = 3"));
        assert!(
            e.contains("must be a string") && e.contains("an integer"),
            "{e}"
        );
    }

    #[test]
    fn lengths_are_checked() {
        let (e, loc) = err(&replace_line(15, "between = [\"hole_0\", \"hole_9\"]"));
        assert_eq!(loc.line, Some(15), "{e}");
        assert!(
            e.contains("no nest or sphere is named `hole_9`")
                && e.contains("defines: hole_0, hole_1, s1"),
            "{e}"
        );
        let (e, loc) = err(&replace_line(15, "between = [\"hole_0\", \"hole_0\"]"));
        assert_eq!(loc.line, Some(15));
        assert!(e.contains("between `hole_0` and itself"), "{e}");
        let (e, _) = err(&replace_line(15, "between = [\"hole_0\"]"));
        assert!(e.contains("must name two targets"), "{e}");
        let (e, loc) = err(&replace_line(16, "length_mm = 0"));
        assert_eq!(loc.line, Some(16));
        assert!(
            e.contains("`length_mm` of the length hole_0-hole_1 must be a positive"),
            "{e}"
        );
        let (e, loc) = err(&replace_line(17, "std_mm = -0.001"));
        assert_eq!(loc.line, Some(17));
        assert!(e.contains("`std_mm`") && e.contains("positive"), "{e}");
        let (e, loc) = err(&replace_line(17, "# no std"));
        assert_eq!(loc.line, Some(14));
        assert!(e.contains("has no `std_mm`"), "{e}");
    }

    #[test]
    fn numbers_are_checked() {
        let (e, loc) = err(&replace_line(11, "diameter_mm = -25"));
        assert_eq!(loc.line, Some(11));
        assert!(
            e.contains("`diameter_mm` of sphere `s1` must be a positive"),
            "{e}"
        );
        let (e, _) = err(&replace_line(11, "diameter_mm = 0.0"));
        assert!(e.contains("positive"), "{e}");
        let (e, _) = err(&replace_line(11, "# none"));
        assert!(e.contains("sphere `s1` has no `diameter_mm`"), "{e}");
        let (e, loc) = err(&replace_line(4, "position_mm = [800, nan, 100]"));
        assert_eq!(loc.line, Some(4));
        assert!(e.contains("position_mm` of nest `hole_0`[1] is nan"), "{e}");
        let (e, _) = err(&replace_line(4, "position_mm = [800, 1e300, 100]"));
        assert!(e.contains("beyond the limit"), "{e}");
        let (e, _) = err(&replace_line(4, "position_mm = [800, 100]"));
        assert!(e.contains("three numbers") && e.contains("2 values"), "{e}");
        let (e, _) = err(&replace_line(4, "position_mm = [800, \"a\", 100]"));
        assert!(e.contains("must be a number"), "{e}");
        let (e, _) = err(&replace_line(16, "length_mm = inf"));
        assert!(e.contains("is inf"), "{e}");
    }

    #[test]
    fn instrument_frame() {
        let (e, loc) = err(&replace_line(20, "frame = \"tracker\""));
        assert_eq!(loc.line, Some(20));
        assert!(
            e.contains("must be \"base\"") && e.contains("\"tracker\""),
            "{e}"
        );
        let (e, loc) = err(&replace_line(20, ""));
        assert_eq!(loc.line, Some(19));
        assert!(e.contains("has no `frame`"), "{e}");
        let f = parse(&replace_line(19, "")).unwrap_err();
        // `frame` outside a table is an unknown top-level key
        assert!(f.to_string().contains("unknown key `frame`"), "{f}");
    }
}
