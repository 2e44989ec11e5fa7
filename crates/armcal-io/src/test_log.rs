//! Test logs (CSV) of the ISO 10360-12 and ASME B89.4.22 tests, the test specification
//! (TOML) and the figures as JSON.
//!
//! A log is `test,position,articulation,target,theta1_deg..thetaN_deg` (`#` comments allowed):
//!
//! * `test`: `p_size`, `l_dia`, `e_uni`, `spat`, `effective_diameter` or `volumetric`;
//! * `position`: the artefact's placement in the volume (a whole number; empty: 1);
//! * `articulation`: the posture family (`l_dia`) or the repeat (`e_uni`, `volumetric`), a
//!   whole number (empty: 1); other tests ignore it;
//! * `target`: a nest or sphere of the artefacts file (`e_uni`, `volumetric`: the end of the
//!   length that row measures);
//! * the encoder angles, degrees, by the joint-angle rule ([`crate::poses::JointRangeCheck`]:
//!   beyond a joint's declared range accepted and noted in [`TestLog::range_notes`], beyond one
//!   turn refused).
//!
//! A specification is a TOML table of limits, mm: `p_form_mm = 0.02`, any of
//! [`armcal::standards::FIGURE_NAMES`], and optionally a `[certificate]` table of text fields
//! for the report ([`CERTIFICATE_FIELDS`]). Each figure is decided by ISO 14253-1's default
//! rule with its expanded uncertainty ([`armcal::standards::uncertainty`]): pass, fail or not
//! decidable.
//!
//! An optional `[uncertainty]` table states the arm's noise for logs that cannot measure it
//! (no repeated seatings in one posture): `probing_mm` (one ball centre, one standard
//! deviation per axis) and `encoder_arcsec` (per joint), both 0 when absent
//! ([`UNCERTAINTY_FIELDS`]).

use crate::artefacts::ArtefactsFile;
use crate::error::{echo, echo_num, escape_path, FormatError, Location};
use crate::machine_toml::{article, toml_message, Src};
use crate::poses::{angle_columns, angle_indices, JointRangeCheck, RangeNote};
use crate::table::{fmt_f64, CsvOut, Table};
use armcal::conventions::{deg_to_rad, rad_to_deg, Real};
use armcal::identify::Artefacts;
use armcal::machine::Machine;
use armcal::standards::uncertainty::{
    decide, noise_summary, uncertainties, Decision, FigureUncertainty, StatedNoise, COVERAGE_K,
    DECISION_RULE,
};
use armcal::standards::{
    evaluate, Figures, StandardsError, Suite, TestKind, TestRow, FIGURE_NAMES,
};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

/// A test log as read: the rows and the 1-based line of each.
#[derive(Debug, Clone, PartialEq)]
pub struct TestLog {
    /// The rows, in file order.
    pub rows: Vec<TestRow>,
    /// The line of each row.
    pub lines: Vec<usize>,
    /// The joints recorded beyond their declared range (accepted), one per joint.
    pub range_notes: Vec<RangeNote>,
}

impl TestLog {
    /// Rows per test.
    pub fn count(&self, k: TestKind) -> usize {
        self.rows.iter().filter(|r| r.test == k).count()
    }
}

/// Read a test log for machine `m` and artefacts `a`.
///
/// # Errors
/// [`FormatError`] naming the file, line and column of the first bad field.
pub fn read_test_log(path: &Path, m: &Machine, a: &ArtefactsFile) -> Result<TestLog, FormatError> {
    parse_test_log(&Table::read(path)?, m, a)
}

fn whole(t: &Table, r: &crate::table::Record, c: usize) -> Result<u32, FormatError> {
    let s = t.text(r, c);
    if s.is_empty() {
        return Ok(1);
    }
    s.parse::<u32>().map_err(|_| {
        FormatError::invalid(
            t.location(r, c),
            format!("`{}` is not a whole number (0 to {})", echo(s), u32::MAX),
        )
    })
}

/// Parse a test log from a table.
///
/// # Errors
/// As [`read_test_log`].
pub fn parse_test_log(t: &Table, m: &Machine, a: &ArtefactsFile) -> Result<TestLog, FormatError> {
    let ck = t.column("test")?;
    let cp = t.column("position")?;
    let ca = t.column("articulation")?;
    let ct = t.column("target")?;
    let angles = angle_indices(t, m.dof())?;
    let mut log = TestLog {
        rows: Vec::with_capacity(t.records().len()),
        lines: Vec::with_capacity(t.records().len()),
        range_notes: Vec::new(),
    };
    let mut ranges = JointRangeCheck::new(t.path(), m);
    let codes = TestKind::ALL.map(TestKind::code).join(", ");
    for r in t.records() {
        let code = t.text(r, ck);
        let test = TestKind::from_code(code).ok_or_else(|| {
            FormatError::invalid(
                t.location(r, ck),
                format!("unknown test `{}` (expected one of {codes})", echo(code)),
            )
        })?;
        let position = whole(t, r, cp)?;
        let articulation = whole(t, r, ca)?;
        let name = t.text(r, ct);
        let target = a.artefacts.target_index(name).ok_or_else(|| {
            FormatError::invalid(
                t.location(r, ct),
                format!(
                    "unknown target `{}` (the artefacts file {} defines: {})",
                    echo(name),
                    escape_path(&a.path),
                    a.names_for_message(None)
                ),
            )
        })?;
        let deg: Vec<Real> = angles
            .iter()
            .map(|c| t.number(r, *c))
            .collect::<Result<_, _>>()?;
        ranges.row(&deg, r.line)?;
        log.rows.push(TestRow {
            test,
            position,
            articulation,
            target,
            joints_rad: deg.iter().map(|d| deg_to_rad(*d)).collect(),
        });
        log.lines.push(r.line);
    }
    if log.rows.is_empty() {
        return Err(FormatError::invalid(
            Location::file(t.path()).at_line(t.header_line()),
            "the file has a header but no rows",
        ));
    }
    log.range_notes = ranges.notes();
    Ok(log)
}

/// The rows of `log` that belong to `suite`'s tests (the others are not used).
///
/// # Errors
/// [`FormatError::Invalid`] at `path` when there is none: the log holds only other tests.
pub fn suite_rows(log: &TestLog, path: &Path, suite: Suite) -> Result<usize, FormatError> {
    let tests = suite.tests();
    let used: usize = tests.iter().map(|k| log.count(*k)).sum();
    if used == 0 {
        return Err(FormatError::invalid(
            Location::file(path),
            format!(
                "no rows of the {} tests ({})",
                suite.code(),
                tests
                    .iter()
                    .map(|k| k.code())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(used)
}

/// A suite's tests could not be evaluated from a log: which, and why (the source).
#[derive(Debug, thiserror::Error)]
#[error("{context}")]
pub struct EvaluateError {
    /// `cannot evaluate the SUITE tests of LOG with machine `NAME``.
    pub context: String,
    /// Why.
    #[source]
    pub source: StandardsError,
}

/// The figures of `suite`'s tests from the log `log` (read from `path`) with machine `m`:
/// [`suite_rows`] then [`armcal::standards::evaluate`], the error naming the suite, the log and
/// the machine (`armcal test` and the Python package's `standards_test`).
///
/// # Errors
/// [`EvaluateError`] when the rows do not make the tests or a fit fails.
pub fn evaluate_log(
    m: &Machine,
    a: &ArtefactsFile,
    log: &TestLog,
    path: &Path,
    suite: Suite,
) -> Result<Figures, EvaluateError> {
    evaluate(m, &a.artefacts, &log.rows, &suite.tests()).map_err(|source| EvaluateError {
        context: format!(
            "cannot evaluate the {} tests of {} with machine `{}`",
            suite.code(),
            escape_path(path),
            crate::error::escape(m.name())
        ),
        source,
    })
}

/// A test log as CSV: a `#` comment header, then the columns of the module documentation,
/// angles in shortest round-trip form.
///
/// # Errors
/// [`FormatError::Invalid`] (at `path`) for a row of another joint count than the first or
/// a target the artefacts do not have.
pub fn test_log_to_csv(
    path: &Path,
    rows: &[TestRow],
    a: &Artefacts,
    comment: &str,
) -> Result<Vec<u8>, FormatError> {
    let dof = rows.first().map_or(0, |r| r.joints_rad.len());
    let angles = angle_columns(dof);
    let mut header: Vec<&str> = vec!["test", "position", "articulation", "target"];
    header.extend(angles.iter().map(String::as_str));
    let mut w = CsvOut::default();
    w.comment(comment);
    w.row_str(header);
    let bad = |msg: String| FormatError::invalid(Location::file(path), msg);
    for (i, r) in rows.iter().enumerate() {
        if r.joints_rad.len() != dof {
            return Err(bad(format!(
                "row {}: {} joint angles, the first row has {dof}",
                i + 1,
                r.joints_rad.len()
            )));
        }
        let name = a
            .targets
            .get(r.target)
            .map(|t| t.name.clone())
            .ok_or_else(|| {
                bad(format!(
                    "row {}: target {} is not in the artefacts",
                    i + 1,
                    r.target
                ))
            })?;
        let mut row = vec![
            r.test.code().to_string(),
            r.position.to_string(),
            r.articulation.to_string(),
            name,
        ];
        row.extend(r.joints_rad.iter().map(|q| fmt_f64(rad_to_deg(*q))));
        w.row_str(row.iter().map(String::as_str));
    }
    Ok(w.into_bytes())
}

/// The keys a spec's `[certificate]` table may hold (text, shown on the report's
/// certificate page); `simulated = true` marks the test data as simulated.
pub const CERTIFICATE_FIELDS: [&str; 13] = [
    "laboratory",
    "certificate_number",
    "customer",
    "arm_model",
    "arm_serial",
    "probe",
    "operator",
    "date",
    "place",
    "temperature_c",
    "artefacts",
    "approved_by",
    "simulated",
];

/// The keys a spec's `[uncertainty]` table may hold: the arm's stated noise.
pub const UNCERTAINTY_FIELDS: [&str; 2] = ["probing_mm", "encoder_arcsec"];

/// Longest text of a certificate field, characters.
pub const MAX_CERTIFICATE_TEXT: usize = 200;

/// Limits per figure, mm, and the certificate's fields.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Spec {
    /// Figure name (`p_form_mm`, ...) to its limit, mm.
    pub limits: BTreeMap<String, Real>,
    /// The `[certificate]` table's fields, by key (as text).
    pub certificate: BTreeMap<String, String>,
    /// The `[uncertainty]` table: the arm's stated noise (`None`: no table).
    pub noise: Option<StatedNoise>,
}

impl Spec {
    /// Whether a figure passes `|figure| <= limit`, uncertainty not counted (`None`: no
    /// limit given).
    pub fn passes(&self, figure: &str, value: Real) -> Option<bool> {
        self.limits.get(figure).map(|l| value.abs() <= *l)
    }

    /// The ISO 14253-1 decision of a figure with standard uncertainty `u_mm` (`None`: no
    /// limit given).
    pub fn decision(&self, figure: &str, value: Real, u_mm: Real) -> Option<Decision> {
        self.limits.get(figure).map(|l| decide(value, u_mm, *l))
    }
}

/// The byte range of key `key` inside a table of the spec (`table`: the table's span), for
/// an error at the key's own line and column (the `toml` crate keeps no spans inside a table
/// read as a value); the table's span where the key is not found as written.
fn key_in(text: &str, table: &std::ops::Range<usize>, key: &str) -> std::ops::Range<usize> {
    let Some(body) = text.get(table.clone()) else {
        return table.clone();
    };
    let mut at = 0;
    for line in body.split_inclusive('\n') {
        let lead = line.len() - line.trim_start().len();
        let rest = &line[lead..];
        for quoted in [key.to_string(), format!("\"{key}\"")] {
            if let Some(after) = rest.strip_prefix(&quoted) {
                if after.trim_start().starts_with('=') {
                    let start = table.start + at + lead;
                    return start..start + quoted.len();
                }
            }
        }
        at += line.len();
    }
    table.clone()
}

/// Parse a specification.
///
/// # Errors
/// [`FormatError::Invalid`] for TOML syntax, an unknown key, or a limit that is not a finite
/// number > 0; each names the file, line and column (of the key, or of the bad value).
///
/// ```
/// use armcal_io::test_log::parse_spec;
/// let text = "# limits\n\np_size_mm = 0.01\np_form_mm = -1\n";
/// let e = parse_spec(std::path::Path::new("spec.toml"), text).unwrap_err();
/// assert!(e.to_string().starts_with("spec.toml, line 4, column 13: "), "{e}");
/// ```
pub fn parse_spec(path: &Path, text: &str) -> Result<Spec, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let src = Src::new(path, text);
    let table: BTreeMap<Spanned<String>, Spanned<toml::Value>> =
        toml::from_str(text).map_err(|e: toml::de::Error| match toml_message(&src, &e) {
            Ok((message, span)) => src.err(&span, message),
            Err(located) => located,
        })?;
    let mut spec = Spec::default();
    for (k, v) in table {
        if k.get_ref() == "uncertainty" {
            let span = v.span();
            let toml::Value::Table(c) = v.into_inner() else {
                return Err(src.err(&span, "`uncertainty` must be a table ([uncertainty])"));
            };
            let mut n = StatedNoise::default();
            for (ck, cv) in c {
                let x = match cv {
                    toml::Value::Float(f) => f,
                    toml::Value::Integer(i) => i as Real,
                    _ => Real::NAN,
                };
                let checked = match ck.as_str() {
                    "probing_mm" => crate::limits::check_instrument_noise_mm(x),
                    "encoder_arcsec" => crate::limits::check_encoder_noise_arcsec(x),
                    _ => {
                        return Err(src.err(
                            &key_in(text, &span, &ck),
                            format!(
                                "unknown [uncertainty] field `{}` (expected any of {})",
                                echo(&ck),
                                UNCERTAINTY_FIELDS.join(", ")
                            ),
                        ))
                    }
                }
                .map_err(|m| {
                    src.err(
                        &key_in(text, &span, &ck),
                        format!("[uncertainty] `{}`: {m}", echo(&ck)),
                    )
                })?;
                if ck == "probing_mm" {
                    n.probing_mm = checked;
                } else {
                    n.encoder_arcsec = checked;
                }
            }
            spec.noise = Some(n);
            continue;
        }
        if k.get_ref() == "certificate" {
            let span = v.span();
            let toml::Value::Table(c) = v.into_inner() else {
                return Err(src.err(&span, "`certificate` must be a table ([certificate])"));
            };
            let spec_text = text;
            for (ck, cv) in c {
                let at = key_in(spec_text, &span, &ck);
                if !CERTIFICATE_FIELDS.contains(&ck.as_str()) {
                    return Err(src.err(
                        &at,
                        format!(
                            "unknown [certificate] field `{}` (expected any of {})",
                            echo(&ck),
                            CERTIFICATE_FIELDS.join(", ")
                        ),
                    ));
                }
                let text = match cv {
                    toml::Value::String(t) => t,
                    toml::Value::Boolean(b) => b.to_string(),
                    toml::Value::Integer(i) => i.to_string(),
                    toml::Value::Float(f) if f.is_finite() && f.abs() < 1e6 => f.to_string(),
                    _ => {
                        return Err(
                            src.err(&at, format!("[certificate] `{}` must be text", echo(&ck)))
                        )
                    }
                };
                if text.chars().count() > MAX_CERTIFICATE_TEXT || text.chars().any(char::is_control)
                {
                    return Err(src.err(
                        &at,
                        format!(
                            "[certificate] `{}` must be one line of at most \
                             {MAX_CERTIFICATE_TEXT} characters",
                            echo(&ck)
                        ),
                    ));
                }
                spec.certificate.insert(ck, text);
            }
            continue;
        }
        if !FIGURE_NAMES.contains(&k.get_ref().as_str()) {
            return Err(src.err(
                &k.span(),
                format!(
                    "unknown figure `{}` (expected any of {})",
                    echo(k.get_ref()),
                    FIGURE_NAMES.join(", ")
                ),
            ));
        }
        let span = v.span();
        let (x, shown) = match v.into_inner() {
            toml::Value::Float(f) => (f, echo_num(f)),
            toml::Value::Integer(i) => (i as Real, i.to_string()),
            other => (
                Real::NAN,
                format!("{} {}", article(other.type_str()), other.type_str()),
            ),
        };
        if !(x.is_finite() && x > 0.0) {
            return Err(src.err(
                &span,
                format!(
                    "`{}` must be a number of mm > 0, found {shown}",
                    echo(k.get_ref())
                ),
            ));
        }
        spec.limits.insert(k.into_inner(), x);
    }
    Ok(spec)
}

/// Read a specification.
///
/// # Errors
/// As [`parse_spec`], and reading the file.
pub fn read_spec(path: &Path) -> Result<Spec, FormatError> {
    let text = crate::error::read_text(path)?;
    parse_spec(path, &text)
}

/// Every number a figures JSON will hold, for a finiteness check before writing.
pub fn figure_values(f: &Figures) -> Vec<Real> {
    let mut v: Vec<Real> = f.headline().iter().map(|(_, x)| *x).collect();
    if let Some(r) = &f.p_size {
        v.extend(
            r.positions
                .iter()
                .flat_map(|p| [p.size_error_mm, p.form_mm]),
        );
    }
    if let Some(r) = &f.l_dia {
        v.extend(
            r.positions
                .iter()
                .flat_map(|p| [p.l_dia_mm, p.xyz_range_mm]),
        );
    }
    for m in f.e_uni.iter().flat_map(|r| &r.measurements) {
        v.extend([m.measured_mm, m.error_mm]);
    }
    if let Some(r) = &f.spat {
        v.extend(r.positions.iter().flat_map(|p| [p.max_mm, p.two_sigma_mm]));
        v.extend(r.positions.iter().flat_map(|p| p.per_coordinate_mm));
        v.extend(
            r.positions
                .iter()
                .flat_map(|p| p.two_sigma_per_coordinate_mm),
        );
    }
    if let Some(r) = &f.effective_diameter {
        v.extend(
            r.positions
                .iter()
                .flat_map(|p| [p.effective_diameter_mm, p.form_mm]),
        );
    }
    for m in f.volumetric.iter().flat_map(|r| &r.measurements) {
        v.extend([m.measured_mm, m.error_mm]);
    }
    v
}

/// The figures as JSON: one top-level key per figure with data (mm), `per_position` details,
/// `spec` with limit and pass/fail per figure when a spec is given, and `machine`, `suite`
/// (the spheres' calibration uncertainties not known: [`figures_to_json_u`]).
pub fn figures_to_json(
    f: &Figures,
    a: &Artefacts,
    machine: &str,
    suite: &str,
    spec: Option<&Spec>,
) -> Value {
    figures_to_json_u(f, a, &[], machine, suite, spec)
}

/// Each headline figure's standard uncertainty (`sphere_diameter_std_mm`: per target, the
/// artefacts file's [`ArtefactsFile::diameter_std_mm`]; the spec's stated noise, if any).
pub fn figure_uncertainties(
    f: &Figures,
    a: &Artefacts,
    sphere_diameter_std_mm: &[Option<Real>],
    spec: Option<&Spec>,
) -> BTreeMap<&'static str, FigureUncertainty> {
    uncertainties(
        f,
        a,
        sphere_diameter_std_mm,
        spec.and_then(|s| s.noise.as_ref()),
    )
}

/// How the arm's noise in the uncertainties was found, in words (the log's repeated
/// seatings, the spec's `[uncertainty]`, or neither).
pub fn figure_noise_summary(f: &Figures, spec: Option<&Spec>) -> String {
    noise_summary(f, spec.and_then(|s| s.noise.as_ref()))
}

/// As [`figures_to_json`], with the spheres' calibration uncertainties: besides the figures,
/// `uncertainty` (per figure `u_mm`, `expanded_mm`, `k`, `basis`), `decision_rule`, and in
/// `spec` per figure `limit_mm`, `decision` (`pass`, `fail`, `not decidable`) and `pass`
/// (the decision is `pass`); the spec's `[certificate]` as `certificate`; and
/// `limits_not_measured`, the figures of `suite` the spec limits but the log has no data for.
pub fn figures_to_json_u(
    f: &Figures,
    a: &Artefacts,
    sphere_diameter_std_mm: &[Option<Real>],
    machine: &str,
    suite: &str,
    spec: Option<&Spec>,
) -> Value {
    let name = |t: usize| a.targets.get(t).map_or(String::new(), |t| t.name.clone());
    let lname = |l: usize| {
        a.lengths.get(l).map_or(String::new(), |l| {
            format!("{}-{}", name(l.between[0]), name(l.between[1]))
        })
    };
    let mut out = serde_json::Map::new();
    out.insert("machine".into(), json!(machine));
    out.insert("suite".into(), json!(suite));
    for (k, v) in f.headline() {
        out.insert(k.into(), json!(v));
    }
    let mut per = serde_json::Map::new();
    if let Some(r) = &f.p_size {
        per.insert(
            "p_size".into(),
            json!(r
                .positions
                .iter()
                .map(|p| json!({
                "position": p.position, "target": name(p.target), "points": p.points,
                "size_error_mm": p.size_error_mm, "form_mm": p.form_mm}))
                .collect::<Vec<_>>()),
        );
    }
    if let Some(r) = &f.l_dia {
        per.insert(
            "l_dia".into(),
            json!(r
                .positions
                .iter()
                .map(|p| json!({
                "position": p.position, "target": name(p.target),
                "articulations": p.articulations, "l_dia_mm": p.l_dia_mm,
                "xyz_range_mm": p.xyz_range_mm, "centres_mm": p.centres_mm}))
                .collect::<Vec<_>>()),
        );
    }
    let lengths = |ms: &[armcal::standards::LengthMeasurement]| {
        json!(ms
            .iter()
            .map(|m| json!({
            "position": m.position, "repeat": m.repeat, "length": lname(m.length),
            "measured_mm": m.measured_mm, "calibrated_mm": m.calibrated_mm,
            "error_mm": m.error_mm}))
            .collect::<Vec<_>>())
    };
    if let Some(r) = &f.e_uni {
        per.insert("e_uni".into(), lengths(&r.measurements));
    }
    if let Some(r) = &f.spat {
        per.insert(
            "spat".into(),
            json!(r
                .positions
                .iter()
                .map(|p| json!({
                "position": p.position, "target": name(p.target), "points": p.points,
                "max_mm": p.max_mm, "two_sigma_mm": p.two_sigma_mm,
                "per_coordinate_mm": p.per_coordinate_mm,
                "two_sigma_per_coordinate_mm": p.two_sigma_per_coordinate_mm,
                "worst_row": p.worst_row}))
                .collect::<Vec<_>>()),
        );
    }
    if let Some(r) = &f.effective_diameter {
        per.insert(
            "effective_diameter".into(),
            json!(r
                .positions
                .iter()
                .map(|p| json!({
                "position": p.position, "target": name(p.target), "points": p.points,
                "effective_diameter_mm": p.effective_diameter_mm,
                "deviation_mm": p.deviation_mm, "form_mm": p.form_mm}))
                .collect::<Vec<_>>()),
        );
    }
    if let Some(r) = &f.volumetric {
        per.insert("volumetric".into(), lengths(&r.measurements));
    }
    out.insert("per_position".into(), Value::Object(per));
    let us = figure_uncertainties(f, a, sphere_diameter_std_mm, spec);
    let mut uj = serde_json::Map::new();
    for (k, u) in &us {
        uj.insert(
            (*k).into(),
            json!({"u_mm": u.u_mm, "expanded_mm": COVERAGE_K * u.u_mm, "k": COVERAGE_K,
                   "basis": u.basis}),
        );
    }
    out.insert("uncertainty".into(), Value::Object(uj));
    out.insert("noise_basis".into(), json!(figure_noise_summary(f, spec)));
    out.insert("decision_rule".into(), json!(DECISION_RULE));
    if let Some(s) = spec {
        let mut sp = serde_json::Map::new();
        for (k, v) in f.headline() {
            let u = us.get(k).map_or(0.0, |u| u.u_mm);
            if let (Some(l), Some(d)) = (s.limits.get(k), s.decision(k, v, u)) {
                sp.insert(
                    k.into(),
                    json!({"limit_mm": l, "decision": d.word(), "pass": d == Decision::Pass}),
                );
            }
        }
        out.insert("spec".into(), Value::Object(sp));
        out.insert(
            "limits_not_measured".into(),
            json!(limits_not_measured(f, s, suite)),
        );
        if !s.certificate.is_empty() {
            out.insert("certificate".into(), json!(s.certificate));
        }
    }
    Value::Object(out)
}

/// The figures of `suite` (its code) that `spec` gives a limit for but `f` has no value of
/// (the log has no rows of their test).
pub fn limits_not_measured(f: &Figures, spec: &Spec, suite: &str) -> Vec<String> {
    let have: Vec<&str> = f.headline().iter().map(|(k, _)| *k).collect();
    spec.limits
        .keys()
        .filter(|k| {
            armcal::standards::figure_test(k).is_some_and(|t| t.suite().code() == suite)
                && !have.contains(&k.as_str())
        })
        .cloned()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artefacts::parse_artefacts;
    use crate::machine_toml::read_machine;
    use std::path::PathBuf;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    fn setup() -> (Machine, ArtefactsFile) {
        let m = read_machine(&root().join("machines/arm7-2.5m.toml")).expect("machine");
        let a = parse_artefacts(
            Path::new("a.toml"),
            "[[nest]]\nname = \"n0\"\n[[nest]]\nname = \"n1\"\n[[sphere]]\nname = \"s\"\n\
             diameter_mm = 25.0\n[[length]]\nbetween = [\"n0\", \"n1\"]\nlength_mm = 600.0\nstd_mm = 0.001\n",
        )
        .expect("artefacts");
        (m, a)
    }

    fn parse(text: &str) -> Result<TestLog, FormatError> {
        let (m, a) = setup();
        parse_test_log(&Table::parse(Path::new("log.csv"), text)?, &m, &a)
    }

    const HEAD: &str = "test,position,articulation,target,theta1_deg,theta2_deg,theta3_deg,\
                        theta4_deg,theta5_deg,theta6_deg,theta7_deg\n";

    #[test]
    fn round_trip_and_located_errors() {
        let (_, a) = setup();
        let text = format!("{HEAD}spat,2,,n1,1,2,3,4,5,6,7\ne_uni,1,3,s,0,0,0,0,0,0,0\n");
        let log = parse(&text).expect("parses");
        assert_eq!(log.rows.len(), 2);
        assert_eq!(log.rows[0].test, TestKind::Spat);
        assert_eq!((log.rows[0].position, log.rows[0].articulation), (2, 1));
        assert_eq!(log.rows[1].target, 2);
        assert_eq!(log.lines, vec![2, 3]);
        let csv = test_log_to_csv(Path::new("o.csv"), &log.rows, &a.artefacts, "c").unwrap();
        let back = parse(std::str::from_utf8(&csv).unwrap()).expect("round trip");
        assert_eq!(back.rows.len(), 2);
        for (x, y) in back.rows.iter().zip(&log.rows) {
            assert_eq!(
                (x.test, x.position, x.target),
                (y.test, y.position, y.target)
            );
            for (p, q) in x.joints_rad.iter().zip(&y.joints_rad) {
                assert!((p - q).abs() < 1e-15);
            }
        }
        let e = parse(&format!("{HEAD}p_sise,1,1,s,0,0,0,0,0,0,0\n")).unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("log.csv") && s.contains("line 2") && s.contains("unknown test `p_sise`"),
            "{s}"
        );
        let e = parse(&format!("{HEAD}spat,1,1,nope,0,0,0,0,0,0,0\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown target `nope`") && e.contains("n0"),
            "{e}"
        );
        let e = parse(&format!("{HEAD}spat,-1,1,n0,0,0,0,0,0,0,0\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("position") && e.contains("not a whole number"),
            "{e}"
        );
        let e = parse(&format!("{HEAD}spat,1,1,n0,0,0,0,0,0,0,500\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("theta7_deg") && e.contains("outside the range"),
            "{e}"
        );
        assert!(parse(HEAD).unwrap_err().to_string().contains("no rows"));
        // beyond joint 2's declared +-100 deg: accepted, noted once with the file's span
        let log = parse(&format!(
            "{HEAD}spat,1,1,n0,0,130,0,0,0,0,0\nspat,1,2,n0,0,-5,0,0,0,0,0\n\
             spat,1,3,n0,0,101,0,0,0,0,0\n"
        ))
        .expect("accepted");
        let n: Vec<(usize, f64, f64)> = log
            .range_notes
            .iter()
            .map(|n| (n.joint, n.min_deg, n.max_deg))
            .collect();
        assert_eq!(n, vec![(2, -5.0, 130.0)]);
        assert!(log.range_notes[0]
            .to_string()
            .starts_with("log.csv: joint 2 recorded -5.00..130.00 deg, beyond its declared range [-100, 100] deg"));
    }

    #[test]
    fn a_log_of_the_other_suite_only() {
        let text = format!("{HEAD}spat,1,1,n0,1,2,3,4,5,6,7\n");
        let log = parse(&text).expect("parses");
        let p = Path::new("log.csv");
        for k in Suite::ALL {
            assert_eq!(Suite::from_code(k.code()), Some(k));
        }
        assert_eq!(Suite::from_code("iso10360-2"), None);
        assert_eq!(suite_rows(&log, p, Suite::B89_4_22).expect("b89 rows"), 1);
        let e = suite_rows(&log, p, Suite::Iso10360_12)
            .expect_err("no ISO rows")
            .to_string();
        assert_eq!(
            e,
            "log.csv: no rows of the iso10360-12 tests (p_size, l_dia, e_uni)"
        );
        // one spat row makes no statistic: the error names suite, log and machine
        let (m, a) = setup();
        let e = evaluate_log(&m, &a, &log, p, Suite::B89_4_22).expect_err("one row");
        assert!(
            e.to_string()
                .starts_with("cannot evaluate the b89.4.22 tests of log.csv"),
            "{e}"
        );
    }

    /// A field of `[certificate]` or `[uncertainty]` is named at its own line and column,
    /// not at its table's (issue 19, class 1).
    #[test]
    fn table_fields_are_named_at_their_own_line() {
        let text = "p_form_mm = 0.02\n\n[certificate]\ncustomer = \"ACME\"\n  colour = \"red\"\n";
        let e = parse_spec(Path::new("s.toml"), text)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.toml, line 5, column 3: "), "{e}");
        assert!(e.contains("unknown [certificate] field `colour`"), "{e}");
        let text = "[uncertainty]\nencoder_arcsec = 1\nprobing_mm = -1\n";
        let e = parse_spec(Path::new("s.toml"), text)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.toml, line 3, column 1: "), "{e}");
    }

    #[test]
    fn spec_limits() {
        let s = parse_spec(Path::new("s.toml"), "p_form_mm = 0.02\ne_uni_mm = 1\n").unwrap();
        assert_eq!(s.passes("p_form_mm", -0.019), Some(true));
        assert_eq!(s.passes("e_uni_mm", -1.5), Some(false));
        assert_eq!(s.passes("l_dia_mm", 9.0), None);
        let e = parse_spec(Path::new("s.toml"), "p_forn_mm = 0.02")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown figure `p_forn_mm`"), "{e}");
        assert!(parse_spec(Path::new("s.toml"), "p_form_mm = -1").is_err());
        assert!(parse_spec(Path::new("s.toml"), "p_form_mm = \"x\"").is_err());
        // the arm's stated noise (issue 21)
        let s = parse_spec(
            Path::new("s.toml"),
            "p_form_mm = 0.02\n[uncertainty]\nprobing_mm = 0.002\nencoder_arcsec = 1\n",
        )
        .expect("spec");
        assert_eq!(
            s.noise,
            Some(StatedNoise {
                probing_mm: 0.002,
                encoder_arcsec: 1.0
            })
        );
        assert_eq!(parse_spec(Path::new("s.toml"), "").unwrap().noise, None);
        let e = parse_spec(Path::new("s.toml"), "[uncertainty]\nprobing = 0.002\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown [uncertainty] field `probing`") && e.contains("probing_mm"),
            "{e}"
        );
        let e = parse_spec(
            Path::new("s.toml"),
            "\n[uncertainty]\nencoder_arcsec = -1\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            // the key's own line (3), not its table's (2)
            e.starts_with("s.toml, line 3, column 1")
                && e.contains("`encoder_arcsec`")
                && e.contains(">= 0"),
            "{e}"
        );
    }
}
