//! What a run leaves behind: the CSV of every sample, the JSON summary, the table.
//!
//! The CSV has one row per control sample and a header: `t`, then for each output
//! `NAME_ref` and `NAME`, then each input (as applied), then each plant state, by their
//! names in the models (for the paper: `t,y_ref,y,V,theta1,omega1,theta2,omega2`), then
//! the signals the controller logs, if any. Numbers are Rust's shortest round-trip form,
//! so reading the file back gives the simulated values exactly.

use super::run::{Simulation, Summary, Trace};
use serde::Serialize;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The CSV header (see the module doc).
pub fn csv_header(sim: &Simulation, trace: &Trace) -> Vec<String> {
    let mut header = vec!["t".to_string()];
    for name in &sim.output_names {
        header.push(format!("{name}_ref"));
        header.push(name.clone());
    }
    header.extend(sim.input_names.iter().cloned());
    header.extend(sim.state_names.iter().cloned());
    header.extend(trace.log.iter().map(|(name, _)| name.clone()));
    header
}

/// Writes the trace as CSV.
pub fn write_csv(sim: &Simulation, trace: &Trace, mut out: impl Write) -> io::Result<()> {
    writeln!(out, "{}", csv_header(sim, trace).join(","))?;
    let mut columns: Vec<&[f64]> = vec![&trace.time];
    for (r, y) in trace.references.iter().zip(&trace.outputs) {
        columns.push(r);
        columns.push(y);
    }
    columns.extend(trace.inputs.iter().map(Vec::as_slice));
    columns.extend(trace.states.iter().map(Vec::as_slice));
    columns.extend(trace.log.iter().map(|(_, v)| v.as_slice()));
    let mut line = String::new();
    for k in 0..trace.time.len() {
        line.clear();
        for (i, c) in columns.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            // `{}` of an f64 is its shortest round-trip representation.
            use std::fmt::Write as _;
            let _ = write!(line, "{}", c.get(k).copied().unwrap_or(f64::NAN));
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Where the CSV of `controller` goes: `out` itself for a single controller, else
/// `out` with `.<controller>` before its extension (`paper.csv` -> `paper.fl.csv`).
pub fn csv_path(out: &Path, controller: &str, several: bool) -> PathBuf {
    if !several {
        return out.to_path_buf();
    }
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}.{controller}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{controller}"),
    };
    out.with_file_name(name)
}

/// The `--json` document.
#[derive(Debug, Serialize)]
pub struct JsonReport<'a> {
    /// The controllers' model.
    pub model: &'a str,
    /// The plant's model (the same unless the scenario names another).
    pub plant: &'a str,
    pub scenario: &'a str,
    pub duration: f64,
    pub sample_time: f64,
    pub samples: usize,
    pub controllers: Vec<&'a Summary>,
}

/// The comparison table: one row per controller.
///
/// ```text
/// controller          ISI    max |y - y*|    peak |u|  status
/// zero            19.4848          1.5708      0.0000  OK
/// ```
pub fn render_table(summaries: &[&Summary]) -> String {
    let width = summaries.iter().map(|s| s.controller.len()).max().unwrap_or(0).max("controller".len());
    let mut out =
        format!("{:<width$}  {:>12}  {:>12}  {:>10}  status\n", "controller", "ISI", "max |y - y*|", "peak |u|");
    for s in summaries {
        let mut status = if s.status.is_empty() { "OK".to_string() } else { s.status.join(" | ") };
        if let Some(e) = &s.out_of_range {
            status += &format!(
                " ({} = {} left [{}, {}] at t = {:.3} s)",
                e.state,
                figure(e.value).trim(),
                e.range[0],
                e.range[1],
                e.time
            );
        }
        if let Some(trip) = &s.fault {
            status += &format!(" (tripped at t = {:.3} s: {}; the safe output from then on)", trip.time, trip.reason);
        }
        if let Some(t) = s.diverged_at {
            status += &format!(" (diverged at t = {t:.3} s)");
        }
        out += &format!(
            "{:<width$}  {:>12}  {:>12}  {:>10}  {status}\n",
            s.controller,
            figure(s.isi),
            figure(s.max_abs_error),
            figure(s.peak_input)
        );
    }
    out
}

/// A figure for the table: four decimals, or scientific notation where those would hide
/// it.
fn figure(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) { format!("{v:.3e}") } else { format!("{v:.4}") }
}
