//! A scenario changed the way a robustness sweep changes it, run after run: the plant's
//! parameters, the initial state, the disturbances' amplitudes, the encoders' resolution
//! and extra measurement noise. The controllers are not touched: they stay designed on
//! their model's nominal values, as on a real rig.
//!
//! `liectl sim --param`, `--initial`, `--disturbance`, `--counts` and `--noise` make the
//! same [`Perturbation`] a sweep makes for one of its runs, so the command line a sweep
//! prints for a run reproduces that run bit for bit.

use super::Simulation;
use super::scenario::{Noise, Sensing, default_max_jump};

/// What one run changes in a scenario. Every list is by name; [`Simulation::perturbed`]
/// checks the names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Perturbation {
    /// Plant parameters (the controllers keep their model's values).
    pub params: Vec<(String, f64)>,
    /// Initial values of plant states.
    pub initial: Vec<(String, f64)>,
    /// Factors on disturbance profiles (by their `[disturbance.NAME]` table).
    pub disturbances: Vec<(String, f64)>,
    /// Every encoder's counts per revolution.
    pub counts_per_rev: Option<u32>,
    pub noise: Option<Noise>,
}

impl Perturbation {
    /// Whether it changes nothing.
    pub fn is_empty(&self) -> bool {
        *self == Perturbation::default()
    }

    /// The `liectl sim` options that make this perturbation (empty if it changes
    /// nothing), with numbers written so that they read back to the same bits.
    pub fn sim_options(&self) -> String {
        let list = |flag: &str, items: &[(String, f64)]| {
            if items.is_empty() {
                return String::new();
            }
            let items: Vec<String> = items.iter().map(|(n, v)| format!("{n}={v:?}")).collect();
            format!(" --{flag} {}", items.join(","))
        };
        let mut options = list("param", &self.params) + &list("initial", &self.initial);
        options += &list("disturbance", &self.disturbances);
        if let Some(c) = self.counts_per_rev {
            options += &format!(" --counts {c}");
        }
        if let Some(n) = self.noise {
            options += &format!(" --noise {:?}:{}", n.std, n.seed);
        }
        options.trim_start().to_string()
    }
}

impl Simulation {
    /// This simulation with `p` applied to its scenario and plant. The error names what
    /// does not fit (a parameter, state or disturbance the plant does not have, counts
    /// without encoders, a negative noise).
    pub fn perturbed(&self, p: &Perturbation) -> Result<Simulation, String> {
        let mut sim = self.clone();
        let plant_name = &self.plant_name;
        let sc = &mut sim.scenario;
        for (name, value) in &p.params {
            if self.plant_file_value(name).is_none() {
                let known: Vec<&str> = self.plant_param_names().collect();
                return Err(not_in(plant_name, "parameter", name, &known));
            }
            sc.plant_params.retain(|(n, _)| n != name);
            sc.plant_params.push((name.clone(), *value));
        }
        for (name, value) in &p.initial {
            let Some(i) = self.state_names.iter().position(|s| s == name) else {
                let known: Vec<&str> = self.state_names.iter().map(String::as_str).collect();
                return Err(not_in(plant_name, "state", name, &known));
            };
            sc.initial[i] = *value;
        }
        for (name, factor) in &p.disturbances {
            let Some(drive) = sc.disturbances.iter_mut().find(|d| &d.name == name) else {
                let known: Vec<&str> = self.scenario.disturbances.iter().map(|d| d.name.as_str()).collect();
                return Err(not_in("the scenario", "disturbance profile", name, &known));
            };
            drive.scale = *factor;
        }
        if let Some(counts) = p.counts_per_rev {
            let Sensing::Encoders(encoders) = &mut sc.sensing else {
                return Err("`--counts` needs a scenario with encoders (`sensing.kind = \"encoders\"`)".into());
            };
            if counts == 0 {
                return Err("an encoder needs at least 1 count per revolution".into());
            }
            for e in encoders {
                let c = &mut e.config;
                // A jump bound left at its default follows the resolution.
                if c.max_jump_counts == default_max_jump(c.counts_per_rev, c.counter_bits) {
                    c.max_jump_counts = default_max_jump(counts, c.counter_bits);
                }
                c.counts_per_rev = counts;
            }
        }
        if let Some(noise) = p.noise {
            if !(noise.std >= 0.0 && noise.std.is_finite()) {
                return Err(format!("a noise's standard deviation must be finite and at least 0, not {}", noise.std));
            }
            sc.noise = Some(noise);
        }
        // The plant's parameter-only work again, where the parameters changed.
        if !p.params.is_empty() {
            let params = sc.plant_params.clone();
            sim.set_plant_params(&params);
        }
        Ok(sim)
    }
}

/// `the plant `arm` has no parameter `Jc` (its parameters: `Ja`, `Jb`)`.
fn not_in(owner: &str, what: &str, name: &str, known: &[&str]) -> String {
    let known: Vec<String> = known.iter().map(|k| format!("`{k}`")).collect();
    let owner = if owner.starts_with("the ") { owner.to_string() } else { format!("the plant `{owner}`") };
    format!(
        "{owner} has no {what} `{name}` (its {what}s: {})",
        if known.is_empty() { "none".to_string() } else { known.join(", ") }
    )
}
