//! The decoupling matrix A(x) of a MIMO controller, inverted at run time without
//! allocating: in closed form up to 3x3 (cofactors over one shared determinant), by an LU
//! factorization with partial pivoting beyond, and with the reciprocal condition number
//! that tells a usable inverse from a near-singular one.
//!
//! The generated code evaluates A(x) and b(x) = L_f^r h as straight-line code, and this
//! module solves u = A^-1 (v - b): a symbolic A^-1 in general costs the same arithmetic
//! for the adjugate, and its determinant, built from the entries' rational expressions,
//! is larger than the few products of the entries' values. Where A^-1 simplifies (links
//! driven through springs: A = D(q)^-1 K J^-1, so A^-1 = J K^-1 D(q)) the compiler emits
//! A^-1 itself (`liectl_dsl::inverse`), and [`condition`] estimates the condition from
//! it: nothing is solved.
//!
//! Invariant: nothing here panics or allocates; a singular or non-finite matrix gives
//! `None`, never a NaN.

use crate::real::Real;

/// A^-1 and the reciprocal of A's condition number in the 1-norm,
/// rcond = 1 / (‖A‖₁ ‖A^-1‖₁): 1 for a multiple of the identity, near 0 when A is near
/// singular, about the relative precision left in u = A^-1 n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inverse<T, const M: usize> {
    pub inverse: [[T; M]; M],
    pub rcond: T,
}

/// A^-1 with its reciprocal condition number: [`closed_form`] up to 3x3, else
/// [`lu_inverse`]. `None` when A is exactly singular or anything is not finite.
///
/// Up to 3x3, A as it is first (`unscaled`: the common case, no pass to scale). Where
/// that cannot be trusted (its determinant not a normal number, its norms overflowing),
/// A is first scaled by its largest entry's magnitude s, so that the determinant of a
/// well-conditioned matrix of large or small entries neither overflows nor underflows
/// (f32 entries of 1e13 would overflow a 3x3 determinant): A^-1 = (A/s)^-1 / s, and
/// rcond does not change with the scale. Beyond 3x3 the LU needs no scaling (with
/// partial pivoting its entries stay of the size of A's; a non-finite pivot or inverse
/// is `None`), and the condition costs the two norms, O(M^2) after the factorization.
pub fn invert<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<Inverse<T, M>> {
    if M <= 3 {
        if let Some(inverse) = unscaled(a) {
            return Some(inverse);
        }
    } else {
        let inverse = lu_inverse(a)?;
        if !inverse.iter().flatten().all(|v| v.is_finite()) {
            return None;
        }
        let rcond = T::ONE / (norm1(a) * norm1(&inverse));
        return Some(Inverse { inverse, rcond: if rcond.is_finite() { rcond } else { T::ZERO } });
    }
    let mut scale = T::ZERO;
    for &v in a.iter().flatten() {
        if !v.is_finite() {
            return None;
        }
        scale = scale.max(v.abs());
    }
    if scale == T::ZERO {
        return None;
    }
    let inv_scale = T::ONE / scale;
    let mut scaled = *a;
    scaled.iter_mut().flatten().for_each(|v| *v *= inv_scale);
    let mut inverse = closed_form(&scaled)?;
    if !inverse.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    let rcond = T::ONE / (norm1(&scaled) * norm1(&inverse));
    inverse.iter_mut().flatten().for_each(|v| *v *= inv_scale);
    // A non-finite norm product (overflow) means no usable precision: rcond 0.
    Some(Inverse { inverse, rcond: if rcond.is_finite() { rcond } else { T::ZERO } })
}

/// A^-1 = adj(A) / det(A) for M = 1, 2, 3, the determinant computed once and divided once.
/// For 3x3 the cofactor `C_ij = a[i+1][j+1] a[i+2][j+2] - a[i+1][j+2] a[i+2][j+1]` (indices
/// mod 3) carries its sign; `det = sum_j a[0][j] C_0j`; `(A^-1)_ji = C_ij / det`.
///
/// ```
/// use liectl_runtime::decoupling::closed_form;
/// let inv = closed_form(&[[2.0, 1.0], [1.0, 1.0]]).unwrap();
/// assert_eq!(inv, [[1.0, -1.0], [-1.0, 2.0]]);
/// ```
pub fn closed_form<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<[[T; M]; M]> {
    let cofactor = cofactors(a)?;
    let det = determinant(a, &cofactor);
    if det == T::ZERO || !det.is_finite() {
        return None;
    }
    Some(adjugate_over(&cofactor, det))
}

/// The common case of [`invert`] for M <= 3, on A unscaled: A^-1 = adj(A) / det A with
/// [`unscaled_condition`]'s rcond. `None`, so that `invert` scales A first, where that
/// says so or A^-1 overflows.
fn unscaled<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<Inverse<T, M>> {
    let (cofactor, det, rcond) = unscaled_condition(a)?;
    let inverse = adjugate_over(&cofactor, det);
    if !inverse.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    Some(Inverse { inverse, rcond })
}

/// A's cofactors, det A and rcond = |det A| / (‖A‖₁ ‖adj A‖₁) for M <= 3, A unscaled, as
/// ‖A^-1‖₁ = ‖adj A‖₁ / |det A| (and ‖adj A‖₁, the largest column sum of the transposed
/// cofactors, is their largest row sum). `None` unless det A is a normal number and the
/// norms' product finite: products of huge entries overflow, of tiny ones lose their
/// digits.
fn unscaled_condition<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<([[T; M]; M], T, T)> {
    let cofactor = cofactors(a)?;
    let det = determinant(a, &cofactor);
    // NaN fails the comparison too.
    if !(det.abs() >= T::MIN_POSITIVE && det.is_finite()) {
        return None;
    }
    // For 2x2 the cofactors are A's entries, moved and signed, so their row sums are A's:
    // ‖adj A‖₁ = ‖A‖∞, from the magnitudes ‖A‖₁ takes.
    let norms = norm1(a) * if M == 2 { norm_inf(a) } else { norm_inf(&cofactor) };
    if !norms.is_finite() {
        return None;
    }
    Some((cofactor, det, det.abs() / norms))
}

/// A's reciprocal condition number in the 1-norm from A^-1 = `inverse` alone, for a step
/// that computed A^-1 in closed form (no solve): ‖A‖₁ ‖A^-1‖₁ is the same product for
/// A^-1, so this is [`invert`]'s rcond of `inverse`, without forming A. `None` when
/// `inverse` is singular (A unbounded) or not finite.
///
/// ```
/// use liectl_runtime::decoupling::{condition, invert};
/// let a = [[2.0, 1.0], [1.0, 1.0]];
/// let inv = invert(&a).unwrap();
/// assert_eq!(condition(&inv.inverse), Some(inv.rcond));
/// ```
pub fn condition<T: Real, const M: usize>(inverse: &[[T; M]; M]) -> Option<T> {
    if M <= 3
        && let Some((_, _, rcond)) = unscaled_condition(inverse)
    {
        return Some(rcond);
    }
    invert(inverse).map(|i| i.rcond)
}

/// The signed cofactors C_ij of A for M = 1, 2, 3 (`None` beyond).
fn cofactors<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<[[T; M]; M]> {
    let mut cofactor = [[T::ZERO; M]; M];
    match M {
        1 => cofactor[0][0] = T::ONE,
        2 => {
            cofactor[0][0] = a[1][1];
            cofactor[0][1] = -a[1][0];
            cofactor[1][0] = -a[0][1];
            cofactor[1][1] = a[0][0];
        }
        3 => {
            for (i, row) in cofactor.iter_mut().enumerate() {
                let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
                for (j, c) in row.iter_mut().enumerate() {
                    let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
                    *c = a[i1][j1] * a[i2][j2] - a[i1][j2] * a[i2][j1];
                }
            }
        }
        _ => return None,
    }
    Some(cofactor)
}

/// det A = sum_j a[0][j] C_0j, the expansion along the first row.
fn determinant<T: Real, const M: usize>(a: &[[T; M]; M], cofactor: &[[T; M]; M]) -> T {
    let mut det = a[0][0] * cofactor[0][0];
    for j in 1..M {
        det += a[0][j] * cofactor[0][j];
    }
    det
}

/// (A^-1)_ji = C_ij / det, divided once.
fn adjugate_over<T: Real, const M: usize>(cofactor: &[[T; M]; M], det: T) -> [[T; M]; M] {
    let inv_det = T::ONE / det;
    let mut inverse = [[T::ZERO; M]; M];
    for (i, row) in cofactor.iter().enumerate() {
        for (j, &c) in row.iter().enumerate() {
            inverse[j][i] = c * inv_det;
        }
    }
    inverse
}

/// A^-1 by Doolittle LU with partial pivoting (PA = LU, L unit lower triangular), then
/// one forward and back substitution per column of P. `None` at a zero pivot.
///
/// Each pivot's reciprocal is taken once and multiplied by (M divisions in all, not one
/// per eliminated entry and per substituted one: a division costs several times a
/// multiplication, 13 to 20 cycles against 3 to 4 on x86-64, 14 against 1 on the
/// Cortex-M4F). The substitution for column j starts at P's row that holds e_j, below
/// which its forward pass is all zeros.
///
/// ```
/// use liectl_runtime::decoupling::lu_inverse;
/// // A permutation matrix (every leading pivot is 0 without row exchanges).
/// let inv = lu_inverse(&[[0.0, 1.0], [1.0, 0.0]]).unwrap();
/// assert_eq!(inv, [[0.0, 1.0], [1.0, 0.0]]);
/// ```
// Index loops, as the recurrences are written (rows i and k of `lu` both take part).
#[allow(clippy::needless_range_loop)]
pub fn lu_inverse<T: Real, const M: usize>(a: &[[T; M]; M]) -> Option<[[T; M]; M]> {
    let mut lu = *a;
    let mut perm = [0usize; M];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    let mut reciprocal = [T::ZERO; M];
    for k in 0..M {
        let mut pivot = k;
        for i in k + 1..M {
            if lu[i][k].abs() > lu[pivot][k].abs() {
                pivot = i;
            }
        }
        if lu[pivot][k] == T::ZERO || !lu[pivot][k].is_finite() {
            return None;
        }
        lu.swap(k, pivot);
        perm.swap(k, pivot);
        reciprocal[k] = T::ONE / lu[k][k];
        for i in k + 1..M {
            let l = lu[i][k] * reciprocal[k];
            lu[i][k] = l;
            for j in k + 1..M {
                let u = lu[k][j];
                lu[i][j] -= l * u;
            }
        }
    }
    let mut inverse = [[T::ZERO; M]; M];
    for column in 0..M {
        // Solve L U x = P e_column: y = L^-1 P e (zero above the row P sends e_column
        // to), then x = U^-1 y.
        let mut x = [T::ZERO; M];
        let first = perm.iter().position(|&p| p == column).unwrap_or(0);
        x[first] = T::ONE;
        for i in first + 1..M {
            let mut s = T::ZERO;
            for j in first..i {
                s -= lu[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..M).rev() {
            let mut s = x[i];
            for j in i + 1..M {
                s -= lu[i][j] * x[j];
            }
            x[i] = s * reciprocal[i];
        }
        for (row, &v) in inverse.iter_mut().zip(&x) {
            row[column] = v;
        }
    }
    Some(inverse)
}

/// ‖A‖₁: the largest column sum of magnitudes.
pub fn norm1<T: Real, const M: usize>(a: &[[T; M]; M]) -> T {
    let mut largest = T::ZERO;
    for j in 0..M {
        let mut sum = T::ZERO;
        for row in a {
            sum += row[j].abs();
        }
        largest = largest.max(sum);
    }
    largest
}

/// ‖A‖∞: the largest row sum of magnitudes.
pub fn norm_inf<T: Real, const M: usize>(a: &[[T; M]; M]) -> T {
    let mut largest = T::ZERO;
    for row in a {
        let mut sum = T::ZERO;
        for &v in row {
            sum += v.abs();
        }
        largest = largest.max(sum);
    }
    largest
}

/// y = A x.
pub fn apply<T: Real, const M: usize>(a: &[[T; M]; M], x: &[T; M]) -> [T; M] {
    let mut y = [T::ZERO; M];
    for (yi, row) in y.iter_mut().zip(a) {
        for (&aij, &xj) in row.iter().zip(x) {
            *yi += aij * xj;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn product<const M: usize>(a: &[[f64; M]; M], b: &[[f64; M]; M]) -> [[f64; M]; M] {
        let mut c = [[0.0; M]; M];
        for i in 0..M {
            for j in 0..M {
                for k in 0..M {
                    c[i][j] += a[i][k] * b[k][j];
                }
            }
        }
        c
    }

    fn assert_identity<const M: usize>(c: &[[f64; M]; M], tolerance: f64) {
        for (i, row) in c.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((v - expected).abs() < tolerance, "({i}, {j}): {v}");
            }
        }
    }

    /// A small deterministic generator (xorshift), uniform in [-1, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            2.0 * ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 1.0
        }
        fn matrix<const M: usize>(&mut self) -> [[f64; M]; M] {
            let mut a = [[0.0; M]; M];
            a.iter_mut().flatten().for_each(|v| *v = self.next());
            a
        }
    }

    fn closed_form_and_lu_agree<const M: usize>(rng: &mut Rng) {
        for _ in 0..200 {
            let a: [[f64; M]; M] = rng.matrix();
            let (Some(c), Some(l)) = (closed_form(&a), lu_inverse(&a)) else { panic!("{a:?}") };
            assert_identity(&product(&a, &c), 1e-8);
            let rcond = invert(&a).unwrap().rcond;
            for i in 0..M {
                for j in 0..M {
                    // Both are accurate to about eps / rcond relative to ‖A^-1‖.
                    assert!((c[i][j] - l[i][j]).abs() <= 1e-12 / rcond * norm1(&c), "{a:?}");
                }
            }
        }
    }

    #[test]
    fn closed_forms_are_inverses_and_agree_with_lu() {
        let mut rng = Rng(0x0dd_ba11);
        closed_form_and_lu_agree::<1>(&mut rng);
        closed_form_and_lu_agree::<2>(&mut rng);
        closed_form_and_lu_agree::<3>(&mut rng);
    }

    #[test]
    fn lu_inverts_larger_matrices() {
        let mut rng = Rng(7);
        for _ in 0..200 {
            let a: [[f64; 5]; 5] = rng.matrix();
            let inv = invert(&a).unwrap();
            assert_identity(&product(&a, &inv.inverse), 1e-9 / inv.rcond.max(1e-6));
        }
        // A known inverse: the 4x4 tridiagonal [2 -1; -1 2 -1; ...] has
        // (A^-1)_ij = min(i, j) (5 - max(i, j)) / 5 (1-based).
        let mut a = [[0.0; 4]; 4];
        for i in 0..4 {
            a[i][i] = 2.0;
            if i > 0 {
                a[i][i - 1] = -1.0;
                a[i - 1][i] = -1.0;
            }
        }
        let inv = invert(&a).unwrap();
        for i in 0..4 {
            for j in 0..4 {
                let (p, q) = ((i.min(j) + 1) as f64, (i.max(j) + 1) as f64);
                assert!((inv.inverse[i][j] - p * (5.0 - q) / 5.0).abs() < 1e-14);
            }
        }
        // ‖A‖₁ = 4, ‖A^-1‖₁ = the largest column sum, (2 + 4 + 6 + 3) / 5 = 3: rcond = 1/12.
        assert!((inv.rcond - 1.0 / 12.0).abs() < 1e-14, "{}", inv.rcond);
    }

    #[test]
    fn condition_and_singular_matrices() {
        assert_eq!(invert(&[[3.0, 0.0], [0.0, 3.0]]).unwrap().rcond, 1.0);
        // [1 1; 1 1+d]: ‖A‖₁ = 2 + d, ‖A^-1‖₁ = (2 + d)/d, rcond = d/(2 + d)^2.
        let d = 1e-10;
        let near = invert(&[[1.0, 1.0], [1.0, 1.0 + d]]).unwrap();
        assert!((near.rcond / (d / (2.0 + d) / (2.0 + d)) - 1.0).abs() < 1e-5, "{}", near.rcond);
        assert_eq!(invert(&[[1.0, 2.0], [2.0, 4.0]]), None);
        assert_eq!(invert(&[[0.0; 4]; 4]), None);
        assert_eq!(invert(&[[f64::NAN, 0.0], [0.0, 1.0]]), None);
        assert_eq!(invert(&[[f64::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), None);
        let mut rank3 = [[1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0], [0.0, 1.0, 0.0, 1.0], [1.0, 0.0, 1.0, 0.0]];
        assert_eq!(invert(&rank3), None);
        rank3[1][3] = 8.0 + 1e-13;
        assert!(invert(&rank3).is_none_or(|i| i.rcond < 1e-12));
        // Huge or tiny but well-conditioned: the scaling keeps the determinant finite.
        let big = invert(&[[1e200, 0.0], [0.0, 2e200]]).unwrap();
        assert_eq!((big.inverse[0][0], big.inverse[1][1], big.rcond), (1e-200, 0.5e-200, 0.5));
        let small = invert(&[[1e-30f32, 0.0, 0.0], [0.0, 1e-30, 0.0], [0.0, 0.0, 1e-30]]).unwrap();
        assert!((small.inverse[2][2] / 1e30 - 1.0).abs() < 1e-6 && small.rcond == 1.0);
    }

    /// The scaled path of [`invert`], by hand: A/s inverted in closed form, then / s.
    fn scaled_reference<const M: usize>(a: &[[f64; M]; M]) -> ([[f64; M]; M], f64) {
        let s = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let scaled = a.map(|row| row.map(|v| v / s));
        let inverse = closed_form(&scaled).unwrap();
        (inverse.map(|row| row.map(|v| v / s)), 1.0 / (norm1(&scaled) * norm1(&inverse)))
    }

    fn unscaled_agrees<const M: usize>(rng: &mut Rng) {
        for _ in 0..500 {
            let a: [[f64; M]; M] = rng.matrix();
            let fast = unscaled(&a).expect("random entries in [-1, 1) need no scaling");
            assert_eq!(invert(&a), Some(fast));
            let (inverse, rcond) = scaled_reference(&a);
            for i in 0..M {
                for j in 0..M {
                    let tolerance = 1e-13 / rcond * norm1(&inverse);
                    assert!((fast.inverse[i][j] - inverse[i][j]).abs() <= tolerance, "{a:?}");
                }
            }
            assert!((fast.rcond / rcond - 1.0).abs() <= 1e-13 / rcond, "{a:?}: {} against {rcond}", fast.rcond);
        }
    }

    fn condition_from_the_inverse_agrees<const M: usize>(rng: &mut Rng) {
        for _ in 0..300 {
            let a: [[f64; M]; M] = rng.matrix();
            let inv = invert(&a).unwrap();
            let from_inverse = condition(&inv.inverse).expect("an inverse is regular");
            // rcond(A) = rcond(A^-1), each to about eps / rcond.
            assert!((from_inverse / inv.rcond - 1.0).abs() <= 1e-12 / inv.rcond, "{a:?}");
        }
    }

    #[test]
    fn the_condition_of_a_matrix_is_that_of_its_inverse() {
        let mut rng = Rng(0xc0d1);
        condition_from_the_inverse_agrees::<1>(&mut rng);
        condition_from_the_inverse_agrees::<2>(&mut rng);
        condition_from_the_inverse_agrees::<3>(&mut rng);
        condition_from_the_inverse_agrees::<4>(&mut rng);
        // [1 1; 1 1+d]^-1 has rcond d/(2 + d)^2, as [1 1; 1 1+d] itself.
        let d = 1e-6;
        let b = [[(1.0 + d) / d, -1.0 / d], [-1.0 / d, 1.0 / d]];
        assert!((condition(&b).unwrap() / (d / (2.0 + d) / (2.0 + d)) - 1.0).abs() < 1e-6);
        // Huge entries take the scaled path; a singular "inverse" (A unbounded) or a
        // non-finite one has none.
        assert_eq!(condition(&[[1e200, 0.0], [0.0, 2e200]]), Some(0.5));
        assert_eq!(condition(&[[1.0, 2.0], [2.0, 4.0]]), None);
        assert_eq!(condition(&[[f64::NAN, 0.0], [0.0, 1.0]]), None);
        assert_eq!(condition(&[[f64::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), None);
    }

    #[test]
    fn the_unscaled_closed_form_agrees_with_the_scaled_one() {
        let mut rng = Rng(0x5ca1ed);
        unscaled_agrees::<1>(&mut rng);
        unscaled_agrees::<2>(&mut rng);
        unscaled_agrees::<3>(&mut rng);
        // Where products overflow or lose digits, `invert` scales first.
        assert_eq!(unscaled(&[[1e200, 0.0], [0.0, 2e200]]), None);
        assert_eq!(unscaled(&[[1e-160, 0.0], [0.0, 1e-160]]), None);
        let tiny = invert(&[[1e-160, 0.0], [0.0, 1e-160]]).unwrap();
        assert!((tiny.inverse[0][0] / 1e160 - 1.0).abs() < 1e-15 && (tiny.rcond - 1.0).abs() < 1e-15, "{tiny:?}");
    }

    #[test]
    fn apply_multiplies() {
        assert_eq!(apply(&[[1.0, 2.0], [3.0, 4.0]], &[1.0, -1.0]), [-1.0, -1.0]);
    }
}
