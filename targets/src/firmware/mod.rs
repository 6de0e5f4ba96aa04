//! `liectl emit --target cortex-m4f`: a complete firmware crate for one controller of a
//! model, for a Cortex-M4F (`thumbv7em-none-eabihf`, `f32`).
//!
//! The crate it writes:
//!
//! ```text
//! DIR/Cargo.toml              liectl-runtime by a path relative to DIR; features qemu (default), stm32f4
//! DIR/.cargo/config.toml      target thumbv7em-none-eabihf; runner: QEMU mps2-an386 with semihosting
//! DIR/build.rs                puts the board's memory map where cortex-m-rt's link.x finds it
//! DIR/memory.x                mps2-an386: 4 MiB code at 0x0, 4 MiB RAM at 0x2000_0000
//! DIR/memory-stm32f407.x      STM32F407: 1 MiB flash, 128 KiB SRAM
//! DIR/src/main.rs             the entry points: run the scenario on QEMU, or the loop forever on the STM32F4
//! DIR/src/model.rs            what `liectl emit --float f32` writes for the model
//! DIR/src/scenario.rs         the scenario as constants: timing, initial state, references, encoders, limits
//! DIR/src/measure.rs         the controller's step between marker functions: instructions, code, stack
//! DIR/src/board/qemu.rs       the plant model integrated on the MCU (RK4), its encoders and DAC
//! DIR/src/board/stm32f4.rs    timers in encoder mode, PWM to an H-bridge, SysTick
//! ```
//!
//! The loop is `liectl_runtime::ControlLoop` on both boards. The scenario is the desktop
//! simulator's (`docs/scenarios.md`), checked the same way; what the QEMU board cannot
//! model (another plant model, disturbances, parameter overrides) is refused.
//!
//! Invariant: nothing written names an absolute path; the runtime is found through a path
//! relative to DIR, so a crate moved with its checkout still builds.

use crate::sim::scenario::{EncoderSensor, Reference, Scenario, Sensing};
use liectl_dsl::Compiled;
use liectl_runtime::EstimatorConfig;
use liectl_runtime::sensor::Encoder;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

/// The one firmware target so far.
pub const CORTEX_M4F: &str = "cortex-m4f";

/// What to generate.
#[derive(Debug)]
pub struct Request<'a> {
    pub compiled: &'a Compiled,
    /// The model file as the user named it (for comments).
    pub model_file: &'a str,
    /// A `controller` block of the model.
    pub controller: &'a str,
    /// The scenario, checked against the model.
    pub scenario: &'a Scenario,
    /// The scenario file as the user named it, or a description of the default.
    pub scenario_name: &'a str,
    /// `liectl-runtime`'s folder, as written into `Cargo.toml` (relative to the crate).
    pub runtime_path: &'a str,
}

/// One file of the crate: its path relative to the crate's folder, and its text.
pub type File = (PathBuf, String);

/// The crate's files, or why it cannot be generated (a usage error).
pub fn firmware(request: &Request) -> Result<Vec<File>, String> {
    let compiled = request.compiled;
    let model = &compiled.analyzed.model;
    let controller =
        compiled.ir.controllers.iter().find(|c| c.controller.name == request.controller).ok_or_else(|| {
            let names: Vec<&str> = compiled.ir.controllers.iter().map(|c| c.controller.name.as_str()).collect();
            if names.is_empty() {
                format!("`{}` has no `controller` blocks", model.name)
            } else {
                format!(
                    "`{}` is not a controller of `{}` (its controllers: {})",
                    request.controller,
                    model.name,
                    names.join(", ")
                )
            }
        })?;
    check_supported(request.scenario, model)?;
    let model_rs = liectl_dsl::emit::file(compiled, request.model_file, Some(liectl_dsl::emit::Float::F32))
        .map_err(|e| format!("liectl generated invalid Rust for `{}` (please report it): {e}", request.model_file))?;
    let module = liectl_dsl::emit::names::module(&model.name).to_string();
    let type_name = liectl_dsl::emit::names::controller_type(&controller.controller.type_name).to_string();
    let source = controller.controller.source.lines().map(str::trim).collect::<Vec<_>>().join(" ");
    let fill = |template: &str| {
        template
            .replace("{{model_file}}", request.model_file)
            .replace("{{controller}}", request.controller)
            .replace("{{controller_source}}", &source.replace('`', "'"))
            .replace("{{scenario}}", request.scenario_name)
            .replace("{{module}}", &module)
            .replace("{{type_name}}", &type_name)
            .replace("{{crate_name}}", &crate_name(&model.name, request.controller))
            .replace("{{runtime_path}}", request.runtime_path)
    };
    Ok(vec![
        (PathBuf::from("Cargo.toml"), fill(include_str!("templates/Cargo.toml.in"))),
        (PathBuf::from(".cargo/config.toml"), fill(include_str!("templates/config.toml.in"))),
        (PathBuf::from("build.rs"), include_str!("templates/build.rs").to_string()),
        (PathBuf::from("memory.x"), include_str!("templates/memory.x").to_string()),
        (PathBuf::from("memory-stm32f407.x"), include_str!("templates/memory-stm32f407.x").to_string()),
        (PathBuf::from("src/main.rs"), fill(include_str!("templates/main.rs.in"))),
        (PathBuf::from("src/model.rs"), model_rs),
        (PathBuf::from("src/scenario.rs"), scenario_rs(request, &fill)),
        (PathBuf::from("src/measure.rs"), include_str!("templates/measure.rs").to_string()),
        (PathBuf::from("src/board/mod.rs"), include_str!("templates/board_mod.rs").to_string()),
        (PathBuf::from("src/board/qemu.rs"), fill(include_str!("templates/board_qemu.rs.in"))),
        (PathBuf::from("src/board/stm32f4.rs"), fill(include_str!("templates/board_stm32f4.rs.in"))),
    ])
}

/// Writes the crate's files under `dir` (made if missing).
pub fn write(dir: &Path, files: &[File]) -> std::io::Result<()> {
    for (path, text) in files {
        let path = dir.join(path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(path, text)?;
    }
    Ok(())
}

/// `to` as a path relative to `from` (both absolute, without `..`), with `/` separators:
/// what a generated `Cargo.toml` names the runtime by.
pub fn relative_path(from: &Path, to: &Path) -> String {
    let from: Vec<Component> = from.components().collect();
    let to: Vec<Component> = to.components().collect();
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".to_string(); from.len() - common];
    parts.extend(to[common..].iter().map(|c| c.as_os_str().to_string_lossy().into_owned()));
    if parts.is_empty() { ".".to_string() } else { parts.join("/") }
}

/// The scenario used without `--scenario`: 5 s at 1 ms, each output moved from 0 to 0.5
/// over 2 s from t = 1 s, the state seen as it is, starting at rest with every output at 0
/// ([`liectl_dsl::rest::rest_state`]; the two-link arm's rotors wound up against gravity)
/// or, where no rest state is found, at 0.
pub fn default_scenario(compiled: &Compiled) -> String {
    let model = &compiled.analyzed.model;
    let mut text = String::from(
        "# liectl emit's default scenario (no --scenario given)\nduration = 5.0\nsample_time = 0.001\nsubsteps = 10\n",
    );
    let rest = liectl_dsl::rest::rest_state(compiled, &vec![0.0; model.outputs.len()]);
    let start: Vec<(&str, f64)> = match &rest {
        Some(x) => model.states.iter().zip(x).filter(|(_, v)| **v != 0.0).map(|(s, &v)| (s.name.as_str(), v)).collect(),
        None => Vec::new(),
    };
    if !start.is_empty() {
        text.push_str("\n# at rest with every output at 0\n[initial]\n");
        for (name, v) in start {
            let _ = writeln!(text, "{name} = {v:?}");
        }
    }
    for o in &model.outputs {
        let _ = write!(text, "\n[reference.{}]\nmoves = [{{ at = 1.0, duration = 2.0, to = 0.5 }}]\n", o.name);
    }
    text
}

fn crate_name(model: &str, controller: &str) -> String {
    let clean = |s: &str| {
        s.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect::<String>()
    };
    format!("{}-{}-firmware", clean(model), clean(controller))
}

fn check_supported(scenario: &Scenario, model: &liectl_dsl::model::Model) -> Result<(), String> {
    if scenario.initial.len() != model.states.len() {
        return Err("the QEMU board integrates the controllers' own model: a scenario with another `plant.model` is not supported".into());
    }
    if !scenario.disturbances.is_empty() {
        return Err("the QEMU board has no disturbances yet: the scenario drives some".into());
    }
    if !scenario.plant_params.is_empty() {
        return Err(
            "the QEMU board runs the model's own parameters: the scenario's `[plant.params]` is not supported".into()
        );
    }
    if scenario.samples > u32::MAX as usize - 1 {
        return Err("the scenario has more samples than the firmware counts (2^32 - 1)".into());
    }
    Ok(())
}

/// An `f32` literal: the shortest text that reads back to the same `f32` (infinities as
/// `f32::INFINITY`).
fn f32_literal(v: f64) -> String {
    let v = v as f32;
    if v.is_infinite() {
        return if v > 0.0 { "f32::INFINITY".into() } else { "f32::NEG_INFINITY".into() };
    }
    let text = format!("{v:?}");
    if text.contains('.') || text.contains('e') { text } else { format!("{text}.0") }
}

/// The scenario module: `templates/scenario.rs.in` with the scenario's values.
fn scenario_rs(request: &Request, fill: &dyn Fn(&str) -> String) -> String {
    let sc = request.scenario;
    let model = &request.compiled.analyzed.model;
    let encoders: &[EncoderSensor] = match &sc.sensing {
        Sensing::Ideal => &[],
        Sensing::Encoders(list) => list,
    };
    let mut measured = vec![false; model.states.len()];
    for e in encoders {
        measured[e.state] = true;
        if let Some(v) = e.velocity {
            measured[v] = true;
        }
    }
    let limits: Vec<(f64, f64)> =
        sc.actuators.iter().map(|a| a.limits.unwrap_or((f64::NEG_INFINITY, f64::INFINITY))).collect();
    let dacs = sc.actuators.iter().zip(&limits).map(|(a, (lo, hi))| match a.dac_bits {
        Some(bits) => format!("({bits}, {}, {})", f32_literal(*lo), f32_literal(*hi)),
        None => "(0, 0.0, 0.0)".to_string(),
    });
    let ranges = model.states.iter().map(|s| match s.range {
        Some((lo, hi)) => format!("Limits {{ lo: {}, hi: {} }}", f32_literal(lo), f32_literal(hi)),
        None => "Limits { lo: f32::NEG_INFINITY, hi: f32::INFINITY }".to_string(),
    });
    let join = |items: &mut dyn Iterator<Item = String>| items.collect::<Vec<_>>().join(", ");
    let values: [(&str, String); 19] = [
        ("title", sc.title.as_ref().map_or(String::new(), |t| format!("//!\n//! {}\n", t.replace('\n', " ")))),
        ("dt", f32_literal(sc.sample_time)),
        ("plant_dt", format!("{:?}", sc.sample_time)),
        ("duration", sc.duration.to_string()),
        ("samples", sc.samples.to_string()),
        ("substeps", sc.substeps.to_string()),
        ("state_names", join(&mut model.states.iter().map(|s| s.name.clone()))),
        ("initial", join(&mut sc.initial.iter().map(|v| format!("{v:?}")))),
        ("encoders", encoders.len().to_string()),
        ("moves", sc.references.iter().map(|r| r.profile.segments().len()).max().unwrap_or(0).max(1).to_string()),
        ("measured", format!("{measured:?}")),
        ("limits", join(&mut limits.iter().map(|(lo, hi)| format!("({}, {})", f32_literal(*lo), f32_literal(*hi))))),
        ("dacs", join(&mut dacs.into_iter())),
        ("max_error", f32_literal(max_error(sc))),
        ("references", sc.references.iter().map(reference_rs).collect()),
        ("encoder_channels", encoders.iter().map(|e| encoder_rs(e, sc, model)).collect()),
        ("state_ranges", join(&mut ranges.into_iter())),
        // Filled by `fill`.
        ("scenario", "{{scenario}}".into()),
        ("module", "{{module}}".into()),
    ];
    let mut text = include_str!("templates/scenario.rs.in").to_string();
    for (key, value) in &values {
        text = text.replace(&format!("{{{{{key}}}}}"), value);
    }
    fill(&text)
}

/// The run tracked if |y - y*| stayed within a tenth of the largest distance between two
/// values any reference takes (0.1 where the references stay put).
fn max_error(sc: &Scenario) -> f64 {
    let excursion = sc
        .references
        .iter()
        .map(|r| {
            let mut values = vec![r.profile.final_value()];
            values.extend(r.profile.segments().iter().flat_map(|s| [s.from, s.to]));
            let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        })
        .fold(0.0, f64::max);
    if excursion > 0.0 { 0.1 * excursion } else { 0.1 }
}

/// One output's reference, as an element of `references()`.
fn reference_rs(r: &Reference) -> String {
    let start = r.profile.segments().first().map_or(r.profile.final_value(), |s| s.from);
    let mut text = format!(
        "        {{\n            // `{}`\n            let mut profile = Profile::new({}, {}).unwrap_or_else(|_| unreachable!());\n",
        r.output,
        r.profile.smoothness(),
        f32_literal(start)
    );
    for seg in r.profile.segments() {
        let (t0, duration, to) = (f32_literal(seg.t0), f32_literal(seg.duration), f32_literal(seg.to));
        let _ = writeln!(text, "            let _ = profile.push_move({t0}, {duration}, {to});");
    }
    text + "            profile\n        },\n"
}

/// One encoder, as an element of `loop_config()`'s `encoders`, homed at the initial state.
fn encoder_rs(e: &EncoderSensor, sc: &Scenario, model: &liectl_dsl::model::Model) -> String {
    let home = Encoder::new(e.config).map_or(0, |enc| enc.angle_to_counts(sc.initial[e.state]));
    let estimator = match e.estimator {
        EstimatorConfig::LowPass { cutoff_hz } => {
            format!("EstimatorConfig::LowPass {{ cutoff_hz: {} }}", f32_literal(cutoff_hz))
        }
        EstimatorConfig::Levant { lipschitz } => {
            format!("EstimatorConfig::Levant {{ lipschitz: {} }}", f32_literal(lipschitz))
        }
        EstimatorConfig::ImplicitLevant { lipschitz } => {
            format!("EstimatorConfig::ImplicitLevant {{ lipschitz: {} }}", f32_literal(lipschitz))
        }
    };
    let c = e.config;
    format!(
        "            // `{}`
            EncoderChannel {{
                config: EncoderConfig {{ counts_per_rev: {}, counter_bits: {}, max_jump_counts: {} }},
                state: {},
                velocity: {:?},
                estimator: {estimator},
                home_count: {home},
            }},
",
        model.states[e.state].name, c.counts_per_rev, c.counter_bits, c.max_jump_counts, e.state, e.velocity
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        assert_eq!(relative_path(Path::new("/a/b/c"), Path::new("/a/runtime")), "../../runtime");
        assert_eq!(relative_path(Path::new("/tmp/x"), Path::new("/srv/liectl/runtime")), "../../srv/liectl/runtime");
        assert_eq!(relative_path(Path::new("/a"), Path::new("/a")), ".");
        assert_eq!(relative_path(Path::new("/a"), Path::new("/a/b")), "b");
    }

    /// The two-link arm starts at rest, its rotors wound up against gravity, and every
    /// controller tracks the default move without saturating its ±10 N m (from x = 0,
    /// with the 1 s move of before, the links fell and `fl` saturated, 0.15 rad off).
    #[test]
    fn the_default_scenario_starts_at_rest_and_is_tracked() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/two_link_flexible_arm.lie");
        let file = liectl_dsl::source::SourceFile::read(&path).unwrap();
        let compiled = liectl_dsl::compile(&file, &Default::default()).unwrap();
        let text = default_scenario(&compiled);
        assert!(text.contains("[initial]\nth1 = 0.1986525\nth2 = 0.05232"), "{text}");
        let scenario = liectl_dsl::source::SourceFile::new("<default scenario>", text);
        let sim = crate::sim::Simulation::load(&compiled.analyzed, &scenario, Path::new(".")).unwrap();
        for name in ["fl", "ifl", "sta"] {
            let mut c = crate::interpret::Interpreted::new(&compiled, name).unwrap();
            let summary = sim.run(&mut c).summary;
            assert!(summary.status.is_empty(), "{name}: {:?}", summary.status);
            assert!(summary.max_abs_error < 2e-3 && summary.peak_input < 9.0, "{name}: {summary:?}");
        }
        // A model with no rest state at y = 0 (the maglev's gap of 0) starts at 0, as before.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/maglev.lie");
        let compiled = liectl_dsl::compile(&liectl_dsl::source::SourceFile::read(&path).unwrap(), &Default::default());
        assert!(!default_scenario(&compiled.unwrap()).contains("[initial]"));
    }

    #[test]
    fn f32_literals_read_back() {
        assert_eq!(f32_literal(0.001), "0.001");
        assert_eq!(f32_literal(24.0), "24.0");
        assert_eq!(f32_literal(f64::NEG_INFINITY), "f32::NEG_INFINITY");
        assert_eq!(f32_literal(std::f64::consts::FRAC_PI_2), "1.5707964");
    }
}
