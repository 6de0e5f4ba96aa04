//! What a run records, the simulator's and the rig's alike: one entry per sample of the
//! time, each output's reference and value, each input, each state and the running ISI
//! ([`Recorder`]), and the figures kept as it goes ([`Figures`]: each output's ISI (eq. 20)
//! and largest |y - y*|, each input's peak |u|).

use liectl_runtime::{Isi, Status};

/// The columns of a run, reserved before it starts, and its figures.
#[derive(Clone, Debug)]
pub struct Recorder {
    pub time: Vec<f64>,
    /// `references[i]` is output `i`'s `y*`; `outputs[i]` its `y`.
    pub references: Vec<Vec<f64>>,
    pub outputs: Vec<Vec<f64>>,
    pub inputs: Vec<Vec<f64>>,
    pub states: Vec<Vec<f64>>,
    /// The running ISI, summed over the outputs.
    pub isi: Vec<f64>,
    pub figures: Figures,
}

impl Recorder {
    /// Room for `rows` samples of `outputs` outputs, `inputs` inputs and `states` states.
    pub fn new(outputs: usize, inputs: usize, states: usize, rows: usize) -> Recorder {
        let column = || Vec::with_capacity(rows);
        let columns = |n: usize| (0..n).map(|_| column()).collect();
        Recorder {
            time: column(),
            references: columns(outputs),
            outputs: columns(outputs),
            inputs: columns(inputs),
            states: columns(states),
            isi: column(),
            figures: Figures::new(outputs, inputs),
        }
    }

    /// One sample at `t`, `dt` after the previous: the outputs `y` against `y_ref`, the
    /// inputs `u`, the state `x`. Returns the ISI's flags.
    pub fn record(&mut self, t: f64, y: &[f64], y_ref: &[f64], u: &[f64], x: &[f64], dt: f64) -> Status {
        let (isi, status) = self.figures.record(y, y_ref, u, dt);
        self.time.push(t);
        for ((refs, ys), (&yi, &ri)) in self.references.iter_mut().zip(&mut self.outputs).zip(y.iter().zip(y_ref)) {
            refs.push(ri);
            ys.push(yi);
        }
        for (column, &v) in self.inputs.iter_mut().zip(u) {
            column.push(v);
        }
        for (column, &v) in self.states.iter_mut().zip(x) {
            column.push(v);
        }
        self.isi.push(isi);
        status
    }
}

/// The running figures of one run.
#[derive(Clone, Debug)]
pub struct Figures {
    isi: Vec<Isi<f64>>,
    max_error: Vec<f64>,
    peak: Vec<f64>,
}

impl Figures {
    /// None yet, for `outputs` outputs and `inputs` inputs.
    pub fn new(outputs: usize, inputs: usize) -> Figures {
        Figures { isi: vec![Isi::new(); outputs], max_error: vec![0.0; outputs], peak: vec![0.0; inputs] }
    }

    /// Takes in one sample, `dt` after the previous: output `i` is `y[i]` against
    /// `y_ref[i]`, the inputs applied are `u`. Returns the ISI so far summed over the
    /// outputs, and its flags.
    pub fn record(&mut self, y: &[f64], y_ref: &[f64], u: &[f64], dt: f64) -> (f64, Status) {
        let mut total = 0.0;
        let mut status = Status::empty();
        for (i, (&y, &y_ref)) in y.iter().zip(y_ref).enumerate() {
            let (value, s) = self.isi[i].update(y, y_ref, dt);
            status |= s;
            total += value;
            self.max_error[i] = self.max_error[i].max((y - y_ref).abs());
        }
        for (peak, &u) in self.peak.iter_mut().zip(u) {
            *peak = peak.max(u.abs());
        }
        (total, status)
    }

    /// Output `i`'s ISI.
    pub fn isi(&self, i: usize) -> f64 {
        self.isi[i].value()
    }

    /// Output `i`'s largest |y - y*|.
    pub fn max_error(&self, i: usize) -> f64 {
        self.max_error[i]
    }

    /// Input `j`'s largest |u|.
    pub fn peak(&self, j: usize) -> f64 {
        self.peak[j]
    }

    /// The ISI summed over the outputs, the largest error and the largest input over all.
    pub fn totals(&self) -> (f64, f64, f64) {
        let isi = (0..self.isi.len()).map(|i| self.isi(i)).sum();
        (isi, self.max_error.iter().copied().fold(0.0, f64::max), self.peak.iter().copied().fold(0.0, f64::max))
    }
}

/// Each output's `y*` in the loop's reference vector (`y_i*` and its `r_i` derivatives,
/// output after output), written into `y_ref`.
pub fn output_references(reference: &[f64], relative_degrees: &[usize], y_ref: &mut [f64]) {
    let mut offset = 0;
    for (slot, &degree) in y_ref.iter_mut().zip(relative_degrees) {
        *slot = reference[offset];
        offset += degree + 1;
    }
}
