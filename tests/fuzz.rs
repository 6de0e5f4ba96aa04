//! The mutation fuzzer's checks, shared by the `fuzz` binary (`bin/fuzz.rs`, which makes
//! the inputs) and `tests/fuzz_crashers.rs` (which replays the minimized failures it kept
//! in `tests/fuzz/crashers/`).
//!
//! One input runs in-process through the whole pipeline, `liectl_dsl::compile` (parse,
//! check, analysis, synthesis, lowering) and then `liectl_dsl::emit::file`, on a
//! [`Runner`]'s worker thread, under a time and a memory [`Budget`]. Anything but a
//! compiled model whose numbers are all finite, or a refusal that carries an error and
//! renders, is a [`Failure`]:
//!
//! - `panic`: a panic anywhere in the pipeline (or in rendering its diagnostics);
//! - `hang`: more than [`Budget::time`] for one input;
//! - `memory`: more than [`Budget::memory`] heap bytes live at once, counted by
//!   [`CountingAllocator`] (which the binary and the test install as their global allocator);
//! - `nonfinite`: a compiled model that carries a number that is not finite, silently: a
//!   constant of one of its programs, a gain, a parameter's default, a `const`, an input's
//!   limit or a state's range, or `INFINITY`/`NAN` in the emitted text beyond an unlimited
//!   input's bounds;
//! - `no-error`: a refusal without an error among its diagnostics;
//! - `bad-span`: a diagnostic whose span is not a range of the file's characters (it
//!   cannot point at a line and column);
//! - `invalid-rust`: emitted code that does not parse as Rust;
//! - `crash`: the process died (a stack overflow, an abort); only a supervising process
//!   sees it, as the binary does.
//!
//! Each failure has a signature (a panic's location, a non-finite number's place) that the
//! minimizer keeps, so that a minimized input still shows the same bug.
//!
//! **Invariant:** a thread that exceeded the time or memory budget cannot be stopped; the
//! [`Runner`] that owns it refuses further inputs, and its owner must exit soon.

pub mod minimize;
pub mod mutate;

use liectl_dsl::Compiled;
use liectl_dsl::source::SourceFile;
use liectl_dsl::sym::{Number, Operand, Program};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::RefCell;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Once, mpsc};
use std::time::{Duration, Instant};

/// The name every input is compiled under (it appears in diagnostics and in the emitted
/// code's docs).
pub const SOURCE_NAME: &str = "fuzz.lie";

/// The thread inputs run on; the panic hook stays silent on it alone.
const WORKER_THREAD: &str = "fuzz-input";

/// The worker thread's stack: the 8 MiB of a main thread, what `liectl` runs the pipeline on.
const WORKER_STACK: usize = 8 << 20;

/// How often a waiting [`Runner`] looks at the clock and the live heap.
const POLL: Duration = Duration::from_millis(20);

/// What one input may cost.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Wall time for the whole pipeline, emit included.
    pub time: Duration,
    /// Heap bytes live at once beyond what was live when the input started. Twice this
    /// is a hard limit: past it the allocator refuses, and the process aborts.
    pub memory: usize,
}

impl Default for Budget {
    fn default() -> Budget {
        Budget { time: Duration::from_secs(10), memory: 2 << 30 }
    }
}

/// How an input that did not fail ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Compiled and emitted, every number finite.
    Compiled,
    /// Refused with errors that render.
    Refused,
}

/// The kinds of failure, as named in crasher files (`<class>-<hash>.lie`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Class {
    Panic,
    Hang,
    Memory,
    NonFinite,
    NoError,
    BadSpan,
    InvalidRust,
    Crash,
}

impl Class {
    pub const ALL: [Class; 8] = [
        Class::Panic,
        Class::Hang,
        Class::Memory,
        Class::NonFinite,
        Class::NoError,
        Class::BadSpan,
        Class::InvalidRust,
        Class::Crash,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Class::Panic => "panic",
            Class::Hang => "hang",
            Class::Memory => "memory",
            Class::NonFinite => "nonfinite",
            Class::NoError => "no-error",
            Class::BadSpan => "bad-span",
            Class::InvalidRust => "invalid-rust",
            Class::Crash => "crash",
        }
    }

    pub fn from_name(name: &str) -> Option<Class> {
        Class::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether the failure leaves a thread that cannot be stopped (or no process at all):
    /// it is minimized in fresh processes, one per candidate.
    pub fn is_fatal(self) -> bool {
        matches!(self, Class::Hang | Class::Memory | Class::Crash)
    }
}

impl fmt::Display for Class {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// A failed input: its class, the signature the minimizer keeps, and a line for people.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    pub class: Class,
    /// What tells two failures of one class apart: `dsl/src/check/mod.rs:412:21` for a
    /// panic, `gain (inf)` for a non-finite gain. It has no tab or newline.
    pub signature: String,
    /// The panic's message, the value and where it was.
    pub detail: String,
}

impl Failure {
    pub fn new(class: Class, signature: impl Into<String>, detail: impl Into<String>) -> Failure {
        let clean = |s: String| s.replace(['\t', '\n', '\r'], " ");
        Failure { class, signature: clean(signature.into()), detail: clean(detail.into()) }
    }

    /// Whether `other` is the same bug: same class and signature.
    pub fn same(&self, other: &Failure) -> bool {
        self.class == other.class && self.signature == other.signature
    }

    /// One line, `class<TAB>signature<TAB>detail`, that [`Failure::parse`] reads back.
    pub fn line(&self) -> String {
        format!("{}\t{}\t{}", self.class, self.signature, self.detail)
    }

    pub fn parse(line: &str) -> Option<Failure> {
        let mut parts = line.splitn(3, '\t');
        let class = Class::from_name(parts.next()?)?;
        let signature = parts.next()?.to_string();
        Some(Failure { class, signature, detail: parts.next().unwrap_or("").to_string() })
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} at {}: {}", self.class, self.signature, self.detail)
    }
}

/// Runs `text` through the pipeline on the current thread, with no budget: a panic
/// propagates. `after_phase` is called after compiling and after emitting (the memory
/// check); a failure it returns ends the run.
pub fn pipeline(text: &str, after_phase: &dyn Fn() -> Option<Failure>) -> Result<Outcome, Failure> {
    let file = SourceFile::new(SOURCE_NAME, text);
    let result = liectl_dsl::compile(&file, &Default::default());
    if let Some(failure) = after_phase() {
        return Err(failure);
    }
    let compiled = match result {
        Ok(compiled) => compiled,
        Err(diags) => {
            check_spans(&file, diags.iter())?;
            if !diags.has_errors() {
                let what: Vec<String> = diags.iter().map(|d| d.message.clone()).collect();
                return Err(Failure::new(Class::NoError, "no-error", format!("diagnostics: {what:?}")));
            }
            let rendered = liectl_dsl::diag::render_plain(&file, diags.iter());
            if !rendered.contains("error") {
                return Err(Failure::new(Class::NoError, "unrendered", format!("rendered as {rendered:?}")));
            }
            return Ok(Outcome::Refused);
        }
    };
    check_spans(&file, compiled.analyzed.diagnostics.iter())?;
    non_finite_number(&compiled)?;
    let code = liectl_dsl::emit::file(&compiled, SOURCE_NAME, None)
        .map_err(|e| Failure::new(Class::InvalidRust, "invalid-rust", e.to_string()))?;
    if let Some(failure) = after_phase() {
        return Err(failure);
    }
    non_finite_text(&compiled, &code)?;
    Ok(Outcome::Compiled)
}

/// Every label of every diagnostic must be a range of whole characters of the file, or
/// it cannot be shown at a line and column.
fn check_spans<'a>(
    file: &SourceFile,
    diagnostics: impl Iterator<Item = &'a liectl_dsl::diag::Diagnostic>,
) -> Result<(), Failure> {
    for d in diagnostics {
        for label in &d.labels {
            let range = label.span.range();
            let fits = range.start <= range.end
                && range.end <= file.text.len()
                && file.text.is_char_boundary(range.start)
                && file.text.is_char_boundary(range.end);
            if !fits {
                return Err(Failure::new(
                    Class::BadSpan,
                    "bad-span",
                    format!("`{}` at bytes {range:?} of {}", d.message, file.text.len()),
                ));
            }
        }
    }
    Ok(())
}

/// The first number of the compiled model that is not finite, by where it is.
fn non_finite_number(compiled: &Compiled) -> Result<(), Failure> {
    let model = &compiled.analyzed.model;
    let ir = &compiled.ir;
    let fail = |place: &str, name: &str, value: f64| {
        let kind = if value.is_nan() { "nan" } else { "inf" };
        Err(Failure::new(Class::NonFinite, format!("{place} ({kind})"), format!("{place} `{name}` = {value}")))
    };
    for p in &model.params {
        if !finite(p.value) {
            return fail("param default", &p.name, p.value.to_f64());
        }
    }
    for c in &model.consts {
        if !finite(c.value) {
            return fail("const", &c.name, c.value.to_f64());
        }
    }
    for u in &model.inputs {
        if let Some((lo, hi)) = u.range {
            for v in [lo, hi] {
                if !v.is_finite() {
                    return fail("input limit", &u.name, v);
                }
            }
        }
    }
    for x in &model.states {
        if let Some((lo, hi)) = x.range {
            for v in [lo, hi] {
                if !v.is_finite() {
                    return fail("state range", &x.name, v);
                }
            }
        }
    }
    let mut programs: Vec<(String, &Program)> = vec![
        ("dynamics".into(), &ir.dynamics),
        ("plant".into(), &ir.plant.program),
        ("output".into(), &ir.output),
        ("lie".into(), &ir.lie),
    ];
    if let Some(p) = &ir.dynamics_with_disturbances {
        programs.push(("dynamics with disturbances".into(), p));
    }
    for c in &ir.controllers {
        programs.push((format!("{} step", c.controller.type_name), &c.program));
    }
    for (place, program) in programs {
        let constants = program.instructions.iter().flat_map(|op| op.operands()).chain(program.outputs.iter().copied());
        for operand in constants {
            let Operand::Const(n) = operand else { continue };
            if !finite(n) {
                let kind = if place.ends_with(" step") { "controller program" } else { "program" };
                return fail(&format!("{kind} constant"), &place, n.to_f64());
            }
        }
    }
    for c in &ir.controllers {
        for (name, value) in &c.gains {
            if !finite(*value) {
                return fail("gain", &format!("{}.{name}", c.controller.name), value.to_f64());
            }
        }
        if !finite(c.controller.min_rcond) {
            return fail("min_rcond", &c.controller.name, c.controller.min_rcond.to_f64());
        }
        let finish: Vec<Number> = match &c.finish {
            liectl_dsl::ir::Finish::Fl { integral } => integral.iter().flatten().copied().collect(),
            liectl_dsl::ir::Finish::Sta { a, w, integral } => {
                a.iter().chain(w).chain(integral.iter().flatten()).copied().collect()
            }
            liectl_dsl::ir::Finish::Pid { ki } => vec![*ki],
        };
        if let Some(n) = finish.into_iter().find(|&n| !finite(n)) {
            return fail("runtime gain", &c.controller.name, n.to_f64());
        }
    }
    Ok(())
}

fn finite(n: Number) -> bool {
    n.to_f64().is_finite()
}

/// `INFINITY`, `NEG_INFINITY` or `NAN` in the emitted text beyond the one pair each input
/// without limits is given (`(NEG_INFINITY, INFINITY)`: it saturates nothing).
fn non_finite_text(compiled: &Compiled, code: &str) -> Result<(), Failure> {
    let count =
        |what: &str| ["f64::", "f32::"].iter().map(|t| code.matches(&format!("{t}{what}")).count()).sum::<usize>();
    let unlimited = compiled.analyzed.model.inputs.iter().filter(|u| u.range.is_none()).count();
    let (neg, pos, nan) = (count("NEG_INFINITY"), count("INFINITY"), count("NAN"));
    if nan > 0 {
        return Err(Failure::new(Class::NonFinite, "emitted text (nan)", format!("{nan} NAN in the emitted code")));
    }
    if neg > unlimited || pos > unlimited {
        return Err(Failure::new(
            Class::NonFinite,
            "emitted text (inf)",
            format!("{pos} INFINITY, {neg} NEG_INFINITY in the emitted code, {unlimited} unlimited inputs"),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The memory budget.

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// A global allocator that counts live heap bytes (and their peak) and refuses an
/// allocation past a hard limit, which aborts the process with Rust's "memory allocation
/// of N bytes failed" (a supervising process reads it as the `memory` class). Install it
/// with `#[global_allocator] static A: CountingAllocator = CountingAllocator;`; a
/// [`Runner`] sets the limit.
#[derive(Debug)]
pub struct CountingAllocator;

impl CountingAllocator {
    fn reserve(size: usize) -> bool {
        let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
        if live > LIMIT.load(Ordering::Relaxed) {
            LIVE.fetch_sub(size, Ordering::Relaxed);
            return false;
        }
        if live > PEAK.load(Ordering::Relaxed) {
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        true
    }
}

// SAFETY: every call is forwarded to the system allocator with the caller's arguments; the
// additions are the counters and the refusal, which returns null as `alloc` may.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !Self::reserve(layout.size()) {
            return std::ptr::null_mut();
        }
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        let ptr = unsafe { System.alloc(layout) };
        if ptr.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !Self::reserve(layout.size()) {
            return std::ptr::null_mut();
        }
        // SAFETY: the caller's contract for `alloc_zeroed` is passed on as is.
        let ptr = unsafe { System.alloc_zeroed(layout) };
        if ptr.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        ptr
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract for `dealloc` is passed on as is.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old && !Self::reserve(new_size - old) {
            return std::ptr::null_mut();
        }
        // SAFETY: the caller's contract for `realloc` is passed on as is.
        let new = unsafe { System.realloc(ptr, layout, new_size) };
        if new.is_null() {
            if new_size > old {
                LIVE.fetch_sub(new_size - old, Ordering::Relaxed);
            }
        } else if new_size < old {
            LIVE.fetch_sub(old - new_size, Ordering::Relaxed);
        }
        new
    }
}

/// Heap bytes live now (zero unless [`CountingAllocator`] is the global allocator).
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}

// ---------------------------------------------------------------------------------------
// Panics.

thread_local! {
    /// Where the last panic on this thread was, and what it said.
    static LAST_PANIC: RefCell<Option<(String, String)>> = const { RefCell::new(None) };
}

/// Installs, once, a panic hook that records a panic on the worker thread (its location
/// and message, for the failure's signature) instead of printing it; panics elsewhere
/// are printed as before.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if std::thread::current().name() != Some(WORKER_THREAD) {
                return previous(info);
            }
            let location = info.location().map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()));
            let payload = info.payload();
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(a panic without a message)".into());
            LAST_PANIC.with(|p| *p.borrow_mut() = Some((location.unwrap_or_else(|| "unknown".into()), message)));
        }));
    });
}

/// The signature of a panic's location: the path from the crate's directory on
/// (`dsl/src/check/mod.rs:412:21`), so that it reads the same from any checkout.
fn panic_signature(location: &str) -> String {
    let path = location.replace('\\', "/");
    for marker in ["/dsl/", "/runtime/", "/tests/", "/targets/", "/codegen-macros/"] {
        if let Some(i) = path.find(marker) {
            return path[i + 1..].to_string();
        }
    }
    path
}

// ---------------------------------------------------------------------------------------
// The runner.

/// Runs inputs one at a time on a worker thread, under a [`Budget`].
#[derive(Debug)]
pub struct Runner {
    budget: Budget,
    jobs: mpsc::Sender<Job>,
    done: mpsc::Receiver<Result<Outcome, Failure>>,
    stuck: bool,
}

#[derive(Debug)]
struct Job {
    text: String,
    base: usize,
}

impl Runner {
    /// Starts the worker thread, installs the panic hook, and sets the allocator's hard
    /// limit to twice the memory budget above what is live now.
    pub fn new(budget: Budget) -> Runner {
        install_panic_hook();
        LIMIT.store(live_bytes().saturating_add(budget.memory.saturating_mul(2)), Ordering::Relaxed);
        let (jobs, inbox) = mpsc::channel::<Job>();
        let (outbox, done) = mpsc::channel();
        let memory = budget.memory;
        std::thread::Builder::new()
            .name(WORKER_THREAD.into())
            .stack_size(WORKER_STACK)
            .spawn(move || {
                for job in inbox {
                    let base = job.base;
                    let over = move || {
                        let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
                        (peak > memory).then(|| memory_failure(peak, memory))
                    };
                    let result = match catch_unwind(AssertUnwindSafe(|| pipeline(&job.text, &over))) {
                        Ok(result) => result,
                        Err(_) => {
                            let (location, message) = LAST_PANIC
                                .with(|p| p.borrow_mut().take())
                                .unwrap_or_else(|| ("unknown".into(), "(no panic recorded)".into()));
                            Err(Failure::new(Class::Panic, panic_signature(&location), message))
                        }
                    };
                    drop(job);
                    if outbox.send(result).is_err() {
                        return;
                    }
                }
            })
            .expect("the worker thread starts");
        Runner { budget, jobs, done, stuck: false }
    }

    pub fn budget(&self) -> Budget {
        self.budget
    }

    /// False once an input exceeded the time or memory budget: its thread still runs.
    pub fn usable(&self) -> bool {
        !self.stuck
    }

    /// Runs one input. A `hang` or `memory` failure found while waiting leaves the runner
    /// unusable (see [`Runner::usable`]).
    pub fn run(&mut self, text: &str) -> Result<Outcome, Failure> {
        assert!(!self.stuck, "a runner whose worker is stuck runs nothing more");
        let base = live_bytes();
        PEAK.store(base, Ordering::Relaxed);
        let start = Instant::now();
        self.jobs.send(Job { text: text.to_string(), base }).expect("the worker thread is alive");
        loop {
            match self.done.recv_timeout(POLL) {
                Ok(result) => return result,
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    self.stuck = true;
                    return Err(Failure::new(Class::Crash, "worker gone", "the worker thread ended"));
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    let elapsed = start.elapsed();
                    let live = live_bytes().saturating_sub(base);
                    if elapsed > self.budget.time {
                        self.stuck = true;
                        let detail = format!("still running after {:.1} s", elapsed.as_secs_f64());
                        return Err(Failure::new(Class::Hang, "hang", detail));
                    }
                    if live > self.budget.memory {
                        self.stuck = true;
                        return Err(memory_failure(live, self.budget.memory));
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// One input in a process of its own (`fuzz --check FILE`): what a stack overflow, an
// allocation past the hard limit or a hang ends, rather than the caller.

/// The exit status of a process whose worker thread was left running (a hang or a memory
/// overrun): the thread cannot be stopped, only the process ended.
pub const EXIT_STUCK: i32 = 3;

/// The line `fuzz --check` prints for its input: `ok compiled`, `ok refused`, or
/// `fail<TAB>class<TAB>signature<TAB>detail`.
pub fn result_line(result: &Result<Outcome, Failure>) -> String {
    match result {
        Ok(Outcome::Compiled) => "ok compiled".into(),
        Ok(Outcome::Refused) => "ok refused".into(),
        Err(f) => format!("fail\t{}", f.line()),
    }
}

/// Runs `exe --check file` (with `args` before, for the budget) and waits at most `time`
/// and half a minute more, then kills it. Its result is what it printed, or, if it died
/// first, how it died.
pub fn check_in_child(exe: &Path, args: &[String], file: &Path, time: Duration) -> Result<Outcome, Failure> {
    use std::io::Read;
    let child = Command::new(exe)
        .args(args)
        .arg("--check")
        .arg(file)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match child {
        Ok(child) => child,
        Err(e) => return Err(Failure::new(Class::Crash, "cannot start", format!("{}: {e}", exe.display()))),
    };
    // Both pipes are drained while the child runs, so that it never blocks on a full one.
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = Vec::new();
            if let Some(mut pipe) = pipe {
                // A read error leaves what was read so far.
                let _ = pipe.read_to_end(&mut text);
            }
            String::from_utf8_lossy(&text).into_owned()
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let limit = Instant::now() + time + Duration::from_secs(30);
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if Instant::now() > limit => {
                // It did not stop itself at its own time budget: a hang all the same.
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(_) => break None,
        }
    };
    let (stdout, stderr) = (stdout.join().unwrap_or_default(), stderr.join().unwrap_or_default());
    match status {
        Some(status) => child_result(status, &stdout, &stderr),
        None => Err(Failure::new(Class::Hang, "hang", "the check process did not end; killed")),
    }
}

/// How a `fuzz --check` process's input ended, from what it printed and how it exited:
/// its own verdict, or, if it died before giving one, the way it died.
pub fn child_result(status: ExitStatus, stdout: &str, stderr: &str) -> Result<Outcome, Failure> {
    match stdout.lines().next() {
        Some("ok compiled") => Ok(Outcome::Compiled),
        Some("ok refused") => Ok(Outcome::Refused),
        Some(line) if line.starts_with("fail\t") => {
            Err(Failure::parse(&line["fail\t".len()..]).unwrap_or_else(|| died(status, stderr)))
        }
        _ => Err(died(status, stderr)),
    }
}

/// The failure of a process that died without saying how its input ended: a stack
/// overflow and an allocation refused past the hard limit are told apart by what Rust
/// printed before aborting.
pub fn died(status: ExitStatus, stderr: &str) -> Failure {
    let last = stderr.lines().rfind(|l| !l.trim().is_empty()).unwrap_or("").to_string();
    if stderr.contains("has overflowed its stack") {
        return Failure::new(Class::Crash, "stack overflow", last);
    }
    if stderr.contains("memory allocation of") {
        return Failure::new(Class::Memory, "memory", format!("past the hard limit: {last}"));
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(signal) = status.signal() {
            return Failure::new(Class::Crash, format!("signal {signal}"), last);
        }
    }
    Failure::new(Class::Crash, format!("exit {}", status.code().unwrap_or(-1)), last)
}

fn memory_failure(bytes: usize, budget: usize) -> Failure {
    let mib = |b: usize| b as f64 / (1 << 20) as f64;
    Failure::new(
        Class::Memory,
        "memory",
        format!("{:.0} MiB live, over the budget of {:.0} MiB", mib(bytes), mib(budget)),
    )
}

/// A stable 64-bit FNV-1a hash (crasher names must not change between builds).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A crasher's file name: `<class>-<hash>.lie`, the hash of its text.
pub fn crasher_name(class: Class, text: &str) -> String {
    format!("{class}-{:012x}.lie", fnv1a(text.as_bytes()) & 0xffff_ffff_ffff)
}
