//! Operations per step of the MIMO FL laws, the emitted program and the runtime's half:
//! the runtime's functions run on a float that counts what it does (every `+ - * /`,
//! negation, comparison, `abs`, `min`/`max`, finiteness test and call is one operation,
//! as every instruction of the emitted program is one). The figures are
//! `docs/performance.md`'s; `cargo test -p liectl-tests --test op_counts -- --nocapture`
//! prints them.

mod common;

use liectl_runtime::Real;
use liectl_runtime::control::{Decoupling, Gains, InternalStates, Limits, StepValues, all_finite, finish};
use liectl_tests::chain::{self, Form};
use std::cell::Cell;
use std::cmp::Ordering;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

thread_local! {
    static OPERATIONS: Cell<u64> = const { Cell::new(0) };
}

fn tick() {
    OPERATIONS.with(|c| c.set(c.get() + 1));
}

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = OPERATIONS.with(Cell::get);
    let r = f();
    (r, OPERATIONS.with(Cell::get) - before)
}

/// An f64 that counts its operations.
#[derive(Clone, Copy, Debug, Default)]
struct C(f64);

macro_rules! binary {
    ($trait:ident, $f:ident, $assign:ident, $fa:ident, $op:tt) => {
        impl $trait for C {
            type Output = C;
            fn $f(self, o: C) -> C {
                tick();
                C(self.0 $op o.0)
            }
        }
        impl $assign for C {
            fn $fa(&mut self, o: C) {
                *self = *self $op o;
            }
        }
    };
}
binary!(Add, add, AddAssign, add_assign, +);
binary!(Sub, sub, SubAssign, sub_assign, -);
binary!(Mul, mul, MulAssign, mul_assign, *);
binary!(Div, div, DivAssign, div_assign, /);

impl Neg for C {
    type Output = C;
    fn neg(self) -> C {
        tick();
        C(-self.0)
    }
}

impl PartialEq for C {
    fn eq(&self, o: &C) -> bool {
        tick();
        self.0 == o.0
    }
}

impl PartialOrd for C {
    fn partial_cmp(&self, o: &C) -> Option<Ordering> {
        tick();
        self.0.partial_cmp(&o.0)
    }
}

/// One operation for a call of `f`.
fn call(f: impl Fn(f64) -> f64, x: C) -> C {
    tick();
    C(f(x.0))
}

impl Real for C {
    const ZERO: C = C(0.0);
    const ONE: C = C(1.0);
    const EPSILON: C = C(f64::EPSILON);
    const MIN_POSITIVE: C = C(f64::MIN_POSITIVE);
    const INFINITY: C = C(f64::INFINITY);
    const NAN: C = C(f64::NAN);
    fn from_f64(x: f64) -> C {
        C(x)
    }
    fn to_f64(self) -> f64 {
        self.0
    }
    fn sin(self) -> C {
        call(f64::sin, self)
    }
    fn cos(self) -> C {
        call(f64::cos, self)
    }
    fn sin_cos(self) -> (C, C) {
        (self.sin(), self.cos())
    }
    fn tan(self) -> C {
        call(f64::tan, self)
    }
    fn exp(self) -> C {
        call(f64::exp, self)
    }
    fn exp_m1(self) -> C {
        call(f64::exp_m1, self)
    }
    fn ln(self) -> C {
        call(f64::ln, self)
    }
    fn sqrt(self) -> C {
        call(f64::sqrt, self)
    }
    fn sinh(self) -> C {
        call(f64::sinh, self)
    }
    fn cosh(self) -> C {
        call(f64::cosh, self)
    }
    fn tanh(self) -> C {
        call(f64::tanh, self)
    }
    fn atan(self) -> C {
        call(f64::atan, self)
    }
    fn abs(self) -> C {
        call(f64::abs, self)
    }
    fn powi(self, n: i32) -> C {
        call(|x| x.powi(n), self)
    }
    fn powf(self, e: C) -> C {
        tick();
        C(self.0.powf(e.0))
    }
    fn signum(self) -> C {
        call(f64::signum, self)
    }
    fn is_finite(self) -> bool {
        tick();
        self.0.is_finite()
    }
    fn is_nan(self) -> bool {
        tick();
        self.0.is_nan()
    }
    fn min(self, o: C) -> C {
        tick();
        C(self.0.min(o.0))
    }
    fn max(self, o: C) -> C {
        tick();
        C(self.0.max(o.0))
    }
}

/// The runtime's half of one FL step of an M-output model at A (or A^-1 where
/// `inverse`), with the numerators `n`, the state and reference checked as the step
/// checks them: all_finite(x), all_finite(r), dt.is_finite(), then the runtime's `finish`.
fn runtime_part<const M: usize>(a: &[Vec<f64>], n: &[f64], inverse: bool, states: usize, refs: usize) -> u64 {
    let a: [[C; M]; M] = std::array::from_fn(|i| std::array::from_fn(|j| C(a[i][j])));
    let n: [C; M] = std::array::from_fn(|i| C(n[i]));
    let (x, r) = (vec![C(0.1); states], vec![C(0.1); refs]);
    let limits = [Limits { lo: C(-1e6), hi: C(1e6) }; M];
    let decoupling = if inverse { Decoupling::Inverse(a) } else { Decoupling::Matrix(a) };
    let (out, ops) = counted(|| {
        let checked = all_finite(&x) && all_finite(&r) && C(1e-3).is_finite();
        let values = StepValues { sigma: [C(0.0); M], numerator: n, decoupling, e0: [C(0.0); M] };
        let mut state = InternalStates::default();
        (checked, finish(&Gains::Fl { integral: None }, values, &mut state, C(1e-9), C(1e-3), limits))
    });
    assert!(out.0 && out.1.status.is_empty(), "{:?}", out.1.status);
    ops
}

/// (emitted operations per step, the runtime's half) of the `fl` law of `compiled`, at
/// a state near the horizontal.
fn fl_step(compiled: &liectl_dsl::Compiled) -> (usize, u64) {
    let analysis = &compiled.analyzed.analysis;
    let m = analysis.relative_degree.len();
    let model = &compiled.analyzed.model;
    let fl = compiled.ir.controllers.iter().find(|c| c.controller.name == "fl").expect("an fl block");
    let fixed = model.fixed_symbols();
    let emitted = fl.program.varying_operation_count(|s| fixed.contains(&s));
    // A (or A^-1) and b at the state: the lie program's values.
    let mut values = model.default_symbol_values();
    for (k, s) in model.states.iter().enumerate() {
        values[s.symbol.0 as usize] = if k % 2 == 0 { 0.3 - 0.05 * k as f64 } else { 0.2 };
    }
    let lie = compiled.ir.lie.eval(&values);
    let ref_len = compiled.ir.ref_len;
    let a: Vec<Vec<f64>> = (0..m).map(|i| lie[ref_len + m * i..ref_len + m * (i + 1)].to_vec()).collect();
    let a = if fl.inverse { invert(&a) } else { a };
    let n: Vec<f64> = (0..m).map(|i| -lie[5 * i + 4]).collect();
    let states = model.states.len();
    let runtime = match m {
        2 => runtime_part::<2>(&a, &n, fl.inverse, states, ref_len),
        3 => runtime_part::<3>(&a, &n, fl.inverse, states, ref_len),
        4 => runtime_part::<4>(&a, &n, fl.inverse, states, ref_len),
        5 => runtime_part::<5>(&a, &n, fl.inverse, states, ref_len),
        6 => runtime_part::<6>(&a, &n, fl.inverse, states, ref_len),
        _ => unreachable!("the family has 2 to 6 outputs here"),
    };
    (emitted, runtime)
}

/// A^-1 by Gauss-Jordan (only to feed a closed-form step its inverse's values).
fn invert(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = a.len();
    let mut w: Vec<Vec<f64>> = a
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = r.clone();
            row.extend((0..m).map(|j| if i == j { 1.0 } else { 0.0 }));
            row
        })
        .collect();
    for k in 0..m {
        let p = (k..m).max_by(|&i, &j| w[i][k].abs().total_cmp(&w[j][k].abs())).unwrap();
        w.swap(k, p);
        let d = w[k][k];
        w[k].iter_mut().for_each(|v| *v /= d);
        for i in 0..m {
            if i != k {
                let f = w[i][k];
                let pivot = w[k].clone();
                w[i].iter_mut().zip(pivot).for_each(|(v, p)| *v -= f * p);
            }
        }
    }
    w.into_iter().map(|r| r[m..].to_vec()).collect()
}

#[test]
fn operations_per_step_of_the_family() {
    eprintln!("N  emitted  runtime  (per FL step)");
    for n in 2..=6 {
        let name = format!("chain{n}");
        let file = liectl_dsl::source::SourceFile::new(&name, chain::model(n, Form::Explicit, &name));
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        let (emitted, runtime) = fl_step(&compiled);
        eprintln!("{n}  {emitted:7}  {runtime:7}");
        // The runtime's half: up to 3x3 the closed form (cofactors, one division, the
        // condition from the norms), beyond the LU with reciprocal pivots, then A^-1 n
        // and the saturation; the input checks are 2 operations per value.
        let m = n as u64;
        let checks = 2 * (4 * m + 5 * m) + 1;
        assert!(runtime <= checks + 2 * m * m * m + 12 * m * m + 16 * m, "N = {n}: {runtime}");
    }
}
