//! A plant integrated in native code: the [`Dynamics`] trait, which a `model!` module's
//! `Plant` implements, and classic RK4 over it.
//!
//! One step of length `h` from `t`, the input `u` held and the disturbances `d(time)` read
//! at each stage time:
//!
//! ```text
//! k1 = F(t,       x)
//! k2 = F(t + h/2, x + h/2 k1)
//! k3 = F(t + h/2, x + h/2 k2)
//! k4 = F(t + h,   x + h k3)
//! x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```
//!
//! with F(t, x) = f(x, d(t)) + g(x, d(t)) u. Invariant: in `f64` these are the operations,
//! in this order, of the simulator's interpreted plant (`liectl_targets::sim::Plant`), and
//! a generated `derivative` runs the same program as its tape, so a native plant and the
//! interpreted one compute the same bits.

use crate::real::Real;

/// x' = f(x, d) + g(x, d) u of a plant with `N` states, `M` inputs and `D` disturbances.
pub trait Dynamics<T: Real, const N: usize, const M: usize, const D: usize> {
    /// The state's rate at `x` under input `u` and disturbances `d`.
    fn derivative(&self, x: &[T; N], u: &[T; M], d: &[T; D]) -> [T; N];

    /// One classic RK4 step of length `h` from time `t` (see the module doc).
    #[inline]
    fn rk4_step(&self, t: T, h: T, x: &mut [T; N], u: &[T; M], mut d: impl FnMut(T) -> [T; D])
    where
        Self: Sized,
    {
        let half = T::from_f64(0.5) * h;
        let two = T::from_f64(2.0);
        let stage = |k: &[T; N], scale: T| -> [T; N] { core::array::from_fn(|i| x[i] + scale * k[i]) };
        let k1 = self.derivative(x, u, &d(t));
        let mid = d(t + half);
        let k2 = self.derivative(&stage(&k1, half), u, &mid);
        let k3 = self.derivative(&stage(&k2, half), u, &mid);
        let k4 = self.derivative(&stage(&k3, h), u, &d(t + h));
        let sixth = h / T::from_f64(6.0);
        for i in 0..N {
            x[i] += sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
        }
    }

    /// `substeps` RK4 steps covering `[t, t + dt]`, `u` held (a zero-order hold over one
    /// control sample); step `i` starts at `t + i dt / substeps`.
    #[inline]
    fn advance(&self, t: T, dt: T, substeps: usize, x: &mut [T; N], u: &[T; M], mut d: impl FnMut(T) -> [T; D])
    where
        Self: Sized,
    {
        let substeps = substeps.max(1);
        let h = dt / T::from_f64(substeps as f64);
        for i in 0..substeps {
            self.rk4_step(t + T::from_f64(i as f64) * h, h, x, u, &mut d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x' = -a x + u: RK4's one-step factor for a linear system is the exponential's
    /// Taylor polynomial to fourth order.
    struct Decay {
        a: f64,
    }

    impl Dynamics<f64, 1, 1, 0> for Decay {
        fn derivative(&self, x: &[f64; 1], u: &[f64; 1], _: &[f64; 0]) -> [f64; 1] {
            [-self.a * x[0] + u[0]]
        }
    }

    #[test]
    fn a_step_is_the_fourth_order_taylor_factor() {
        let plant = Decay { a: 3.0 };
        let (h, x0) = (0.1, 2.0);
        let mut x = [x0];
        plant.rk4_step(0.0, h, &mut x, &[0.0], |_| []);
        let z: f64 = -plant.a * h;
        let factor = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((x[0] - x0 * factor).abs() < 1e-15, "{} vs {}", x[0], x0 * factor);
    }

    /// x' = d(t) with d = cos: the disturbances are read at t, t + h/2 (for k2 and k3) and
    /// t + h, so one step is Simpson's rule on cos, and `advance` covers [t, t + dt].
    struct Driven;

    impl Dynamics<f64, 1, 0, 1> for Driven {
        fn derivative(&self, _: &[f64; 1], _: &[f64; 0], d: &[f64; 1]) -> [f64; 1] {
            [d[0]]
        }
    }

    #[test]
    fn disturbances_are_read_at_the_stage_times() {
        let (t, h) = (0.3, 0.2);
        let mut x = [0.0];
        let mut times = [0.0; 3];
        let mut calls = 0;
        Driven.rk4_step(t, h, &mut x, &[], |time: f64| {
            times[calls] = time;
            calls += 1;
            [libm::cos(time)]
        });
        assert_eq!((calls, times), (3, [t, t + 0.5 * h, t + h]));
        let simpson = h / 6.0 * (libm::cos(t) + 4.0 * libm::cos(t + h / 2.0) + libm::cos(t + h));
        assert!((x[0] - simpson).abs() < 1e-15);
        let mut x = [0.0];
        Driven.advance(1.0, 0.5, 50, &mut x, &[], |time: f64| [libm::cos(time)]);
        let exact = libm::sin(1.5) - libm::sin(1.0);
        assert!((x[0] - exact).abs() < 1e-12, "{} vs {exact}", x[0]);
    }
}
