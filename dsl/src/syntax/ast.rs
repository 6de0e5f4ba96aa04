//! The spanned syntax tree of a `.lie` file: what was written, with no meaning attached.
//!
//! Names are not resolved here and numbers are kept as their text; `check` gives them
//! meaning. Every node carries the span it was parsed from.

use crate::source::Span;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A real number, as written.
    Number(String),
    /// An imaginary number, as written without its `i`.
    Imaginary(String),
    Name(String),
    /// A rate `q'` of a generalized coordinate (Lagrangian models).
    Rate(String),
    Neg(Box<Expr>),
    /// `a + b - c`: the terms, each with whether it is subtracted. Chains are flat, so a
    /// long sum is not a deep tree.
    Sum(Vec<(bool, Expr)>),
    /// `a * b / c`: the factors, each with whether it divides.
    Product(Vec<(bool, Expr)>),
    /// `base ^ exponent`
    Pow(Box<Expr>, Box<Expr>),
    Call(Ident, Vec<Expr>),
    /// A part that did not parse (already reported).
    Error,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

/// A value in a `controller` block.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Expr(Expr),
    Bool(bool, Span),
    List(Vec<Expr>, Span),
}

impl Value {
    pub fn span(&self) -> Span {
        match self {
            Value::Expr(e) => e.span,
            Value::Bool(_, span) | Value::List(_, span) => *span,
        }
    }
}

/// `key = value` in a `controller` block; a key may be dotted (`poly.y1`).
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub key: Vec<Ident>,
    pub value: Value,
}

impl Entry {
    pub fn key_name(&self) -> String {
        self.key.iter().map(|k| k.name.as_str()).collect::<Vec<_>>().join(".")
    }

    pub fn key_span(&self) -> Span {
        let first = self.key.first().map(|k| k.span).unwrap_or_default();
        self.key.iter().fold(first, |s, k| s.to(k.span))
    }
}

/// A declared name with an optional interval: `V in [-24, 24]`, `theta1 in [-pi, pi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    pub name: Ident,
    pub range: Option<(Expr, Expr)>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ItemKind {
    /// `model NAME "title"`
    Model {
        name: Ident,
        title: Option<String>,
    },
    Param {
        name: Ident,
        value: Expr,
    },
    Const {
        name: Ident,
        value: Expr,
    },
    State(Vec<Decl>),
    Input(Vec<Decl>),
    /// `disturbance d1, d2`: exogenous signals the plant sees and controllers do not.
    Disturbance(Vec<Decl>),
    Let {
        name: Ident,
        value: Expr,
    },
    /// `der(s) = e`
    Der {
        state: Ident,
        value: Expr,
    },
    /// `f = [...]`, `g = [...]`, `g1 = [...]`
    Vector {
        name: Ident,
        elements: Vec<Expr>,
    },
    Output {
        name: Ident,
        value: Expr,
    },
    Controller {
        name: Ident,
        kind: Ident,
        entries: Vec<Entry>,
    },
    /// `coords q1, q2`: generalized coordinates; each brings the states `q` and `q'`.
    Coords(Vec<Decl>),
    /// `lagrangian { L = ...; force q1 = ... }`
    Lagrangian {
        keyword: Ident,
        entries: Vec<LagrangianEntry>,
    },
    /// `operating theta1 = pi/2, theta2 = 0`: the state the zero-dynamics check
    /// linearizes at (states not named are 0).
    Operating(Vec<StateValue>),
}

/// `theta1 = pi/2` in an `operating` line; the name may be a rate (`theta1' = 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct StateValue {
    pub state: Ident,
    pub value: Expr,
}

/// One line of a `lagrangian` block.
#[derive(Clone, Debug, PartialEq)]
pub enum LagrangianEntry {
    /// `L = expr`: the Lagrangian, kinetic minus potential energy.
    Lagrangian { name: Ident, value: Expr },
    /// `force q = expr`: the generalized (non-conservative) force on the coordinate `q`.
    Force { coord: Ident, value: Expr },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    pub kind: ItemKind,
    /// From the keyword to the end of the item.
    pub span: Span,
}

/// A whole file: its items in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct File {
    pub items: Vec<Item>,
}
