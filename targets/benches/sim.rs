//! The paper's experiment (`examples/scenarios/paper.toml`: 18 s, 1 ms sampling, RK4 at 10
//! substeps, 4000-count encoders) per controller, as `liectl sim` runs it (the controller
//! and the plant interpreted), with the controller's `model!`-generated code on the
//! interpreted plant, and all generated (the controller and the plant, the generated
//! path). One iteration is the whole 18 s run; simulated seconds per wall second is 18 s
//! over the time shown (docs/performance.md).
//!
//! ```text
//! cargo bench -p liectl-targets --bench sim
//! ```

use liectl_dsl::source::SourceFile;
use liectl_targets::interpret::Interpreted;
use liectl_targets::sim::native::{GeneratedController, GeneratedPlant};
use liectl_targets::sim::{NativePlant, SimController, Simulation};
use std::path::Path;

liectl_runtime::model!("../examples/flexible_joint.lie");

const CONTROLLERS: [&str; 5] = ["fl", "ifl", "sm", "ism", "pid"];

fn main() {
    divan::main();
}

fn setup() -> (liectl_dsl::Compiled, Simulation) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = SourceFile::read(&root.join("examples/flexible_joint.lie")).expect("the paper model");
    let compiled = liectl_dsl::compile(&model, &Default::default()).expect("the paper model compiles");
    let scenario = SourceFile::read(&root.join("examples/scenarios/paper.toml")).expect("the paper scenario");
    let sim = Simulation::load(&compiled.analyzed, &scenario, &root.join("examples/scenarios"))
        .unwrap_or_else(|e| panic!("{}", e.render_plain()));
    (compiled, sim)
}

fn generated(name: &str) -> Box<dyn SimController> {
    use flexible_joint as fj;
    let p = fj::Params::<f64>::default();
    match name {
        "fl" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Fl::new(p))),
        "ifl" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Ifl::new(p))),
        "sm" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Sm::new(p))),
        "ism" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Ism::new(p))),
        "pid" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Pid::new(p))),
        _ => unreachable!("{name}"),
    }
}

/// The model's generated `Plant`, integrated natively.
fn generated_plant() -> Box<dyn NativePlant> {
    let plant = flexible_joint::Plant::new(flexible_joint::Params::<f64>::default());
    Box::new(GeneratedPlant::<_, 4, 1, 0> { plant })
}

/// The 18 s run with the interpreted controller (what `liectl sim` does).
#[divan::bench(args = CONTROLLERS, sample_count = 10, sample_size = 1)]
fn interpreted(bencher: divan::Bencher, name: &str) {
    let (compiled, sim) = setup();
    let mut controller = Interpreted::new(&compiled, name).expect("a paper controller");
    bencher.bench_local(|| divan::black_box(sim.run(&mut controller).summary.isi));
}

/// The 18 s run with the controller's generated code.
#[divan::bench(args = CONTROLLERS, sample_count = 10, sample_size = 1)]
fn generated_code(bencher: divan::Bencher, name: &str) {
    let (_, sim) = setup();
    let mut controller = generated(name);
    bencher.bench_local(|| divan::black_box(sim.run(controller.as_mut()).summary.isi));
}

/// The 18 s run with the controller's and the plant's generated code.
#[divan::bench(args = CONTROLLERS, sample_count = 10, sample_size = 1)]
fn generated_code_and_plant(bencher: divan::Bencher, name: &str) {
    let (_, sim) = setup();
    let (mut controller, mut plant) = (generated(name), generated_plant());
    bencher.bench_local(|| divan::black_box(sim.run_native(controller.as_mut(), plant.as_mut()).summary.isi));
}

/// The five runs all generated (controllers and plant), side by side on the machine's
/// cores (`Simulation::run_all_native`). The model is compiled by `model!`, at build time.
#[divan::bench(sample_count = 10, sample_size = 1)]
fn all_five_generated_on_every_core(bencher: divan::Bencher) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    all_five_generated(bencher, cores);
}

/// The same on one thread.
#[divan::bench(sample_count = 10, sample_size = 1)]
fn all_five_generated_on_one_core(bencher: divan::Bencher) {
    all_five_generated(bencher, 1);
}

/// The same with a thread per run, which the OS shares out over the cores: on two cores
/// that is two and a half runs' time, where a thread per core takes three (5 = 3 + 2).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn all_five_generated_a_thread_per_run(bencher: divan::Bencher) {
    all_five_generated(bencher, CONTROLLERS.len());
}

fn all_five_generated(bencher: divan::Bencher, cores: usize) {
    let (_, sim) = setup();
    bencher.bench_local(|| {
        let mut runs: Vec<_> = CONTROLLERS.iter().map(|name| (generated(name), generated_plant())).collect();
        let traces = sim.run_all_native(&mut runs, cores);
        divan::black_box(traces.iter().map(|t| t.summary.isi).sum::<f64>())
    });
}

/// The plant alone: the 18 s run with u = 0 (18,000 samples of 10 RK4 steps, 720,000
/// evaluations of f and g).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn plant_only(bencher: divan::Bencher) {
    let (_, sim) = setup();
    let mut controller = liectl_targets::sim::ZeroController;
    bencher.bench_local(|| divan::black_box(sim.run(&mut controller).summary.isi));
}

/// Everything `liectl sim --controller all` does but reading files and printing: compile
/// the model (analysis, synthesis, lowering), load the scenario, run the five.
#[divan::bench(sample_count = 5, sample_size = 1)]
fn all_five_from_the_model_text(bencher: divan::Bencher) {
    bencher.bench_local(|| {
        let (compiled, sim) = setup();
        let mut total = 0.0;
        for name in CONTROLLERS {
            let mut c = Interpreted::new(&compiled, name).expect("a paper controller");
            total += sim.run(&mut c).summary.isi;
        }
        divan::black_box(total)
    });
}

/// The same, the five runs side by side on the machine's cores (`Simulation::run_all`: a
/// group of runs per core, each group in lockstep), as `liectl sim --controller all` does.
#[divan::bench(sample_count = 5, sample_size = 1)]
fn all_five_from_the_model_text_on_every_core(bencher: divan::Bencher) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    all_five_with_run_all(bencher, cores);
}

/// The five in lockstep on one thread (4 + 1 runs).
#[divan::bench(sample_count = 5, sample_size = 1)]
fn all_five_from_the_model_text_in_lockstep_on_one_core(bencher: divan::Bencher) {
    all_five_with_run_all(bencher, 1);
}

fn all_five_with_run_all(bencher: divan::Bencher, cores: usize) {
    bencher.bench_local(|| {
        let (compiled, sim) = setup();
        let names: Vec<String> = CONTROLLERS.map(String::from).into();
        let mut controllers = liectl_targets::sim::controllers_for(&compiled, &names).expect("the paper controllers");
        let traces = sim.run_all(&mut controllers, cores);
        divan::black_box(traces.iter().map(|t| t.summary.isi).sum::<f64>())
    });
}

/// The paper plant's f and g (`f ++ g`, 23 operations) at one state, through the general
/// evaluator (`Program::build` and `Program::eval_into`), as a tape, and as the simulated
/// plant runs them (a tape with the parameter-only work hoisted).
/// 16 runs of a sweep of the paper FL experiment (`liectl sweep --controller fl`: Ja, Jb,
/// ks, m and l off by up to 20 %, encoders of 4000 or 1000 counts), on 1 and on 2 threads:
/// the runs in lockstep, 4 plants to a tape, each reduced to its figures.
#[divan::bench(args = [1, 2], sample_count = 5, sample_size = 1)]
fn sweep_16_fl_runs(bencher: divan::Bencher, jobs: usize) {
    use liectl_targets::sweep::{runs, spec};
    let (compiled, sim) = setup();
    let text = "[params]\nJa = { kind = \"uniform\", spread = 0.2 }\nJb = { kind = \"uniform\", spread = 0.2 }
ks = { kind = \"uniform\", spread = 0.2 }\nm = { kind = \"uniform\", spread = 0.2 }\nl = { kind = \"uniform\", spread = 0.2 }
[sensing]\ncounts_per_rev = { kind = \"values\", values = [4000, 1000] }\n";
    let sweep =
        spec::load(&SourceFile::new("sweep.toml", text), &sim).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let names = ["fl".to_string()];
    let make = || liectl_targets::sim::controllers_for(&compiled, &names).expect("fl");
    bencher
        .bench_local(|| divan::black_box(runs::run(&sim, &sweep, 1, &make, 0..16, jobs).expect("runs").records.len()));
}

mod plant_evaluation {
    use liectl_dsl::sym::{Builder, ExprId, Program, SymbolId, Tape};

    fn model() -> liectl_dsl::model::Model {
        super::setup().0.analyzed.model
    }

    fn roots(model: &liectl_dsl::model::Model) -> Vec<ExprId> {
        let mut roots = model.f.clone();
        roots.extend(model.g.iter().flatten());
        roots
    }

    fn symbols(model: &liectl_dsl::model::Model) -> Vec<f64> {
        let mut symbols = model.default_symbol_values();
        for (s, v) in model.states.iter().zip([0.7, -0.2, 0.05, 0.3]) {
            symbols[s.symbol.0 as usize] = v;
        }
        symbols
    }

    /// The general evaluator: every operand matched and every exact constant converted, per
    /// evaluation.
    #[divan::bench]
    fn eval_into(bencher: divan::Bencher) {
        let model = model();
        let program = Program::build(&model.exprs, &roots(&model));
        let symbols = symbols(&model);
        let (mut temps, mut out) = (Vec::new(), vec![0.0; program.outputs.len()]);
        bencher.bench_local(|| {
            program.eval_into(divan::black_box(&symbols), &mut temps, &mut out);
            divan::black_box(out[3])
        });
    }

    /// The same program as a tape, all of it run per evaluation.
    #[divan::bench]
    fn tape_all_varying(bencher: divan::Bencher) {
        let model = model();
        let program = Program::build(&model.exprs, &roots(&model));
        let tape = Tape::new(&program);
        let mut registers = tape.registers();
        tape.set_symbols(&mut registers, &symbols(&model));
        bencher.bench_local(|| {
            tape.run(divan::black_box(&mut registers));
            divan::black_box(tape.output(&registers, 3))
        });
    }

    /// What the simulated plant runs: lowered with the states marked varying, parameter-only
    /// work run once (10 of the operations are left per evaluation).
    #[divan::bench]
    fn tape_parameters_hoisted(bencher: divan::Bencher) {
        let model = model();
        let varying: Vec<SymbolId> = model.states.iter().map(|s| s.symbol).collect();
        let mut builder = Builder::with_fixed(&model.exprs, varying.clone());
        let outputs = roots(&model).iter().map(|&r| builder.lower(r)).collect();
        let program = builder.finish(outputs);
        let tape = Tape::with_invariant(&program, |s| !varying.contains(&s));
        let mut registers = tape.registers();
        tape.set_symbols(&mut registers, &symbols(&model));
        tape.run_invariant(&mut registers);
        bencher.bench_local(|| {
            tape.run(divan::black_box(&mut registers));
            divan::black_box(tape.output(&registers, 3))
        });
    }
}
