//! The `liectl` command.

mod sweep_cli;

use clap::{Parser, Subcommand};
use liectl_dsl::source::SourceFile;
use liectl_dsl::{diag, lie};
use liectl_targets::{firmware, inspect, sim};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// liectl: a compiler for nonlinear control loops.
#[derive(Parser)]
#[command(name = "liectl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Analyse a model: Lie derivatives, relative degree, decoupling, warnings.
    Inspect {
        /// The `.lie` model file.
        model: PathBuf,
        #[command(flatten)]
        args: InspectArgs,
    },
    /// Simulate a model's controllers on a scenario: CSV, JSON or table, and plots.
    Sim {
        /// The `.lie` model file the controllers are designed on.
        model: PathBuf,
        /// A `controller` block of the model, `zero` (open loop), or `all` (every block).
        #[arg(long, value_name = "NAME|all")]
        controller: String,
        /// The scenario (TOML; see docs/scenarios.md).
        #[arg(long, value_name = "SCENARIO.toml")]
        scenario: PathBuf,
        /// Write every sample as CSV (with several controllers, `OUT.<controller>.csv` each).
        #[arg(long, value_name = "OUT.csv")]
        csv: Option<PathBuf>,
        /// Draw the figures (output vs reference, error, input, ISI) as SVG or PNG.
        #[arg(long, value_name = "OUT.svg|OUT.png")]
        plot: Option<PathBuf>,
        /// Print the summary as JSON instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        perturb: PerturbArgs,
    },
    /// Run a scenario many times on a perturbed plant (parameters, initial state,
    /// disturbances, encoders, noise, from a sweep file; see docs/sweeps.md), every run on
    /// every core: pass rates, percentiles, the worst run, a sensitivity ranking, plots.
    #[command(subcommand_negates_reqs = true, args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        merge: Option<SweepCommand>,
        /// The `.lie` model file the controllers are designed on.
        #[arg(required = true)]
        model: Option<PathBuf>,
        /// A `controller` block of the model, `zero` (open loop), or `all` (every block).
        #[arg(long, value_name = "NAME|all", required = true)]
        controller: Option<String>,
        /// The scenario (TOML; see docs/scenarios.md).
        #[arg(long, value_name = "SCENARIO.toml", required = true)]
        scenario: Option<PathBuf>,
        /// What varies and what passes (TOML; see docs/sweeps.md).
        #[arg(long, value_name = "SWEEP.toml", required = true)]
        sweep: Option<PathBuf>,
        #[command(flatten)]
        options: sweep_cli::Options,
        #[command(flatten)]
        outputs: sweep_cli::Outputs,
    },
    /// Run a model's controller on a data-acquisition card over comedilib (a Sensoray 626),
    /// in real time: the scenario's reference, the rig file's wiring (see docs/rig.md).
    Run {
        /// The `.lie` model file the controller is designed on.
        model: PathBuf,
        /// The `controller` block of the model to run (or `zero`: 0 V throughout).
        #[arg(long, value_name = "NAME")]
        controller: String,
        /// The rig: the device, the counter and output channels, gains and limits (TOML).
        #[arg(long, value_name = "RIG.toml")]
        rig: PathBuf,
        /// The scenario: timing, initial state, references, sensing, limits (TOML).
        #[arg(long, value_name = "SCENARIO.toml")]
        scenario: PathBuf,
        /// Write every sample as CSV (with the lateness figures in `#` lines first).
        #[arg(long, value_name = "OUT.csv")]
        csv: Option<PathBuf>,
    },
    /// Write the code `model!` generates, as a formatted standalone Rust file that needs
    /// only `liectl-runtime`; with `--target cortex-m4f`, a complete firmware crate for one
    /// controller (see docs/firmware.md).
    Emit {
        /// The `.lie` model file.
        model: PathBuf,
        /// The float type of the file's `Float` alias (the code itself is generic); default
        /// f64, and f32 (the only choice) for firmware.
        #[arg(long, value_enum)]
        float: Option<FloatArg>,
        /// Where to write the Rust file (`-` for standard output), or the firmware crate's
        /// folder with `--target`.
        #[arg(short = 'o', long = "output", value_name = "OUT.rs|DIR")]
        output: PathBuf,
        /// Write a firmware crate for this target instead of a file: `cortex-m4f`.
        #[arg(long, value_name = "TARGET")]
        target: Option<String>,
        /// The `controller` block the firmware runs (with `--target`).
        #[arg(long, value_name = "NAME")]
        controller: Option<String>,
        /// The `liectl-runtime` folder the firmware depends on (default: this checkout's);
        /// the crate names it by a path relative to DIR.
        #[arg(long, value_name = "PATH")]
        runtime: Option<PathBuf>,
        /// The scenario the QEMU firmware runs (TOML; docs/scenarios.md); default: each
        /// output moved from 0 to 0.5 in 2 s, 5 s at 1 ms, from rest.
        #[arg(long, value_name = "SCENARIO.toml")]
        scenario: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the parts of a sharded sweep (`liectl sweep --shard K/N`) into its report.
    Merge {
        /// The parts, as the shards printed them (JSON).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        #[command(flatten)]
        outputs: sweep_cli::Outputs,
    },
}

/// `liectl inspect`'s options.
#[derive(clap::Args, Debug)]
struct InspectArgs {
    /// Print JSON instead of the readable report.
    #[arg(long)]
    json: bool,
    /// Evaluate at this state: NAME=VALUE,... (states not named are 0).
    #[arg(long, value_name = "NAME=VALUE,...")]
    at: Option<String>,
    /// Override parameters: NAME=VALUE,...
    #[arg(long, value_name = "NAME=VALUE,...")]
    param: Option<String>,
    /// Search for singularities over these state intervals: NAME=LO:HI,...
    #[arg(long = "box", value_name = "NAME=LO:HI,...")]
    search_box: Option<String>,
    /// Also print the state equations and, for a Lagrangian model, the derived
    /// equations of motion (mass matrix, determinant, accelerations).
    #[arg(long)]
    explain: bool,
    /// Also print what each phase took: its time, and the symbolic arena's size after
    /// it (its peak: nodes are only ever added).
    #[arg(long)]
    timings: bool,
    /// Find the equilibrium nearest the operating point with these states and inputs held
    /// (the others free): NAME=VALUE,... (`--trim ''` holds none). Prints it, the input
    /// that holds it, the residual and the linearization's eigenvalues.
    #[arg(long, value_name = "NAME=VALUE,...")]
    trim: Option<String>,
}

/// What `liectl sim` may change in the scenario, as one run of a sweep changes it; the
/// controllers keep their model's values.
#[derive(clap::Args, Debug)]
struct PerturbArgs {
    /// Override plant parameters: NAME=VALUE,...
    #[arg(long, value_name = "NAME=VALUE,...")]
    param: Option<String>,
    /// Override initial values of plant states: NAME=VALUE,...
    #[arg(long, value_name = "NAME=VALUE,...")]
    initial: Option<String>,
    /// Multiply disturbance profiles (by their `[disturbance.NAME]` table): NAME=FACTOR,...
    #[arg(long, value_name = "NAME=FACTOR,...")]
    disturbance: Option<String>,
    /// Give every encoder this many counts per revolution.
    #[arg(long, value_name = "COUNTS")]
    counts: Option<u32>,
    /// Add white Gaussian noise of this standard deviation to every state the sensors
    /// read, its sequence fixed by SEED.
    #[arg(long, value_name = "STD:SEED")]
    noise: Option<String>,
}

impl PerturbArgs {
    fn perturbation(&self) -> Result<sim::Perturbation, String> {
        let list = |text: &Option<String>, flag: &str| text.as_deref().map(|t| assignments(t, flag)).transpose();
        let noise = match &self.noise {
            None => None,
            Some(text) => {
                let parsed = text.split_once(':').and_then(|(std, seed)| {
                    Some(sim::scenario::Noise { std: std.trim().parse().ok()?, seed: seed.trim().parse().ok()? })
                });
                Some(parsed.ok_or_else(|| format!("--noise: expected STD:SEED (such as 1e-4:7), found `{text}`"))?)
            }
        };
        Ok(sim::Perturbation {
            params: list(&self.param, "--param")?.unwrap_or_default(),
            initial: list(&self.initial, "--initial")?.unwrap_or_default(),
            disturbances: list(&self.disturbance, "--disturbance")?.unwrap_or_default(),
            counts_per_rev: self.counts,
            noise,
        })
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum FloatArg {
    F32,
    F64,
}

/// Exit status for a command line that cannot be carried out as written.
const USAGE: u8 = 2;
/// Exit status for a model with errors.
const INVALID_MODEL: u8 = 1;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Inspect { model, args } => inspect_command(&model, args),
        Command::Sim { model, controller, scenario, csv, plot, json, perturb } => {
            let outputs = SimOutputs { csv: csv.as_deref(), plot: plot.as_deref(), json };
            sim_command(&model, &controller, &scenario, outputs, &perturb)
        }
        Command::Sweep { merge: Some(SweepCommand::Merge { parts, outputs }), .. } => sweep_cli::merge(&parts, outputs),
        Command::Sweep { merge: None, model, controller, scenario, sweep, options, outputs } => {
            match (model, controller, scenario, sweep) {
                (Some(model), Some(controller), Some(scenario), Some(sweep)) => {
                    let files =
                        sweep_cli::Files { model: &model, controller: &controller, scenario: &scenario, sweep: &sweep };
                    sweep_cli::sweep(files, options, outputs)
                }
                // clap requires them without a subcommand.
                _ => usage_error("liectl sweep needs MODEL, --controller, --scenario and --sweep"),
            }
        }
        Command::Run { model, controller, rig, scenario, csv } => {
            run_command(&model, &controller, &rig, &scenario, csv.as_deref())
        }
        Command::Emit { model, float, output, target: None, controller: None, runtime: None, scenario: None } => {
            emit_command(&model, float.unwrap_or(FloatArg::F64), &output)
        }
        Command::Emit { model, float, output, target, controller, runtime, scenario } => {
            let firmware = FirmwareArgs { target, controller, runtime, scenario };
            firmware_command(&model, float, &output, firmware)
        }
    }
}

fn emit_command(path: &Path, float: FloatArg, output: &Path) -> ExitCode {
    let (file, compiled) = match compiled_model(path, &lie::Options::default()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    diag::eprint(&file, compiled.analyzed.diagnostics.iter());
    let float = match float {
        FloatArg::F32 => liectl_dsl::emit::Float::F32,
        FloatArg::F64 => liectl_dsl::emit::Float::F64,
    };
    let code = match liectl_dsl::emit::file(&compiled, &path.display().to_string(), Some(float)) {
        Ok(code) => code,
        Err(e) => {
            // The generator made invalid Rust: a liectl bug, reported as such.
            eprintln!("error: liectl generated invalid Rust for `{}` (please report it): {e}", path.display());
            return ExitCode::from(INVALID_MODEL);
        }
    };
    if output == Path::new("-") {
        print_stdout(&code);
        return ExitCode::SUCCESS;
    }
    match std::fs::write(output, code) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => usage_error(format_args!("cannot write `{}`: {e}", output.display())),
    }
}

/// The options that only `--target` uses.
struct FirmwareArgs {
    target: Option<String>,
    controller: Option<String>,
    runtime: Option<PathBuf>,
    scenario: Option<PathBuf>,
}

/// `liectl emit MODEL --target cortex-m4f --controller NAME -o DIR`: a firmware crate.
fn firmware_command(path: &Path, float: Option<FloatArg>, dir: &Path, args: FirmwareArgs) -> ExitCode {
    let Some(target) = args.target else {
        return usage_error("--controller, --runtime and --scenario go with --target (the firmware crate)");
    };
    if target != firmware::CORTEX_M4F {
        return usage_error(format_args!("--target `{target}`: the one firmware target is `{}`", firmware::CORTEX_M4F));
    }
    if let Some(FloatArg::F64) = float {
        return usage_error("--float f64: the Cortex-M4F firmware is f32 (its FPU is single precision)");
    }
    let Some(controller) = args.controller else {
        return usage_error("--target needs --controller NAME: the controller block the firmware runs");
    };
    let runtime = args.runtime.unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime"));
    let runtime = match runtime.canonicalize() {
        Ok(r) if r.join("Cargo.toml").is_file() => r,
        _ => {
            return usage_error(format_args!(
                "--runtime `{}` is not a liectl-runtime folder (one with a Cargo.toml)",
                runtime.display()
            ));
        }
    };
    let (model_file, compiled) = match compiled_model(path, &lie::Options::default()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let analyzed = &compiled.analyzed;
    let (scenario_file, base, scenario_name) = match &args.scenario {
        Some(p) => match read_source(p) {
            Ok(f) => (f, p.parent().unwrap_or(Path::new(".")).to_path_buf(), p.display().to_string()),
            Err(code) => return code,
        },
        None => {
            let text = firmware::default_scenario(&compiled);
            (SourceFile::new("<default scenario>", text), PathBuf::from("."), "the default scenario".to_string())
        }
    };
    let simulation = match sim::Simulation::load(analyzed, &scenario_file, &base) {
        Ok(s) => s,
        Err(e) => {
            e.eprint();
            let n = e.count();
            eprintln!("error: the scenario `{scenario_name}` has {n} error{}", if n == 1 { "" } else { "s" });
            return ExitCode::from(INVALID_MODEL);
        }
    };
    diag::eprint(&model_file, analyzed.diagnostics.iter());
    // A folder this command makes is removed again if it fails: an error leaves nothing.
    let made = !dir.exists();
    if let Err(e) = std::fs::create_dir_all(dir) {
        return usage_error(format_args!("cannot make `{}`: {e}", dir.display()));
    }
    let written = (|| -> Result<(usize, String), ExitCode> {
        let dir_abs =
            dir.canonicalize().map_err(|e| usage_error(format_args!("cannot read `{}`: {e}", dir.display())))?;
        let runtime_path = firmware::relative_path(&dir_abs, &runtime);
        let model_name =
            path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        let scenario_label = args
            .scenario
            .as_ref()
            .and_then(|p| p.file_name())
            .map_or(scenario_name.clone(), |n| n.to_string_lossy().into_owned());
        let request = firmware::Request {
            compiled: &compiled,
            model_file: &model_name,
            controller: &controller,
            scenario: &simulation.scenario,
            scenario_name: &scenario_label,
            runtime_path: &runtime_path,
        };
        let files = firmware::firmware(&request).map_err(usage_error)?;
        firmware::write(dir, &files).map_err(|e| usage_error(format_args!("cannot write `{}`: {e}", dir.display())))?;
        Ok((files.len(), runtime_path))
    })();
    match written {
        Ok((count, runtime_path)) => {
            eprintln!(
                "wrote the firmware crate `{}` ({count} files; liectl-runtime at `{runtime_path}`): `cargo run --release` there runs it on QEMU",
                dir.display(),
            );
            ExitCode::SUCCESS
        }
        Err(code) => {
            if made {
                let _ = std::fs::remove_dir_all(dir);
            }
            code
        }
    }
}

fn usage_error(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(USAGE)
}

/// `NAME=VALUE,...` with each value a constant expression (`pi/2` is fine), each name once.
fn assignments(text: &str, flag: &str) -> Result<Vec<(String, f64)>, String> {
    let mut out: Vec<(String, f64)> = Vec::new();
    for pair in text.split(',').filter(|s| !s.trim().is_empty()) {
        let (name, value) =
            pair.split_once('=').ok_or_else(|| format!("{flag}: expected NAME=VALUE, found `{pair}`"))?;
        let name = name.trim();
        let v = liectl_dsl::check::constant(value.trim()).map_err(|e| format!("{flag} {name}: {e}"))?;
        if out.iter().any(|(n, _)| n == name) {
            return Err(format!("{flag}: `{name}` is given twice"));
        }
        out.push((name.to_string(), v));
    }
    Ok(out)
}

fn intervals(text: &str) -> Result<Vec<(String, f64, f64)>, String> {
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|pair| {
            let (name, range) =
                pair.split_once('=').ok_or_else(|| format!("--box: expected NAME=LO:HI, found `{pair}`"))?;
            let (lo, hi) = range.split_once(':').ok_or_else(|| format!("--box {}: expected LO:HI", name.trim()))?;
            let lo = liectl_dsl::check::constant(lo.trim()).map_err(|e| format!("--box {}: {e}", name.trim()))?;
            let hi = liectl_dsl::check::constant(hi.trim()).map_err(|e| format!("--box {}: {e}", name.trim()))?;
            if lo >= hi {
                return Err(format!("--box {}: the interval [{lo}, {hi}] is empty", name.trim()));
            }
            Ok((name.trim().to_string(), lo, hi))
        })
        .collect()
}

fn inspect_command(path: &Path, args: InspectArgs) -> ExitCode {
    let InspectArgs { json, at, param, search_box, explain, timings, trim } = args;
    let file = match read_source(path) {
        Ok(f) => f,
        Err(code) => return code,
    };
    let parsed = (|| -> Result<_, String> {
        let at = at.as_deref().map(|t| assignments(t, "--at")).transpose()?;
        let params = param.as_deref().map(|t| assignments(t, "--param")).transpose()?.unwrap_or_default();
        let search_box = search_box.as_deref().map(intervals).transpose()?.unwrap_or_default();
        let trim = trim.as_deref().map(|t| assignments(t, "--trim")).transpose()?;
        Ok((at, params, search_box, trim))
    })();
    let (at, params, search_box, trim) = match parsed {
        Ok(v) => v,
        Err(e) => return usage_error(e),
    };
    let options = lie::Options { search_box: search_box.clone(), params: params.clone(), ..lie::Options::default() };
    // The model as `model!` and `emit` compile it (with its `const`s folded, or kept as
    // symbols where that costs fewer operations), so the costs shown are the code's.
    let mut analyzed = match liectl_dsl::compile(&file, &options) {
        Ok(c) => c.analyzed,
        Err(diags) => {
            diag::eprint(&file, diags.iter());
            let n = diags.errors().count();
            eprintln!("error: `{}` has {n} error{}", path.display(), if n == 1 { "" } else { "s" });
            return ExitCode::from(INVALID_MODEL);
        }
    };
    let model = &analyzed.model;
    // Names on the command line must be the model's.
    let known_states: Vec<&str> = model.states.iter().map(|s| s.name.as_str()).collect();
    for (name, ..) in &search_box {
        if !known_states.contains(&name.as_str()) {
            return usage_error(format_args!("--box: `{name}` is not a state of `{}`", model.name));
        }
    }
    for (name, _) in &params {
        if model.param(name).is_none() {
            let names: Vec<&str> = model.params.iter().map(|p| p.name.as_str()).collect();
            return usage_error(format_args!(
                "--param: `{name}` is not a parameter of `{}` (its parameters: {})",
                model.name,
                names.join(", ")
            ));
        }
    }
    let at = match at {
        None => None,
        Some(pairs) => {
            let mut state = vec![0.0; model.states.len()];
            let mut named = vec![false; model.states.len()];
            for (name, v) in pairs {
                match model.state_index(&name) {
                    Some(i) => (state[i], named[i]) = (v, true),
                    None => {
                        return usage_error(format_args!(
                            "--at: `{name}` is not a state of `{}` (its states: {})",
                            model.name,
                            known_states.join(", ")
                        ));
                    }
                }
            }
            let defaulted =
                model.states.iter().zip(&named).filter(|(_, n)| !**n).map(|(s, _)| s.name.clone()).collect();
            Some(inspect::At { state, defaulted })
        }
    };
    let values = lie::symbol_values(model, &options);
    let held = match trim.as_deref().map(|pairs| inspect::trim_hold(model, pairs)).transpose() {
        Ok(h) => h,
        Err(e) => return usage_error(format_args!("--trim: {e}")),
    };
    let start = std::time::Instant::now();
    let mut report = inspect::report(&mut analyzed, &values, at.as_ref(), explain);
    if let Some(held) = &held {
        report.trim = Some(inspect::trim(&analyzed.model, &values, held));
    }
    analyzed.phases.record("the report (display forms, printing)", start, analyzed.model.exprs.len());
    if timings {
        report.phases = Some(inspect::phases(&analyzed.phases));
    }
    if json {
        match serde_json::to_string_pretty(&report) {
            Ok(text) => print_stdout(&format!("{text}\n")),
            Err(e) => return usage_error(e),
        }
        diag::eprint(&file, analyzed.diagnostics.iter());
    } else {
        diag::eprint(&file, analyzed.diagnostics.iter());
        print_stdout(&inspect::render_text(&analyzed, &report, &values));
    }
    ExitCode::SUCCESS
}

/// Reads a file named on the command line: one that cannot be read is a bad command line
/// (exit 2), one that is not UTF-8 an invalid file, reported at its first bad byte (exit 1).
fn read_source(path: &Path) -> Result<SourceFile, ExitCode> {
    SourceFile::read(path).map_err(|e| match e.diagnostic() {
        Some((file, d)) => {
            diag::eprint(file, [&d]);
            eprintln!("error: `{}` has 1 error", path.display());
            ExitCode::from(INVALID_MODEL)
        }
        None => usage_error(format_args!("cannot read `{}`: {e}", path.display())),
    })
}

/// Reads and compiles a model file; on error, prints the report and returns the exit code.
fn compiled_model(path: &Path, options: &lie::Options) -> Result<(SourceFile, liectl_dsl::Compiled), ExitCode> {
    let file = read_source(path)?;
    match liectl_dsl::compile(&file, options) {
        Ok(a) => Ok((file, a)),
        Err(diags) => {
            diag::eprint(&file, diags.iter());
            let n = diags.errors().count();
            eprintln!("error: `{}` has {n} error{}", path.display(), if n == 1 { "" } else { "s" });
            Err(ExitCode::from(INVALID_MODEL))
        }
    }
}

/// What `liectl sim` writes besides the table.
struct SimOutputs<'a> {
    csv: Option<&'a Path>,
    plot: Option<&'a Path>,
    json: bool,
}

fn sim_command(
    model_path: &Path,
    selection: &str,
    scenario_path: &Path,
    outputs: SimOutputs,
    perturb: &PerturbArgs,
) -> ExitCode {
    let SimOutputs { csv, plot, json } = outputs;
    let perturbation = match perturb.perturbation() {
        Ok(p) => p,
        Err(e) => return usage_error(e),
    };
    if let Some(p) = plot
        && sim::plot::format_of(p).is_none()
    {
        return usage_error(format_args!("--plot `{}`: the file must end in .svg or .png", p.display()));
    }
    let (model_file, compiled) = match compiled_model(model_path, &lie::Options::default()) {
        Ok(a) => a,
        Err(code) => return code,
    };
    let analyzed = &compiled.analyzed;
    let names = match sim::controller_names(analyzed, selection) {
        Ok(n) => n,
        Err(e) => return usage_error(format_args!("--controller: {e}")),
    };
    let simulation = match load_scenario(analyzed, scenario_path).map(|s| s.perturbed(&perturbation)) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return usage_error(e),
        Err(code) => return code,
    };
    let mut controllers = match sim::controllers_for(&compiled, &names) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(INVALID_MODEL);
        }
    };
    diag::eprint(&model_file, analyzed.diagnostics.iter());
    diag::eprint(
        &model_file,
        sim::controller::sample_time_warnings(analyzed, &names, simulation.scenario.sample_time).iter(),
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let traces: Vec<sim::Trace> = simulation.run_all(&mut controllers, cores);
    if let Some(out) = csv {
        for trace in &traces {
            let path = sim::report::csv_path(out, &trace.controller, traces.len() > 1);
            let written = std::fs::File::create(&path)
                .map(std::io::BufWriter::new)
                .and_then(|w| sim::report::write_csv(&simulation, trace, w));
            if let Err(e) = written {
                return usage_error(format_args!("cannot write `{}`: {e}", path.display()));
            }
        }
    }
    if let Some(out) = plot {
        let title = simulation.scenario.title.clone().unwrap_or_else(|| {
            format!("{} on {}: {}", analyzed.model.name, simulation.plant_name, scenario_path.display())
        });
        if let Err(e) = sim::plot::plot(out, &simulation, &traces, &title) {
            return usage_error(e);
        }
    }
    let summaries: Vec<&sim::Summary> = traces.iter().map(|t| &t.summary).collect();
    if json {
        let scenario_name = scenario_path.display().to_string();
        let report = sim::report::JsonReport {
            model: &analyzed.model.name,
            plant: &simulation.plant_name,
            scenario: &scenario_name,
            duration: simulation.scenario.duration,
            sample_time: simulation.scenario.sample_time,
            samples: simulation.scenario.samples + 1,
            controllers: summaries,
        };
        match serde_json::to_string_pretty(&report) {
            Ok(text) => print_stdout(&format!("{text}\n")),
            Err(e) => return usage_error(e),
        }
    } else {
        print_stdout(&sim::report::render_table(&summaries));
    }
    ExitCode::SUCCESS
}

/// Reads and checks a scenario file against a model; on error, prints the report and
/// returns the exit code.
fn load_scenario(analyzed: &liectl_dsl::Analyzed, path: &Path) -> Result<sim::Simulation, ExitCode> {
    let file = read_source(path)?;
    let base = path.parent().unwrap_or(Path::new("."));
    sim::Simulation::load(analyzed, &file, base).map_err(|e| file_errors(&e, "the scenario", path))
}

/// Prints the errors of a file (a scenario, a rig) and gives the exit status for them.
fn file_errors(e: &sim::SimError, what: &str, path: &Path) -> ExitCode {
    e.eprint();
    let n = e.count();
    eprintln!("error: {what} `{}` has {n} error{}", path.display(), if n == 1 { "" } else { "s" });
    ExitCode::from(INVALID_MODEL)
}

/// `liectl run`: the controller on the card, in real time. Exit status 0 if the run went
/// to the scenario's end without a fault, 1 if it did not (or could not start: no card, no
/// comedilib, errors in the files), 2 for a bad command line.
fn run_command(
    model_path: &Path,
    controller: &str,
    rig_path: &Path,
    scenario_path: &Path,
    csv: Option<&Path>,
) -> ExitCode {
    let (model_file, compiled) = match compiled_model(model_path, &lie::Options::default()) {
        Ok(a) => a,
        Err(code) => return code,
    };
    let analyzed = &compiled.analyzed;
    match sim::controller_names(analyzed, controller) {
        Ok(names) if names.len() == 1 => {}
        Ok(_) => return usage_error("--controller: `liectl run` drives one controller, not `all`"),
        Err(e) => return usage_error(format_args!("--controller: {e}")),
    }
    let simulation = match load_scenario(analyzed, scenario_path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let rig_file = match read_source(rig_path) {
        Ok(f) => f,
        Err(code) => return code,
    };
    let rig = match liectl_targets::rig::config::load(&rig_file, &analyzed.model) {
        Ok(r) => r,
        Err(e) => return file_errors(&e, "the rig", rig_path),
    };
    diag::eprint(&model_file, analyzed.diagnostics.iter());
    eprintln!(
        "liectl run: `{controller}` of `{}` on `{}`, scenario `{}`",
        analyzed.model.name,
        rig_path.display(),
        scenario_path.display()
    );
    match liectl_targets::rig::run(&compiled, controller, &rig, &simulation, csv) {
        Ok(report) => {
            print_stdout(&liectl_targets::rig::render(&report, simulation.scenario.sample_time));
            if report.completed() { ExitCode::SUCCESS } else { ExitCode::from(1) }
        }
        Err(liectl_targets::rig::RunError::Files(e)) => file_errors(&e, "the rig", rig_path),
        Err(liectl_targets::rig::RunError::Message(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
    }
}

/// Writes to standard output; a closed pipe (`liectl ... | head`) is not an error.
fn print_stdout(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}
