//! Scenario files: the shipped ones load, and each way a scenario can fail to fit the
//! model gives an error that names the TOML key and points at its line and column.

mod sim_common;

use liectl_runtime::EstimatorConfig;
use liectl_targets::sim::scenario::Sensing;
use sim_common::*;

const VALID: &str = r#"duration = 1.0
sample_time = 0.001
[reference.y]
moves = [{ at = 0.1, duration = 0.5, to = 1.0 }]
"#;

/// The rendered errors of a scenario that must fail on the paper's model.
fn errors(scenario: &str) -> String {
    let analyzed = analyzed_example("flexible_joint.lie");
    match simulation(&analyzed, scenario, &example("scenarios")) {
        Ok(_) => panic!("the scenario was accepted:\n{scenario}"),
        Err(e) => e.render_plain(),
    }
}

/// Checks that the errors of `scenario` contain every one of `expected`.
fn check(scenario: &str, expected: &[&str]) {
    let text = errors(scenario);
    for e in expected {
        assert!(text.contains(e), "expected `{e}` in:\n{text}");
    }
}

#[test]
fn shipped_scenarios_load() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let paper = shipped_scenario(&analyzed, "paper.toml");
    let s = &paper.scenario;
    assert_eq!((s.duration, s.sample_time, s.samples, s.substeps), (18.0, 1e-3, 18_000, 10));
    assert_eq!(s.references[0].profile.segments().len(), 2);
    assert_eq!(s.references[0].profile.smoothness(), 4);
    assert_eq!(s.references[0].profile.final_value(), 0.0);
    assert_eq!(s.references[0].profile.segments()[0].to, std::f64::consts::FRAC_PI_2);
    let Sensing::Encoders(encoders) = &s.sensing else { panic!("encoders") };
    assert_eq!(encoders.len(), 2);
    assert_eq!(encoders[0].config.counts_per_rev, 4000);
    assert_eq!((encoders[0].state, encoders[0].velocity), (0, Some(1)));
    assert_eq!((encoders[1].state, encoders[1].velocity), (2, Some(3)));
    assert_eq!(encoders[1].estimator, EstimatorConfig::LowPass { cutoff_hz: 50.0 });
    assert_eq!(s.actuators[0].limits, Some((-24.0, 24.0)));
    assert_eq!(s.actuators[0].dac_bits, Some(14));
    assert_eq!(paper.reference_len(), 5);

    let perturbed = shipped_scenario(&analyzed, "paper-perturbed.toml");
    assert_eq!(perturbed.plant_name, "flexible_joint_pendulum");
    let drive = &perturbed.scenario.disturbances[0];
    assert_eq!(drive.targets, [0, 1, 2]);
    assert_eq!(drive.profile.segments()[0].to, std::f64::consts::PI);
    assert_eq!(drive.profile.segments()[1].t0, 8.0);
}

#[test]
fn defaults() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let sim = simulation(&analyzed, VALID, &root()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let s = &sim.scenario;
    assert_eq!(s.substeps, 10);
    assert_eq!(s.sensing, Sensing::Ideal);
    assert_eq!(s.initial, [0.0; 4]);
    // The model's `input V in [-24, 24]`, no DAC.
    assert_eq!(s.actuators[0].limits, Some((-24.0, 24.0)));
    assert_eq!(s.actuators[0].dac_bits, None);
    // The reference's order defaults to the relative degree.
    assert_eq!(s.references[0].profile.smoothness(), 4);
}

#[test]
fn unknown_state_with_a_suggestion() {
    check(
        &format!("{VALID}[initial]\ntheta3 = 0.1\n"),
        &[
            "error: `initial.theta3` is not a state of `flexible_joint`",
            "scenario.toml:6:1",
            "unknown state",
            "help: a state with a similar name exists: `theta2`",
        ],
    );
}

#[test]
fn unknown_parameter_lists_the_parameters() {
    check(
        &format!("{VALID}[plant.params]\nzeta = 2\n"),
        &[
            "error: `plant.params.zeta` is not a parameter of `flexible_joint`",
            "scenario.toml:6:1",
            "note: the parameters of `flexible_joint` are `Ja`, `Jb`, `m`, `l`, `ks`, `N`, `kt`, `Rm`",
        ],
    );
}

#[test]
fn unknown_disturbance() {
    check(
        &format!("{VALID}[disturbance.phi]\nmoves = []\n"),
        &[
            "error: `disturbance.phi` is not a disturbance of `flexible_joint`",
            "scenario.toml:5:14",
            "note: `flexible_joint` has no disturbances",
        ],
    );
}

#[test]
fn unknown_output_and_missing_reference() {
    check(
        "duration = 1.0\nsample_time = 0.001\n[reference.z]\nstart = 0.0\n",
        &[
            "error: `reference.z` is not an output of `flexible_joint`",
            "scenario.toml:3:12",
            "error: no reference for the output `y`",
            "help: add `[reference.y]`",
        ],
    );
}

#[test]
fn reference_order_below_the_relative_degree() {
    check(
        "duration = 1.0\nsample_time = 0.001\n[reference.y]\norder = 3\n",
        &[
            "error: `reference.y.order` is below the relative degree of `y`",
            "scenario.toml:4:9",
            "order 3, but `y` has relative degree 4",
            "help: use `order = 4` or more",
        ],
    );
}

#[test]
fn negative_and_inconsistent_times() {
    check(
        "duration = -1.0\nsample_time = 0.001\n[reference.y]\n",
        &["error: `duration` must be positive", "scenario.toml:1:12", "is -1"],
    );
    check(
        "duration = 1.0\nsample_time = 0\n[reference.y]\n",
        &["error: `sample_time` must be positive", "scenario.toml:2:15"],
    );
    check(
        "duration = 1.0005\nsample_time = 0.001\n[reference.y]\n",
        &["error: `duration` is not a whole number of samples", "help: make `duration` a multiple of `sample_time`"],
    );
    check(
        "duration = 1.0\nsample_time = 0.001\nsubsteps = 0\n[reference.y]\n",
        &["error: `substeps` must be in 1..=100000", "scenario.toml:3:12"],
    );
    check(
        "duration = 1.0\nsample_time = 0.001\n[reference.y]\nmoves = [{ at = 0.1, duration = -0.5, to = 1.0 }]\n",
        &["error: `reference.y.moves[0].duration` is negative", "scenario.toml:4:33"],
    );
    check(
        "duration = 1.0\nsample_time = 0.001\n[reference.y]\n\
         moves = [{ at = 0.1, duration = 0.5, to = 1.0 }, { at = 0.3, duration = 0.5, to = 0.0 }]\n",
        &[
            "error: `reference.y.moves[1]` starts before the previous move ends",
            "starts at 0.3 s; the previous move ends at 0.6 s",
        ],
    );
}

#[test]
fn numbers_may_be_constant_expressions() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let text = "duration = 1\nsample_time = \"1/1000\"\n[reference.y]\nmoves = [{ at = 0.1, duration = 0.5, to = \"pi/4\" }]\n";
    let sim = simulation(&analyzed, text, &root()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    assert_eq!(sim.scenario.samples, 1000);
    assert_eq!(sim.scenario.references[0].profile.final_value(), std::f64::consts::FRAC_PI_4);
    check(
        "duration = 1.0\nsample_time = 0.001\n[reference.y]\nmoves = [{ at = 0.1, duration = 0.5, to = \"pi/\" }]\n",
        &["error: `reference.y.moves[0].to` is not a number", "scenario.toml:4:43"],
    );
}

#[test]
fn toml_and_schema_errors_have_positions() {
    check(&format!("{VALID}durations = 2\n"), &["unknown field `durations`", "scenario.toml:5:1"]);
    check("duration = 1.0\n[reference.y]\n", &["missing field `sample_time`"]);
    check("duration = 1.0\nsample_time = [\n", &["scenario.toml:2:"]);
    check(
        "duration = true\nsample_time = 0.001\n",
        &[
            "invalid type: boolean `true`, expected a number, or a string holding a constant expression",
            "scenario.toml:1:12",
        ],
    );
}

#[test]
fn sensing_errors() {
    let encoder = |body: &str| format!("{VALID}[sensing]\nkind = \"encoders\"\n[[sensing.encoders]]\n{body}");
    check(
        &format!("{VALID}[sensing]\nkind = \"encoder\"\n"),
        &["error: `sensing.kind` must be \"ideal\" or \"encoders\"", "scenario.toml:6:8", "did you mean \"encoders\"?"],
    );
    check(&format!("{VALID}[sensing]\nkind = \"encoders\"\n"), &["without any `[[sensing.encoders]]`"]);
    check(
        &encoder(
            "state = \"theta1\"\ncounts_per_rev = 4000\nestimator = { kind = \"levant\" }\nvelocity = \"omega1\"\n",
        ),
        &["error: `sensing.encoders[0].estimator` needs `lipschitz` for \"levant\""],
    );
    check(
        &encoder("state = \"theta1\"\ncounts_per_rev = 4000\nvelocity = \"theta1\"\n"),
        &["error: `sensing.encoders[0].velocity` estimates `theta1` a second time", "scenario.toml:10:12"],
    );
    check(
        &encoder("state = \"theta1\"\ncounts_per_rev = 0\n"),
        &["error: `sensing.encoders[0].counts_per_rev` must be in 1..=4294967295", "scenario.toml:9:18"],
    );
    check(
        &encoder(
            "state = \"theta1\"\ncounts_per_rev = 4000\nestimator = { kind = \"lowpass\" }\nvelocity = \"omega1\"\n",
        ),
        &["`sensing.encoders[0].estimator.kind` must be one of", "did you mean \"low_pass\"?"],
    );
}

#[test]
fn actuator_errors() {
    check(
        &format!("{VALID}[actuator.U]\ndac_bits = 12\n"),
        &["error: `actuator.U` is not an input of `flexible_joint`"],
    );
    check(
        &format!("{VALID}[actuator.V]\nlimits = [5, -5]\n"),
        &["error: `actuator.V.limits` is empty", "scenario.toml:6:10"],
    );
    // A model without declared limits needs them for a DAC.
    let analyzed = analyzed_text("int.lie", "model int\nstate x\ninput u\nder(x) = u\noutput y = x\n");
    let text = "duration = 1.0\nsample_time = 0.01\n[reference.y]\n[actuator.u]\ndac_bits = 12\n";
    let e = simulation(&analyzed, text, &root()).expect_err("no limits").render_plain();
    assert!(e.contains("error: `actuator.u.dac_bits` without limits"), "{e}");
    assert!(e.contains("scenario.toml:5:12"), "{e}");
}

#[test]
fn plant_model_errors() {
    check(
        &format!("{VALID}[plant]\nmodel = \"missing.lie\"\n"),
        &["error: cannot read the plant model", "scenario.toml:6:9", "relative to the scenario file's folder"],
    );
    // A plant that lacks one of the controllers' states.
    let dir = std::env::temp_dir().join(format!("liectl-sim-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("small.lie"),
        "model small\nstate theta1, omega1\ninput V\nder(theta1) = omega1\nder(omega1) = V\noutput y = theta1\n",
    )
    .unwrap();
    let analyzed = analyzed_example("flexible_joint.lie");
    let text = format!("{VALID}[plant]\nmodel = \"small.lie\"\n");
    let e = simulation(&analyzed, &text, &dir).expect_err("missing state").render_plain();
    assert!(e.contains("error: the plant model `small` has no state `theta2`"), "{e}");
    assert!(e.contains("scenario.toml:6:9"), "{e}");
    // A plant model with errors reports them in its own file.
    std::fs::write(dir.join("broken.lie"), "model broken\nstate x\ninput V\nder(x) = V + q\noutput y = x\n").unwrap();
    let text = format!("{VALID}[plant]\nmodel = \"broken.lie\"\n");
    let e = simulation(&analyzed, &text, &dir).expect_err("broken plant").render_plain();
    assert!(e.contains("unknown name `q`") && e.contains("broken.lie:4:"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_error_of_a_file_is_reported() {
    let text = errors(
        "duration = -1\nsample_time = 0.001\n[initial]\nthet1 = 0\n[reference.y]\norder = 2\n[plant.params]\nJc = 1\n",
    );
    assert_eq!(text.matches("error:").count(), 4, "{text}");
    // In source order.
    let position = |s: &str| text.find(s).unwrap_or_else(|| panic!("`{s}` in:\n{text}"));
    assert!(position("`duration`") < position("`initial.thet1`"));
    assert!(position("`initial.thet1`") < position("`reference.y.order`"));
    assert!(position("`reference.y.order`") < position("`plant.params.Jc`"));
}

/// `trim_initial`: the paper arm starts at rest at theta1 = pi/2, the spring wound against
/// gravity (ks theta2 = -(m g0 l / 2) sin(theta1 + theta2), solved here by fixed-point
/// iteration), and its FL holds it there from the first sample; a plant without an
/// equilibrium with the held states is an error at the key.
#[test]
fn a_scenario_may_start_at_the_trimmed_equilibrium() {
    let analyzed = analyzed_example("flexible_joint.lie");
    let (m, l, g0, ks) = (0.1633, 0.5, 9.81, 4.0);
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut theta2 = 0.0f64;
    for _ in 0..100 {
        theta2 = -(m * g0 * l / 2.0) * (half_pi + theta2).sin() / ks;
    }
    let text = format!(
        "duration = 1.0\nsample_time = 0.001\ntrim_initial = true\n[initial]\ntheta1 = \"pi/2\"\n[reference.y]\nstart = {:?}\n",
        half_pi + theta2
    );
    let sim = simulation(&analyzed, &text, &example("scenarios")).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let x = &sim.scenario.initial;
    assert!(x[0] == half_pi && (x[2] - theta2).abs() < 1e-12 && x[1].abs() < 1e-12 && x[3].abs() < 1e-12, "{x:?}");
    let model_text = std::fs::read_to_string(example("flexible_joint.lie")).expect("the paper model");
    let file = liectl_dsl::source::SourceFile::new("examples/flexible_joint.lie", model_text);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("the paper model compiles");
    let mut fl = liectl_targets::sim::controllers_for(&compiled, &["fl".to_string()]).expect("fl");
    let trace = sim.run(fl[0].as_mut());
    assert!(trace.summary.max_abs_error < 1e-9, "{:?}", trace.summary);
    // theta1 and theta2 both held (at 1.5 and 1): the spring and gravity do not balance
    // there, whatever the voltage, so there is no equilibrium.
    check(
        "duration = 1.0\nsample_time = 0.001\ntrim_initial = true\n[initial]\ntheta1 = 1.5\ntheta2 = 1.0\n[reference.y]\n",
        &["scenario.toml:3:16", "`trim_initial`: no equilibrium found", "held: theta1, theta2"],
    );
}
