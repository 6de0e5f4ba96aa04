//! The expression arena: a hash-consed DAG.
//!
//! Every distinct expression is stored once; an [`ExprId`] is an index into the arena, so
//! structural equality is id equality, and common subexpressions are shared by
//! construction (CSE then becomes scheduling). Nodes are only created through the smart
//! constructors in `simplify`, so every stored node is in canonical form:
//!
//! - `Add` has at least two terms, none an `Add`, like terms collected, sorted, the numeric
//!   term (if any) first;
//! - `Mul` has at least two factors, none a `Mul`, powers of one base collected, sorted,
//!   the numeric coefficient (if not 1) first; a number times a single sum is distributed;
//! - `Pow` never has exponent 0 or 1; `sqrt(x)` is `x^(1/2)`, `a/b` is `a*b^-1`.

use super::number::Number;
use rustc_hash::FxHashMap as HashMap;

/// An expression: the index of its node in the [`Exprs`] arena (equal ids, equal
/// expressions).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

/// A symbol of the arena (a parameter, state, input, or one the pipeline makes), numbered
/// in creation order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymbolId(pub u32);

/// The functions of the model language (`sqrt` is a power).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// `sin`
    Sin,
    /// `cos`
    Cos,
    /// `tan`
    Tan,
    /// `exp`
    Exp,
    /// `ln`, the natural logarithm.
    Ln,
    /// `sinh`
    Sinh,
    /// `cosh`
    Cosh,
    /// `tanh`
    Tanh,
    /// `atan`
    Atan,
    /// `abs`, the absolute value: its derivative is `sign`, which has none at 0.
    Abs,
    /// `sign`: -1, 0 or 1 (0 at 0, as the runtime's `math::sign`); its derivative is 0
    /// except at 0, where it has none.
    Sign,
}

impl Func {
    /// Every function, in declaration order.
    pub const ALL: [Func; 11] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Ln,
        Func::Sinh,
        Func::Cosh,
        Func::Tanh,
        Func::Atan,
        Func::Abs,
        Func::Sign,
    ];

    /// Its name in the model language.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Atan => "atan",
            Func::Abs => "abs",
            Func::Sign => "sign",
        }
    }

    /// The function called `name` in the model language (not `sqrt`, which is a power).
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The function at `x`, through `libm` as the generated code's `Real` for f64 computes
    /// it (the platform's `std` functions may differ in the last bit, and a Lie
    /// derivative's cancellations can make that 1e-11 of a result), so the interpreter
    /// agrees with the generated code bit for bit.
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Func::Sin => libm::sin(x),
            Func::Cos => libm::cos(x),
            Func::Tan => libm::tan(x),
            Func::Exp => libm::exp(x),
            Func::Ln => libm::log(x),
            Func::Sinh => libm::sinh(x),
            Func::Cosh => libm::cosh(x),
            Func::Tanh => libm::tanh(x),
            Func::Atan => libm::atan(x),
            Func::Abs => libm::fabs(x),
            Func::Sign => {
                if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else {
                    x // ±0 or NaN, as the runtime's `math::sign`
                }
            }
        }
    }
}

/// One node of the arena: a number, π, a symbol, or an operation on earlier nodes.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A number.
    Num(Number),
    /// π.
    Pi,
    /// A symbol.
    Sym(SymbolId),
    /// A sum of at least two terms, none a sum.
    Add(Box<[ExprId]>),
    /// A product of at least two factors, none a product.
    Mul(Box<[ExprId]>),
    /// `base ^ exponent`; the exponent is never 0 or 1.
    Pow(ExprId, ExprId),
    /// A function of one argument.
    Call(Func, ExprId),
}

impl Node {
    /// The terms or factors, a call's argument, or a power's base: not its exponent
    /// ([`Node::for_each_child`] visits both).
    pub fn children(&self) -> &[ExprId] {
        match self {
            Node::Add(c) | Node::Mul(c) => c,
            Node::Pow(b, _) => std::slice::from_ref(b),
            Node::Call(_, a) => std::slice::from_ref(a),
            Node::Num(_) | Node::Pi | Node::Sym(_) => &[],
        }
    }

    /// Every child, including a power's exponent.
    pub fn for_each_child(&self, mut f: impl FnMut(ExprId)) {
        match self {
            Node::Pow(b, e) => {
                f(*b);
                f(*e);
            }
            other => other.children().iter().copied().for_each(f),
        }
    }

    /// The same node with every child (a power's exponent too) replaced by `f(child)`.
    /// The result need not be canonical: [`Exprs::make`] builds it.
    pub fn map_children(&self, mut f: impl FnMut(ExprId) -> ExprId) -> Node {
        match self {
            Node::Num(_) | Node::Pi | Node::Sym(_) => self.clone(),
            Node::Add(terms) => Node::Add(terms.iter().map(|&t| f(t)).collect()),
            Node::Mul(factors) => Node::Mul(factors.iter().map(|&t| f(t)).collect()),
            Node::Pow(b, e) => Node::Pow(f(*b), f(*e)),
            Node::Call(func, a) => Node::Call(*func, f(*a)),
        }
    }
}

/// Symbols the engine tracks for each node, as a bit set over the first 128 symbol ids;
/// a node with a larger symbol is marked as depending on everything (a safe answer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct SymbolSet(u128, bool);

impl SymbolSet {
    fn of(symbol: SymbolId) -> SymbolSet {
        if symbol.0 < 128 { SymbolSet(1 << symbol.0, false) } else { SymbolSet(0, true) }
    }

    fn union(self, other: SymbolSet) -> SymbolSet {
        SymbolSet(self.0 | other.0, self.1 | other.1)
    }

    fn contains(self, symbol: SymbolId) -> bool {
        self.1 || (symbol.0 < 128 && self.0 & (1 << symbol.0) != 0)
    }
}

/// The arena, with the symbol table and the memo tables of the passes.
#[derive(Clone, Debug, Default)]
pub struct Exprs {
    nodes: Vec<Node>,
    symbols_of: Vec<SymbolSet>,
    depths: Vec<u32>,
    index: HashMap<Node, ExprId>,
    names: Vec<String>,
    by_name: HashMap<String, SymbolId>,
    pub(crate) diff_memo: HashMap<(ExprId, SymbolId), ExprId>,
    pub(crate) expand_memo: HashMap<ExprId, ExprId>,
    /// The largest budget each expression's expansion went over.
    pub(crate) expand_failed: HashMap<ExprId, usize>,
    /// Vector fields directional derivatives have been taken along, by their entries.
    pub(crate) fields: HashMap<Vec<(SymbolId, ExprId)>, u32>,
    pub(crate) directional_memo: HashMap<(ExprId, u32), ExprId>,
    /// How many [`expand_bounded`](Exprs::expand_bounded) calls went over the budget.
    pub(crate) over_budget: usize,
}

impl Exprs {
    /// An empty arena.
    pub fn new() -> Exprs {
        Exprs::default()
    }

    /// The symbol called `name`, created on first use. Symbols order by creation, which is
    /// the order terms and factors are printed in.
    pub fn symbol(&mut self, name: &str) -> SymbolId {
        if let Some(&id) = self.by_name.get(name) {
            return id;
        }
        let id = SymbolId(self.names.len() as u32);
        self.names.push(name.to_string());
        self.by_name.insert(name.to_string(), id);
        id
    }

    /// The symbol called `name`, if it was created.
    pub fn lookup_symbol(&self, name: &str) -> Option<SymbolId> {
        self.by_name.get(name).copied()
    }

    /// The name of the symbol `id`.
    pub fn symbol_name(&self, id: SymbolId) -> &str {
        &self.names[id.0 as usize]
    }

    /// How many symbols were created.
    pub fn symbol_count(&self) -> usize {
        self.names.len()
    }

    /// The node `id` stands for.
    pub fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// How many distinct nodes the arena holds.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the arena holds no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Stores a node that is already canonical (only `simplify` calls this).
    pub(crate) fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let mut symbols = match node {
            Node::Sym(s) => SymbolSet::of(s),
            _ => SymbolSet::default(),
        };
        let mut depth = 0;
        node.for_each_child(|c| {
            symbols = symbols.union(self.symbols_of[c.0 as usize]);
            depth = depth.max(self.depths[c.0 as usize]);
        });
        self.depths.push(depth + 1);
        let id = ExprId(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.symbols_of.push(symbols);
        self.index.insert(node, id);
        id
    }

    /// The length of the longest path from `e` to a leaf (a leaf has depth 1).
    pub fn depth(&self, e: ExprId) -> u32 {
        self.depths[e.0 as usize]
    }

    /// Whether `e` mentions `symbol` (conservatively true for symbol ids of 128 and up).
    pub fn depends_on(&self, e: ExprId, symbol: SymbolId) -> bool {
        self.symbols_of[e.0 as usize].contains(symbol)
    }

    /// Whether `e` mentions no symbol at all: a number (its value known now).
    pub fn is_constant(&self, e: ExprId) -> bool {
        self.symbols_of[e.0 as usize] == SymbolSet::default()
    }

    /// Whether `e` mentions any of `symbols`.
    pub fn depends_on_any(&self, e: ExprId, symbols: &[SymbolId]) -> bool {
        symbols.iter().any(|&s| self.depends_on(e, s))
    }

    /// The symbols `e` mentions, in id order.
    pub fn free_symbols(&self, e: ExprId) -> Vec<SymbolId> {
        let mut out: Vec<SymbolId> = self
            .postorder(&[e], |_| true)
            .into_iter()
            .filter_map(|id| match self.node(id) {
                Node::Sym(s) => Some(*s),
                _ => None,
            })
            .collect();
        out.sort();
        out
    }

    /// The number `e` is, if it is one.
    pub fn as_number(&self, e: ExprId) -> Option<Number> {
        match self.node(e) {
            Node::Num(n) => Some(*n),
            _ => None,
        }
    }

    /// Whether `e` is the number 0.
    pub fn is_zero(&self, e: ExprId) -> bool {
        self.as_number(e).is_some_and(Number::is_zero)
    }

    /// The size of `e` as a tree: every use of a shared node counted again (saturating
    /// at `u64::MAX`). Computed over the DAG, so it costs the DAG's size however large
    /// the tree.
    pub fn tree_size(&self, e: ExprId) -> u64 {
        self.fold(&[e], |_, _, sizes: &[u64]| sizes.iter().fold(1u64, |a, &b| a.saturating_add(b)))[0]
    }

    /// The number of distinct nodes reachable from `roots` (the size as a DAG).
    pub fn dag_size(&self, roots: &[ExprId]) -> usize {
        self.postorder(roots, |_| true).len()
    }

    /// The nodes reachable from `roots` through nodes `descend` accepts (a rejected node
    /// is listed, its children are not reached through it), in increasing id order. A
    /// node's children are made before it, so this lists every node after its children:
    /// the order in which every pass visits the graph, without recursion.
    pub fn postorder(&self, roots: &[ExprId], descend: impl Fn(ExprId) -> bool) -> Vec<ExprId> {
        let mut seen: rustc_hash::FxHashSet<ExprId> = Default::default();
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            out.push(id);
            if descend(id) {
                self.node(id).for_each_child(|c| {
                    if !seen.contains(&c) {
                        stack.push(c)
                    }
                });
            }
        }
        out.sort_unstable();
        out
    }

    /// A value per node, children first: `rule(id, node, values of its children in
    /// [`Node::for_each_child`] order)`; returns the roots' values. Iterative over
    /// [`postorder`](Self::postorder), so it costs the DAG, whatever the depth.
    pub fn fold<T: Clone>(&self, roots: &[ExprId], mut rule: impl FnMut(ExprId, &Node, &[T]) -> T) -> Vec<T> {
        let order = self.postorder(roots, |_| true);
        let mut values: HashMap<ExprId, T> = HashMap::default();
        values.reserve(order.len());
        let mut children: Vec<T> = Vec::new();
        for id in order {
            let node = self.node(id);
            children.clear();
            node.for_each_child(|c| children.push(values[&c].clone()));
            let v = rule(id, node, &children);
            values.insert(id, v);
        }
        roots.iter().map(|r| values[r].clone()).collect()
    }
}
