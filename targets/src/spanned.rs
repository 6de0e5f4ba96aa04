//! TOML read with every value's span, for the files liectl reads besides models (the
//! scenario, the rig): a syntax or schema error, and every value checked after, is a
//! diagnostic at its key's line and column.

use crate::sim::SimError;
use liectl_dsl::diag::Diagnostic;
use liectl_dsl::source::{SourceFile, Span};
use serde::Deserialize;
use toml::Spanned;

/// `file` read into its schema `T`; an error says where, and that `docs` lists the keys.
pub fn parse<T: serde::de::DeserializeOwned>(file: &SourceFile, docs: &str) -> Result<T, SimError> {
    toml::from_str::<T>(&file.text).map_err(|e| {
        // error: unknown field `durations`, expected one of `title`, `duration`, ...
        let message = e.message().trim_end().trim_end_matches('.').to_string();
        let mut d = Diagnostic::error(message);
        if let Some(range) = e.span() {
            d = d.at(Span::new(range.start, range.end), "here");
        }
        SimError::single(file.clone(), d.help(format!("{docs} lists every key and its type")))
    })
}

/// Where a TOML value is, as a span into its file.
pub fn span<T>(s: &Spanned<T>) -> Span {
    let range = s.span();
    Span::new(range.start, range.end)
}

/// A TOML integer checked to lie in `lo..=hi`, or the error at its key.
pub fn integer_in(value: &Spanned<i64>, key: &str, lo: i64, hi: i64) -> Result<i64, Diagnostic> {
    let v = *value.get_ref();
    if v < lo || v > hi {
        // error: `substeps` must be in 1..=100000
        return Err(Diagnostic::error(format!("`{key}` must be in {lo}..={hi}")).at(span(value), format!("is {v}")));
    }
    Ok(v)
}

/// A number: a TOML float or integer, or a string holding a constant expression
/// (`"pi/2"`).
#[derive(Debug)]
pub enum Num {
    Int(i64),
    Float(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Num, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = Num;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number, or a string holding a constant expression such as \"pi/2\"")
            }
            fn visit_i64<E>(self, v: i64) -> Result<Num, E> {
                Ok(Num::Int(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Num, E> {
                i64::try_from(v).map(Num::Int).map_err(|_| E::custom("an integer beyond 2^63"))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Num, E> {
                Ok(Num::Float(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<Num, E> {
                Ok(Num::Text(v.to_string()))
            }
        }
        deserializer.deserialize_any(Visitor)
    }
}

/// A [`Num`] as a finite `f64` (a string evaluated as a constant expression of the model
/// language), or the error at its key.
pub fn number(key: &str, value: &Spanned<Num>) -> Result<f64, Diagnostic> {
    let v = match value.get_ref() {
        Num::Float(x) => *x,
        Num::Int(i) => *i as f64,
        Num::Text(text) => liectl_dsl::check::constant(text).map_err(|e| {
            // error: `reference.y.moves[0].to` is not a number: unknown name `p`
            Diagnostic::error(format!("`{key}` is not a number: {e}"))
                .at(span(value), "expected a number or a constant expression such as \"pi/2\"")
        })?,
    };
    if !v.is_finite() {
        return Err(Diagnostic::error(format!("`{key}` is not finite")).at(span(value), "NaN or infinite"));
    }
    Ok(v)
}
