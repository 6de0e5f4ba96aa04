//! The `no_std`, allocation-free runtime that liectl-generated step functions use.
//!
//! A `.lie` model is compiled by `liectl-dsl` into a module of step
//! functions generic over [`Real`]. Those functions, and the firmware or
//! simulation around them, use only what this crate provides:
//!
//! | module | what it holds |
//! |---|---|
//! | [`board`] | the [`Board`] trait (counters in, commands out, a tick, a safe state) and [`ControlLoop`], the one sampled loop every target runs, with its fault reactions; [`SliceLoop`], the same loop with run-time sizes |
//! | [`control`] | the model-independent end of every step ([`control::LawState::finish`]): division by the decoupling term (or, with several outputs, solving with the decoupling matrix), saturation, super-twisting, anti-windup, and the [`Controller`] trait |
//! | [`generated`] | [`Generated`], every generated controller's parameters, derived values, state and [`Controller`] impl, over the [`Law`] `model!` writes per `controller` block |
//! | [`decoupling`] | the decoupling matrix A(x) inverted allocation-free: closed form up to 3x3, LU with partial pivoting beyond, and its reciprocal condition number |
//! | [`real`] | [`Real`] (`f32`, `f64`) and [`math`], the free functions generated code calls (`math::sin(t0)`), through `libm`, except `f32` `sin`, `cos`, `sqrt`: the runtime's own single-precision ones |
//! | [`status`] | [`Status`], the flags a step reports instead of failing (`SATURATED`, `SINGULAR`, `NON_FINITE`, ...) |
//! | [`trajectory`] | rest-to-rest references `y*(t)` with analytic derivatives (the paper's Bézier-type polynomial, Sec. II-A) |
//! | [`estimator`] | velocity and higher derivatives from sampled positions: low-pass difference, Levant's differentiator |
//! | [`sensor`] | quadrature encoder unwrapping and quantization, DAC model, [`saturate`] |
//! | [`integrator`] | integral states with conditional-integration anti-windup |
//! | [`isi`] | [`Isi`], the paper's quadratic error index, eq. (20) |
//! | [`plant`] | [`Dynamics`], x' = f + g u as a generated `Plant` implements it, and classic RK4 over it |
//!
//! **Architecture Invariant:** the crate is `#![no_std]` without `alloc`,
//! and its only dependency is `libm`, so it builds for
//! `thumbv7em-none-eabihf`; the default feature `macros` adds `liectl-macros`, the
//! proc-macro behind `model!`, which runs on the host at build time. Floating-point
//! math never goes through `std`.
//!
//! **Architecture Invariant:** nothing in an update path panics or returns
//! `Err`. Bad inputs (NaN, infinities, a `dt` that is not positive) are
//! replaced by a documented safe value and reported through [`Status`].
//! Constructors may refuse a configuration (`Option` / `Result`) since they
//! run before the loop does.
//!
//! **Architecture Invariant:** every numeric item states its units and its
//! discretization, with the recurrence written out, and is tested against
//! closed forms, finite differences or known responses.
#![no_std]

pub mod board;
pub mod control;
pub mod decoupling;
pub mod estimator;
pub mod generated;
pub mod integrator;
pub mod isi;
pub mod plant;
pub mod real;
pub mod sensor;
pub mod status;
pub mod trajectory;

pub use board::{
    Axis, Board, ControlLoop, EncoderChannel, EstimatorConfig, Fault, FaultReason, LoopConfig, LoopError, LoopStorage,
    Progress, Sample, SliceBoard, SliceConfig, SliceController, SliceLoop, SliceSample,
};
pub use control::{Controller, Limits, Telemetry};
pub use estimator::{Estimate, ImplicitLevant, Levant, LevantConfig, LowPassConfig, LowPassDifferentiator};
pub use generated::{Generated, Law};
pub use integrator::{Integrator, IntegratorConfig, Rule, Saturation};
pub use isi::Isi;
/// Compiles a `.lie` model into a module of step functions (see `liectl_macros::model`;
/// the default feature `macros`).
#[cfg(feature = "macros")]
pub use liectl_macros::model;
pub use plant::Dynamics;
pub use real::{Real, math};
pub use sensor::{Dac, Encoder, EncoderConfig, saturate, saturate_with_status};
pub use status::Status;
pub use trajectory::{Profile, ProfileError, Segment};
