//! [`Status`]: the set of conditions a step function or runtime helper met
//! during one sample.
//!
//! Why: a control loop must keep running when something goes wrong (an
//! output saturates, `L_g L_f^(r-1) h` gets close to zero, an encoder reads
//! garbage), so nothing in the runtime returns `Err` or panics in an update
//! path. Instead each step substitutes a safe value and records what it did
//! here; the caller decides what to do about it.
//!
//! Invariant: a `Status` holds only the bits of the named flags below
//! ([`Status::from_bits`] drops any others), so [`Status::names`] and the
//! `Display` output always account for every bit that is set.

use core::fmt;
use core::ops::{BitOr, BitOrAssign};

/// A small set of condition flags, `Copy`, one `u16` wide.
///
/// ```
/// use liectl_runtime::Status;
///
/// let mut status = Status::empty();
/// status.insert(Status::SATURATED);
/// status |= Status::NON_FINITE;
/// assert!(status.contains(Status::SATURATED));
/// assert_eq!(status.to_string(), "SATURATED | NON_FINITE");
/// ```
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Status(u16);

impl Status {
    /// An output was clamped to its limits (actuator or DAC range, integrator
    /// bounds).
    pub const SATURATED: Status = Status(1 << 0);
    /// The decoupling term `L_g L_f^(r-1) h` was too close to zero to divide
    /// by, or (MIMO) the decoupling matrix A(x) could not be inverted or its
    /// reciprocal condition number was below the controller's `min_rcond`;
    /// the safe output was given.
    pub const SINGULAR: Status = Status(1 << 1);
    /// A non-finite input or output (NaN or ±inf) was replaced by a safe value.
    pub const NON_FINITE: Status = Status(1 << 2);
    /// An encoder count changed by more than the configured bound in one
    /// sample.
    pub const ENCODER_JUMP: Status = Status(1 << 3);
    /// The step ran later than its period allows.
    pub const DEADLINE_MISSED: Status = Status(1 << 4);
    /// A state estimator was re-initialized from the measurement.
    pub const ESTIMATOR_RESET: Status = Status(1 << 5);
    /// A read from or a write to the hardware failed (a data-acquisition card's driver
    /// returned an error); the reading was held, or the write not made.
    pub const HARDWARE: Status = Status(1 << 6);
    /// The sample time `dt` a step was given is not in (0, [`MAX_DT`](crate::control::MAX_DT)]
    /// (zero, negative, not finite, or a clock jump): the safe output was given and no
    /// internal state moved.
    pub const BAD_DT: Status = Status(1 << 7);
    /// A state left the range its model declares (`state x in [lo, hi]`).
    pub const OUT_OF_RANGE: Status = Status(1 << 8);

    /// Every named flag with its name, in bit order.
    pub const FLAGS: [(Status, &'static str); 9] = [
        (Status::SATURATED, "SATURATED"),
        (Status::SINGULAR, "SINGULAR"),
        (Status::NON_FINITE, "NON_FINITE"),
        (Status::ENCODER_JUMP, "ENCODER_JUMP"),
        (Status::DEADLINE_MISSED, "DEADLINE_MISSED"),
        (Status::ESTIMATOR_RESET, "ESTIMATOR_RESET"),
        (Status::HARDWARE, "HARDWARE"),
        (Status::BAD_DT, "BAD_DT"),
        (Status::OUT_OF_RANGE, "OUT_OF_RANGE"),
    ];

    const ALL_BITS: u16 = (1 << 9) - 1;

    /// The empty set: nothing happened.
    #[inline]
    pub const fn empty() -> Status {
        Status(0)
    }

    /// The set of every named flag.
    #[inline]
    pub const fn all() -> Status {
        Status(Status::ALL_BITS)
    }

    /// The raw bits (flag `i` of [`Status::FLAGS`] is bit `i`).
    #[inline]
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Builds a set from raw bits, dropping bits that name no flag.
    #[inline]
    pub const fn from_bits(bits: u16) -> Status {
        Status(bits & Status::ALL_BITS)
    }

    /// `true` if every flag in `other` is also in `self` (so `true` for an
    /// empty `other`).
    #[inline]
    pub const fn contains(self, other: Status) -> bool {
        self.0 & other.0 == other.0
    }

    /// `true` if `self` and `other` have a flag in common.
    #[inline]
    pub const fn intersects(self, other: Status) -> bool {
        self.0 & other.0 != 0
    }

    /// Adds the flags of `other`.
    #[inline]
    pub fn insert(&mut self, other: Status) {
        self.0 |= other.0;
    }

    /// Removes the flags of `other`.
    #[inline]
    pub fn remove(&mut self, other: Status) {
        self.0 &= !other.0;
    }

    /// Adds the flags of `other` if `condition` holds.
    #[inline]
    pub fn set_if(&mut self, other: Status, condition: bool) {
        if condition {
            self.insert(other);
        }
    }

    /// The flags in either set.
    #[inline]
    #[must_use]
    pub const fn union(self, other: Status) -> Status {
        Status(self.0 | other.0)
    }

    /// `true` if no flag is set.
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Names of the flags that are set, in bit order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Status::FLAGS.into_iter().filter(move |(flag, _)| self.contains(*flag)).map(|(_, name)| name)
    }
}

impl BitOr for Status {
    type Output = Status;
    #[inline]
    fn bitor(self, other: Status) -> Status {
        self.union(other)
    }
}

impl BitOrAssign for Status {
    #[inline]
    fn bitor_assign(&mut self, other: Status) {
        self.insert(other);
    }
}

/// Flag names joined by `" | "`, or `OK` for the empty set.
impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("OK");
        }
        for (i, name) in self.names().enumerate() {
            if i > 0 {
                f.write_str(" | ")?;
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

/// `Status(SATURATED | NON_FINITE)`, `Status(OK)`.
impl fmt::Debug for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Status({self})")
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::Status;
    use std::format;
    use std::string::ToString;
    use std::vec::Vec;

    #[test]
    fn insert_remove_contains() {
        let mut s = Status::empty();
        assert!(s.is_empty());
        s.insert(Status::SINGULAR);
        s.insert(Status::ENCODER_JUMP);
        assert!(s.contains(Status::SINGULAR));
        assert!(s.contains(Status::SINGULAR | Status::ENCODER_JUMP));
        assert!(!s.contains(Status::SINGULAR | Status::SATURATED));
        assert!(s.intersects(Status::SINGULAR | Status::SATURATED));
        assert!(s.contains(Status::empty()));
        s.remove(Status::SINGULAR);
        assert_eq!(s, Status::ENCODER_JUMP);
        s.set_if(Status::DEADLINE_MISSED, false);
        assert_eq!(s, Status::ENCODER_JUMP);
        s.set_if(Status::DEADLINE_MISSED, true);
        assert_eq!(s.bits(), (1 << 3) | (1 << 4));
    }

    #[test]
    fn flags_are_distinct_single_bits() {
        let mut seen = 0u16;
        for (flag, _) in Status::FLAGS {
            assert_eq!(flag.bits().count_ones(), 1);
            assert_eq!(seen & flag.bits(), 0);
            seen |= flag.bits();
        }
        assert_eq!(Status::all().bits(), seen);
    }

    #[test]
    fn from_bits_drops_unknown_bits() {
        assert_eq!(Status::from_bits(0xffff), Status::all());
        assert_eq!(Status::from_bits(1 << 15), Status::empty());
    }

    #[test]
    fn names_and_display() {
        let s = Status::NON_FINITE.union(Status::SATURATED);
        let names: Vec<&str> = s.names().collect();
        assert_eq!(names, ["SATURATED", "NON_FINITE"]);
        assert_eq!(s.to_string(), "SATURATED | NON_FINITE");
        assert_eq!(Status::empty().to_string(), "OK");
        assert_eq!(format!("{:?}", Status::ESTIMATOR_RESET), "Status(ESTIMATOR_RESET)");
        assert_eq!(Status::all().names().count(), 9);
    }
}
