//! The simulator's plant: RK4's order, disturbances at the stage times, the zero-order
//! hold, and the servo-pendulum plant model (its reduction to the paper's arm, and its
//! equations against the Lagrangian they were derived from).

mod sim_common;

use liectl_dsl::model::Model;
use liectl_dsl::source::SourceFile;
use liectl_runtime::Status;
use liectl_targets::sim::{Plant, SimController};
use sim_common::*;

const OSCILLATOR: &str = "model osc\nparam w = 3\nstate x, v\ninput u\nder(x) = v\nder(v) = -w^2*x + u\noutput y = x\n";

/// The error at t = 1 of integrating x'' = -w^2 x from (1, 0) in steps of `h`.
fn oscillator_error(plant: &mut Plant, h: f64) -> f64 {
    let steps = (1.0 / h).round() as usize;
    let mut x = [1.0, 0.0];
    let mut none = |_: f64, _: &mut [f64]| {};
    for k in 0..steps {
        plant.rk4_step(k as f64 * h, h, &mut x, &[0.0], &mut none);
    }
    let w: f64 = 3.0;
    ((x[0] - w.cos()).powi(2) + (x[1] + w * w.sin()).powi(2)).sqrt()
}

#[test]
fn rk4_is_fourth_order() {
    let analyzed = analyzed_text("osc.lie", OSCILLATOR);
    let mut plant = Plant::new(&analyzed.model, &[]);
    let errors: Vec<f64> = [0.1, 0.05, 0.025, 0.0125].iter().map(|&h| oscillator_error(&mut plant, h)).collect();
    let ratios: Vec<f64> = errors.windows(2).map(|e| e[0] / e[1]).collect();
    // Measured: errors 5.7e-4, 3.7e-5, 2.3e-6, 1.5e-7; ratios 15.40, 15.79, 15.92,
    // approaching 2^4 as h shrinks.
    for r in &ratios {
        assert!((15.0..17.0).contains(r), "ratios {ratios:?}, errors {errors:?}");
    }
    assert!((ratios[2] - 16.0).abs() < 0.2, "ratios {ratios:?}");
    assert!(ratios[0] < ratios[1] && ratios[1] < ratios[2], "ratios {ratios:?}");
    assert!(errors[0] < 1e-3 && errors[3] < 2e-7, "{errors:?}");
}

#[test]
fn parameter_overrides_reach_the_plant() {
    let analyzed = analyzed_text("osc.lie", OSCILLATOR);
    let mut plant = Plant::new(&analyzed.model, &[("w".to_string(), 2.0)]);
    let mut dx = [0.0; 2];
    plant.derivative(&[1.0, 0.5], &[0.25], &[], &mut dx);
    assert_eq!(dx, [0.5, -4.0 + 0.25]);
}

#[test]
fn disturbances_are_evaluated_at_the_stage_times() {
    // x' = d(t) with d = t^3: RK4 is Simpson's rule here, exact for a cubic, but only if
    // d is taken at t, t + h/2 and t + h.
    let analyzed =
        analyzed_text("forced.lie", "model forced\nstate x\ninput u\ndisturbance d\nder(x) = d + u\noutput y = x\n");
    let mut plant = Plant::new(&analyzed.model, &[]);
    let mut x = [0.0];
    let mut calls = Vec::new();
    let mut cubic = |t: f64, d: &mut [f64]| {
        calls.push(t);
        d[0] = t * t * t;
    };
    plant.advance(0.0, 2.0, 4, &mut x, &[0.0], &mut cubic);
    assert!((x[0] - 2.0f64.powi(4) / 4.0).abs() < 1e-13, "{}", x[0]);
    // Three distinct stage times per RK4 step (the two midpoint stages share one).
    assert_eq!(calls[..3], [0.0, 0.25, 0.5]);
    assert_eq!(calls.len(), 12);
}

/// u = -x, computed once per sample from the sampled state.
struct Proportional;

impl SimController for Proportional {
    fn name(&self) -> &str {
        "p"
    }
    fn reset(&mut self) {}
    fn step(&mut self, x: &[f64], _reference: &[f64], _dt: f64, u: &mut [f64]) -> Status {
        u[0] = -x[0];
        Status::empty()
    }
}

#[test]
fn the_input_is_held_over_each_sample() {
    // x' = u, u_k = -x_k held over [t_k, t_k + dt): x_(k+1) = (1 - dt) x_k exactly, the
    // zero-order-hold discretization, not the continuous e^(-t).
    let analyzed = analyzed_text("int.lie", "model int\nstate x\ninput u\nder(x) = u\noutput y = x\n");
    let scenario = "duration = 2.0\nsample_time = 0.1\nsubsteps = 3\n[initial]\nx = 1.0\n[reference.y]\nstart = 0.0\n";
    let sim = simulation(&analyzed, scenario, &root()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
    let trace = sim.run(&mut Proportional);
    assert_eq!(trace.time.len(), 21);
    for (k, (&x, &u)) in trace.states[0].iter().zip(&trace.inputs[0]).enumerate() {
        let zoh = 0.9f64.powi(k as i32);
        assert!((x - zoh).abs() < 1e-14, "k = {k}: {x} vs {zoh}");
        assert_eq!(u, -x, "the row holds the input applied from its sample on");
    }
    let continuous = (-2.0f64).exp();
    assert!((trace.states[0][20] - continuous).abs() > 0.01);
}

fn checked_model(path: &str) -> Model {
    let text = std::fs::read_to_string(example(path)).expect("example exists");
    let file = SourceFile::new(path, text);
    let mut diags = liectl_dsl::diag::Diagnostics::default();
    let ast = liectl_dsl::syntax::parse(&file, &mut diags);
    let model = liectl_dsl::check::model(&ast, &mut diags);
    assert!(!diags.has_errors(), "{}", liectl_dsl::diag::render_plain(&file, diags.iter()));
    model
}

#[test]
fn the_pendulum_plant_without_its_masses_is_the_paper_arm() {
    let arm = checked_model("flexible_joint.lie");
    let pendulum = checked_model("flexible_joint_pendulum.lie");
    assert_eq!(
        arm.states.iter().map(|s| &s.name).collect::<Vec<_>>(),
        pendulum.states.iter().map(|s| &s.name).collect::<Vec<_>>()
    );
    let massless = [("mp".to_string(), 0.0), ("ms".to_string(), 0.0)];
    let mut reduced = Plant::new(&pendulum, &massless);
    let mut paper = Plant::new(&arm, &[]);
    let mut rng = sim_common_rng(7);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let x: Vec<f64> = (0..4).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let u = [rng.uniform(-24.0, 24.0)];
        let mut a = [0.0; 4];
        let mut b = [0.0; 4];
        paper.derivative(&x, &u, &[], &mut a);
        // Held at angle 0 (any angle would do once the masses are zero).
        reduced.derivative(&x, &u, &[0.0, 0.0, 0.0], &mut b);
        for i in 0..4 {
            worst = worst.max((a[i] - b[i]).abs() / (1.0 + a[i].abs()));
        }
    }
    eprintln!("worst relative difference: {worst:.1e}");
    assert!(worst < 1e-12, "{worst}");
    // With its masses, the pendulum does change the arm's dynamics.
    let mut loaded = Plant::new(&pendulum, &[]);
    let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
    paper.derivative(&[1.0, 0.0, 0.1, 0.0], &[0.0], &[], &mut a);
    loaded.derivative(&[1.0, 0.0, 0.1, 0.0], &[0.0], &[0.0, 0.0, 0.0], &mut b);
    assert!((a[3] - b[3]).abs() > 1.0, "{a:?} {b:?}");
}

/// The servo-pendulum plant's Lagrangian, written from the geometry alone (positions of
/// the servo and the mass), with the motor's torque and back-EMF as the generalized force.
struct Geometry {
    p: [f64; 12],
}

impl Geometry {
    const G: f64 = 9.81;

    /// Ja, Jb, m, l, ks, N, kt, Rm, mp, ms, lp, a.
    fn new(model: &Model) -> Geometry {
        let names = ["Ja", "Jb", "m", "l", "ks", "N", "kt", "Rm", "mp", "ms", "lp", "a"];
        let p = std::array::from_fn(|i| model.param(names[i]).expect("parameter").value.to_f64());
        Geometry { p }
    }

    fn phi(t: f64) -> [f64; 3] {
        let (w, amp, mid) = (1.3, 0.9, 1.4);
        [mid + amp * (w * t).sin(), amp * w * (w * t).cos(), -amp * w * w * (w * t).sin()]
    }

    /// (x, z) of the servo and of the mass; the arm's angle from the downward vertical.
    fn positions(&self, q: [f64; 2], t: f64) -> [[f64; 2]; 2] {
        let [.., lp, a] = self.p;
        let vt = q[0] + q[1];
        let e = |angle: f64| [angle.sin(), -angle.cos()];
        let phi = Geometry::phi(t)[0];
        let servo = [a * e(vt)[0], a * e(vt)[1]];
        let mass = [servo[0] - lp * e(vt - phi)[0], servo[1] - lp * e(vt - phi)[1]];
        [servo, mass]
    }

    /// The time derivatives of [`positions`](Self::positions): with
    /// `e(angle)' = angle' (cos angle, sin angle)`.
    fn velocities(&self, q: [f64; 2], qd: [f64; 2], t: f64) -> [[f64; 2]; 2] {
        let [.., lp, a] = self.p;
        let vt = q[0] + q[1];
        let vtd = qd[0] + qd[1];
        let [phi, phid, _] = Geometry::phi(t);
        let n = |angle: f64| [angle.cos(), angle.sin()];
        let servo = [a * vtd * n(vt)[0], a * vtd * n(vt)[1]];
        let rel = vtd - phid;
        let mass = [servo[0] - lp * rel * n(vt - phi)[0], servo[1] - lp * rel * n(vt - phi)[1]];
        [servo, mass]
    }

    fn lagrangian(&self, q: [f64; 2], qd: [f64; 2], t: f64) -> f64 {
        let [ja, jb, m, l, ks, _, _, _, mp, ms, _, _] = self.p;
        let speed2 = |i: usize| {
            let v = self.velocities(q, qd, t)[i];
            v[0] * v[0] + v[1] * v[1]
        };
        let vt = q[0] + q[1];
        let pos = self.positions(q, t);
        let kinetic =
            0.5 * jb * qd[0] * qd[0] + 0.5 * ja * (qd[0] + qd[1]).powi(2) + 0.5 * ms * speed2(0) + 0.5 * mp * speed2(1);
        let potential = 0.5 * ks * q[1] * q[1] - 0.5 * m * Geometry::G * l * vt.cos()
            + ms * Geometry::G * pos[0][1]
            + mp * Geometry::G * pos[1][1];
        kinetic - potential
    }
}

#[test]
fn the_pendulum_plant_follows_from_its_lagrangian() {
    // d/dt dL/dqd - dL/dq = Q along the plant's own accelerations, with every
    // derivative of L taken numerically: checks the hand derivation of the inertia,
    // gravity, Coriolis and servo-reaction terms in flexible_joint_pendulum.lie.
    let model = checked_model("flexible_joint_pendulum.lie");
    let geometry = Geometry::new(&model);
    let mut plant = Plant::new(&model, &[]);
    let [.., n, kt, rm, _, _, _, _] = geometry.p;
    let mut rng = sim_common_rng(11);
    let mut worst = 0.0f64;
    for _ in 0..40 {
        let q = [rng.uniform(-2.0, 2.0), rng.uniform(-0.5, 0.5)];
        let qd = [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)];
        let t = rng.uniform(0.0, 5.0);
        let v = rng.uniform(-24.0, 24.0);
        let mut dx = [0.0; 4];
        plant.derivative(&[q[0], qd[0], q[1], qd[1]], &[v], &Geometry::phi(t), &mut dx);
        let qdd = [dx[1], dx[3]];
        let force = [n * kt / rm * v - kt * kt * n * n / rm * qd[0], 0.0];
        // dL/dqd_i: L is quadratic in qd, so a central difference is exact to rounding.
        let momentum = |q: [f64; 2], qd: [f64; 2], t: f64, i: usize| {
            let h = 1e-3;
            let (mut up, mut down) = (qd, qd);
            up[i] += h;
            down[i] -= h;
            (geometry.lagrangian(q, up, t) - geometry.lagrangian(q, down, t)) / (2.0 * h)
        };
        for i in 0..2 {
            // Along the trajectory: q(t +- h) = q +- h qd + h^2/2 qdd, qd(t +- h) = qd +- h qdd.
            let h = 1e-4;
            let at = |s: f64| {
                let qs = [q[0] + s * qd[0] + 0.5 * s * s * qdd[0], q[1] + s * qd[1] + 0.5 * s * s * qdd[1]];
                let qds = [qd[0] + s * qdd[0], qd[1] + s * qdd[1]];
                momentum(qs, qds, t + s, i)
            };
            let rate = (at(h) - at(-h)) / (2.0 * h);
            let hq = 1e-6;
            let (mut up, mut down) = (q, q);
            up[i] += hq;
            down[i] -= hq;
            let dl_dq = (geometry.lagrangian(up, qd, t) - geometry.lagrangian(down, qd, t)) / (2.0 * hq);
            let residual = rate - dl_dq - force[i];
            let scale = 1.0 + force[0].abs();
            worst = worst.max(residual.abs() / scale);
        }
    }
    eprintln!("worst Euler-Lagrange residual: {worst:.1e}");
    // Measured: 1.9e-9 (the nested differences' truncation and rounding); dropping the
    // Coriolis term alone from the model makes it 5.5e-3.
    assert!(worst < 1e-6, "{worst}");
}

fn sim_common_rng(seed: u64) -> Rng {
    Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
}

/// xorshift64: a small deterministic generator.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}
