//! A straight-line [`Program`] as Rust statements: one `let` per instruction (in blocks
//! for a long program, see [`chunked`]), operands written through a [`Scope`] that says
//! what each symbol is called in the function.
//!
//! The statements are written as text, the way prettyplease prints them. For `model!`
//! the text is read into tokens; for `liectl emit` (a scope with [`Bodies`]) it is kept
//! aside, a placeholder statement stands in the tokens, and [`splice`] puts the text in
//! the formatted file: the bulk of a file is never parsed and printed again.

use super::names;
use crate::sym::{Exprs, Func, Number, Op, Operand, Program, SymbolId};
use proc_macro2::TokenStream;
use quote::quote;
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::Write;
use std::rc::Rc;

/// The statement blocks of a file being emitted, in order: the n-th is where the
/// placeholder `__liectl_statements!(n);` stands.
pub type Bodies = Rc<RefCell<Vec<String>>>;

/// The placeholder's macro name (no model name can start with two underscores and
/// `liectl`, and nothing else writes it).
const PLACEHOLDER: &str = "__liectl_statements!";

/// What each symbol is in the function being generated.
#[derive(Clone, Default)]
pub struct Scope {
    /// Each symbol's expression, as text and as tokens.
    symbols: HashMap<SymbolId, (String, TokenStream)>,
    /// Where the statements go as text (`liectl emit`); `None` for `model!`.
    pub bodies: Option<Bodies>,
}

impl Scope {
    /// Symbol `s` is the expression `text` (such as `p.Ja` or `reference[0usize]`).
    pub fn bind(&mut self, s: SymbolId, text: impl Into<String>) {
        let text = text.into();
        let tokens = text.parse().unwrap_or_else(|_| quote!(::core::compile_error!("a generated name")));
        self.symbols.insert(s, (text, tokens));
    }

    /// Whether the statements carry `//` comments: in `liectl emit`'s file, not in what
    /// `model!` expands to.
    pub fn writes_comments(&self) -> bool {
        self.bodies.is_some()
    }

    pub fn operand(&self, exprs: &Exprs, o: Operand) -> TokenStream {
        match o {
            Operand::Symbol(s) if self.symbols.contains_key(&s) => self.symbols[&s].1.clone(),
            _ => self.text(exprs, o).parse().expect("an operand"),
        }
    }

    /// The operand as text.
    fn text(&self, exprs: &Exprs, o: Operand) -> String {
        match o {
            Operand::Const(n) => constant_text(n),
            Operand::Temp(i) => names::temp(i).to_string(),
            Operand::Symbol(s) => match self.symbols.get(&s) {
                Some((text, _)) => text.clone(),
                // Every program symbol is bound by its caller; a gap is a compiler bug,
                // and the generated code then fails to compile, naming it.
                None => format!("::core::compile_error!({:?})", format!("unbound symbol {}", exprs.symbol_name(s))),
            },
        }
    }
}

/// A program split for a struct that keeps its fixed work: the instructions that read
/// only fixed symbols run once (`derive`, when the parameters are set), the others at
/// every call; `derived` are the fixed results the others (or the outputs) read.
pub struct Hoisted {
    pub invariant: Vec<bool>,
    pub variant: Vec<bool>,
    pub derived: Vec<proc_macro2::Ident>,
}

impl Hoisted {
    pub fn new(program: &Program, fixed: impl Fn(SymbolId) -> bool) -> Hoisted {
        let invariant = program.invariant_instructions(fixed);
        let variant: Vec<bool> = invariant.iter().map(|i| !i).collect();
        let mut needed = vec![false; invariant.len()];
        let mut need = |o: Operand| {
            if let Operand::Temp(t) = o {
                needed[t as usize] |= invariant[t as usize];
            }
        };
        for (i, op) in program.instructions.iter().enumerate() {
            if variant[i] {
                op.operands().into_iter().for_each(&mut need);
            }
        }
        program.outputs.iter().copied().for_each(&mut need);
        let derived = (0..needed.len()).filter(|&i| needed[i]).map(|i| names::temp(i as u32)).collect();
        Hoisted { invariant, variant, derived }
    }

    /// Operations per call (the rest run once).
    pub fn variant_count(&self) -> usize {
        self.variant.iter().filter(|v| **v).count()
    }

    pub fn invariant_count(&self) -> usize {
        self.invariant.iter().filter(|v| **v).count()
    }

    /// The methods of a struct with fields `params: Params<T>` and `derived: [T; K]`:
    /// `params`, `set_params` (documented by `set_doc`) and `derive`, which runs
    /// `derive_body` (the fixed statements) and returns the derived values.
    pub fn params_methods(&self, derive_body: TokenStream, set_doc: &str) -> TokenStream {
        let derived = &self.derived;
        let len = proc_macro2::Literal::usize_unsuffixed(derived.len());
        quote! {
            pub fn params(&self) -> &Params<T> {
                &self.params
            }

            #[doc = #set_doc]
            pub fn set_params(&mut self, params: Params<T>) {
                self.derived = Self::derive(&params);
                self.params = params;
            }

            fn derive(p: &Params<T>) -> [T; #len] {
                #derive_body
                [#(#derived),*]
            }
        }
    }
}

/// A numeric constant as `T::from_f64(...)` (exact to f64; rustc folds the conversion;
/// `T` is bound by `::liectl_runtime::Real` wherever generated code names a constant).
pub fn constant(n: Number) -> TokenStream {
    constant_text(n).parse().expect("a constant")
}

/// [`constant`] as text.
pub fn constant_text(n: Number) -> String {
    format!("T::from_f64({})", f64_text(n.to_f64()))
}

/// An `f64` literal of exactly `v` as text (its shortest decimal, which reads back to
/// `v`; `f64::INFINITY`, `f64::NEG_INFINITY` or `f64::NAN` where it is not finite).
pub fn f64_text(v: f64) -> String {
    if v.is_finite() {
        proc_macro2::Literal::f64_unsuffixed(v).to_string()
    } else if v.is_nan() {
        "f64::NAN".into()
    } else if v > 0.0 {
        "f64::INFINITY".into()
    } else {
        "f64::NEG_INFINITY".into()
    }
}

/// The statements computing the instructions of `program` that `emit` selects;
/// `comments` attaches a `//` comment (in `liectl emit` only) before the instruction
/// with that index.
pub fn statements(
    exprs: &Exprs,
    program: &Program,
    scope: &Scope,
    comments: &HashMap<usize, String>,
    emit: &[bool],
) -> TokenStream {
    // sin and cos of one argument come from one `sin_cos` (one argument reduction), at
    // the first of the two.
    let mut trig: HashMap<Operand, [Option<usize>; 2]> = HashMap::new();
    for (i, op) in program.instructions.iter().enumerate() {
        match *op {
            Op::Call(Func::Sin, a) if emit[i] => trig.entry(a).or_default()[0] = Some(i),
            Op::Call(Func::Cos, a) if emit[i] => trig.entry(a).or_default()[1] = Some(i),
            _ => {}
        }
    }
    let pairs: HashMap<usize, (usize, usize)> =
        trig.values().filter_map(|&[s, c]| Some((s?, c?))).flat_map(|(s, c)| [(s, (s, c)), (c, (s, c))]).collect();
    // Each statement, at the instruction it is emitted for, with the temporaries it
    // defines (and their instructions).
    let mut statements: Vec<Statement> = Vec::new();
    let comment = |text: &mut String, i: usize| {
        if let Some(c) = comments.get(&i) {
            let _ = writeln!(text, "// {c}");
        }
    };
    for (i, op) in program.instructions.iter().enumerate() {
        if !emit[i] {
            continue;
        }
        let o = |x: Operand| scope.text(exprs, x);
        let mut text = String::new();
        if let (Some(&(s, c)), Op::Call(_, a)) = (pairs.get(&i), *op) {
            if i == s.max(c) {
                continue;
            }
            comment(&mut text, s);
            comment(&mut text, c);
            let (ts, tc) = (names::temp(s as u32), names::temp(c as u32));
            let _ = writeln!(text, "let ({ts}, {tc}): (T, T) = ::liectl_runtime::math::sin_cos({});", o(a));
            statements.push(Statement { at: i, text, defines: vec![(s, ts.to_string()), (c, tc.to_string())] });
            continue;
        }
        let value = match *op {
            Op::Add(a, b) => format!("{} + {}", o(a), o(b)),
            Op::Sub(a, b) => format!("{} - {}", o(a), o(b)),
            Op::Mul(a, b) => format!("{} * {}", o(a), o(b)),
            Op::Div(a, b) => format!("{} / {}", o(a), o(b)),
            Op::Neg(a) => format!("-{}", o(a)),
            Op::Sqrt(a) => format!("::liectl_runtime::math::sqrt({})", o(a)),
            Op::Powf(a, b) => format!("::liectl_runtime::math::powf({}, {})", o(a), o(b)),
            Op::Call(f, a) => format!("::liectl_runtime::math::{}({})", f.name(), o(a)),
        };
        comment(&mut text, i);
        let t = names::temp(i as u32).to_string();
        let _ = writeln!(text, "let {t}: T = {value};");
        statements.push(Statement { at: i, text, defines: vec![(i, t)] });
    }
    let text = chunked(program, emit, statements);
    match &scope.bodies {
        Some(bodies) if !text.is_empty() => {
            let mut bodies = bodies.borrow_mut();
            bodies.push(text);
            let n = proc_macro2::Literal::usize_unsuffixed(bodies.len() - 1);
            quote!(__liectl_statements!(#n);)
        }
        Some(_) => TokenStream::new(),
        None => text.parse().expect("generated statements"),
    }
}

/// The formatted file `skeleton` with each placeholder line replaced by its statements,
/// indented as the placeholder was.
pub fn splice(skeleton: &str, bodies: &[String]) -> String {
    let mut out = String::with_capacity(skeleton.len() + bodies.iter().map(|b| b.len() * 3 / 2).sum::<usize>());
    for line in skeleton.lines() {
        let trimmed = line.trim_start();
        let body = trimmed
            .strip_prefix(PLACEHOLDER)
            .and_then(|rest| rest.strip_prefix('(')?.strip_suffix(");")?.parse::<usize>().ok())
            .and_then(|n| bodies.get(n));
        let Some(body) = body else {
            out.push_str(line);
            out.push('\n');
            continue;
        };
        let indent = &line[..line.len() - trimmed.len()];
        let mut depth = 0usize;
        for statement_line in body.lines() {
            // Chunk blocks (`let t = {` ... `};`) nest one level.
            if statement_line.starts_with(['}', ')']) {
                depth = depth.saturating_sub(1);
            }
            out.push_str(indent);
            out.push_str(&"    ".repeat(depth));
            out.push_str(statement_line);
            out.push('\n');
            if !statement_line.starts_with("//") && statement_line.ends_with(['{', '(']) {
                depth += 1;
            }
        }
    }
    out
}

/// One statement of [`statements`]: emitted for instruction `at`, defining the
/// temporaries of `defines` (instruction, name); its text ends with a newline.
struct Statement {
    at: usize,
    text: String,
    defines: Vec<(usize, String)>,
}

/// How many statements one block may hold before the statements are grouped.
const CHUNK: usize = 64;

/// The statements in order. Beyond a few thousand, every `let` of one long sequence is
/// a scope nested in the previous, and rustc's debug info (LLVM's DWARF writer recurses
/// once per scope) overflows its stack: so the statements go in blocks of [`CHUNK`], each
/// binding to the enclosing scope, by one tuple `let`, the temporaries read after it (by
/// a later instruction, one not emitted here, or as an output), and the nesting stays
/// [`CHUNK`] plus the number of blocks. The values and their order are the same.
fn chunked(program: &Program, emit: &[bool], statements: Vec<Statement>) -> String {
    if statements.len() <= 16 * CHUNK {
        return statements.into_iter().map(|s| s.text).collect();
    }
    // Per temporary: the last instruction emitted here that reads it, and whether anything
    // else does (an instruction emitted elsewhere, or the caller, through an output).
    let n = program.instructions.len();
    let mut last_read = vec![0usize; n];
    let mut read_elsewhere = vec![false; n];
    for (i, op) in program.instructions.iter().enumerate() {
        for o in op.operands() {
            if let Operand::Temp(t) = o {
                if emit[i] {
                    last_read[t as usize] = last_read[t as usize].max(i);
                } else {
                    read_elsewhere[t as usize] = true;
                }
            }
        }
    }
    for o in &program.outputs {
        if let Operand::Temp(t) = *o {
            read_elsewhere[t as usize] = true;
        }
    }
    let mut out = String::new();
    for chunk in statements.chunks(CHUNK) {
        let end = chunk.iter().map(|s| s.at).max().unwrap_or(0);
        let live: Vec<&str> = chunk
            .iter()
            .flat_map(|s| &s.defines)
            .filter(|&&(i, _)| read_elsewhere[i] || last_read[i] > end)
            .map(|(_, t)| t.as_str())
            .collect();
        // A tuple too long for a line has a name per line, as prettyplease writes it.
        let tuple = match live.join(", ") {
            names if names.len() <= 70 => format!("({names})"),
            _ => format!("(\n{})", live.iter().map(|t| format!("{t},\n")).collect::<String>()),
        };
        let (open, close) = match live.as_slice() {
            [] => ("{".to_string(), "}".to_string()),
            [one] => (format!("let {one} = {{"), format!("{one}\n}};")),
            _ => (format!("let {tuple} = {{"), format!("{tuple}\n}};")),
        };
        out.push_str(&open);
        out.push('\n');
        for s in chunk {
            out.push_str(&s.text);
        }
        out.push_str(&close);
        out.push('\n');
    }
    out
}
