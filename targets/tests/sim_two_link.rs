//! `liectl sim` on a MIMO model: Spong's two-link arm with flexible joints
//! (`examples/two_link_flexible_arm.lie`) tracks both link angles along
//! `examples/scenarios/two_link.toml` with each of its controllers, u = A(x)^-1 (v - b(x)),
//! interpreted; and so does the same arm derived from its Lagrangian
//! (`examples/two_link_flexible_arm_el.lie`).

mod sim_common;

use sim_common::*;
use std::process::Command;

#[test]
fn every_two_link_controller_tracks_both_outputs() {
    tracks_both_outputs("two_link_flexible_arm.lie");
}

#[test]
fn the_two_link_arm_from_its_lagrangian_tracks_as_well() {
    tracks_both_outputs("two_link_flexible_arm_el.lie");
}

fn tracks_both_outputs(file: &str) {
    let model = example(file);
    let scenario = example("scenarios/two_link.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_liectl"))
        .args(["sim", model.to_str().unwrap(), "--controller", "all", "--scenario", scenario.to_str().unwrap()])
        .arg("--json")
        .output()
        .expect("liectl runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let controllers = json["controllers"].as_array().expect("controllers");
    let names: Vec<&str> = controllers.iter().map(|c| c["controller"].as_str().unwrap()).collect();
    assert_eq!(names, ["fl", "ifl", "sta"]);
    for c in controllers {
        let name = c["controller"].as_str().unwrap();
        assert!(c["diverged_at"].is_null(), "{name}");
        assert_eq!(c["status"].as_array().unwrap().len(), 0, "{name}: {:?}", c["status"]);
        // The law is exact in continuous time; what is left is the 1 ms zero-order hold,
        // an error proportional to the sample time: measured 3.1 mrad (fl), 1.5 (ifl) and
        // 7.0 (sta, whose twisting terms switch at the sample rate) at 1 ms, five times less
        // at 0.2 ms. The bound is 10 mrad (0.6 degrees) on moves of 0.3 to 0.7 rad.
        let outputs = c["outputs"].as_array().unwrap();
        assert_eq!(outputs.len(), 2);
        for o in outputs {
            let e = o["max_abs_error"].as_f64().unwrap();
            assert!(e < 0.01 && e > 0.0, "{name} {}: max |e| {e}", o["name"]);
        }
        // Both inputs work (the first holds the arm up against gravity, about 8 N m) and
        // stay inside their ±10 N m without saturating.
        for u in c["inputs"].as_array().unwrap() {
            let peak = u["peak"].as_f64().unwrap();
            assert!(peak > 0.5 && peak < 10.0, "{name} {}: peak {peak}", u["name"]);
            assert_eq!(u["saturated_samples"], 0, "{name}");
        }
    }
}
