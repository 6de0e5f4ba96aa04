//! The `model!` macro's work, on `proc_macro2` tokens (the `proc_macro` API panics
//! outside a macro, so this is testable): tell a path from inline text, compile, and
//! return the module, or the diagnostics as `compile_error!`s.
//!
//! Only here is `CARGO_MANIFEST_DIR` read, and only here is the tracking line
//! `const _: &str = include_str!("<abs path>");` added, so that editing the `.lie` file
//! rebuilds the crate (`tracked_path` is unstable, rust-lang/rust#99515) and no machine
//! path reaches `liectl emit` output or snapshots.

use crate::diag::{Diagnostics, render_plain};
use crate::emit;
use crate::lie::Options;
use crate::source::SourceFile;
use proc_macro2::{Span, TokenStream};
use quote::quote;

/// The `model!` macro: a string literal is the path of a model file (relative to
/// `CARGO_MANIFEST_DIR`), anything else the model written inline. Expands to the generated
/// module, or to the diagnostics as `compile_error!`s.
pub fn model(input: TokenStream) -> TokenStream {
    match syn::parse2::<syn::LitStr>(input.clone()) {
        Ok(path) => from_path(&path),
        Err(_) => inline(input),
    }
}

fn from_path(path: &syn::LitStr) -> TokenStream {
    let relative = path.value();
    let base = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let full = std::path::Path::new(&base).join(&relative);
    let file = match SourceFile::read(&full) {
        Ok(f) => SourceFile::new(relative.clone(), f.text),
        Err(e) => {
            if let Some((file, d)) = e.diagnostic() {
                let file = SourceFile::new(relative.clone(), file.text.clone());
                let mut diags = crate::diag::Diagnostics::default();
                diags.push(d);
                return errors(&file, &diags, path.span(), None);
            }
            let message = format!("cannot read the model file `{relative}`: {e}");
            return syn::Error::new(path.span(), message).to_compile_error();
        }
    };
    let tracked = full.display().to_string();
    match crate::compile(&file, &Options::default()) {
        Ok(compiled) => {
            let module = emit::module(&compiled, &relative, None);
            let notes = notes(&compiled, path.span());
            quote! {
                #module
                #notes
                const _: &str = ::core::include_str!(#tracked);
            }
        }
        Err(diags) => errors(&file, &diags, path.span(), Some(&tracked)),
    }
}

/// `model! { model name ... }`: the model is Rust tokens. Its text is the source text of
/// the tokens where the compiler keeps it (comments included), else their printout.
fn inline(input: TokenStream) -> TokenStream {
    let (text, spans) = source_text(&input);
    let file = SourceFile::new("model! input", text);
    match crate::compile(&file, &Options::default()) {
        Ok(compiled) => {
            let module = emit::module(&compiled, "model! { ... }", None);
            let span = spans.first().map_or_else(Span::call_site, |&(_, s)| s);
            let notes = notes(&compiled, span);
            quote!(#module #notes)
        }
        Err(diags) => {
            // Each error at the token its primary label covers, so rustc underlines it.
            let span_at = |offset: usize| {
                spans.iter().rev().find(|(start, _)| *start <= offset).map(|&(_, s)| s).unwrap_or_else(Span::call_site)
            };
            let mut out = TokenStream::new();
            for d in diags.errors() {
                let span = span_at(d.primary_span().map_or(0, |s| s.start as usize));
                out.extend(syn::Error::new(span, message(&file, d)).to_compile_error());
            }
            out
        }
    }
}

/// The model text of inline tokens: each token put back at its line and column (so the
/// newlines that end `.lie` items survive tokenization; comments are gone, which is
/// harmless). Where the compiler gives no positions, `;` must separate the items.
/// Returns the text and, for each token, its byte offset in the text and its span.
fn source_text(input: &TokenStream) -> (String, Vec<(usize, Span)>) {
    let mut pieces: Vec<(usize, usize, String, Span)> = Vec::new();
    collect(input.clone(), &mut pieces);
    let Some(&(first_line, ..)) = pieces.first() else { return (String::new(), Vec::new()) };
    // Blank lines up to the first token's, so lines and columns in the report are those
    // of the Rust file the macro is called in.
    let mut out: String = std::iter::repeat_n('\n', first_line.saturating_sub(1)).collect();
    let mut spans = Vec::with_capacity(pieces.len());
    let (mut line, mut column) = (first_line, 0usize);
    for (l, c, text, span) in pieces {
        if l > line {
            out.extend(std::iter::repeat_n('\n', l - line));
            (line, column) = (l, 0);
        }
        if c > column {
            out.extend(std::iter::repeat_n(' ', c - column));
            column = c;
        } else if c < column && !out.ends_with('\n') && !out.is_empty() {
            // No usable position (or overlapping tokens): keep them apart.
            out.push(' ');
            column += 1;
        }
        column += text.chars().count();
        spans.push((out.len(), span));
        out += &text;
    }
    (out, spans)
}

fn collect(tokens: TokenStream, out: &mut Vec<(usize, usize, String, Span)>) {
    use proc_macro2::{Delimiter, TokenTree};
    for tree in tokens {
        let at = |span: Span| {
            let start = span.start();
            (start.line, start.column)
        };
        match tree {
            TokenTree::Group(group) => {
                let (open, close) = match group.delimiter() {
                    Delimiter::Parenthesis => ("(", ")"),
                    Delimiter::Bracket => ("[", "]"),
                    Delimiter::Brace => ("{", "}"),
                    Delimiter::None => ("", ""),
                };
                let (l, c) = at(group.span_open());
                out.push((l, c, open.to_string(), group.span_open()));
                collect(group.stream(), out);
                let (l, c) = at(group.span_close());
                out.push((l, c, close.to_string(), group.span_close()));
            }
            other => {
                let (l, c) = at(other.span());
                out.push((l, c, other.to_string(), other.span()));
            }
        }
    }
}

/// What a model that compiles must not pass over in silence, as a warning rustc prints at
/// `span`: stable Rust has no way for a proc macro to emit a warning, so it is a
/// deprecated item's note, used there (`#[allow(deprecated)]` on an enclosing module
/// silences it). Today: the zero dynamics, their dimension and their stability, linearized
/// at the operating point (the `operating` line's, or x = 0).
///
/// ```text
/// warning: use of deprecated unit struct `...::ZeroDynamics`: `flexible_joint_collocated` has zero
///          dynamics of dimension 2: linearized at x = 0 (V = 0), ... not asymptotically stable ...
/// ```
fn notes(compiled: &crate::Compiled, span: Span) -> TokenStream {
    let model = &compiled.analyzed.model;
    let Some(zero) = &compiled.analyzed.analysis.zero_dynamics else { return TokenStream::new() };
    let note = format!(
        "`{}` has zero dynamics of dimension {}, which exact linearization leaves to themselves; {}",
        model.name,
        zero.dimension,
        zero.describe(model)
    );
    let use_it = quote::quote_spanned!(span=> let _ = ZeroDynamics;);
    quote! {
        const _: () = {
            #[deprecated(note = #note)]
            struct ZeroDynamics;
            #use_it
        };
    }
}

/// One `compile_error!` per diagnostic, each the full plain-text report.
fn errors(file: &SourceFile, diags: &Diagnostics, span: Span, tracked: Option<&str>) -> TokenStream {
    let mut out = TokenStream::new();
    for d in diags.errors() {
        out.extend(syn::Error::new(span, message(file, d)).to_compile_error());
    }
    if let Some(path) = tracked {
        out.extend(quote!(
            const _: &str = ::core::include_str!(#path);
        ));
    }
    out
}

/// A diagnostic as a compile error's message: the plain report without its leading
/// `error: ` (rustc writes its own).
fn message(file: &SourceFile, d: &crate::diag::Diagnostic) -> String {
    let text = render_plain(file, std::iter::once(d));
    text.strip_prefix("error: ").unwrap_or(&text).trim_end().to_string()
}
