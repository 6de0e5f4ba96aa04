// A model with zero dynamics compiles, with a warning that states them and their stability
// (denied here, so that the test sees it): y/u = (s - 1)/((s + 1)(s + 2)) has the zero
// dynamics x1' = x1. It also has no `param`, so `Params<T>` is a marker.
#![deny(deprecated)]

liectl_runtime::model! {
    model non_minimum_phase
    state x1, x2
    input u
    der(x1) = x2
    der(x2) = -2*x1 - 3*x2 + u
    output y = x2 - x1
    controller fl : fl { poly = s + 5 }
}

fn main() {}
