//! The curve of `armcal design`: the task's predicted standard uncertainty against the number
//! of postures, for the designed postures and for random operator-like ones, as a
//! self-contained SVG (plotters' SVG backend, as the HTML report's plots; text rendered by
//! the viewer).

use plotters::prelude::*;

fn plot_err<E: std::fmt::Debug>(e: E) -> String {
    format!("cannot draw the design's curve: {e:?}")
}

/// The SVG of the two curves (index `k`: after `k` postures; index 0, before any, is left
/// out: it is the prior's), on a log scale of the uncertainty. `task` names the task for
/// the axis, e.g. `point std, mm (RMS over the volume)`.
///
/// # Errors
/// A message if plotters cannot draw (it does not on finite input).
pub fn curve_svg(designed_mm: &[f64], random_mm: &[f64], task: &str) -> Result<String, String> {
    let pts = |c: &[f64]| -> Vec<(f64, f64)> {
        c.iter()
            .enumerate()
            .skip(1)
            .filter(|(_, v)| v.is_finite() && **v > 0.0)
            .map(|(k, v)| (k as f64, *v))
            .collect()
    };
    let (d, r) = (pts(designed_mm), pts(random_mm));
    let all = d.iter().chain(&r).map(|p| p.1);
    let hi = all.clone().fold(1e-12, f64::max).min(1e12) * 1.5;
    let lo = all.fold(hi, f64::min).max(hi * 1e-12) / 1.5;
    let xmax = d.iter().chain(&r).map(|p| p.0).fold(1.0, f64::max) + 1.0;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (900, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "predicted task uncertainty against the number of postures",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0f64..xmax, (lo..hi).log_scale())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("postures")
            .y_desc(task)
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(d.iter().copied(), BLUE.stroke_width(2)))
            .map_err(plot_err)?
            .label("designed")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(r.iter().copied(), RED.stroke_width(2)))
            .map_err(plot_err)?
            .label("random operator-like")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_curves_and_their_labels_are_drawn() {
        let d: Vec<f64> = (0..30).map(|k| 1.0 / (1.0 + k as f64)).collect();
        let r: Vec<f64> = (0..60).map(|k| 2.0 / (1.0 + k as f64).sqrt()).collect();
        let svg = curve_svg(&d, &r, "point std, mm").unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
        assert!(svg.contains("designed") && svg.contains("random operator-like"));
        assert!(svg.matches("<polyline").count() >= 2, "{}", svg.len());
    }
}
