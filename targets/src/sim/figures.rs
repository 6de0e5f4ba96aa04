//! The figures of a run, kept as it goes, by the simulator and the rig alike: each
//! output's ISI (eq. 20) and largest |y - y*|, each input's peak |u|.

use liectl_runtime::{Isi, Status};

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
