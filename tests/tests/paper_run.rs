//! The paper's experiment (Sec. IV-B, `examples/scenarios/paper.toml`: 1 ms sampling,
//! 4000-count encoders, estimated velocities) with the five synthesized controllers:
//! the interpreter (what `liectl sim` runs) and the `model!`-generated code give the same
//! trajectory, and the controllers do what the paper reports.

use liectl_dsl::source::SourceFile;
use liectl_targets::interpret::{Generated, Interpreted};
use liectl_targets::sim::{SimController, Simulation, Trace};
use liectl_tests::flexible_joint as fj;
use std::path::Path;

fn setup() -> (liectl_dsl::Compiled, Simulation) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = SourceFile::read(&root.join("examples/flexible_joint.lie")).unwrap();
    let compiled = liectl_dsl::compile(&model, &Default::default()).unwrap();
    let scenario = SourceFile::read(&root.join("examples/scenarios/paper.toml")).unwrap();
    let sim = Simulation::load(&compiled.analyzed, &scenario, &root.join("examples/scenarios")).unwrap_or_else(|e| {
        e.eprint();
        panic!("the paper scenario loads")
    });
    (compiled, sim)
}

fn generated(name: &str) -> Box<dyn SimController> {
    let p = fj::Params::<f64>::default();
    match name {
        "fl" => Box::new(Generated::<_, 4, 1, 5>::new(name, fj::Fl::new(p))),
        "ifl" => Box::new(Generated::<_, 4, 1, 5>::new(name, fj::Ifl::new(p))),
        "sm" => Box::new(Generated::<_, 4, 1, 5>::new(name, fj::Sm::new(p))),
        "ism" => Box::new(Generated::<_, 4, 1, 5>::new(name, fj::Ism::new(p))),
        "pid" => Box::new(Generated::<_, 4, 1, 5>::new(name, fj::Pid::new(p))),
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
