//! Zero heap allocations in every generated step function, counted by a global allocator
//! over 100,000 steps of each controller: the paper's arm and, MIMO, Spong's two-link arm
//! (A(x) inverted at every step) and the two masses (with steps at a singular A(x)).

use liectl_runtime::Controller;
use liectl_tests::flexible_joint as fj;
use liectl_tests::flexible_joint_pendulum as pendulum;
use liectl_tests::three_inputs as three;
use liectl_tests::three_link_flexible_arm as three_link;
use liectl_tests::two_link_flexible_arm as arm;
use liectl_tests::two_masses as masses;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is the
// only addition.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract for `dealloc` is passed on as is.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: the caller's contract for `realloc` is passed on as is.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn run<C: Controller<f64, 4, 1, 5>>(mut c: C) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut x = [0.1, 0.0, -0.05, 0.0];
    let mut sum = 0.0;
    for k in 0..100_000 {
        let t = k as f64 * 1e-3;
        let reference = [t.sin(), t.cos(), -t.sin(), -t.cos(), t.sin()];
        let u = c.step(&x, &reference, 1e-3);
        sum += u[0];
        x[0] += 1e-4 * u[0];
        x[1] = (t * 3.0).sin();
        if k % 1000 == 0 {
            c.reset();
        }
    }
    let status = c.status();
    let telemetry = c.telemetry();
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite() && telemetry.unsaturated.is_finite(), "{status}");
    after - before
}

/// 100,000 steps of a two-input controller along a moving reference, resetting now and
/// then; `x` follows the inputs a little so the law sees changing states (and, for the two
/// masses, x1 crosses the singular line x1 = 1).
fn run_mimo<C: Controller<f64, N, M, R>, const N: usize, const M: usize, const R: usize>(mut c: C) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut x = [0.0; N];
    let mut sum = 0.0;
    let mut flagged = 0;
    for k in 0..100_000 {
        let t = k as f64 * 1e-3;
        let reference: [f64; R] = std::array::from_fn(|i| 0.3 * (t + i as f64).sin());
        let u = c.step(&x, &reference, 1e-3);
        sum += u.iter().sum::<f64>();
        x[0] = 1.0 + 0.5 * (t * 0.7).sin();
        x[1] += 1e-5 * u[0];
        x[2] = 0.2 * (t * 2.0).cos();
        x[N - 1] += 1e-5 * u[M - 1];
        flagged += usize::from(!c.status().is_empty());
        if k % 1000 == 0 {
            c.reset();
        }
    }
    let telemetry = c.telemetry();
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite() && telemetry.unsaturated.is_finite() && flagged < 100_000);
    after - before
}

/// Called from [`no_step_allocates`]: 10,000 samples of the generated plants' RK4 (10
/// substeps each), the paper arm's and the pendulum plant's with its disturbances.
fn no_plant_step_allocates() {
    use liectl_runtime::Dynamics;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let arm = fj::Plant::new(fj::Params::<f64>::default());
    let pendulum = pendulum::Plant::new(pendulum::Params::<f64>::default());
    let (mut x, mut z) = ([0.1, 0.0, -0.05, 0.0], [0.0; 4]);
    for k in 0..10_000 {
        let t = k as f64 * 1e-3;
        let u = [2.0 * (3.0 * t).sin()];
        arm.advance(t, 1e-3, 10, &mut x, &u, |_| []);
        pendulum.advance(t, 1e-3, 10, &mut z, &u, |s: f64| [s.sin(), s.cos(), -s.sin()]);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(x.iter().chain(&z).all(|v| v.is_finite()) && x != [0.1, 0.0, -0.05, 0.0], "{x:?} {z:?}");
    assert_eq!(after - before, 0, "plants");
}

/// Called from [`no_step_allocates`]: the counter is global, so the counted runs must not
/// overlap another test's allocations.
fn no_mimo_step_allocates() {
    let p = arm::Params::<f64>::default();
    assert_eq!(run_mimo(arm::Fl::new(p)), 0, "two-link fl");
    assert_eq!(run_mimo(arm::Ifl::new(p)), 0, "two-link ifl");
    assert_eq!(run_mimo(arm::Sta::new(p)), 0, "two-link sta");
    let p = masses::Params::<f64>::default();
    assert_eq!(run_mimo(masses::Fl::new(p)), 0, "two masses fl");
    assert_eq!(run_mimo(masses::Ifl::new(p)), 0, "two masses ifl");
    assert_eq!(run_mimo(masses::Sta::new(p)), 0, "two masses sta");
    let p = three::Params::<f64>::default();
    assert_eq!(run_mimo(three::Fl::new(p)), 0, "three inputs fl");
    assert_eq!(run_mimo(three::Ifl::new(p)), 0, "three inputs ifl");
    let p = three_link::Params::<f64>::default();
    assert_eq!(run_mimo(three_link::Fl::new(p)), 0, "three-link fl");
    assert_eq!(run_mimo(three_link::Sta::new(p)), 0, "three-link sta");
}

#[test]
fn no_step_allocates() {
    let p = fj::Params::<f64>::default();
    assert_eq!(run(fj::Fl::new(p)), 0, "fl");
    assert_eq!(run(fj::Ifl::new(p)), 0, "ifl");
    assert_eq!(run(fj::Sm::new(p)), 0, "sm");
    assert_eq!(run(fj::Ism::new(p)), 0, "ism");
    assert_eq!(run(fj::Pid::new(p)), 0, "pid");
    no_mimo_step_allocates();
    no_plant_step_allocates();
    // The counter counts: a Vec allocates.
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let v = std::hint::black_box(vec![1u8; 10]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before && v.len() == 10);
}
