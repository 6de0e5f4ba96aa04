//! The generated `Plant<T>`: the model's x' = f(x, d) + g(x, d) u as native code, for
//! simulators and boards that integrate the plant from the same model.
//!
//! It runs [`PlantProgram`](crate::ir::PlantProgram), the program the simulator's
//! interpreted plant runs, with the same split: the work on parameters and constants alone
//! is done in `new` and `set_params`, the rest per call; `f_i + g_i,j u_j` is summed over
//! the same terms in the same order. So in `f64` it gives the interpreted plant's bits, and
//! RK4 over it (`liectl_runtime::Dynamics::advance`) the interpreted plant's trajectory.

use super::names;
use super::program::{self, Hoisted, Scope};
use crate::Compiled;
use proc_macro2::TokenStream;
use quote::quote;
use std::collections::HashMap;

pub fn plant(compiled: &Compiled, base: &Scope) -> TokenStream {
    let model = &compiled.analyzed.model;
    let exprs = &model.exprs;
    let ir = &compiled.ir.plant;
    let program = &ir.program;
    let n = model.states.len();
    let mut scope = base.clone();
    for d in &model.disturbances {
        scope.bind(d.symbol, names::local(&d.name).to_string());
    }
    let hoisted = Hoisted::new(program, |s| !ir.varying.contains(&s));
    let mut step_comments = HashMap::new();
    let mut derive_comments = HashMap::new();
    if base.writes_comments() {
        if let Some(first) = hoisted.variant.iter().position(|v| *v) {
            let text = format!("f(x, d) and g(x, d): {}", super::operations(hoisted.variant_count()));
            step_comments.insert(first, text);
        }
        if let Some(first) = hoisted.invariant.iter().position(|v| *v) {
            let words = super::controller::fixed_words(model);
            let text = format!("from the {words} alone: {}", super::operations(hoisted.invariant_count()));
            derive_comments.insert(first, text);
        }
    }
    let body = program::statements(exprs, program, &scope, &step_comments, &hoisted.variant);
    let derive_body = program::statements(exprs, program, &scope, &derive_comments, &hoisted.invariant);
    let derived = &hoisted.derived;
    let params_methods = hoisted.params_methods(derive_body, " New parameter values.");
    let derived_len = proc_macro2::Literal::usize_unsuffixed(derived.len());
    let o: Vec<TokenStream> = program.outputs.iter().map(|&x| scope.operand(exprs, x)).collect();
    let rates: Vec<TokenStream> = (0..n)
        .map(|i| {
            let mut rate = o[i].clone();
            for &(_, j) in ir.input_terms.iter().filter(|(row, _)| *row == i) {
                let (g, u) = (&o[n + n * j + i], names::local(&model.inputs[j].name));
                rate = quote!(#rate + #g * #u);
            }
            rate
        })
        .collect();
    let bind = |names_: Vec<&str>, array: TokenStream| {
        let locals: Vec<_> = names_.into_iter().map(names::local).collect();
        quote!(let [#(#locals),*] = *#array;)
    };
    let state_bind = bind(model.states.iter().map(|s| s.name.as_str()).collect(), quote!(x));
    let input_bind = bind(model.inputs.iter().map(|s| s.name.as_str()).collect(), quote!(u));
    let dist_bind = bind(model.disturbances.iter().map(|s| s.name.as_str()).collect(), quote!(d));
    let what = if model.disturbances.is_empty() {
        " The plant x' = f(x) + g(x) u as the simulator integrates it,"
    } else {
        " The plant x' = f(x, d) + g(x, d) u (the disturbances `d` in `disturbance` order) as\n the simulator integrates it,"
    };
    quote! {
        #[doc = #what]
        /// the work on the parameters alone done in `new` and `set_params`. Integrate it
        /// with `liectl_runtime::Dynamics::advance` (classic RK4, the input held).
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Plant<T> {
            params: Params<T>,
            derived: [T; #derived_len],
        }

        impl<T: ::liectl_runtime::Real> Plant<T> {
            pub fn new(params: Params<T>) -> Self {
                Plant { derived: Self::derive(&params), params }
            }

            #params_methods
        }

        impl<T: ::liectl_runtime::Real> ::liectl_runtime::Dynamics<T, STATES, INPUTS, DISTURBANCES> for Plant<T> {
            #[inline]
            fn derivative(&self, x: &[T; STATES], u: &[T; INPUTS], d: &[T; DISTURBANCES]) -> [T; STATES] {
                let p = &self.params;
                let [#(#derived),*] = self.derived;
                #state_bind
                #input_bind
                #dist_bind
                #body
                [#(#rates),*]
            }
        }
    }
}
