//! Characteristic polynomials: read from a controller block (`poly = (s + 20)*(s^2 + ...)`
//! or `poles = [-20, -63+45.9i, -63-45.9i]`), expanded exactly, and checked (monic,
//! degree, Hurwitz by the Routh array in exact arithmetic).

use crate::sym::{Exprs, Node, Number};
use crate::syntax::ast::{Expr, ExprKind};

/// A polynomial in `s` with exact coefficients, lowest power first.
#[derive(Clone, Debug, PartialEq)]
pub struct Poly {
    /// The coefficients, `coefficients[k]` that of `s^k`.
    pub coefficients: Vec<Number>,
}

impl Poly {
    /// The degree (0 for a constant).
    pub fn degree(&self) -> usize {
        self.coefficients.len().saturating_sub(1)
    }

    /// The coefficient of the highest power.
    pub fn leading(&self) -> Number {
        self.coefficients.last().copied().unwrap_or(Number::ZERO)
    }

    /// The constant polynomial 1.
    pub fn one() -> Poly {
        Poly { coefficients: vec![Number::ONE] }
    }

    /// The product.
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut out = vec![Number::ZERO; self.coefficients.len() + other.coefficients.len() - 1];
        for (i, &a) in self.coefficients.iter().enumerate() {
            for (j, &b) in other.coefficients.iter().enumerate() {
                out[i + j] = out[i + j].add(a.mul(b));
            }
        }
        Poly { coefficients: out }
    }

    /// The roots (real, imaginary), from the companion matrix's eigenvalues (in `f64`);
    /// None for a constant or where the decomposition does not converge.
    pub fn roots(&self) -> Option<Vec<(f64, f64)>> {
        let n = self.degree();
        let leading = self.leading().to_f64();
        if n == 0 || leading == 0.0 {
            return None;
        }
        let companion = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            if i == 0 { -self.coefficients[n - 1 - j].to_f64() / leading } else { f64::from(u8::from(i == j + 1)) }
        });
        crate::zero_dynamics::eigenvalues(companion)
    }

    /// `s^n + ...` printed highest power first, for messages and generated docs.
    pub fn display(&self) -> String {
        let mut out = String::new();
        for (k, &c) in self.coefficients.iter().enumerate().rev() {
            if c.is_zero() {
                continue;
            }
            let magnitude = c.abs();
            let sign = match (out.is_empty(), c.is_negative()) {
                (true, false) => "",
                (true, true) => "-",
                (false, false) => " + ",
                (false, true) => " - ",
            };
            let power = match k {
                0 => String::new(),
                1 => "s".to_string(),
                _ => format!("s^{k}"),
            };
            let number = crate::sym::format_number(magnitude);
            let term = match (k, magnitude.is_one()) {
                (0, _) => number,
                (_, true) => power,
                _ => format!("{number}*{power}"),
            };
            out += sign;
            out += &term;
        }
        if out.is_empty() { "0".into() } else { out }
    }

    /// Checks that every root has a negative real part, exactly, with the Routh array in
    /// arbitrary-precision rationals (its entries' numerators and denominators grow with
    /// the degree: (s + 1)^110's overflow 128 bits, and a rounded entry can turn the
    /// verdict).
    pub fn routh_hurwitz(&self) -> Result<(), NotHurwitz> {
        use num_traits::{Signed, Zero};
        let positive = |c: &BigRational| c.is_positive();
        let n = self.degree();
        // Highest power first: a[0] s^n + a[1] s^(n-1) + ...
        let a: Vec<BigRational> = self.coefficients.iter().rev().map(|&c| big(c)).collect();
        if let Some((i, c)) = a.iter().enumerate().find(|&(_, c)| !positive(c)) {
            return Err(NotHurwitz::Coefficient { power: n - i, value: number(c) });
        }
        let at = |row: &Vec<BigRational>, i: usize| row.get(i).cloned().unwrap_or_else(BigRational::zero);
        let mut previous: Vec<BigRational> = a.iter().step_by(2).cloned().collect();
        let mut current: Vec<BigRational> = a.iter().skip(1).step_by(2).cloned().collect();
        // Row k (of s^(n-k)) for k = 2..=n: b_i = (c_0 p_(i+1) - p_0 c_(i+1)) / c_0.
        for k in 2..=n {
            let pivot = at(&current, 0);
            if !positive(&pivot) {
                return Err(NotHurwitz::RouthRow { power: n + 1 - k, value: number(&pivot) });
            }
            let next: Vec<BigRational> = (0..previous.len())
                .map(|i| (&pivot * at(&previous, i + 1) - at(&previous, 0) * at(&current, i + 1)) / &pivot)
                .collect();
            previous = std::mem::replace(&mut current, next);
        }
        let last = at(&current, 0);
        if n >= 1 && !positive(&last) { Err(NotHurwitz::RouthRow { power: 0, value: number(&last) }) } else { Ok(()) }
    }
}

type BigRational = num_rational::BigRational;

/// An exact coefficient as an arbitrary-precision rational (a float one, which the
/// polynomial reader refuses, by its exact binary value).
fn big(c: Number) -> BigRational {
    match c {
        Number::Rational(p, q) => BigRational::new(p.into(), q.into()),
        Number::Float(f) => BigRational::from_float(f).unwrap_or_default(),
    }
}

/// A Routh entry for a message: exact where it fits 128 bits, else its nearest float.
fn number(c: &BigRational) -> Number {
    use num_traits::ToPrimitive;
    match (c.numer().to_i128(), c.denom().to_i128()) {
        (Some(p), Some(q)) => Number::rational(p, q),
        _ => Number::Float(c.to_f64().unwrap_or(f64::NAN)),
    }
}

/// Why a polynomial is not Hurwitz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NotHurwitz {
    /// The coefficient of `s^power` is not positive (necessary for a Hurwitz polynomial).
    Coefficient {
        /// The power of `s`.
        power: usize,
        /// Its coefficient.
        value: Number,
    },
    /// The first entry of the Routh array's row of `s^power` is not positive.
    RouthRow {
        /// The power of `s` the row belongs to.
        power: usize,
        /// Its first entry.
        value: Number,
    },
}

impl NotHurwitz {
    /// Why, as a sentence for a note.
    pub fn explain(self) -> String {
        match self {
            NotHurwitz::Coefficient { power, value } => format!(
                "its coefficient of s^{power} is {}; every coefficient of a Hurwitz polynomial is positive",
                crate::sym::format_number(value)
            ),
            NotHurwitz::RouthRow { power, value } => format!(
                "in its Routh array, the first entry of the row of s^{power} is {}, not positive",
                crate::sym::format_number(value)
            ),
        }
    }
}

/// Why a polynomial expression could not be read.
#[derive(Clone, Debug, PartialEq)]
pub enum PolyError {
    /// Not a polynomial in `s` with numeric coefficients: what was found.
    NotPolynomial(String),
    /// A name other than `s` or a constant.
    UnknownName(String),
    /// A value that is not a finite number, or not held exactly (a division by zero, an
    /// overflow): the errors, at their spans.
    Invalid(Vec<crate::diag::Diagnostic>),
}

/// Expands a polynomial expression in `s`. `constant` resolves other names (the model's
/// `const`s) to numbers.
pub fn from_expr(e: &Expr, constant: &dyn Fn(&str) -> Option<Number>) -> Result<Poly, PolyError> {
    let mut exprs = Exprs::new();
    let s = exprs.symbol("s");
    let mut unknown = None;
    let mut diags = crate::diag::Diagnostics::default();
    let value = crate::check::lower_with(&mut exprs, &mut diags, e, &mut |exprs: &mut Exprs, name: &str| {
        if name == "s" {
            return Some(exprs.sym(s));
        }
        match constant(name) {
            Some(n) => Some(exprs.num(n)),
            None => {
                unknown.get_or_insert_with(|| name.to_string());
                None
            }
        }
    });
    if let Some(name) = unknown {
        return Err(PolyError::UnknownName(name));
    }
    if diags.has_errors() {
        return Err(PolyError::Invalid(diags.into_vec().into_iter().filter(|d| d.is_error()).collect()));
    }
    let expanded = exprs.expand(value);
    let terms: Vec<_> = match exprs.node(expanded) {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![expanded],
    };
    let mut coefficients: Vec<Number> = Vec::new();
    for t in terms {
        let (c, rest) = exprs.split_coefficient(t);
        let power = match exprs.node(rest) {
            Node::Num(n) if n.is_one() => Some(0),
            Node::Sym(x) if *x == s => Some(1),
            Node::Pow(b, k) if *exprs.node(*b) == Node::Sym(s) => {
                exprs.as_number(*k).and_then(Number::as_integer).filter(|&k| (1..=64).contains(&k)).map(|k| k as usize)
            }
            _ => None,
        };
        let Some(power) = power else {
            return Err(PolyError::NotPolynomial(exprs.print(t)));
        };
        if coefficients.len() <= power {
            coefficients.resize(power + 1, Number::ZERO);
        }
        coefficients[power] = coefficients[power].add(c);
    }
    // error: the coefficient of s^2 cannot be held exactly
    if let Some(k) = coefficients.iter().position(|c| !c.is_exact() || !c.to_f64().is_finite()) {
        let d = crate::diag::Diagnostic::error(format!("the coefficient of s^{k} cannot be held exactly"))
            .at(e.span, format!("it is about {:.4e}", coefficients[k].to_f64()))
            .note("liectl keeps every number as an exact fraction of 128-bit integers: magnitudes from about 1e-38 to 1.7e38");
        return Err(PolyError::Invalid(vec![d]));
    }
    while coefficients.len() > 1 && coefficients.last().is_some_and(|c| c.is_zero()) {
        coefficients.pop();
    }
    if coefficients.is_empty() {
        coefficients.push(Number::ZERO);
    }
    Ok(Poly { coefficients })
}

/// A pole: `-20`, `-63+45.9i`, `45.9i`, as (real, imaginary).
pub fn complex_value(e: &Expr) -> Option<(Number, Number)> {
    match &e.kind {
        ExprKind::Number(t) => Some((Number::parse(t)?, Number::ZERO)),
        ExprKind::Imaginary(t) => Some((Number::ZERO, Number::parse(t)?)),
        ExprKind::Neg(inner) => complex_value(inner).map(|(a, b)| (a.neg(), b.neg())),
        ExprKind::Sum(terms) => terms.iter().try_fold((Number::ZERO, Number::ZERO), |(a, b), (minus, t)| {
            let (x, y) = complex_value(t)?;
            let (x, y) = if *minus { (x.neg(), y.neg()) } else { (x, y) };
            Some((a.add(x), b.add(y)))
        }),
        _ => None,
    }
}

/// The monic polynomial with these roots; complex roots must come in conjugate pairs.
/// `Err(i)` names the first pole without its conjugate.
pub fn from_poles(poles: &[(Number, Number)]) -> Result<Poly, usize> {
    let mut used = vec![false; poles.len()];
    let mut poly = Poly::one();
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        let (a, b) = poles[i];
        used[i] = true;
        if b.is_zero() {
            poly = poly.mul(&Poly { coefficients: vec![a.neg(), Number::ONE] });
            continue;
        }
        let Some(j) = (0..poles.len()).find(|&j| !used[j] && poles[j] == (a, b.neg())) else {
            return Err(i);
        };
        used[j] = true;
        // (s - a - bi)(s - a + bi) = s^2 - 2a s + a^2 + b^2
        let quadratic = Poly { coefficients: vec![a.mul(a).add(b.mul(b)), a.mul(Number::int(-2)), Number::ONE] };
        poly = poly.mul(&quadratic);
    }
    Ok(poly)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Diagnostics;

    fn poly(text: &str) -> Poly {
        let mut diags = Diagnostics::default();
        let e = crate::syntax::parse_expr(text, &mut diags);
        assert!(diags.is_empty());
        from_expr(&e, &|_| None).unwrap()
    }

    fn n(v: i64) -> Number {
        Number::int(v)
    }

    #[test]
    fn expands_exactly() {
        assert_eq!(poly("(s + 2)*(s + 3)").coefficients, [n(6), n(5), n(1)]);
        // (s^2 + 2*1.4*45*s + 45^2)^2 = s^4 + 252 s^3 + 19926 s^2 + 510300 s + 4100625
        assert_eq!(poly("(s^2 + 2*1.4*45*s + 45^2)^2").coefficients, [n(4100625), n(510300), n(19926), n(252), n(1)]);
        assert_eq!(poly("1").coefficients, [n(1)]);
    }

    #[test]
    fn routh_hurwitz_is_exact() {
        assert_eq!(poly("(s + 1)*(s + 2)*(s + 3)").routh_hurwitz(), Ok(()));
        assert_eq!(poly("(s^2 + 2*1.4*45*s + 45^2)^2").routh_hurwitz(), Ok(()));
        assert!(poly("(s - 1)*(s + 2)").routh_hurwitz().is_err());
        // s^3 + s^2 + s + 1 has roots on the imaginary axis (±i): not strictly Hurwitz.
        assert!(poly("s^3 + s^2 + s + 1").routh_hurwitz().is_err());
        // All coefficients positive, yet unstable: s^3 + s^2 + 2 s + 8.
        assert!(poly("s^3 + s^2 + 2*s + 8").routh_hurwitz().is_err());
        assert_eq!(poly("s + 5").routh_hurwitz(), Ok(()));
    }

    #[test]
    fn high_degrees_expand_and_are_hurwitz_exactly() {
        // (s + 1)^30 expands; 110 poles at -1 (coefficients up to C(110, 55), about 2e32)
        // pass the Routh test, whose entries need far more than 128 bits.
        let p = poly("(s + 1)^30");
        assert_eq!(p.degree(), 30);
        assert_eq!(p.coefficients[15], n(155117520));
        assert_eq!(p.routh_hurwitz(), Ok(()));
        let p = from_poles(&vec![(n(-1), n(0)); 110]).unwrap();
        assert_eq!(p.degree(), 110);
        assert_eq!(p.routh_hurwitz(), Ok(()));
        // One pole on the right half plane among them is found.
        let mut poles = vec![(n(-1), n(0)); 109];
        poles.push((Number::rational(1, 100), n(0)));
        assert!(from_poles(&poles).unwrap().routh_hurwitz().is_err());
    }

    #[test]
    fn roots_are_the_poles_it_was_made_from() {
        let p = Poly::one()
            .mul(&Poly { coefficients: vec![Number::int(20), Number::ONE] })
            .mul(&Poly { coefficients: vec![Number::int(25), Number::int(6), Number::ONE] });
        let mut roots = p.roots().expect("roots");
        roots.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        for (r, e) in roots.iter().zip([(-20.0, 0.0), (-3.0, -4.0), (-3.0, 4.0)]) {
            assert!((r.0 - e.0).abs() < 1e-9 && (r.1 - e.1).abs() < 1e-9, "{roots:?}");
        }
        assert_eq!(Poly::one().roots(), None);
    }

    #[test]
    fn poles_in_conjugate_pairs() {
        let p = from_poles(&[(n(-2), n(0)), (n(-1), n(3)), (n(-1), n(-3))]).unwrap();
        // (s + 2)(s^2 + 2s + 10) = s^3 + 4 s^2 + 14 s + 20
        assert_eq!(p.coefficients, [n(20), n(14), n(4), n(1)]);
        assert_eq!(from_poles(&[(n(-1), n(3))]), Err(0));
        assert_eq!(p.display(), "s^3 + 4*s^2 + 14*s + 20");
    }
}
