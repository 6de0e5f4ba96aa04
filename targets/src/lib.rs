//! liectl's targets and its command line: `liectl inspect`, the desktop simulator (`sim`),
//! robustness sweeps over it (`sweep`), the real-time loop on a data-acquisition card over
//! comedilib (`rig`, `liectl run`), and the Cortex-M firmware crate `liectl emit --target`
//! writes (`firmware`).

pub mod firmware;
pub mod inspect;
pub mod interpret;
pub mod rig;
pub mod sim;
pub mod spanned;
pub mod sweep;
