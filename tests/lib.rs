//! Cross-crate tests of liectl: `model!`-generated code against the `dsl` interpreter,
//! allocation counts, and the command line. The models are compiled here once, for all
//! the tests in `tests/*.rs`: the paper's arm (one input and output), Spong's two-link arm
//! (two, the MIMO stress case), the three-link arm of the benchmark family (`chain.rs`,
//! three), two masses whose decoupling matrix turns singular, three
//! inputs whose 3x3 decoupling matrix the steps invert in closed form, four channels
//! with a 4x4 one, and a mass with Coulomb friction (`sign` and `abs` in its law).

pub mod chain;
pub mod fuzz;

liectl_runtime::model!("../examples/flexible_joint.lie");
liectl_runtime::model!("../examples/flexible_joint_pendulum.lie");
liectl_runtime::model!("../examples/two_link_flexible_arm.lie");
liectl_runtime::model!("../examples/three_link_flexible_arm.lie");
liectl_runtime::model!("models/two_masses.lie");
liectl_runtime::model!("models/three_inputs.lie");
liectl_runtime::model!("models/four_channels.lie");
liectl_runtime::model!("models/coulomb_friction.lie");
