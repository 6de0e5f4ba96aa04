//! The mutation fuzzer of the model language's whole pipeline (issue 16, "Fuzzing that
//! stays"):
//!
//! ```text
//! cargo run --release -p liectl-tests --bin fuzz -- --seconds S [--seed N] [--out DIR]
//! ```
//!
//! Inputs are mutants ([`liectl_tests::fuzz::mutate`]) of the example models
//! (`examples/*.lie`, `tests/models/*.lie`, the bad models of `dsl/tests/bad/`), of the
//! corpus `tests/fuzz/corpus/*.lie` and of the crashers kept in DIR (default
//! `tests/fuzz/crashers/`); the first inputs are those files themselves, unmutated. Input
//! `i` is a function of the seed (default 1) and `i` alone. Each runs through
//! [`liectl_tests::fuzz::pipeline`] on a [`Runner`]; each failure whose class and signature
//! are new is minimized and written to `DIR/<class>-<hash>.lie` (`--keep-all DIR2` also
//! writes every failing input as found). The S seconds include checking the crashers
//! already kept; the minimization of a failure found near the end may run past them. At
//! the end, a summary: the inputs run, per second, and the failures by class. The exit
//! status is 1 if any input failed, 0 if none did, 2 for a bad command line.
//!
//! The process that runs the inputs is a child of the one started: a stack overflow or an
//! allocation past the hard memory limit ends a process, and a hung input leaves a thread
//! nobody can stop. The child writes each input to a file before running it; when the
//! child dies, or exits because an input hung or overran the memory budget, the parent
//! reads that input, minimizes it in fresh processes (`fuzz --check FILE`, one per
//! candidate), and starts a new child at the next input.
//!
//! Other forms, for people and for the parent: `fuzz --check FILE` runs one file and prints
//! `ok compiled`, `ok refused` or `fail<TAB>class<TAB>signature<TAB>detail` (exit 0, 1, or
//! 3 for a hang or memory overrun; with `--explain`, a refusal's diagnostics on standard
//! error); `fuzz --print I [--seed N]` prints input `I` (of the files as they are now).

use liectl_tests::fuzz::minimize::minimize;
use liectl_tests::fuzz::mutate::{Rng, Settings, mutate};
// A child that stops at an input that hung or overran the memory budget (its thread
// cannot be stopped) exits with `EXIT_STUCK`; `fatal` in the run directory says which.
use liectl_tests::fuzz::{self, Budget, Class, CountingAllocator, EXIT_STUCK, Failure, Outcome, Runner};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// No mutant grows past this many bytes (the largest example is 6 kB): the cost of an
/// input of up to a few kB must be bounded, and larger ones only slow the search.
const MAX_LEN: usize = 12_000;

/// How long the minimization of one failure may take: in-process candidates cost
/// milliseconds; a hang's, ten seconds each, in fresh processes.
const MINIMIZE_IN_PROCESS: Duration = Duration::from_secs(60);
/// A fatal failure's minimization takes what is left of the run, within these bounds.
const MINIMIZE_FATAL: (Duration, Duration) = (Duration::from_secs(30), Duration::from_secs(120));

const PROGRESS_EVERY: Duration = Duration::from_secs(10);
const STATS_EVERY: Duration = Duration::from_secs(1);

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let options = match Options::parse(&args) {
        Ok(options) => options,
        Err(message) => {
            eprintln!("fuzz: {message}");
            eprintln!("usage: fuzz --seconds S [--seed N] [--out DIR] [--keep-all DIR]");
            eprintln!("       fuzz --check FILE [--explain]");
            eprintln!("       fuzz --print I [--seed N]");
            std::process::exit(2);
        }
    };
    let code = match &options.mode {
        Mode::Fuzz => supervise(&options),
        Mode::Worker { run, start, until } => work(&options, run, *start, *until),
        Mode::Check(path) => check_file(&options, path),
        Mode::Print(index) => {
            let pool = Pool::load(&pool_paths(&options.out));
            print!("{}", pool.input(options.seed, *index, options.bombs));
            0
        }
    };
    std::process::exit(code);
}

// ---------------------------------------------------------------------------------------
// The command line.

#[derive(Clone, Debug)]
struct Options {
    mode: Mode,
    seconds: f64,
    seed: u64,
    out: PathBuf,
    /// `--keep-all DIR`: every failing input as found, not only the first of each
    /// signature (for triage).
    keep_all: Option<PathBuf>,
    /// `--no-bombs`: no [`BOMBS`](liectl_tests::fuzz::mutate::BOMBS) (what the parent tells
    /// its child while a kept hang still hangs).
    bombs: bool,
    budget: Budget,
    /// `--check --explain`: print a refused input's diagnostics.
    explain: bool,
}

#[derive(Clone, Debug)]
enum Mode {
    Fuzz,
    /// The child: inputs from `start` on, until the Unix time `until` (milliseconds).
    Worker {
        run: PathBuf,
        start: u64,
        until: u64,
    },
    Check(PathBuf),
    Print(u64),
}

impl Options {
    fn parse(args: &[String]) -> Result<Options, String> {
        let mut options = Options {
            mode: Mode::Fuzz,
            seconds: f64::NAN,
            seed: 1,
            out: workspace().join("tests/fuzz/crashers"),
            keep_all: None,
            bombs: true,
            budget: Budget::default(),
            explain: false,
        };
        let mut worker = (None, 0, 0);
        let mut it = args.iter();
        while let Some(arg) = it.next() {
            let mut value = |what: &str| it.next().cloned().ok_or_else(|| format!("`{arg}` needs {what}"));
            let number = |text: String| text.parse::<u64>().map_err(|_| format!("`{arg} {text}`: not a whole number"));
            match arg.as_str() {
                "--seconds" => {
                    let text = value("a number of seconds")?;
                    options.seconds = text
                        .parse::<f64>()
                        .ok()
                        .filter(|s| s.is_finite() && *s >= 0.0)
                        .ok_or_else(|| format!("`--seconds {text}`: not a number of seconds"))?;
                }
                "--seed" => options.seed = number(value("a number")?)?,
                "--out" => options.out = PathBuf::from(value("a directory")?),
                "--keep-all" => options.keep_all = Some(PathBuf::from(value("a directory")?)),
                "--no-bombs" => options.bombs = false,
                "--time-ms" => options.budget.time = Duration::from_millis(number(value("milliseconds")?)?),
                "--memory-mib" => options.budget.memory = (number(value("MiB")?)? as usize) << 20,
                "--check" => options.mode = Mode::Check(PathBuf::from(value("a file")?)),
                "--explain" => options.explain = true,
                "--print" => options.mode = Mode::Print(number(value("an input number")?)?),
                "--worker" => worker.0 = Some(PathBuf::from(value("a directory")?)),
                "--start" => worker.1 = number(value("an input number")?)?,
                "--until" => worker.2 = number(value("a time")?)?,
                other => return Err(format!("unknown argument `{other}`")),
            }
        }
        if let (Some(run), start, until) = worker {
            options.mode = Mode::Worker { run, start, until };
        }
        if matches!(options.mode, Mode::Fuzz) && options.seconds.is_nan() {
            return Err("`--seconds S` is required".into());
        }
        Ok(options)
    }

    /// The arguments a child process needs to run with the same seed and budget (and
    /// `time` for the time budget).
    fn child_args(&self, time: Duration) -> Vec<String> {
        let keep_all = self.keep_all.iter().flat_map(|d| ["--keep-all".to_string(), d.display().to_string()]);
        let bombs = (!self.bombs).then(|| "--no-bombs".to_string());
        keep_all
            .chain(bombs)
            .chain([
                "--seed".into(),
                self.seed.to_string(),
                "--out".into(),
                self.out.display().to_string(),
                "--time-ms".into(),
                time.as_millis().to_string(),
                "--memory-mib".into(),
                (self.budget.memory >> 20).to_string(),
            ])
            .collect()
    }
}

/// The workspace's root (this crate is `tests/` in it).
fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the workspace").to_path_buf()
}

fn unix_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_millis() as u64).unwrap_or(0)
}

// ---------------------------------------------------------------------------------------
// The inputs.

/// What a file of the pool is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// An example, a test model or a corpus file: a model that compiles.
    Model,
    /// A bad model of `dsl/tests/bad/`, refused by design.
    Bad,
    Crasher,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Model => "model",
            Kind::Bad => "bad",
            Kind::Crasher => "crasher",
        }
    }
}

/// The files inputs are made from, in a fixed order: the models, the bad models, the
/// crashers.
fn pool_paths(crashers: &Path) -> Vec<(PathBuf, Kind)> {
    let root = workspace();
    let mut out = Vec::new();
    for dir in ["examples", "tests/models", "tests/fuzz/corpus"] {
        out.extend(lie_files(&root.join(dir)).into_iter().map(|p| (p, Kind::Model)));
    }
    out.extend(lie_files(&root.join("dsl/tests/bad")).into_iter().map(|p| (p, Kind::Bad)));
    out.extend(lie_files(crashers).into_iter().map(|p| (p, Kind::Crasher)));
    out
}

/// The `.lie` files of `dir`, sorted by name (none if it does not exist).
fn lie_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|entries| entries.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "lie"));
    files.sort();
    files
}

#[derive(Debug)]
struct Pool {
    texts: Vec<Vec<u8>>,
    /// How many of them (the first) are models that compile: four mutants in five start
    /// from one of these.
    models: usize,
    /// How many of them (the first) are run unmutated, as inputs 0..plain: all but the
    /// crashers, which the parent checks on their own.
    plain: usize,
}

impl Pool {
    fn load(paths: &[(PathBuf, Kind)]) -> Pool {
        let mut pool = Pool { texts: Vec::new(), models: 0, plain: 0 };
        for (path, kind) in paths {
            let Ok(text) = std::fs::read(path) else { continue };
            pool.models += usize::from(*kind == Kind::Model);
            pool.plain += usize::from(*kind != Kind::Crasher);
            pool.texts.push(text);
        }
        if pool.texts.is_empty() {
            pool.texts.push(b"model m\nstate x\ninput u\nder(x) = u\noutput y = x\n".to_vec());
            pool.models = 1;
        }
        pool
    }

    /// Input `index`: a pool file as it is, for the first ones, then mutants (with the
    /// [`BOMBS`](liectl_tests::fuzz::mutate::BOMBS) if `bombs`).
    fn input(&self, seed: u64, index: u64, bombs: bool) -> String {
        if (index as usize) < self.plain {
            return String::from_utf8_lossy(&self.texts[index as usize]).into_owned();
        }
        let mut rng = Rng::for_input(seed, index);
        let from = if self.models > 0 && rng.below(5) < 4 { self.models } else { self.texts.len() };
        let mut bytes = self.texts[rng.below(from)].clone();
        let donors: Vec<&[u8]> = self.texts.iter().map(Vec::as_slice).collect();
        let settings = Settings { donors: &donors, max_len: MAX_LEN.max(bytes.len()), bombs };
        mutate(&mut rng, &mut bytes, &settings);
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

// ---------------------------------------------------------------------------------------
// Counting.

#[derive(Debug, Default)]
struct Stats {
    inputs: u64,
    compiled: u64,
    refused: u64,
    /// Failing inputs by class.
    failed: BTreeMap<Class, u64>,
    /// Crasher files written, with their failure.
    written: Vec<(String, Failure)>,
    /// The next input to run.
    next: u64,
    /// Time spent minimizing, not running new inputs.
    minimizing: Duration,
}

impl Stats {
    fn count(&mut self, result: &Result<Outcome, Failure>) {
        self.inputs += 1;
        match result {
            Ok(Outcome::Compiled) => self.compiled += 1,
            Ok(Outcome::Refused) => self.refused += 1,
            Err(f) => *self.failed.entry(f.class).or_default() += 1,
        }
    }

    fn failures(&self) -> u64 {
        self.failed.values().sum()
    }

    fn to_text(&self) -> String {
        let mut s = format!(
            "inputs {}\ncompiled {}\nrefused {}\nnext {}\nminimizing {}\n",
            self.inputs,
            self.compiled,
            self.refused,
            self.next,
            self.minimizing.as_millis()
        );
        for (class, n) in &self.failed {
            s += &format!("failed {class} {n}\n");
        }
        for (name, f) in &self.written {
            s += &format!("written {name}\t{}\n", f.line());
        }
        s
    }

    fn from_text(text: &str) -> Stats {
        let mut stats = Stats::default();
        for line in text.lines() {
            let (key, rest) = line.split_once(' ').unwrap_or((line, ""));
            let n = || rest.parse::<u64>().unwrap_or(0);
            match key {
                "inputs" => stats.inputs = n(),
                "compiled" => stats.compiled = n(),
                "refused" => stats.refused = n(),
                "next" => stats.next = n(),
                "minimizing" => stats.minimizing = Duration::from_millis(n()),
                "failed" => {
                    let parsed =
                        rest.split_once(' ').and_then(|(c, n)| Some((Class::from_name(c)?, n.parse::<u64>().ok()?)));
                    if let Some((class, n)) = parsed {
                        *stats.failed.entry(class).or_default() += n;
                    }
                }
                "written" => {
                    let parsed =
                        rest.split_once('\t').and_then(|(name, f)| Some((name.to_string(), Failure::parse(f)?)));
                    stats.written.extend(parsed);
                }
                _ => {}
            }
        }
        stats
    }

    fn add(&mut self, other: Stats) {
        self.inputs += other.inputs;
        self.compiled += other.compiled;
        self.refused += other.refused;
        self.minimizing += other.minimizing;
        for (class, n) in other.failed {
            *self.failed.entry(class).or_default() += n;
        }
        self.written.extend(other.written);
    }

    fn progress(&self, elapsed: Duration) -> String {
        let rate = self.inputs as f64 / elapsed.as_secs_f64().max(1e-9);
        let failed: Vec<String> = self.failed.iter().map(|(c, n)| format!("{c} {n}")).collect();
        let failed = if failed.is_empty() { "none".to_string() } else { failed.join(", ") };
        format!("{:.0} s, {} inputs ({rate:.1}/s), failed: {failed}", elapsed.as_secs_f64(), self.inputs)
    }
}

/// The signatures already kept (`class<TAB>signature` lines), shared by parent and child.
fn read_known(run: &Path) -> BTreeSet<(Class, String)> {
    let text = std::fs::read_to_string(run.join("known")).unwrap_or_default();
    text.lines().filter_map(Failure::parse).map(|f| (f.class, f.signature)).collect()
}

fn append_known(run: &Path, failure: &Failure) {
    use std::io::Write;
    let file = std::fs::OpenOptions::new().create(true).append(true).open(run.join("known"));
    if let Ok(mut file) = file {
        // A lost line only means the failure may be minimized again.
        let _ = writeln!(file, "{}", failure.line());
    }
}

/// Writes a crasher as `DIR/<class>-<hash>.lie` and returns its name.
fn save(out: &Path, class: Class, text: &str) -> String {
    let name = fuzz::crasher_name(class, text);
    if let Err(e) = std::fs::write(out.join(&name), text) {
        eprintln!("fuzz: cannot write {}: {e}", out.join(&name).display());
    }
    name
}

// ---------------------------------------------------------------------------------------
// The child: inputs in-process.

fn work(options: &Options, run: &Path, start: u64, until: u64) -> i32 {
    let pool = Pool::load(&read_pool(run));
    let mut known = read_known(run);
    let mut runner = Runner::new(options.budget);
    let mut stats = Stats { next: start, ..Stats::default() };
    let started = Instant::now();
    let (mut last_stats, mut last_progress) = (started, started);
    let write_stats = |stats: &Stats| {
        // Lost counts are only a less exact summary.
        let _ = std::fs::write(run.join("stats"), stats.to_text());
    };
    let mut index = start;
    while unix_ms() < until {
        let text = pool.input(options.seed, index, options.bombs);
        write_current(run, index, &text);
        let result = runner.run(&text);
        stats.count(&result);
        stats.next = index + 1;
        if let Err(failure) = result {
            if let Some(dir) = &options.keep_all {
                save(dir, failure.class, &text);
            }
            if !runner.usable() {
                return stuck(run, &stats, &failure);
            }
            if known.insert((failure.class, failure.signature.clone())) {
                append_known(run, &failure);
                eprintln!("fuzz: input {index}: {failure}; minimizing");
                // The input as found stays on disk until its minimized form replaces it.
                let raw = save(&options.out, failure.class, &text);
                let minimizing = Instant::now();
                let deadline = minimizing + MINIMIZE_IN_PROCESS;
                let mut fatal = None;
                let small = minimize(&text, deadline, &mut |candidate| {
                    if fatal.is_some() {
                        return false;
                    }
                    write_current(run, index, candidate);
                    match runner.run(candidate) {
                        Err(f) if !runner.usable() => {
                            fatal = Some(f);
                            false
                        }
                        result => result.err().is_some_and(|f| f.same(&failure)),
                    }
                });
                let name = save(&options.out, failure.class, &small);
                if name != raw {
                    let _ = std::fs::remove_file(options.out.join(&raw));
                }
                eprintln!(
                    "fuzz: wrote {} ({} bytes, from {})",
                    options.out.join(&name).display(),
                    small.len(),
                    text.len()
                );
                stats.written.push((name, failure));
                stats.minimizing += minimizing.elapsed();
                if let Some(f) = fatal {
                    // A candidate hung or overran the memory budget: a failure of its own,
                    // whose input is in `current`.
                    *stats.failed.entry(f.class).or_default() += 1;
                    return stuck(run, &stats, &f);
                }
            }
            write_stats(&stats);
        }
        index += 1;
        if last_stats.elapsed() >= STATS_EVERY {
            write_stats(&stats);
            last_stats = Instant::now();
        }
        if last_progress.elapsed() >= PROGRESS_EVERY {
            eprintln!("fuzz: {}", stats.progress(started.elapsed()));
            last_progress = Instant::now();
        }
    }
    write_stats(&stats);
    0
}

/// Ends a child whose worker thread is stuck: the failure goes to `fatal`, the input is
/// already in `current`.
fn stuck(run: &Path, stats: &Stats, failure: &Failure) -> i32 {
    let _ = std::fs::write(run.join("stats"), stats.to_text());
    let _ = std::fs::write(run.join("fatal"), failure.line());
    EXIT_STUCK
}

fn read_pool(run: &Path) -> Vec<(PathBuf, Kind)> {
    let text = std::fs::read_to_string(run.join("pool")).unwrap_or_default();
    let kind = |name: &str| [Kind::Model, Kind::Bad, Kind::Crasher].into_iter().find(|k| k.name() == name);
    text.lines()
        .filter_map(|l| l.split_once('\t'))
        .filter_map(|(name, path)| Some((PathBuf::from(path), kind(name)?)))
        .collect()
}

/// The input about to run, as `index\n` then its text: what the parent reads if this
/// process dies.
fn write_current(run: &Path, index: u64, text: &str) {
    if let Err(e) = std::fs::write(run.join("current"), format!("{index}\n{text}")) {
        eprintln!("fuzz: cannot write the current input: {e}");
    }
}

fn read_current(run: &Path) -> Option<(u64, String)> {
    let text = std::fs::read_to_string(run.join("current")).ok()?;
    let (index, input) = text.split_once('\n')?;
    Some((index.parse().ok()?, input.to_string()))
}

// ---------------------------------------------------------------------------------------
// `--check FILE`, and running it in a fresh process.

fn check_file(options: &Options, path: &Path) -> i32 {
    let text = match std::fs::read(path) {
        Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
        Err(e) => {
            eprintln!("fuzz: cannot read {}: {e}", path.display());
            return 2;
        }
    };
    let mut runner = Runner::new(options.budget);
    let result = runner.run(&text);
    println!("{}", fuzz::result_line(&result));
    if options.explain && result == Ok(Outcome::Refused) {
        let file = liectl_dsl::source::SourceFile::new(fuzz::SOURCE_NAME, text.as_str());
        if let Err(diags) = liectl_dsl::compile(&file, &Default::default()) {
            eprint!("{}", liectl_dsl::diag::render_plain(&file, diags.iter()));
        }
    }
    match result {
        Ok(_) => 0,
        Err(_) if !runner.usable() => EXIT_STUCK,
        Err(_) => 1,
    }
}

/// Runs `text` through `fuzz --check` in a new process: how it ended, including the ways
/// a process ends that an in-process check cannot see.
fn check_in_child(options: &Options, run: &Path, text: &str, time: Duration) -> Result<Outcome, Failure> {
    let file = run.join("candidate.lie");
    if let Err(e) = std::fs::write(&file, text) {
        return Err(Failure::new(Class::Crash, "no candidate file", e.to_string()));
    }
    let exe = std::env::current_exe().expect("the fuzzer's own path");
    fuzz::check_in_child(&exe, &options.child_args(time), &file, time)
}

// ---------------------------------------------------------------------------------------
// The parent.

fn supervise(options: &Options) -> i32 {
    let started = Instant::now();
    let deadline = unix_ms() + (options.seconds * 1000.0) as u64;
    for dir in std::iter::once(&options.out).chain(&options.keep_all) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("fuzz: cannot create {}: {e}", dir.display());
            return 2;
        }
    }
    // The child writes every input before running it: on a disk filesystem that write
    // (a truncated file rewritten) costs milliseconds, on tmpfs microseconds.
    let shm = Path::new("/dev/shm");
    let temp = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
    let run = temp.join(format!("liectl-fuzz-{}", std::process::id()));
    if let Err(e) = std::fs::create_dir_all(&run) {
        eprintln!("fuzz: cannot create {}: {e}", run.display());
        return 2;
    }
    let paths = pool_paths(&options.out);
    let pool_text: String = paths.iter().map(|(p, kind)| format!("{}\t{}\n", kind.name(), p.display())).collect();
    let _ = std::fs::write(run.join("pool"), pool_text);
    let _ = std::fs::remove_file(run.join("known"));

    // The crashers kept so far: which still fail (their signatures are known: no new file
    // for them), which pass now.
    let crashers: Vec<&PathBuf> = paths.iter().filter(|(_, k)| *k == Kind::Crasher).map(|(p, _)| p).collect();
    let (mut still, mut passing) = (Vec::new(), Vec::new());
    for path in &crashers {
        let text = String::from_utf8_lossy(&std::fs::read(path).unwrap_or_default()).into_owned();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        match check_in_child(options, &run, &text, options.budget.time) {
            Err(f) => {
                append_known(&run, &f);
                still.push((name, f));
            }
            Ok(_) => passing.push(name),
        }
    }
    println!(
        "fuzz: seed {}, {} s, {} input files ({} crashers: {} still fail, {} pass)",
        options.seed,
        options.seconds,
        paths.len(),
        crashers.len(),
        still.len(),
        passing.len()
    );
    for (name, f) in &still {
        println!("  still fails: {name}: {f}");
    }
    for name in &passing {
        println!("  passes now: {name}");
    }
    // Each input built to find a hang would find the kept one again, at the whole time
    // budget's cost.
    let hangs = still.iter().any(|(_, f)| f.class == Class::Hang);
    if hangs && options.bombs {
        println!("  a kept hang still hangs: no inputs built to find one (--no-bombs)");
    }
    let options = &Options { bombs: options.bombs && !hangs, ..options.clone() };

    let exe = std::env::current_exe().expect("the fuzzer's own path");
    let fuzzing = Instant::now();
    let mut total = Stats::default();
    let mut next = 0;
    while unix_ms() < deadline {
        for file in ["stats", "fatal", "current"] {
            let _ = std::fs::remove_file(run.join(file));
        }
        let stderr_path = run.join("worker.stderr");
        let status = Command::new(&exe)
            .args(options.child_args(options.budget.time))
            .args(["--worker".into(), run.display().to_string()])
            .args(["--start".into(), next.to_string(), "--until".into(), deadline.to_string()])
            .stderr(Stdio::piped())
            .spawn()
            .and_then(|mut child| {
                // The child's messages go on to ours, and to a file to read if it dies.
                let mut from = child.stderr.take().expect("piped");
                let mut log = std::fs::File::create(&stderr_path)?;
                let copy = std::thread::spawn(move || {
                    let mut buf = [0u8; 4096];
                    use std::io::{Read, Write};
                    while let Ok(n) = from.read(&mut buf) {
                        if n == 0 {
                            break;
                        }
                        let _ = std::io::stderr().write_all(&buf[..n]);
                        let _ = log.write_all(&buf[..n]);
                    }
                });
                let status = child.wait();
                let _ = copy.join();
                status
            });
        let status = match status {
            Ok(status) => status,
            Err(e) => {
                eprintln!("fuzz: cannot run the worker: {e}");
                return 2;
            }
        };
        let stats = Stats::from_text(&std::fs::read_to_string(run.join("stats")).unwrap_or_default());
        total.add(stats);
        if status.success() {
            break;
        }
        // The child stopped at an input: it hung, overran the memory budget, or killed it.
        let Some((index, text)) = read_current(&run) else {
            eprintln!("fuzz: the worker ended ({status}) before its first input");
            return 2;
        };
        next = index + 1;
        let failure = match std::fs::read_to_string(run.join("fatal")).ok().and_then(|l| Failure::parse(l.trim_end())) {
            Some(f) => f,
            None => {
                let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
                let f = fuzz::died(status, &stderr);
                total.inputs += 1;
                *total.failed.entry(f.class).or_default() += 1;
                f
            }
        };
        eprintln!("fuzz: input {index}: {failure}");
        if let Some(dir) = &options.keep_all {
            save(dir, failure.class, &text);
        }
        if read_known(&run).contains(&(failure.class, failure.signature.clone())) {
            continue;
        }
        append_known(&run, &failure);
        let raw = save(&options.out, failure.class, &text);
        let minimizing = Instant::now();
        let left = Duration::from_millis(deadline.saturating_sub(unix_ms()));
        let allowed = left.clamp(MINIMIZE_FATAL.0, MINIMIZE_FATAL.1);
        // A hang costs the whole time budget per failing candidate: candidates are screened
        // at a fifth of it, and the result confirmed at the full budget (if it is not, the
        // input is kept as found).
        let screen = if failure.class == Class::Hang {
            (options.budget.time / 5).max(Duration::from_secs(1))
        } else {
            options.budget.time
        };
        eprintln!("fuzz: minimizing in fresh processes (at most {} s)", allowed.as_secs());
        let fails = |candidate: &str, time| {
            check_in_child(options, &run, candidate, time).err().is_some_and(|f| f.same(&failure))
        };
        let mut small = minimize(&text, Instant::now() + allowed, &mut |candidate| fails(candidate, screen));
        if screen < options.budget.time && small != text && !fails(&small, options.budget.time) {
            small = text.clone();
        }
        total.minimizing += minimizing.elapsed();
        let name = save(&options.out, failure.class, &small);
        if name != raw {
            let _ = std::fs::remove_file(options.out.join(&raw));
        }
        eprintln!("fuzz: wrote {} ({} bytes, from {})", options.out.join(&name).display(), small.len(), text.len());
        total.written.push((name, failure));
    }
    let _ = std::fs::remove_dir_all(&run);
    summary(options, &total, started.elapsed(), fuzzing.elapsed());
    if total.failures() > 0 { 1 } else { 0 }
}

/// The summary: the rate counts the time spent running inputs (hangs included), not the
/// check of the kept crashers or minimization.
fn summary(options: &Options, total: &Stats, elapsed: Duration, fuzzing: Duration) {
    let seconds = fuzzing.saturating_sub(total.minimizing).as_secs_f64();
    println!(
        "fuzz: {} inputs in {seconds:.1} s ({:.1}/s; {:.1} s in all, {:.1} s of it minimizing): {} compiled, {} refused, {} failed",
        total.inputs,
        total.inputs as f64 / seconds.max(1e-9),
        elapsed.as_secs_f64(),
        total.minimizing.as_secs_f64(),
        total.compiled,
        total.refused,
        total.failures()
    );
    for class in Class::ALL {
        let n = total.failed.get(&class).copied().unwrap_or(0);
        let written: Vec<&(String, Failure)> = total.written.iter().filter(|(_, f)| f.class == class).collect();
        if n == 0 && written.is_empty() {
            continue;
        }
        println!("  {class:<13} {n:>7} inputs, {} new", written.len());
        for (name, f) in written {
            println!("    {}: {} ({})", options.out.join(name).display(), f.signature, f.detail);
        }
    }
}
