//! A sweep's figures, in one image (SVG or PNG by the extension), top to bottom:
//!
//! - the empirical distribution (ECDF) of the ISI and of the largest error per
//!   controller, overlaid, on log axes, with the bound where the sweep sets one;
//! - the failure map: every run over the two most telling factors (summed over the
//!   controllers), passed or failed, one panel per controller;
//! - the envelope of each output's tracking error over time: the median and the 5-95 %
//!   band of the runs, one panel per controller on a shared scale.

use super::report::{FIGURES, Header, Report};
use super::runs::{Envelope, Results};
use crate::sim::plot::{COLOURS, Format, legend, prepare, tick};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const WIDTH: u32 = 1400;
const ECDF_HEIGHT: u32 = 430;
const MAP_HEIGHT: u32 = 380;
const ENVELOPE_HEIGHT: u32 = 300;
/// Panels per row in the failure map.
const MAP_COLUMNS: usize = 3;
const PASS: RGBColor = RGBColor(44, 160, 44);
const FAIL: RGBColor = RGBColor(214, 39, 40);

/// Draws the figures of a sweep into `path`.
pub fn plot(path: &Path, report: &Report, results: &Results) -> Result<(), String> {
    let format = prepare(path)?;
    let controllers = report.header.controllers.len();
    let map_rows = controllers.div_ceil(MAP_COLUMNS) as u32;
    let outputs = results.envelope.outputs as u32;
    let height = 70 + ECDF_HEIGHT + MAP_HEIGHT * map_rows + ENVELOPE_HEIGHT * outputs * controllers as u32;
    let title = format!("{} runs of {} on {}", report.header.runs, report.header.scenario, report.header.plant);
    let drawn = match format {
        Format::Svg => draw(SVGBackend::new(path, (WIDTH, height)).into_drawing_area(), report, results, &title)
            .map_err(|e| e.to_string()),
        Format::Png => draw(BitMapBackend::new(path, (WIDTH, height)).into_drawing_area(), report, results, &title)
            .map_err(|e| e.to_string()),
    };
    drawn.map_err(|e| format!("cannot draw `{}`: {e}", path.display()))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    report: &Report,
    results: &Results,
    title: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 30))?;
    let (ecdf, rest) = root.split_vertically(ECDF_HEIGHT);
    let map_rows = report.header.controllers.len().div_ceil(MAP_COLUMNS) as u32;
    let (maps, envelopes) = rest.split_vertically(MAP_HEIGHT * map_rows);
    let halves = ecdf.split_evenly((1, 2));
    for (area, figure) in halves.iter().zip(["isi", "max_abs_error"]) {
        draw_ecdf(area, report, results, figure)?;
    }
    draw_maps(&maps, report, results)?;
    draw_envelopes(&envelopes, &report.header, &results.envelope)?;
    root.present()
}

/// The ECDF of one figure for every controller, on a log axis.
fn draw_ecdf<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    report: &Report,
    results: &Results,
    figure: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let read = FIGURES.iter().find(|(n, _)| *n == figure).map(|(_, r)| *r).unwrap_or(|o| o.isi);
    let bound = report.header.bounds.iter().find(|(n, _)| n == figure).map(|(_, b)| *b);
    let curves: Vec<Vec<f64>> = (0..report.controllers.len())
        .map(|c| {
            let mut v: Vec<f64> =
                results.records.iter().map(|r| read(&r.outcomes[c])).filter(|v| *v > 0.0 && v.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            v.iter().map(|x| x.log10()).collect()
        })
        .collect();
    let all = curves.iter().flatten().copied().chain(bound.map(f64::log10));
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo.floor(), hi.ceil().max(lo.floor() + 1.0)) } else { (-6.0, 0.0) };
    let name = if figure == "isi" { "ISI" } else { "max |y - y*|" };
    let mut chart = ChartBuilder::on(area)
        .caption(format!("share of runs with {name} at most x"), ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(lo..hi, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc(format!("{name} (log scale)"))
        .y_desc("share of runs")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(RGBColor(235, 235, 235))
        .x_label_formatter(&|v: &f64| format!("{:.0e}", 10f64.powf(*v)))
        .draw()?;
    let runs = results.records.len().max(1) as f64;
    for (c, curve) in curves.iter().enumerate() {
        let colour = COLOURS[c % COLOURS.len()];
        // A step at each run's value; runs with a non-finite figure never reach it.
        let mut points = vec![(lo, 0.0)];
        for (i, &x) in curve.iter().enumerate() {
            points.push((x, i as f64 / runs));
            points.push((x, (i + 1) as f64 / runs));
        }
        points.push((hi, curve.len() as f64 / runs));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(report.controllers[c].name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
    }
    if let Some(b) = bound {
        let style = BLACK.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(vec![(b.log10(), 0.0), (b.log10(), 1.0)], 8, 6, style))?
            .label("the bound")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight, 18)
}

/// The two factors the ranking weighs most, over all controllers (None with fewer than
/// one factor; the second is None with one).
fn map_axes(report: &Report) -> Option<(usize, Option<usize>)> {
    let factors = &report.header.factors;
    let mut weight = vec![0.0; factors.len()];
    for c in &report.controllers {
        for s in &c.sensitivity {
            if let Some(f) = factors.iter().position(|f| f.label == s.factor) {
                weight[f] += s.failing.unwrap_or(0.0).abs() + s.isi.unwrap_or(0.0).abs();
            }
        }
    }
    let mut order: Vec<usize> = (0..factors.len()).collect();
    order.sort_by(|&a, &b| weight[b].total_cmp(&weight[a]));
    Some((*order.first()?, order.get(1).copied()))
}

fn draw_maps<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    report: &Report,
    results: &Results,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let Some((fx, fy)) = map_axes(report) else { return Ok(()) };
    let rows = report.controllers.len().div_ceil(MAP_COLUMNS);
    let panels = area.split_evenly((rows, MAP_COLUMNS));
    let factors = &report.header.factors;
    let value = |r: &super::runs::Record, f: Option<usize>| f.map_or(0.0, |f| r.draw.values[f]);
    let extent = |f: Option<usize>| {
        let (lo, hi) = results
            .records
            .iter()
            .map(|r| value(r, f))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        let pad = if hi > lo { 0.04 * (hi - lo) } else { lo.abs().max(1.0) * 0.1 };
        if lo.is_finite() { (lo - pad, hi + pad) } else { (-1.0, 1.0) }
    };
    let ((x0, x1), (y0, y1)) = (extent(Some(fx)), extent(fy));
    for (c, panel) in report.controllers.iter().enumerate() {
        let caption = format!("{}: {} of {} runs pass", panel.name, panel.passed, panel.runs);
        let mut chart = ChartBuilder::on(&panels[c])
            .caption(caption, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(factors[fx].label.as_str())
            .y_desc(fy.map_or("", |f| factors[f].label.as_str()))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(240, 240, 240))
            .x_labels(6)
            .y_labels(6)
            .x_label_formatter(&|v: &f64| tick(*v, x0, x1))
            .y_label_formatter(&|v: &f64| tick(*v, y0, y1))
            .draw()?;
        let (passed, failed): (Vec<_>, Vec<_>) = results.records.iter().partition(|r| r.outcomes[c].passed());
        chart
            .draw_series(passed.iter().map(|r| Circle::new((value(r, Some(fx)), value(r, fy)), 2, PASS.filled())))?
            .label("passed")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, PASS.filled()));
        // Failures drawn last, larger, so that none hides behind a pass.
        chart
            .draw_series(
                failed.iter().map(|r| Cross::new((value(r, Some(fx)), value(r, fy)), 4, FAIL.stroke_width(2))),
            )?
            .label("failed")
            .legend(|(x, y)| Cross::new((x + 10, y), 4, FAIL.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::UpperRight, 16)?;
    }
    Ok(())
}

/// The 5 %, 50 % and 95 % points of the error at each envelope time, per controller and
/// output, each on its own scale (one shared scale would flatten all but the worst).
fn draw_envelopes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    header: &Header,
    envelope: &Envelope,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let panels = area.split_evenly((header.controllers.len() * envelope.outputs, 1));
    let points = envelope.samples.len();
    let band = |c: usize, o: usize| -> Vec<(f64, f64, f64, f64)> {
        (0..points)
            .filter_map(|p| {
                let t = envelope.samples[p] as f64 * envelope.dt;
                let q = |q| envelope.quantile(c, o, p, q);
                Some((t, q(0.05)?, q(0.5)?, q(0.95)?))
            })
            .collect()
    };
    let all: Vec<Vec<(f64, f64, f64, f64)>> = (0..header.controllers.len())
        .flat_map(|c| (0..envelope.outputs).map(move |o| (c, o)))
        .map(|(c, o)| band(c, o))
        .collect();
    let t_end = envelope.samples.last().map_or(1.0, |&k| k as f64 * envelope.dt).max(envelope.dt);
    for (i, (panel, series)) in panels.iter().zip(&all).enumerate() {
        let (c, o) = (i / envelope.outputs, i % envelope.outputs);
        let colour = COLOURS[c % COLOURS.len()];
        let reach = series.iter().map(|&(_, lo, _, hi)| lo.abs().max(hi.abs())).fold(0.0, f64::max);
        let reach = if reach > 0.0 && reach.is_finite() { 1.08 * reach } else { 1.0 };
        let output = if envelope.outputs > 1 { format!(", output {}", o + 1) } else { String::new() };
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{}{output}: tracking error y - y*, median and 5-95 % of the runs", header.controllers[c]),
                ("sans-serif", 22),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(96)
            .build_cartesian_2d(0.0..t_end, -reach..reach)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("y - y*")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(240, 240, 240))
            .x_labels(20)
            .y_labels(5)
            .y_label_formatter(&|v: &f64| tick(*v, -reach, reach))
            .draw()?;
        let outline: Vec<(f64, f64)> = series
            .iter()
            .map(|&(t, lo, _, _)| (t, lo))
            .chain(series.iter().rev().map(|&(t, _, _, hi)| (t, hi)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(outline, colour.mix(0.3).filled())))?;
        chart.draw_series(LineSeries::new(series.iter().map(|&(t, _, m, _)| (t, m)), colour.stroke_width(2)))?;
    }
    Ok(())
}
