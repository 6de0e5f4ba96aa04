//! `liectl emit --target cortex-m4f`, end to end through the real toolchain: the paper's
//! firmware crates are emitted, built for `thumbv7em-none-eabihf` and run on QEMU's
//! `mps2-an386`, where the plant is integrated on the emulated Cortex-M4F. Their reports
//! must equal those of the same crates built for this computer (the desktop twin) exactly,
//! and their ISI must agree with the desktop simulator's run of the same scenario with the
//! same generated controller in `f32`: to 1% with ideal sensing, inside the simulator's
//! own spread through the encoders. The runtime's f32 math is checked on the M4F too, and
//! the STM32F4 board must build.
//!
//! Nothing here is skipped: a missing `qemu-system-arm` or Rust target fails the test
//! (`scripts/test.sh` installs both). The crates share one target dir, so the runtime and
//! the dependencies are built once.

use liectl_dsl::source::SourceFile;
use liectl_runtime::Controller;
use liectl_runtime::Status;
use liectl_targets::sim::{SimController, Simulation};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

liectl_runtime::model!("../examples/flexible_joint.lie");

/// The inputs and checks of the math-check firmware, evaluated here on the desktop too.
#[path = "math-check/src/check.rs"]
mod math_check;

const TARGET: &str = "thumbv7em-none-eabihf";

/// Firmware builds take cargo's lock on the shared target dir anyway; running them one at
/// a time keeps the output readable.
static BUILDS: Mutex<()> = Mutex::new(());

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn work_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("firmware-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Fails loudly if the toolchain the firmware needs is missing.
fn require_toolchain() {
    let qemu = Command::new("qemu-system-arm").arg("--version").output();
    assert!(
        qemu.as_ref().is_ok_and(|o| o.status.success()),
        "qemu-system-arm is missing ({qemu:?}): `apt-get install -y qemu-system-arm` (scripts/test.sh installs it)"
    );
    let installed = Command::new("rustup").args(["target", "list", "--installed"]).output();
    let has_target = installed.as_ref().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).lines().any(|l| l == TARGET));
    assert!(has_target, "the Rust target {TARGET} is missing: `rustup target add {TARGET}` (scripts/test.sh adds it)");
}

/// `liectl emit examples/flexible_joint.lie --target cortex-m4f --controller NAME` into a
/// fresh folder.
fn emit(controller: &str, scenario: &Path) -> PathBuf {
    emit_model("examples/flexible_joint.lie", controller, scenario)
}

/// `liectl emit MODEL --target cortex-m4f --controller NAME` (`model` relative to the
/// checkout) into a fresh folder.
fn emit_model(model: &str, controller: &str, scenario: &Path) -> PathBuf {
    let name = scenario.file_stem().unwrap().to_string_lossy();
    let stem = Path::new(model).file_stem().unwrap().to_string_lossy();
    let dir = work_dir().join(format!("{stem}-{controller}-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_liectl"))
        .current_dir(root())
        .args(["emit", model, "--target", "cortex-m4f", "--controller", controller])
        .arg("--scenario")
        .arg(scenario)
        .arg("-o")
        .arg(&dir)
        .output()
        .expect("run liectl");
    assert!(out.status.success(), "liectl emit failed: {}", String::from_utf8_lossy(&out.stderr));
    let cargo_toml = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
    // The runtime by a relative path, never an absolute one.
    let runtime_line = cargo_toml.lines().find(|l| l.starts_with("liectl-runtime")).unwrap();
    assert!(runtime_line.contains("path = \"../"), "{runtime_line}");
    for file in
        ["memory.x", "build.rs", ".cargo/config.toml", "src/main.rs", "src/board/qemu.rs", "src/board/stm32f4.rs"]
    {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    dir
}

fn cargo(dir: &Path, args: &[&str]) -> std::process::Output {
    let _guard = BUILDS.lock().unwrap_or_else(|e| e.into_inner());
    Command::new(env!("CARGO"))
        .current_dir(dir)
        .args(args)
        .env("CARGO_TARGET_DIR", work_dir().join("target"))
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo")
}

/// The release ELF of the paper model's firmware for `controller`, in the shared target dir.
fn firmware_elf(controller: &str) -> PathBuf {
    work_dir().join("target").join(TARGET).join(format!("release/flexible-joint-{controller}-firmware"))
}

/// The firmware's report: `key = value` lines.
#[derive(Debug)]
struct Report {
    text: String,
    exit_code: Option<i32>,
}

impl Report {
    fn get(&self, key: &str) -> &str {
        let prefix = format!("{key} = ");
        self.text.lines().find_map(|l| l.strip_prefix(&prefix)).unwrap_or_else(|| panic!("no `{key}` in {self:?}"))
    }

    fn number(&self, key: &str) -> f64 {
        self.get(key).parse().unwrap_or_else(|e| panic!("`{key}`: {e} in {self:?}"))
    }
}

/// Builds the crate and runs it on QEMU (`cargo run --release`, the crate's runner).
fn run_on_qemu(dir: &Path) -> Report {
    let out = cargo(dir, &["run", "--release", "-q"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("error["), "the firmware did not build:\n{stderr}");
    Report { text: String::from_utf8_lossy(&out.stdout).into_owned(), exit_code: out.status.code() }
}

/// The generated controller, in `f32`, as the desktop simulator runs a controller.
struct F32<C> {
    name: &'static str,
    law: C,
}

impl<C: Controller<f32, 4, 1, 5> + Send> SimController for F32<C> {
    fn name(&self) -> &str {
        self.name
    }

    fn reset(&mut self) {
        self.law.reset();
    }

    fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        let x: [f32; 4] = std::array::from_fn(|i| x[i] as f32);
        let r: [f32; 5] = std::array::from_fn(|i| reference[i] as f32);
        let v = self.law.step(&x, &r, dt as f32);
        u[0] = f64::from(v[0]);
        self.law.status()
    }
}

/// The paper scenario with the true state seen and no DAC: nothing quantizes.
fn paper_ideal_scenario() -> PathBuf {
    let text = std::fs::read_to_string(root().join("examples/scenarios/paper.toml")).unwrap();
    let (head, rest) = text.split_once("[sensing]").unwrap();
    let (_, actuator) = rest.split_once("# The motor voltage").unwrap();
    let ideal = format!("{head}# The motor voltage{}", actuator.replace("dac_bits = 14\n", ""));
    let path = work_dir().join("paper-ideal.toml");
    std::fs::create_dir_all(work_dir()).unwrap();
    std::fs::write(&path, ideal).unwrap();
    path
}

/// The desktop simulator's ISI on `scenario_path` with the generated controller in `f32`,
/// from the scenario's initial state with theta1 moved by each of `offsets` (rad), the
/// runs shared among the cores.
fn desktop(controller: &str, scenario_path: &Path, offsets: &[f64]) -> Vec<f64> {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()).min(offsets.len()).max(1);
    let chunk = offsets.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let runs: Vec<_> = offsets
            .chunks(chunk)
            .map(|part| scope.spawn(move || desktop_runs(controller, scenario_path, part)))
            .collect();
        runs.into_iter().flat_map(|run| run.join().unwrap()).collect()
    })
}

fn desktop_runs(controller: &str, scenario_path: &Path, offsets: &[f64]) -> Vec<f64> {
    let path = root().join("examples/flexible_joint.lie");
    let file = SourceFile::read(&path).unwrap();
    let compiled =
        liectl_dsl::compile(&file, &Default::default()).unwrap_or_else(|_| panic!("the paper model compiles"));
    let scenario = SourceFile::read(scenario_path).unwrap();
    let mut sim = Simulation::load(&compiled.analyzed, &scenario, scenario_path.parent().unwrap())
        .unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let params = flexible_joint::Params::<f32>::default();
    let mut law: Box<dyn SimController> = match controller {
        "fl" => Box::new(F32 { name: "fl", law: flexible_joint::Fl::new(params) }),
        "ism" => Box::new(F32 { name: "ism", law: flexible_joint::Ism::new(params) }),
        _ => unreachable!(),
    };
    let theta1 = sim.scenario.initial[0];
    offsets
        .iter()
        .map(|d| {
            sim.scenario.initial[0] = theta1 + d;
            sim.run(law.as_mut()).summary.isi
        })
        .collect()
}

/// The host's target triple (`rustc -vV`), for building the firmware crate's desktop twin.
fn host_triple() -> String {
    let out = Command::new("rustc").arg("-vV").output().expect("run rustc -vV");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines().find_map(|l| l.strip_prefix("host: ")).expect("rustc -vV names the host").to_string()
}

/// Runs the firmware on QEMU and its desktop twin (the same crate built for this computer,
/// `cargo run --release --target HOST`): the twin must report exactly what the emulated
/// M4F reports, figure for figure, since the runtime's `f32` arithmetic is the same bits
/// on both. The firmware's ISI.
fn firmware_isi(controller: &str, scenario: &Path) -> f64 {
    firmware_run(&emit(controller, scenario), 18_001)
}

/// [`firmware_isi`] for an emitted crate in `dir` whose scenario has `samples` samples.
fn firmware_run(dir: &Path, samples: usize) -> f64 {
    require_toolchain();
    let report = run_on_qemu(dir);
    eprintln!("{} on QEMU:\n{}", dir.display(), report.text);
    assert_eq!(report.get("tracked"), "true", "{report:?}");
    assert_eq!(report.exit_code, Some(0), "tracked, so QEMU exits with 0: {report:?}");
    assert_eq!(report.get("fault"), "none");
    assert_eq!(report.number("samples"), samples as f64);
    let twin = cargo(dir, &["run", "--release", "-q", "--target", &host_triple()]);
    let twin = Report { text: String::from_utf8_lossy(&twin.stdout).into_owned(), exit_code: twin.status.code() };
    for key in ["samples", "isi", "max_abs_error", "status", "fault", "tracked"] {
        assert_eq!(twin.get(key), report.get(key), "`{key}`: the desktop twin {twin:?}, QEMU {report:?}");
    }
    assert_eq!(twin.exit_code, report.exit_code);
    report.number("isi")
}

/// Through the encoders, the ISI of a run is a statistic of which count boundaries the arm
/// happens to cross: a perturbation of 1e-8 anywhere (a start angle moved by a
/// nanoradian, one DAC code rounded in `f32` instead of `f64`) changes it by percents
/// (measured over 60 start angles inside the first count: ism from 1.13e-4 to 1.50e-4,
/// the unperturbed run 1.33e-4, the firmware 1.24e-4; fl from 5.39e-5 to 5.52e-5). The desktop simulator senses in `f64`, the firmware
/// in `f32`, so their runs are two draws of that statistic, not the same computation (the
/// same computation is the desktop twin, equal to the last digit). So the firmware's ISI
/// must lie inside the desktop simulator's range over starting angles inside the first
/// count, with its `f32` controller; the difference to the unperturbed run is printed.
fn paper_through_the_encoders(controller: &str) {
    let scenario = root().join("examples/scenarios/paper.toml");
    let isi = firmware_isi(controller, &scenario);
    let count = 2.0 * std::f64::consts::PI / 4000.0;
    let offsets: Vec<f64> = (0..60).map(|i| count * f64::from(i) / 60.0).collect();
    let desktop = desktop(controller, &scenario, &offsets);
    let lo = desktop.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = desktop.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "{controller}, paper scenario: ISI firmware {isi:.5e}, desktop f32 {:.5e} ({:+.2}%), desktop over theta1(0) in the first count: {lo:.5e} ..= {hi:.5e}",
        desktop[0],
        100.0 * (isi - desktop[0]) / desktop[0]
    );
    assert!(isi >= lo && isi <= hi, "{controller}: firmware ISI {isi} outside the desktop's {desktop:?}");
}

/// With nothing quantized the runs are deterministic enough for a plain comparison with
/// the desktop simulator: 1%.
fn paper_with_ideal_sensing(controller: &str) {
    let scenario = paper_ideal_scenario();
    let isi = firmware_isi(controller, &scenario);
    let desktop = desktop(controller, &scenario, &[0.0])[0];
    let relative = (isi - desktop).abs() / desktop;
    eprintln!(
        "{controller}, paper scenario, ideal sensing: ISI firmware {isi:.5e}, desktop f32 {desktop:.5e} ({relative:.2e} apart)"
    );
    assert!(relative < 0.01, "{controller}: ISI {isi} on QEMU, {desktop} on the desktop");
}

/// The instructions per step, counted by the TCG plugin `insn_count` between the
/// firmware's marker functions over the whole paper run: (spans, min, mean, max).
fn instructions_per_step(controller: &str) -> (u64, u64, f64, u64) {
    let plugin_dir = work_dir().join("plugin");
    std::fs::create_dir_all(&plugin_dir).unwrap();
    let plugin = plugin_dir.join("insn_count.so");
    let source = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src/firmware/qemu-plugin/insn_count.c");
    let cc = Command::new("cc").args(["-shared", "-fPIC", "-O2", "-o"]).arg(&plugin).arg(&source).output();
    assert!(cc.as_ref().is_ok_and(|o| o.status.success()), "cannot build the QEMU plugin with cc: {cc:?}");
    let elf = firmware_elf(controller);
    let symbols =
        Command::new("arm-none-eabi-nm").arg(&elf).output().expect("arm-none-eabi-nm (binutils-arm-none-eabi)");
    let symbols = String::from_utf8_lossy(&symbols.stdout).into_owned();
    let address = |name: &str| {
        let line = symbols.lines().find(|l| l.ends_with(&format!(" {name}"))).unwrap_or_else(|| panic!("no {name}"));
        format!("0x{}", line.split_whitespace().next().unwrap())
    };
    let plugin_arg =
        format!("{},begin={},end={}", plugin.display(), address("liectl_step_begin"), address("liectl_step_end"));
    let _guard = BUILDS.lock().unwrap_or_else(|e| e.into_inner());
    let out = Command::new("qemu-system-arm")
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic"])
        .args(["-semihosting-config", "enable=on,target=native", "-d", "plugin", "-plugin", &plugin_arg, "-kernel"])
        .arg(&elf)
        .output()
        .expect("run qemu-system-arm");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let line =
        text.lines().find_map(|l| l.strip_prefix("insn_count: ")).unwrap_or_else(|| panic!("no count in {text}"));
    let field = |key: &str| -> f64 {
        let part = line.split(", ").find_map(|p| p.strip_prefix(&format!("{key} = "))).unwrap();
        part.parse().unwrap()
    };
    (field("spans") as u64, field("min") as u64, field("mean"), field("max") as u64)
}

/// The size in bytes of the firmware's out-of-line step, `measure::liectl_controller_step`.
fn step_code_bytes(controller: &str) -> u64 {
    let elf = firmware_elf(controller);
    let out = Command::new("arm-none-eabi-nm").args(["-S", "-C"]).arg(&elf).output().expect("arm-none-eabi-nm");
    let symbols = String::from_utf8_lossy(&out.stdout).into_owned();
    let line = symbols.lines().find(|l| l.ends_with("::liectl_controller_step")).expect("the step symbol");
    u64::from_str_radix(line.split_whitespace().nth(1).unwrap(), 16).unwrap()
}

#[test]
fn paper_fl_on_qemu_matches_the_desktop_simulator() {
    paper_with_ideal_sensing("fl");
    paper_through_the_encoders("fl");
    // The paper run's 18,001 steps, each counted (deterministic: an instruction count, not
    // a time). Measured with the runtime's f32 sin/cos: min 193, mean 200, max 203, and
    // 1132 B of code; with libm's sinf/cosf it was 1982 on average and 4.6 KB. The issue's
    // budget is 300 instructions and 2 KiB.
    let (spans, min, mean, max) = instructions_per_step("fl");
    eprintln!("fl: instructions per step on the M4F: min {min}, mean {mean:.1}, max {max} ({spans} steps)");
    assert_eq!(spans, 18_001);
    assert!(min > 50 && mean > min as f64, "{min} {mean} {max}");
    assert!(max < 300, "the FL step's budget is 300 instructions: {max}");
    let code = step_code_bytes("fl");
    assert!(code < 2048, "the FL step's budget is 2 KiB of code: {code} B");
}

/// A MIMO law on the emulated M4F: Spong's two-link arm with flexible joints (8 states, 2
/// inputs, relative degree (4, 4)) under its `fl` controller, u = A(x)^-1 (v - b(x)) with
/// the 2x2 solve of `liectl_runtime::control` in `f32`, the 8-state plant integrated on
/// the MCU. Its ISI must agree with the desktop simulator's `f64` run of the same scenario
/// (the controller interpreted) to 1% (measured: 5.5574e-6 on QEMU, 5.5575e-6 on the
/// desktop).
#[test]
fn two_link_mimo_fl_on_qemu_matches_the_desktop_simulator() {
    let model = "examples/two_link_flexible_arm.lie";
    let scenario_path = root().join("examples/scenarios/two_link.toml");
    let dir = emit_model(model, "fl", &scenario_path);
    let compiled = liectl_dsl::compile(&SourceFile::read(&root().join(model)).unwrap(), &Default::default())
        .unwrap_or_else(|_| panic!("the two-link model compiles"));
    let scenario = SourceFile::read(&scenario_path).unwrap();
    let sim = Simulation::load(&compiled.analyzed, &scenario, scenario_path.parent().unwrap())
        .unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let isi = firmware_run(&dir, sim.scenario.samples + 1);
    let mut law = liectl_targets::interpret::Interpreted::new(&compiled, "fl").expect("the two-link fl block");
    let desktop = sim.run(&mut law).summary.isi;
    let relative = (isi - desktop).abs() / desktop;
    eprintln!("two-link fl: ISI firmware {isi:.5e}, desktop f64 {desktop:.5e} ({relative:.2e} apart)");
    assert!(relative < 0.01, "two-link fl: ISI {isi} on QEMU, {desktop} on the desktop");
}

/// `targets/tests/math-check`: the runtime's f32 `sin`, `cos` and `sqrt` over 100,000
/// inputs on the emulated Cortex-M4F (FPU and `VSQRT.F32`), which checks their errors
/// against software `f64` there and hashes every result; the desktop evaluates the same
/// inputs and must get the same hash: the firmware and the desktop compute the same bits.
#[test]
fn the_runtime_f32_math_is_accurate_on_the_m4f_and_identical_to_the_desktop() {
    require_toolchain();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/math-check");
    let report = run_on_qemu(&dir);
    eprintln!("math check on QEMU:\n{}", report.text);
    assert_eq!(report.exit_code, Some(0), "{report:?}");
    assert_eq!(report.number("count"), f64::from(math_check::COUNT));
    assert!(report.number("worst_sin") < 2e-7 && report.number("worst_cos") < 2e-7, "{report:?}");
    assert_eq!(report.number("sqrt_misrounded"), 0.0);
    let desktop = math_check::run();
    assert_eq!(report.get("hash"), format!("{:08x}", desktop.hash), "the M4F and the desktop differ: {desktop:?}");
    assert_eq!(report.number("worst_sin"), desktop.worst_sin);
    assert_eq!(report.number("worst_cos"), desktop.worst_cos);
}

#[test]
fn paper_ism_on_qemu_matches_the_desktop_simulator() {
    paper_with_ideal_sensing("ism");
    paper_through_the_encoders("ism");
}

/// The fault scenario `sim`, `run` and the firmware share (`rig.rs` has the rig's half):
/// the paper's arm with its base declared within 1 rad, its tip moved to pi/2. The
/// firmware's loop trips on the measured angle's exit within a few samples of the
/// simulator's (`f32` against `f64`), and the run exits with 1.
#[test]
fn a_state_leaving_its_range_trips_the_firmware_as_it_trips_the_simulator() {
    require_toolchain();
    let text = std::fs::read_to_string(root().join("examples/flexible_joint.lie")).unwrap();
    let declaration = "state theta1, omega1, theta2, omega2";
    assert!(text.contains(declaration));
    let model = work_dir().join("narrow.lie");
    // Its own name, so that its firmware does not share the paper model's binary.
    let text = text.replace(declaration, "state theta1 in [-1, 1], omega1, theta2, omega2");
    std::fs::write(&model, text.replace("model flexible_joint ", "model narrow_joint ")).unwrap();
    let scenario = root().join("examples/scenarios/rig-move.toml");
    let sim = Command::new(env!("CARGO_BIN_EXE_liectl"))
        .arg("sim")
        .arg(&model)
        .args(["--controller", "fl", "--json", "--scenario"])
        .arg(&scenario)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    let sim_time = v["controllers"][0]["fault"]["time"].as_f64().unwrap_or_else(|| panic!("no trip in {v}"));

    let report = run_on_qemu(&emit_model(model.to_str().unwrap(), "fl", &scenario));
    let fault = report.get("fault");
    let rest = fault.strip_prefix("OutOfRange { state: 0 } at sample ").unwrap_or_else(|| panic!("{report:?}"));
    let time: f64 = rest.split_once("(t = ").unwrap().1.split_once(" s)").unwrap().0.parse().unwrap();
    assert!(rest.contains("OUT_OF_RANGE"), "{report:?}");
    assert!((time - sim_time).abs() < 0.02, "firmware {time} s, sim {sim_time} s");
    assert_eq!((report.get("tracked"), report.exit_code), ("false", Some(1)), "{report:?}");
}

#[test]
fn a_controller_that_does_not_track_exits_with_1() {
    // The PID rings on the paper's moves (its largest error is 0.38 rad, over the bound
    // of a tenth of pi/2): the firmware says so with its exit status.
    require_toolchain();
    let dir = emit("pid", &root().join("examples/scenarios/paper.toml"));
    let report = run_on_qemu(&dir);
    assert_eq!(report.get("tracked"), "false", "{report:?}");
    assert_eq!(report.exit_code, Some(1), "{report:?}");
}

#[test]
fn the_stm32f4_board_builds() {
    require_toolchain();
    let dir = emit("sm", &root().join("examples/scenarios/paper.toml"));
    let out = cargo(&dir, &["build", "--release", "-q", "--no-default-features", "--features", "stm32f4"]);
    assert!(out.status.success(), "the STM32F4 firmware did not build:\n{}", String::from_utf8_lossy(&out.stderr));
    let elf = firmware_elf("sm");
    assert!(elf.is_file(), "{} missing", elf.display());
}

#[test]
fn emit_refuses_what_the_firmware_cannot_do() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_liectl")).current_dir(root()).args(args).output().expect("run liectl")
    };
    let dir = work_dir().join("refused");
    let dir = dir.to_str().unwrap();
    let out = run(&["emit", "examples/flexible_joint.lie", "--target", "cortex-m4f", "-o", dir]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--controller"));
    let out = run(&["emit", "examples/flexible_joint.lie", "--target", "avr", "--controller", "fl", "-o", dir]);
    assert_eq!(out.status.code(), Some(2));
    let out =
        run(&["emit", "examples/flexible_joint.lie", "--target", "cortex-m4f", "--controller", "nope", "-o", dir]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("its controllers: fl"));
    let out = run(&[
        "emit",
        "examples/flexible_joint.lie",
        "--target",
        "cortex-m4f",
        "--controller",
        "fl",
        "--scenario",
        "examples/scenarios/paper-perturbed.toml",
        "-o",
        dir,
    ]);
    assert_ne!(out.status.code(), Some(0), "another plant model is refused");
    let out = run(&[
        "emit",
        "examples/flexible_joint.lie",
        "--float",
        "f64",
        "--target",
        "cortex-m4f",
        "--controller",
        "fl",
        "-o",
        dir,
    ]);
    assert_eq!(out.status.code(), Some(2));
}
