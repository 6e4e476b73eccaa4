//! The bridge's scenarios (`nod_bridge::selftest`) on the emulated Cortex-M4F: the real
//! target's code generation, floating point and stack. Prints "N passed, N failed" and exits
//! QEMU through semihosting with the verdict; a panic exits it as a failure. It also measures
//! the stack the scenarios took at most (painted before, read after), for BENCHMARKS.md.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use panic_semihosting as _;

/// What unused stack holds.
const PAINT: u32 = 0x5A5A_A5A5;
/// How far below the entry's stack pointer is painted (RAM is 4 MiB).
const SPAN: usize = 64 * 1024;

/// Paints the stack below `sp` (leaving this frame's 512 bytes): the lowest address painted.
fn paint(sp: usize) -> usize {
    let bottom = sp - 512 - SPAN;
    for a in (bottom..sp - 512).step_by(4) {
        // SAFETY: free stack RAM below the live frames, word-aligned (sp is 8-aligned).
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
    }
    bottom
}

/// Bytes of stack below `sp` that were written since [`paint`].
fn used(sp: usize, bottom: usize) -> usize {
    let mut a = bottom;
    // SAFETY: the painted region, word-aligned.
    while a < sp && unsafe { core::ptr::read_volatile(a as *const u32) } == PAINT {
        a += 4;
    }
    sp - a
}

#[entry]
fn main() -> ! {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = paint(sp);
    let (mut passed, mut failed) = (0u32, 0u32);
    for (name, scenario) in nod_bridge::selftest::ALL {
        match scenario() {
            Ok(()) => {
                passed += 1;
                hprintln!("ok: {}", name);
            }
            Err(why) => {
                failed += 1;
                hprintln!("FAILED: {}: {}", name, why);
            }
        }
    }
    hprintln!(
        "stack: at most {} bytes below main's frame",
        used(sp, bottom)
    );
    hprintln!("{} passed, {} failed", passed, failed);
    debug::exit(if failed == 0 {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::nop();
    }
}
