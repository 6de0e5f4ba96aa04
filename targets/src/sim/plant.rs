//! The plant: a checked model's dynamics, interpreted, and integrated with classic RK4.
//!
//! `f` (with the disturbance symbols left in) and every column `g_j` are lowered into one
//! straight-line [`Program`](liectl_dsl::sym::Program), so everything they share is computed once per evaluation:
//!
//! ```text
//! outputs = [f_0, ..., f_(n-1), g_0,0, ..., g_0,(n-1), g_1,0, ...]
//! x' = f(x, d) + sum_j g_j(x, d) u_j
//! ```
//!
//! The program is lowered knowing which symbols vary (the states and disturbances), so
//! its products and sums group the parameter-only parts, and runs as a [`Tape`]
//! (register form): that work (`ks/Jb`, the whole of a constant `g`) is done once, in
//! [`Plant::new`]; each evaluation runs the rest, bit for bit what
//! [`Program::eval_into`](liectl_dsl::sym::Program::eval_into) would give on the same program.
//!
//! One step of length `h` from `t` (u held, d evaluated at each stage time):
//!
//! ```text
//! k1 = F(t,       x)
//! k2 = F(t + h/2, x + h/2 k1)
//! k3 = F(t + h/2, x + h/2 k2)
//! k4 = F(t + h,   x + h k3)
//! x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```
//!
//! Invariant: after [`Plant::new`], evaluating and stepping never allocate (the register
//! files and the stage vectors are kept), so the simulator's inner loop runs
//! allocation-free.

use liectl_dsl::ir::PlantProgram;
use liectl_dsl::model::Model;
use liectl_dsl::sym::{Builder, ExprId, SymbolId, Tape};

/// A model's dynamics ready to evaluate and integrate.
#[derive(Clone, Debug)]
pub struct Plant {
    tape: Tape,
    states: usize,
    inputs: usize,
    /// The registers of the states and disturbances, by index in `x` and `d` (a symbol
    /// the dynamics do not read has none).
    state_registers: Vec<(usize, usize)>,
    disturbance_registers: Vec<(usize, usize)>,
    disturbance_count: usize,
    /// The register of each f_i, in state order.
    f_registers: Vec<usize>,
    /// The input terms of x' = f + g u, `(i, register of g_j,i, j)` in the order of i then j,
    /// without the entries of g that are the constant 0 (`f_i + 0 u_j` is `f_i` for every
    /// finite input, and the simulator's inputs are finite: the actuators turn a NaN into
    /// the safe value).
    input_terms: Vec<(usize, usize, usize)>,
    /// The evaluation state of one run (the lockstep code with one lane), and its state
    /// and input as that lane.
    one: Lanes<1>,
    one_x: Vec<[f64; 1]>,
    one_u: Vec<[f64; 1]>,
    /// The outputs' program (h_i for each output), evaluated on the state.
    output_tape: Tape,
    output_registers: Vec<f64>,
    output_state_registers: Vec<(usize, usize)>,
    output_values: Vec<f64>,
    operation_count: usize,
    /// Every symbol's value with the file's parameters, and each parameter's name and
    /// symbol, for [`set_params`](Self::set_params).
    defaults: Vec<f64>,
    params: Vec<(String, SymbolId)>,
}

/// The evaluation state of `L` copies of a plant run in lockstep: the tape's registers,
/// lane by lane within each register (constants and parameters set once, states and
/// disturbances per evaluation), the RK4 stages (`k[s][i][lane]`) and the disturbances
/// (shared by the lanes).
#[derive(Clone, Debug, Default)]
pub struct Lanes<const L: usize> {
    registers: Vec<[f64; L]>,
    k: [Vec<[f64; L]>; 4],
    disturbances: Vec<f64>,
}

impl Plant {
    /// Compiles `model`'s `f` and `g` (and its outputs) with the file's parameter values,
    /// overridden by `params` (name, value); unknown names are the caller's to reject.
    pub fn new(model: &Model, params: &[(String, f64)]) -> Plant {
        let n = model.states.len();
        // Lowered knowing that only the states and disturbances vary (the inputs are not in
        // the program: x' = f + g u is finished here), so the fixed work (`ks/Jb`, the
        // whole of a constant `g`) runs once; the generated `Plant` runs the same program.
        let PlantProgram { program, varying: varying_symbols, input_terms } = liectl_dsl::ir::plant_program(model);
        let state_symbols: Vec<SymbolId> = model.states.iter().map(|s| s.symbol).collect();
        let disturbance_symbols: Vec<SymbolId> = model.disturbances.iter().map(|d| d.symbol).collect();
        let outputs: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
        let output_program = {
            let mut builder = Builder::with_fixed(&model.exprs, varying_symbols.clone());
            let roots = outputs.iter().map(|&r| builder.lower(r)).collect();
            builder.finish(roots)
        };
        let varying = |s: SymbolId| varying_symbols.contains(&s);
        let tape = Tape::with_invariant(&program, |s| !varying(s));
        let output_tape = Tape::with_invariant(&output_program, |s| !varying(s));
        let registers_of = |tape: &Tape, symbols: &[SymbolId]| -> Vec<(usize, usize)> {
            symbols.iter().enumerate().filter_map(|(i, &s)| Some((i, tape.symbol_register(s)?))).collect()
        };
        let out = tape.output_registers();
        let input_terms = input_terms.iter().map(|&(i, j)| (i, out[n + n * j + i] as usize, j)).collect();
        let mut plant = Plant {
            states: n,
            inputs: model.inputs.len(),
            state_registers: registers_of(&tape, &state_symbols),
            disturbance_registers: registers_of(&tape, &disturbance_symbols),
            disturbance_count: disturbance_symbols.len(),
            f_registers: out[..n].iter().map(|&r| r as usize).collect(),
            input_terms,
            one: Lanes {
                registers: Vec::new(),
                k: std::array::from_fn(|_| vec![[0.0]; n]),
                disturbances: vec![0.0; disturbance_symbols.len()],
            },
            one_x: Vec::with_capacity(n),
            one_u: Vec::with_capacity(model.inputs.len()),
            output_registers: Vec::new(),
            output_state_registers: registers_of(&output_tape, &state_symbols),
            output_values: vec![0.0; outputs.len()],
            operation_count: program.operation_count(),
            tape,
            output_tape,
            defaults: model.default_symbol_values(),
            params: model.params.iter().map(|p| (p.name.clone(), p.symbol)).collect(),
        };
        plant.set_params(params);
        plant
    }

    /// The file's parameter values, overridden by `params` (name, value; a name the model
    /// does not have is ignored: [`param_names`](Self::param_names) lists those it has),
    /// and the parameter-only work done again.
    pub fn set_params(&mut self, params: &[(String, f64)]) {
        let mut symbols = self.defaults.clone();
        for (name, value) in params {
            if let Some((_, s)) = self.params.iter().find(|(n, _)| n == name) {
                symbols[s.0 as usize] = *value;
            }
        }
        let start = |tape: &Tape| {
            // Parameters in place, then the parameter-only work, once.
            let mut r = tape.registers();
            tape.set_symbols(&mut r, &symbols);
            tape.run_invariant(&mut r);
            r
        };
        self.one.registers = Tape::lanes(&start(&self.tape));
        self.output_registers = start(&self.output_tape);
    }

    /// The plant's parameters, in file order.
    pub fn param_names(&self) -> impl Iterator<Item = &str> {
        self.params.iter().map(|(n, _)| n.as_str())
    }

    /// Parameter `name`'s value in the file.
    pub fn file_value(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|(n, _)| n == name).map(|(_, s)| self.defaults[s.0 as usize])
    }

    /// The number of states.
    pub fn states(&self) -> usize {
        self.states
    }

    /// The number of inputs.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The number of operations one evaluation of `f` and `g` costs, before the
    /// parameter-only ones are set apart.
    pub fn operation_count(&self) -> usize {
        self.operation_count
    }

    /// The number of operations each evaluation runs (the rest depend only on the
    /// parameters and ran once).
    pub fn operations_per_evaluation(&self) -> usize {
        self.tape.varying_count()
    }

    /// `dx = f(x, d) + sum_j g_j(x, d) u_j`, in model order.
    pub fn derivative(&mut self, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let (mut one, xs, us) = self.load_one(x, u);
        self.stage_derivative_lanes(&mut one.registers, &xs, None, &us, d, &mut one.k[0]);
        for (out, &[v]) in dx.iter_mut().zip(&one.k[0]) {
            *out = v;
        }
        self.store_one(one, xs, us, None);
    }

    /// One classic RK4 step of length `h` from time `t`, with `u` held constant and the
    /// disturbances written by `disturbance(time, d)` at each stage time.
    pub fn rk4_step(
        &mut self,
        t: f64,
        h: f64,
        x: &mut [f64],
        u: &[f64],
        disturbance: &mut impl FnMut(f64, &mut [f64]),
    ) {
        let (mut one, mut xs, us) = self.load_one(x, u);
        self.rk4_step_lanes(&mut one, t, h, &mut xs, &us, disturbance);
        self.store_one(one, xs, us, Some(x));
    }

    /// `substeps` RK4 steps covering `[t, t + dt]`: one control sample with the input held
    /// (zero-order hold). Step `i` starts at `t + i dt / substeps`.
    pub fn advance(
        &mut self,
        t: f64,
        dt: f64,
        substeps: usize,
        x: &mut [f64],
        u: &[f64],
        disturbance: &mut impl FnMut(f64, &mut [f64]),
    ) {
        let (mut one, mut xs, us) = self.load_one(x, u);
        self.advance_lanes(&mut one, t, dt, substeps, &mut xs, &us, disturbance);
        self.store_one(one, xs, us, Some(x));
    }

    /// The one-run state, with `x` and `u` as its lane (taken out of the plant, so that the
    /// lockstep code can borrow the plant beside it; nothing is allocated).
    fn load_one(&mut self, x: &[f64], u: &[f64]) -> (Lanes<1>, Vec<[f64; 1]>, Vec<[f64; 1]>) {
        let (mut xs, mut us) = (std::mem::take(&mut self.one_x), std::mem::take(&mut self.one_u));
        xs.clear();
        xs.extend(x.iter().map(|&v| [v]));
        us.clear();
        us.extend(u.iter().map(|&v| [v]));
        (std::mem::take(&mut self.one), xs, us)
    }

    /// Puts back what [`load_one`](Self::load_one) took, the lane's state into `x`.
    fn store_one(&mut self, one: Lanes<1>, xs: Vec<[f64; 1]>, us: Vec<[f64; 1]>, x: Option<&mut [f64]>) {
        if let Some(x) = x {
            for (out, &[v]) in x.iter_mut().zip(&xs) {
                *out = v;
            }
        }
        (self.one, self.one_x, self.one_u) = (one, xs, us);
    }

    /// The evaluation state of `L` runs in lockstep on these plants (one model's, each
    /// with its own parameters), lane `l` `plants[l]`'s; lanes past the plants given
    /// repeat the last one. Integrated by [`advance_lanes`](Self::advance_lanes).
    ///
    /// Panics if a plant is not laid out as the first one (another model's tape).
    pub fn lanes_of<const L: usize>(plants: &[&Plant]) -> Lanes<L> {
        let first = plants[0];
        for p in plants {
            let same = p.one.registers.len() == first.one.registers.len()
                && p.tape.varying_count() == first.tape.varying_count()
                && p.f_registers == first.f_registers
                && p.input_terms == first.input_terms;
            assert!(same, "plants of different models in lockstep");
        }
        let registers = (0..first.one.registers.len())
            .map(|r| std::array::from_fn(|l| plants[l.min(plants.len() - 1)].one.registers[r][0]))
            .collect();
        Lanes {
            registers,
            k: std::array::from_fn(|_| vec![[0.0; L]; first.states]),
            disturbances: vec![0.0; first.disturbance_count],
        }
    }

    /// Its numbers of states, inputs and disturbances.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.states, self.inputs, self.disturbance_count)
    }

    /// The derivative at the RK4 stage state `x + scale k` (`x` for `None`) on every lane
    /// (`x[i][lane]`, the disturbances `d` shared), written straight into the tape's state
    /// registers: the same sums as forming the stage vector first, without the copy.
    #[inline(always)]
    fn stage_derivative_lanes<const L: usize>(
        &self,
        r: &mut [[f64; L]],
        x: &[[f64; L]],
        step: Option<(f64, &[[f64; L]])>,
        u: &[[f64; L]],
        d: &[f64],
        dx: &mut [[f64; L]],
    ) {
        match step {
            None => {
                for &(i, reg) in &self.state_registers {
                    r[reg] = x[i];
                }
            }
            Some((scale, k)) => {
                for &(i, reg) in &self.state_registers {
                    for l in 0..L {
                        r[reg][l] = x[i][l] + scale * k[i][l];
                    }
                }
            }
        }
        for &(i, reg) in &self.disturbance_registers {
            r[reg] = [d[i]; L];
        }
        self.tape.run_lanes(r);
        for (out, &f) in dx.iter_mut().zip(&self.f_registers) {
            *out = r[f];
        }
        for &(i, g, j) in &self.input_terms {
            let (g, uj, out) = (r[g], u[j], &mut dx[i]);
            for l in 0..L {
                out[l] += g[l] * uj[l];
            }
        }
    }

    /// [`advance`](Self::advance) on `L` runs at once (`x[i][lane]`, `u[j][lane]`), the
    /// disturbances evaluated once per stage time for all of them: each lane's state
    /// ends, bit for bit, where one run of its own would.
    #[allow(clippy::too_many_arguments)]
    pub fn advance_lanes<const L: usize>(
        &self,
        lanes: &mut Lanes<L>,
        t: f64,
        dt: f64,
        substeps: usize,
        x: &mut [[f64; L]],
        u: &[[f64; L]],
        disturbance: &mut impl FnMut(f64, &mut [f64]),
    ) {
        let substeps = substeps.max(1);
        let h = dt / substeps as f64;
        for i in 0..substeps {
            self.rk4_step_lanes(lanes, t + i as f64 * h, h, x, u, disturbance);
        }
    }

    /// [`rk4_step`](Self::rk4_step) on every lane.
    fn rk4_step_lanes<const L: usize>(
        &self,
        lanes: &mut Lanes<L>,
        t: f64,
        h: f64,
        x: &mut [[f64; L]],
        u: &[[f64; L]],
        disturbance: &mut impl FnMut(f64, &mut [f64]),
    ) {
        let Lanes { registers: r, k: [k1, k2, k3, k4], disturbances: d } = lanes;
        let half = 0.5 * h;
        disturbance(t, d);
        self.stage_derivative_lanes(r, x, None, u, d, k1);
        disturbance(t + half, d);
        self.stage_derivative_lanes(r, x, Some((half, k1)), u, d, k2);
        // Same stage time as k2: the disturbance buffer already holds it.
        self.stage_derivative_lanes(r, x, Some((half, k2)), u, d, k3);
        disturbance(t + h, d);
        self.stage_derivative_lanes(r, x, Some((h, k3)), u, d, k4);
        let sixth = h / 6.0;
        for ((((x, k1), k2), k3), k4) in x.iter_mut().zip(&*k1).zip(&*k2).zip(&*k3).zip(&*k4) {
            for l in 0..L {
                x[l] += sixth * (k1[l] + 2.0 * k2[l] + 2.0 * k3[l] + k4[l]);
            }
        }
    }

    /// The outputs `h_i(x)` in model order (the program reads states and parameters only).
    pub fn outputs(&mut self, x: &[f64]) -> &[f64] {
        let r = &mut self.output_registers;
        for &(i, reg) in &self.output_state_registers {
            r[reg] = x[i];
        }
        self.output_tape.run(r);
        self.output_tape.outputs_into(r, &mut self.output_values);
        &self.output_values
    }
}
