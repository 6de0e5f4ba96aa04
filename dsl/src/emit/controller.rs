//! One controller block: its `Law` (the parameter-only work, the gains and the step's
//! program, which `liectl_runtime::control::LawState::finish` ends) and the type
//! `liectl_runtime::Generated` over it, which holds the rest (parameters, derived values,
//! internal states, `liectl_runtime::Controller`) once for every block.

use super::program::{self, Scope, constant};
use super::{Mode, names};
use crate::Compiled;
use crate::ir::{ControllerIr, Finish};
use crate::synth::Law;
use proc_macro2::TokenStream;
use quote::quote;
use std::collections::HashMap;

pub fn controller(compiled: &Compiled, c: &ControllerIr, base: &Scope, mode: Mode) -> TokenStream {
    let model = &compiled.analyzed.model;
    let exprs = &model.exprs;
    let ir = &compiled.ir;
    let ty = names::controller_type(&c.controller.type_name);
    let mut scope = Scope { symbols: base.symbols.clone() };
    for (k, &s) in ir.reference_symbols.iter().enumerate() {
        scope.symbols.insert(s, quote!(reference[#k]));
    }
    let m = model.outputs.len();
    let mimo = m > 1;
    for (i, &s) in ir.integral_symbols.iter().enumerate() {
        scope.symbols.insert(s, quote!(internal.integral[#i]));
    }
    // Parameter-only work is done once, in `new` and `set_params`, not at every step.
    let params: std::collections::HashSet<_> = model.fixed_symbols().into_iter().collect();
    let hoisted = program::Hoisted::new(&c.program, |s| params.contains(&s));
    let (invariant, variant, derived) = (&hoisted.invariant, &hoisted.variant, &hoisted.derived);
    let derived_len = proc_macro2::Literal::usize_unsuffixed(derived.len());
    let step_operations = hoisted.variant_count();
    let derive_operations = hoisted.invariant_count();
    let mut step_comments = HashMap::new();
    let mut derive_comments = HashMap::new();
    if mode == Mode::Emit {
        if let Some(first) = variant.iter().position(|v| *v) {
            step_comments.insert(
                first,
                format!("{}: {}", what_it_computes(&c.finish, mimo, c.inverse), super::operations(step_operations)),
            );
        }
        if let Some(first) = invariant.iter().position(|v| *v) {
            derive_comments.insert(
                first,
                format!("from the {} alone: {}", fixed_words(model), super::operations(derive_operations)),
            );
        }
    }
    if mode == Mode::Emit {
        for (operand, label) in &c.labels {
            if let crate::sym::Operand::Temp(t) = *operand {
                let comments = if invariant[t as usize] { &mut derive_comments } else { &mut step_comments };
                let entry = comments.entry(t as usize).or_default();
                if !entry.is_empty() {
                    entry.push_str("; ");
                }
                entry.push_str(&format!("{label} (t{t})"));
            }
        }
    }
    let body = program::statements(exprs, &c.program, &scope, &step_comments, variant);
    let derive_body = program::statements(exprs, &c.program, &scope, &derive_comments, invariant);
    let o: Vec<TokenStream> = c.program.outputs.iter().map(|&x| scope.operand(exprs, x)).collect();
    let (gains, values) = (gains(&c.finish), step_values(c, &o, m));
    let min_rcond = constant(c.controller.min_rcond);
    let state_bind = {
        let locals: Vec<_> = model.states.iter().map(|s| names::local(&s.name)).collect();
        quote!(let [#(#locals),*] = *x;)
    };
    let docs = controller_docs(compiled, c);
    let law_ty = quote::format_ident!("{}Law", ty);
    let law_doc = format!(" The model's half of [`{ty}`]: its parameter-only work, gains and step program.");
    quote! {
        #(#[doc = #docs])*
        pub type #ty<T> = ::liectl_runtime::Generated<#law_ty, T, STATES, REF_LEN, OUTPUTS>;

        #[doc = #law_doc]
        #[derive(Clone, Copy, Debug)]
        pub struct #law_ty;

        impl<T: ::liectl_runtime::Real> ::liectl_runtime::Law<T, STATES, REF_LEN, OUTPUTS> for #law_ty {
            type Params = Params<T>;
            type Derived = [T; #derived_len];

            fn derive(p: &Params<T>) -> [T; #derived_len] {
                #derive_body
                [#(#derived),*]
            }

            fn limits() -> [::liectl_runtime::Limits<T>; OUTPUTS] {
                ::core::array::from_fn(limits::<T>)
            }

            fn gains() -> ::liectl_runtime::control::Gains<T, OUTPUTS> {
                #gains
            }

            fn min_rcond() -> T {
                #min_rcond
            }

            fn values(
                p: &Params<T>,
                derived: &[T; #derived_len],
                x: &[T; STATES],
                reference: &[T; REF_LEN],
                internal: &::liectl_runtime::control::InternalStates<T, OUTPUTS>,
            ) -> ::liectl_runtime::control::StepValues<T, OUTPUTS> {
                let [#(#derived),*] = *derived;
                #state_bind
                #body
                #values
            }
        }
    }
}

/// The law's gains, as the runtime's `control::Gains`.
fn gains(finish: &Finish) -> TokenStream {
    let constants = |v: &[crate::sym::Number]| {
        let items: Vec<TokenStream> = v.iter().map(|&n| constant(n)).collect();
        quote!([#(#items),*])
    };
    let option = |v: &Option<Vec<crate::sym::Number>>| match v {
        Some(v) => {
            let v = constants(v);
            quote!(::core::option::Option::Some(#v))
        }
        None => quote!(::core::option::Option::None),
    };
    match finish {
        Finish::Fl { integral } => {
            let integral = option(integral);
            quote!(::liectl_runtime::control::Gains::Fl { integral: #integral })
        }
        Finish::Sta { a, w, integral } => {
            let (a, w, integral) = (constants(a), constants(w), option(integral));
            quote!(::liectl_runtime::control::Gains::Sta { a: #a, w: #w, integral: #integral })
        }
        Finish::Pid { ki } => {
            let ki = constant(*ki);
            quote!(::liectl_runtime::control::Gains::Pid { ki: #ki })
        }
    }
}

/// The program's outputs `o` as the runtime's `control::StepValues`, by their layout
/// ([`Finish::outputs`]).
fn step_values(c: &ControllerIr, o: &[TokenStream], m: usize) -> TokenStream {
    let layout = c.finish.outputs(m);
    let array = |items: &[TokenStream]| quote!([#(#items),*]);
    let zeros: Vec<TokenStream> = (0..m).map(|_| quote!(T::ZERO)).collect();
    let sigma = if layout.sigma.is_empty() { array(&zeros) } else { array(&o[layout.sigma]) };
    let (numerator, e0) = (array(&o[layout.numerator]), array(&o[layout.e0]));
    let decoupling = if layout.decoupling.is_empty() {
        quote!(::liectl_runtime::control::Decoupling::Identity)
    } else {
        let rows: Vec<TokenStream> = o[layout.decoupling].chunks(m).map(array).collect();
        if c.inverse {
            quote!(::liectl_runtime::control::Decoupling::Inverse([#(#rows),*]))
        } else {
            quote!(::liectl_runtime::control::Decoupling::Matrix([#(#rows),*]))
        }
    };
    quote! {
        ::liectl_runtime::control::StepValues { sigma: #sigma, numerator: #numerator, decoupling: #decoupling, e0: #e0 }
    }
}

/// What a step's program computes, for its comment; with `inverse`, the decoupling block
/// is A(x)^-1.
fn what_it_computes(finish: &Finish, mimo: bool, inverse: bool) -> String {
    let what = what_a_program_computes(finish, mimo);
    if inverse {
        what.replace("the decoupling matrix A(x)", "the inverse decoupling matrix A(x)^-1")
    } else {
        what.into()
    }
}

fn what_a_program_computes(finish: &Finish, mimo: bool) -> &'static str {
    match (finish, mimo) {
        (Finish::Fl { integral: None }, false) => "v - L_f^r h and L_g L_f^(r-1) h",
        (Finish::Fl { .. }, false) => "v - L_f^r h, L_g L_f^(r-1) h and e_0",
        (Finish::Sta { .. }, false) => "the sliding variable, the equivalent control, L_g L_f^(r-1) h and e_0",
        (Finish::Fl { integral: None }, true) => "v_i - L_f^(r_i) h_i and the decoupling matrix A(x)",
        (Finish::Fl { .. }, true) => "v_i - L_f^(r_i) h_i, the decoupling matrix A(x) and e_0 of each output",
        (Finish::Sta { .. }, true) => {
            "the sliding variables, the equivalent controls, the decoupling matrix A(x) and e_0 of each output"
        }
        (Finish::Pid { .. }, _) => "-k_p e - k_d e' and e",
    }
}

/// The doc lines of a controller type: its block, its law, its gains.
fn controller_docs(compiled: &Compiled, c: &ControllerIr) -> Vec<String> {
    let outputs = &compiled.analyzed.analysis.outputs;
    let mimo = outputs.len() > 1;
    let r = outputs[0].relative_degree;
    let mut lines =
        vec![format!(" `{}`", c.controller.source.split_whitespace().collect::<Vec<_>>().join(" ")), String::new()];
    // The polynomials, one per output: ` with the gains of p(s) = ...` or, MIMO,
    // ` p_y1(s) = ...`.
    let polys = |what: &str, polys: &[crate::synth::poly::Poly]| -> Vec<String> {
        if !mimo {
            return vec![format!(" with the {what} p(s) = {}.", polys[0].display())];
        }
        outputs.iter().zip(polys).map(|(o, p)| format!(" p_{}(s) = {}", o.name, p.display())).collect()
    };
    let law = match &c.controller.law {
        Law::Fl { integral, poly } if mimo => {
            let mut v = vec![
                " u = A(x)^-1 (v - b(x)),  A[i][j] = L_uj L_f^(r_i - 1) y_i,  b_i = L_f^(r_i) y_i,".to_string(),
                if *integral {
                    " v_i = y_i*^(r_i) - k_i ∫e_i - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with".into()
                } else {
                    " v_i = y_i*^(r_i) - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with the gains of".into()
                },
            ];
            v.extend(polys("gains of", poly));
            v
        }
        Law::Fl { integral: false, poly } => {
            let mut v = vec![format!(
                " u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - sum_k k_k e_k,  e_k = L_f^k h - y*^(k)",
                r - 1
            )];
            v.extend(polys("gains of", poly));
            v
        }
        Law::Fl { integral: true, poly } => {
            let mut v =
                vec![format!(" u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - k_i ∫e_0 - sum_k k_k e_k", r - 1)];
            v.extend(polys("gains of", poly));
            v
        }
        Law::Sta { integral, surface, equivalent, .. } => {
            let q = if *integral { "∫e_0" } else { "e_0" };
            let mut v = if mimo {
                let mut v = vec![format!(" σ_i = p_i(d/dt) {q} of each output, with")];
                v.extend(polys("", surface));
                v.push(" u = A(x)^-1 (u_eq,i - a_i sqrt|σ_i| sign σ_i + ν_i)_i,  ν_i' = -W_i sign σ_i".to_string());
                v
            } else {
                vec![
                    format!(" σ = p(d/dt) {q} with p(s) = {};", surface[0].display()),
                    format!(" u = (u_eq - a sqrt|σ| sign σ + ν) / (L_g L_f^{} h),  ν' = -W sign σ", r - 1),
                ]
            };
            v.push(if *equivalent {
                " where u_eq cancels L_f^r h, y*^(r) and the surface's own terms (`equivalent = true`).".into()
            } else {
                " with u_eq = 0: the paper's law (13), which leaves the equivalent control to the twisting term.".into()
            });
            v
        }
        Law::Pid { on_name, .. } => {
            vec![format!(" u = -k_p e - k_i ∫e - k_d e',  e = {on_name} - y*  (the first output's reference)")]
        }
    };
    lines.extend(law);
    lines.push(String::new());
    lines.push(format!(" Gains: {}.", super::gains_text(&c.gains)));
    let (states, integral) = match &c.controller.law {
        Law::Fl { integral, .. } => (if *integral { "the state ∫e_0 stops" } else { "" }, *integral),
        Law::Sta { integral, .. } => (if *integral { "the states ν and ∫e_0 stop" } else { "the state ν stops" }, true),
        Law::Pid { .. } => ("the state ∫e stops", true),
    };
    lines.push(if integral {
        format!(" Declared input limits saturate u; {states} winding up while u is saturated.")
    } else {
        " Declared input limits saturate u.".into()
    });
    let bad_dt = "a `dt` outside (0, 1000 s]";
    match (&c.controller.law, mimo) {
        (Law::Pid { .. }, _) => lines.push(format!(
            " A non-finite input or {bad_dt} gives the safe output (0 within the limits) and a flag, and moves no state."
        )),
        (_, true) => {
            lines.push(format!(
                " A non-finite input, {bad_dt}, or A(x) singular or with a reciprocal condition number below {},",
                crate::sym::format_number(c.controller.min_rcond)
            ));
            lines.push(" gives the safe output (0 within the limits) on every input and a flag, and moves no state.".into());
        }
        (_, false) => lines.push(format!(
            " A non-finite input, {bad_dt} or a zero decoupling term gives the safe output (0 within the limits)"
        )),
    }
    if !mimo && !matches!(c.controller.law, Law::Pid { .. }) {
        lines.push(" and a flag, and moves no state.".into());
    }
    lines
}

/// What the hoisted work depends on: "parameters", "constants" (kept as symbols), or both.
pub(super) fn fixed_words(model: &crate::model::Model) -> &'static str {
    match (model.params.is_empty(), model.const_symbols().next().is_none()) {
        (_, true) => "parameters",
        (true, false) => "constants",
        (false, false) => "parameters and constants",
    }
}
