//! Gains that fit the sample time: a feedback-linearizing block whose poles are fast for
//! the loop's sample time gets a warning at the block.
//!
//! The discrete loop holds each input for a sample `dt`, a delay of about dt / 2; a
//! continuous design stays what it says while its fastest pole p keeps |p| dt small. The
//! rule here: a pole beyond a tenth of the Nyquist rate, |p| > 0.1 pi / dt, is too fast
//! (a rule of thumb, on the safe side: with ideal sensing a double integrator's FL still
//! tracks at a few times that; with encoders the fast gains amplify their quantization).

use super::{Controller, Law};
use crate::diag::Diagnostic;

/// The fraction of the Nyquist rate (pi / dt) a pole may reach.
pub const NYQUIST_FRACTION: f64 = 0.1;

impl Controller {
    /// The fastest pole (its magnitude, rad/s) of a feedback-linearizing block's
    /// polynomials, over its outputs; None for other laws.
    pub fn fastest_pole(&self) -> Option<f64> {
        let Law::Fl(law) = &self.law else { return None };
        let magnitudes = law.poly.iter().filter_map(|p| p.roots()).flatten().map(|(re, im)| re.hypot(im));
        magnitudes.fold(None, |best: Option<f64>, m| Some(best.map_or(m, |b| b.max(m))))
    }

    /// A warning where the block's poles are too fast for a loop sampled every `dt` s.
    pub fn sample_time_warning(&self, dt: f64) -> Option<Diagnostic> {
        let fastest = self.fastest_pole()?;
        let limit = NYQUIST_FRACTION * std::f64::consts::PI / dt;
        if !(fastest > limit) {
            return None;
        }
        // warning: the poles of `fl` reach 800 rad/s, too fast for a 1 ms sample time
        Some(
            Diagnostic::warning(format!(
                "the poles of `{}` reach {} rad/s, too fast for the {} s sample time",
                self.name,
                crate::zero_dynamics::short(fastest),
                crate::zero_dynamics::short(dt)
            ))
            .at(self.span, "designed in continuous time")
            .note(format!(
                "beyond a tenth of the Nyquist rate, 0.1 pi / dt = {} rad/s, the sampled loop departs from the design: the input's hold lags it by |p| dt / 2 = {} rad at its fastest pole, and the gains that fast amplify the sensors' quantization",
                crate::zero_dynamics::short(limit),
                crate::zero_dynamics::short(fastest * dt / 2.0)
            ))
            .help(format!(
                "slow the poles below {} rad/s, or sample faster than {} s",
                crate::zero_dynamics::short(limit),
                crate::zero_dynamics::short(NYQUIST_FRACTION * std::f64::consts::PI / fastest)
            )),
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::source::SourceFile;

    fn controller(poly: &str) -> crate::synth::Controller {
        let text = format!(
            "model m\nstate x, v\ninput u\nder(x) = v\nder(v) = u\noutput y = x\ncontroller fl : fl {{ poly = {poly} }}\n"
        );
        let file = SourceFile::new("m.lie", text);
        let analyzed = crate::analyze(&file, &Default::default()).expect("valid");
        analyzed.controllers[0].clone()
    }

    #[test]
    fn poles_beyond_a_tenth_of_the_nyquist_rate_are_flagged() {
        let slow = controller("(s + 20)^2");
        assert!((slow.fastest_pole().unwrap() - 20.0).abs() < 1e-9);
        assert!(slow.sample_time_warning(1e-3).is_none());
        let fast = controller("s^2 + 2*0.7*400*s + 400^2");
        assert!((fast.fastest_pole().unwrap() - 400.0).abs() < 1e-6);
        let warning = fast.sample_time_warning(1e-3).expect("400 rad/s at 1 ms");
        assert_eq!(warning.message, "the poles of `fl` reach 400 rad/s, too fast for the 0.001 s sample time");
        // The same poles at 10 kHz are fine.
        assert!(fast.sample_time_warning(1e-4).is_none());
    }
}
