//! A self-contained HTML report of an identification and the standards' figures: inline SVG
//! plots (the `plotters` crate's SVG backend), no scripts, no network. The document is
//! well-formed XML (XHTML), so tests can parse it.
//!
//! Sections: what was calibrated and from which data; the parameters grouped (links, probe,
//! base; the targets' fitted positions apart) with plots of the changes, named on the axis,
//! and their 2-sigma bars, small changes in um or arcsec; what the data cannot
//! see, in words; the singular values on a log scale; residuals per target (table and bars),
//! every row's residual in order with the worst marked, and the worst rows by file and line;
//! the standards' figures of every `armcal test` JSON given, side by side, with the spec's
//! limit and a bar plot; with the summary of the design the data came from (`armcal
//! report --design`), what it predicted and its curve. Angles are shown in degrees,
//! lengths in mm, each parameter named with its unit (`dalpha_3 (deg)`); the report's
//! date, the result file's date and every input file with what it holds head the report.

use crate::design_summary::DesignSummary;
use crate::ident_result::IdentResult;
use plotters::prelude::*;
use serde_json::Value;

/// Escape text for HTML/XML.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c if c.is_control() && c != '\n' => o.push_str(&format!("&#{};", c as u32)),
            c => o.push(c),
        }
    }
    o
}

/// The joint angles of the identification data, for the coverage histograms.
pub struct Coverage {
    /// The data files, for the caption.
    pub files: Vec<String>,
    /// Per joint: its range, deg, and every row's angle, deg.
    pub joints: Vec<((f64, f64), Vec<f64>)>,
}

/// When and from which files the report was made.
#[derive(Debug, Clone, Default)]
pub struct ReportMeta {
    /// When the report was written, UTC (`YYYY-MM-DD hh:mm:ss UTC`).
    pub written_utc: String,
    /// When the result file was last modified (the calibration's date), UTC, if known.
    pub result_modified_utc: Option<String>,
    /// Every input file: its role (`--result`, `--test`, `--data`), its name, and what it
    /// holds (e.g. `150 rows`).
    pub inputs: Vec<(String, String, String)>,
}

/// `YYYY-MM-DD hh:mm:ss UTC` of seconds since the Unix epoch (proleptic Gregorian calendar;
/// Howard Hinnant's `civil_from_days`).
pub fn utc_date_time(unix_s: i64) -> String {
    let days = unix_s.div_euclid(86_400);
    let secs = unix_s.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60
    )
}

/// A parameter's name for people: the unit suffix off, the unit in brackets (angles in
/// degrees): `b_2_mm` -> `b_2 (mm)`, `dalpha_3_rad` -> `dalpha_3 (deg)`.
pub fn display_name(name: &str, is_angle: bool) -> String {
    let base = name
        .strip_suffix("_rad")
        .or_else(|| name.strip_suffix("_mm"))
        .unwrap_or(name);
    format!("{base} ({})", if is_angle { "deg" } else { "mm" })
}

/// One `armcal test` JSON for the report: a label (its file) and the document.
pub struct TestDoc {
    /// The label (file name).
    pub label: String,
    /// The JSON `armcal test --json` wrote.
    pub json: Value,
}

fn plot_err<E: std::fmt::Debug>(e: E) -> String {
    format!("cannot draw a plot: {e:?}")
}

/// Largest magnitude of a length (mm) a report reads and plots: [`crate::limits::MAX_LENGTH_MM`]
/// (a change or an uncertainty of 1e308 mm is not a result armcal writes, and an axis that
/// wide makes the plotting library's tick search run for ever).
pub const MAX_REPORTED_MM: f64 = crate::limits::MAX_LENGTH_MM;
/// Largest magnitude of an angle (deg) a report reads and plots: one full turn.
pub const MAX_REPORTED_DEG: f64 = 360.0;
/// Most points a per-row plot draws; more rows are aggregated into this many columns (each
/// the range of its rows), and the caption says so.
pub const MAX_PLOTTED_ROWS: usize = 2000;

/// A plot axis' half range: finite, positive and bounded whatever the data.
fn bounded_axis(lim: f64) -> f64 {
    if lim.is_finite() && lim > 1e-12 {
        lim.min(1e12)
    } else if lim.is_finite() {
        1e-12
    } else {
        1e12
    }
}

/// Check a figures JSON of `armcal test` before it is shown: every figure a finite number
/// within [`MAX_REPORTED_MM`], every limit and uncertainty too, and every pass/fail it states
/// re-decided from its figure, uncertainty and limit by the same rule `armcal test` applies
/// (a hand-edited verdict is refused, not shown).
///
/// # Errors
/// What is wrong, naming the figure.
pub fn check_test_json(v: &Value) -> Result<(), String> {
    use armcal::standards::uncertainty::{decide, Decision};
    let num_ok = |x: f64| x.is_finite() && x.abs() <= MAX_REPORTED_MM;
    for k in armcal::standards::FIGURE_NAMES {
        let Some(x) = v.get(k) else { continue };
        let Some(x) = x.as_f64().filter(|x| num_ok(*x)) else {
            return Err(format!(
                "`{k}` is not a finite number of at most {MAX_REPORTED_MM} mm"
            ));
        };
        let u = match v["uncertainty"][k]["u_mm"].as_f64() {
            Some(u) if u.is_finite() && (0.0..=MAX_REPORTED_MM).contains(&u) => u,
            Some(_) => {
                return Err(format!(
                    "the uncertainty of `{k}` is not a number of mm in [0, {MAX_REPORTED_MM}]"
                ))
            }
            None if v["uncertainty"].get(k).is_some() => {
                return Err(format!("the uncertainty of `{k}` has no `u_mm`"))
            }
            None => 0.0,
        };
        let sp = &v["spec"][k];
        if sp.is_null() {
            continue;
        }
        let Some(limit) = sp["limit_mm"].as_f64().filter(|l| num_ok(*l) && *l > 0.0) else {
            return Err(format!(
                "the limit of `{k}` is not a number of mm in (0, {MAX_REPORTED_MM}]"
            ));
        };
        let d = decide(x, u, limit);
        let stated = match (sp["decision"].as_str(), sp["pass"].as_bool()) {
            (Some(w), _) => Decision::from_word(w)
                .ok_or_else(|| format!("`{k}`: unknown decision `{}`", crate::error::echo(w)))?,
            (None, Some(true)) => Decision::Pass,
            (None, Some(false)) => {
                // written before the decision rule: fail meant |figure| > limit
                if d == Decision::Pass {
                    Decision::Fail
                } else {
                    d
                }
            }
            (None, None) => return Err(format!("`{k}` has a limit but no pass/fail")),
        };
        let pass_flag = sp["pass"].as_bool();
        if stated != d || pass_flag.is_some_and(|p| p != (d == Decision::Pass)) {
            return Err(format!(
                "`{k}` is stated `{}`, but {x:+.4} mm against the limit {limit:.4} mm with \
                 U = {:.4} mm is `{}` by the file's own rule (ISO 14253-1, k = 2): the \
                 verdict does not follow from the numbers (edited by hand?)",
                if pass_flag == Some(true) && sp["decision"].is_null() {
                    "pass"
                } else {
                    stated.word()
                },
                2.0 * u,
                d.word()
            ));
        }
    }
    Ok(())
}

/// The first value of an identification result that no armcal result holds (not finite, or
/// beyond [`MAX_REPORTED_MM`] / [`MAX_REPORTED_DEG`]), as `where: value`; `None` if every
/// value the report shows is plausible.
pub fn implausible_in_result(r: &IdentResult) -> Option<String> {
    let bad_mm = |v: f64| !(v.is_finite() && v.abs() <= MAX_REPORTED_MM);
    let bad_deg = |v: f64| !(v.is_finite() && v.abs() <= MAX_REPORTED_DEG);
    let say = |w: String, v: f64, unit: &str, lim: f64| {
        Some(format!(
            "{w} is {} {unit}, beyond {lim} {unit}: not a result armcal writes",
            crate::error::echo_num(v)
        ))
    };
    for p in &r.params {
        let name = format!("parameter `{}`", crate::error::echo(&p.name));
        if let Some(c) = p.change_deg {
            for (what, v) in [
                ("change", Some(c)),
                ("std", p.std_deg),
                ("nominal", p.nominal_deg),
                ("value", p.value_deg),
            ] {
                if let Some(v) = v.filter(|v| bad_deg(*v)) {
                    return say(format!("{name}'s {what}_deg"), v, "deg", MAX_REPORTED_DEG);
                }
            }
        } else {
            for (what, v) in [
                ("change", Some(p.change)),
                ("std", p.std),
                ("nominal", Some(p.nominal)),
                ("value", Some(p.value)),
            ] {
                if let Some(v) = v.filter(|v| bad_mm(*v)) {
                    return say(format!("{name}'s {what}"), v, "mm", MAX_REPORTED_MM);
                }
            }
        }
    }
    let mut mm: Vec<(String, f64)> = vec![("residual_rms_mm".into(), r.residual_rms_mm)];
    for g in r.residuals_by_kind.iter().chain(&r.residuals_by_target) {
        mm.push((
            format!("residual of `{}`", crate::error::echo(&g.name)),
            g.rms_mm,
        ));
        mm.push((
            format!("residual of `{}`", crate::error::echo(&g.name)),
            g.max_mm,
        ));
    }
    for (i, v) in r.row_residuals_mm.iter().enumerate() {
        mm.push((format!("row_residuals_mm[{i}]"), *v));
    }
    for w in &r.worst_rows {
        mm.push(("a worst row's residual".into(), w.residual_mm));
    }
    for (w, v) in mm {
        if bad_mm(v) {
            return say(w, v, "mm", MAX_REPORTED_MM);
        }
    }
    for (i, v) in r.singular_values.iter().enumerate() {
        if !v.is_finite() || *v < 0.0 {
            return Some(format!(
                "singular_values[{i}] is {}: not a result armcal writes",
                crate::error::echo_num(*v)
            ));
        }
    }
    None
}

/// A group's changes shown in a unit that suits their size: lengths in um below 1 mm,
/// angles in arcsec below 0.1 deg (`(unit, factor from mm or deg)`).
fn change_unit(is_angle: bool, largest: f64) -> (&'static str, f64) {
    match (is_angle, largest) {
        (false, l) if l < 1.0 => ("um", 1e3),
        (false, _) => ("mm", 1.0),
        (true, l) if l < 0.1 => ("arcsec", 3600.0),
        (true, _) => ("deg", 1.0),
    }
}

/// Changes with +-2 sigma bars, one row per parameter named on the axis; `items` are
/// `(name, change, std)` already in `unit`.
fn changes_svg(
    title: &str,
    unit: &str,
    items: &[(String, f64, Option<f64>)],
) -> Result<String, String> {
    let mut s = String::new();
    {
        let n = items.len().max(1);
        let lim = items
            .iter()
            .map(|(_, c, sd)| c.abs() + 2.0 * sd.unwrap_or(0.0))
            .fold(0.0, f64::max)
            .max(1e-12)
            * 1.15;
        let lim = bounded_axis(lim);
        let height = (90 + 24 * n as u32).max(170);
        let root = SVGBackend::with_string(&mut s, (1000, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let names: Vec<String> = items.iter().map(|i| i.0.clone()).collect();
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 17))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(45)
            .y_label_area_size(190)
            .build_cartesian_2d(-lim..lim, (0..n).into_segmented())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(format!("identified - nominal, {unit}"))
            .x_label_formatter(&|v| tick(*v))
            .y_labels(n)
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, SegmentValue::Exact(0)), (0.0, SegmentValue::Last)],
                BLACK.stroke_width(1),
            )))
            .map_err(plot_err)?;
        for (i, (_, c, sd)) in items.iter().enumerate() {
            let y = || SegmentValue::CenterOf(i);
            chart
                .draw_series(std::iter::once(Circle::new((*c, y()), 5, RED.filled())))
                .map_err(plot_err)?;
            if let Some(sd) = sd {
                let (lo, hi) = (c - 2.0 * sd, c + 2.0 * sd);
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(lo, y()), (hi, y())],
                        BLUE.stroke_width(3),
                    )))
                    .map_err(plot_err)?;
                // whiskers at both ends, so a bar shorter than the dot still shows
                for x in [lo, hi] {
                    chart
                        .draw_series(std::iter::once(
                            EmptyElement::at((x, y()))
                                + PathElement::new(vec![(0, -8), (0, 8)], BLUE.stroke_width(3)),
                        ))
                        .map_err(plot_err)?;
                }
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

fn singular_svg(sv: &[f64]) -> Result<String, String> {
    let mut s = String::new();
    {
        let pos: Vec<f64> = sv
            .iter()
            .copied()
            .filter(|v| *v > 0.0 && v.is_finite())
            .collect();
        let hi = bounded_axis(pos.iter().copied().fold(1e-12, f64::max) * 2.0);
        let lo = pos.iter().copied().fold(hi, f64::min).max(hi * 1e-30) / 2.0;
        let root = SVGBackend::with_string(&mut s, (1000, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "singular values of the column-scaled Jacobian (log scale)",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..(pos.len().max(1) as f64 + 1.0), (lo..hi).log_scale())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("index, largest first")
            .y_desc("singular value")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                pos.iter().enumerate().map(|(i, v)| (i as f64 + 1.0, *v)),
                &BLUE,
            ))
            .map_err(plot_err)?;
        chart
            .draw_series(
                pos.iter()
                    .enumerate()
                    .map(|(i, v)| Circle::new((i as f64 + 1.0, *v), 3, BLUE.filled())),
            )
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

/// Coverage of one joint's range by the data: a histogram of its angles, deg.
fn coverage_svg(joint: usize, range_deg: (f64, f64), angles_deg: &[f64]) -> Result<String, String> {
    const BINS: usize = 36;
    let (lo, hi) = if range_deg.1 > range_deg.0 {
        range_deg
    } else {
        (-180.0, 180.0)
    };
    let w = (hi - lo) / BINS as f64;
    let mut counts = [0usize; BINS];
    for a in angles_deg {
        let k = ((a - lo) / w).floor();
        if k.is_finite() {
            counts[(k.max(0.0) as usize).min(BINS - 1)] += 1;
        }
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (500, 220)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("joint {joint}: coverage of its range"),
                ("sans-serif", 15),
            )
            .margin(8)
            .margin_right(22)
            .x_label_area_size(40)
            .y_label_area_size(52)
            .build_cartesian_2d(lo..hi, 0.0..top as f64 * 1.1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("angle, deg")
            .y_desc("rows")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, c)| {
                let x0 = lo + w * i as f64;
                Rectangle::new([(x0, 0.0), (x0 + w, *c as f64)], BLUE.mix(0.6).filled())
            }))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

/// How many of the largest per-row residuals the plot marks (the result's worst rows).
pub const WORST_MARKED: usize = 10;

/// Every row's residual in order, the [`WORST_MARKED`] largest marked in red; more than
/// [`MAX_PLOTTED_ROWS`] rows are drawn as that many columns, each the range (min to max) of
/// its rows, and the caption says so.
fn rows_svg(residuals_mm: &[f64]) -> Result<String, String> {
    let mut order: Vec<usize> = (0..residuals_mm.len()).collect();
    order.sort_by(|a, b| residuals_mm[*b].total_cmp(&residuals_mm[*a]));
    order.truncate(WORST_MARKED);
    let top = bounded_axis(residuals_mm.iter().copied().fold(1e-12, f64::max) * 1.1);
    let n = residuals_mm.len();
    let per = n.div_ceil(MAX_PLOTTED_ROWS).max(1);
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 300)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let caption = if per > 1 {
            format!(
                "residual of every row, in the data's order: {n} rows drawn as {} columns, \
                 each the range of {per} rows (red: the {} worst)",
                n.div_ceil(per),
                order.len()
            )
        } else {
            format!(
                "residual of every row, in the data's order (red: the {} worst)",
                order.len()
            )
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(80)
            .build_cartesian_2d(0f64..n.max(1) as f64, 0.0..top * 1e3)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("row (data files in order, then the calibrated lengths)")
            .y_desc("residual, um")
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(plot_err)?;
        if per > 1 {
            chart
                .draw_series(residuals_mm.chunks(per).enumerate().map(|(k, c)| {
                    let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = c.iter().copied().fold(0.0, f64::max);
                    let x = (k * per) as f64 + 0.5 * c.len() as f64;
                    PathElement::new(vec![(x, lo * 1e3), (x, hi * 1e3)], BLUE.stroke_width(1))
                }))
                .map_err(plot_err)?;
        } else {
            chart
                .draw_series(
                    residuals_mm
                        .iter()
                        .enumerate()
                        .map(|(i, v)| Circle::new((i as f64 + 0.5, *v * 1e3), 2, BLUE.filled())),
                )
                .map_err(plot_err)?;
        }
        chart
            .draw_series(
                order.iter().map(|i| {
                    Circle::new((*i as f64 + 0.5, residuals_mm[*i] * 1e3), 5, RED.filled())
                }),
            )
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

/// A tick label: plain decimals, as few as the value needs, trailing zeros off (`0.5`,
/// `1`, `-150`; never `4.50e0`).
fn tick(v: f64) -> String {
    let a = v.abs();
    if a < 1e-9 {
        return "0".into();
    }
    let t = if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        let dp = (3 - a.log10().floor() as i32).clamp(1, 9) as usize;
        format!("{v:.dp$}")
    };
    if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    }
}

/// Grouped bars: one group per label, one bar per series (e.g. RMS and max per target, or a
/// figure per test file), with an optional limit line per group.
fn bars_svg(
    title: &str,
    y_desc: &str,
    labels: &[String],
    series: &[(&str, Vec<f64>)],
    limits: &[Option<f64>],
) -> Result<String, String> {
    let colours = [BLUE, RED, GREEN, MAGENTA, CYAN];
    let n = labels.len().max(1);
    let k = series.len().max(1);
    let top = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|x| x.abs()))
        .chain(limits.iter().flatten().copied())
        .fold(1e-12, f64::max)
        * 1.15;
    let top = bounded_axis(top);
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0.0..top)
            .map_err(plot_err)?;
        let names: Vec<String> = labels.to_vec();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .y_desc(y_desc)
            .x_labels(n.min(25))
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(plot_err)?;
        let w = 0.8 / k as f64;
        for (j, (label, vals)) in series.iter().enumerate() {
            let c = colours[j % colours.len()];
            chart
                .draw_series(vals.iter().enumerate().map(|(i, v)| {
                    let x0 = i as f64 - 0.4 + w * j as f64;
                    Rectangle::new([(x0, 0.0), (x0 + w, v.abs())], c.mix(0.7).filled())
                }))
                .map_err(plot_err)?;
            let _ = label;
        }
        for (i, l) in limits.iter().enumerate() {
            if let Some(l) = l {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(i as f64 - 0.45, *l), (i as f64 + 0.45, *l)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

/// A figure's name as a certificate prints it.
fn figure_label(k: &str) -> &'static str {
    match k {
        "p_size_mm" => "P_Size.Sph.1x25::Tact.AArm",
        "p_form_mm" => "P_Form.Sph.1x25::Tact.AArm",
        "l_dia_mm" => "L_Dia.5x5:Art:Tact.AArm",
        "e_uni_mm" => "E_Uni:Tact.AArm",
        "spat_max_mm" => "SPAT radial max (armcal's reading)",
        "spat_2sigma_mm" => "SPAT radial 2 sigma (armcal's reading)",
        "spat_per_coordinate_mm" => "SPAT (max - min)/2 per axis",
        "spat_2sigma_per_coordinate_mm" => "SPAT 2 sigma per axis",
        "effective_diameter_mm" => "effective diameter deviation",
        "volumetric_max_mm" => "volumetric max",
        "volumetric_2sigma_mm" => "volumetric 2 sigma",
        _ => "",
    }
}

/// A figure's short name for a plot's axis.
fn short_label(k: &str) -> &'static str {
    match k {
        "p_size_mm" => "P_Size",
        "p_form_mm" => "P_Form",
        "l_dia_mm" => "L_Dia",
        "e_uni_mm" => "E_Uni",
        "spat_max_mm" => "SPAT max",
        "spat_2sigma_mm" => "SPAT 2s",
        "spat_per_coordinate_mm" => "SPAT axis",
        "spat_2sigma_per_coordinate_mm" => "SPAT axis 2s",
        "effective_diameter_mm" => "eff. diam.",
        "volumetric_max_mm" => "vol. max",
        "volumetric_2sigma_mm" => "vol. 2s",
        _ => "",
    }
}

/// Grouped bars of |figure| / limit on a log scale (bounded to [1e-3, 1e4]) with the limit
/// (1) as a black line.
fn ratio_svg(labels: &[String], series: &[(&str, Vec<f64>)]) -> Result<String, String> {
    let colours = [BLUE, RED, GREEN, MAGENTA, CYAN];
    let n = labels.len().max(1);
    let k = series.len().max(1);
    let (lo, hi) = (1e-3, 1e4);
    let clip = |v: f64| if v.is_finite() { v.clamp(lo, hi) } else { hi };
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo..hi).log_scale())
            .map_err(plot_err)?;
        let names: Vec<String> = labels.to_vec();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .y_desc("|figure| / limit")
            .x_labels(n.min(25))
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(plot_err)?;
        let w = 0.8 / k as f64;
        for (j, (_, vals)) in series.iter().enumerate() {
            let c = colours[j % colours.len()];
            chart
                .draw_series(vals.iter().enumerate().map(|(i, v)| {
                    let x0 = i as f64 - 0.4 + w * j as f64;
                    Rectangle::new([(x0, lo), (x0 + w, clip(*v))], c.mix(0.7).filled())
                }))
                .map_err(plot_err)?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, 1.0), (n as f64 - 0.5, 1.0)],
                BLACK.stroke_width(2),
            )))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

/// The series' names and colours, for a caption: `blue: rms, red: max`.
fn series_key(series: &[&str]) -> String {
    let names = ["blue", "red", "green", "magenta", "cyan"];
    series
        .iter()
        .enumerate()
        .map(|(i, s)| format!("{}: {s}", names[i % names.len()]))
        .collect::<Vec<_>>()
        .join(", ")
}

fn strip_xml_decl(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

/// The report's parameter groups, in order: `(key, title)`.
const PARAM_GROUPS: [(&str, &str); 4] = [
    ("machine", "The arm's links"),
    ("probe", "The probe"),
    ("base", "The base (the arm's mounting)"),
    (
        "targets",
        "Targets and the instrument's frame (fitted positions)",
    ),
];

/// Which of [`PARAM_GROUPS`] a parameter belongs to.
fn param_group(p: &crate::ident_result::ParamJson) -> &'static str {
    if p.group == "target" || p.group == "instrument" {
        "targets"
    } else if p.name.starts_with("tip_") {
        "probe"
    } else if p.name.starts_with("base_") {
        "base"
    } else {
        "machine"
    }
}

/// A change or a standard uncertainty with its unit: `+12.3 um`, `4.1 arcsec`.
fn with_unit(v: f64, unit: &str, signed: bool) -> String {
    let t = fixed(v);
    if signed && v > 0.0 {
        format!("+{t} {unit}")
    } else {
        format!("{t} {unit}")
    }
}

/// A value with a fixed number of decimals (mm: 4, 0.1 um; deg: 5) and its unit.
fn value_with_unit(v: f64, unit: &str) -> String {
    let dp = if unit == "deg" { 5 } else { 4 };
    if v == 0.0 {
        format!("0 {unit}")
    } else {
        format!("{v:.dp$} {unit}")
    }
}

/// Fixed notation with 4 significant digits (at most 6 decimals): one format for every
/// number of the report's tables.
fn fixed(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = 3 - v.abs().log10().floor() as i32;
    format!("{v:.*}", digits.clamp(0, 6) as usize)
}

/// The parameters section: per group plots of the changes (lengths and angles apart) and a
/// table; the targets as fitted positions.
fn params_section(params: &[crate::ident_result::ParamJson]) -> Result<String, String> {
    let mut h = String::new();
    for (key, title) in PARAM_GROUPS {
        let members: Vec<&crate::ident_result::ParamJson> =
            params.iter().filter(|p| param_group(p) == key).collect();
        if members.is_empty() {
            continue;
        }
        h.push_str(&format!("<h3 id=\"params-{key}\">{}</h3>", esc(title)));
        if key == "targets" {
            h.push_str(
                "<table id=\"params-targets\"><tr><th>coordinate</th><th>fitted</th>\
                 <th>std</th></tr>",
            );
            for p in &members {
                let (val, sd) = match p.value_deg {
                    Some(v) => (
                        value_with_unit(v, "deg"),
                        p.std_deg.map_or_else(
                            || "held".into(),
                            |s| with_unit(s * 3600.0, "arcsec", false),
                        ),
                    ),
                    None => (
                        value_with_unit(p.value, "mm"),
                        p.std
                            .map_or_else(|| "held".into(), |s| with_unit(s * 1e3, "um", false)),
                    ),
                };
                h.push_str(&format!(
                    "<tr{}><td>{}</td><td>{val}</td><td>{sd}</td></tr>",
                    if p.held { " class=\"held\"" } else { "" },
                    esc(&display_name(&p.name, p.value_deg.is_some()))
                ));
            }
            h.push_str("</table>");
            continue;
        }
        for is_angle in [false, true] {
            let free: Vec<&&crate::ident_result::ParamJson> = members
                .iter()
                .filter(|p| !p.held && p.change_deg.is_some() == is_angle)
                .collect();
            if free.is_empty() {
                continue;
            }
            let raw: Vec<(String, f64, Option<f64>)> = free
                .iter()
                .map(|p| {
                    let name = p
                        .name
                        .strip_suffix("_rad")
                        .or_else(|| p.name.strip_suffix("_mm"))
                        .unwrap_or(&p.name)
                        .to_string();
                    if is_angle {
                        (name, p.change_deg.unwrap_or(0.0), p.std_deg)
                    } else {
                        (name, p.change, p.std)
                    }
                })
                .collect();
            let largest = raw
                .iter()
                .map(|(_, c, sd)| c.abs() + 2.0 * sd.unwrap_or(0.0))
                .fold(0.0, f64::max);
            let (unit, k) = change_unit(is_angle, largest);
            let items: Vec<(String, f64, Option<f64>)> = raw
                .into_iter()
                .map(|(n, c, sd)| (n, c * k, sd.map(|s| s * k)))
                .collect();
            h.push_str(strip_xml_decl(&changes_svg(
                &format!(
                    "{}: {} (bars: +-2 standard uncertainties)",
                    title.to_lowercase(),
                    if is_angle { "angles" } else { "lengths" }
                ),
                unit,
                &items,
            )?));
        }
        h.push_str(&format!(
            "<table id=\"params-{key}-table\" class=\"params\"><tr><th>parameter</th>\
             <th>nominal</th><th>identified</th><th>change</th><th>std</th></tr>"
        ));
        for p in &members {
            let (nom, val, ch, sd) = match p.change_deg {
                Some(c) => (
                    value_with_unit(p.nominal_deg.unwrap_or(0.0), "deg"),
                    value_with_unit(p.value_deg.unwrap_or(0.0), "deg"),
                    with_unit(c * 3600.0, "arcsec", true),
                    p.std_deg
                        .map_or_else(|| "held".into(), |s| with_unit(s * 3600.0, "arcsec", false)),
                ),
                None => (
                    value_with_unit(p.nominal, "mm"),
                    value_with_unit(p.value, "mm"),
                    with_unit(p.change * 1e3, "um", true),
                    p.std
                        .map_or_else(|| "held".into(), |s| with_unit(s * 1e3, "um", false)),
                ),
            };
            h.push_str(&format!(
                "<tr{}><td>{}</td><td>{nom}</td><td>{val}</td><td>{ch}</td><td>{sd}</td></tr>",
                if p.held { " class=\"held\"" } else { "" },
                esc(&display_name(&p.name, p.change_deg.is_some())),
            ));
        }
        h.push_str("</table>");
    }
    Ok(h)
}

/// The section on the design the data came from (`armcal report --design`): what it
/// predicted and its curve.
fn design_section(d: &DesignSummary, rows: usize) -> Result<String, String> {
    let n = d.postures;
    let at = |c: &[f64], k: usize| {
        c.get(k)
            .map_or_else(|| "-".to_string(), |v| format!("{v:.4e}"))
    };
    let task = match d.task_length_mm {
        Some(l) => format!("a measured length of {l} mm"),
        None => "a measured point (per axis, RMS over the working volume)".into(),
    };
    let mut h = String::from("<div id=\"design\"><h2>The designed postures</h2>");
    h.push_str(&format!(
        "<p>The data were measured at postures designed by <code>armcal design</code> for \
         <b>{}</b> (artefacts {}, seed {}) for the task {}: its predicted standard uncertainty \
         after the {n} designed postures is {} mm, after as many random operator-like \
         postures {} mm. The identification used {rows} rows. The curve: the predicted \
         uncertainty against the number of postures, designed and random.</p>",
        esc(&d.machine),
        esc(&d.artefacts),
        d.seed,
        esc(&task),
        at(&d.curve_mm, n),
        at(&d.random_curve_mm, n),
    ));
    let svg = crate::design_plot::curve_svg(&d.curve_mm, &d.random_curve_mm, &d.task_axis())?;
    h.push_str(strip_xml_decl(&svg));
    h.push_str("</div>");
    Ok(h)
}

/// The report as XHTML text.
///
/// # Errors
/// A message when a plot cannot be drawn.
pub fn render_report(
    r: &IdentResult,
    result_label: &str,
    tests: &[TestDoc],
    coverage: Option<&Coverage>,
    design: Option<&DesignSummary>,
    meta: &ReportMeta,
) -> Result<String, String> {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\"><head><meta charset=\"utf-8\"/>");
    h.push_str(&format!(
        "<title>armcal calibration report: {}</title>",
        esc(&r.machine)
    ));
    h.push_str(
        "<style>body{font-family:sans-serif;max-width:1050px;margin:auto;color:#222}\
        table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #bbb;padding:2px 6px;\
        text-align:right}td:first-child,th:first-child{text-align:left}.fail{color:#b00;\
        font-weight:bold}.pass{color:#070}.undecided{color:#a60;font-weight:bold}.held{color:#888}</style></head><body>",
    );
    h.push_str(&format!("<h1>Calibration report: {}</h1>", esc(&r.machine)));
    h.push_str(&format!(
        "<p id=\"dates\">Report written {}; calibration result {} dated {}.</p>",
        esc(&meta.written_utc),
        esc(result_label),
        esc(meta
            .result_modified_utc
            .as_deref()
            .unwrap_or("(unknown: the file's time could not be read)"))
    ));
    if !meta.inputs.is_empty() {
        h.push_str("<table id=\"inputs\"><tr><th>input</th><th>file</th><th>holds</th></tr>");
        for (role, file, holds) in &meta.inputs {
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(role),
                esc(file),
                esc(holds)
            ));
        }
        h.push_str("</table>");
    }
    // what and from which data
    h.push_str("<h2>What was calibrated</h2><p>");
    h.push_str(&format!(
        "Full kinematic identification of the {}-axis arm <b>{}</b> (result {}), from {} rows in {}.",
        r.dof,
        esc(&r.machine),
        esc(result_label),
        r.data.rows,
        esc(&r.data.files.join(", "))
    ));
    h.push_str("</p><table id=\"data\"><tr><th>kind / target</th><th>rows</th></tr>");
    for (k, n) in &r.data.by_kind {
        h.push_str(&format!("<tr><td>{}</td><td>{n}</td></tr>", esc(k)));
    }
    for t in &r.data.by_target {
        h.push_str(&format!(
            "<tr><td>{} `{}`</td><td>{}</td></tr>",
            esc(&t.kind),
            esc(&t.name),
            t.rows
        ));
    }
    h.push_str("</table>");
    h.push_str(&format!(
        "<p>Residual RMS {} um; condition number {}; solver: {} iterations, {}.</p>",
        fixed(r.residual_rms_mm * 1e3),
        fixed(r.condition_number),
        r.solver.iterations,
        esc(&r.solver.reason)
    ));
    if let Some(d) = design {
        h.push_str(&design_section(d, r.data.rows)?);
    }
    // parameters, grouped: the arm's links, the probe, the base; targets apart
    h.push_str(
        "<h2>Parameters</h2><p>The arm's own parameters by group, each change (identified - \
         nominal) with its +-2 standard uncertainty bar; small changes in um or arcsec. The \
         targets' and the instrument's positions follow apart: their start values are guesses, \
         so a change from them says nothing about the arm.</p>",
    );
    h.push_str(&params_section(&r.params)?);

    h.push_str("<h2>What the data cannot see</h2><ul>");
    for u in &r.unidentifiable {
        h.push_str(&format!("<li>{}</li>", esc(u)));
    }
    if r.unidentifiable.is_empty() {
        h.push_str("<li>Every candidate parameter is identified.</li>");
    }
    h.push_str("</ul>");
    h.push_str(strip_xml_decl(&singular_svg(&r.singular_values)?));
    // residuals
    h.push_str("<h2>Residuals</h2><table id=\"residuals\"><tr><th>target</th><th>rows</th><th>rms, um</th><th>max, um</th></tr>");
    for g in r.residuals_by_kind.iter().chain(&r.residuals_by_target) {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&g.name),
            g.rows,
            fixed(g.rms_mm * 1e3),
            fixed(g.max_mm * 1e3)
        ));
    }
    h.push_str("</table>");
    if !r.residuals_by_target.is_empty() {
        let labels: Vec<String> = r
            .residuals_by_target
            .iter()
            .map(|g| g.name.clone())
            .collect();
        let rms: Vec<f64> = r
            .residuals_by_target
            .iter()
            .map(|g| g.rms_mm * 1e3)
            .collect();
        let max: Vec<f64> = r
            .residuals_by_target
            .iter()
            .map(|g| g.max_mm * 1e3)
            .collect();
        h.push_str("<div id=\"target-residuals\">");
        h.push_str(strip_xml_decl(&bars_svg(
            &format!("residuals per target ({})", series_key(&["RMS", "max"])),
            "residual, um",
            &labels,
            &[("RMS", rms), ("max", max)],
            &[],
        )?));
        h.push_str("</div>");
    }
    if !r.row_residuals_mm.is_empty() {
        h.push_str("<div id=\"row-residuals\">");
        h.push_str(strip_xml_decl(&rows_svg(&r.row_residuals_mm)?));
        h.push_str("</div>");
    }
    h.push_str("<p>The worst rows:</p><table id=\"worst\"><tr><th>file, line</th><th>kind</th><th>target</th><th>residual, um</th></tr>");
    for w in &r.worst_rows {
        h.push_str(&format!(
            "<tr><td>{}, line {}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&w.file),
            w.line,
            esc(&w.kind),
            esc(&w.target),
            fixed(w.residual_mm * 1e3)
        ));
    }
    h.push_str("</table>");
    if let Some(c) = coverage {
        h.push_str(&format!(
            "<h2>Coverage of the joints' ranges</h2><p>Histograms of the encoder angles of {} \
             (a joint barely moved shows one narrow bar).</p><div id=\"coverage\">",
            esc(&c.files.join(", "))
        ));
        for (j, (range, angles)) in c.joints.iter().enumerate() {
            h.push_str(strip_xml_decl(&coverage_svg(j + 1, *range, angles)?));
        }
        h.push_str("</div>");
    }
    // standards: the certificate
    if !tests.is_empty() {
        let cert = tests
            .iter()
            .find_map(|t| t.json["certificate"].as_object().cloned())
            .unwrap_or_default();
        let simulated = cert.get("simulated").and_then(Value::as_str) == Some("true")
            || tests.iter().any(|t| {
                t.json["machine"]
                    .as_str()
                    .is_some_and(|m| m.contains("simulated"))
            });
        h.push_str("<h2 id=\"certificate\">Acceptance test certificate</h2>");
        if simulated {
            h.push_str(
                "<p class=\"fail\" id=\"simulated\">SIMULATED DATA: the test logs of this \
                 report come from a virtual arm, not from measurements.</p>",
            );
        }
        h.push_str("<table id=\"certificate-fields\">");
        let field = |k: &str| {
            cert.get(k)
                .and_then(Value::as_str)
                .map_or_else(|| "(not stated)".to_string(), esc)
        };
        for (k, label) in [
            ("laboratory", "Laboratory"),
            ("certificate_number", "Certificate number"),
            ("customer", "Customer"),
            ("arm_model", "Arm (model)"),
            ("arm_serial", "Arm (serial number)"),
            ("probe", "Probe"),
            ("operator", "Operator"),
            ("date", "Date of the test"),
            ("place", "Place"),
            ("temperature_c", "Temperature, deg C"),
            ("artefacts", "Artefacts and their certificates"),
        ] {
            h.push_str(&format!("<tr><td>{label}</td><td>{}</td></tr>", field(k)));
        }
        h.push_str("</table>");
        let rule = tests
            .iter()
            .find_map(|t| t.json["decision_rule"].as_str())
            .unwrap_or("|figure| <= limit (no uncertainty stated)");
        h.push_str(&format!(
            "<p id=\"decision-rule\">Decision rule: {}. U is the expanded uncertainty of \
             each figure (its basis is listed below the table). All values in micrometres \
             (um).</p>",
            esc(rule)
        ));
        // as-found / as-left: the first file of a suite is as found, the last as left
        let role = |i: usize| {
            let suite = tests[i].json["suite"].as_str().unwrap_or("");
            let same: Vec<usize> = (0..tests.len())
                .filter(|j| tests[*j].json["suite"].as_str().unwrap_or("") == suite)
                .collect();
            if same.len() < 2 {
                ""
            } else if same.first() == Some(&i) {
                "as found"
            } else if same.last() == Some(&i) {
                "as left"
            } else {
                ""
            }
        };
        h.push_str("<table id=\"standards\"><tr><th>figure</th><th>limit, um</th>");
        for (i, t) in tests.iter().enumerate() {
            h.push_str(&format!(
                "<th>{}<br/>{}<br/>{} ({})</th>",
                role(i),
                esc(&t.label),
                esc(t.json["machine"].as_str().unwrap_or("")),
                esc(t.json["suite"].as_str().unwrap_or(""))
            ));
        }
        h.push_str("</tr>");
        let limit = |k: &str| {
            tests
                .iter()
                .find_map(|t| t.json["spec"][k]["limit_mm"].as_f64())
        };
        let shown_figures: Vec<&str> = armcal::standards::FIGURE_NAMES
            .into_iter()
            .filter(|k| tests.iter().any(|t| t.json[*k].is_number()))
            .collect();
        let um = |v: f64| format!("{:.1}", v * 1e3);
        for k in shown_figures.iter().copied() {
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td>",
                esc(figure_label(k)),
                limit(k).map_or_else(|| "-".to_string(), um)
            ));
            for t in tests {
                match t.json[k].as_f64() {
                    Some(v) => {
                        let big_u = t.json["uncertainty"][k]["expanded_mm"].as_f64();
                        let verdict = match t.json["spec"][k]["decision"].as_str().or_else(|| {
                            t.json["spec"][k]["pass"]
                                .as_bool()
                                .map(|p| if p { "pass" } else { "fail" })
                        }) {
                            Some("pass") => " <span class=\"pass\">pass</span>".to_string(),
                            Some("fail") => " <span class=\"fail\">FAIL</span>".to_string(),
                            Some(w) => format!(" <span class=\"undecided\">{}</span>", esc(w)),
                            None => String::new(),
                        };
                        h.push_str(&format!(
                            "<td>{}{}{verdict}</td>",
                            format_args!("{:+.1}", v * 1e3),
                            big_u.map_or_else(String::new, |u| format!(" &#177; {}", um(u)))
                        ));
                    }
                    None => h.push_str("<td>-</td>"),
                }
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>");
        // the figures against their limits: |figure| / limit, so every figure is on one scale
        let limited: Vec<&str> = shown_figures
            .iter()
            .copied()
            .filter(|k| limit(k).is_some())
            .collect();
        if !limited.is_empty() {
            let labels: Vec<String> = limited.iter().map(|k| short_label(k).to_string()).collect();
            let series: Vec<(&str, Vec<f64>)> = tests
                .iter()
                .map(|t| {
                    (
                        t.label.as_str(),
                        limited
                            .iter()
                            .map(|k| {
                                let l = limit(k).unwrap_or(1.0);
                                t.json[*k].as_f64().map_or(0.0, |v| v.abs() / l)
                            })
                            .collect(),
                    )
                })
                .collect();
            let names: Vec<String> = (0..tests.len())
                .map(|i| {
                    let r = role(i);
                    if r.is_empty() {
                        tests[i].label.clone()
                    } else {
                        format!("{} ({r})", tests[i].label)
                    }
                })
                .collect();
            let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
            h.push_str("<div id=\"standards-plot\">");
            h.push_str(strip_xml_decl(&ratio_svg(&labels, &series)?));
            h.push_str(&format!(
                "</div><p>|figure| / limit per test file, log scale ({}); the black line is \
                 the limit (1): a bar above it fails.</p>",
                esc(&series_key(&name_refs))
            ));
        }
        // per-position results and the uncertainty's basis
        h.push_str("<h3>Per position</h3><table id=\"per-position\"><tr><th>file</th><th>test</th><th>position</th><th>result, um</th></tr>");
        for t in tests {
            let per = &t.json["per_position"];
            let rowsets: [(&str, &str, &[&str]); 6] = [
                ("p_size", "P_Size / P_Form", &["size_error_mm", "form_mm"]),
                ("l_dia", "L_Dia", &["l_dia_mm"]),
                ("e_uni", "E_Uni", &["error_mm"]),
                (
                    "spat",
                    "SPAT",
                    &["per_coordinate_mm", "two_sigma_per_coordinate_mm"],
                ),
                (
                    "effective_diameter",
                    "effective diameter",
                    &["deviation_mm"],
                ),
                ("volumetric", "volumetric", &["error_mm"]),
            ];
            for (key, title, fields) in rowsets {
                let Some(arr) = per[key].as_array() else {
                    continue;
                };
                // the worst entry per test (by its first field's magnitude), and the count
                let mag = |e: &Value| -> f64 {
                    match &e[fields[0]] {
                        Value::Array(a) => a
                            .iter()
                            .filter_map(Value::as_f64)
                            .fold(0.0, |m, v| m.max(v.abs())),
                        v => v.as_f64().map_or(0.0, f64::abs),
                    }
                };
                let Some(worst) = arr.iter().max_by(|a, b| mag(a).total_cmp(&mag(b))) else {
                    continue;
                };
                let pos = worst["position"].as_u64().unwrap_or(0);
                let rep = worst["repeat"]
                    .as_u64()
                    .map_or_else(String::new, |r| format!(", repeat {r}"));
                let vals: Vec<String> = fields
                    .iter()
                    .map(|f| match &worst[*f] {
                        Value::Array(a) => format!(
                            "{} [{}]",
                            f.trim_end_matches("_mm"),
                            a.iter()
                                .filter_map(Value::as_f64)
                                .map(|v| format!("{:.1}", v * 1e3))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                        v => format!(
                            "{} {:+.1}",
                            f.trim_end_matches("_mm"),
                            v.as_f64().unwrap_or(0.0) * 1e3
                        ),
                    })
                    .collect();
                h.push_str(&format!(
                    "<tr><td>{}</td><td>{title}</td><td>worst of {}: {pos}{rep}</td><td>{}</td></tr>",
                    esc(&t.label),
                    arr.len(),
                    esc(&vals.join("; "))
                ));
            }
        }
        h.push_str("</table>");
        // every figure's basis, from the first file that has it (both suites)
        let mut bases: Vec<(String, String)> = Vec::new();
        for t in tests {
            for (k, v) in t.json["uncertainty"].as_object().into_iter().flatten() {
                if !bases.iter().any(|b| &b.0 == k) {
                    bases.push((k.clone(), v["basis"].as_str().unwrap_or("").to_string()));
                }
            }
        }
        if !bases.is_empty() {
            h.push_str("<h3>Uncertainty basis</h3><ul id=\"uncertainty-basis\">");
            for (k, b) in &bases {
                h.push_str(&format!("<li>{}: {}</li>", esc(figure_label(k)), esc(b)));
            }
            h.push_str("</ul>");
        }
        h.push_str(&format!(
            "<p id=\"approval\">Approved by: {} &#160;&#160;&#160; Signature: \
             ____________________ &#160;&#160;&#160; Date: ____________</p>",
            field("approved_by")
        ));
    }
    h.push_str(
        "<p class=\"held\">Written by armcal; self-contained, no network.</p></body></html>\n",
    );
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_in_closed_form() {
        assert_eq!(utc_date_time(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc_date_time(1_000_000_000), "2001-09-09 01:46:40 UTC");
        // a leap day, and before the epoch
        assert_eq!(utc_date_time(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc_date_time(-1), "1969-12-31 23:59:59 UTC");
    }

    #[test]
    fn names_carry_their_display_unit() {
        assert_eq!(display_name("dalpha_3_rad", true), "dalpha_3 (deg)");
        assert_eq!(display_name("b_2_mm", false), "b_2 (mm)");
    }
}
