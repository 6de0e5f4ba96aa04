//! Numbers of the symbolic engine: exact rationals where the input is rational, `f64`
//! where exactness is lost.
//!
//! A model's decimal literals (`0.0136`, `2.5e-3`) are exact rationals, so gains and
//! folded constants carry no rounding until code generation. Arithmetic on `i128`
//! rationals is checked; an overflow falls back to `f64` (the value stays right to
//! rounding, it is only no longer exact).

use std::cmp::Ordering;
use std::hash::{Hash, Hasher};

/// A number of the engine: an exact rational, or an `f64` once exactness is lost.
#[derive(Clone, Copy, Debug)]
pub enum Number {
    /// `num / den`, in lowest terms, `den > 0`.
    Rational(i128, i128),
    /// A value held as `f64`: exactness was lost (an overflow, a literal too long for
    /// `i128`), or it was given as one.
    Float(f64),
}

impl PartialEq for Number {
    fn eq(&self, other: &Number) -> bool {
        match (self, other) {
            (Number::Rational(a, b), Number::Rational(c, d)) => a == c && b == d,
            (Number::Float(a), Number::Float(b)) => a.to_bits() == b.to_bits(),
            _ => false,
        }
    }
}

impl Eq for Number {}

impl Hash for Number {
    fn hash<H: Hasher>(&self, state: &mut H) {
        match self {
            Number::Rational(a, b) => (0u8, a, b).hash(state),
            Number::Float(f) => (1u8, f.to_bits()).hash(state),
        }
    }
}

/// The greatest common divisor of |a| and |b| (2^127, from two `i128::MIN`s, does not fit
/// an `i128`: [`Number::rational`] keeps `i128::MIN` out).
fn gcd(a: i128, b: i128) -> i128 {
    let (mut a, mut b) = (a.unsigned_abs(), b.unsigned_abs());
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a as i128
}

// `add`, `mul`, ... are named methods, not operator traits: each is exact arithmetic that
// may fall back to a float, and the names keep that visible where the symbolic code uses it.
#[allow(clippy::should_implement_trait)]
impl Number {
    /// 0.
    pub const ZERO: Number = Number::Rational(0, 1);
    /// 1.
    pub const ONE: Number = Number::Rational(1, 1);
    /// -1.
    pub const MINUS_ONE: Number = Number::Rational(-1, 1);
    /// 1/2.
    pub const HALF: Number = Number::Rational(1, 2);

    /// The integer `n`, exactly.
    pub fn int(n: i64) -> Number {
        Number::Rational(n as i128, 1)
    }

    /// `num / den` reduced; a zero denominator gives a non-finite float.
    pub fn rational(num: i128, den: i128) -> Number {
        if den == 0 {
            return Number::Float(num as f64 / 0.0);
        }
        // -i128::MIN overflows: such a value is no longer held exactly.
        if num == i128::MIN || den == i128::MIN {
            return Number::Float(num as f64 / den as f64);
        }
        let g = gcd(num, den);
        let (mut n, mut d) = (num / g, den / g);
        if d < 0 {
            match (n.checked_neg(), d.checked_neg()) {
                (Some(nn), Some(dd)) => (n, d) = (nn, dd),
                _ => return Number::Float(num as f64 / den as f64),
            }
        }
        Number::Rational(n, d)
    }

    /// Reads a decimal or scientific literal exactly: `0.0136` is `17/1250`.
    pub fn parse(text: &str) -> Option<Number> {
        let float: f64 = text.parse().ok()?;
        // An exponent beyond i64 is beyond any exact value too: the float decides.
        let (mantissa, exponent) = match text.find(['e', 'E']) {
            Some(i) => (&text[..i], text[i + 1..].parse::<i64>().unwrap_or(i64::MAX)),
            None => (text, 0),
        };
        let (whole, fraction) = mantissa.split_once('.').unwrap_or((mantissa, ""));
        let digits = format!("{whole}{fraction}");
        let exact = (|| {
            let mut num: i128 = digits.parse().ok()?;
            let mut den: i128 = 1;
            let shift = exponent.checked_sub(i64::try_from(fraction.len()).ok()?)?;
            let ten = 10i128.checked_pow(u32::try_from(shift.unsigned_abs()).ok()?)?;
            if shift >= 0 {
                num = num.checked_mul(ten)?;
            } else {
                den = ten;
            }
            Some(Number::rational(num, den))
        })();
        Some(exact.unwrap_or(Number::Float(float)))
    }

    /// `value` exactly if it is an integer of magnitude below 1e15, else as a float.
    pub fn from_f64(value: f64) -> Number {
        if value.fract() == 0.0 && value.abs() < 1e15 { Number::int(value as i64) } else { Number::Float(value) }
    }

    /// The value as `f64` (a rational's numerator divided by its denominator, each as `f64`).
    pub fn to_f64(self) -> f64 {
        match self {
            Number::Rational(n, d) => n as f64 / d as f64,
            Number::Float(f) => f,
        }
    }

    /// Whether it is an exact rational.
    pub fn is_exact(self) -> bool {
        matches!(self, Number::Rational(..))
    }

    /// Whether it is 0.
    pub fn is_zero(self) -> bool {
        match self {
            Number::Rational(n, _) => n == 0,
            Number::Float(f) => f == 0.0,
        }
    }

    /// Whether it is 1, exact or as a float.
    pub fn is_one(self) -> bool {
        self == Number::ONE || self == Number::Float(1.0)
    }

    /// Whether it is less than 0.
    pub fn is_negative(self) -> bool {
        match self {
            Number::Rational(n, _) => n < 0,
            Number::Float(f) => f < 0.0,
        }
    }

    /// The value as an integer, if it is one (exactly).
    pub fn as_integer(self) -> Option<i128> {
        match self {
            Number::Rational(n, 1) => Some(n),
            _ => None,
        }
    }

    /// The absolute value.
    pub fn abs(self) -> Number {
        if self.is_negative() { self.neg() } else { self }
    }

    /// The negation.
    pub fn neg(self) -> Number {
        match self {
            Number::Rational(n, d) => match n.checked_neg() {
                Some(n) => Number::Rational(n, d),
                None => Number::Float(-(n as f64) / d as f64),
            },
            Number::Float(f) => Number::Float(-f),
        }
    }

    /// The sum, exact where it fits an `i128` rational, else a float.
    pub fn add(self, other: Number) -> Number {
        if let (Number::Rational(a, b), Number::Rational(c, d)) = (self, other) {
            let exact = (|| {
                let g = gcd(b, d);
                let num = a.checked_mul(d / g)?.checked_add(c.checked_mul(b / g)?)?;
                Some(Number::rational(num, (b / g).checked_mul(d)?))
            })();
            if let Some(n) = exact {
                return n;
            }
        }
        Number::Float(self.to_f64() + other.to_f64())
    }

    /// The difference, `self + (-other)`.
    pub fn sub(self, other: Number) -> Number {
        self.add(other.neg())
    }

    /// The product, exact where it fits an `i128` rational, else a float.
    pub fn mul(self, other: Number) -> Number {
        if let (Number::Rational(a, b), Number::Rational(c, d)) = (self, other) {
            let exact = (|| {
                let (g1, g2) = (gcd(a, d).max(1), gcd(c, b).max(1));
                let num = (a / g1).checked_mul(c / g2)?;
                let den = (b / g2).checked_mul(d / g1)?;
                Some(Number::rational(num, den))
            })();
            if let Some(n) = exact {
                return n;
            }
        }
        Number::Float(self.to_f64() * other.to_f64())
    }

    /// The reciprocal (that of 0 is a non-finite float).
    pub fn recip(self) -> Number {
        match self {
            Number::Rational(n, d) => Number::rational(d, n),
            Number::Float(f) => Number::Float(1.0 / f),
        }
    }

    /// The quotient, `self * other.recip()`.
    pub fn div(self, other: Number) -> Number {
        self.mul(other.recip())
    }

    /// `self^n` for an integer `n`, exact where it fits (by repeated squaring, so a huge
    /// `n` costs its bits, not its size).
    pub fn powi(self, n: i128) -> Number {
        if let Number::Rational(..) = self {
            let exact = (|| {
                let mut result = Number::ONE;
                let mut base = if n < 0 { self.recip() } else { self };
                let mut e = n.unsigned_abs();
                while e > 0 {
                    if e & 1 == 1 {
                        result = result.mul(base);
                    }
                    e >>= 1;
                    if e > 0 {
                        base = base.mul(base);
                    }
                    if !result.is_exact() || !base.is_exact() {
                        return None;
                    }
                }
                Some(result)
            })();
            if let Some(r) = exact {
                return r;
            }
        }
        Number::Float(self.to_f64().powf(n as f64))
    }

    /// `self^(1/q)` if it is an exact rational.
    pub fn exact_root(self, q: u32) -> Option<Number> {
        let Number::Rational(n, d) = self else { return None };
        if n < 0 && q.is_multiple_of(2) {
            return None;
        }
        let root = |v: i128| -> Option<i128> {
            let guess = (v.unsigned_abs() as f64).powf(1.0 / q as f64).round() as i128;
            (guess.saturating_sub(1)..=guess + 1).find(|r| r.checked_pow(q) == Some(v.abs())).map(|r| r * v.signum())
        };
        Some(Number::rational(root(n)?, root(d)?))
    }

    /// Total order by value (exact comparison between rationals).
    pub fn cmp_value(self, other: Number) -> Ordering {
        match (self, other) {
            (Number::Rational(a, b), Number::Rational(c, d)) => match (a.checked_mul(d), c.checked_mul(b)) {
                (Some(x), Some(y)) => x.cmp(&y),
                _ => self.to_f64().total_cmp(&other.to_f64()),
            },
            _ => self.to_f64().total_cmp(&other.to_f64()).then(self.is_exact().cmp(&other.is_exact())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_are_exact() {
        assert_eq!(Number::parse("0.0136"), Some(Number::Rational(17, 1250)));
        assert_eq!(Number::parse("2.5e-3"), Some(Number::Rational(1, 400)));
        assert_eq!(Number::parse("9.81"), Some(Number::Rational(981, 100)));
        assert_eq!(Number::parse("1e30"), Some(Number::Rational(10i128.pow(30), 1)));
        assert!(matches!(Number::parse("1e400"), Some(Number::Float(f)) if f.is_infinite()));
    }

    #[test]
    fn huge_integer_powers_cost_their_bits() {
        assert_eq!(Number::ONE.powi(4_000_000_000), Number::ONE);
        assert_eq!(Number::MINUS_ONE.powi(1_000_000_000_001), Number::MINUS_ONE);
        assert_eq!(Number::int(2).powi(100), Number::Rational(1 << 100, 1));
        assert_eq!(Number::int(2).powi(130), Number::Float(2f64.powi(130)));
        assert!(!Number::int(2).powi(1 << 40).to_f64().is_finite());
        assert_eq!(Number::HALF.powi(-3), Number::int(8));
    }

    #[test]
    fn arithmetic_stays_exact_and_falls_back_on_overflow() {
        let third = Number::rational(1, 3);
        assert_eq!(third.add(third).add(third), Number::ONE);
        assert_eq!(Number::rational(2, 3).powi(-2), Number::rational(9, 4));
        let big = Number::Rational(i128::MAX / 2, 1);
        assert!(matches!(big.mul(big), Number::Float(_)));
        assert_eq!(Number::rational(9, 4).exact_root(2), Some(Number::rational(3, 2)));
        assert_eq!(Number::int(2).exact_root(2), None);
        // i128::MIN has no negation: a float, not a division overflow.
        assert!(matches!(Number::rational(i128::MIN, 3), Number::Float(_)));
        assert!(matches!(Number::rational(3, i128::MIN), Number::Float(_)));
        // Exponents beyond i32 and i64: the float's value, no overflow.
        assert_eq!(Number::parse("1.5e-2147483648"), Some(Number::Float(0.0)));
        assert_eq!(Number::parse("1e99999999999"), Some(Number::Float(f64::INFINITY)));
        assert_eq!(Number::parse("1e-99999999999999999999"), Some(Number::Float(0.0)));
        let max = Number::Rational(i128::MAX, 1);
        assert!(matches!(max.neg().sub(Number::ONE), Number::Float(_)));
        assert!(matches!(max.neg().sub(Number::ONE).mul(Number::rational(1, 7)), Number::Float(_)));
    }
}
