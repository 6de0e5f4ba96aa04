//! A sweep's runs go in lockstep, several runs' plants (each with its own parameters,
//! initial state, encoders and noise) as the lanes of one tape: every trace must be, bit
//! for bit, the simulator's run of the same perturbation on its own.

mod sim_common;

use liectl_dsl::source::SourceFile;
use liectl_targets::sim::{self, Simulation, Trace};
use liectl_targets::sweep::{runs, spec};
use sim_common::*;

/// The paper's experiment, shortened to 3 s (one move at 0.5 s), with encoders.
const SCENARIO: &str = r#"
duration = 3.0
sample_time = 0.001
substeps = 10
[initial]
theta1 = 0.0
theta2 = 0.0
[reference.y]
start = 0.0
moves = [ { at = 0.5, duration = 0.6, to = "pi/2" } ]
[sensing]
kind = "encoders"
[[sensing.encoders]]
state = "theta1"
counts_per_rev = 4000
velocity = "omega1"
[[sensing.encoders]]
state = "theta2"
counts_per_rev = 4000
velocity = "omega2"
[actuator.V]
limits = [-24.0, 24.0]
dac_bits = 14
"#;

fn same(a: &Trace, b: &Trace, what: &str) {
    let columns = |t: &Trace| {
        let mut c = vec![t.time.clone(), t.isi.clone()];
        c.extend(t.references.iter().chain(&t.outputs).chain(&t.inputs).chain(&t.states).cloned());
        c.extend(t.log.iter().map(|(_, v)| v.clone()));
        c
    };
    let (ca, cb) = (columns(a), columns(b));
    assert_eq!(ca.len(), cb.len(), "{what}");
    for (k, (x, y)) in ca.iter().zip(&cb).enumerate() {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(x) == bits(y), "{what}: column {k} differs");
    }
    assert_eq!(a.summary.isi.to_bits(), b.summary.isi.to_bits(), "{what}");
}

#[test]
fn runs_in_lockstep_are_the_simulators_runs_bit_for_bit() {
    let text = std::fs::read_to_string(example("flexible_joint.lie")).expect("the paper model");
    let compiled = liectl_dsl::compile(&SourceFile::new("examples/flexible_joint.lie", text), &Default::default())
        .expect("the paper model compiles");
    let base = simulation(&compiled.analyzed, SCENARIO, &root()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let text = r#"
[params]
Ja = { kind = "uniform", spread = 0.2 }
ks = { kind = "normal", spread = 0.1 }
[initial]
theta1 = { kind = "uniform", range = [-0.01, 0.01] }
[sensing]
counts_per_rev = { kind = "values", values = [4000, 1000] }
noise = { kind = "log_uniform", range = [1e-6, 1e-4] }
"#;
    let sweep =
        spec::load(&SourceFile::new("sweep.toml", text), &base).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let names = vec!["fl".to_string(), "ism".to_string()];
    let make = || sim::controllers_for(&compiled, &names).expect("controllers");
    // Runs 5..9 as the sweep runs them: 4 runs x 2 controllers, lanes of 4.
    let mut sets: Vec<_> = (0..4).map(|_| make()).collect();
    let done = runs::batch(&base, &sweep, 3, 5..9, &mut sets);
    assert_eq!(done.len(), 4);
    for (record, traces) in &done {
        let perturbed: Simulation = base.perturbed(&sweep.perturbation(&record.draw)).expect("applies");
        for (c, trace) in traces.iter().enumerate() {
            let mut alone = make();
            let expected = perturbed.run(alone[c].as_mut());
            same(trace, &expected, &format!("run {} {}", record.draw.run, names[c]));
        }
    }
    // The runs differ from each other (the lanes are not one run four times).
    assert_ne!(done[0].1[0].summary.isi, done[1].1[0].summary.isi);
}
