//! The half of every generated controller that is the same for all of them: its
//! parameters, the values derived from them, its run-time state and the [`Controller`]
//! interface, written once here. `model!` writes the other half for each `controller`
//! block, a [`Law`]: the parameter-only work, the gains and the step's program.
//!
//! ```text
//! pub type Fl<T> = Generated<FlLaw, T, STATES, REF_LEN, OUTPUTS>;   generated: the law's docs
//! impl Law<T, ...> for FlLaw { LIMITS, MIN_RCOND, derive, gains, values }
//! ```
//!
//! A step: the inputs checked ([`input_faults`]: the safe output and the flag on a
//! fault), then [`Law::values`], then [`LawState::finish`].

use crate::control::{Controller, Gains, InternalStates, LawState, Limits, StepValues, Telemetry, input_faults};
use crate::{Real, Status};
use core::marker::PhantomData;

/// The model's half of one controller, as `model!` writes it.
pub trait Law<T: Real, const STATES: usize, const REF_LEN: usize, const M: usize> {
    /// The model's parameters.
    type Params: Copy + core::fmt::Debug;
    /// What the parameters alone determine (computed when they are set, not at every step).
    type Derived: Copy + core::fmt::Debug;

    /// The parameter-only work.
    fn derive(params: &Self::Params) -> Self::Derived;

    /// Each input's limits (lo, hi), infinite where the model declares none.
    const LIMITS: [(f64, f64); M];

    /// The least reciprocal condition number of A(x) a step accepts (several outputs).
    const MIN_RCOND: f64;

    /// The gains the runtime's end of step needs.
    fn gains() -> Gains<T, M>;

    /// The step's program on checked inputs: the values the end of step takes, from the
    /// parameters, the derived values, the state, the reference and the internal states.
    fn values(
        params: &Self::Params,
        derived: &Self::Derived,
        x: &[T; STATES],
        reference: &[T; REF_LEN],
        internal: &InternalStates<T, M>,
    ) -> StepValues<T, M>;
}

/// A generated controller: its [`Law`], the parameters and derived values, and a
/// [`LawState`].
pub struct Generated<L, T, const STATES: usize, const REF_LEN: usize, const M: usize>
where
    L: Law<T, STATES, REF_LEN, M>,
    T: Real,
{
    params: L::Params,
    derived: L::Derived,
    law: LawState<T, M>,
    kind: PhantomData<fn() -> L>,
}

impl<L, T, const STATES: usize, const REF_LEN: usize, const M: usize> Generated<L, T, STATES, REF_LEN, M>
where
    L: Law<T, STATES, REF_LEN, M>,
    T: Real,
{
    /// The controller with these parameters, its internal states zero.
    pub fn new(params: L::Params) -> Self {
        Generated { derived: L::derive(&params), params, law: LawState::default(), kind: PhantomData }
    }

    /// The parameters in force.
    pub fn params(&self) -> &L::Params {
        &self.params
    }

    /// New parameter values (the internal states carry on).
    pub fn set_params(&mut self, params: L::Params) {
        self.derived = L::derive(&params);
        self.params = params;
    }

    /// Back to zero internal states and no flags.
    pub fn reset(&mut self) {
        self.law.reset();
    }

    /// The last step's flags.
    pub fn status(&self) -> Status {
        self.law.status
    }

    /// The first output's part of [`Self::telemetries`].
    pub fn telemetry(&self) -> Telemetry<T> {
        self.law.telemetry[0]
    }

    /// The last step's sliding variable, integral states and unsaturated input of each
    /// output (output i's with input i's).
    pub fn telemetries(&self) -> [Telemetry<T>; M] {
        self.law.telemetry
    }

    /// The last step's reciprocal condition number of the decoupling matrix A(x) in the
    /// 1-norm (0 with one output, where nothing is inverted, and after a fault).
    pub fn rcond(&self) -> T {
        self.law.rcond
    }

    /// One control sample (see the law's documentation): `x` the measured state,
    /// `reference` y*, y*', ..., y*^(r_i) of each output in turn, `dt` the sample time, s.
    #[inline(always)]
    pub fn step(&mut self, x: &[T; STATES], reference: &[T; REF_LEN], dt: T) -> [T; M] {
        let limits = L::LIMITS.map(|(lo, hi)| Limits { lo: T::from_f64(lo), hi: T::from_f64(hi) });
        let faults = input_faults(x, reference, dt);
        if !faults.is_empty() {
            return self.law.fault(limits, faults);
        }
        let values = L::values(&self.params, &self.derived, x, reference, &self.law.internal);
        self.law.finish(&L::gains(), values, T::from_f64(L::MIN_RCOND), dt, limits)
    }
}

impl<L, T, const STATES: usize, const REF_LEN: usize, const M: usize> Clone for Generated<L, T, STATES, REF_LEN, M>
where
    L: Law<T, STATES, REF_LEN, M>,
    T: Real,
{
    fn clone(&self) -> Self {
        Generated { params: self.params, derived: self.derived, law: self.law, kind: PhantomData }
    }
}

impl<L, T, const STATES: usize, const REF_LEN: usize, const M: usize> core::fmt::Debug
    for Generated<L, T, STATES, REF_LEN, M>
where
    L: Law<T, STATES, REF_LEN, M>,
    T: Real,
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Generated")
            .field("params", &self.params)
            .field("derived", &self.derived)
            .field("law", &self.law)
            .finish()
    }
}

impl<L, T, const STATES: usize, const REF_LEN: usize, const M: usize> Controller<T, STATES, M, REF_LEN>
    for Generated<L, T, STATES, REF_LEN, M>
where
    L: Law<T, STATES, REF_LEN, M>,
    T: Real,
{
    fn reset(&mut self) {
        Generated::reset(self);
    }

    fn step(&mut self, x: &[T; STATES], reference: &[T; REF_LEN], dt: T) -> [T; M] {
        Generated::step(self, x, reference, dt)
    }

    fn status(&self) -> Status {
        self.law.status
    }

    fn telemetry(&self) -> Telemetry<T> {
        self.law.telemetry[0]
    }
}
