//! Lowering syntax expressions into the symbolic engine, resolving names on the way.
//!
//! Chains of `*` and `/` (and of `+` and `-`) become one n-ary product (sum), so the
//! canonical form of `2*x*(a + b)` does not depend on how the parser grouped it; this is
//! what makes printed expressions read back to the same node.

use super::names::nearest;
use crate::diag::{Diagnostic, Diagnostics};
use crate::source::Span;
use crate::sym::{ExprId, Exprs, Func, Number};
use crate::syntax::ast::{Expr, ExprKind};

/// What a name resolves to, decided by the caller (the model's scope).
pub enum Resolved {
    Expr(ExprId),
    /// Not usable here; the scope reports why (an unknown name, a name in a `let` cycle,
    /// a parameter in a `const`). Lowering goes on with a placeholder.
    Reported,
}

pub struct Lowerer<'a> {
    pub exprs: &'a mut Exprs,
    pub diags: &'a mut Diagnostics,
}

impl Lowerer<'_> {
    /// `e` as an expression; a constant part that is not a finite number (a division by
    /// zero, `exp(1000)`, `ln(0)`), or that cannot be held exactly, is an error at its
    /// span, and lowers to 0 so that one mistake is reported once.
    pub fn lower(&mut self, e: &Expr, resolve: &mut dyn FnMut(&mut Exprs, &str, Span) -> Resolved) -> ExprId {
        let errors = self.diags.errors().count();
        let v = self.lower_unchecked(e, resolve);
        if self.diags.errors().count() > errors {
            return v;
        }
        self.finite(v, e)
    }

    /// `v` (lowered from `e`), or 0 with an error if `v` is a constant whose value is not
    /// a finite number, or a number arithmetic could not hold exactly.
    fn finite(&mut self, v: ExprId, e: &Expr) -> ExprId {
        if !self.exprs.is_constant(v) {
            return v;
        }
        // error: `exp(1000)` is not a finite number
        let value = self.exprs.eval_at(v, &[]);
        if !value.is_finite() {
            let what = if value.is_nan() { "not a number" } else { "infinite" };
            self.diags.push(
                Diagnostic::error("this constant is not a finite number")
                    .at(e.span, format!("its value is {what} ({value})"))
                    .help("a value of the model must be a finite number: check for a division by zero, an overflow, or a function outside its domain"),
            );
            return self.exprs.zero();
        }
        // error: `2^200` cannot be held exactly
        if let Some(n) = self.exprs.as_number(v).filter(|n| !n.is_exact()) {
            self.diags.push(
                Diagnostic::error("this constant cannot be held exactly")
                    .at(e.span, format!("its value, about {:.4e}, needs more than 128-bit integers", n.to_f64()))
                    .note("liectl keeps every number as an exact fraction of 128-bit integers: magnitudes from about 1e-38 to 1.7e38, and 38 significant digits")
                    .help("rescale the model's units, so that its values are of their own scale"),
            );
            return self.exprs.zero();
        }
        v
    }

    fn lower_unchecked(&mut self, e: &Expr, resolve: &mut dyn FnMut(&mut Exprs, &str, Span) -> Resolved) -> ExprId {
        match &e.kind {
            ExprKind::Number(text) => match Number::parse(text) {
                Some(n) => self.exprs.num(n),
                None => {
                    self.diags.push(Diagnostic::error(format!("`{text}` is not a number")).at(e.span, "not a number"));
                    self.exprs.zero()
                }
            },
            ExprKind::Imaginary(_) => {
                self.diags.push(
                    Diagnostic::error("an imaginary number is not a value of the model")
                        .at(e.span, "imaginary numbers are only for `poles = [...]`"),
                );
                self.exprs.zero()
            }
            // A rate `q'` is the state named `q'` (a Lagrangian model makes one per
            // coordinate); elsewhere the scope reports it.
            ExprKind::Rate(name) => self.name(&format!("{name}'"), e.span, resolve),
            ExprKind::Name(name) => self.name(name, e.span, resolve),
            ExprKind::Neg(inner) => {
                let v = self.lower(inner, resolve);
                self.exprs.neg(v)
            }
            ExprKind::Sum(terms) => {
                let mut out = Vec::with_capacity(terms.len());
                self.collect_sum(terms, false, &mut out, resolve);
                self.exprs.add(&out)
            }
            ExprKind::Product(factors) => {
                let mut out = Vec::with_capacity(factors.len());
                self.collect_product(factors, false, &mut out, resolve);
                self.exprs.mul(&out)
            }
            ExprKind::Pow(base, exponent) => {
                let b = self.lower(base, resolve);
                let x = self.lower(exponent, resolve);
                if self.exprs.is_zero(b) && self.exprs.as_number(x).is_some_and(|n| n.is_negative()) {
                    return self.division_by_zero(base.span, "0 to a negative power");
                }
                self.exprs.pow(b, x)
            }
            ExprKind::Call(func, args) => {
                let values: Vec<ExprId> = args.iter().map(|a| self.lower(a, resolve)).collect();
                let Some(f) = function(&func.name) else {
                    let mut d = Diagnostic::error(format!("unknown function `{}`", func.name))
                        .at(func.span, "not a function of the model language");
                    let names = function_names();
                    if let Some(near) = nearest(&func.name, names.iter().copied()) {
                        d = d.help(format!("did you mean `{near}`?"));
                    }
                    d = d.note(format!("the functions are {}", quoted_list(&names)));
                    self.diags.push(d);
                    return self.exprs.zero();
                };
                if values.len() != 1 {
                    self.diags.push(
                        Diagnostic::error(format!("`{}` takes 1 argument, found {}", func.name, values.len()))
                            .at(e.span, format!("called with {} arguments", values.len())),
                    );
                    return self.exprs.zero();
                }
                match f {
                    Function::Sqrt => self.exprs.sqrt(values[0]),
                    Function::Func(f) => self.exprs.call(f, values[0]),
                }
            }
            ExprKind::Error => self.exprs.zero(),
        }
    }

    fn name(&mut self, name: &str, span: Span, resolve: &mut dyn FnMut(&mut Exprs, &str, Span) -> Resolved) -> ExprId {
        if name == "pi" {
            return self.exprs.pi();
        }
        match resolve(self.exprs, name, span) {
            Resolved::Expr(e) => e,
            Resolved::Reported => self.exprs.zero(),
        }
    }

    /// The terms of a sum, with parenthesized sums inside it flattened into the same list.
    fn collect_sum(
        &mut self,
        terms: &[(bool, Expr)],
        negate: bool,
        out: &mut Vec<ExprId>,
        resolve: &mut dyn FnMut(&mut Exprs, &str, Span) -> Resolved,
    ) {
        for (minus, e) in terms {
            let negate = negate ^ minus;
            if let ExprKind::Sum(inner) = &e.kind {
                self.collect_sum(inner, negate, out, resolve);
                continue;
            }
            let v = self.lower(e, resolve);
            out.push(if negate { self.exprs.neg(v) } else { v });
        }
    }

    /// The factors of a product, with parenthesized products inside it flattened into the
    /// same list (`a/(b*c)` divides by both `b` and `c`).
    fn collect_product(
        &mut self,
        factors: &[(bool, Expr)],
        invert: bool,
        out: &mut Vec<ExprId>,
        resolve: &mut dyn FnMut(&mut Exprs, &str, Span) -> Resolved,
    ) {
        for (divide, e) in factors {
            let invert = invert ^ divide;
            // `-a*b` is `-1*a*b` (not `(-a)*b`, which would distribute the sign over a
            // sum `a`), so a printed product reads back as the same node.
            let mut e = e;
            while let ExprKind::Neg(inner) = &e.kind {
                out.push(self.exprs.num(Number::MINUS_ONE));
                e = inner;
            }
            if let ExprKind::Product(inner) = &e.kind {
                self.collect_product(inner, invert, out, resolve);
                continue;
            }
            let v = self.lower(e, resolve);
            if invert && self.exprs.is_zero(v) {
                out.push(self.division_by_zero(e.span, "this divisor is 0"));
                continue;
            }
            out.push(if invert {
                let m = self.exprs.num(Number::MINUS_ONE);
                self.exprs.pow(v, m)
            } else {
                v
            });
        }
    }
}

impl Lowerer<'_> {
    // error: division by zero
    fn division_by_zero(&mut self, span: Span, label: &str) -> ExprId {
        self.diags.push(Diagnostic::error("division by zero").at(span, label).help(
            "a value of the model must be a finite number; if a parameter is 0 here, the model is singular for it",
        ));
        self.exprs.zero()
    }
}

enum Function {
    Sqrt,
    Func(Func),
}

/// The functions of the model language: every [`Func`], and `sqrt` after `ln`.
pub fn function_names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = Func::ALL.iter().map(|f| f.name()).collect();
    let after_ln = names.iter().position(|&n| n == "ln").map_or(names.len(), |i| i + 1);
    names.insert(after_ln, "sqrt");
    names
}

fn function(name: &str) -> Option<Function> {
    if name == "sqrt" { Some(Function::Sqrt) } else { Func::from_name(name).map(Function::Func) }
}

/// Whether `name` is a function of the model language.
pub fn is_function(name: &str) -> bool {
    function(name).is_some()
}

pub fn quoted_list(names: &[&str]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}
