//! `liectl sweep` and `liectl sweep merge`: the command line around [`liectl_targets::sweep`].

use crate::{INVALID_MODEL, compiled_model, file_errors, load_scenario, print_stdout, read_source, usage_error};
use liectl_dsl::{diag, lie};
use liectl_targets::sim;
use liectl_targets::sweep::report::{self, FactorInfo, Header, Part, Report};
use liectl_targets::sweep::runs::{self, Results};
use liectl_targets::sweep::{plot, spec};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// What a sweep writes.
#[derive(clap::Args, Debug)]
pub struct Outputs {
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write one row per run (its factors, each controller's figures) as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Draw the ECDFs, the failure map and the error envelopes as SVG or PNG.
    #[arg(long, value_name = "OUT.svg|OUT.png")]
    pub plot: Option<PathBuf>,
}

/// The sweep's own options.
#[derive(clap::Args, Debug)]
pub struct Options {
    /// Runs in all (default: the sweep file's `runs`).
    #[arg(long)]
    pub runs: Option<u64>,
    /// The seed of every run's randomness (default: the sweep file's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Threads (default: every core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only the K-th of N disjoint slices of the runs, and print it as a part for
    /// `liectl sweep merge` (JSON).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
}

/// The files a sweep reads.
pub struct Files<'a> {
    pub model: &'a Path,
    pub controller: &'a str,
    pub scenario: &'a Path,
    pub sweep: &'a Path,
}

fn shard(text: &str) -> Result<(u64, u64), String> {
    let parsed = text.split_once('/').and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((k, n)) if (1..=n).contains(&k) => Ok((k, n)),
        _ => Err(format!("--shard: expected K/N with 1 <= K <= N, such as 2/4, found `{text}`")),
    }
}

pub fn sweep(files: Files, options: Options, outputs: Outputs) -> ExitCode {
    let shard = match options.shard.as_deref().map(shard).transpose() {
        Ok(s) => s,
        Err(e) => return usage_error(e),
    };
    if shard.is_some() && (outputs.json || outputs.csv.is_some() || outputs.plot.is_some()) {
        return usage_error(
            "--shard prints its part for `liectl sweep merge`; give --json, --csv and --plot to the merge",
        );
    }
    if let Err(e) = check_plot(&outputs) {
        return e;
    }
    let (model_file, compiled) = match compiled_model(files.model, &lie::Options::default()) {
        Ok(a) => a,
        Err(code) => return code,
    };
    let analyzed = &compiled.analyzed;
    let names = match sim::controller_names(analyzed, files.controller) {
        Ok(n) => n,
        Err(e) => return usage_error(format_args!("--controller: {e}")),
    };
    let simulation = match load_scenario(analyzed, files.scenario) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let sweep_file = match read_source(files.sweep) {
        Ok(f) => f,
        Err(code) => return code,
    };
    let sweep = match spec::load(&sweep_file, &simulation) {
        Ok(s) => s,
        Err(e) => return file_errors(&e, "the sweep", files.sweep),
    };
    let make = || sim::controllers_for(&compiled, &names);
    if let Err(e) = make() {
        eprintln!("error: {e}");
        return ExitCode::from(INVALID_MODEL);
    }
    diag::eprint(&model_file, analyzed.diagnostics.iter());
    let dt = simulation.scenario.sample_time;
    diag::eprint(&model_file, sim::controller::sample_time_warnings(analyzed, &names, dt).iter());
    let total = options.runs.unwrap_or(sweep.runs);
    let seed = options.seed.unwrap_or(sweep.seed);
    let range = match shard {
        Some((k, n)) => report::shard_range(k, n, total),
        None => 0..total,
    };
    let make_controllers = || make().unwrap_or_default();
    let results =
        match runs::run(&simulation, &sweep, seed, &make_controllers, range.clone(), options.jobs.unwrap_or(0)) {
            Ok(r) => r,
            Err(e) => return usage_error(e),
        };
    let header = Header {
        model: files.model.display().to_string(),
        scenario: files.scenario.display().to_string(),
        sweep: files.sweep.display().to_string(),
        plant: simulation.plant_name.clone(),
        controllers: names,
        factors: sweep
            .factors
            .iter()
            .map(|f| FactorInfo { label: f.label.clone(), target: f.target.clone(), nominal: f.nominal })
            .collect(),
        seed,
        runs: total,
        bounds: sweep.pass.bounds(),
        settling_band: sweep.pass.settling_band,
    };
    if shard.is_some() {
        let part =
            Part { header, runs: [range.start, range.end], records: results.records, envelope: results.envelope };
        return match serde_json::to_string(&part) {
            Ok(text) => {
                print_stdout(&format!("{text}\n"));
                ExitCode::SUCCESS
            }
            Err(e) => usage_error(e),
        };
    }
    write(&header, &results, &outputs)
}

/// `liectl sweep merge PARTS...`.
pub fn merge(parts: &[PathBuf], outputs: Outputs) -> ExitCode {
    if let Err(e) = check_plot(&outputs) {
        return e;
    }
    let mut read = Vec::new();
    for path in parts {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => return usage_error(format_args!("cannot read `{}`: {e}", path.display())),
        };
        match serde_json::from_str::<Part>(&text) {
            Ok(p) => read.push(p),
            Err(e) => {
                return usage_error(format_args!(
                    "`{}` is not a part of a sweep (`liectl sweep --shard`): {e}",
                    path.display()
                ));
            }
        }
    }
    match report::merge(read) {
        Ok((header, results)) => write(&header, &results, &outputs),
        Err(e) => usage_error(format_args!("cannot merge: {e}")),
    }
}

fn check_plot(outputs: &Outputs) -> Result<(), ExitCode> {
    match &outputs.plot {
        Some(p) if sim::plot::format_of(p).is_none() => {
            Err(usage_error(format_args!("--plot `{}`: the file must end in .svg or .png", p.display())))
        }
        _ => Ok(()),
    }
}

/// The report of a whole sweep, as the outputs ask.
fn write(header: &Header, results: &Results, outputs: &Outputs) -> ExitCode {
    let report: Report = report::report(header, results);
    if let Some(path) = &outputs.csv {
        let written = std::fs::File::create(path)
            .map(std::io::BufWriter::new)
            .and_then(|w| report::write_csv(header, &results.records, w));
        if let Err(e) = written {
            return usage_error(format_args!("cannot write `{}`: {e}", path.display()));
        }
    }
    if let Some(path) = &outputs.plot
        && let Err(e) = plot::plot(path, &report, results)
    {
        return usage_error(e);
    }
    if outputs.json {
        match serde_json::to_string_pretty(&report) {
            Ok(text) => print_stdout(&format!("{text}\n")),
            Err(e) => return usage_error(e),
        }
    } else {
        print_stdout(&report::render_table(&report));
    }
    ExitCode::SUCCESS
}
