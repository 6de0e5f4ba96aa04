//! Lie derivatives by Taylor-mode differentiation of the interpreted vector field: a
//! check that uses none of the symbolic engine's derivatives.
//!
//! Along a solution of x' = F(x) = f(x) + g(x) u (u constant), the output's time
//! derivatives are h^(k) = L_F^k h. With x(t) = sum_k x_k t^k, the ODE gives the
//! coefficients one order at a time, (k + 1) x_(k+1) = [F(x(t))]_k, where F is evaluated
//! on truncated power series (jets) by running the plant's straight-line program with
//! jet arithmetic; then h^(k)(0) = k! [h(x(t))]_k. With relative degree r,
//! L_F^k h = L_f^k h for k < r and L_F^r h = L_f^r h + sum_j u_j L_gj L_f^(r-1) h, so
//! u = 0 gives the L_f^k h and u = e_j the decoupling matrix's column j.

use liectl_dsl::sym::{Func, Op, Operand, Program};

/// The highest order kept (L_f^4 h needs x to order 4).
pub const ORDER: usize = 5;

/// A truncated power series c_0 + c_1 t + ... + c_(ORDER-1) t^(ORDER-1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet(pub [f64; ORDER]);

impl Jet {
    pub fn constant(v: f64) -> Jet {
        let mut c = [0.0; ORDER];
        c[0] = v;
        Jet(c)
    }

    fn map2(self, b: Jet, f: impl Fn(f64, f64) -> f64) -> Jet {
        Jet(std::array::from_fn(|k| f(self.0[k], b.0[k])))
    }

    fn scale(self, s: f64) -> Jet {
        Jet(self.0.map(|v| v * s))
    }

    fn mul(self, b: Jet) -> Jet {
        Jet(std::array::from_fn(|k| (0..=k).map(|i| self.0[i] * b.0[k - i]).sum()))
    }

    /// q = a / b: q_k = (a_k - sum_(i<k) q_i b_(k-i)) / b_0.
    fn div(self, b: Jet) -> Jet {
        let mut q = [0.0; ORDER];
        for k in 0..ORDER {
            let s: f64 = (0..k).map(|i| q[i] * b.0[k - i]).sum();
            q[k] = (self.0[k] - s) / b.0[0];
        }
        Jet(q)
    }

    /// The derivative's coefficients: (d/dt a)_k = (k + 1) a_(k+1).
    fn derivative(self) -> Jet {
        Jet(std::array::from_fn(|k| if k + 1 < ORDER { (k + 1) as f64 * self.0[k + 1] } else { 0.0 }))
    }

    /// y with y' = a' * d (y_0 given): y_k = (1/k) sum_(i<k) (i+1) a_(i+1) d_(k-1-i).
    fn integrate(y0: f64, a: Jet, d: &dyn Fn(&[f64; ORDER], usize) -> f64) -> Jet {
        // d is given as a function of the coefficients of y found so far (for exp, d = y).
        let da = a.derivative();
        let mut y = [0.0; ORDER];
        y[0] = y0;
        for k in 1..ORDER {
            let s: f64 = (0..k).map(|i| da.0[i] * d(&y, k - 1 - i)).sum();
            y[k] = s / k as f64;
        }
        Jet(y)
    }

    fn exp(self) -> Jet {
        Jet::integrate(self.0[0].exp(), self, &|y, i| y[i])
    }

    /// (s, c) = (sin a, cos a): s' = a' c, c' = -a' s, built together.
    fn sin_cos(self) -> (Jet, Jet) {
        let da = self.derivative();
        let (mut s, mut c) = ([0.0; ORDER], [0.0; ORDER]);
        s[0] = self.0[0].sin();
        c[0] = self.0[0].cos();
        for k in 1..ORDER {
            let ds: f64 = (0..k).map(|i| da.0[i] * c[k - 1 - i]).sum();
            let dc: f64 = (0..k).map(|i| da.0[i] * s[k - 1 - i]).sum();
            s[k] = ds / k as f64;
            c[k] = -dc / k as f64;
        }
        (Jet(s), Jet(c))
    }

    fn sinh_cosh(self) -> (Jet, Jet) {
        let (e, f) = (self.exp(), self.scale(-1.0).exp());
        (e.map2(f, |p, q| 0.5 * (p - q)), e.map2(f, |p, q| 0.5 * (p + q)))
    }

    /// ln a: (ln a)' = a'/a.
    fn ln(self) -> Jet {
        let d = self.derivative().div(self);
        let mut y = [0.0; ORDER];
        y[0] = self.0[0].ln();
        for k in 1..ORDER {
            y[k] = d.0[k - 1] / k as f64;
        }
        Jet(y)
    }

    fn powf(self, b: Jet) -> Jet {
        self.ln().mul(b).exp()
    }

    pub fn sqrt(self) -> Jet {
        // y^2 = a: y_k = (a_k - sum_(0<i<k) y_i y_(k-i)) / (2 y_0).
        let mut y = [0.0; ORDER];
        y[0] = self.0[0].sqrt();
        for k in 1..ORDER {
            let s: f64 = (1..k).map(|i| y[i] * y[k - i]).sum();
            y[k] = (self.0[k] - s) / (2.0 * y[0]);
        }
        Jet(y)
    }

    pub fn call(self, f: Func) -> Jet {
        match f {
            Func::Sin => self.sin_cos().0,
            Func::Cos => self.sin_cos().1,
            Func::Tan => {
                let (s, c) = self.sin_cos();
                s.div(c)
            }
            Func::Exp => self.exp(),
            Func::Ln => self.ln(),
            Func::Sinh => self.sinh_cosh().0,
            Func::Cosh => self.sinh_cosh().1,
            Func::Tanh => {
                let (s, c) = self.sinh_cosh();
                s.div(c)
            }
            Func::Atan => {
                // atan' = a' / (1 + a^2)
                let d = self.derivative().div(Jet::constant(1.0).map2(self.mul(self), |p, q| p + q));
                let mut y = [0.0; ORDER];
                y[0] = self.0[0].atan();
                for k in 1..ORDER {
                    y[k] = d.0[k - 1] / k as f64;
                }
                Jet(y)
            }
            // Away from 0, where they have derivatives: |a| = sign(a0) a, sign(a) = sign(a0).
            Func::Abs => self.scale(Func::Sign.eval(self.0[0])),
            Func::Sign => Jet::constant(Func::Sign.eval(self.0[0])),
        }
    }
}

/// Runs `program` on jets: `symbols[i]` is symbol i's jet.
pub fn run(program: &Program, symbols: &[Jet]) -> Vec<Jet> {
    let mut temps: Vec<Jet> = Vec::with_capacity(program.instructions.len());
    let get = |temps: &[Jet], o: Operand| match o {
        Operand::Const(n) => Jet::constant(n.to_f64()),
        Operand::Symbol(s) => symbols[s.0 as usize],
        Operand::Temp(t) => temps[t as usize],
    };
    for op in &program.instructions {
        let v = match *op {
            Op::Add(a, b) => get(&temps, a).map2(get(&temps, b), |p, q| p + q),
            Op::Sub(a, b) => get(&temps, a).map2(get(&temps, b), |p, q| p - q),
            Op::Mul(a, b) => get(&temps, a).mul(get(&temps, b)),
            Op::Div(a, b) => get(&temps, a).div(get(&temps, b)),
            Op::Neg(a) => get(&temps, a).scale(-1.0),
            Op::Sqrt(a) => get(&temps, a).sqrt(),
            Op::Powf(a, b) => get(&temps, a).powf(get(&temps, b)),
            Op::Call(f, a) => get(&temps, a).call(f),
        };
        temps.push(v);
    }
    program.outputs.iter().map(|&o| get(&temps, o)).collect()
}

/// h^(k)(0) for k < ORDER of every output of `output`, along x' = `dynamics`(x, u) from
/// the state whose symbol values are `values` (states, inputs and parameters at their
/// ids), the input held at its value there. `states` are the state symbols' ids in order.
pub fn output_derivatives(dynamics: &Program, output: &Program, values: &[f64], states: &[usize]) -> Vec<[f64; ORDER]> {
    let mut symbols: Vec<Jet> = values.iter().map(|&v| Jet::constant(v)).collect();
    for k in 0..ORDER - 1 {
        let rates = run(dynamics, &symbols);
        for (&s, rate) in states.iter().zip(&rates) {
            symbols[s].0[k + 1] = rate.0[k] / (k + 1) as f64;
        }
    }
    let mut factorial = [1.0; ORDER];
    for k in 1..ORDER {
        factorial[k] = factorial[k - 1] * k as f64;
    }
    run(output, &symbols).into_iter().map(|h| std::array::from_fn(|k| h.0[k] * factorial[k])).collect()
}
