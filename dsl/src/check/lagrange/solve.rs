//! The symbolic solve of M(q) q'' = b for the accelerations, any number of coordinates.
//!
//! Method: the coordinates are first split into the blocks of M, the connected components
//! of the graph with an edge i-j wherever M_ij is not identically zero. M is symmetric, so
//! after permuting the coordinates block by block it is block-diagonal, and each block
//! B is solved on its own: q''_B = adj(M_B) b_B / det M_B. The adjugate's cofactors are
//! minors, by Laplace expansion along their first row, each minor expanded once and
//! memoized by its (rows, columns) so that a 4x4's sixteen 3x3 cofactors share their 2x2
//! minors; a zero entry contributes no term. Only det M_B is divided by, so no pivot can
//! vanish at a state where M is regular (as a fraction-free elimination's could).
//!
//! Invariants: every acceleration of a block is `(sum_j adj_ij b_j) * d^-1` with the one
//! node `d = det M_B` (so CSE evaluates each determinant and its reciprocal once; `d` is
//! the expanded determinant where that is one term, else the first row's expansion as
//! formed, see [`divisor`]), and det M is the product of the blocks' expanded
//! determinants, identically zero exactly when one of them is (which the caller reports
//! as a singular mass matrix). A coupling-free model (M diagonal) divides each b_i by its
//! own M_ii, as the equations written by hand would.

use crate::model::MassBlock as Block;
use crate::sym::{ExprId, Exprs, Node, Number, SymbolId};
use std::collections::HashMap;

/// The most coordinates a block may have: the minors' rows and columns are bit sets of a
/// `u64`, one bit left for the mask of all of them.
pub(super) const MAX_COORDINATES: usize = 63;

/// q'' = M^-1 b, block by block.
pub(super) struct Solution {
    pub blocks: Vec<Block>,
    /// det M, the product of the blocks' expanded determinants.
    pub determinant: ExprId,
    pub accelerations: Vec<ExprId>,
}

/// The accelerations of M q'' = b, or `Err(det M)` with det M identically zero.
pub(super) fn solve(
    ex: &mut Exprs,
    mass: &[Vec<ExprId>],
    rhs: &[ExprId],
    varying: &[SymbolId],
) -> Result<Solution, ExprId> {
    let zero = ex.zero();
    let mut accelerations = vec![zero; mass.len()];
    let mut blocks = Vec::new();
    let mut singular = false;
    let mut expanded_dets = Vec::new();
    for coordinates in blocks_of(ex, mass) {
        let sub: Vec<Vec<ExprId>> =
            coordinates.iter().map(|&i| coordinates.iter().map(|&j| mass[i][j]).collect()).collect();
        let (formed, adjugate) = adjugate(ex, &sub, Some(varying));
        let expanded = ex.expand_bounded(formed);
        expanded_dets.push(expanded);
        let determinant = divisor(ex, &sub, &adjugate, expanded);
        if ex.is_zero(expanded) {
            singular = true;
        } else {
            let b: Vec<ExprId> = coordinates.iter().map(|&i| rhs[i]).collect();
            for (k, a) in divided(ex, &adjugate, &b, determinant).into_iter().enumerate() {
                accelerations[coordinates[k]] = a;
            }
        }
        blocks.push(Block { coordinates, determinant });
    }
    let determinant = ex.mul(&expanded_dets);
    if singular {
        return Err(determinant);
    }
    Ok(Solution { blocks, determinant, accelerations })
}

/// The connected components of M's non-zero pattern, each ascending, ordered by their
/// first coordinate.
fn blocks_of(ex: &Exprs, mass: &[Vec<ExprId>]) -> Vec<Vec<usize>> {
    let n = mass.len();
    let coupled = |i: usize, j: usize| !ex.is_zero(mass[i][j]) || !ex.is_zero(mass[j][i]);
    let mut block_of: Vec<Option<usize>> = vec![None; n];
    let mut blocks: Vec<Vec<usize>> = Vec::new();
    for start in 0..n {
        if block_of[start].is_some() {
            continue;
        }
        let id = blocks.len();
        block_of[start] = Some(id);
        let mut members = vec![start];
        let mut next = 0;
        while next < members.len() {
            let i = members[next];
            next += 1;
            for j in 0..n {
                if block_of[j].is_none() && coupled(i, j) {
                    block_of[j] = Some(id);
                    members.push(j);
                }
            }
        }
        members.sort_unstable();
        blocks.push(members);
    }
    blocks
}

/// The form of det M_B the accelerations divide by: `expanded` where it is one term (a
/// constant J1, or Ja*Jb once the cofactors cancel), else the expansion along the first
/// row as formed, sum_j M_0j adj_j0, which keeps the entries M_ij whole, as a hand-written
/// det = d11*d22 - d12^2 does: the Lie derivatives then differentiate the entries, which f
/// already computes, instead of the expansion's products of their terms (on the two-link
/// arm, L_f^4 y1 takes 267 operations instead of 294).
fn divisor(ex: &mut Exprs, m: &[Vec<ExprId>], adjugate: &[Vec<ExprId>], expanded: ExprId) -> ExprId {
    if !matches!(ex.node(expanded), Node::Add(_)) {
        return expanded;
    }
    let terms: Vec<ExprId> = (0..m.len()).map(|j| ex.mul(&[m[0][j], adjugate[j][0]])).collect();
    ex.add(&terms)
}

/// q''_i = (sum_j adj_ij b_j) * det^-1, the reciprocal one shared node. The sum is left
/// as formed (each adj_ij and b_j expanded, their products not), as a written `der`
/// equation is: the caller chooses between it and its expansion.
fn divided(ex: &mut Exprs, adjugate: &[Vec<ExprId>], b: &[ExprId], determinant: ExprId) -> Vec<ExprId> {
    let minus_one = ex.num(Number::MINUS_ONE);
    let inverse = ex.pow(determinant, minus_one);
    adjugate
        .iter()
        .map(|row| {
            let terms: Vec<ExprId> = row.iter().zip(b).map(|(&a, &bj)| ex.mul(&[a, bj])).collect();
            let sum = ex.add(&terms);
            ex.mul(&[sum, inverse])
        })
        .collect()
}

/// det M and adj(M), the transposed matrix of cofactors (M adj(M) = det(M) I): each minor
/// expanded, or with `varying` (the symbols a step sees change) expanded or as formed by
/// Laplace expansion, whichever a step computes with fewer operations (a 3x3 minor of an
/// arm's M expanded is a sum of a hundred products of cosines; as formed, a few products
/// of M's entries, which the step has).
pub(super) fn adjugate(ex: &mut Exprs, m: &[Vec<ExprId>], varying: Option<&[SymbolId]>) -> (ExprId, Vec<Vec<ExprId>>) {
    let n = m.len();
    assert!(n <= MAX_COORDINATES, "a block of {n} coordinates");
    let all = (1u64 << n) - 1;
    let mut minors = Minors { m, memo: HashMap::new(), varying };
    let determinant = minors.of(ex, all, all);
    let mut adj = vec![vec![ex.zero(); n]; n];
    for i in 0..n {
        for j in 0..n {
            let minor = minors.of(ex, all & !(1 << i), all & !(1 << j));
            adj[j][i] = if (i + j) % 2 == 0 { minor } else { ex.neg(minor) };
        }
    }
    (determinant, adj)
}

/// The minors of one square matrix, each expanded and memoized by its rows and columns
/// (bit sets).
struct Minors<'m> {
    m: &'m [Vec<ExprId>],
    memo: HashMap<(u64, u64), ExprId>,
    varying: Option<&'m [SymbolId]>,
}

impl Minors<'_> {
    /// det of the rows `rows` and columns `cols` (as many of each), by Laplace expansion
    /// along the first of the rows.
    fn of(&mut self, ex: &mut Exprs, rows: u64, cols: u64) -> ExprId {
        if rows == 0 {
            return ex.one();
        }
        if let Some(&d) = self.memo.get(&(rows, cols)) {
            return d;
        }
        let r = rows.trailing_zeros() as usize;
        let rest = rows & !(1 << r);
        let mut terms = Vec::new();
        let mut sign_negative = false;
        for c in (0..MAX_COORDINATES).filter(|&c| cols & (1 << c) != 0) {
            let entry = self.m[r][c];
            if !ex.is_zero(entry) {
                let minor = self.of(ex, rest, cols & !(1 << c));
                let term = ex.mul(&[entry, minor]);
                terms.push(if sign_negative { ex.neg(term) } else { term });
            }
            sign_negative = !sign_negative;
        }
        let sum = ex.add(&terms);
        let expanded = ex.expand_bounded(sum);
        let d = match self.varying {
            Some(varying) => crate::sym::cost::cheaper(ex, expanded, sum, varying),
            None => expanded,
        };
        self.memo.insert((rows, cols), d);
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense symbolic n x n: `m{i}{j}`.
    fn symbolic(ex: &mut Exprs, n: usize) -> Vec<Vec<ExprId>> {
        (0..n).map(|i| (0..n).map(|j| ex.var(&format!("m{i}{j}"))).collect()).collect()
    }

    /// M adj(M) = det(M) I, expanded to the same nodes.
    fn check_adjugate(ex: &mut Exprs, m: &[Vec<ExprId>]) {
        let n = m.len();
        let (det, adj) = adjugate(ex, m, None);
        let zero = ex.zero();
        for i in 0..n {
            for k in 0..n {
                let terms: Vec<ExprId> = (0..n).map(|j| ex.mul(&[m[i][j], adj[j][k]])).collect();
                let sum = ex.add(&terms);
                let sum = ex.expand(sum);
                assert_eq!(sum, if i == k { det } else { zero }, "{n}x{n} ({i}, {k}): {}", ex.print(sum));
            }
        }
    }

    #[test]
    fn adjugate_times_matrix_is_the_determinant() {
        let mut ex = Exprs::new();
        for n in 1..=5 {
            let m = symbolic(&mut ex, n);
            check_adjugate(&mut ex, &m);
        }
    }

    /// The 3x3 determinant has its six terms, the 4x4 its 24.
    #[test]
    fn the_determinant_is_the_leibniz_sum() {
        let mut ex = Exprs::new();
        for (n, terms) in [(2, 2), (3, 6), (4, 24)] {
            let m = symbolic(&mut ex, n);
            let (det, _) = adjugate(&mut ex, &m, None);
            assert_eq!(ex.node(det).children().len(), terms, "{n}x{n}: {}", ex.print(det));
        }
    }

    /// Zero entries are skipped and split the matrix into blocks: a chain is one block, a
    /// diagonal matrix n blocks of one.
    #[test]
    fn blocks_are_the_connected_components() {
        let mut ex = Exprs::new();
        let zero = ex.zero();
        let m = symbolic(&mut ex, 5);
        let mut sparse = vec![vec![zero; 5]; 5];
        for (i, j) in [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4), (0, 3), (3, 0), (1, 4), (4, 1)] {
            sparse[i][j] = m[i][j];
        }
        assert_eq!(blocks_of(&ex, &sparse), [vec![0, 3], vec![1, 4], vec![2]]);
        check_adjugate(&mut ex, &sparse);
        let diagonal: Vec<Vec<ExprId>> =
            (0..4).map(|i| (0..4).map(|j| if i == j { m[i][j] } else { zero }).collect()).collect();
        assert_eq!(blocks_of(&ex, &diagonal), [[0], [1], [2], [3]]);
        assert_eq!(blocks_of(&ex, &m), [[0, 1, 2, 3, 4]]);
    }

    /// Each acceleration of a block carries that block's reciprocal determinant.
    #[test]
    fn accelerations_share_their_block_determinant() {
        let mut ex = Exprs::new();
        let zero = ex.zero();
        let m = symbolic(&mut ex, 4);
        let mut mass = m.clone();
        for (i, j) in [(0, 2), (2, 0), (0, 3), (3, 0), (1, 2), (2, 1), (1, 3), (3, 1)] {
            mass[i][j] = zero;
        }
        let b: Vec<ExprId> = (0..4).map(|i| ex.var(&format!("b{i}"))).collect();
        let s = solve(&mut ex, &mass, &b, &[]).unwrap_or_else(|_| panic!("regular"));
        assert_eq!(s.blocks.len(), 2);
        let minus_one = ex.num(Number::MINUS_ONE);
        for block in &s.blocks {
            let inverse = ex.pow(block.determinant, minus_one);
            for &i in &block.coordinates {
                let a = s.accelerations[i];
                assert!(
                    matches!(ex.node(a), Node::Mul(factors) if factors.contains(&inverse)),
                    "q''{i} = {} is not divided by {}",
                    ex.print(a),
                    ex.print(block.determinant)
                );
            }
        }
        let singular = vec![vec![m[0][0], m[0][0]], vec![m[0][0], m[0][0]]];
        assert!(solve(&mut ex, &singular, &b[..2], &[]).is_err());
    }
}
