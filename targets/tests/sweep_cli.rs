//! `liectl sweep` end to end: reproducible whatever the threads, shards that merge into
//! the whole, a worst run its printed command reproduces, failures counted, errors at the
//! sweep file's line and column, and the plot.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn liectl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_liectl")).current_dir(root()).args(args).output().expect("liectl runs")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh folder for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("liectl-sweep-cli-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).expect("UTF-8")
}

/// A double integrator through a gain the plant gets wrong, `x` read by a coarse encoder,
/// with two controllers: fast runs, and a sweep with something to say.
const MODEL: &str = "model cart
param k = 1
state x in [-1, 1], v
input u in [-20, 20]
der(x) = v
der(v) = k*u
output y = x
controller fl : fl { poly = (s + 8)^2 }
controller sm : sta { surface = s + 10; delta = 50 }
";

const SCENARIO: &str = "duration = 2.0
sample_time = 0.001
substeps = 2
[reference.y]
start = 0.0
moves = [ { at = 0.2, duration = 0.5, to = 0.5 } ]
[sensing]
kind = \"encoders\"
[[sensing.encoders]]
state = \"x\"
counts_per_rev = 4000
velocity = \"v\"
";

const SWEEP: &str = "runs = 10
seed = 7
[params]
k = { kind = \"uniform\", spread = 0.5 }
[initial]
v = { kind = \"normal\", sigma = 0.05, truncate = 2 }
[sensing]
counts_per_rev = { kind = \"values\", values = [4000, 500] }
noise = { kind = \"log_uniform\", range = [1e-5, 1e-3] }
[pass]
max_abs_error = 0.02
settling_time = 0.4
settling_band = 0.005
";

/// The model, scenario and sweep files in a fresh folder.
fn files(test: &str, sweep: &str) -> (PathBuf, [String; 3]) {
    let dir = scratch(test);
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        path(&p).to_string()
    };
    let names = [write("cart.lie", MODEL), write("cart.toml", SCENARIO), write("sweep.toml", sweep)];
    (dir, names)
}

fn sweep(files: &[String; 3], extra: &[&str]) -> Output {
    let [model, scenario, sweep] = files;
    let mut args = vec!["sweep", model, "--controller", "all", "--scenario", scenario, "--sweep", sweep];
    args.extend_from_slice(extra);
    liectl(&args)
}

#[test]
fn results_depend_on_the_seed_alone_and_shards_merge_into_the_whole() {
    let (dir, f) = files("shards", SWEEP);
    let csv = |name: &str| path(&dir.join(name)).to_string();
    let whole = ok(&sweep(&f, &["--json", "--jobs", "1", "--csv", &csv("one.csv")]));
    assert_eq!(ok(&sweep(&f, &["--json", "--jobs", "2", "--csv", &csv("two.csv")])), whole);
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).expect("CSV");
    assert_eq!(read("one.csv"), read("two.csv"));
    assert_eq!(read("one.csv").lines().count(), 11, "a header and one row per run");
    // Three uneven shards (3, 3 and 4 runs), merged in another order.
    let mut parts = Vec::new();
    for k in [3, 1, 2] {
        let part = ok(&sweep(&f, &["--shard", &format!("{k}/3"), "--jobs", "1"]));
        let p = dir.join(format!("part{k}.json"));
        std::fs::write(&p, part).expect("write part");
        parts.push(path(&p).to_string());
    }
    let merged = csv("merged.csv");
    let mut args = vec!["sweep", "merge"];
    args.extend(parts.iter().map(String::as_str));
    args.extend(["--json", "--csv", &merged]);
    assert_eq!(ok(&liectl(&args)), whole);
    assert_eq!(read("merged.csv"), read("one.csv"));
    // Another seed, other runs.
    assert_ne!(ok(&sweep(&f, &["--json", "--seed", "8"])), whole);
    // A missing part is refused, naming the runs it held.
    let out = liectl(&["sweep", "merge", &parts[0], &parts[1]]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("runs 3 to 5 are in no part"), "{out:?}");
}

#[test]
fn the_report_gives_rates_quantiles_failures_the_worst_run_and_a_ranking() {
    let (_dir, f) = files("report", SWEEP);
    let json: serde_json::Value = serde_json::from_str(&ok(&sweep(&f, &["--json"]))).expect("JSON");
    let controllers = json["controllers"].as_array().expect("controllers");
    assert_eq!(controllers.len(), 2);
    for c in controllers {
        let (runs, passed) = (c["runs"].as_u64().unwrap(), c["passed"].as_u64().unwrap());
        assert_eq!(runs, 10);
        let [lo, hi] = [c["interval"][0].as_f64().unwrap(), c["interval"][1].as_f64().unwrap()];
        let rate = passed as f64 / runs as f64;
        assert!(lo <= rate && rate <= hi && lo >= 0.0 && hi <= 1.0, "{c}");
        for figure in c["figures"].as_array().unwrap() {
            let q = |k: &str| figure[k].as_f64().unwrap();
            assert!(q("p50") <= q("p95") && q("p95") <= q("p99") && q("p99") <= q("max"), "{figure}");
        }
        let factors: Vec<&str> =
            c["sensitivity"].as_array().unwrap().iter().map(|s| s["factor"].as_str().unwrap()).collect();
        let mut sorted = factors.clone();
        sorted.sort();
        assert_eq!(sorted, ["counts_per_rev", "k", "noise", "v(0)"]);
    }
    let table = ok(&sweep(&f, &[]));
    for line in
        ["10 runs of", "varied: k, v(0), counts_per_rev, noise", "95 % interval", "settling time (s)", "worst: run"]
    {
        assert!(table.contains(line), "`{line}` missing:\n{table}");
    }
}

/// The figures of the worst run, and of `liectl sim` on its printed command line, are the
/// same bits: each run of a sweep is the simulator's run of its parameters.
#[test]
fn the_worst_run_is_what_its_printed_sim_command_gives() {
    let (_dir, f) = files("worst", SWEEP);
    let json: serde_json::Value = serde_json::from_str(&ok(&sweep(&f, &["--json"]))).expect("JSON");
    for c in json["controllers"].as_array().unwrap() {
        let worst = &c["worst"];
        let command = worst["command"].as_str().unwrap();
        let words: Vec<&str> = command.split_whitespace().collect();
        assert_eq!(words[..2], ["liectl", "sim"]);
        assert!(command.contains("--param k=") && command.contains("--noise "), "{command}");
        let mut args = words[1..].to_vec();
        args.push("--json");
        let sim: serde_json::Value = serde_json::from_str(&ok(&liectl(&args))).expect("JSON");
        let run = &sim["controllers"][0];
        for figure in ["isi", "max_abs_error", "peak_input"] {
            assert_eq!(run[figure], worst["outcome"][figure], "{figure} of `{command}`");
        }
    }
}

#[test]
fn runs_that_fault_are_counted_and_the_sweep_goes_on() {
    // x(0) = 1.5 is outside x's declared range: the loop trips at once.
    let text = "runs = 12\n[initial]\nx = { kind = \"values\", values = [0.0, 1.5] }\n";
    let (_dir, f) = files("faults", text);
    let json: serde_json::Value = serde_json::from_str(&ok(&sweep(&f, &["--json"]))).expect("JSON");
    for c in json["controllers"].as_array().unwrap() {
        let failed = c["runs"].as_u64().unwrap() - c["passed"].as_u64().unwrap();
        assert!(failed > 0 && failed < 12, "{c}");
        let faults = c["failures"].as_array().unwrap().iter().find(|f| f[0] == "fault").expect("faults counted");
        assert_eq!(faults[1].as_u64(), Some(failed));
        let fault = c["worst"]["outcome"]["fault"].as_str().unwrap();
        assert!(fault.contains("left its declared range"), "{fault}");
        assert_eq!(c["sensitivity"][0]["failing"].as_f64(), Some(1.0), "x(0) explains every failure");
    }
}

#[test]
fn errors_in_the_sweep_file_point_at_their_key() {
    let cases = [
        (
            "[params]\nkk = { kind = \"uniform\", spread = 0.1 }\n",
            "sweep.toml:2:1",
            "`params.kk` is not a parameter of the plant `cart`",
        ),
        ("[params]\nk = { kind = \"gauss\", sigma = 1 }\n", "sweep.toml:2:14", "`params.k.kind` is `gauss`"),
        ("[params]\nk = { kind = \"uniform\" }\n", "sweep.toml:2:5", "needs exactly one of `spread`"),
        ("[params]\nk = { kind = \"uniform\", range = [2, 1] }\n", "sweep.toml:2:33", "runs from 2 down to 1"),
        (
            "[initial]\nx = { kind = \"uniform\", spread = 0.1 }\n",
            "sweep.toml:2:34",
            "relative to a nominal value of 0",
        ),
        (
            "[sensing]\ncounts_per_rev = { kind = \"uniform\", range = [100, 200] }\n",
            "sweep.toml:2:18",
            "whole numbers",
        ),
        ("[sensing]\nnoise = { kind = \"normal\", sigma = 0.1 }\n", "sweep.toml:2:9", "cannot be negative"),
        ("[pass]\nisi = -1\n", "sweep.toml:2:7", "`pass.isi` must be above 0"),
        ("[pass]\nisi_max = 1\n", "sweep.toml:2:1", "unknown field `isi_max`"),
    ];
    for (text, at, message) in cases {
        let (_dir, f) = files("errors", text);
        let out = sweep(&f, &[]);
        assert_eq!(out.status.code(), Some(1), "{text}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(at) && stderr.contains(message), "{text}: expected {at} and `{message}`:\n{stderr}");
    }
    let (_dir, f) = files("usage", SWEEP);
    for (args, message) in [
        (&["--shard", "4/3"][..], "--shard: expected K/N"),
        (&["--shard", "1/2", "--json"][..], "give --json, --csv and --plot to the merge"),
        (&["--plot", "out.pdf"][..], "must end in .svg or .png"),
    ] {
        let out = sweep(&f, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(message), "{args:?}: {out:?}");
    }
}

#[test]
fn the_plot_has_the_ecdfs_the_failure_map_and_the_envelopes() {
    let (dir, f) = files("plot", SWEEP);
    let svg = dir.join("sweep.svg");
    ok(&sweep(&f, &["--plot", path(&svg)]));
    let text = std::fs::read_to_string(&svg).expect("the plot is written");
    for title in [
        "share of runs with ISI at most x",
        "share of runs with max |y - y*| at most x",
        "fl: ",
        "runs pass",
        "sm: tracking error y - y*, median and 5-95 % of the runs",
    ] {
        assert!(text.contains(title), "`{title}` missing from the plot");
    }
}

/// `liectl sim`'s perturbation flags are checked: a name the plant does not have is a
/// usage error that lists the names it has.
#[test]
fn sim_refuses_perturbations_the_plant_does_not_have() {
    let (_dir, [model, scenario, _]) = files("sim-flags", SWEEP);
    for (flag, value, message) in [
        ("--param", "kk=1", "the plant `cart` has no parameter `kk` (its parameters: `k`)"),
        ("--initial", "z=1", "has no state `z`"),
        ("--disturbance", "d=2", "the scenario has no disturbance profile `d`"),
        ("--noise", "0.1", "expected STD:SEED"),
    ] {
        let out = liectl(&["sim", &model, "--controller", "fl", "--scenario", &scenario, flag, value]);
        assert_eq!(out.status.code(), Some(2), "{flag}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(message), "{flag}: {out:?}");
    }
}

/// Every example model with controllers sweeps on its shipped scenario (`examples/README.md`'s
/// pairs): two runs with a parameter of the plant 5 % off, every controller on each.
#[test]
fn every_example_with_controllers_sweeps() {
    let pairs = [
        ("flexible_joint", "paper", "Ja"),
        ("flexible_joint", "paper-perturbed", "mp"),
        ("flexible_joint_el", "flexible_joint_el", "Ja"),
        ("spong_flexible_joint", "spong", "I"),
        ("spong_flexible_joint_el", "spong", "I"),
        ("dc_motor_cubic_spring", "dc_motor_cubic_spring", "Jm"),
        ("dc_motor_flexible_shaft", "dc_motor_flexible_shaft", "La"),
        ("maglev", "maglev", "m"),
        ("two_link_flexible_arm", "two_link", "m1"),
        ("two_link_flexible_arm_el", "two_link", "m1"),
        ("three_link_flexible_arm", "three_link", "m1"),
    ];
    let dir = scratch("examples");
    for (model, scenario, param) in pairs {
        let sweep = dir.join(format!("{param}.toml"));
        std::fs::write(&sweep, format!("runs = 2\n[params]\n{param} = {{ kind = \"uniform\", spread = 0.05 }}\n"))
            .expect("write");
        let (model, scenario) = (format!("examples/{model}.lie"), format!("examples/scenarios/{scenario}.toml"));
        let args = ["sweep", &model, "--controller", "all", "--scenario", &scenario, "--sweep", path(&sweep), "--json"];
        let json: serde_json::Value = serde_json::from_str(&ok(&liectl(&args))).expect("JSON");
        for c in json["controllers"].as_array().expect("controllers") {
            assert_eq!(c["runs"], 2, "{model}: {c}");
            assert_eq!(c["failures"], serde_json::json!([]), "{model} on {scenario}: {c}");
        }
    }
}
