//! Diagnostics: errors and warnings that point into the model file.
//!
//! Every phase pushes into one [`Diagnostics`] accumulator and keeps going; the pipeline
//! stops only at a [`Diagnostics::barrier`], so a user sees all the errors of a phase at
//! once. Messages are lowercase with no trailing period; the local fact goes in the label,
//! the fix in `help`. Rendering (plain for snapshots and the macro, coloured for the
//! command line) goes through codespan-reporting, in rustc's layout.

use crate::source::{SourceFile, Span};
use codespan_reporting::diagnostic as cs;
use codespan_reporting::files::SimpleFile;
use codespan_reporting::term;

/// How serious a diagnostic is, ordered from a note to an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// A fact worth reporting: a value liectl chose, say.
    Note,
    /// A problem worth fixing that does not stop the pipeline.
    Warning,
    /// A problem that stops the pipeline at the next [`Diagnostics::barrier`].
    Error,
}

/// A place in the file, with what is said about it there.
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    /// The bytes it underlines.
    pub span: Span,
    /// What it says there (the local fact).
    pub message: String,
    /// Whether it is the place the message is about, rather than a related one.
    pub primary: bool,
}

/// An error, a warning or a note: a message, the places it points at, and its `help:` and
/// `note:` lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Error, warning or note.
    pub severity: Severity,
    /// The headline: lowercase, with no trailing period.
    pub message: String,
    /// The places it points at, in the order they were added.
    pub labels: Vec<Label>,
    /// `help:` lines: how to fix it.
    pub help: Vec<String>,
    /// `note:` lines: facts that explain it.
    pub notes: Vec<String>,
}

impl Diagnostic {
    /// An error with this message and nothing else yet.
    pub fn error(message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            labels: Vec::new(),
            help: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// A warning with this message and nothing else yet.
    pub fn warning(message: impl Into<String>) -> Diagnostic {
        Diagnostic { severity: Severity::Warning, ..Diagnostic::error(message) }
    }

    /// A note ([`Severity::Note`]) with this message and nothing else yet.
    pub fn info(message: impl Into<String>) -> Diagnostic {
        Diagnostic { severity: Severity::Note, ..Diagnostic::error(message) }
    }

    /// The primary label: the place the message is about.
    pub fn at(mut self, span: Span, label: impl Into<String>) -> Diagnostic {
        self.labels.push(Label { span, message: label.into(), primary: true });
        self
    }

    /// A secondary label: a related place (the earlier definition, say).
    pub fn also(mut self, span: Span, label: impl Into<String>) -> Diagnostic {
        self.labels.push(Label { span, message: label.into(), primary: false });
        self
    }

    /// Adds a `help:` line: how to fix it.
    pub fn help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help.push(help.into());
        self
    }

    /// Adds a `note:` line: a fact that explains it.
    pub fn note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    /// Whether it is an error.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// The first primary span, if any.
    pub fn primary_span(&self) -> Option<Span> {
        self.labels.iter().find(|l| l.primary).map(|l| l.span)
    }

    fn to_codespan(&self) -> cs::Diagnostic<()> {
        let severity = match self.severity {
            Severity::Note => cs::Severity::Note,
            Severity::Warning => cs::Severity::Warning,
            Severity::Error => cs::Severity::Error,
        };
        let labels = self
            .labels
            .iter()
            .map(|l| {
                let style = if l.primary { cs::LabelStyle::Primary } else { cs::LabelStyle::Secondary };
                cs::Label::new(style, (), l.span.range()).with_message(&l.message)
            })
            .collect();
        let notes = self
            .notes
            .iter()
            .map(|n| format!("note: {n}"))
            .chain(self.help.iter().map(|h| format!("help: {h}")))
            .collect();
        cs::Diagnostic::new(severity).with_message(&self.message).with_labels(labels).with_notes(notes)
    }
}

/// The accumulator every phase writes into.
#[derive(Debug, Default)]
pub struct Diagnostics {
    list: Vec<Diagnostic>,
}

/// Returned by [`Diagnostics::barrier`] when errors were reported: the pipeline stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Failed;

impl Diagnostics {
    /// Adds `diagnostic`, unless the same one is there already (a setting shared by a
    /// MIMO block's outputs is checked once per output).
    pub fn push(&mut self, diagnostic: Diagnostic) {
        if self.list.contains(&diagnostic) {
            return;
        }
        self.list.push(diagnostic);
    }

    /// Whether any error was reported.
    pub fn has_errors(&self) -> bool {
        self.list.iter().any(Diagnostic::is_error)
    }

    /// `Err(Failed)` if any error was reported so far: no further phase should run.
    pub fn barrier(&self) -> Result<(), Failed> {
        if self.has_errors() { Err(Failed) } else { Ok(()) }
    }

    /// Every diagnostic, in their current order.
    pub fn iter(&self) -> impl Iterator<Item = &Diagnostic> {
        self.list.iter()
    }

    /// The errors.
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.list.iter().filter(|d| d.is_error())
    }

    /// The warnings.
    pub fn warnings(&self) -> impl Iterator<Item = &Diagnostic> {
        self.list.iter().filter(|d| d.severity == Severity::Warning)
    }

    /// The notes ([`Severity::Note`]).
    pub fn notes(&self) -> impl Iterator<Item = &Diagnostic> {
        self.list.iter().filter(|d| d.severity == Severity::Note)
    }

    /// How many diagnostics were pushed (duplicates counted once).
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether none was pushed.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The diagnostics, in their current order.
    pub fn into_vec(self) -> Vec<Diagnostic> {
        self.list
    }

    /// Diagnostics in source order (errors of one phase are found in several passes).
    pub fn sort(&mut self) {
        self.list.sort_by_key(|d| d.primary_span().map(|s| s.start).unwrap_or(u32::MAX));
    }
}

fn files(file: &SourceFile) -> SimpleFile<&str, &str> {
    SimpleFile::new(file.name.as_str(), file.text.as_str())
}

fn config() -> term::Config {
    term::Config { chars: term::Chars::ascii(), ..term::Config::default() }
}

/// Renders diagnostics as plain text (no colour), in rustc's layout:
///
/// ```text
/// error: unknown name `theta3`
///   ┌─ m.lie:3:10
/// ```
pub fn render_plain<'a>(file: &SourceFile, diagnostics: impl IntoIterator<Item = &'a Diagnostic>) -> String {
    let files = files(file);
    let config = config();
    let mut out = String::new();
    for d in diagnostics {
        out += &term::emit_into_string(&config, &files, &d.to_codespan()).unwrap_or_else(|e| format!("{e}\n"));
    }
    out
}

/// Renders diagnostics to a terminal writer, in colour where the writer supports it.
pub fn render_to<'a, W: term::termcolor::WriteColor>(
    writer: &mut W,
    file: &SourceFile,
    diagnostics: impl IntoIterator<Item = &'a Diagnostic>,
) -> std::io::Result<()> {
    let files = files(file);
    let config = config();
    for d in diagnostics {
        term::emit_to_write_style(writer, &config, &files, &d.to_codespan())
            .map_err(|e| std::io::Error::other(e.to_string()))?;
    }
    Ok(())
}

/// Prints diagnostics to standard error, in colour when it is a terminal.
pub fn eprint<'a>(file: &SourceFile, diagnostics: impl IntoIterator<Item = &'a Diagnostic>) {
    use std::io::IsTerminal;
    use term::termcolor::{ColorChoice, StandardStream};
    let choice = if std::io::stderr().is_terminal() { ColorChoice::Auto } else { ColorChoice::Never };
    let mut stream = StandardStream::stderr(choice);
    if render_to(&mut stream, file, diagnostics).is_err() {
        // Standard error is gone; there is nowhere left to say so.
    }
}
