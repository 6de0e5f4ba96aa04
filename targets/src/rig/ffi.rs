//! Every call into C that `liectl run` makes: comedilib, loaded at run time, and libc's
//! real-time calls (the monotonic clock, absolute sleeps, the scheduler, memory locking,
//! signals). Each is wrapped in a safe function here, and nothing else in liectl uses
//! `unsafe`.
//!
//! Why comedilib is loaded with `dlopen` (the `libloading` crate) rather than linked:
//! building liectl and running `liectl sim` must not need libcomedi on the machine, and
//! `liectl run` must say plainly when it is missing. The declarations below are written by
//! hand from comedilib 0.11's `comedilib.h` and `comedi.h` (no crate exists); they are the
//! library's stable ABI (`comedi_open@@v0.7.18` and so on, the default versions `dlsym`
//! returns).
//!
//! Invariant: a [`Device`] is open from [`Comedi::open`] until it is dropped, and the
//! library outlives every device (a device borrows it).
// The workspace denies `unsafe_code`; this module is the one place that must call C.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicI32, Ordering};

/// The shared object comedilib's package installs (`libcomedi0` on Debian).
pub const LIBRARY: &str = "libcomedi.so.0";

/// The environment variable that names another comedilib to load (a path, or a name the
/// dynamic loader searches for): a comedilib built from source, say.
pub const LIBRARY_VARIABLE: &str = "LIECTL_COMEDILIB";

/// The library [`Comedi::load`] loads: [`LIBRARY_VARIABLE`] if set, else [`LIBRARY`].
pub fn library_name() -> std::ffi::OsString {
    std::env::var_os(LIBRARY_VARIABLE).filter(|v| !v.is_empty()).unwrap_or_else(|| LIBRARY.into())
}

/// `lsampl_t`.
pub type Sample = c_uint;

/// `comedi_range`: a range of a channel in physical units.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
    /// `UNIT_volt` (0), `UNIT_mA` (1) or `UNIT_none` (2).
    pub unit: c_uint,
}

/// `UNIT_volt`.
pub const UNIT_VOLT: c_uint = 0;

/// `comedi_insn` (`comedi.h`).
#[repr(C)]
struct Insn {
    insn: c_uint,
    n: c_uint,
    data: *mut Sample,
    subdev: c_uint,
    chanspec: c_uint,
    unused: [c_uint; 3],
}

/// `INSN_CONFIG = 3 | INSN_MASK_READ | INSN_MASK_WRITE`.
const INSN_CONFIG: c_uint = 3 | 0x0400_0000 | 0x0800_0000;

/// `CR_PACK(chan, rng, aref)`.
pub fn chanspec(channel: u32, range: u32, aref: u32) -> c_uint {
    ((aref & 0x3) << 24) | ((range & 0xff) << 16) | (channel & 0xffff)
}

/// `AREF_GROUND`, the reference the s626's outputs use.
pub const AREF_GROUND: u32 = 0;
/// `AREF_OTHER`, the reference the s626 driver's counter example uses.
pub const AREF_OTHER: u32 = 3;

/// A subdevice type (`enum comedi_subdevice_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubdeviceKind {
    AnalogInput = 1,
    AnalogOutput = 2,
    Counter = 6,
}

impl SubdeviceKind {
    pub fn describe(self) -> &'static str {
        match self {
            SubdeviceKind::AnalogInput => "analog input",
            SubdeviceKind::AnalogOutput => "analog output",
            SubdeviceKind::Counter => "counter",
        }
    }
}

/// An error comedilib reported: its `comedi_errno()` and `comedi_strerror()`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error {
    /// The errno (a libc one such as 2 = ENOENT, or one of comedilib's own, above 0x1000).
    pub errno: i32,
    pub message: String,
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (errno {})", self.message, self.errno)
    }
}

/// comedilib's functions, resolved once.
struct Functions {
    open: unsafe extern "C" fn(*const c_char) -> *mut c_void,
    close: unsafe extern "C" fn(*mut c_void) -> c_int,
    errno: unsafe extern "C" fn() -> c_int,
    strerror: unsafe extern "C" fn(c_int) -> *const c_char,
    driver_name: unsafe extern "C" fn(*mut c_void) -> *const c_char,
    board_name: unsafe extern "C" fn(*mut c_void) -> *const c_char,
    find_subdevice_by_type: unsafe extern "C" fn(*mut c_void, c_int, c_uint) -> c_int,
    n_channels: unsafe extern "C" fn(*mut c_void, c_uint) -> c_int,
    maxdata: unsafe extern "C" fn(*mut c_void, c_uint, c_uint) -> Sample,
    range: unsafe extern "C" fn(*mut c_void, c_uint, c_uint, c_uint) -> *mut Range,
    to_phys: unsafe extern "C" fn(Sample, *mut Range, Sample) -> f64,
    from_phys: unsafe extern "C" fn(f64, *mut Range, Sample) -> Sample,
    data_read: unsafe extern "C" fn(*mut c_void, c_uint, c_uint, c_uint, c_uint, *mut Sample) -> c_int,
    data_write: unsafe extern "C" fn(*mut c_void, c_uint, c_uint, c_uint, c_uint, Sample) -> c_int,
    do_insn: unsafe extern "C" fn(*mut c_void, *mut Insn) -> c_int,
}

/// comedilib, loaded.
pub struct Comedi {
    functions: Functions,
    // Kept loaded for as long as the function pointers above are used.
    _library: libloading::Library,
}

impl std::fmt::Debug for Comedi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Comedi")
    }
}

impl Comedi {
    /// Loads [`library_name`] and resolves the functions liectl uses; the error says what
    /// failed (the library missing, or a function it lacks).
    pub fn load() -> Result<Comedi, String> {
        // SAFETY: loading libcomedi runs its ELF constructors, which only set up the
        // library's own state (comedilib has no global constructors with side effects
        // beyond libc's).
        let library = unsafe { libloading::Library::new(library_name()) }.map_err(|e| e.to_string())?;
        macro_rules! resolve {
            ($name:literal) => {
                // SAFETY: the symbol is comedilib's function of that name, whose C
                // signature (comedilib.h) is the field's type it is assigned to.
                *unsafe { library.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| format!("`{}` in {LIBRARY}: {e}", $name))?
            };
        }
        let functions = Functions {
            open: resolve!("comedi_open"),
            close: resolve!("comedi_close"),
            errno: resolve!("comedi_errno"),
            strerror: resolve!("comedi_strerror"),
            driver_name: resolve!("comedi_get_driver_name"),
            board_name: resolve!("comedi_get_board_name"),
            find_subdevice_by_type: resolve!("comedi_find_subdevice_by_type"),
            n_channels: resolve!("comedi_get_n_channels"),
            maxdata: resolve!("comedi_get_maxdata"),
            range: resolve!("comedi_get_range"),
            to_phys: resolve!("comedi_to_phys"),
            from_phys: resolve!("comedi_from_phys"),
            data_read: resolve!("comedi_data_read"),
            data_write: resolve!("comedi_data_write"),
            do_insn: resolve!("comedi_do_insn"),
        };
        Ok(Comedi { functions, _library: library })
    }

    /// `comedi_open(path)`: the device, or comedilib's error (errno 2 for a missing file).
    pub fn open(&self, path: &Path) -> Result<Device<'_>, Error> {
        let text = path.to_string_lossy();
        let c_path = CString::new(text.as_bytes())
            .map_err(|_| Error { errno: libc::EINVAL, message: "the path holds a NUL byte".to_string() })?;
        // SAFETY: `c_path` is a NUL-terminated string that lives across the call;
        // comedi_open returns NULL or a handle that we own until comedi_close.
        let handle = unsafe { (self.functions.open)(c_path.as_ptr()) };
        match NonNull::new(handle) {
            Some(handle) => Ok(Device { comedi: self, handle }),
            None => Err(self.last_error()),
        }
    }

    /// The error of the last call that failed (comedilib keeps it per thread).
    fn last_error(&self) -> Error {
        // SAFETY: comedi_errno takes no arguments and reads comedilib's thread-local errno.
        let errno = unsafe { (self.functions.errno)() };
        // SAFETY: comedi_strerror returns a pointer to a static NUL-terminated message
        // (or NULL, handled) for any errno.
        let message = unsafe { text((self.functions.strerror)(errno)) };
        Error { errno, message: message.unwrap_or_else(|| "unknown error".to_string()) }
    }

    /// `comedi_from_phys(value, range, maxdata)`: the code for a physical value (clamped
    /// to 0..=maxdata, rounded to nearest).
    pub fn from_phys(&self, value: f64, range: &Range, maxdata: Sample) -> Sample {
        let mut range = *range;
        // SAFETY: comedi_from_phys only reads the range it is given, a valid comedi_range
        // that lives across the call.
        unsafe { (self.functions.from_phys)(value, &mut range, maxdata) }
    }

    /// `comedi_to_phys(code, range, maxdata)`: the physical value of a code (NaN for the
    /// end codes, comedilib's default out-of-range behaviour).
    pub fn to_phys(&self, code: Sample, range: &Range, maxdata: Sample) -> f64 {
        let mut range = *range;
        // SAFETY: as in `from_phys`.
        unsafe { (self.functions.to_phys)(code, &mut range, maxdata) }
    }
}

/// # Safety
/// `p` is NULL or points to a NUL-terminated string.
unsafe fn text(p: *const c_char) -> Option<String> {
    // SAFETY: the caller's contract.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// An open comedi device (`comedi_t *`), closed on drop.
pub struct Device<'c> {
    comedi: &'c Comedi,
    handle: NonNull<c_void>,
}

impl std::fmt::Debug for Device<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device").field("driver", &self.driver_name()).finish()
    }
}

impl Device<'_> {
    fn ptr(&self) -> *mut c_void {
        self.handle.as_ptr()
    }

    /// `comedi_get_driver_name` (`"s626"`).
    pub fn driver_name(&self) -> String {
        // SAFETY: the handle is open; the result is a string inside it (or NULL).
        unsafe { text((self.comedi.functions.driver_name)(self.ptr())) }.unwrap_or_default()
    }

    /// `comedi_get_board_name`.
    pub fn board_name(&self) -> String {
        // SAFETY: as in `driver_name`.
        unsafe { text((self.comedi.functions.board_name)(self.ptr())) }.unwrap_or_default()
    }

    /// `comedi_find_subdevice_by_type(kind, 0)`: the first subdevice of that type.
    pub fn find_subdevice(&self, kind: SubdeviceKind) -> Option<u32> {
        // SAFETY: the handle is open; the call only reads its subdevice table.
        let index = unsafe { (self.comedi.functions.find_subdevice_by_type)(self.ptr(), kind as c_int, 0) };
        u32::try_from(index).ok()
    }

    /// `comedi_get_n_channels`.
    pub fn channels(&self, subdevice: u32) -> Option<u32> {
        // SAFETY: the handle is open; an invalid subdevice gives -1.
        let n = unsafe { (self.comedi.functions.n_channels)(self.ptr(), subdevice) };
        u32::try_from(n).ok()
    }

    /// `comedi_get_maxdata` (0 for an invalid channel).
    pub fn maxdata(&self, subdevice: u32, channel: u32) -> Sample {
        // SAFETY: the handle is open; an invalid channel gives 0.
        unsafe { (self.comedi.functions.maxdata)(self.ptr(), subdevice, channel) }
    }

    /// `comedi_get_range`: a copy of the range (`None` for an invalid one).
    pub fn range(&self, subdevice: u32, channel: u32, range: u32) -> Option<Range> {
        // SAFETY: the handle is open; the result is NULL or points into the handle's
        // range table, read at once.
        let p = unsafe { (self.comedi.functions.range)(self.ptr(), subdevice, channel, range) };
        // SAFETY: non-NULL, it points to a comedi_range owned by the open handle.
        (!p.is_null()).then(|| unsafe { *p })
    }

    /// `comedi_data_read`: one sample.
    pub fn read(&self, subdevice: u32, channel: u32, range: u32, aref: u32) -> Result<Sample, Error> {
        let mut data: Sample = 0;
        // SAFETY: the handle is open and `data` is a valid lsampl_t for the call to write.
        let r = unsafe { (self.comedi.functions.data_read)(self.ptr(), subdevice, channel, range, aref, &mut data) };
        if r < 0 { Err(self.comedi.last_error()) } else { Ok(data) }
    }

    /// `comedi_data_write`: one sample.
    pub fn write(&self, subdevice: u32, channel: u32, range: u32, aref: u32, code: Sample) -> Result<(), Error> {
        // SAFETY: the handle is open; the data is passed by value.
        let r = unsafe { (self.comedi.functions.data_write)(self.ptr(), subdevice, channel, range, aref, code) };
        if r < 0 { Err(self.comedi.last_error()) } else { Ok(()) }
    }

    /// `comedi_do_insn` with `INSN_CONFIG` and the one data word `value`, the way the s626
    /// driver configures a counter: `data[0]` is the value preloaded into the counter
    /// (`s626_enc_insn_config`: "insn.n=1; //number of operation (must be 1)").
    pub fn configure(&self, subdevice: u32, channel: u32, aref: u32, value: Sample) -> Result<(), Error> {
        let mut data = [value];
        let mut insn = Insn {
            insn: INSN_CONFIG,
            n: 1,
            data: data.as_mut_ptr(),
            subdev: subdevice,
            chanspec: chanspec(channel, 0, aref),
            unused: [0; 3],
        };
        // SAFETY: the handle is open; `insn` and the data word it points to live across
        // the call, and `n` is the data's length.
        let r = unsafe { (self.comedi.functions.do_insn)(self.ptr(), &mut insn) };
        if r < 0 { Err(self.comedi.last_error()) } else { Ok(()) }
    }
}

impl Drop for Device<'_> {
    fn drop(&mut self) {
        // SAFETY: the handle is open (owned by self) and is not used after this.
        unsafe { (self.comedi.functions.close)(self.ptr()) };
    }
}

/// Nanoseconds on `CLOCK_MONOTONIC`.
// `time_t` and `c_long` are i64 here, i32 on 32-bit targets.
#[allow(clippy::useless_conversion)]
pub fn monotonic_ns() -> i64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec to write; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    i64::from(t.tv_sec) * 1_000_000_000 + i64::from(t.tv_nsec)
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` (`clock_nanosleep` with
/// `TIMER_ABSTIME`: no drift, however long the sample took). A signal ends the sleep early
/// if it asked the loop to stop; otherwise the sleep goes on.
pub fn sleep_until(deadline_ns: i64) {
    let t = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `t` is a valid timespec; the remainder pointer may be NULL with
        // TIMER_ABSTIME.
        let r = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &t, std::ptr::null_mut()) };
        if r != libc::EINTR || stop_signal().is_some() {
            return;
        }
    }
}

/// `sched_setscheduler(0, SCHED_FIFO, priority)`; the error is the errno (EPERM without
/// `CAP_SYS_NICE` or an `rtprio` limit).
pub fn set_fifo_priority(priority: i32) -> Result<(), i32> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` is a valid sched_param; pid 0 is this process.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 { Ok(()) } else { Err(errno()) }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page faults in the loop; the error is the
/// errno (EPERM, or ENOMEM under a low `memlock` limit).
pub fn lock_memory() -> Result<(), i32> {
    // SAFETY: mlockall takes flags only.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 { Ok(()) } else { Err(errno()) }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// The signal that asked the loop to stop (0: none).
static STOP: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_stop_signal(signal: c_int) {
    // Only an atomic store: async-signal-safe.
    STOP.store(signal, Ordering::SeqCst);
}

/// Makes SIGINT (Ctrl-C) and SIGTERM ask the loop to stop ([`stop_signal`]) instead of
/// killing the process, so that it ends by writing 0 V.
pub fn catch_stop_signals() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid (empty mask, no flags); the handler only
        // stores an atomic, which is async-signal-safe. Without SA_RESTART, the sleep is
        // interrupted and sees the request.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_stop_signal as extern "C" fn(c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

/// The signal that asked the loop to stop, if one did.
pub fn stop_signal() -> Option<i32> {
    match STOP.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The errno's name and message, as `strerror` gives it.
pub fn describe_errno(errno: i32) -> String {
    std::io::Error::from_raw_os_error(errno).to_string()
}
