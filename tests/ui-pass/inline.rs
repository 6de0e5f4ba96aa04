// The inline form: items end at line ends, as in a file.
liectl_runtime::model! {
    model oscillator
    param k = 2
    state x, v
    input u in [-10, 10]
    der(x) = v
    der(v) = -k*x + u
    output y = x
    controller c : fl { poly = (s + 3)^2 }
}

fn main() {
    let mut c = oscillator::C::new(oscillator::Params::<f64>::default());
    let u = c.step(&[0.1, 0.0], &[0.0, 0.0, 0.0], 1e-3);
    // u = (v - L_f^2 h)/L_g L_f h = -9*0.1 + 2*0.1 = -0.7
    assert!((u[0] + 0.7).abs() < 1e-12, "{u:?}");
    assert_eq!(oscillator::RELATIVE_DEGREE, [2]);
}
