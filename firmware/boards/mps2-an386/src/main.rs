//! The safety bridge on an MPS2-AN386 (Cortex-M4F at 25 MHz), as QEMU emulates it: UART0 is
//! the link to the host, UART1 the Dynamixel bus, TIMER0 the clock. The board layer is only the
//! register access; everything else is `nod_bridge::Bridge`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use nod_bridge::Bridge;
use nod_core::link::MAX_FRAME;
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

    fn read(&self) -> Option<u8> {
        (self.read_reg(Self::STATE) & Self::RX_FULL != 0).then(|| self.read_reg(Self::DATA) as u8)
    }

    fn write_all(&self, bytes: &[u8]) {
        for &b in bytes {
            while self.read_reg(Self::STATE) & Self::TX_FULL != 0 {}
            self.write_reg(Self::DATA, u32::from(b));
        }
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
    let host = Uart::start(0x4000_4000);
    let servos = Uart::start(0x4000_5000);
    let mut clock = Clock::start();
    let mut bridge = Bridge::new();
    let mut frame = [0u8; MAX_FRAME];
    let mut next_cycle_ms = 0u32;
    loop {
        let now = clock.now_ms();
        while let Some(b) = host.read() {
            bridge.host_byte(b, now);
        }
        while let Some(b) = servos.read() {
            bridge.servo_byte(b, now);
        }
        if now.wrapping_sub(next_cycle_ms) < u32::MAX / 2 {
            bridge.cycle(now, |p| servos.write_all(p));
            next_cycle_ms = now + bridge.period_ms();
        }
        if let Some(n) = bridge.host_frame(now, &mut frame) {
            host.write_all(&frame[..n]);
        }
    }
}
