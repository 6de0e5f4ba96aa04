//! The gallery of `examples/` (issue 6 §3): each model's controllers, run by `liectl sim`
//! on its shipped scenario, track their reference: the largest tracking error under 1% of
//! the reference's excursion, no input saturated, no non-finite value or singular
//! decoupling, no divergence.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `liectl sim MODEL --controller all --scenario SCENARIO --json`, and each controller's
/// summary checked against `excursion` (the reference's largest move).
fn tracks(model: &str, scenario: &str, excursion: f64, controllers: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_liectl"))
        .current_dir(root())
        .args(["sim", &format!("examples/{model}"), "--controller", "all", "--json"])
        .args(["--scenario", &format!("examples/scenarios/{scenario}")])
        .output()
        .expect("run liectl");
    assert!(out.status.success(), "{model}: {}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let runs = json["controllers"].as_array().expect("controllers");
    let names: Vec<&str> = runs.iter().map(|r| r["controller"].as_str().unwrap()).collect();
    assert_eq!(names, controllers, "{model}");
    for run in runs {
        let name = run["controller"].as_str().unwrap();
        let error = run["max_abs_error"].as_f64().unwrap();
        eprintln!(
            "{model} {name}: max |e| {error:.3e} ({:.3}% of {excursion}), ISI {:.3e}, peak |u| {:.3}, status {}",
            100.0 * error / excursion,
            run["isi"].as_f64().unwrap(),
            run["peak_input"].as_f64().unwrap(),
            run["status"]
        );
        assert!(run["diverged_at"].is_null(), "{model} {name}: {run}");
        assert_eq!(run["status"], serde_json::json!([]), "{model} {name}: {run}");
        assert!(error < 0.01 * excursion, "{model} {name}: {run}");
    }
}

#[test]
fn spong_flexible_joint() {
    tracks("spong_flexible_joint.lie", "spong.toml", std::f64::consts::FRAC_PI_4, &["fl", "sm"]);
}

#[test]
fn spong_flexible_joint_from_its_lagrangian() {
    tracks("spong_flexible_joint_el.lie", "spong.toml", std::f64::consts::FRAC_PI_4, &["fl"]);
}

#[test]
fn dc_motor_with_a_cubic_spring() {
    tracks("dc_motor_cubic_spring.lie", "dc_motor_cubic_spring.toml", std::f64::consts::FRAC_PI_2, &["fl", "sm"]);
}

#[test]
fn dc_motor_with_a_flexible_shaft() {
    tracks("dc_motor_flexible_shaft.lie", "dc_motor_flexible_shaft.toml", std::f64::consts::PI, &["fl"]);
}

#[test]
fn magnetic_levitation() {
    tracks("maglev.lie", "maglev.toml", 0.003, &["fl", "sm"]);
}

#[test]
fn the_seed_paper_arm_from_its_lagrangian() {
    tracks("flexible_joint_el.lie", "flexible_joint_el.toml", std::f64::consts::FRAC_PI_2, &["fl"]);
}

#[test]
fn the_three_link_arm_with_elastic_joints() {
    tracks("three_link_flexible_arm.lie", "three_link.toml", 0.5, &["fl", "ifl", "sta"]);
}
