//! Gains that fit the sample time, checked where a scenario gives one (`liectl sim`,
//! `liectl sweep`); each a warning at the block.
//!
//! - Feedback linearization: the discrete loop holds each input for a sample `dt`, a
//!   delay of about dt / 2; a continuous design stays what it says while its fastest pole
//!   p keeps |p| dt small. The rule here: a pole beyond a tenth of the Nyquist rate,
//!   |p| > 0.1 pi / dt, is too fast (a rule of thumb, on the safe side: with ideal sensing
//!   a double integrator's FL still tracks at a few times that; with encoders the fast
//!   gains amplify their quantization).
//! - Super-twisting: sampled, the sliding variable settles to a limit cycle of O(W dt^2)
//!   and the twisting control to one of O(W dt) (Levant's accuracy of the discrete
//!   algorithm). The amplitude is found by running the sampled loop itself,
//!   σ_(k+1) = σ_k + dt v_k with v_k = -a sqrt|σ_k| sign σ_k + ν_k and ν_(k+1) = ν_k - W dt sign σ_k
//!   (what the nominal closed loop does between samples, the law held), in units where
//!   it depends on a / sqrt(W) alone; divided by |L_g L_f^(r-1) h| at the operating point
//!   it is the input's chattering, compared with the input's declared range.

use super::Controller;
use super::poly::Poly;
use super::sta::Sta;
use crate::diag::Diagnostic;
use crate::lie::Analysis;
use crate::model::Model;
use crate::zero_dynamics::short;

/// The fraction of the Nyquist rate (pi / dt) a pole may reach.
pub const NYQUIST_FRACTION: f64 = 0.1;

/// The fraction of an input's range its chattering may take before a warning.
pub const CHATTER_FRACTION: f64 = 0.1;

/// The fraction of the range the suggested gains keep the chattering within.
pub const CHATTER_TARGET: f64 = 0.05;

/// a / sqrt(W) of the suggested gains: Levant's ratio (a = 1.5 sqrt(C) for W = 1.1 C),
/// near the least chattering of the sampled loop.
const LEVANT_RATIO: f64 = 1.5;

impl Controller {
    /// A warning where the block's gains do not fit a loop sampled every `dt` s, for this
    /// model and its analysis (each kind's own check; none for the PID).
    pub fn sample_time_warning(&self, model: &Model, analysis: &Analysis, dt: f64) -> Option<Diagnostic> {
        self.law.kind().sample_time_warning(self, model, analysis, dt)
    }
}

/// The fastest pole (its magnitude, rad/s) of these polynomials.
pub fn fastest_pole(polys: &[Poly]) -> Option<f64> {
    let magnitudes = polys.iter().filter_map(|p| p.roots()).flatten().map(|(re, im)| re.hypot(im));
    magnitudes.fold(None, |best: Option<f64>, m| Some(best.map_or(m, |b| b.max(m))))
}

/// A warning where the poles of `c`, a feedback-linearizing block, are too fast for a
/// loop sampled every `dt` s.
pub fn fast_poles(c: &Controller, polys: &[Poly], dt: f64) -> Option<Diagnostic> {
    let fastest = fastest_pole(polys)?;
    let limit = NYQUIST_FRACTION * std::f64::consts::PI / dt;
    if !(fastest > limit) {
        return None;
    }
    // warning: the poles of `fl` reach 800 rad/s, too fast for a 1 ms sample time
    Some(
        Diagnostic::warning(format!(
            "the poles of `{}` reach {} rad/s, too fast for the {} s sample time",
            c.name,
            short(fastest),
            short(dt)
        ))
        .at(c.span, "designed in continuous time")
        .note(format!(
            "beyond a tenth of the Nyquist rate, 0.1 pi / dt = {} rad/s, the sampled loop departs from the design: the input's hold lags it by |p| dt / 2 = {} rad at its fastest pole, and the gains that fast amplify the sensors' quantization",
            short(limit),
            short(fastest * dt / 2.0)
        ))
        .help(format!(
            "slow the poles below {} rad/s, or sample faster than {} s",
            short(limit),
            short(NYQUIST_FRACTION * std::f64::consts::PI / fastest)
        )),
    )
}

/// The peak-to-peak chattering of the twisting control v of the sampled super-twisting
/// loop, in units of W dt, for the ratio a / sqrt(W) (see the module's docs): the map
/// s_(k+1) = s_k + v_k, v_k = -ratio sqrt|s_k| sign s_k + n_k, n_(k+1) = n_k - sign s_k
/// (s = σ / (W dt^2), n = ν / (W dt)), run from s = 1000 until it has settled.
pub fn sta_chatter(ratio: f64) -> f64 {
    const SAMPLES: usize = 20_000;
    const TAIL: usize = 4_000;
    let (mut s, mut n) = (1000.0_f64, 0.0_f64);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..SAMPLES {
        let sign = if s > 0.0 {
            1.0
        } else if s < 0.0 {
            -1.0
        } else {
            0.0
        };
        let v = -ratio * s.abs().sqrt() * sign + n;
        if k >= SAMPLES - TAIL {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        s += v;
        n -= sign;
    }
    hi - lo
}

/// A warning where the sampled super-twisting law `sta` of `c` (one input) makes its
/// input chatter over more than [`CHATTER_FRACTION`] of its declared range, with gains
/// that keep it within [`CHATTER_TARGET`].
pub fn chattering(c: &Controller, sta: &Sta, model: &Model, analysis: &Analysis, dt: f64) -> Option<Diagnostic> {
    let (lo, hi) = model.inputs.first()?.range?;
    let b = decoupling_at_operating_point(model, analysis)?;
    let (w, a) = (sta.w[0].to_f64(), sta.a[0].to_f64());
    let range = hi - lo;
    let per_w_dt = sta_chatter(a / w.sqrt());
    let amplitude = per_w_dt * w * dt / b.abs();
    if !(amplitude > CHATTER_FRACTION * range) || !range.is_finite() {
        return None;
    }
    let w_suggested = w.min(CHATTER_TARGET * range * b.abs() / (sta_chatter(LEVANT_RATIO) * dt));
    let a_suggested = LEVANT_RATIO * w_suggested.sqrt();
    let input = &model.inputs[0].name;
    // warning: the super-twisting gains of `sm` chatter at the 0.001 s sample time: ...
    Some(
        Diagnostic::warning(format!(
            "the super-twisting gains of `{}` chatter at the {} s sample time: `{input}` oscillates by about {} peak to peak, {} % of its range [{}, {}]",
            c.name,
            short(dt),
            short(amplitude),
            short(100.0 * amplitude / range),
            short(lo),
            short(hi)
        ))
        .at(c.span, format!("a = {}, W = {}", short(a), short(w)))
        .note(format!(
            "sampled, σ settles to a limit cycle of O(W dt^2) and the twisting control to one of O(W dt): the sampled loop, run for these gains, gives {} of W dt peak to peak, divided by |L_g L_f^(r-1) h| = {} at the operating point",
            short(per_w_dt),
            short(b.abs())
        ))
        .help(format!(
            "a = {}, W = {} keep it within {} % (a = {LEVANT_RATIO} sqrt(W), Levant's ratio); a smaller W rejects less: it must exceed the bound on the lumped disturbance's derivative",
            short(a_suggested),
            short(w_suggested),
            short(100.0 * CHATTER_TARGET)
        )),
    )
}

/// The decoupling term L_g L_f^(r-1) h of a one-input, one-output model at its operating
/// point, with the parameters' values.
fn decoupling_at_operating_point(model: &Model, analysis: &Analysis) -> Option<f64> {
    let [row] = analysis.decoupling.as_slice() else { return None };
    let [e] = row.as_slice() else { return None };
    let mut values = model.default_symbol_values();
    for (s, v) in model.states.iter().zip(model.operating_state(&values)) {
        values[s.symbol.0 as usize] = v;
    }
    let b = model.exprs.eval_at(*e, &values);
    (b.is_finite() && b != 0.0).then_some(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SourceFile;
    use crate::synth::Law;

    fn poly(c: &Controller) -> &[Poly] {
        let Law::Fl(fl) = &c.law else { panic!("an fl block") };
        &fl.poly
    }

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
        assert!((fastest_pole(poly(&slow)).unwrap() - 20.0).abs() < 1e-9);
        assert!(fast_poles(&slow, poly(&slow), 1e-3).is_none());
        let fast = controller("s^2 + 2*0.7*400*s + 400^2");
        assert!((fastest_pole(poly(&fast)).unwrap() - 400.0).abs() < 1e-6);
        let warning = fast_poles(&fast, poly(&fast), 1e-3).expect("400 rad/s at 1 ms");
        assert_eq!(warning.message, "the poles of `fl` reach 400 rad/s, too fast for the 0.001 s sample time");
        // The same poles at 10 kHz are fine.
        assert!(fast_poles(&fast, poly(&fast), 1e-4).is_none());
    }

    /// The loop in its own units (σ, ν, dt as given) chatters as the normalized one
    /// scaled by W dt: the homogeneity the estimate rests on.
    #[test]
    fn the_sampled_loop_chatters_as_w_dt_times_the_normalized_one() {
        for (a, w, dt) in [(7000.0_f64, 2_789_600.0_f64, 1e-3_f64), (30.0, 400.0, 1e-2), (2.0, 1.0, 1e-3)] {
            let (mut sigma, mut nu) = (1000.0 * w * dt * dt, 0.0_f64);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..20_000 {
                let sign = if sigma > 0.0 {
                    1.0
                } else if sigma < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                let v: f64 = -a * sigma.abs().sqrt() * sign + nu;
                if k >= 16_000 {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
                sigma += dt * v;
                nu -= w * dt * sign;
            }
            let expected = sta_chatter(a / w.sqrt()) * w * dt;
            assert!(
                ((hi - lo) - expected).abs() <= 1e-6 * expected,
                "a {a}, W {w}, dt {dt}: {} vs {expected}",
                hi - lo
            );
        }
        // Levant's ratio chatters least among the usual ones; large ratios overshoot.
        assert!(sta_chatter(LEVANT_RATIO) < sta_chatter(0.5) && sta_chatter(LEVANT_RATIO) < sta_chatter(10.0));
    }

    fn sta(block: &str) -> (crate::Analyzed, Controller) {
        let text = format!(
            "model m\nparam m = 2\nstate x, v\ninput u in [-1, 1]\nder(x) = v\nder(v) = u/m\noutput y = x\ncontroller sm : sta {{ {block} }}\n"
        );
        let analyzed = crate::analyze(&SourceFile::new("m.lie", text), &Default::default()).expect("valid");
        let c = analyzed.controllers[0].clone();
        (analyzed, c)
    }

    #[test]
    fn super_twisting_that_chatters_over_the_input_range_is_flagged_with_gains_that_do_not() {
        // L_g L_f h = 1/m = 0.5; W dt = 5 at 1 ms, a / sqrt(W) = 10: about 970 of W dt,
        // 9700 of u against a range of 2.
        let (analyzed, c) = sta("surface = s + 5; W = 5000; a = 707.1");
        let warning = c.sample_time_warning(&analyzed.model, &analyzed.analysis, 1e-3).expect("chatters");
        assert!(
            warning.message.starts_with("the super-twisting gains of `sm` chatter at the 0.001 s sample time"),
            "{}",
            warning.message
        );
        // The suggested gains, taken, give no warning.
        let help = &warning.help[0];
        let number = |key: &str| -> String {
            let rest = &help[help.find(key).unwrap() + key.len()..];
            rest.split([',', ' ']).next().unwrap().to_string()
        };
        let (a, w) = (number("a = "), number("W = "));
        let (analyzed, c) = sta(&format!("surface = s + 5; W = {w}; a = {a}"));
        assert!(c.sample_time_warning(&analyzed.model, &analyzed.analysis, 1e-3).is_none(), "{help}");
        // Gains gentle for the sample time give none.
        let (analyzed, c) = sta("surface = s + 5; W = 2; a = 2");
        assert!(c.sample_time_warning(&analyzed.model, &analyzed.analysis, 1e-3).is_none());
    }
}
