//! The paper's figure set (Figs. 4-14): for each output, the output against its
//! reference and the tracking error; each input as applied; the ISI over time. Every
//! controller of a run is drawn in each panel, in its own colour, with a legend.
//!
//! SVG or PNG, chosen by the file's extension. Text is drawn with a subset of DejaVu Sans
//! built into the binary (`fonts/`, with its licence), so a PNG renders the same on a
//! machine without any fonts installed. Long runs are thinned to the minimum and maximum
//! of each of [`BUCKETS`] time buckets per series, which keeps every peak a reader would
//! look for while keeping an 18 s run at 1 kHz a small file.

use super::run::{Simulation, Trace};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

/// The time buckets a series is thinned to.
pub const BUCKETS: usize = 1500;

const FONT: &[u8] = include_bytes!("fonts/DejaVuSans-subset.ttf");
const WIDTH: u32 = 1400;
const PANEL_HEIGHT: u32 = 330;

/// Colours of the controllers, in order (Matplotlib's "tab10").
pub(crate) const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The image formats `--plot` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

/// The format for a file name, by its extension (`.svg` or `.png`, any case).
pub fn format_of(path: &Path) -> Option<Format> {
    let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
    match ext.as_str() {
        "svg" => Some(Format::Svg),
        "png" => Some(Format::Png),
        _ => None,
    }
}

struct Series {
    label: String,
    colour: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

struct Panel {
    title: String,
    y_label: String,
    series: Vec<Series>,
    /// The values are log10 of what is shown; the ticks read as the values.
    log: bool,
}

/// Draws the figure set of `traces` (runs of `sim`'s scenario) into `path`.
pub fn plot(path: &Path, sim: &Simulation, traces: &[Trace], title: &str) -> Result<(), String> {
    let panels = panels(sim, traces);
    let height = PANEL_HEIGHT * panels.len() as u32 + 60;
    match prepare(path)? {
        Format::Svg => draw(SVGBackend::new(path, (WIDTH, height)).into_drawing_area(), &panels, title, sim, false)
            .map_err(|e| e.to_string()),
        // The bitmap backend joins the segments of a wide polyline with miters, which
        // spike far past the data where a noisy signal turns sharply: draw it segment by
        // segment there.
        Format::Png => draw(BitMapBackend::new(path, (WIDTH, height)).into_drawing_area(), &panels, title, sim, true)
            .map_err(|e| e.to_string()),
    }
    .map_err(|e| format!("cannot draw `{}`: {e}", path.display()))
}

/// Registers the built-in font (once), checks the file's format and that it can be
/// created: the backends report a file they cannot create as a nested Debug dump.
pub(crate) fn prepare(path: &Path) -> Result<Format, String> {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        // The font is ours and valid; if it were not, text would be missing, not wrong.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
    let format = format_of(path).ok_or_else(|| format!("`{}`: the plot must be a .svg or a .png", path.display()))?;
    std::fs::File::create(path).map_err(|e| format!("cannot write the plot `{}`: {e}", path.display()))?;
    Ok(format)
}

/// A chart's legend in the figures' style: a light box at `position`, labels in `size`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", size))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
}

/// Run `i`'s curve of `values`, in its controller's colour.
fn line(i: usize, trace: &Trace, values: &[f64]) -> Series {
    Series {
        label: trace.controller.clone(),
        colour: COLOURS[i % COLOURS.len()],
        dashed: false,
        points: thin(&trace.time, values),
    }
}

fn panels(sim: &Simulation, traces: &[Trace]) -> Vec<Panel> {
    let mut panels = Vec::new();
    for (o, name) in sim.output_names.iter().enumerate() {
        let mut series = Vec::new();
        if let Some(first) = traces.first() {
            series.push(Series {
                label: format!("{name}* (reference)"),
                colour: BLACK,
                dashed: true,
                points: thin(&first.time, &first.references[o]),
            });
        }
        series.extend(traces.iter().enumerate().map(|(i, t)| line(i, t, &t.outputs[o])));
        panels.push(Panel {
            title: format!("output {name} and its reference {name}*"),
            y_label: name.clone(),
            series,
            log: false,
        });
    }
    for (o, name) in sim.output_names.iter().enumerate() {
        let series = traces
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let error: Vec<f64> = t.outputs[o].iter().zip(&t.references[o]).map(|(y, r)| y - r).collect();
                line(i, t, &error)
            })
            .collect();
        panels.push(Panel {
            title: format!("tracking error {name} - {name}*"),
            y_label: format!("{name} - {name}*"),
            series,
            log: false,
        });
    }
    for (j, name) in sim.input_names.iter().enumerate() {
        let series = traces.iter().enumerate().map(|(i, t)| line(i, t, &t.inputs[j])).collect();
        panels.push(Panel {
            title: format!("control input {name} (as applied)"),
            y_label: name.clone(),
            series,
            log: false,
        });
    }
    if let Some(panel) = range_panel(sim, traces) {
        panels.push(panel);
    }
    panels.push(isi_panel(traces));
    panels
}

/// The ISI of every run; on a log scale where the runs' final ISIs span more than two
/// decades (a linear axis would show the smaller ones as 0).
fn isi_panel(traces: &[Trace]) -> Panel {
    let finals: Vec<f64> = traces.iter().filter_map(|t| t.isi.last().copied()).filter(|v| *v > 0.0).collect();
    let (lo, hi) = finals.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let log = finals.len() > 1 && hi / lo > 100.0;
    // On the log scale, three decades below the smallest final ISI is the floor (early
    // on every ISI starts from 0).
    let floor = (lo / 1e3).log10();
    let series = traces
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if log {
                let values: Vec<f64> =
                    t.isi.iter().map(|&v| if v > 0.0 { v.log10().max(floor) } else { floor }).collect();
                line(i, t, &values)
            } else {
                line(i, t, &t.isi)
            }
        })
        .collect();
    let title = if log {
        "ISI(t), the integral of (y - y*)^2 (eq. 20), log scale"
    } else {
        "ISI(t), the integral of (y - y*)^2 (eq. 20)"
    };
    Panel { title: title.into(), y_label: "ISI".into(), series, log }
}

/// How far each run takes the plant's states towards their declared ranges: the largest
/// |x - centre| / half-width over the states that declare one (1: at a bound), if any do.
fn range_panel(sim: &Simulation, traces: &[Trace]) -> Option<Panel> {
    let ranged: Vec<(usize, f64, f64)> = sim
        .state_ranges
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.map(|(lo, hi)| (i, 0.5 * (lo + hi), 0.5 * (hi - lo))))
        .filter(|&(_, _, half)| half > 0.0 && half.is_finite())
        .collect();
    if ranged.is_empty() {
        return None;
    }
    let mut series: Vec<Series> = traces
        .iter()
        .enumerate()
        .map(|(c, t)| {
            let use_: Vec<f64> = (0..t.time.len())
                .map(|k| ranged.iter().map(|&(i, mid, half)| (t.states[i][k] - mid).abs() / half).fold(0.0, f64::max))
                .collect();
            line(c, t, &use_)
        })
        .collect();
    if let Some(first) = traces.first() {
        let bound = vec![1.0; first.time.len()];
        series.push(Series {
            label: "a declared bound".into(),
            colour: BLACK,
            dashed: true,
            points: thin(&first.time, &bound),
        });
    }
    let names: Vec<&str> = ranged.iter().map(|&(i, ..)| sim.state_names[i].as_str()).collect();
    Some(Panel {
        title: format!("range use: max |x - centre| / half-width over {}", names.join(", ")),
        y_label: "range use".into(),
        series,
        log: false,
    })
}

/// A tick label with the digits its axis needs: `lo..hi` holds about 7 ticks. Fixed
/// decimals for magnitudes in [1e-3, 1e5), else scientific; a value that rounds to 0 is `0`.
pub(crate) fn tick(v: f64, lo: f64, hi: f64) -> String {
    let step = ((hi - lo) / 7.0).abs();
    let magnitude = lo.abs().max(hi.abs());
    if step == 0.0 || !step.is_finite() {
        return format!("{v}");
    }
    if v.abs() < step * 1e-6 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&magnitude) {
        let decimals = (-step.log10()).ceil().max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        let digits = ((magnitude / step).log10().ceil().max(0.0) as usize).min(6);
        format!("{v:.digits$e}")
    }
}

/// The minimum and the maximum of each of [`BUCKETS`] equal runs of samples, in time
/// order (every sample when there are fewer than twice as many).
fn thin(time: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let n = time.len().min(values.len());
    if n <= 2 * BUCKETS {
        return (0..n).map(|k| (time[k], values[k])).collect();
    }
    let mut points = Vec::with_capacity(2 * BUCKETS + 1);
    for b in 0..BUCKETS {
        let (start, end) = (b * n / BUCKETS, ((b + 1) * n / BUCKETS).max(b * n / BUCKETS + 1));
        let (mut lo, mut hi) = (start, start);
        for k in start..end {
            if values[k] < values[lo] {
                lo = k;
            }
            if values[k] > values[hi] {
                hi = k;
            }
        }
        let (first, second) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        points.push((time[first], values[first]));
        if second != first {
            points.push((time[second], values[second]));
        }
    }
    points.push((time[n - 1], values[n - 1]));
    points
}

fn range(panel: &Panel) -> (f64, f64) {
    let values = panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 { 0.06 * span } else { lo.abs().max(1.0) * 0.1 };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[Panel],
    title: &str,
    sim: &Simulation,
    segments: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 30))?;
    let areas = root.split_evenly((panels.len(), 1));
    let t_end = sim.scenario.duration;
    for (area, panel) in areas.iter().zip(panels) {
        let (lo, hi) = range(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 24))
            .margin_left(16)
            .margin_right(28)
            .margin_top(6)
            .margin_bottom(6)
            .x_label_area_size(48)
            .y_label_area_size(96)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .x_labels(20)
            .y_labels(7)
            .y_label_formatter(&|v: &f64| if panel.log { format!("{:.0e}", 10f64.powf(*v)) } else { tick(*v, lo, hi) })
            .draw()?;
        for s in &panel.series {
            let style = ShapeStyle::from(&s.colour).stroke_width(2);
            let points: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| p.1.is_finite()).collect();
            let colour = s.colour;
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(points, 10, 6, style))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2)));
            } else if segments {
                chart
                    .draw_series(points.windows(2).map(|w| PathElement::new(vec![w[0], w[1]], style)))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
            } else {
                chart
                    .draw_series(LineSeries::new(points, style))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 18)?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn ticks_keep_the_digits_their_axis_needs() {
        // An ISI axis ending at 1.67e-5: every tick distinct, none "0.0" but the origin.
        let (lo, hi) = (0.0, 1.67e-5);
        let labels: Vec<String> = (0..=7).map(|k| tick(k as f64 * 2.5e-6, lo, hi)).collect();
        assert_eq!(labels[0], "0");
        assert_eq!(labels[1], "2.5e-6");
        let mut distinct = labels.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), labels.len(), "{labels:?}");
        // An error axis: no "-0.0", and as many decimals as the step has.
        assert_eq!(tick(-1e-17, -0.4, 0.25), "0");
        assert_eq!(tick(-0.1, -0.4, 0.25), "-0.10");
        assert_eq!(tick(1.5, 0.0, 1.6), "1.5");
        assert_eq!(tick(200000.0, 0.0, 1e6), "2.0e5");
    }
}
