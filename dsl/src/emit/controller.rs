//! One controller block: its `Law` (the parameter-only work, the gains and the step's
//! program, which `liectl_runtime::control::LawState::finish` ends) and the type
//! `liectl_runtime::Generated` over it, which holds the rest (parameters, derived values,
//! internal states, `liectl_runtime::Controller`) once for every block.

use super::names;
use super::program::{self, Scope, constant};
use crate::Compiled;
use crate::ir::{ControllerIr, Finish};
use proc_macro2::TokenStream;
use quote::quote;
use std::collections::HashMap;

pub fn controller(compiled: &Compiled, c: &ControllerIr, base: &Scope) -> TokenStream {
    let model = &compiled.analyzed.model;
    let exprs = &model.exprs;
    let ir = &compiled.ir;
    let ty = names::controller_type(&c.controller.type_name);
    let mut scope = base.clone();
    for (k, &s) in ir.reference_symbols.iter().enumerate() {
        scope.bind(s, format!("reference[{k}usize]"));
    }
    let m = model.outputs.len();
    let mimo = m > 1;
    for (i, &s) in ir.integral_symbols.iter().enumerate() {
        scope.bind(s, format!("internal.integral[{i}usize]"));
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
    if base.writes_comments() {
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
    let min_rcond = super::f64_literal(c.controller.min_rcond.to_f64());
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

            const LIMITS: [(f64, f64); OUTPUTS] = INPUT_LIMITS;
            const MIN_RCOND: f64 = #min_rcond;

            fn gains() -> ::liectl_runtime::control::Gains<T, OUTPUTS> {
                #gains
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
    let what = finish.computes(mimo);
    if inverse {
        what.replace("the decoupling matrix A(x)", "the inverse decoupling matrix A(x)^-1")
            .replace("L_g L_f^(r-1) h", "1 / L_g L_f^(r-1) h")
    } else {
        what.into()
    }
}

/// The doc lines of a controller type: its block, its law, its gains.
fn controller_docs(compiled: &Compiled, c: &ControllerIr) -> Vec<String> {
    let outputs: Vec<(&str, usize)> =
        compiled.analyzed.analysis.outputs.iter().map(|o| (o.name.as_str(), o.relative_degree)).collect();
    c.controller.doc_lines(&outputs, &c.gains)
}

/// What the hoisted work depends on: "parameters", "constants" (kept as symbols), or both.
pub(super) fn fixed_words(model: &crate::model::Model) -> &'static str {
    match (model.params.is_empty(), model.const_symbols().next().is_none()) {
        (_, true) => "parameters",
        (true, false) => "constants",
        (false, false) => "parameters and constants",
    }
}
