//! The data-acquisition card as the control loop's board: counters in, analog outputs out,
//! and the sample clock (absolute deadlines on `CLOCK_MONOTONIC`).
//!
//! Per sample, through comedilib ([`super::ffi`]):
//!
//! ```text
//! raw_j  = comedi_data_read(counter subdevice, channel_j)       24-bit on the s626
//! raw_j  = -raw_j mod 2^bits                                    for an encoder of sign -1
//! v_dac  = u_i / gain_i                                         DAC volts
//! code_i = comedi_from_phys(v_dac, range, maxdata)              u_i = 0: the zero code
//! comedi_data_write(analog-output subdevice, channel_i, code_i)
//! ```
//!
//! The zero code: comedilib's linear map puts 0 V between codes 8191 and 8192 of the s626's
//! 0..=16383 over +-10 V (`comedi_from_phys(0.0)` gives 8192, +1.2 mV on the card), while
//! the driver's 0 V is code 8191: `s626_ao_insn_write` does `dacdata -= (0x1fff)` before
//! writing the sign-magnitude DAC. So a command of exactly 0 (the safe output, and the
//! value written on every way out) writes the driver's zero code, and other commands
//! go through `comedi_from_phys`.
//!
//! The clock: sample `k` is due at `t_0 + k dt`. [`SliceBoard::wait_for_tick`] sleeps until
//! the next deadline (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`: no drift) and
//! records how late it woke. A sample that ran past its next deadline starts at once,
//! late; one that ran past whole periods skips them (no burst of catch-up samples) and
//! counts them as missed, each delaying the rest of the run by `dt` (the loop's time is
//! `k dt`). A stall that skipped more than `max_missed_periods` trips the loop.
//!
//! Invariant: after [`Card::new`], nothing allocates (the lateness record is reserved for
//! the whole run); a failed read or write is [`Status::HARDWARE`], never a panic; and
//! dropping the card (normal end, a fault, a panic unwinding) writes the zero code to
//! every output before the device is closed.

use super::ffi::{self, AREF_GROUND, AREF_OTHER, Comedi, Device, Range};
use liectl_runtime::{SliceBoard, Status};

/// One counter channel and how to read it.
#[derive(Clone, Copy, Debug)]
pub struct Counter {
    pub channel: u32,
    /// +1, or -1 to count the other way.
    pub sign: i32,
}

/// One analog output and how to convert the input's unit into its codes.
#[derive(Clone, Copy, Debug)]
pub struct Output {
    pub channel: u32,
    /// Range 0 of the channel, from the library.
    pub range: Range,
    pub maxdata: u32,
    /// The code written for 0.
    pub zero_code: u32,
    /// The input's unit per DAC volt.
    pub gain: f64,
}

/// The sample clock and its record of lateness.
#[derive(Debug)]
pub struct Clock {
    period_ns: i64,
    next_ns: i64,
    max_missed_periods: u32,
    /// How late each wake-up was, ns (one per sample after the first).
    lateness_ns: Vec<i64>,
    missed: u64,
    stalls: u64,
    longest_stall: u64,
}

/// What the clock measured over a run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Lateness {
    pub samples: usize,
    pub median_s: f64,
    pub p999_s: f64,
    pub max_s: f64,
    /// Sample periods skipped in all, in how many stalls, and the longest stall.
    pub missed_periods: u64,
    pub stalls: u64,
    pub longest_stall: u64,
}

impl Clock {
    /// A clock of period `dt` s for a run of `samples` samples.
    pub fn new(dt: f64, samples: usize, max_missed_periods: u32) -> Clock {
        Clock {
            period_ns: (dt * 1e9).round() as i64,
            next_ns: 0,
            max_missed_periods,
            lateness_ns: Vec::with_capacity(samples),
            missed: 0,
            stalls: 0,
            longest_stall: 0,
        }
    }

    /// Sample 0 is due now.
    pub fn start(&mut self) {
        self.next_ns = ffi::monotonic_ns();
    }

    /// Waits for the next deadline; `true` if a stall skipped more periods than allowed.
    fn tick(&mut self) -> bool {
        self.next_ns += self.period_ns;
        let now = ffi::monotonic_ns();
        let mut skipped = 0;
        if now < self.next_ns {
            ffi::sleep_until(self.next_ns);
        } else if self.period_ns > 0 {
            // The deadlines that went by entirely are skipped; the sample due at the last
            // of them runs at once, late by less than a period.
            skipped = ((now - self.next_ns) / self.period_ns) as u64;
            self.next_ns += skipped as i64 * self.period_ns;
        }
        let late = ffi::monotonic_ns() - self.next_ns;
        if self.lateness_ns.len() < self.lateness_ns.capacity() {
            self.lateness_ns.push(late.max(0));
        }
        if skipped > 0 {
            self.missed += skipped;
            self.stalls += 1;
            self.longest_stall = self.longest_stall.max(skipped);
        }
        skipped > u64::from(self.max_missed_periods)
    }

    /// How late the last wake-up was, s (0 before the first).
    pub fn last_lateness(&self) -> f64 {
        self.lateness_ns.last().map_or(0.0, |&ns| ns as f64 * 1e-9)
    }

    /// The figures of the run so far.
    pub fn lateness(&self) -> Lateness {
        let mut sorted = self.lateness_ns.clone();
        sorted.sort_unstable();
        let at = |q: f64| -> f64 {
            if sorted.is_empty() {
                return 0.0;
            }
            // The nearest-rank quantile.
            let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
            sorted[rank - 1] as f64 * 1e-9
        };
        Lateness {
            samples: sorted.len(),
            median_s: at(0.5),
            p999_s: at(0.999),
            max_s: at(1.0),
            missed_periods: self.missed,
            stalls: self.stalls,
            longest_stall: self.longest_stall,
        }
    }
}

/// Where the loop's signals are on the card.
#[derive(Clone, Debug)]
pub struct Wiring {
    pub counter_subdevice: u32,
    /// One per encoder, in the loop's order.
    pub counters: Vec<Counter>,
    /// `2^bits - 1` of the counters.
    pub counter_mask: u32,
    pub output_subdevice: u32,
    /// One per input, in the model's order.
    pub outputs: Vec<Output>,
}

/// The card: its counters, its outputs and the clock.
#[derive(Debug)]
pub struct Card<'c> {
    comedi: &'c Comedi,
    device: Device<'c>,
    wiring: Wiring,
    /// The last code written to each output (the zero code before any write).
    codes: Vec<u32>,
    pub clock: Clock,
}

impl<'c> Card<'c> {
    /// The card with each counter configured (preloaded with 0, as
    /// `s626_enc_insn_config` does with `data[0]`) and every output at its zero code.
    pub fn new(comedi: &'c Comedi, device: Device<'c>, wiring: Wiring, clock: Clock) -> Result<Card<'c>, ffi::Error> {
        for c in &wiring.counters {
            // AREF_OTHER as in the driver's own example of counter configuration.
            device.configure(wiring.counter_subdevice, c.channel, AREF_OTHER, 0)?;
        }
        let codes = wiring.outputs.iter().map(|o| o.zero_code).collect();
        let mut card = Card { comedi, device, wiring, codes, clock };
        card.zero_outputs()?;
        Ok(card)
    }

    /// The codes last written, one per output.
    pub fn codes(&self) -> &[u32] {
        &self.codes
    }

    /// The outputs as configured.
    pub fn outputs(&self) -> &[Output] {
        &self.wiring.outputs
    }

    /// Writes each output's zero code; [`Status::HARDWARE`] if a write failed.
    pub fn write_zero(&mut self) -> Status {
        if self.zero_outputs().is_ok() { Status::empty() } else { Status::HARDWARE }
    }

    /// Writes each output's zero code (all of them, even after a failure); the first error.
    fn zero_outputs(&mut self) -> Result<(), ffi::Error> {
        let mut result = Ok(());
        let w = &self.wiring;
        for (o, code) in w.outputs.iter().zip(self.codes.iter_mut()) {
            match self.device.write(w.output_subdevice, o.channel, 0, AREF_GROUND, o.zero_code) {
                Ok(()) => *code = o.zero_code,
                Err(e) => result = result.and(Err(e)),
            }
        }
        result
    }
}

impl SliceBoard<f64> for Card<'_> {
    fn read_counters(&mut self, raw: &mut [u32]) -> Status {
        let mut status = Status::empty();
        let w = &self.wiring;
        for (c, slot) in w.counters.iter().zip(raw.iter_mut()) {
            match self.device.read(w.counter_subdevice, c.channel, 0, AREF_OTHER) {
                Ok(value) => {
                    let value = value & w.counter_mask;
                    *slot = if c.sign < 0 { value.wrapping_neg() & w.counter_mask } else { value };
                }
                // The last reading is held; the loop trips on the flag.
                Err(_) => status |= Status::HARDWARE,
            }
        }
        status
    }

    fn write(&mut self, u: &[f64]) -> Status {
        let mut status = Status::empty();
        let w = &self.wiring;
        for ((o, &value), code) in w.outputs.iter().zip(u).zip(self.codes.iter_mut()) {
            let next =
                if value == 0.0 { o.zero_code } else { self.comedi.from_phys(value / o.gain, &o.range, o.maxdata) };
            match self.device.write(w.output_subdevice, o.channel, 0, AREF_GROUND, next) {
                Ok(()) => *code = next,
                Err(_) => status |= Status::HARDWARE,
            }
        }
        status
    }

    fn wait_for_tick(&mut self) -> bool {
        self.clock.tick()
    }

    fn safe_state(&mut self) {
        // The loop writes its safe output (0) after this too; a failed write is retried
        // there, and on drop.
        let _ = self.write_zero();
    }
}

impl Drop for Card<'_> {
    fn drop(&mut self) {
        // Every way out of a run (its end, Ctrl-C, a fault, a panic unwinding) drops the
        // card: the outputs go to 0 V before the device closes.
        let _ = self.write_zero();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateness_quantiles_are_nearest_rank() {
        let mut clock = Clock::new(1e-3, 1000, 5);
        clock.lateness_ns = (1..=1000).collect();
        let l = clock.lateness();
        assert_eq!(l.samples, 1000);
        let ns = |s: f64| (s * 1e9).round() as i64;
        assert_eq!((ns(l.median_s), ns(l.p999_s), ns(l.max_s)), (500, 999, 1000));
    }

    #[test]
    fn a_stall_skips_whole_periods_and_trips_beyond_the_bound() {
        let mut clock = Clock::new(1e-3, 10, 2);
        clock.start();
        // As if the sample had taken 4.5 periods: the next deadline went by 3.5 periods
        // ago, so 3 are skipped, more than 2.
        clock.next_ns -= 4_500_000;
        assert!(clock.tick());
        assert_eq!((clock.missed, clock.stalls, clock.longest_stall), (3, 1, 3));
        assert!(clock.last_lateness() < 1e-3);
        // On time again: a sleep, no miss.
        assert!(!clock.tick());
        assert_eq!(clock.missed, 3);
    }
}
