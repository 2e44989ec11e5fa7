//! `armcal report` end to end: identify a virtual 7-axis arm, run the ISO 10360-12 test with
//! the nominal and the identified model, write the report; parse it (it is well-formed XHTML)
//! and check it holds the figures, the tables and the `<svg>` plots (not a byte snapshot).

use super::common::{armcal, s};

fn ok(args: &[&str]) -> String {
    let o = armcal(args);
    assert!(
        o.status.success(),
        "armcal {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn the_report_holds_the_figures_tables_and_plots() {
    let d = std::env::temp_dir().join(format!("armcal-report-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    let data = d.join("data.csv");
    let result = d.join("result.json");
    let machine = d.join("identified.toml");
    let log = d.join("iso.csv");
    let (nom, idf) = (d.join("nominal.json"), d.join("identified.json"));
    let html = d.join("report.html");
    ok(&[
        "simulate-artefacts",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--artefacts",
        "examples/artefacts/arm7-nests-truth.toml",
        "--postures",
        "30",
        "--seed",
        "1",
        "--output",
        s(&data),
    ]);
    ok(&[
        "identify",
        "--machine",
        "machines/arm7-2.5m.toml",
        "--data",
        s(&data),
        "--artefacts",
        "examples/artefacts/arm7-nests.toml",
        "--output",
        s(&result),
        "--write-machine",
        s(&machine),
    ]);
    ok(&[
        "simulate-test",
        "iso10360-12",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--artefacts",
        "examples/artefacts/arm7-nests.toml",
        "--seed",
        "2",
        "--output",
        s(&log),
    ]);
    let spec = d.join("spec.toml");
    std::fs::write(
        &spec,
        "e_uni_mm = 0.05\n[uncertainty]\nprobing_mm = 0.002\nencoder_arcsec = 1\n",
    )
    .expect("spec");
    for (m, out) in [("machines/arm7-2.5m.toml", &nom), (s(&machine), &idf)] {
        // the nominal model fails the limit: exit 3, the figures written all the same
        let o = armcal(&[
            "test",
            "iso10360-12",
            "--machine",
            m,
            "--log",
            s(&log),
            "--artefacts",
            "examples/artefacts/arm7-nests.toml",
            "--spec",
            s(&spec),
            "--json",
            s(out),
        ]);
        let want = if m == "machines/arm7-2.5m.toml" { 3 } else { 0 };
        assert_eq!(
            o.status.code(),
            Some(want),
            "{m}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let term = ok(&[
        "report",
        "--result",
        s(&result),
        "--test",
        s(&nom),
        "--test",
        s(&idf),
        "--data",
        s(&data),
        "--output",
        s(&html),
    ]);
    assert!(
        term.contains("report ->") && term.contains("e_uni_mm"),
        "{term}"
    );
    let text = std::fs::read_to_string(&html).expect("report");
    assert!(
        !text.contains("<script") && !text.contains("<link "),
        "self-contained"
    );
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, opts).expect("well-formed XHTML");
    let svgs = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "svg")
        .count();
    // 2 parameter plots, the singular values, one coverage histogram per joint
    assert!(svgs >= 3 + 7, "{svgs} plots");
    let cov = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("coverage"))
        .expect("coverage section");
    assert_eq!(
        cov.children()
            .filter(|n| n.tag_name().name() == "svg")
            .count(),
        7
    );
    let table = |id: &str| {
        doc.descendants()
            .find(|n| n.tag_name().name() == "table" && n.attribute("id") == Some(id))
            .unwrap_or_else(|| panic!("table {id}"))
    };
    for id in [
        "data",
        "params-machine-table",
        "params-targets",
        "residuals",
        "worst",
    ] {
        assert!(table(id).children().count() > 1, "{id} has rows");
    }
    // the standards table: one row per figure, the nominal E_Uni failing, the identified passing
    let st = table("standards");
    let rows: Vec<String> = st
        .children()
        .filter(|n| n.tag_name().name() == "tr")
        .map(|r| {
            r.descendants()
                .filter_map(|n| n.text())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    for k in [
        "P_Size.Sph.1x25::Tact.AArm",
        "P_Form.Sph.1x25::Tact.AArm",
        "L_Dia.5x5:Art:Tact.AArm",
        "E_Uni:Tact.AArm",
    ] {
        assert!(rows.iter().any(|r| r.starts_with(k)), "{k} in {rows:?}");
    }
    let e = rows
        .iter()
        .find(|r| r.starts_with("E_Uni:Tact.AArm"))
        .expect("e_uni row");
    // the nominal model's millimetres FAIL (its uncertainty is the measurement's, not its
    // own scatter), the identified one passes
    assert!(e.contains("FAIL") && e.contains("pass"), "{e}");
    assert!(text.contains("as found") && text.contains("as left"));
    // the words of what cannot be seen
    assert!(text.contains("What the data cannot see") && text.contains("held at nominal"));
    // the standards' limit column: e_uni's 0.05 from the spec
    assert!(e.contains("50.0"), "{e}");
    let div_svgs = |id: &str| {
        doc.descendants()
            .find(|n| n.attribute("id") == Some(id))
            .unwrap_or_else(|| panic!("section {id}"))
            .descendants()
            .filter(|n| n.tag_name().name() == "svg")
            .count()
    };
    for id in ["row-residuals", "target-residuals", "standards-plot"] {
        assert_eq!(div_svgs(id), 1, "{id} has its plot");
    }
    // the per-row plot: one point per row (150 data rows + 2 lengths) and the 10 worst marked
    let rows_plot = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("row-residuals"))
        .expect("row residuals");
    let circles: Vec<_> = rows_plot
        .descendants()
        .filter(|n| n.tag_name().name() == "circle")
        .collect();
    assert_eq!(circles.len(), 152 + 10, "points and marks");
    // the dates and the inputs with their counts
    let dates = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("dates"))
        .and_then(|n| n.text())
        .expect("dates");
    assert!(
        dates.contains("Report written 20") && dates.contains("UTC"),
        "{dates}"
    );
    let inputs: Vec<String> = table("inputs")
        .children()
        .filter(|n| n.tag_name().name() == "tr")
        .map(|r| {
            r.descendants()
                .filter_map(|n| n.text())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    // header, result, 2 test files, 1 data file
    assert_eq!(inputs.len(), 5, "{inputs:?}");
    assert!(
        inputs
            .iter()
            .any(|r| r.starts_with("--data") && r.contains("150 rows")),
        "{inputs:?}"
    );
    assert!(
        inputs
            .iter()
            .any(|r| r.starts_with("--result") && r.contains("150 rows")),
        "{inputs:?}"
    );
    assert_eq!(inputs.iter().filter(|r| r.starts_with("--test")).count(), 2);
    // angle parameters in degrees with their names, lengths in mm
    let params: Vec<String> = table("params-machine-table")
        .children()
        .filter(|n| n.tag_name().name() == "tr")
        .map(|r| {
            r.descendants()
                .filter_map(|n| n.text())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    assert!(
        params
            .iter()
            .any(|r| r.contains("dalpha_3 (deg)") && r.contains(" deg ")),
        "{params:?}"
    );
    assert!(params.iter().any(|r| r.contains("a_2 (mm)")), "{params:?}");
    // grouped: the links, the probe, the base, the targets apart (fitted positions, no
    // change plotted); small changes in um and arcsec, named on the plots' axes
    for id in ["params-machine", "params-probe", "params-targets"] {
        assert!(
            doc.descendants().any(|n| n.attribute("id") == Some(id)),
            "{id}"
        );
    }
    assert!(
        !params.iter().any(|r| r.contains("hole_")),
        "no target in the links' table: {params:?}"
    );
    assert!(
        params
            .iter()
            .any(|r| r.contains(" um ") || r.ends_with(" um")),
        "{params:?}"
    );
    assert!(
        doc.descendants()
            .any(|n| n.tag_name().name() == "text" && n.text().map(str::trim) == Some("dalpha_3")),
        "the links plot names its parameters"
    );
    // one number format: no plot label in scientific notation (`4.50e0`, `1.0e-3`)
    let sci = |t: &str| {
        let c: Vec<char> = t.chars().collect();
        c.windows(3)
            .any(|w| w[0].is_ascii_digit() && w[1] == 'e' && (w[2].is_ascii_digit() || w[2] == '-'))
    };
    let labels: Vec<&str> = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .filter_map(|n| n.text())
        .filter(|t| sci(t))
        .collect();
    assert!(labels.is_empty(), "scientific labels: {labels:?}");
}

/// Issue 19, class 2: numbers that break the report. Each refused with its file and exit 2
/// and no report left, or (a huge result) drawn bounded and said.
#[test]
fn numbers_that_break_the_report_are_refused_or_bounded() {
    let d = std::env::temp_dir().join(format!("armcal-report-nums-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    let data = d.join("data.csv");
    let result = d.join("result.json");
    ok(&[
        "simulate-artefacts",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--artefacts",
        "examples/artefacts/arm7-nests-truth.toml",
        "--postures",
        "30",
        "--seed",
        "1",
        "--output",
        s(&data),
    ]);
    ok(&[
        "identify",
        "--machine",
        "machines/arm7-2.5m.toml",
        "--data",
        s(&data),
        "--artefacts",
        "examples/artefacts/arm7-nests.toml",
        "--output",
        s(&result),
    ]);
    let html = d.join("report.html");
    let refused = |args: &[&str], want: &str| {
        let _ = std::fs::remove_file(&html);
        let t0 = std::time::Instant::now();
        let o = armcal(args);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: want `{want}` in {err}");
        assert!(!html.exists(), "no report left behind");
        // a refusal, not a spin (the old 1e308 result never finished)
        assert!(t0.elapsed().as_secs() < 30);
    };
    let text = std::fs::read_to_string(&result).expect("result");
    let mut r: serde_json::Value = serde_json::from_str(&text).expect("json");
    // a finite 1e308 change and std of a machine parameter
    let mut big = r.clone();
    let p = big["params"]
        .as_array_mut()
        .and_then(|ps| {
            ps.iter_mut()
                .find(|p| p["held"] == false && p["change_deg"].is_null())
        })
        .expect("a free length parameter");
    p["change"] = serde_json::json!(1e308);
    p["std"] = serde_json::json!(1e308);
    let bigp = d.join("big.json");
    std::fs::write(&bigp, big.to_string()).expect("write");
    refused(
        &["report", "--result", s(&bigp), "--output", s(&html)],
        "beyond 100000 mm: not a result armcal writes",
    );
    // a hand-edited figures file: +5 mm shown as a pass against a 0.03 mm limit
    let fig = d.join("fig.json");
    std::fs::write(
        &fig,
        r#"{"machine": "m", "suite": "iso10360-12", "e_uni_mm": 5.0,
            "spec": {"e_uni_mm": {"limit_mm": 0.03, "pass": true}}}"#,
    )
    .expect("write");
    refused(
        &[
            "report",
            "--result",
            s(&result),
            "--test",
            s(&fig),
            "--output",
            s(&html),
        ],
        "the verdict does not follow from the numbers",
    );
    // the same, honest, behind a byte-order mark: accepted as in --result
    let bom = d.join("bom.json");
    std::fs::write(
        &bom,
        "\u{feff}{\"machine\": \"m\", \"suite\": \"iso10360-12\", \"e_uni_mm\": 0.01,\
         \"spec\": {\"e_uni_mm\": {\"limit_mm\": 0.03, \"pass\": true}}}",
    )
    .expect("write");
    ok(&[
        "report",
        "--result",
        s(&result),
        "--test",
        s(&bom),
        "--output",
        s(&html),
    ]);
    // --data under identify's joint-angle rule: 500 deg refused with its line
    let dt = std::fs::read_to_string(&data).expect("data");
    let mut lines: Vec<String> = dt.lines().map(String::from).collect();
    let first = lines
        .iter()
        .position(|l| l.starts_with("nest,"))
        .expect("a nest row");
    let mut f: Vec<String> = lines[first].split(',').map(String::from).collect();
    f[2] = "500".into();
    lines[first] = f.join(",");
    let bad = d.join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").expect("write");
    refused(
        &[
            "report",
            "--result",
            s(&result),
            "--data",
            s(&bad),
            "--output",
            s(&html),
        ],
        &format!("line {}, column theta1_deg", first + 1),
    );
    // 10^6 rows: drawn as columns and said, the report stays small
    let n = 1_000_000;
    r["row_residuals_mm"] = serde_json::json!((0..n)
        .map(|i| 1e-3 * ((i % 997) as f64 / 997.0))
        .collect::<Vec<f64>>());
    let many = d.join("many.json");
    std::fs::write(&many, r.to_string()).expect("write");
    ok(&["report", "--result", s(&many), "--output", s(&html)]);
    let rep = std::fs::read_to_string(&html).expect("report");
    assert!(
        rep.contains("1000000 rows drawn as 2000 columns, each the range of 500 rows"),
        "the aggregation is said"
    );
    // one column per 500 rows instead of a circle per row: well under 2 MB (it was 92 MB)
    assert!(rep.len() < 2_000_000, "{} bytes", rep.len());
}

/// `html` without its `<p id="dates">` paragraph (the report's time changes from run to
/// run), the `--design` row of the inputs and the design's section.
fn without_design_and_dates(html: &str) -> String {
    let cut = |s: &str, from: &str, to: &str| -> String {
        match s.find(from) {
            Some(i) => {
                let j = s[i..].find(to).map_or(s.len(), |j| i + j + to.len());
                format!("{}{}", &s[..i], &s[j..])
            }
            None => s.to_string(),
        }
    };
    let h = cut(html, "<p id=\"dates\">", "</p>");
    let h = cut(&h, "<tr><td>--design</td>", "</tr>");
    cut(&h, "<div id=\"design\">", "</div>")
}

/// `report --design`: a result from designed postures (design, simulate them, identify)
/// shows the design's section with its curve (an SVG with both series); without
/// `--design` the report has no such section and is otherwise the same report. A design
/// of another machine is refused (exit 2).
#[test]
fn the_report_shows_the_design_curve_when_given() {
    let d = tempfile::Builder::new()
        .prefix("armcal-report-design-")
        .tempdir()
        .expect("dir");
    let p = |f: &str| d.path().join(f);
    ok(&[
        "design",
        "--machine",
        "machines/romer-infinite-2.0.toml",
        "--artefacts",
        "examples/artefacts/romer-nests-truth.toml",
        "--postures",
        "24",
        "--candidates",
        "150",
        "--output",
        s(&p("proc.md")),
        "--poses",
        s(&p("poses.csv")),
    ]);
    ok(&[
        "simulate-artefacts",
        "--truth",
        "examples/truth/romer-paper-errors.toml",
        "--artefacts",
        "examples/artefacts/romer-nests-truth.toml",
        "--poses",
        s(&p("poses.csv")),
        "--output",
        s(&p("data.csv")),
    ]);
    ok(&[
        "identify",
        "--machine",
        "machines/romer-infinite-2.0.toml",
        "--data",
        s(&p("data.csv")),
        "--artefacts",
        "examples/artefacts/romer-nests.toml",
        "--output",
        s(&p("result.json")),
    ]);
    let result = p("result.json");
    let report = |extra: &[&str], out: &str| -> String {
        let mut args = vec!["report", "--result", s(&result), "--output", out];
        args.extend_from_slice(extra);
        ok(&args);
        std::fs::read_to_string(out).expect("report")
    };
    let (with, without) = (p("with.html"), p("without.html"));
    let summary = p("proc-design.json");
    let a = report(&["--design", s(&summary)], s(&with));
    let b = report(&[], s(&without));
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    roxmltree::Document::parse_with_options(&a, opts).expect("well-formed XHTML");
    let start = a.find("<div id=\"design\">").expect("the design's section");
    let section = &a[start..start + a[start..].find("</div>").unwrap()];
    assert!(section.contains("The designed postures"), "{section}");
    assert!(section.contains("<svg") && section.contains("random operator-like"));
    assert!(section.contains("24 designed postures"), "{section}");
    assert!(a.contains("<td>--design</td>"));
    assert!(!b.contains("id=\"design\"") && !b.contains("--design"));
    assert_eq!(without_design_and_dates(&a), without_design_and_dates(&b));
    // the design of another machine
    let json = std::fs::read_to_string(&summary).unwrap();
    let other = p("other-design.json");
    std::fs::write(&other, json.replace("ROMER", "OTHER")).unwrap();
    let o = armcal(&[
        "report",
        "--result",
        s(&p("result.json")),
        "--design",
        s(&other),
        "--output",
        s(&p("x.html")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not the design the data came from"), "{err}");
    assert!(!p("x.html").exists());
}
