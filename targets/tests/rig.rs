//! `liectl run` end to end through the real, unchanged libcomedi: without a card (exit 1,
//! errno 2), and hardware in the loop with the `liectl-s626-fixture` preloaded, which
//! answers libcomedi's `open`/`ioctl`/`close` as the s626 driver does and integrates the
//! paper's arm in real time: tracking, and 0 V at the end, on Ctrl-C, on an injected
//! encoder jump and on a panic. Needs `libcomedi0` (scripts/test.sh installs it): a missing
//! library fails these tests, it does not skip them.
//!
//! Lateness on a shared virtual machine stalls for milliseconds now and then, so the rig
//! file the test writes lets a stall skip up to 1000 periods (the shipped one trips after
//! 5), and lateness is checked only loosely.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn work_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rig-tests").join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped rig file with the device and the stall bound replaced.
fn rig_file(dir: &Path, device: &str, max_missed_periods: u32) -> PathBuf {
    let shipped = std::fs::read_to_string(root().join("examples/rigs/s626-flexible-joint.toml")).unwrap();
    assert!(shipped.contains("device = \"/dev/comedi0\"") && shipped.contains("max_missed_periods = 5"));
    let text = shipped
        .replace("device = \"/dev/comedi0\"", &format!("device = \"{device}\""))
        .replace("max_missed_periods = 5", &format!("max_missed_periods = {max_missed_periods}"));
    let path = dir.join("rig.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run_command(rig: &Path, csv: &Path) -> Command {
    run_model_command(&root().join("examples/flexible_joint.lie"), rig, csv)
}

/// `liectl run MODEL --controller fl --scenario examples/scenarios/rig-move.toml`.
fn run_model_command(model: &Path, rig: &Path, csv: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_liectl"));
    command.current_dir(root()).arg("run").arg(model).args([
        "--controller",
        "fl",
        "--scenario",
        "examples/scenarios/rig-move.toml",
    ]);
    command.arg("--rig").arg(rig).arg("--csv").arg(csv);
    command
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Fails loudly if libcomedi is not installed: the tests run through it.
fn require_libcomedi(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("cannot load comedilib"),
        "libcomedi.so.0 is missing: `apt-get install -y libcomedi0` (scripts/test.sh installs it)\n{}",
        text(out)
    );
}

static BUILD: Mutex<()> = Mutex::new(());

/// Builds the fixture (in its own target folder: the outer `cargo test` holds the
/// workspace's) and returns the shared object.
fn fixture() -> PathBuf {
    let _guard = BUILD.lock().unwrap_or_else(|e| e.into_inner());
    let target = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("s626-fixture-target");
    let out = Command::new(env!("CARGO"))
        .current_dir(root())
        .args(["build", "-p", "liectl-s626-fixture"])
        .env("CARGO_TARGET_DIR", &target)
        .env_remove("RUSTFLAGS")
        .output()
        .expect("run cargo");
    assert!(out.status.success(), "the fixture does not build:\n{}", text(&out));
    target.join("debug/libliectl_s626_fixture.so")
}

/// `liectl run` on the fixture, in the folder `name`: the command, its CSV and the
/// fixture's log.
fn preloaded_run(name: &str) -> (Command, PathBuf, PathBuf) {
    preloaded_model_run(name, &root().join("examples/flexible_joint.lie"))
}

/// [`preloaded_run`] of another model of the paper's arm.
fn preloaded_model_run(name: &str, model: &Path) -> (Command, PathBuf, PathBuf) {
    let fixture = fixture();
    let dir = work_dir(name);
    let (csv, log) = (dir.join("run.csv"), dir.join("s626.log"));
    let _ = std::fs::remove_file(&log);
    let rig = rig_file(&dir, "/dev/comedi0", 1000);
    let mut command = run_model_command(model, &rig, &csv);
    command.env("LD_PRELOAD", fixture).env("LIECTL_S626_DEVICE", "/dev/comedi0").env("LIECTL_S626_LOG", &log);
    (command, csv, log)
}

/// `key = value` lines of the fixture's log.
fn log_value(log: &str, key: &str) -> String {
    log.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("no `{key}` in the fixture's log:\n{log}"))
        .to_string()
}

/// The CSV's columns by name, after its `#` lines.
fn csv_columns(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().expect("a header").split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (header, rows)
}

#[test]
fn without_a_card_it_exits_1_with_errno_2_and_says_what_to_check() {
    let dir = work_dir("no-card");
    let missing = dir.join("comedi-missing");
    let rig = rig_file(&dir, missing.to_str().unwrap(), 5);
    let out = run_command(&rig, &dir.join("run.csv")).output().unwrap();
    require_libcomedi(&out);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cannot open the comedi device"), "{stderr}");
    assert!(stderr.contains("No such file or directory (errno 2)"), "{stderr}");
    assert!(stderr.contains("modprobe s626") && stderr.contains("read and write it"), "{stderr}");
    assert!(stderr.contains(&format!("the `device` in `{}`", rig.display())), "{stderr}");
}

#[test]
fn without_comedilib_it_exits_1_and_says_what_to_install() {
    let dir = work_dir("no-library");
    let rig = rig_file(&dir, "/dev/comedi0", 5);
    let missing = dir.join("libcomedi-missing.so.0");
    let out = run_command(&rig, &dir.join("run.csv")).env("LIECTL_COMEDILIB", &missing).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cannot load comedilib"), "{stderr}");
    assert!(stderr.contains(&format!("`liectl run` needs {}", missing.display())), "{stderr}");
    assert!(stderr.contains("apt-get install libcomedi0") && stderr.contains("LIECTL_COMEDILIB"), "{stderr}");
}

/// A shared VM can stall the loop for milliseconds, which the run reports as missed
/// periods; an arm simulated in real time would drift meanwhile with the input held (once
/// 155 missed periods gave a 0.147 rad error). So the fixture pauses the arm for whatever
/// of a gap between two calls exceeds 2 ms (two periods): the test checks the loop and the
/// law through the unchanged libcomedi, with the stalls still measured and reported.
#[test]
fn the_paper_arm_tracks_through_libcomedi_and_ends_at_0_volts() {
    let (mut command, csv, log) = preloaded_run("hil");
    command.env("LIECTL_S626_MAX_GAP_MS", "2");
    let started = std::time::Instant::now();
    let out = command.output().unwrap();
    let elapsed = started.elapsed().as_secs_f64();
    require_libcomedi(&out);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("card: `s626` (driver `s626`)"), "{stderr}");
    assert!(stderr.contains("counters on subdevice 5 (24-bit), analog outputs on subdevice 1"), "{stderr}");
    assert!(stdout.contains("samples        3001 of 3001"), "{stdout}");
    assert!(stdout.contains("fault          none"), "{stdout}");
    // The run takes its 3 s of real time.
    assert!((3.0..20.0).contains(&elapsed), "{elapsed} s");

    // Lateness: printed, and in the CSV; checked loosely (a shared VM stalls).
    let lateness = stdout.lines().find(|l| l.starts_with("lateness")).expect("a lateness line");
    assert!(lateness.contains("median") && lateness.contains("p99.9") && lateness.contains("missed periods"));
    let first = std::fs::read_to_string(&csv).unwrap().lines().next().unwrap().to_string();
    let median: f64 = first.split(' ').find_map(|w| w.strip_prefix("lateness_median_s=")).unwrap().parse().unwrap();
    assert!(first.contains("lateness_p999_s=") && first.contains("missed_periods="), "{first}");
    assert!((0.0..1e-3).contains(&median), "median lateness {median} s");
    let missed: u64 = first.split(' ').find_map(|w| w.strip_prefix("missed_periods=")).unwrap().parse().unwrap();
    println!("{lateness}");

    // Tracking, from the measured angles in the CSV.
    let (header, rows) = csv_columns(&csv);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no `{name}` in {header:?}"));
    let (y, y_ref, code) = (col("y"), col("y_ref"), col("V_code"));
    assert_eq!(rows.len(), 3001);
    let max_error = rows
        .iter()
        .map(|r| (r[y].parse::<f64>().unwrap() - r[y_ref].parse::<f64>().unwrap()).abs())
        .fold(0.0, f64::max);
    let moved = rows.iter().map(|r| r[code].parse::<u32>().unwrap()).any(|c| c != 8191);
    assert!(moved, "the DAC was never driven");

    // The card: the last write 0 V (the s626 driver's code 8191), and the true arm at the
    // reference's end, pi/2.
    let log = std::fs::read_to_string(&log).expect("the fixture's log (written at close)");
    assert_eq!(log_value(&log, "dac_codes"), "8191 0 0 0", "{log}");
    assert_eq!(log_value(&log, "counter_configs"), "2", "{log}");
    let y_true: f64 = log_value(&log, "y").parse().unwrap();
    assert!(stdout.contains("final codes    8191 (zero 8191)"), "{stdout}");
    let paused: f64 = log_value(&log, "paused_ms").parse().unwrap();
    println!("{missed} missed periods; the fixture's arm paused {paused} ms");
    assert!(max_error < 0.05, "max |y - y*| = {max_error} ({missed} missed periods)");
    assert!((y_true - std::f64::consts::FRAC_PI_2).abs() < 0.02, "the arm ends at y = {y_true}");
}

#[test]
fn ctrl_c_stops_the_run_at_0_volts() {
    let (mut command, csv, log) = preloaded_run("sigint");
    let child = command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    // Into the move (it starts at 0.5 s), while the DAC is driven.
    std::thread::sleep(std::time::Duration::from_millis(900));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    require_libcomedi(&out);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("stopped        by signal 2"), "{stdout}");
    let log = std::fs::read_to_string(&log).expect("the fixture's log");
    assert_eq!(log_value(&log, "dac_codes"), "8191 0 0 0", "{log}");
    let (_, rows) = csv_columns(&csv);
    assert!((300..3001).contains(&rows.len()), "{} rows", rows.len());
}

/// The fixture's counter 1 (theta2, the loop's encoder 1) jumps by 400 counts 1 s after
/// the device opens, in the move (0.5 to 1.1 s), while the DAC is driven: more than the
/// rig's default `max_jump_counts` (a quarter of 1000). The loop must trip at the first
/// sample that reads it, name the fault with that sample and time, write 0 V, stop there
/// and exit 1; the CSV is still written and ends at that sample. The arm is paused over
/// long gaps, as in the tracking test, so that a host stall cannot make a jump of its own.
#[test]
fn an_encoder_jump_trips_the_run_to_0_volts_and_ends_it_there() {
    let (mut command, csv, log) = preloaded_run("jump");
    command
        .env("LIECTL_S626_MAX_GAP_MS", "2")
        .env("LIECTL_S626_JUMP_AT_MS", "1000")
        .env("LIECTL_S626_JUMP_CHANNEL", "1")
        .env("LIECTL_S626_JUMP_COUNTS", "400");
    let out = command.output().unwrap();
    require_libcomedi(&out);
    // `liectl run` exits 1 for a run that did not complete (docs/rig.md, `Report::completed`).
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);

    // The fault line: the reason, the sample k and t = k dt, the sample's flags.
    let fault = stdout.lines().find_map(|l| l.strip_prefix("fault          ")).expect("a fault line");
    let rest = fault
        .strip_prefix("encoder 1 (`theta2`) moved more than its `max_jump_counts` in one sample at sample ")
        .unwrap_or_else(|| panic!("{stdout}"));
    let (sample, rest) = rest.split_once(" (t = ").unwrap();
    let (time, flags) = rest.split_once(" s): ").unwrap();
    let (sample, time): (usize, f64) = (sample.parse().unwrap(), time.parse().unwrap());
    assert!(flags.split(" | ").any(|f| f == "ENCODER_JUMP"), "{fault}");
    assert_eq!(format!("{time:.3}"), format!("{:.3}", sample as f64 * 1e-3), "{fault}");
    // In the move; before 1 s, since the loop's time k dt starts after the device opened.
    assert!((0.5..1.0).contains(&time), "{fault}");
    assert!(stdout.contains(&format!("samples        {} of 3001", sample + 1)), "{stdout}");
    assert!(stdout.contains("final codes    8191 (zero 8191)"), "{stdout}");

    // The card's last code is the driver's 0 V.
    let log = std::fs::read_to_string(&log).expect("the fixture's log");
    assert_eq!(log_value(&log, "dac_codes"), "8191 0 0 0", "{log}");

    // The CSV: rows up to the fault sample and no further; the jump is in theta2 alone, as
    // the fixture injected it; the DAC was driven up to that sample and written 0 V at it.
    let (header, rows) = csv_columns(&csv);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no `{name}` in {header:?}"));
    let (t, v, code, status) = (col("t"), col("V"), col("V_code"), col("status"));
    assert_eq!(rows.len(), sample + 1);
    let (last, before) = (&rows[sample], &rows[sample - 1]);
    assert!((last[t].parse::<f64>().unwrap() - time).abs() < 1e-9, "{last:?}");
    assert!(last[status].split('|').any(|f| f == "ENCODER_JUMP"), "{last:?}");
    assert!(rows[..sample].iter().all(|r| !r[status].contains("ENCODER_JUMP")));
    let step = |name: &str| last[col(name)].parse::<f64>().unwrap() - before[col(name)].parse::<f64>().unwrap();
    let jump = 400.0 * std::f64::consts::TAU / 1000.0;
    assert!((step("theta2") - jump).abs() < 0.05 && step("theta1").abs() < 0.05, "{before:?}\n{last:?}");
    assert_ne!(before[code], "8191", "the DAC was not driven before the fault: {before:?}");
    assert_eq!((last[v].parse::<f64>().unwrap(), last[code].as_str()), (0.0, "8191"), "{last:?}");
}

/// The fault scenario `sim`, `run` and the firmware share (`firmware.rs` has the firmware's
/// half): the paper's arm with its base declared to stay within 1 rad
/// (`theta1 in [-1, 1]`), its tip moved to pi/2. The one loop trips on the measured angle's exit, at about the same time in the
/// simulator as on the fixture's arm, names the state and its range, and applies the safe
/// output from then on (0 V here).
#[test]
fn a_state_leaving_its_range_trips_the_rig_as_it_trips_the_simulator() {
    let model = narrowed_model(&work_dir("range"));
    let sim = Command::new(env!("CARGO_BIN_EXE_liectl"))
        .current_dir(root())
        .arg("sim")
        .arg(&model)
        .args(["--controller", "fl", "--scenario", "examples/scenarios/rig-move.toml", "--json"])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", text(&sim));
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    let trip = &v["controllers"][0]["fault"];
    assert_eq!(trip["reason"], "`theta1` left its declared range [-1, 1]", "{v}");
    let sim_time = trip["time"].as_f64().unwrap();
    assert!((0.6..1.1).contains(&sim_time), "{trip}");

    let (mut command, _csv, log) = preloaded_model_run("range", &model);
    let out = command.output().unwrap();
    require_libcomedi(&out);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let fault = stdout.lines().find_map(|l| l.strip_prefix("fault          ")).expect("a fault line");
    let rest =
        fault.strip_prefix("`theta1` left its declared range [-1, 1] at sample ").unwrap_or_else(|| panic!("{stdout}"));
    let time: f64 = rest.split_once("(t = ").unwrap().1.split_once(" s)").unwrap().0.parse().unwrap();
    assert!(rest.contains("OUT_OF_RANGE"), "{fault}");
    // The same arm and law, on a real-time clock: within a few samples of the simulator.
    assert!((time - sim_time).abs() < 0.02, "rig {time} s, sim {sim_time} s");
    let log = std::fs::read_to_string(&log).expect("the fixture's log");
    assert_eq!(log_value(&log, "dac_codes"), "8191 0 0 0", "{log}");
}

/// The paper's model with its base angle declared within [-1, 1] rad, written into `dir`.
fn narrowed_model(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("examples/flexible_joint.lie")).unwrap();
    let declaration = "state theta1, omega1, theta2, omega2";
    assert!(text.contains(declaration));
    let path = dir.join("narrow.lie");
    std::fs::write(&path, text.replace(declaration, "state theta1 in [-1, 1], omega1, theta2, omega2")).unwrap();
    path
}

/// Which part a run of `a_panic_with_the_card_open_leaves_0_volts` plays: set, the child
/// that panics with the card open; unset, the parent that runs it under the fixture.
const PANIC_CHILD: &str = "LIECTL_RIG_TEST_PANIC_CHILD";

/// A panic with the card open and the DAC driven unwinds through `Card`'s drop, which
/// writes the zero code before the device closes. The fixture must be preloaded before
/// the process starts, so this test runs itself again as a child (this test alone, in
/// the test binary) under it. The child opens the card through the library's public API
/// (`Comedi`, `Card`), as `rig::run` does, drives the motor at 12 V and panics; after the unwind, the
/// fixture's log (written at `close`) must exist, which shows that the device was closed
/// by the unwind and not at exit. The parent reads it: three DAC writes (the card's
/// initial zero, the drive, the drop's zero) and code 8191 last. It checks the card the
/// run holds, not a panic inside `rig::run` itself, which has no way to make one.
#[test]
fn a_panic_with_the_card_open_leaves_0_volts() {
    use liectl_runtime::SliceBoard;
    use liectl_targets::rig::card::{Card, Clock, Output, Wiring};
    use liectl_targets::rig::ffi::{Comedi, SubdeviceKind};

    if std::env::var_os(PANIC_CHILD).is_some() {
        let comedi = Comedi::load().expect("libcomedi.so.0 (`apt-get install -y libcomedi0`)");
        let unwound = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let device = comedi.open(Path::new("/dev/comedi0")).expect("the fixture's device");
            let output_subdevice = device.find_subdevice(SubdeviceKind::AnalogOutput).unwrap();
            let counter_subdevice = device.find_subdevice(SubdeviceKind::Counter).unwrap();
            let range = device.range(output_subdevice, 0, 0).unwrap();
            let maxdata = device.maxdata(output_subdevice, 0);
            let output = Output { channel: 0, range, maxdata, zero_code: 0x1fff, gain: 2.4 };
            let wiring = Wiring {
                counter_subdevice,
                counters: Vec::new(),
                counter_mask: 0xff_ffff,
                output_subdevice,
                outputs: vec![output],
            };
            let mut card = Card::new(&comedi, device, wiring, Clock::new(1e-3, 1, 5)).unwrap();
            assert!(card.write(&[12.0]).is_empty());
            assert_ne!(card.codes(), [0x1fff]);
            panic!("a panic with the motor at 12 V");
        }));
        let payload = unwound.expect_err("the closure panics");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"a panic with the motor at 12 V"));
        let log = std::env::var_os("LIECTL_S626_LOG").unwrap();
        assert!(Path::new(&log).exists(), "the device was not closed by the unwind");
        return;
    }

    let fixture = fixture();
    let dir = work_dir("panic");
    let log = dir.join("s626.log");
    let _ = std::fs::remove_file(&log);
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["a_panic_with_the_card_open_leaves_0_volts", "--exact", "--nocapture", "--test-threads=1"])
        .env(PANIC_CHILD, "1")
        .env("LD_PRELOAD", fixture)
        .env("LIECTL_S626_DEVICE", "/dev/comedi0")
        .env("LIECTL_S626_LOG", &log)
        .output()
        .unwrap();
    // `1 passed`: the filter found the test, and the child's checks held.
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains("1 passed"), "{}", text(&out));
    let log = std::fs::read_to_string(&log).expect("the fixture's log");
    assert_eq!(log_value(&log, "dac_writes"), "3", "{log}");
    assert_eq!(log_value(&log, "dac_codes"), "8191 0 0 0", "{log}");
}

#[test]
fn a_zero_code_that_is_not_0_volts_is_refused_at_its_key() {
    let (mut command, _, log) = preloaded_run("zero-code");
    let rig = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rig-tests/zero-code/rig.toml");
    // `[outputs.V]` is the file's last table: the key lands in it.
    let mut rig_text = std::fs::read_to_string(&rig).unwrap();
    rig_text.push_str("zero_code = 100\n");
    std::fs::write(&rig, rig_text).unwrap();
    let out = command.output().unwrap();
    require_libcomedi(&out);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error: the zero code of `V`, 100, is not 0 V on the card (range [-10, 10] V, maxdata 16383)"),
        "{stderr}"
    );
    assert!(stderr.contains("rig.toml:") && stderr.contains("zero_code = 100"), "{stderr}");
    // Nothing was written: the DAC kept the driver's power-up state.
    let log = std::fs::read_to_string(&log).expect("the fixture's log");
    assert_eq!(log_value(&log, "dac_writes"), "0", "{log}");
}
