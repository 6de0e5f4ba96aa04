//! Source files and spans.
//!
//! A [`Span`] is a byte range into one [`SourceFile`]. Line and column are computed only
//! when a diagnostic is rendered (`line_starts` + binary search), so every later phase can
//! carry spans for free. Columns count chars, not bytes.

use std::ops::Range;

/// A byte range `start..end` into a [`SourceFile`]'s text.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    /// The offset of the first byte.
    pub start: u32,
    /// The offset one past the last byte.
    pub end: u32,
}

impl Span {
    /// The span `start..end`, byte offsets.
    pub fn new(start: usize, end: usize) -> Span {
        Span { start: start as u32, end: end as u32 }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span { start: self.start.min(other.start), end: self.end.max(other.end) }
    }

    /// The span as a byte range, for slicing the text.
    pub fn range(self) -> Range<usize> {
        self.start as usize..self.end as usize
    }
}

/// Why [`SourceFile::read`] has no text.
#[derive(Debug)]
pub enum ReadError {
    /// The file could not be read.
    Io(std::io::Error),
    /// The file is not UTF-8 text: the file decoded with the invalid bytes replaced, and
    /// where the first of them (`byte`) is.
    NotUtf8 {
        /// The file, its text decoded with the invalid bytes replaced.
        file: SourceFile,
        /// The replacement character of the first invalid byte, in that text.
        at: Span,
        /// The first invalid byte.
        byte: u8,
    },
}

impl ReadError {
    /// The diagnostic for a file that is not UTF-8 (`None` for an I/O error).
    pub fn diagnostic(&self) -> Option<(&SourceFile, crate::diag::Diagnostic)> {
        match self {
            ReadError::Io(_) => None,
            // error: this file is not UTF-8 text
            ReadError::NotUtf8 { file, at, byte } => Some((
                file,
                crate::diag::Diagnostic::error("this file is not UTF-8 text")
                    .at(*at, format!("the byte 0x{byte:02x} here is not UTF-8"))
                    .help("save the file as UTF-8 (model files are text: names are ASCII, comments and the title may use any Unicode)"),
            )),
        }
    }
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::Io(e) => write!(f, "{e}"),
            ReadError::NotUtf8 { byte, .. } => write!(f, "not UTF-8 text (the byte 0x{byte:02x})"),
        }
    }
}

/// A model file: its display name (the path as the user gave it), its text, and the byte
/// offset of each line start.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The display name: the path as the user gave it.
    pub name: String,
    /// The text, without a leading byte order mark.
    pub text: String,
    line_starts: Vec<usize>,
}

impl SourceFile {
    /// A file of `text`; a leading byte order mark is not part of the text.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> SourceFile {
        let mut text = text.into();
        if text.starts_with('\u{feff}') {
            text.drain(..'\u{feff}'.len_utf8());
        }
        let line_starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        SourceFile { name: name.into(), text, line_starts }
    }

    /// Reads a file; the display name is the path as given. A file that is not UTF-8
    /// text is [`ReadError::NotUtf8`], with the text decoded lossily so that the first
    /// bad byte can be shown at its line and column.
    pub fn read(path: &std::path::Path) -> Result<SourceFile, ReadError> {
        let bytes = std::fs::read(path).map_err(ReadError::Io)?;
        let name = path.display().to_string();
        match String::from_utf8(bytes) {
            Ok(text) => Ok(SourceFile::new(name, text)),
            Err(e) => {
                let valid = e.utf8_error().valid_up_to();
                let bad = e.as_bytes()[valid];
                let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
                // The lossy text is the valid prefix, then U+FFFD (3 bytes) for the bad one.
                let at = Span::new(valid, valid + '\u{fffd}'.len_utf8());
                Err(ReadError::NotUtf8 { file: SourceFile::new(name, text), at, byte: bad })
            }
        }
    }

    /// The byte offset of each line's start, the first 0.
    pub fn line_starts(&self) -> &[usize] {
        &self.line_starts
    }

    /// 1-based line and column (in chars) of a byte offset.
    pub fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = match self.line_starts.binary_search(&offset) {
            Ok(line) => line,
            Err(next) => next - 1,
        };
        let start = self.line_starts[line];
        let column = self.text[start..offset].chars().count();
        (line + 1, column + 1)
    }

    /// The text a span covers.
    pub fn slice(&self, span: Span) -> &str {
        self.text.get(span.range()).unwrap_or("")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_count_chars() {
        let file = SourceFile::new("m.lie", "ab\nθx = 1\n");
        assert_eq!(file.line_column(0), (1, 1));
        assert_eq!(file.line_column(3), (2, 1));
        // `x` comes after the two-byte `θ`.
        assert_eq!(file.line_column(5), (2, 2));
        assert_eq!(file.line_column(file.text.len()), (3, 1));
    }
}
