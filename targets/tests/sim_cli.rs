//! `liectl sim` end to end: the CSV, the JSON, the table, the plots and the exit codes.

mod sim_common;

use liectl_targets::sim::report::csv_path;
use sim_common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn liectl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_liectl")).args(args).output().expect("liectl runs")
}

/// A fresh folder for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("liectl-sim-cli-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `liectl sim` on the paper's model and scenario with the open-loop controller, plus `extra`.
fn paper_zero(extra: &[&str]) -> Output {
    let model = example("flexible_joint.lie");
    let scenario = example("scenarios/paper.toml");
    let mut args = vec!["sim", path(&model), "--controller", "zero", "--scenario", path(&scenario)];
    args.extend_from_slice(extra);
    liectl(&args)
}

#[test]
fn csv_has_the_documented_header_and_one_row_per_sample() {
    let dir = scratch("csv");
    let csv = dir.join("paper.csv");
    let out = paper_zero(&["--csv", path(&csv)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).expect("the CSV is written under the name given");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,y_ref,y,V,theta1,omega1,theta2,omega2"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect()).collect();
    assert_eq!(rows.len(), 18_001);
    assert!(rows.iter().all(|r| r.len() == 8));
    for (k, r) in rows.iter().enumerate().step_by(997) {
        assert_eq!(r[0], k as f64 * 1e-3, "t is k * sample_time");
    }
    assert_eq!(rows[0], [0.0; 8]);
    // y* at mid-move is pi/4; the open-loop arm stays down; y = theta1 + theta2.
    assert!((rows[2300][1] - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    assert_eq!(rows[6000][1], std::f64::consts::FRAC_PI_2);
    for r in &rows {
        assert_eq!(r[3], 0.0);
        assert!((r[2] - (r[4] + r[6])).abs() < 1e-15);
    }
    assert_eq!(rows[18_000][0], 18.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn json_has_the_documented_shape() {
    let out = paper_zero(&["--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(v["model"], "flexible_joint");
    assert_eq!(v["plant"], "flexible_joint");
    assert_eq!(v["duration"], 18.0);
    assert_eq!(v["sample_time"], 0.001);
    assert_eq!(v["samples"], 18_001);
    let c = &v["controllers"][0];
    assert_eq!(v["controllers"].as_array().unwrap().len(), 1);
    assert_eq!(c["controller"], "zero");
    // y = 0 against the paper's y*: (pi/2)^2 (7.4 + 1.2 * 38251/92378) rad^2 s.
    let exact = std::f64::consts::FRAC_PI_2.powi(2) * (7.4 + 1.2 * 38251.0 / 92378.0);
    assert!((c["isi"].as_f64().unwrap() - exact).abs() < 1e-5, "{c}");
    assert!((c["max_abs_error"].as_f64().unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    assert_eq!(c["peak_input"], 0.0);
    assert_eq!(c["status"], serde_json::json!([]));
    assert!(c["diverged_at"].is_null());
    assert_eq!(c["outputs"][0]["name"], "y");
    assert_eq!(c["outputs"][0]["isi"], c["isi"]);
    assert_eq!(c["inputs"][0]["name"], "V");
    assert_eq!(c["inputs"][0]["saturated_samples"], 0);
}

#[test]
fn the_table_has_a_row_per_controller() {
    let out = paper_zero(&[]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(lines[0].starts_with("controller") && lines[0].contains("ISI") && lines[0].contains("peak |u|"));
    let cells: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(cells, ["zero", "19.4848", "1.5708", "0.0000", "OK"]);
}

#[test]
fn plots_are_written_as_svg_and_png() {
    let dir = scratch("plot");
    let svg = dir.join("paper.svg");
    let png = dir.join("paper.png");
    for p in [&svg, &png] {
        let out = paper_zero(&["--plot", path(p)]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    for label in ["y* (reference)", "tracking error y - y*", "control input V", "ISI(t)", "\nzero\n", "t [s]"] {
        assert!(text.contains(label), "`{label}` in the SVG");
    }
    // Thinned: 18 001 samples become at most 3001 points per series.
    assert!(text.len() < 2_000_000, "{} bytes", text.len());
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, at bytes 16..24: four panels of 330 px.
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((width, height), (1400, 4 * 330 + 60));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn several_controllers_get_one_csv_each() {
    assert_eq!(csv_path(Path::new("out/paper.csv"), "fl", true), Path::new("out/paper.fl.csv"));
    assert_eq!(csv_path(Path::new("out/paper.csv"), "fl", false), Path::new("out/paper.csv"));
    assert_eq!(csv_path(Path::new("paper"), "ism", true), Path::new("paper.ism"));
}

#[test]
fn exit_codes() {
    let dir = scratch("exit");
    let model = example("flexible_joint.lie");
    let paper = example("scenarios/paper.toml");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "duration = 1.0\nsample_time = 0.001\n[initial]\ntheta9 = 1\n[reference.y]\n").unwrap();

    // An invalid scenario: 1, with the error at the key.
    let out = liectl(&["sim", path(&model), "--controller", "zero", "--scenario", path(&bad)]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("`initial.theta9` is not a state of `flexible_joint`"), "{stderr}");
    assert!(stderr.contains("bad.toml:4:1"), "{stderr}");
    assert!(out.stdout.is_empty());

    // An invalid model: 1.
    let broken = dir.join("broken.lie");
    std::fs::write(&broken, "model broken\nstate x\ninput u\nder(x) = u + q\noutput y = x\n").unwrap();
    let out = liectl(&["sim", path(&broken), "--controller", "zero", "--scenario", path(&paper)]);
    assert_eq!(out.status.code(), Some(1));

    // Bad command lines: 2.
    let out = liectl(&["sim", path(&model), "--controller", "nope", "--scenario", path(&paper)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`nope` is not a controller of `flexible_joint`"));
    let out = liectl(&["sim", path(&model), "--controller", "zero", "--scenario", path(&paper), "--plot", "x.pdf"]);
    assert_eq!(out.status.code(), Some(2));
    // A plot that cannot be written: the path and the reason, in one sentence.
    let nowhere = dir.join("no/such/folder/p.png");
    let out =
        liectl(&["sim", path(&model), "--controller", "zero", "--scenario", path(&paper), "--plot", path(&nowhere)]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error: cannot write the plot `") && stderr.contains("No such file or directory"),
        "{stderr}"
    );
    assert!(!stderr.contains("Os {"), "{stderr}");
    let out = liectl(&["sim", path(&model), "--controller", "zero", "--scenario", path(&dir.join("none.toml"))]);
    assert_eq!(out.status.code(), Some(2));
    let out = liectl(&["sim", path(&model), "--scenario", path(&paper)]);
    assert_eq!(out.status.code(), Some(2), "--controller is required");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_state_that_leaves_its_declared_range_trips_the_loop() {
    let dir = scratch("range");
    let model = dir.join("range.lie");
    std::fs::write(
        &model,
        "model range\nstate x in [-1, 1], v\ninput u in [-10, 10]\nder(x) = v\nder(v) = u\noutput y = x\ncontroller fl : fl { poly = (s + 5)^2 }\n",
    )
    .unwrap();
    let scenario = dir.join("range.toml");
    std::fs::write(
        &scenario,
        "duration = 3.0\nsample_time = 0.001\n[reference.y]\nstart = 0.0\nmoves = [ { at = 0.5, duration = 1.0, to = 2.0 } ]\n",
    )
    .unwrap();
    let out = liectl(&["sim", path(&model), "--controller", "fl", "--scenario", path(&scenario)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("OUT_OF_RANGE (x = 1.0003 left [-1, 1] at t = 1.008 s)"), "{table}");
    assert!(table.contains("(tripped at t = 1.008 s: `x` left its declared range [-1, 1];"), "{table}");
    let csv = dir.join("range.csv");
    let out = liectl(&["sim", path(&model), "--controller", "fl", "--scenario", path(&scenario), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let exit = &v["controllers"][0]["out_of_range"];
    assert_eq!(exit["state"], "x");
    assert_eq!(exit["time"], 1.008);
    assert_eq!(exit["range"], serde_json::json!([-1.0, 1.0]));
    let trip = &v["controllers"][0]["fault"];
    assert_eq!(trip["time"], 1.008);
    assert_eq!(trip["status"], serde_json::json!(["OUT_OF_RANGE"]));
    // From the tripping sample on, the loop applies the safe output, as the rig's does.
    let out = liectl(&["sim", path(&model), "--controller", "fl", "--scenario", path(&scenario), "--csv", path(&csv)]);
    assert!(out.status.success());
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let u = |row: &Vec<f64>| row[3];
    let (before, after): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r[0] < 1.008 - 1e-9);
    assert!(before.iter().any(|r| u(r) != 0.0) && after.iter().all(|r| u(r) == 0.0));
    assert_eq!(after.len(), 3001 - 1008);
    // Within its range, a run has none.
    let out = liectl(&[
        "sim",
        path(&example("flexible_joint.lie")),
        "--controller",
        "fl",
        "--scenario",
        path(&example("scenarios/paper.toml")),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["controllers"][0]["out_of_range"].is_null());
    assert!(v["controllers"][0]["fault"].is_null());
    std::fs::remove_dir_all(&dir).ok();
}

/// A feedback-linearizing block whose poles are too fast for the scenario's sample time
/// gets a warning at the block (the paper's blocks at 1 ms get none).
#[test]
fn poles_too_fast_for_the_sample_time_are_warned_about() {
    let dir = scratch("fast-poles");
    let model = dir.join("fast.lie");
    std::fs::write(
        &model,
        "model fast\nstate x, v\ninput u in [-100, 100]\nder(x) = v\nder(v) = u\noutput y = x\ncontroller fl : fl { poly = (s + 400)^2 }\n",
    )
    .unwrap();
    let scenario = dir.join("fast.toml");
    std::fs::write(
        &scenario,
        "duration = 1.0\nsample_time = 0.001\n[reference.y]\nmoves = [{ at = 0.1, duration = 0.5, to = 1.0 }]\n",
    )
    .unwrap();
    let out = liectl(&["sim", path(&model), "--controller", "fl", "--scenario", path(&scenario)]);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("warning: the poles of `fl` reach 400 rad/s, too fast for the 0.001 s sample time"),
        "{stderr}"
    );
    assert!(stderr.contains("fast.lie:7:1"), "{stderr}");
    let out = paper_zero(&[]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("too fast"));
    let model = example("flexible_joint.lie");
    let paper = example("scenarios/paper.toml");
    let out = liectl(&["sim", path(&model), "--controller", "all", "--scenario", path(&paper)]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("too fast"), "{}", String::from_utf8_lossy(&out.stderr));
}
