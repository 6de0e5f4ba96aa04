//! `liectl inspect` end to end: the binary, its JSON, its report and its exit codes.

use std::path::PathBuf;
use std::process::{Command, Output};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples").join(name)
}

fn liectl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_liectl")).args(args).output().expect("liectl runs")
}

/// A folder of this test's own under the temp dir (not made).
fn scratch_path(test: &str) -> PathBuf {
    std::env::temp_dir().join(format!("liectl-cli-{}-{test}", std::process::id()))
}

/// [`scratch_path`], made.
fn scratch(test: &str) -> PathBuf {
    let dir = scratch_path(test);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = liectl(args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

#[test]
fn json_has_the_documented_shape() {
    let path = example("flexible_joint.lie");
    let v = json(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["model"], "flexible_joint");
    assert_eq!(v["states"], serde_json::json!(["theta1", "omega1", "theta2", "omega2"]));
    assert_eq!(v["inputs"], serde_json::json!(["V"]));
    assert_eq!(v["outputs"], serde_json::json!(["y"]));
    assert_eq!(v["relative_degree"], serde_json::json!([4]));
    assert_eq!(v["full_state_linearizable"], true);
    let lie = &v["lie"][0];
    assert_eq!(lie["output"], "y");
    assert_eq!(lie["lf"].as_array().unwrap().len(), 5);
    assert_eq!(lie["lf"][0], "theta1 + theta2");
    assert_eq!(lie["lg_lf"], serde_json::json!(["ks*N*kt/(Ja*Jb*Rm)"]));
    assert!(v.get("values").is_none(), "values only with --at");
    // Every expression is `.lie` syntax: it parses.
    let mut exprs = liectl_dsl::sym::Exprs::new();
    for e in lie["lf"].as_array().unwrap().iter().chain(lie["lg_lf"].as_array().unwrap()) {
        liectl_dsl::check::parse_expression(&mut exprs, e.as_str().unwrap()).expect("parses");
    }
}

/// The JSON's expressions name its `lets`; read back with them (each let substituted
/// into what follows it), every derivative evaluates to the value `--at` reports.
#[test]
fn expressions_read_back_through_their_lets() {
    use liectl_dsl::sym::Exprs;
    let models = [
        ("two_link_flexible_arm.lie", "q1=0.3,w1=-0.4,q2=0.7,w2=0.2,th1=0.1,v1=0.5,th2=-0.2,v2=0.3"),
        ("two_link_flexible_arm_el.lie", "q1=0.3,q1'=-0.4,q2=0.7,q2'=0.2,th1=0.1,th1'=0.5,th2=-0.2,th2'=0.3"),
        ("flexible_joint.lie", "theta1=0.3,omega1=-0.4,theta2=0.02,omega2=0.2"),
    ];
    fn read(
        ex: &mut Exprs,
        text: &str,
        lets: &std::collections::HashMap<liectl_dsl::sym::SymbolId, liectl_dsl::sym::ExprId>,
    ) -> liectl_dsl::sym::ExprId {
        let e = liectl_dsl::check::parse_expression(ex, text).unwrap_or_else(|e| panic!("{text}: {e}"));
        ex.substitute(e, lets)
    }
    for (name, at) in models {
        let path = example(name);
        let v = json(&["inspect", path.to_str().unwrap(), "--json", "--at", at]);
        let mut ex = Exprs::new();
        let mut lets = std::collections::HashMap::new();
        for l in v["lets"].as_array().unwrap() {
            let value = read(&mut ex, l["value"].as_str().unwrap(), &lets);
            let symbol = ex.symbol(l["name"].as_str().unwrap());
            lets.insert(symbol, value);
        }
        // Every symbol's value: the file's parameters, the state of `--at`.
        let file = liectl_dsl::source::SourceFile::read(&path).unwrap();
        let analyzed = liectl_dsl::analyze(&file, &Default::default()).unwrap();
        let model = &analyzed.model;
        let mut known: std::collections::HashMap<String, f64> =
            model.params.iter().map(|p| (p.name.clone(), p.value.to_f64())).collect();
        for pair in at.split(',') {
            let (n, x) = pair.split_once('=').unwrap();
            known.insert(n.to_string(), x.parse().unwrap());
        }
        for (lie, values) in v["lie"].as_array().unwrap().iter().zip(v["values"].as_array().unwrap()) {
            for key in ["lf", "lg_lf"] {
                for (text, value) in lie[key].as_array().unwrap().iter().zip(values[key].as_array().unwrap()) {
                    let e = read(&mut ex, text.as_str().unwrap(), &lets);
                    let got = ex.eval(e, &|s| known.get(ex.symbol_name(s)).copied().unwrap_or(0.0));
                    let want = value.as_f64().unwrap();
                    assert!(
                        (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                        "{name} {key}: {text} = {got}, not {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn values_at_a_state_with_parameters_overridden() {
    let path = example("flexible_joint.lie");
    let path = path.to_str().unwrap();
    let base = json(&["inspect", path, "--json", "--at", "theta1=pi/4,omega2=2"]);
    let values = &base["values"][0];
    assert_eq!(values["output"], "y");
    let lf: Vec<f64> = values["lf"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(lf.len(), 5);
    assert!((lf[0] - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    assert!((lf[1] - 2.0).abs() < 1e-15);
    // L_g L_f^3 h = ks*N*kt/(Ja*Jb*Rm): doubling ks doubles it.
    let lg = values["lg_lf"][0].as_f64().unwrap();
    let doubled = json(&["inspect", path, "--json", "--at", "theta1=pi/4,omega2=2", "--param", "ks=8"]);
    let lg2 = doubled["values"][0]["lg_lf"][0].as_f64().unwrap();
    assert!((lg2 - 2.0 * lg).abs() < 1e-9 * lg, "{lg} {lg2}");
}

#[test]
fn readable_report() {
    let out = liectl(&["inspect", example("maglev.lie").to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("output y: relative degree 3"), "{text}");
    assert!(text.contains("L_V L_f^2 h = -C*i/(m*L*z^2)"), "{text}");
    assert!(text.contains("full-state linearizable: yes"), "{text}");
    // The zero-current singularity is a warning on stderr, pointing into the file.
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("warning: the decoupling term L_g L_f^(r-1) h changes sign"), "{err}");
    assert!(err.contains("maglev.lie:"), "{err}");
}

#[test]
fn an_invalid_model_exits_1_with_the_report_on_stderr() {
    let dir = scratch("invalid");
    let path = dir.join("bad.lie");
    std::fs::write(&path, "model bad\nstate x\ninput u\nder(x) = -x + u\noutput y = z\n").unwrap();
    let out = liectl(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("error: unknown name `z`"), "{err}");
    assert!(err.contains("bad.lie:5:12"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn inspect_prints_the_declared_operating_point() {
    // z' = -(cos(x10) + b) z + a b sin(x10) once y = x1 is held at x10 (u = a sin(x10) - z):
    // the eigenvalue -(cos(pi) + 1/2) = 0.5 at x1 = pi, unstable; -1.5 at the origin.
    let dir = scratch("operating");
    let text = "model link\nparam a = 2\nparam b = 0.5\nstate x1, x2, z\ninput u\n\
                der(x1) = x2\nder(x2) = -a*sin(x1) + z + u\nder(z) = -cos(x1)*z + b*u\noutput y = x1\n";
    let path = dir.join("link.lie");
    std::fs::write(&path, format!("{text}operating x1 = pi\n")).unwrap();
    let path = path.to_str().unwrap();
    let out = liectl(&["inspect", path]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = String::from_utf8(out.stdout).unwrap();
    let line = "warning: linearized at x1 = 3.1416, x2 = 0, z = 0 (u = 0), the zero dynamics have the eigenvalue 0.5";
    assert!(report.contains(line), "{report}");
    // The compile-time warning's note says the same.
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("note: linearized at x1 = 3.1416, x2 = 0, z = 0 (u = 0)"), "{err}");
    let v = json(&["inspect", path, "--json"]);
    let zero = &v["zero_dynamics"];
    assert_eq!(zero["state"], serde_json::json!([std::f64::consts::PI, 0.0, 0.0]));
    assert_eq!(zero["input"], serde_json::json!([0.0]));
    assert_eq!(zero["stability"], "unstable");
    assert!((zero["eigenvalues"][0][0].as_f64().unwrap() - 0.5).abs() < 1e-9, "{zero}");
    assert!(zero["summary"].as_str().unwrap().starts_with("linearized at x1 = 3.1416"), "{zero}");
    // Without the line: the origin, as before.
    std::fs::write(path, text).unwrap();
    let v = json(&["inspect", path, "--json"]);
    let zero = &v["zero_dynamics"];
    assert_eq!(zero["state"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(zero["stability"], "asymptotically stable");
    assert!((zero["eigenvalues"][0][0].as_f64().unwrap() + 1.5).abs() < 1e-9, "{zero}");
    assert!(zero["summary"].as_str().unwrap().starts_with("linearized at x = 0 (u = 0)"), "{zero}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--explain` on a Lagrangian model with a block-diagonal mass matrix names the blocks it
/// solved one by one (the two-link arm: the links' D(q2), then each rotor's J_i), and
/// on one with a full mass matrix the one adjugate solve.
#[test]
fn explain_names_the_mass_matrix_blocks() {
    let out = liectl(&["inspect", example("two_link_flexible_arm_el.lie").to_str().unwrap(), "--explain"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("M is block-diagonal, 3 blocks: (q1, q2), (th1), (th2)"), "{text}");
    for q in ["q1''", "q2''", "th1''", "th2''"] {
        assert!(text.contains(&format!("    {q} = ")), "{q} in {text}");
    }
    let path = example("flexible_joint_el.lie");
    let v = json(&["inspect", path.to_str().unwrap(), "--explain", "--json"]);
    assert_eq!(v["explain"]["lagrangian"]["blocks"], serde_json::json!([["theta1", "theta2"]]), "{v}");
    let out = liectl(&["inspect", path.to_str().unwrap(), "--explain"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("solved for the accelerations, q'' = adj(M) b / det M:"));
}

#[test]
fn a_bad_command_line_exits_2() {
    let path = example("flexible_joint.lie");
    let path = path.to_str().unwrap();
    for args in [
        vec!["inspect", path, "--no-such-flag"],
        vec!["inspect", path, "--at", "theta9=1"],
        vec!["inspect", path, "--param", "nope=1"],
        vec!["inspect", path, "--at", "theta1"],
        vec!["inspect", path, "--at", "theta1=1,theta1=2"],
        vec!["inspect", path, "--param", "Ja=0.01,Ja=0.02"],
        vec!["inspect", path, "--box", "theta1=1:0"],
        vec!["inspect", "does/not/exist.lie"],
        vec![],
    ] {
        let out = liectl(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

#[test]
fn emit_writes_the_generated_module() {
    let dir = scratch("emit");
    let out = dir.join("flexible_joint.rs");
    let status = liectl(&[
        "emit",
        example("flexible_joint.lie").to_str().unwrap(),
        "--float",
        "f32",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let code = std::fs::read_to_string(&out).unwrap();
    assert!(code.contains("pub mod flexible_joint"));
    assert!(code.contains("pub type Float = f32;"));
    assert!(
        code.contains("pub type Ism<T>") && code.contains("impl<T: ::liectl_runtime::Real> ::liectl_runtime::Law<")
    );
    // The step comments count its operations.
    assert!(code.contains("operations after CSE"));
    // A bad model is exit 1, no file.
    let bad = dir.join("bad.lie");
    std::fs::write(&bad, "model m\nstate x\n").unwrap();
    let status = liectl(&["emit", bad.to_str().unwrap(), "-o", dir.join("bad.rs").to_str().unwrap()]);
    assert_eq!(status.status.code(), Some(1));
    assert!(!dir.join("bad.rs").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `inspect` shows the model as `model!` and `emit` compile it. With every `param` of the
/// two-link arm made a `const`, that is the laws derived with the constants kept as
/// symbols (folding them would cost more); for the paper arm, folded.
#[test]
fn inspect_reports_the_compiled_form_of_an_all_const_model() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("inspect-consts");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, symbolic) in [("two_link_flexible_arm.lie", true), ("flexible_joint.lie", false)] {
        let text = std::fs::read_to_string(example(name)).unwrap();
        let consts: String = text.lines().map(|l| l.replacen("param ", "const ", 1) + "\n").collect();
        let path = dir.join(name);
        std::fs::write(&path, &consts).unwrap();
        let file = liectl_dsl::source::SourceFile::new(name, consts);
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        let model = &compiled.analyzed.model;
        assert_eq!(model.const_symbols().next().is_some(), symbolic, "{name}");
        let v = json(&["inspect", path.to_str().unwrap(), "--json"]);
        for o in &compiled.analyzed.analysis.outputs {
            let lf = *o.lf.last().unwrap();
            let expected = model.exprs.program(&[lf]).operation_count();
            let label = format!("L_f^{} {}", o.relative_degree, o.name);
            let shown = v["sizes"].as_array().unwrap().iter().find(|s| s["expression"] == label.as_str()).unwrap();
            assert_eq!(shown["operations"], expected, "{name}: {label}");
        }
    }
}

/// The two-link arm's decoupling matrix and, below it, the closed-form inverse the steps
/// compute (in the text and in the JSON); a SISO model has no `inverse` entry.
#[test]
fn inspect_prints_the_closed_form_inverse() {
    let path = example("two_link_flexible_arm.lie");
    let out = liectl(&["inspect", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let at = text.find("its inverse in closed form").unwrap_or_else(|| panic!("{text}"));
    // D(q)'s constant entry, d22 = I2 + m2*lc2^2, is shared with the derivatives: a let.
    assert!(text[at..].contains("J2*t3/k2 ]"), "{text}");
    assert!(text.contains("  t3  = I2 + m2*lc2^2\n"), "{text}");
    let v = json(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["inverse"][1][1], "J2*t3/k2", "{v}");
    assert_eq!(v["lets"][2], serde_json::json!({"name": "t3", "value": "I2 + m2*lc2^2"}), "{v}");
    let v = json(&["inspect", example("flexible_joint.lie").to_str().unwrap(), "--json"]);
    assert!(v.get("inverse").is_none(), "{v}");
}

#[test]
fn a_file_that_is_not_utf8_is_an_error_at_its_first_bad_byte() {
    let dir = scratch("utf8");
    let path = dir.join("latin1.lie");
    std::fs::write(&path, b"model m\nstate x\n// caf\xe9\n").unwrap();
    let out = liectl(&["inspect", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("error: this file is not UTF-8 text"), "{err}");
    assert!(err.contains("latin1.lie:3:7"), "{err}");
    assert!(err.contains("0xe9"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_byte_order_mark_is_accepted() {
    let dir = scratch("bom");
    let path = dir.join("bom.lie");
    let mut text = b"\xef\xbb\xbf".to_vec();
    text.extend(std::fs::read(example("maglev.lie")).unwrap());
    std::fs::write(&path, text).unwrap();
    let out = liectl(&["inspect", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Positions count from the first character after the mark.
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("bom.lie:25:8"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_parameter_value_that_removes_the_input_is_named() {
    let path = example("flexible_joint.lie");
    let out = liectl(&["inspect", path.to_str().unwrap(), "--param", "Ja=0"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(
            "error: L_V L_f^3 y is not identically zero, but with the parameter values in force it is not finite"
        ),
        "{err}"
    );
    assert!(err.contains("`Ja = 0` does it"), "{err}");
    assert!(err.contains("flexible_joint.lie:26:8"), "{err}");
    assert!(!err.contains("no input reaches"), "{err}");
}

#[test]
fn at_lists_the_states_it_takes_as_zero() {
    let path = example("flexible_joint.lie");
    let v = json(&["inspect", path.to_str().unwrap(), "--json", "--at", "theta1=1,omega2=2"]);
    assert_eq!(v["at_defaulted"], serde_json::json!(["omega1", "theta2"]));
    let out = liectl(&["inspect", path.to_str().unwrap(), "--at", "theta1=1,omega2=2"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("values at   the --at state; not named there, so 0: omega1, theta2"), "{text}");
}

#[test]
fn an_emit_that_fails_leaves_no_folder() {
    let dir = scratch_path("emit-fails");
    let _ = std::fs::remove_dir_all(&dir);
    let path = example("flexible_joint.lie");
    let args = ["emit", path.to_str().unwrap(), "--target", "cortex-m4f", "--controller", "nosuch", "-o"];
    let out = liectl(&[&args[..], &[dir.to_str().unwrap()]].concat());
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!dir.exists(), "`{}` was left behind", dir.display());
}

/// `inspect --trim`: the paper arm held at theta1 = pi/2 rests with its velocities 0 and
/// the spring wound against gravity, ks theta2 = -(m g0 l / 2) sin(theta1 + theta2) (the
/// model's equations at rest, solved here by fixed-point iteration); a name the model
/// does not have is a usage error.
#[test]
fn trim_finds_the_equilibrium_with_the_held_states() {
    let model = example("flexible_joint.lie");
    let path = model.to_str().unwrap();
    let v = json(&["inspect", path, "--json", "--trim", "theta1=pi/2"]);
    let trim = &v["trim"];
    assert_eq!(trim["held"], serde_json::json!(["theta1"]));
    let state: Vec<f64> = trim["state"].as_array().unwrap().iter().map(|p| p[1].as_f64().unwrap()).collect();
    assert!((state[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15, "{trim}");
    let (m, l, g0, ks) = (0.1633, 0.5, 9.81, 4.0);
    let mut theta2 = 0.0f64;
    for _ in 0..100 {
        theta2 = -(m * g0 * l / 2.0) * (std::f64::consts::FRAC_PI_2 + theta2).sin() / ks;
    }
    assert!((state[2] - theta2).abs() < 1e-12, "{trim} against {theta2}");
    assert!(state[1].abs() < 1e-12 && state[3].abs() < 1e-12, "{trim}");
    assert!(trim["residual"].as_f64().unwrap() < 1e-12, "{trim}");
    let text = String::from_utf8(liectl(&["inspect", path, "--trim", "theta1=pi/2"]).stdout).unwrap();
    assert!(text.contains("trim (the equilibrium nearest the operating point, theta1 held):"), "{text}");
    assert!(text.contains("residual: max |f(x) + g(x) u| ="), "{text}");
    let out = liectl(&["inspect", path, "--trim", "theta9=1"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--trim: `theta9` is not a state or an input of `flexible_joint`"), "{stderr}");
}
