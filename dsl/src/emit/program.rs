//! A straight-line [`Program`] as Rust statements: one `let` per instruction (in blocks
//! for a long program, see [`chunked`]), operands written through a [`Scope`] that says
//! what each symbol is called in the function.

use super::names;
use crate::sym::{Exprs, Func, Number, Op, Operand, Program, SymbolId};
use proc_macro2::TokenStream;
use quote::quote;
use std::collections::HashMap;

/// What each symbol is in the function being generated.
#[derive(Default)]
pub struct Scope {
    pub symbols: HashMap<SymbolId, TokenStream>,
}

impl Scope {
    pub fn operand(&self, exprs: &Exprs, o: Operand) -> TokenStream {
        match o {
            Operand::Const(n) => constant(n),
            Operand::Temp(i) => {
                let t = names::temp(i);
                quote!(#t)
            }
            Operand::Symbol(s) => match self.symbols.get(&s) {
                Some(tokens) => tokens.clone(),
                None => {
                    // Every program symbol is bound by its caller; a gap is a compiler bug,
                    // and the generated code then fails to compile, naming it.
                    let name = format!("unbound symbol {}", exprs.symbol_name(s));
                    quote!(::core::compile_error!(#name))
                }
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
    let v = n.to_f64();
    let lit = if v.is_finite() {
        proc_macro2::Literal::f64_unsuffixed(v).into_token_stream_checked()
    } else if v.is_nan() {
        quote!(f64::NAN)
    } else if v > 0.0 {
        quote!(f64::INFINITY)
    } else {
        quote!(f64::NEG_INFINITY)
    };
    quote!(T::from_f64(#lit))
}

trait IntoTokens {
    fn into_token_stream_checked(self) -> TokenStream;
}

impl IntoTokens for proc_macro2::Literal {
    fn into_token_stream_checked(self) -> TokenStream {
        let text = self.to_string();
        // A negative literal needs its sign outside the literal token.
        if let Some(rest) = text.strip_prefix('-') {
            let lit: proc_macro2::Literal = rest.parse().expect("a float literal");
            quote!(-#lit)
        } else {
            quote!(#self)
        }
    }
}

/// The statements computing the instructions of `program` that `emit` selects;
/// `comments` attaches a `#[comment]` (printed as `//` by prettyplease, in `liectl emit`
/// only) before the instruction with that index.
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
    let mut out = TokenStream::new();
    for (i, op) in program.instructions.iter().enumerate() {
        if !emit[i] {
            continue;
        }
        let t = names::temp(i as u32);
        let o = |x: Operand| scope.operand(exprs, x);
        if let (Some(&(s, c)), Op::Call(_, a)) = (pairs.get(&i), *op) {
            if i == s.max(c) {
                continue;
            }
            for k in [s, c] {
                if let Some(text) = comments.get(&k) {
                    let text = format!(" {text}");
                    out.extend(quote!(#[comment = #text]));
                }
            }
            let (ts, tc, a) = (names::temp(s as u32), names::temp(c as u32), o(a));
            out.extend(quote!(let (#ts, #tc): (T, T) = ::liectl_runtime::math::sin_cos(#a);));
            statements.push(Statement { at: i, tokens: std::mem::take(&mut out), defines: vec![(s, ts), (c, tc)] });
            continue;
        }
        let value = match *op {
            Op::Add(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a + #b)
            }
            Op::Sub(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a - #b)
            }
            Op::Mul(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a * #b)
            }
            Op::Div(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a / #b)
            }
            Op::Neg(a) => {
                let a = o(a);
                quote!(-#a)
            }
            Op::Sqrt(a) => {
                let a = o(a);
                quote!(::liectl_runtime::math::sqrt(#a))
            }
            Op::Powf(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(::liectl_runtime::math::powf(#a, #b))
            }
            Op::Call(f, a) => {
                let a = o(a);
                let f = function(f);
                quote!(::liectl_runtime::math::#f(#a))
            }
        };
        if let Some(text) = comments.get(&i) {
            let text = format!(" {text}");
            out.extend(quote!(#[comment = #text]));
        }
        out.extend(quote!(let #t: T = #value;));
        statements.push(Statement { at: i, tokens: std::mem::take(&mut out), defines: vec![(i, t)] });
    }
    chunked(program, emit, statements)
}

/// One statement of [`statements`]: emitted for instruction `at`, defining the
/// temporaries of `defines` (instruction, name).
struct Statement {
    at: usize,
    tokens: TokenStream,
    defines: Vec<(usize, proc_macro2::Ident)>,
}

/// How many statements one block may hold before the statements are grouped.
const CHUNK: usize = 64;

/// The statements in order. Beyond a few thousand, every `let` of one long sequence is
/// a scope nested in the previous, and rustc's debug info (LLVM's DWARF writer recurses
/// once per scope) overflows its stack: so the statements go in blocks of [`CHUNK`], each
/// binding to the enclosing scope, by one tuple `let`, the temporaries read after it (by
/// a later instruction, one not emitted here, or as an output), and the nesting stays
/// [`CHUNK`] plus the number of blocks. The values and their order are the same.
fn chunked(program: &Program, emit: &[bool], statements: Vec<Statement>) -> TokenStream {
    if statements.len() <= 16 * CHUNK {
        return statements.into_iter().map(|s| s.tokens).collect();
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
    let mut out = TokenStream::new();
    for chunk in statements.chunks(CHUNK) {
        let end = chunk.iter().map(|s| s.at).max().unwrap_or(0);
        let body: TokenStream = chunk.iter().map(|s| s.tokens.clone()).collect();
        let live: Vec<&proc_macro2::Ident> = chunk
            .iter()
            .flat_map(|s| &s.defines)
            .filter(|&&(i, _)| read_elsewhere[i] || last_read[i] > end)
            .map(|(_, t)| t)
            .collect();
        out.extend(match live.as_slice() {
            [] => quote!({ #body }),
            [one] => quote!(let #one = { #body #one };),
            _ => quote!(let (#(#live),*) = { #body (#(#live),*) };),
        });
    }
    out
}

fn function(f: Func) -> proc_macro2::Ident {
    proc_macro2::Ident::new(f.name(), proc_macro2::Span::call_site())
}
