//! The file `liectl emit` writes compiles with only `liectl-runtime` (it is included here
//! from the build script's output) and behaves exactly as the `model!` expansion.

// The test uses one controller of the whole emitted module.
#[allow(dead_code)]
mod emitted {
    include!(concat!(env!("OUT_DIR"), "/flexible_joint_emitted.rs"));
}

#[test]
fn emitted_code_matches_the_macro() {
    let p_emitted = emitted::flexible_joint::Params::<f64>::default();
    let p_macro = liectl_tests::flexible_joint::Params::<f64>::default();
    let mut a = emitted::flexible_joint::Ism::new(p_emitted);
    let mut b = liectl_tests::flexible_joint::Ism::new(p_macro);
    let mut x = [0.2, -1.0, 0.05, 2.0];
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        let r = [t.sin(), t.cos(), -t.sin(), -t.cos(), t.sin()];
        let (ua, ub) = (a.step(&x, &r, 1e-3), b.step(&x, &r, 1e-3));
        assert_eq!(ua, ub, "step {k}");
        x[1] += 1e-3 * ua[0];
        x[0] += 1e-3 * x[1];
    }
    let _: emitted::flexible_joint::Float = 1.0f64;
    assert_eq!(emitted::flexible_joint::RELATIVE_DEGREE, liectl_tests::flexible_joint::RELATIVE_DEGREE);
}
