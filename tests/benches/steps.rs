//! The time of one `step` of each generated controller of the paper model, and as the
//! baseline a feedback-linearizing law for the same model written by hand from the
//! derivation in `dsl/tests/paper.rs` (the paper's compact form of L_f^4 h); and the MIMO
//! steps of Spong's two-link arm (u = A(x)^-1 (v - b(x)), 8 states, relative degree (4, 4)).
//!
//! `cargo bench -p liectl-tests --bench steps`

use divan::black_box;
use liectl_runtime::Controller;
use liectl_tests::flexible_joint as fj;
use liectl_tests::two_link_flexible_arm as arm;

fn main() {
    divan::main();
}

/// Realistic inputs: a state near the trajectory and its reference.
fn inputs() -> ([f64; 4], [f64; 5]) {
    ([0.8, 1.2, -0.03, 0.4], [0.79, 1.6, 2.0, -15.0, 300.0])
}

fn bench_controller<C: Controller<f64, 4, 1, 5>>(bencher: divan::Bencher, mut c: C) {
    let (x, r) = inputs();
    bencher.bench_local(|| c.step(black_box(&x), black_box(&r), black_box(1e-3)));
}

#[divan::bench]
fn fl(bencher: divan::Bencher) {
    bench_controller(bencher, fj::Fl::new(fj::Params::default()));
}

#[divan::bench]
fn ifl(bencher: divan::Bencher) {
    bench_controller(bencher, fj::Ifl::new(fj::Params::default()));
}

#[divan::bench]
fn sm(bencher: divan::Bencher) {
    bench_controller(bencher, fj::Sm::new(fj::Params::default()));
}

#[divan::bench]
fn ism(bencher: divan::Bencher) {
    bench_controller(bencher, fj::Ism::new(fj::Params::default()));
}

#[divan::bench]
fn pid(bencher: divan::Bencher) {
    bench_controller(bencher, fj::Pid::new(fj::Params::default()));
}

/// The hand-written FL law: the constants of the parameters computed once (as the
/// generated code does in `new`), the law in the paper's compact form, with the same
/// saturation and fault handling semantics (a non-finite result gives 0).
struct HandFl {
    a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    gamma: f64,
    inverse_decoupling: f64,
    k: [f64; 4],
}

impl HandFl {
    fn new() -> HandFl {
        let p = fj::Params::<f64>::default();
        let a1 = p.kt * p.kt * p.N * p.N / (p.Jb * p.Rm);
        let a2 = p.ks / p.Jb;
        let a3 = p.ks * (p.Ja + p.Jb) / (p.Ja * p.Jb);
        let a4 = p.m * 9.81 * p.l / (2.0 * p.Ja);
        let beta = p.kt * p.N / (p.Jb * p.Rm);
        let gamma = a2 - a3;
        HandFl {
            a1,
            a2,
            a3,
            a4,
            gamma,
            inverse_decoupling: 1.0 / (-gamma * beta),
            k: [4100625.0, 510300.0, 19926.0, 252.0],
        }
    }

    fn step(&self, x: &[f64; 4], r: &[f64; 5]) -> f64 {
        let [t1, w1, t2, w2] = *x;
        let (s, c) = ((t1 + t2).sin(), (t1 + t2).cos());
        let w = w1 + w2;
        let z = [t1 + t2, w, self.gamma * t2 - self.a4 * s, self.gamma * w2 - self.a4 * c * w];
        let lf4 = self.a4 * s * (w * w - self.gamma + self.a4 * c)
            + self.gamma * (self.a1 * w1 - self.a3 * t2)
            + self.a4 * t2 * c * (self.a3 - self.a2);
        let v = r[4]
            - self.k[0] * (z[0] - r[0])
            - self.k[1] * (z[1] - r[1])
            - self.k[2] * (z[2] - r[2])
            - self.k[3] * (z[3] - r[3]);
        let u = (v - lf4) * self.inverse_decoupling;
        if u.is_finite() { u.clamp(-24.0, 24.0) } else { 0.0 }
    }
}

#[divan::bench]
fn hand_written_fl(bencher: divan::Bencher) {
    let c = HandFl::new();
    let (x, r) = inputs();
    // The two agree (to rounding) on these inputs.
    let generated = fj::Fl::new(fj::Params::default()).step(&x, &r, 1e-3)[0];
    assert!((c.step(&x, &r) - generated).abs() < 1e-9 * generated.abs().max(1.0), "{} {generated}", c.step(&x, &r));
    bencher.bench_local(|| c.step(black_box(&x), black_box(&r)));
}

/// A state of the two-link arm mid-move (links swinging, springs wound) and a reference
/// near it.
fn two_link_inputs() -> ([f64; 8], [f64; 10]) {
    let x = [0.3, 0.8, -0.2, -0.6, 0.5, 0.9, -0.15, -0.7];
    let p = arm::Params::<f64>::default();
    let lie = arm::lie(&p, &x);
    let r = std::array::from_fn(|k| lie.lf[k] + 1e-3 * (k as f64 + 1.0));
    (x, r)
}

fn bench_two_link<C: Controller<f64, 8, 2, 10>>(bencher: divan::Bencher, mut c: C) {
    let (x, r) = two_link_inputs();
    c.step(&x, &r, 1e-3);
    assert!(c.status().is_empty(), "{}", c.status());
    bencher.bench_local(|| c.step(black_box(&x), black_box(&r), black_box(1e-3)));
}

#[divan::bench]
fn two_link_fl(bencher: divan::Bencher) {
    bench_two_link(bencher, arm::Fl::new(arm::Params::default()));
}

#[divan::bench]
fn two_link_ifl(bencher: divan::Bencher) {
    bench_two_link(bencher, arm::Ifl::new(arm::Params::default()));
}

#[divan::bench]
fn two_link_sta(bencher: divan::Bencher) {
    bench_two_link(bencher, arm::Sta::new(arm::Params::default()));
}

/// The runtime's half of a two-link step where the step gives A(x) and the runtime solves
/// (A(x)^-1 with its condition estimate, and u = A^-1 n; A at `two_link_inputs`'s state,
/// the numerators of the same size as there), and where the step computes A^-1 in closed
/// form, as the two-link arm's does (`two_link_closed_form_inverse`: the condition
/// estimated from A^-1, then u = A^-1 n).
#[divan::bench]
fn two_link_solve(bencher: divan::Bencher) {
    let (x, _) = two_link_inputs();
    let lie = arm::lie(&arm::Params::<f64>::default(), &x);
    let a: [[f64; 2]; 2] = lie.decoupling;
    bencher.bench_local(|| {
        let inverse = liectl_runtime::decoupling::invert(black_box(&a)).expect("A is regular there");
        liectl_runtime::decoupling::apply(&inverse.inverse, black_box(&[1500.0, -900.0]))
    });
}

#[divan::bench]
fn two_link_closed_form_inverse(bencher: divan::Bencher) {
    let (x, _) = two_link_inputs();
    let lie = arm::lie(&arm::Params::<f64>::default(), &x);
    let b = liectl_runtime::decoupling::invert(&lie.decoupling).expect("A is regular there").inverse;
    bencher.bench_local(|| {
        let rcond = liectl_runtime::decoupling::condition(black_box(&b)).expect("regular");
        (liectl_runtime::decoupling::apply(black_box(&b), black_box(&[1500.0, -900.0])), rcond)
    });
}

// The benchmark family's laws (tests/chain.rs): the three-link arm of `examples/` through
// `model!`, the four- and six-link chains as `liectl emit` writes them.
#[allow(dead_code)]
mod emitted4 {
    include!(concat!(env!("OUT_DIR"), "/chain4_emitted.rs"));
}
#[allow(dead_code)]
mod emitted6 {
    include!(concat!(env!("OUT_DIR"), "/chain6_emitted.rs"));
}

/// The state the CasADi comparison times too (`docs/comparison.md`): link i at
/// q_i = 0.3 - 0.1 i with rate 0.2, its rotor 0.01 ahead and turning at -0.1; r = 0.
fn chain_state<const N: usize>() -> [f64; N] {
    std::array::from_fn(|k| {
        let (block, i, rate) = (k / (N / 2), (k % (N / 2)) / 2, k % 2 == 1);
        match (block, rate) {
            (0, false) => 0.3 - 0.1 * i as f64,
            (0, true) => 0.2,
            (_, false) => 0.3 - 0.1 * i as f64 + 0.01,
            (_, true) => -0.1,
        }
    })
}

fn bench_chain<C: Controller<f64, N, M, R>, const N: usize, const M: usize, const R: usize>(
    bencher: divan::Bencher,
    mut c: C,
) {
    let (x, r) = (chain_state::<N>(), [0.0; R]);
    bencher.bench_local(|| c.step(black_box(&x), black_box(&r), black_box(1e-3)));
}

#[divan::bench]
fn chain3_fl(bencher: divan::Bencher) {
    use liectl_tests::three_link_flexible_arm as arm;
    bench_chain(bencher, arm::Fl::new(arm::Params::default()));
}

#[divan::bench]
fn chain4_fl(bencher: divan::Bencher) {
    use emitted4::chain4 as arm;
    bench_chain(bencher, arm::Fl::new(arm::Params::default()));
}

#[divan::bench]
fn chain6_fl(bencher: divan::Bencher) {
    use emitted6::chain6 as arm;
    bench_chain(bencher, arm::Fl::new(arm::Params::default()));
}
