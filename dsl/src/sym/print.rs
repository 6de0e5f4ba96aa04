//! Printing expressions back to `.lie` syntax.
//!
//! The text re-parses to the same canonical expression (for exact numbers): the parser
//! builds products and sums through the same constructors, and the printer writes
//! exactly what those constructors produce. Terms print in canonical order with the
//! constant last, products as `coefficient*numerator/denominator`, `x^(1/2)` as `sqrt(x)`.

use super::expr::{ExprId, Exprs, Node};
use super::number::Number;
use rustc_hash::FxHashMap as HashMap;

/// Binding strength, loosest first; a subexpression is parenthesized when it binds more
/// loosely than its position needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Sum,
    Product,
    Unary,
    Power,
    Atom,
}

/// Expressions printed together, each shared subexpression once: `lets` are
/// `(name, text)` in dependency order (a let's text names only earlier lets), `roots` the
/// roots' texts, which may name any let. Read back after the lets, every text is the
/// node it was printed from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shared {
    /// The shared subexpressions, `(name, text)`, each naming only earlier ones.
    pub lets: Vec<(String, String)>,
    /// Each root's text, in the order the roots were given.
    pub roots: Vec<String>,
}

/// A subexpression of at most this printed size (in nodes, a let's name counting one) is
/// written out at every use: `x^2`, `sin(q1 + q2)`, `m*l/Ja`.
const INLINE_SIZE: usize = 6;

/// A larger subexpression used more than once is written out at each use, rather than named,
/// while the text its repetitions add is at most this many nodes (its printed size, a
/// let's name counting one, times its uses after the first). Each node then adds a
/// bounded amount of repeated text, so the whole stays proportional to the graph, and a
/// short formula is not cut into lets.
const REPEAT_LIMIT: usize = 24;

/// One piece of a node's text: literal text, or a child to write at a precedence.
enum Piece {
    Text(String),
    Str(&'static str),
    Node(ExprId, Prec),
    /// A term of a sum or a product written with its sign dropped (the caller wrote it).
    Term(ExprId, bool),
    /// `b^x` for a positive number `x`.
    Power(ExprId, Number),
}

impl Exprs {
    /// `e` in `.lie` syntax, written out in full (as a tree: a shared node is written at
    /// every use). For derived expressions, [`print_shared`](Self::print_shared) writes
    /// text proportional to the graph.
    pub fn print(&self, e: ExprId) -> String {
        let mut out = String::new();
        self.write(e, Prec::Sum, &|_| None, &mut out);
        out
    }

    /// `e` in `.lie` syntax for a message: in full up to `limit` nodes as a tree, else
    /// its size, shared subexpressions and all (`an expression of 41000 nodes as a tree, 900
    /// distinct`), so that no message grows with the tree.
    pub fn print_brief(&self, e: ExprId, limit: u64) -> String {
        let tree = self.tree_size(e);
        if tree <= limit {
            format!("`{}`", self.print(e))
        } else {
            format!("an expression of {tree} nodes as a tree, {} distinct", self.dag_size(&[e]))
        }
    }

    /// `roots` in `.lie` syntax, together: a subexpression used more than once and
    /// larger than a few nodes is written once, as a `let` the texts name (`t1`, `t2`,
    /// ..., skipping the arena's symbol names). The text is proportional to the graph
    /// however large the tree.
    pub fn print_shared(&self, roots: &[ExprId]) -> Shared {
        let order = self.postorder(roots, |_| true);
        let mut uses: HashMap<ExprId, usize> = HashMap::default();
        for &r in roots {
            *uses.entry(r).or_default() += 1;
        }
        for &id in &order {
            self.node(id).for_each_child(|c| *uses.entry(c).or_default() += 1);
        }
        // Children first: a node's printed size counts a named child as one.
        let mut size: HashMap<ExprId, usize> = HashMap::default();
        let mut names: HashMap<ExprId, String> = HashMap::default();
        let mut next = 1usize;
        let mut named_in_order = Vec::new();
        for &id in &order {
            let mut n = 1usize;
            self.node(id).for_each_child(|c| n = n.saturating_add(if names.contains_key(&c) { 1 } else { size[&c] }));
            size.insert(id, n);
            if n > INLINE_SIZE && (uses[&id] - 1).saturating_mul(n) > REPEAT_LIMIT {
                let name = loop {
                    let name = format!("t{next}");
                    next += 1;
                    if self.lookup_symbol(&name).is_none() {
                        break name;
                    }
                };
                names.insert(id, name);
                named_in_order.push(id);
            }
        }
        let text = |e: ExprId| {
            // The node itself in full, its named children by name.
            let mut out = String::new();
            self.write(e, Prec::Sum, &|c| if c == e { None } else { names.get(&c).map(String::as_str) }, &mut out);
            out
        };
        Shared {
            lets: named_in_order.iter().map(|&id| (names[&id].clone(), text(id))).collect(),
            roots: roots.iter().map(|&r| text(r)).collect(),
        }
    }

    /// Writes `e` (parenthesized if it binds more loosely than `min`) without recursion:
    /// the pieces still to write wait on a stack. `named` gives the name a node is
    /// written as instead of its text.
    fn write<'n>(&self, e: ExprId, min: Prec, named: &dyn Fn(ExprId) -> Option<&'n str>, out: &mut String) {
        let mut stack = vec![Piece::Node(e, min)];
        while let Some(piece) = stack.pop() {
            let pieces = match piece {
                Piece::Text(t) => {
                    out.push_str(&t);
                    continue;
                }
                Piece::Str(t) => {
                    out.push_str(t);
                    continue;
                }
                Piece::Node(e, min) => {
                    if let Some(name) = named(e) {
                        out.push_str(name);
                        continue;
                    }
                    let mut pieces = Vec::new();
                    if self.precedence(e) < min {
                        pieces.push(Piece::Str("("));
                        self.bare(e, named, &mut pieces);
                        pieces.push(Piece::Str(")"));
                    } else {
                        self.bare(e, named, &mut pieces);
                    }
                    pieces
                }
                Piece::Term(e, abs) => {
                    let mut pieces = Vec::new();
                    self.term(e, abs, &mut pieces);
                    pieces
                }
                Piece::Power(b, x) => {
                    let mut pieces = Vec::new();
                    self.power(b, x, &mut pieces);
                    pieces
                }
            };
            stack.extend(pieces.into_iter().rev());
        }
    }

    fn precedence(&self, e: ExprId) -> Prec {
        match self.node(e) {
            Node::Num(n) => number_precedence(*n),
            Node::Pi | Node::Sym(_) | Node::Call(..) => Prec::Atom,
            Node::Pow(_, x) => match self.as_number(*x) {
                Some(n) if n.is_negative() => Prec::Product,
                Some(n) if n == Number::HALF => Prec::Atom,
                _ => Prec::Power,
            },
            Node::Mul(factors) => match self.as_number(factors[0]) {
                Some(c) if c.is_negative() => Prec::Unary,
                _ => Prec::Product,
            },
            Node::Add(_) => Prec::Sum,
        }
    }

    /// The pieces of `e` itself, unparenthesized.
    fn bare<'n>(&self, e: ExprId, named: &dyn Fn(ExprId) -> Option<&'n str>, out: &mut Vec<Piece>) {
        match self.node(e) {
            Node::Num(n) => out.push(Piece::Text(format_number(*n))),
            Node::Pi => out.push(Piece::Str("pi")),
            Node::Sym(s) => out.push(Piece::Text(self.symbol_name(*s).to_string())),
            Node::Call(f, a) => {
                out.push(Piece::Str(f.name()));
                out.push(Piece::Str("("));
                out.push(Piece::Node(*a, Prec::Sum));
                out.push(Piece::Str(")"));
            }
            Node::Add(terms) => {
                let (constants, rest): (Vec<ExprId>, Vec<ExprId>) =
                    terms.iter().partition(|&&t| self.as_number(t).is_some());
                for (i, &t) in rest.iter().chain(&constants).enumerate() {
                    // A named term keeps its sign in its name.
                    let negative = named(t).is_none() && self.could_extract_minus_term(t);
                    match (i, negative) {
                        (0, false) => out.push(Piece::Node(t, Prec::Sum)),
                        (0, true) => {
                            out.push(Piece::Str("-"));
                            out.push(Piece::Term(t, true));
                        }
                        (_, false) => {
                            out.push(Piece::Str(" + "));
                            out.push(Piece::Node(t, Prec::Sum));
                        }
                        (_, true) => {
                            out.push(Piece::Str(" - "));
                            out.push(Piece::Term(t, true));
                        }
                    }
                }
            }
            Node::Mul(_) | Node::Pow(..) => out.push(Piece::Term(e, false)),
        }
    }

    /// Whether a term of a sum prints with a leading minus.
    fn could_extract_minus_term(&self, t: ExprId) -> bool {
        match self.node(t) {
            Node::Num(n) => n.is_negative(),
            Node::Mul(factors) => self.as_number(factors[0]).is_some_and(Number::is_negative),
            _ => false,
        }
    }

    /// A product (or a single power), as `c*a*b/(d*e)`; with `abs`, the coefficient's
    /// sign is left out (the caller wrote the minus).
    fn term(&self, e: ExprId, abs: bool, out: &mut Vec<Piece>) {
        let factors: Vec<ExprId> = match self.node(e) {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![e],
        };
        let mut coefficient = Number::ONE;
        let mut numerator: Vec<Vec<Piece>> = Vec::new();
        let mut denominator: Vec<Vec<Piece>> = Vec::new();
        for f in factors {
            match *self.node(f) {
                Node::Num(n) => coefficient = n,
                Node::Pow(b, x) => match self.as_number(x) {
                    Some(n) if n.is_negative() => denominator.push(vec![Piece::Power(b, n.neg())]),
                    Some(n) => numerator.push(vec![Piece::Power(b, n)]),
                    None => {
                        numerator.push(vec![Piece::Node(b, Prec::Atom), Piece::Str("^"), Piece::Node(x, Prec::Atom)])
                    }
                },
                _ => numerator.push(vec![Piece::Node(f, Prec::Unary)]),
            }
        }
        if abs {
            coefficient = coefficient.abs();
        }
        let unit = coefficient.is_one() && coefficient.is_exact();
        if coefficient == Number::MINUS_ONE && !numerator.is_empty() {
            out.push(Piece::Str("-"));
        } else if !unit || numerator.is_empty() {
            numerator.insert(0, vec![Piece::Text(format_number_in(coefficient, Prec::Product))]);
        }
        for (i, pieces) in numerator.into_iter().enumerate() {
            if i > 0 {
                out.push(Piece::Str("*"));
            }
            out.extend(pieces);
        }
        let several = denominator.len() > 1;
        if !denominator.is_empty() {
            out.push(Piece::Str(if several { "/(" } else { "/" }));
            for (i, pieces) in denominator.into_iter().enumerate() {
                if i > 0 {
                    out.push(Piece::Str("*"));
                }
                out.extend(pieces);
            }
            if several {
                out.push(Piece::Str(")"));
            }
        }
    }

    /// `b^x` for a positive number `x` (`b` itself for 1, `sqrt(b)` for 1/2).
    fn power(&self, b: ExprId, x: Number, out: &mut Vec<Piece>) {
        if x.is_one() && x.is_exact() {
            out.push(Piece::Node(b, Prec::Unary));
        } else if x == Number::HALF {
            out.extend([Piece::Str("sqrt("), Piece::Node(b, Prec::Sum), Piece::Str(")")]);
        } else {
            out.extend([Piece::Node(b, Prec::Atom), Piece::Str("^"), Piece::Text(format_number_in(x, Prec::Atom))]);
        }
    }
}

fn number_precedence(n: Number) -> Prec {
    let text = format_number(n);
    if text.starts_with('-') {
        Prec::Unary
    } else if text.contains('/') {
        Prec::Product
    } else {
        Prec::Atom
    }
}

/// A number, parenthesized if it binds more loosely than `min`.
fn format_number_in(n: Number, min: Prec) -> String {
    let text = format_number(n);
    if number_precedence(n) < min { format!("({text})") } else { text }
}

/// A number for a message: as [`format_number`] where that is a decimal, else to six
/// significant digits (`228191/88500` is `2.57843`).
pub fn format_decimal(n: Number) -> String {
    let exact = format_number(n);
    if !exact.contains('/') {
        return exact;
    }
    let v = n.to_f64();
    let digits = 5 - v.abs().log10().floor().clamp(-300.0, 5.0) as i32;
    let text = format!("{v:.*}", digits.max(0) as usize);
    if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.').to_string() } else { text }
}

/// A number as the parser reads it back: integers plain, rationals with a terminating
/// decimal expansion as decimals (`4.905`), others as `p/q`, floats in their shortest
/// round-trip form.
pub fn format_number(n: Number) -> String {
    match n {
        Number::Rational(p, 1) => p.to_string(),
        Number::Rational(p, q) => match terminating_decimal(p, q) {
            Some(text) => text,
            None => format!("{p}/{q}"),
        },
        Number::Float(f) if f.is_finite() => {
            let text = format!("{f:?}");
            if text.contains('e') || text.contains('.') { text } else { format!("{text}.0") }
        }
        Number::Float(f) => format!("{f}"),
    }
}

/// `p/q` as a decimal if `q` has no prime factor but 2 and 5 and the result is short.
fn terminating_decimal(p: i128, q: i128) -> Option<String> {
    let mut d = q;
    let (mut twos, mut fives) = (0u32, 0u32);
    while d % 2 == 0 {
        d /= 2;
        twos += 1;
    }
    while d % 5 == 0 {
        d /= 5;
        fives += 1;
    }
    if d != 1 {
        return None;
    }
    let digits = twos.max(fives);
    if digits > 12 {
        return None;
    }
    let scale = 10i128.checked_pow(digits)?;
    let scaled = p.checked_mul(scale / q)?;
    let sign = if scaled < 0 { "-" } else { "" };
    let magnitude = scaled.unsigned_abs();
    let whole = magnitude / scale as u128;
    let fraction = magnitude % scale as u128;
    let fraction = format!("{fraction:0width$}", width = digits as usize);
    Some(format!("{sign}{whole}.{}", fraction.trim_end_matches('0')))
}
