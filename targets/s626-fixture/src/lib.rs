//! A Sensoray 626 without the card: preloaded into a process with `LD_PRELOAD`, this
//! library answers the `open`, `ioctl` and `close` calls that the unchanged libcomedi makes
//! for one device path as the kernel's s626 driver would ([`s626`]), with the seed paper's
//! arm integrated in real time as the hardware. `liectl run`'s hardware-in-the-loop test
//! runs through it.
//!
//! libcomedi 0.11 imports `open`, `ioctl`, `close` and `fstat` (`nm -D libcomedi.so.0`);
//! `comedi_open` calls `open(path, O_RDWR)`, `COMEDI_DEVINFO`, `COMEDI_SUBDINFO`, probes the
//! instruction ioctls with an `INSN_GTOD` (`COMEDI_INSNLIST`, then `COMEDI_INSN`), and asks
//! `COMEDI_CHANINFO` and `COMEDI_RANGEINFO` for each subdevice; `comedi_data_read` and
//! `comedi_data_write` use `COMEDI_INSN`. `fstat` serves only the calibration-file helpers,
//! which liectl does not call. libcomedi calls `ioctl(fd, int request, arg)`: a request
//! with its top bit set (every `_IOR` here) arrives sign-extended in the `unsigned long`,
//! so requests are compared as the 32-bit unsigned ints the kernel sees.
//!
//! Environment: `LIECTL_S626_DEVICE` (the path it answers for; default `/dev/comedi0`),
//! `LIECTL_S626_GAIN` (the amplifier's motor volts per DAC volt; default 2.4),
//! `LIECTL_S626_PULSES` (encoder pulses per revolution; default 1000), `LIECTL_S626_LOG`
//! (a file it writes at `close`: the last DAC codes, the writes, the arm's true state),
//! `LIECTL_S626_MAX_GAP_MS` (if set, the arm advances at most this long between two
//! calls, and is paused for the rest of a longer gap: a test's loop that the host
//! deschedules then finds the arm where its samples left it; default: real time),
//! `LIECTL_S626_JUMP_AT_MS` (if set, an encoder jump is injected this long after `open`:
//! from then on `LIECTL_S626_JUMP_COUNTS` counts, default 500, are added to counter
//! `LIECTL_S626_JUMP_CHANNEL`, default 0; a counter configured after it starts from its
//! preload as usual).
//!
//! Every other path and file descriptor goes to libc's own functions (`dlsym(RTLD_NEXT)`).
// An LD_PRELOAD fixture is C functions interposed on libc's: it cannot be written
// without `unsafe`, which stays in this file; the card itself (`s626.rs`) is safe Rust.
#![allow(unsafe_code)]

pub mod s626;

use libc::{c_char, c_int, c_ulong, c_void};
use std::ffi::CStr;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Mutex, OnceLock};

/// `struct comedi_devinfo`.
#[repr(C)]
struct DevInfo {
    version_code: u32,
    n_subdevs: u32,
    driver_name: [c_char; 20],
    board_name: [c_char; 20],
    read_subdevice: c_int,
    write_subdevice: c_int,
    unused: [c_int; 30],
}

/// `struct comedi_subdinfo`.
#[repr(C)]
struct SubdInfo {
    kind: u32,
    n_chan: u32,
    subd_flags: u32,
    timer_type: u32,
    len_chanlist: u32,
    maxdata: u32,
    flags: u32,
    range_type: u32,
    settling_time_0: u32,
    insn_bits_support: u32,
    unused: [u32; 8],
}

/// `struct comedi_chaninfo`.
#[repr(C)]
struct ChanInfo {
    subdev: u32,
    maxdata_list: *mut u32,
    flaglist: *mut u32,
    rangelist: *mut u32,
    unused: [u32; 4],
}

/// `struct comedi_rangeinfo`.
#[repr(C)]
struct RangeInfo {
    range_type: u32,
    range_ptr: *mut c_void,
}

/// `struct comedi_krange`.
#[repr(C)]
struct KRange {
    min: c_int,
    max: c_int,
    flags: u32,
}

/// `struct comedi_insn`.
#[repr(C)]
struct Insn {
    insn: u32,
    n: u32,
    data: *mut u32,
    subdev: u32,
    chanspec: u32,
    unused: [u32; 3],
}

/// `struct comedi_insnlist`.
#[repr(C)]
struct InsnList {
    n_insns: u32,
    insns: *mut Insn,
}

/// `struct comedi_devconfig`, `comedi_cmd`, `comedi_bufconfig`, `comedi_bufinfo`: only
/// their sizes matter (they are in the ioctl numbers).
#[repr(C)]
struct DevConfig {
    board_name: [c_char; 20],
    options: [c_int; 32],
}
#[repr(C)]
struct Cmd {
    words: [u32; 12],
    chanlist: *mut u32,
    chanlist_len: u32,
    data: *mut u16,
    data_len: u32,
}
#[repr(C)]
struct BufConfig {
    words: [u32; 8],
}
#[repr(C)]
struct BufInfo {
    words: [u32; 11],
}

/// `_IOC(dir, 'd', nr, size)` (`CIO` is `'d'`).
const fn ioc(dir: u32, nr: u32, size: usize) -> u32 {
    (dir << 30) | ((size as u32) << 16) | ((b'd' as u32) << 8) | nr
}
const IOW: u32 = 1;
const IOR: u32 = 2;
const COMEDI_DEVCONFIG: u32 = ioc(IOW, 0, size_of::<DevConfig>());
const COMEDI_DEVINFO: u32 = ioc(IOR, 1, size_of::<DevInfo>());
const COMEDI_SUBDINFO: u32 = ioc(IOR, 2, size_of::<SubdInfo>());
const COMEDI_CHANINFO: u32 = ioc(IOR, 3, size_of::<ChanInfo>());
const COMEDI_LOCK: u32 = ioc(0, 5, 0);
const COMEDI_UNLOCK: u32 = ioc(0, 6, 0);
const COMEDI_CANCEL: u32 = ioc(0, 7, 0);
const COMEDI_RANGEINFO: u32 = ioc(IOR, 8, size_of::<RangeInfo>());
const COMEDI_CMD: u32 = ioc(IOR, 9, size_of::<Cmd>());
const COMEDI_CMDTEST: u32 = ioc(IOR, 10, size_of::<Cmd>());
const COMEDI_INSNLIST: u32 = ioc(IOR, 11, size_of::<InsnList>());
const COMEDI_INSN: u32 = ioc(IOR, 12, size_of::<Insn>());
const COMEDI_BUFCONFIG: u32 = ioc(IOR, 13, size_of::<BufConfig>());
const COMEDI_BUFINFO: u32 = ioc(IOR | IOW, 14, size_of::<BufInfo>());
const COMEDI_POLL: u32 = ioc(0, 15, 0);

type OpenFn = unsafe extern "C" fn(*const c_char, c_int, libc::mode_t) -> c_int;
type IoctlFn = unsafe extern "C" fn(c_int, c_ulong, *mut c_void) -> c_int;
type CloseFn = unsafe extern "C" fn(c_int) -> c_int;

/// libc's own function `name` (the next definition after this library's).
fn next<T: Copy>(name: &CStr) -> T {
    // SAFETY: dlsym with RTLD_NEXT looks the symbol up in the libraries after this one;
    // libc always defines open, ioctl and close.
    let p = unsafe { libc::dlsym(libc::RTLD_NEXT, name.as_ptr()) };
    assert!(!p.is_null() && size_of::<T>() == size_of::<*mut c_void>(), "no {name:?} after the fixture");
    // SAFETY: `p` is the address of libc's function, whose C signature `T` is.
    unsafe { std::mem::transmute_copy(&p) }
}

fn real_open() -> OpenFn {
    static F: OnceLock<OpenFn> = OnceLock::new();
    *F.get_or_init(|| next(c"open"))
}

fn real_ioctl() -> IoctlFn {
    static F: OnceLock<IoctlFn> = OnceLock::new();
    *F.get_or_init(|| next(c"ioctl"))
}

fn real_close() -> CloseFn {
    static F: OnceLock<CloseFn> = OnceLock::new();
    *F.get_or_init(|| next(c"close"))
}

/// The file descriptor the fake device was opened as (-1: not open).
static DEVICE_FD: AtomicI32 = AtomicI32::new(-1);
static CARD: Mutex<Option<s626::Card>> = Mutex::new(None);

fn env_f64(name: &str, default: f64) -> f64 {
    env_or(name, default)
}

/// The variable `name` parsed, or `default` when it is unset or does not parse.
fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn now_ns() -> i64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec to write.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    t.tv_sec * 1_000_000_000 + t.tv_nsec
}

fn set_errno(e: c_int) -> c_int {
    // SAFETY: __errno_location returns this thread's errno.
    unsafe { *libc::__errno_location() = e };
    -1
}

/// `open(2)`: the fake device for its path, libc's open for every other.
///
/// # Safety
/// As libc's `open`. The variadic `mode` is read as a third argument, which the x86-64
/// and AArch64 Linux calling conventions pass where a fixed one would be.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn open(path: *const c_char, flags: c_int, mode: libc::mode_t) -> c_int {
    let device = std::env::var("LIECTL_S626_DEVICE").unwrap_or_else(|_| "/dev/comedi0".to_string());
    // SAFETY: `path` is a NUL-terminated string (open's contract).
    let ours = !path.is_null() && unsafe { CStr::from_ptr(path) }.to_bytes() == device.as_bytes();
    if !ours {
        // SAFETY: forwarding the caller's arguments to libc's open.
        return unsafe { real_open()(path, flags, mode) };
    }
    // A real descriptor, so that nothing else is given this number while it is open.
    // SAFETY: a constant path, opened read-write as comedi_open asks.
    let fd = unsafe { real_open()(c"/dev/null".as_ptr(), libc::O_RDWR, 0) };
    if fd >= 0 {
        let gain = env_f64("LIECTL_S626_GAIN", 2.4);
        let pulses = env_f64("LIECTL_S626_PULSES", 1000.0);
        let mut card = s626::Card::new(now_ns(), gain, pulses);
        let max_gap_ms = env_f64("LIECTL_S626_MAX_GAP_MS", 0.0);
        card.max_gap_ns = (max_gap_ms > 0.0).then_some((max_gap_ms * 1e6) as i64);
        let jump_at_ms = env_or("LIECTL_S626_JUMP_AT_MS", f64::NAN);
        card.jump = jump_at_ms.is_finite().then(|| s626::Jump {
            after_ns: (jump_at_ms * 1e6) as i64,
            channel: env_or("LIECTL_S626_JUMP_CHANNEL", 0),
            counts: env_or("LIECTL_S626_JUMP_COUNTS", 500),
        });
        *CARD.lock().unwrap_or_else(|e| e.into_inner()) = Some(card);
        DEVICE_FD.store(fd, Ordering::SeqCst);
    }
    fd
}

/// `close(2)`: closing the fake device writes the log.
///
/// # Safety
/// As libc's `close`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn close(fd: c_int) -> c_int {
    if fd >= 0
        && DEVICE_FD.compare_exchange(fd, -1, Ordering::SeqCst, Ordering::SeqCst).is_ok()
        && let Some(card) = CARD.lock().unwrap_or_else(|e| e.into_inner()).take()
    {
        write_log(&card);
    }
    // SAFETY: forwarding to libc's close.
    unsafe { real_close()(fd) }
}

fn write_log(card: &s626::Card) {
    let Ok(path) = std::env::var("LIECTL_S626_LOG") else { return };
    let (x, y) = card.truth();
    let codes = card.readback();
    let text = format!(
        "dac_codes = {} {} {} {}\ndac_writes = {}\ncounter_configs = {}\npaused_ms = {}\ntheta1 = {}\nomega1 = {}\ntheta2 = {}\nomega2 = {}\ny = {}\n",
        codes[0],
        codes[1],
        codes[2],
        codes[3],
        card.dac_writes,
        card.counter_configs,
        card.paused_ns as f64 * 1e-6,
        x[0],
        x[1],
        x[2],
        x[3],
        y
    );
    let _ = std::fs::write(path, text);
}

/// `ioctl(2)`: the fake device's requests, libc's ioctl for every other descriptor.
///
/// # Safety
/// As libc's `ioctl`; the variadic argument is read as a pointer (see [`open`]).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn ioctl(fd: c_int, request: c_ulong, arg: *mut c_void) -> c_int {
    if fd < 0 || fd != DEVICE_FD.load(Ordering::SeqCst) {
        // SAFETY: forwarding to libc's ioctl.
        return unsafe { real_ioctl()(fd, request, arg) };
    }
    let mut guard = CARD.lock().unwrap_or_else(|e| e.into_inner());
    let Some(card) = guard.as_mut() else { return set_errno(libc::ENODEV) };
    card.advance(now_ns());
    // The kernel's `unsigned int cmd`: the low 32 bits, whatever the sign extension.
    // SAFETY: `arg` points to the structure the request names (the caller's contract,
    // the ioctl's), checked non-NULL.
    match unsafe { comedi_ioctl(card, request as u32, arg) } {
        Ok(r) => r,
        Err(e) => set_errno(e),
    }
}

/// One comedi request.
///
/// # Safety
/// `arg` is NULL or points to the request's structure, whose pointers point to buffers of
/// the lengths the structure gives, as libcomedi passes them.
unsafe fn comedi_ioctl(card: &mut s626::Card, request: u32, arg: *mut c_void) -> Result<c_int, c_int> {
    let needs_arg = |r: u32| r >> 30 != 0;
    if needs_arg(request) && arg.is_null() {
        return Err(libc::EFAULT);
    }
    match request {
        COMEDI_DEVINFO => {
            // SAFETY: a DevInfo to fill.
            let info = unsafe { &mut *(arg as *mut DevInfo) };
            info.version_code = s626::VERSION_CODE;
            info.n_subdevs = s626::N_SUBDEVICES as u32;
            fill_name(&mut info.driver_name, s626::DRIVER_NAME);
            fill_name(&mut info.board_name, s626::BOARD_NAME);
            // No IRQ, so no command-capable read subdevice (`if (dev->irq)` in attach).
            info.read_subdevice = -1;
            info.write_subdevice = -1;
            info.unused = [0; 30];
            Ok(0)
        }
        COMEDI_SUBDINFO => {
            // SAFETY: an array of n_subdevs SubdInfo (comedi_open allocates it so).
            let infos = unsafe { std::slice::from_raw_parts_mut(arg as *mut SubdInfo, s626::N_SUBDEVICES) };
            for (i, (info, s)) in infos.iter_mut().zip(s626::SUBDEVICES.iter()).enumerate() {
                *info = SubdInfo {
                    kind: s.kind,
                    n_chan: s.channels,
                    subd_flags: s.flags,
                    timer_type: 0,
                    len_chanlist: if s.kind == s626::SUBD_AI { s.channels } else { 1 },
                    maxdata: s.maxdata,
                    flags: 0,
                    range_type: s626::range_type(i),
                    settling_time_0: 0,
                    insn_bits_support: if s.insn_bits { s626::COMEDI_SUPPORTED } else { s626::COMEDI_UNSUPPORTED },
                    unused: [0; 8],
                };
            }
            Ok(0)
        }
        COMEDI_CHANINFO => {
            // SAFETY: a ChanInfo to read.
            let info = unsafe { &*(arg as *const ChanInfo) };
            if info.subdev as usize >= s626::N_SUBDEVICES {
                return Err(libc::EINVAL);
            }
            // The s626 has no per-channel maxdata, flags or ranges: do_chaninfo_ioctl
            // refuses a list it cannot fill, and libcomedi asks for none.
            if !info.maxdata_list.is_null() || !info.flaglist.is_null() || !info.rangelist.is_null() {
                return Err(libc::EINVAL);
            }
            Ok(0)
        }
        COMEDI_RANGEINFO => {
            // SAFETY: a RangeInfo to read.
            let info = unsafe { &*(arg as *const RangeInfo) };
            let table = s626::range_table(info.range_type)?;
            if info.range_ptr.is_null() {
                return Err(libc::EFAULT);
            }
            // SAFETY: libcomedi allocates RANGE_LENGTH(range_type) kranges, checked above
            // to be the table's length.
            let out = unsafe { std::slice::from_raw_parts_mut(info.range_ptr as *mut KRange, table.len()) };
            for (k, &(min, max, flags)) in out.iter_mut().zip(table) {
                *k = KRange { min, max, flags };
            }
            Ok(0)
        }
        COMEDI_INSN => {
            // SAFETY: an Insn whose data has n words.
            let insn = unsafe { &mut *(arg as *mut Insn) };
            // SAFETY: as above.
            unsafe { instruction(card, insn) }?;
            // do_insn_ioctl returns insn->n.
            Ok(insn.n as c_int)
        }
        COMEDI_INSNLIST => {
            // SAFETY: an InsnList of n_insns Insns.
            let list = unsafe { &*(arg as *const InsnList) };
            if list.insns.is_null() && list.n_insns > 0 {
                return Err(libc::EFAULT);
            }
            for i in 0..list.n_insns as usize {
                // SAFETY: the list's i-th instruction.
                let insn = unsafe { &mut *list.insns.add(i) };
                if insn.n > s626::MAX_SAMPLES {
                    return Err(libc::EINVAL);
                }
                // SAFETY: as above.
                unsafe { instruction(card, insn) }?;
            }
            // do_insnlist_ioctl returns the number of instructions done.
            Ok(list.n_insns as c_int)
        }
        // Auto-configured by PCI, already attached: do_devconfig_ioctl refuses.
        COMEDI_DEVCONFIG => Err(libc::EBUSY),
        COMEDI_LOCK | COMEDI_UNLOCK => {
            if arg as usize >= s626::N_SUBDEVICES {
                Err(libc::EINVAL)
            } else {
                Ok(0)
            }
        }
        // Without an IRQ no subdevice has an asynchronous command.
        COMEDI_CMD | COMEDI_CMDTEST => Err(libc::EIO),
        COMEDI_CANCEL | COMEDI_POLL => Err(libc::EINVAL),
        COMEDI_BUFCONFIG | COMEDI_BUFINFO => {
            // do_bufconfig/do_bufinfo_ioctl on a subdevice without async: sizes 0.
            let words = if request == COMEDI_BUFCONFIG { 8 } else { 11 };
            // SAFETY: a BufConfig or BufInfo of `words` u32s; the subdevice stays.
            let w = unsafe { std::slice::from_raw_parts_mut(arg as *mut u32, words) };
            w[1..].iter_mut().for_each(|v| *v = 0);
            Ok(0)
        }
        _ => Err(libc::ENOTTY),
    }
}

fn fill_name(out: &mut [c_char; 20], name: &str) {
    *out = [0; 20];
    for (o, b) in out.iter_mut().zip(name.bytes().take(19)) {
        *o = b as c_char;
    }
}

/// `parse_insn`: the core's special instructions here, a subdevice's in [`s626::Card`].
///
/// # Safety
/// `insn.data` points to `insn.n` words (or n is 0).
unsafe fn instruction(card: &mut s626::Card, insn: &mut Insn) -> Result<u32, c_int> {
    let n = insn.n as usize;
    if n > 0 && insn.data.is_null() {
        return Err(libc::EFAULT);
    }
    let data: &mut [u32] = if n == 0 {
        &mut []
    } else {
        // SAFETY: the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(insn.data, n) }
    };
    match insn.insn {
        s626::INSN_GTOD => {
            // "if (insn->n != 2) { ret = -EINVAL; break; }": seconds and microseconds.
            if n != 2 {
                return Err(libc::EINVAL);
            }
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
            data[0] = now.as_secs() as u32;
            data[1] = now.subsec_micros();
            Ok(2)
        }
        s626::INSN_WAIT => {
            // "if (insn->n != 1 || data[0] >= 100000)": a delay of data[0] ns.
            if n != 1 || data[0] >= 100_000 {
                return Err(libc::EINVAL);
            }
            std::thread::sleep(std::time::Duration::from_nanos(u64::from(data[0])));
            Ok(1)
        }
        _ => {
            card.subdevice_insn(&mut s626::Insn { insn: insn.insn, subdev: insn.subdev, chanspec: insn.chanspec, data })
        }
    }
}
