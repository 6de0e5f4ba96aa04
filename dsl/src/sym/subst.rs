//! Substitution of expressions for symbols.

use super::expr::{ExprId, Exprs, Node, SymbolId};
use rustc_hash::FxHashMap;
use std::collections::HashMap;

impl Exprs {
    /// `e` with every symbol in `map` replaced by its expression (simultaneously). Only
    /// the nodes that mention one of those symbols are rebuilt, children first.
    pub fn substitute(&mut self, e: ExprId, map: &HashMap<SymbolId, ExprId>) -> ExprId {
        let symbols: Vec<SymbolId> = map.keys().copied().collect();
        let order = self.postorder(&[e], |id| self.depends_on_any(id, &symbols));
        let mut memo: FxHashMap<ExprId, ExprId> = FxHashMap::default();
        for id in order {
            let result = match self.node(id) {
                _ if !self.depends_on_any(id, &symbols) => id,
                Node::Sym(s) => map.get(s).copied().unwrap_or(id),
                node => {
                    let node = node.map_children(|c| memo[&c]);
                    self.make(node)
                }
            };
            memo.insert(id, result);
        }
        memo[&e]
    }
}
