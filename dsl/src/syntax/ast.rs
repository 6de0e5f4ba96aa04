//! The spanned syntax tree of a `.lie` file: what was written, with no meaning attached.
//!
//! Names are not resolved here and numbers are kept as their text; `check` gives them
//! meaning. Every node carries the span it was parsed from.

use crate::source::Span;

/// A name as written, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The text of the name.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

/// What an expression is.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A real number, as written.
    Number(String),
    /// An imaginary number, as written without its `i`.
    Imaginary(String),
    /// A name, not resolved.
    Name(String),
    /// A rate `q'` of a generalized coordinate (Lagrangian models).
    Rate(String),
    /// `-operand`
    Neg(Box<Expr>),
    /// `a + b - c`: the terms, each with whether it is subtracted. Chains are flat, so a
    /// long sum is not a deep tree.
    Sum(Vec<(bool, Expr)>),
    /// `a * b / c`: the factors, each with whether it divides.
    Product(Vec<(bool, Expr)>),
    /// `base ^ exponent`
    Pow(Box<Expr>, Box<Expr>),
    /// `name(arguments)`: a function call.
    Call(Ident, Vec<Expr>),
    /// A part that did not parse (already reported).
    Error,
}

/// An expression, with where it is written.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where it is written.
    pub span: Span,
}

/// A value in a `controller` block.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// An expression: `kp = 12`, `poly = (s + 20)^2`.
    Expr(Expr),
    /// `true` or `false`, and where it is written.
    Bool(bool, Span),
    /// `[a, b, ...]`: the elements, and the span of the whole list.
    List(Vec<Expr>, Span),
}

impl Value {
    /// Where the value is written.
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
    /// The parts of the key: `poly.y1` is `poly`, `y1`.
    pub key: Vec<Ident>,
    /// The value.
    pub value: Value,
}

impl Entry {
    /// The key as written: its parts joined by `.`.
    pub fn key_name(&self) -> String {
        self.key.iter().map(|k| k.name.as_str()).collect::<Vec<_>>().join(".")
    }

    /// The span of the whole key.
    pub fn key_span(&self) -> Span {
        let first = self.key.first().map(|k| k.span).unwrap_or_default();
        self.key.iter().fold(first, |s, k| s.to(k.span))
    }
}

/// A declared name with an optional interval: `V in [-24, 24]`, `theta1 in [-pi, pi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    /// The declared name.
    pub name: Ident,
    /// The interval `in [lower, upper]`, if one is written.
    pub range: Option<(Expr, Expr)>,
}

/// What an item is.
#[derive(Clone, Debug, PartialEq)]
pub enum ItemKind {
    /// `model NAME "title"`
    Model {
        /// The model's name.
        name: Ident,
        /// The title, unquoted and with its escapes read, if one is written.
        title: Option<String>,
    },
    /// `param NAME = value`
    Param {
        /// The parameter's name.
        name: Ident,
        /// Its value.
        value: Expr,
    },
    /// `const NAME = value`
    Const {
        /// The constant's name.
        name: Ident,
        /// Its value.
        value: Expr,
    },
    /// `state x1, x2 in [lower, upper]`: the states, in order.
    State(Vec<Decl>),
    /// `input V in [-24, 24]`: the inputs, in order.
    Input(Vec<Decl>),
    /// `disturbance d1, d2`: exogenous signals the plant sees and controllers do not.
    Disturbance(Vec<Decl>),
    /// `let NAME = value`
    Let {
        /// The name defined.
        name: Ident,
        /// Its definition.
        value: Expr,
    },
    /// `der(s) = e`
    Der {
        /// The state.
        state: Ident,
        /// Its time derivative.
        value: Expr,
    },
    /// `f = [...]`, `g = [...]`, `g1 = [...]`
    Vector {
        /// The vector: `f`, `g`, `g1`, ...
        name: Ident,
        /// Its entries, one per state.
        elements: Vec<Expr>,
    },
    /// `output NAME = value`
    Output {
        /// The output's name.
        name: Ident,
        /// Its expression.
        value: Expr,
    },
    /// `controller NAME : KIND { key = value; ... }`
    Controller {
        /// The block's name.
        name: Ident,
        /// Its kind (`fl`, `sta`, `pid`), not checked here.
        kind: Ident,
        /// Its settings, in order.
        entries: Vec<Entry>,
    },
    /// `coords q1, q2`: generalized coordinates; each brings the states `q` and `q'`.
    Coords(Vec<Decl>),
    /// `lagrangian { L = ...; force q1 = ... }`
    Lagrangian {
        /// The `lagrangian` keyword, where the messages about the whole block point.
        keyword: Ident,
        /// The block's lines, in order.
        entries: Vec<LagrangianEntry>,
    },
    /// `operating theta1 = pi/2, theta2 = 0`: the state the zero-dynamics check
    /// linearizes at (states not named are 0); with a trailing `trim`, a guess, the
    /// equilibrium nearest it taken instead.
    Operating {
        /// The states' values.
        values: Vec<StateValue>,
        /// The `trim` word, if the line ends with it.
        trim: Option<Span>,
    },
}

/// `theta1 = pi/2` in an `operating` line; the name may be a rate (`theta1' = 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct StateValue {
    /// The state named (a rate such as `theta1'` included).
    pub state: Ident,
    /// Its value.
    pub value: Expr,
}

/// One line of a `lagrangian` block.
#[derive(Clone, Debug, PartialEq)]
pub enum LagrangianEntry {
    /// `L = expr`: the Lagrangian, kinetic minus potential energy.
    Lagrangian {
        /// `L`.
        name: Ident,
        /// The Lagrangian.
        value: Expr,
    },
    /// `force q = expr`: the generalized (non-conservative) force on the coordinate `q`.
    Force {
        /// The coordinate it acts on.
        coord: Ident,
        /// The force.
        value: Expr,
    },
}

/// One item of a file: a declaration, an equation or a block.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// What it is.
    pub kind: ItemKind,
    /// From the keyword to the end of the item.
    pub span: Span,
}

/// A whole file: its items in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct File {
    /// The items, in file order.
    pub items: Vec<Item>,
}
