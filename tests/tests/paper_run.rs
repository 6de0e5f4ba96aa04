//! The paper's experiment (Sec. IV-B, `examples/scenarios/paper.toml`: 1 ms sampling,
//! 4000-count encoders, estimated velocities) with the five synthesized controllers:
//! the interpreter (what `liectl sim` runs) and the `model!`-generated code give the same
//! trajectory, the generated `Plant` integrates the interpreted plant's, and the
//! controllers do what the paper reports.

use liectl_dsl::source::SourceFile;
use liectl_runtime::Dynamics;
use liectl_targets::interpret::Interpreted;
use liectl_targets::sim::native::{GeneratedController, GeneratedPlant};
use liectl_targets::sim::{NativeRun, SimController, Simulation, Trace};
use liectl_tests::{flexible_joint as fj, flexible_joint_pendulum as pendulum};
use std::path::Path;

fn setup() -> (liectl_dsl::Compiled, Simulation) {
    setup_scenario("paper.toml")
}

fn setup_scenario(name: &str) -> (liectl_dsl::Compiled, Simulation) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = SourceFile::read(&root.join("examples/flexible_joint.lie")).unwrap();
    let compiled = liectl_dsl::compile(&model, &Default::default()).unwrap();
    let scenario = SourceFile::read(&root.join("examples/scenarios").join(name)).unwrap();
    let sim = Simulation::load(&compiled.analyzed, &scenario, &root.join("examples/scenarios")).unwrap_or_else(|e| {
        e.eprint();
        panic!("the paper scenario loads")
    });
    (compiled, sim)
}

fn generated(name: &str) -> Box<dyn SimController> {
    let p = fj::Params::<f64>::default();
    match name {
        "fl" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Fl::new(p))),
        "ifl" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Ifl::new(p))),
        "sm" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Sm::new(p))),
        "ism" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Ism::new(p))),
        "pid" => Box::new(GeneratedController::<_, 4, 1, 5>::new(name, fj::Pid::new(p))),
        _ => unreachable!(),
    }
}

fn max_difference(a: &Trace, b: &Trace) -> f64 {
    let mut worst: f64 = 0.0;
    for (x, y) in a.states.iter().zip(&b.states) {
        for (p, q) in x.iter().zip(y) {
            worst = worst.max((p - q).abs());
        }
    }
    worst
}

#[test]
fn interpreter_and_generated_code_give_the_same_run() {
    let (compiled, sim) = setup();
    for name in ["fl", "ifl", "sm", "ism", "pid"] {
        let mut interpreted = Interpreted::new(&compiled, name).unwrap();
        let a = sim.run(&mut interpreted);
        let b = sim.run(generated(name).as_mut());
        let d = max_difference(&a, &b);
        eprintln!("{name}: max state difference over the 18 s run {d:e}");
        assert!(d < 1e-9, "{name}: {d}");
        assert!((a.summary.isi - b.summary.isi).abs() <= 1e-9 * a.summary.isi.max(1e-12));
    }
}

/// Every recorded value of two runs, bit for bit (states, outputs, inputs, ISI).
fn assert_same_bits(a: &Trace, b: &Trace, what: &str) {
    let columns = |t: &Trace| -> Vec<Vec<f64>> {
        let mut all = t.states.clone();
        all.extend(t.outputs.iter().cloned());
        all.extend(t.inputs.iter().cloned());
        all.push(t.isi.clone());
        all
    };
    let (ca, cb) = (columns(a), columns(b));
    assert_eq!(a.time.len(), b.time.len(), "{what}: run lengths");
    for (c, (x, y)) in ca.iter().zip(&cb).enumerate() {
        for (k, (p, q)) in x.iter().zip(y).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{what}: column {c}, sample {k}: {p} vs {q}");
        }
    }
}

/// The generated `Plant` runs the interpreted plant's program with the same RK4, so the
/// whole closed-loop run is the same to the bit: on the paper run, and on the perturbed
/// one, whose plant (the pendulum model) reads its three disturbances at the stage times.
#[test]
fn the_generated_plant_integrates_the_interpreted_plants_bits() {
    let (compiled, sim) = setup();
    let plant = || GeneratedPlant::<_, 4, 1, 0> { plant: fj::Plant::new(fj::Params::<f64>::default()) };
    let names = ["fl", "ism", "pid"];
    let interpreted: Vec<Trace> = names.iter().map(|name| sim.run(generated(name).as_mut())).collect();
    let native = sim.run_native(generated(names[0]).as_mut(), &mut plant());
    assert_same_bits(&interpreted[0], &native, names[0]);
    // Side by side on two threads, in the controllers' order.
    let mut runs: Vec<NativeRun> =
        names.iter().map(|&name| -> NativeRun { (generated(name), Box::new(plant())) }).collect();
    let traces = sim.run_all_native(&mut runs, 2);
    assert_eq!(traces.len(), names.len());
    for ((trace, expected), name) in traces.iter().zip(&interpreted).zip(names) {
        assert_eq!(trace.controller, name);
        assert_same_bits(expected, trace, &format!("{name}, on two threads"));
    }
    let (_, perturbed) = setup_scenario("paper-perturbed.toml");
    let mut controller = Interpreted::new(&compiled, "sm").unwrap();
    let interpreted = perturbed.run(&mut controller);
    let mut plant = GeneratedPlant::<_, 4, 1, 3> { plant: pendulum::Plant::new(pendulum::Params::<f64>::default()) };
    let native = perturbed.run_native(&mut controller, &mut plant);
    assert_same_bits(&interpreted, &native, "sm, perturbed");
    // The pendulum moved the arm: the disturbances reached the plant.
    let unperturbed = sim.run(&mut controller);
    eprintln!("sm: ISI {:e} perturbed, {:e} not", native.summary.isi, unperturbed.summary.isi);
    assert!(
        native.summary.isi > 100.0 * unperturbed.summary.isi,
        "{} vs {}",
        native.summary.isi,
        unperturbed.summary.isi
    );
}

/// The generated plant's rate is f + g u at any state and input, against the interpreted
/// plant's `derivative`, bit for bit, with parameters other than the file's.
#[test]
fn the_generated_plant_rate_is_the_interpreted_one() {
    let (compiled, _) = setup();
    let overrides = [("ks".to_string(), 5.5), ("m".to_string(), 0.2)];
    let mut interpreted = liectl_targets::sim::Plant::new(&compiled.analyzed.model, &overrides);
    let params = fj::Params::<f64> { ks: 5.5, m: 0.2, ..Default::default() };
    let mut plant = fj::Plant::new(fj::Params::<f64>::default());
    plant.set_params(params);
    assert_eq!(plant.params(), &params);
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 8.0 - 4.0
    };
    for _ in 0..1000 {
        let x = [next(), next(), next(), next()];
        let u = [6.0 * next()];
        let mut expected = [0.0; 4];
        interpreted.derivative(&x, &u, &[], &mut expected);
        let got = plant.derivative(&x, &u, &[]);
        assert_eq!(got.map(f64::to_bits), expected.map(f64::to_bits), "at x = {x:?}, u = {u:?}");
    }
}

#[test]
fn the_paper_results_hold() {
    let (compiled, sim) = setup();
    let mut summaries = Vec::new();
    for name in ["fl", "ifl", "sm", "ism", "pid"] {
        let mut c = Interpreted::new(&compiled, name).unwrap();
        let t = sim.run(&mut c);
        eprintln!(
            "{name}: ISI {:.3e}, max |e| {:.4} rad, peak {:.2} V",
            t.summary.isi, t.summary.max_abs_error, t.summary.peak_input
        );
        assert!(t.summary.diverged_at.is_none(), "{name} diverged");
        summaries.push(t.summary);
    }
    let (nonlinear, pid) = summaries.split_at(4);
    // The four nonlinear controllers track within a few hundredths of a radian, with no
    // saturation of the 24 V amplifier ...
    for s in nonlinear {
        assert!(s.max_abs_error < 0.03, "{}: {}", s.controller, s.max_abs_error);
        assert!(s.peak_input < 24.0, "{}: {}", s.controller, s.peak_input);
    }
    // ... while the PID on the base lets the tip ring and sag under gravity: by the
    // paper, about m g l / (2 ks) = 0.1 rad of offset at pi/2 and oscillations at 2.7 Hz.
    let pid = &pid[0];
    assert!(pid.max_abs_error > 0.2, "{}", pid.max_abs_error);
    let worst_nonlinear = nonlinear.iter().map(|s| s.isi).fold(0.0, f64::max);
    assert!(pid.isi > 100.0 * worst_nonlinear, "{} vs {worst_nonlinear}", pid.isi);
}

/// A generated plant of another model is refused before the run starts, not in the loop.
#[test]
#[should_panic(expected = "a native plant of another shape")]
fn a_plant_of_another_shape_is_refused_before_the_run() {
    let (_, sim) = setup();
    let mut plant = GeneratedPlant::<_, 4, 1, 3> { plant: pendulum::Plant::new(pendulum::Params::<f64>::default()) };
    sim.run_native(generated("fl").as_mut(), &mut plant);
}
