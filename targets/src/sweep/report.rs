//! What a sweep reports, from its records and envelope alone (so a merged sweep reports
//! what the whole one does): per controller the pass rate with Wilson's 95 % interval,
//! the quantiles of each figure, the failures by criterion, the worst run with the
//! `liectl sim` command that reproduces it, and a sensitivity ranking of the factors.
//!
//! A part of a sweep (`--shard K/N`) is written as a [`Part`]: what was swept, which runs,
//! their records and envelope. `liectl sweep merge` checks that the parts are of one sweep
//! and cover its runs once each.

use super::runs::{Envelope, Outcome, Record, Results, json_f64};
use super::spec::{Target, perturbation};
use super::stats::{quantile, sorted, spearman, wilson};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// What was swept: enough to name every run and to reproduce it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The files as given on the command line.
    pub model: String,
    pub scenario: String,
    pub sweep: String,
    pub plant: String,
    pub controllers: Vec<String>,
    pub factors: Vec<FactorInfo>,
    pub seed: u64,
    /// The whole sweep's runs (a shard runs a slice of them).
    pub runs: u64,
    /// The bounds, as the report states them.
    pub bounds: Vec<(String, f64)>,
    pub settling_band: f64,
}

/// A factor as the report names it, what it sets and the value it varies around.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactorInfo {
    pub label: String,
    pub target: Target,
    pub nominal: f64,
}

/// A part of a sweep, as `--shard` writes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    pub header: Header,
    /// The runs this part holds, `[start, end)`.
    pub runs: [u64; 2],
    pub records: Vec<Record>,
    pub envelope: Envelope,
}

/// The runs `K` of `N` shards holds: the K-th of N slices as even as can be.
pub fn shard_range(k: u64, n: u64, runs: u64) -> std::ops::Range<u64> {
    let at = |i: u64| ((i as u128 * runs as u128) / n as u128) as u64;
    at(k - 1)..at(k)
}

/// The parts joined into the whole sweep's results, or why they do not make one.
pub fn merge(parts: Vec<Part>) -> Result<(Header, Results), String> {
    let Some(first) = parts.first() else { return Err("no parts to merge".into()) };
    let header = first.header.clone();
    let mut envelope = first.envelope.clone();
    envelope.counts.iter_mut().for_each(|c| *c = 0);
    let mut ranges = Vec::new();
    let mut records = Vec::new();
    for (i, part) in parts.into_iter().enumerate() {
        if part.header != header {
            return Err(format!(
                "part {} is of another sweep than part 1 (its files, factors, seed or bounds differ)",
                i + 1
            ));
        }
        if part.envelope.counts.len() != envelope.counts.len() {
            return Err(format!("part {}'s envelope is of another shape than part 1's", i + 1));
        }
        envelope.merge(&part.envelope);
        ranges.push(part.runs);
        records.extend(part.records);
    }
    ranges.sort();
    let mut next = 0;
    for [start, end] in ranges {
        if start != next {
            return Err(if start < next {
                format!("runs {start} to {} are in two parts", next.min(end) - 1)
            } else {
                format!("runs {next} to {} are in no part", start - 1)
            });
        }
        next = end;
    }
    if next != header.runs {
        return Err(format!("runs {next} to {} are in no part", header.runs - 1));
    }
    records.sort_by_key(|r| r.draw.run);
    Ok((header, Results { records, envelope }))
}

/// The report of a whole sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub header: Header,
    pub controllers: Vec<ControllerReport>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControllerReport {
    pub name: String,
    pub runs: u64,
    pub passed: u64,
    #[serde(serialize_with = "json_f64::serialize")]
    pub pass_rate: f64,
    /// Wilson's 95 % interval of the pass rate.
    pub interval: [f64; 2],
    /// How many runs failed each criterion (a run may fail several).
    pub failures: Vec<(String, u64)>,
    pub figures: Vec<FigureStats>,
    pub worst: Option<Worst>,
    /// The factors, the most telling first.
    pub sensitivity: Vec<Sensitivity>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FigureStats {
    pub name: &'static str,
    #[serde(serialize_with = "json_f64::serialize")]
    pub p50: f64,
    #[serde(serialize_with = "json_f64::serialize")]
    pub p95: f64,
    #[serde(serialize_with = "json_f64::serialize")]
    pub p99: f64,
    #[serde(serialize_with = "json_f64::serialize")]
    pub max: f64,
}

/// The run that failed worst (or, with none failing, came closest to a bound).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Worst {
    pub run: u64,
    pub values: Vec<(String, f64)>,
    pub outcome: Outcome,
    /// The `liectl sim` command line that runs it again, bit for bit.
    pub command: String,
}

/// Spearman's rank correlation of a factor with the ISI and with failing (1) or not (0);
/// None where either does not vary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sensitivity {
    pub factor: String,
    pub isi: Option<f64>,
    pub failing: Option<f64>,
}

impl Sensitivity {
    /// How much the factor tells: the larger of its two correlations' sizes.
    fn weight(&self) -> f64 {
        self.isi.unwrap_or(0.0).abs().max(self.failing.unwrap_or(0.0).abs())
    }
}

/// How to read a figure from an outcome.
pub type Read = fn(&Outcome) -> f64;

/// The figures, as the reports name them, and how to read each from an outcome.
pub const FIGURES: [(&str, Read); 4] = [
    ("isi", |o| o.isi),
    ("max_abs_error", |o| o.max_abs_error),
    ("peak_input", |o| o.peak_input),
    ("settling_time", |o| o.settling_time),
];

/// The report of `results` (records in run order).
pub fn report(header: &Header, results: &Results) -> Report {
    let records = &results.records;
    let controllers = header
        .controllers
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let outcomes: Vec<&Outcome> = records.iter().map(|r| &r.outcomes[c]).collect();
            let runs = outcomes.len() as u64;
            let passed = outcomes.iter().filter(|o| o.passed()).count() as u64;
            let mut failures: Vec<(String, u64)> = Vec::new();
            for o in &outcomes {
                for f in &o.failed {
                    match failures.iter_mut().find(|(n, _)| n == f) {
                        Some((_, count)) => *count += 1,
                        None => failures.push((f.clone(), 1)),
                    }
                }
            }
            let figures = FIGURES
                .iter()
                .map(|&(name, read)| {
                    let v = sorted(outcomes.iter().map(|o| read(o)));
                    FigureStats {
                        name,
                        p50: quantile(&v, 0.5),
                        p95: quantile(&v, 0.95),
                        p99: quantile(&v, 0.99),
                        max: v.last().copied().unwrap_or(f64::NAN),
                    }
                })
                .collect();
            let worst = worst(header, records, c).map(|r| Worst {
                run: r.draw.run,
                values: header.factors.iter().map(|f| f.label.clone()).zip(r.draw.values.iter().copied()).collect(),
                outcome: r.outcomes[c].clone(),
                command: command(
                    header,
                    name,
                    &perturbation(header.factors.iter().map(|f| &f.target), &r.draw).sim_options(),
                ),
            });
            let isi: Vec<f64> = outcomes.iter().map(|o| o.isi).collect();
            let failing: Vec<f64> = outcomes.iter().map(|o| f64::from(u8::from(!o.passed()))).collect();
            let mut sensitivity: Vec<Sensitivity> = header
                .factors
                .iter()
                .enumerate()
                .map(|(f, factor)| {
                    let values: Vec<f64> = records.iter().map(|r| r.draw.values[f]).collect();
                    Sensitivity {
                        factor: factor.label.clone(),
                        isi: spearman(&values, &isi),
                        failing: spearman(&values, &failing),
                    }
                })
                .collect();
            sensitivity.sort_by(|a, b| b.weight().total_cmp(&a.weight()));
            ControllerReport {
                name: name.clone(),
                runs,
                passed,
                pass_rate: if runs == 0 { f64::NAN } else { passed as f64 / runs as f64 },
                interval: wilson(passed, runs),
                failures,
                figures,
                worst,
                sensitivity,
            }
        })
        .collect();
    Report { header: header.clone(), controllers }
}

/// The worst run of controller `c`: a fault first (the earliest run), then the largest
/// ratio of a figure to its bound, ties (runs that never settled, say) broken by the
/// larger ISI; with no bounds, the largest ISI.
fn worst<'r>(header: &Header, records: &'r [Record], c: usize) -> Option<&'r Record> {
    let score = |o: &Outcome| -> (f64, f64) {
        let ratios = header
            .bounds
            .iter()
            .filter_map(|(name, bound)| FIGURES.iter().find(|(n, _)| n == name).map(|(_, read)| read(o) / bound));
        let ratio = ratios.fold(f64::NEG_INFINITY, f64::max);
        // A NaN figure is as bad as a fault.
        if o.fault.is_some() || ratio.is_nan() || o.isi.is_nan() {
            return (f64::INFINITY, f64::INFINITY);
        }
        (ratio, o.isi)
    };
    // The first of the worst: runs are in order, so ties go to the earliest.
    let mut best: Option<(&Record, (f64, f64))> = None;
    for r in records {
        let s = score(&r.outcomes[c]);
        if best.is_none_or(|(_, b)| s.0 > b.0 || (s.0 == b.0 && s.1 > b.1)) {
            best = Some((r, s));
        }
    }
    best.map(|(r, _)| r)
}

/// `liectl sim MODEL --controller NAME --scenario SCENARIO OPTIONS`.
fn command(header: &Header, controller: &str, options: &str) -> String {
    let quote = |s: &str| {
        if s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+".contains(c)) {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let mut line = format!(
        "liectl sim {} --controller {} --scenario {}",
        quote(&header.model),
        quote(controller),
        quote(&header.scenario)
    );
    if !options.is_empty() {
        line += " ";
        line += options;
    }
    line
}

/// A figure's name in the table, with its unit.
fn figure_title(name: &str) -> &'static str {
    match name {
        "isi" => "ISI",
        "max_abs_error" => "max |y - y*|",
        "peak_input" => "peak |u|",
        _ => "settling time (s)",
    }
}

/// A number in the table: 4 significant digits, NaN spelled out.
fn num(v: f64) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.fract() == 0.0 && v.abs() < 1e6 {
        return format!("{v:.0}");
    }
    if (1e-3..1e5).contains(&v.abs()) {
        let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        return format!("{v:.digits$}");
    }
    format!("{v:.3e}")
}

/// The report as the terminal shows it.
pub fn render_table(report: &Report) -> String {
    let h = &report.header;
    let mut out = String::new();
    let _ = writeln!(out, "{} runs of `{}` on the plant `{}`, seed {}", h.runs, h.scenario, h.plant, h.seed);
    let factors: Vec<String> = h.factors.iter().map(|f| f.label.clone()).collect();
    let _ = writeln!(out, "varied: {}", if factors.is_empty() { "nothing".into() } else { factors.join(", ") });
    let mut bounds: Vec<String> =
        h.bounds.iter().map(|(name, b)| format!("{} <= {}", figure_title(name), num(*b))).collect();
    bounds.push("no fault".into());
    let _ = writeln!(out, "a run passes with {}\n", bounds.join(", "));
    let _ = writeln!(out, "{:<12} {:>13} {:>9}  95 % interval", "controller", "passed", "rate");
    for c in &report.controllers {
        let _ = writeln!(
            out,
            "{:<12} {:>13} {:>8.1}%  [{:.1}, {:.1}] %",
            c.name,
            format!("{}/{}", c.passed, c.runs),
            100.0 * c.pass_rate,
            100.0 * c.interval[0],
            100.0 * c.interval[1]
        );
    }
    for (f, &(name, _)) in FIGURES.iter().enumerate() {
        let _ = writeln!(out, "\n{:<12} {:>11} {:>11} {:>11} {:>11}", figure_title(name), "p50", "p95", "p99", "max");
        for c in &report.controllers {
            let s = &c.figures[f];
            let _ = writeln!(
                out,
                "{:<12} {:>11} {:>11} {:>11} {:>11}",
                c.name,
                num(s.p50),
                num(s.p95),
                num(s.p99),
                num(s.max)
            );
        }
    }
    let _ = writeln!(out);
    for c in &report.controllers {
        if c.failures.is_empty() {
            let _ = writeln!(out, "{}: no failures", c.name);
        } else {
            let list: Vec<String> = c.failures.iter().map(|(n, k)| format!("{n} {k}")).collect();
            let _ = writeln!(out, "{}: failures by criterion: {}", c.name, list.join(", "));
        }
        if let Some(w) = &c.worst {
            let values: Vec<String> = w.values.iter().map(|(l, v)| format!("{l} = {}", num(*v))).collect();
            let why = match (&w.outcome.fault, w.outcome.failed.is_empty()) {
                (Some(f), _) => f.clone(),
                (None, true) => "it passed".into(),
                (None, false) => format!("failed {}", w.outcome.failed.join(", ")),
            };
            let _ = writeln!(out, "  worst: run {} ({}): {why}", w.run, values.join(", "));
            let _ = writeln!(out, "    {}", w.command);
        }
        let ranked: Vec<String> = c
            .sensitivity
            .iter()
            .take(3)
            .map(|s| {
                let r = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:+.2}"));
                format!("{} (ISI {}, failing {})", s.factor, r(s.isi), r(s.failing))
            })
            .collect();
        if !ranked.is_empty() {
            let _ = writeln!(out, "  most telling (Spearman): {}", ranked.join("; "));
        }
    }
    out
}

/// One row per run: its index, each factor's value, each controller's figures and
/// whether it passed.
pub fn write_csv(header: &Header, records: &[Record], mut w: impl std::io::Write) -> std::io::Result<()> {
    let mut columns: Vec<String> = vec!["run".into()];
    columns.extend(header.factors.iter().map(|f| f.label.clone()));
    for c in &header.controllers {
        columns.extend(FIGURES.iter().map(|(n, _)| format!("{c}.{n}")));
        columns.push(format!("{c}.passed"));
    }
    writeln!(w, "{}", columns.join(","))?;
    for r in records {
        let mut row = vec![r.draw.run.to_string()];
        row.extend(r.draw.values.iter().map(|v| format!("{v:?}")));
        for o in &r.outcomes {
            row.extend(FIGURES.iter().map(|(_, read)| format!("{:?}", read(o))));
            row.push(u8::from(o.passed()).to_string());
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}
