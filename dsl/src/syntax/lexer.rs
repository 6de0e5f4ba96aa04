//! The lexer: text to tokens with spans.
//!
//! Newlines are tokens, because a `.lie` item ends at the end of its line (or at `;`); the
//! parser skips them inside brackets and after an operator. Comments (`// ...`, `/* ... */`)
//! are dropped. The lexer never fails: a bad character becomes a diagnostic and is skipped.

use crate::diag::{Diagnostic, Diagnostics};
use crate::source::Span;

/// What a token is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TokenKind {
    /// A name; keywords are names too, told apart by the parser.
    Ident,
    /// A decimal or scientific number: `4`, `0.0136`, `2.5e-3`.
    Number,
    /// An imaginary number: `45.9i` (for `poles = [...]`).
    Imaginary,
    /// A string literal, quotes included in the span.
    Str,
    /// The end of a line (empty, at the line break), or a block comment that spans lines.
    Newline,
    /// `(`
    LParen,
    /// `)`
    RParen,
    /// `[`
    LBracket,
    /// `]`
    RBracket,
    /// `{`
    LBrace,
    /// `}`
    RBrace,
    /// `,`
    Comma,
    /// `;`
    Semicolon,
    /// `:`
    Colon,
    /// `.`
    Dot,
    /// `=`
    Equals,
    /// `+`
    Plus,
    /// `-`
    Minus,
    /// `*`
    Star,
    /// `/`
    Slash,
    /// `^`
    Caret,
    /// `'`, the time-derivative mark of a rate (`theta1'`).
    Prime,
    /// The end of the text (an empty span there).
    Eof,
}

impl TokenKind {
    /// How the token is named in "expected ..." messages.
    pub fn describe(self) -> &'static str {
        match self {
            TokenKind::Ident => "a name",
            TokenKind::Number => "a number",
            TokenKind::Imaginary => "an imaginary number",
            TokenKind::Str => "a string",
            TokenKind::Newline => "end of line",
            TokenKind::LParen => "`(`",
            TokenKind::RParen => "`)`",
            TokenKind::LBracket => "`[`",
            TokenKind::RBracket => "`]`",
            TokenKind::LBrace => "`{`",
            TokenKind::RBrace => "`}`",
            TokenKind::Comma => "`,`",
            TokenKind::Semicolon => "`;`",
            TokenKind::Colon => "`:`",
            TokenKind::Dot => "`.`",
            TokenKind::Equals => "`=`",
            TokenKind::Plus => "`+`",
            TokenKind::Minus => "`-`",
            TokenKind::Star => "`*`",
            TokenKind::Slash => "`/`",
            TokenKind::Caret => "`^`",
            TokenKind::Prime => "`'`",
            TokenKind::Eof => "end of file",
        }
    }
}

/// A token: its kind and the bytes it covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Token {
    /// What it is.
    pub kind: TokenKind,
    /// The bytes it covers.
    pub span: Span,
}

/// Splits `text` into tokens; the last one is always `Eof`.
pub fn lex(text: &str, diags: &mut Diagnostics) -> Vec<Token> {
    let bytes = text.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    let push = |tokens: &mut Vec<Token>, kind, start, end| tokens.push(Token { kind, span: Span::new(start, end) });
    while i < bytes.len() {
        let start = i;
        let c = bytes[i];
        match c {
            b' ' | b'\t' | b'\r' => i += 1,
            b'\n' => {
                i += 1;
                // Empty, so a diagnostic at a line's end points there, not across the break.
                push(&mut tokens, TokenKind::Newline, start, start);
            }
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => match text[i + 2..].find("*/") {
                Some(end) => {
                    // A block comment that spans lines still ends the item it interrupts.
                    let comment = &text[i..i + 2 + end + 2];
                    i += comment.len();
                    if comment.contains('\n') {
                        push(&mut tokens, TokenKind::Newline, start, i);
                    }
                }
                None => {
                    diags.push(
                        Diagnostic::error("unterminated block comment")
                            .at(Span::new(start, start + 2), "this `/*` is never closed")
                            .help("close it with `*/`"),
                    );
                    i = bytes.len();
                }
            },
            b'a'..=b'z' | b'A'..=b'Z' | b'_' => {
                while i < bytes.len() && is_ident_byte(bytes[i]) {
                    i += 1;
                }
                push(&mut tokens, TokenKind::Ident, start, i);
            }
            b'0'..=b'9' => {
                i = number_end(bytes, i);
                let kind = if bytes.get(i) == Some(&b'i') && !bytes.get(i + 1).is_some_and(|&b| is_ident_byte(b)) {
                    i += 1;
                    TokenKind::Imaginary
                } else {
                    TokenKind::Number
                };
                if bytes.get(i).is_some_and(|&b| is_ident_byte(b)) {
                    let mut end = i;
                    while end < bytes.len() && is_ident_byte(bytes[end]) {
                        end += 1;
                    }
                    let (number, rest) = (&text[start..i], &text[i..end]);
                    // `0x10`, `1_000`, `0b1`: the syntax of another language's numbers.
                    let foreign = rest.starts_with('_')
                        || (number == "0"
                            && rest.len() > 1
                            && matches!(rest.as_bytes()[0], b'x' | b'X' | b'b' | b'B' | b'o' | b'O'));
                    let d = if foreign {
                        Diagnostic::error(format!("`{number}{rest}` is not a number of the model language"))
                            .at(Span::new(start, end), "not a number here")
                            .note("numbers are decimal: `1000`, `0.0136`, `2.5e-3` (no `_` separators, no `0x`, `0b` or `0o` prefixes)")
                    } else {
                        Diagnostic::error("a number cannot run into a name")
                            .at(Span::new(start, end), "write `*` between a number and a name")
                            .help(format!("did you mean `{number}*{rest}`?"))
                    };
                    diags.push(d);
                    i = end;
                }
                push(&mut tokens, kind, start, i);
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                if bytes.get(i) == Some(&b'"') {
                    i += 1;
                    push(&mut tokens, TokenKind::Str, start, i);
                } else {
                    i = i.min(bytes.len());
                    diags.push(
                        Diagnostic::error("unterminated string")
                            .at(Span::new(start, i), "this string is not closed on its line")
                            .help("close it with `\"`"),
                    );
                    push(&mut tokens, TokenKind::Str, start, i);
                }
            }
            _ => {
                let kind = match c {
                    b'(' => Some(TokenKind::LParen),
                    b')' => Some(TokenKind::RParen),
                    b'[' => Some(TokenKind::LBracket),
                    b']' => Some(TokenKind::RBracket),
                    b'{' => Some(TokenKind::LBrace),
                    b'}' => Some(TokenKind::RBrace),
                    b',' => Some(TokenKind::Comma),
                    b';' => Some(TokenKind::Semicolon),
                    b':' => Some(TokenKind::Colon),
                    b'.' => Some(TokenKind::Dot),
                    b'=' => Some(TokenKind::Equals),
                    b'+' => Some(TokenKind::Plus),
                    b'-' => Some(TokenKind::Minus),
                    b'*' => Some(TokenKind::Star),
                    b'/' => Some(TokenKind::Slash),
                    b'^' => Some(TokenKind::Caret),
                    b'\'' => Some(TokenKind::Prime),
                    _ => None,
                };
                match kind {
                    Some(kind) => {
                        i += 1;
                        push(&mut tokens, kind, start, i);
                    }
                    None => {
                        let ch = text[i..].chars().next().unwrap_or('?');
                        i += ch.len_utf8();
                        let mut d = Diagnostic::error(format!("unexpected character `{}`", ch.escape_default()))
                            .at(Span::new(start, i), "not part of the model language");
                        if !ch.is_ascii() && ch.is_alphabetic() {
                            d = d.help("names are ASCII letters, digits and `_`");
                        }
                        diags.push(d);
                    }
                }
            }
        }
    }
    push(&mut tokens, TokenKind::Eof, text.len(), text.len());
    tokens
}

fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// The end of a number that starts at `i`: digits, an optional fraction, an optional exponent.
fn number_end(bytes: &[u8], mut i: usize) -> usize {
    let digits = |i: &mut usize| {
        while *i < bytes.len() && bytes[*i].is_ascii_digit() {
            *i += 1;
        }
    };
    digits(&mut i);
    if bytes.get(i) == Some(&b'.') && bytes.get(i + 1).is_some_and(u8::is_ascii_digit) {
        i += 1;
        digits(&mut i);
    }
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(bytes.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        if bytes.get(j).is_some_and(u8::is_ascii_digit) {
            i = j;
            digits(&mut i);
        }
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(text: &str) -> Vec<TokenKind> {
        let mut diags = Diagnostics::default();
        let tokens = lex(text, &mut diags);
        assert!(diags.is_empty(), "{diags:?}");
        tokens.into_iter().map(|t| t.kind).collect()
    }

    #[test]
    fn numbers_names_and_comments() {
        use TokenKind::*;
        assert_eq!(kinds("x = 2.5e-3*y // c\n"), [Ident, Equals, Number, Star, Ident, Newline, Eof]);
        assert_eq!(kinds("/* a\n b */ 45.9i"), [Newline, Imaginary, Eof]);
        assert_eq!(kinds("theta1'"), [Ident, Prime, Eof]);
    }

    #[test]
    fn a_number_running_into_a_name_is_an_error() {
        let mut diags = Diagnostics::default();
        let tokens = lex("2x", &mut diags);
        assert_eq!(diags.len(), 1);
        assert_eq!(tokens[0].kind, TokenKind::Number);
    }

    #[test]
    fn bad_characters_are_reported_and_skipped() {
        let mut diags = Diagnostics::default();
        let tokens = lex("x = 1 # 2", &mut diags);
        assert_eq!(diags.len(), 1);
        assert_eq!(tokens.len(), 5);
    }
}
