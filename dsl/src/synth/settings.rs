//! A controller block's settings, read for one output's law: each key's value checked
//! and every error at the key or value it is about.

use super::DEFAULT_MIN_RCOND;
use super::poly::{self, Poly, PolyError};
use crate::check::nearest;
use crate::diag::{Diagnostic, Diagnostics};
use crate::model::{self, Model};
use crate::sym::{ExprId, Number};
use crate::syntax::ast::{Entry, Value};

/// A block's settings as one output's law reads them.
#[derive(Clone, Copy, Debug)]
pub struct Settings<'a> {
    pub entries: &'a [Entry],
    pub block: &'a model::Controller,
    pub kind: &'a str,
    /// The output whose own keys (`poly.y1`) come before the shared ones; `None` for a
    /// one-output model, or for the block's own settings.
    pub channel: Option<&'a str>,
}

impl Settings<'_> {
    /// `key.OUTPUT` for this output, else the shared `key`.
    pub fn entry(&self, key: &str) -> Option<&Entry> {
        self.own(key).or_else(|| self.exact(key))
    }

    /// `key.OUTPUT` for this output only.
    pub fn own(&self, key: &str) -> Option<&Entry> {
        let channel = self.channel?;
        self.entries.iter().find(|e| e.key.len() == 2 && e.key[0].name == key && e.key[1].name == channel)
    }

    pub fn exact(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key_name() == key)
    }

    // error: the `fl` controller `fl` needs `poly.y2`
    pub fn missing(&self, key: &str, what: &str, diags: &mut Diagnostics) {
        let (name, also) = match self.channel {
            Some(c) => (format!("{key}.{c}"), format!(" (or `{key} = ...` for every output)")),
            None => (key.to_string(), String::new()),
        };
        diags.push(
            Diagnostic::error(format!("the `{}` controller `{}` needs `{name}`", self.kind, self.block.name.name))
                .at(self.block.name.span, format!("no `{name}` in this block"))
                .help(format!("add `{name} = ...`{also}: {what}")),
        );
    }

    // error: `min_rcond` must be in (0, 1)
    pub fn min_rcond(&self, model: &Model, outputs: usize, diags: &mut Diagnostics) -> Option<Number> {
        let default = Number::parse(DEFAULT_MIN_RCOND).expect("a number");
        let Some(entry) = self.exact("min_rcond") else { return Some(default) };
        if outputs == 1 {
            diags.push(
                Diagnostic::error("`min_rcond` is for a decoupling matrix, and this model has one output")
                    .at(entry.key_span(), "no matrix to condition")
                    .note("a one-output step divides by L_g L_f^(r-1) h and is `SINGULAR` only where it is 0"),
            );
            return None;
        }
        let v = self.number(model, "min_rcond", diags)?;
        if v.is_negative() || v.is_zero() || v.cmp_value(Number::ONE).is_ge() {
            diags.push(
                Diagnostic::error(format!("`min_rcond` must be in (0, 1), found {}", crate::sym::format_number(v)))
                    .at(entry.value.span(), "a reciprocal condition number is between 0 (singular) and 1")
                    .help(format!("the default is {DEFAULT_MIN_RCOND}")),
            );
            return None;
        }
        Some(v)
    }

    pub fn bool(&self, key: &str, diags: &mut Diagnostics) -> Option<bool> {
        let entry = self.entry(key)?;
        match entry.value {
            Value::Bool(b, _) => Some(b),
            ref other => {
                diags.push(
                    Diagnostic::error(format!("`{key}` is `true` or `false`"))
                        .at(other.span(), "expected `true` or `false`"),
                );
                None
            }
        }
    }

    pub fn number(&self, model: &Model, key: &str, diags: &mut Diagnostics) -> Option<Number> {
        let entry = self.entry(key)?;
        let key = entry.key_name();
        let Value::Expr(e) = &entry.value else {
            diags.push(Diagnostic::error(format!("`{key}` is a number")).at(entry.value.span(), "expected a number"));
            return None;
        };
        match poly::from_expr(e, &|name| const_value(model, name)) {
            Ok(p) if p.degree() == 0 => Some(p.coefficients[0]),
            Ok(_) | Err(PolyError::NotPolynomial(_)) => {
                diags.push(
                    Diagnostic::error(format!("`{key}` must be a number"))
                        .at(e.span, "expected a number or a constant expression"),
                );
                None
            }
            Err(PolyError::Invalid(errors)) => {
                errors.into_iter().for_each(|d| diags.push(d));
                None
            }
            Err(PolyError::UnknownName(name)) => {
                diags.push(
                    Diagnostic::error(format!("unknown name `{name}` in `{key}`"))
                        .at(e.span, "a gain is a number, or an expression of numbers and `const`s"),
                );
                None
            }
        }
    }

    pub fn positive_number(&self, model: &Model, key: &str, diags: &mut Diagnostics) -> Option<Number> {
        let Some(entry) = self.entry(key) else {
            self.missing(key, "a positive gain", diags);
            return None;
        };
        let v = self.number(model, key, diags)?;
        let key = entry.key_name();
        if v.is_negative() || v.is_zero() {
            diags.push(
                Diagnostic::error(format!("`{key}` must be positive, found {}", crate::sym::format_number(v)))
                    .at(entry.value.span(), "not positive"),
            );
            return None;
        }
        Some(v)
    }

    /// The super-twisting gains from `delta`, the bound on the derivative of the lumped
    /// disturbance, by the paper's Proposition 1, derived again from its Lyapunov matrices
    /// (docs/paper.md: the printed eq. (19) has the sign of its `2 delta kappa3` term
    /// wrong). With P = [k1 -k2; -k2 k3] and Q0 + delta Q1 = I:
    ///   k3 = (k2 - 1)/(2 delta),  W = (k1 + a k2)/k3,
    ///   a = (k2 (k1 - delta k3) + k3 (1 + 2 delta k3)) / (k1 k3 - k2^2),
    /// valid for k2 > 1 and P > 0 (k1 > k2^2/k3). Unset, k2 = 2 and k1 = twice the bound.
    // error: super-twisting design: `kappa1` must exceed 8 for P > 0
    // note: super-twisting gains from `delta` = 10: a = ..., W = ...
    #[allow(clippy::type_complexity)]
    pub fn proposition_1(&self, model: &Model, diags: &mut Diagnostics) -> Option<(Option<Number>, Option<Number>)> {
        let entry = self.entry("delta")?;
        for key in ["W", "a"] {
            if let Some(e) = self.entry(key) {
                diags.push(
                    Diagnostic::error(format!("give either `W` and `a`, or `delta`; `{key}` is set too"))
                        .at(e.key_span(), "set here")
                        .also(entry.key_span(), "and `delta` here"),
                );
                return None;
            }
        }
        let delta = self.positive_number(model, "delta", diags)?;
        let two = Number::int(2);
        let k2 = match self.entry("kappa2") {
            Some(_) => self.number(model, "kappa2", diags)?,
            None => two,
        };
        if k2.cmp_value(Number::ONE).is_le() {
            let span = self.entry("kappa2").map_or(entry.key_span(), |e| e.value.span());
            diags.push(
                Diagnostic::error("super-twisting design: `kappa2` must exceed 1")
                    .at(span, "Proposition 1 needs kappa2 > 1"),
            );
            return None;
        }
        let k3 = k2.sub(Number::ONE).div(two.mul(delta));
        let bound = k2.mul(k2).div(k3);
        let k1 = match self.entry("kappa1") {
            Some(_) => self.number(model, "kappa1", diags)?,
            None => bound.mul(two),
        };
        if k1.cmp_value(bound).is_le() {
            let span = self.entry("kappa1").map_or(entry.key_span(), |e| e.value.span());
            diags.push(
                Diagnostic::error(format!(
                    "super-twisting design: `kappa1` must exceed {} for the Lyapunov matrix to be positive definite",
                    crate::sym::format_decimal(bound)
                ))
                .at(span, "too small")
                .note("P = [kappa1, -kappa2; -kappa2, kappa3] > 0 needs kappa1 kappa3 > kappa2^2"),
            );
            return None;
        }
        let a = k2
            .mul(k1.sub(delta.mul(k3)))
            .add(k3.mul(Number::ONE.add(two.mul(delta).mul(k3))))
            .div(k1.mul(k3).sub(k2.mul(k2)));
        let w = k1.add(a.mul(k2)).div(k3);
        if a.is_negative() || a.is_zero() || w.is_negative() || w.is_zero() {
            diags.push(Diagnostic::error("super-twisting design: these kappas give gains that are not positive").at(
                entry.key_span(),
                format!("a = {}, W = {}", crate::sym::format_decimal(a), crate::sym::format_decimal(w)),
            ));
            return None;
        }
        let f = |n: Number| crate::sym::format_decimal(n);
        diags.push(
            Diagnostic::info(format!(
                "super-twisting gains of `{}` from `delta` = {}: a = {}, W = {}",
                self.block.name.name,
                f(delta),
                f(a.abs()),
                f(w)
            ))
            .at(entry.key_span(), "Proposition 1")
            .note(format!("kappa1 = {}, kappa2 = {}, kappa3 = {}", f(k1), f(k2), f(k3))),
        );
        Some((Some(w), Some(a)))
    }

    // error: `poly` must have degree 4 (r = 4, the relative degree), found 2
    pub fn polynomial(
        &self,
        model: &Model,
        key: &str,
        degree: usize,
        why: &str,
        diags: &mut Diagnostics,
    ) -> Option<Poly> {
        // This output's own keys, if it has any, else the shared ones.
        let (given, poles) = match (self.own(key), self.own("poles")) {
            (None, None) => (self.exact(key), self.exact("poles")),
            own => own,
        };
        let (poly, span, source) = match (given, poles) {
            (Some(e), Some(p)) => {
                diags.push(
                    Diagnostic::error(format!("give either `{}` or `{}`, not both", e.key_name(), p.key_name()))
                        .at(p.key_span(), "a second way to give the polynomial"),
                );
                return None;
            }
            (None, None) => {
                self.missing(key, &format!("a monic polynomial in `s` of degree {degree}"), diags);
                return None;
            }
            (Some(entry), None) => {
                let key = entry.key_name();
                let Value::Expr(e) = &entry.value else {
                    diags.push(
                        Diagnostic::error(format!("`{key}` is a polynomial in `s`"))
                            .at(entry.value.span(), "expected an expression in `s`"),
                    );
                    return None;
                };
                match poly::from_expr(e, &|name| const_value(model, name)) {
                    Ok(p) => (p, e.span, key),
                    Err(PolyError::UnknownName(name)) => {
                        diags.push(
                            Diagnostic::error(format!("unknown name `{name}` in `{key}`"))
                                .at(e.span, "a polynomial in `s` with numbers and `const`s")
                                .help("the variable of the polynomial is `s`"),
                        );
                        return None;
                    }
                    Err(PolyError::NotPolynomial(what)) => {
                        diags.push(
                            Diagnostic::error(format!("`{key}` is not a polynomial in `s`"))
                                .at(e.span, format!("the term `{what}` is not a number times a power of `s`")),
                        );
                        return None;
                    }
                    Err(PolyError::Invalid(errors)) => {
                        errors.into_iter().for_each(|d| diags.push(d));
                        return None;
                    }
                }
            }
            (None, Some(entry)) => {
                let key = entry.key_name();
                let Value::List(items, span) = &entry.value else {
                    diags.push(
                        Diagnostic::error(format!("`{key}` is a list"))
                            .at(entry.value.span(), "expected `[p1, p2, ...]`"),
                    );
                    return None;
                };
                let mut poles = Vec::new();
                for item in items {
                    match poly::complex_value(item) {
                        Some(p) => poles.push(p),
                        None => {
                            diags.push(
                                Diagnostic::error("a pole is a number, real or complex")
                                    .at(item.span, "expected a number such as `-20` or `-63+45.9i`"),
                            );
                            return None;
                        }
                    }
                }
                match poly::from_poles(&poles) {
                    Ok(p) => (p, *span, key),
                    Err(i) => {
                        diags.push(
                            Diagnostic::error("complex poles come in conjugate pairs")
                                .at(items[i].span, "this pole's conjugate is not in the list")
                                .help("the closed loop is real: list `a-bi` with every `a+bi`"),
                        );
                        return None;
                    }
                }
            }
        };
        if poly.degree() != degree {
            diags.push(
                Diagnostic::error(format!("`{source}` must have degree {degree} ({why}), found {}", poly.degree()))
                    .at(span, format!("this is {}", poly.display())),
            );
            return None;
        }
        if !poly.leading().is_one() {
            diags.push(
                Diagnostic::error(format!(
                    "`{source}` must be monic: its leading coefficient is {}",
                    crate::sym::format_number(poly.leading())
                ))
                .at(span, format!("this is {}", poly.display()))
                .help("the gains are the lower coefficients of a polynomial whose highest power has coefficient 1"),
            );
            return None;
        }
        if let Err(why) = poly.routh_hurwitz() {
            diags.push(
                Diagnostic::error(format!("`{source}` is not Hurwitz: the closed loop it asks for is unstable"))
                    .at(span, format!("this is {}", poly.display()))
                    .note(why.explain())
                    .help("every root must have a negative real part, e.g. (s + 20)^n"),
            );
            return None;
        }
        Some(poly)
    }

    // error: `on` must name a state or a `let`
    pub fn on(&self, model: &Model, diags: &mut Diagnostics) -> Option<(StateOrLet, String)> {
        let Some(entry) = self.entry("on") else {
            self.missing("on", "the measured variable (a state or a `let`)", diags);
            return None;
        };
        let name = match &entry.value {
            Value::Expr(e) => match &e.kind {
                crate::syntax::ast::ExprKind::Name(n) => Some(n.clone()),
                _ => None,
            },
            _ => None,
        };
        let found = name.as_deref().and_then(|n| {
            model
                .states
                .iter()
                .find(|s| s.name == n)
                .map(|s| (StateOrLet::State(s.symbol), n))
                .or_else(|| model.lets.iter().find(|l| l.name == n).map(|l| (StateOrLet::Let(l.value), n)))
        });
        match found {
            Some((value, n)) => Some((value, n.to_string())),
            None => {
                let names =
                    model.states.iter().map(|s| s.name.as_str()).chain(model.lets.iter().map(|l| l.name.as_str()));
                let mut d = Diagnostic::error("`on` must name a state or a `let`")
                    .at(entry.value.span(), "not a state or a `let`");
                if let Some(n) = name.as_deref().and_then(|n| nearest(n, names)) {
                    d = d.help(format!("did you mean `{n}`?"));
                }
                diags.push(d);
                None
            }
        }
    }
}

pub enum StateOrLet {
    State(crate::sym::SymbolId),
    Let(ExprId),
}

fn const_value(model: &Model, name: &str) -> Option<Number> {
    model.consts.iter().find(|c| c.name == name).map(|c| c.value)
}
