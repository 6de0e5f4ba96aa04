//! The Sensoray 626 as the kernel's `s626` Comedi driver presents it
//! (`drivers/comedi/drivers/s626.c`), with the comedi core's checks (`comedi_fops.c`), and
//! the seed paper's arm wired to it: what [`crate`]'s `ioctl` answers, in safe Rust.
//!
//! From `s626_auto_attach` (the order of `comedi_alloc_subdevices(dev, 6)`):
//!
//! | subdevice | type | channels | maxdata | ranges | flags |
//! |---|---|---|---|---|---|
//! | 0 | AI | 16 | 0x3fff | +-5 V, +-10 V | READABLE, DIFF (no CMD_READ: no IRQ here) |
//! | 1 | AO | 4 | 0x3fff | +-10 V (`range_bipolar10`) | WRITABLE, READABLE (readback) |
//! | 2, 3, 4 | DIO | 16 each | 1 | `range_digital` | WRITABLE, READABLE |
//! | 5 | counter | 6 | 0xffffff | `range_unknown` | WRITABLE, READABLE, LSAMPL |
//!
//! The hardware behind it:
//!
//! ```text
//! DAC:      s626_ao_insn_write: dacdata = code - 0x1fff, |dacdata| <= 0x1fff (sign-magnitude)
//!           v_dac = 10 V * dacdata / 8192                (13-bit magnitude over 10 V: assumed)
//! motor:    V = gain * v_dac                             (the power amplifier; LIECTL_S626_GAIN)
//! arm:      x' = flexible_joint::dynamics(x, V), RK4 in steps of at most 0.1 ms, in real time
//!           (CLOCK_MONOTONIC), V held between DAC writes
//! counters: counter 0 reads theta1, counter 1 theta2: pulses = floor(theta * PULSES / 2 pi),
//!           one count per quadrature cycle (the driver's S626_CLKMULT_1X), 24 bits, wrapping;
//!           s626_enc_insn_config preloads data[0] (the count then follows the pulses)
//! jump:     with a Jump, its counts are added to its counter from `after_ns` after the card
//!           was made (opened) on: an encoder that slipped, or a glitch on its lines
//! ```
//!
//! The arm starts at rest at 0 (the paper's initial state).

use std::f64::consts::TAU;

liectl_runtime::model!("../../examples/flexible_joint.lie");

use flexible_joint as arm;

/// `COMEDI_VERSION_CODE` of the kernel's comedi core, 0.7.76.
pub const VERSION_CODE: u32 = (7 << 8) | 76;
pub const N_SUBDEVICES: usize = 6;
pub const DRIVER_NAME: &str = "s626";
pub const BOARD_NAME: &str = "s626";

// comedi.h
pub const SUBD_AI: u32 = 1;
pub const SUBD_AO: u32 = 2;
pub const SUBD_DIO: u32 = 5;
pub const SUBD_COUNTER: u32 = 6;
const SDF_READABLE: u32 = 0x0001_0000;
const SDF_WRITABLE: u32 = 0x0002_0000;
const SDF_DIFF: u32 = 0x0040_0000;
const SDF_LSAMPL: u32 = 0x1000_0000;
const UNIT_VOLT: u32 = 0;
const UNIT_NONE: u32 = 2;
pub const COMEDI_SUPPORTED: u32 = 1;
pub const COMEDI_UNSUPPORTED: u32 = 2;
pub const INSN_MASK_WRITE: u32 = 0x0800_0000;
pub const INSN_MASK_READ: u32 = 0x0400_0000;
pub const INSN_READ: u32 = INSN_MASK_READ;
pub const INSN_WRITE: u32 = 1 | INSN_MASK_WRITE;
pub const INSN_BITS: u32 = 2 | INSN_MASK_READ | INSN_MASK_WRITE;
pub const INSN_CONFIG: u32 = 3 | INSN_MASK_READ | INSN_MASK_WRITE;
pub const INSN_GTOD: u32 = 4 | INSN_MASK_READ | 0x0200_0000;
pub const INSN_WAIT: u32 = 5 | INSN_MASK_WRITE | 0x0200_0000;
/// `MAX_SAMPLES` of `comedi_fops.c`: the most data one instruction of a list may carry.
pub const MAX_SAMPLES: u32 = 256;

/// One subdevice as `COMEDI_SUBDINFO` reports it, with its range table (µV and unit, as
/// `comedi_krange`).
#[derive(Clone, Copy, Debug)]
pub struct Subdevice {
    pub kind: u32,
    pub channels: u32,
    pub flags: u32,
    pub maxdata: u32,
    pub ranges: &'static [(i32, i32, u32)],
    pub insn_bits: bool,
}

const AI_RANGES: &[(i32, i32, u32)] = &[(-5_000_000, 5_000_000, UNIT_VOLT), (-10_000_000, 10_000_000, UNIT_VOLT)];
const AO_RANGES: &[(i32, i32, u32)] = &[(-10_000_000, 10_000_000, UNIT_VOLT)];
const DIGITAL: &[(i32, i32, u32)] = &[(0, 1_000_000, UNIT_VOLT)];
const UNKNOWN: &[(i32, i32, u32)] = &[(0, 1_000_000, UNIT_NONE)];

const DIO: Subdevice = Subdevice {
    kind: SUBD_DIO,
    channels: 16,
    flags: SDF_WRITABLE | SDF_READABLE,
    maxdata: 1,
    ranges: DIGITAL,
    insn_bits: true,
};

/// `s626_auto_attach`'s subdevices, in order.
pub const SUBDEVICES: [Subdevice; N_SUBDEVICES] = [
    Subdevice {
        kind: SUBD_AI,
        channels: 16,
        flags: SDF_READABLE | SDF_DIFF,
        maxdata: 0x3fff,
        ranges: AI_RANGES,
        insn_bits: false,
    },
    Subdevice {
        kind: SUBD_AO,
        channels: 4,
        flags: SDF_WRITABLE | SDF_READABLE,
        maxdata: 0x3fff,
        ranges: AO_RANGES,
        insn_bits: false,
    },
    DIO,
    DIO,
    DIO,
    Subdevice {
        kind: SUBD_COUNTER,
        channels: 6,
        flags: SDF_WRITABLE | SDF_READABLE | SDF_LSAMPL,
        maxdata: 0xff_ffff,
        ranges: UNKNOWN,
        insn_bits: false,
    },
];

/// `range_type` as `do_subdinfo_ioctl` encodes it: subdevice << 24 | length.
pub fn range_type(subdevice: usize) -> u32 {
    ((subdevice as u32) << 24) | SUBDEVICES[subdevice].ranges.len() as u32
}

/// `do_rangeinfo_ioctl`: the range table a `range_type` names, or EINVAL.
pub fn range_table(range_type: u32) -> Result<&'static [(i32, i32, u32)], i32> {
    let subdevice = ((range_type >> 24) & 0xf) as usize;
    let table = SUBDEVICES.get(subdevice).ok_or(libc::EINVAL)?.ranges;
    // "if (RANGE_LENGTH(it->range_type) != lr->length) ... return -EINVAL;"
    if (range_type & 0xffff) as usize != table.len() {
        return Err(libc::EINVAL);
    }
    Ok(table)
}

/// An instruction as the core receives it (`struct comedi_insn`, its data copied in).
#[derive(Debug)]
pub struct Insn<'a> {
    pub insn: u32,
    pub subdev: u32,
    pub chanspec: u32,
    pub data: &'a mut [u32],
}

/// An injected encoder fault: `counts` added to counter `channel` from `after_ns` after
/// the card was made on (`LIECTL_S626_JUMP_*`).
#[derive(Clone, Copy, Debug)]
pub struct Jump {
    pub after_ns: i64,
    pub channel: usize,
    pub counts: i64,
}

/// The arm, the amplifier and the card's state.
#[derive(Debug)]
pub struct Card {
    params: arm::Params<f64>,
    x: [f64; arm::STATES],
    /// The time `x` is at, ns on CLOCK_MONOTONIC.
    t_ns: i64,
    /// The motor voltage, held since the last DAC write.
    volts: f64,
    gain: f64,
    pulses_per_rev: f64,
    /// The last code written to each DAC (`s->readback`, zeroed at attach).
    readback: [u32; 4],
    /// Each counter's count is `offset + pulses` (mod 2^24); configuration sets the offset.
    offsets: [i64; 6],
    pub dac_writes: u64,
    pub counter_configs: u64,
    /// With `Some(gap)`, the arm advances at most `gap` ns between two calls: the rest of a
    /// longer gap (the caller descheduled by the host) passes with the arm paused, as a
    /// simulator in lockstep with its controller would have it.
    pub max_gap_ns: Option<i64>,
    /// The time the arm spent paused so, ns.
    pub paused_ns: i64,
    /// The time the card was made (the device opened), ns.
    opened_ns: i64,
    pub jump: Option<Jump>,
}

impl Card {
    /// The arm at rest at 0 at time `now_ns`, behind an amplifier of `gain` and encoders of
    /// `pulses_per_rev`.
    pub fn new(now_ns: i64, gain: f64, pulses_per_rev: f64) -> Card {
        Card {
            params: arm::Params::default(),
            x: [0.0; arm::STATES],
            t_ns: now_ns,
            volts: 0.0,
            gain,
            pulses_per_rev,
            readback: [0; 4],
            offsets: [0; 6],
            dac_writes: 0,
            counter_configs: 0,
            max_gap_ns: None,
            paused_ns: 0,
            opened_ns: now_ns,
            jump: None,
        }
    }

    /// The arm's true state and its output y = theta1 + theta2.
    pub fn truth(&self) -> ([f64; arm::STATES], f64) {
        (self.x, arm::output(&self.params, &self.x)[0])
    }

    /// The last code written to each DAC.
    pub fn readback(&self) -> [u32; 4] {
        self.readback
    }

    /// Integrates the arm up to `now_ns` with the voltage held (RK4, steps of at most
    /// 0.1 ms).
    pub fn advance(&mut self, now_ns: i64) {
        const STEP_NS: i64 = 100_000;
        if let Some(gap) = self.max_gap_ns.filter(|&gap| now_ns - self.t_ns > gap) {
            self.paused_ns += now_ns - self.t_ns - gap;
            self.t_ns = now_ns - gap;
        }
        while self.t_ns < now_ns {
            let step = (now_ns - self.t_ns).min(STEP_NS);
            let h = step as f64 * 1e-9;
            let u = [self.volts];
            let f = |x: &[f64; arm::STATES]| arm::dynamics(&self.params, x, &u);
            let axpy = |k: &[f64; arm::STATES], a: f64| core::array::from_fn(|i| self.x[i] + a * k[i]);
            let k1 = f(&self.x);
            let k2 = f(&axpy(&k1, 0.5 * h));
            let k3 = f(&axpy(&k2, 0.5 * h));
            let k4 = f(&axpy(&k3, h));
            for i in 0..arm::STATES {
                self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            self.t_ns += step;
        }
    }

    /// The pulse count of the encoder on counter `channel` (0: theta1, 1: theta2; the
    /// others have nothing attached), with the jump once it is due. `t_ns` is the time of
    /// the last [`Card::advance`] (a pause stops the arm, not this clock).
    fn pulses(&self, channel: usize) -> i64 {
        let angle = match channel {
            0 => self.x[0],
            1 => self.x[2],
            _ => 0.0,
        };
        let jump = match self.jump {
            Some(j) if j.channel == channel && self.t_ns - self.opened_ns >= j.after_ns => j.counts,
            _ => 0,
        };
        (angle * self.pulses_per_rev / TAU).floor() as i64 + jump
    }

    /// `parse_insn` for a subdevice instruction: the core's checks, then the driver's
    /// handler. Returns the number of data words processed, or an errno.
    pub fn subdevice_insn(&mut self, insn: &mut Insn) -> Result<u32, i32> {
        let s = *SUBDEVICES.get(insn.subdev as usize).ok_or(libc::EINVAL)?;
        // comedi_check_chanlist: the channel and range must exist.
        let channel = insn.chanspec & 0xffff;
        let range = (insn.chanspec >> 16) & 0xff;
        if channel >= s.channels || range as usize >= s.ranges.len() {
            return Err(libc::EINVAL);
        }
        let channel = channel as usize;
        let n = insn.data.len() as u32;
        match insn.insn {
            INSN_READ => {
                match s.kind {
                    // s626_ai_insn_read of a 0 V input: ((0 >> 18) & 0x3fff) ^ 0x2000.
                    SUBD_AI => insn.data.iter_mut().for_each(|d| *d = 0x2000),
                    // comedi_readback_insn_read.
                    SUBD_AO => insn.data.iter_mut().for_each(|d| *d = self.readback[channel]),
                    // s626_enc_insn_read: the 24-bit latch.
                    SUBD_COUNTER => {
                        let count = (self.offsets[channel] + self.pulses(channel)) & 0xff_ffff;
                        insn.data.iter_mut().for_each(|d| *d = count as u32);
                    }
                    // DIO has no insn_read: insn_inval.
                    _ => return Err(libc::EINVAL),
                }
                Ok(n)
            }
            INSN_WRITE => {
                // "if (!(s->subdev_flags & SDF_WRITABLE))" and "if (data[i] > s->maxdata)".
                if s.flags & SDF_WRITABLE == 0 || insn.data.iter().any(|&d| d > s.maxdata) {
                    return Err(libc::EINVAL);
                }
                match s.kind {
                    SUBD_AO => {
                        for &code in insn.data.iter() {
                            // s626_ao_insn_write / s626_set_dac.
                            let dacdata = (code as i32 - 0x1fff).clamp(-0x1fff, 0x1fff);
                            self.readback[channel] = code;
                            if channel == 0 {
                                self.volts = self.gain * 10.0 * f64::from(dacdata) / 8192.0;
                            }
                            self.dac_writes += 1;
                        }
                        Ok(n)
                    }
                    SUBD_COUNTER => {
                        // s626_enc_insn_write: preload and load at once; it returns 1.
                        let value = i64::from(*insn.data.first().ok_or(libc::EINVAL)?);
                        self.offsets[channel] = value - self.pulses(channel);
                        Ok(1)
                    }
                    _ => Err(libc::EINVAL),
                }
            }
            INSN_BITS if s.insn_bits => {
                if n != 2 {
                    return Err(libc::EINVAL);
                }
                // Nothing is wired to the digital lines: they read 0.
                insn.data[1] = 0;
                Ok(n)
            }
            INSN_CONFIG => {
                check_insn_config_length(insn.data)?;
                match s.kind {
                    SUBD_COUNTER => {
                        // s626_enc_insn_config: "s626_preload(dev, chan, data[0]);
                        // s626_pulse_index(dev, chan);": the count starts at data[0].
                        self.offsets[channel] = i64::from(insn.data[0]) - self.pulses(channel);
                        self.counter_configs += 1;
                        Ok(n)
                    }
                    SUBD_DIO => Ok(n),
                    // AI and AO have no insn_config.
                    _ => Err(libc::EINVAL),
                }
            }
            _ => Err(libc::EINVAL),
        }
    }

    /// The motor voltage the last DAC write set, V.
    pub fn motor_volts(&self) -> f64 {
        self.volts
    }
}

/// `check_insn_config_length`: the data length each configuration id needs. The s626's
/// counters take `data[0]` as the preload value, so a preload that happens to be one of
/// these ids must come with that length (liectl preloads 0, `INSN_CONFIG_DIO_INPUT`, n = 1).
fn check_insn_config_length(data: &[u32]) -> Result<(), i32> {
    const DIO_INPUT: u32 = 0;
    const DIO_OUTPUT: u32 = 1;
    const ARM: u32 = 31;
    const DISARM: u32 = 32;
    const RESET: u32 = 34;
    const SET_COUNTER_MODE: u32 = 4097;
    let n = data.len();
    let Some(&id) = data.first() else { return Err(libc::EINVAL) };
    let ok = match id {
        DIO_OUTPUT | DIO_INPUT | DISARM | RESET => n == 1,
        ARM | SET_COUNTER_MODE => n == 2,
        // "No check for data length of config insn id %i is implemented": accepted.
        _ => true,
    };
    if ok { Ok(()) } else { Err(libc::EINVAL) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn insn(card: &mut Card, insn: u32, subdev: u32, channel: u32, data: &mut [u32]) -> Result<u32, i32> {
        card.subdevice_insn(&mut Insn { insn, subdev, chanspec: channel, data })
    }

    #[test]
    fn the_dac_zero_is_code_8191_and_the_arm_moves_with_the_voltage() {
        let mut card = Card::new(0, 2.4, 1000.0);
        assert_eq!(insn(&mut card, INSN_WRITE, 1, 0, &mut [0x1fff]), Ok(1));
        assert_eq!(card.motor_volts(), 0.0);
        assert_eq!(insn(&mut card, INSN_WRITE, 1, 0, &mut [0x3fff]), Ok(1));
        assert!((card.motor_volts() - 2.4 * 10.0 * 8191.0 / 8192.0).abs() < 1e-12);
        assert_eq!(insn(&mut card, INSN_WRITE, 1, 0, &mut [0x4000]), Err(libc::EINVAL));
        let mut back = [0];
        assert_eq!(insn(&mut card, INSN_READ, 1, 0, &mut back), Ok(1));
        assert_eq!(back, [0x3fff]);
        // 12 V on the motor for 50 ms turns the base forward: counter 0 counts up.
        insn(&mut card, INSN_CONFIG, 5, 0, &mut [0]).unwrap();
        insn(&mut card, INSN_WRITE, 1, 0, &mut [0x1fff + 4096]).unwrap();
        card.advance(50_000_000);
        let mut count = [0];
        insn(&mut card, INSN_READ, 5, 0, &mut count).unwrap();
        assert!(card.truth().0[0] > 0.01 && count[0] > 0 && count[0] < 0x80_0000, "{count:?} {:?}", card.truth());
    }

    #[test]
    fn with_a_maximum_gap_the_arm_pauses_for_the_rest_of_a_long_one() {
        // The same 12 V for 10 ms of arm time: in one call, and as five calls 25 ms
        // apart with a 2 ms cap (the arm sees 2 ms of each, and pauses for 23).
        let drive = |card: &mut Card| {
            insn(card, INSN_CONFIG, 5, 0, &mut [0]).unwrap();
            insn(card, INSN_WRITE, 1, 0, &mut [0x1fff + 4096]).unwrap();
        };
        let mut real = Card::new(0, 2.4, 1000.0);
        drive(&mut real);
        real.advance(10_000_000);
        let mut capped = Card::new(0, 2.4, 1000.0);
        capped.max_gap_ns = Some(2_000_000);
        drive(&mut capped);
        for k in 1..=5 {
            capped.advance(k * 25_000_000);
        }
        assert_eq!(capped.paused_ns, 5 * 23_000_000);
        let (a, b) = (real.truth().0, capped.truth().0);
        for i in 0..arm::STATES {
            assert!((a[i] - b[i]).abs() < 1e-12 * a[i].abs().max(1.0), "state {i}: {} vs {}", a[i], b[i]);
        }
        assert_eq!(real.paused_ns, 0);
    }

    #[test]
    fn an_injected_jump_shifts_its_counter_from_its_time_on() {
        // 400 counts on counter 1 from 10 ms after opening (at 5 ms), the arm at rest:
        // counter 1 reads its preload until 15 ms, then the preload + 400, and stays there;
        // counter 0 is untouched. A negative jump below 0 wraps as the 24-bit count does.
        let mut card = Card::new(5_000_000, 2.4, 1000.0);
        card.jump = Some(Jump { after_ns: 10_000_000, channel: 1, counts: 400 });
        insn(&mut card, INSN_CONFIG, 5, 0, &mut [100]).unwrap();
        insn(&mut card, INSN_CONFIG, 5, 1, &mut [200]).unwrap();
        let read = |card: &mut Card, channel| {
            let mut count = [0];
            insn(card, INSN_READ, 5, channel, &mut count).unwrap();
            count[0]
        };
        card.advance(14_999_999);
        assert_eq!((read(&mut card, 0), read(&mut card, 1)), (100, 200));
        card.advance(15_000_000);
        assert_eq!((read(&mut card, 0), read(&mut card, 1)), (100, 600));
        card.advance(40_000_000);
        assert_eq!((read(&mut card, 0), read(&mut card, 1)), (100, 600));
        card.jump = Some(Jump { after_ns: 0, channel: 1, counts: -400 });
        assert_eq!(read(&mut card, 1), 0x100_0000 - 200);
    }

    #[test]
    fn counters_wrap_at_24_bits_and_check_their_configuration() {
        let mut card = Card::new(0, 2.4, 1000.0);
        assert_eq!(insn(&mut card, INSN_CONFIG, 5, 1, &mut [0xff_fff0]), Ok(1));
        card.x[2] = -0.1; // 16 pulses back from the preload at 0
        let mut count = [0];
        insn(&mut card, INSN_READ, 5, 1, &mut count).unwrap();
        assert_eq!(count, [0xff_fff0 - 16]);
        card.x[2] = 0.2;
        insn(&mut card, INSN_READ, 5, 1, &mut count).unwrap();
        assert_eq!(count, [(0xff_fff0 + 31) & 0xff_ffff]);
        assert_eq!(insn(&mut card, INSN_CONFIG, 5, 6, &mut [0]), Err(libc::EINVAL));
        assert_eq!(insn(&mut card, INSN_CONFIG, 5, 0, &mut [4097]), Err(libc::EINVAL));
        assert_eq!(insn(&mut card, INSN_CONFIG, 1, 0, &mut [0]), Err(libc::EINVAL));
        assert_eq!(range_table(range_type(1)), Ok(AO_RANGES));
        assert_eq!(range_table(range_type(1) + 1), Err(libc::EINVAL));
    }
}
