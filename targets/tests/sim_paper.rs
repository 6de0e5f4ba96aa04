//! The paper's experiment (Sec. IV-B) run with a hand-written exact feedback
//! linearization: it tracks, with ideal sensing and through the encoders, and the
//! encoders' quantization is what the controller sees.

mod sim_common;

use liectl_dsl::source::SourceFile;
use liectl_targets::sim::scenario::Sensing;
use sim_common::*;
use std::f64::consts::TAU;

#[test]
fn feedback_linearization_tracks_the_paper_reference_with_ideal_sensing() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let mut sim = shipped_scenario(&analyzed, "paper.toml");
    sim.scenario.sensing = Sensing::Ideal;
    let trace = sim.run(&mut TestFl::paper(&analyzed));
    let s = &trace.summary;
    eprintln!(
        "ideal sensing: ISI {:.3e} rad^2 s, max |e| {:.3e} rad, peak |V| {:.3} V",
        s.isi, s.max_abs_error, s.peak_input
    );
    assert_eq!(trace.time.len(), 18_001);
    assert!(s.diverged_at.is_none());
    // What is left is the zero-order hold (the law is exact in continuous time) and the
    // DAC's 2.9 mV steps: measured ISI 1.4e-8 rad^2 s, max |e| 1.7e-4 rad, peak 7.0 V.
    assert!(s.max_abs_error < 5e-4, "{s:?}");
    assert!(s.isi < 1e-7, "{s:?}");
    // The moves take about 7 V, well within the limits.
    assert!(s.peak_input > 1.0 && s.peak_input < 24.0, "{s:?}");
    assert!(!s.status.contains(&"SATURATED"), "{s:?}");
    // Settled at pi/2 at t = 6 s and at 0 at the end.
    let at = |t: f64| (t / 1e-3).round() as usize;
    assert!((trace.outputs[0][at(6.0)] - std::f64::consts::FRAC_PI_2).abs() < 1e-4);
    assert!(trace.outputs[0][at(18.0)].abs() < 1e-4);
}

#[test]
fn feedback_linearization_tracks_through_the_encoders() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let mut sim = shipped_scenario(&analyzed, "paper.toml");
    let mut fl = TestFl::paper(&analyzed);
    fl.record = true;
    let trace = sim.run(&mut fl);
    let s = &trace.summary;
    eprintln!(
        "encoders: ISI {:.3e} rad^2 s, max |e| {:.3e} rad, peak |V| {:.3} V",
        s.isi, s.max_abs_error, s.peak_input
    );
    assert!(s.diverged_at.is_none(), "{s:?}");
    assert!(s.max_abs_error < MAX_ERROR_ENCODERS, "{s:?}");
    assert!(s.isi < ISI_ENCODERS, "{s:?}");

    // What the controller saw: positions on the encoder's grid, within one count below
    // the truth; velocities from the low-pass difference, near the truth.
    let q = TAU / 4000.0;
    let mut worst_velocity = 0.0f64;
    for (k, seen) in fl.seen.iter().enumerate() {
        for (p, v) in [(0, 1), (2, 3)] {
            let truth = trace.states[p][k];
            let counts = seen[p] / q;
            assert!((counts - counts.round()).abs() < 1e-6, "k = {k}: {} is not on the grid", seen[p]);
            assert!((0.0..q + 1e-12).contains(&(truth - seen[p])), "k = {k}: {truth} read as {}", seen[p]);
            if k > 100 {
                worst_velocity = worst_velocity.max((seen[v] - trace.states[v][k]).abs());
            }
        }
    }
    eprintln!("encoders: worst velocity estimate error {worst_velocity:.3} rad/s");
    assert!(worst_velocity > 0.01, "the velocities are estimated, not copied");
    assert!(worst_velocity < 5.0, "{worst_velocity}");

    // Quantization costs accuracy: more error than with the true state.
    sim.scenario.sensing = Sensing::Ideal;
    let ideal = sim.run(&mut TestFl::paper(&analyzed));
    assert!(s.isi > 10.0 * ideal.summary.isi, "{} vs {}", s.isi, ideal.summary.isi);
    assert!(s.max_abs_error > 2.0 * ideal.summary.max_abs_error);
}

/// With the paper's 4000-count encoders and 50 Hz low-pass velocities, measured: max |e|
/// 1.04e-2 rad, ISI 5.5e-5 rad^2 s, peak 11.1 V, worst velocity error 1.1 rad/s (the
/// test prints them with `-- --nocapture`).
const MAX_ERROR_ENCODERS: f64 = 0.03;
const ISI_ENCODERS: f64 = 3e-4;

#[test]
fn the_pendulum_perturbs_the_linearized_arm() {
    // FL designed on the unperturbed arm, on the pendulum plant: a steady error appears
    // (the paper's Fig. 16), larger once the mass is out at 0.45 m. Measured at pi/2:
    // -0.052 rad with the mass in (t = 2.9 s and 9.9 s), -0.120 rad with it out (7.5 s);
    // none at 0, where gravity pulls along the arm.
    let analyzed = analyzed_example("flexible_joint.lie");
    let mut sim = shipped_scenario(&analyzed, "paper-perturbed.toml");
    sim.scenario.sensing = Sensing::Ideal;
    let trace = sim.run(&mut TestFl::paper(&analyzed));
    let at = |t: f64| (t / 1e-3).round() as usize;
    let error = |t: f64| trace.outputs[0][at(t)] - trace.references[0][at(t)];
    eprintln!(
        "perturbed: error at 2.9 s {:.4}, 7.5 s {:.4}, 9.9 s {:.4}, 17 s {:.4} rad; ISI {:.3e}",
        error(2.9),
        error(7.5),
        error(9.9),
        error(17.0),
        trace.summary.isi
    );
    assert!(trace.summary.diverged_at.is_none());
    assert!(error(2.9).abs() > 1e-3, "the servo's masses alone offset the tip");
    assert!(error(7.5).abs() > 2.0 * error(2.9).abs(), "moving the mass out offsets it more");
    assert!((error(9.9) - error(2.9)).abs() < 0.2 * error(2.9).abs(), "back in, back to the first offset");
}

#[test]
fn runs_side_by_side_are_the_runs_one_after_the_other() {
    // `liectl sim --controller all` runs the controllers on the machine's cores, each
    // thread integrating its group of runs in lockstep (the plants as lanes of one tape):
    // every trace must be the sequential one, bit for bit, and in the controllers' order,
    // whatever the grouping (6 runs: 4 + 2 lanes on one thread, 3 + 3 on two, 2 + 2 + 2
    // on four), with and without disturbances.
    let path = example("flexible_joint.lie");
    let file = SourceFile::read(&path).unwrap();
    let compiled = liectl_dsl::compile(&file, &Default::default()).unwrap_or_else(|_| panic!("compiles"));
    for scenario in ["paper.toml", "paper-perturbed.toml"] {
        let mut sim = shipped_scenario(&compiled.analyzed, scenario);
        sim.scenario.samples = 3000;
        let names: Vec<String> = ["fl", "ifl", "sm", "ism", "pid", "zero"].map(String::from).into();
        let mut controllers = liectl_targets::sim::controllers_for(&compiled, &names).unwrap();
        let sequential: Vec<_> = controllers.iter_mut().map(|c| sim.run(c.as_mut())).collect();
        for threads in [1, 2, 4] {
            let parallel = sim.run_all(&mut controllers, threads);
            assert_eq!(parallel.len(), names.len());
            for (p, s) in parallel.iter().zip(&sequential) {
                let what = format!("{} with {threads} threads, {scenario}", p.controller);
                assert_eq!(p.controller, s.controller);
                assert_eq!(p.summary.isi.to_bits(), s.summary.isi.to_bits(), "{what}");
                assert_eq!(p.states, s.states, "{what}");
                assert_eq!(p.inputs, s.inputs, "{what}");
                assert_eq!(p.outputs, s.outputs, "{what}");
                assert_eq!(p.summary.status, s.summary.status, "{what}");
            }
        }
    }
}
