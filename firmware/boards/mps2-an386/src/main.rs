//! The safety bridge on an MPS2-AN386 (Cortex-M4F at 25 MHz), as QEMU emulates it: UART0 is
//! the link to the host, UART1 the Dynamixel bus, TIMER0 the clock. The board layer is only the
//! register access behind `embedded-io` / `embedded-hal`; the loop and everything else is
//! `nod_bridge` (`board::Runner`).
#![no_std]
#![no_main]

use core::convert::Infallible;
use cortex_m_rt::entry;
use nod_bridge::board::{Board, Runner};
use panic_halt as _;

/// A CMSDK APB UART (ARM DDI 0479: DATA, STATE, CTRL, INTSTATUS, BAUDDIV).
struct Uart {
    base: usize,
}

impl Uart {
    const DATA: usize = 0x000;
    const STATE: usize = 0x004;
    const CTRL: usize = 0x008;
    const BAUDDIV: usize = 0x010;
    /// STATE: transmit buffer full.
    const TX_FULL: u32 = 1 << 0;
    /// STATE: receive buffer full (a byte waits).
    const RX_FULL: u32 = 1 << 1;

    fn read_reg(&self, off: usize) -> u32 {
        // SAFETY: `base` is a CMSDK UART's register block on this board; its registers are
        // 32-bit, aligned, and reading them has no effect beyond the UART.
        unsafe { core::ptr::read_volatile((self.base + off) as *const u32) }
    }

    fn write_reg(&self, off: usize, v: u32) {
        // SAFETY: as in `read_reg`; only this program drives the UART.
        unsafe { core::ptr::write_volatile((self.base + off) as *mut u32, v) }
    }

    /// Enables transmit and receive (the baud divider is 25 MHz / 1 Mbps; QEMU ignores it).
    fn start(base: usize) -> Self {
        let u = Self { base };
        u.write_reg(Self::BAUDDIV, 25);
        u.write_reg(Self::CTRL, 0b11);
        u
    }

    fn tx_full(&self) -> bool {
        self.read_reg(Self::STATE) & Self::TX_FULL != 0
    }

    fn ready(&self) -> bool {
        self.read_reg(Self::STATE) & Self::RX_FULL != 0
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = Infallible;
}

impl embedded_io::ReadReady for Uart {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.ready())
    }
}

impl embedded_io::Read for Uart {
    /// Blocks for the first byte, as `embedded-io` asks; takes what else is waiting.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        if buf.is_empty() {
            return Ok(0);
        }
        while !self.ready() {}
        let mut n = 0;
        while n < buf.len() && self.ready() {
            buf[n] = self.read_reg(Self::DATA) as u8;
            n += 1;
        }
        Ok(n)
    }
}

impl embedded_io::WriteReady for Uart {
    fn write_ready(&mut self) -> Result<bool, Infallible> {
        Ok(!self.tx_full())
    }
}

impl embedded_io::Write for Uart {
    /// Blocks for room for the first byte, as `embedded-io` asks; writes on while there is
    /// room.
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        let mut n = 0;
        for &b in buf {
            if n > 0 && self.tx_full() {
                break;
            }
            while self.tx_full() {}
            self.write_reg(Self::DATA, u32::from(b));
            n += 1;
        }
        Ok(n)
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        while self.tx_full() {}
        Ok(())
    }
}

/// QEMU's UART needs no direction pin (a board with a half-duplex TTL bus passes its GPIO).
struct NoPin;

impl embedded_hal::digital::ErrorType for NoPin {
    type Error = Infallible;
}

impl embedded_hal::digital::OutputPin for NoPin {
    fn set_low(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

/// CMSDK TIMER0, free-running down from 0xFFFF_FFFF at the 25 MHz peripheral clock, widened
/// to 64 bits by noticing each wrap (one every 171 s; the loop looks far more often).
struct Clock {
    ticks: u64,
    last: u32,
}

impl Clock {
    const BASE: usize = 0x4000_0000;
    const TICKS_PER_MS: u64 = 25_000;

    fn start() -> Self {
        // SAFETY: TIMER0's CTRL (0x0) and RELOAD (0x8) registers; only this program uses it.
        unsafe {
            core::ptr::write_volatile((Self::BASE + 0x8) as *mut u32, u32::MAX);
            core::ptr::write_volatile((Self::BASE + 0x4) as *mut u32, u32::MAX);
            core::ptr::write_volatile(Self::BASE as *mut u32, 1);
        }
        Self {
            ticks: 0,
            last: u32::MAX,
        }
    }

    fn now_ms(&mut self) -> u32 {
        // SAFETY: TIMER0's VALUE register (0x4), read-only in effect.
        let v = unsafe { core::ptr::read_volatile((Self::BASE + 0x4) as *const u32) };
        self.ticks += u64::from(self.last.wrapping_sub(v));
        self.last = v;
        (self.ticks / Self::TICKS_PER_MS) as u32
    }
}

#[entry]
fn main() -> ! {
    let mut clock = Clock::start();
    // The bridge's whole state in one static (it shows as .bss in `size`), not on the stack.
    let Some(runner) = cortex_m::singleton!(: Runner<Uart, Uart, NoPin> = Runner::new(Board {
        host: Uart::start(0x4000_4000),
        servos: Uart::start(0x4000_5000),
        direction: NoPin,
    })) else {
        panic!()
    };
    loop {
        runner.poll(clock.now_ms());
        // QEMU takes its big lock for every register access: a loop that only polled would
        // starve the thread that moves the UARTs' bytes. A pause without register access
        // (about 10 µs emulated) leaves it room.
        cortex_m::asm::delay(20_000);
    }
}
