//! The runtime's `f32` `sin`, `cos` and `sqrt` run on the Cortex-M4F (its FPU, `VSQRT.F32`):
//! prints the hash of every result and the largest errors over semihosting, and exits QEMU
//! with 0 if they are within the bounds, 1 if not.
#![no_std]
#![no_main]

mod check;

use cortex_m_semihosting::{debug, hprintln};

#[cortex_m_rt::entry]
fn main() -> ! {
    let outcome = check::run();
    hprintln!("count = {}", check::COUNT);
    hprintln!("hash = {:08x}", outcome.hash);
    hprintln!("worst_sin = {:e}", outcome.worst_sin);
    hprintln!("worst_cos = {:e}", outcome.worst_cos);
    hprintln!("sqrt_misrounded = {}", outcome.sqrt_misrounded);
    let ok = outcome.worst_sin < 2e-7 && outcome.worst_cos < 2e-7 && outcome.sqrt_misrounded == 0;
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::bkpt();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}
